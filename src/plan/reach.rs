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

use super::samples::{PathSamples, Row, Row3};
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
    ///
    /// `f(x) = min_j U_j(x) − max_i L_i(x)` is concave and piecewise linear; the interval is
    /// `{x ∈ [x_lo, x_hi] : f(x) ≥ 0}`. Each end is found by Newton steps from the outside: at a
    /// point where `f < 0` the active pieces' line lies above `f`, so its root is a safe step
    /// towards the interval and each step activates a new piece (exact after a few steps;
    /// `O(rows)` each instead of a pass over all pairs of rows).
    pub(crate) fn x_interval(&self) -> Option<(f64, f64)> {
        if self.x_lo > self.x_hi + 1e-12 * self.x_hi.abs().max(1.0) {
            return None;
        }
        let hi = self.end_from(self.x_hi, -1.0)?;
        let lo = self.end_from(self.x_lo, 1.0)?;
        let tol = 1e-12 * hi.abs().max(1.0);
        (lo <= hi + tol).then(|| (lo, hi.max(lo)))
    }

    /// `f(x)`, the active pieces' line `f̂(y) = c + m y` (`f ≤ f̂` everywhere, equal at `x`) as
    /// `(c, m)`, and the magnitude of the bounds at `x` (for the tolerance).
    fn gap(&self, x: f64) -> (f64, (f64, f64), f64) {
        let (mut up, mut up_line) = (f64::INFINITY, (f64::INFINITY, 0.0));
        for &(g, d) in &self.upper {
            let v = g + d * x;
            if v < up {
                (up, up_line) = (v, (g, d));
            }
        }
        let (mut low, mut low_line) = (f64::NEG_INFINITY, (f64::NEG_INFINITY, 0.0));
        for &(a, b) in &self.lower {
            let v = a + b * x;
            if v > low {
                (low, low_line) = (v, (a, b));
            }
        }
        let scale = up.abs().max(low.abs()).max(1.0);
        (up - low, (up_line.0 - low_line.0, up_line.1 - low_line.1), scale)
    }

    /// The end of the feasible interval met walking from `start` in direction `dir` (−1: down
    /// from `x_hi`, +1: up from `x_lo`), or `None` when no `x` in range is feasible.
    fn end_from(&self, start: f64, dir: f64) -> Option<f64> {
        if self.lower.is_empty() || self.upper.is_empty() {
            return Some(start);
        }
        let stop = if dir < 0.0 { self.x_lo } else { self.x_hi };
        let mut x = start;
        if x.is_infinite() {
            // From infinity: f's asymptotic line there (the flattest upper and steepest lower
            // bound in the direction of travel).
            let pick = |v: &[(f64, f64)], better: &dyn Fn(f64, f64) -> bool| {
                v.iter()
                    .copied()
                    .reduce(|p, q| if better(q.1, p.1) || (q.1 == p.1 && better(q.0, p.0)) { q } else { p })
            };
            let far = -dir;
            let up = pick(&self.upper, &|a, b| a * far < b * far)?;
            let low = pick(&self.lower, &|a, b| a * far > b * far)?;
            let (intercept, slope) = (up.0 - low.0, up.1 - low.1);
            if slope * far > 0.0 || (slope == 0.0 && intercept >= 0.0) {
                return Some(x);
            }
            if slope == 0.0 {
                return None;
            }
            x = -intercept / slope;
            if (x - stop) * dir > 0.0 {
                let (f_stop, _, scale) = self.gap(stop);
                return (f_stop >= -1e-12 * scale).then_some(stop);
            }
        }
        for _ in 0..(self.lower.len() + self.upper.len() + 8) {
            let (f, (intercept, slope), scale) = self.gap(x);
            if f >= -1e-12 * scale {
                return Some(x);
            }
            // Moving in `dir` changes f by slope · dir per unit: no increase, no feasible point.
            if slope * dir <= 0.0 {
                return None;
            }
            // The root of the active line, from its coefficients (not x − f/slope, which
            // cancels when x is far out).
            let next = -intercept / slope;
            if !next.is_finite() {
                return self.fallback(dir);
            }
            if (next - stop) * dir > 0.0 {
                // The root lies beyond the other end: feasible only if f ≥ 0 there.
                let (f_stop, _, scale) = self.gap(stop);
                return (f_stop >= -1e-12 * scale).then_some(stop);
            }
            if (next - x) * dir <= 0.0 {
                return self.fallback(dir);
            }
            x = next;
        }
        self.fallback(dir)
    }

    /// The all-pairs answer for the end walked towards (counted in tests).
    fn fallback(&self, dir: f64) -> Option<f64> {
        #[cfg(test)]
        tests::FALLBACKS.with(|c| c.set(c.get() + 1));
        self.x_interval_pairs().map(|(lo, hi)| if dir < 0.0 { hi } else { lo })
    }

    /// The same interval from every pair of a lower and an upper bound (`O(rows²)`; the
    /// fallback should the Newton steps not settle).
    fn x_interval_pairs(&self) -> Option<(f64, f64)> {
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

/// Every stage's affine bounds on `u` (without the next set), kept from the backward pass for
/// the forward one.
#[derive(Debug, Default)]
struct StageCache {
    lower: Vec<(f64, f64)>,
    upper: Vec<(f64, f64)>,
    /// Stage `k`'s entries: `lower[lo_at[k]..lo_at[k + 1]]`, likewise `upper`.
    lo_at: Vec<usize>,
    up_at: Vec<usize>,
}

impl StageCache {
    fn with_stages(stages: usize, rows: usize) -> Self {
        Self {
            lower: Vec::with_capacity(stages * rows / 2 + 1),
            upper: Vec::with_capacity(stages * rows / 2 + 1),
            lo_at: vec![0; stages + 1],
            up_at: vec![0; stages + 1],
        }
    }

    /// `[u_min(x), u_max(x)]` of stage `k` at `x`, with the next set `lo ≤ x + 2Δ u ≤ hi`.
    fn u_range(&self, k: usize, x: f64, next: (f64, f64, f64)) -> (f64, f64) {
        let (lo, hi, two_ds) = next;
        let lower = &self.lower[self.lo_at[k]..self.lo_at[k + 1]];
        let upper = &self.upper[self.up_at[k]..self.up_at[k + 1]];
        let u_lo = lower.iter().fold((lo - x) / two_ds, |m, &(a, b)| m.max(a + b * x));
        let u_hi = upper.iter().fold((hi - x) / two_ds, |m, &(g, d)| m.min(g + d * x));
        (u_lo, u_hi)
    }
    /// The lowest and highest `x + 2Δ u` over `x ∈ [xa, xb]` and every admissible `u` of stage
    /// `k` (with the next set): the extremes of the one-step map. `x + 2Δ u_max(x)` is concave
    /// and `x + 2Δ u_min(x)` convex, both piecewise linear; where every piece rises (the usual
    /// case: no zero-inertia point in the interval) the extremes sit at `xb` and `xa`, else a
    /// bisection on the active piece's slope finds them.
    fn step_extremes(&self, k: usize, xa: f64, xb: f64, next: (f64, f64, f64)) -> (f64, f64) {
        let (lo, hi, two_ds) = next;
        let lower = &self.lower[self.lo_at[k]..self.lo_at[k + 1]];
        let upper = &self.upper[self.up_at[k]..self.up_at[k + 1]];
        let top = |x: f64| x + two_ds * self.u_range(k, x, next).1;
        let bottom = |x: f64| x + two_ds * self.u_range(k, x, next).0;
        // Slope of the piece of `x + 2Δ u_max` (`sign` +1) or `x + 2Δ u_min` (−1) active at x.
        let active_slope = |x: f64, lines: &[(f64, f64)], sign: f64, bound: f64| {
            let mut best = (sign * (bound - x) / two_ds, -1.0 / two_ds);
            for &(a, b) in lines {
                let v = sign * (a + b * x);
                if v < best.0 {
                    best = (v, b);
                }
            }
            1.0 + two_ds * best.1
        };
        let max = if upper.iter().all(|&(_, d)| 1.0 + two_ds * d >= 0.0) || !top(xb).is_finite() {
            top(xb)
        } else {
            let (a, b) = bisect(xa, xb, |m| active_slope(m, upper, 1.0, hi) > 0.0);
            top(a).max(top(b)).max(top(xb))
        };
        let min = if lower.iter().all(|&(_, d)| 1.0 + two_ds * d >= 0.0) {
            bottom(xa)
        } else {
            let (a, b) = bisect(xa, xb, |m| !(active_slope(m, lower, -1.0, lo) > 0.0));
            bottom(a).min(bottom(b)).min(bottom(xa))
        };
        (min, max)
    }
}

/// Bisection steps of [`StageCache::step_extremes`] (the interval shrinks by 2⁻⁸⁰).
const BISECTIONS: usize = 80;

/// Bisects `[a, b]` towards the point where `go_right` turns false; the final bracket.
fn bisect(mut a: f64, mut b: f64, go_right: impl Fn(f64) -> bool) -> (f64, f64) {
    for _ in 0..BISECTIONS {
        let m = 0.5 * (a + b);
        if go_right(m) {
            a = m;
        } else {
            b = m;
        }
    }
    (a, b)
}

/// The feasible sets `F_k = [lo_k, hi_k]` of `b_k`: the values on some admissible profile
/// from `b_start` to `b_end`, i.e. the reachable sets forward within the controllable ones
/// (exact: the projection of the discrete problem's feasible set onto each `b_k`).
///
/// # Errors
/// [`PlanError::Infeasible`] as [`solve`].
pub(crate) fn feasible_sets(
    samples: &PathSamples,
    b_start: f64,
    b_end: f64,
) -> Result<(Vec<f64>, Vec<f64>), PlanError> {
    let n = samples.intervals();
    let mut cache = StageCache::with_stages(n, 4 * samples.n_dof);
    let (lo, hi) = backward(samples, b_end, Some(&mut cache))?;
    check_start(samples, b_start, lo[0], hi[0])?;
    let (mut f_lo, mut f_hi) = (vec![0.0; n + 1], vec![0.0; n + 1]);
    f_lo[0] = b_start.clamp(lo[0], hi[0]);
    f_hi[0] = f_lo[0];
    for k in 0..n {
        let next = (lo[k + 1], hi[k + 1], 2.0 * samples.ds(k));
        let (a, b) = cache.step_extremes(n - 1 - k, f_lo[k], f_hi[k], next);
        f_lo[k + 1] = a.clamp(lo[k + 1], hi[k + 1]).max(0.0);
        f_hi[k + 1] = b.clamp(f_lo[k + 1], hi[k + 1]);
    }
    f_lo[n] = b_end;
    f_hi[n] = b_end;
    Ok((f_lo, f_hi))
}

/// The start speed² must lie in the first controllable set.
fn check_start(samples: &PathSamples, b_start: f64, lo: f64, hi: f64) -> Result<(), PlanError> {
    let tol = 1e-9 * hi.abs().max(1.0);
    if b_start < lo - tol || b_start > hi + tol {
        return Err(PlanError::Infeasible {
            s: samples.s[0],
            detail: format!("the start speed² {b_start} lies outside the controllable set [{lo}, {hi}]"),
        });
    }
    Ok(())
}

/// The controllable sets `K_k = [lo_k, hi_k]` of `b = ṡ²` at the nodes (N + 1 each): the `b`
/// from which the path end is reachable at `b_end` within every limit. `hi` is the braking
/// curve of every later slow-down (and the maximum-velocity curve where nothing is ahead).
///
/// # Errors
/// [`PlanError::Infeasible`] naming the first position where no speed is feasible, or where
/// the end is not reachable.
pub fn controllable_sets(samples: &PathSamples, b_end: f64) -> Result<(Vec<f64>, Vec<f64>), PlanError> {
    backward(samples, b_end, None)
}

/// The backward pass; with `cache`, every stage's bounds are kept in it (stages stored from
/// the end: the forward pass reads stage `k` at `N − 1 − k`).
fn backward(
    samples: &PathSamples,
    b_end: f64,
    mut cache: Option<&mut StageCache>,
) -> Result<(Vec<f64>, Vec<f64>), PlanError> {
    let n = samples.intervals();
    let mut lo = vec![0.0; n + 1];
    let mut hi = vec![0.0; n + 1];
    check_end(samples, b_end)?;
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
                if let Some(c) = cache.as_deref_mut() {
                    // Without the next set (the last entry of each list).
                    c.lower.extend_from_slice(&st.lower[..st.lower.len() - 1]);
                    c.upper.extend_from_slice(&st.upper[..st.upper.len() - 1]);
                    c.lo_at[n - k] = c.lower.len();
                    c.up_at[n - k] = c.upper.len();
                }
            }
            None => return Err(unreachable_end(samples, b_end, k)),
        }
    }
    Ok((lo, hi))
}

/// The error of an empty controllable set at node `k`: a position where no speed at all is
/// feasible is the first reason; then a static load beyond a limit at the end, when the path
/// must end at rest.
fn unreachable_end(samples: &PathSamples, b_end: f64, k: usize) -> PlanError {
    if let Some((s, detail)) = first_infeasible(samples) {
        return PlanError::Infeasible { s, detail };
    }
    let why = (b_end == 0.0).then(|| static_overload(samples, samples.intervals() - 1)).flatten();
    let detail = match why {
        Some(why) => format!("the path cannot end at rest: at its end {why}"),
        None => "the end of the path is not reachable from here (controllable set empty)".into(),
    };
    PlanError::Infeasible { s: samples.s[k], detail }
}

/// The end speed² within the last node's speed bound, or the error naming why not.
fn check_end(samples: &PathSamples, b_end: f64) -> Result<(), PlanError> {
    let n = samples.intervals();
    if b_end > samples.b_max[n] * (1.0 + 1e-9) {
        if let Some((s, detail)) = first_infeasible(samples) {
            return Err(PlanError::Infeasible { s, detail });
        }
        return Err(PlanError::Infeasible { s: samples.s[n], detail: "the end speed exceeds the speed limits".into() });
    }
    Ok(())
}

/// Time-optimal `b` on the grid (N + 1 values) from `b_start` to `b_end`: the controllable
/// sets backward, then forward the largest admissible `u` that stays controllable (TOPP-RA's
/// greedy pass).
///
/// Where the one-step map `x ↦ x + 2Δ u_max(x)` decreases (near a zero-inertia point, where
/// a row's slope `−k/l` is below `−1/(2Δ)`), no profile is largest at every node: a lower
/// `b_k` admits a higher `b_{k+1}`, and the greedy pass keeps the higher `b_k`. The time lost
/// is of the order of 1e-7 of the duration (against the SOCP on the same rows).
///
/// # Errors
/// [`PlanError::Infeasible`] naming the first position where no speed is feasible, or
/// where the boundary speeds cannot be met.
pub fn solve(samples: &PathSamples, b_start: f64, b_end: f64) -> Result<Vec<f64>, PlanError> {
    let n = samples.intervals();
    let mut cache = StageCache::with_stages(n, 4 * samples.n_dof);
    let (lo, hi) = backward(samples, b_end, Some(&mut cache))?;
    check_start(samples, b_start, lo[0], hi[0])?;
    let mut b = vec![0.0; n + 1];
    b[0] = b_start.clamp(lo[0], hi[0]);
    for k in 0..n {
        let two_ds = 2.0 * samples.ds(k);
        let (u_lo, u_hi) = cache.u_range(n - 1 - k, b[k], (lo[k + 1], hi[k + 1], two_ds));
        let u = if u_hi.is_finite() { u_hi.max(u_lo.min(u_hi)) } else { u_lo };
        b[k + 1] = (b[k] + two_ds * u).clamp(lo[k + 1], hi[k + 1]).max(0.0);
    }
    b[n] = b_end;
    Ok(b)
}

/// Eliminates `m` from rows in `(b_k, m, b_{k+1})` (Fourier–Motzkin: every pair of an upper
/// and a lower bound on `m`, plus the rows without `m`): the rows in `(u = b_{k+1}, x = b_k)`
/// of the projection, into `out`.
fn eliminate_m(rows: &[Row3], out: &mut Vec<Row>) {
    out.clear();
    let bounds_m = |r: &Row3| r.m.abs() > EPS * r.x.abs().max(r.m.abs()).max(r.y.abs()).max(1e-300);
    for p in rows {
        if !bounds_m(p) {
            out.push(Row { l: p.y, k: p.x, h: p.h });
        } else if p.m > 0.0 {
            for q in rows.iter().filter(|q| q.m < 0.0 && bounds_m(q)) {
                let (wp, wq) = (1.0 / p.m, -1.0 / q.m);
                out.push(Row { l: p.y * wp + q.y * wq, k: p.x * wp + q.x * wq, h: p.h * wp + q.h * wq });
            }
        }
    }
}

/// The time-optimal profile of the linear class ([`super::samples::Profile::Linear`]) from
/// `b_start` to `b_end`: `b` on the nodes (N + 1 values) and each interval's Bézier control
/// point `m_k` (N values).
///
/// The same two passes as [`solve`], on stages with two inputs: interval `k`'s Bernstein rows
/// ([`PathSamples::bernstein_rows`]) couple `b_k`, `m_k` and `b_{k+1}`, and eliminating `m_k`
/// exactly (Fourier–Motzkin) leaves rows in `(b_k, b_{k+1})` — the one-step set of TOPP-RA's
/// constant-σ̈ stage, with `b_{k+1}` as the input. Backward, the controllable sets; forward, the
/// largest `b_{k+1}` that stays controllable, then the largest `m_k` with it (the faster of the
/// profiles through the same nodes).
///
/// # Errors
/// As [`solve`].
pub fn solve_linear(samples: &PathSamples, b_start: f64, b_end: f64) -> Result<(Vec<f64>, Vec<f64>), PlanError> {
    let n = samples.intervals();
    check_end(samples, b_end)?;
    let (mut lo, mut hi) = (vec![0.0; n + 1], vec![0.0; n + 1]);
    lo[n] = b_end;
    hi[n] = b_end;
    let (mut rows3, mut rows2) = (Vec::new(), Vec::new());
    let mut st = StageBounds::default();
    for k in (0..n).rev() {
        samples.bernstein_rows(k, &mut rows3);
        eliminate_m(&rows3, &mut rows2);
        rows2.push(Row { l: 1.0, k: 0.0, h: hi[k + 1] });
        rows2.push(Row { l: -1.0, k: 0.0, h: -lo[k + 1] });
        let ok = st.build(&rows2, samples.b_max[k], None);
        let Some((a, b)) = st.x_interval().filter(|_| ok) else {
            return Err(unreachable_end(samples, b_end, k));
        };
        lo[k] = a;
        hi[k] = b;
    }
    check_start(samples, b_start, lo[0], hi[0])?;
    let mut b = vec![0.0; n + 1];
    let mut m = vec![0.0; n];
    b[0] = b_start.clamp(lo[0], hi[0]);
    let mut fixed = Vec::new();
    for k in 0..n {
        samples.bernstein_rows(k, &mut rows3);
        // b_k fixed: rows in (m_k, b_{k+1}), and m_k eliminated from them.
        fixed.clear();
        fixed.extend(rows3.iter().map(|r| Row3 { x: 0.0, m: r.m, y: r.y, h: r.h - r.x * b[k] }));
        eliminate_m(&fixed, &mut rows2);
        let top = rows2.iter().filter(|r| r.l > 0.0).fold(hi[k + 1], |y, r| y.min(r.h / r.l));
        let y = if k + 1 == n { b_end } else { top.clamp(lo[k + 1], hi[k + 1]) };
        b[k + 1] = y;
        let (mut m_lo, mut m_hi) = (0.0f64, f64::INFINITY);
        for r in &fixed {
            let rhs = r.h - r.y * y;
            if r.m > 0.0 {
                m_hi = m_hi.min(rhs / r.m);
            } else if r.m < 0.0 {
                m_lo = m_lo.max(rhs / r.m);
            }
        }
        m[k] = if m_hi.is_finite() { m_hi.max(m_lo) } else { m_lo };
    }
    Ok((b, m))
}

#[cfg(test)]
mod tests {
    use super::StageBounds;

    thread_local! {
        /// How often the Newton walk fell back to the all-pairs projection.
        pub(super) static FALLBACKS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
    }

    /// The Newton projection against the all-pairs one on random stages (including parallel
    /// bounds, an infinite or a huge speed bound, rows with huge intercepts — a row whose `u`
    /// coefficient nearly vanishes — and empty sets).
    #[test]
    fn newton_projection_equals_the_pairwise_one() {
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (mut feasible, mut empty) = (0, 0);
        for case in 0..20_000 {
            let mut st = StageBounds {
                x_lo: 0.0,
                x_hi: if case % 3 == 0 { f64::INFINITY } else { 10.0 * rnd().abs() },
                ..StageBounds::default()
            };
            let rows = 1 + case % 13;
            for r in 0..rows {
                let slope = if r % 5 == 4 { 0.0 } else { 3.0 * rnd() };
                st.lower.push((-5.0 * rnd().abs() + rnd(), slope));
                st.upper.push((5.0 * rnd().abs() + rnd(), if r % 7 == 6 { slope } else { 3.0 * rnd() }));
            }
            if case % 4 == 1 {
                // Rows with a vanishing u coefficient: huge intercepts, a huge speed bound.
                st.x_hi = 1e55;
                st.lower.push((-1e21 * (1.0 + rnd().abs()), 4.0 * rnd().abs()));
                st.upper.push((1e21 * (1.0 + rnd().abs()), 0.0));
                st.upper.push((50.0 * rnd().abs(), -1000.0));
            }
            let (newton, pairs) = (st.x_interval(), st.x_interval_pairs());
            match (newton, pairs) {
                (Some((a, b)), Some((c, d))) => {
                    let close = |x: f64, y: f64| x == y || (x - y).abs() <= 1e-9 * x.abs().max(1.0);
                    assert!(close(a, c) && close(b, d), "case {case}: Newton {newton:?} vs pairs {pairs:?}");
                    feasible += 1;
                }
                (None, None) => empty += 1,
                _ => panic!("case {case}: Newton {newton:?} vs pairs {pairs:?}"),
            }
        }
        assert!(feasible > 2000 && empty > 2000, "both outcomes exercised: {feasible} / {empty}");
        let fallbacks = FALLBACKS.with(std::cell::Cell::get);
        assert!(fallbacks * 100 < 20_000, "the Newton walk settles by itself: {fallbacks} fallbacks");
    }
}
