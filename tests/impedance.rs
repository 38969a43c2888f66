//! Cartesian impedance control along a path (FORMULATION §5): the affine form
//! `τ(σ̈) = β1 σ̈ + β2` against the direct RNEA evaluation at random states, and the
//! closed-loop deviation of a perfect model against the analytic solution of the target
//! impedance ODE `M ë + D ė + K e = 0` in the rotating path frame.

mod common;

use common::{root, Coast};
use nalgebra::Vector3;
use pathvel::control::Measured;
use pathvel::environment::Environment;
use pathvel::setup::impedance_for;
use pathvel::sim::closed_loop::{self, LoopSettings, RobotSide, SimulatedClock};
use pathvel::sim::{SensorSettings, SimPlant};
use pathvel::task::Task;

fn task(rel: &str) -> Task {
    Task::from_file(root().join(rel)).expect("task loads")
}

#[test]
fn affine_form_matches_direct_inverse_dynamics() {
    for rel in ["models/tasks/wall_2link.toml", "tests/data/tasks/arc_2link.toml", "models/tasks/polyline_panda.toml"] {
        let t = task(rel);
        let (mut imp, q0) = impedance_for(&t).unwrap();
        let spread = common::Spread { q: 0.2, qd: 1.0, force: 2.0, sigma_d: 1.0 };
        let sdds = [-3.0, 0.0, 0.7, 5.0];
        common::assert_affine_matches_torque(rel, &mut imp, &q0, t.path.range(), &spread, (11, 50), &sdds);
    }
}

#[test]
fn perfect_model_deviation_follows_the_target_impedance() {
    // Perfect model, no contact, no saturation: e_D obeys M ë + D ė + K e = 0 per axis
    // (critically damped: e(t) = (e0 + (ė0 + ω e0) t) e^{−ωt}, ω = √(K/M)), also while the
    // frame rotates along the arc.
    let t = task("tests/data/tasks/arc_2link.toml");
    let (imp, q0) = impedance_for(&t).unwrap();
    let q_start = [q0[0] + 0.01, q0[1] - 0.015];
    let mut plant =
        SimPlant::new((*t.model).clone(), Environment::default(), SensorSettings::default(), &q_start, 1e-4);
    let mut robot = RobotSide::impedance(imp.clone(), 0.0, t.path.range().1, &[1e9, 1e9]);
    robot.sigma_d = 0.2;
    let settings = LoopSettings { period: 1e-3, max_time: 1.0, settle_time: 0.0 };
    let log = closed_loop::run(&mut Coast, &mut plant, &mut robot, &settings, &mut SimulatedClock, None);
    assert!(log.cycles() > 900);
    let mut imp = imp;
    let s = imp.settings().clone();
    let dt = 1e-3;
    // Initial deviation and rate from the first two samples' analytic neighbourhood: use the
    // logged deviation at k = 0 and its rate from the impedance law's own measurement.
    let e0 = [log.error[0], log.error[1]];
    // ė_D(0): the plant starts at rest, the reference moves at 0.2 m/s along the tangent.
    let m0 = Measured { sigma: 0.0, sigma_d: 0.2, q: &q_start, qd: &[0.0, 0.0], force: Vector3::zeros() };
    imp.affine(m0.sigma, m0.sigma_d, m0.q, m0.qd, &m0.force);
    let ed0 = [imp.deviation.ed[0], imp.deviation.ed[1]];
    for axis in 0..2 {
        let w = (s.stiffness[axis] / s.mass[axis]).sqrt();
        let mut worst: f64 = 0.0;
        let mut peak: f64 = 0.0;
        for k in 0..log.cycles() {
            let tk = k as f64 * dt;
            let exact = (e0[axis] + (ed0[axis] + w * e0[axis]) * tk) * (-w * tk).exp();
            worst = worst.max((log.error[3 * k + axis] - exact).abs());
            peak = peak.max(exact.abs());
        }
        assert!(peak > 1e-3, "axis {axis}: a visible transient ({peak:.2e} m)");
        assert!(worst < 0.02 * peak, "axis {axis}: deviation from the ODE {worst:.3e} m vs peak {peak:.3e} m");
    }
}

/// The joint-limit guard of a redundant arm: a Panda holding the path start with its
/// redundancy moved along the self-motion (the pose held) until a joint is within 25 % of its
/// range from a limit. Null-space damping alone leaves it there; the guard with a 30 % band
/// pushes it out to the band's edge, the tool held all along.
#[test]
fn joint_limit_guard_moves_a_redundant_arm_out_of_the_band() {
    let t = task("models/tasks/polyline_xyz_panda.toml");
    let (curve, normal) = (t.curve.clone().unwrap(), t.frame_normal.unwrap());
    let q0 = pathvel::setup::start_joints(&t);
    let model = t.model.clone();
    let n = q0.len();
    // Walk the self-motion manifold (the pose held by inverse kinematics with joint 3 locked,
    // the lock moved in small steps) until a joint is within 2 % of its range from a limit.
    let pose = pathvel::dynamics::tool_pose(&model, &mut pathvel::dynamics::Workspace::new(&model), &q0);
    let rot = pose.rotation.to_rotation_matrix().into_inner();
    let ik =
        pathvel::path::IkSolver::new(model.clone(), pathvel::path::TaskSpace::Pose { rotation: rot }, &[2]).unwrap();
    let near = |q: &[f64]| {
        (0..n)
            .map(|i| {
                let l = &model.joints[i].limits;
                ((q[i] - l.lower).min(l.upper - q[i]) / (l.upper - l.lower), i)
            })
            .fold((f64::MAX, 0), |m, x| if x.0 < m.0 { x } else { m })
    };
    // As far along the self-motion as the inverse kinematics follows it, in either direction,
    // stopping 2 % of a range from a limit: the configuration nearest a limit.
    let walk = |dir: f64| -> Vec<f64> {
        let mut q = q0.clone();
        let mut lock = q0[2];
        let mut ws = pathvel::dynamics::Workspace::new(&model);
        while near(&q).0 > 0.02 && (lock - q0[2]).abs() < 3.0 {
            lock += 0.002 * dir;
            let mut next = q.clone();
            if ik.solve(&mut ws, &pose.translation.vector, &q, &[lock], &mut next).is_err() {
                break;
            }
            q = next;
        }
        q
    };
    let (a, b) = (walk(1.0), walk(-1.0));
    let q_start = if near(&a).0 < near(&b).0 { a } else { b };
    assert!(near(&q_start).0 < 0.25, "the self-motion brings a joint into a 30 % band: {:?}", near(&q_start));
    let j = near(&q_start).1;
    let lim = &model.joints[j].limits;
    let range = lim.upper - lim.lower;
    let run = |margin: f64| {
        let mut s = pathvel::setup::impedance_settings(&t);
        s.joint_limit_margin = margin;
        let imp = pathvel::impedance::Impedance::new(model.clone(), curve.clone(), normal, s, &q0).unwrap();
        let mut plant =
            SimPlant::new((*model).clone(), Environment::default(), SensorSettings::default(), &q_start, 2.5e-4);
        let tau: Vec<f64> = model.joints.iter().map(|j| j.limits.effort).collect();
        let mut robot = RobotSide::impedance(imp, 0.0, t.path.range().1, &tau);
        let settings = LoopSettings { period: 1e-3, max_time: 1.5, settle_time: 0.0 };
        let log = closed_loop::run(&mut Coast, &mut plant, &mut robot, &settings, &mut SimulatedClock, None);
        let last = log.cycles() - 1;
        let qj = log.q[n * last + j];
        let dist = (qj - lim.lower).min(lim.upper - qj) / range;
        let tool_err = (0..log.cycles()).map(|k| (log.error[3 * k]).hypot(log.error[3 * k + 1])).fold(0.0, f64::max);
        (dist, tool_err)
    };
    let start = near(&q_start).0;
    let (without, _) = run(0.0);
    let (with, tool_err) = run(0.3);
    assert!(
        (without - start).abs() < 0.01,
        "damping alone leaves joint {j} at {without:.3} of its range (from {start:.3})"
    );
    assert!(with > 0.295, "the guard moves joint {j} out to the band's edge: {with:.3} of its range");
    assert!(tool_err < 5e-3, "the tool is held meanwhile: {tool_err:.2e} m");
}
