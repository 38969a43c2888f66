//! Predictive PVC (FORMULATION §7): the prediction against the simulator, the fallback
//! chain, and closed-loop behaviour on the embedded simulator.

mod common;

use nalgebra::Vector3;
use pathvel::control::{Command, CycleStatus, Fallback, Measured, PathController};
use pathvel::dynamics::{self, Workspace};
use pathvel::environment::Environment;
use pathvel::mpc::ipm::{Ipm, IpmSettings};
use pathvel::mpc::predict::{PathSlopes, Rollout};
use pathvel::mpc::qp::reference_solve;
use pathvel::mpc::{Mpc, MpcSettings};
use pathvel::path::{JointPath, JointPoint, TabulatedPath};
use pathvel::plan::PathSamples;
use pathvel::setup::{environment, impedance_for, mpc_for, Scenario};
use pathvel::sim::closed_loop::RobotSide;
use pathvel::sim::summary::SimSummary;
use pathvel::sim::{Plant, SensorSettings, Sensors, SimPlant};
use pathvel::task::{ControllerKind, Task};
use std::sync::Arc;

fn task(rel: &str) -> Task {
    Task::from_file(common::root().join(rel)).unwrap()
}

fn mpc_of(t: &Task) -> (Scenario, Mpc) {
    let sc = Scenario::new(t.clone(), ControllerKind::Pvc, None).unwrap();
    let (imp, _) = impedance_for(t).unwrap();
    let mpc = mpc_for(t, &sc.plan, imp, Default::default()).unwrap();
    (sc, mpc)
}

/// A closed-loop run of a standalone MPC on the task's simulator, `each(cycle, &mpc, &measured)`
/// after every step until the path end.
fn closed_loop(t: &Task, mut each: impl FnMut(usize, &Mpc, &Measured)) {
    let (sc, mut mpc) = mpc_of(t);
    let mut plant = sc.plant.clone();
    let mut robot = sc.robot.clone();
    let mut sens = Sensors::zeros(plant.n_dof());
    let mut cmd = Command::default();
    let dt = sc.settings.period;
    for c in 0..(sc.settings.max_time / dt) as usize {
        plant.measure(&mut sens);
        let m = robot.measured(&sens);
        mpc.step(c as f64 * dt, &m, &mut cmd);
        if cmd.finished {
            break;
        }
        each(c, &mpc, &m);
        robot.torques(&sens, cmd.sigma_dd);
        plant.advance(robot.tau_app.as_slice(), dt);
        robot.integrate(cmd.sigma_dd, dt);
    }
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
        let mut roll = Rollout::new(imp.clone(), Environment::default(), 0.0, &t.limits.torque, &vec![h; stages]);
        let qd0 = vec![0.0; q0.len()];
        let m0 = Measured { sigma: 0.0, sigma_d: 0.0, q: &q0, qd: &qd0, force: Vector3::zeros() };
        assert!(roll.run(&m0, &u, false));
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
/// predicts them, slows down in time and finishes with every torque within its limits, as fast
/// as PVC; with K = 1 it is slow.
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
    // As fast as the (violating) controllers within the oracle's 2 %: it only slows where it must.
    assert!(mpc.duration_s < 1.02 * pvc.duration_s, "{mpc:?}");
    // With one 1 ms stage the controllable-set caps still keep the torques within limits (they
    // hold the long-range part of the prediction), but the horizon is what makes it fast.
    let short = summary(rel, ControllerKind::Mpc, Some(1));
    assert!(short.finished && short.max_torque_violation_nm <= 1e-3, "K = 1: {short:?}");
    assert!(short.duration_s > 1.05 * mpc.duration_s, "K = 1 {} s vs K = 20 {} s", short.duration_s, mpc.duration_s);
}

/// The same on six joints: the UR5 line, planned time-optimally on a model 5 % lighter than
/// the robot, with the orientation held. PVC runs into inadmissible limits; the MPC does not.
#[test]
fn six_joint_mpc_keeps_the_torques_within_limits() {
    let (_, mpc) = mpc_where_pvc_fails("models/tasks/line_ur5.toml");
    assert!(mpc.max_tangential_error_mm < 5.0 && mpc.max_normal_error_mm < 1.0, "{mpc:?}");
}

/// `PathSlopes` (the prediction's `∂τ/∂σ`, from the planner's samples) against central finite
/// differences of inverse dynamics (RNEA with friction) along the joint path, away from the
/// breakpoints where `c` jumps.
#[test]
fn path_slopes_match_inverse_dynamics() {
    for rel in ["models/tasks/line_ur5.toml", "models/tasks/arc_ur5.toml", "models/tasks/arc_panda.toml"] {
        let t = task(rel);
        let model = t.model.as_ref();
        let path = t.path.as_ref();
        let samples = PathSamples::with_breakpoints(model, path, &t.limits, 400).unwrap();
        let breaks = path.breakpoints();
        let coulomb: Vec<f64> = model.joints.iter().map(|j| j.friction.coulomb).collect();
        let slopes = PathSlopes::new(&samples, &breaks, &coulomb);
        let n = model.n_dof();
        let mut ws = Workspace::new(model);
        let mut jp = JointPoint::zeros(n);
        let (v, u) = (0.6, 3.0);
        let mut tau = |s: f64| -> Vec<f64> {
            path.eval(s, &mut jp);
            let qd: Vec<f64> = jp.dq.iter().map(|d| d * v).collect();
            let qdd: Vec<f64> = (0..n).map(|i| jp.dq[i] * u + jp.ddq[i] * v * v).collect();
            let mut f = vec![0.0; n];
            dynamics::friction(model, &qd, &mut f);
            let r = dynamics::rnea(model, &mut ws, jp.q.as_slice(), &qd, &qdd, None);
            (0..n).map(|i| r[i] + f[i]).collect()
        };
        let (s0, sf) = path.range();
        let mut worst = 0.0f64;
        let mut scale = 0.0f64;
        let mut out = vec![0.0; n];
        for k in 1..40 {
            let s = s0 + (sf - s0) * k as f64 / 40.0;
            if breaks.iter().any(|b| (b - s).abs() < 0.02 * (sf - s0)) {
                continue;
            }
            let d = 1e-5 * (sf - s0);
            let (a, b) = (tau(s - d), tau(s + d));
            slopes.slope(s, v, u, &mut out);
            for i in 0..n {
                let fd = (b[i] - a[i]) / (2.0 * d);
                worst = worst.max((out[i] - fd).abs());
                scale = scale.max(fd.abs());
            }
        }
        assert!(scale > 1.0, "{rel}: the torques change along the path ({scale} N m/m)");
        assert!(worst < 0.02 * scale, "{rel}: |∂τ/∂σ − FD| {worst} against {scale} N m/m");
    }
}

/// The stage sensitivities against finite differences of the nonlinear rollout: moving the
/// first input by ε moves every later stage's state (σ, σ̇) and, through the closed loop of the
/// law on the model, its torques; the linear prediction `∂τ/∂σ δσ + ∂τ/∂σ̇ δσ̇` must follow.
#[test]
fn stage_sensitivities_match_finite_differences_of_the_rollout() {
    for rel in ["models/tasks/inadmissible_2link.toml", "models/tasks/line_ur5.toml", "models/tasks/arc_panda.toml"] {
        let t = task(rel);
        let (imp, q0) = impedance_for(&t).unwrap();
        let n = q0.len();
        let samples = PathSamples::with_breakpoints(&t.model, t.path.as_ref(), &t.limits, 400).unwrap();
        let table = Arc::new(TabulatedPath::new(t.path.as_ref(), pathvel::robust::PATH_SEGMENTS));
        let steps: Vec<f64> = MpcSettings { first_step: 1e-3, ..MpcSettings::default() }.stage_lengths();
        let k = steps.len();
        let mut roll =
            Rollout::new(imp, Environment::default(), 0.0, &t.limits.torque, &steps).with_path(table.clone(), &samples);
        // On the path at σ_0 with speed v0, the joints moving with it.
        let (s0, _) = t.path.range();
        let v0 = 0.3;
        let mut jp = JointPoint::zeros(n);
        table.eval(s0, &mut jp);
        let qd0: Vec<f64> = jp.dq.iter().map(|d| d * v0).collect();
        let m0 = Measured { sigma: s0, sigma_d: v0, q: &q0, qd: &qd0, force: Vector3::zeros() };
        let u: Vec<f64> = (0..k).map(|j| 2.0 - 0.05 * j as f64).collect();
        assert!(roll.run(&m0, &u, true));
        let base = roll.clone();
        let eps = 1e-3;
        let mut up = u.clone();
        up[0] += eps;
        assert!(roll.run(&m0, &up, false));
        let (mut worst, mut scale) = (0.0f64, 0.0f64);
        for j in 1..k {
            let (ds, dv) = (roll.sigma[j] - base.sigma[j], roll.sigma_d[j] - base.sigma_d[j]);
            for i in 0..n {
                let fd = (roll.torque(j, i, u[j]) - base.torque(j, i, u[j])) / eps;
                let lin = (base.dtau_dsigma[j * n + i] * ds + base.dtau_dsigma_d[j * n + i] * dv) / eps;
                worst = worst.max((lin - fd).abs());
                scale = scale.max(fd.abs());
            }
        }
        eprintln!("{rel}: |Δτ lin − FD| {worst:.4} against {scale:.4} N m per m/s²");
        assert!(scale > 1e-3, "{rel}: later torques depend on the first input");
        assert!(worst < 0.25 * scale, "{rel}: |Δτ lin − FD| {worst} against {scale}");
    }
}

/// The interior point (the controller's QP engine by default) against OSQP, the design's QP
/// engine of record, on the controller's own QPs along closed-loop runs: the same objective and
/// the same first input, every hard row held.
#[test]
fn interior_point_matches_osqp_on_the_controllers_qps() {
    for rel in ["models/tasks/inadmissible_2link.toml", "models/tasks/arc_ur5.toml", "models/tasks/wall_2link.toml"] {
        let t = task(rel);
        let (mut compared, mut worst_u, mut worst_f) = (0, 0.0f64, 0.0f64);
        closed_loop(&t, |c, mpc, _| {
            if c % 20 == 5 && mpc.report().fallback.is_none() {
                let qp = mpc.ocp();
                let k = qp.horizon();
                let mut ipm = Ipm::new(k, qp.max_rows(), IpmSettings { max_iterations: 200, tolerance: 1e-10 });
                let rep = ipm.solve(qp, &vec![0.0; k]);
                assert!(rep.converged, "{rel} cycle {c}: {rep:?}");
                assert!(ipm.u.iter().all(|u| u.is_finite()), "{rel} cycle {c}: {:?}", ipm.u);
                let (x_ref, u_ref) = reference_solve(qp).unwrap_or_else(|e| panic!("{rel} cycle {c}: {e}"));
                let mut x = vec![Default::default(); k + 1];
                qp.simulate(&ipm.u, &mut x);
                let (f_ipm, f_ref) = (qp.objective(&x, &ipm.u), qp.objective(&x_ref, &u_ref));
                // OSQP (ADMM, polished) holds the hard rows only to ~1e-6, and through the
                // exact penalties that is worth something: by weak duality the interior point's
                // optimum less its multipliers times OSQP's violations bounds OSQP's objective
                // from below — this fails only when the interior point is not optimal.
                let mut relax = 0.0;
                for (j, st) in qp.stages.iter().enumerate() {
                    let uj = u_ref.get(j).copied().unwrap_or(0.0);
                    for (r, row) in st.rows.iter().enumerate().filter(|(_, row)| row.soft.is_none()) {
                        relax += ipm.multiplier(j, r) * (row.value(&x_ref[j], uj) - row.b).max(0.0);
                    }
                }
                assert!(
                    f_ipm - relax <= f_ref + 1e-6 * (1.0 + f_ref.abs()),
                    "{rel} cycle {c}: {f_ipm} (ipm, {relax} from OSQP's violations) vs {f_ref} (osqp)"
                );
                assert!((f_ipm - f_ref).abs() <= 0.05 * (1.0 + f_ref.abs()), "{rel} cycle {c}: {f_ipm} vs {f_ref}");
                worst_f = worst_f.max((f_ipm - f_ref).abs() / (1.0 + f_ref.abs()));
                let du = (ipm.u[0] - u_ref[0]).abs();
                assert!(du <= 1e-2 * (1.0 + u_ref[0].abs()), "{rel} cycle {c}: u0 {} vs {}", ipm.u[0], u_ref[0]);
                worst_u = worst_u.max(du);
                assert!(qp.max_violation(&x, &ipm.u, false) < 1e-7, "{rel} cycle {c}: hard rows");
                compared += 1;
            }
        });
        assert!(compared >= 5, "{rel}: {compared} QPs compared");
        eprintln!("{rel}: {compared} QPs, largest |Δu0| {worst_u:.2e} (scaled), objective {worst_f:.2e} (relative)");
    }
}

/// The online model correction finds the true robot (masses × `model.mass_scale`, the plant's
/// extra viscous friction) on the first run of a path: the inertia scale within 1 % of the
/// task's, bounded throughout, the viscous estimate of the strongly moving joints of the right
/// size.
#[test]
fn model_correction_finds_the_simulated_robot() {
    for rel in ["models/tasks/inadmissible_2link.toml", "models/tasks/arc_ur5.toml", "models/tasks/line_panda.toml"] {
        let t = task(rel);
        let truth = t.raw.model.mass_scale;
        let s = summary(rel, ControllerKind::Mpc, None);
        let c = s.model_correction.clone().expect("the MPC estimates");
        assert!((c.inertia_scale / truth - 1.0).abs() < 0.01, "{rel}: κ {} vs {truth}", c.inertia_scale);
        assert!(c.inertia_scale_range[0] >= 0.7 && c.inertia_scale_range[1] <= 1.5, "{rel}: {c:?}");
        assert!(c.viscous_nm_s_per_rad.iter().all(|b| b.is_finite() && *b >= 0.0), "{rel}: {c:?}");
    }
}

/// Closed-loop tasks the MPC is accepted on (free motion and contact — planes, a sphere, a
/// cylinder —, Cartesian and joint-space paths, two, six and seven joints; the true robot heavier
/// than the model, most with friction the model lacks).
const ACCEPTANCE: [&str; 15] = [
    "models/tasks/wall_2link.toml",
    "models/tasks/floor_vertical_2link.toml",
    "models/tasks/inadmissible_2link.toml",
    "models/tasks/line_ur5.toml",
    "models/tasks/arc_ur5.toml",
    "models/tasks/polyline_xyz_ur5.toml",
    "models/tasks/line_z_ur5.toml",
    "models/tasks/arc_panda.toml",
    "models/tasks/polyline_xyz_panda.toml",
    "models/tasks/line_panda.toml",
    "models/tasks/polyline_panda.toml",
    // The surface issue's closed-loop tasks: curved contact with friction, joint-space paths.
    "models/tasks/surface_panda.toml",
    "models/tasks/surface_ur5.toml",
    "models/tasks/spline_ur5.toml",
    "models/tasks/spline_vertical_2link.toml",
];

/// The goals of a closed-loop MPC run against the oracle (the time-optimal plan of the simulated
/// robot): finished, no inadmissible or fallback cycle, every torque within 1e-3 N m of its limit,
/// at most 2 % slower than the oracle, σ̈ no rougher than 1.5 × the oracle's.
fn assert_goals(rel: &str, s: &SimSummary) {
    assert!(s.finished, "{rel}: {s:?}");
    assert_eq!(s.inadmissible_cycles, 0, "{rel}: {s:?}");
    assert_eq!(s.fallback_cycles, 0, "{rel}: {s:?}");
    assert!(s.max_torque_violation_nm <= 1e-3, "{rel}: {s:?}");
    let gap = s.optimality_gap.expect("an oracle");
    assert!((-0.002..=0.02).contains(&gap), "{rel}: optimality gap {gap}");
    let tv = s.sigma_ddot_total_variation / s.oracle_sigma_ddot_total_variation.expect("an oracle");
    assert!(tv <= 1.5, "{rel}: σ̈ total variation {tv} × the oracle's");
}

/// Every acceptance task meets the goals.
#[test]
fn mpc_meets_the_goals_on_every_task() {
    for rel in ACCEPTANCE {
        let s = summary(rel, ControllerKind::Mpc, None);
        eprintln!(
            "{rel}: {:.3} s, gap {:.2} %, TV {:.2} ×",
            s.duration_s,
            100.0 * s.optimality_gap.unwrap_or(f64::NAN),
            s.sigma_ddot_total_variation / s.oracle_sigma_ddot_total_variation.unwrap_or(f64::NAN)
        );
        assert_goals(rel, &s);
    }
}

/// Reproducible: ten runs from initial joints perturbed by 1e-9 rad each meet the goals and
/// differ in duration by at most 0.2 %.
#[test]
fn mpc_runs_survive_a_perturbation() {
    for rel in ACCEPTANCE {
        let mut durations = Vec::new();
        for seed in 1..=10 {
            let mut sc = Scenario::new(task(rel), ControllerKind::Mpc, None).unwrap();
            sc.perturb(1e-9, seed);
            let log = sc.run(None);
            let s = sc.summarize(&log);
            assert_goals(rel, &s);
            durations.push(s.duration_s);
        }
        let lo = durations.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = durations.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(hi / lo - 1.0 <= 0.002, "{rel}: durations {lo}…{hi}");
    }
}

/// The first-order rows are what keeps the UR5 polyline within its limits: with each stage's
/// torques in its own input only (`zero_order`, the previous generation) an earlier input moves a
/// later torque across its limit unseen.
#[test]
fn zero_order_rows_miss_what_the_first_order_rows_see() {
    // Torque limits only (the URDF's speed limits keep the polyline's corners slow enough for
    // either linearisation).
    let rel = "models/tasks/polyline_xyz_ur5.toml";
    let run = |linearization| {
        let mut t = common::torque_limited(rel);
        t.raw.controller.linearization = Some(linearization);
        let mut sc = Scenario::new(t, ControllerKind::Mpc, None).unwrap();
        let log = sc.run(None);
        sc.summarize(&log)
    };
    let zero = run(pathvel::mpc::Linearization::ZeroOrder);
    let first = run(pathvel::mpc::Linearization::FirstOrder);
    assert!(first.max_torque_violation_nm <= 1e-3, "{first:?}");
    assert!(zero.max_torque_violation_nm > 1.0 && zero.inadmissible_cycles > 0, "{zero:?}");
}

/// `max_sqp_iterations = 2`: the second round runs only where the first round's plan, re-rolled
/// on the nonlinear model, asks some stage for more than a torque limit — some cycles take one
/// round, some two —, every cycle takes two with a negative `sqp_excess_tolerance`, and the runs
/// keep the goals' hard parts (finished, no inadmissible or fallback cycle, ≤ 1e-3 N m).
#[test]
fn a_second_sqp_round_runs_where_the_plan_exceeds_a_limit() {
    for rel in ["models/tasks/inadmissible_2link.toml", "models/tasks/line_ur5.toml"] {
        for tolerance in [0.0, -1.0] {
            let mut t = task(rel);
            t.raw.controller.max_sqp_iterations = Some(2);
            t.raw.controller.sqp_excess_tolerance = Some(tolerance);
            let mut rounds = [0usize; 3];
            closed_loop(&t, |c, mpc, _| {
                let r = mpc.report();
                assert!(r.fallback.is_none(), "{rel} cycle {c}: {r:?}");
                if !r.terminal {
                    rounds[r.sqp_iterations as usize] += 1;
                }
            });
            eprintln!("{rel}, tolerance {tolerance}: cycles with 1 / 2 rounds {} / {}", rounds[1], rounds[2]);
            if tolerance < 0.0 {
                assert_eq!(rounds[1], 0, "{rel}: {rounds:?}");
                // Not a number is refused by name.
                let mut bad = task(rel);
                bad.raw.controller.sqp_excess_tolerance = Some(f64::NAN);
                let e = pathvel::setup::mpc_settings(&bad).unwrap_err();
                assert!(e.contains("sqp_excess_tolerance"), "{e}");
            } else {
                assert!(rounds[1] > 0 && rounds[2] > 0, "{rel}: {rounds:?}");
            }
            let mut scenario = Scenario::new(t, ControllerKind::Mpc, None).unwrap();
            let log = scenario.run(None);
            let s = scenario.summarize(&log);
            assert!(s.finished && s.inadmissible_cycles == 0 && s.fallback_cycles == 0, "{rel}: {s:?}");
            assert!(s.max_torque_violation_nm <= 1e-3, "{rel}: {s:?}");
        }
    }
}

/// The interior point on a QP whose Newton system cannot be formed (a non-finite coefficient):
/// it stops at once, says it broke down, and leaves a finite iterate — never a "converged" NaN
/// (which `f64::min` once made of a NaN step length). The MPC treats a breakdown as a failed
/// solve (its fallback chain).
#[test]
fn a_broken_down_interior_point_says_so() {
    use pathvel::mpc::ocp::{Ocp, Row};
    let k = 3;
    let mut qp = Ocp::new(k, 1);
    for (j, st) in qp.stages.iter_mut().enumerate() {
        st.a = nalgebra::Matrix3::identity();
        st.b = Vector3::new(0.0, 1.0, 0.0);
        st.huu = 1.0;
        st.hxx = nalgebra::Matrix3::identity();
        let cu = if j == 1 { f64::NAN } else { 1.0 };
        st.rows.push(Row { cx: Vector3::zeros(), cu, b: 1.0, soft: None });
    }
    let mut ipm = Ipm::new(k, qp.max_rows(), IpmSettings { max_iterations: 50, tolerance: 1e-9 });
    let rep = ipm.solve(&qp, &vec![0.5; k]);
    assert!(rep.breakdown && !rep.converged, "{rep:?}");
    assert!(ipm.u.iter().all(|u| u.is_finite()), "{:?}", ipm.u);
    // The same QP with finite data converges.
    qp.stages[1].rows[0].cu = 1.0;
    let rep = ipm.solve(&qp, &vec![0.5; k]);
    assert!(rep.converged && !rep.breakdown, "{rep:?}");
}

/// The interior point's second-order correction on a QP whose solution is known in closed form:
/// a double integrator rewarded for progress, every input against its upper row (`u_j ≤ 1`,
/// soft or hard) and far from its lower one (`u_j ≥ −5`). Lowering each upper row's bound by
/// `e_j` moves the exact solution to `u_j = 1 − e_j`; one correction step from the original
/// solution must land there (the active set is unchanged, so the Newton step is exact up to
/// the barrier), and a shift of the inactive rows moves nothing.
#[test]
fn the_interior_points_correction_lands_on_the_shifted_solution() {
    use pathvel::mpc::ocp::{Ocp, Penalty};
    for soft in [false, true] {
        let k = 8;
        let mut qp = Ocp::new(k, 2);
        for (j, st) in qp.stages.iter_mut().enumerate() {
            st.a = nalgebra::Matrix3::new(1.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
            st.b = Vector3::new(0.5, 1.0, 0.0);
            if j > 0 {
                st.gx[0] = -1.0;
            }
            if j == k {
                break;
            }
            st.huu = 0.1;
            let pen = Penalty { linear: 1e3, quadratic: 0.0 };
            if soft {
                st.push_soft(Vector3::zeros(), 1.0, 1.0, pen);
            } else {
                st.push(Vector3::zeros(), 1.0, 1.0);
            }
            st.push(Vector3::zeros(), -1.0, 5.0);
        }
        let settings = IpmSettings { max_iterations: 60, tolerance: 1e-10 };
        let mut ipm = Ipm::new(k, 2, settings);
        assert!(ipm.solve(&qp, &vec![0.0; k]).converged);
        for u in &ipm.u {
            assert!((u - 1.0).abs() < 1e-6, "{soft}: {:?}", ipm.u);
        }
        let solved = ipm.clone();
        let e: Vec<f64> = (0..k).map(|j| 0.01 * (1.0 + j as f64)).collect();
        let mut shift = vec![0.0; (k + 1) * 2];
        for j in 0..k {
            shift[2 * j] = e[j];
        }
        assert!(ipm.correct(&qp, &shift));
        for j in 0..k {
            let want = 1.0 - e[j];
            assert!((ipm.u[j] - want).abs() < 1e-6 * e[j].max(1e-3) * 1e3, "{soft} stage {j}: {} vs {want}", ipm.u[j]);
            // Not by accident: the shift is far larger than the tolerance.
            assert!((solved.u[j] - want).abs() >= 0.01);
        }
        // The inactive rows' shift (within their slack of 6): nothing moves.
        let mut ipm = solved.clone();
        let mut shift = vec![0.0; (k + 1) * 2];
        for j in 0..k {
            shift[2 * j + 1] = 0.5;
        }
        assert!(ipm.correct(&qp, &shift));
        for j in 0..k {
            assert!((ipm.u[j] - solved.u[j]).abs() < 1e-6, "{soft} stage {j}: {} vs {}", ipm.u[j], solved.u[j]);
        }
    }
}

/// The MPC's second-order correction puts the plan back on its limits: in every cycle it
/// corrects, the QP's plan before and after the correction are both re-rolled on the
/// (estimated) model from the measured state. Where the plan before exceeds a limit by more
/// than 1e-4 of it although its torque rows hold without slack — the linearisation's error —
/// the corrected plan's excess is at most a tenth of it in the median over those cycles, and
/// larger in few of them.
#[test]
fn the_second_order_correction_puts_the_plan_back_on_its_limits() {
    for rel in ["models/tasks/inadmissible_2link.toml", "models/tasks/line_ur5.toml", "models/tasks/arc_panda.toml"] {
        let t = task(rel);
        let (imp, _) = impedance_for(&t).unwrap();
        let mut roll: Option<Rollout> = None;
        let mut ratios = Vec::new();
        let (mut corrected, mut cycles) = (0usize, 0usize);
        closed_loop(&t, |c, mpc, m| {
            let r = mpc.report();
            assert!(r.fallback.is_none(), "{rel} cycle {c}: {r:?}");
            cycles += 1;
            if let Some((before, after)) = mpc.correction_plans() {
                corrected += 1;
                let roll = roll.get_or_insert_with(|| {
                    Rollout::new(imp.clone(), Environment::default(), 0.0, &t.limits.torque, mpc.stage_lengths())
                });
                roll.correction = mpc.correction().clone();
                let mut excess = |u: &[f64]| {
                    assert!(roll.run(m, u, false));
                    roll.max_torque_excess(u).max(0.0)
                };
                let e0 = excess(before);
                if e0 > 1e-4 && r.uncorrected_slack <= 1e-9 {
                    ratios.push(excess(after) / e0);
                }
            }
        });
        ratios.sort_by(f64::total_cmp);
        let larger = ratios.iter().filter(|r| **r > 1.0).count();
        let q = |p: usize| ratios[(ratios.len() - 1) * p / 100];
        eprintln!(
            "{rel}: {corrected} of {cycles} cycles corrected; {} of them exceed a limit by > 1e-4 before: \
             after / before median {:.2e}, p75 {:.2e}, p90 {:.2e}, larger in {larger}",
            ratios.len(),
            q(50),
            q(75),
            q(90)
        );
        assert!(ratios.len() >= 20, "{rel}: {} cycles to compare", ratios.len());
        assert!(q(50) <= 0.1 && larger * 10 <= ratios.len(), "{rel}");
    }
}

/// A long horizon over a fast closed-loop mode: `surface_panda` (the Panda pressed on a sphere)
/// at K = 40 has ~33 stages of 10 ms, over which the prediction's one-step rule is unstable —
/// from rest its torques oscillate and grow past the limits, the exact penalty on them outweighs
/// the last millimetre's progress, and the reference creeps to the end (the goal's gap is
/// missed). Sub-steps of at most 5 ms (`controller.max_substep_s`) keep the prediction stable:
/// every goal holds. A non-positive or non-finite sub-step is refused by name.
#[test]
fn sub_steps_keep_a_long_horizon_in_contact_stable() {
    let summary = |t: &Task| {
        let mut sc = Scenario::new(t.clone(), ControllerKind::Mpc, None).unwrap();
        let log = sc.run(None);
        sc.summarize(&log)
    };
    let mut t = task("models/tasks/surface_panda.toml");
    t.raw.controller.horizon = Some(40);
    let plain = summary(&t);
    let gap = |s: &SimSummary| s.optimality_gap.unwrap_or(f64::NAN);
    eprintln!("K = 40, one step per stage: {:.3} s, gap {:.2} %", plain.duration_s, 100.0 * gap(&plain));
    assert!(gap(&plain) > 0.02, "the one-step prediction was expected to creep: {plain:?}");
    t.raw.controller.max_substep_s = Some(0.005);
    let s = summary(&t);
    let tv = s.sigma_ddot_total_variation / s.oracle_sigma_ddot_total_variation.unwrap_or(f64::NAN);
    eprintln!("K = 40, sub-steps of 5 ms: {:.3} s, gap {:.2} %, TV {tv:.2} ×", s.duration_s, 100.0 * gap(&s));
    assert!(s.finished && s.inadmissible_cycles == 0 && s.fallback_cycles == 0, "{s:?}");
    assert!(s.max_torque_violation_nm <= 1e-3 && gap(&s) <= 0.02 && tv <= 1.5, "{s:?}");
    for bad in [0.0, -1.0, f64::NAN] {
        let mut b = task("models/tasks/surface_panda.toml");
        b.raw.controller.max_substep_s = Some(bad);
        let e = pathvel::setup::mpc_settings(&b).unwrap_err();
        assert!(e.contains("max_substep_s"), "{e}");
    }
}
