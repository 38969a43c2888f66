//! From a task file to running objects: the offline plan, the robot-side law, the simulated
//! plant and — through the one factory [`build_controller`] that the CLI, the simulator and the
//! service all call — the path-velocity controller. The task's sections become the
//! controllers' settings here ([`settings`]); Cahill's offline design loop, which runs the
//! closed loop on the simulated robot, is [`robust`]; [`scenario`] puts a whole closed-loop run
//! together.

pub mod robust;
pub mod scenario;
pub mod settings;

pub use scenario::{summary, Scenario};
pub use settings::{identify_settings, identify_task, impedance_settings, mpc_settings, robust_settings};

use crate::control::{AffineLaw, InadmissiblePolicy, PathController};
use crate::environment::{Environment, Shape, Surface};
use crate::impedance::Impedance;
use crate::mpc::Mpc;
use crate::path::{JointPoint, TabulatedPath};
use crate::plan::NominalProfile;
use crate::plan::{self, PathSamples, Plan};
use crate::pvc::Pvc;
use crate::robust::law::{JointTracking, LawKind};
use crate::robust::RobustDesign;
use crate::sim::closed_loop::{LoopSettings, RobotSide};
use crate::sim::{SensorSettings, SimPlant};
use crate::task::{ControllerKind, Task};
use nalgebra::Vector3;
use std::sync::Arc;

/// The offline plan of a task, made with the controller's model (optimistic).
///
/// # Errors
/// A message naming the file when no plan exists.
pub fn plan_for(task: &Task) -> Result<Plan, String> {
    plan::plan(&task.model, task.path.as_ref(), &task.plan_limits(), &task.plan_settings())
        .map_err(|e| format!("{}: offline plan: {e}", task.file.display()))
}

/// The oracle: the time-optimal plan for the task's simulated (true) robot — the model's
/// masses and inertias × `model.mass_scale`, the plant's Coulomb friction in `g(s)` — within the
/// task's full limits (not `planner.torque_fraction`), by reachability on the planner's grid:
/// what a controller that knew the robot could reach. Viscous friction is not of the planners'
/// form `m s̈ + c ṡ² + g` and is left out (it helps braking and costs accelerating).
///
/// # Errors
/// A message naming the file when the true robot cannot follow the path at all.
pub fn oracle_for(task: &Task) -> Result<Plan, String> {
    let mut settings = task.plan_settings();
    settings.method = plan::Method::Reach;
    settings.gamma_energy = 0.0;
    settings.gamma_rate = 0.0;
    plan::plan(&task.plant_model(), task.path.as_ref(), &task.limits, &settings)
        .map_err(|e| format!("{}: oracle plan (the simulated robot): {e}", task.file.display()))
}

/// The joints at the path start `q(s_0)`.
pub fn start_joints(task: &Task) -> Vec<f64> {
    let mut jp = JointPoint::zeros(task.model.n_dof());
    task.path.eval(task.path.range().0, &mut jp);
    jp.q.iter().copied().collect()
}

/// The impedance controller of a task on its model, and the joints at the path start.
///
/// # Errors
/// A message when the path is not Cartesian or the impedance does not fit the arm.
pub fn impedance_for(task: &Task) -> Result<(Impedance, Vec<f64>), String> {
    let (curve, normal) = match (&task.curve, task.frame_normal) {
        (Some(c), Some(n)) => (c.clone(), n),
        _ => return joint_impedance_for(task),
    };
    let q0 = start_joints(task);
    let err = |e: crate::impedance::ImpedanceError| format!("{}: {e}", task.file.display());
    let mut imp = Impedance::new(task.model.clone(), curve, normal, impedance_settings(task), &q0).map_err(err)?;
    if imp.redundant() {
        // The null space follows the planned joint path (tabulated: the law evaluates it
        // every cycle).
        let path = Arc::new(TabulatedPath::new(task.path.as_ref(), crate::robust::PATH_SEGMENTS));
        imp = imp.with_posture(path).map_err(err)?;
    }
    Ok((imp, q0))
}

/// Default joint-space stiffness `k_p` \[1/s²\] (20 rad/s).
pub const JOINT_STIFFNESS: f64 = 400.0;

/// Largest joint-space gain, `k_p` \[1/s²\] or `k_v` \[1/s\] (what a client accepts from a session).
pub const MAX_JOINT_GAIN: f64 = 1e6;

/// The gains `(k_p, k_v)` of a task's joint-space law (`[joint_impedance]`; default 400 1/s²
/// each, critically damped).
///
/// # Errors
/// A message naming the field when an entry count or a value is wrong.
pub fn joint_gains(task: &Task) -> Result<(Vec<f64>, Vec<f64>), String> {
    let n = task.model.n_dof();
    let s = &task.raw.joint_impedance;
    let bad = |f: &str, d: String| format!("{}: field `joint_impedance.{f}`: {d}", task.file.display());
    let in_range = |v: &[f64]| v.iter().all(|k| *k > 0.0 && *k <= MAX_JOINT_GAIN);
    let kp = s.stiffness.clone().unwrap_or_else(|| vec![JOINT_STIFFNESS; n]);
    if kp.len() != n || !in_range(&kp) {
        return Err(bad("stiffness", format!("needs {n} entries in (0, {MAX_JOINT_GAIN}], got {kp:?}")));
    }
    let kv = s.damping.clone().unwrap_or_else(|| kp.iter().map(|k| 2.0 * k.sqrt()).collect());
    if kv.len() != n || !in_range(&kv) {
        return Err(bad("damping", format!("needs {n} entries in (0, {MAX_JOINT_GAIN}], got {kv:?}")));
    }
    Ok((kp, kv))
}

/// The joint-space law of a task with a joint-space path (free motion).
fn joint_impedance_for(task: &Task) -> Result<(Impedance, Vec<f64>), String> {
    if !environment(task).0.is_empty() {
        return Err(format!(
            "{}: a joint-space path runs in free motion (computed torque along the joint path); \
             the task has contact surfaces — give a Cartesian path (kind = line, arc, polyline or samples) for contact",
            task.file.display()
        ));
    }
    let (kp, kv) = joint_gains(task)?;
    let path = Arc::new(TabulatedPath::new(task.path.as_ref(), crate::robust::PATH_SEGMENTS));
    let imp = Impedance::joint_space(task.model.clone(), path, kp, kv, crate::robust::PATH_SEGMENTS)
        .map_err(|e| format!("{}: {e}", task.file.display()))?;
    Ok((imp, start_joints(task)))
}

/// The contact environment and sensors of a task.
pub fn environment(task: &Task) -> (Environment, SensorSettings) {
    let e = &task.raw.environment;
    let v = Vector3::from;
    let surface = |shape, stiffness, damping, friction| Surface { shape, stiffness, damping, friction };
    let mut surfaces: Vec<Surface> = e
        .walls
        .iter()
        .map(|w| {
            let shape = Shape::Plane { point: v(w.point), normal: v(w.normal).normalize() };
            surface(shape, w.stiffness, w.damping, w.friction)
        })
        .collect();
    surfaces.extend(
        e.spheres.iter().map(|b| {
            surface(Shape::Sphere { center: v(b.center), radius: b.radius }, b.stiffness, b.damping, b.friction)
        }),
    );
    surfaces.extend(e.cylinders.iter().map(|c| {
        let shape = Shape::Cylinder { point: v(c.point), axis: v(c.axis).normalize(), radius: c.radius };
        surface(shape, c.stiffness, c.damping, c.friction)
    }));
    let sensors = SensorSettings {
        force_filter_s: e.force_filter_s,
        force_noise_n: e.force_noise_n,
        encoder_resolution: e.encoder_resolution,
        seed: e.seed,
    };
    (Environment { surfaces }, sensors)
}

/// The loop timing of a task.
pub fn loop_settings(task: &Task) -> LoopSettings {
    let r = &task.raw.rates;
    LoopSettings { period: task.period(), max_time: r.max_time_s, settle_time: r.settle_s }
}

/// The task's simulated true robot at rest at `q0`, with its environment and sensors.
pub fn plant_for(task: &Task, q0: &[f64]) -> SimPlant {
    let (env, sensors) = environment(task);
    let substep = task.period() / task.raw.rates.sim_substeps as f64;
    SimPlant::new(task.plant_model(), env, sensors, q0, substep)
}

/// The deceleration to brake with when nothing better is known: the plan's largest |σ̈|, at
/// least 0.1 m/s² \[m/s²\].
pub fn brake_for(plan: &Plan) -> f64 {
    plan.a.iter().chain(&plan.a_end).fold(0.1f64, |m, a| m.max(a.abs()))
}

/// The world-frame force of a state's `force` entries: 3 (world frame) for every task, or 2
/// for a planar task (the components along its arm plane's axes [`Task::arm_plane`]); `None`
/// for any other count.
pub fn world_force(arm_plane: Option<&[nalgebra::Vector3<f64>; 2]>, f: &[f64]) -> Option<nalgebra::Vector3<f64>> {
    match (f.len(), arm_plane) {
        (3, _) => Some(nalgebra::Vector3::new(f[0], f[1], f[2])),
        (2, Some([e1, e2])) => Some(e1 * f[0] + e2 * f[1]),
        _ => None,
    }
}

/// The inadmissible policy: the override, else the task's `controller.inadmissible`.
pub fn policy_for(task: &Task, policy: Option<InadmissiblePolicy>) -> InadmissiblePolicy {
    policy.or(task.raw.controller.inadmissible).unwrap_or_default()
}

/// The MPC of a task: prediction on the task's model, environment and force filter.
///
/// # Errors
/// A message for invalid settings or when the path samples or OSQP cannot be set up.
pub fn mpc_for(task: &Task, plan: &Plan, impedance: Impedance, policy: InadmissiblePolicy) -> Result<Mpc, String> {
    let mut settings = mpc_settings(task)?;
    if settings.first_step == 0.0 {
        // The first stage is the control period (no longer than the longest stage).
        settings.first_step = task.period().min(settings.step);
    }
    // The caps use the full limits (the controller enforces them; `torque_fraction` is the
    // offline plan's headroom).
    let samples = PathSamples::with_breakpoints(&task.model, task.path.as_ref(), &task.limits, settings.mvc_grid)
        .map_err(|e| format!("{}: mpc path samples: {e}", task.file.display()))?;
    let (env, sensors) = environment(task);
    let path = Arc::new(TabulatedPath::new(task.path.as_ref(), crate::robust::PATH_SEGMENTS));
    let mut mpc = Mpc::new(
        impedance,
        env,
        sensors.force_filter_s,
        path,
        NominalProfile::new(plan),
        &samples,
        &task.limits.torque,
        settings,
    )
    .map_err(|e| format!("{}: {e}", task.file.display()))?;
    mpc.policy = policy;
    Ok(mpc)
}

/// A controller built for a task, with the robot-side law it expects the robot to run.
pub struct Built {
    /// What it is.
    pub kind: ControllerKind,
    /// The controller.
    pub controller: Box<dyn PathController>,
    /// The robot side's law (the impedance; computed torque with the design's gains for
    /// `robust`).
    pub law: Box<dyn AffineLaw>,
    /// The robust controller's design (gains, envelope, iterations), for `robust`.
    pub robust: Option<RobustDesign>,
}

/// The one controller factory: `kind` for `task` with its offline `plan`; `policy` overrides
/// the task's inadmissible policy. `robust` runs its offline design on the task's simulated
/// robot first.
///
/// # Errors
/// A message for a non-Cartesian path, bad settings, or a design that cannot be made.
pub fn build_controller(
    task: &Task,
    plan: &Plan,
    kind: ControllerKind,
    policy: Option<InadmissiblePolicy>,
) -> Result<Built, String> {
    let (impedance, q0) = impedance_for(task)?;
    let policy = policy_for(task, policy);
    let law = robot_law(task, &impedance);
    let built = |controller: Box<dyn PathController>, law, robust| Ok(Built { kind, controller, law, robust });
    match kind {
        ControllerKind::Nominal | ControllerKind::Pvc => {
            let clamp = kind == ControllerKind::Pvc;
            let mut pvc = Pvc::new(impedance, NominalProfile::new(plan), &task.limits.torque, clamp, task.period());
            pvc.policy = policy;
            built(Box::new(pvc), law, None)
        }
        ControllerKind::Mpc => built(Box::new(mpc_for(task, plan, impedance, policy)?), law, None),
        ControllerKind::Robust => {
            let template = robot_side(task, &impedance, law);
            let bench = robust::Bench::new(task, &q0, template)?;
            let design = robust::design(&bench, None)?;
            let (robot, ctl) = bench.build(&design.kp, design.cwc.clone());
            built(Box::new(ctl), robot.law, Some(design))
        }
    }
}

/// The robot-side law of a task: its impedance law — or, on a joint-space path, computed torque
/// along the tabulated joint path with the task's joint gains (the very code a client runs for
/// a session whose `robot_side.law` is `computed_torque`).
pub fn robot_law(task: &Task, impedance: &Impedance) -> Box<dyn AffineLaw> {
    match impedance.joint_gains() {
        Some((kp, kv)) => {
            let path = Arc::new(TabulatedPath::new(task.path.as_ref(), crate::robust::PATH_SEGMENTS));
            Box::new(JointTracking::new(task.model.clone(), path, LawKind::ComputedTorque, kp.to_vec(), kv.to_vec()))
        }
        None => Box::new(impedance.clone()),
    }
}

/// The robot side of a task running `law`, measured against `impedance`'s reference, at rest at
/// the path start.
pub fn robot_side(task: &Task, impedance: &Impedance, law: Box<dyn AffineLaw>) -> RobotSide {
    let (s0, sf) = task.path.range();
    RobotSide::new(law, impedance.path_reference().clone(), s0, sf, &task.limits.torque)
}
