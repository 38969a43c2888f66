//! The path frame `R(σ) = [t n b]` and its arc-length derivatives `R'(σ)`, `R''(σ)`
//! (docs/mathematics.md §5): tangent `t = x_r'`, and a normal chosen by the task:
//!
//! * [`FrameNormal::InPlane`] — a curve in a plane with unit normal `p` (a planar arm's
//!   working plane): `n = p × t` (in the plane, left of the direction of travel), `b = p`.
//! * [`FrameNormal::Surface`] — a curve on a surface with unit normal `n_s` (a wall, a
//!   table): `n = n_s`, `b = t × n_s`.
//!
//! Both are right-handed orthonormal frames when `t ⟂ p` (resp. `t ⟂ n_s`).

use super::curve::CurvePoint;
use nalgebra::{Matrix3, Vector3};

/// How the normal of the path frame is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrameNormal {
    /// The curve lies in the plane with this unit normal.
    InPlane(Vector3<f64>),
    /// The curve lies on a surface with this unit normal.
    Surface(Vector3<f64>),
}

/// `R`, `dR/dσ`, `d²R/dσ²` (columns `t, n, b`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathFrame {
    /// Rotation of the path frame in the world.
    pub r: Matrix3<f64>,
    /// `R'(σ)` [1/m].
    pub dr: Matrix3<f64>,
    /// `R''(σ)` [1/m²].
    pub ddr: Matrix3<f64>,
}

impl PathFrame {
    /// The frame at a curve point.
    pub fn at(point: &CurvePoint, normal: FrameNormal) -> Self {
        let (t, dt, ddt) = (point.d1, point.d2, point.d3);
        let cols = match normal {
            FrameNormal::InPlane(p) => {
                [[t, p.cross(&t), p], [dt, p.cross(&dt), Vector3::zeros()], [ddt, p.cross(&ddt), Vector3::zeros()]]
            }
            FrameNormal::Surface(ns) => {
                [[t, ns, t.cross(&ns)], [dt, Vector3::zeros(), dt.cross(&ns)], [ddt, Vector3::zeros(), ddt.cross(&ns)]]
            }
        };
        let m = |c: [Vector3<f64>; 3]| Matrix3::from_columns(&c);
        Self { r: m(cols[0]), dr: m(cols[1]), ddr: m(cols[2]) }
    }
}
