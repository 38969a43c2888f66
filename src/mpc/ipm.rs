//! A primal–dual interior-point method for the stage-wise QP of [`super::ocp`], after the
//! structure-exploiting solvers of acados/HPIPM: Mehrotra's predictor–corrector, each Newton
//! system solved by a Riccati recursion over the stages (`O(K)` work with 3 × 3 blocks), the
//! factorisation shared by the predictor and the corrector.
//!
//! With slacks `t ≥ 0` and multipliers `λ ≥ 0` for the rows `G z + t = b`, one iteration solves
//!
//! ```text
//! (H + Gᵀ Σ G) Δz + Eᵀ π = −(∇ℓ(z) + Gᵀ λ) − Gᵀ T⁻¹ (Λ r_p − r_c),    E Δz = −r_e,
//! Δt = −r_p − G Δz,      Δλ = T⁻¹ (−r_c − Λ Δt),      Σ = Λ T⁻¹
//! ```
//!
//! (`r_p = G z + t − b`, `r_c = Λ t − σ μ` plus Mehrotra's second-order term in the corrector)
//! as the linear–quadratic regulator problem it is. The iteration count is bounded by
//! [`IpmSettings::max_iterations`] (the work of a cycle is bounded by construction); the
//! iteration stops earlier when the complementarity and the primal residual are below the
//! tolerance. Everything is allocated in [`Ipm::new`].

use super::ocp::{Muu, Mux, Mxx, Ocp, Vu, Vx, NU};
use nalgebra::Cholesky;

/// Settings of the interior point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IpmSettings {
    /// Iterations at most.
    pub max_iterations: usize,
    /// Stop when the average complementarity `tᵀλ/m` and the primal residual are below this.
    pub tolerance: f64,
}

impl Default for IpmSettings {
    fn default() -> Self {
        Self { max_iterations: 20, tolerance: 1e-9 }
    }
}

/// The outcome of a solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IpmReport {
    /// Iterations made.
    pub iterations: u32,
    /// Final average complementarity.
    pub mu: f64,
    /// Final largest primal residual `|G z + t − b|`.
    pub primal_residual: f64,
    /// Converged to the tolerance.
    pub converged: bool,
}

/// The solver and its workspace.
#[derive(Debug, Clone)]
pub struct Ipm {
    k: usize,
    m: usize,
    /// Solution: states, `K + 1`.
    pub x: Vec<Vx>,
    /// Solution: inputs, `K`.
    pub w: Vec<Vu>,
    /// Row multipliers `λ` (stage `j`, row `r` at `j m + r`).
    pub lam: Vec<f64>,
    t: Vec<f64>,
    rp: Vec<f64>,
    rc: Vec<f64>,
    dt: Vec<f64>,
    dl: Vec<f64>,
    dt_aff: Vec<f64>,
    dl_aff: Vec<f64>,
    sig: Vec<f64>,
    dx: Vec<Vx>,
    dw: Vec<Vu>,
    p: Vec<Mxx>,
    pv: Vec<Vx>,
    kk: Vec<Mux>,
    kv: Vec<Vu>,
    quu: Vec<Muu>,
    hxx: Vec<Mxx>,
    hwx: Vec<Mux>,
    hww: Vec<Muu>,
    settings: IpmSettings,
}

impl Ipm {
    /// For `k` stages of at most `m` rows each.
    pub fn new(k: usize, m: usize, settings: IpmSettings) -> Self {
        let z = |n: usize| vec![0.0; n];
        let rows = (k + 1) * m;
        Self {
            k,
            m,
            x: vec![Vx::zeros(); k + 1],
            w: vec![Vu::zeros(); k],
            lam: z(rows),
            t: z(rows),
            rp: z(rows),
            rc: z(rows),
            dt: z(rows),
            dl: z(rows),
            dt_aff: z(rows),
            dl_aff: z(rows),
            sig: z(rows),
            dx: vec![Vx::zeros(); k + 1],
            dw: vec![Vu::zeros(); k],
            p: vec![Mxx::zeros(); k + 1],
            pv: vec![Vx::zeros(); k + 1],
            kk: vec![Mux::zeros(); k],
            kv: vec![Vu::zeros(); k],
            quu: vec![Muu::zeros(); k],
            hxx: vec![Mxx::zeros(); k + 1],
            hwx: vec![Mux::zeros(); k + 1],
            hww: vec![Muu::zeros(); k + 1],
            settings,
        }
    }

    /// Settings in use.
    pub fn settings(&self) -> &IpmSettings {
        &self.settings
    }

    fn input(&self, j: usize) -> Vu {
        if j < self.k {
            self.w[j]
        } else {
            Vu::zeros()
        }
    }

    /// Solves `qp` from the inputs `w0` (states simulated from them). Allocation-free.
    ///
    /// # Panics
    /// When `qp` does not have the horizon or row capacity of [`Ipm::new`].
    pub fn solve(&mut self, qp: &Ocp, w0: &[Vu]) -> IpmReport {
        let (k, m) = (self.k, self.m);
        assert!(qp.horizon() == k && qp.stages.iter().all(|s| s.rows.len() <= m), "ipm: problem size");
        self.w.copy_from_slice(&w0[..k]);
        qp.simulate(&self.w, &mut self.x);
        // Infeasible start: slacks at least 1, multipliers 1/t.
        let mut rows = 0usize;
        for (j, s) in qp.stages.iter().enumerate() {
            let wj = self.input(j);
            for (r, row) in s.rows.iter().enumerate() {
                let i = j * m + r;
                let g = row.cx.dot(&self.x[j]) + row.cw.dot(&wj);
                self.t[i] = (row.b - g).max(1.0);
                self.lam[i] = 1.0 / self.t[i];
                rows += 1;
            }
        }
        let mut report = IpmReport::default();
        if rows == 0 {
            // Unconstrained: one Newton step is exact.
            self.residuals(qp);
            self.factor(qp);
            self.direction(qp, false, 0.0);
            self.step(qp, 1.0);
            report.converged = true;
            return report;
        }
        for it in 0..self.settings.max_iterations {
            let (mu, res) = self.residuals(qp);
            report = IpmReport { iterations: it as u32, mu, primal_residual: res, converged: false };
            if mu <= self.settings.tolerance && res <= self.settings.tolerance {
                report.converged = true;
                return report;
            }
            self.factor(qp);
            // Predictor (affine scaling).
            self.direction(qp, false, 0.0);
            let alpha = self.max_step(qp);
            let mut gap = 0.0;
            for (j, s) in qp.stages.iter().enumerate() {
                for r in 0..s.rows.len() {
                    let i = j * m + r;
                    gap += (self.t[i] + alpha * self.dt[i]) * (self.lam[i] + alpha * self.dl[i]);
                }
            }
            let sigma = (gap / rows as f64 / mu.max(1e-300)).powi(3).min(1.0);
            // Corrector: centring and Mehrotra's second-order term.
            self.dt_aff.copy_from_slice(&self.dt);
            self.dl_aff.copy_from_slice(&self.dl);
            self.direction(qp, true, sigma * mu);
            let alpha = (0.995 * self.max_step(qp)).min(1.0);
            self.step(qp, alpha);
        }
        let (mu, res) = self.residuals(qp);
        report.iterations = self.settings.max_iterations as u32;
        report.mu = mu;
        report.primal_residual = res;
        report.converged = mu <= self.settings.tolerance && res <= self.settings.tolerance;
        report
    }

    /// Primal residuals `r_p` and `Σ`; returns the average complementarity and `max |r_p|`.
    fn residuals(&mut self, qp: &Ocp) -> (f64, f64) {
        let m = self.m;
        let (mut gap, mut res, mut rows) = (0.0, 0.0f64, 0usize);
        for (j, s) in qp.stages.iter().enumerate() {
            let wj = self.input(j);
            for (r, row) in s.rows.iter().enumerate() {
                let i = j * m + r;
                let g = row.cx.dot(&self.x[j]) + row.cw.dot(&wj);
                self.rp[i] = g + self.t[i] - row.b;
                self.sig[i] = self.lam[i] / self.t[i];
                gap += self.lam[i] * self.t[i];
                res = res.max(self.rp[i].abs());
                rows += 1;
            }
        }
        (if rows > 0 { gap / rows as f64 } else { 0.0 }, res)
    }

    /// The Riccati factorisation of `H + Gᵀ Σ G` over the dynamics.
    fn factor(&mut self, qp: &Ocp) {
        let (k, m) = (self.k, self.m);
        for (j, s) in qp.stages.iter().enumerate() {
            let (mut hxx, mut hwx, mut hww) = (s.hxx, s.hwx, s.hww);
            for (r, row) in s.rows.iter().enumerate() {
                let sg = self.sig[j * m + r];
                hxx += row.cx * row.cx.transpose() * sg;
                hwx += row.cw * row.cx.transpose() * sg;
                hww += row.cw * row.cw.transpose() * sg;
            }
            self.hxx[j] = hxx;
            self.hwx[j] = hwx;
            self.hww[j] = hww;
        }
        self.p[k] = self.hxx[k];
        for j in (0..k).rev() {
            let s = &qp.stages[j];
            let pa = self.p[j + 1] * s.a;
            let pb = self.p[j + 1] * s.b;
            let qxx = self.hxx[j] + s.a.transpose() * pa;
            let qwx = self.hwx[j] + s.b.transpose() * pa;
            let mut qww = self.hww[j] + s.b.transpose() * pb;
            // A tiny regularisation keeps the input block definite (slack inputs with only
            // linear cost at a fully inactive row set).
            for d in 0..NU {
                qww[(d, d)] += 1e-12;
            }
            let chol = Cholesky::new(qww).unwrap_or_else(|| {
                let mut reg = qww;
                let scale = (0..NU).fold(1e-9f64, |a, d| a.max(qww[(d, d)].abs()));
                for d in 0..NU {
                    reg[(d, d)] += 1e-8 * scale;
                }
                Cholesky::new(reg).unwrap_or_else(|| Cholesky::new(Muu::identity()).expect("identity"))
            });
            let kk = -chol.solve(&qwx);
            let mut p = qxx + qwx.transpose() * kk;
            p = 0.5 * (p + p.transpose());
            self.quu[j] = chol.l();
            self.kk[j] = kk;
            self.p[j] = p;
        }
    }

    /// One Newton direction: the affine one (`corrector = false`, `r_c = Λ t`) or the corrector
    /// (`r_c = Λ t + Δt_aff Δλ_aff − target`).
    fn direction(&mut self, qp: &Ocp, corrector: bool, target: f64) {
        let (k, m) = (self.k, self.m);
        for (j, s) in qp.stages.iter().enumerate() {
            for r in 0..s.rows.len() {
                let i = j * m + r;
                let mut rc = self.lam[i] * self.t[i];
                if corrector {
                    rc += self.dt_aff[i] * self.dl_aff[i] - target;
                }
                self.rc[i] = rc;
            }
        }
        // Backward pass of the linear terms.
        let grad = |me: &Self, j: usize| -> (Vx, Vu) {
            let s = &qp.stages[j];
            let (xj, wj) = (me.x[j], me.input(j));
            let mut gx = s.hxx * xj + s.hwx.transpose() * wj + s.gx;
            let mut gw = s.hww * wj + s.hwx * xj + s.gw;
            for (r, row) in s.rows.iter().enumerate() {
                let i = j * m + r;
                let v = me.lam[i] + (me.lam[i] * me.rp[i] - me.rc[i]) / me.t[i];
                gx += row.cx * v;
                gw += row.cw * v;
            }
            (gx, gw)
        };
        let (gx, _) = grad(self, k);
        self.pv[k] = gx;
        for j in (0..k).rev() {
            let s = &qp.stages[j];
            let d = s.a * self.x[j] + s.b * self.w[j] + s.c - self.x[j + 1];
            let next = self.p[j + 1] * d + self.pv[j + 1];
            let (gx, gw) = grad(self, j);
            let qx = gx + s.a.transpose() * next;
            let qw = gw + s.b.transpose() * next;
            let l = self.quu[j];
            let y = l.solve_lower_triangular(&qw).unwrap_or_else(Vu::zeros);
            let kv = -l.transpose().solve_upper_triangular(&y).unwrap_or_else(Vu::zeros);
            self.kv[j] = kv;
            self.pv[j] = qx + self.kk[j].transpose() * qw;
        }
        // Forward pass.
        self.dx[0] = Vx::zeros();
        for j in 0..k {
            let s = &qp.stages[j];
            let d = s.a * self.x[j] + s.b * self.w[j] + s.c - self.x[j + 1];
            self.dw[j] = self.kk[j] * self.dx[j] + self.kv[j];
            self.dx[j + 1] = s.a * self.dx[j] + s.b * self.dw[j] + d;
        }
        for (j, s) in qp.stages.iter().enumerate() {
            let dwj = if j < k { self.dw[j] } else { Vu::zeros() };
            for (r, row) in s.rows.iter().enumerate() {
                let i = j * m + r;
                let dg = row.cx.dot(&self.dx[j]) + row.cw.dot(&dwj);
                self.dt[i] = -self.rp[i] - dg;
                self.dl[i] = (-self.rc[i] - self.lam[i] * self.dt[i]) / self.t[i];
            }
        }
    }

    /// The largest step in `[0, 1]` keeping `t, λ ≥ 0`.
    fn max_step(&self, qp: &Ocp) -> f64 {
        let m = self.m;
        let mut a: f64 = 1.0;
        for (j, s) in qp.stages.iter().enumerate() {
            for r in 0..s.rows.len() {
                let i = j * m + r;
                if self.dt[i] < 0.0 {
                    a = a.min(-self.t[i] / self.dt[i]);
                }
                if self.dl[i] < 0.0 {
                    a = a.min(-self.lam[i] / self.dl[i]);
                }
            }
        }
        a
    }

    fn step(&mut self, qp: &Ocp, alpha: f64) {
        let (k, m) = (self.k, self.m);
        for j in 0..k {
            self.w[j] += self.dw[j] * alpha;
        }
        for j in 0..=k {
            self.x[j] += self.dx[j] * alpha;
        }
        for (j, s) in qp.stages.iter().enumerate() {
            for r in 0..s.rows.len() {
                let i = j * m + r;
                self.t[i] = (self.t[i] + alpha * self.dt[i]).max(1e-300);
                self.lam[i] = (self.lam[i] + alpha * self.dl[i]).max(1e-300);
            }
        }
    }
}
