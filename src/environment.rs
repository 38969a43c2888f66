//! The contact environment (docs/mathematics.md §8): compliant surfaces the tool can touch,
//! each a unilateral spring–damper along its normal. The simulated robot feels it and the
//! predictive controller's model uses the same geometry, so both live here, below either.
//!
//! For penetration `p = (x_w − x)·n_w > 0` and its rate `ṗ`, the force on the tool is
//! `f = max(0, K_w p + D_w ṗ) n_w` (a wall never pulls); outside, nothing.

use nalgebra::Vector3;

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

    /// Force on the tool \[N\]: `max(0, K p + D ṗ) n` inside, zero outside.
    pub fn force(&self, x: &Vector3<f64>, xd: &Vector3<f64>) -> Vector3<f64> {
        let (p, pd) = self.penetration(x, xd);
        if p <= 0.0 {
            return Vector3::zeros();
        }
        self.normal * (self.stiffness * p + self.damping * pd).max(0.0)
    }
}

/// Contact surfaces around the robot.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Environment {
    /// Contact planes.
    pub walls: Vec<Wall>,
}

impl Environment {
    /// Total force on the tool at position `x`, velocity `xd` \[N\].
    pub fn force(&self, x: &Vector3<f64>, xd: &Vector3<f64>) -> Vector3<f64> {
        self.walls.iter().map(|w| w.force(x, xd)).sum()
    }

    /// No contact surface at all.
    pub fn is_empty(&self) -> bool {
        self.walls.is_empty()
    }
}
