//! Joint-space paths in closed loop: the joint-space law (computed torque along `q_r(σ)`) against
//! its analytic error dynamics `ë + k_v ė + k_p e = 0` on a perfect model, its affine form against
//! direct inverse dynamics, and the shipped spline tasks with every controller against the torque
//! limits and the oracle, over perturbed runs.

mod common;

use common::{root, run, task, Coast, Rng};
use nalgebra::Vector3;
use pathvel::control::Measured;
use pathvel::environment::Environment;
use pathvel::path::JointPoint;
use pathvel::setup::impedance_for;
use pathvel::sim::closed_loop::{self, LoopSettings, RobotSide, SimulatedClock};
use pathvel::sim::{SensorSettings, SimPlant};
use pathvel::task::{ControllerKind, Task};

const TASKS: [&str; 2] = ["models/tasks/spline_vertical_2link.toml", "models/tasks/spline_ur5.toml"];

#[test]
fn joint_law_affine_form_matches_direct_inverse_dynamics() {
    for rel in TASKS {
        let t = task(rel);
        let (mut imp, q0) = impedance_for(&t).unwrap();
        assert!(imp.joint_gains().is_some() && imp.path_reference().is_joint_space(), "{rel}");
        let spread = common::Spread { q: 0.3, qd: 1.0, force: 0.0, sigma_d: 2.0 };
        let sdds = [-4.0, 0.0, 1.3, 6.0];
        common::assert_affine_matches_torque(rel, &mut imp, &q0, t.path.range(), &spread, (3, 40), &sdds);
    }
}

#[test]
fn perfect_model_joint_error_follows_the_critically_damped_law() {
    // The vertical arm without friction, the plant its model: per joint e = q_r(σ) − q obeys
    // ë + k_v ė + k_p e = 0 (critically damped: e(t) = (e0 + (ė0 + ω e0) t) e^{−ωt}), while the
    // reference moves along the spline at constant σ̇.
    let t = task("models/tasks/spline_vertical_2link.toml");
    let (imp, q0) = impedance_for(&t).unwrap();
    let (kp, _) = imp.joint_gains().unwrap();
    let w: Vec<f64> = kp.iter().map(|k| k.sqrt()).collect();
    let q_start = [q0[0] + 0.02, q0[1] - 0.03];
    let mut plant =
        SimPlant::new((*t.model).clone(), Environment::default(), SensorSettings::default(), &q_start, 1e-4);
    let (s0, sf) = t.path.range();
    let law = pathvel::setup::robot_law(&t, &imp);
    let mut robot = RobotSide::new(law, imp.path_reference().clone(), s0, sf, &[1e9, 1e9]);
    let sd = 0.4;
    robot.sigma_d = sd;
    let settings = LoopSettings { period: 1e-3, max_time: 1.0, settle_time: 0.0 };
    let log = closed_loop::run(&mut Coast, &mut plant, &mut robot, &settings, &mut SimulatedClock, None);
    assert!(log.cycles() > 900);
    let mut jp = JointPoint::zeros(2);
    t.path.eval(s0, &mut jp);
    let e0: Vec<f64> = (0..2).map(|j| jp.q[j] - q_start[j]).collect();
    let ed0: Vec<f64> = (0..2).map(|j| jp.dq[j] * sd).collect();
    for j in 0..2 {
        let (e0, ed0) = (e0[j], ed0[j]);
        let (mut worst, mut peak) = (0.0f64, 0.0f64);
        for k in 0..log.cycles() {
            let tk = log.t[k];
            let sigma = s0 + sd * tk;
            if sigma > sf {
                break;
            }
            t.path.eval(sigma, &mut jp);
            let e = jp.q[j] - log.q[2 * k + j];
            let exact = (e0 + (ed0 + w[j] * e0) * tk) * (-w[j] * tk).exp();
            worst = worst.max((e - exact).abs());
            peak = peak.max(exact.abs());
        }
        assert!(peak > 0.01, "joint {j}: a visible transient");
        // RK4 at 0.1 ms with the torque held over 1 ms: the law is discrete, the ODE continuous.
        assert!(worst < 0.02 * peak, "joint {j}: {worst:.3e} off the analytic error (peak {peak:.3e})");
    }
}

#[test]
fn spline_tasks_run_closed_loop_with_every_controller() {
    for rel in TASKS {
        let nominal = run(rel, ControllerKind::Nominal, None);
        assert!(nominal.finished && nominal.max_torque_violation_nm > 0.1, "{rel}: at its limits: {nominal:?}");
        let pvc = run(rel, ControllerKind::Pvc, None);
        assert!(pvc.finished && pvc.max_torque_violation_admissible_nm <= 1e-3, "{rel}: {pvc:?}");
        assert!(pvc.max_torque_violation_nm < nominal.max_torque_violation_nm, "{rel}: PVC limits");
        for kind in [ControllerKind::Mpc, ControllerKind::Robust] {
            let s = run(rel, kind, None);
            assert!(s.finished && s.fallback_cycles == 0, "{rel} {kind}: {s:?}");
            assert!(s.max_torque_violation_nm <= 1e-3, "{rel} {kind}: {s:?}");
            let gap = s.optimality_gap.unwrap();
            assert!((-0.01..=0.02).contains(&gap), "{rel} {kind}: gap {gap}");
            // The tool stays near the tool point of the joint path.
            assert!(s.max_path_error_mm < 5.0, "{rel} {kind}: {s:?}");
        }
    }
}

#[test]
fn spline_runs_survive_a_perturbation() {
    for rel in TASKS {
        let d: Vec<f64> = (1..=5).map(|seed| run(rel, ControllerKind::Mpc, Some(seed)).duration_s).collect();
        let spread = d.iter().fold(f64::MIN, |a, b| a.max(*b)) - d.iter().fold(f64::MAX, |a, b| a.min(*b));
        assert!(spread <= 0.005 * d[0], "{rel}: durations {d:?}");
    }
}

#[test]
fn a_joint_space_task_with_contact_or_bad_gains_is_refused_by_name() {
    let text = std::fs::read_to_string(root().join("models/tasks/spline_vertical_2link.toml")).unwrap();
    let base = root().join("models/tasks");
    let load = |t: &str| Task::from_toml(t, "spline (edited)", &base).unwrap();
    let walls = format!(
        "{text}\n[environment]\nwalls = [{{ point = [0.0, 0.0, -2.0], normal = [0.0, 0.0, 1.0], stiffness = 100.0 }}]\n"
    );
    let err = impedance_for(&load(&walls)).err().unwrap();
    assert!(err.contains("contact surfaces"), "{err}");
    let gains = format!("{text}\n[joint_impedance]\nstiffness = [400.0]\n");
    let err = impedance_for(&load(&gains)).err().unwrap();
    assert!(err.contains("joint_impedance.stiffness"), "{err}");
    // Values out of range are refused when the task loads.
    let gains = format!("{text}\n[joint_impedance]\nstiffness = [400.0, 400.0]\ndamping = [-1.0, 1.0]\n");
    let err = Task::from_toml(&gains, "spline (edited)", &base).err().unwrap().to_string();
    assert!(err.contains("joint_impedance.damping"), "{err}");
}

/// The MPC's joint-space law (the impedance's joint mode) against the robot side's own
/// computed-torque law (`JointTracking`, a separate implementation): the same `β1`, `β2` at random
/// states; and its closed loop on the model with a measured force but no contact equals forward
/// dynamics of its torque — the law compensates no force, so none may be taken out.
#[test]
fn joint_mode_equals_the_robot_sides_law_and_its_closed_loop_is_the_models() {
    for rel in TASKS {
        let t = task(rel);
        let (mut imp, q0) = impedance_for(&t).unwrap();
        let mut law = pathvel::setup::robot_law(&t, &imp);
        let n = q0.len();
        let (s0, sf) = t.path.range();
        let mut rng = Rng(17);
        let mut ws = pathvel::dynamics::Workspace::new(&t.model);
        let (mut qdd, mut tau) = (vec![0.0; n], vec![0.0; n]);
        for _ in 0..30 {
            let q: Vec<f64> = q0.iter().map(|x| x + rng.uniform(-0.3, 0.3)).collect();
            let qd = rng.vec(n, -1.0, 1.0);
            let force = Vector3::new(rng.uniform(-8.0, 8.0), rng.uniform(-8.0, 8.0), rng.uniform(-8.0, 8.0));
            let m = Measured { sigma: rng.uniform(s0, sf), sigma_d: rng.uniform(0.0, 2.0), q: &q, qd: &qd, force };
            imp.affine(m.sigma, m.sigma_d, m.q, m.qd, &m.force);
            law.evaluate(&m);
            for i in 0..n {
                let scale = imp.beta2[i].abs().max(1.0);
                assert!((imp.beta1[i] - law.beta1()[i]).abs() < 1e-9 * scale, "{rel}: β1_{i}");
                assert!((imp.beta2[i] - law.beta2()[i]).abs() < 1e-9 * scale, "{rel}: β2_{i}");
            }
            let u = rng.uniform(-3.0, 3.0);
            imp.closed_loop_acceleration(u, &force, &Vector3::zeros(), &mut qdd);
            imp.torque_from_affine(u, &mut tau);
            // The model's friction is part of the law's torque: the model robot feels it too.
            let mut fric = vec![0.0; n];
            pathvel::dynamics::friction(&t.model, &qd, &mut fric);
            let net: Vec<f64> = tau.iter().zip(&fric).map(|(a, b)| a - b).collect();
            let fd = pathvel::dynamics::forward_dynamics(&t.model, &mut ws, &q, &qd, &net, None);
            for i in 0..n {
                assert!((qdd[i] - fd[i]).abs() < 1e-8 * (1.0 + fd[i].abs()), "{rel}: q̈_{i} {} vs {}", qdd[i], fd[i]);
            }
        }
    }
}
