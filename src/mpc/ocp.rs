//! The MPC's quadratic program in optimal-control form (docs/mathematics.md §7): `K` stages,
//! state `x_k ∈ R³`, one input `u_k`, linear dynamics, a quadratic stage cost and per-stage
//! inequality rows, each either hard or softened by its own slack with an exact ℓ1 penalty,
//!
//! ```text
//! min   Σ_k ½ x_kᵀ Q_k x_k + u_k s_kᵀ x_k + ½ r_k u_k² + q_kᵀ x_k + g_k u_k  +  Σ_rows (ρ₁ s + ½ ρ₂ s²)
//! s.t.  x_{k+1} = A_k x_k + b_k u_k + c_k,     x_0 given,
//!       c_xᵀ x_k + c_u u_k ≤ b + s,  s ≥ 0    (a soft row; a hard row has s = 0)
//! ```
//!
//! (the terminal stage `K` has no input). Both QP engines read this one structure: the
//! structure-exploiting interior point of [`super::ipm`] (the default) and OSQP
//! ([`super::qp`], the cross-checked reference). Every buffer is sized in [`Ocp::new`];
//! filling a cycle's data allocates nothing.

use nalgebra::{SMatrix, SVector};

/// State dimension.
pub const NX: usize = 3;
/// A state vector.
pub type Vx = SVector<f64, NX>;
/// `NX × NX`.
pub type Mxx = SMatrix<f64, NX, NX>;

/// The exact penalty of a soft row's slack `s ≥ 0`: `linear · s + ½ quadratic · s²`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Penalty {
    /// ρ₁ (larger than the row's multiplier at the solution: then the row holds whenever it
    /// can).
    pub linear: f64,
    /// ρ₂ ≥ 0.
    pub quadratic: f64,
}

/// One inequality row `c_xᵀ x + c_u u ≤ b (+ s)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Coefficients on the stage's state.
    pub cx: Vx,
    /// Coefficient on the stage's input.
    pub cu: f64,
    /// Right-hand side.
    pub b: f64,
    /// `None`: a hard row.
    pub soft: Option<Penalty>,
}

impl Row {
    /// `c_xᵀ x + c_u u`.
    pub fn value(&self, x: &Vx, u: f64) -> f64 {
        self.cx.dot(x) + self.cu * u
    }
}

/// One stage's data.
#[derive(Debug, Clone)]
pub struct Stage {
    /// `A_k`.
    pub a: Mxx,
    /// `b_k`.
    pub b: Vx,
    /// `c_k`.
    pub c: Vx,
    /// Cost Hessian, state block `Q_k`.
    pub hxx: Mxx,
    /// Cost Hessian, input–state block `s_k`.
    pub hux: Vx,
    /// Cost Hessian, input `r_k`.
    pub huu: f64,
    /// Cost gradient, state part `q_k`.
    pub gx: Vx,
    /// Cost gradient, input part `g_k`.
    pub gu: f64,
    /// The stage's inequality rows (capacity fixed at set-up).
    pub rows: Vec<Row>,
}

impl Stage {
    fn new(rows: usize) -> Self {
        Self {
            a: Mxx::zeros(),
            b: Vx::zeros(),
            c: Vx::zeros(),
            hxx: Mxx::zeros(),
            hux: Vx::zeros(),
            huu: 0.0,
            gx: Vx::zeros(),
            gu: 0.0,
            rows: Vec::with_capacity(rows),
        }
    }

    /// Adds a hard row (within the capacity given at set-up: no allocation).
    ///
    /// # Panics
    /// Beyond the capacity (a programming error: the capacity is the stage's row count).
    pub fn push(&mut self, cx: Vx, cu: f64, b: f64) {
        self.push_row(Row { cx, cu, b, soft: None });
    }

    /// Adds a soft row with the slack penalty `soft`.
    ///
    /// # Panics
    /// Beyond the capacity.
    pub fn push_soft(&mut self, cx: Vx, cu: f64, b: f64, soft: Penalty) {
        self.push_row(Row { cx, cu, b, soft: Some(soft) });
    }

    fn push_row(&mut self, row: Row) {
        assert!(self.rows.len() < self.rows.capacity(), "ocp: more rows than the stage was built for");
        self.rows.push(row);
    }
}

/// The whole problem: `K` stages and the terminal stage `K` (its input part unused).
#[derive(Debug, Clone)]
pub struct Ocp {
    /// The initial state.
    pub x0: Vx,
    /// Stages `0 … K` (the last is terminal).
    pub stages: Vec<Stage>,
}

impl Ocp {
    /// `k` stages with at most `rows` rows each (the terminal stage too).
    pub fn new(k: usize, rows: usize) -> Self {
        Self { x0: Vx::zeros(), stages: (0..=k).map(|_| Stage::new(rows)).collect() }
    }

    /// Number of stages `K` (without the terminal one).
    pub fn horizon(&self) -> usize {
        self.stages.len() - 1
    }

    /// The most rows of any stage.
    pub fn max_rows(&self) -> usize {
        self.stages.iter().map(|s| s.rows.len()).max().unwrap_or(0)
    }

    /// Clears every stage's rows and cost (dynamics stay).
    pub fn clear(&mut self) {
        for s in &mut self.stages {
            s.rows.clear();
            s.hxx = Mxx::zeros();
            s.hux = Vx::zeros();
            s.huu = 0.0;
            s.gx = Vx::zeros();
            s.gu = 0.0;
        }
    }

    /// The states of the input sequence `u` from `x0`, into `x` (`K + 1` entries).
    pub fn simulate(&self, u: &[f64], x: &mut [Vx]) {
        x[0] = self.x0;
        for k in 0..self.horizon() {
            let s = &self.stages[k];
            x[k + 1] = s.a * x[k] + s.b * u[k] + s.c;
        }
    }

    /// Input of stage `j` (0 for the terminal stage).
    fn input(u: &[f64], j: usize) -> f64 {
        u.get(j).copied().unwrap_or(0.0)
    }

    /// The objective at `(x, u)`, each soft row's slack at its least value `max(0, c·z − b)`.
    pub fn objective(&self, x: &[Vx], u: &[f64]) -> f64 {
        let mut f = 0.0;
        for (j, s) in self.stages.iter().enumerate() {
            let (xj, uj) = (x[j], Self::input(u, j));
            f += 0.5 * (xj.dot(&(s.hxx * xj)) + s.huu * uj * uj) + uj * s.hux.dot(&xj);
            f += s.gx.dot(&xj) + s.gu * uj;
            for r in &s.rows {
                if let Some(p) = r.soft {
                    let v = (r.value(&xj, uj) - r.b).max(0.0);
                    f += p.linear * v + 0.5 * p.quadratic * v * v;
                }
            }
        }
        f
    }

    /// The largest violation `max(0, c·z − b)` at `(x, u)` of the hard rows (`soft = false`) or
    /// of the soft ones (their largest slack).
    pub fn max_violation(&self, x: &[Vx], u: &[f64], soft: bool) -> f64 {
        let mut v: f64 = 0.0;
        for (j, s) in self.stages.iter().enumerate() {
            let uj = Self::input(u, j);
            for r in s.rows.iter().filter(|r| r.soft.is_some() == soft) {
                v = v.max(r.value(&x[j], uj) - r.b);
            }
        }
        v
    }
}
