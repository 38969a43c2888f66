//! Speed caps for the robot the controller believes in (docs/mathematics.md §7): the upper
//! boundary of the controllable set of the model with its torque limits divided by κ — the
//! robot `κ` × heavier than the model — for a family of κ computed at set-up, read online at
//! the current estimate (linear in κ between the family's members).
//!
//! The controllable set is the horizon's terminal knowledge: the fastest speed at each path
//! position from which that robot can still brake for every later slow-down (and stop at
//! `σ_f`) within its limits — the braking curves, and the maximum-velocity curve where no
//! slow-down is ahead. How fast it may *accelerate* and brake within the horizon is the
//! horizon's own business (its torque rows). The maximum-velocity curve, read as the smallest
//! value over a stage's travel, caps every stage: it catches events between the stage nodes
//! such as zero-inertia points.

use crate::plan::reach::{self, max_velocity_curve, StageBounds};
use crate::plan::{PathSamples, PlanError};

/// Margins of the caps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CapMargins {
    /// Share of the maximum-velocity curve's speed kept free.
    pub mvc: f64,
    /// Share of the torque limits kept free where the boundary cannot brake.
    pub torque: f64,
    /// The path acceleration that measures a joint's authority \[m/s²\].
    pub accel: f64,
}

/// Where the boundary of the controllable set can brake by less than this share of
/// [`CapMargins::accel`] (or its σ̈ interval is that narrow), the torque margin applies.
pub const FORCED: f64 = 0.05;

/// The κ of the family (the estimate is clamped to `[0.7, 1.5]`).
pub const KAPPAS: [f64; 9] = [0.7, 0.85, 1.0, 1.05, 1.1, 1.2, 1.3, 1.4, 1.5];

/// One member of the family.
#[derive(Debug, Clone)]
struct Member {
    /// Upper boundary of the controllable set of `b = σ̇²` at the nodes (empty: the robot
    /// cannot follow the path at all; its caps are 0).
    b: Vec<f64>,
    /// Maximum-velocity-curve speed per interval \[m/s\] (∞ where unbounded, 0 where none).
    mvc: Vec<f64>,
}

/// The family of caps.
#[derive(Debug, Clone)]
pub struct SpeedCaps {
    /// The table's nodes (the samples' grid).
    s: Vec<f64>,
    cells: usize,
    members: Vec<Member>,
    top: f64,
}

impl SpeedCaps {
    /// From the path samples (the full torque limits `tau_max`, symmetric), the end speed, and
    /// the share `mvc_margin` of the maximum-velocity curve kept free: where the speed is
    /// limited by the curve itself (dips, zero-inertia points, where the admissible σ̈ reacts
    /// most to a state error), the set's boundary lies that much below it, and the braking
    /// curves before such a dip end there; the braking to the path end is not affected.
    ///
    /// # Errors
    /// When even the model itself (κ = 1) cannot follow the path.
    pub fn new(samples: &PathSamples, tau_max: &[f64], b_end: f64, margins: CapMargins) -> Result<Self, PlanError> {
        let cells = samples.intervals();
        let n = samples.n_dof;
        let mut members = Vec::with_capacity(KAPPAS.len());
        let keep = (1.0 - margins.mvc).powi(2);
        for &kappa in &KAPPAS {
            let mut sm = samples.clone();
            sm.set_torque_bounds(|_, i| (-tau_max[i] / kappa, tau_max[i] / kappa))?;
            if margins.torque > 0.0 {
                // The torque margin where the set's boundary cannot brake: at the boundary's
                // speed the least admissible σ̈ is above −FORCED × accel (the arm is driven
                // along the path), or the admissible σ̈ interval is narrower than that (the
                // maximum-velocity curve is close). There the closed loop's own feedback torque
                // (tracking errors of a robot that differs from the model) decides feasibility;
                // where the boundary brakes freely, the prediction's torque rows do.
                if let Ok((_, hi)) = reach::controllable_sets(&sm, b_end) {
                    let (mut rows, mut st) = (Vec::new(), StageBounds::default());
                    let a = margins.accel.max(1e-9);
                    for k in 0..cells {
                        sm.rows(k, &mut rows);
                        st.build(&rows, f64::INFINITY, None);
                        let (ulo, uhi) = st.u_range(hi[k].min(hi[k + 1]));
                        let forced = ((ulo / a + FORCED) / FORCED).clamp(0.0, 1.0);
                        let narrow = (1.0 - (uhi - ulo) / (FORCED * a)).clamp(0.0, 1.0);
                        let keep = 1.0 - margins.torque * forced.max(narrow);
                        for i in 0..n {
                            sm.tau_lo[k * n + i] *= keep;
                            sm.tau_hi[k * n + i] *= keep;
                        }
                    }
                }
            }
            let mvc_b = max_velocity_curve(&sm);
            let mvc: Vec<f64> = mvc_b.iter().map(|b| b.map_or(0.0, |b| b.max(0.0).sqrt())).collect();
            if margins.mvc > 0.0 {
                // Lower the speed limit at each node to the margin below the curve there.
                for k in 0..=cells {
                    let around = [k.checked_sub(1), (k < cells).then_some(k)];
                    let b = around.iter().flatten().filter_map(|&c| mvc_b[c]).fold(f64::INFINITY, f64::min);
                    if b.is_finite() {
                        sm.b_max[k] = sm.b_max[k].min(keep * b.max(0.0)).max(b_end);
                    }
                }
            }
            match reach::controllable_sets(&sm, b_end) {
                Ok((_, hi)) => members.push(Member { b: hi, mvc }),
                Err(e) if kappa == 1.0 => return Err(e),
                Err(_) => members.push(Member { b: Vec::new(), mvc: vec![0.0; cells] }),
            }
        }
        let one = KAPPAS.iter().position(|k| *k == 1.0).unwrap_or(0);
        let top = members[one].b.iter().fold(0.0f64, |m, b| m.max(b.max(0.0).sqrt()));
        Ok(Self { s: samples.s.clone(), cells, members, top })
    }

    /// The top of the model's own cap \[m/s\].
    pub fn top_speed(&self) -> f64 {
        self.top
    }

    /// The bracketing members and the weight of the upper one at `kappa`.
    fn bracket(kappa: f64) -> (usize, usize, f64) {
        let k = kappa.clamp(KAPPAS[0], KAPPAS[KAPPAS.len() - 1]);
        let hi = KAPPAS.partition_point(|x| *x < k).min(KAPPAS.len() - 1);
        if hi == 0 {
            return (0, 0, 0.0);
        }
        let lo = hi - 1;
        (lo, hi, (k - KAPPAS[lo]) / (KAPPAS[hi] - KAPPAS[lo]))
    }

    /// The interval containing `sigma` (the first or last beyond the ends).
    fn cell(&self, sigma: f64) -> usize {
        self.s.partition_point(|x| *x <= sigma).saturating_sub(1).min(self.cells - 1)
    }

    fn member_b(&self, m: usize, sigma: f64) -> f64 {
        let b = &self.members[m].b;
        if b.is_empty() {
            return 0.0;
        }
        let k = self.cell(sigma);
        let f = ((sigma - self.s[k]) / (self.s[k + 1] - self.s[k])).clamp(0.0, 1.0);
        (b[k] * (1.0 - f) + b[k + 1] * f).max(0.0)
    }

    /// The cap at `sigma` for a robot `kappa` × the model \[m/s\].
    pub fn speed(&self, kappa: f64, sigma: f64) -> f64 {
        let (lo, hi, w) = Self::bracket(kappa);
        (self.member_b(lo, sigma) * (1.0 - w) + self.member_b(hi, sigma) * w).sqrt()
    }

    /// The smallest cap over `[a, b]` (its nodes inside and both ends) \[m/s\].
    pub fn min_speed(&self, kappa: f64, a: f64, b: f64) -> f64 {
        let (lo, hi) = (a.min(b), a.max(b));
        let mut v = self.speed(kappa, lo).min(self.speed(kappa, hi));
        let (m0, m1, w) = Self::bracket(kappa);
        let (b0, b1) = (&self.members[m0].b, &self.members[m1].b);
        if b0.is_empty() || b1.is_empty() {
            return 0.0;
        }
        // The nodes inside, read directly (one search for the first).
        let first = self.s.partition_point(|x| *x < lo);
        let mut least = f64::INFINITY;
        for (k, _) in self.s.iter().enumerate().skip(first).take_while(|(_, x)| **x <= hi) {
            least = least.min(b0[k] * (1.0 - w) + b1[k] * w);
        }
        if least.is_finite() {
            v = v.min(least.max(0.0).sqrt());
        }
        v
    }
}

impl SpeedCaps {
    /// The controllable set's bound `b_cap = σ̇²_cap` at `sigma` and its slope `db_cap/dσ` for
    /// a robot `kappa` × the model, linear in σ on the table's intervals and extended linearly
    /// beyond the path's ends (so a linearisation there still says where the speed must be 0).
    pub fn b_and_slope(&self, kappa: f64, sigma: f64) -> (f64, f64) {
        let (lo, hi, w) = Self::bracket(kappa);
        let one = |m: usize| -> (f64, f64) {
            let b = &self.members[m].b;
            if b.is_empty() {
                return (0.0, 0.0);
            }
            let k = self.cell(sigma);
            let slope = (b[k + 1] - b[k]) / (self.s[k + 1] - self.s[k]);
            (b[k] + slope * (sigma - self.s[k]), slope)
        };
        let ((b0, d0), (b1, d1)) = (one(lo), one(hi));
        (b0 * (1.0 - w) + b1 * w, d0 * (1.0 - w) + d1 * w)
    }

    /// The smallest maximum-velocity-curve speed over `[a, b]` for a robot `kappa` × the model
    /// \[m/s\]: above it no path acceleration is admissible at all.
    pub fn mvc_speed(&self, kappa: f64, a: f64, b: f64) -> f64 {
        let (lo, hi) = (a.min(b), a.max(b));
        let (m0, m1, w) = Self::bracket(kappa);
        let mut v = f64::INFINITY;
        for c in self.cell(lo)..=self.cell(hi) {
            let (x, y) = (self.members[m0].mvc[c], self.members[m1].mvc[c]);
            v = v.min(x * (1.0 - w) + y * w);
        }
        v
    }
}
