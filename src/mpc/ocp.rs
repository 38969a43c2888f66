//! The MPC's quadratic program in optimal-control form (docs/mathematics.md §7): `K` stages,
//! state `x_k ∈ R³`, input `w_k ∈ R³`, linear dynamics, a quadratic stage cost and per-stage
//! inequality rows,
//!
//! ```text
//! min   Σ_k ½ [x_k; w_k]ᵀ H_k [x_k; w_k] + g_kᵀ [x_k; w_k]  +  ½ x_Kᵀ H_K x_K + g_Kᵀ x_K
//! s.t.  x_{k+1} = A_k x_k + B_k w_k + c_k,     x_0 given,
//!       c_xᵀ x_k + c_wᵀ w_k ≤ b        (the rows of stage k; the terminal stage: rows on x_K)
//! ```
//!
//! Both QP engines read this one structure: the structure-exploiting interior point of
//! [`super::ipm`] (the default) and OSQP ([`super::qp`], the cross-checked reference). Every
//! buffer is sized in [`Ocp::new`]; filling a cycle's data allocates nothing.

use nalgebra::{SMatrix, SVector};

/// State dimension.
pub const NX: usize = 3;
/// Input dimension.
pub const NU: usize = 3;
/// A state vector.
pub type Vx = SVector<f64, NX>;
/// An input vector.
pub type Vu = SVector<f64, NU>;
/// `NX × NX`.
pub type Mxx = SMatrix<f64, NX, NX>;
/// `NX × NU`.
pub type Mxu = SMatrix<f64, NX, NU>;
/// `NU × NX`.
pub type Mux = SMatrix<f64, NU, NX>;
/// `NU × NU`.
pub type Muu = SMatrix<f64, NU, NU>;

/// One inequality row `c_xᵀ x + c_wᵀ w ≤ b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Coefficients on the stage's state.
    pub cx: Vx,
    /// Coefficients on the stage's input.
    pub cw: Vu,
    /// Right-hand side.
    pub b: f64,
}

/// One stage's data.
#[derive(Debug, Clone)]
pub struct Stage {
    /// `A_k`.
    pub a: Mxx,
    /// `B_k`.
    pub b: Mxu,
    /// `c_k`.
    pub c: Vx,
    /// Cost Hessian, state block.
    pub hxx: Mxx,
    /// Cost Hessian, input–state block.
    pub hwx: Mux,
    /// Cost Hessian, input block.
    pub hww: Muu,
    /// Cost gradient, state part.
    pub gx: Vx,
    /// Cost gradient, input part.
    pub gw: Vu,
    /// The stage's inequality rows (capacity fixed at set-up).
    pub rows: Vec<Row>,
}

impl Stage {
    fn new(rows: usize) -> Self {
        Self {
            a: Mxx::zeros(),
            b: Mxu::zeros(),
            c: Vx::zeros(),
            hxx: Mxx::zeros(),
            hwx: Mux::zeros(),
            hww: Muu::zeros(),
            gx: Vx::zeros(),
            gw: Vu::zeros(),
            rows: Vec::with_capacity(rows),
        }
    }

    /// Adds a row (within the capacity given at set-up: no allocation).
    ///
    /// # Panics
    /// Beyond the capacity (a programming error: the capacity is the stage's row count).
    pub fn push(&mut self, cx: Vx, cw: Vu, b: f64) {
        assert!(self.rows.len() < self.rows.capacity(), "ocp: more rows than the stage was built for");
        self.rows.push(Row { cx, cw, b });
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

    /// Clears every stage's rows and cost (dynamics stay).
    pub fn clear(&mut self) {
        for s in &mut self.stages {
            s.rows.clear();
            s.hxx = Mxx::zeros();
            s.hwx = Mux::zeros();
            s.hww = Muu::zeros();
            s.gx = Vx::zeros();
            s.gw = Vu::zeros();
        }
    }

    /// The states of the input sequence `w` from `x0`, into `x` (`K + 1` entries).
    pub fn simulate(&self, w: &[Vu], x: &mut [Vx]) {
        x[0] = self.x0;
        for k in 0..self.horizon() {
            let s = &self.stages[k];
            x[k + 1] = s.a * x[k] + s.b * w[k] + s.c;
        }
    }

    /// The objective at `(x, w)`.
    pub fn objective(&self, x: &[Vx], w: &[Vu]) -> f64 {
        let k = self.horizon();
        let mut f = 0.0;
        for (j, s) in self.stages.iter().enumerate() {
            let (xj, wj) = (x[j], if j < k { w[j] } else { Vu::zeros() });
            f += 0.5 * (xj.dot(&(s.hxx * xj)) + wj.dot(&(s.hww * wj))) + wj.dot(&(s.hwx * xj));
            f += s.gx.dot(&xj) + s.gw.dot(&wj);
        }
        f
    }

    /// The largest row violation `max(0, c·z − b)` at `(x, w)`.
    pub fn max_violation(&self, x: &[Vx], w: &[Vu]) -> f64 {
        let k = self.horizon();
        let mut v: f64 = 0.0;
        for (j, s) in self.stages.iter().enumerate() {
            let wj = if j < k { w[j] } else { Vu::zeros() };
            for r in &s.rows {
                v = v.max(r.cx.dot(&x[j]) + r.cw.dot(&wj) - r.b);
            }
        }
        v
    }
}
