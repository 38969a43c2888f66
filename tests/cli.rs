//! The `pathvel` command line: `dynamics` output keys and values, and bad input.

mod common;

use common::{mat_of, read_json, rel_err, root, vec_of};
use std::process::Command;

fn pathvel(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pathvel")).args(args).current_dir(root()).output().expect("runs")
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
        let out = pathvel(args);
        assert!(!out.status.success(), "{args:?} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(msg), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}
