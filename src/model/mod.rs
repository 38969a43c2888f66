//! Robot models: a serial kinematic chain read from URDF into an immutable
//! [`RobotModel`].
//!
//! The model holds what the dynamics of docs/mathematics.md §1 need:
//!
//! ```text
//! tau = M(q) qdd + C(q, qd) qd + Fv qd + Fs sgn(qd) + G(q) - J(q)^T f_ext
//! ```
//!
//! for every moving joint: its placement in the parent frame, its axis, the
//! rigid body it carries (mass, centre of mass, rotational inertia, with every
//! link attached through `fixed` joints merged in), its limits (`<limit effort
//! velocity lower upper>`) and its friction (`<dynamics damping friction>`:
//! viscous `Fv` \[N m s/rad\], Coulomb `Fs` \[N m\]). The tool frame is the leaf
//! link of the chain (or a named link), fixed to the last moving body.
//!
//! Models are immutable and `Send + Sync`: share them with `Arc`; every
//! algorithm writes into a [`crate::dynamics::Workspace`] built from the model.

pub mod store;
mod urdf;

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};

pub use store::ModelStore;
pub use urdf::parse_urdf;

/// Standard gravity acceleration in the world frame \[m/s²\] (URDF convention: z up).
pub const STANDARD_GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

/// The kind of a moving joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Rotation about the axis \[rad\]; URDF `revolute` and `continuous`.
    Revolute,
    /// Translation along the axis \[m\].
    Prismatic,
}

/// Limits of one joint, from URDF `<limit>`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct JointLimits {
    /// Lowest position \[rad or m\] (−∞ for continuous joints).
    pub lower: f64,
    /// Highest position \[rad or m\] (+∞ for continuous joints).
    pub upper: f64,
    /// Largest actuator effort, symmetric \[N m or N\].
    pub effort: f64,
    /// Largest speed, symmetric \[rad/s or m/s\].
    pub velocity: f64,
}

/// Joint friction `tau_f = viscous * qd + coulomb * sgn(qd)`, from URDF `<dynamics>`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Friction {
    /// Viscous coefficient `Fv` \[N m s/rad\] (URDF `damping`).
    pub viscous: f64,
    /// Coulomb torque `Fs` \[N m\] (URDF `friction`).
    pub coulomb: f64,
}

/// Mass properties of a rigid body, expressed in the frame of the joint that moves it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyInertia {
    /// Mass \[kg\].
    pub mass: f64,
    /// Centre of mass in the joint frame \[m\].
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, axes of the joint frame \[kg m²\].
    pub inertia_com: Matrix3<f64>,
}

impl BodyInertia {
    /// A body without mass.
    pub fn zero() -> Self {
        Self { mass: 0.0, com: Vector3::zeros(), inertia_com: Matrix3::zeros() }
    }

    /// This body seen from another frame: `pose` maps this body's frame into it.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Self {
        let r = pose.rotation.to_rotation_matrix();
        let r = r.matrix();
        Self {
            mass: self.mass,
            com: (pose * nalgebra::Point3::from(self.com)).coords,
            inertia_com: r * self.inertia_com * r.transpose(),
        }
    }

    /// The rigid union of two bodies expressed in the same frame.
    pub fn merged(&self, other: &Self) -> Self {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Self::zero();
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |b: &Self| {
            let d = b.com - com;
            b.inertia_com + b.mass * (Matrix3::identity() * d.norm_squared() - d * d.transpose())
        };
        Self { mass, com, inertia_com: shift(self) + shift(other) }
    }

    /// First moment of mass `m c` \[kg m\].
    pub fn first_moment(&self) -> Vector3<f64> {
        self.com * self.mass
    }

    /// Rotational inertia about the frame origin \[kg m²\].
    pub fn inertia_origin(&self) -> Matrix3<f64> {
        let c = self.com;
        self.inertia_com + self.mass * (Matrix3::identity() * c.norm_squared() - c * c.transpose())
    }
}

/// One moving joint of the serial chain with the body it carries.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    /// Name of the URDF link this joint moves (its child link).
    pub link: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Placement of the joint frame in the previous joint frame (or in the base frame)
    /// at zero joint position; fixed joints in between are folded in.
    pub placement: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Limits.
    pub limits: JointLimits,
    /// Friction.
    pub friction: Friction,
    /// The moving body (child link plus everything fixed to it), in the joint frame.
    pub body: BodyInertia,
    /// Cached for the recursions: the rotation of `placement` as a matrix, the axis'
    /// cross-product matrix `[a]×` and outer product `a aᵀ`.
    pub(crate) cache: JointCache,
}

/// Per-joint constants the dynamics recursions use every call.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct JointCache {
    pub(crate) placement_rot: Matrix3<f64>,
    pub(crate) axis_cross: Matrix3<f64>,
    pub(crate) axis_outer: Matrix3<f64>,
}

impl JointCache {
    pub(crate) fn new(placement: &Isometry3<f64>, axis: &Vector3<f64>) -> Self {
        Self {
            placement_rot: placement.rotation.to_rotation_matrix().into_inner(),
            axis_cross: axis.cross_matrix(),
            axis_outer: axis * axis.transpose(),
        }
    }
}

/// An immutable serial-chain robot model.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    /// Robot name from the URDF.
    pub name: String,
    /// The file it was read from, if any.
    pub source: Option<PathBuf>,
    /// Name of the root (base) link.
    pub base_link: String,
    /// Name of the tool link.
    pub tool_link: String,
    /// The moving joints from base to tool.
    pub joints: Vec<Joint>,
    /// Tool frame in the last joint frame.
    pub tool: Isometry3<f64>,
    /// Gravity acceleration in the world (base) frame \[m/s²\].
    pub gravity: Vector3<f64>,
}

/// Why a model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The XML is not a URDF robot.
    #[error("{file}: not a valid URDF: {detail}")]
    Parse {
        /// The file.
        file: String,
        /// What the parser said.
        detail: String,
    },
    /// A URDF element is not acceptable for a serial-chain model.
    #[error("{file}: {element}: {detail}")]
    Invalid {
        /// The file.
        file: String,
        /// The element, e.g. `link "forearm"` or `joint "elbow"`.
        element: String,
        /// What is wrong with it.
        detail: String,
    },
}

/// Most bytes of a URDF file read \[B\].
pub const MAX_URDF_BYTES: u64 = 16 << 20;

/// Reads at most `limit` bytes of a regular file as UTF-8 text.
///
/// # Errors
/// The I/O error, also for a file that is not a regular file or is larger than `limit`.
pub fn read_capped(path: &Path, limit: u64) -> std::io::Result<String> {
    use std::io::{Error, ErrorKind, Read};
    // Checked before opening: opening a FIFO would block.
    if !std::fs::metadata(path)?.is_file() {
        return Err(Error::new(ErrorKind::InvalidInput, "not a regular file"));
    }
    let f = std::fs::File::open(path)?;
    let mut text = String::new();
    f.take(limit + 1).read_to_string(&mut text)?;
    if text.len() as u64 > limit {
        return Err(Error::new(ErrorKind::InvalidData, format!("larger than {limit} bytes")));
    }
    Ok(text)
}

impl RobotModel {
    /// Reads a URDF file; the tool is the leaf link of the chain.
    ///
    /// # Errors
    /// [`ModelError`] naming the file and the offending element: unreadable file,
    /// malformed XML, a branching tree, an unknown or unsupported joint type, a moving
    /// body without mass, non-finite or non-physical numbers.
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        Self::from_urdf_file_with_tool(path, None)
    }

    /// Reads a URDF file with a named tool link (which must lie on the chain).
    ///
    /// # Errors
    /// As [`RobotModel::from_urdf_file`], and when the tool link is not on the chain.
    pub fn from_urdf_file_with_tool(path: impl AsRef<Path>, tool_link: Option<&str>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = read_capped(path, MAX_URDF_BYTES).map_err(|source| ModelError::Io { file: file.clone(), source })?;
        let mut model = parse_urdf(&text, &file, tool_link)?;
        model.source = Some(path.to_path_buf());
        Ok(model)
    }

    /// Number of moving joints.
    pub fn n_dof(&self) -> usize {
        self.joints.len()
    }

    /// Effort limits \[N m or N\].
    pub fn effort_limits(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.limits.effort).collect()
    }

    /// Speed limits \[rad/s or m/s\].
    pub fn velocity_limits(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.limits.velocity).collect()
    }

    /// Joint names in chain order.
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// Total moving mass \[kg\].
    pub fn total_mass(&self) -> f64 {
        self.joints.iter().map(|j| j.body.mass).sum()
    }

    /// A copy whose masses and inertias are multiplied by `factor` (centres of mass
    /// unchanged): the "true robot" of a simulation when the nominal model's masses are
    /// `1/factor` of the robot's (Jia et al.: `factor = 1/0.95`).
    ///
    /// # Panics
    /// If `factor` is not finite and positive.
    pub fn with_mass_scale(&self, factor: f64) -> Self {
        assert!(factor.is_finite() && factor > 0.0, "mass scale must be finite and positive, got {factor}");
        let mut m = self.clone();
        for j in &mut m.joints {
            j.body.mass *= factor;
            j.body.inertia_com *= factor;
        }
        m
    }

    /// A copy with friction replaced (e.g. removed, for energy checks).
    pub fn with_friction(&self, friction: &[Friction]) -> Self {
        assert_eq!(friction.len(), self.n_dof(), "one friction entry per joint");
        let mut m = self.clone();
        for (j, f) in m.joints.iter_mut().zip(friction) {
            j.friction = *f;
        }
        m
    }

    /// Checks that a joint-space vector has one finite entry per joint.
    ///
    /// # Errors
    /// A message naming `what`, the expected and the actual length, or the first
    /// non-finite entry.
    pub fn check_vector(&self, what: &str, v: &[f64]) -> Result<(), String> {
        if v.len() != self.n_dof() {
            return Err(format!("{what} has {} entries, the model has {} joints", v.len(), self.n_dof()));
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(format!("{what}[{i}] is not finite ({})", v[i]));
        }
        Ok(())
    }
}

/// Builds an isometry from URDF `xyz` and `rpy` (fixed-axis roll, pitch, yaw).
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}
