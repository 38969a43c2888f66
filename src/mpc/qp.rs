//! The stage-wise QP of [`super::ocp`] on OSQP 0.6.3, sparse: the reference engine the
//! interior point of [`super::ipm`] is checked against, and a selectable engine of the
//! controller (`controller.qp_solver = "osqp"`).
//!
//! Variables `z = (u_0, x_1, u_1, …, u_{K−1}, x_K, s)` (`x_0` is data; `s` one slack per row
//! slot); the dynamics as equality rows, every stage row as `−∞ ≤ c·z − s ≤ b`, and the slacks'
//! bounds `0 ≤ s ≤ ∞` (soft rows) or `0 ≤ s ≤ 0` (hard rows, padding). The sparsity pattern
//! depends only on `K` and the rows per stage (every coefficient a structural entry, zero or
//! not), so a cycle only updates values: the cost, the bounds and `A`'s values (OSQP refactors
//! its KKT system then). No allocation after set-up.

use super::ocp::{Ocp, Vx, NX};
use osqp::{CscMatrix, Problem, Settings, Status};
use std::borrow::Cow;

const INF: f64 = 1e30;

/// OSQP settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSettings {
    /// Absolute tolerance.
    pub eps_abs: f64,
    /// Relative tolerance.
    pub eps_rel: f64,
    /// Iteration limit per solve.
    pub max_iter: u32,
    /// Iterations between rho adaptations (fixed: deterministic).
    pub rho_interval: u32,
    /// Ruiz scaling iterations (0: off, the default: the OCP's variables are scaled already, and
    /// Ruiz equilibration of its soft rows stalls OSQP).
    pub scaling: u32,
    /// Initial ADMM step rho.
    pub rho: f64,
    /// Polish the solution (reference solves).
    pub polish: bool,
}

impl Default for QpSettings {
    fn default() -> Self {
        Self { eps_abs: 1e-6, eps_rel: 1e-6, max_iter: 4000, rho_interval: 25, scaling: 0, rho: 0.1, polish: false }
    }
}

/// Why OSQP gave no usable solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpFailure {
    /// OSQP reported primal or dual infeasibility.
    Infeasible,
    /// The iteration limit was reached before the tolerances.
    NotConverged,
    /// Non-finite data or solution, or a failed set-up.
    Invalid,
}

/// A sparse matrix in CSC with a map from the triplet order to its data slots.
#[derive(Debug, Clone)]
struct Csc {
    rows: usize,
    cols: usize,
    indptr: Vec<usize>,
    indices: Vec<usize>,
    data: Vec<f64>,
    slot: Vec<usize>,
}

impl Csc {
    fn new(rows: usize, cols: usize, trip: &[(usize, usize, f64)]) -> Self {
        let mut order: Vec<usize> = (0..trip.len()).collect();
        order.sort_by_key(|&t| (trip[t].1, trip[t].0));
        let mut indptr = vec![0; cols + 1];
        let (mut indices, mut data, mut slot) = (Vec::new(), Vec::new(), vec![0; trip.len()]);
        for (pos, &t) in order.iter().enumerate() {
            indices.push(trip[t].0);
            data.push(trip[t].2);
            indptr[trip[t].1 + 1] += 1;
            slot[t] = pos;
        }
        for c in 0..cols {
            indptr[c + 1] += indptr[c];
        }
        Self { rows, cols, indptr, indices, data, slot }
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

/// Column of `u_j`.
fn col_u(j: usize) -> usize {
    j * (NX + 1)
}
/// Column of `x_j`'s component `d` (`j ≥ 1`).
fn col_x(j: usize, d: usize) -> usize {
    (j - 1) * (NX + 1) + 1 + d
}
/// Column of the slack of row slot `r` of stage `j`.
fn col_s(k: usize, m: usize, j: usize, r: usize) -> usize {
    k * (NX + 1) + j * m + r
}

/// The QP on OSQP for a fixed horizon and row count per stage.
pub struct OsqpQp {
    k: usize,
    m: usize,
    p: Csc,
    a: Csc,
    q: Vec<f64>,
    l: Vec<f64>,
    u: Vec<f64>,
    ptrip: Vec<(usize, usize, f64)>,
    atrip: Vec<(usize, usize, f64)>,
    z0: Vec<f64>,
    problem: Problem,
    /// OSQP iterations of the last solve.
    pub iterations: u32,
    /// States of the last solution (`K + 1`).
    pub x: Vec<Vx>,
    /// Inputs of the last solution (`K`).
    pub inputs: Vec<f64>,
}

impl std::fmt::Debug for OsqpQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OsqpQp").field("stages", &self.k).finish_non_exhaustive()
    }
}

impl OsqpQp {
    /// Sets OSQP up for problems shaped like `qp` (its horizon and `m` rows per stage; stages
    /// with fewer rows are padded with inactive ones).
    ///
    /// # Errors
    /// OSQP's set-up error, as text.
    pub fn new(qp: &Ocp, m: usize, settings: &QpSettings) -> Result<Self, String> {
        let k = qp.horizon();
        let nz = k * (NX + 1) + (k + 1) * m;
        let neq = k * NX;
        let nrow = neq + 2 * (k + 1) * m;
        let (mut ptrip, mut atrip) = (Vec::new(), Vec::new());
        let (mut q, mut l, mut u) = (vec![0.0; nz], vec![0.0; nrow], vec![0.0; nrow]);
        fill(qp, m, &mut ptrip, &mut atrip, &mut q, &mut l, &mut u);
        let p = Csc::new(nz, nz, &ptrip);
        let a = Csc::new(nrow, nz, &atrip);
        let s = Settings::default()
            .verbose(false)
            .polish(settings.polish)
            .warm_start(true)
            .eps_abs(settings.eps_abs)
            .eps_rel(settings.eps_rel)
            .max_iter(settings.max_iter)
            .scaling(if settings.scaling > 0 { Some(settings.scaling) } else { None })
            .rho(settings.rho)
            .adaptive_rho_interval(Some(settings.rho_interval))
            .eps_prim_inf(1e-9)
            .eps_dual_inf(1e-9);
        let problem = Problem::new(p.view(), &q, a.view(), &l, &u, &s).map_err(|e| format!("OSQP set-up: {e:?}"))?;
        Ok(Self {
            k,
            m,
            p,
            a,
            q,
            l,
            u,
            ptrip,
            atrip,
            z0: vec![0.0; nz],
            problem,
            iterations: 0,
            x: vec![Vx::zeros(); k + 1],
            inputs: vec![0.0; k],
        })
    }

    /// Solves `qp` warm-started at the inputs `u0`. Allocation-free.
    ///
    /// # Errors
    /// [`QpFailure`] naming why no usable solution exists.
    pub fn solve(&mut self, qp: &Ocp, u0: &[f64]) -> Result<(), QpFailure> {
        self.ptrip.clear();
        self.atrip.clear();
        fill(qp, self.m, &mut self.ptrip, &mut self.atrip, &mut self.q, &mut self.l, &mut self.u);
        let finite = self.q.iter().chain(self.ptrip.iter().map(|t| &t.2)).chain(self.atrip.iter().map(|t| &t.2));
        if !finite.into_iter().all(|v| v.is_finite()) || self.l.iter().zip(&self.u).any(|(l, u)| !(l <= u)) {
            return Err(QpFailure::Invalid);
        }
        for (t, v) in self.ptrip.iter().enumerate() {
            self.p.data[self.p.slot[t]] = v.2;
        }
        for (t, v) in self.atrip.iter().enumerate() {
            self.a.data[self.a.slot[t]] = v.2;
        }
        self.problem.update_P_A(self.p.view(), self.a.view());
        self.problem.update_lin_cost(&self.q);
        self.problem.update_bounds(&self.l, &self.u);
        // Warm start: the inputs and the states they give.
        qp.simulate(u0, &mut self.x);
        self.z0.fill(0.0);
        for j in 0..self.k {
            self.z0[col_u(j)] = u0[j];
            for d in 0..NX {
                self.z0[col_x(j + 1, d)] = self.x[j + 1][d];
            }
        }
        self.problem.warm_start_x(&self.z0);
        let status = self.problem.solve();
        self.iterations = status.iter();
        let sol = match status {
            Status::Solved(s) | Status::SolvedInaccurate(s) => s,
            Status::MaxIterationsReached(_) => return Err(QpFailure::NotConverged),
            Status::PrimalInfeasible(_)
            | Status::PrimalInfeasibleInaccurate(_)
            | Status::DualInfeasible(_)
            | Status::DualInfeasibleInaccurate(_) => return Err(QpFailure::Infeasible),
            _ => return Err(QpFailure::Invalid),
        };
        let z = sol.x();
        if !z.iter().all(|v| v.is_finite()) {
            return Err(QpFailure::Invalid);
        }
        self.x[0] = qp.x0;
        for j in 0..self.k {
            self.inputs[j] = z[col_u(j)];
            for d in 0..NX {
                self.x[j + 1][d] = z[col_x(j + 1, d)];
            }
        }
        Ok(())
    }
}

/// Solves `qp` with OSQP as accurately as it gets (polished): the reference the interior point
/// is tested against. Returns the inputs and the states they give.
///
/// # Errors
/// As [`OsqpQp::solve`], or the set-up error.
pub fn reference_solve(qp: &Ocp) -> Result<(Vec<Vx>, Vec<f64>), String> {
    let m = qp.max_rows();
    let u0 = vec![0.0; qp.horizon()];
    // ADMM stalls on some of these exact-penalty QPs at one setting and converges at another:
    // several tolerances and ρ-adaptation intervals, each polished. The best objective among
    // the solutions that hold the hard rows to 1e-6; when none does, the least violating one (a
    // lower objective bought with a violation is not the better reference: with large
    // multipliers a 1e-5 violation moves the inputs by percent).
    // (holds the hard rows to 1e-6, objective, violation, states, inputs)
    type Candidate = (bool, f64, f64, Vec<Vx>, Vec<f64>);
    let mut best: Option<Candidate> = None;
    let mut last = String::from("no setting tried");
    for (eps, rho_interval) in [(1e-8, 1000), (1e-6, 1000), (1e-6, 100), (1e-5, 25), (1e-5, 100)] {
        let settings = QpSettings {
            eps_abs: eps,
            eps_rel: eps,
            max_iter: 50_000,
            polish: true,
            rho_interval,
            ..QpSettings::default()
        };
        let mut s = OsqpQp::new(qp, m, &settings)?;
        // Judged on the states its inputs give (ADMM leaves a residual in the dynamics rows).
        let mut x = vec![Vx::zeros(); qp.horizon() + 1];
        match s.solve(qp, &u0) {
            Ok(()) => {
                qp.simulate(&s.inputs, &mut x);
                let v = qp.max_violation(&x, &s.inputs, false);
                if !(v <= 1e-4) {
                    last = format!("OSQP at {eps:e}: hard rows violated by {v:e}");
                    continue;
                }
                let (held, f) = (v <= 1e-6, qp.objective(&x, &s.inputs));
                let better = match &best {
                    None => true,
                    Some((bh, bf, bv, _, _)) => match (held, *bh) {
                        (true, false) => true,
                        (false, true) => false,
                        (true, true) => f < *bf,
                        (false, false) => v < *bv,
                    },
                };
                if better {
                    best = Some((held, f, v, x, s.inputs.clone()));
                }
            }
            Err(e) => last = format!("OSQP at {eps:e}: {e:?}"),
        }
    }
    best.map(|(_, _, _, x, u)| (x, u)).ok_or(last)
}

/// The triplets of `P` (upper triangle) and `A`, the linear cost and the bounds, always in the
/// same order (so the CSC slots of [`Csc::slot`] stay valid).
fn fill(
    qp: &Ocp,
    m: usize,
    pt: &mut Vec<(usize, usize, f64)>,
    at: &mut Vec<(usize, usize, f64)>,
    q: &mut [f64],
    l: &mut [f64],
    u: &mut [f64],
) {
    let k = qp.horizon();
    q.fill(0.0);
    let x0 = qp.x0;
    // Cost: stage j's blocks on (x_j, u_j); x_0 is data (its terms become linear in u_0).
    for j in 0..=k {
        let s = &qp.stages[j];
        if j < k {
            pt.push((col_u(j), col_u(j), s.huu));
            q[col_u(j)] += s.gu;
        }
        if j == 0 {
            q[col_u(0)] += s.hux.dot(&x0);
            continue;
        }
        for r in 0..NX {
            for c in r..NX {
                pt.push((col_x(j, r), col_x(j, c), s.hxx[(r, c)]));
            }
            q[col_x(j, r)] += s.gx[r];
        }
        if j < k {
            // u hᵀ x: in the upper triangle at (x_j, u_j) (x_j's columns come before u_j's).
            for c in 0..NX {
                pt.push((col_x(j, c), col_u(j), s.hux[c]));
            }
        }
    }
    // Slacks: ρ₂ on the diagonal, ρ₁ linear (0 for hard rows and padding, fixed at 0).
    for j in 0..=k {
        for r in 0..m {
            let pen = qp.stages[j].rows.get(r).and_then(|row| row.soft);
            let c = col_s(k, m, j, r);
            pt.push((c, c, pen.map_or(0.0, |p| p.quadratic)));
            q[c] = pen.map_or(0.0, |p| p.linear);
        }
    }
    // Dynamics: x_{j+1} − A x_j − b u_j = c_j (+ A x_0 for j = 0).
    for j in 0..k {
        let s = &qp.stages[j];
        for r in 0..NX {
            let row = j * NX + r;
            at.push((row, col_x(j + 1, r), 1.0));
            at.push((row, col_u(j), -s.b[r]));
            let mut rhs = s.c[r];
            if j == 0 {
                rhs += (s.a * x0)[r];
            } else {
                for c in 0..NX {
                    at.push((row, col_x(j, c), -s.a[(r, c)]));
                }
            }
            l[row] = rhs;
            u[row] = rhs;
        }
    }
    // Stage rows c·z − s ≤ b, padded to m per stage, and the slacks' bounds.
    for j in 0..=k {
        let s = &qp.stages[j];
        for r in 0..m {
            let row = k * NX + j * m + r;
            let bound = k * NX + (k + 1) * m + j * m + r;
            let given = s.rows.get(r);
            let (cx, cu, b) = given.map_or((Vx::zeros(), 0.0, INF), |r| (r.cx, r.cu, r.b));
            let mut rhs = b.min(INF);
            if j < k {
                at.push((row, col_u(j), cu));
            }
            if j == 0 {
                rhs -= cx.dot(&x0);
            } else {
                for c in 0..NX {
                    at.push((row, col_x(j, c), cx[c]));
                }
            }
            let sc = col_s(k, m, j, r);
            at.push((row, sc, -1.0));
            l[row] = -INF;
            u[row] = rhs;
            at.push((bound, sc, 1.0));
            l[bound] = 0.0;
            u[bound] = if given.is_some_and(|r| r.soft.is_some()) { INF } else { 0.0 };
        }
    }
}
