//! The task file's schema: one serde type per TOML section, unknown keys refused, string
//! choices as enums (the controller sections are [`super::controller`]). Values are checked in [`super::validate`]; the README documents every
//! field.

pub use super::controller::{ControllerKind, ControllerSection, IdentifySection, RobustSection};
use crate::path::EndCondition;
use crate::plan::socp::SocpSolver;
use crate::plan::Method;
use crate::plan::Profile;
use serde::Deserialize;
use std::path::PathBuf;

/// `path.task_space`: what inverse kinematics holds along a Cartesian path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskSpaceKind {
    /// The tool position in the arm plane (default for two joints).
    Planar,
    /// The tool position in space.
    Position,
    /// Position and the initial orientation (default for more than two joints).
    Pose,
}

/// `[model]`: the controller's (nominal) robot model and the true plant's deviation.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSection {
    /// URDF file, relative to the task file.
    pub urdf: PathBuf,
    /// Tool link (default: the chain's leaf).
    #[serde(default)]
    pub tool_link: Option<String>,
    /// The simulated plant's masses and inertias are the model's times this factor
    /// (Jia et al.: the model is 0.95 of the robot, `mass_scale = 1/0.95`).
    #[serde(default = "one")]
    pub mass_scale: f64,
    /// The simulated plant's viscous friction per joint \[N m s/rad\] (default: the URDF's).
    #[serde(default)]
    pub plant_viscous: Option<Vec<f64>>,
    /// The simulated plant's Coulomb friction per joint \[N m\] (default: the URDF's).
    #[serde(default)]
    pub plant_coulomb: Option<Vec<f64>>,
    /// An `identify` report (`identified.json`, relative to the task file): the controller's
    /// model is the URDF's with masses and inertias × its `mass_scale_identified` (the plant
    /// stays the URDF's × `mass_scale`). Local task files only.
    #[serde(default)]
    pub identified: Option<PathBuf>,
    /// The same scale given as a number (what a client sends a service in place of the file).
    #[serde(default)]
    pub identified_mass_scale: Option<f64>,
}

fn one() -> f64 {
    1.0
}

/// Path kinds of `[path] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PathKind {
    /// Straight tool line `start` → `end`.
    Line,
    /// Circle arc around `center` from `start`, `sweep_deg` about `normal`.
    Arc,
    /// Helix (a spiral on a cylinder) about the axis through `center` along `normal` from
    /// `start`, `sweep_deg` about it, advancing `pitch` along it per turn.
    Helix,
    /// Straight segments through `points` with circular blends of `blend_radius`.
    Polyline,
    /// Planar curve through 2-D `samples` in the plane `origin`, `e1`, `e2`.
    Samples,
    /// Joint-space cubic spline through `waypoints` (scipy `CubicSpline` semantics).
    JointSpline,
    /// Joint-space straight segments through `waypoints`.
    JointLinear,
}

/// `[path]`: the geometric path. Which fields apply depends on `kind`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathSection {
    /// The path kind.
    pub kind: PathKind,
    /// `line`, `arc`: start point \[m\].
    #[serde(default)]
    pub start: Option<[f64; 3]>,
    /// `line`: end point \[m\].
    #[serde(default)]
    pub end: Option<[f64; 3]>,
    /// `arc`: centre \[m\].
    #[serde(default)]
    pub center: Option<[f64; 3]>,
    /// `arc`: rotation axis, right-hand rule (default z).
    #[serde(default)]
    pub normal: Option<[f64; 3]>,
    /// `arc`, `helix`: swept angle \[deg\].
    #[serde(default)]
    pub sweep_deg: Option<f64>,
    /// `helix`: advance along the axis per full turn \[m\] (signed).
    #[serde(default)]
    pub pitch: Option<f64>,
    /// `polyline`: corner points \[m\].
    #[serde(default)]
    pub points: Option<Vec<[f64; 3]>>,
    /// `polyline`: blend radius \[m\].
    #[serde(default)]
    pub blend_radius: Option<f64>,
    /// `samples`: points in plane coordinates \[m\].
    #[serde(default)]
    pub samples: Option<Vec<[f64; 2]>>,
    /// `samples`: the plane (default: the x-y plane through the origin).
    #[serde(default)]
    pub samples_plane: Option<PlaneSection>,
    /// `joint_spline`, `joint_linear`: joint waypoints.
    #[serde(default)]
    pub waypoints: Option<Vec<Vec<f64>>>,
    /// `joint_spline`, `joint_linear`: path positions of the waypoints (default uniform on [0, 1]).
    #[serde(default)]
    pub knots: Option<Vec<f64>>,
    /// `joint_spline`: `natural`, `not-a-knot` (default) or `clamped`.
    #[serde(default)]
    pub end_condition: Option<EndCondition>,
    /// Cartesian paths: initial configuration — IK seed, solution branch, locked joints' values.
    #[serde(default)]
    pub q_init: Option<Vec<f64>>,
    /// Cartesian paths: `planar` (tool position in the arm plane; default for 2 joints),
    /// `position`, or `pose` (position and the initial orientation held; default otherwise).
    #[serde(default)]
    pub task_space: Option<TaskSpaceKind>,
    /// Cartesian paths: the arm plane of a `planar` task, and the plane whose normal orients
    /// the path frame (default: normal to the first joint axis at `q_init`).
    #[serde(default)]
    pub plane: Option<PlaneSection>,
    /// Cartesian paths: joints held at their `q_init` value (default: the last `n − task dims`).
    #[serde(default)]
    pub lock_joints: Option<Vec<usize>>,
    /// Cartesian paths: IK node spacing along the path \[m\] (default 0.002).
    #[serde(default)]
    pub ik_step: Option<f64>,
    /// Cartesian paths: the surface the curve lies on (a plane, sphere or cylinder). The path
    /// frame's normal is then the surface's outward normal along the curve, and an arm that
    /// holds its orientation keeps the tool's start pose relative to that frame (the tool axis
    /// follows the normal).
    #[serde(default)]
    pub surface: Option<PathSurfaceSection>,
}

/// `[path.surface]`: the surface a Cartesian curve lies on.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PathSurfaceSection {
    /// A plane through `point` with the outward `normal`.
    Plane {
        /// A point of the plane \[m\].
        point: [f64; 3],
        /// Outward normal.
        normal: [f64; 3],
    },
    /// A sphere (outward normal: away from the centre).
    Sphere {
        /// Centre \[m\].
        center: [f64; 3],
        /// Radius \[m\].
        radius: f64,
    },
    /// A circular cylinder (outward normal: away from the axis).
    Cylinder {
        /// A point on the axis \[m\].
        point: [f64; 3],
        /// Axis direction.
        axis: [f64; 3],
        /// Radius \[m\].
        radius: f64,
    },
}

/// A plane: origin and two orthonormal axes.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneSection {
    /// A point of the plane \[m\].
    #[serde(default)]
    pub origin: [f64; 3],
    /// First axis.
    pub e1: [f64; 3],
    /// Second axis.
    pub e2: [f64; 3],
}

/// `[limits]`: torque, joint speed/acceleration and tool speed limits.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsSection {
    /// Symmetric torque limits per joint \[N m\] (default: the URDF efforts).
    #[serde(default)]
    pub torque: Option<Vec<f64>>,
    /// Factor on the torque limits (default 1).
    #[serde(default)]
    pub torque_scale: Option<f64>,
    /// Joint speed limits \[rad/s\] (default: the URDF's `<limit velocity>`, unless
    /// `use_urdf_velocity = false`).
    #[serde(default)]
    pub joint_velocity: Option<Vec<f64>>,
    /// Whether the URDF `<limit velocity>` values are the joint speed limits when
    /// `joint_velocity` is not given (default `true`; `false`: no joint speed limits).
    #[serde(default)]
    pub use_urdf_velocity: Option<bool>,
    /// Factor on the joint speed limits (default 1).
    #[serde(default)]
    pub velocity_scale: Option<f64>,
    /// Symmetric joint acceleration limits \[rad/s²\] (default: none).
    #[serde(default)]
    pub joint_acceleration: Option<Vec<f64>>,
    /// Tool speed limit \[m/s\] (default: none).
    #[serde(default)]
    pub tool_speed: Option<f64>,
}

/// `[planner]`: offline time-optimal planning.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerSection {
    /// `socp` (Verscheure, Clarabel), `reach` (TOPP-RA reachability) or `shoot` (Bobrow).
    #[serde(default = "socp")]
    pub method: Method,
    /// Number of grid intervals N.
    #[serde(default = "grid")]
    pub grid: usize,
    /// γ1, weight of the thermal energy ∫Σ(τ_i/τ_max,i)² dt.
    #[serde(default)]
    pub gamma_energy: f64,
    /// γ2, weight of the torque variation Σ∫|τ_i'(s)| ds.
    #[serde(default)]
    pub gamma_rate: f64,
    /// Path speed at the start \[path units/s\].
    #[serde(default)]
    pub start_speed: f64,
    /// Path speed at the end.
    #[serde(default)]
    pub end_speed: f64,
    /// Fraction of the torque limits the offline plan may use (Jia et al.: limits "artificially
    /// set lower on purpose" leave headroom for feedback); the controllers keep the full limits.
    #[serde(default = "one")]
    pub torque_fraction: f64,
    /// Place the grid's intervals where a first time-optimal pass has its σ̈ change fast
    /// (`pathvel::plan::adapted_samples`) instead of uniformly.
    #[serde(default)]
    pub adapt_grid: bool,
    /// The SOCP's solver: `banded` (the default: a banded interior point, Clarabel as its
    /// fallback) or `clarabel` (Clarabel alone).
    #[serde(default)]
    pub socp_solver: SocpSolver,
    /// The profile class: `constant` (the default: σ̈ constant per interval, toppra's scheme)
    /// or `linear` (σ̈ linear per interval, every limit certified along each interval; the
    /// duration converges at second order in the grid).
    #[serde(default)]
    pub profile: Profile,
}

fn socp() -> Method {
    Method::Socp
}
fn grid() -> usize {
    1000
}

impl Default for PlannerSection {
    fn default() -> Self {
        Self {
            method: socp(),
            grid: grid(),
            gamma_energy: 0.0,
            gamma_rate: 0.0,
            start_speed: 0.0,
            end_speed: 0.0,
            torque_fraction: 1.0,
            adapt_grid: false,
            socp_solver: SocpSolver::Banded,
            profile: Profile::Constant,
        }
    }
}

/// A contact plane of the environment: spring–damper, unilateral.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSection {
    /// A point on the surface \[m\].
    pub point: [f64; 3],
    /// Outward unit normal (pointing away from the wall, into free space).
    pub normal: [f64; 3],
    /// Stiffness K_w \[N/m\].
    pub stiffness: f64,
    /// Damping D_w \[N s/m\].
    #[serde(default)]
    pub damping: f64,
    /// Coulomb friction coefficient μ along the surface (default 0).
    #[serde(default)]
    pub friction: f64,
}

/// A solid ball of the environment (the tool touches it from outside).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSection {
    /// Centre \[m\].
    pub center: [f64; 3],
    /// Radius \[m\].
    pub radius: f64,
    /// Stiffness K_w \[N/m\].
    pub stiffness: f64,
    /// Damping D_w \[N s/m\].
    #[serde(default)]
    pub damping: f64,
    /// Coulomb friction coefficient μ along the surface (default 0).
    #[serde(default)]
    pub friction: f64,
}

/// A solid, infinitely long cylinder of the environment (the tool touches it from outside).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderSection {
    /// A point on the axis \[m\].
    pub point: [f64; 3],
    /// Axis direction (normalised on load).
    pub axis: [f64; 3],
    /// Radius \[m\].
    pub radius: f64,
    /// Stiffness K_w \[N/m\].
    pub stiffness: f64,
    /// Damping D_w \[N s/m\].
    #[serde(default)]
    pub damping: f64,
    /// Coulomb friction coefficient μ along the surface (default 0).
    #[serde(default)]
    pub friction: f64,
}

/// `[environment]`: contact surfaces and sensing.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentSection {
    /// Contact planes.
    #[serde(default)]
    pub walls: Vec<WallSection>,
    /// Solid balls.
    #[serde(default)]
    pub spheres: Vec<SphereSection>,
    /// Solid cylinders.
    #[serde(default)]
    pub cylinders: Vec<CylinderSection>,
    /// Force-sensor low-pass time constant T_f \[s\] (0: none).
    #[serde(default)]
    pub force_filter_s: f64,
    /// Force-sensor noise standard deviation \[N\].
    #[serde(default)]
    pub force_noise_n: f64,
    /// Encoder resolution \[rad\] (0: exact).
    #[serde(default)]
    pub encoder_resolution: f64,
    /// Seed of all simulated randomness.
    #[serde(default)]
    pub seed: u64,
}

/// `[impedance]`: the Cartesian impedance target in the path frame.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpedanceSection {
    /// Stiffness diag(K_v) along (tangent, normal[, binormal]) \[N/m\] (Jia et al.: 750, 30).
    #[serde(default = "stiffness")]
    pub stiffness: Vec<f64>,
    /// Damping diag(D_v) \[N s/m\] (default: critical for `mass`).
    #[serde(default)]
    pub damping: Option<Vec<f64>>,
    /// Target mass diag(M_v) \[kg\].
    #[serde(default = "imp_mass")]
    pub mass: Vec<f64>,
    /// Reference offset along the path-frame normal \[m\] (e.g. into a wall, for a contact force).
    #[serde(default)]
    pub normal_offset: f64,
    /// Orientation stiffness (acceleration level) for 6+ joint arms on 3D paths \[1/s²\].
    #[serde(default = "rot_stiffness")]
    pub rotational_stiffness: f64,
    /// Null-space joint damping of redundant arms \[1/s\].
    #[serde(default = "null_damping")]
    pub null_damping: f64,
    /// Null-space posture stiffness of redundant arms towards the planned joint path \[1/s²\].
    #[serde(default = "null_stiffness")]
    pub null_stiffness: f64,
    /// Redundant arms: the band next to each joint limit the null space pushes out of, as a
    /// fraction of the joint's range (default 0.1; 0: no guard).
    #[serde(default = "joint_limit_margin")]
    pub joint_limit_margin: f64,
    /// The joint-limit guard's stiffness \[1/s²\] (default 100).
    #[serde(default = "joint_limit_stiffness")]
    pub joint_limit_stiffness: f64,
}

fn joint_limit_margin() -> f64 {
    0.1
}
fn joint_limit_stiffness() -> f64 {
    100.0
}

/// `[joint_impedance]`: the robot-side law of a joint-space path (`joint_spline`, `joint_linear`)
/// in closed loop — computed torque along the path, `q̈* = q_r'' σ̇² + q_r' σ̈ + k_v ė + k_p e`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointImpedanceSection {
    /// `k_p` per joint \[1/s²\] (default 400 each: 20 rad/s).
    #[serde(default)]
    pub stiffness: Option<Vec<f64>>,
    /// `k_v` per joint \[1/s\] (default critical, `2 √k_p`).
    #[serde(default)]
    pub damping: Option<Vec<f64>>,
}

fn rot_stiffness() -> f64 {
    400.0
}
fn null_damping() -> f64 {
    10.0
}
fn null_stiffness() -> f64 {
    25.0
}

fn stiffness() -> Vec<f64> {
    vec![750.0, 30.0]
}
fn imp_mass() -> Vec<f64> {
    vec![1.0, 1.0]
}

impl Default for ImpedanceSection {
    fn default() -> Self {
        Self {
            stiffness: stiffness(),
            damping: None,
            mass: imp_mass(),
            normal_offset: 0.0,
            rotational_stiffness: rot_stiffness(),
            null_damping: null_damping(),
            null_stiffness: null_stiffness(),
            joint_limit_margin: joint_limit_margin(),
            joint_limit_stiffness: joint_limit_stiffness(),
        }
    }
}

/// `[rates]`: loop periods.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RatesSection {
    /// Control rate of the robot-side controller \[Hz\].
    #[serde(default = "control_hz")]
    pub control_hz: f64,
    /// Simulator integration steps per control period.
    #[serde(default = "substeps")]
    pub sim_substeps: usize,
    /// Maximum simulated time \[s\].
    #[serde(default = "max_time")]
    pub max_time_s: f64,
    /// Simulated time before t = 0 with the reference held at the path start, so the robot
    /// settles against walls and gravity \[s\].
    #[serde(default)]
    pub settle_s: f64,
}

fn control_hz() -> f64 {
    1000.0
}
fn substeps() -> usize {
    4
}
fn max_time() -> f64 {
    20.0
}

impl Default for RatesSection {
    fn default() -> Self {
        Self { control_hz: control_hz(), sim_substeps: substeps(), max_time_s: max_time(), settle_s: 0.0 }
    }
}

/// The raw file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskFile {
    /// Task name.
    #[serde(default)]
    pub name: Option<String>,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// `[model]`.
    pub model: ModelSection,
    /// `[path]`.
    pub path: PathSection,
    /// `[limits]`.
    #[serde(default)]
    pub limits: LimitsSection,
    /// `[planner]`.
    #[serde(default)]
    pub planner: PlannerSection,
    /// `[environment]`.
    #[serde(default)]
    pub environment: EnvironmentSection,
    /// `[impedance]`.
    #[serde(default)]
    pub impedance: ImpedanceSection,
    /// `[joint_impedance]`: the joint-space law of a joint-space path in closed loop.
    #[serde(default)]
    pub joint_impedance: JointImpedanceSection,
    /// `[controller]`.
    #[serde(default)]
    pub controller: ControllerSection,
    /// `[rates]`.
    #[serde(default)]
    pub rates: RatesSection,
    /// `[identify]`: the identification experiments.
    #[serde(default)]
    pub identify: IdentifySection,
    /// `[robust]`: Cahill's robust time-optimal tracking.
    #[serde(default)]
    pub robust: RobustSection,
}
