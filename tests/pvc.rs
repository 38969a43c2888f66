//! Instantaneous PVC (FORMULATION §6): the σ̈ bounds are tight and respected (checked with the
//! direct RNEA torque, not the affine form that produced them), inadmissible limits are
//! detected, and the closed-loop acceptance of seed 000's wall run and the inadmissible task.

mod common;

use common::{root, Rng};
use nalgebra::Vector3;
use pathvel::control::{
    acceleration_bounds, inadmissible_command, worst_violation, CycleStatus, InadmissiblePolicy, Measured,
};
use pathvel::setup::{impedance_for, Scenario};
use pathvel::sim::summary::{torque_violation, SimSummary};
use pathvel::task::ControllerKind;
use pathvel::task::Task;

fn task(rel: &str) -> Task {
    Task::from_file(root().join(rel)).expect("task loads")
}

#[test]
fn bounds_keep_every_joint_within_limits_and_are_tight() {
    for rel in
        ["models/tasks/wall_2link.toml", "models/tasks/inadmissible_2link.toml", "models/tasks/polyline_panda.toml"]
    {
        let t = task(rel);
        let (mut imp, q0) = impedance_for(&t).unwrap();
        let n = q0.len();
        let lim = t.limits.torque.clone();
        let lo: Vec<f64> = lim.iter().map(|x| -x).collect();
        let mut rng = Rng(5);
        let mut tau = vec![0.0; n];
        let (mut admissible, mut inadmissible) = (0, 0);
        for _ in 0..300 {
            let q: Vec<f64> = q0.iter().map(|x| x + rng.uniform(-0.1, 0.1)).collect();
            let qd = rng.vec(n, -1.5, 1.5);
            let force = Vector3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 0.0);
            let m = Measured {
                sigma: rng.uniform(0.0, t.path.range().1),
                sigma_d: rng.uniform(0.0, 2.0),
                q: &q,
                qd: &qd,
                force,
            };
            imp.affine(m.sigma, m.sigma_d, m.q, m.qd, &m.force);
            let b = acceleration_bounds(imp.beta1.as_slice(), imp.beta2.as_slice(), &lo, &lim);
            if !b.admissible {
                inadmissible += 1;
                // Whatever σ̈: some joint is beyond its limit (direct torque).
                for sdd in [b.lo, b.hi, 0.5 * (b.lo + b.hi)] {
                    let sdd = if sdd.is_finite() { sdd } else { 0.0 };
                    imp.torque(m.sigma, m.sigma_d, m.q, m.qd, &m.force, sdd, &mut tau);
                    assert!(
                        tau.iter().zip(&lim).any(|(t, l)| t.abs() > l - 1e-9),
                        "{rel}: inadmissible but σ̈ = {sdd} fits"
                    );
                }
                let u = inadmissible_command(
                    InadmissiblePolicy::LeastViolation,
                    imp.beta1.as_slice(),
                    imp.beta2.as_slice(),
                    &lo,
                    &lim,
                    &b,
                );
                let v = worst_violation(imp.beta1.as_slice(), imp.beta2.as_slice(), &lo, &lim, u);
                for sdd in [u - 0.01, u + 0.01, b.lo, b.hi] {
                    if sdd.is_finite() {
                        let w = worst_violation(imp.beta1.as_slice(), imp.beta2.as_slice(), &lo, &lim, sdd);
                        assert!(v <= w + 1e-9, "{rel}: least violation {v} at {u}, {w} at {sdd}");
                    }
                }
                continue;
            }
            admissible += 1;
            for sdd in [b.lo, b.hi] {
                imp.torque(m.sigma, m.sigma_d, m.q, m.qd, &m.force, sdd, &mut tau);
                for i in 0..n {
                    assert!(tau[i].abs() <= lim[i] * (1.0 + 1e-9), "{rel}: joint {i} τ = {} at σ̈ = {sdd}", tau[i]);
                }
            }
            // Tight: slightly beyond a finite bound some joint leaves its limits.
            for (sdd, d) in [(b.lo, -1e-6), (b.hi, 1e-6)] {
                if sdd.is_finite() {
                    let s = sdd + d * sdd.abs().max(1.0);
                    imp.torque(m.sigma, m.sigma_d, m.q, m.qd, &m.force, s, &mut tau);
                    assert!(tau.iter().zip(&lim).any(|(t, l)| t.abs() > *l), "{rel}: bound {sdd} not tight");
                }
            }
        }
        assert!(admissible > 30, "{rel}: {admissible} admissible states");
        let _ = inadmissible;
    }
}

fn run(rel: &str, kind: ControllerKind) -> (SimSummary, Vec<(f64, CycleStatus, f64)>) {
    let mut sc = Scenario::new(task(rel), kind, None).unwrap();
    let log = sc.run(None);
    let rows = (0..log.cycles())
        .map(|k| (log.t[k], log.status[k], torque_violation(&log, &sc.task.limits.torque, k)))
        .collect();
    (sc.summarize(&log), rows)
}

#[test]
fn wall_run_of_seed_000() {
    let (pvc, rows) = run("models/tasks/wall_2link.toml", ControllerKind::Pvc);
    assert!(pvc.finished, "{pvc:?}");
    // Torques within ±10 Nm outside inadmissible cycles (there are none here).
    for (t, st, v) in &rows {
        assert!(*st == CycleStatus::Inadmissible || *v <= 1e-9, "t = {t}: violation {v} Nm ({st})");
    }
    assert_eq!(pvc.inadmissible_cycles, 0);
    // PVC limits the acceleration in the initial phase (seed: t ≈ 0–1.2 s), not later.
    let early: Vec<_> = rows.iter().filter(|r| r.0 < 0.9).collect();
    let limited_early = early.iter().filter(|r| r.1 == CycleStatus::Limited).count();
    assert!(
        limited_early as f64 >= 0.95 * early.len() as f64,
        "{limited_early} of {} early cycles limited",
        early.len()
    );
    assert!(rows.iter().all(|r| r.0 < 1.2 || r.1 != CycleStatus::Limited), "limited after 1.2 s");
    // Constant contact force of 0.2 N = d K_w K_n / (K_w + K_n) (series springs), ±10 %, std ≤ 5 %.
    let t = task("models/tasks/wall_2link.toml");
    let wall = &t.raw.environment.walls[0];
    let depth = t.raw.path.start.unwrap()[0] - wall.point[0];
    let k_n = t.raw.impedance.stiffness[1];
    let expect = depth * wall.stiffness * k_n / (wall.stiffness + k_n);
    let mean = pvc.contact_force_mean_n.unwrap();
    assert!((mean - expect).abs() <= 0.1 * expect, "mean force {mean} vs {expect}");
    let target = pvc.contact_force_target_n.expect("the reference starts behind the wall");
    assert!((target - expect).abs() <= 1e-9, "contact_force_target_n {target} vs {expect}");
    let (free, _) = run("models/tasks/line_2link.toml", ControllerKind::Pvc);
    assert_eq!(free.contact_force_target_n, None, "no surface, no target");
    assert!(pvc.contact_force_std_n.unwrap() <= 0.05 * mean, "{pvc:?}");
    assert!(pvc.steady_contact_cycles + 10 >= pvc.cycles, "in contact all along");
    assert!(pvc.max_tangential_error_mm <= 1.0, "{pvc:?}");
    // Without PVC the optimistic plan violates the limits: the reason PVC exists.
    let (nominal, _) = run("models/tasks/wall_2link.toml", ControllerKind::Nominal);
    assert!(nominal.max_torque_violation_nm > 0.5 && nominal.torque_violation_cycles > 100, "{nominal:?}");
}

#[test]
fn inadmissible_task_defeats_instantaneous_pvc() {
    let (pvc, rows) = run("models/tasks/inadmissible_2link.toml", ControllerKind::Pvc);
    assert!(pvc.finished, "{pvc:?}");
    assert!(pvc.inadmissible_cycles > 10, "{pvc:?}");
    assert!(pvc.max_torque_violation_nm > 0.1 && pvc.torque_violation_cycles > 0, "{pvc:?}");
    // Violations only where the limits were inadmissible.
    for (t, st, v) in &rows {
        assert!(*st == CycleStatus::Inadmissible || *v <= 1e-9, "t = {t}: violation {v} Nm ({st})");
    }
}

#[test]
fn decelerate_policy_is_named_and_selectable() {
    let t = task("models/tasks/inadmissible_2link.toml");
    let mut sc = Scenario::new(t, ControllerKind::Pvc, Some(InadmissiblePolicy::Decelerate)).unwrap();
    let log = sc.run(None);
    let s = sc.summarize(&log);
    assert!(s.finished && s.inadmissible_cycles > 0, "{s:?}");
    // At inadmissible states, least violation is never worse than decelerate, and decelerate
    // takes the smaller bound.
    let (mut imp, q0) = impedance_for(&task("models/tasks/inadmissible_2link.toml")).unwrap();
    let (lim, lo) = ([30.0, 15.0], [-30.0, -15.0]);
    let mut rng = Rng(9);
    let mut found = 0;
    for _ in 0..2000 {
        let q = [q0[0] + rng.uniform(-0.5, 0.5), q0[1] + rng.uniform(-0.5, 0.5)];
        let qd = [rng.uniform(-8.0, 8.0), rng.uniform(-8.0, 8.0)];
        let m = Measured {
            sigma: rng.uniform(0.0, 1.1),
            sigma_d: rng.uniform(0.0, 4.0),
            q: &q,
            qd: &qd,
            force: Vector3::zeros(),
        };
        imp.affine(m.sigma, m.sigma_d, m.q, m.qd, &m.force);
        let (b1, b2) = (imp.beta1.as_slice(), imp.beta2.as_slice());
        let b = acceleration_bounds(b1, b2, &lo, &lim);
        if b.admissible || b.lo <= b.hi {
            continue;
        }
        found += 1;
        let lv = inadmissible_command(InadmissiblePolicy::LeastViolation, b1, b2, &lo, &lim, &b);
        let de = inadmissible_command(InadmissiblePolicy::Decelerate, b1, b2, &lo, &lim, &b);
        assert!(lv.is_finite() && de.is_finite());
        assert!(worst_violation(b1, b2, &lo, &lim, lv) <= worst_violation(b1, b2, &lo, &lim, de) + 1e-9);
        assert_eq!(de, b.hi, "decelerate takes the smaller bound");
    }
    assert!(found > 20, "{found} inadmissible states sampled");
}

/// The two policies in closed loop, on a task where PVC meets crossed bounds (`σ̈_min > σ̈_max`:
/// the UR5 arc, at a dip of the maximum-velocity curve): `decelerate` commands the smaller bound
/// at every such cycle, `least_violation` a σ̈ between the crossed bounds (where the worst
/// violation is least) — different trajectories, and least violation violates less. (On
/// `inadmissible_2link` PVC never meets crossed bounds — its inadmissible cycles are the end
/// approach, where both policies stop on the path — so there the two runs coincide.)
#[test]
fn inadmissible_policies_do_what_they_say() {
    let rel = "models/tasks/arc_ur5.toml";
    let mut summaries = Vec::new();
    let mut commands = Vec::new();
    for policy in [InadmissiblePolicy::LeastViolation, InadmissiblePolicy::Decelerate] {
        // Torque limits only: the crossed bounds are where the torque limits meet.
        let mut sc = Scenario::new(common::torque_limited(rel), ControllerKind::Pvc, Some(policy)).unwrap();
        let log = sc.run(None);
        let mut crossed = 0;
        for k in 0..log.cycles() {
            let (u, lo, hi) = (log.sigma_dd[k], log.lo[k], log.hi[k]);
            if log.status[k] != CycleStatus::Inadmissible || lo <= hi {
                continue;
            }
            crossed += 1;
            match policy {
                InadmissiblePolicy::Decelerate => assert_eq!(u, hi, "t = {}: decelerate takes σ̈_max", log.t[k]),
                InadmissiblePolicy::LeastViolation => {
                    assert!(u > hi && u < lo, "t = {}: {u} between the crossed bounds [{hi}, {lo}]", log.t[k])
                }
            }
        }
        assert!(crossed >= 3, "{policy}: {crossed} cycles with crossed bounds");
        commands.push(log.sigma_dd.clone());
        summaries.push(sc.summarize(&log));
    }
    let differ = commands[0].iter().zip(&commands[1]).filter(|(a, b)| (*a - *b).abs() > 1e-6).count();
    assert!(differ > 10, "the trajectories differ ({differ} cycles)");
    assert!(
        summaries[0].max_torque_violation_nm < summaries[1].max_torque_violation_nm,
        "least violation {} N m, decelerate {} N m",
        summaries[0].max_torque_violation_nm,
        summaries[1].max_torque_violation_nm
    );
}

/// The vertical arm pressing a compliant floor in its own plane: the steady normal force is the
/// series-spring value the task file's numbers give (floor stiffness in series with the normal
/// impedance stiffness, times the reference's depth) within 5 %, its spread within 5 %, the tool
/// within 1 mm of the reference along the path; the plan is at the torque limits, so without PVC
/// the robot violates them, with PVC only where no admissible σ̈ stops on the path, with the MPC
/// nowhere.
#[test]
fn floor_task_holds_the_design_force_within_the_limits() {
    let rel = "models/tasks/floor_vertical_2link.toml";
    let t = task(rel);
    let floor = &t.raw.environment.walls[0];
    let depth = floor.point[2] - t.raw.path.start.unwrap()[2];
    let k_n = t.raw.impedance.stiffness[1];
    let design = depth * floor.stiffness * k_n / (floor.stiffness + k_n);
    let (nominal, _) = run(rel, ControllerKind::Nominal);
    assert!(nominal.max_torque_violation_nm > 0.5, "the plan is at the limits: {nominal:?}");
    for kind in [ControllerKind::Pvc, ControllerKind::Mpc] {
        let (s, _) = run(rel, kind);
        assert!(s.finished, "{s:?}");
        let f = s.contact_force_mean_n.expect("in contact");
        assert!((f / design - 1.0).abs() <= 0.05, "{kind:?}: force {f} N vs {design} N");
        let target = s.contact_force_target_n.expect("a target");
        assert!((target - design).abs() <= 1e-9 * design, "contact_force_target_n {target} vs {design}");
        assert!(s.contact_force_std_n.unwrap() <= 0.05 * design, "{kind:?}: {s:?}");
        assert!(s.max_tangential_error_mm <= 1.0, "{kind:?}: {s:?}");
        assert!(s.max_torque_violation_admissible_nm <= 1e-9, "{kind:?}: {s:?}");
        if kind == ControllerKind::Mpc {
            assert!(s.max_torque_violation_nm <= 1e-3 && s.inadmissible_cycles == 0, "{s:?}");
        }
    }
}
