//! The closed loop: each control period the robot side reads its sensors, the path-velocity
//! controller decides σ̈ from `(σ, σ̇, q, q̇, F)`, the robot side's torque law (any
//! [`AffineLaw`]: the impedance controller, computed torque, …) gives `τ = β1 σ̈ + β2`, which is
//! saturated at the actuator limits (a drive cannot exceed them; the requested torque is logged
//! too), the plant advances one period with the applied torque held, and the robot integrates σ
//! exactly for the constant σ̈.
//!
//! [`ClosedLoop::cycle`] is one period — the whole loop body, which [`run`] repeats and the
//! allocation tests call directly; a [`Clock`] paces it (simulated time, or the wall clock of a
//! real-time client). Every cycle is logged ([`SimLog`]).

use super::{Plant, Sensors};
use crate::control::{AffineLaw, Command, CycleStatus, Measured, PathController};
use crate::impedance::{Impedance, PathReference};
use nalgebra::{DVector, Vector3};
use serde::Serialize;
use std::time::{Duration, Instant};

/// The robot side: the torque law, torque saturation, σ integration.
#[derive(Debug, Clone)]
pub struct RobotSide {
    /// The robot controller's torque law (on the controller's model).
    pub law: Box<dyn AffineLaw>,
    /// The Cartesian reference the tool is measured against (the log's path errors).
    pub reference: PathReference,
    /// Reference path position σ \[m\].
    pub sigma: f64,
    /// Reference path speed σ̇ \[m/s\].
    pub sigma_d: f64,
    /// Path end σ_f.
    pub end: f64,
    /// Actuator limits (symmetric) \[N m\].
    pub tau_max: Vec<f64>,
    /// Requested torques of the last cycle.
    pub tau_req: DVector<f64>,
    /// Applied (saturated) torques of the last cycle.
    pub tau_app: DVector<f64>,
}

impl RobotSide {
    /// At rest at `start`, running `law`, measured against `reference`.
    pub fn new(law: Box<dyn AffineLaw>, reference: PathReference, start: f64, end: f64, tau_max: &[f64]) -> Self {
        let n = tau_max.len();
        Self {
            law,
            reference,
            sigma: start,
            sigma_d: 0.0,
            end,
            tau_max: tau_max.to_vec(),
            tau_req: DVector::zeros(n),
            tau_app: DVector::zeros(n),
        }
    }

    /// At rest at `start`, running the impedance law along its own reference.
    pub fn impedance(impedance: Impedance, start: f64, end: f64, tau_max: &[f64]) -> Self {
        let reference = impedance.path_reference().clone();
        Self::new(Box::new(impedance), reference, start, end, tau_max)
    }

    /// The controller input: the reference state with the sensor readings.
    pub fn measured<'a>(&self, sensors: &'a Sensors) -> Measured<'a> {
        Measured {
            sigma: self.sigma,
            sigma_d: self.sigma_d,
            q: sensors.q.as_slice(),
            qd: sensors.qd.as_slice(),
            force: sensors.force,
        }
    }

    /// Requested and applied torques for σ̈ at the measured state.
    pub fn torques(&mut self, sensors: &Sensors, sigma_dd: f64) {
        let m = Measured {
            sigma: self.sigma,
            sigma_d: self.sigma_d,
            q: sensors.q.as_slice(),
            qd: sensors.qd.as_slice(),
            force: sensors.force,
        };
        self.law.evaluate(&m);
        let (b1, b2) = (self.law.beta1(), self.law.beta2());
        for i in 0..self.tau_req.len() {
            self.tau_req[i] = b1[i] * sigma_dd + b2[i];
        }
        for i in 0..self.tau_req.len() {
            let lim = self.tau_max[i];
            let t = self.tau_req[i];
            self.tau_app[i] = if t.is_finite() { t.clamp(-lim, lim) } else { 0.0 };
        }
    }

    /// Integrates σ exactly over `dt` with constant σ̈ (σ̇ stops at zero, σ at the end).
    pub fn integrate(&mut self, sigma_dd: f64, dt: f64) {
        let a = if sigma_dd.is_finite() { sigma_dd } else { 0.0 };
        let v = self.sigma_d;
        let v1 = v + a * dt;
        if v1 < 0.0 {
            // Stops within the step.
            self.sigma += 0.5 * v * (v / -a);
            self.sigma_d = 0.0;
        } else {
            self.sigma += 0.5 * (v + v1) * dt;
            self.sigma_d = v1;
        }
        if self.sigma >= self.end - 1e-12 {
            self.sigma = self.end;
            self.sigma_d = 0.0;
        }
    }
}

/// What paces the loop: `wait(t)` returns when cycle `t` may start.
pub trait Clock {
    /// Waits for the start of the cycle at loop time `t` \[s\].
    fn wait(&mut self, t: f64);
    /// Cycles that started later than one period behind this clock.
    fn overruns(&self) -> u64 {
        0
    }
}

/// Simulated time: no waiting, the loop runs as fast as it computes.
#[derive(Debug, Clone, Copy, Default)]
pub struct SimulatedClock;

impl Clock for SimulatedClock {
    fn wait(&mut self, _t: f64) {}
}

/// The wall clock: cycle `t` starts at `epoch + t`, the epoch taken at the first cycle.
#[derive(Debug, Clone)]
pub struct WallClock {
    period: f64,
    epoch: Option<Instant>,
    overruns: u64,
}

impl WallClock {
    /// For a control period \[s\].
    pub fn new(period: f64) -> Self {
        Self { period, epoch: None, overruns: 0 }
    }
}

impl Clock for WallClock {
    fn wait(&mut self, t: f64) {
        let t = t.max(0.0);
        let epoch = *self.epoch.get_or_insert_with(|| Instant::now() - Duration::from_secs_f64(t));
        let start = epoch + Duration::from_secs_f64(t);
        let now = Instant::now();
        if start > now {
            std::thread::sleep(start - now);
        } else if now - start > Duration::from_secs_f64(self.period) {
            self.overruns += 1;
        }
    }

    fn overruns(&self) -> u64 {
        self.overruns
    }
}

/// Loop timing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSettings {
    /// Control period \[s\].
    pub period: f64,
    /// Maximum simulated time \[s\].
    pub max_time: f64,
    /// Time before t = 0 with the reference held at σ_0 \[s\] (the robot settles against
    /// walls and gravity).
    pub settle_time: f64,
}

impl LoopSettings {
    /// Cycles a run can take at most (the log is reserved for them).
    pub fn max_cycles(&self) -> usize {
        (self.max_time / self.period).ceil() as usize + 2
    }
}

/// Every cycle of a run, column-wise (`n` values per joint quantity per cycle).
#[derive(Debug, Clone, Default, Serialize)]
pub struct SimLog {
    /// Joints.
    pub n: usize,
    /// Time \[s\].
    pub t: Vec<f64>,
    /// σ \[m\].
    pub sigma: Vec<f64>,
    /// σ̇ \[m/s\].
    pub sigma_d: Vec<f64>,
    /// Commanded σ̈ \[m/s²\].
    pub sigma_dd: Vec<f64>,
    /// Nominal σ̈.
    pub nominal: Vec<f64>,
    /// σ̈_min.
    pub lo: Vec<f64>,
    /// σ̈_max.
    pub hi: Vec<f64>,
    /// Status per cycle.
    pub status: Vec<CycleStatus>,
    /// Controller step time \[µs\].
    pub solve_us: Vec<f64>,
    /// Predicted inadmissible steps (MPC warm start).
    pub predicted_inadmissible: Vec<u32>,
    /// Measured q.
    pub q: Vec<f64>,
    /// Measured q̇.
    pub qd: Vec<f64>,
    /// Requested τ.
    pub tau_req: Vec<f64>,
    /// Applied τ.
    pub tau_app: Vec<f64>,
    /// True contact force (x, y, z).
    pub force: Vec<f64>,
    /// Measured force (x, y, z).
    pub force_meas: Vec<f64>,
    /// True deviation in the path frame (t, n, b) \[m\].
    pub error: Vec<f64>,
    /// True tool position (x, y, z).
    pub tool: Vec<f64>,
    /// Reference point x_r(σ).
    pub reference: Vec<f64>,
    /// Normal part of the contact force (friction excluded) \[N\].
    pub normal_force: Vec<f64>,
    /// Angle between the true tool axis and the axis the law holds \[deg\] (empty when the law
    /// holds no orientation).
    pub orientation_error_deg: Vec<f64>,
    /// The controller's inertia-scale estimate per cycle (empty when it estimates none).
    pub inertia_scale: Vec<f64>,
    /// The controller's per-joint torque-disturbance estimate per cycle \[N m\] (empty when none).
    pub disturbance: Vec<f64>,
    /// The controller's per-joint viscous-friction estimate per cycle \[N m s/rad\] (empty
    /// when none).
    pub viscous: Vec<f64>,
    /// Time the contact began, if it was uninterrupted until t = 0 (≤ 0; the settle phase).
    pub contact_since_start: Option<f64>,
    /// The path end was reached.
    pub finished: bool,
    /// Time of the finish \[s\].
    pub finish_time: Option<f64>,
}

impl SimLog {
    /// An empty log with room for `cycles` cycles of `n` joints.
    pub fn with_capacity(n: usize, cycles: usize) -> Self {
        let c = |k: usize| Vec::with_capacity(cycles * k);
        Self {
            n,
            t: c(1),
            sigma: c(1),
            sigma_d: c(1),
            sigma_dd: c(1),
            nominal: c(1),
            lo: c(1),
            hi: c(1),
            status: Vec::with_capacity(cycles),
            solve_us: c(1),
            predicted_inadmissible: Vec::with_capacity(cycles),
            q: c(n),
            qd: c(n),
            tau_req: c(n),
            tau_app: c(n),
            force: c(3),
            force_meas: c(3),
            error: c(3),
            tool: c(3),
            reference: c(3),
            normal_force: c(1),
            orientation_error_deg: c(1),
            inertia_scale: c(1),
            disturbance: c(n),
            viscous: c(n),
            contact_since_start: None,
            finished: false,
            finish_time: None,
        }
    }

    /// Number of cycles.
    pub fn cycles(&self) -> usize {
        self.t.len()
    }

    /// Row `k` of a joint quantity.
    pub fn row<'a>(&self, v: &'a [f64], k: usize) -> &'a [f64] {
        &v[k * self.n..(k + 1) * self.n]
    }
}

fn push3(v: &mut Vec<f64>, x: &Vector3<f64>) {
    v.extend_from_slice(x.as_slice());
}

/// The loop's own state between cycles: sensor buffer, the last command, the log.
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    settings: LoopSettings,
    sensors: Sensors,
    cmd: Command,
    k: usize,
    /// The cycles so far.
    pub log: SimLog,
}

impl ClosedLoop {
    /// A loop for `n` joints; the log is reserved for [`LoopSettings::max_cycles`].
    pub fn new(n: usize, settings: LoopSettings) -> Self {
        Self {
            settings,
            sensors: Sensors::zeros(n),
            cmd: Command::default(),
            k: 0,
            log: SimLog::with_capacity(n, settings.max_cycles()),
        }
    }

    /// The settle phase: `settle_time` with the reference held at σ_0 (σ̈ = 0); records
    /// whether the contact was uninterrupted through it.
    pub fn settle(&mut self, plant: &mut dyn Plant, robot: &mut RobotSide) {
        let dt = self.settings.period;
        let settle = (self.settings.settle_time / dt).round() as usize;
        let mut contact_since = None;
        for k in 0..settle {
            plant.measure(&mut self.sensors);
            robot.torques(&self.sensors, 0.0);
            plant.advance(robot.tau_app.as_slice(), dt);
            let t = (k as f64 + 1.0 - settle as f64) * dt;
            if let Some(tr) = plant.truth() {
                contact_since = if tr.contact_force.norm() > 0.0 { contact_since.or(Some(t)) } else { None };
            }
        }
        self.log.contact_since_start = contact_since;
    }

    /// Time of the next cycle \[s\].
    pub fn time(&self) -> f64 {
        self.k as f64 * self.settings.period
    }

    /// The last command.
    pub fn command(&self) -> &Command {
        &self.cmd
    }

    /// One control period, the loop body: wait for the cycle, measure, decide, apply the
    /// torques, log, advance the plant and σ. Returns `false` when the run is over (the
    /// controller reported the path end, or `max_time` is reached); later calls do nothing. Allocation-free while the
    /// log has room ([`ClosedLoop::new`] reserves it).
    pub fn cycle(
        &mut self,
        controller: &mut dyn PathController,
        plant: &mut dyn Plant,
        robot: &mut RobotSide,
        clock: &mut dyn Clock,
    ) -> bool {
        let dt = self.settings.period;
        let t = self.time();
        if self.log.finished || t > self.settings.max_time + 1e-9 || self.k >= self.settings.max_cycles() {
            return false;
        }
        self.k += 1;
        clock.wait(t);
        plant.measure(&mut self.sensors);
        let m = robot.measured(&self.sensors);
        controller.step(t, &m, &mut self.cmd);
        if !self.cmd.sigma_dd.is_finite() {
            // The robot side's own guard: a non-finite command is never applied.
            self.cmd.sigma_dd = 0.0;
            self.cmd.status = CycleStatus::Fallback;
        }
        let cmd = self.cmd;
        robot.torques(&self.sensors, cmd.sigma_dd);
        let truth = plant.truth().unwrap_or_default();
        let (e, xr) = robot.reference.deviation(robot.sigma, &truth.tool);
        let log = &mut self.log;
        log.t.push(t);
        log.sigma.push(robot.sigma);
        log.sigma_d.push(robot.sigma_d);
        log.sigma_dd.push(cmd.sigma_dd);
        log.nominal.push(cmd.nominal);
        log.lo.push(cmd.bounds.lo);
        log.hi.push(cmd.bounds.hi);
        log.status.push(cmd.status);
        log.solve_us.push(cmd.solve_us);
        log.predicted_inadmissible.push(cmd.predicted_inadmissible);
        log.q.extend_from_slice(self.sensors.q.as_slice());
        log.qd.extend_from_slice(self.sensors.qd.as_slice());
        log.tau_req.extend_from_slice(robot.tau_req.as_slice());
        log.tau_app.extend_from_slice(robot.tau_app.as_slice());
        push3(&mut log.force, &truth.contact_force);
        log.normal_force.push(truth.normal_force);
        push3(&mut log.force_meas, &self.sensors.force);
        push3(&mut log.error, &e);
        push3(&mut log.tool, &truth.tool);
        push3(&mut log.reference, &xr);
        // The tool axis against the one the law holds at σ (the surface normal's direction on
        // a surface path).
        if let Some(o) = robot.reference.orientation_at(robot.sigma) {
            let axis = o.r * Vector3::z();
            log.orientation_error_deg.push(axis.dot(&truth.tool_axis).clamp(-1.0, 1.0).acos().to_degrees());
        }
        if let Some(est) = controller.model_estimate() {
            log.inertia_scale.push(est.inertia_scale);
            log.disturbance.extend_from_slice(est.disturbance);
            if est.viscous.len() == log.n {
                log.viscous.extend_from_slice(est.viscous);
            } else {
                log.viscous.extend(std::iter::repeat_n(0.0, log.n));
            }
        }
        if cmd.finished {
            log.finished = true;
            log.finish_time = Some(t);
            return false;
        }
        plant.advance(robot.tau_app.as_slice(), dt);
        robot.integrate(cmd.sigma_dd, dt);
        true
    }
}

/// Runs the closed loop until the controller reports the path end (or `max_time`), paced by
/// `clock`; `progress` is called with the simulated time every 0.1 s. Allocation-free per cycle
/// after set-up (the log is reserved).
pub fn run(
    controller: &mut dyn PathController,
    plant: &mut dyn Plant,
    robot: &mut RobotSide,
    settings: &LoopSettings,
    clock: &mut dyn Clock,
    mut progress: Option<&mut dyn FnMut(f64)>,
) -> SimLog {
    let mut cl = ClosedLoop::new(plant.n_dof(), *settings);
    cl.settle(plant, robot);
    let mut next_progress = 0.0;
    loop {
        let t = cl.time();
        if !cl.cycle(controller, plant, robot, clock) {
            break;
        }
        if let Some(p) = progress.as_deref_mut() {
            if t >= next_progress {
                p(t);
                next_progress += 0.1;
            }
        }
    }
    cl.log
}
