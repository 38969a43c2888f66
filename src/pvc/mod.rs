//! Instantaneous path velocity control (FORMULATION §6).
//!
//! From `τ_min ≤ β1 σ̈ + β2 ≤ τ_max`, joint by joint: `β1_i > 0` gives
//! `(τ_min,i − β2_i)/β1_i ≤ σ̈ ≤ (τ_max,i − β2_i)/β1_i`, reversed for `β1_i < 0`; a joint with
//! `β1_i ≈ 0` gives no bound but is violated outright when `β2_i` is outside its limits.
//! [`acceleration_bounds`] returns `[σ̈_min, σ̈_max]` and whether they are admissible.
//! [`Pvc`] clamps the nominal σ̈ (from the offline plan, [`NominalProfile`]) into them; when
//! they are **inadmissible** (`σ̈_min > σ̈_max`, or a violated `β1 ≈ 0` joint) it applies an
//! [`InadmissiblePolicy`]. The path end is a hard bound: in the plan's final deceleration, when
//! `σ̈_min` cannot follow the nominal curve that stops at `σ_f`, the cycle is inadmissible too and
//! PVC stops on the path (the nominal σ̈).

use crate::control::CycleStatus;
use crate::impedance::{Impedance, Measured};
use crate::plan::Plan;
use serde::Serialize;
use std::fmt;
use std::str::FromStr;

/// `[σ̈_min, σ̈_max]` at one state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bounds {
    /// Largest lower bound \[m/s²\] (−∞ when unbounded).
    pub lo: f64,
    /// Smallest upper bound \[m/s²\] (+∞ when unbounded).
    pub hi: f64,
    /// Some σ̈ keeps every joint within its limits.
    pub admissible: bool,
}

/// `|β1_i|` below this fraction of `max |β1|` (or absolutely 1e-12) counts as "no influence".
pub const BETA1_EPS: f64 = 1e-9;

/// The bounds on σ̈ implied by `τ_lo ≤ β1 σ̈ + β2 ≤ τ_hi`.
pub fn acceleration_bounds(beta1: &[f64], beta2: &[f64], tau_lo: &[f64], tau_hi: &[f64]) -> Bounds {
    let scale = beta1.iter().fold(0.0f64, |m, b| m.max(b.abs()));
    let eps = (BETA1_EPS * scale).max(1e-12);
    let (mut lo, mut hi, mut ok) = (f64::NEG_INFINITY, f64::INFINITY, true);
    for i in 0..beta1.len() {
        let (b1, b2) = (beta1[i], beta2[i]);
        if !(b1.is_finite() && b2.is_finite()) {
            ok = false;
            continue;
        }
        if b1.abs() <= eps {
            ok &= b2 >= tau_lo[i] && b2 <= tau_hi[i];
            continue;
        }
        let (a, b) = ((tau_lo[i] - b2) / b1, (tau_hi[i] - b2) / b1);
        let (l, h) = if b1 > 0.0 { (a, b) } else { (b, a) };
        lo = lo.max(l);
        hi = hi.min(h);
    }
    Bounds { lo, hi, admissible: ok && lo <= hi }
}

/// Worst torque-limit violation `max_i max(0, τ_i − τ_hi,i, τ_lo,i − τ_i)` at `σ̈` \[N m\].
pub fn worst_violation(beta1: &[f64], beta2: &[f64], tau_lo: &[f64], tau_hi: &[f64], sigma_dd: f64) -> f64 {
    (0..beta1.len()).fold(0.0, |m, i| {
        let t = beta1[i] * sigma_dd + beta2[i];
        m.max(t - tau_hi[i]).max(tau_lo[i] - t)
    })
}

/// The σ̈ bounds of an impedance law at a measured state: its affine form, then
/// [`acceleration_bounds`]. Allocation-free.
pub fn impedance_bounds(impedance: &mut Impedance, m: &Measured, tau_lo: &[f64], tau_hi: &[f64]) -> Bounds {
    impedance.affine(m);
    acceleration_bounds(impedance.beta1.as_slice(), impedance.beta2.as_slice(), tau_lo, tau_hi)
}

/// What to command when the bounds are inadmissible.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InadmissiblePolicy {
    /// The σ̈ that minimises the worst torque violation over the joints (exact: bisection on
    /// the violation level of the two-sided constraints).
    #[default]
    LeastViolation,
    /// The smaller of the two bounds, `min(σ̈_min, σ̈_max)`: slow down, honouring every upper
    /// bound (Cahill's "decelerate").
    Decelerate,
}

impl FromStr for InadmissiblePolicy {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "least_violation" | "least-violation" => Ok(Self::LeastViolation),
            "decelerate" => Ok(Self::Decelerate),
            other => Err(format!("unknown inadmissible policy \"{other}\" (least_violation, decelerate)")),
        }
    }
}

impl fmt::Display for InadmissiblePolicy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::LeastViolation => "least_violation",
            Self::Decelerate => "decelerate",
        })
    }
}

/// The policy's σ̈ for inadmissible bounds.
pub fn inadmissible_command(
    policy: InadmissiblePolicy,
    beta1: &[f64],
    beta2: &[f64],
    tau_lo: &[f64],
    tau_hi: &[f64],
    bounds: &Bounds,
) -> f64 {
    match policy {
        InadmissiblePolicy::Decelerate => finite_or_zero(bounds.lo.min(bounds.hi)),
        InadmissiblePolicy::LeastViolation => {
            // Smallest v with max_i lo_i(v) ≤ min_i hi_i(v), lo/hi the bounds for limits widened by v.
            let widen = |v: f64| {
                let (mut l, mut h) = (f64::NEG_INFINITY, f64::INFINITY);
                for i in 0..beta1.len() {
                    let b1 = beta1[i];
                    if b1.abs() <= 1e-12 || !b1.is_finite() {
                        continue;
                    }
                    let (a, b) = ((tau_lo[i] - v - beta2[i]) / b1, (tau_hi[i] + v - beta2[i]) / b1);
                    let (x, y) = if b1 > 0.0 { (a, b) } else { (b, a) };
                    l = l.max(x);
                    h = h.min(y);
                }
                (l, h)
            };
            let mid = |(l, h): (f64, f64)| {
                finite_or_zero(if l.is_finite() && h.is_finite() { 0.5 * (l + h) } else { l.min(h) })
            };
            let infeasible = |v: f64| {
                let (l, h) = widen(v);
                l > h
            };
            let (mut a, mut b) = (0.0, 1.0);
            while infeasible(b) && b < 1e9 {
                b *= 2.0;
            }
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if infeasible(m) {
                    a = m;
                } else {
                    b = m;
                }
            }
            mid(widen(b))
        }
    }
}

fn finite_or_zero(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        0.0
    }
}

/// The nominal σ̈ from an offline plan, as a feedback on the phase plane `(σ, σ̇)`: it follows
/// the plan's curve `b(σ) = σ̇_nom(σ)²`.
///
/// With the step `h` and the predicted next position `σ⁺ = σ + σ̇ h` (clamped to the path end),
/// the secant `a = (b(σ⁺) − b(σ)) / (2 (σ⁺ − σ))` reproduces `b` exactly over the step. On
/// decelerating stretches (`a < 0`) the command is `λ a` with `λ = σ̇² / b(σ)`: a state below the
/// plan follows the scaled curve `λ b(σ)` down to the same stops (corners, the path end), a
/// state above it brakes harder. On accelerating stretches it is `a` minus a braking term
/// `k (σ̇² − b)/2` when above the plan. The model plan is optimistic, so the real robot is
/// usually below the plan; this never pushes it above the plan's decelerations.
#[derive(Debug, Clone)]
pub struct NominalProfile {
    s: Vec<f64>,
    b: Vec<f64>,
    a: Vec<f64>,
    /// Braking gain `k` \[1/m\].
    pub gain: f64,
}

impl NominalProfile {
    /// From a plan.
    pub fn new(plan: &Plan) -> Self {
        Self { s: plan.s.clone(), b: plan.b.clone(), a: plan.a.clone(), gain: 20.0 }
    }

    /// Path end σ_f.
    pub fn end(&self) -> f64 {
        self.s[self.s.len() - 1]
    }

    /// Where the plan's final deceleration begins (no accelerating interval after it).
    pub fn final_deceleration(&self) -> f64 {
        let k = self.a.iter().rposition(|a| *a > 0.0).map_or(0, |k| k + 1);
        self.s[k.min(self.s.len() - 1)]
    }

    /// Largest |σ̈| of the plan \[m/s²\].
    pub fn max_accel(&self) -> f64 {
        self.a.iter().fold(0.0, |m, a| m.max(a.abs()))
    }

    /// Path start σ_0.
    pub fn start(&self) -> f64 {
        self.s[0]
    }

    /// `b(σ)`, exact on the plan's constant-acceleration intervals.
    pub fn b_at(&self, sigma: f64) -> f64 {
        let n = self.s.len() - 1;
        let s = sigma.clamp(self.s[0], self.s[n]);
        let k = self.s.partition_point(|&x| x <= s).saturating_sub(1).min(n - 1);
        (self.b[k] + 2.0 * self.a[k] * (s - self.s[k])).max(0.0)
    }

    /// Nominal path speed `σ̇_nom(σ)`.
    pub fn speed_at(&self, sigma: f64) -> f64 {
        self.b_at(sigma).sqrt()
    }

    /// The nominal σ̈ at `(σ, σ̇)` for a step of `h` seconds.
    pub fn accel(&self, sigma: f64, sigma_d: f64, h: f64) -> f64 {
        let n = self.s.len() - 1;
        let end = self.s[n];
        let b0 = self.b_at(sigma);
        let v2 = sigma_d * sigma_d;
        let ahead = (sigma + sigma_d.max(1e-3) * h).min(end);
        let a = if ahead - sigma > 1e-12 {
            (self.b_at(ahead) - b0) / (2.0 * (ahead - sigma))
        } else {
            let k = self.s.partition_point(|&x| x <= sigma).saturating_sub(1).min(n - 1);
            self.a[k]
        };
        if a < 0.0 {
            let lambda = if b0 > 1e-12 { v2 / b0 } else { 1.0 };
            lambda * a
        } else {
            a - 0.5 * self.gain * (v2 - b0).max(0.0)
        }
    }
}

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
}

/// One PVC decision.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PvcOutput {
    /// Commanded σ̈ \[m/s²\].
    pub sigma_dd: f64,
    /// The nominal σ̈ before limiting.
    pub nominal: f64,
    /// The instantaneous bounds.
    pub bounds: Bounds,
    /// What was done.
    pub status: CycleStatus,
}

impl Pvc {
    /// Symmetric torque limits `±tau_max`.
    pub fn new(impedance: Impedance, nominal: NominalProfile, tau_max: &[f64], clamp: bool, period: f64) -> Self {
        Self {
            impedance,
            nominal,
            tau_lo: tau_max.iter().map(|t| -t).collect(),
            tau_hi: tau_max.to_vec(),
            clamp,
            policy: InadmissiblePolicy::default(),
            period,
        }
    }

    /// Lower and upper torque limits.
    pub fn torque_limits(&self) -> (&[f64], &[f64]) {
        (&self.tau_lo, &self.tau_hi)
    }

    /// Bounds at a measured state (computes the impedance's affine form).
    pub fn bounds(&mut self, m: &Measured) -> Bounds {
        impedance_bounds(&mut self.impedance, m, &self.tau_lo, &self.tau_hi)
    }

    /// One cycle: nominal σ̈, bounds, clamp or policy. Allocation-free.
    pub fn step(&mut self, m: &Measured) -> PvcOutput {
        let bounds = self.bounds(m);
        let nominal = self.nominal.accel(m.sigma, m.sigma_d, self.period);
        if !self.clamp {
            return PvcOutput { sigma_dd: nominal, nominal, bounds, status: CycleStatus::Ok };
        }
        // The path end is a hard bound: in the plan's final deceleration the nominal follows
        // the (scaled) curve that stops at σ_f; when σ̈_min cannot follow it, no admissible σ̈
        // stops the reference on the path.
        if m.sigma >= self.nominal.final_deceleration() && nominal < bounds.lo && m.sigma_d > 0.0 {
            return PvcOutput { sigma_dd: nominal, nominal, bounds, status: CycleStatus::Inadmissible };
        }
        let (b1, b2) = (self.impedance.beta1.as_slice(), self.impedance.beta2.as_slice());
        if !bounds.admissible && bounds.lo > bounds.hi {
            let u = inadmissible_command(self.policy, b1, b2, &self.tau_lo, &self.tau_hi, &bounds);
            return PvcOutput { sigma_dd: u, nominal, bounds, status: CycleStatus::Inadmissible };
        }
        // Admissible, or only a joint that σ̈ cannot influence is violated.
        let u = nominal.clamp(bounds.lo, bounds.hi);
        let status = match (bounds.admissible, u != nominal) {
            (false, _) => CycleStatus::Inadmissible,
            (true, true) => CycleStatus::Limited,
            (true, false) => CycleStatus::Ok,
        };
        PvcOutput { sigma_dd: u, nominal, bounds, status }
    }
}
