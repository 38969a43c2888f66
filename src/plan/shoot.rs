//! Bobrow shooting (Bobrow, Dubowsky, Gibson 1985; Cahill 1995 §5; docs/mathematics.md §4): forward
//! integration with the largest admissible acceleration `β(s, ṡ)`, backward integration
//! from the end with the smallest `α(s, ṡ)`, and switching points on the maximum-velocity
//! curve where the forward curve would cross it.
//!
//! Integration is explicit Euler in `b = ṡ²` on the planning grid (`b_{k+1} = b_k + 2 Δs
//! β_k(b_k)`), with `α`, `β` from the same interval rows as the other planners. A
//! switching point is the first grid node on the maximum-velocity curve from which the
//! largest acceleration stays below the curve (or meets the final deceleration curve);
//! from there the smallest acceleration is integrated backward until it meets the
//! forward curve. Being explicit, the result
//! approaches the reachability solution as the grid is refined; it is a cross-check.

use super::reach::{max_velocity_curve, StageBounds};
use super::samples::PathSamples;
use super::PlanError;

fn accel_range(
    samples: &PathSamples,
    k: usize,
    x: f64,
    st: &mut StageBounds,
    rows: &mut Vec<super::samples::Row>,
) -> (f64, f64) {
    samples.rows(k, rows);
    st.build(rows, f64::INFINITY, None);
    st.u_range(x)
}

/// Shooting solution `b` on the grid.
///
/// # Errors
/// [`PlanError::Infeasible`] where no speed is feasible or no switching point exists.
pub fn solve(samples: &PathSamples, b_start: f64, b_end: f64) -> Result<Vec<f64>, PlanError> {
    let n = samples.intervals();
    let mvc_int = max_velocity_curve(samples);
    if let Some(k) = mvc_int.iter().position(|v| v.is_none()) {
        return Err(PlanError::Infeasible {
            s: 0.5 * (samples.s[k] + samples.s[k + 1]),
            detail: "no path speed keeps every torque within its limits".into(),
        });
    }
    // The end must be reachable at all (the reachability pass names where it is not).
    super::reach::solve(samples, b_start, b_end)?;
    // Node k uses interval k's rows (the last node those of the last interval).
    let mvc: Vec<f64> = (0..=n).map(|k| mvc_int[k.min(n - 1)].unwrap_or(0.0).min(samples.b_max[k])).collect();
    let mut rows = Vec::new();
    let mut st = StageBounds::default();
    let two_ds = |k: usize| 2.0 * samples.ds(k);

    // Final deceleration curve from the end.
    let mut fin = vec![f64::NAN; n + 1];
    fin[n] = b_end.min(mvc[n]);
    for k in (0..n).rev() {
        let (alpha, beta) = accel_range(samples, k, fin[k + 1], &mut st, &mut rows);
        let x = fin[k + 1] - two_ds(k) * alpha;
        if alpha > beta || x > mvc[k] {
            break;
        }
        fin[k] = x.max(0.0);
    }
    if b_start > mvc[0] * (1.0 + 1e-9) {
        return Err(PlanError::Infeasible { s: samples.s[0], detail: "the start speed is above the limits".into() });
    }
    let mut b = vec![f64::NAN; n + 1];
    b[0] = b_start;
    let mut k = 0;
    while k < n {
        if !fin[k].is_nan() && b[k] >= fin[k] {
            b[k..].copy_from_slice(&fin[k..]);
            break;
        }
        let (_, beta) = accel_range(samples, k, b[k], &mut st, &mut rows);
        let next = (b[k] + two_ds(k) * beta).max(0.0);
        if !fin[k + 1].is_nan() && next >= fin[k + 1] {
            b[k + 1..].copy_from_slice(&fin[k + 1..]);
            break;
        }
        if next <= mvc[k + 1] {
            b[k + 1] = next;
            k += 1;
            continue;
        }
        // The forward curve hits the maximum-velocity curve: find a switching point.
        let switch = (k + 1..=n).find(|&j| {
            let x = mvc[j];
            j == n || {
                let (_, beta) = accel_range(samples, j, x, &mut st, &mut rows);
                x + two_ds(j) * beta <= mvc[j + 1] * (1.0 + 1e-9) || (!fin[j + 1].is_nan() && x >= fin[j])
            }
        });
        let Some(j) = switch else {
            return Err(PlanError::Infeasible {
                s: samples.s[k + 1],
                detail: "no switching point on the maximum-velocity curve".into(),
            });
        };
        // Backward from the switching point with the smallest acceleration until it meets
        // the forward curve.
        let mut y = mvc[j];
        b[j] = y;
        let mut i = j;
        while i > 0 {
            let (alpha, _) = accel_range(samples, i - 1, y, &mut st, &mut rows);
            let prev = (y - two_ds(i - 1) * alpha).min(mvc[i - 1]).max(0.0);
            if i - 1 <= k && prev >= b[i - 1] {
                break;
            }
            b[i - 1] = prev;
            y = prev;
            i -= 1;
        }
        k = j;
    }
    b[n] = b_end;
    for (x, m) in b.iter_mut().zip(&mvc) {
        *x = x.min(*m).max(0.0);
    }
    b[0] = b_start;
    b[n] = b_end;
    Ok(b)
}
