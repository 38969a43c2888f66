//! The closed loop: each control period the robot side reads its sensors, the path-velocity
//! controller decides σ̈ from `(σ, σ̇, q, q̇, F)`, the robot-side impedance controller computes
//! `τ = β1 σ̈ + β2` (the same [`Impedance`] code), saturates it at the actuator limits (a drive
//! cannot exceed them; the requested torque is logged too), the plant advances one period with
//! the applied torque held, and the robot integrates σ exactly for the constant σ̈.
//!
//! Every cycle is logged ([`SimLog`]); [`summarize`] computes the `simulate` JSON summary.

use super::{Plant, Sensors};
use crate::control::{Command, CycleStatus, PathController};
use crate::impedance::{Impedance, Measured};
use nalgebra::{DVector, Vector3};
use serde::Serialize;
use std::time::Instant;

/// A stop with σ̇ = 0 closer than this to the path end counts as finished \[m\].
pub const END_TOLERANCE: f64 = 1e-4;
/// Contact counts as steady after this long without interruption \[s\].
pub const STEADY_CONTACT_S: f64 = 0.5;

/// The robot side: impedance controller, torque saturation, σ integration.
#[derive(Debug, Clone)]
pub struct RobotSide {
    /// The robot controller's impedance law (on the controller's model).
    pub impedance: Impedance,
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
    /// The path end is reached.
    pub finished: bool,
    /// A joint-space law in place of the impedance (the robust controller's robot side:
    /// computed torque along `f(σ)`); the impedance then only gives the Cartesian reference.
    pub joint_law: Option<crate::robust::law::JointTracking>,
}

impl RobotSide {
    /// At rest at `start`.
    pub fn new(impedance: Impedance, start: f64, end: f64, tau_max: &[f64]) -> Self {
        let n = tau_max.len();
        Self {
            impedance,
            sigma: start,
            sigma_d: 0.0,
            end,
            tau_max: tau_max.to_vec(),
            tau_req: DVector::zeros(n),
            tau_app: DVector::zeros(n),
            finished: false,
            joint_law: None,
        }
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
        if let Some(law) = &mut self.joint_law {
            law.affine(self.sigma, self.sigma_d, sensors.q.as_slice(), sensors.qd.as_slice());
            law.torque(sigma_dd, self.tau_req.as_mut_slice());
        } else {
            let m = self.measured(sensors);
            self.impedance.affine(&m);
            self.impedance.torque_from_affine(sigma_dd, self.tau_req.as_mut_slice());
        }
        for i in 0..self.tau_req.len() {
            let lim = self.tau_max[i];
            let t = self.tau_req[i];
            self.tau_app[i] = if t.is_finite() { t.clamp(-lim, lim) } else { 0.0 };
        }
    }

    /// Integrates σ exactly over `dt` with constant σ̈ (σ̇ stops at zero, σ at the end).
    pub fn integrate(&mut self, sigma_dd: f64, dt: f64) {
        if self.finished {
            return;
        }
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
            self.finished = true;
        } else if self.sigma_d <= 1e-6 && self.end - self.sigma < END_TOLERANCE && a <= 1e-3 {
            self.finished = true;
        }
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
    /// Time the contact began, if it was uninterrupted until t = 0 (≤ 0; the settle phase).
    pub contact_since_start: Option<f64>,
    /// The path end was reached.
    pub finished: bool,
    /// Time of the finish \[s\].
    pub finish_time: Option<f64>,
}

impl SimLog {
    fn with_capacity(n: usize, cycles: usize) -> Self {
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

/// Runs the closed loop until the path end (or `max_time`); `progress` is called with the
/// simulated time every 0.1 s. Allocation-free per cycle after set-up (the log is reserved).
pub fn run(
    controller: &mut dyn PathController,
    plant: &mut dyn Plant,
    robot: &mut RobotSide,
    settings: &LoopSettings,
    mut progress: Option<&mut dyn FnMut(f64)>,
) -> SimLog {
    let n = plant.n_dof();
    let dt = settings.period;
    let cycles = (settings.max_time / dt).ceil() as usize + 2;
    let mut log = SimLog::with_capacity(n, cycles);
    let mut sensors = Sensors::zeros(n);
    // Settle with the reference held.
    let settle = (settings.settle_time / dt).round() as usize;
    let mut contact_since = None;
    for k in 0..settle {
        plant.measure(&mut sensors);
        robot.torques(&sensors, 0.0);
        plant.advance(robot.tau_app.as_slice(), dt);
        let t = (k as f64 + 1.0 - settle as f64) * dt;
        if let Some(tr) = plant.truth() {
            contact_since = if tr.contact_force.norm() > 0.0 { contact_since.or(Some(t)) } else { None };
        }
    }
    log.contact_since_start = contact_since;
    let mut cmd = Command::default();
    let mut next_progress = 0.0;
    for k in 0..cycles {
        let t = k as f64 * dt;
        if t > settings.max_time + 1e-9 {
            break;
        }
        if !robot.finished {
            controller.wait_cycle(t);
        }
        plant.measure(&mut sensors);
        let m = robot.measured(&sensors);
        let start = Instant::now();
        if robot.finished {
            cmd = Command {
                sigma_dd: 0.0,
                nominal: 0.0,
                status: CycleStatus::Finished,
                predicted_inadmissible: 0,
                ..cmd
            };
        } else {
            controller.step(t, &m, &mut cmd);
            if !cmd.sigma_dd.is_finite() {
                cmd.sigma_dd = 0.0;
                cmd.status = CycleStatus::Fallback;
            }
        }
        let solve_us = start.elapsed().as_secs_f64() * 1e6;
        robot.torques(&sensors, cmd.sigma_dd);
        let truth = plant.truth().unwrap_or_default();
        let (xr, frame) = robot.impedance.reference(robot.sigma);
        let mut e = frame.r.transpose() * (truth.tool - xr.p);
        if robot.impedance.dims() == 2 {
            e.z = 0.0;
        }
        log.t.push(t);
        log.sigma.push(robot.sigma);
        log.sigma_d.push(robot.sigma_d);
        log.sigma_dd.push(cmd.sigma_dd);
        log.nominal.push(cmd.nominal);
        log.lo.push(cmd.bounds.lo);
        log.hi.push(cmd.bounds.hi);
        log.status.push(cmd.status);
        log.solve_us.push(solve_us);
        log.predicted_inadmissible.push(cmd.predicted_inadmissible);
        log.q.extend_from_slice(sensors.q.as_slice());
        log.qd.extend_from_slice(sensors.qd.as_slice());
        log.tau_req.extend_from_slice(robot.tau_req.as_slice());
        log.tau_app.extend_from_slice(robot.tau_app.as_slice());
        push3(&mut log.force, &truth.contact_force);
        push3(&mut log.force_meas, &sensors.force);
        push3(&mut log.error, &e);
        push3(&mut log.tool, &truth.tool);
        push3(&mut log.reference, &xr.p);
        if robot.finished {
            break;
        }
        plant.advance(robot.tau_app.as_slice(), dt);
        robot.integrate(cmd.sigma_dd, dt);
        if robot.finished {
            log.finished = true;
            log.finish_time = Some(t + dt);
        }
        if let Some(p) = progress.as_deref_mut() {
            if t >= next_progress {
                p(t);
                next_progress += 0.1;
            }
        }
    }
    log
}

/// The `simulate` JSON summary (keys are a contract: extend, never rename).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SimSummary {
    /// Task name.
    pub task: String,
    /// Controller name.
    pub controller: String,
    /// The path end was reached.
    pub finished: bool,
    /// Time to the path end (or the simulated time when not finished) \[s\].
    pub duration_s: f64,
    /// Duration of the offline plan made with the model \[s\].
    pub plan_duration_s: f64,
    /// Control cycles logged.
    pub cycles: usize,
    /// Max over time and joints of requested |τ| beyond its limit \[N m\].
    pub max_torque_violation_nm: f64,
    /// The same, over cycles that were not inadmissible \[N m\].
    pub max_torque_violation_admissible_nm: f64,
    /// Cycles with a requested torque beyond a limit.
    pub torque_violation_cycles: usize,
    /// Cycles with inadmissible acceleration limits.
    pub inadmissible_cycles: usize,
    /// Cycles where the command was limited.
    pub limited_cycles: usize,
    /// First and last limited cycle time \[s\].
    pub limited_first_s: Option<f64>,
    /// Last limited cycle time \[s\].
    pub limited_last_s: Option<f64>,
    /// Max |tangential deviation| (true tool vs reference) \[mm\].
    pub max_tangential_error_mm: f64,
    /// Max |normal deviation| \[mm\].
    pub max_normal_error_mm: f64,
    /// Cycles in the steady contact phase.
    pub steady_contact_cycles: usize,
    /// Mean |contact force| over the steady contact phase \[N\] (null without contact).
    pub contact_force_mean_n: Option<f64>,
    /// Standard deviation of |contact force| over the steady contact phase \[N\].
    pub contact_force_std_n: Option<f64>,
    /// Predicted inadmissible steps summed over the run, on the warm starts (MPC; 0 otherwise).
    pub predicted_inadmissible_steps: u64,
    /// Cycles that used a fallback command.
    pub fallback_cycles: usize,
    /// Controller step time, median \[µs\].
    pub solve_us_p50: f64,
    /// 99th percentile \[µs\].
    pub solve_us_p99: f64,
    /// Maximum \[µs\].
    pub solve_us_max: f64,
    /// Max over time and joints of |f(σ) − q|, the joint path at the reference position vs
    /// the measured joints \[rad\] (robust's tolerance ε is on this; null when not computed).
    pub max_joint_error_rad: Option<f64>,
}

/// Requested torque beyond its limit at cycle `k` (0 when within).
pub fn torque_violation(log: &SimLog, tau_max: &[f64], k: usize) -> f64 {
    log.row(&log.tau_req, k).iter().zip(tau_max).fold(0.0, |m, (t, l)| m.max(t.abs() - l))
}

/// Percentile `p ∈ [0, 1]` of `v` (nearest rank); 0 for an empty slice.
pub fn percentile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let k = ((p * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1;
    s[k]
}

/// Summary of a run; a torque counts as violating beyond its limit + 1e-9 N m (rounding).
pub fn summarize(task: &str, controller: &str, plan_duration: f64, log: &SimLog, tau_max: &[f64]) -> SimSummary {
    let cycles = log.cycles();
    let tol = 1e-9;
    let (mut maxv, mut maxv_adm, mut viol) = (0.0f64, 0.0f64, 0);
    let (mut inad, mut limited, mut fallback) = (0, 0, 0);
    let (mut lf, mut ll) = (None, None);
    let (mut et, mut en) = (0.0f64, 0.0f64);
    let mut contact_since = log.contact_since_start;
    let mut steady = Vec::new();
    for k in 0..cycles {
        let v = torque_violation(log, tau_max, k);
        maxv = maxv.max(v);
        if v > tol {
            viol += 1;
        }
        match log.status[k] {
            CycleStatus::Inadmissible => inad += 1,
            CycleStatus::Fallback => fallback += 1,
            CycleStatus::Limited => {
                limited += 1;
                lf = lf.or(Some(log.t[k]));
                ll = Some(log.t[k]);
            }
            _ => {}
        }
        if log.status[k] != CycleStatus::Inadmissible {
            maxv_adm = maxv_adm.max(v);
        }
        et = et.max(log.error[3 * k].abs());
        en = en.max(log.error[3 * k + 1].abs());
        let f = Vector3::new(log.force[3 * k], log.force[3 * k + 1], log.force[3 * k + 2]).norm();
        if f > 0.0 {
            let since = *contact_since.get_or_insert(log.t[k]);
            if log.t[k] - since >= STEADY_CONTACT_S - 1e-12 {
                steady.push(f);
            }
        } else {
            contact_since = None;
        }
    }
    let (mean, std) = if steady.is_empty() {
        (None, None)
    } else {
        let m = steady.iter().sum::<f64>() / steady.len() as f64;
        let var = steady.iter().map(|f| (f - m).powi(2)).sum::<f64>() / steady.len() as f64;
        (Some(m), Some(var.sqrt()))
    };
    let duration = log.finish_time.unwrap_or_else(|| log.t.last().copied().unwrap_or(0.0));
    SimSummary {
        task: task.into(),
        controller: controller.into(),
        finished: log.finished,
        duration_s: duration,
        plan_duration_s: plan_duration,
        cycles,
        max_torque_violation_nm: maxv,
        max_torque_violation_admissible_nm: maxv_adm,
        torque_violation_cycles: viol,
        inadmissible_cycles: inad,
        limited_cycles: limited,
        limited_first_s: lf,
        limited_last_s: ll,
        max_tangential_error_mm: et * 1e3,
        max_normal_error_mm: en * 1e3,
        steady_contact_cycles: steady.len(),
        contact_force_mean_n: mean,
        contact_force_std_n: std,
        predicted_inadmissible_steps: log.predicted_inadmissible.iter().map(|&p| u64::from(p)).sum(),
        fallback_cycles: fallback,
        solve_us_p50: percentile(&log.solve_us, 0.5),
        solve_us_p99: percentile(&log.solve_us, 0.99),
        solve_us_max: log.solve_us.iter().copied().fold(0.0, f64::max),
        max_joint_error_rad: None,
    }
}
