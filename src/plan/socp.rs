//! Time-optimal path tracking as a second-order cone program (Verscheure et al. 2009;
//! docs/mathematics.md §3), solved by the banded interior point of [`super::cone`] (default) or
//! Clarabel (its fallback and the cross-check).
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
//! Presolve: the reachability analysis bounds every feasible `b_k` (its feasible set:
//! reachable from the start and controllable to the end, exact); the program gets that box,
//! and on each interval only the rows on the envelope of the bounds they put on `a_k` over
//! the box — the rows that can bind — the same feasible set with a fraction of the rows.
//! `b ≥ 0` and `c ≥ 0` need no rows: the first follows from the cones, the second holds at
//! the optimum (the objective falls with every `c_k`).
//! The outcome is reported as a [`PlanStatus`]: `AlmostSolved` is not `Solved`.

use super::cone::{self, Cone, ConeProgram};
use super::samples::{PathSamples, Profile, Row, Row3};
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
    /// `a_k` per interval (the constant profile).
    pub a: Vec<f64>,
    /// The linear profile's control points `m_k` per interval (empty for the constant one).
    pub m: Vec<f64>,
    /// Solver outcome.
    pub status: PlanStatus,
    /// Interior-point iterations.
    pub iterations: u32,
    /// The solver that produced it.
    pub solver: SocpSolver,
}

/// Which solver runs the program.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SocpSolver {
    /// The banded interior point of [`super::cone`] (`O(N)` per iteration), with Clarabel as
    /// the fallback should it not converge. Programs with the torque-rate term (γ2 > 0) go to
    /// Clarabel directly: their rows couple three nodes, and the banded method's normal
    /// equations lose the dual residual there near the end (measured on the 16 shipped tasks at
    /// N = 100 and 1000 with γ2 = 0.05: 11 of 32 converged, the rest fell back).
    #[default]
    Banded,
    /// Clarabel on the same program (the general sparse solver; the cross-check).
    Clarabel,
}

impl std::str::FromStr for SocpSolver {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "banded" => Ok(SocpSolver::Banded),
            "clarabel" => Ok(SocpSolver::Clarabel),
            other => Err(format!("unknown SOCP solver \"{other}\" (banded, clarabel)")),
        }
    }
}

impl std::fmt::Display for SocpSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SocpSolver::Banded => "banded",
            SocpSolver::Clarabel => "clarabel",
        })
    }
}

/// Solves the SOCP on the sampled path with boundary speeds² `b_start`, `b_end`, by `solver`
/// (the solution says which solver produced it: the banded one falls back to Clarabel).
///
/// # Errors
/// [`PlanError::Infeasible`] from the presolve; [`PlanError::Solver`] if Clarabel rejects the
/// problem data.
pub fn solve(
    samples: &PathSamples,
    b_start: f64,
    b_end: f64,
    w: Weights,
    solver: SocpSolver,
    class: Profile,
) -> Result<SocpSolution, PlanError> {
    match class {
        Profile::Constant => {
            let pre = Presolve::new(samples, b_start, b_end)?;
            solve_with(samples, b_start, b_end, w, solver, class, &|scale| {
                program(samples, b_start, b_end, w, scale, &pre)
            })
        }
        Profile::Linear => {
            // Every Bernstein row is kept; the reachability analysis proves the program
            // feasible (and names the position where it is not).
            super::reach::solve_linear(samples, b_start, b_end)?;
            solve_with(samples, b_start, b_end, w, solver, class, &|scale| {
                program_linear(samples, b_start, b_end, w, scale)
            })
        }
    }
}

/// [`solve`] of the constant profile on a given presolve.
#[cfg(test)]
fn solve_presolved(
    samples: &PathSamples,
    b_start: f64,
    b_end: f64,
    w: Weights,
    pre: &Presolve,
    solver: SocpSolver,
) -> Result<SocpSolution, PlanError> {
    solve_with(samples, b_start, b_end, w, solver, Profile::Constant, &|scale| {
        program(samples, b_start, b_end, w, scale, pre)
    })
}

/// [`solve`] on the program `build(scale)` of the objective scale `scale`.
fn solve_with(
    samples: &PathSamples,
    b_start: f64,
    b_end: f64,
    w: Weights,
    solver: SocpSolver,
    class: Profile,
    build: &dyn Fn(f64) -> ConeProgram,
) -> Result<SocpSolution, PlanError> {
    let profile =
        |x: &[f64], status, iterations, solver| profile(samples, class, b_start, b_end, x, status, iterations, solver);
    if solver == SocpSolver::Banded && w.rate == 0.0 {
        let sol = cone::solve(&build(BANDED_SCALE));
        if sol.converged {
            return Ok(profile(&sol.x, PlanStatus::Solved, sol.iterations, SocpSolver::Banded));
        }
    }
    // Clarabel's progress on this program is sensitive to the objective's scale (the dual
    // is highly degenerate where torque rows never bind). Try a few scales; the first full
    // solution wins, else the best reduced-accuracy one. The status says which it was.
    let mut best: Option<SocpSolution> = None;
    for (attempt, scale) in OBJECTIVE_SCALES.into_iter().enumerate() {
        let (x, status, iterations) = solve_clarabel(&build(scale), attempt > 0)?;
        let sol = profile(&x, status, iterations, SocpSolver::Clarabel);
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

/// Objective scales Clarabel tries in turn (the minimiser does not depend on them); the
/// first is Clarabel's without iterative refinement (it costs a third of the solve time and
/// every shipped task converges without it — the durations agree to 1e-6), the retries
/// refine.
const OBJECTIVE_SCALES: [f64; 3] = [100.0, 10.0, 1000.0];

/// The banded interior point's objective scale.
const BANDED_SCALE: f64 = 100.0;

/// The presolve: every `b_k` bounded by its feasible set (reachable from the start and
/// controllable to the end — the exact projection of the program's feasible set, from the
/// reachability analysis; widened by [`WIDEN`]), and per interval only the rows that can bind
/// there. On interval `k` each row bounds `a_k` by an affine function of `b_k`, from above
/// or below; with `b_k` and `b_{k+1}` in their boxes only the rows on the lower envelope of
/// the upper bounds (upper envelope of the lower ones) over `b_k`'s box can bind — the
/// rest hold wherever those do. The program keeps the boxes and those rows: the same
/// feasible set with a fraction of the rows.
struct Presolve {
    b_lo: Vec<f64>,
    b_hi: Vec<f64>,
    /// The kept rows of interval `k`: `rows[at[k]..at[k + 1]]`.
    rows: Vec<Row>,
    at: Vec<usize>,
}

impl Presolve {
    /// # Errors
    /// [`PlanError::Infeasible`] from the reachability analysis.
    fn new(samples: &PathSamples, b_start: f64, b_end: f64) -> Result<Self, PlanError> {
        let (lo, hi) = super::reach::feasible_sets(samples, b_start, b_end)?;
        let mut b_hi: Vec<f64> =
            hi.iter().zip(&samples.b_max).map(|(&h, &m)| (h * (1.0 + WIDEN) + 1e-12).min(m)).collect();
        let mut b_lo: Vec<f64> = lo.iter().map(|&l| (l * (1.0 - WIDEN) - 1e-12).max(0.0)).collect();
        let nn = samples.intervals();
        // The boundary speeds themselves (accepted within a tolerance of their sets) fit the box.
        for (k, b) in [(0, b_start), (nn, b_end)] {
            b_hi[k] = b_hi[k].max(b);
            b_lo[k] = b_lo[k].min(b);
        }
        let mut kept = Vec::with_capacity(4 * nn);
        let mut at = Vec::with_capacity(nn + 1);
        let (mut rows, mut env) = (Vec::new(), Envelope::default());
        at.push(0);
        for k in 0..nn {
            samples.rows(k, &mut rows);
            let two_ds = 2.0 * samples.ds(k);
            // The next box as bounds on a_k: b_lo,k+1 ≤ b_k + 2Δ a_k ≤ b_hi,k+1.
            let next_hi = (b_hi[k + 1] / two_ds, -1.0 / two_ds);
            let next_lo = (b_lo[k + 1] / two_ds, -1.0 / two_ds);
            for upper in [true, false] {
                env.lines.clear();
                env.lines.push((if upper { next_hi } else { next_lo }, usize::MAX));
                for (r, row) in rows.iter().enumerate() {
                    if bounds_a(row) && (row.l > 0.0) == upper {
                        env.lines.push(((row.h / row.l, -row.k / row.l), r));
                    }
                }
                env.walk(b_lo[k], b_hi[k], upper, |r| kept.push(rows[r]));
            }
            // Rows on b_k alone (a vanishing a_k coefficient) stay.
            kept.extend(rows.iter().filter(|row| !bounds_a(row)));
            at.push(kept.len());
        }
        Ok(Self { b_lo, b_hi, rows: kept, at })
    }
}

/// Whether a row bounds `a_k` (its `a_k` coefficient does not vanish against its `b_k` one).
fn bounds_a(row: &Row) -> bool {
    row.l.abs() > 1e-12 * row.l.abs().max(row.k.abs()).max(1e-300)
}

/// Lines `u = α + β x` (with their row) and the pieces of their lower (or upper) envelope.
#[derive(Default)]
struct Envelope {
    lines: Vec<((f64, f64), usize)>,
    /// Which lines the walk has kept.
    kept: Vec<bool>,
}

impl Envelope {
    /// Calls `keep` once for each row whose line is a piece of the lower envelope (`lower`,
    /// for upper bounds on `u`) or upper envelope (for lower bounds) over `x ∈ [xa, xb]`.
    fn walk(&mut self, xa: f64, xb: f64, lower: bool, mut keep: impl FnMut(usize)) {
        // Work on the lower envelope of sign·line. A line with a non-finite coefficient (an
        // infinite limit, an unbounded next box) never binds.
        let sign = if lower { 1.0 } else { -1.0 };
        self.lines.retain(|((a, b), _)| a.is_finite() && b.is_finite());
        if self.lines.is_empty() {
            return;
        }
        self.kept.clear();
        self.kept.resize(self.lines.len(), false);
        let taken = &mut self.kept;
        let lines = &mut self.lines;
        // Each line's row once (the box's lines have none).
        let mut keep = |j: usize, lines: &[((f64, f64), usize)]| {
            if !taken[j] && lines[j].1 != usize::MAX {
                taken[j] = true;
                keep(lines[j].1);
            }
        };
        for ((a, b), _) in lines.iter_mut() {
            *a *= sign;
            *b *= sign;
        }
        let value = |l: &((f64, f64), usize), x: f64| l.0 .0 + l.0 .1 * x;
        // The lowest line at xa (going right: the smaller slope among ties).
        let mut cur = 0;
        for j in 1..lines.len() {
            let (vj, vc) = (value(&lines[j], xa), value(&lines[cur], xa));
            let tol = 1e-13 * vj.abs().max(vc.abs()).max(1.0);
            if vj < vc - tol || (vj <= vc + tol && lines[j].0 .1 < lines[cur].0 .1) {
                cur = j;
            }
        }
        let mut x = xa;
        for _ in 0..lines.len() {
            keep(cur, lines);
            // The next breakpoint: the first crossing right of x by a line of smaller slope.
            // Crossings within `tol` of each other (nearly concurrent lines) count as one: each
            // of those lines is kept (a row too many is safe, one too few is not) and the walk
            // goes on along the flattest, the lowest beyond them.
            let (ic, sc) = lines[cur].0;
            let tol = 1e-9 * (1.0 + x.abs());
            let crossing = |&((ij, sj), _): &((f64, f64), usize)| (sj < sc).then(|| (ij - ic) / (sc - sj));
            let next = lines.iter().filter_map(crossing).filter(|&xj| xj >= x - tol).fold(f64::INFINITY, f64::min);
            if !(next < xb) {
                break;
            }
            let mut flattest: Option<usize> = None;
            for (j, l) in lines.iter().enumerate() {
                if crossing(l).is_some_and(|xj| xj >= x - tol && xj <= next + tol) {
                    keep(j, lines);
                    if flattest.is_none_or(|f| l.0 .1 < lines[f].0 .1) {
                        flattest = Some(j);
                    }
                }
            }
            match flattest {
                Some(f) => (x, cur) = (next.max(x), f),
                None => break,
            }
        }
    }
}

/// Relative widening of the presolve box. Clear of the feasible set's own bounds: where a
/// box row coincides with the binding torque row at the optimum (the top of `F_k` is the
/// time-optimal profile), the two nearly parallel active rows stall Clarabel's primal residual
/// (measured at 1e-7: `almost_solved` at N = 1000 on line_2link).
const WIDEN: f64 = 1e-4;

/// The program (variables as in the module docs), its objective scaled by `scale`.
fn program(samples: &PathSamples, b_start: f64, b_end: f64, w: Weights, scale: f64, pre: &Presolve) -> ConeProgram {
    let nn = samples.intervals();
    let nj = samples.n_dof;
    let (ib, ic) = (|k: usize| k, |k: usize| nn + 1 + k);
    let id = |k: usize| 2 * nn + 2 + k;
    // a_k = (b_{k+1} − b_k) / (2Δs_k) is eliminated too: a term `v a_k` is written on b.
    let a_terms = |k: usize, v: f64| {
        let w = v / (2.0 * samples.ds(k));
        [(ib(k + 1), w), (ib(k), -w)]
    };
    let extra = Extra::new(samples, w, 3 * nn + 2);
    let mut p = ConeProgram::new(extra.nvar);
    extra.keys_and_costs(&mut p, samples, w, scale);
    // The band key: each variable's node.
    for k in 0..=nn {
        p.key[ib(k)] = k;
        p.key[ic(k)] = k;
    }
    for k in 0..nn {
        p.key[id(k)] = k;
        p.c[id(k)] = scale * 2.0 * samples.ds(k);
    }
    fix_ends(&mut p, nn, b_start, b_end);
    // Inequalities h − G x ≥ 0.
    let start = p.rows();
    // The midpoint torque of joint i on interval k, as terms and its constant.
    let tau_mid = |k: usize, i: usize| {
        let j = k * nj + i;
        let (m, c) = (samples.m[j], samples.c[j]);
        let [(c1, v1), (c0, v0)] = a_terms(k, m);
        ([(c1, v1 + 0.5 * c), (c0, v0 + 0.5 * c)], samples.g[j])
    };
    // The kept rows `l a_k + k b_k ≤ h` on (b_k, b_{k+1}).
    for k in 0..nn {
        for row in &pre.rows[pre.at[k]..pre.at[k + 1]] {
            let [(c1, v1), (c0, v0)] = a_terms(k, row.l);
            p.row(&[(c1, v1), (c0, v0 + row.k)], row.h);
        }
    }
    // The box (it holds the speed limits too): b_lo,k ≤ b_k ≤ b_hi,k. (b ≥ 0 follows from
    // the cones c_k² ≤ b_k, and c_k ≥ 0 at the optimum: the objective falls with every c_k.)
    for k in 0..=nn {
        if pre.b_hi[k].is_finite() {
            p.row(&[(ib(k), 1.0)], pre.b_hi[k]);
        }
        if pre.b_lo[k] > 0.0 {
            p.row(&[(ib(k), -1.0)], -pre.b_lo[k]);
        }
    }
    extra.rate_rows(&mut p, nj, tau_mid);
    p.cone(Cone::Nonnegative(p.rows() - start));
    // Second-order cones: s = h − G x ∈ Q.
    root_cones(&mut p, nn);
    for k in 0..nn {
        reciprocal_cone(&mut p, id(k), ic(k), ic(k + 1));
    }
    extra.energy_cones(&mut p, samples, tau_mid);
    p
}

/// The variables both programs put after their time terms: `e_k` (γ1 > 0) and `r_{k,i}`
/// (γ2 > 0), and where they start.
struct Extra {
    /// The first `e_k` (with γ1 > 0).
    energy: Option<usize>,
    /// The first `r_{k,i}`, and how many.
    rate: usize,
    n_rate: usize,
    /// Every variable of the program.
    nvar: usize,
}

impl Extra {
    /// After `base` variables.
    fn new(samples: &PathSamples, w: Weights, base: usize) -> Self {
        let (nn, nj) = (samples.intervals(), samples.n_dof);
        let energy = (w.energy > 0.0).then_some(base);
        let rate = base + if w.energy > 0.0 { nn } else { 0 };
        let n_rate = if w.rate > 0.0 && nn > 1 { (nn - 1) * nj } else { 0 };
        Self { energy, rate, n_rate, nvar: rate + n_rate }
    }

    /// Their band keys (`r_{k,i}` couples nodes k … k+2: the middle one) and objective terms
    /// `γ1 Σ 2Δs_k e_k + γ2 Σ r_{k,i}`.
    fn keys_and_costs(&self, p: &mut ConeProgram, samples: &PathSamples, w: Weights, scale: f64) {
        if let Some(e0) = self.energy {
            for k in 0..samples.intervals() {
                p.key[e0 + k] = k;
                p.c[e0 + k] = scale * w.energy * 2.0 * samples.ds(k);
            }
        }
        for j in 0..self.n_rate {
            p.key[self.rate + j] = j / samples.n_dof + 1;
            p.c[self.rate + j] = scale * w.rate;
        }
    }

    /// `±(τ_{k+1,i} − τ_{k,i}) − r_{k,i} ≤ ∓(g_{k+1,i} − g_{k,i})` for the midpoint torque
    /// `tau(k, i)` (its terms and constant).
    fn rate_rows<const T: usize>(
        &self,
        p: &mut ConeProgram,
        nj: usize,
        tau: impl Fn(usize, usize) -> ([(usize, f64); T], f64),
    ) {
        for k in 0..self.n_rate / nj.max(1) {
            for i in 0..nj {
                let ((r0, g0), (r1, g1)) = (tau(k, i), tau(k + 1, i));
                let r = self.rate + k * nj + i;
                for sign in [1.0, -1.0] {
                    let mut e: Vec<(usize, f64)> = r1.iter().map(|&(c, v)| (c, sign * v)).collect();
                    e.extend(r0.iter().map(|&(c, v)| (c, -sign * v)));
                    e.push((r, -1.0));
                    p.row(&e, -sign * (g1 - g0));
                }
            }
        }
    }

    /// `e_k ≥ ‖τ_k/τ_max‖² / (c_k + c_{k+1})` for the midpoint torque `tau(k, i)`.
    fn energy_cones<const T: usize>(
        &self,
        p: &mut ConeProgram,
        samples: &PathSamples,
        tau: impl Fn(usize, usize) -> ([(usize, f64); T], f64),
    ) {
        let Some(e0) = self.energy else { return };
        let (nn, nj) = (samples.intervals(), samples.n_dof);
        let ic = |k: usize| nn + 1 + k;
        for k in 0..nn {
            let e = e0 + k;
            p.row(&[(e, -1.0), (ic(k), -1.0), (ic(k + 1), -1.0)], 0.0);
            for i in 0..nj {
                let t = samples.tau_max[i];
                let (r, g) = tau(k, i);
                p.row(&r.map(|(c, v)| (c, -2.0 * v / t)), 2.0 * g / t);
            }
            p.row(&[(e, -1.0), (ic(k), 1.0), (ic(k + 1), 1.0)], 0.0);
            p.cone(Cone::SecondOrder(nj + 2));
        }
    }
}

/// The boundary speeds, and `c = √b` there, of both programs (`b_k` at `k`, `c_k` at
/// `N + 1 + k`). (The cone `c² ≤ b` on a fixed `b = 0` has no strictly feasible point and
/// stalls an interior-point method; fixing `c` is exact since the objective does not increase
/// with `c`.)
fn fix_ends(p: &mut ConeProgram, nn: usize, b_start: f64, b_end: f64) {
    p.fixed = vec![(0, b_start), (nn, b_end), (nn + 1, b_start.sqrt()), (2 * nn + 1, b_end.sqrt())];
}

/// `c_k² ≤ b_k` at the interior nodes: `‖(2c_k, b_k − 1)‖ ≤ b_k + 1`.
fn root_cones(p: &mut ConeProgram, nn: usize) {
    for k in 1..nn {
        p.row(&[(k, -1.0)], 1.0);
        p.row(&[(nn + 1 + k, -2.0)], 0.0);
        p.row(&[(k, -1.0)], -1.0);
        p.cone(Cone::SecondOrder(3));
    }
}

/// `t ≥ 1/(x + y)`: `‖(2, t − x − y)‖ ≤ t + x + y`.
fn reciprocal_cone(p: &mut ConeProgram, t: usize, x: usize, y: usize) {
    p.row(&[(t, -1.0), (x, -1.0), (y, -1.0)], 0.0);
    p.row(&[], 2.0);
    p.row(&[(t, -1.0), (x, 1.0), (y, 1.0)], 0.0);
    p.cone(Cone::SecondOrder(3));
}

/// The profile of class `class` from a solution vector: `b` on the nodes and `a` per interval
/// (σ̈ at its start), with the linear class also the control points `m` (see [`LinearLayout`]).
#[allow(clippy::too_many_arguments)]
fn profile(
    samples: &PathSamples,
    class: Profile,
    b_start: f64,
    b_end: f64,
    x: &[f64],
    status: PlanStatus,
    iterations: u32,
    solver: SocpSolver,
) -> SocpSolution {
    let nn = samples.intervals();
    // The boundary speeds exactly (a solver's equalities hold to its tolerance only, and
    // near rest √b is sensitive: 1e-12 in b_0 is 1e-6 in ṡ_0, and shortens the first interval).
    let mut b: Vec<f64> = x[..=nn].iter().map(|&v| v.max(0.0)).collect();
    (b[0], b[nn]) = (b_start, b_end);
    let (a, m) = match class {
        Profile::Constant => ((0..nn).map(|k| (b[k + 1] - b[k]) / (2.0 * samples.ds(k))).collect(), Vec::new()),
        Profile::Linear => {
            let at = LinearLayout::new(nn);
            let m: Vec<f64> = (0..nn).map(|k| x[at.m(k)].max(0.0)).collect();
            ((0..nn).map(|k| (m[k] - b[k]) / samples.ds(k)).collect(), m)
        }
    };
    SocpSolution { b, a, m, status, iterations, solver }
}

/// Where the linear program's variables sit: `b_0..b_N`, `c_0..c_N` (`c ≤ √b`), then per
/// interval `m_k` (the control point), `e_k` (`e ≤ √β_k`, `β_k = (b_k + 2m_k + b_{k+1})/4` the
/// midpoint's `b`), `d_k ≥ 1/(c_k + e_k)`, `f_k ≥ 1/(e_k + c_{k+1})`, then the optional
/// energy and torque-rate variables as in the constant program.
struct LinearLayout {
    nn: usize,
}

impl LinearLayout {
    fn new(nn: usize) -> Self {
        Self { nn }
    }
    fn b(&self, k: usize) -> usize {
        k
    }
    fn c(&self, k: usize) -> usize {
        self.nn + 1 + k
    }
    fn m(&self, k: usize) -> usize {
        2 * self.nn + 2 + 4 * k
    }
    fn e(&self, k: usize) -> usize {
        self.m(k) + 1
    }
    fn d(&self, k: usize) -> usize {
        self.m(k) + 2
    }
    fn f(&self, k: usize) -> usize {
        self.m(k) + 3
    }
    /// The first variable after the time terms.
    fn end(&self) -> usize {
        6 * self.nn + 2
    }
}

/// The SOCP of the linear profile ([`Profile::Linear`]): every Bernstein row of every interval
/// ([`PathSamples::bernstein_rows`]) on `(b_k, m_k, b_{k+1})`, the node speed bounds, and the
/// time of interval `k` as that of two half intervals with `b` linear through `b_k`, `β_k`,
/// `b_{k+1}`: `Δs_k/(√b_k + √β_k) + Δs_k/(√β_k + √b_{k+1})` (second-order accurate in the
/// interval width, the reported duration is the profile's exact one). The energy term uses the
/// midpoint torque `τ = m (b_{k+1} − b_k)/(2Δs) + c β_k + g` for the interval's time, the
/// torque-rate term its change between intervals — as the constant program.
fn program_linear(samples: &PathSamples, b_start: f64, b_end: f64, w: Weights, scale: f64) -> ConeProgram {
    let nn = samples.intervals();
    let nj = samples.n_dof;
    let at = LinearLayout::new(nn);
    let extra = Extra::new(samples, w, at.end());
    let mut p = ConeProgram::new(extra.nvar);
    extra.keys_and_costs(&mut p, samples, w, scale);
    for k in 0..=nn {
        p.key[at.b(k)] = k;
        p.key[at.c(k)] = k;
    }
    for k in 0..nn {
        let ds = samples.ds(k);
        for v in [at.m(k), at.e(k), at.d(k), at.f(k)] {
            p.key[v] = k;
        }
        p.c[at.d(k)] = scale * ds;
        p.c[at.f(k)] = scale * ds;
    }
    fix_ends(&mut p, nn, b_start, b_end);
    // The midpoint torque of joint i on interval k, as terms and its constant.
    let tau_mid = |k: usize, i: usize| {
        let j = k * nj + i;
        let (m, c, g) = (samples.m[j], samples.c[j], samples.g[j]);
        let wa = m / (2.0 * samples.ds(k));
        ([(at.b(k), -wa + 0.25 * c), (at.m(k), 0.5 * c), (at.b(k + 1), wa + 0.25 * c)], g)
    };
    let beta = |k: usize, sign: f64| [(at.b(k), 0.25 * sign), (at.m(k), 0.5 * sign), (at.b(k + 1), 0.25 * sign)];
    let start = p.rows();
    let mut rows: Vec<Row3> = Vec::new();
    for k in 0..nn {
        samples.bernstein_rows(k, &mut rows);
        for r in &rows {
            if r.x != 0.0 || r.m != 0.0 || r.y != 0.0 {
                p.row(&[(at.b(k), r.x), (at.m(k), r.m), (at.b(k + 1), r.y)], r.h);
            }
        }
    }
    for k in 0..=nn {
        if samples.b_max[k].is_finite() {
            p.row(&[(at.b(k), 1.0)], samples.b_max[k]);
        }
    }
    extra.rate_rows(&mut p, nj, tau_mid);
    p.cone(Cone::Nonnegative(p.rows() - start));
    root_cones(&mut p, nn);
    for k in 0..nn {
        // e_k² ≤ β_k: ‖(2e, β − 1)‖ ≤ β + 1.
        p.row(&beta(k, -1.0), 1.0);
        p.row(&[(at.e(k), -2.0)], 0.0);
        p.row(&beta(k, -1.0), -1.0);
        p.cone(Cone::SecondOrder(3));
        reciprocal_cone(&mut p, at.d(k), at.c(k), at.e(k));
        reciprocal_cone(&mut p, at.f(k), at.e(k), at.c(k + 1));
    }
    extra.energy_cones(&mut p, samples, tau_mid);
    p
}

/// Clarabel on the program: the fixed variables as a zero cone in front.
fn solve_clarabel(p: &ConeProgram, refine: bool) -> Result<(Vec<f64>, PlanStatus, u32), PlanError> {
    let nf = p.fixed.len();
    let mut i: Vec<usize> = (0..nf).collect();
    let mut j: Vec<usize> = p.fixed.iter().map(|&(j, _)| j).collect();
    let mut v = vec![1.0; nf];
    let mut rhs: Vec<f64> = p.fixed.iter().map(|&(_, x)| x).collect();
    i.extend(p.gi.iter().map(|r| r + nf));
    j.extend(&p.gj);
    v.extend(&p.gv);
    rhs.extend(&p.h);
    let mut cones = Vec::with_capacity(p.cones.len() + 1);
    if nf > 0 {
        cones.push(SupportedConeT::ZeroConeT(nf));
    }
    cones.extend(p.cones.iter().map(|c| match *c {
        Cone::Nonnegative(m) => SupportedConeT::NonnegativeConeT(m),
        Cone::SecondOrder(m) => SupportedConeT::SecondOrderConeT(m),
    }));
    let nvar = p.c.len();
    let a = CscMatrix::new_from_triplets(rhs.len(), nvar, i, j, v);
    let pm = CscMatrix::zeros((nvar, nvar));
    // PATHVEL_SOCP_VERBOSE=1 prints Clarabel's iteration log (diagnosis of hard cases).
    let verbose = std::env::var_os("PATHVEL_SOCP_VERBOSE").is_some();
    let settings =
        DefaultSettings::<f64> { verbose, iterative_refinement_enable: refine, ..DefaultSettings::default() };
    let mut solver = DefaultSolver::new(&pm, &p.c, &a, &rhs, &cones, settings)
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
    Ok((sol.x.clone(), status, sol.iterations))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RobotModel;
    use crate::path::{EndCondition, JointSpline};
    use crate::plan::Limits;

    /// A random-ish joint spline on the vertical two-link arm (gravity, a joint reversal),
    /// with torque, speed and acceleration limits.
    fn samples(grid: usize) -> PathSamples {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let model = RobotModel::from_urdf_file(root.join("models/two_link_vertical.urdf")).unwrap();
        let knots = [0.0, 0.3, 0.55, 1.0];
        let points = [vec![-0.4, 0.9], vec![0.3, 1.4], vec![0.1, 0.2], vec![0.8, -0.3]];
        let path = JointSpline::new(&knots, &points, EndCondition::NotAKnot).unwrap();
        let mut limits = Limits::torque_only(&model);
        limits.joint_velocity = vec![2.0, 2.5];
        limits.joint_acceleration = vec![20.0, 30.0];
        PathSamples::with_breakpoints(&model, &path, &limits, grid).unwrap()
    }

    /// The program without presolve: every row, the box from the speed limits only.
    fn unreduced(samples: &PathSamples) -> Presolve {
        let (mut rows, mut kept, mut at) = (Vec::new(), Vec::new(), vec![0]);
        for k in 0..samples.intervals() {
            samples.rows(k, &mut rows);
            kept.extend_from_slice(&rows);
            at.push(kept.len());
        }
        let b_hi = samples.b_max.clone();
        Presolve { b_lo: vec![0.0; b_hi.len()], b_hi, rows: kept, at }
    }

    /// The presolved program has the unreduced one's solution: with the time objective alone,
    /// with the energy term (its optimum below the fastest profile, where other rows bind)
    /// and with a moving start — and a fraction of its rows.
    #[test]
    fn presolve_keeps_the_solution() {
        let samples = samples(200);
        let b_top =
            super::super::reach::max_velocity_curve(&samples).iter().flatten().fold(f64::INFINITY, |m, &b| m.min(b));
        for (b_start, energy) in [(0.0, 0.0), (0.0, 0.5), (0.5 * b_top, 2.0)] {
            let w = Weights { energy, rate: 0.0 };
            let pre = Presolve::new(&samples, b_start, 0.0).unwrap();
            let full = unreduced(&samples);
            assert!(pre.rows.len() * 3 < full.rows.len(), "{} of {} rows kept", pre.rows.len(), full.rows.len());
            let a = solve_presolved(&samples, b_start, 0.0, w, &pre, SocpSolver::Clarabel).unwrap();
            let b = solve_presolved(&samples, b_start, 0.0, w, &full, SocpSolver::Clarabel).unwrap();
            assert_eq!((a.status, b.status), (PlanStatus::Solved, PlanStatus::Solved));
            let t = |s: &SocpSolution| {
                s.b.windows(2).enumerate().map(|(k, w)| 2.0 * samples.ds(k) / (w[0].sqrt() + w[1].sqrt())).sum::<f64>()
            };
            let (ta, tb) = (t(&a), t(&b));
            assert!((ta - tb).abs() < 1e-7 * tb, "start {b_start}, γ1 {energy}: {ta} vs {tb}");
            let peak = b.b.iter().fold(0.0f64, |m, &x| m.max(x));
            let gap = a.b.iter().zip(&b.b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
            assert!(gap < 1e-5 * peak, "start {b_start}, γ1 {energy}: profiles differ by {gap}");
        }
    }

    /// The banded interior point against Clarabel on the same programs: the time-optimal one,
    /// with the energy term, from a moving start, and without presolve (every row, the
    /// degenerate dual of rows that never bind) — same profile, same duration; and the banded
    /// one is the solver that produced it (no fallback).
    #[test]
    fn the_banded_solver_agrees_with_clarabel() {
        for grid in [50, 400] {
            let samples = samples(grid);
            let b_top = super::super::reach::max_velocity_curve(&samples)
                .iter()
                .flatten()
                .fold(f64::INFINITY, |m, &b| m.min(b));
            let t = |s: &SocpSolution| {
                s.b.windows(2).enumerate().map(|(k, w)| 2.0 * samples.ds(k) / (w[0].sqrt() + w[1].sqrt())).sum::<f64>()
            };
            for (b_start, energy, presolved) in
                [(0.0, 0.0, true), (0.0, 0.5, true), (0.5 * b_top, 2.0, true), (0.0, 0.0, false), (0.0, 0.5, false)]
            {
                let w = Weights { energy, rate: 0.0 };
                let pre = if presolved { Presolve::new(&samples, b_start, 0.0).unwrap() } else { unreduced(&samples) };
                let a = solve_presolved(&samples, b_start, 0.0, w, &pre, SocpSolver::Banded).unwrap();
                let b = solve_presolved(&samples, b_start, 0.0, w, &pre, SocpSolver::Clarabel).unwrap();
                let case = format!("N {grid}, start {b_start}, γ1 {energy}, presolved {presolved}");
                assert_eq!((a.status, a.solver), (PlanStatus::Solved, SocpSolver::Banded), "{case}");
                assert_eq!((b.status, b.solver), (PlanStatus::Solved, SocpSolver::Clarabel), "{case}");
                let (ta, tb) = (t(&a), t(&b));
                assert!((ta - tb).abs() < 1e-7 * tb, "{case}: {ta} vs {tb}");
                let peak = b.b.iter().fold(0.0f64, |m, &x| m.max(x));
                let gap = a.b.iter().zip(&b.b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
                assert!(gap < 1e-5 * peak, "{case}: profiles differ by {gap}");
            }
            // The torque-rate term goes to Clarabel.
            let w = Weights { energy: 0.0, rate: 0.05 };
            let r = solve(&samples, 0.0, 0.0, w, SocpSolver::Banded, Profile::Constant).unwrap();
            assert_eq!(r.solver, SocpSolver::Clarabel);
        }
    }

    /// The envelope walk keeps exactly the lines that are lowest somewhere in the interval:
    /// the minimum over the kept lines equals the minimum over all on a dense sample.
    #[test]
    fn the_envelope_keeps_every_line_that_can_bind() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut env = Envelope::default();
        for case in 0..800 {
            let n = 1 + case % 9;
            let mut lines: Vec<(f64, f64)> = (0..n).map(|_| (10.0 * rnd(), 5.0 * rnd())).collect();
            match case % 4 {
                // Nearly concurrent: every line through one point (to rounding), inside the range.
                1 => {
                    let (x0, y0) = (0.5 + rnd().abs(), 3.0 * rnd());
                    lines.iter_mut().for_each(|l| l.0 = y0 - l.1 * x0 + 1e-15 * rnd());
                }
                // An infinite bound (no limit) among them: it never binds.
                2 => lines.push((f64::INFINITY, -1.0)),
                _ => {}
            }
            let n = lines.len();
            let (xa, xb) = (rnd().abs(), if case % 8 == 3 { f64::INFINITY } else { 1.0 + 3.0 * rnd().abs() });
            for lower in [true, false] {
                env.lines.clear();
                env.lines.extend(lines.iter().enumerate().map(|(r, &l)| (l, r)));
                let mut kept = Vec::new();
                env.walk(xa, xb, lower, |r| kept.push(r));
                let sign = if lower { 1.0 } else { -1.0 };
                let span = if xb.is_finite() { xb - xa } else { 100.0 };
                for i in 0..=400 {
                    let x = xa + span * i as f64 / 400.0;
                    let best = |set: &mut dyn Iterator<Item = usize>| {
                        set.map(|r| sign * (lines[r].0 + lines[r].1 * x)).fold(f64::INFINITY, f64::min)
                    };
                    let finite = |r: &usize| lines[*r].0.is_finite();
                    let (all, some) = (best(&mut (0..n).filter(finite)), best(&mut kept.iter().copied()));
                    assert!(some - all <= 1e-12 * all.abs().max(1.0), "case {case}: at {x} kept {some} vs all {all}");
                }
                assert!(kept.len() <= n && kept.iter().all(|&r| lines[r].0.is_finite()), "case {case}: {kept:?}");
            }
        }
    }
    /// The feasible sets against linear programs (Clarabel): the largest and the smallest
    /// `b_k` over every profile that meets all rows from the start speed to rest, node by node.
    #[test]
    fn feasible_sets_are_the_exact_projections() {
        let samples = samples(60);
        let nn = samples.intervals();
        let b_top =
            super::super::reach::max_velocity_curve(&samples).iter().flatten().fold(f64::INFINITY, |m, &b| m.min(b));
        let b_start = 0.9 * b_top;
        let (lo, hi) = super::super::reach::feasible_sets(&samples, b_start, 0.0).unwrap();
        let mut lp = ConeProgram::new(nn + 1);
        lp.fixed = vec![(0, b_start), (nn, 0.0)];
        let mut rows = Vec::new();
        for k in 0..nn {
            samples.rows(k, &mut rows);
            let w = 1.0 / (2.0 * samples.ds(k));
            for r in &rows {
                lp.row(&[(k + 1, r.l * w), (k, r.k - r.l * w)], r.h);
            }
        }
        for k in 0..=nn {
            lp.row(&[(k, -1.0)], 0.0);
            if samples.b_max[k].is_finite() {
                lp.row(&[(k, 1.0)], samples.b_max[k]);
            }
            lp.key[k] = k;
        }
        lp.cone(Cone::Nonnegative(lp.rows()));
        let peak = hi.iter().fold(0.0f64, |m, &x| m.max(x));
        let (_, controllable) = super::super::reach::controllable_sets(&samples, 0.0).unwrap();
        let (mut braked, mut carried) = (0, 0);
        for k in 1..nn {
            for (sign, ours) in [(-1.0, hi[k]), (1.0, lo[k])] {
                lp.c.iter_mut().for_each(|c| *c = 0.0);
                lp.c[k] = sign;
                let (x, status, _) = solve_clarabel(&lp, false).unwrap();
                assert_eq!(status, PlanStatus::Solved);
                assert!((ours - x[k]).abs() < 1e-6 * peak, "node {k}: ours {ours}, Clarabel's LP {}", x[k]);
                // The banded interior point on the same linear program.
                let banded = cone::solve(&lp);
                assert!(banded.converged, "node {k}: the banded LP did not converge");
                assert!(
                    (banded.x[k] - x[k]).abs() < 1e-6 * peak,
                    "node {k}: banded {}, Clarabel {}",
                    banded.x[k],
                    x[k]
                );
            }
            braked += usize::from(controllable[k] < 0.999 * samples.b_max[k]);
            carried += usize::from(hi[k] < 0.999 * controllable[k]);
        }
        // Not the trivial sets: the look-ahead lowers the tops of the controllable sets, and
        // the reach from the start lowers them further.
        assert!(braked > 0 && carried > 0, "{braked} tops braked, {carried} limited by the start");
    }
}
