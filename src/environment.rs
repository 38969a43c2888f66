//! The contact environment (docs/mathematics.md §8): compliant surfaces the tool can touch —
//! planes, solid spheres and solid cylinders — each a unilateral spring–damper along its
//! normal with optional Coulomb friction along the surface. The simulated robot feels it and
//! the predictive controller's model uses the same geometry, so both live here, below either.
//!
//! For the tool point `x` the surface gives the outward unit normal `n` at the nearest surface
//! point and the penetration `p > 0` inside:
//!
//! | shape | `n` | `p` |
//! |---|---|---|
//! | plane (point `x_w`, normal `n_w`) | `n_w` | `(x_w − x)·n_w` |
//! | sphere (centre `c`, radius `r`) | `(x − c)/‖x − c‖` | `r − ‖x − c‖` |
//! | cylinder (axis point `a`, unit axis `w`, radius `r`) | `P(x − a)/‖P(x − a)‖`, `P = I − w wᵀ` | `r − ‖P(x − a)‖` |
//!
//! With `ṗ = −ẋ·n` the normal force is `f_n = max(0, K_w p + D_w ṗ)` (a surface never pulls)
//! and the friction opposes the sliding velocity `v_t = ẋ − (ẋ·n) n`, regularised below
//! [`FRICTION_SLIP`] so that it is smooth at rest:
//! `f = f_n n − μ f_n v_t / √(‖v_t‖² + v_s²)`. Outside (`p ≤ 0`) nothing.

use nalgebra::Vector3;

/// Sliding speed `v_s` below which Coulomb friction is regularised \[m/s\].
pub const FRICTION_SLIP: f64 = 1e-3;

/// A contact plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    /// A point on the surface \[m\].
    pub point: Vector3<f64>,
    /// Unit outward normal (into free space).
    pub normal: Vector3<f64>,
    /// K_w \[N/m\].
    pub stiffness: f64,
    /// D_w \[N s/m\].
    pub damping: f64,
}

impl Wall {
    /// Penetration `p` \[m\] (positive inside) and its rate `ṗ` \[m/s\].
    pub fn penetration(&self, x: &Vector3<f64>, xd: &Vector3<f64>) -> (f64, f64) {
        ((self.point - x).dot(&self.normal), -xd.dot(&self.normal))
    }

    /// Force on the tool \[N\]: `max(0, K p + D ṗ) n` inside, zero outside (no friction).
    pub fn force(&self, x: &Vector3<f64>, xd: &Vector3<f64>) -> Vector3<f64> {
        Surface::from(*self).force(x, xd)
    }
}

/// The geometry of a contact surface (the solid is on the side opposite the normal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A plane through `point` with the unit outward `normal`.
    Plane {
        /// A point on the plane \[m\].
        point: Vector3<f64>,
        /// Unit outward normal.
        normal: Vector3<f64>,
    },
    /// A solid ball.
    Sphere {
        /// Centre \[m\].
        center: Vector3<f64>,
        /// Radius \[m\].
        radius: f64,
    },
    /// A solid, infinitely long circular cylinder.
    Cylinder {
        /// A point on the axis \[m\].
        point: Vector3<f64>,
        /// Unit axis direction.
        axis: Vector3<f64>,
        /// Radius \[m\].
        radius: f64,
    },
}

impl Shape {
    /// Outward unit normal at the surface point nearest to `x`, and the penetration of `x`
    /// (positive inside) \[m\]. On a sphere's centre or a cylinder's axis the normal is
    /// undefined; world z (or the axis' normal nearest to it) is taken.
    pub fn contact(&self, x: &Vector3<f64>) -> (Vector3<f64>, f64) {
        match *self {
            Shape::Plane { point, normal } => (normal, (point - x).dot(&normal)),
            Shape::Sphere { center, radius } => {
                let r = x - center;
                let d = r.norm();
                let n = if d > 1e-12 { r / d } else { Vector3::z() };
                (n, radius - d)
            }
            Shape::Cylinder { point, axis, radius } => {
                let r0 = x - point;
                let r = r0 - axis * axis.dot(&r0);
                let d = r.norm();
                let n = if d > 1e-12 {
                    r / d
                } else {
                    let z = Vector3::z() - axis * axis.z;
                    if z.norm() > 1e-9 {
                        z.normalize()
                    } else {
                        Vector3::x()
                    }
                };
                (n, radius - d)
            }
        }
    }

    /// The outward normal at a point on (or near) the surface.
    pub fn normal_at(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.contact(x).0
    }
}

/// A compliant contact surface: a [`Shape`] with its spring, damper and friction coefficient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    /// Geometry.
    pub shape: Shape,
    /// K_w \[N/m\].
    pub stiffness: f64,
    /// D_w \[N s/m\].
    pub damping: f64,
    /// Coulomb friction coefficient μ along the surface (0: frictionless).
    pub friction: f64,
}

impl From<Wall> for Surface {
    fn from(w: Wall) -> Self {
        Surface {
            shape: Shape::Plane { point: w.point, normal: w.normal },
            stiffness: w.stiffness,
            damping: w.damping,
            friction: 0.0,
        }
    }
}

impl Surface {
    /// Normal force magnitude `f_n` \[N\] and the outward normal at tool position `x`, velocity
    /// `xd` (`f_n = 0` outside).
    pub fn normal_force(&self, x: &Vector3<f64>, xd: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let (n, p) = self.shape.contact(x);
        if !(p > 0.0) {
            return (0.0, n);
        }
        let pd = -xd.dot(&n);
        ((self.stiffness * p + self.damping * pd).max(0.0), n)
    }

    /// Force on the tool \[N\]: normal spring–damper plus regularised Coulomb friction.
    pub fn force(&self, x: &Vector3<f64>, xd: &Vector3<f64>) -> Vector3<f64> {
        let (fn_, n) = self.normal_force(x, xd);
        if fn_ == 0.0 {
            return Vector3::zeros();
        }
        let mut f = n * fn_;
        if self.friction > 0.0 {
            let vt = xd - n * xd.dot(&n);
            let scale = (vt.norm_squared() + FRICTION_SLIP * FRICTION_SLIP).sqrt();
            f -= vt * (self.friction * fn_ / scale);
        }
        f
    }
}

/// Contact surfaces around the robot.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Environment {
    /// Contact surfaces.
    pub surfaces: Vec<Surface>,
}

impl Environment {
    /// Planes only, frictionless.
    pub fn walls(walls: &[Wall]) -> Self {
        Self { surfaces: walls.iter().map(|w| Surface::from(*w)).collect() }
    }

    /// Total force on the tool at position `x`, velocity `xd` \[N\].
    pub fn force(&self, x: &Vector3<f64>, xd: &Vector3<f64>) -> Vector3<f64> {
        self.surfaces.iter().map(|s| s.force(x, xd)).sum()
    }

    /// No contact surface at all.
    pub fn is_empty(&self) -> bool {
        self.surfaces.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_and_cylinder_push_along_their_normal_and_friction_opposes_sliding() {
        let s = Surface {
            shape: Shape::Sphere { center: Vector3::zeros(), radius: 0.2 },
            stiffness: 1000.0,
            damping: 0.0,
            friction: 0.5,
        };
        // 1 mm inside at 45° in x–z, sliding along y at 0.1 m/s (tangential).
        let dir = Vector3::new(1.0, 0.0, 1.0).normalize();
        let x = dir * 0.199;
        let f = s.force(&x, &Vector3::new(0.0, 0.1, 0.0));
        let fn_ = f.dot(&dir);
        assert!((fn_ - 1.0).abs() < 1e-12, "{fn_}");
        let mu = 0.5 * 0.1 / (0.01f64 + 1e-6).sqrt();
        assert!((f.y + mu).abs() < 1e-12, "{}", f.y);
        assert!(s.force(&(dir * 0.201), &Vector3::zeros()).norm() == 0.0);
        let c = Surface {
            shape: Shape::Cylinder { point: Vector3::new(0.0, 0.0, 5.0), axis: Vector3::z(), radius: 0.1 },
            stiffness: 2000.0,
            damping: 0.0,
            friction: 0.0,
        };
        // Anywhere along the axis: only the radial distance counts.
        let f = c.force(&Vector3::new(0.0, 0.098, -3.0), &Vector3::zeros());
        assert!((f - Vector3::new(0.0, 4.0, 0.0)).norm() < 1e-9, "{f}");
    }
}
