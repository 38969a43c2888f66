//! Time-optimal path tracking as a second-order cone program (Verscheure et al. 2009;
//! docs/mathematics.md §3), solved with Clarabel.
//!
//! Direct transcription with `b_k` on the nodes, `a_k` per interval and the torque at the
//! interval midpoint, `τ_k = m a_k + c (b_k + b_{k+1})/2 + g`. Both `τ_k` and
//! `a_k = (b_{k+1} − b_k)/(2Δs_k)` are eliminated (affine in `b`), which keeps the cone
//! program small. Variables, in this order:
//!
//! ```text
//! b_0..b_N,  c_0..c_N (c_k ≤ √b_k),  d_0..d_{N−1} (d_k ≥ 1/(c_k + c_{k+1})),
//! [e_0..e_{N−1}  (γ1 > 0: e_k ≥ ‖τ_k/τ_max‖² / (c_k + c_{k+1}))],
//! [r_{k,i}, k < N−1  (γ2 > 0: r ≥ |τ_{k+1,i} − τ_{k,i}|)]
//! ```
//!
//! ```text
//! minimise   Σ 2Δs_k d_k  +  γ1 Σ 2Δs_k e_k  +  γ2 Σ r_{k,i}
//! subject to b_0 = ṡ_0²,  b_N = ṡ_N²   (a_k = (b_{k+1} − b_k)/(2Δs_k))
//!            τ_lo,k ≤ τ_k ≤ τ_hi,k  (per interval: path-dependent bounds allowed),   −q̈_max ≤ q' a_k + q'' (b_k + b_{k+1})/2 ≤ q̈_max
//!            b_k ≤ b_max,k  (joint and tool speed; b ≥ 0 follows from the first cone)
//!            ‖(2c_k, b_k − 1)‖ ≤ b_k + 1 (interior k; c = √b fixed at the ends),
//!            ‖(2, d_k − c_k − c_{k+1})‖ ≤ d_k + c_k + c_{k+1}
//!            ‖(2τ_k/τ_max, e_k − c_k − c_{k+1})‖ ≤ e_k + c_k + c_{k+1}
//! ```
//!
//! Presolve: the reachability analysis bounds every feasible `b_k` (the top of its
//! controllable set); the program gets that box, and the torque and acceleration rows that
//! hold everywhere in it are left out — the same feasible set, a fraction of the rows.
//! The outcome is reported as a [`PlanStatus`]: `AlmostSolved` is not `Solved`.

use super::samples::PathSamples;
use super::{PlanError, PlanStatus};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// Weights of the SOCP objective.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Weights {
    /// γ1: thermal energy `∫ Σ (τ_i/τ_max,i)² dt`.
    pub energy: f64,
    /// γ2: torque variation `Σ_i ∫ |τ_i'(s)| ds`.
    pub rate: f64,
}

/// The solved profile.
#[derive(Debug, Clone)]
pub struct SocpSolution {
    /// `b_k` on the nodes.
    pub b: Vec<f64>,
    /// `a_k` per interval.
    pub a: Vec<f64>,
    /// Solver outcome.
    pub status: PlanStatus,
    /// Interior-point iterations.
    pub iterations: u32,
}

struct Builder {
    rows: usize,
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    rhs: Vec<f64>,
}

impl Builder {
    /// A row on `(b_k, b_{k+1})` of interval `k` only if it can bind in the box.
    fn row_in_box(&mut self, k: usize, entries: &[(usize, f64); 2], rhs: f64, boxed: &SpeedBox, two_ds: f64) {
        if boxed.may_bind(k, entries, rhs, two_ds) {
            self.row(entries, rhs);
        }
    }

    fn row(&mut self, entries: &[(usize, f64)], rhs: f64) {
        for &(col, val) in entries {
            if val != 0.0 {
                self.i.push(self.rows);
                self.j.push(col);
                self.v.push(val);
            }
        }
        self.rhs.push(rhs);
        self.rows += 1;
    }
}

/// Solves the SOCP on the sampled path with boundary speeds² `b_start`, `b_end`.
///
/// # Errors
/// [`PlanError::Solver`] if Clarabel rejects the problem data.
pub fn solve(samples: &PathSamples, b_start: f64, b_end: f64, w: Weights) -> Result<SocpSolution, PlanError> {
    // Clarabel's progress on this program is sensitive to the objective's scale (the dual
    // is highly degenerate where torque rows never bind). Try a few scales; the first full
    // solution wins, else the best reduced-accuracy one. The status says which it was.
    let boxed = SpeedBox::new(samples, b_end)?;
    let mut best: Option<SocpSolution> = None;
    for (attempt, scale) in OBJECTIVE_SCALES.into_iter().enumerate() {
        let sol = solve_scaled(samples, b_start, b_end, w, Attempt { scale, refine: attempt > 0 }, &boxed)?;
        if sol.status == PlanStatus::Solved {
            return Ok(sol);
        }
        let rank = |s: &SocpSolution| match s.status {
            PlanStatus::Solved => 0,
            PlanStatus::AlmostSolved | PlanStatus::ViolatesLimits => 1,
            PlanStatus::MaxIterations => 2,
            PlanStatus::NumericalError => 3,
            PlanStatus::Infeasible => 4,
        };
        if best.as_ref().is_none_or(|b| rank(&sol) < rank(b)) {
            best = Some(sol);
        }
    }
    best.ok_or_else(|| PlanError::Solver("no solve attempted".into()))
}

/// Objective scales tried in turn (the minimiser does not depend on them).
const OBJECTIVE_SCALES: [f64; 3] = [100.0, 10.0, 1000.0];

/// One attempt's settings: the objective's scale, and whether Clarabel refines each KKT
/// solution iteratively (off at first: it costs a third of the solve time and every shipped
/// task converges without it — the durations agree to 1e-6; on in the retries).
#[derive(Debug, Clone, Copy)]
struct Attempt {
    scale: f64,
    refine: bool,
}

/// A box around every feasible point of the program: `lo_k ≤ b_k ≤ hi_k` (the controllable
/// sets, exact, from the reachability analysis; capped by the speed limits) and per interval
/// `a_min,k ≤ a_k ≤ a_max,k` (each row's extreme over the controllable set, the tightest),
/// all widened by 1e-7. The program gets the box as rows, and a torque or acceleration row
/// that holds everywhere in the box can never bind: it is left out (presolve) — the same
/// feasible set with a fraction of the rows.
struct SpeedBox {
    b_lo: Vec<f64>,
    b_hi: Vec<f64>,
    a_lo: Vec<f64>,
    a_hi: Vec<f64>,
}

impl SpeedBox {
    /// # Errors
    /// [`PlanError::Infeasible`] from the reachability analysis.
    fn new(samples: &PathSamples, b_end: f64) -> Result<Self, PlanError> {
        let (lo, hi) = super::reach::controllable_sets(samples, b_end)?;
        let widen = |x: f64| x * (1.0 + WIDEN) + 1e-12;
        let b_hi: Vec<f64> = hi.iter().zip(&samples.b_max).map(|(&h, &m)| widen(h).min(m)).collect();
        let b_lo: Vec<f64> = lo.iter().map(|&l| (l * (1.0 - WIDEN) - 1e-12).max(0.0)).collect();
        let nn = samples.intervals();
        let (mut a_lo, mut a_hi) = (vec![f64::NEG_INFINITY; nn], vec![f64::INFINITY; nn]);
        let mut rows = Vec::new();
        let mut st = super::reach::StageBounds::default();
        for k in 0..nn {
            samples.rows(k, &mut rows);
            if st.build(&rows, f64::INFINITY, Some((lo[k + 1], hi[k + 1], 2.0 * samples.ds(k)))) {
                let (u0, u1) = st.u_extremes(lo[k], hi[k]);
                let pad = WIDEN * u0.abs().max(u1.abs()) + 1e-12;
                (a_lo[k], a_hi[k]) = (u0 - pad, u1 + pad);
            }
        }
        Ok(Self { b_lo, b_hi, a_lo, a_hi })
    }

    /// Whether `Σ v b_col ≤ rhs` (a row on `b_k`, `b_{k+1}` of interval `k`) may bind in the
    /// box: its largest value there, over the corners of `b_k × a_k`, exceeds `rhs`.
    fn may_bind(&self, k: usize, entries: &[(usize, f64); 2], rhs: f64, two_ds: f64) -> bool {
        // Σ v b = α b_k + β b_{k+1} = (α + β) b_k + 2Δ β a_k.
        let (mut alpha, mut beta) = (0.0, 0.0);
        for &(col, v) in entries {
            if col == k {
                alpha += v;
            } else {
                beta += v;
            }
        }
        let (cx, ca) = (alpha + beta, two_ds * beta);
        let top = (cx * self.b_lo[k]).max(cx * self.b_hi[k]) + (ca * self.a_lo[k]).max(ca * self.a_hi[k]);
        !(top <= rhs)
    }
}

/// Relative widening of the presolve box.
const WIDEN: f64 = 1e-7;

fn solve_scaled(
    samples: &PathSamples,
    b_start: f64,
    b_end: f64,
    w: Weights,
    attempt: Attempt,
    boxed: &SpeedBox,
) -> Result<SocpSolution, PlanError> {
    let scale = attempt.scale;
    let nn = samples.intervals();
    let nj = samples.n_dof;
    let ib = |k: usize| k;
    let ic = |k: usize| nn + 1 + k;
    let id = |k: usize| 2 * nn + 2 + k;
    let mut nvar = 3 * nn + 2;
    // a_k = (b_{k+1} − b_k) / (2Δs_k) is eliminated too: a term `v a_k` is written on b.
    let a_terms = |k: usize, v: f64| {
        let w = v / (2.0 * samples.ds(k));
        [(ib(k + 1), w), (ib(k), -w)]
    };
    let ie0 = nvar;
    if w.energy > 0.0 {
        nvar += nn;
    }
    let ir0 = nvar;
    let n_rate = if w.rate > 0.0 && nn > 1 { (nn - 1) * nj } else { 0 };
    nvar += n_rate;
    let ir = |k: usize, i: usize| ir0 + k * nj + i;

    let mut q = vec![0.0; nvar];
    for k in 0..nn {
        q[id(k)] = scale * 2.0 * samples.ds(k);
        if w.energy > 0.0 {
            q[ie0 + k] = scale * w.energy * 2.0 * samples.ds(k);
        }
    }
    for x in q.iter_mut().skip(ir0).take(n_rate) {
        *x = scale * w.rate;
    }

    let mut bld = Builder { rows: 0, i: Vec::new(), j: Vec::new(), v: Vec::new(), rhs: Vec::new() };
    let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
    // Equalities: the boundary speeds, and c = √b there. (The cone c² ≤ b on a fixed
    // b = 0 has no strictly feasible point and stalls the interior-point method; fixing c
    // is exact since the objective does not increase with c.)
    bld.row(&[(ib(0), 1.0)], b_start);
    bld.row(&[(ib(nn), 1.0)], b_end);
    bld.row(&[(ic(0), 1.0)], b_start.sqrt());
    bld.row(&[(ic(nn), 1.0)], b_end.sqrt());
    cones.push(SupportedConeT::ZeroConeT(4));
    // Inequalities A x ≤ rhs.
    let start = bld.rows;
    let tau_row = |k: usize, i: usize| {
        let j = k * nj + i;
        let (m, c) = (samples.m[j], samples.c[j]);
        let [(c1, v1), (c0, v0)] = a_terms(k, m);
        [(c1, v1 + 0.5 * c), (c0, v0 + 0.5 * c)]
    };
    for k in 0..nn {
        for i in 0..nj {
            let j = k * nj + i;
            let g = samples.g[j];
            let r = tau_row(k, i);
            let amax = samples.qdd_max[i];
            // The constraints at the midpoint, or (with node samples) at the two end nodes —
            // the same scheme as `PathSamples::rows`.
            if !samples.has_nodes() {
                bld.row_in_box(k, &r, samples.tau_hi[j] - g, boxed, 2.0 * samples.ds(k));
                bld.row_in_box(k, &r.map(|(c, v)| (c, -v)), g - samples.tau_lo[j], boxed, 2.0 * samples.ds(k));
            }
            if amax.is_finite() && !samples.has_nodes() {
                let j = k * nj + i;
                let (dq, ddq) = (samples.dq_mid[j], samples.ddq_mid[j]);
                let [(c1, v1), (c0, v0)] = a_terms(k, dq);
                let r = [(c1, v1 + 0.5 * ddq), (c0, v0 + 0.5 * ddq)];
                bld.row_in_box(k, &r, amax, boxed, 2.0 * samples.ds(k));
                bld.row_in_box(k, &r.map(|(c, v)| (c, -v)), amax, boxed, 2.0 * samples.ds(k));
            }
            if samples.has_nodes() {
                // The same constraints at the interval's end nodes under its constant a_k:
                // τ = m(s) a_k + c(s) b(s) + g(s) at s_k (b_k) and s_{k+1} (b_{k+1}).
                for (node, second) in [(k, false), (k + 1, true)] {
                    let jn = node * nj + i;
                    let at_b = |v: [(usize, f64); 2], w: f64| {
                        let [(c1, v1), (c0, v0)] = v;
                        if second {
                            [(c1, v1 + w), (c0, v0)]
                        } else {
                            [(c1, v1), (c0, v0 + w)]
                        }
                    };
                    let r = at_b(a_terms(k, samples.m_node[jn]), samples.c_node[jn]);
                    let g = samples.g_node[jn];
                    bld.row_in_box(k, &r, samples.tau_hi[j] - g, boxed, 2.0 * samples.ds(k));
                    bld.row_in_box(k, &r.map(|(c, v)| (c, -v)), g - samples.tau_lo[j], boxed, 2.0 * samples.ds(k));
                    if amax.is_finite() {
                        let r = at_b(a_terms(k, samples.dq_node[jn]), samples.ddq_node[jn]);
                        bld.row_in_box(k, &r, amax, boxed, 2.0 * samples.ds(k));
                        bld.row_in_box(k, &r.map(|(c, v)| (c, -v)), amax, boxed, 2.0 * samples.ds(k));
                    }
                }
            }
        }
    }
    // b ≥ 0 follows from the cones c_k² ≤ b_k; c ≥ 0 on the interior nodes.
    for k in 1..nn {
        bld.row(&[(ic(k), -1.0)], 0.0);
    }
    // The box (it holds the speed limits too): b_k ≤ b_hi,k, b_k ≥ b_lo,k where positive,
    // a_lo,k ≤ a_k ≤ a_hi,k.
    for k in 0..=nn {
        if boxed.b_hi[k].is_finite() {
            bld.row(&[(ib(k), 1.0)], boxed.b_hi[k]);
        }
        if boxed.b_lo[k] > 0.0 {
            bld.row(&[(ib(k), -1.0)], -boxed.b_lo[k]);
        }
    }
    for k in 0..nn {
        let [(c1, v1), (c0, v0)] = a_terms(k, 1.0);
        if boxed.a_hi[k].is_finite() {
            bld.row(&[(c1, v1), (c0, v0)], boxed.a_hi[k]);
        }
        if boxed.a_lo[k].is_finite() {
            bld.row(&[(c1, -v1), (c0, -v0)], -boxed.a_lo[k]);
        }
    }
    for k in 0..n_rate / nj.max(1) {
        for i in 0..nj {
            // ±(τ_{k+1} − τ_k) − r ≤ ∓(g_{k+1} − g_k)
            let (r0, r1) = (tau_row(k, i), tau_row(k + 1, i));
            let dg = samples.g[(k + 1) * nj + i] - samples.g[k * nj + i];
            let mut e: Vec<(usize, f64)> = r1.to_vec();
            e.extend(r0.iter().map(|&(c, v)| (c, -v)));
            e.push((ir(k, i), -1.0));
            bld.row(&e, -dg);
            let mut e2: Vec<(usize, f64)> = r1.iter().map(|&(c, v)| (c, -v)).collect();
            e2.extend(r0);
            e2.push((ir(k, i), -1.0));
            bld.row(&e2, dg);
        }
    }
    cones.push(SupportedConeT::NonnegativeConeT(bld.rows - start));
    // Second-order cones: s = rhs − A x ∈ SOC.
    for k in 1..nn {
        bld.row(&[(ib(k), -1.0)], 1.0);
        bld.row(&[(ic(k), -2.0)], 0.0);
        bld.row(&[(ib(k), -1.0)], -1.0);
        cones.push(SupportedConeT::SecondOrderConeT(3));
    }
    for k in 0..nn {
        bld.row(&[(id(k), -1.0), (ic(k), -1.0), (ic(k + 1), -1.0)], 0.0);
        bld.row(&[], 2.0);
        bld.row(&[(id(k), -1.0), (ic(k), 1.0), (ic(k + 1), 1.0)], 0.0);
        cones.push(SupportedConeT::SecondOrderConeT(3));
    }
    if w.energy > 0.0 {
        for k in 0..nn {
            let e = ie0 + k;
            bld.row(&[(e, -1.0), (ic(k), -1.0), (ic(k + 1), -1.0)], 0.0);
            for i in 0..nj {
                let t = samples.tau_max[i];
                let g = samples.g[k * nj + i];
                let r = tau_row(k, i).map(|(c, v)| (c, -2.0 * v / t));
                bld.row(&r, 2.0 * g / t);
            }
            bld.row(&[(e, -1.0), (ic(k), 1.0), (ic(k + 1), 1.0)], 0.0);
            cones.push(SupportedConeT::SecondOrderConeT(nj + 2));
        }
    }
    let a = CscMatrix::new_from_triplets(bld.rows, nvar, bld.i, bld.j, bld.v);
    let p = CscMatrix::zeros((nvar, nvar));
    // PATHVEL_SOCP_VERBOSE=1 prints Clarabel's iteration log (diagnosis of hard cases).
    let verbose = std::env::var_os("PATHVEL_SOCP_VERBOSE").is_some();
    let settings =
        DefaultSettings::<f64> { verbose, iterative_refinement_enable: attempt.refine, ..DefaultSettings::default() };
    let mut solver = DefaultSolver::new(&p, &q, &a, &bld.rhs, &cones, settings)
        .map_err(|e| PlanError::Solver(format!("Clarabel rejected the problem: {e}")))?;
    solver.solve();
    let sol = &solver.solution;

    let status = match sol.status {
        SolverStatus::Solved => PlanStatus::Solved,
        SolverStatus::AlmostSolved => PlanStatus::AlmostSolved,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => PlanStatus::Infeasible,
        SolverStatus::MaxIterations | SolverStatus::MaxTime => PlanStatus::MaxIterations,
        _ => PlanStatus::NumericalError,
    };
    let b: Vec<f64> = (0..=nn).map(|k| sol.x[ib(k)].max(0.0)).collect();
    let a: Vec<f64> = (0..nn).map(|k| (b[k + 1] - b[k]) / (2.0 * samples.ds(k))).collect();
    Ok(SocpSolution { b, a, status, iterations: sol.iterations })
}
