//! The MPC's quadratic program on OSQP 0.6.3: sparse, banded, normalised, constant matrices.
//!
//! Variables per stage `k = 0 … K−1`, interleaved so the KKT matrix is banded:
//! `x_k = (û_k, ŝ_k, p̂_{k+1}, v̂_{k+1})` — the input `u = U û` (`U` the plan's acceleration
//! scale), the stage's slack, and the next path state in the stage's natural units,
//! `σ − σ_0 = h² U p̂`, `σ̇ = h U v̂`. The double integrator reads `p̂⁺ = p̂ + v̂ + û/2`,
//! `v̂⁺ = v̂ + û`: every coefficient is O(1), which is what OSQP's ADMM needs.
//!
//! Each predicted stage bounds its input by the torque limits at the predicted state — Jia et al.
//! eq. (15), `σ̈_min(β1,k, β2,k) ≤ σ̈_k ≤ σ̈_max(β1,k, β2,k)` — softened by the slack:
//!
//! ```text
//! min  Σ_k w_v (v̂_{k+1} − v̂ref_{k+1})² + w_u û_k² + w_Δ (û_k − û_{k−1})² + ρ c_k ŝ_k + ρ₂ ŝ_k²
//! s.t. dynamics (equalities; p̂_0 = 0, v̂_0 measured)
//!      lo_k − ŝ_k ≤ û_k ≤ hi_k + ŝ_k,   ŝ_k ≥ 0
//!      0 ≤ v̂_{k+1} ≤ cap_{k+1},   p̂_{k+1} ≤ p̂_f                         (k = 0 … K−1)
//! ```
//!
//! `c_k = max_i |β1_{k,i}| U / τ_max,i` converts a slack in σ̈ into the largest torque
//! violation it causes (fractions of the limits), so ρ is an exact (ℓ1) penalty on torque.
//! The matrices never change: every cycle only `q`, `l`, `u` do ([`Qp::update`]), OSQP keeps
//! its factorisation (refactoring only when it adapts rho) and warm-starts. No allocation
//! after set-up.

use osqp::{CscMatrix, Problem, Settings, Status};
use std::borrow::Cow;

/// Linearisation data of one QP (`K` stages), filled by the controller.
#[derive(Debug, Clone)]
pub struct QpData {
    /// Stage length \[s\].
    pub h: f64,
    /// Measured σ_0 \[m\].
    pub sigma0: f64,
    /// Measured σ̇_0 \[m/s\].
    pub sigma_d0: f64,
    /// Previous applied input `u_{−1}` \[m/s²\].
    pub u_prev: f64,
    /// Path end σ_f \[m\].
    pub sigma_f: f64,
    /// Input scale `U` \[m/s²\].
    pub u_scale: f64,
    /// Per stage: the lower σ̈ bound at the predicted state \[m/s²\] (−∞: none).
    pub lo: Vec<f64>,
    /// Per stage: the upper σ̈ bound \[m/s²\] (+∞: none).
    pub hi: Vec<f64>,
    /// Per stage: torque violation (fraction of the limit) per m/s² of slack.
    pub slack_scale: Vec<f64>,
    /// Per stage `k`: the reference speed of state `k + 1` \[m/s\].
    pub v_ref: Vec<f64>,
    /// Per stage `k`: the speed cap of state `k + 1` \[m/s\] (the plan's curve at the predicted
    /// position and the maximum-velocity curve, see the controller).
    pub cap: Vec<f64>,
}

impl QpData {
    /// Neutral values for `k` stages.
    pub fn new(k: usize) -> Self {
        Self {
            h: 0.01,
            sigma0: 0.0,
            sigma_d0: 0.0,
            u_prev: 0.0,
            sigma_f: 1.0,
            u_scale: 1.0,
            lo: vec![f64::NEG_INFINITY; k],
            hi: vec![f64::INFINITY; k],
            slack_scale: vec![1.0; k],
            v_ref: vec![0.0; k],
            cap: vec![f64::INFINITY; k],
        }
    }
}

/// QP weights (dimensionless: on the normalised variables).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// Speed tracking `w_v`.
    pub speed: f64,
    /// Input `w_u`.
    pub input: f64,
    /// Input rate `w_Δ`.
    pub rate: f64,
    /// Exact penalty ρ per unit of torque violation (fraction of the limit).
    pub slack: f64,
    /// Quadratic slack weight ρ₂ (on `ŝ`, keeps the slack's curvature positive).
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

/// A sparse matrix in CSC built from triplets (set-up only).
#[derive(Debug, Clone)]
struct Csc {
    rows: usize,
    cols: usize,
    indptr: Vec<usize>,
    indices: Vec<usize>,
    data: Vec<f64>,
}

impl Csc {
    fn new(rows: usize, cols: usize, trip: &[(usize, usize, f64)]) -> Self {
        let mut order: Vec<usize> = (0..trip.len()).collect();
        order.sort_by_key(|&t| (trip[t].1, trip[t].0));
        let mut indptr = vec![0; cols + 1];
        let (mut indices, mut data) = (Vec::with_capacity(trip.len()), Vec::with_capacity(trip.len()));
        for &t in &order {
            indices.push(trip[t].0);
            data.push(trip[t].2);
            indptr[trip[t].1 + 1] += 1;
        }
        for c in 0..cols {
            indptr[c + 1] += indptr[c];
        }
        Self { rows, cols, indptr, indices, data }
    }

    fn view(&self) -> CscMatrix<'_> {
        CscMatrix {
            nrows: self.rows,
            ncols: self.cols,
            indptr: Cow::Borrowed(&self.indptr),
            indices: Cow::Borrowed(&self.indices),
            data: Cow::Borrowed(&self.data),
        }
    }
}

/// Rows per stage: 2 dynamics, σ̈ lower and upper bound, slack ≥ 0, speed box, path end.
const ROWS: usize = 7;

fn col_u(k: usize) -> usize {
    4 * k
}
fn col_s(k: usize) -> usize {
    4 * k + 1
}
fn col_p(k: usize) -> usize {
    4 * k + 2
}
fn col_v(k: usize) -> usize {
    4 * k + 3
}

/// The constraint matrix (constant).
fn constraint_matrix(kk: usize) -> Csc {
    let mut t = Vec::new();
    for k in 0..kk {
        let row = k * ROWS;
        // p̂_{k+1} − p̂_k − v̂_k − û_k/2 = 0,  v̂_{k+1} − v̂_k − û_k = 0.
        t.push((row, col_p(k), 1.0));
        t.push((row, col_u(k), -0.5));
        t.push((row + 1, col_v(k), 1.0));
        t.push((row + 1, col_u(k), -1.0));
        if k > 0 {
            t.push((row, col_p(k - 1), -1.0));
            t.push((row, col_v(k - 1), -1.0));
            t.push((row + 1, col_v(k - 1), -1.0));
        }
        // û + ŝ ≥ lo, û − ŝ ≤ hi, ŝ ≥ 0.
        t.push((row + 2, col_u(k), 1.0));
        t.push((row + 2, col_s(k), 1.0));
        t.push((row + 3, col_u(k), 1.0));
        t.push((row + 3, col_s(k), -1.0));
        t.push((row + 4, col_s(k), 1.0));
        t.push((row + 5, col_v(k), 1.0));
        t.push((row + 6, col_p(k), 1.0));
    }
    Csc::new(kk * ROWS, 4 * kk, &t)
}

/// The upper triangle of `P` (constant).
fn cost_matrix(w: &Weights, kk: usize) -> Csc {
    let mut t = Vec::new();
    for k in 0..kk {
        let rate = if k + 1 < kk { 2.0 } else { 1.0 };
        if k > 0 {
            t.push((col_u(k - 1), col_u(k), -2.0 * w.rate));
        }
        t.push((col_u(k), col_u(k), 2.0 * w.input + 2.0 * w.rate * rate));
        t.push((col_s(k), col_s(k), 2.0 * w.slack_quadratic));
        t.push((col_p(k), col_p(k), 1e-9));
        t.push((col_v(k), col_v(k), 2.0 * w.speed));
    }
    Csc::new(4 * kk, 4 * kk, &t)
}

/// The linear cost.
fn linear_cost(d: &QpData, w: &Weights, kk: usize, q: &mut [f64]) {
    let vs = d.h * d.u_scale;
    q.fill(0.0);
    for k in 0..kk {
        q[col_s(k)] = w.slack;
        q[col_v(k)] = -2.0 * w.speed * d.v_ref[k] / vs;
    }
    q[col_u(0)] += -2.0 * w.rate * d.u_prev / d.u_scale;
}

fn bound(x: f64) -> f64 {
    x.clamp(-INF, INF)
}

/// The row bounds.
fn bounds(d: &QpData, kk: usize, l: &mut [f64], u: &mut [f64]) {
    let (h, us) = (d.h, d.u_scale);
    let (ps, vs) = (h * h * us, h * us);
    let v0 = d.sigma_d0 / vs;
    for k in 0..kk {
        let row = k * ROWS;
        let b = if k == 0 { v0 } else { 0.0 };
        l[row] = b;
        u[row] = b;
        l[row + 1] = b;
        u[row + 1] = b;
        l[row + 2] = bound(d.lo[k] / us);
        u[row + 2] = INF;
        l[row + 3] = -INF;
        u[row + 3] = bound(d.hi[k] / us);
        l[row + 4] = 0.0;
        u[row + 4] = INF;
        // 0 ≤ σ̇_{k+1} ≤ the speed cap.
        l[row + 5] = 0.0;
        u[row + 5] = bound((d.cap[k] / vs).max(0.0) + 1e-9);
        // The path end, where the horizon can reach it (a far bound only slows ADMM down).
        let kn = (k + 1) as f64;
        let reach = d.sigma_d0 * h * kn + 2.0 * (h * kn).powi(2) * us;
        l[row + 6] = -INF;
        u[row + 6] = if d.sigma_f - d.sigma0 > reach { INF } else { ((d.sigma_f - d.sigma0) / ps).max(0.0) };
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
    /// OSQP's Ruiz scaling iterations (0: off; the QP is normalised by construction).
    pub scaling: u32,
    /// Initial ADMM step rho.
    pub rho: f64,
    /// Largest primal residual (normalised units) of an iterate that ran out of iterations
    /// and is still used (0: never).
    pub accept_residual: f64,
}

/// The QP of one MPC cycle.
pub struct Qp {
    k: usize,
    weights: Weights,
    p: Csc,
    a: Csc,
    q: Vec<f64>,
    l: Vec<f64>,
    u: Vec<f64>,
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
    /// The last solve ran out of iterations but its iterate was primal feasible to
    /// [`QpSettings::accept_residual`] and was used.
    pub approximate: bool,
    accept_residual: f64,
}

impl std::fmt::Debug for Qp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Qp").field("stages", &self.k).finish_non_exhaustive()
    }
}

impl Qp {
    /// Sets up the QP for `k` stages with `data` as the first values.
    ///
    /// # Errors
    /// OSQP's set-up error, as text.
    pub fn new(k: usize, data: &QpData, weights: Weights, settings: &QpSettings) -> Result<Self, String> {
        let nv = 4 * k;
        let m = k * ROWS;
        let a = constraint_matrix(k);
        let p = cost_matrix(&weights, k);
        let mut q = vec![0.0; nv];
        linear_cost(data, &weights, k, &mut q);
        let (mut l, mut u) = (vec![0.0; m], vec![0.0; m]);
        bounds(data, k, &mut l, &mut u);
        let s = Settings::default()
            .verbose(false)
            .polish(false)
            .warm_start(true)
            .eps_abs(settings.eps_abs)
            .eps_rel(settings.eps_rel)
            .max_iter(settings.max_iter)
            .scaling(if settings.scaling > 0 { Some(settings.scaling) } else { None })
            .rho(settings.rho)
            .adaptive_rho_interval(Some(settings.rho_interval))
            .check_termination(Some(settings.check_termination))
            .eps_prim_inf(1e-7)
            .eps_dual_inf(1e-7);
        let problem = Problem::new(p.view(), &q, a.view(), &l, &u, &s).map_err(|e| format!("OSQP set-up: {e:?}"))?;
        Ok(Self {
            k,
            weights,
            p,
            a,
            q,
            l,
            u,
            x0: vec![0.0; nv],
            x: vec![0.0; nv],
            y: vec![0.0; m],
            problem,
            iterations: 0,
            approximate: false,
            accept_residual: settings.accept_residual,
            h: data.h,
            u_scale: data.u_scale,
            sigma0: data.sigma0,
            sigma_d0: data.sigma_d0,
        })
    }

    /// Number of variables.
    pub fn variables(&self) -> usize {
        4 * self.k
    }

    /// Writes the cycle's data (linear cost and bounds) into OSQP. Allocation-free.
    ///
    /// # Errors
    /// [`QpFailure::Invalid`] when a value is not finite or a bound pair is crossed (OSQP is
    /// then left untouched).
    pub fn update(&mut self, data: &QpData) -> Result<(), QpFailure> {
        linear_cost(data, &self.weights, self.k, &mut self.q);
        bounds(data, self.k, &mut self.l, &mut self.u);
        let finite = self.q.iter().all(|x| x.is_finite());
        if !finite || self.l.iter().zip(&self.u).any(|(l, u)| !(l <= u)) {
            return Err(QpFailure::Invalid);
        }
        self.h = data.h;
        self.u_scale = data.u_scale;
        self.sigma0 = data.sigma0;
        self.sigma_d0 = data.sigma_d0;
        self.problem.update_lin_cost(&self.q);
        self.problem.update_bounds(&self.l, &self.u);
        Ok(())
    }

    /// Warm start from inputs `u` \[m/s²\]: zero slack, the states they give; the duals stay
    /// those of the last solve unless `reset_duals` (then zero: when the problem changed
    /// abruptly, stale multipliers — large with the exact penalty — loosen OSQP's relative
    /// tolerance enough to stop at the warm start).
    pub fn warm_start(&mut self, u: &[f64], reset_duals: bool) {
        let (mut p, mut v) = (0.0, self.sigma_d0 / (self.h * self.u_scale));
        for k in 0..self.k {
            let uh = u[k] / self.u_scale;
            p += v + 0.5 * uh;
            v += uh;
            self.x0[col_u(k)] = uh;
            self.x0[col_s(k)] = 0.0;
            self.x0[col_p(k)] = p;
            self.x0[col_v(k)] = v;
        }
        if reset_duals {
            self.y.fill(0.0);
            self.problem.warm_start(&self.x0, &self.y);
        } else {
            self.problem.warm_start_x(&self.x0);
        }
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
        self.approximate = false;
        let status = self.problem.solve();
        self.iterations = status.iter();
        let sol = match status {
            Status::Solved(s) => s,
            // ADMM out of iterations: usable when its iterate is primal feasible to the MPC's
            // tolerance (the applied input is projected onto the exact bounds anyway).
            Status::MaxIterationsReached(s) | Status::SolvedInaccurate(s) if s.pri_res() <= self.accept_residual => {
                self.approximate = true;
                s
            }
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
        self.x[col_u(k)] * self.u_scale
    }

    /// Slack of stage `k` in the solution \[m/s²\].
    pub fn slack(&self, k: usize) -> f64 {
        self.x[col_s(k)] * self.u_scale
    }

    /// σ_{k+1} and σ̇_{k+1} of the solution.
    pub fn state(&self, k: usize) -> (f64, f64) {
        let (h, us) = (self.h, self.u_scale);
        (self.sigma0 + self.x[col_p(k)] * h * h * us, self.x[col_v(k)] * h * us)
    }

    /// |dual| of stage `k`'s σ̈ bounds (> 0: a torque limit is active).
    pub fn bound_dual(&self, k: usize) -> f64 {
        let row = k * ROWS + 2;
        self.y[row].abs().max(self.y[row + 1].abs())
    }

    /// The current QP data as JSON (`P` upper triangle and `A` in CSC, `q`, `l`, `u`) — to
    /// reproduce a solver problem outside pathvel.
    pub fn to_json(&self) -> serde_json::Value {
        let csc = |m: &Csc| serde_json::json!({ "rows": m.rows, "cols": m.cols, "indptr": m.indptr, "indices": m.indices, "data": m.data });
        serde_json::json!({ "P": csc(&self.p), "A": csc(&self.a), "q": self.q, "l": self.l, "u": self.u })
    }
}
