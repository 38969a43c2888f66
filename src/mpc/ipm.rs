//! A primal–dual interior-point method for the stage-wise QP of [`super::ocp`], after the
//! structure-exploiting solvers of acados/HPIPM: Mehrotra's predictor–corrector, each Newton
//! system solved by a Riccati recursion over the stages (`O(K)` work: 3 × 3 blocks and a scalar
//! input), the factorisation shared by the predictor and the corrector, and the soft rows'
//! slacks eliminated row by row (as HPIPM does) so they never enter the recursion.
//!
//! A row `g(z) = c_xᵀ x + c_u u ≤ b + s` gets the slack `t ≥ 0` (`g − s + t = b`, multiplier
//! `λ`); a soft row's `s ≥ 0` gets `t̃ = s ≥ 0` (multiplier `λ̃`) and the stationarity
//! `ρ₁ + ρ₂ s − λ − λ̃ = 0`. With `Σ = λ/t`, `Σ̃ = λ̃/t̃` and `D = ρ₂ + Σ + Σ̃`, eliminating
//! `Δs, Δt, Δt̃, Δλ, Δλ̃` leaves the row in the Newton system as
//!
//! ```text
//! Δλ = γ + Σ_eff Δg,     Σ_eff = Σ (ρ₂ + Σ̃) / D,     γ = −r_c/t + Σ r_p − Σ e / D,
//! e = −r_s − r_c/t + Σ r_p − r̃_c/t̃ + Σ̃ r̃_p
//! ```
//!
//! (a hard row: `Σ_eff = Σ`, `γ = −r_c/t + Σ r_p`), so each iteration solves
//! `(H + Gᵀ Σ_eff G) Δz = −(∇f + Gᵀ(λ + γ))` under the linearised dynamics — the
//! linear–quadratic regulator problem it is — and recovers the rest row by row
//! (`Δs = (e + Σ Δg)/D`, `Δt = −r_p − Δg + Δs`, `Δt̃ = −r̃_p + Δs`, `Δλ = −(r_c + λ Δt)/t`,
//! `Δλ̃ = −(r̃_c + λ̃ Δt̃)/t̃`). `r_c = λ t` in the predictor; the corrector adds Mehrotra's
//! `Δt_aff Δλ_aff − σ μ`.
//!
//! The iteration count is bounded by [`IpmSettings::max_iterations`] (the work of a cycle is
//! bounded by construction); the iteration stops earlier when the complementarity and the
//! residuals are below the tolerance. Everything is allocated in [`Ipm::new`].

use super::ocp::{Mxx, Ocp, Row, Vx};

/// Settings of the interior point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IpmSettings {
    /// Iterations at most.
    pub max_iterations: usize,
    /// Stop when the average complementarity and the residuals (the slack stationarity relative
    /// to `1 + ρ₁`) are below this.
    pub tolerance: f64,
}

impl Default for IpmSettings {
    fn default() -> Self {
        Self { max_iterations: 30, tolerance: 1e-9 }
    }
}

/// The outcome of a solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IpmReport {
    /// Iterations made.
    pub iterations: u32,
    /// Final average complementarity.
    pub mu: f64,
    /// Final largest residual (primal rows, slack stationarity).
    pub residual: f64,
    /// Converged to the tolerance.
    pub converged: bool,
    /// The Newton system broke down (a non-finite step): the iterate is the last finite one
    /// and not to be trusted as a solution.
    pub breakdown: bool,
}

/// Per-row iterates and Newton data.
#[derive(Debug, Clone, Copy, Default)]
struct RowVars {
    /// Slack of the row (`g − s + t = b`).
    t: f64,
    lam: f64,
    /// The soft row's own slack `s` and its bound's slack/multiplier.
    s: f64,
    tt: f64,
    ll: f64,
    /// Residuals.
    rp: f64,
    rpt: f64,
    rs: f64,
    /// Σ, Σ̃ and the reciprocals of `t`, `t̃`, D of the factorisation.
    sg: f64,
    sgt: f64,
    it: f64,
    itt: f64,
    id: f64,
    /// The direction and the predictor's (for the corrector's second-order term).
    e: f64,
    dt: f64,
    dl: f64,
    dtt: f64,
    dll: f64,
    ds: f64,
    dt_aff: f64,
    dl_aff: f64,
    dtt_aff: f64,
    dll_aff: f64,
}

/// The solver and its workspace.
#[derive(Debug, Clone)]
pub struct Ipm {
    k: usize,
    m: usize,
    /// Solution: states, `K + 1`.
    pub x: Vec<Vx>,
    /// Solution: inputs, `K`.
    pub u: Vec<f64>,
    v: Vec<RowVars>,
    dx: Vec<Vx>,
    du: Vec<f64>,
    /// The correction's unshifted direction.
    dx_base: Vec<Vx>,
    du_base: Vec<f64>,
    p: Vec<Mxx>,
    pv: Vec<Vx>,
    gain: Vec<Vx>,
    kv: Vec<f64>,
    quu: Vec<f64>,
    /// The cost's gradient at the iterate, per stage (state and input parts).
    cgx: Vec<Vx>,
    cgu: Vec<f64>,
    settings: IpmSettings,
}

impl Ipm {
    /// For `k` stages of at most `m` rows each.
    pub fn new(k: usize, m: usize, settings: IpmSettings) -> Self {
        Self {
            k,
            m,
            x: vec![Vx::zeros(); k + 1],
            u: vec![0.0; k],
            v: vec![RowVars::default(); (k + 1) * m],
            dx: vec![Vx::zeros(); k + 1],
            du: vec![0.0; k],
            dx_base: vec![Vx::zeros(); k + 1],
            du_base: vec![0.0; k],
            p: vec![Mxx::zeros(); k + 1],
            pv: vec![Vx::zeros(); k + 1],
            gain: vec![Vx::zeros(); k],
            kv: vec![0.0; k],
            quu: vec![0.0; k],
            cgx: vec![Vx::zeros(); k + 1],
            cgu: vec![0.0; k + 1],
            settings,
        }
    }

    /// Settings in use.
    pub fn settings(&self) -> &IpmSettings {
        &self.settings
    }

    fn input(&self, j: usize) -> f64 {
        if j < self.k {
            self.u[j]
        } else {
            0.0
        }
    }

    /// The slack `s` of row `r` of stage `j` at the last solution (0 for a hard row).
    pub fn slack(&self, j: usize, r: usize) -> f64 {
        self.v[j * self.m + r].s
    }

    /// The multiplier of row `r` of stage `j` at the last solution.
    pub fn multiplier(&self, j: usize, r: usize) -> f64 {
        self.v[j * self.m + r].lam
    }

    /// Solves `qp` from the inputs `u0` (states simulated from them). Allocation-free.
    ///
    /// # Panics
    /// When `qp` does not have the horizon or row capacity of [`Ipm::new`].
    pub fn solve(&mut self, qp: &Ocp, u0: &[f64]) -> IpmReport {
        let (k, m) = (self.k, self.m);
        assert!(qp.horizon() == k && qp.max_rows() <= m, "ipm: problem size");
        self.u.copy_from_slice(&u0[..k]);
        qp.simulate(&self.u, &mut self.x);
        let mut pairs = 0usize;
        for (j, s) in qp.stages.iter().enumerate() {
            let uj = self.input(j);
            for (r, row) in s.rows.iter().enumerate() {
                let g = row.value(&self.x[j], uj);
                let v = &mut self.v[j * m + r];
                *v = RowVars::default();
                match row.soft {
                    None => {
                        v.t = (row.b - g).max(1.0);
                        v.lam = 1.0 / v.t;
                        pairs += 1;
                    }
                    Some(p) => {
                        // The least slack, its bound's slack at least 1; the multipliers
                        // meet the slack's stationarity.
                        v.s = (g - row.b).max(0.0);
                        v.t = (row.b - g + v.s).max(1.0);
                        v.tt = v.s.max(1.0);
                        let total = p.linear + p.quadratic * v.s;
                        v.lam = (total / (v.t + v.tt)).max(1e-3);
                        v.ll = (total - v.lam).max(1e-3);
                        pairs += 2;
                    }
                }
            }
        }
        let mut report = IpmReport::default();
        if pairs == 0 {
            // Unconstrained: one Newton step is exact.
            self.residuals(qp);
            self.factor(qp);
            self.direction(qp, false, 0.0);
            self.step(qp, 1.0);
            report.converged = true;
            return report;
        }
        let npairs = pairs as f64;
        // Below 1e-13 the slacks' reciprocals would overflow: converged.
        let tol = self.settings.tolerance.max(1e-13);
        // The residuals once; a step of length α then scales them by 1 − α (the constraints
        // are linear), and the step returns the new complementarity.
        let (mut mu, mut res) = self.residuals(qp);
        for it in 0..self.settings.max_iterations {
            report = IpmReport { iterations: it as u32, mu, residual: res, converged: false, breakdown: false };
            if mu <= tol && res <= tol {
                report.converged = true;
                return report;
            }
            self.factor(qp);
            // Predictor (affine scaling).
            let alpha = self.direction(qp, false, 0.0);
            let mut gap = 0.0;
            for (j, s) in qp.stages.iter().enumerate() {
                let vars = &mut self.v[j * m..j * m + s.rows.len()];
                for (row, v) in s.rows.iter().zip(vars.iter_mut()) {
                    gap += (v.t + alpha * v.dt) * (v.lam + alpha * v.dl);
                    if row.soft.is_some() {
                        gap += (v.tt + alpha * v.dtt) * (v.ll + alpha * v.dll);
                    }
                    v.dt_aff = v.dt;
                    v.dl_aff = v.dl;
                    v.dtt_aff = v.dtt;
                    v.dll_aff = v.dll;
                }
            }
            let sigma = (gap / npairs / mu.max(1e-300)).powi(3).min(1.0);
            // Corrector: centring and Mehrotra's second-order term.
            // Fraction to the boundary: 0.995, closer to 1 as μ vanishes (IPOPT's rule).
            let tau = (1.0 - mu).clamp(0.995, 1.0 - 1e-9);
            let step = self.direction(qp, true, sigma * mu);
            // (`f64::min` would turn a NaN step into 1.)
            if !(step.is_finite() && gap.is_finite()) {
                // The factorisation broke down (a degenerate problem driven to tiny slacks):
                // keep the last iterate and say how far it got.
                report.iterations = it as u32;
                report.breakdown = true;
                return report;
            }
            let alpha = (tau * step).min(1.0);
            let gap = self.step(qp, alpha);
            mu = gap / npairs;
            res *= 1.0 - alpha;
        }
        report.iterations = self.settings.max_iterations as u32;
        report.mu = mu;
        report.residual = res;
        report.converged = mu <= tol && res <= tol;
        report
    }

    /// A second-order correction of the last solution (Nocedal & Wright, *Numerical
    /// Optimization*, §15.6 and §18.3): the rows' right-hand sides lowered by `shift` (row `r` of
    /// stage `j` at `shift[j * m + r]`, `m` the row capacity of [`Ipm::new`]; for nonlinear
    /// constraints, their residual at the solution beyond the linearised rows), the solution
    /// moved by its first-order response to the shift — the Newton system at the last iterate
    /// (its factorisation, so the active rows, with large `λ/t`, move by their shift and the
    /// inactive ones absorb it in their slacks) solved with and without the shift, and the
    /// difference taken, so that what the iterate still lacked of convergence does not enter.
    /// The step is taken in full in the inputs and states: the correction is a plan, not an
    /// iterate to continue from (a row the shift would newly violate stays where it is instead
    /// of cutting every other row's correction short). Returns false when the step is not
    /// finite (the solution is then unchanged). Allocation-free.
    ///
    /// # Panics
    /// When `shift` is shorter than the stages' rows.
    pub fn correct(&mut self, qp: &Ocp, shift: &[f64]) -> bool {
        let (k, m) = (self.k, self.m);
        let (mu, _) = self.residuals(qp);
        for (j, s) in qp.stages.iter().enumerate() {
            for v in &mut self.v[j * m..j * m + s.rows.len()] {
                v.dt_aff = 0.0;
                v.dl_aff = 0.0;
                v.dtt_aff = 0.0;
                v.dll_aff = 0.0;
            }
        }
        self.factor(qp);
        // `direction` overwrites the rows' `r_c` and direction fields, never `r_p` or the
        // iterate: the two solves differ in the shift alone.
        let base = self.direction(qp, true, mu);
        self.du_base.copy_from_slice(&self.du);
        self.dx_base.copy_from_slice(&self.dx);
        for (j, s) in qp.stages.iter().enumerate() {
            let vars = &mut self.v[j * m..j * m + s.rows.len()];
            for (r, v) in vars.iter_mut().enumerate() {
                v.rp += shift[j * m + r];
            }
        }
        let shifted = self.direction(qp, true, mu);
        if !(base.is_finite() && shifted.is_finite()) {
            return false;
        }
        if !self.du.iter().zip(&self.du_base).all(|(d, b)| (d - b).is_finite()) {
            return false;
        }
        for j in 0..k {
            self.u[j] += self.du[j] - self.du_base[j];
        }
        for j in 0..=k {
            self.x[j] += self.dx[j] - self.dx_base[j];
        }
        true
    }

    /// The residuals; returns the average complementarity and the largest residual.
    fn residuals(&mut self, qp: &Ocp) -> (f64, f64) {
        let m = self.m;
        let (mut gap, mut res, mut pairs) = (0.0, 0.0f64, 0usize);
        for (j, s) in qp.stages.iter().enumerate() {
            let (xj, uj) = (self.x[j], self.input(j));
            let vars = &mut self.v[j * m..j * m + s.rows.len()];
            for (row, v) in s.rows.iter().zip(vars.iter_mut()) {
                let g = row.value(&xj, uj);
                v.rp = g - v.s + v.t - row.b;
                gap += v.lam * v.t;
                res = res.max(v.rp.abs());
                pairs += 1;
                if let Some(p) = row.soft {
                    v.rpt = v.tt - v.s;
                    v.rs = p.linear + p.quadratic * v.s - v.lam - v.ll;
                    gap += v.ll * v.tt;
                    res = res.max(v.rpt.abs()).max(v.rs.abs() / (1.0 + p.linear));
                    pairs += 1;
                }
            }
        }
        (if pairs > 0 { gap / pairs as f64 } else { 0.0 }, res)
    }

    /// The Riccati factorisation of `H + Gᵀ Σ_eff G` over the dynamics, and the cost's
    /// gradient at the iterate.
    fn factor(&mut self, qp: &Ocp) {
        let (k, m) = (self.k, self.m);
        let reduced = |me: &mut Self, j: usize| -> (Mxx, Vx, f64) {
            let s = &qp.stages[j];
            let (xj, uj) = (me.x[j], me.input(j));
            me.cgx[j] = s.hxx * xj + s.hux * uj + s.gx;
            me.cgu[j] = s.huu * uj + s.hux.dot(&xj) + s.gu;
            let (mut hxx, mut hux, mut huu) = (s.hxx, s.hux, s.huu);
            let vars = &mut me.v[j * m..j * m + s.rows.len()];
            for (row, v) in s.rows.iter().zip(vars.iter_mut()) {
                v.it = 1.0 / v.t;
                v.sg = v.lam * v.it;
                let eff = match row.soft {
                    None => v.sg,
                    Some(p) => {
                        v.itt = 1.0 / v.tt;
                        v.sgt = v.ll * v.itt;
                        v.id = 1.0 / (p.quadratic + v.sg + v.sgt);
                        v.sg * (p.quadratic + v.sgt) * v.id
                    }
                };
                add_row(&mut hxx, &mut hux, &mut huu, row, eff);
            }
            (hxx, hux, huu)
        };
        let (hxx, _, _) = reduced(self, k);
        self.p[k] = hxx;
        for j in (0..k).rev() {
            let (hxx, hux, huu) = reduced(self, j);
            let s = &qp.stages[j];
            let pa = self.p[j + 1] * s.a;
            let pb = self.p[j + 1] * s.b;
            let qxx = hxx + s.a.transpose() * pa;
            let qxu = hux + s.a.transpose() * pb;
            let mut quu = huu + s.b.dot(&pb);
            // The input's curvature is positive (the input weights); guard against round-off.
            if !(quu > 1e-12 * (1.0 + huu.abs())) {
                quu = 1e-12 * (1.0 + huu.abs());
            }
            let gain = -qxu / quu;
            let p = qxx + qxu * gain.transpose();
            self.p[j] = 0.5 * (p + p.transpose());
            self.gain[j] = gain;
            self.quu[j] = quu;
        }
    }

    /// One Newton direction: the affine one (`corrector = false`, `r_c = Λ t`) or the corrector
    /// (`r_c = Λ t + Δt_aff Δλ_aff − target`). Returns the largest step in `[0, 1]` keeping the
    /// slacks and multipliers nonnegative — NaN when the direction is not finite (a factorisation
    /// broken down on a degenerate problem).
    fn direction(&mut self, qp: &Ocp, corrector: bool, target: f64) -> f64 {
        let (k, m) = (self.k, self.m);
        // The cost's gradient with every row's `λ + γ`.
        let grad = |me: &mut Self, j: usize| -> (Vx, f64) {
            let s = &qp.stages[j];
            let (mut gx, mut gu) = (me.cgx[j], me.cgu[j]);
            let vars = &mut me.v[j * m..j * m + s.rows.len()];
            for (row, v) in s.rows.iter().zip(vars.iter_mut()) {
                let mut rc = v.lam * v.t;
                if corrector {
                    rc += v.dt_aff * v.dl_aff - target;
                }
                let mut gam = -rc * v.it + v.sg * v.rp;
                if row.soft.is_some() {
                    let mut rct = v.ll * v.tt;
                    if corrector {
                        rct += v.dtt_aff * v.dll_aff - target;
                    }
                    v.e = -v.rs + gam - rct * v.itt + v.sgt * v.rpt;
                    gam -= v.sg * v.e * v.id;
                    // Keep r_c, r̃_c for the recovery (in dt, dtt until then).
                    v.dtt = rct;
                }
                v.dt = rc;
                let lin = v.lam + gam;
                gx += row.cx * lin;
                gu += row.cu * lin;
            }
            (gx, gu)
        };
        let (gx, _) = grad(self, k);
        self.pv[k] = gx;
        for j in (0..k).rev() {
            let s = &qp.stages[j];
            // The iterate meets the dynamics (simulated, then moved along directions that do):
            // no residual term.
            let next = self.pv[j + 1];
            let (gx, gu) = grad(self, j);
            let qx = gx + s.a.transpose() * next;
            let qu = gu + s.b.dot(&next);
            self.kv[j] = -qu / self.quu[j];
            self.pv[j] = qx + self.gain[j] * qu;
        }
        // Forward pass.
        self.dx[0] = Vx::zeros();
        for j in 0..k {
            let s = &qp.stages[j];
            self.du[j] = self.gain[j].dot(&self.dx[j]) + self.kv[j];
            self.dx[j + 1] = s.a * self.dx[j] + s.b * self.du[j];
        }
        // Row by row: the eliminated variables and the step to the boundary.
        // Four independent minima (t, λ, t̃, λ̃) keep the dependency chains short.
        let mut alpha = [1.0f64; 4];
        let mut sum = 0.0;
        // x + a dx ≥ 0 (dividing only where it binds).
        let limit = |a: &mut f64, x: f64, dx: f64| {
            if x + *a * dx < 0.0 {
                *a = -x / dx;
            }
        };
        for (j, s) in qp.stages.iter().enumerate() {
            let (dxj, duj) = (self.dx[j], if j < k { self.du[j] } else { 0.0 });
            let vars = &mut self.v[j * m..j * m + s.rows.len()];
            for (row, v) in s.rows.iter().zip(vars.iter_mut()) {
                let dg = row.value(&dxj, duj);
                let rc = v.dt;
                match row.soft {
                    None => {
                        v.ds = 0.0;
                        v.dt = -v.rp - dg;
                    }
                    Some(_) => {
                        let rct = v.dtt;
                        v.ds = (v.e + v.sg * dg) * v.id;
                        v.dt = -v.rp - dg + v.ds;
                        v.dtt = -v.rpt + v.ds;
                        v.dll = (-rct - v.ll * v.dtt) * v.itt;
                        limit(&mut alpha[2], v.tt, v.dtt);
                        limit(&mut alpha[3], v.ll, v.dll);
                    }
                }
                v.dl = (-rc - v.lam * v.dt) * v.it;
                sum += v.dl + v.dtt + v.dll;
                limit(&mut alpha[0], v.t, v.dt);
                limit(&mut alpha[1], v.lam, v.dl);
            }
        }
        if !sum.is_finite() {
            return f64::NAN;
        }
        alpha[0].min(alpha[1]).min(alpha[2]).min(alpha[3])
    }

    /// Takes the step `alpha`; returns the new complementarity `Σ tλ + t̃λ̃` (the residuals
    /// scale by `1 − alpha`).
    fn step(&mut self, qp: &Ocp, alpha: f64) -> f64 {
        let (k, m) = (self.k, self.m);
        for j in 0..k {
            self.u[j] += self.du[j] * alpha;
        }
        for j in 0..=k {
            self.x[j] += self.dx[j] * alpha;
        }
        let keep = 1.0 - alpha;
        let mut gap = 0.0;
        for (j, s) in qp.stages.iter().enumerate() {
            let vars = &mut self.v[j * m..j * m + s.rows.len()];
            for (row, v) in s.rows.iter().zip(vars.iter_mut()) {
                v.t = (v.t + alpha * v.dt).max(1e-300);
                v.lam = (v.lam + alpha * v.dl).max(1e-300);
                v.rp *= keep;
                gap += v.t * v.lam;
                if row.soft.is_some() {
                    v.s += alpha * v.ds;
                    v.tt = (v.tt + alpha * v.dtt).max(1e-300);
                    v.ll = (v.ll + alpha * v.dll).max(1e-300);
                    v.rpt *= keep;
                    v.rs *= keep;
                    gap += v.tt * v.ll;
                }
            }
        }
        gap
    }
}

/// `H += eff · [c_x; c_u] [c_x; c_u]ᵀ`.
#[inline]
fn add_row(hxx: &mut Mxx, hux: &mut Vx, huu: &mut f64, row: &Row, eff: f64) {
    let w = row.cx * eff;
    *hxx += w * row.cx.transpose();
    *hux += w * row.cu;
    *huu += eff * row.cu * row.cu;
}
