//! Predictive PVC (FORMULATION §7): the prediction against the simulator, the fallback
//! chain, and closed-loop behaviour on the embedded simulator.

mod common;

use nalgebra::Vector3;
use pathvel::control::{Command, CycleStatus, Fallback, Measured, PathController};
use pathvel::environment::Environment;
use pathvel::mpc::predict::Rollout;
use pathvel::mpc::Mpc;
use pathvel::setup::{environment, impedance_for, mpc_for, Scenario};
use pathvel::sim::closed_loop::RobotSide;
use pathvel::sim::summary::SimSummary;
use pathvel::sim::{Plant, SensorSettings, Sensors, SimPlant};
use pathvel::task::{ControllerKind, Task};

fn task(rel: &str) -> Task {
    Task::from_file(common::root().join(rel)).unwrap()
}

fn mpc_of(t: &Task) -> (Scenario, Mpc) {
    let sc = Scenario::new(t.clone(), ControllerKind::Pvc, None).unwrap();
    let (imp, _) = impedance_for(t).unwrap();
    let mpc = mpc_for(t, &sc.plan, imp, Default::default()).unwrap();
    (sc, mpc)
}

/// The rollout is the closed loop of the impedance law on the model: a simulator whose true
/// robot *is* the model (RK4 at 0.25 ms, the robot side recomputing τ every 1 ms) must end
/// where the prediction (one second-order step per 2 ms stage) says, for the same σ̈ sequence.
#[test]
fn prediction_matches_the_simulator_on_the_model() {
    for rel in ["tests/data/tasks/arc_2link.toml", "models/tasks/inadmissible_2link.toml"] {
        let t = task(rel);
        let (imp, q0) = impedance_for(&t).unwrap();
        let (stages, h) = (50, 0.002);
        let u: Vec<f64> = (0..stages).map(|k| if k < 30 { 8.0 } else { -4.0 }).collect();
        let mut roll = Rollout::new(imp.clone(), Environment::default(), 0.0, &t.limits.torque, stages, h);
        let qd0 = vec![0.0; q0.len()];
        let m0 = Measured { sigma: 0.0, sigma_d: 0.0, q: &q0, qd: &qd0, force: Vector3::zeros() };
        assert!(roll.run(&m0, &u));
        let model = t.model.as_ref().clone();
        let sensors = SensorSettings { force_filter_s: 0.0, force_noise_n: 0.0, encoder_resolution: 0.0, seed: 1 };
        let mut plant = SimPlant::new(model, Environment::default(), sensors, &q0, 2.5e-4);
        let (s0, sf) = t.path.range();
        let mut robot = RobotSide::impedance(imp, s0, sf, &[1e9; 2]);
        let mut sens = Sensors::zeros(2);
        let dt = 1e-3;
        for k in 0..(stages * 2) {
            plant.measure(&mut sens);
            let a = u[k / 2];
            robot.torques(&sens, a);
            plant.advance(robot.tau_app.as_slice(), dt);
            robot.integrate(a, dt);
        }
        let (q_pred, qd_pred) = roll.final_joints();
        let (q_sim, qd_sim) = plant.state();
        let dq = q_pred.iter().zip(q_sim.iter()).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        let dqd = qd_pred.iter().zip(qd_sim.iter()).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        let travel = q_sim.iter().zip(&q0).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(travel > 0.01, "{rel}: the arm moved ({travel} rad)");
        assert!(dq < 2e-3 * travel.max(0.1) && dqd < 0.02, "{rel}: |Δq| {dq}, |Δq̇| {dqd} (travel {travel})");
        assert!((roll.sigma[stages] - robot.sigma).abs() < 1e-9, "{rel}: σ integrates exactly");
    }
}

/// Bad input gets a finite decelerating fallback; the next good cycle is solved again.
#[test]
fn fallbacks_are_finite_and_not_sticky() {
    let t = task("models/tasks/wall_2link.toml");
    let (sc, mut mpc) = mpc_of(&t);
    let mut plant = sc.plant.clone();
    let mut robot = sc.robot.clone();
    let mut sens = Sensors::zeros(2);
    let mut cmd = Command::default();
    for k in 0..50 {
        plant.measure(&mut sens);
        let m = robot.measured(&sens);
        PathController::step(&mut mpc, k as f64 * 1e-3, &m, &mut cmd);
        robot.torques(&sens, cmd.sigma_dd);
        plant.advance(robot.tau_app.as_slice(), 1e-3);
        robot.integrate(cmd.sigma_dd, 1e-3);
    }
    assert!(robot.sigma_d > 0.0);
    plant.measure(&mut sens);
    let good = robot.measured(&sens);
    // NaN joint velocity: no prediction possible → the shifted plan, finite, status fallback.
    let mut qd = good.qd.to_vec();
    qd[0] = f64::NAN;
    let bad = Measured { qd: &qd, ..good };
    mpc.step(0.050, &bad, &mut cmd);
    assert_eq!(cmd.status, CycleStatus::Fallback);
    assert!(cmd.sigma_dd.is_finite());
    assert_eq!(mpc.report().fallback, Some(Fallback::ShiftedPlan));
    // Negative speed: rejected too.
    let neg = Measured { sigma_d: -1.0, ..good };
    mpc.step(0.0505, &neg, &mut cmd);
    assert_eq!(cmd.status, CycleStatus::Fallback);
    assert!(cmd.sigma_dd.is_finite());
    // Back to good input: solved, within the instantaneous bounds.
    mpc.step(0.051, &good, &mut cmd);
    assert_ne!(cmd.status, CycleStatus::Fallback, "{:?}", mpc.report());
    assert!(cmd.sigma_dd >= cmd.bounds.lo - 1e-12 && cmd.sigma_dd <= cmd.bounds.hi + 1e-12);
}

/// A time budget that cannot be met: every cycle falls back (first PVC's clamp, later the
/// plan) and the commands stay within the instantaneous bounds.
#[test]
fn over_budget_falls_back_within_bounds() {
    let mut t = task("models/tasks/wall_2link.toml");
    t.raw.controller.time_budget_us = Some(1e-3);
    let (sc, mut mpc) = mpc_of(&t);
    let mut plant = sc.plant.clone();
    let mut robot = sc.robot.clone();
    let mut sens = Sensors::zeros(2);
    let mut cmd = Command::default();
    for k in 0..100 {
        plant.measure(&mut sens);
        let m = robot.measured(&sens);
        mpc.step(k as f64 * 1e-3, &m, &mut cmd);
        assert_eq!(cmd.status, CycleStatus::Fallback);
        assert!(mpc.report().failure.is_some());
        assert!(cmd.sigma_dd >= cmd.bounds.lo - 1e-12 && cmd.sigma_dd <= cmd.bounds.hi + 1e-12);
        robot.torques(&sens, cmd.sigma_dd);
        plant.advance(robot.tau_app.as_slice(), 1e-3);
        robot.integrate(cmd.sigma_dd, 1e-3);
    }
    assert!(robot.sigma > 0.0, "PVC's clamp still moves the robot");
}

/// Unknown or invalid `[controller]` keys are rejected with the key's name.
#[test]
fn bad_settings_are_named() {
    let text = std::fs::read_to_string(common::root().join("models/tasks/wall_2link.toml")).unwrap();
    let text = format!("{text}\n[controller]\nstep = 0.01\n");
    let err = Task::from_toml(&text, "wall_2link.toml", &common::root().join("models/tasks")).unwrap_err().to_string();
    assert!(err.contains("step"), "{err}");
    let mut t = task("models/tasks/wall_2link.toml");
    t.raw.controller.horizon = Some(0);
    let err = Scenario::new(t, ControllerKind::Mpc, None).err().unwrap();
    assert!(err.contains("horizon"), "{err}");
}

/// Closed loop on the wall: the commanded σ̈ never leaves the instantaneous admissible bounds
/// while the path is being followed, the impedance keeps the contact force at the physics
/// value 0.2 N and the tool on the path.
#[test]
fn wall_run_keeps_commands_admissible() {
    let t = task("models/tasks/wall_2link.toml");
    let mut sc = Scenario::new(t, ControllerKind::Mpc, None).unwrap();
    let (_, sensors) = environment(&sc.task);
    assert!(sensors.force_filter_s > 0.0);
    let log = sc.run(None);
    let s = sc.summarize(&log);
    assert!(s.finished, "{s:?}");
    for k in 0..log.cycles() {
        if log.status[k] == CycleStatus::Finished {
            continue;
        }
        let (u, lo, hi) = (log.sigma_dd[k], log.lo[k], log.hi[k]);
        assert!(u.is_finite());
        if lo <= hi {
            assert!(u >= lo - 1e-9 && u <= hi + 1e-9, "t = {}: σ̈ {u} outside [{lo}, {hi}]", log.t[k]);
        }
    }
    // The wall acceptance of the PVC issue: torques within limits, 0.2 N, tool on the path.
    assert!(s.max_torque_violation_nm <= 1e-9, "{s:?}");
    let f = s.contact_force_mean_n.unwrap();
    assert!((f - 0.2).abs() < 0.005, "{f}");
    assert!(s.max_tangential_error_mm < 1.0, "{s:?}");
    assert!(s.fallback_cycles * 20 < s.cycles, "{s:?}");
}

/// PVC runs into inadmissible limits and violates torques on `rel`; the MPC with K = 20 finishes
/// with none and every torque within its limits. Returns both summaries.
fn mpc_where_pvc_fails(rel: &str) -> (SimSummary, SimSummary) {
    let pvc = summary(rel, ControllerKind::Pvc, None);
    assert!(pvc.inadmissible_cycles > 0 && pvc.max_torque_violation_nm > 0.1, "{pvc:?}");
    let mpc = summary(rel, ControllerKind::Mpc, Some(20));
    assert!(mpc.finished, "{mpc:?}");
    assert_eq!(mpc.inadmissible_cycles, 0, "{mpc:?}");
    assert!(mpc.max_torque_violation_nm <= 1e-3, "{mpc:?}");
    (pvc, mpc)
}

fn summary(rel: &str, kind: ControllerKind, horizon: Option<usize>) -> SimSummary {
    let mut t = task(rel);
    t.raw.controller.horizon = horizon;
    let mut sc = Scenario::new(t, kind, None).unwrap();
    let log = sc.run(None);
    sc.summarize(&log)
}

/// The acceptance on `inadmissible_2link` (true robot 5 % heavier than the model):
/// instantaneous PVC runs into inadmissible limits and violates torques; the MPC with K = 20
/// predicts them, slows down in time and finishes with every torque within its limits; with
/// K = 1 it is as short-sighted as PVC.
#[test]
fn mpc_predicts_the_inadmissible_limits_pvc_runs_into() {
    let rel = "models/tasks/inadmissible_2link.toml";
    let (pvc, mpc) = mpc_where_pvc_fails(rel);
    assert!(mpc.predicted_inadmissible_steps > 0, "it saw them coming: {mpc:?}");
    let nominal = summary(rel, ControllerKind::Nominal, None);
    eprintln!(
        "inadmissible_2link durations: nominal {:.3} s, pvc {:.3} s, mpc K=20 {:.3} s",
        nominal.duration_s, pvc.duration_s, mpc.duration_s
    );
    // Slower than the (violating) controllers, but not by much: it only slows where it must.
    assert!(mpc.duration_s < 1.3 * pvc.duration_s, "{mpc:?}");
    let short = summary(rel, ControllerKind::Mpc, Some(1));
    assert!(short.inadmissible_cycles > 0 && short.max_torque_violation_nm > 0.1, "K = 1 is PVC-like: {short:?}");
}

/// The same on six joints: the UR5 line, planned time-optimally on a model 5 % lighter than
/// the robot, with the orientation held. PVC runs into inadmissible limits; the MPC does not.
#[test]
fn six_joint_mpc_keeps_the_torques_within_limits() {
    let (_, mpc) = mpc_where_pvc_fails("models/tasks/line_ur5.toml");
    assert!(mpc.max_tangential_error_mm < 5.0 && mpc.max_normal_error_mm < 1.0, "{mpc:?}");
}
