//! Online trajectory generation (docs/mathematics.md §9; Cahill 1995 §6.2): each sample, the admissible
//! `[s̈_min, s̈_max]` from the computed-torque law at the measured state (its feedback torque
//! `τ_pd` included, so the bounds leave room for the correction it is applying); if the
//! interval exists, the largest `s̈` in it whose next state stays inside the worst-case
//! controllable region `C_wc`; otherwise decelerate.

use super::design::Cwc;
use super::law::JointTracking;
use crate::control::{
    acceleration_bounds, inadmissible_command, Command, CycleStatus, InadmissiblePolicy, Measured, PathController,
    PathEnd,
};
use std::time::Instant;

/// Cahill's robust controller.
#[derive(Debug, Clone)]
pub struct Robust {
    law: JointTracking,
    tau_lo: Vec<f64>,
    tau_hi: Vec<f64>,
    cwc: Cwc,
    period: f64,
    end: PathEnd,
}

impl Robust {
    /// The controller with its copy of the robot side's law (on the controller's model),
    /// symmetric torque limits, the region `C_wc` and the sample period.
    pub fn new(law: JointTracking, tau_max: &[f64], cwc: Cwc, period: f64) -> Self {
        let end = PathEnd::new(law.path().range().1);
        Self { law, tau_lo: tau_max.iter().map(|t| -t).collect(), tau_hi: tau_max.to_vec(), cwc, period, end }
    }

    /// The largest `s̈ ∈ [lo, hi]` with `ṡ + Δt s̈ ≤ ṡ_wc(s + Δt ṡ)`. The next position does
    /// not depend on `s̈` (Euler), so Cahill's bisection converges to this closed form;
    /// below `lo` (outside the region already) it brakes with `lo`.
    pub fn largest_inside(&self, sigma: f64, sigma_d: f64, lo: f64, hi: f64) -> (f64, bool) {
        let s_next = sigma + self.period * sigma_d;
        let target = (self.cwc.at(s_next) - sigma_d) / self.period;
        (target.min(hi).max(lo), target > hi || target < lo)
    }
}

impl PathController for Robust {
    fn name(&self) -> &str {
        "robust"
    }

    fn step(&mut self, _t: f64, m: &Measured, out: &mut Command) {
        let start = Instant::now();
        if self.end.reached(m) {
            out.finish();
            out.solve_us = start.elapsed().as_secs_f64() * 1e6;
            return;
        }
        self.law.affine(m.sigma, m.sigma_d, m.q, m.qd);
        let b = acceleration_bounds(self.law.beta1.as_slice(), self.law.beta2.as_slice(), &self.tau_lo, &self.tau_hi);
        let (mut a, status) = if b.admissible {
            let (a, clamped) = self.largest_inside(m.sigma, m.sigma_d, b.lo, b.hi);
            (a, if clamped { CycleStatus::Limited } else { CycleStatus::Ok })
        } else {
            let (b1, b2) = (self.law.beta1.as_slice(), self.law.beta2.as_slice());
            let a = inadmissible_command(InadmissiblePolicy::Decelerate, b1, b2, &self.tau_lo, &self.tau_hi, &b);
            (a, CycleStatus::Inadmissible)
        };
        if !a.is_finite() {
            a = 0.0;
        }
        // Never drive the reference backwards.
        if m.sigma_d + a * self.period < 0.0 {
            a = -m.sigma_d / self.period;
        }
        *out = Command { sigma_dd: a, nominal: a, bounds: b, status, ..Command::default() };
        self.end.record(a);
        out.solve_us = start.elapsed().as_secs_f64() * 1e6;
    }
}
