//! A closed-loop run built from a task file: the offline plan (made with the controller's
//! model — optimistic), the true plant with its environment, the robot side and a
//! path-velocity controller; [`Scenario::run`] simulates it, [`Scenario::summarize`] reduces
//! the log (the CSV and figures are [`crate::output`]'s).

use super::{build_controller, impedance_for, loop_settings, oracle_for, plan_for, plant_for, robot_side, Built};
use crate::control::{InadmissiblePolicy, PathController};
use crate::plan::Plan;
use crate::robust::RobustDesign;
use crate::sim::closed_loop::{self, Clock, LoopSettings, RobotSide, SimLog, SimulatedClock};
use crate::sim::summary::{joint_errors, summarize, total_variation, SimSummary};
use crate::sim::SimPlant;
use crate::task::{ControllerKind, Task};

/// Everything a closed-loop run needs, built from a task.
pub struct Scenario {
    /// The task.
    pub task: Task,
    /// The offline plan (controller's model).
    pub plan: Plan,
    /// The true robot.
    pub plant: SimPlant,
    /// Robot-side controller and σ integrator.
    pub robot: RobotSide,
    /// The path-velocity controller.
    pub controller: Box<dyn PathController>,
    /// Loop timing.
    pub settings: LoopSettings,
    /// The controller's kind.
    pub kind: ControllerKind,
    /// The robust controller's design (gains, envelope, the iteration), for `robust`.
    pub robust: Option<RobustDesign>,
    /// The oracle: the time-optimal plan for the simulated robot ([`super::oracle_for`]).
    pub oracle: Option<Plan>,
}

impl Scenario {
    /// Builds the scenario; `policy` overrides the task's inadmissible policy.
    ///
    /// # Errors
    /// A message for a non-Cartesian path, an infeasible plan or bad settings.
    pub fn new(task: Task, kind: ControllerKind, policy: Option<InadmissiblePolicy>) -> Result<Self, String> {
        let (impedance, q0) = impedance_for(&task)?;
        let plan = plan_for(&task)?;
        let Built { controller, law, robust, .. } = build_controller(&task, &plan, kind, policy)?;
        let robot = robot_side(&task, &impedance, law);
        let plant = plant_for(&task, &q0);
        let settings = loop_settings(&task);
        let oracle = oracle_for(&task).ok();
        Ok(Self { task, plan, plant, robot, controller, settings, kind, robust, oracle })
    }

    /// Perturbs the true robot's initial joints by `eps` \[rad\] per joint (uniform in
    /// `[−eps, eps]`, seeded): the same run from a state that differs by `eps`.
    pub fn perturb(&mut self, eps: f64, seed: u64) {
        let mut rng = crate::sim::Rng::new(seed);
        let (q, qd) = self.plant.state();
        let q: Vec<f64> = q.iter().map(|x| x + eps * (2.0 * rng.uniform() - 1.0)).collect();
        let qd: Vec<f64> = qd.iter().copied().collect();
        self.plant.set_state(&q, &qd);
    }

    /// Runs the closed loop in simulated time.
    pub fn run(&mut self, progress: Option<&mut dyn FnMut(f64)>) -> SimLog {
        self.run_with_clock(&mut SimulatedClock, progress)
    }

    /// Runs the closed loop paced by `clock`.
    pub fn run_with_clock(&mut self, clock: &mut dyn Clock, progress: Option<&mut dyn FnMut(f64)>) -> SimLog {
        closed_loop::run(self.controller.as_mut(), &mut self.plant, &mut self.robot, &self.settings, clock, progress)
    }

    /// The summary of a run of this scenario.
    pub fn summarize(&self, log: &SimLog) -> SimSummary {
        summary(&self.task, self.kind, &self.plan, self.oracle.as_ref(), log)
    }
}

/// The `simulate` summary of a run of `task` under `kind`: the joint error, and against the
/// `oracle` (the time-optimal plan for the simulated robot) the optimality gap and the
/// oracle's σ̈ total variation at the control period.
pub fn summary(task: &Task, kind: ControllerKind, plan: &Plan, oracle: Option<&Plan>, log: &SimLog) -> SimSummary {
    let mut s = summarize(&task.name, &kind.to_string(), plan.duration, log, &task.limits.torque);
    let e = joint_errors(task.path.as_ref(), log);
    s.max_joint_error_rad = Some(e.iter().fold(0.0, |m, x| m.max(*x)));
    s.contact_force_target_n = contact_force_target(task);
    if let Some(o) = oracle {
        s.oracle_duration_s = Some(o.duration);
        s.optimality_gap = s.finished.then(|| s.duration_s / o.duration - 1.0);
        let sdd: Vec<f64> = o.sample(task.period()).iter().map(|p| p.sigma_ddot).collect();
        s.oracle_sigma_ddot_total_variation = Some(total_variation(&sdd));
    }
    s
}

/// The steady normal force the task's numbers give (the `contact_force_target_n` key): for each
/// contact surface the reference starts behind by a depth `d` along its outward normal `n` (the
/// penetration of the reference point), the surface's stiffness in series with the impedance's
/// stiffness along `n` (`Σ_i K_i (e_i · n)²` over the path-frame axes at the start),
/// `F = d K_w K / (K_w + K)`; `None` when it starts behind none.
pub fn contact_force_target(task: &Task) -> Option<f64> {
    let (env, _) = super::environment(task);
    if env.is_empty() {
        return None;
    }
    let (impedance, _) = super::impedance_for(task).ok()?;
    let (s0, _) = task.path.range();
    let (point, frame) = impedance.reference(s0);
    let k = &task.raw.impedance.stiffness;
    let mut total = 0.0;
    let mut touching = false;
    for sf in &env.surfaces {
        let (n, depth) = sf.shape.contact(&point.p);
        if !(depth > 0.0) {
            continue;
        }
        let k_n: f64 = k.iter().enumerate().map(|(i, ki)| ki * frame.r.column(i).dot(&n).powi(2)).sum();
        if k_n > 0.0 && sf.stiffness > 0.0 {
            total += depth * sf.stiffness * k_n / (sf.stiffness + k_n);
            touching = true;
        }
    }
    touching.then_some(total)
}
