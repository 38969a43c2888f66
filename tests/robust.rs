//! Cahill's robust tracking (seed 001): identification on the simulator against the true
//! robot's parameters, the gain bisection and `C_wc` against analytic solutions, and the
//! closed loop against the tolerance and the torque limits.

mod common;

use pathvel::identify::Lowpass;
use pathvel::plan::PathSamples;
use pathvel::robust::design::{error_response, select_gain, shoot_duration, Cwc, GAIN_BAND};
use pathvel::setup::{identify_task, Scenario};
use pathvel::task::{ControllerKind, Task};

fn task(rel: &str) -> Task {
    Task::from_file(common::root().join(rel)).unwrap()
}

/// Identification on the vertical two-link arm and the UR5 (robots 5 % heavier than their
/// models) and on the planar two-link arm (with joint damping the model does not know):
/// validation torques within 2 % RMS on every joint, the identified inertial parameters
/// scaled by the robot's mass scale, the true robot's base parameters recovered.
#[test]
fn identification_recovers_the_true_robot() {
    for (rel, friction) in [
        ("models/tasks/inadmissible_2link.toml", 0.0),
        ("models/tasks/wall_2link.toml", 0.3),
        ("models/tasks/line_ur5.toml", 0.0),
    ] {
        let run = identify_task(&task(rel), None).unwrap();
        let r = &run.report;
        for (i, e) in r.validation_rms_error.iter().enumerate() {
            assert!(*e < 0.02, "{rel} joint {}: validation RMS error {e}", i + 1);
        }
        assert!((r.mass_scale_identified / r.mass_scale_plant - 1.0).abs() < 0.01, "{rel}: {r:?}");
        for b in &r.base_parameters {
            if b.name.starts_with("fv_") {
                assert!(
                    (b.identified - friction).abs() < 0.1,
                    "{rel}: {} = {} (robot {friction})",
                    b.name,
                    b.identified
                );
            } else if b.plant.abs() > 0.1 {
                assert!((b.identified / b.plant - 1.0).abs() < 0.03, "{rel}: {b:?}");
            }
        }
    }
}

/// The bilinear first-order low-pass passes DC exactly and attenuates its cut-off by 1/√2.
#[test]
fn lowpass_has_unit_dc_gain_and_half_power_at_the_cutoff() {
    let (wc, dt) = (60.0, 1e-3);
    let lp = Lowpass::new(wc, dt);
    let y = lp.apply(&vec![1.0; 2000]);
    assert!((y[1999] - 1.0).abs() < 1e-12);
    let x: Vec<f64> = (0..20000).map(|k| (wc * k as f64 * dt).sin()).collect();
    let y = lp.apply(&x);
    let amp = y[10000..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // The bilinear transform warps the cut-off slightly: tan(wc dt / 2) · 2 / dt ≈ wc.
    assert!((amp - std::f64::consts::FRAC_1_SQRT_2).abs() < 5e-3, "{amp}");
}

/// A constant disturbance d under critical damping settles at e = d / kp without overshoot,
/// so the bisection must find kp ≈ d / ε.
#[test]
fn gain_bisection_matches_the_static_error_of_a_constant_disturbance() {
    let (d, eps, dt) = (3.0, 2e-3, 1e-3);
    let dist = vec![d; 5000];
    let (kp, peak) = select_gain(&dist, eps, dt, 0.1);
    assert!(peak >= 0.9 * eps && peak <= 1.1 * eps, "{peak}");
    assert!((kp * eps / d - 1.0).abs() < 0.11, "kp = {kp}, d/ε = {}", d / eps);
    let (kp2, peak2) = select_gain(&dist, eps, dt, GAIN_BAND);
    assert!((peak2 / eps - 1.0).abs() <= GAIN_BAND && (kp2 * eps / d - 1.0).abs() < 0.03, "{kp2} {peak2}");
    let (e, _) = error_response(&dist, kp, dt);
    assert!((e[4999] - d / kp).abs() < 1e-6 * d / kp + 1e-9, "settles at d / kp");
}

/// One joint, unit inertia, no bias, |τ| ≤ a: the boundary of C_wc is the braking parabola
/// ṡ = √(2 a (s_f − s)) (up to the Euler steps).
#[test]
fn worst_case_region_is_the_braking_parabola_for_constant_dynamics() {
    let (a, grid) = (2.0, 400);
    let s: Vec<f64> = (0..=grid).map(|k| k as f64 / grid as f64).collect();
    let samples = PathSamples {
        s,
        n_dof: 1,
        m: vec![1.0; grid],
        c: vec![0.0; grid],
        g: vec![0.0; grid],
        dq_mid: vec![1.0; grid],
        ddq_mid: vec![0.0; grid],
        m_node: Vec::new(),
        c_node: Vec::new(),
        g_node: Vec::new(),
        dq_node: Vec::new(),
        ddq_node: Vec::new(),
        b_max: vec![f64::INFINITY; grid + 1],
        tau_max: vec![a],
        tau_lo: vec![-a; grid],
        tau_hi: vec![a; grid],
        qdd_max: vec![f64::INFINITY],
        qd_max: vec![f64::INFINITY],
        tool_w_node: Vec::new(),
        tool_w_mid: Vec::new(),
        kinks: Vec::new(),
    };
    let cwc = Cwc::new(&samples, 1e-3, 1e-3).unwrap();
    for s in [0.0, 0.25, 0.5, 0.9, 0.99] {
        let want = (2.0 * a * (1.0 - s)).sqrt();
        assert!((cwc.at(s) - want).abs() < 0.01 * want + 3e-3, "s = {s}: {} vs {want}", cwc.at(s));
    }
    assert_eq!(cwc.at(1.0), 0.0);
    // Bang-bang rest to rest: 2 √(L / a).
    let t = shoot_duration(&samples, &cwc, 1e-3).unwrap();
    assert!((t / (2.0 * (1.0 / a).sqrt()) - 1.0).abs() < 0.01, "{t}");
}

/// Acceptance (issue): with the robot 5 % heavier than the model, `robust` keeps the joint
/// errors at ε ± 10 % and the torques within the limits on the task where PVC violates them,
/// and finishes the path.
#[test]
fn robust_keeps_the_tolerance_and_the_limits_where_pvc_violates() {
    let rel = "models/tasks/inadmissible_2link.toml";
    let mut pvc = Scenario::new(task(rel), ControllerKind::Pvc, None).unwrap();
    let log = pvc.run(None);
    assert!(pvc.summarize(&log).max_torque_violation_nm > 1.0, "PVC violates here");

    // The default ε = 2 mrad and two others: the gains follow the tolerance.
    for eps in [None, Some(1e-3), Some(4e-3)] {
        let mut t = task(rel);
        if let Some(e) = eps {
            t.raw.robust.tolerance_rad = Some(e);
        }
        let mut sc = Scenario::new(t, ControllerKind::Robust, None).unwrap();
        let eps = sc.robust.as_ref().unwrap().settings.tolerance_rad;
        let log = sc.run(None);
        let s = sc.summarize(&log);
        assert!(s.finished, "{s:?}");
        assert!(s.max_torque_violation_nm <= 1e-6 && s.inadmissible_cycles == 0, "ε = {eps}: {s:?}");
        let e = s.max_joint_error_rad.unwrap();
        assert!(e <= 1.1 * eps && e >= 0.9 * eps, "max joint error {e} vs ε = {eps}");
        // Not slower than needed: within 10 % of the model's time-optimal plan.
        assert!(s.duration_s < 1.1 * s.plan_duration_s, "{s:?}");
    }
}

/// Contact tasks and bad settings are refused with a message naming the cause.
#[test]
fn robust_refuses_walls_and_names_bad_settings() {
    let err = Scenario::new(task("models/tasks/wall_2link.toml"), ControllerKind::Robust, None).err().unwrap();
    assert!(err.contains("walls"), "{err}");
    let mut t = task("models/tasks/inadmissible_2link.toml");
    t.raw.robust.tolerance_rad = Some(-1.0);
    let err = Scenario::new(t, ControllerKind::Robust, None).err().unwrap();
    assert!(err.contains("tolerance_rad"), "{err}");
    let text = std::fs::read_to_string(common::root().join("models/tasks/inadmissible_2link.toml")).unwrap();
    let text = format!("{text}\n[robust]\ntolerence = 1.0\n");
    let dir = common::root().join("models/tasks");
    let err = Task::from_toml(&text, "inadmissible_2link.toml", &dir).unwrap_err().to_string();
    assert!(err.contains("tolerence"), "{err}");
    let mut t = task("models/tasks/inadmissible_2link.toml");
    t.raw.identify.cutoff_rad_s = Some(0.0);
    let err = identify_task(&t, None).err().unwrap();
    assert!(err.contains("cutoff_rad_s"), "{err}");
}

/// The computed-torque law's affine form equals the inverse dynamics of the commanded joint
/// acceleration `q̈_r + kv ė + kp e` (RNEA, checked against Pinocchio), and the PD law is
/// `kp e + kv ė` with no σ̈ term.
#[test]
fn joint_laws_match_their_definitions() {
    use pathvel::dynamics::{self, Workspace};
    use pathvel::path::JointPoint;
    use pathvel::robust::law::{JointTracking, LawKind};
    let t = task("models/tasks/line_ur5.toml");
    let n = t.model.n_dof();
    let (kp, kv) = (vec![900.0; n], vec![60.0; n]);
    let mut ctc = JointTracking::new(t.model.clone(), t.path.clone(), LawKind::ComputedTorque, kp.clone(), kv.clone());
    let mut pd = JointTracking::new(t.model.clone(), t.path.clone(), LawKind::Pd, kp.clone(), kv.clone());
    let mut jp = JointPoint::zeros(n);
    let mut ws = Workspace::new(&t.model);
    let (sigma, sigma_d, sigma_dd) = (0.21, 0.4, -1.3);
    t.path.eval(sigma, &mut jp);
    let q: Vec<f64> = jp.q.iter().enumerate().map(|(i, x)| x + 0.01 * (i as f64 - 2.0)).collect();
    let qd: Vec<f64> = jp.dq.iter().enumerate().map(|(i, x)| x * sigma_d + 0.05 * i as f64).collect();
    ctc.affine(sigma, sigma_d, &q, &qd);
    pd.affine(sigma, sigma_d, &q, &qd);
    let mut tau = vec![0.0; n];
    ctc.torque(sigma_dd, &mut tau);
    let qdd: Vec<f64> = (0..n)
        .map(|i| {
            let (e, ed) = (jp.q[i] - q[i], jp.dq[i] * sigma_d - qd[i]);
            jp.dq[i] * sigma_dd + jp.ddq[i] * sigma_d * sigma_d + kv[i] * ed + kp[i] * e
        })
        .collect();
    let mut want = dynamics::rnea(&t.model, &mut ws, &q, &qd, &qdd, None).as_slice().to_vec();
    let mut fr = vec![0.0; n];
    dynamics::friction(&t.model, &qd, &mut fr);
    want.iter_mut().zip(&fr).for_each(|(w, f)| *w += f);
    assert!(common::rel_err(&tau, &want) < 1e-10, "{tau:?} vs {want:?}");
    for i in 0..n {
        assert_eq!(pd.beta1[i], 0.0);
        let (e, ed) = (jp.q[i] - q[i], jp.dq[i] * sigma_d - qd[i]);
        assert!((pd.beta2[i] - (kp[i] * e + kv[i] * ed)).abs() < 1e-12);
    }
}
