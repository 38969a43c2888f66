//! The MPC's quadratic program, condensed, on OSQP 0.6.3.
//!
//! The path states are exact linear functions of the inputs (double integrator, stage `h`):
//! `σ̇_k = σ̇_0 + h Σ_{j<k} u_j`, `σ_k = σ_0 + k h σ̇_0 + Σ_{j<k} h² (k − j − ½) u_j`, so the
//! variables are the inputs and one torque slack per stage, normalised —
//! `û_k = u_k / U` (`U` the plan's acceleration scale), `ŝ_k` in fractions of the limits.
//! With the linearisation `τ_k ≈ τ̄_k + β1_k (u_k − ū_k) + g^σ_k (σ_k − σ̄_k) + g^σ̇_k (σ̇_k − σ̄̇_k)`:
//!
//! ```text
//! min  Σ_k w_v (r_{k+1} / (h U))² + w_u û_k² + w_Δ (û_k − û_{k−1})² + ρ ŝ_k + ρ₂ ŝ_k²
//!      r = σ̇ − v̄ − v' (σ − σ̄)                         (tracking σ̇_nom(σ), linearised)
//! s.t. τ_lo,k/τ_max − ŝ_k ≤ τ_k/τ_max ≤ τ_hi,k/τ_max + ŝ_k,   ŝ_k ≥ 0
//!      0 ≤ σ̇_{k+1} ≤ v̄_{k+1},   σ_{k+1} ≤ σ_f              (k = 0 … K−1)
//! ```
//!
//! The slack is an exact (ℓ1) penalty: with ρ above the torque rows' multipliers the soft
//! constraints hold whenever they can. The condensed form is better conditioned for OSQP's
//! ADMM than the sparse one with the dynamics as equalities, and smaller. Every cycle only the
//! values change ([`Qp::update`] writes them through the pattern fixed in [`Qp::new`]);
//! OSQP keeps its symbolic factorisation and warm-starts. No allocation after set-up: the
//! matrices are borrowed into [`CscMatrix`] views of our own buffers.

use osqp::{CscMatrix, Problem, Settings, Status};
use std::borrow::Cow;

/// Linearisation data of one QP, filled by the controller (`K` stages, `n` joints).
#[derive(Debug, Clone)]
pub struct QpData {
    /// Stage length \[s\].
    pub h: f64,
    /// Measured σ_0, σ̇_0.
    pub sigma0: f64,
    /// Measured σ̇_0.
    pub sigma_d0: f64,
    /// Previous applied input `u_{−1}`.
    pub u_prev: f64,
    /// Path end σ_f.
    pub sigma_f: f64,
    /// Input scale `U` \[m/s²\].
    pub u_scale: f64,
    /// Torque normalisation per joint (the limits) \[N m\].
    pub tau_max: Vec<f64>,
    /// Per stage `k`: `β1_k,i` (`k·n + i`).
    pub beta1: Vec<f64>,
    /// Per stage: `∂τ/∂σ` at the linearisation point.
    pub d_sigma: Vec<f64>,
    /// Per stage: `∂τ/∂σ̇`.
    pub d_speed: Vec<f64>,
    /// Per stage: the constant `τ̄ − β1 ū − g^σ σ̄ − g^σ̇ σ̄̇` of the linearised torque.
    pub offset: Vec<f64>,
    /// Per stage: torque limits for the prediction (tightened by the margin beyond stage 0).
    pub tau_lo: Vec<f64>,
    /// Upper limits.
    pub tau_hi: Vec<f64>,
    /// Per stage `k` (state `k + 1`): the tracked speed `v̄` and its slope `v'` at σ̄.
    pub v_ref: Vec<f64>,
    /// Slope `v'` of the nominal speed.
    pub v_slope: Vec<f64>,
    /// σ̄_{k+1} of the linearisation point.
    pub sigma_bar: Vec<f64>,
}

impl QpData {
    /// Zeros for `k` stages, `n` joints.
    pub fn new(k: usize, n: usize) -> Self {
        let z = |m: usize| vec![0.0; m];
        Self {
            h: 0.0,
            sigma0: 0.0,
            sigma_d0: 0.0,
            u_prev: 0.0,
            sigma_f: 0.0,
            u_scale: 1.0,
            tau_max: vec![1.0; n],
            beta1: z(k * n),
            d_sigma: z(k * n),
            d_speed: z(k * n),
            offset: z(k * n),
            tau_lo: z(k * n),
            tau_hi: z(k * n),
            v_ref: z(k),
            v_slope: z(k),
            sigma_bar: z(k),
        }
    }
}

/// QP weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// Speed tracking `w_v` \[s²/m²\].
    pub speed: f64,
    /// Input `w_u` \[s⁴/m²\].
    pub input: f64,
    /// Input rate `w_Δ` \[s⁴/m²\].
    pub rate: f64,
    /// Exact penalty ρ per unit of normalised slack.
    pub slack: f64,
    /// Quadratic slack weight ρ₂.
    pub slack_quadratic: f64,
}

/// Why a QP gave no usable solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpFailure {
    /// OSQP reported primal or dual infeasibility.
    Infeasible,
    /// Iteration limit reached before the tolerances.
    NotConverged,
    /// The time limit was reached.
    OverBudget,
    /// Non-finite data or solution.
    Invalid,
}

impl QpFailure {
    /// Snake-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Infeasible => "infeasible",
            Self::NotConverged => "not_converged",
            Self::OverBudget => "over_budget",
            Self::Invalid => "invalid",
        }
    }
}

const INF: f64 = 1e30;

/// Sparse matrix in triplet order with a fixed permutation into CSC.
#[derive(Debug, Clone)]
struct Pattern {
    rows: usize,
    cols: usize,
    indptr: Vec<usize>,
    indices: Vec<usize>,
    /// Triplet t goes to CSC slot `perm[t]`.
    perm: Vec<usize>,
    data: Vec<f64>,
}

impl Pattern {
    fn new(rows: usize, cols: usize, trip: &[(usize, usize)]) -> Self {
        let mut order: Vec<usize> = (0..trip.len()).collect();
        order.sort_by_key(|&t| (trip[t].1, trip[t].0));
        let mut perm = vec![0; trip.len()];
        let mut indices = Vec::with_capacity(trip.len());
        let mut indptr = vec![0; cols + 1];
        for (slot, &t) in order.iter().enumerate() {
            perm[t] = slot;
            indices.push(trip[t].0);
            indptr[trip[t].1 + 1] += 1;
        }
        for c in 0..cols {
            indptr[c + 1] += indptr[c];
        }
        Self { rows, cols, indptr, indices, perm, data: vec![0.0; trip.len()] }
    }

    fn csc(&self) -> CscMatrix<'_> {
        CscMatrix {
            nrows: self.rows,
            ncols: self.cols,
            indptr: Cow::Borrowed(&self.indptr),
            indices: Cow::Borrowed(&self.indices),
            data: Cow::Borrowed(&self.data),
        }
    }
}

/// Emits the matrix entries in a fixed order: at set-up the positions, each cycle the values.
trait Sink {
    fn put(&mut self, row: usize, col: usize, val: f64);
}

struct Positions(Vec<(usize, usize)>);
impl Sink for Positions {
    fn put(&mut self, row: usize, col: usize, _val: f64) {
        self.0.push((row, col));
    }
}

struct Values<'a> {
    perm: &'a [usize],
    data: &'a mut [f64],
    t: usize,
}
impl Sink for Values<'_> {
    fn put(&mut self, _row: usize, _col: usize, val: f64) {
        self.data[self.perm[self.t]] = val;
        self.t += 1;
    }
}

/// Rows per stage: `2n` torque rows, slack ≥ 0, σ̇_{k+1} ≥ 0, σ_{k+1} ≤ σ_f.
fn rows_per_stage(n: usize) -> usize {
    2 * n + 3
}

/// `∂σ_k/∂u_j = h² (k − j − ½)` for `j < k`.
fn dpos(h: f64, k: usize, j: usize) -> f64 {
    h * h * (k as f64 - j as f64 - 0.5)
}

/// Writes the constraint matrix entries (in a fixed order): column `j < K` is `û_j`,
/// column `K + k` the slack `ŝ_k`.
fn constraint_entries(d: &QpData, kk: usize, n: usize, sink: &mut dyn Sink) {
    let (h, us) = (d.h, d.u_scale);
    let r = rows_per_stage(n);
    for k in 0..kk {
        let row = k * r;
        for i in 0..n {
            let jj = k * n + i;
            let t = 1.0 / d.tau_max[i];
            for (side, sgn) in [(0, -1.0), (1, 1.0)] {
                let rr = row + 2 * i + side;
                for j in 0..k {
                    let c = d.d_sigma[jj] * dpos(h, k, j) + d.d_speed[jj] * h;
                    sink.put(rr, j, c * us * t);
                }
                sink.put(rr, k, d.beta1[jj] * us * t);
                sink.put(rr, kk + k, sgn);
            }
        }
        sink.put(row + 2 * n, kk + k, 1.0);
        // State k + 1 (rows scaled by 1/(h U) and 1/(h² U)).
        for j in 0..=k {
            sink.put(row + 2 * n + 1, j, 1.0);
        }
        for j in 0..=k {
            sink.put(row + 2 * n + 2, j, dpos(h, k + 1, j) / (h * h));
        }
    }
}

/// Writes the upper triangle of `P` (in a fixed order) and the linear cost `q`; `g` is a
/// `K × K` scratch for the tracking residuals' gradient.
fn cost_entries(d: &QpData, w: &Weights, kk: usize, g: &mut [f64], e: &mut [f64], sink: &mut dyn Sink, q: &mut [f64]) {
    let (h, us) = (d.h, d.u_scale);
    // Residual of state k + 1: r_k = Σ_j G_kj û_j − e_k (normalised by h U).
    for k in 0..kk {
        let (vs, kn) = (d.v_slope[k], k + 1);
        for j in 0..kk {
            g[k * kk + j] = if j <= k { (h - vs * dpos(h, kn, j)) * us / (h * us) } else { 0.0 };
        }
        let free_pos = d.sigma0 + kn as f64 * h * d.sigma_d0;
        e[k] = (d.v_ref[k] - vs * d.sigma_bar[k] + vs * free_pos - d.sigma_d0) / (h * us);
    }
    q.fill(0.0);
    for j in 0..kk {
        for i in 0..=j {
            let mut v = 0.0;
            for k in j..kk {
                v += g[k * kk + i] * g[k * kk + j];
            }
            v *= 2.0 * w.speed;
            if i == j {
                let rate = if j + 1 < kk { 2.0 } else { 1.0 };
                v += 2.0 * w.input + 2.0 * w.rate * rate;
            } else if i + 1 == j {
                v -= 2.0 * w.rate;
            }
            sink.put(i, j, v);
        }
        let mut lin = 0.0;
        for k in j..kk {
            lin += g[k * kk + j] * e[k];
        }
        q[j] = -2.0 * w.speed * lin;
    }
    q[0] += -2.0 * w.rate * d.u_prev / us;
    for k in 0..kk {
        sink.put(kk + k, kk + k, 2.0 * w.slack_quadratic);
        q[kk + k] = w.slack;
    }
}

fn bounds_entries(d: &QpData, kk: usize, n: usize, l: &mut [f64], u: &mut [f64]) {
    let (h, us, r) = (d.h, d.u_scale, rows_per_stage(n));
    for k in 0..kk {
        let row = k * r;
        let (pos0, vel0) = (d.sigma0 + k as f64 * h * d.sigma_d0, d.sigma_d0);
        for i in 0..n {
            let j = k * n + i;
            let t = 1.0 / d.tau_max[i];
            // τ = row·x + rest; upper: τ − s ≤ τ_hi, lower: τ + s ≥ τ_lo.
            let rest = if k == 0 { d.offset[j] } else { d.offset[j] + d.d_sigma[j] * pos0 + d.d_speed[j] * vel0 };
            l[row + 2 * i] = -INF;
            u[row + 2 * i] = (d.tau_hi[j] - rest) * t;
            l[row + 2 * i + 1] = (d.tau_lo[j] - rest) * t;
            u[row + 2 * i + 1] = INF;
        }
        l[row + 2 * n] = 0.0;
        u[row + 2 * n] = INF;
        // 0 ≤ σ̇_{k+1} ≤ the reference speed (the MPC only ever slows the nominal down).
        l[row + 2 * n + 1] = -vel0 / (h * us);
        u[row + 2 * n + 1] = ((d.v_ref[k] - vel0) / (h * us)).max(l[row + 2 * n + 1]) + 1e-9;
        let kn = (k + 1) as f64;
        l[row + 2 * n + 2] = -INF;
        u[row + 2 * n + 2] = ((d.sigma_f - d.sigma0 - kn * h * d.sigma_d0) / (h * h * us)).max(-INF);
    }
}

/// OSQP settings of the MPC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSettings {
    /// Absolute tolerance.
    pub eps_abs: f64,
    /// Relative tolerance.
    pub eps_rel: f64,
    /// Iteration limit per solve.
    pub max_iter: u32,
    /// Iterations between rho adaptations (fixed: deterministic; OSQP's automatic choice
    /// depends on timing).
    pub rho_interval: u32,
    /// Iterations between termination checks.
    pub check_termination: u32,
}

/// The QP of one MPC cycle.
pub struct Qp {
    k: usize,
    n: usize,
    weights: Weights,
    p: Pattern,
    a: Pattern,
    q: Vec<f64>,
    l: Vec<f64>,
    u: Vec<f64>,
    g: Vec<f64>,
    e: Vec<f64>,
    x0: Vec<f64>,
    h: f64,
    u_scale: f64,
    sigma0: f64,
    sigma_d0: f64,
    /// Solution (primal, normalised) of the last successful solve.
    pub x: Vec<f64>,
    /// Duals of the last successful solve.
    pub y: Vec<f64>,
    problem: Problem,
    /// OSQP iterations of the last solve.
    pub iterations: u32,
}

impl std::fmt::Debug for Qp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Qp").field("stages", &self.k).field("joints", &self.n).finish_non_exhaustive()
    }
}

impl Qp {
    /// Sets up the pattern for `k` stages and `n` joints with `data` as the first values.
    ///
    /// # Errors
    /// OSQP's set-up error, as text.
    pub fn new(k: usize, n: usize, data: &QpData, weights: Weights, settings: &QpSettings) -> Result<Self, String> {
        let nv = 2 * k;
        let m = k * rows_per_stage(n);
        let mut g = vec![0.0; k * k];
        let mut e = vec![0.0; k];
        let mut pos = Positions(Vec::new());
        constraint_entries(data, k, n, &mut pos);
        let mut a = Pattern::new(m, nv, &pos.0);
        let mut posp = Positions(Vec::new());
        let mut q = vec![0.0; nv];
        cost_entries(data, &weights, k, &mut g, &mut e, &mut posp, &mut q);
        let mut p = Pattern::new(nv, nv, &posp.0);
        let (mut l, mut u) = (vec![0.0; m], vec![0.0; m]);
        bounds_entries(data, k, n, &mut l, &mut u);
        constraint_entries(data, k, n, &mut Values { perm: &a.perm, data: &mut a.data, t: 0 });
        cost_entries(data, &weights, k, &mut g, &mut e, &mut Values { perm: &p.perm, data: &mut p.data, t: 0 }, &mut q);
        let s = Settings::default()
            .verbose(false)
            .polish(false)
            .warm_start(true)
            .eps_abs(settings.eps_abs)
            .eps_rel(settings.eps_rel)
            .max_iter(settings.max_iter)
            .adaptive_rho_interval(Some(settings.rho_interval))
            .check_termination(Some(settings.check_termination));
        let problem = Problem::new(p.csc(), &q, a.csc(), &l, &u, &s).map_err(|e| format!("OSQP set-up: {e:?}"))?;
        Ok(Self {
            k,
            n,
            weights,
            p,
            a,
            q,
            l,
            u,
            g,
            e,
            x0: vec![0.0; nv],
            x: vec![0.0; nv],
            y: vec![0.0; m],
            problem,
            iterations: 0,
            h: data.h,
            u_scale: data.u_scale,
            sigma0: data.sigma0,
            sigma_d0: data.sigma_d0,
        })
    }

    /// Number of variables.
    pub fn variables(&self) -> usize {
        2 * self.k
    }

    /// Writes new values (same pattern) into OSQP. Allocation-free.
    ///
    /// # Errors
    /// [`QpFailure::Invalid`] when a value is not finite or a bound pair is crossed (OSQP is
    /// then left untouched).
    pub fn update(&mut self, data: &QpData) -> Result<(), QpFailure> {
        let (k, n) = (self.k, self.n);
        constraint_entries(data, k, n, &mut Values { perm: &self.a.perm, data: &mut self.a.data, t: 0 });
        let (g, e) = (&mut self.g, &mut self.e);
        cost_entries(
            data,
            &self.weights,
            k,
            g,
            e,
            &mut Values { perm: &self.p.perm, data: &mut self.p.data, t: 0 },
            &mut self.q,
        );
        bounds_entries(data, k, n, &mut self.l, &mut self.u);
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !(finite(&self.a.data) && finite(&self.p.data) && finite(&self.q))
            || self.l.iter().zip(&self.u).any(|(l, u)| !(l <= u) || l.is_nan() || u.is_nan())
        {
            return Err(QpFailure::Invalid);
        }
        self.h = data.h;
        self.u_scale = data.u_scale;
        self.sigma0 = data.sigma0;
        self.sigma_d0 = data.sigma_d0;
        let (p, a) = (&self.p, &self.a);
        self.problem.update_P_A(p.csc(), a.csc());
        self.problem.update_lin_cost(&self.q);
        self.problem.update_bounds(&self.l, &self.u);
        Ok(())
    }

    /// Primal warm start: inputs `u` \[m/s²\], zero slack.
    pub fn warm_start(&mut self, u: &[f64]) {
        for k in 0..self.k {
            self.x0[k] = u[k] / self.u_scale;
            self.x0[self.k + k] = 0.0;
        }
        self.problem.warm_start_x(&self.x0);
    }

    /// Sets OSQP's time limit (`None`: none).
    pub fn set_time_limit(&mut self, limit: Option<std::time::Duration>) {
        self.problem.update_time_limit(limit);
    }

    /// Solves; on success the solution is in [`Self::x`], [`Self::y`].
    ///
    /// # Errors
    /// [`QpFailure`] naming why no usable solution exists.
    pub fn solve(&mut self) -> Result<(), QpFailure> {
        let status = self.problem.solve();
        self.iterations = status.iter();
        let sol = match status {
            Status::Solved(s) => s,
            Status::MaxIterationsReached(_) | Status::SolvedInaccurate(_) => return Err(QpFailure::NotConverged),
            Status::TimeLimitReached(_) => return Err(QpFailure::OverBudget),
            Status::PrimalInfeasible(_)
            | Status::PrimalInfeasibleInaccurate(_)
            | Status::DualInfeasible(_)
            | Status::DualInfeasibleInaccurate(_) => return Err(QpFailure::Infeasible),
            _ => return Err(QpFailure::Invalid),
        };
        let (x, y) = (sol.x(), sol.y());
        if !x.iter().chain(y.iter()).all(|v| v.is_finite()) {
            return Err(QpFailure::Invalid);
        }
        self.x.copy_from_slice(x);
        self.y.copy_from_slice(y);
        Ok(())
    }

    /// Input of stage `k` in the solution \[m/s²\].
    pub fn input(&self, k: usize) -> f64 {
        self.x[k] * self.u_scale
    }

    /// Slack of stage `k` in the solution (fraction of the torque limits).
    pub fn slack(&self, k: usize) -> f64 {
        self.x[self.k + k]
    }

    /// σ_{k+1} and σ̇_{k+1} of the solution.
    pub fn state(&self, k: usize) -> (f64, f64) {
        let h = self.h;
        let (mut s, mut v) = (self.sigma0 + (k + 1) as f64 * h * self.sigma_d0, self.sigma_d0);
        for j in 0..=k {
            let u = self.input(j);
            s += dpos(h, k + 1, j) * u;
            v += h * u;
        }
        (s, v)
    }

    /// Largest |dual| of the torque rows of stage `k` (> 0: a torque limit is active).
    pub fn torque_dual(&self, k: usize) -> f64 {
        let row = k * rows_per_stage(self.n);
        self.y[row..row + 2 * self.n].iter().fold(0.0, |m, v| m.max(v.abs()))
    }
}
