//! Curves on curved surfaces (seed 000's generalisation to 3D): the path frame on a sphere and a
//! cylinder (orthonormal, the surface's normal, exact derivatives), the IK path holding the tool
//! axis along the inward normal (against the analytic normal), the impedance law's affine form
//! with an orientation that turns with the frame (against direct inverse dynamics), the contact
//! surfaces' forces, and the shipped surface tasks in closed loop against their goals (the task's
//! analytic steady normal force, the torque limits, the normal), over perturbed runs.

mod common;

use common::{root, run, task};
use nalgebra::{Matrix3, Vector3};
use pathvel::dynamics::{self, Workspace};
use pathvel::environment::{Shape, Surface};
use pathvel::path::{Curve, FrameNormal, JointPoint, PathFrame, Piecewise};
use pathvel::setup::{environment, impedance_for};
use pathvel::sim::summary::SimSummary;
use pathvel::task::{ControllerKind, Task};

const TASKS: [&str; 2] = ["models/tasks/surface_panda.toml", "models/tasks/surface_ur5.toml"];

/// A circle of latitude on a sphere and a circle round a cylinder's axis, with their frames.
fn curved_cases() -> Vec<(&'static str, Curve, FrameNormal)> {
    let (c, r) = (Vector3::new(0.5, 0.0, 0.05), 0.2);
    let lat = 0.6f64;
    let ring = c + Vector3::z() * r * lat.cos();
    let start = ring - Vector3::x() * r * lat.sin();
    let sphere = Piecewise::arc(ring, start, Vector3::new(0.0, 0.0, 1.0), 2.0).unwrap();
    let (a, w, rc) = (Vector3::new(0.35, 0.0, 0.1), Vector3::new(0.0, 0.6, 0.8), 0.15);
    let u = Vector3::x();
    let cyl = Piecewise::arc(a + w * 0.1, a + w * 0.1 + u * rc, w, 1.5).unwrap();
    vec![
        ("sphere", Curve::Piecewise(sphere), FrameNormal::Sphere { center: c, radius: r }),
        ("cylinder", Curve::Piecewise(cyl), FrameNormal::Cylinder { point: a, axis: w, radius: rc }),
    ]
}

#[test]
fn frame_on_a_sphere_and_a_cylinder_is_the_surface_normal_with_exact_derivatives() {
    for (name, c, normal) in curved_cases() {
        let h = 1e-5;
        for k in 1..30 {
            let s = c.length() * (k as f64 + 0.37) / 30.0;
            let at = |s: f64| PathFrame::at(&c.eval(s), normal);
            let (f, fp, fm) = (at(s), at(s + h), at(s - h));
            assert!((f.r.transpose() * f.r - Matrix3::identity()).norm() < 1e-9, "{name}: R orthonormal");
            assert!((f.r.determinant() - 1.0).abs() < 1e-9, "{name}: right-handed");
            // The normal column is the surface's outward normal at the point (analytic).
            let p = c.eval(s).p;
            let n = match normal {
                FrameNormal::Sphere { center, .. } => (p - center).normalize(),
                FrameNormal::Cylinder { point, axis, .. } => {
                    let r = p - point;
                    (r - axis * axis.dot(&r)).normalize()
                }
                _ => unreachable!(),
            };
            assert!((f.r.column(1) - n).norm() < 1e-12, "{name}: normal");
            assert!(((fp.r - fm.r) / (2.0 * h) - f.dr).norm() < 1e-6 * (1.0 + f.dr.norm()), "{name}: R'");
            assert!(((fp.dr - fm.dr) / (2.0 * h) - f.ddr).norm() < 1e-4 * (1.0 + f.ddr.norm()), "{name}: R''");
            // The turning rate: R' = [w]× R, and w' its derivative.
            let (w, w1) = f.turn_rate();
            assert!((w.cross_matrix() * f.r - f.dr).norm() < 1e-12, "{name}: w");
            let wd = (fp.turn_rate().0 - fm.turn_rate().0) / (2.0 * h);
            assert!((wd - w1).norm() < 1e-5 * (1.0 + w1.norm()), "{name}: w' {wd} vs {w1}");
        }
    }
}

#[test]
fn the_joint_path_holds_the_tool_axis_along_the_inward_normal() {
    for rel in TASKS.into_iter().chain(["tests/data/tasks/helix_ur5.toml"]) {
        let t = task(rel);
        let m = t.model.clone();
        let mut ws = Workspace::new(&m);
        let mut p = JointPoint::zeros(m.n_dof());
        let (_, sf) = t.path.range();
        let normal = t.frame_normal.expect("a surface frame");
        let curve = t.curve.clone().expect("a Cartesian curve");
        let h = 1e-6;
        for k in 0..=40 {
            let s = sf * k as f64 / 40.0;
            t.path.eval(s, &mut p);
            let pose = dynamics::tool_pose(&m, &mut ws, p.q.as_slice());
            let pt = curve.eval(s);
            assert!((pose.translation.vector - pt.p).norm() < 1e-9, "{rel}: position at {s}");
            let n = PathFrame::at(&pt, normal).r.column(1).into_owned();
            let axis = pose.rotation * Vector3::z();
            assert!((axis + n).norm() < 1e-8, "{rel}: tool axis {axis} vs −n {n} at s = {s}");
            // q'(s): the tool moves along the curve and turns with the frame.
            if k < 40 {
                let mut p1 = JointPoint::zeros(m.n_dof());
                t.path.eval(s + h, &mut p1);
                let fd: Vec<f64> = (0..m.n_dof()).map(|i| (p1.q[i] - p.q[i]) / h).collect();
                for i in 0..m.n_dof() {
                    assert!((fd[i] - p.dq[i]).abs() < 1e-4 * (1.0 + p.dq[i].abs()), "{rel}: q'_{i} at {s}");
                }
            }
        }
    }
}

#[test]
fn affine_form_with_a_turning_orientation_matches_direct_inverse_dynamics() {
    for rel in TASKS {
        let t = task(rel);
        let (mut imp, q0) = impedance_for(&t).unwrap();
        assert!(imp.path_reference().held().is_some_and(|h| h.follows_frame), "{rel}: the orientation turns");
        let (n, len) = (q0.len(), t.path.range().1);
        let spread = common::Spread { q: 0.1, qd: 0.5, force: 5.0, sigma_d: 1.0 };
        let sdds = [-3.0, 0.0, 0.7, 5.0];
        common::assert_affine_matches_torque(rel, &mut imp, &q0, t.path.range(), &spread, (5, 40), &sdds);
        // On the path, at the planned joints and speed, the law asks for the frame's turn: its
        // rotational feed-forward equals the tool's angular velocity along the path.
        let o = imp.path_reference().orientation_at(0.3 * len).unwrap();
        let mut p = JointPoint::zeros(n);
        t.path.eval(0.3 * len, &mut p);
        let mut ws = Workspace::new(&t.model);
        let jac = dynamics::jacobian(&t.model, &mut ws, p.q.as_slice());
        let omega: Vector3<f64> =
            (0..n).fold(Vector3::zeros(), |acc, i| acc + Vector3::new(jac[(3, i)], jac[(4, i)], jac[(5, i)]) * p.dq[i]);
        assert!((omega - o.w).norm() < 1e-8, "{rel}: ω/σ̇ {omega} vs w {}", o.w);
    }
}

#[test]
fn task_surfaces_are_the_environment_the_simulator_feels() {
    let t = task("models/tasks/surface_panda.toml");
    let (env, _) = environment(&t);
    let Surface { shape: Shape::Sphere { center, radius }, stiffness, friction, .. } = env.surfaces[0] else {
        panic!("a sphere")
    };
    assert_eq!((center, radius, stiffness, friction), (Vector3::new(0.5, 0.0, 0.05), 0.2, 3000.0, 0.15));
    // 2 mm inside, sliding at 0.2 m/s along the surface: K p n − μ K p v̂ (regularised).
    let n = Vector3::new(0.6, 0.0, 0.8);
    let x = center + n * (radius - 0.002);
    let v = Vector3::new(0.0, 0.2, 0.0);
    let f = env.force(&x, &v);
    assert!((f.dot(&n) - 6.0).abs() < 1e-9, "{f}");
    assert!((f.y + 0.15 * 6.0 * 0.2 / (0.04f64 + 1e-6).sqrt()).abs() < 1e-9, "{f}");
}

/// The goals of a surface task (issue: surfaces in 3D): finished; the steady normal force within
/// ±5 % of the task's analytic target (std ≤ 5 %); tangential error ≤ 1 mm; the tool axis within
/// 1° of the normal; torques within 1e-3 N m of the limits (PVC: outside inadmissible cycles).
fn assert_surface_goals(rel: &str, s: &SimSummary) {
    let target = s.contact_force_target_n.expect("a target force");
    assert!((target - 5.0).abs() < 1e-6, "{rel}: the task is designed for 5 N, the law gives {target}");
    assert!(s.finished, "{rel}: {s:?}");
    let (mean, std) = (s.contact_normal_force_mean_n.unwrap(), s.contact_normal_force_std_n.unwrap());
    assert!((mean / target - 1.0).abs() <= 0.05, "{rel} {}: normal force {mean} vs {target}", s.controller);
    assert!(std <= 0.05 * target, "{rel} {}: normal force std {std}", s.controller);
    assert!(s.steady_contact_cycles + 5 >= s.cycles, "{rel}: in contact all along ({s:?})");
    assert!(s.max_tangential_error_mm <= 1.0, "{rel} {}: e_t {}", s.controller, s.max_tangential_error_mm);
    let ori = s.max_orientation_error_deg.expect("orientation held");
    assert!(ori <= 1.0, "{rel} {}: orientation error {ori}°", s.controller);
    assert!(s.max_torque_violation_admissible_nm <= 1e-3, "{rel} {}: {s:?}", s.controller);
}

#[test]
fn surface_tasks_meet_their_goals_with_pvc_and_mpc_and_nominal_violates() {
    for rel in TASKS {
        let nominal = run(rel, ControllerKind::Nominal, None);
        assert!(nominal.max_torque_violation_nm > 0.5, "{rel}: the task is at its limits: {nominal:?}");
        let pvc = run(rel, ControllerKind::Pvc, None);
        assert_surface_goals(rel, &pvc);
        assert!(pvc.limited_cycles > 0, "{rel}: PVC limits");
        let mpc = run(rel, ControllerKind::Mpc, None);
        assert_surface_goals(rel, &mpc);
        assert!(mpc.max_torque_violation_nm <= 1e-3 && mpc.fallback_cycles == 0, "{rel}: {mpc:?}");
        let gap = mpc.optimality_gap.unwrap();
        assert!((-0.002..=0.02).contains(&gap), "{rel}: MPC gap {gap}");
    }
}

/// Five runs from initial joints perturbed by 1e-9 rad meet the goals with the MPC, and their
/// durations and forces agree (spread ≤ 0.5 % and 0.5 % of the target).
#[test]
fn surface_runs_survive_a_perturbation() {
    for rel in TASKS {
        let runs: Vec<SimSummary> = (1..=5).map(|seed| run(rel, ControllerKind::Mpc, Some(seed))).collect();
        for s in &runs {
            assert_surface_goals(rel, s);
        }
        let spread = |f: &dyn Fn(&SimSummary) -> f64| {
            let v: Vec<f64> = runs.iter().map(f).collect();
            v.iter().fold(f64::MIN, |a, b| a.max(*b)) - v.iter().fold(f64::MAX, |a, b| a.min(*b))
        };
        let d = spread(&|s| s.duration_s);
        assert!(d <= 0.005 * runs[0].duration_s, "{rel}: duration spread {d}");
        let f = spread(&|s| s.contact_normal_force_mean_n.unwrap());
        assert!(f <= 0.025, "{rel}: force spread {f}");
    }
}

#[test]
fn a_curve_off_its_surface_and_bad_surfaces_are_refused_by_name() {
    let text = std::fs::read_to_string(root().join("models/tasks/surface_ur5.toml")).unwrap();
    let base = root().join("models/tasks");
    let load = |t: &str| Task::from_toml(t, "surface_ur5 (edited)", &base);
    let cases = [
        ("radius = 0.15 }\n\n[planner]", "radius = 0.16 }\n\n[planner]", "path.surface"),
        ("radius = 0.15, stiffness", "radius = -0.15, stiffness", "environment.cylinders[0].radius"),
        ("friction = 0.15 }", "friction = nan }", "environment.cylinders[0].friction"),
        ("axis = [0.0, 1.0, 0.0], radius = 0.15 }\n", "axis = [0.0, 0.0, 0.0], radius = 0.15 }\n", "path.surface"),
        ("kind = \"cylinder\"", "kind = \"torus\"", "torus"),
    ];
    for (from, to, field) in cases {
        assert!(text.contains(from), "case {from:?} applies");
        let bad = text.replacen(from, to, 1);
        let err = load(&bad).err().unwrap_or_else(|| panic!("{to:?} accepted")).to_string();
        assert!(err.contains(field), "{to:?}: {err}");
    }
    assert!(load(&text).is_ok());
}

/// A helix (a spiral on a cylinder): unit speed, on its cylinder, its length and rise; its
/// rotation-minimising frame (without a surface) orthonormal with exact derivatives and no twist
/// about the tangent; on the cylinder the surface frame's normal is the radial direction.
#[test]
fn helix_lies_on_its_cylinder_with_exact_frames() {
    use pathvel::path::Transported;
    let (a, w, r, pitch, sweep) = (Vector3::new(0.35, 0.0, 0.1), Vector3::y(), 0.15, 0.2, 1.5 * std::f64::consts::PI);
    let start = a + Vector3::new(-r, -0.1, 0.0);
    let pw = Piecewise::helix(a, w, start, sweep, pitch).unwrap();
    let c = Curve::Piecewise(pw.clone());
    let turns = sweep / std::f64::consts::TAU;
    let l = r.hypot(pitch / std::f64::consts::TAU);
    assert!((c.length() - l * sweep).abs() < 1e-12, "length");
    let end = c.eval(c.length()).p;
    assert!(((end - start).dot(&w) - pitch * turns).abs() < 1e-12, "rise");
    let cyl = FrameNormal::Cylinder { point: a, axis: w, radius: r };
    let rmf = Transported::new(&pw, &Vector3::z());
    let h = 1e-5;
    for k in 1..40 {
        let s = c.length() * (k as f64 + 0.3) / 40.0;
        let pt = c.eval(s);
        assert!((pt.d1.norm() - 1.0).abs() < 1e-12, "unit tangent");
        let radial = (pt.p - a) - w * w.dot(&(pt.p - a));
        assert!((radial.norm() - r).abs() < 1e-12, "on the cylinder");
        let d = |s: f64| c.eval(s);
        assert!(((d(s + h).d1 - d(s - h).d1) / (2.0 * h) - pt.d2).norm() < 1e-7, "c''");
        assert!(((d(s + h).d2 - d(s - h).d2) / (2.0 * h) - pt.d3).norm() < 1e-6, "c'''");
        for (name, at) in [
            ("transported", Box::new(|s: f64| rmf.at(s)) as Box<dyn Fn(f64) -> PathFrame>),
            ("cylinder", Box::new(|s: f64| PathFrame::at(&c.eval(s), cyl))),
        ] {
            let (f, fp, fm) = (at(s), at(s + h), at(s - h));
            assert!((f.r.transpose() * f.r - Matrix3::identity()).norm() < 1e-9, "{name}: orthonormal");
            assert!((f.r.column(0) - pt.d1).norm() < 1e-9, "{name}: the tangent first");
            assert!(((fp.r - fm.r) / (2.0 * h) - f.dr).norm() < 1e-6 * (1.0 + f.dr.norm()), "{name}: R'");
            assert!(((fp.dr - fm.dr) / (2.0 * h) - f.ddr).norm() < 1e-4 * (1.0 + f.ddr.norm()), "{name}: R''");
            if name == "transported" {
                let (om, _) = f.turn_rate();
                assert!(om.dot(&pt.d1).abs() < 1e-12, "no twist about the tangent: {}", om.dot(&pt.d1));
            } else {
                assert!((f.r.column(1) - radial / r).norm() < 1e-12, "the cylinder's normal");
            }
        }
    }
}

/// A polyline on a sphere: great circles between the (projected) points, small-circle blends at
/// the corners — on the sphere, unit speed, tangent-continuous at every joint, and shorter than the
/// great-circle polyline by less than twice the blend radius per corner.
#[test]
fn sphere_polyline_is_tangent_continuous_on_its_sphere() {
    let (c, r) = (Vector3::new(0.5, 0.0, 0.05), 0.2);
    let dir = |az: f64, pol: f64| Vector3::new(pol.sin() * az.cos(), pol.sin() * az.sin(), pol.cos());
    let dirs = [dir(0.0, 0.52), dir(1.0, 0.6), dir(2.1, 0.45), dir(2.6, 0.9)];
    // The points may lie off the sphere: they are projected radially.
    let pts: Vec<Vector3<f64>> = dirs.iter().enumerate().map(|(i, d)| c + d * (r * (1.0 + 0.1 * i as f64))).collect();
    let geodesic: f64 = dirs.windows(2).map(|w| r * w[0].dot(&w[1]).acos()).sum();
    for blend in [0.03, 1e-5] {
        let pw = Piecewise::sphere_polyline(c, r, &pts, blend).unwrap();
        let curve = Curve::Piecewise(pw);
        let len = curve.length();
        for k in 0..=400 {
            let pt = curve.eval(len * k as f64 / 400.0);
            assert!(((pt.p - c).norm() - r).abs() < 1e-12, "on the sphere");
            assert!((pt.d1.norm() - 1.0).abs() < 1e-12 && pt.d1.dot(&(pt.p - c)).abs() < 1e-12, "tangent to it");
        }
        // Every joint: the segment's end is the next one's start, in position and tangent.
        let Curve::Piecewise(pw) = &curve else { unreachable!() };
        for (i, w) in pw.segments().windows(2).enumerate() {
            let (end, start) = (w[0].eval(w[0].length()), w[1].eval(0.0));
            assert!((end.p - start.p).norm() < 1e-12 && (end.d1 - start.d1).norm() < 1e-9, "joint {i}: {blend}");
        }
        assert!(curve.eval(0.0).p == c + dirs[0] * r && (curve.eval(len).p - (c + dirs[3] * r)).norm() < 1e-12);
        // Each blend cuts its corner by less than 2 × its radius (`r (2 tan(φ/2) − φ)` in a plane).
        assert!(len < geodesic && geodesic - len < 2.0 * blend * 2.0, "{len} vs the great circles' {geodesic}");
    }
    assert!(Piecewise::sphere_polyline(c, r, &[pts[0], c + dirs[0] * 2.0 * r], 0.01).is_err(), "coincident");
    assert!(Piecewise::sphere_polyline(c, r, &pts, 0.5).is_err(), "blend ≥ radius");
}

/// A UR5 wiping a spiral over the pipe (tests/data/tasks/helix_ur5.toml) and a Panda wiping a
/// polyline on the ball (tests/data/tasks/sphere_polyline_panda.toml): the surface goals with PVC
/// and the MPC, and the sideways error small.
#[test]
fn helix_and_sphere_polyline_tasks_meet_the_surface_goals() {
    for rel in ["tests/data/tasks/helix_ur5.toml", "tests/data/tasks/sphere_polyline_panda.toml"] {
        for kind in [ControllerKind::Pvc, ControllerKind::Mpc] {
            let s = run(rel, kind, None);
            assert_surface_goals(rel, &s);
            assert!(s.max_binormal_error_mm < 1.0, "{rel}: sideways error {}", s.max_binormal_error_mm);
        }
    }
}

#[test]
fn bad_helices_sphere_polylines_and_misplaced_keys_are_refused() {
    let (c, r) = (Vector3::new(0.5, 0.0, 0.05), 0.2);
    let on = |az: f64, pol: f64| c + Vector3::new(pol.sin() * az.cos(), pol.sin() * az.sin(), pol.cos()) * r;
    let err = |e: Result<Piecewise, pathvel::path::PathError>| e.err().map(|e| e.to_string()).unwrap_or_default();
    // A reversal, a blend too large for the corner, blends that overlap on a short arc.
    assert!(
        err(Piecewise::sphere_polyline(c, r, &[on(0.0, 0.5), on(0.0, 0.8), on(0.0, 0.6)], 0.01)).contains("reverses")
    );
    assert!(err(Piecewise::sphere_polyline(c, r, &[on(0.0, 0.5), on(0.3, 0.5), on(2.5, 0.5)], 0.19)).contains("blend"));
    let short = [on(0.0, 0.5), on(0.05, 0.5), on(0.1, 0.7), on(1.0, 0.7)];
    assert!(err(Piecewise::sphere_polyline(c, r, &short, 0.05)).contains("does not fit"));
    assert!(err(Piecewise::sphere_polyline(c, r, &[on(0.0, 0.5), c], 0.01)).contains("centre"));
    // A helix starting on its axis, with no sweep, or steeper than 100 circumferences a turn.
    let (a, w) = (Vector3::zeros(), Vector3::z());
    assert!(err(Piecewise::helix(a, w, Vector3::new(0.0, 0.0, 0.3), 1.0, 0.1)).contains("axis"));
    assert!(err(Piecewise::helix(a, w, Vector3::new(0.1, 0.0, 0.0), 0.0, 0.1)).contains("sweep"));
    assert!(err(Piecewise::helix(a, w, Vector3::new(0.1, 0.0, 0.0), 1.0, 100.0)).contains("pitch"));
    // Keys where they do not apply.
    let base = root().join("models/tasks");
    let load = |t: &str| Task::from_toml(t, "edited", &base).err().map(|e| e.to_string()).unwrap_or_default();
    let cartesian = std::fs::read_to_string(base.join("surface_ur5.toml")).unwrap();
    assert!(load(&format!("{cartesian}\n[joint_impedance]\nstiffness = [400.0]\n")).contains("joint_impedance"));
    assert!(load(&cartesian.replacen("sweep_deg = 90.0", "sweep_deg = 90.0\npitch = 0.1", 1)).contains("path.pitch"));
    let spline = std::fs::read_to_string(base.join("spline_ur5.toml")).unwrap();
    let surface = "surface = { kind = \"sphere\", center = [0.5, 0.0, 0.0], radius = 0.2 }\n\n[planner]";
    assert!(load(&spline.replacen("\n[planner]", surface, 1)).contains("path.surface"));
    assert!(load(&cartesian.replacen("friction = 0.15", "friction = 3.0", 1)).contains("friction"));
}
