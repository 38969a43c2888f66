//! The task file: one TOML format read by every command (`plan`, `simulate`, `serve`).
//!
//! A task names the robot model (and how the simulated plant deviates from it), the path,
//! the limits, the offline planner's settings and — for the closed-loop commands — the
//! contact environment, impedance gains, controller settings and rates. Paths in the file
//! are relative to the file. [`Task::from_file`] parses, validates (errors name the field)
//! and builds the model and the joint path; the README documents every field.

use crate::model::{Friction, ModelError, RobotModel};
use crate::path::{
    CartesianJointPath, Curve, EndCondition, FrameNormal, IkSolver, JointLinear, JointPath, JointSpline, PathError,
    Piecewise, Sampled, TaskSpace,
};
pub use crate::plan::Limits;
use crate::plan::{Method, PlanSettings};
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why a task could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// TOML syntax or an unknown/mistyped field.
    #[error("{file}: {detail}")]
    Syntax {
        /// The file.
        file: String,
        /// The parser's message (it names the key and line).
        detail: String,
    },
    /// A field has an invalid value.
    #[error("{file}: field `{field}`: {detail}")]
    Field {
        /// The file.
        file: String,
        /// Dotted field name, e.g. `limits.torque`.
        field: String,
        /// What is wrong.
        detail: String,
    },
    /// The model file is bad.
    #[error("{0}")]
    Model(#[from] ModelError),
    /// The path cannot be built on this robot.
    #[error("{file}: field `path`: {source}")]
    Path {
        /// The file.
        file: String,
        /// Why.
        source: PathError,
    },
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
    /// (seed 000: the model is 0.95 of the robot, `mass_scale = 1/0.95`).
    #[serde(default = "one")]
    pub mass_scale: f64,
    /// The simulated plant's viscous friction per joint \[N m s/rad\] (default: the URDF's).
    #[serde(default)]
    pub plant_viscous: Option<Vec<f64>>,
    /// The simulated plant's Coulomb friction per joint \[N m\] (default: the URDF's).
    #[serde(default)]
    pub plant_coulomb: Option<Vec<f64>>,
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
    /// `arc`: swept angle \[deg\].
    #[serde(default)]
    pub sweep_deg: Option<f64>,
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
    pub task_space: Option<String>,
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
    /// Joint speed limits \[rad/s\] (default: none; `true` in `use_urdf_velocity` takes the URDF's).
    #[serde(default)]
    pub joint_velocity: Option<Vec<f64>>,
    /// Use the URDF `<limit velocity>` values as joint speed limits.
    #[serde(default)]
    pub use_urdf_velocity: bool,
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
    pub method: String,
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
    /// Fraction of the torque limits the offline plan may use (seed 000: limits "artificially
    /// set lower on purpose" leave headroom for feedback); the controllers keep the full limits.
    #[serde(default = "one")]
    pub torque_fraction: f64,
}

fn socp() -> String {
    "socp".into()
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
}

/// `[environment]`: contact surfaces and sensing.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentSection {
    /// Contact planes.
    #[serde(default)]
    pub walls: Vec<WallSection>,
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
    /// Stiffness diag(K_v) along (tangent, normal[, binormal]) \[N/m\] (seed: 750, 30).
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
}

fn rot_stiffness() -> f64 {
    400.0
}
fn null_damping() -> f64 {
    10.0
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
        }
    }
}

/// `[controller]`: settings of the path-velocity controllers (PVC, MPC, robust).
#[derive(Debug, Clone, Default, Deserialize)]
pub struct ControllerSection {
    /// The controller the service runs for this task: `nominal`, `pvc` or `mpc` (default).
    #[serde(default)]
    pub kind: Option<String>,
    /// Prediction horizon K (MPC).
    #[serde(default)]
    pub horizon: Option<usize>,
    /// PVC's policy for inadmissible limits: `least_violation` (default) or `decelerate`.
    #[serde(default)]
    pub inadmissible: Option<String>,
    /// Any further controller-specific settings are kept as TOML for their module.
    #[serde(default, flatten)]
    pub extra: toml::Table,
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
    /// `[controller]`.
    #[serde(default)]
    pub controller: ControllerSection,
    /// `[rates]`.
    #[serde(default)]
    pub rates: RatesSection,
    /// `[identify]`: the identification experiments (parsed by [`crate::robust::ident`]).
    #[serde(default)]
    pub identify: toml::Table,
    /// `[robust]`: Cahill's robust time-optimal tracking (parsed by [`crate::robust`]).
    #[serde(default)]
    pub robust: toml::Table,
}

/// A loaded, validated task.
#[derive(Debug, Clone)]
pub struct Task {
    /// Task name (the file stem if not given).
    pub name: String,
    /// Where it was read from.
    pub file: PathBuf,
    /// The file's contents.
    pub raw: TaskFile,
    /// The controller's model.
    pub model: Arc<RobotModel>,
    /// The joint path `q(s)`.
    pub path: Arc<dyn JointPath>,
    /// The Cartesian curve when the path is Cartesian.
    pub curve: Option<Curve>,
    /// The frame normal of a Cartesian path.
    pub frame_normal: Option<FrameNormal>,
    /// Resolved limits.
    pub limits: Limits,
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

impl Task {
    /// Reads and validates a task file.
    ///
    /// # Errors
    /// [`TaskError`] naming the file and the field.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, TaskError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| TaskError::Io { file: file.clone(), source })?;
        let base = path.parent().unwrap_or(Path::new("."));
        Self::from_toml(&text, &file, base)
    }

    /// Parses task TOML text; `file` names it in errors and `base` resolves relative paths.
    ///
    /// # Errors
    /// [`TaskError`] naming the file and the field.
    pub fn from_toml(text: &str, file: &str, base: &Path) -> Result<Self, TaskError> {
        let raw: TaskFile =
            toml::from_str(text).map_err(|e| TaskError::Syntax { file: file.into(), detail: e.to_string() })?;
        let field = |field: &str, detail: String| TaskError::Field { file: file.into(), field: field.into(), detail };
        let urdf = if raw.model.urdf.is_absolute() { raw.model.urdf.clone() } else { base.join(&raw.model.urdf) };
        if !(raw.model.mass_scale.is_finite() && raw.model.mass_scale > 0.0) {
            return Err(field("model.mass_scale", format!("must be positive, got {}", raw.model.mass_scale)));
        }
        let model = Arc::new(RobotModel::from_urdf_file_with_tool(&urdf, raw.model.tool_link.as_deref())?);
        let n = model.n_dof();
        for (name, v) in
            [("model.plant_viscous", &raw.model.plant_viscous), ("model.plant_coulomb", &raw.model.plant_coulomb)]
        {
            if let Some(v) = v {
                if v.len() != n || v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                    return Err(field(name, format!("needs {n} finite entries ≥ 0, got {v:?}")));
                }
            }
        }
        let limits = resolve_limits(&raw.limits, &model).map_err(|(f, d)| field(&f, d))?;
        validate_planner(&raw.planner).map_err(|(f, d)| field(&f, d))?;
        validate_rest(&raw).map_err(|(f, d)| field(&f, d))?;
        let path_err = |source| TaskError::Path { file: file.into(), source };
        let p = &raw.path;
        let (path, curve, frame_normal): (Arc<dyn JointPath>, Option<Curve>, Option<FrameNormal>) = match p.kind {
            PathKind::JointSpline | PathKind::JointLinear => {
                let waypoints = need(&p.waypoints, "path.waypoints").map_err(|(f, d)| field(&f, d))?;
                let k = knots_or_uniform(&p.knots, waypoints.len());
                check_waypoints(waypoints, n).map_err(|d| field("path.waypoints", d))?;
                if p.kind == PathKind::JointSpline {
                    let end = p.end_condition.unwrap_or(EndCondition::NotAKnot);
                    (Arc::new(JointSpline::new(&k, waypoints, end).map_err(path_err)?), None, None)
                } else {
                    (Arc::new(JointLinear::new(&k, waypoints).map_err(path_err)?), None, None)
                }
            }
            _ => {
                let curve = cartesian_curve(p).map_err(|e| match e {
                    Either::Field(f, d) => field(&f, d),
                    Either::Path(e) => path_err(e),
                })?;
                let q_init = need(&p.q_init, "path.q_init").map_err(|(f, d)| field(&f, d))?;
                model.check_vector("q_init", q_init).map_err(|d| field("path.q_init", d))?;
                let (task_space, normal) = task_space(&model, p, q_init).map_err(|(f, d)| field(&f, d))?;
                let locks = p.lock_joints.clone().unwrap_or_else(|| IkSolver::default_locks(n, &task_space));
                let solver = IkSolver::new(model.clone(), task_space, &locks).map_err(path_err)?;
                let step = p.ik_step.unwrap_or(0.002);
                if !(step > 0.0) {
                    return Err(field("path.ik_step", format!("must be positive, got {step}")));
                }
                let jp = CartesianJointPath::new(curve.clone(), solver, q_init, step).map_err(path_err)?;
                (Arc::new(jp), Some(curve), Some(normal))
            }
        };
        let name = raw.name.clone().unwrap_or_else(|| {
            Path::new(file).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "task".into())
        });
        Ok(Self { name, file: PathBuf::from(file), raw, model, path, curve, frame_normal, limits })
    }
}

impl Task {
    /// The planner settings of the file.
    pub fn plan_settings(&self) -> PlanSettings {
        let p = &self.raw.planner;
        PlanSettings {
            method: p.method.parse().unwrap_or(Method::Socp),
            grid: p.grid,
            gamma_energy: p.gamma_energy,
            gamma_rate: p.gamma_rate,
            start_speed: p.start_speed,
            end_speed: p.end_speed,
        }
    }

    /// The limits the offline plan uses: the task's, torques scaled by `planner.torque_fraction`.
    pub fn plan_limits(&self) -> Limits {
        let mut l = self.limits.clone();
        l.torque.iter_mut().for_each(|t| *t *= self.raw.planner.torque_fraction);
        l
    }

    /// The simulated plant: the model with the task's deviations (masses, friction).
    pub fn plant_model(&self) -> RobotModel {
        let m = self.model.with_mass_scale(self.raw.model.mass_scale);
        let mut friction: Vec<Friction> = m.joints.iter().map(|j| j.friction).collect();
        if let Some(v) = &self.raw.model.plant_viscous {
            friction.iter_mut().zip(v).for_each(|(f, v)| f.viscous = *v);
        }
        if let Some(c) = &self.raw.model.plant_coulomb {
            friction.iter_mut().zip(c).for_each(|(f, c)| f.coulomb = *c);
        }
        m.with_friction(&friction)
    }
}

fn knots_or_uniform(knots: &Option<Vec<f64>>, n: usize) -> Vec<f64> {
    knots.clone().unwrap_or_else(|| (0..n).map(|k| k as f64 / (n.max(2) - 1) as f64).collect())
}

fn check_waypoints(w: &[Vec<f64>], n: usize) -> Result<(), String> {
    for (i, row) in w.iter().enumerate() {
        if row.len() != n {
            return Err(format!("waypoint {i} has {} entries, the model has {n} joints", row.len()));
        }
    }
    Ok(())
}

enum Either {
    Field(String, String),
    Path(PathError),
}

fn need<'a, T>(v: &'a Option<T>, name: &str) -> Result<&'a T, (String, String)> {
    v.as_ref().ok_or_else(|| (name.to_string(), "is required for this path kind".to_string()))
}

fn cartesian_curve(p: &PathSection) -> Result<Curve, Either> {
    let need = |v: Option<[f64; 3]>, name: &str| {
        v.map(v3).ok_or_else(|| Either::Field(name.into(), "is required for this path kind".into()))
    };
    let path = |r: Result<Piecewise, PathError>| r.map(Curve::Piecewise).map_err(Either::Path);
    match p.kind {
        PathKind::Line => path(Piecewise::line(need(p.start, "path.start")?, need(p.end, "path.end")?)),
        PathKind::Arc => {
            let sweep =
                p.sweep_deg.ok_or_else(|| Either::Field("path.sweep_deg".into(), "is required for an arc".into()))?;
            let normal = p.normal.map(v3).unwrap_or_else(Vector3::z);
            path(Piecewise::arc(
                need(p.center, "path.center")?,
                need(p.start, "path.start")?,
                normal,
                sweep.to_radians(),
            ))
        }
        PathKind::Polyline => {
            let pts = p
                .points
                .as_ref()
                .ok_or_else(|| Either::Field("path.points".into(), "is required for a polyline".into()))?;
            let pts: Vec<Vector3<f64>> = pts.iter().map(|q| v3(*q)).collect();
            path(Piecewise::polyline(&pts, p.blend_radius.unwrap_or(0.0)))
        }
        PathKind::Samples => {
            let samples = p
                .samples
                .as_ref()
                .ok_or_else(|| Either::Field("path.samples".into(), "is required for kind = samples".into()))?;
            let (o, e1, e2) = match &p.samples_plane {
                Some(pl) => (v3(pl.origin), v3(pl.e1), v3(pl.e2)),
                None => (Vector3::zeros(), Vector3::x(), Vector3::y()),
            };
            Sampled::new(samples, o, e1, e2).map(Curve::Sampled).map_err(Either::Path)
        }
        PathKind::JointSpline | PathKind::JointLinear => {
            Err(Either::Path(PathError::Invalid("not a Cartesian path".into())))
        }
    }
}

fn task_space(
    model: &RobotModel,
    ik: &PathSection,
    q_init: &[f64],
) -> Result<(TaskSpace, FrameNormal), (String, String)> {
    let n = model.n_dof();
    let kind = ik.task_space.clone().unwrap_or_else(|| if n == 2 { "planar".into() } else { "pose".into() });
    let mut ws = crate::dynamics::Workspace::new(model);
    let pose = crate::dynamics::tool_pose(model, &mut ws, q_init);
    match kind.as_str() {
        "planar" => {
            let (origin, e1, e2) = match &ik.plane {
                Some(p) => (v3(p.origin), v3(p.e1), v3(p.e2)),
                None => {
                    // Normal to the first joint axis at q_init, world axes completing it.
                    let jac = crate::dynamics::jacobian(model, &mut ws, q_init);
                    let z = Vector3::new(jac[(3, 0)], jac[(4, 0)], jac[(5, 0)]);
                    let e1 = if z.x.abs() < 0.9 { (Vector3::x() - z * z.x).normalize() } else { Vector3::y() };
                    (Vector3::zeros(), e1, z.cross(&e1))
                }
            };
            let normal = e1.cross(&e2);
            Ok((TaskSpace::Planar { origin, e1, e2 }, FrameNormal::InPlane(normal)))
        }
        "position" | "pose" => {
            let rot: Matrix3<f64> = pose.rotation.to_rotation_matrix().into_inner();
            let normal = ik.plane.as_ref().map(|p| v3(p.e1).cross(&v3(p.e2))).unwrap_or_else(Vector3::z);
            let ts = if kind == "pose" { TaskSpace::Pose { rotation: rot } } else { TaskSpace::Position };
            Ok((ts, FrameNormal::InPlane(normal)))
        }
        other => Err(("path.task_space".into(), format!("unknown task space \"{other}\" (planar, position, pose)"))),
    }
}

fn positive_vec(name: &str, v: &[f64], n: usize) -> Result<(), (String, String)> {
    if v.len() != n {
        return Err((name.into(), format!("has {} entries, the model has {n} joints", v.len())));
    }
    if let Some(i) = v.iter().position(|x| !(*x > 0.0) || x.is_nan()) {
        return Err((name.into(), format!("entry {i} must be positive, got {}", v[i])));
    }
    Ok(())
}

fn positive_scale(name: &str, v: Option<f64>) -> Result<f64, (String, String)> {
    match v {
        None => Ok(1.0),
        Some(x) if x.is_finite() && x > 0.0 => Ok(x),
        Some(x) => Err((name.into(), format!("must be positive, got {x}"))),
    }
}

fn resolve_limits(l: &LimitsSection, model: &RobotModel) -> Result<Limits, (String, String)> {
    let n = model.n_dof();
    let torque = l.torque.clone().unwrap_or_else(|| model.effort_limits());
    positive_vec("limits.torque", &torque, n)?;
    let ts = positive_scale("limits.torque_scale", l.torque_scale)?;
    let mut vel = match (&l.joint_velocity, l.use_urdf_velocity) {
        (Some(v), _) => {
            positive_vec("limits.joint_velocity", v, n)?;
            v.clone()
        }
        (None, true) => model.velocity_limits(),
        (None, false) => vec![f64::INFINITY; n],
    };
    let vs = positive_scale("limits.velocity_scale", l.velocity_scale)?;
    vel.iter_mut().for_each(|v| *v *= vs);
    let acc = match &l.joint_acceleration {
        Some(a) => {
            positive_vec("limits.joint_acceleration", a, n)?;
            a.clone()
        }
        None => vec![f64::INFINITY; n],
    };
    let tool_speed = match l.tool_speed {
        None => f64::INFINITY,
        Some(v) if v > 0.0 => v,
        Some(v) => return Err(("limits.tool_speed".into(), format!("must be positive, got {v}"))),
    };
    Ok(Limits {
        torque: torque.iter().map(|t| t * ts).collect(),
        joint_velocity: vel,
        joint_acceleration: acc,
        tool_speed,
    })
}

fn validate_planner(p: &PlannerSection) -> Result<(), (String, String)> {
    p.method.parse::<Method>().map_err(|e| ("planner.method".to_string(), e))?;
    if !(p.torque_fraction > 0.0 && p.torque_fraction <= 1.0) {
        return Err(("planner.torque_fraction".into(), format!("must be in (0, 1], got {}", p.torque_fraction)));
    }
    if p.grid < 2 || p.grid > 1_000_000 {
        return Err(("planner.grid".into(), format!("must be between 2 and 1000000, got {}", p.grid)));
    }
    for (name, v) in [
        ("planner.gamma_energy", p.gamma_energy),
        ("planner.gamma_rate", p.gamma_rate),
        ("planner.start_speed", p.start_speed),
        ("planner.end_speed", p.end_speed),
    ] {
        if !(v >= 0.0 && v.is_finite()) {
            return Err((name.into(), format!("must be finite and ≥ 0, got {v}")));
        }
    }
    Ok(())
}

fn validate_rest(raw: &TaskFile) -> Result<(), (String, String)> {
    for (i, w) in raw.environment.walls.iter().enumerate() {
        let f = |s: &str| format!("environment.walls[{i}].{s}");
        if v3(w.normal).norm() < 1e-9 || w.normal.iter().any(|x| !x.is_finite()) {
            return Err((f("normal"), "must be a non-zero finite vector".into()));
        }
        if w.point.iter().any(|x| !x.is_finite()) {
            return Err((f("point"), "must be finite".into()));
        }
        if !(w.stiffness >= 0.0 && w.stiffness.is_finite()) {
            return Err((f("stiffness"), format!("must be ≥ 0, got {}", w.stiffness)));
        }
        if !(w.damping >= 0.0 && w.damping.is_finite()) {
            return Err((f("damping"), format!("must be ≥ 0, got {}", w.damping)));
        }
    }
    let e = &raw.environment;
    for (name, v) in [
        ("environment.force_filter_s", e.force_filter_s),
        ("environment.force_noise_n", e.force_noise_n),
        ("environment.encoder_resolution", e.encoder_resolution),
    ] {
        if !(v >= 0.0 && v.is_finite()) {
            return Err((name.into(), format!("must be finite and ≥ 0, got {v}")));
        }
    }
    let imp = &raw.impedance;
    let dims = imp.stiffness.len();
    if !(2..=3).contains(&dims) {
        return Err(("impedance.stiffness".into(), format!("needs 2 (planar) or 3 entries, got {dims}")));
    }
    for (name, v) in [("impedance.stiffness", &imp.stiffness), ("impedance.mass", &imp.mass)] {
        if v.len() != dims || v.iter().any(|x| !(*x > 0.0) || !x.is_finite()) {
            return Err((name.into(), format!("needs {dims} positive entries, got {v:?}")));
        }
    }
    if let Some(d) = &imp.damping {
        if d.len() != dims || d.iter().any(|x| !(*x >= 0.0) || !x.is_finite()) {
            return Err(("impedance.damping".into(), format!("needs {dims} entries ≥ 0, got {d:?}")));
        }
    }
    if !imp.normal_offset.is_finite() {
        return Err(("impedance.normal_offset".into(), "must be finite".into()));
    }
    let r = &raw.rates;
    if !(r.control_hz > 0.0 && r.control_hz <= 100_000.0) {
        return Err(("rates.control_hz".into(), format!("must be in (0, 100000], got {}", r.control_hz)));
    }
    if r.sim_substeps == 0 || r.sim_substeps > 1000 {
        return Err(("rates.sim_substeps".into(), format!("must be 1..=1000, got {}", r.sim_substeps)));
    }
    if !(r.settle_s >= 0.0 && r.settle_s <= 600.0) {
        return Err(("rates.settle_s".into(), format!("must be in [0, 600], got {}", r.settle_s)));
    }
    if !(imp.rotational_stiffness > 0.0 && imp.rotational_stiffness.is_finite()) {
        return Err(("impedance.rotational_stiffness".into(), "must be positive".into()));
    }
    if !(imp.null_damping >= 0.0 && imp.null_damping.is_finite()) {
        return Err(("impedance.null_damping".into(), "must be finite and ≥ 0".into()));
    }
    if let Some(p) = &raw.controller.inadmissible {
        p.parse::<crate::pvc::InadmissiblePolicy>().map_err(|e| ("controller.inadmissible".to_string(), e))?;
    }
    if !(r.max_time_s > 0.0 && r.max_time_s.is_finite()) {
        return Err(("rates.max_time_s".into(), format!("must be positive, got {}", r.max_time_s)));
    }
    if let Some(k) = raw.controller.horizon {
        if k == 0 || k > 1000 {
            return Err(("controller.horizon".into(), format!("must be 1..=1000, got {k}")));
        }
    }
    Ok(())
}
