//! The stage-wise QP of [`super::ocp`] on OSQP 0.6.3, sparse: the reference engine the
//! interior point of [`super::ipm`] is checked against, and a selectable engine of the
//! controller (`controller.qp_solver = "osqp"`).
//!
//! Variables `z = (w_0, x_1, w_1, …, w_{K−1}, x_K)` (`x_0` is data); the dynamics as
//! equality rows, every stage row as `−∞ ≤ c·z ≤ b`. The sparsity pattern depends only on `K`
//! and the rows per stage (every coefficient a structural entry, zero or not), so a cycle only
//! updates values: the cost's linear term, the bounds and `A`'s values (OSQP refactors its KKT
//! system then). No allocation after set-up.

use super::ocp::{Ocp, Vu, Vx, NU, NX};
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
    /// Ruiz scaling iterations (0: off).
    pub scaling: u32,
    /// Initial ADMM step rho.
    pub rho: f64,
    /// Polish the solution (reference solves).
    pub polish: bool,
}

impl Default for QpSettings {
    fn default() -> Self {
        Self { eps_abs: 1e-6, eps_rel: 1e-6, max_iter: 4000, rho_interval: 25, scaling: 10, rho: 0.1, polish: false }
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

/// Column of `w_j`'s component `d`.
fn col_w(j: usize, d: usize) -> usize {
    j * (NX + NU) + d
}
/// Column of `x_j`'s component `d` (`j ≥ 1`).
fn col_x(j: usize, d: usize) -> usize {
    (j - 1) * (NX + NU) + NU + d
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
    pub w: Vec<Vu>,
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
        let nz = k * (NX + NU);
        let neq = k * NX;
        let nrow = neq + (k + 1) * m;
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
            w: vec![Vu::zeros(); k],
        })
    }

    /// Solves `qp` warm-started at the inputs `w0`. Allocation-free.
    ///
    /// # Errors
    /// [`QpFailure`] naming why no usable solution exists.
    pub fn solve(&mut self, qp: &Ocp, w0: &[Vu]) -> Result<(), QpFailure> {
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
        qp.simulate(w0, &mut self.x);
        for j in 0..self.k {
            for d in 0..NU {
                self.z0[col_w(j, d)] = w0[j][d];
            }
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
            for d in 0..NU {
                self.w[j][d] = z[col_w(j, d)];
            }
            for d in 0..NX {
                self.x[j + 1][d] = z[col_x(j + 1, d)];
            }
        }
        Ok(())
    }
}

/// Solves `qp` once with OSQP to high accuracy (polished): the reference the interior point
/// is tested against. Returns states and inputs.
///
/// # Errors
/// As [`OsqpQp::solve`], or the set-up error.
pub fn reference_solve(qp: &Ocp) -> Result<(Vec<Vx>, Vec<Vu>), String> {
    let m = qp.stages.iter().map(|s| s.rows.len()).max().unwrap_or(0);
    let settings =
        QpSettings { eps_abs: 1e-8, eps_rel: 1e-8, max_iter: 1_000_000, polish: true, ..QpSettings::default() };
    let mut s = OsqpQp::new(qp, m, &settings)?;
    let w0 = vec![Vu::zeros(); qp.horizon()];
    s.solve(qp, &w0).map_err(|e| format!("OSQP: {e:?}"))?;
    Ok((s.x.clone(), s.w.clone()))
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
    // Cost: stage j's blocks on (x_j, w_j); x_0 is data (its terms become linear in w_0).
    for j in 0..=k {
        let s = &qp.stages[j];
        if j < k {
            for r in 0..NU {
                for c in r..NU {
                    pt.push((col_w(j, r), col_w(j, c), s.hww[(r, c)]));
                }
                q[col_w(j, r)] += s.gw[r];
            }
        }
        if j == 0 {
            let lin = s.hwx * x0;
            for r in 0..NU {
                q[col_w(0, r)] += lin[r];
            }
            continue;
        }
        for r in 0..NX {
            for c in r..NX {
                pt.push((col_x(j, r), col_x(j, c), s.hxx[(r, c)]));
            }
            q[col_x(j, r)] += s.gx[r];
        }
        if j < k {
            // wᵀ Hwx x: in the upper triangle at (x_j, w_j) (x_j's columns come before w_j's).
            for r in 0..NU {
                for c in 0..NX {
                    pt.push((col_x(j, c), col_w(j, r), s.hwx[(r, c)]));
                }
            }
        }
    }
    // Dynamics: x_{j+1} − A x_j − B w_j = c_j (+ A x_0 for j = 0).
    for j in 0..k {
        let s = &qp.stages[j];
        for r in 0..NX {
            let row = j * NX + r;
            at.push((row, col_x(j + 1, r), 1.0));
            for c in 0..NU {
                at.push((row, col_w(j, c), -s.b[(r, c)]));
            }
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
    // Stage rows, padded to m per stage.
    for j in 0..=k {
        let s = &qp.stages[j];
        for r in 0..m {
            let row = k * NX + j * m + r;
            let (cx, cw, b) = s.rows.get(r).map_or((Vx::zeros(), Vu::zeros(), INF), |r| (r.cx, r.cw, r.b));
            let mut rhs = b.min(INF);
            if j < k {
                for c in 0..NU {
                    at.push((row, col_w(j, c), cw[c]));
                }
            }
            if j == 0 {
                rhs -= cx.dot(&x0);
            } else {
                for c in 0..NX {
                    at.push((row, col_x(j, c), cx[c]));
                }
            }
            l[row] = -INF;
            u[row] = rhs;
        }
    }
}
