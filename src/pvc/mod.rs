//! Instantaneous path velocity control (docs/mathematics.md §6).
//!
//! From `τ_min ≤ β1 σ̈ + β2 ≤ τ_max`, joint by joint: `β1_i > 0` gives
//! `(τ_min,i − β2_i)/β1_i ≤ σ̈ ≤ (τ_max,i − β2_i)/β1_i`, reversed for `β1_i < 0`; a joint with
//! `β1_i ≈ 0` gives no bound but is violated outright when `β2_i` is outside its limits.
//! [`crate::control::acceleration_bounds`] returns `[σ̈_min, σ̈_max]` and whether they are
//! admissible.
//! [`Pvc`] clamps the nominal σ̈ (from the offline plan, [`NominalProfile`]) into them; when
//! they are **inadmissible** (`σ̈_min > σ̈_max`, or a violated `β1 ≈ 0` joint) it applies an
//! [`InadmissiblePolicy`]. The path end is a hard bound: in the plan's final deceleration, when
//! `σ̈_min` cannot follow the nominal curve that stops at `σ_f`, the cycle is inadmissible too and
//! PVC stops on the path (the nominal σ̈).

use crate::control::{
    bounds_at, inadmissible_command, Bounds, Command, CycleStatus, InadmissiblePolicy, Measured, PathController,
    PathEnd,
};
use crate::impedance::Impedance;
use crate::plan::NominalProfile;
use std::time::Instant;

/// Instantaneous PVC (or, with `clamp = false`, the nominal controller that ignores the
/// bounds) on the controller's impedance model.
#[derive(Debug, Clone)]
pub struct Pvc {
    /// The controller's impedance law (model-based β).
    pub impedance: Impedance,
    /// The nominal profile.
    pub nominal: NominalProfile,
    tau_lo: Vec<f64>,
    tau_hi: Vec<f64>,
    /// Clamp to the bounds (PVC) or apply the nominal σ̈ (nominal controller).
    pub clamp: bool,
    /// Policy for inadmissible bounds.
    pub policy: InadmissiblePolicy,
    /// Step of the nominal's secant \[s\] (the control period).
    pub period: f64,
    end: PathEnd,
}

impl Pvc {
    /// Symmetric torque limits `±tau_max`.
    pub fn new(impedance: Impedance, nominal: NominalProfile, tau_max: &[f64], clamp: bool, period: f64) -> Self {
        let end = PathEnd::new(nominal.end());
        Self {
            impedance,
            nominal,
            tau_lo: tau_max.iter().map(|t| -t).collect(),
            tau_hi: tau_max.to_vec(),
            clamp,
            policy: InadmissiblePolicy::default(),
            period,
            end,
        }
    }

    /// Bounds at a measured state (computes the impedance's affine form).
    pub fn bounds(&mut self, m: &Measured) -> Bounds {
        bounds_at(&mut self.impedance, m, &self.tau_lo, &self.tau_hi)
    }

    /// One decision: nominal σ̈, bounds, clamp or policy — `(σ̈, nominal, bounds, status)`.
    fn decide(&mut self, m: &Measured) -> (f64, f64, Bounds, CycleStatus) {
        let bounds = self.bounds(m);
        let nominal = self.nominal.accel(m.sigma, m.sigma_d, self.period);
        if !self.clamp {
            return (nominal, nominal, bounds, CycleStatus::Ok);
        }
        // The path end is a hard bound: in the plan's final deceleration the nominal follows
        // the (scaled) curve that stops at σ_f; when σ̈_min cannot follow it, no admissible σ̈
        // stops the reference on the path.
        if m.sigma >= self.nominal.final_deceleration() && nominal < bounds.lo && m.sigma_d > 0.0 {
            return (nominal, nominal, bounds, CycleStatus::Inadmissible);
        }
        let (b1, b2) = (self.impedance.beta1.as_slice(), self.impedance.beta2.as_slice());
        if !bounds.admissible && bounds.lo > bounds.hi {
            let u = inadmissible_command(self.policy, b1, b2, &self.tau_lo, &self.tau_hi, &bounds);
            return (u, nominal, bounds, CycleStatus::Inadmissible);
        }
        // Admissible, or only a joint that σ̈ cannot influence is violated.
        let u = nominal.clamp(bounds.lo, bounds.hi);
        let status = match (bounds.admissible, u != nominal) {
            (false, _) => CycleStatus::Inadmissible,
            (true, true) => CycleStatus::Limited,
            (true, false) => CycleStatus::Ok,
        };
        (u, nominal, bounds, status)
    }
}

impl PathController for Pvc {
    fn name(&self) -> &str {
        if self.clamp {
            "pvc"
        } else {
            "nominal"
        }
    }

    /// One cycle: nominal σ̈, bounds, clamp or policy. Allocation-free.
    fn step(&mut self, _t: f64, m: &Measured, out: &mut Command) {
        let start = Instant::now();
        if self.end.reached(m) {
            out.finish();
        } else {
            let (sigma_dd, nominal, bounds, status) = self.decide(m);
            *out = Command { sigma_dd, nominal, bounds, status, ..Command::default() };
        }
        self.end.record(out.sigma_dd);
        out.solve_us = start.elapsed().as_secs_f64() * 1e6;
    }
}
