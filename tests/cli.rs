//! The `pathvel` command line: `dynamics` output keys and values, and bad input.

mod common;

use common::{mat_of, read_json, rel_err, root, vec_of};
use std::process::Command;

fn pathvel(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pathvel")).args(args).current_dir(root()).output().expect("runs")
}

/// The command fails, says `msg` on stderr, and does not panic.
fn assert_fails_with(args: &[&str], msg: &str) {
    let out = pathvel(args);
    assert!(!out.status.success(), "{args:?} should fail");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(msg), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
}

fn join(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(",")
}

#[test]
fn dynamics_json_has_the_contract_keys_and_pinocchio_values() {
    let data = read_json("tests/data/dynamics_ur5.json");
    let st = &data["states"][2];
    let (q, qd, qdd) = (vec_of(&st["q"]), vec_of(&st["qd"]), vec_of(&st["qdd"]));
    let out = pathvel(&[
        "dynamics",
        "--model",
        "models/ur5.urdf",
        "--q",
        &join(&q),
        "--qd",
        &join(&qd),
        "--qdd",
        &join(&qdd),
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    for key in ["tau", "friction", "mass_matrix", "bias", "gravity", "tool_position", "jacobian"] {
        assert!(v.get(key).is_some(), "key {key} missing");
    }
    // State 2 has no external force: tau is the plain inverse dynamics.
    assert!(vec_of(&st["f_ext"]).iter().all(|x| *x == 0.0));
    assert!(rel_err(&vec_of(&v["tau"]), &vec_of(&st["tau"])) < 1e-9);
    assert!(rel_err(&mat_of(&v["mass_matrix"]).concat(), &mat_of(&st["mass_matrix"]).concat()) < 1e-9);
    assert!(rel_err(&vec_of(&v["bias"]), &vec_of(&st["bias"])) < 1e-9);
    assert!(rel_err(&vec_of(&v["gravity"]), &vec_of(&st["gravity"])) < 1e-9);
    assert!(rel_err(&vec_of(&v["tool_position"]), &vec_of(&st["tool_position"])) < 1e-9);
    assert!(rel_err(&mat_of(&v["jacobian"]).concat(), &mat_of(&st["jacobian"]).concat()) < 1e-9);
}

#[test]
fn dynamics_table_output_and_negative_numbers() {
    let out = pathvel(&["dynamics", "--model", "models/two_link_planar.urdf", "--q", "-0.5,1.2", "--qd", "-1,2"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("mass matrix") && text.contains("tool position"), "{text}");
}

#[test]
fn dynamics_rejects_bad_input_with_a_clear_error() {
    let cases: [(&[&str], &str); 4] = [
        (&["dynamics", "--model", "models/ur5.urdf", "--q", "0,0"], "q has 2 entries, the model has 6 joints"),
        (&["dynamics", "--model", "models/two_link_planar.urdf", "--q", "0,NaN"], "q[1] is not finite"),
        (&["dynamics", "--model", "models/none.urdf", "--q", "0"], "cannot read"),
        (
            &["dynamics", "--model", "models/two_link_planar.urdf", "--q", "0,0", "--force", "1,2"],
            "--force takes 3 or 6",
        ),
    ];
    for (args, msg) in cases {
        assert_fails_with(args, msg);
    }
}

fn tmp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("pathvel-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn plan_json_summary_and_output_files() {
    let dir = tmp_dir("plan");
    let out = pathvel(&[
        "plan",
        "--task",
        "models/tasks/line_2link.toml",
        "--method",
        "socp",
        "--grid",
        "300",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    for key in ["duration_s", "grid", "method", "status", "solve_ms", "energy"] {
        assert!(v.get(key).is_some(), "key {key} missing in {v}");
    }
    assert_eq!(v["grid"], 300);
    assert_eq!(v["method"], "socp");
    assert_eq!(v["status"], "solved");
    let d = v["duration_s"].as_f64().unwrap();
    assert!(d > 1.0 && d < 3.0, "duration {d}");
    assert!(v["max_torque_violation_nm"].as_f64().unwrap() < 1e-6);
    let csv = std::fs::read_to_string(dir.join("plan.csv")).unwrap();
    assert!(csv.starts_with("s,t,sigma_dot,sigma_ddot,tau_1,tau_2"), "{}", &csv[..60]);
    assert_eq!(csv.lines().count(), 302, "header + 301 nodes");
    let reference = std::fs::read_to_string(dir.join("reference.csv")).unwrap();
    assert!(reference.starts_with("t,sigma,sigma_dot,sigma_ddot"));
    for png in ["plan_torque_s.png", "plan_torque_t.png", "plan_speed.png"] {
        let bytes = std::fs::read(dir.join(png)).unwrap();
        assert!(bytes.len() > 1000 && bytes.starts_with(b"\x89PNG"), "{png} is a PNG");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn plan_energy_sweep_writes_the_trade_off_curve() {
    let dir = tmp_dir("sweep");
    let out = pathvel(&[
        "plan",
        "--task",
        "models/tasks/spline_vertical_2link.toml",
        "--grid",
        "200",
        "--sweep-energy",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let pts = v["sweep"].as_array().unwrap();
    assert!(pts.len() >= 8);
    // Normalised: the first point is the time-optimal plan; more γ1 → longer and cooler.
    assert_eq!(pts[0]["duration_ratio"].as_f64().unwrap(), 1.0);
    for w in pts.windows(2) {
        assert!(w[1]["duration_ratio"].as_f64().unwrap() >= w[0]["duration_ratio"].as_f64().unwrap() - 1e-6);
        assert!(w[1]["energy_ratio"].as_f64().unwrap() <= w[0]["energy_ratio"].as_f64().unwrap() + 1e-6);
    }
    assert!(std::fs::read_to_string(dir.join("sweep_energy.csv")).unwrap().starts_with("gamma_energy,"));
    assert!(std::fs::read(dir.join("sweep_energy.png")).unwrap().starts_with(b"\x89PNG"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn plan_reports_bad_tasks_clearly() {
    let cases: [(&[&str], &str); 4] = [
        (&["plan", "--task", "tests/data/tasks/infeasible_vertical.toml"], "infeasible at path position s ="),
        (&["plan", "--task", "tests/data/tasks/bad_field.toml"], "field `model.mass_scale`"),
        (&["plan", "--task", "models/tasks/none.toml"], "cannot read"),
        (&["plan", "--task", "models/tasks/line_2link.toml", "--grid", "1"], "grid must be at least 2"),
    ];
    for (args, msg) in cases {
        assert_fails_with(args, msg);
    }
}
