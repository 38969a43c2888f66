//! Reachability analysis (TOPP-RA, Pham & Pham 2018; docs/mathematics.md §4): controllable sets
//! backward, greedy forward.
//!
//! Stage `k` has state `x = b_k` and input `u = a_k` with `x_{k+1} = x + 2 Δs_k u` and the
//! interval's rows `L u + K x ≤ h` ([`super::samples::Row`]). The controllable set
//! `K_k = [lo_k, hi_k]` holds the `x` from which some admissible `u` reaches `K_{k+1}`.
//! Each stage's two-variable LP is solved exactly: every row bounds `u` from one side by
//! an affine function of `x`, and `x` is feasible iff every lower bound lies below every
//! upper bound — a finite set of linear conditions on `x`. The forward pass then takes
//! the largest admissible `u` that stays controllable, which yields the pointwise largest
//! `b` and hence the time-optimal profile of the discrete problem.

use super::samples::{PathSamples, Row};
use super::PlanError;

const EPS: f64 = 1e-12;

/// Affine bounds on `u` as functions of `x`: `u ≥ α + β x` and `u ≤ γ + δ x`, plus
/// direct bounds on `x`.
#[derive(Debug, Default)]
pub(crate) struct StageBounds {
    lower: Vec<(f64, f64)>,
    upper: Vec<(f64, f64)>,
    x_lo: f64,
    x_hi: f64,
}

impl StageBounds {
    /// From the interval rows, the node bound `0 ≤ x ≤ x_max` and optionally the next set.
    pub(crate) fn build(&mut self, rows: &[Row], x_max: f64, next: Option<(f64, f64, f64)>) -> bool {
        self.lower.clear();
        self.upper.clear();
        self.x_lo = 0.0;
        self.x_hi = x_max;
        for r in rows {
            let scale = r.l.abs().max(r.k.abs()).max(1e-300);
            if r.l.abs() > EPS * scale {
                let bound = (r.h / r.l, -r.k / r.l);
                if r.l > 0.0 {
                    self.upper.push(bound);
                } else {
                    self.lower.push(bound);
                }
            } else if r.k > 0.0 {
                self.x_hi = self.x_hi.min(r.h / r.k);
            } else if r.k < 0.0 {
                self.x_lo = self.x_lo.max(r.h / r.k);
            } else if r.h < 0.0 {
                return false;
            }
        }
        if let Some((lo, hi, two_ds)) = next {
            // lo ≤ x + 2Δ u ≤ hi
            self.lower.push((lo / two_ds, -1.0 / two_ds));
            self.upper.push((hi / two_ds, -1.0 / two_ds));
        }
        true
    }

    /// The feasible `x` interval, or `None`.
    pub(crate) fn x_interval(&self) -> Option<(f64, f64)> {
        let (mut lo, mut hi) = (self.x_lo, self.x_hi);
        for &(a, b) in &self.lower {
            for &(g, d) in &self.upper {
                // a + b x ≤ g + d x  ⇔  (b − d) x ≤ g − a
                let coef = b - d;
                let rhs = g - a;
                let scale = b.abs().max(d.abs()).max(1e-300);
                if coef.abs() <= EPS * scale {
                    if rhs < -1e-9 * (a.abs().max(g.abs()).max(1.0)) {
                        return None;
                    }
                } else if coef > 0.0 {
                    hi = hi.min(rhs / coef);
                } else {
                    lo = lo.max(rhs / coef);
                }
            }
        }
        let tol = 1e-12 * hi.abs().max(1.0);
        if lo <= hi + tol {
            Some((lo, hi.max(lo)))
        } else {
            None
        }
    }

    /// `[u_min(x), u_max(x)]` at a given `x`.
    pub(crate) fn u_range(&self, x: f64) -> (f64, f64) {
        let lo = self.lower.iter().map(|&(a, b)| a + b * x).fold(f64::NEG_INFINITY, f64::max);
        let hi = self.upper.iter().map(|&(g, d)| g + d * x).fold(f64::INFINITY, f64::min);
        (lo, hi)
    }
}

/// The maximum-velocity curve: per interval, the largest `b_k` for which some `a_k`
/// satisfies the interval's rows (no look-ahead); `None` where no speed at all is feasible.
pub fn max_velocity_curve(samples: &PathSamples) -> Vec<Option<f64>> {
    let mut rows = Vec::new();
    let mut st = StageBounds::default();
    (0..samples.intervals())
        .map(|k| {
            samples.rows(k, &mut rows);
            let bmax = samples.b_max[k].min(samples.b_max[k + 1]);
            if !st.build(&rows, bmax, None) {
                return None;
            }
            st.x_interval().map(|(_, hi)| hi)
        })
        .collect()
}

/// The first path position where no speed is feasible (the maximum-velocity curve is
/// empty), if any.
pub fn first_infeasible(samples: &PathSamples) -> Option<(f64, String)> {
    max_velocity_curve(samples).iter().enumerate().find(|(_, v)| v.is_none()).map(|(k, _)| {
        let s = 0.5 * (samples.s[k] + samples.s[k + 1]);
        (s, infeasible_detail(samples, k))
    })
}

/// Why interval `k` admits no speed: the joint whose static load there is beyond its bounds,
/// else the generic reason.
fn infeasible_detail(samples: &PathSamples, k: usize) -> String {
    match static_overload(samples, k) {
        Some(why) => format!("{why}, and no path speed or acceleration brings every torque within its limits"),
        None => "no path speed keeps every torque (and acceleration) within its limits".into(),
    }
}

/// The joint whose static load at interval `k` (gravity and Coulomb friction: what a joint
/// holds at rest) lies furthest beyond its torque bounds, said with the numbers; `None` when
/// every static load is within its bounds.
fn static_overload(samples: &PathSamples, k: usize) -> Option<String> {
    let n = samples.n_dof;
    let (i, g, excess) = (0..n)
        .map(|i| {
            let j = k * n + i;
            let g = samples.g[j];
            (i, g, (g - samples.tau_hi[j]).max(samples.tau_lo[j] - g))
        })
        .filter(|(_, _, excess)| *excess > 0.0)
        .max_by(|a, b| a.2.total_cmp(&b.2))?;
    let j = k * n + i;
    let limit = if g > 0.0 { samples.tau_hi[j] } else { samples.tau_lo[j] };
    Some(format!(
        "the gravity (and friction) torque of joint {} is {g:.3} N m at rest, beyond its limit {limit:.3} N m by {excess:.3} N m",
        i + 1
    ))
}

/// The controllable sets `K_k = [lo_k, hi_k]` of `b = ṡ²` at the nodes (N + 1 each): the `b`
/// from which the path end is reachable at `b_end` within every limit. `hi` is the braking
/// curve of every later slow-down (and the maximum-velocity curve where nothing is ahead).
///
/// # Errors
/// [`PlanError::Infeasible`] naming the first position where no speed is feasible, or where
/// the end is not reachable.
pub fn controllable_sets(samples: &PathSamples, b_end: f64) -> Result<(Vec<f64>, Vec<f64>), PlanError> {
    if let Some((s, detail)) = first_infeasible(samples) {
        return Err(PlanError::Infeasible { s, detail });
    }
    let n = samples.intervals();
    let mut lo = vec![0.0; n + 1];
    let mut hi = vec![0.0; n + 1];
    if b_end > samples.b_max[n] * (1.0 + 1e-9) {
        return Err(PlanError::Infeasible { s: samples.s[n], detail: "the end speed exceeds the speed limits".into() });
    }
    lo[n] = b_end;
    hi[n] = b_end;
    let mut rows = Vec::with_capacity(4 * samples.n_dof + 2);
    let mut st = StageBounds::default();
    for k in (0..n).rev() {
        samples.rows(k, &mut rows);
        let next = Some((lo[k + 1], hi[k + 1], 2.0 * samples.ds(k)));
        let ok = st.build(&rows, samples.b_max[k], next);
        match st.x_interval().filter(|_| ok) {
            Some((a, b)) => {
                lo[k] = a;
                hi[k] = b;
            }
            None => {
                // At rest at the end, a static load beyond a limit is the reason.
                let why = (b_end == 0.0).then(|| static_overload(samples, n - 1)).flatten();
                let detail = match why {
                    Some(why) => format!("the path cannot end at rest: at its end {why}"),
                    None => "the end of the path is not reachable from here (controllable set empty)".into(),
                };
                return Err(PlanError::Infeasible { s: samples.s[k], detail });
            }
        }
    }
    Ok((lo, hi))
}

/// Time-optimal `b` on the grid (N + 1 values) from `b_start` to `b_end`.
///
/// # Errors
/// [`PlanError::Infeasible`] naming the first position where no speed is feasible, or
/// where the boundary speeds cannot be met.
pub fn solve(samples: &PathSamples, b_start: f64, b_end: f64) -> Result<Vec<f64>, PlanError> {
    let (lo, hi) = controllable_sets(samples, b_end)?;
    let n = samples.intervals();
    let mut rows = Vec::with_capacity(4 * samples.n_dof + 2);
    let mut st = StageBounds::default();
    let tol = 1e-9 * hi[0].abs().max(1.0);
    if b_start < lo[0] - tol || b_start > hi[0] + tol {
        return Err(PlanError::Infeasible {
            s: samples.s[0],
            detail: format!("the start speed² {b_start} lies outside the controllable set [{}, {}]", lo[0], hi[0]),
        });
    }
    let mut b = vec![0.0; n + 1];
    b[0] = b_start.clamp(lo[0], hi[0]);
    for k in 0..n {
        samples.rows(k, &mut rows);
        let two_ds = 2.0 * samples.ds(k);
        st.build(&rows, f64::INFINITY, Some((lo[k + 1], hi[k + 1], two_ds)));
        let (u_lo, u_hi) = st.u_range(b[k]);
        let u = if u_hi.is_finite() { u_hi.max(u_lo.min(u_hi)) } else { u_lo };
        b[k + 1] = (b[k] + two_ds * u).clamp(lo[k + 1], hi[k + 1]).max(0.0);
    }
    b[n] = b_end;
    Ok(b)
}
