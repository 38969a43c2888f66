//! Cahill's offline design iteration (docs/mathematics.md §9; Cahill 1995 §4–6): run the closed
//! loop on the simulated robot, take its acceleration disturbance, choose per joint the
//! computed-torque gain whose predicted error is ε ± 10 %, compute the compensation torques and
//! their envelope over s, reduce the torque limits by it, recompute `C_wc` (and the robust
//! offline plan), run again. The mathematics of each step is [`crate::robust::design`]; this
//! module runs the experiments, so it sits above the simulator.

use crate::control::AffineLaw;
use crate::path::{JointPath, TabulatedPath};
use crate::plan::PathSamples;
use crate::robust::design::{self, Cwc, Envelope};
use crate::robust::law::{JointTracking, LawKind};
use crate::robust::online::Robust;
use crate::robust::{Iteration, RobustDesign, RobustSettings, PATH_SEGMENTS};
use crate::sim::closed_loop::{self, LoopSettings, RobotSide, SimulatedClock};
use crate::sim::summary::{joint_errors, summarize};
use crate::sim::SimPlant;
use crate::task::Task;
use nalgebra::DVector;
use std::sync::Arc;

/// What the design needs to run the closed loop: the task, its settings, a fresh plant per run
/// and the robot side.
pub struct Bench<'a> {
    /// The task.
    pub task: &'a Task,
    /// The design settings (`[robust]`).
    pub settings: RobustSettings,
    q0: Vec<f64>,
    /// The robot side (the Cartesian reference for the log, σ integration); its law is
    /// replaced by the computed-torque law of each run.
    pub robot: RobotSide,
    /// Loop timing.
    pub loop_settings: LoopSettings,
    /// The task's joint path tabulated for the loop ([`TabulatedPath`]).
    pub path: Arc<dyn JointPath>,
}

impl<'a> Bench<'a> {
    /// The bench of a free-motion task; `q0` the joints at the path start, `robot` the robot
    /// side whose reference the runs are measured against.
    ///
    /// # Errors
    /// A task with contact surfaces (computed-torque joint tracking is for free motion) or bad `[robust]`
    /// settings.
    pub fn new(task: &'a Task, q0: &[f64], robot: RobotSide) -> Result<Self, String> {
        if !super::environment(task).0.is_empty() {
            return Err(format!(
                "{}: controller robust tracks the joint path under computed torque (free motion); \
                 the task has walls or other contact surfaces — use pvc or mpc for contact tasks",
                task.file.display()
            ));
        }
        let settings = super::robust_settings(task)?;
        let path: Arc<dyn JointPath> = Arc::new(TabulatedPath::new(task.path.as_ref(), PATH_SEGMENTS));
        Ok(Self { task, settings, q0: q0.to_vec(), robot, loop_settings: super::loop_settings(task), path })
    }

    /// The computed-torque law along the task's joint path with `kp`, `kv = 2 √kp`.
    pub fn law(&self, kp: &[f64]) -> JointTracking {
        JointTracking::new(
            self.task.model.clone(),
            self.path.clone(),
            LawKind::ComputedTorque,
            kp.to_vec(),
            JointTracking::critically_damped(kp),
        )
    }

    /// Robot side and controller for gains and a region.
    pub fn build(&self, kp: &[f64], cwc: Cwc) -> (RobotSide, Robust) {
        let mut robot = self.robot.clone();
        robot.law = Box::new(self.law(kp)) as Box<dyn AffineLaw>;
        (robot, Robust::new(self.law(kp), &self.task.limits.torque, cwc, self.loop_settings.period))
    }

    /// A fresh true robot at the path start.
    pub fn plant(&self) -> SimPlant {
        super::plant_for(self.task, &self.q0)
    }
}

fn rows(v: &[f64], n: usize) -> Vec<DVector<f64>> {
    v.chunks(n).map(DVector::from_column_slice).collect()
}

/// Cahill's iteration, `settings.iterations` runs, then the final gains and `C_wc`.
///
/// # Errors
/// A region that cannot be computed (the envelope eats the torque limits).
pub fn design(bench: &Bench, mut progress: Option<&mut dyn FnMut(&str)>) -> Result<RobustDesign, String> {
    let task = bench.task;
    let s = bench.settings.clone();
    let n = task.model.n_dof();
    let dt = bench.loop_settings.period;
    let tau_max = &task.limits.torque;
    let samples = PathSamples::new(&task.model, task.path.as_ref(), &task.plan_limits(), task.plan_settings().grid)
        .map_err(|e| format!("{}: robust path samples: {e}", task.file.display()))?;
    let mut env = Envelope::zero(n);
    let mut kp = vec![s.initial_kp; n];
    let mut correction = vec![1.0; n];
    let mut iterations: Vec<Iteration> = Vec::new();
    let ctx = |e: String| format!("{}: robust: {e}", task.file.display());
    loop {
        let it = iterations.len();
        let red = design::reduced(&samples, tau_max, &env, s.torque_margin).map_err(ctx)?;
        let cwc = Cwc::new(&red, dt, s.cwc_ds).map_err(ctx)?;
        let env_max: Vec<f64> = (0..n).map(|i| env.env.iter().fold(0.0f64, |m, e| m.max(e[i]))).collect();
        if it == s.iterations {
            let robust_plan_duration_s = design::shoot_duration(&red, &cwc, dt);
            return Ok(RobustDesign {
                settings: s,
                iterations,
                kp,
                envelope_max_nm: env_max,
                robust_plan_duration_s,
                cwc,
            });
        }
        if let Some(p) = progress.as_mut() {
            p(&format!("design run {} of {}", it + 1, s.iterations));
        }
        let (mut robot, mut ctl) = bench.build(&kp, cwc);
        let mut plant = bench.plant();
        let log = closed_loop::run(&mut ctl, &mut plant, &mut robot, &bench.loop_settings, &mut SimulatedClock, None);
        let sum = summarize(&task.name, "robust", 0.0, &log, tau_max);
        let q = rows(&log.q, n);
        let tau = rows(&log.tau_app, n);
        let qdd_d = design::acceleration_disturbance(&task.model, &q, &tau, dt);
        let measured = joint_errors(task.path.as_ref(), &log);
        // The Euler model of the error dynamics misses the sampled loop's own lag: scale the
        // target by how far the last prediction was from what this run measured (not in the
        // paper; 1 on the first run, so that run is Cahill's plain bisection).
        if let Some(prev) = iterations.last() {
            for i in 0..n {
                correction[i] = (measured[i] / prev.euler_error_rad[i].max(1e-12)).clamp(0.5, 2.0);
            }
        }
        let mut next = vec![0.0; n];
        let mut predicted = vec![0.0; n];
        let mut euler = vec![0.0; n];
        let mut e = Vec::with_capacity(n);
        let mut ed = Vec::with_capacity(n);
        for i in 0..n {
            let d: Vec<f64> = qdd_d.iter().map(|v| v[i]).collect();
            let (k, peak) = design::select_gain(&d, s.tolerance_rad / correction[i], dt, design::GAIN_BAND);
            let (ei, edi) = design::error_response(&d, k, dt);
            next[i] = k;
            predicted[i] = peak * correction[i];
            euler[i] = peak;
            e.push(ei);
            ed.push(edi);
        }
        let tau_pd = design::compensation_torques(&task.model, &q, &next, &e, &ed);
        env = Envelope::new(&log.sigma, &tau_pd, s.envelope_samples);
        iterations.push(Iteration {
            kp: kp.clone(),
            envelope_max_nm: env_max,
            finished: sum.finished,
            duration_s: sum.duration_s,
            max_joint_error_rad: measured,
            max_torque_violation_nm: sum.max_torque_violation_nm,
            next_kp: next.clone(),
            predicted_error_rad: predicted,
            euler_error_rad: euler,
        });
        kp = next;
    }
}
