//! Geometric paths (docs/mathematics.md §2, §5).
//!
//! * Joint paths `q(s)` through waypoints: [`JointSpline`] (cubic, identical to scipy's
//!   `CubicSpline` with natural, not-a-knot or clamped ends) and [`JointLinear`].
//! * Cartesian tool paths `x_r(σ)` parameterised by arc length σ \[m\] ([`Curve`]):
//!   straight line, circle arc, polyline with circular blends, planar curve through samples.
//! * [`CartesianJointPath`]: a Cartesian path mapped to joints by inverse kinematics
//!   (closed form for a planar two-link arm, damped least squares otherwise), giving
//!   `q(s)`, `q'(s)`, `q''(s)`.
//! * [`PathFrame`]: the rotating path frame `R(σ)` with `R'(σ)`, `R''(σ)` used by the
//!   impedance controller.
//!
//! With `qd = q'(s) sd` and `qdd = q'(s) sdd + q''(s) sd²` (eqs. 2–3) these feed the
//! projected dynamics `tau = m(s) sdd + c(s) sd² + g(s)` (eq. 4).

mod curve;
mod frame;
mod ik;
mod spline;
mod table;

pub use curve::{Curve, CurvePoint, Piecewise, Sampled, Segment};
pub use frame::{FrameNormal, PathFrame, Transported};
pub use ik::{rotation_log, CartesianJointPath, IkSolver, TaskSpace, IK_TOLERANCE};
pub use spline::{CubicSpline, EndCondition, JointLinear, JointSpline};
pub use table::TabulatedPath;

use nalgebra::DVector;

/// Why a path could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    /// Bad geometry or arguments.
    #[error("invalid path: {0}")]
    Invalid(String),
    /// The path has no length.
    #[error("the path has zero length")]
    ZeroLength,
    /// Inverse kinematics found no configuration.
    #[error("path point at s = {s:.6} is unreachable: {detail}")]
    Unreachable {
        /// Path position \[m or path units\].
        s: f64,
        /// Why.
        detail: String,
    },
    /// The arm is singular on the path.
    #[error("the arm is singular at path position s = {s:.6}: {detail}")]
    Singular {
        /// Path position.
        s: f64,
        /// Why.
        detail: String,
    },
    /// The path leaves a joint's range.
    #[error("joint {joint} leaves its range at path position s = {s:.6} (q = {value:.6})")]
    JointLimit {
        /// Path position.
        s: f64,
        /// Joint name.
        joint: String,
        /// The position it would need.
        value: f64,
    },
}

/// `q(s)`, `q'(s) = dq/ds`, `q''(s) = d²q/ds²` at one path position.
#[derive(Debug, Clone, PartialEq)]
pub struct JointPoint {
    /// Joint positions \[rad or m\].
    pub q: DVector<f64>,
    /// First derivative with respect to the path parameter.
    pub dq: DVector<f64>,
    /// Second derivative with respect to the path parameter.
    pub ddq: DVector<f64>,
}

impl JointPoint {
    /// Zeros for `n` joints.
    pub fn zeros(n: usize) -> Self {
        Self { q: DVector::zeros(n), dq: DVector::zeros(n), ddq: DVector::zeros(n) }
    }
}

/// A joint path `q(s)` over `s ∈ [s0, sf]`.
pub trait JointPath: Send + Sync + std::fmt::Debug {
    /// Number of joints.
    fn n_dof(&self) -> usize;
    /// `(s0, sf)`.
    fn range(&self) -> (f64, f64);
    /// `q(s)`, `q'(s)`, `q''(s)` into `out` (sized for [`JointPath::n_dof`] joints).
    fn eval(&self, s: f64, out: &mut JointPoint);
    /// Interior positions where `q'` or `q''` jumps (evaluation there takes the right side).
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
}
