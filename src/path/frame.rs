//! The path frame `R(σ) = [t n b]` and its arc-length derivatives `R'(σ)`, `R''(σ)`
//! (docs/mathematics.md §5): tangent `t = x_r'`, and a normal chosen by the task:
//!
//! * [`FrameNormal::InPlane`] — a curve in a plane with unit normal `p` (a planar arm's
//!   working plane): `n = p × t` (in the plane, left of the direction of travel), `b = p`.
//! * [`FrameNormal::Surface`] — a curve on a surface with unit normal `n_s` (a wall, a
//!   table): `n = n_s`, `b = t × n_s`.
//! * [`FrameNormal::Sphere`], [`FrameNormal::Cylinder`] — a curve on a curved surface: `n` is
//!   the surface's outward normal at the curve point, `n = (c − o)/r` on a sphere (centre `o`),
//!   `n = P(c − a)/r` on a cylinder (`P = I − w wᵀ`, axis `w` through `a`), so
//!   `n' = P t / r`, `n'' = P c'' / r` (`P = I` on the sphere), and `b = t × n` with
//!   `b' = t' × n + t × n'`, `b'' = t'' × n + 2 t' × n' + t × n''`.
//!
//! Both are right-handed orthonormal frames when `t ⟂ p` (resp. `t ⟂ n_s`). A curve of lines
//! and arcs that leaves the plane ⟂ `p` (a segment along `p`, an arc in another plane) gets the
//! rotation-minimising frame instead ([`Transported`]): the normal is parallel-transported
//! along the curve from `n_0 = p × t_0` (another world axis when `t_0 ∥ p`), so the frame is
//! orthonormal everywhere and never degenerates; on a curve in the plane ⟂ `p` it equals the
//! `InPlane` frame.

use super::curve::{CurvePoint, Piecewise, Segment};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

/// How the normal of the path frame is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrameNormal {
    /// The curve lies in the plane with this unit normal.
    InPlane(Vector3<f64>),
    /// The curve lies on a surface with this unit normal.
    Surface(Vector3<f64>),
    /// The curve lies on the sphere of this centre and radius (outward normal).
    Sphere {
        /// Centre \[m\].
        center: Vector3<f64>,
        /// Radius \[m\].
        radius: f64,
    },
    /// The curve lies on the circular cylinder of this axis and radius (outward normal).
    Cylinder {
        /// A point on the axis \[m\].
        point: Vector3<f64>,
        /// Unit axis direction.
        axis: Vector3<f64>,
        /// Radius \[m\].
        radius: f64,
    },
}

impl FrameNormal {
    /// Whether the frame's normal turns with a curved surface (sphere, cylinder).
    pub fn is_curved_surface(&self) -> bool {
        matches!(self, FrameNormal::Sphere { .. } | FrameNormal::Cylinder { .. })
    }

    /// Whether the curve lies on a given surface (plane, sphere, cylinder).
    pub fn is_surface(&self) -> bool {
        !matches!(self, FrameNormal::InPlane(_))
    }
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
            FrameNormal::Sphere { center, radius } => {
                let n = (point.p - center) / radius;
                let (n1, n2) = (t / radius, dt / radius);
                Self::curved(t, dt, ddt, n, n1, n2)
            }
            FrameNormal::Cylinder { point: a, axis, radius } => {
                let proj = |v: Vector3<f64>| v - axis * axis.dot(&v);
                let n = proj(point.p - a) / radius;
                let (n1, n2) = (proj(t) / radius, proj(dt) / radius);
                Self::curved(t, dt, ddt, n, n1, n2)
            }
        };
        let m = |c: [Vector3<f64>; 3]| Matrix3::from_columns(&c);
        Self { r: m(cols[0]), dr: m(cols[1]), ddr: m(cols[2]) }
    }

    /// Columns of `R`, `R'`, `R''` for tangent `t` and normal `n` with their derivatives.
    fn curved(
        t: Vector3<f64>,
        dt: Vector3<f64>,
        ddt: Vector3<f64>,
        n: Vector3<f64>,
        dn: Vector3<f64>,
        ddn: Vector3<f64>,
    ) -> [[Vector3<f64>; 3]; 3] {
        [
            [t, n, t.cross(&n)],
            [dt, dn, dt.cross(&n) + t.cross(&dn)],
            [ddt, ddn, ddt.cross(&n) + dt.cross(&dn) * 2.0 + t.cross(&ddn)],
        ]
    }

    /// The frame's turning rate per arc length `w` (`R' Rᵀ = [w]×`) and its derivative `w'`
    /// (`[w']× = R'' Rᵀ + R' R'ᵀ`): a body carried with the frame at path speed `σ̇` turns at
    /// `ω = w σ̇` with `ω̇ = w σ̈ + w' σ̇²`. From the skew parts (exact for an orthonormal frame).
    pub fn turn_rate(&self) -> (Vector3<f64>, Vector3<f64>) {
        let vee =
            |m: Matrix3<f64>| Vector3::new(m[(2, 1)] - m[(1, 2)], m[(0, 2)] - m[(2, 0)], m[(1, 0)] - m[(0, 1)]) * 0.5;
        let w = vee(self.dr * self.r.transpose());
        let w1 = vee(self.ddr * self.r.transpose() + self.dr * self.dr.transpose());
        (w, w1)
    }
}

/// The rotation-minimising frame along lines, arcs and helices: constant along a line, turning
/// about the arc's axis `w` at the rate `1/r` along an arc (`R(σ) = Rot(w, σ/r) R_k`,
/// `R' = [w]× R / r`, `R'' = [w]×² R / r²`), along a helix (radius `r`, rise `h` per radian,
/// `ℓ = √(r² + h²)`) the screw's turn untwisted by the torsion `τ = h/ℓ²`:
/// `R(σ) = Rot(w, σ/ℓ) R_k Rot_x(−τ σ)`; continuous at the (tangent-continuous) joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Transported {
    starts: Vec<f64>,
    /// The frame at each segment's start.
    frames: Vec<Matrix3<f64>>,
    /// Per segment: how the frame turns along it.
    turn: Vec<Turn>,
}

/// How the rotation-minimising frame turns along one segment.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Turn {
    /// A line: constant.
    None,
    /// An arc: about its unit axis at the curvature `1/r`.
    Arc(Vector3<f64>, f64),
    /// A helix: the screw's turn about the unit axis at `rate` = 1/ℓ per metre, untwisted by
    /// the torsion τ about the tangent: `R(s) = Rot(w, s/ℓ) R_0 Rot_x(−τ s)`.
    Helix { w: Vector3<f64>, rate: f64, torsion: f64 },
}

impl Transported {
    /// Whether `curve` leaves the plane ⟂ `p` (then the `InPlane` frame degenerates).
    pub fn needed(curve: &Piecewise, p: &Vector3<f64>) -> bool {
        curve.segments().iter().any(|seg| match seg {
            Segment::Line { dir, .. } => dir.dot(p).abs() > 1e-9,
            Segment::Arc { u, v, .. } => u.dot(p).abs() > 1e-9 || v.dot(p).abs() > 1e-9,
            Segment::Helix { .. } => true,
        })
    }

    /// The frame along `curve`, its normal at the start `p × t_0` (normalised; when the start
    /// tangent is within 25° of `p`, the world axis least aligned with it takes `p`'s place).
    pub fn new(curve: &Piecewise, p: &Vector3<f64>) -> Self {
        let segs = curve.segments();
        let t0 = segs.first().map_or(Vector3::x(), |s| s.eval(0.0).d1);
        let mut up = *p;
        if up.cross(&t0).norm() < 0.42 {
            let axes = [Vector3::x(), Vector3::y(), Vector3::z()];
            up = axes.into_iter().min_by(|a, b| a.dot(&t0).abs().total_cmp(&b.dot(&t0).abs())).unwrap_or(*p);
        }
        let n0 = up.cross(&t0).normalize();
        let mut r = Matrix3::from_columns(&[t0, n0, t0.cross(&n0)]);
        let (mut starts, mut frames, mut turn) = (Vec::new(), Vec::new(), Vec::new());
        let mut at = 0.0;
        for seg in segs {
            starts.push(at);
            frames.push(r);
            at += seg.length();
            match seg {
                Segment::Line { .. } => turn.push(Turn::None),
                Segment::Arc { u, v, radius, sweep, .. } => {
                    let w = u.cross(v).normalize();
                    turn.push(Turn::Arc(w, 1.0 / radius));
                    r = Rotation3::from_axis_angle(&Unit::new_unchecked(w), *sweep) * r;
                }
                Segment::Helix { u, v, w, radius, rise, .. } => {
                    // The screw turns about u × v (= ±w); its advance along that axis per
                    // radian gives the torsion τ = h/ℓ².
                    let axis = u.cross(v).normalize();
                    let l = radius.hypot(*rise);
                    let h = rise * w.dot(&axis);
                    let t = Turn::Helix { w: axis, rate: 1.0 / l, torsion: h / (l * l) };
                    turn.push(t);
                    r = Self::turned(&t, &r, seg.length()).r;
                }
            }
        }
        Self { starts, frames, turn }
    }

    /// The frame `s` along a segment that starts with `r0`.
    fn turned(turn: &Turn, r0: &Matrix3<f64>, s: f64) -> PathFrame {
        match *turn {
            Turn::None => PathFrame { r: *r0, dr: Matrix3::zeros(), ddr: Matrix3::zeros() },
            Turn::Arc(w, kappa) => {
                let r = Rotation3::from_axis_angle(&Unit::new_unchecked(w), s * kappa) * r0;
                let wx = w.cross_matrix();
                PathFrame { r, dr: wx * r * kappa, ddr: wx * wx * r * (kappa * kappa) }
            }
            Turn::Helix { w, rate, torsion } => {
                // R = G R_0 X: G' = A G (A = [w]× / ℓ), X' = −τ X B (B = [e_x]×, commuting with X).
                let g = Rotation3::from_axis_angle(&Unit::new_unchecked(w), s * rate).into_inner();
                let x = Rotation3::from_axis_angle(&Vector3::x_axis(), -torsion * s).into_inner();
                let r = g * r0 * x;
                let a = w.cross_matrix() * rate;
                let b = Vector3::x().cross_matrix();
                let dr = a * r - r * b * torsion;
                let ddr = a * a * r - a * r * b * (2.0 * torsion) + r * b * b * (torsion * torsion);
                PathFrame { r, dr, ddr }
            }
        }
    }

    /// The frame at arc length `s` (the end segments extended beyond the ends).
    pub fn at(&self, s: f64) -> PathFrame {
        let k = self.starts.partition_point(|x| *x <= s).saturating_sub(1);
        Self::turned(&self.turn[k], &self.frames[k], s - self.starts[k])
    }
}
