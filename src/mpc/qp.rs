//! The MPC's quadratic program on OSQP 0.6.3: sparse, banded, normalised.
//!
//! Variables per stage `k = 0 … K−1`, interleaved so the KKT matrix is banded:
//! `x_k = (û_k, ŝ_k, p̂_{k+1}, v̂_{k+1})` — the input `u = U û` (`U` the plan's acceleration
//! scale), the stage's torque slack in fractions of the limits, and the next path state in the
//! stage's natural units, `σ − σ_0 = h² U p̂`, `σ̇ = h U v̂`. The double integrator then reads
//! `p̂⁺ = p̂ + v̂ + û/2`, `v̂⁺ = v̂ + û` — every coefficient is O(1), which is what OSQP's ADMM
//! needs. With the torque linearised, `τ_k ≈ τ̄_k + β1_k (u_k − ū_k) + g^σ_k (σ_k − σ̄_k) +
//! g^σ̇_k (σ̇_k − σ̄̇_k)`:
//!
//! ```text
//! min  Σ_k w_v (v̂_{k+1} − v̂ref_{k+1})² + w_u û_k² + w_Δ (û_k − û_{k−1})² + ρ ŝ_k + ρ₂ ŝ_k²
//! s.t. dynamics (equalities; p̂_0 = 0, v̂_0 measured)
//!      τ_lo,k/τ_max − ŝ_k ≤ τ_k/τ_max ≤ τ_hi,k/τ_max + ŝ_k,   ŝ_k ≥ 0
//!      v̂_{k+1} ≥ 0,   p̂_{k+1} ≤ p̂_f,   σ̇_{k+1} ≤ cap(σ_{k+1}) (linearised)   (k = 0 … K−1)
//! ```
//!
//! The slack is an exact (ℓ1) penalty: with ρ above the torque rows' multipliers the soft
//! constraints hold whenever they can. `P` and the dynamics rows are constant; every cycle only
//! the torque rows and the bounds change ([`Qp::update`] writes them through the pattern fixed
//! in [`Qp::new`]); OSQP keeps its symbolic factorisation and warm-starts. No allocation after
//! set-up: the matrices are borrowed into [`CscMatrix`] views of our own buffers.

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
    /// Per stage `k`: the reference speed of state `k + 1` \[m/s\].
    pub v_ref: Vec<f64>,
    /// Per stage `k`: the speed cap of state `k + 1` as a function of its position,
    /// linearised: `σ̇ ≤ cap + cap_slope (σ − cap_at)` \[m/s\] (the scaled plan curve and the
    /// maximum-velocity curve, see the controller).
    pub cap: Vec<f64>,
    /// Slope of the cap \[1/s\].
    pub cap_slope: Vec<f64>,
    /// Where the cap is linearised \[m\].
    pub cap_at: Vec<f64>,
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
            cap: vec![f64::INFINITY; k],
            cap_slope: z(k),
            cap_at: z(k),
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

/// Rows per stage: 2 dynamics, `2n` torque rows, slack ≥ 0, σ̇ ≥ 0, position bound, speed cap.
fn rows_per_stage(n: usize) -> usize {
    2 * n + 6
}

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

/// Writes the constraint matrix entries (in a fixed order).
fn constraint_entries(d: &QpData, kk: usize, n: usize, sink: &mut dyn Sink) {
    let (h, us) = (d.h, d.u_scale);
    let (ps, vs) = (h * h * us, h * us);
    let r = rows_per_stage(n);
    for k in 0..kk {
        let row = k * r;
        // p̂_{k+1} − p̂_k − v̂_k − û_k/2 = 0,  v̂_{k+1} − v̂_k − û_k = 0.
        sink.put(row, col_p(k), 1.0);
        sink.put(row, col_u(k), -0.5);
        sink.put(row + 1, col_v(k), 1.0);
        sink.put(row + 1, col_u(k), -1.0);
        if k > 0 {
            sink.put(row, col_p(k - 1), -1.0);
            sink.put(row, col_v(k - 1), -1.0);
            sink.put(row + 1, col_v(k - 1), -1.0);
        }
        for i in 0..n {
            let jj = k * n + i;
            let t = 1.0 / d.tau_max[i];
            for (side, sgn) in [(0, -1.0), (1, 1.0)] {
                let rr = row + 2 + 2 * i + side;
                sink.put(rr, col_u(k), d.beta1[jj] * us * t);
                sink.put(rr, col_s(k), sgn);
                if k > 0 {
                    sink.put(rr, col_p(k - 1), d.d_sigma[jj] * ps * t);
                    sink.put(rr, col_v(k - 1), d.d_speed[jj] * vs * t);
                }
            }
        }
        sink.put(row + 2 + 2 * n, col_s(k), 1.0);
        sink.put(row + 3 + 2 * n, col_v(k), 1.0);
        sink.put(row + 4 + 2 * n, col_p(k), 1.0);
        // Speed cap: v̂ − (cap' h) p̂ ≤ …  (σ̇ = hU v̂, σ = σ_0 + h²U p̂).
        sink.put(row + 5 + 2 * n, col_p(k), -d.cap_slope[k] * h);
        sink.put(row + 5 + 2 * n, col_v(k), 1.0);
    }
}

/// Writes the upper triangle of `P` (in a fixed order) and the linear cost `q`.
fn cost_entries(d: &QpData, w: &Weights, kk: usize, sink: &mut dyn Sink, q: &mut [f64]) {
    let vs = d.h * d.u_scale;
    q.fill(0.0);
    for k in 0..kk {
        let (u, s, v) = (col_u(k), col_s(k), col_v(k));
        let rate = if k + 1 < kk { 2.0 } else { 1.0 };
        if k > 0 {
            sink.put(col_u(k - 1), u, -2.0 * w.rate);
        }
        sink.put(u, u, 2.0 * w.input + 2.0 * w.rate * rate);
        sink.put(s, s, 2.0 * w.slack_quadratic);
        sink.put(col_p(k), col_p(k), 1e-9);
        sink.put(v, v, 2.0 * w.speed);
        q[s] = w.slack;
        q[v] = -2.0 * w.speed * d.v_ref[k] / vs;
    }
    q[col_u(0)] += -2.0 * w.rate * d.u_prev / d.u_scale;
}

fn bounds_entries(d: &QpData, kk: usize, n: usize, l: &mut [f64], u: &mut [f64]) {
    let (h, us, r) = (d.h, d.u_scale, rows_per_stage(n));
    let (ps, vs) = (h * h * us, h * us);
    let v0 = d.sigma_d0 / vs;
    for k in 0..kk {
        let row = k * r;
        let (b0, b1) = if k == 0 { (v0, v0) } else { (0.0, 0.0) };
        l[row] = b0;
        u[row] = b0;
        l[row + 1] = b1;
        u[row + 1] = b1;
        for i in 0..n {
            let j = k * n + i;
            let t = 1.0 / d.tau_max[i];
            // τ = (row · x) τ_max + rest, with σ = σ_0 + h²U p̂ and σ̇ = hU v̂ in the rows.
            let rest = if k == 0 { d.offset[j] } else { d.offset[j] + d.d_sigma[j] * d.sigma0 };
            l[row + 2 + 2 * i] = -INF;
            u[row + 2 + 2 * i] = (d.tau_hi[j] - rest) * t;
            l[row + 3 + 2 * i] = (d.tau_lo[j] - rest) * t;
            u[row + 3 + 2 * i] = INF;
        }
        l[row + 2 + 2 * n] = 0.0;
        u[row + 2 + 2 * n] = INF;
        // 0 ≤ σ̇_{k+1} ≤ the reference speed (the MPC only ever slows the nominal down).
        l[row + 3 + 2 * n] = 0.0;
        u[row + 3 + 2 * n] = INF;
        l[row + 4 + 2 * n] = -INF;
        let kn = (k + 1) as f64;
        // The path end, where the horizon can reach it (a far bound only slows ADMM down).
        let reach = d.sigma_d0 * h * kn + 0.5 * (h * kn).powi(2) * 4.0 * us;
        u[row + 4 + 2 * n] = if d.sigma_f - d.sigma0 > reach { INF } else { ((d.sigma_f - d.sigma0) / ps).max(0.0) };
        // cap + cap' (σ_0 − cap_at) is the cap at p̂ = 0.
        l[row + 5 + 2 * n] = -INF;
        let c0 = d.cap[k] + d.cap_slope[k] * (d.sigma0 - d.cap_at[k]);
        u[row + 5 + 2 * n] = if c0.is_finite() { c0 / vs } else { INF };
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
    n: usize,
    weights: Weights,
    p: Pattern,
    a: Pattern,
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
        f.debug_struct("Qp").field("stages", &self.k).field("joints", &self.n).finish_non_exhaustive()
    }
}

impl Qp {
    /// Sets up the pattern for `k` stages and `n` joints with `data` as the first values.
    ///
    /// # Errors
    /// OSQP's set-up error, as text.
    pub fn new(k: usize, n: usize, data: &QpData, weights: Weights, settings: &QpSettings) -> Result<Self, String> {
        let nv = 4 * k;
        let m = k * rows_per_stage(n);
        let mut pos = Positions(Vec::new());
        constraint_entries(data, k, n, &mut pos);
        let mut a = Pattern::new(m, nv, &pos.0);
        let mut posp = Positions(Vec::new());
        let mut q = vec![0.0; nv];
        cost_entries(data, &weights, k, &mut posp, &mut q);
        let mut p = Pattern::new(nv, nv, &posp.0);
        let (mut l, mut u) = (vec![0.0; m], vec![0.0; m]);
        bounds_entries(data, k, n, &mut l, &mut u);
        constraint_entries(data, k, n, &mut Values { perm: &a.perm, data: &mut a.data, t: 0 });
        cost_entries(data, &weights, k, &mut Values { perm: &p.perm, data: &mut p.data, t: 0 }, &mut q);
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

    /// Writes new values (same pattern) into OSQP. Allocation-free.
    ///
    /// # Errors
    /// [`QpFailure::Invalid`] when a value is not finite or a bound pair is crossed (OSQP is
    /// then left untouched).
    pub fn update(&mut self, data: &QpData) -> Result<(), QpFailure> {
        let (k, n) = (self.k, self.n);
        constraint_entries(data, k, n, &mut Values { perm: &self.a.perm, data: &mut self.a.data, t: 0 });
        cost_entries(
            data,
            &self.weights,
            k,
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
        // P is constant (its values never change); only A's torque rows do.
        self.problem.update_A(self.a.csc());
        self.problem.update_lin_cost(&self.q);
        self.problem.update_bounds(&self.l, &self.u);
        Ok(())
    }

    /// Warm start from inputs `u` \[m/s²\]: zero slack, the states they give; with
    /// `reset_duals` the duals start at zero (a new cycle: the previous cycle's multipliers
    /// belong to another problem, and large stale ones loosen OSQP's relative tolerance).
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

    /// Slack of stage `k` in the solution (fraction of the torque limits).
    pub fn slack(&self, k: usize) -> f64 {
        self.x[col_s(k)]
    }

    /// σ_{k+1} and σ̇_{k+1} of the solution.
    pub fn state(&self, k: usize) -> (f64, f64) {
        let (h, us) = (self.h, self.u_scale);
        (self.sigma0 + self.x[col_p(k)] * h * h * us, self.x[col_v(k)] * h * us)
    }

    /// The current QP data as JSON (`P` upper triangle and `A` in CSC, `q`, `l`, `u`) — to
    /// reproduce a solver problem outside pathvel.
    pub fn to_json(&self) -> serde_json::Value {
        let csc = |m: &Pattern| serde_json::json!({ "rows": m.rows, "cols": m.cols, "indptr": m.indptr, "indices": m.indices, "data": m.data });
        let clip = |v: &[f64]| v.iter().map(|x| x.clamp(-INF, INF)).collect::<Vec<_>>();
        serde_json::json!({ "P": csc(&self.p), "A": csc(&self.a), "q": self.q, "l": clip(&self.l), "u": clip(&self.u) })
    }

    /// Row values `A x` of the last solution, with the bounds `(l, u)` (diagnostics).
    pub fn rows(&self) -> Vec<(f64, f64, f64)> {
        let mut ax = vec![0.0; self.l.len()];
        for c in 0..self.a.cols {
            for t in self.a.indptr[c]..self.a.indptr[c + 1] {
                ax[self.a.indices[t]] += self.a.data[t] * self.x[c];
            }
        }
        (0..ax.len()).map(|r| (self.l[r], ax[r], self.u[r])).collect()
    }

    /// Largest |dual| of the torque rows of stage `k` (> 0: a torque limit is active).
    pub fn torque_dual(&self, k: usize) -> f64 {
        let row = k * rows_per_stage(self.n) + 2;
        self.y[row..row + 2 * self.n].iter().fold(0.0, |m, v| m.max(v.abs()))
    }
}
