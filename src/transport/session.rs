//! One robot's session in the service: its task, its controller, the checks every state
//! passes before the controller sees it, counters and solve-time statistics. Synchronous and
//! network-free (the Zenoh edge in [`crate::transport::service`] feeds it).

use super::wire::{CommandMsg, ErrorKind, RobotSideMsg, StateMsg, StatusMsg, WireError};
use crate::control::{Command, CycleStatus, Measured, PathController, PathEnd};
use crate::model::ModelStore;
use crate::setup::{brake_for, build_controller, plan_for, world_force};
use crate::task::{ControllerKind, ModelSource, Task};
use nalgebra::Vector3;

/// Solve times kept for the status percentiles.
const HISTORY: usize = 4096;
/// The largest |`sigma_ddot_applied`| taken from a state \[m/s²\]; beyond it the report is ignored.
pub const MAX_APPLIED: f64 = 1e4;

/// A robot's session.
pub struct RobotSession {
    /// Robot id.
    pub robot: String,
    /// Task name.
    pub task: String,
    controller: Box<dyn PathController>,
    kind: ControllerKind,
    gate: StateGate,
    path_end: PathEnd,
    brake: f64,
    cmd: Command,
    history: Vec<f64>,
    next: usize,
    filled: usize,
    /// States received.
    pub states: u64,
    /// Commands sent.
    pub commands: u64,
    /// Errors sent.
    pub errors: u64,
    /// Fallback commands sent.
    pub fallbacks: u64,
    /// The session id its commands carry (set by the service).
    pub session_id: String,
    /// What the robot side runs.
    pub robot_side: RobotSideMsg,
    /// The sequence number of the last state the controller stepped on.
    stepped: Option<u64>,
}

/// The checks every state passes before a controller sees it: dimensions, finiteness, σ̇ ≥ 0,
/// σ on the path, and `seq` and `t` increasing past the last accepted state.
#[derive(Debug, Clone)]
pub struct StateGate {
    n: usize,
    arm_plane: Option<[Vector3<f64>; 2]>,
    range: (f64, f64),
    last: Option<(u64, f64)>,
}

impl StateGate {
    fn force_ok(&self, f: &[f64]) -> bool {
        world_force(self.arm_plane.as_ref(), f).is_some()
    }

    /// The state's rejection, if any.
    ///
    /// # Errors
    /// The [`WireError`] naming what is wrong (with the state's `seq`).
    pub fn check(&self, s: &StateMsg) -> Result<(), WireError> {
        let err = |k: ErrorKind, d: String| Err(WireError::new(k, d, Some(s.seq)));
        if s.q.len() != self.n || s.q_dot.len() != self.n {
            return err(
                ErrorKind::Dimension,
                format!("q and q_dot need {} entries, got {} and {}", self.n, s.q.len(), s.q_dot.len()),
            );
        }
        if !self.force_ok(&s.force) {
            let want = if self.arm_plane.is_some() {
                "3 (world frame) or 2 (along the arm plane's axes)"
            } else {
                "3 (world frame)"
            };
            return err(ErrorKind::Dimension, format!("force needs {want} entries, got {}", s.force.len()));
        }
        let finite = [s.t, s.sigma, s.sigma_dot]
            .iter()
            .chain(&s.q)
            .chain(&s.q_dot)
            .chain(&s.force)
            .chain(&s.sigma_ddot_applied)
            .all(|x| x.is_finite());
        if !finite {
            return err(ErrorKind::NotFinite, "NaN or infinity in the state".into());
        }
        if s.sigma_dot < 0.0 {
            return err(ErrorKind::NegativeSpeed, format!("sigma_dot = {} < 0", s.sigma_dot));
        }
        let (a, b) = self.range;
        if s.sigma < a - 1e-9 || s.sigma > b + 1e-9 {
            return err(ErrorKind::OutOfRange, format!("sigma = {} outside the path [{a}, {b}]", s.sigma));
        }
        if let Some((seq, t)) = self.last {
            if s.seq <= seq || s.t <= t {
                return err(
                    ErrorKind::NotIncreasing,
                    format!("seq {} / t {} after seq {seq} / t {t}: both must increase", s.seq, s.t),
                );
            }
        }
        Ok(())
    }

    /// Records an accepted state (the next must come after it).
    pub fn accept(&mut self, s: &StateMsg) {
        self.last = Some((s.seq, s.t));
    }

    /// Whether a rejected state gets a fallback command: numerically invalid (`not_finite`,
    /// `negative_speed`, `out_of_range`), of the right dimensions, with a plan running.
    pub fn wants_fallback(&self, s: &StateMsg, e: &WireError) -> bool {
        matches!(e.kind, ErrorKind::NotFinite | ErrorKind::NegativeSpeed | ErrorKind::OutOfRange)
            && self.last.is_some()
            && s.q.len() == self.n
            && s.q_dot.len() == self.n
    }
}

/// The robot-side law and start of a task (what a plant must run; the task's own values).
pub fn robot_side_of(task: &Task) -> RobotSideMsg {
    let imp = crate::setup::impedance_settings(task);
    let (a, b) = task.path.range();
    // A joint-space path: computed torque along it with the task's joint gains.
    let joint = task.curve.is_none().then(|| crate::setup::joint_gains(task).ok()).flatten();
    let law = if task.curve.is_none() { "computed_torque" } else { "impedance" };
    RobotSideMsg {
        law: law.into(),
        control_hz: task.raw.rates.control_hz,
        settle_s: task.raw.rates.settle_s,
        q_start: crate::setup::start_joints(task),
        path_range: [a, b],
        stiffness: imp.stiffness,
        damping: imp.damping,
        mass: imp.mass,
        normal_offset: imp.normal_offset,
        rotational_stiffness: imp.rotational_stiffness,
        // As the law decides (Impedance::new): three axes on an arm of six or more joints hold
        // an orientation, and on a sphere or cylinder it turns with the frame.
        orientation_follows_frame: task.frame_normal.is_some_and(|n| n.is_curved_surface())
            && task.raw.impedance.stiffness.len() == 3
            && task.model.n_dof() >= 6,
        null_damping: imp.null_damping,
        null_stiffness: imp.null_stiffness,
        joint_limit_margin: imp.joint_limit_margin,
        joint_limit_stiffness: imp.joint_limit_stiffness,
        friction_viscous: task.model.joints.iter().map(|j| j.friction.viscous).collect(),
        friction_coulomb: task.model.joints.iter().map(|j| j.friction.coulomb).collect(),
        torque_limit: task.limits.torque.clone(),
        arm_plane: task.arm_plane.map(|[e1, e2]| [[e1.x, e1.y, e1.z], [e2.x, e2.y, e2.z]]),
        model_mass_scale: task.identified_scale,
        gravity: {
            let g = task.model.gravity;
            [g.x, g.y, g.z]
        },
        kp: joint.as_ref().map(|(kp, _)| kp.clone()),
        kv: joint.map(|(_, kv)| kv),
    }
}

/// The controller a task asks for (`controller.kind`, default `mpc`).
///
/// # Errors
/// A message for an unknown kind.
pub fn controller_kind(task: &Task) -> Result<ControllerKind, String> {
    Ok(task.raw.controller.kind.unwrap_or(ControllerKind::Mpc))
}

impl RobotSession {
    /// A session from a task's TOML text from the network: its model is a name in `models`.
    ///
    /// # Errors
    /// [`ErrorKind::InvalidTask`] with the task's own message.
    pub fn from_toml(robot: &str, text: &str, models: &ModelStore) -> Result<Self, WireError> {
        let bad = |e: String| WireError::new(ErrorKind::InvalidTask, e, None);
        let task = Task::from_toml_in(text, &format!("{robot}/task"), &ModelSource::Store(models))
            .map_err(|e| bad(e.to_string()))?;
        Self::new(robot, task).map_err(bad)
    }

    /// A session for `task`.
    ///
    /// # Errors
    /// A message when the task cannot be run in closed loop.
    pub fn new(robot: &str, task: Task) -> Result<Self, String> {
        let kind = controller_kind(&task)?;
        let plan = plan_for(&task)?;
        let built = build_controller(&task, &plan, kind, None)?;
        let brake = brake_for(&plan);
        let mut robot_side = robot_side_of(&task);
        if let Some(design) = &built.robust {
            // The robust controller's robot side: computed torque with its design's gains.
            robot_side.law = "computed_torque".into();
            robot_side.kv = Some(crate::robust::law::JointTracking::critically_damped(&design.kp));
            robot_side.kp = Some(design.kp.clone());
        }
        Ok(Self {
            robot: robot.into(),
            task: task.name.clone(),
            gate: StateGate { n: task.model.n_dof(), arm_plane: task.arm_plane, range: task.path.range(), last: None },
            path_end: PathEnd::new(task.path.range().1),
            brake,
            controller: built.controller,
            kind,
            cmd: Command::default(),
            history: vec![0.0; HISTORY],
            next: 0,
            filled: 0,
            states: 0,
            commands: 0,
            errors: 0,
            fallbacks: 0,
            session_id: String::new(),
            robot_side,
            stepped: None,
        })
    }

    /// Joints of the robot.
    pub fn n_dof(&self) -> usize {
        self.gate.n
    }

    /// A planar task's arm-plane axes (the meaning of a two-entry force), `None` otherwise.
    pub fn arm_plane(&self) -> Option<[Vector3<f64>; 2]> {
        self.gate.arm_plane
    }

    /// The checks of this robot's states, with no state accepted yet (what the service's Zenoh
    /// edge runs before a state is handed to the controller).
    pub fn gate(&self) -> StateGate {
        StateGate { last: None, ..self.gate.clone() }
    }

    fn measured<'a>(&self, s: &'a StateMsg) -> Measured<'a> {
        let f = &s.force;
        Measured {
            sigma: s.sigma,
            sigma_d: s.sigma_dot,
            q: &s.q,
            qd: &s.q_dot,
            force: world_force(self.gate.arm_plane.as_ref(), f).unwrap_or_else(Vector3::zeros),
        }
    }

    fn command(&mut self, s: &StateMsg) -> CommandMsg {
        let solve_us = self.cmd.solve_us;
        self.commands += 1;
        if self.cmd.status == CycleStatus::Fallback {
            self.fallbacks += 1;
        }
        self.history[self.next] = solve_us;
        self.next = (self.next + 1) % HISTORY;
        self.filled = (self.filled + 1).min(HISTORY);
        let (plan, dt) = self.controller.plan();
        let (stages, stage_s) = self.controller.stage_plan();
        let plan_t0 =
            self.controller.plan_t0().filter(|x| x.is_finite()).unwrap_or(if s.t.is_finite() { s.t } else { 0.0 });
        let fin = |x: f64| if x.is_finite() { Some(x) } else { None };
        CommandMsg {
            seq: s.seq,
            t: s.t,
            session: self.session_id.clone(),
            sigma_ddot: self.cmd.sigma_dd,
            plan: plan.to_vec(),
            plan_dt: dt,
            plan_t0,
            plan_projected: false,
            stage_plan: stages.to_vec(),
            stage_s: stage_s.to_vec(),
            bounds: [fin(self.cmd.bounds.lo), fin(self.cmd.bounds.hi)],
            status: self.cmd.status.as_str().into(),
            predicted_inadmissible: self.cmd.predicted_inadmissible,
            solve_us,
            model_estimate: self.controller.model_estimate().map(|e| super::wire::ModelEstimateMsg {
                inertia_scale: e.inertia_scale,
                disturbance_nm: e.disturbance.to_vec(),
                viscous_nm_s_per_rad: e.viscous.to_vec(),
            }),
        }
    }

    /// One state: the command, or the rejection — with a decelerating fallback command when the
    /// state is numerically invalid (NaN, σ̇ < 0, σ off the path) and a plan is running.
    pub fn handle(&mut self, s: &StateMsg) -> (Option<CommandMsg>, Option<WireError>) {
        self.states += 1;
        match self.gate.check(s) {
            Ok(()) => {
                self.gate.accept(s);
                (Some(self.step(s)), None)
            }
            Err(e) => {
                self.errors += 1;
                let fallback = self.gate.wants_fallback(s, &e).then(|| self.fallback(s));
                (fallback, Some(e))
            }
        }
    }

    /// The command for a state that passed [`StateGate::check`]: `finished` (σ̈ = 0) once the
    /// reference has reached the path end (σ at σ_f, or at rest within the end tolerance after a
    /// stopping command), the controller's command otherwise.
    pub fn step(&mut self, s: &StateMsg) -> CommandMsg {
        let m = self.measured(s);
        if self.path_end.reached(&m) {
            self.cmd.finish();
            self.cmd.solve_us = 0.0;
        } else {
            // (Only states the controller steps on count: a state answered without it is a gap.)
            self.take_applied(s);
            self.controller.step(s.t, &m, &mut self.cmd);
            if !self.cmd.sigma_dd.is_finite() {
                self.cmd.sigma_dd = 0.0;
                self.cmd.status = CycleStatus::Fallback;
            }
        }
        self.path_end.record(self.cmd.sigma_dd);
        self.command(s)
    }

    /// Tells the controller what the robot applied since the last state this session stepped
    /// on: the σ̈ the state reports, and whether states in between were missed (refused, or
    /// never handed over by the keep-latest slot).
    fn take_applied(&mut self, s: &StateMsg) {
        if let Some(prev) = self.stepped {
            let missed = s.seq != prev.wrapping_add(1);
            // An implausible report (beyond ±MAX_APPLIED) is taken as none.
            let last = s.sigma_ddot_applied.filter(|a| a.is_finite() && a.abs() <= MAX_APPLIED);
            if missed || last.is_some() {
                self.controller.applied(last, missed);
            }
        }
        self.stepped = Some(s.seq);
    }

    /// The decelerating command for a numerically invalid state of a running robot (one that
    /// [`StateGate::wants_fallback`]): the MPC's own chain (its shifted plan, else braking), or
    /// braking.
    pub fn fallback(&mut self, s: &StateMsg) -> CommandMsg {
        if self.kind == ControllerKind::Mpc && self.gate.force_ok(&s.force) {
            self.take_applied(s);
            let m = self.measured(s);
            let t = if s.t.is_finite() { s.t } else { 0.0 };
            self.controller.step(t, &m, &mut self.cmd);
        } else {
            let v = if s.sigma_dot.is_finite() { s.sigma_dot } else { 1.0 };
            self.cmd.sigma_dd = if v > 0.0 { -self.brake } else { 0.0 };
            self.cmd.solve_us = 0.0;
        }
        if !self.cmd.sigma_dd.is_finite() {
            self.cmd.sigma_dd = -self.brake;
        }
        // A state that cannot be trusted never gets an accelerating command (the shifted plan
        // may accelerate, or round to +1e-16 at rest), nor an accelerating plan to bridge with;
        // the controller is told what was sent.
        let sent = self.cmd.sigma_dd.min(0.0);
        if sent != self.cmd.sigma_dd {
            self.cmd.sigma_dd = sent;
            self.controller.applied(Some(sent), false);
        }
        self.cmd.status = CycleStatus::Fallback;
        let mut msg = self.command(s);
        for x in msg.plan.iter_mut().chain(msg.stage_plan.iter_mut()) {
            *x = x.min(0.0);
        }
        msg
    }

    /// The status reply.
    pub fn status(&self) -> StatusMsg {
        let mut v: Vec<f64> = self.history[..self.filled].to_vec();
        v.sort_by(f64::total_cmp);
        let pct =
            |p: f64| if v.is_empty() { 0.0 } else { v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1] };
        StatusMsg {
            robot: self.robot.clone(),
            task: self.task.clone(),
            controller: self.controller.name().into(),
            states: self.states,
            commands: self.commands,
            errors: self.errors,
            fallbacks: self.fallbacks,
            solve_us_p50: pct(0.5),
            solve_us_p99: pct(0.99),
            solve_us_max: v.last().copied().unwrap_or(0.0),
            force_axes: self.gate.arm_plane.map(|[a, b]| [[a.x, a.y, a.z], [b.x, b.y, b.z]]),
            session: String::new(),
            owned: false,
            unauthorized: 0,
        }
    }
}
