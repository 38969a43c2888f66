//! Cahill 1995 §4–6.1 offline (docs/mathematics.md §9): the acceleration disturbance of a previous run (eqs. 14–16), the
//! gains that bring its tracking error to the tolerance (eqs. 17–22), the compensation
//! torques and their envelope as functions of s (§4.3), and the worst-case controllable region
//! `C_wc` by backward integration at the sample period, tabulated over s (§6.1).

use crate::control::{acceleration_bounds, Bounds, END_TOLERANCE};
use crate::dynamics::{self, Workspace};
use crate::model::RobotModel;
use crate::plan::{reach, PathSamples};
use nalgebra::DVector;
use serde::Serialize;

/// The acceleration disturbance `q̈_d = M⁻¹ (τ − M q̈ − n)` (eq. 16) of a recorded run: q̇ and
/// q̈ by Euler differences of the measured q (eq. 15, unfiltered as Cahill insists), τ the
/// applied torques, M and n (with friction) the model's. `q[k]`, `tau[k]` per sample.
pub fn acceleration_disturbance(
    model: &RobotModel,
    q: &[DVector<f64>],
    tau: &[DVector<f64>],
    dt: f64,
) -> Vec<DVector<f64>> {
    let n = model.n_dof();
    let mut ws = Workspace::new(model);
    let mut fric = vec![0.0; n];
    let mut out = Vec::with_capacity(q.len());
    let mut qd_prev = DVector::zeros(n);
    for k in 0..q.len() {
        let qd = if k == 0 { DVector::zeros(n) } else { (&q[k] - &q[k - 1]) / dt };
        let qdd = if k == 0 { DVector::zeros(n) } else { (&qd - &qd_prev) / dt };
        dynamics::forward_kinematics(model, &mut ws, q[k].as_slice());
        let m = dynamics::crba_after_fk(model, &mut ws).clone();
        let nb = dynamics::bias_after_fk(model, &mut ws, qd.as_slice()).clone();
        dynamics::friction(model, qd.as_slice(), &mut fric);
        // The second backward difference is centred one sample back: pair it with τ_{k−1}.
        let t = &tau[k.saturating_sub(1)];
        let rhs = t - &m * &qdd - nb - DVector::from_column_slice(&fric);
        let d = m.cholesky().map_or_else(|| DVector::zeros(n), |c| c.solve(&rhs));
        out.push(d);
        qd_prev = qd;
    }
    out
}

/// The bisection's band around ε (relative).
pub const GAIN_BAND: f64 = 0.02;

/// Errors of `ë + kv ė + kp e = q̈_d` with `kv = 2 √kp`, Euler at `dt` from rest (eqs. 19–22).
pub fn error_response(qdd_d: &[f64], kp: f64, dt: f64) -> (Vec<f64>, Vec<f64>) {
    let kv = 2.0 * kp.sqrt();
    let (mut e, mut ed) = (0.0, 0.0);
    let mut es = Vec::with_capacity(qdd_d.len());
    let mut eds = Vec::with_capacity(qdd_d.len());
    for &d in qdd_d {
        es.push(e);
        eds.push(ed);
        let e1 = e + dt * ed;
        let ed1 = ed - dt * (kp * e + kv * ed) + dt * d;
        e = e1;
        ed = ed1;
    }
    (es, eds)
}

/// The gain of one joint: bisection on `kp` (geometric, between 1 and the explicit Euler
/// stability bound `1/dt²`) until `max |e| ∈ [ε (1 − band), ε (1 + band)]` (§4.2; Cahill's
/// band is 10 %, [`GAIN_BAND`] is tighter so the closed loop, which the Euler model only
/// approximates, still lands within 10 %). Returns the gain and the predicted largest error;
/// a disturbance too small for the tolerance at `kp = 1` gives `kp = 1`, one too large at
/// the bound gives the bound.
pub fn select_gain(qdd_d: &[f64], eps: f64, dt: f64, band: f64) -> (f64, f64) {
    let peak = |kp: f64| error_response(qdd_d, kp, dt).0.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    let (mut lo, mut hi) = (1.0f64, 1.0 / (dt * dt));
    let (top, bottom) = (eps * (1.0 + band), eps * (1.0 - band));
    let (p_lo, p_hi) = (peak(lo), peak(hi));
    if p_lo <= top {
        return (lo, p_lo);
    }
    if p_hi > top {
        return (hi, p_hi);
    }
    for _ in 0..100 {
        let mid = (lo * hi).sqrt();
        let p = peak(mid);
        if p > top {
            lo = mid;
        } else if p < bottom {
            hi = mid;
        } else {
            return (mid, p);
        }
    }
    (hi, peak(hi))
}

/// Compensation torques `τ_pd = M(q) (2 √kp ė + kp e)` per sample (§4.3) from the predicted
/// errors `e[i][k]`, `ė[i][k]`.
pub fn compensation_torques(
    model: &RobotModel,
    q: &[DVector<f64>],
    kp: &[f64],
    e: &[Vec<f64>],
    ed: &[Vec<f64>],
) -> Vec<DVector<f64>> {
    let n = model.n_dof();
    let mut ws = Workspace::new(model);
    q.iter()
        .enumerate()
        .map(|(k, qk)| {
            let m = dynamics::crba(model, &mut ws, qk.as_slice());
            let v = DVector::from_fn(n, |i, _| 2.0 * kp[i].sqrt() * ed[i][k] + kp[i] * e[i][k]);
            m * v
        })
        .collect()
}

/// The path samples with torque limits reduced by an envelope and a margin (a fraction of
/// each limit).
///
/// # Errors
/// When the reduced bounds cannot be set on the samples.
pub fn reduced(samples: &PathSamples, tau_max: &[f64], env: &Envelope, margin: f64) -> Result<PathSamples, String> {
    let mut s = samples.clone();
    s.set_torque_bounds(|sm, i| {
        let m = (tau_max[i] * (1.0 - margin) - env.at(sm, i)).max(0.0);
        (-m, m)
    })
    .map_err(|e| e.to_string())?;
    Ok(s)
}

/// The envelope of the compensation torques as a function of s: at sample k, the largest
/// `|τ_pd|` over samples `k − half … k + half` (§4.3, Cahill: 50), per joint.
#[derive(Debug, Clone, Serialize)]
pub struct Envelope {
    /// Path position of each sample (non-decreasing).
    pub s: Vec<f64>,
    /// `env[k][i]` \[N m\].
    pub env: Vec<Vec<f64>>,
}

impl Envelope {
    /// From the samples' path positions and compensation torques.
    pub fn new(s: &[f64], tau_pd: &[DVector<f64>], half: usize) -> Self {
        let k = s.len().min(tau_pd.len());
        let n = tau_pd.first().map_or(0, |v| v.len());
        let env = (0..k)
            .map(|j| {
                let (a, b) = (j.saturating_sub(half), (j + half).min(k - 1));
                (0..n).map(|i| (a..=b).fold(0.0f64, |m, l| m.max(tau_pd[l][i].abs()))).collect()
            })
            .collect();
        Self { s: s[..k].to_vec(), env }
    }

    /// No compensation (the first run).
    pub fn zero(n: usize) -> Self {
        Self { s: vec![0.0], env: vec![vec![0.0; n]] }
    }

    /// Joint `i`'s envelope at `s`: the sample whose position is nearest (beyond the run's
    /// reach: the largest envelope of the run).
    pub fn at(&self, s: f64, i: usize) -> f64 {
        let last = *self.s.last().unwrap_or(&0.0);
        if s > last + 1e-9 && self.s.len() > 1 {
            return self.env.iter().fold(0.0, |m, e| m.max(e[i]));
        }
        let k = self.s.partition_point(|x| *x < s).min(self.s.len() - 1);
        let k = if k > 0 && (s - self.s[k - 1]).abs() < (self.s[k] - s).abs() { k - 1 } else { k };
        self.env[k][i]
    }
}

/// The worst-case controllable region's boundary `ṡ_wc(s)`, tabulated at `Δs`.
#[derive(Debug, Clone, Serialize)]
pub struct Cwc {
    /// Path start.
    pub s0: f64,
    /// Table step \[m\] (Cahill: 0.001).
    pub ds: f64,
    /// `ṡ_wc` at `s0 + k Δs` \[m/s\].
    pub sd: Vec<f64>,
}

/// `s̈_min` at `(s, ṡ)` of interval `k` of the samples (their torque bounds): the
/// instantaneous bounds of [`acceleration_bounds`] with `β1 = m`, `β2 = c ṡ² + g`.
fn min_accel(samples: &PathSamples, k: usize, sd: f64, beta2: &mut [f64]) -> f64 {
    accel_bounds(samples, k, sd, beta2).lo
}

/// The instantaneous bounds at `(s, ṡ)` of interval `k`, `β1 = m`, `β2 = c ṡ² + g`.
fn accel_bounds(samples: &PathSamples, k: usize, sd: f64, beta2: &mut [f64]) -> Bounds {
    let n = samples.n_dof;
    let r = k * n..(k + 1) * n;
    for (i, b) in beta2.iter_mut().enumerate() {
        *b = samples.c[k * n + i] * sd * sd + samples.g[k * n + i];
    }
    acceleration_bounds(&samples.m[r.clone()], beta2, &samples.tau_lo[r.clone()], &samples.tau_hi[r])
}

/// The robust offline trajectory (Cahill §5): Bobrow's forward shooting, Euler at the sample
/// period `dt`, from rest at the start with the largest admissible `s̈` of the samples (their
/// reduced limits), held under the backward curve `cwc`; returns the time to within
/// [`END_TOLERANCE`] of the end \[s\], or `None` when it stalls.
pub fn shoot_duration(samples: &PathSamples, cwc: &Cwc, dt: f64) -> Option<f64> {
    let (s0, sf) = (samples.s[0], *samples.s.last()?);
    let n_int = samples.intervals();
    let mut beta2 = vec![0.0; samples.n_dof];
    let (mut s, mut v, mut t) = (s0, 0.0f64, 0.0);
    let max_steps = (1e3 / dt) as usize;
    for _ in 0..max_steps {
        if sf - s <= END_TOLERANCE {
            return Some(t);
        }
        let k = (((s - s0) / (sf - s0) * n_int as f64).floor().max(0.0) as usize).min(n_int - 1);
        let b = accel_bounds(samples, k, v, &mut beta2);
        let cap = (cwc.at(s + dt * v) - v) / dt;
        let hi = if b.hi.is_finite() { b.hi } else { cap };
        let a = hi.min(cap).max(-v / dt);
        s += dt * v;
        v += dt * a;
        t += dt;
    }
    None
}

impl Cwc {
    /// Backward Euler integration of `s̈ = s̈_min(s, ṡ)` at the sample period `dt` from
    /// `(s_f, 0)` (§6.1), held under the maximum-velocity curve, tabulated at `ds` by the
    /// nearest integration point (Cahill's mapping). Where `ṡ dt` exceeds half a cell the
    /// step is shortened (Cahill: Δs fine enough that the table has no anomalies).
    ///
    /// # Errors
    /// When the path cannot be stopped at its end (the minimum acceleration at rest is
    /// positive) or the integration does not reach the start.
    pub fn new(samples: &PathSamples, dt: f64, ds: f64) -> Result<Self, String> {
        let (s0, sf) = (samples.s[0], *samples.s.last().unwrap_or(&0.0));
        let mvc: Vec<f64> = reach::max_velocity_curve(samples).iter().map(|b| b.map_or(0.0, |b| b.sqrt())).collect();
        let n_int = samples.intervals();
        let interval = |s: f64| (((s - s0) / (sf - s0) * n_int as f64).floor().max(0.0) as usize).min(n_int - 1);
        let cells = ((sf - s0) / ds).ceil() as usize + 1;
        let mut table = vec![f64::NAN; cells];
        let (mut s, mut v) = (sf, 0.0f64);
        let mut beta2 = vec![0.0; samples.n_dof];
        table[cells - 1] = 0.0;
        let max_steps = 200_000_000usize.min((1e3 / dt) as usize);
        for _ in 0..max_steps {
            let k = interval(s);
            if mvc[k] <= 0.0 {
                return Err(format!("C_wc: no speed is admissible at s = {s:.4} (the envelope leaves no torque)"));
            }
            v = v.min(mvc[k]);
            let lo = min_accel(samples, k, v, &mut beta2);
            if !lo.is_finite() {
                return Err(format!("C_wc: no torque bounds the deceleration at s = {s:.4}"));
            }
            if lo >= 0.0 && v <= 1e-9 {
                return Err(format!("C_wc: the robot cannot stop at s = {s:.4} (s̈_min = {lo:.4} ≥ 0)"));
            }
            // The sample period, shortened where a step would cross more than half a table
            // cell: a 5 mm step at speed jumps over a dip of the maximum-velocity curve and
            // restarts above the curve that leaves its minimum.
            let h = dt.min(0.5 * ds / v.max(1e-12));
            let s_prev = s - h * v;
            let v_prev = (v - h * lo).min(mvc[interval(s_prev.max(s0))]);
            let (c_hi, c_lo) = (((s - s0) / ds).floor() as isize, ((s_prev - s0) / ds).ceil() as isize);
            for c in c_lo.max(0)..=c_hi.min(cells as isize - 1) {
                let c = c as usize;
                let sc = s0 + c as f64 * ds;
                // Nearest of the two integration points, never above the maximum-velocity
                // curve at the cell (a fast backward step can jump over a drop of it).
                let val = if (sc - s_prev).abs() < (s - sc).abs() { v_prev } else { v };
                let val = val.min(mvc[interval(sc)]);
                table[c] = if table[c].is_nan() { val } else { table[c].min(val) };
            }
            s = s_prev;
            v = v_prev;
            if s < s0 {
                break;
            }
        }
        if table.iter().any(|x| x.is_nan()) {
            return Err("C_wc: the backward integration did not reach the path start".into());
        }
        Ok(Self { s0, ds, sd: table })
    }

    /// `ṡ_wc(s)`, linear between the table entries (so the approach to the end, where the
    /// boundary falls to 0, converges instead of stalling a cell early); 0 past the end.
    pub fn at(&self, s: f64) -> f64 {
        let x = (s - self.s0) / self.ds;
        if x <= 0.0 {
            return self.sd[0];
        }
        let k = x.floor() as usize;
        if k + 1 >= self.sd.len() {
            return if k < self.sd.len() && x - k as f64 <= 1e-9 { self.sd[k] } else { 0.0 };
        }
        let f = x - k as f64;
        self.sd[k] * (1.0 - f) + self.sd[k + 1] * f
    }
}
