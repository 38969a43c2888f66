//! The embedded simulator's physics: energy conservation of the unforced frictionless robot,
//! the unilateral spring–damper contact at the tool, seeded encoders and noise.

mod common;

use common::{model, Rng};
use nalgebra::{DVector, Vector3};
use pathvel::dynamics::{self, Workspace};
use pathvel::environment::{Environment, Wall};
use pathvel::model::Friction;
use pathvel::sim::{Plant, SensorSettings, Sensors, SimPlant};

#[test]
fn unforced_frictionless_simulation_conserves_energy() {
    for name in ["two_link_vertical", "ur5"] {
        let m = model(name);
        let n = m.n_dof();
        let m = m.with_friction(&vec![Friction::default(); n]);
        let q0: Vec<f64> = (0..n).map(|i| 0.4 - 0.25 * i as f64).collect();
        let qd0: Vec<f64> = (0..n).map(|i| 1.0 - 0.3 * i as f64).collect();
        let mut p = SimPlant::new(m, Environment::default(), SensorSettings::default(), &q0, 2.5e-4);
        p.set_state(&q0, &qd0);
        let e0 = p.truth().unwrap().energy;
        let mut ws = Workspace::new(p.model());
        let scale = dynamics::kinetic_energy(p.model(), &mut ws, &q0, &qd0)
            + dynamics::potential_energy(p.model(), &mut ws, &q0).abs();
        let tau = vec![0.0; n];
        let mut worst: f64 = 0.0;
        for _ in 0..1000 {
            p.advance(&tau, 0.01);
            worst = worst.max((p.truth().unwrap().energy - e0).abs());
        }
        assert!((p.time() - 10.0).abs() < 1e-9);
        assert!(worst / scale < 1e-6, "{name}: energy drift {:.3e} relative over 10 s", worst / scale);
        // The motion is not trivial: the arm swings.
        let (q, _) = p.state();
        assert!(q.iter().zip(&q0).any(|(a, b)| (a - b).abs() > 0.1), "{name}: the arm did not move");
    }
}

#[test]
fn contact_force_is_unilateral_spring_damper() {
    let wall = Wall { point: Vector3::new(1.0, 0.0, 0.0), normal: -Vector3::x(), stiffness: 5.0, damping: 1.0 };
    let mut rng = Rng(3);
    for _ in 0..200 {
        let x = Vector3::new(rng.uniform(0.9, 1.1), rng.uniform(-1.0, 1.0), 0.0);
        let xd = Vector3::new(rng.uniform(-0.5, 0.5), rng.uniform(-1.0, 1.0), 0.0);
        let f = wall.force(&x, &xd);
        let p = x.x - 1.0;
        let pd = xd.x;
        let expect = if p > 0.0 { (5.0 * p + 1.0 * pd).max(0.0) } else { 0.0 };
        assert!((f.x + expect).abs() < 1e-14 && f.y == 0.0 && f.z == 0.0, "x {x:?} xd {xd:?}: {f:?}");
        assert!(f.x <= 0.0, "the wall never pulls");
    }
}

#[test]
fn plant_applies_the_wall_force_at_the_tool_and_filters_the_sensor() {
    let m = model("two_link_planar");
    // Tool at (1.2, 0): q2 from the law of cosines, q1 aligning the tool with x.
    let c2 = (1.2f64 * 1.2 - 2.0) / 2.0;
    let q2 = -c2.acos();
    let q1 = -(q2.sin()).atan2(1.0 + q2.cos());
    let q = [q1, q2];
    let mut ws = Workspace::new(&m);
    let x = dynamics::tool_position(&m, &mut ws, &q);
    assert!((x - Vector3::new(1.2, 0.0, 0.0)).norm() < 1e-12);
    let wall = Wall { point: Vector3::new(1.15, 0.0, 0.0), normal: -Vector3::x(), stiffness: 5.0, damping: 1.0 };
    let sensors = SensorSettings { force_filter_s: 0.01, ..Default::default() };
    let mut p = SimPlant::new(m.clone(), Environment::walls(&[wall]), sensors, &q, 2.5e-4);
    let f0 = p.contact_force();
    assert!((f0.x + 5.0 * 0.05).abs() < 1e-12, "K_w p at rest: {f0:?}");
    // Held in place by the torque that balances the contact force, the force stays and the
    // sensor (starting at the true value) stays on it.
    let jac = dynamics::jacobian(&m, &mut ws, &q).clone();
    let tau: Vec<f64> = (0..2).map(|i| -(jac[(0, i)] * f0.x + jac[(1, i)] * f0.y)).collect();
    p.advance(&tau, 0.01);
    let mut s = Sensors::zeros(2);
    p.measure(&mut s);
    assert!((s.force - f0).norm() < 1e-9, "{:?} vs {f0:?}", s.force);
    let (qn, qdn) = p.state();
    assert!((qn - DVector::from_column_slice(&q)).norm() < 1e-9 && qdn.norm() < 1e-9, "balanced: no motion");
    // Outside the wall there is no force.
    let mut p = SimPlant::new(m, Environment::walls(&[wall]), sensors, &[q1 + 0.3, q2 - 0.6], 2.5e-4);
    assert_eq!(p.contact_force(), Vector3::zeros(), "outside the wall");
}

#[test]
fn encoder_quantisation_and_noise_are_seeded() {
    let m = model("two_link_planar");
    let sensors = SensorSettings { encoder_resolution: 1e-3, force_noise_n: 0.1, seed: 7, ..Default::default() };
    let wall = Wall { point: Vector3::new(1.15, 0.0, 0.0), normal: -Vector3::x(), stiffness: 5.0, damping: 1.0 };
    let run = || {
        let mut p = SimPlant::new(m.clone(), Environment::walls(&[wall]), sensors, &[0.5234, -1.1111], 2.5e-4);
        let mut s = Sensors::zeros(2);
        let mut out = Vec::new();
        for _ in 0..5 {
            p.measure(&mut s);
            out.push((s.q.clone(), s.force));
            p.advance(&[0.5, -0.2], 1e-3);
        }
        out
    };
    let (a, b) = (run(), run());
    assert_eq!(a, b, "same seed, same readings");
    for (q, _) in &a {
        for v in q.iter() {
            assert!(((v / 1e-3) - (v / 1e-3).round()).abs() < 1e-9, "quantised: {v}");
        }
    }
    assert!(a.iter().any(|(_, f)| f.z != 0.0), "noise on every axis");
}

/// The whole deviation `|x − x_ref|` and its path-frame components: the components are the
/// coordinates of the same vector in an orthonormal frame, so the largest whole deviation lies
/// between the largest component and the root of the components' squares; a curve in a plane
/// has no binormal deviation.
#[test]
fn path_error_keys_are_the_frame_components_of_one_deviation() {
    use pathvel::setup::Scenario;
    use pathvel::task::{ControllerKind, Task};
    for (rel, planar) in [
        ("models/tasks/wall_2link.toml", true),
        ("models/tasks/polyline_xyz_ur5.toml", false),
        ("models/tasks/polyline_xyz_panda.toml", false),
    ] {
        let task = Task::from_file(common::root().join(rel)).unwrap();
        let mut sc = Scenario::new(task, ControllerKind::Pvc, None).unwrap();
        let log = sc.run(None);
        let s = sc.summarize(&log);
        let (et, en, eb, ep) =
            (s.max_tangential_error_mm, s.max_normal_error_mm, s.max_binormal_error_mm, s.max_path_error_mm);
        assert!(ep >= et.max(en).max(eb) - 1e-9, "{rel}: {ep} below a component ({et}, {en}, {eb})");
        assert!(ep <= (et * et + en * en + eb * eb).sqrt() + 1e-9, "{rel}: {ep} beyond the components");
        if planar {
            assert!(eb < 1e-9, "{rel}: binormal deviation {eb} mm on a planar task");
        } else {
            assert!(eb > 1e-3, "{rel}: a 3D path is followed with some binormal deviation ({eb} mm)");
        }
    }
}

/// `max_orientation_error_deg`: recomputed from the logged joints by forward kinematics, the
/// angle between the tool axis and the axis at the start (the orientation the law holds); null
/// where the law holds none (planar tasks).
#[test]
fn orientation_error_is_the_tool_axis_angle_from_the_joints() {
    use pathvel::setup::{impedance_for, Scenario};
    use pathvel::task::{ControllerKind, Task};
    for rel in ["models/tasks/line_ur5.toml", "models/tasks/arc_panda.toml", "models/tasks/wall_2link.toml"] {
        let task = Task::from_file(common::root().join(rel)).unwrap();
        let (_, q0) = impedance_for(&task).unwrap();
        let model = task.model.clone();
        let mut sc = Scenario::new(task, ControllerKind::Mpc, None).unwrap();
        let log = sc.run(None);
        let s = sc.summarize(&log);
        let mut ws = Workspace::new(&model);
        let held = dynamics::tool_pose(&model, &mut ws, &q0).rotation * Vector3::z();
        let worst = (0..log.cycles())
            .map(|k| {
                let axis = dynamics::tool_pose(&model, &mut ws, log.row(&log.q, k)).rotation * Vector3::z();
                axis.dot(&held).clamp(-1.0, 1.0).acos().to_degrees()
            })
            .fold(0.0, f64::max);
        match s.max_orientation_error_deg {
            Some(e) => {
                assert!(model.n_dof() >= 6, "{rel}: only arms that hold the orientation report one");
                assert!((e - worst).abs() < 1e-6 && e < 5.0, "{rel}: {e}° vs {worst}° from the joints");
            }
            None => assert!(model.n_dof() < 6, "{rel}: a six-joint 3D task holds its orientation"),
        }
    }
}
