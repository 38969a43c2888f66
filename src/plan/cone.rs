//! A primal–dual interior point for the planner's cone program, with its Newton systems
//! solved as banded normal equations — `O(N)` work per iteration where a general sparse
//! solver (Clarabel) factors a KKT system of the whole program.
//!
//! The program (the form of CVXOPT's `conelp` and ECOS, Domahidi et al. 2013):
//!
//! ```text
//! minimise cᵀx   subject to   s = h − G x ∈ K,   x_j = v_j (j fixed),
//! K = ℝ₊ᵐ × Q^{p₁} × … (second-order cones Q^p = {(s₀, s₁) : ‖s₁‖ ≤ s₀}).
//! ```
//!
//! The fixed variables are substituted (`h ← h − G_F v`); the rest are ordered by a key
//! the caller gives (for the planner: the grid node), and each cone couples only variables of
//! neighbouring keys, so `H = Gᵀ W⁻² G` is a band matrix (its half-bandwidth is the widest
//! span of columns of one cone). Each iteration (Mehrotra's predictor–corrector):
//!
//! 1. the Nesterov–Todd scaling `W` per cone, with `W z = W⁻¹ s = λ`
//!    (for `ℝ₊`: `W = √(s/z)`; for `Q^p`: `W = η (2 w̄ w̄ᵀ − J)^{1/2}`, `J = diag(1, −I)`);
//! 2. `H = Σ_cones G_cᵀ W_c⁻² G_c`, a banded Cholesky factorisation. A second-order cone adds
//!    the Gram matrix `(W⁻¹G_c)ᵀ(W⁻¹G_c)` (semidefinite by construction; the expanded
//!    `η⁻²(2vvᵀ − G_cᵀJG_c)`, `v = G_cᵀJw̄`, is a difference of `O(1/μ)` terms and loses that to
//!    rounding); `W⁻² = η⁻² (2 u uᵀ − J)`, `u = J w̄`, applies it to vectors;
//! 3. the Newton system for a right-hand side `d` of the linearised centring
//!    `λ ∘ (W⁻¹Δs + WΔz) = d` (Jordan product `∘`):
//!    `d̃ = λ \ d`, `t = r_z + W d̃`, `H Δx = −r_x − Gᵀ W⁻² t`, `Δz = W⁻²(G Δx + t)`,
//!    `Δs = −r_z − G Δx`, with residuals `r_x = Gᵀz + c`, `r_z = G x + s − h`;
//!    the predictor takes `d = −λ∘λ`, the corrector `d = −λ∘λ − (W⁻¹Δs_a)∘(WΔz_a) + σμe`,
//!    `σ = (1 − α_a)³`; the corrector's solve (the step taken) refined, up to 3 steps while
//!    it helps, against `Gᵀ Δz = −r_x`, its residual computed from `Δz` (the predictor's only
//!    sets the centring and goes unrefined).
//!
//! The start is CVXOPT's: the least-squares primal `GᵀG x = Gᵀh` and least-norm dual, each
//! shifted into the cone's interior. Without a homogeneous embedding the method cannot
//! certify infeasibility — the planner's presolve does that, by the reachability analysis,
//! before this runs — so every failure (no convergence in [`MAX_ITERATIONS`], a stalled
//! step, a non-finite number) is reported as not converged, and the caller falls back.

/// A cone of the program, in the order of the rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cone {
    /// `ℝ₊ᵐ`: `m` rows `h − Gx ≥ 0`.
    Nonnegative(usize),
    /// `Q^p`: `p` rows, `s₀ ≥ ‖(s₁, …, s_{p−1})‖`.
    SecondOrder(usize),
}

impl Cone {
    /// Rows.
    pub fn dim(self) -> usize {
        match self {
            Cone::Nonnegative(m) | Cone::SecondOrder(m) => m,
        }
    }
}

/// `minimise cᵀx subject to h − G x ∈ K` with some variables fixed; `G` as triplets.
#[derive(Debug, Clone, Default)]
pub struct ConeProgram {
    /// Objective.
    pub c: Vec<f64>,
    /// Row, column and value of every entry of `G`.
    pub gi: Vec<usize>,
    /// Column of each entry.
    pub gj: Vec<usize>,
    /// Value of each entry.
    pub gv: Vec<f64>,
    /// Right-hand side, one per row.
    pub h: Vec<f64>,
    /// The cones, covering the rows in order.
    pub cones: Vec<Cone>,
    /// Fixed variables and their values.
    pub fixed: Vec<(usize, f64)>,
    /// Band key of each variable: variables are ordered by it (ties by index), and the
    /// factorisation is banded when each cone spans few neighbouring keys.
    pub key: Vec<usize>,
}

impl ConeProgram {
    /// A program in `n` variables, all with key 0 and objective 0.
    pub fn new(n: usize) -> Self {
        Self { c: vec![0.0; n], key: vec![0; n], ..Self::default() }
    }

    /// Rows so far.
    pub fn rows(&self) -> usize {
        self.h.len()
    }

    /// Appends the row `h − Σ v x_col` (zero entries are dropped).
    pub fn row(&mut self, entries: &[(usize, f64)], rhs: f64) {
        let r = self.rows();
        for &(col, val) in entries {
            if val != 0.0 {
                self.gi.push(r);
                self.gj.push(col);
                self.gv.push(val);
            }
        }
        self.h.push(rhs);
    }

    /// Checks the shapes: the cones cover the rows exactly, each at least one row; every entry,
    /// fixed variable and key in range.
    fn check(&self) -> Result<(), String> {
        let (n, m) = (self.c.len(), self.h.len());
        let covered: usize = self.cones.iter().map(|c| c.dim()).sum();
        if covered != m || self.cones.iter().any(|c| c.dim() == 0) {
            return Err(format!("the cones cover {covered} of {m} rows"));
        }
        if self.gi.len() != self.gj.len() || self.gj.len() != self.gv.len() || self.key.len() != n {
            return Err("entry or key lengths differ".into());
        }
        if self.gi.iter().any(|&r| r >= m) || self.gj.iter().chain(self.fixed.iter().map(|f| &f.0)).any(|&j| j >= n) {
            return Err("an entry or fixed variable out of range".into());
        }
        Ok(())
    }

    /// Declares the next `cone.dim()` rows (after the previous cones' rows) a cone.
    pub fn cone(&mut self, cone: Cone) {
        self.cones.push(cone);
    }
}

/// The outcome of [`solve`].
#[derive(Debug, Clone)]
pub struct ConeSolution {
    /// The primal solution, every variable (the fixed ones at their values).
    pub x: Vec<f64>,
    /// Converged to [`TOLERANCE`].
    pub converged: bool,
    /// Iterations made.
    pub iterations: u32,
}

/// Iterations at most.
pub const MAX_ITERATIONS: usize = 60;
/// Stop when the relative primal and dual residuals and the relative gap are below this
/// (Clarabel's default tolerances).
pub const TOLERANCE: f64 = 1e-8;

/// A second-order cone of the internal form: its rows `at..at + dim` as a dense block over
/// the columns it touches (`cols[c0..c0 + nc]`, ascending), `g[g0..]` row-major.
#[derive(Debug, Clone, Copy)]
struct Soc {
    at: usize,
    dim: usize,
    c0: usize,
    nc: usize,
    g0: usize,
}

/// `G` in the internal row order: the `ℝ₊` rows first (CSR), then the second-order cones.
#[derive(Debug, Clone, Default)]
struct Rows {
    /// Linear rows (the first `ml` rows).
    ml: usize,
    /// Every row (CSR; the linear ones first) and every column (CSC: `G x` and `Gᵀ z` as
    /// gathers).
    ptr: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
    tptr: Vec<usize>,
    trow: Vec<usize>,
    tval: Vec<f64>,
    socs: Vec<Soc>,
    cols: Vec<usize>,
    g: Vec<f64>,
}

impl Rows {
    /// `out = G x`.
    fn mul(&self, x: &[f64], out: &mut [f64]) {
        for (r, o) in out.iter_mut().enumerate() {
            let (a, b) = (self.ptr[r], self.ptr[r + 1]);
            *o = self.col[a..b].iter().zip(&self.val[a..b]).map(|(&j, v)| v * x[j]).sum();
        }
    }

    /// `out = Gᵀ z`.
    fn tmul(&self, z: &[f64], out: &mut [f64]) {
        for (j, o) in out.iter_mut().enumerate() {
            let (a, b) = (self.tptr[j], self.tptr[j + 1]);
            *o = self.trow[a..b].iter().zip(&self.tval[a..b]).map(|(&r, v)| v * z[r]).sum();
        }
    }

    /// The soc rows appended to the CSR from their blocks, and the CSC of every row.
    fn finish(&mut self, nf: usize) {
        for c in &self.socs {
            for r in 0..c.dim {
                for jj in 0..c.nc {
                    let v = self.g[c.g0 + r * c.nc + jj];
                    if v != 0.0 {
                        self.col.push(self.cols[c.c0 + jj]);
                        self.val.push(v);
                    }
                }
                self.ptr.push(self.col.len());
            }
        }
        let mut count = vec![0usize; nf + 1];
        for &j in &self.col {
            count[j + 1] += 1;
        }
        for j in 0..nf {
            count[j + 1] += count[j];
        }
        self.tptr.clone_from(&count);
        self.trow = vec![0; self.col.len()];
        self.tval = vec![0.0; self.col.len()];
        for r in 0..self.ptr.len() - 1 {
            for e in self.ptr[r]..self.ptr[r + 1] {
                let j = self.col[e];
                let at = count[j];
                self.trow[at] = r;
                self.tval[at] = self.val[e];
                count[j] += 1;
            }
        }
    }
}

/// Solves the program. Never panics on bad numbers: a non-finite step ends the iteration
/// unconverged.
pub fn solve(p: &ConeProgram) -> ConeSolution {
    let n = p.c.len();
    let m = p.h.len();
    if p.check().is_err() {
        return ConeSolution { x: vec![f64::NAN; n], converged: false, iterations: 0 };
    }
    // Compact, banded order of the free variables.
    let mut value: Vec<Option<f64>> = vec![None; n];
    for &(j, v) in &p.fixed {
        value[j] = Some(v);
    }
    let mut free: Vec<usize> = (0..n).filter(|&j| value[j].is_none()).collect();
    free.sort_by_key(|&j| (p.key[j], j));
    let mut pos = vec![usize::MAX; n];
    for (i, &j) in free.iter().enumerate() {
        pos[j] = i;
    }
    let nf = free.len();
    let c: Vec<f64> = free.iter().map(|&j| p.c[j]).collect();
    // h − G_F v, and the free entries by row.
    let mut h0 = p.h.clone();
    let mut by_row: Vec<Vec<(usize, f64)>> = vec![Vec::new(); m];
    for ((&r, &j), &v) in p.gi.iter().zip(&p.gj).zip(&p.gv) {
        match value[j] {
            Some(x) => h0[r] -= v * x,
            None => by_row[r].push((pos[j], v)),
        }
    }
    // The internal row order: every ℝ₊ row, then the cones.
    let mut lin = Vec::new();
    let mut socs = Vec::new();
    let mut at = 0;
    for &cone in &p.cones {
        match cone {
            Cone::Nonnegative(k) => lin.extend(at..at + k),
            Cone::SecondOrder(k) => socs.push((at, k)),
        }
        at += cone.dim();
    }
    let mut rows = Rows { ml: lin.len(), ptr: vec![0], ..Rows::default() };
    let mut h = Vec::with_capacity(m);
    let mut width = 0;
    for &r in &lin {
        // Each column once (the outer products of the normal equations need it).
        let row = &mut by_row[r];
        row.sort_unstable_by_key(|e| e.0);
        row.dedup_by(|e, kept| {
            e.0 == kept.0 && {
                kept.1 += e.1;
                true
            }
        });
        let row = &by_row[r];
        rows.col.extend(row.iter().map(|e| e.0));
        rows.val.extend(row.iter().map(|e| e.1));
        rows.ptr.push(rows.col.len());
        h.push(h0[r]);
        let (lo, hi) = row.iter().fold((usize::MAX, 0), |(lo, hi), e| (lo.min(e.0), hi.max(e.0)));
        width = width.max(hi.saturating_sub(lo));
    }
    for &(r0, dim) in &socs {
        let mut cols: Vec<usize> = by_row[r0..r0 + dim].iter().flatten().map(|&(j, _)| j).collect();
        cols.sort_unstable();
        cols.dedup();
        let nc = cols.len();
        let soc = Soc { at: h.len(), dim, c0: rows.cols.len(), nc, g0: rows.g.len() };
        width = width.max(cols.last().map_or(0, |l| l - cols[0]));
        let mut g = vec![0.0; dim * nc];
        for (r, row) in by_row[r0..r0 + dim].iter().enumerate() {
            for &(j, v) in row {
                let jj = cols.binary_search(&j).expect("column listed");
                g[r * nc + jj] += v;
            }
            h.push(h0[r0 + r]);
        }
        rows.cols.extend(cols);
        rows.g.extend(g);
        rows.socs.push(soc);
    }
    rows.finish(nf);
    let mut ipm = Ipm::new(nf, width, rows, c, h);
    let (converged, iterations) = ipm.run();
    let mut x: Vec<f64> = value.iter().map(|v| v.unwrap_or(0.0)).collect();
    for (i, &j) in free.iter().enumerate() {
        x[j] = ipm.x[i];
    }
    ConeSolution { x, converged, iterations }
}

/// A symmetric band matrix (lower band stored row by row) and its Cholesky factor.
struct Band {
    n: usize,
    w: usize,
    /// `a[i (w+1) + d] = A[i][i − d]`.
    a: Vec<f64>,
    l: Vec<f64>,
    /// `1 / L[i][i]`.
    inv: Vec<f64>,
}

impl Band {
    fn new(n: usize, w: usize) -> Self {
        Self { n, w, a: vec![0.0; n * (w + 1)], l: vec![0.0; n * (w + 1)], inv: vec![0.0; n] }
    }

    fn add(&mut self, i: usize, j: usize, v: f64) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        self.a[i * (self.w + 1) + (i - j)] += v;
    }

    /// `y = A x`.
    #[cfg(test)]
    fn mul(&self, x: &[f64], y: &mut [f64]) {
        let w1 = self.w + 1;
        y.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..self.n {
            let row = &self.a[i * w1..(i + 1) * w1];
            y[i] += row[0] * x[i];
            for d in 1..=self.w.min(i) {
                y[i] += row[d] * x[i - d];
                y[i - d] += row[d] * x[i];
            }
        }
    }

    /// Cholesky `A = L Lᵀ` without regularisation: near an interior point's end `A` mixes
    /// entries of order 1/μ (the active rows and cones) with entries of order μ, and any
    /// regularisation on the scale of the large ones swamps the small. A pivot that cancels to
    /// below [`TINY_PIVOT`] of its diagonal entry (a degenerate direction) is replaced by a huge
    /// one, which sets that component of the solution to zero (Wright 1999, "Modified Cholesky
    /// factorizations in interior-point algorithms for linear programming"). False on a
    /// non-finite or negative pivot.
    fn factor(&mut self) -> bool {
        let (n, w, w1) = (self.n, self.w, self.w + 1);
        for i in 0..n {
            let j0 = i.saturating_sub(w);
            for j in j0..=i {
                let mut sum = self.a[i * w1 + (i - j)];
                // Σ_k L[i][k] L[j][k], k from max(i, j) − w to j − 1.
                for k in j0.max(j.saturating_sub(w))..j {
                    sum -= self.l[i * w1 + (i - k)] * self.l[j * w1 + (j - k)];
                }
                if j < i {
                    self.l[i * w1 + (i - j)] = sum * self.inv[j];
                } else {
                    let aii = self.a[i * w1];
                    // A pivot below −NEGATIVE_PIVOT of its diagonal: not semidefinite beyond
                    // rounding (sums of terms of order 1/μ and μ, and the elimination itself).
                    if !(sum.is_finite() && aii >= 0.0) || sum < -NEGATIVE_PIVOT * aii {
                        return false;
                    }
                    let d = if sum <= TINY_PIVOT * aii { 1e64 } else { sum };
                    self.l[i * w1] = d.sqrt();
                    self.inv[i] = 1.0 / self.l[i * w1];
                }
            }
        }
        true
    }

    /// `x = L⁻ᵀ L⁻¹ b` in place.
    fn backsolve(&self, x: &mut [f64]) {
        let (n, w, w1) = (self.n, self.w, self.w + 1);
        for i in 0..n {
            let mut sum = x[i];
            for k in i.saturating_sub(w)..i {
                sum -= self.l[i * w1 + (i - k)] * x[k];
            }
            x[i] = sum * self.inv[i];
        }
        for i in (0..n).rev() {
            x[i] *= self.inv[i];
            let xi = x[i];
            for d in 1..=w.min(i) {
                x[i - d] -= self.l[i * w1 + d] * xi;
            }
        }
    }
}

/// The iteration's state and work vectors (rows in the internal order of [`Rows`]).
struct Ipm {
    rows: Rows,
    c: Vec<f64>,
    h: Vec<f64>,
    /// `max(1, ‖c‖∞)` and the current `‖r_x‖∞`.
    c_norm: f64,
    rx_norm: f64,
    /// Degree of the cone (rows of ℝ₊ plus one per second-order cone).
    degree: f64,
    x: Vec<f64>,
    s: Vec<f64>,
    z: Vec<f64>,
    rx: Vec<f64>,
    rz: Vec<f64>,
    /// The second-order cones' scaling: `w̄` on their rows, `η` per cone, and `λ = W z`. (An
    /// ℝ₊ row needs none: `W d̃ = d/z`, `W⁻² = z/s`, `λ∘λ = s z`, `(W⁻¹Δs)(WΔz) = Δs Δz`.)
    w: Vec<f64>,
    eta: Vec<f64>,
    lam: Vec<f64>,
    band: Band,
    // Directions (affine in `*_a`), and work vectors.
    dx: Vec<f64>,
    ds: Vec<f64>,
    dz: Vec<f64>,
    dsa: Vec<f64>,
    dza: Vec<f64>,
    d: Vec<f64>,
    t: Vec<f64>,
    u: Vec<f64>,
    vx: Vec<f64>,
    /// One cone's `W⁻¹ G_c` (scratch).
    vc: Vec<f64>,
    /// One column of `G_c` and its image under `W⁻¹` (scratch).
    vd: Vec<f64>,
    /// `λᵀJλ = √(sᵀJs · zᵀJz)` per second-order cone (the determinant of `λ \ d`, exact).
    det: Vec<f64>,
}

impl Ipm {
    fn new(nf: usize, width: usize, rows: Rows, c: Vec<f64>, h: Vec<f64>) -> Self {
        let m = h.len();
        let degree = (rows.ml + rows.socs.len()) as f64;
        let nc = rows.socs.len();
        Self {
            c_norm: c.iter().fold(1.0, |m: f64, v| m.max(v.abs())),
            rx_norm: f64::INFINITY,
            c,
            h,
            degree,
            x: vec![0.0; nf],
            s: vec![0.0; m],
            z: vec![0.0; m],
            rx: vec![0.0; nf],
            rz: vec![0.0; m],
            w: vec![0.0; m],
            eta: vec![0.0; nc],
            lam: vec![0.0; m],
            band: Band::new(nf, width),
            dx: vec![0.0; nf],
            ds: vec![0.0; m],
            dz: vec![0.0; m],
            dsa: vec![0.0; m],
            dza: vec![0.0; m],
            d: vec![0.0; m],
            t: vec![0.0; m],
            u: vec![0.0; m],
            vx: vec![0.0; nf],
            vc: vec![0.0; rows.socs.iter().map(|c| c.nc * c.dim).max().unwrap_or(0)],
            vd: vec![0.0; 2 * rows.socs.iter().map(|c| c.dim).max().unwrap_or(0)],
            det: vec![0.0; nc],
            rows,
        }
    }

    fn run(&mut self) -> (bool, u32) {
        if !self.start() {
            return (false, 0);
        }
        let h_norm = self.h.iter().fold(1.0, |m: f64, v| m.max(v.abs()));
        let c_norm = self.c_norm;
        // PATHVEL_SOCP_VERBOSE=1 prints the iteration log (as it does Clarabel's).
        let verbose = std::env::var_os("PATHVEL_SOCP_VERBOSE").is_some();
        for it in 0..=MAX_ITERATIONS {
            // Residuals.
            self.rows.mul(&self.x, &mut self.rz);
            for ((rz, s), h) in self.rz.iter_mut().zip(&self.s).zip(&self.h) {
                *rz += s - h;
            }
            self.rows.tmul(&self.z, &mut self.rx);
            for (rx, c) in self.rx.iter_mut().zip(&self.c) {
                *rx += c;
            }
            let pres = self.rz.iter().fold(0.0, |m: f64, v| m.max(v.abs())) / h_norm;
            self.rx_norm = self.rx.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
            let dres = self.rx_norm / c_norm;
            let gap = dot(&self.s, &self.z);
            let pobj = dot(&self.c, &self.x);
            if verbose {
                eprintln!("{it:3} pobj {pobj:.9e} pres {pres:.2e} dres {dres:.2e} gap {gap:.2e}");
            }
            if !(pres.is_finite() && dres.is_finite() && gap.is_finite()) {
                return (false, it as u32);
            }
            if pres < TOLERANCE && dres < TOLERANCE && gap < TOLERANCE * pobj.abs().max(1.0) {
                return (true, it as u32);
            }
            if it == MAX_ITERATIONS {
                break;
            }
            let mu = gap / self.degree;
            if !self.scale() || !self.factor() {
                return (false, it as u32);
            }
            // Predictor: d = −λ∘λ.
            self.centring(None);
            self.direction(0);
            let alpha_a = self.max_step(1.0);
            self.dsa.copy_from_slice(&self.ds);
            self.dza.copy_from_slice(&self.dz);
            let sigma = (1.0 - alpha_a).clamp(0.0, 1.0).powi(3);
            // Corrector: d = −λ∘λ − (W⁻¹Δs_a)∘(WΔz_a) + σμe.
            self.centring(Some(sigma * mu));
            self.direction(REFINEMENTS);
            let alpha = (0.99 * self.max_step(1.0 / 0.99)).min(1.0);
            let finite = self.dx.iter().chain(&self.ds).chain(&self.dz).all(|v| v.is_finite());
            if !(alpha > 1e-12) || !finite {
                return (false, it as u32);
            }
            for (x, d) in self.x.iter_mut().zip(&self.dx) {
                *x += alpha * d;
            }
            for (s, d) in self.s.iter_mut().zip(&self.ds) {
                *s += alpha * d;
            }
            for (z, d) in self.z.iter_mut().zip(&self.dz) {
                *z += alpha * d;
            }
        }
        (false, MAX_ITERATIONS as u32)
    }

    /// CVXOPT's start: `x` least squares of `G x = h`, `s = h − G x`; `z` least norm with
    /// `Gᵀ z = −c`; each shifted into the interior.
    fn start(&mut self) -> bool {
        // H = GᵀG, row by row over the CSR (every row).
        let rows = &self.rows;
        self.band.a.iter_mut().for_each(|v| *v = 0.0);
        for r in 0..rows.ptr.len() - 1 {
            let (a, b) = (rows.ptr[r], rows.ptr[r + 1]);
            add_outer(&mut self.band, &rows.col[a..b], &rows.val[a..b], 1.0);
        }
        if !self.band.factor() {
            return false;
        }
        // Primal.
        self.rows.tmul(&self.h, &mut self.x);
        self.band.backsolve(&mut self.x);
        self.rows.mul(&self.x, &mut self.s);
        for (s, h) in self.s.iter_mut().zip(&self.h) {
            *s = h - *s;
        }
        // Dual: z = G x̃ with GᵀG x̃ = −c.
        for (v, c) in self.vx.iter_mut().zip(&self.c) {
            *v = -c;
        }
        self.band.backsolve(&mut self.vx);
        self.rows.mul(&self.vx, &mut self.z);
        for v in [&mut self.s, &mut self.z] {
            // The least α with v + α e in the cones; then v + (1 + α) e if α ≥ 0.
            let ml = self.rows.ml;
            let mut alpha = v[..ml].iter().fold(f64::NEG_INFINITY, |a: f64, &x| a.max(-x));
            for c in &self.rows.socs {
                alpha = alpha.max(norm(&v[c.at + 1..c.at + c.dim]) - v[c.at]);
            }
            if alpha >= -1e-8 {
                let shift = 1.0 + alpha.max(0.0);
                v[..ml].iter_mut().for_each(|x| *x += shift);
                for c in &self.rows.socs {
                    v[c.at] += shift;
                }
            }
        }
        self.s.iter().chain(&self.z).chain(&self.x).all(|v| v.is_finite())
    }

    /// The Nesterov–Todd scaling of the second-order cones at `(s, z)` and `λ = W z`. False
    /// outside the cones' interiors (rounding).
    fn scale(&mut self) -> bool {
        let ml = self.rows.ml;
        if !self.s[..ml].iter().zip(&self.z[..ml]).all(|(&s, &z)| s > 0.0 && z > 0.0) {
            return false;
        }
        for (ci, c) in self.rows.socs.iter().enumerate() {
            let r = c.at..c.at + c.dim;
            let (s, z) = (&self.s[r.clone()], &self.z[r.clone()]);
            // sᵀJs as (s₀ − ‖s₁‖)(s₀ + ‖s₁‖): accurate near the boundary (CVXOPT's jnrm2).
            let (ns, nz) = (norm(&s[1..]), norm(&z[1..]));
            let sr = (s[0] - ns) * (s[0] + ns);
            let zr = (z[0] - nz) * (z[0] + nz);
            if !(sr > 0.0 && zr > 0.0 && s[0] > 0.0 && z[0] > 0.0) {
                return false;
            }
            let (sq, zq) = (sr.sqrt(), zr.sqrt());
            self.det[ci] = sq * zq;
            // s̄ᵀ z̄ and w̄ = (s̄ + J z̄)/(2γ).
            let sz = dot(s, z) / (sq * zq);
            let gamma = ((1.0 + sz) / 2.0).sqrt();
            let w = &mut self.w[r.clone()];
            w[0] = (s[0] / sq + z[0] / zq) / (2.0 * gamma);
            for i in 1..c.dim {
                w[i] = (s[i] / sq - z[i] / zq) / (2.0 * gamma);
            }
            let eta = (sr / zr).sqrt().sqrt();
            self.eta[ci] = eta;
            apply_w(w, eta, z, &mut self.lam[r], false);
        }
        true
    }

    /// `H = Σ G_cᵀ W_c⁻² G_c`, factorised.
    fn factor(&mut self) -> bool {
        let rows = &self.rows;
        self.band.a.iter_mut().for_each(|v| *v = 0.0);
        for r in 0..rows.ml {
            let (a, b) = (rows.ptr[r], rows.ptr[r + 1]);
            add_outer(&mut self.band, &rows.col[a..b], &rows.val[a..b], self.z[r] / self.s[r]);
        }
        for (ci, c) in rows.socs.iter().enumerate() {
            // (W⁻¹G_c)ᵀ(W⁻¹G_c): semidefinite by construction. (The expanded form
            // η⁻²(2vvᵀ − G_cᵀJG_c), v = G_cᵀJw̄, is a difference of O(1/μ) terms and lost that
            // to rounding near the end: a negative pivot on the torque-rate programs.)
            let (nc, dim, cols) = (c.nc, c.dim, &rows.cols[c.c0..c.c0 + c.nc]);
            let g = &rows.g[c.g0..c.g0 + dim * nc];
            let w = &self.w[c.at..c.at + dim];
            let (col, out) = self.vd.split_at_mut(dim);
            let m = &mut self.vc[..dim * nc];
            for jj in 0..nc {
                for r in 0..dim {
                    col[r] = g[r * nc + jj];
                }
                apply_w(w, self.eta[ci], col, &mut out[..dim], true);
                for r in 0..dim {
                    m[r * nc + jj] = out[r];
                }
            }
            for r in 0..dim {
                add_outer(&mut self.band, cols, &m[r * nc..(r + 1) * nc], 1.0);
            }
        }
        self.band.factor()
    }

    /// The centring right-hand side: `d = −λ∘λ` (the predictor, `target` None), or with
    /// Mehrotra's terms `d = −λ∘λ − (W⁻¹Δs_a)∘(WΔz_a) + σμ e` (`target` = σμ).
    fn centring(&mut self, target: Option<f64>) {
        let ml = self.rows.ml;
        for r in 0..ml {
            self.d[r] = -self.s[r] * self.z[r];
        }
        for c in &self.rows.socs {
            let l = &self.lam[c.at..c.at + c.dim];
            let d = &mut self.d[c.at..c.at + c.dim];
            d[0] = -dot(l, l);
            for i in 1..c.dim {
                d[i] = -2.0 * l[0] * l[i];
            }
        }
        let Some(target) = target else { return };
        for r in 0..ml {
            self.d[r] += target - self.dsa[r] * self.dza[r];
        }
        for (ci, c) in self.rows.socs.iter().enumerate() {
            let r = c.at..c.at + c.dim;
            let (ps, pz) = (&mut self.t[r.clone()], &mut self.u[r.clone()]);
            let w = &self.w[r.clone()];
            apply_w(w, self.eta[ci], &self.dsa[r.clone()], ps, true);
            apply_w(w, self.eta[ci], &self.dza[r.clone()], pz, false);
            let d = &mut self.d[r];
            d[0] -= dot(ps, pz);
            for i in 1..c.dim {
                d[i] -= ps[0] * pz[i] + pz[0] * ps[i];
            }
            d[0] += target;
        }
    }

    /// `out = W⁻² v`.
    fn w2inv(&self, v: &[f64], out: &mut [f64]) {
        for r in 0..self.rows.ml {
            out[r] = v[r] * self.z[r] / self.s[r];
        }
        for (ci, c) in self.rows.socs.iter().enumerate() {
            let r = c.at..c.at + c.dim;
            apply_w2inv(&self.w[r.clone()], self.eta[ci], &v[r.clone()], &mut out[r]);
        }
    }

    /// The Newton direction for the centring right-hand side in `d`: `Δx, Δs, Δz`.
    ///
    /// Refined up to `refinements` times: the corrector's direction is the step taken; the
    /// predictor's only sets the centring (it goes unrefined).
    fn direction(&mut self, refinements: usize) {
        // t = r_z + W (λ \ d).
        for r in 0..self.rows.ml {
            self.t[r] = self.rz[r] + self.d[r] / self.z[r];
        }
        for (ci, c) in self.rows.socs.iter().enumerate() {
            let r = c.at..c.at + c.dim;
            let (l, d) = (&self.lam[r.clone()], &self.d[r.clone()]);
            // λ \ d into u (work), then W of it into t.
            let work = &mut self.u[r.clone()];
            work[0] = (l[0] * d[0] - dot(&l[1..], &d[1..])) / self.det[ci];
            for i in 1..c.dim {
                work[i] = (d[i] - work[0] * l[i]) / l[0];
            }
            apply_w(&self.w[r.clone()], self.eta[ci], work, &mut self.t[r.clone()], false);
            for i in r {
                self.t[i] += self.rz[i];
            }
        }
        // H Δx = −r_x − Gᵀ W⁻² t.
        let mut u = std::mem::take(&mut self.u);
        self.w2inv(&self.t, &mut u);
        self.rows.tmul(&u, &mut self.dx);
        for (v, r) in self.dx.iter_mut().zip(&self.rx) {
            *v = -r - *v;
        }
        self.band.backsolve(&mut self.dx);
        // Δz = W⁻² (G Δx + t), Δs = −r_z − G Δx.
        self.rows.mul(&self.dx, &mut self.ds);
        for (t, g) in self.t.iter_mut().zip(&self.ds) {
            *t += g;
        }
        let mut dz = std::mem::take(&mut self.dz);
        self.w2inv(&self.t, &mut dz);
        for (ds, rz) in self.ds.iter_mut().zip(&self.rz) {
            *ds = -rz - *ds;
        }
        // Refinement against the first block row, `Gᵀ Δz = −r_x`, its residual computed
        // from Δz itself (the reduced residual `rhs − H Δx` carries the rounding of the
        // large terms of `H` near the end; this one does not). The other two rows hold by
        // construction. A correction `H δx = e`, `δz = W⁻² G δx`, `δs = −G δx`.
        let mut last = f64::INFINITY;
        for _ in 0..refinements {
            self.rows.tmul(&dz, &mut self.vx);
            let mut err = 0.0f64;
            for (e, r) in self.vx.iter_mut().zip(&self.rx) {
                *e = -r - *e;
                err = err.max(e.abs());
            }
            // Enough: the error is far below the residual this step reduces (or the
            // tolerance), or no longer falls.
            if err <= REFINE_BELOW * self.rx_norm.max(TOLERANCE * self.c_norm) || !(err < 0.5 * last) {
                break;
            }
            last = err;
            self.band.backsolve(&mut self.vx);
            self.rows.mul(&self.vx, &mut self.t);
            self.w2inv(&self.t, &mut u);
            for i in 0..dz.len() {
                dz[i] += u[i];
                self.ds[i] -= self.t[i];
            }
            for (x, v) in self.dx.iter_mut().zip(&self.vx) {
                *x += v;
            }
        }
        self.u = u;
        self.dz = dz;
    }

    /// The largest step `≤ cap` keeping `s + αΔs` and `z + αΔz` in the cones.
    fn max_step(&self, cap: f64) -> f64 {
        let ml = self.rows.ml;
        let mut alpha = cap;
        for (v, d) in [(&self.s, &self.ds), (&self.z, &self.dz)] {
            for (&x, &dx) in v[..ml].iter().zip(&d[..ml]) {
                if dx < 0.0 {
                    alpha = alpha.min(-x / dx);
                }
            }
            for c in &self.rows.socs {
                let r = c.at..c.at + c.dim;
                alpha = alpha.min(soc_step(&v[r.clone()], &d[r]));
            }
        }
        alpha
    }
}

/// `band += wt · g gᵀ` over the columns `cols`.
fn add_outer(band: &mut Band, cols: &[usize], g: &[f64], wt: f64) {
    for a in 0..cols.len() {
        for q in 0..=a {
            band.add(cols[a], cols[q], wt * g[a] * g[q]);
        }
    }
}

/// A pivot below this fraction of its diagonal entry counts as cancelled (see [`Band::factor`]).
const TINY_PIVOT: f64 = 1e-14;

/// A pivot below `−NEGATIVE_PIVOT` of its diagonal entry fails the factorisation; between it and
/// [`TINY_PIVOT`] it counts as cancelled (rounding in sums of terms of order 1/μ and μ).
const NEGATIVE_PIVOT: f64 = 1e-8;

/// Refinement steps of the corrector's Newton solve at most (each only while it halves the
/// error).
const REFINEMENTS: usize = 3;
/// A Newton solve is refined while its error in `Gᵀ Δz = −r_x` exceeds this fraction of
/// `‖r_x‖` (or of the tolerance).
const REFINE_BELOW: f64 = 1e-3;

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    // The planner's cones have 3 rows: their tails 2 (a fast path the loop does not get).
    if let (&[a0, a1], &[b0, b1]) = (a, b) {
        return a0 * b0 + a1 * b1;
    }
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// `out = W v` (or `W⁻¹ v`) of a second-order cone with scaling `w̄`, `η`:
/// `W = η [w̄₀, w̄₁ᵀ; w̄₁, I + w̄₁w̄₁ᵀ/(1 + w̄₀)]`, `W⁻¹` the same with `−w̄₁` and `1/η`.
fn apply_w(w: &[f64], eta: f64, v: &[f64], out: &mut [f64], inverse: bool) {
    let (sgn, scale) = if inverse { (-1.0, 1.0 / eta) } else { (1.0, eta) };
    let w1v1 = dot(&w[1..], &v[1..]);
    out[0] = scale * (w[0] * v[0] + sgn * w1v1);
    let k = sgn * v[0] + w1v1 / (1.0 + w[0]);
    for i in 1..w.len() {
        out[i] = scale * (v[i] + k * w[i]);
    }
}

/// `out = W⁻² v = η⁻² (2 u uᵀ − J) v`, `u = J w̄`.
fn apply_w2inv(w: &[f64], eta: f64, v: &[f64], out: &mut [f64]) {
    let e2 = 1.0 / (eta * eta);
    let uv = w[0] * v[0] - dot(&w[1..], &v[1..]);
    out[0] = e2 * (2.0 * uv * w[0] - v[0]);
    for i in 1..w.len() {
        out[i] = e2 * (-2.0 * uv * w[i] + v[i]);
    }
}

/// The largest `α ≥ 0` with `v + α d` in the second-order cone (`v` interior; ∞ if none).
fn soc_step(v: &[f64], d: &[f64]) -> f64 {
    // f(α) = (v₀ + α d₀)² − ‖v₁ + α d₁‖² = a α² + 2 b α + c, c > 0: its least positive root.
    let a = d[0] * d[0] - dot(&d[1..], &d[1..]);
    let b = v[0] * d[0] - dot(&v[1..], &d[1..]);
    let c = v[0] * v[0] - dot(&v[1..], &v[1..]);
    let mut alpha = f64::INFINITY;
    if d[0] < 0.0 {
        alpha = -v[0] / d[0];
    }
    if a == 0.0 {
        if b < 0.0 {
            alpha = alpha.min(-c / (2.0 * b));
        }
        return alpha;
    }
    let disc = b * b - a * c;
    if disc < 0.0 {
        return alpha;
    }
    // Roots (−b ± √disc)/a, written without cancellation.
    let q = -(b + b.signum() * disc.sqrt());
    for root in [q / a, c / q] {
        if root > 0.0 && root.is_finite() {
            alpha = alpha.min(root);
        }
    }
    alpha
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_band_factorisation_solves_a_banded_system() {
        // A tridiagonal-plus system against a dense solve.
        let n = 9;
        let w = 2;
        let mut band = Band::new(n, w);
        let mut dense = vec![vec![0.0; n]; n];
        for i in 0..n {
            for j in i.saturating_sub(w)..=i {
                let v = if i == j { 4.0 + i as f64 } else { 1.0 / (1.0 + (i + j) as f64) };
                band.add(i, j, v);
                dense[i][j] = v;
                dense[j][i] = v;
            }
        }
        assert!(band.factor());
        let x: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let mut b: Vec<f64> = (0..n).map(|i| (0..n).map(|j| dense[i][j] * x[j]).sum()).collect();
        band.backsolve(&mut b);
        for i in 0..n {
            assert!((b[i] - x[i]).abs() < 1e-12, "{i}: {} vs {}", b[i], x[i]);
        }
        let mut y = vec![0.0; n];
        band.mul(&x, &mut y);
        for i in 0..n {
            let want: f64 = (0..n).map(|j| dense[i][j] * x[j]).sum();
            assert!((y[i] - want).abs() < 1e-12);
        }
    }

    #[test]
    fn the_soc_step_stops_at_the_boundary() {
        let v = [2.0, 1.0, 0.0];
        let d = [-1.0, 1.0, 0.5];
        let a = soc_step(&v, &d);
        let p: Vec<f64> = v.iter().zip(&d).map(|(v, d)| v + a * d).collect();
        assert!((p[0] - norm(&p[1..])).abs() < 1e-12, "{p:?}");
        assert!(soc_step(&v, &[1.0, 0.0, 0.0]).is_infinite());
        // A direction with two positive roots (a > 0): the first, at 2/3.
        let (v, d) = ([1.0, 0.0, 0.0], [-1.0, -0.5, 0.0]);
        let a = soc_step(&v, &d);
        assert!((a - 2.0 / 3.0).abs() < 1e-12, "{a}");
    }

    /// Malformed programs (cones not covering the rows, an empty cone) and an unbounded one
    /// whose cone touches more columns than the program has rows end unconverged, never panic.
    #[test]
    fn bad_programs_end_unconverged() {
        let mut p = ConeProgram::new(4);
        p.c = vec![-1.0; 4];
        // s = (1 + Σx, x₀ − x₁ + x₂ − x₃) ∈ Q²: unbounded below.
        p.row(&[(0, -1.0), (1, -1.0), (2, -1.0), (3, -1.0)], 1.0);
        p.row(&[(0, -1.0), (1, 1.0), (2, -1.0), (3, 1.0)], 0.0);
        p.cone(Cone::SecondOrder(2));
        let sol = solve(&p);
        assert!(!sol.converged, "{sol:?}");
        let mut short = p.clone();
        short.cones = vec![Cone::SecondOrder(1)];
        assert!(!solve(&short).converged);
        let mut empty = p.clone();
        empty.cones = vec![Cone::SecondOrder(0), Cone::SecondOrder(2)];
        assert!(!solve(&empty).converged);
        let mut out_of_range = p;
        out_of_range.fixed = vec![(9, 1.0)];
        assert!(!solve(&out_of_range).converged);
    }

    /// `minimise −x₁ − x₂` subject to `‖(x₁, x₂)‖ ≤ 1`, `x₁ ≤ 0.5`: the optimum
    /// `(0.5, √0.75)` in closed form; and a fixed variable substituted.
    #[test]
    fn a_small_cone_program_lands_on_its_closed_form_optimum() {
        let mut p = ConeProgram::new(3);
        p.c = vec![-1.0, -1.0, 0.0];
        // x₁ ≤ 0.5; x₃ ≥ 0 (x₃ fixed at 2: the row stays feasible).
        p.row(&[(0, 1.0)], 0.5);
        p.row(&[(2, -1.0)], 0.0);
        p.cone(Cone::Nonnegative(2));
        // s = (1, x₁, x₂) ∈ Q³.
        p.row(&[], 1.0);
        p.row(&[(0, -1.0)], 0.0);
        p.row(&[(1, -1.0)], 0.0);
        p.cone(Cone::SecondOrder(3));
        p.fixed = vec![(2, 2.0)];
        let sol = solve(&p);
        assert!(sol.converged, "{sol:?}");
        assert!((sol.x[0] - 0.5).abs() < 1e-7 && (sol.x[1] - 0.75f64.sqrt()).abs() < 1e-7, "{:?}", sol.x);
        assert_eq!(sol.x[2], 2.0);
    }
}
