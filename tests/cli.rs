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

/// `--profile linear`: the JSON says so, the plan holds every limit along the executed profile
/// (checked densely with the full dynamics), its reference reaches the path end at the plan's
/// duration, and a finer grid moves the duration by less than 1e-4 (second-order convergence:
/// measured 5.6e-5; the constant profile moves by 0.52 % between the same grids). Bad values are
/// refused by name.
#[test]
fn plan_linear_profile_from_the_command_line() {
    let dir = tmp_dir("linear");
    let run = |grid: &str, out: Option<&std::path::Path>| {
        let mut args = vec!["plan", "--task", "models/tasks/spline_vertical_2link.toml", "--profile", "linear"];
        args.extend(["--method", "reach", "--grid", grid, "--json"]);
        if let Some(d) = out {
            args.extend(["--out", d.to_str().unwrap()]);
        }
        let out = pathvel(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).expect("JSON")
    };
    let (coarse, fine) = (run("300", Some(&dir)), run("1200", None));
    assert_eq!(coarse["profile"], "linear");
    assert_eq!(coarse["status"], "solved");
    for key in ["torque_relative", "acceleration_relative", "speed_relative"] {
        let e = coarse["executed"][key].as_f64().unwrap();
        assert!(e <= 1e-6, "executed {key} {e}");
    }
    let (d0, d1) = (coarse["duration_s"].as_f64().unwrap(), fine["duration_s"].as_f64().unwrap());
    assert!((d0 - d1).abs() < 1e-4 * d1, "grid 300 → 1200: {d0} → {d1}");
    let reference = std::fs::read_to_string(dir.join("reference.csv")).unwrap();
    let last: Vec<f64> = reference.lines().last().unwrap().split(',').map(|x| x.parse().unwrap()).collect();
    assert!((last[0] - d0).abs() < 1e-9, "the reference ends at the duration: {} vs {d0}", last[0]);
    let plan_csv = std::fs::read_to_string(dir.join("plan.csv")).unwrap();
    let s_end: f64 = plan_csv.lines().last().unwrap().split(',').next().unwrap().parse().unwrap();
    assert!((last[1] - s_end).abs() < 1e-9, "the reference ends at the path end: {} vs {s_end}", last[1]);
    let _ = std::fs::remove_dir_all(&dir);
    assert_fails_with(
        &["plan", "--task", "models/tasks/line_2link.toml", "--profile", "cubic"],
        "unknown profile \"cubic\" (constant, linear)",
    );
    assert_fails_with(
        &["plan", "--task", "models/tasks/line_2link.toml", "--profile", "linear", "--method", "shoot"],
        "use profile = \"constant\"",
    );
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

#[test]
fn simulate_json_has_the_contract_keys() {
    let dir = std::env::temp_dir().join(format!("pathvel-sim-{}", std::process::id()));
    let out = pathvel(&[
        "simulate",
        "--task",
        "models/tasks/wall_2link.toml",
        "--controller",
        "pvc",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    for key in [
        "controller",
        "finished",
        "duration_s",
        "cycles",
        "max_torque_violation_nm",
        "torque_violation_cycles",
        "inadmissible_cycles",
        "limited_cycles",
        "max_tangential_error_mm",
        "max_normal_error_mm",
        "contact_force_mean_n",
        "contact_force_std_n",
        "solve_us_p50",
        "solve_us_p99",
        "solve_us_max",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}: {v}");
    }
    assert_eq!(v["controller"], "pvc");
    assert_eq!(v["finished"], true);
    // The series-spring contact force of the task file's comment.
    assert!((v["contact_force_mean_n"].as_f64().unwrap() - 0.2).abs() < 0.02, "{v}");
    for f in ["sim.csv", "sim_speed.png", "sim_torque.png", "sim_contact.png", "sim_path.png"] {
        let meta = std::fs::metadata(dir.join(f)).unwrap_or_else(|_| panic!("{f} written"));
        assert!(meta.len() > 1000, "{f} is not empty");
    }
    let csv = std::fs::read_to_string(dir.join("sim.csv")).unwrap();
    assert!(csv.starts_with("t,sigma,sigma_dot,"), "header");
    assert_eq!(csv.lines().count(), v["cycles"].as_u64().unwrap() as usize + 1);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn simulate_rejects_bad_input() {
    assert_fails_with(
        &["simulate", "--task", "models/tasks/wall_2link.toml", "--controller", "magic"],
        "unknown controller",
    );
    // A joint-space path runs closed loop (computed torque along it), under every controller.
    let out = pathvel(&[
        "simulate",
        "--task",
        "models/tasks/spline_vertical_2link.toml",
        "--compare",
        "pvc,robust",
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_fails_with(&["simulate", "--task", "models/tasks/nope.toml"], "nope.toml");
    assert_fails_with(
        &["simulate", "--task", "models/tasks/wall_2link.toml", "--inadmissible", "pray"],
        "unknown inadmissible policy",
    );
}

/// The figures of every closed-loop shipped task with `mpc` (outlier σ̈ spikes and unbounded
/// bounds far off the robust axes once overflowed the plotting backend's pixel coordinates: a
/// panic in this overflow-checked build).
#[test]
fn simulate_writes_the_figures_of_every_closed_loop_task() {
    for t in ["line_ur5", "arc_panda", "polyline_xyz_ur5", "floor_vertical_2link", "surface_panda"] {
        let dir = tmp_dir(&format!("fig-{t}"));
        let task = format!("models/tasks/{t}.toml");
        let out = pathvel(&["simulate", "--task", &task, "--controller", "mpc", "--out", dir.to_str().unwrap()]);
        assert!(out.status.success(), "{t}: {}", String::from_utf8_lossy(&out.stderr));
        let pngs = std::fs::read_dir(&dir).unwrap().filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "png") && e.metadata().unwrap().len() > 1000)
        });
        assert!(pngs.count() >= 2, "{t}: figures in {}", dir.display());
    }
}

#[test]
fn tune_horizon_writes_rows_and_files() {
    let dir = tmp_dir("tune");
    let out = pathvel(&[
        "tune-horizon",
        "--task",
        "models/tasks/wall_2link.toml",
        "--horizons",
        "1,3",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4, "both linearisations at each horizon");
    for (r, (lin, k)) in runs.iter().zip([("first_order", 1), ("first_order", 3), ("zero_order", 1), ("zero_order", 3)])
    {
        assert_eq!(r["horizon"], k);
        assert_eq!(r["linearization"], lin);
        assert_eq!(r["controller"], "mpc");
        for key in ["predicted_inadmissible_steps", "fallback_cycles", "solve_us_p99", "duration_s"] {
            assert!(r.get(key).is_some(), "missing {key}: {r}");
        }
    }
    let csv = std::fs::read_to_string(dir.join("tune_horizon.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);
    assert!(std::fs::metadata(dir.join("tune_horizon.png")).unwrap().len() > 1000);
    assert_fails_with(&["tune-horizon", "--task", "models/tasks/wall_2link.toml", "--horizons", "0"], "horizon");
    assert_fails_with(
        &["simulate", "--task", "models/tasks/wall_2link.toml", "--controller", "mpc", "--horizon", "0"],
        "horizon",
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn demo_runs_the_wall_over_zenoh() {
    let dir = tmp_dir("demo");
    let out = pathvel(&["demo", "--json", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["finished"], true);
    assert_eq!(v["controller"], "mpc");
    assert_eq!(v["link"]["mode"], "lockstep");
    assert_eq!(v["link"]["braked"], 0);
    assert_eq!(v["link"]["states"], v["link"]["on_time"]);
    assert!(v["link"]["errors"].as_object().unwrap().is_empty(), "{v}");
    assert!((v["contact_force_mean_n"].as_f64().unwrap() - 0.2).abs() < 0.005, "{v}");
    assert!(std::fs::metadata(dir.join("sim_speed.png")).unwrap().len() > 1000);
    assert_fails_with(
        &["sim-client", "--task", "models/tasks/wall_2link.toml", "--robot", "r", "--mode", "fast"],
        "unknown --mode \"fast\"",
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn identify_and_compare_from_the_cli() {
    let dir = tmp_dir("identify");
    let out = pathvel(&[
        "identify",
        "--task",
        "models/tasks/inadmissible_2link.toml",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert!(v["validation_rms_error"].as_array().unwrap().iter().all(|e| e.as_f64().unwrap() < 0.02), "{v}");
    assert!(std::fs::metadata(dir.join("identify_torques.png")).unwrap().len() > 1000);
    assert!(dir.join("identified.json").exists() && dir.join("identify.csv").exists());

    let cmp = dir.join("compare");
    let out = pathvel(&[
        "simulate",
        "--task",
        "models/tasks/inadmissible_2link.toml",
        "--compare",
        "nominal,pvc,mpc,robust",
        "--json",
        "--out",
        cmp.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).expect("JSON");
    let names: Vec<&str> = rows.iter().map(|r| r["controller"].as_str().unwrap()).collect();
    assert_eq!(names, ["nominal", "pvc", "mpc", "robust"]);
    for r in &rows {
        for k in
            ["duration_s", "max_torque_violation_nm", "inadmissible_cycles", "max_tangential_error_mm", "solve_us_p99"]
        {
            assert!(r[k].is_number(), "{k} in {r}");
        }
    }
    assert!(rows[3]["max_torque_violation_nm"].as_f64().unwrap() <= 1e-6, "{}", rows[3]);
    assert!(std::fs::metadata(cmp.join("robust/sim_phase.png")).unwrap().len() > 1000);
    assert!(cmp.join("pvc/sim.csv").exists() && !cmp.join("pvc/sim_phase.png").exists());
    assert_fails_with(&["simulate", "--task", "models/tasks/wall_2link.toml", "--controller", "robust"], "walls");
    assert_fails_with(&["simulate", "--task", "models/tasks/wall_2link.toml", "--compare", "pvc,fast"], "fast");
    // A controller that cannot run the task is named and the exit status says so; the others'
    // results stand.
    let out = pathvel(&["simulate", "--task", "models/tasks/wall_2link.toml", "--compare", "nominal,robust", "--json"]);
    assert!(!out.status.success());
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(rows.len(), 1, "only nominal ran");
    assert_eq!(rows[0]["controller"], "nominal");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not run: robust") && err.contains("walls"), "{err}");
    assert_fails_with(&["simulate", "--task", "models/tasks/wall_2link.toml", "--compare", "robust"], "walls");
    let _ = std::fs::remove_dir_all(dir);
}

/// Without contact there is no contact figure: the deviation figure instead, and the tool path.
#[test]
fn simulate_without_contact_writes_the_deviation_figure() {
    let dir = tmp_dir("nocontact");
    let out = pathvel(&[
        "simulate",
        "--task",
        "models/tasks/line_2link.toml",
        "--controller",
        "pvc",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let files: Vec<String> =
        v["files"].as_array().expect("files").iter().map(|f| f.as_str().unwrap().to_string()).collect();
    assert!(files.iter().any(|f| f.ends_with("sim_deviation.png")), "{files:?}");
    assert!(!files.iter().any(|f| f.ends_with("sim_contact.png")), "{files:?}");
    for f in ["sim_deviation.png", "sim_path.png"] {
        assert!(std::fs::metadata(dir.join(f)).map(|m| m.len() > 1000).unwrap_or(false), "{f} written");
    }
    assert!(!dir.join("sim_contact.png").exists());
    let _ = std::fs::remove_dir_all(dir);
}

/// `plan --sample-period` must give a positive, finite period and a bounded number of samples;
/// nothing is written otherwise.
#[test]
fn plan_refuses_bad_sample_periods() {
    let dir = tmp_dir("badperiod");
    for p in ["nan", "-1", "0", "1e-12", "inf"] {
        let flag = format!("--sample-period={p}");
        assert_fails_with(
            &["plan", "--task", "models/tasks/line_2link.toml", &flag, "--out", dir.to_str().unwrap()],
            "--sample-period must be a positive number",
        );
    }
    assert!(!dir.join("reference.csv").exists(), "nothing written");
    let _ = std::fs::remove_dir_all(dir);
}

/// `pathvel check`: the path length is the task file's segment length, the start joints reach
/// the path start (planar forward kinematics of the 1 m + 1 m arm, computed here), every peak
/// stays within the planner's limits; on `line_ur5` it warns of the URDF velocity limits the task
/// leaves out, naming exactly the joints whose peak exceeds them.
#[test]
fn check_reports_the_task_against_its_limits() {
    let out = pathvel(&["check", "--task", "models/tasks/wall_2link.toml", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((r["path_length"].as_f64().unwrap() - 0.8).abs() < 1e-9, "{r}");
    let q: Vec<f64> = r["q_start"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let tip = [q[0].cos() + (q[0] + q[1]).cos(), q[0].sin() + (q[0] + q[1]).sin()];
    assert!((tip[0] - 1.2).abs() < 1e-6 && (tip[1] + 0.4).abs() < 1e-6, "{tip:?}");
    for j in r["joint"].as_array().unwrap() {
        assert!(j["peak_torque"].as_f64().unwrap() <= j["torque_limit"].as_f64().unwrap() * (1.0 + 1e-6), "{j}");
    }
    assert_eq!(r["warnings"].as_array().unwrap().len(), 0, "{r}");
    // The URDF's joint speed limits apply by default: line_ur5 plans within them (to 0.5 %: speeds
    // are constrained at the grid points) and warns of nothing.
    let out = pathvel(&["check", "--task", "models/tasks/line_ur5.toml", "--json"]);
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for j in r["joint"].as_array().unwrap() {
        let (peak, urdf) = (j["peak_speed"].as_f64().unwrap(), j["urdf_speed_limit"].as_f64().unwrap());
        assert_eq!(j["speed_limit"].as_f64(), Some(urdf), "{j}");
        assert!(peak <= urdf * 1.005, "{j}");
    }
    assert_eq!(r["warnings"].as_array().unwrap().len(), 0, "{r}");
    // Opted out by name, the plan is faster than the URDF allows, and `check` says which joints.
    let dir = tmp_dir("check");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(common::root().join("models/tasks/line_ur5.toml")).unwrap();
    let urdf = common::root().join("models/ur5.urdf");
    let text = text.replace("urdf = \"../ur5.urdf\"", &format!("urdf = {:?}", urdf.display().to_string()))
        + "\n[limits]\nuse_urdf_velocity = false\n";
    let file = dir.join("line_ur5_fast.toml");
    std::fs::write(&file, text).unwrap();
    let file = file.display().to_string();
    let out = pathvel(&["check", "--task", &file, "--json"]);
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let over: Vec<usize> = r["joint"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .filter(|(_, j)| j["peak_speed"].as_f64().unwrap() > j["urdf_speed_limit"].as_f64().unwrap_or(f64::INFINITY))
        .map(|(i, _)| i + 1)
        .collect();
    // Joints are numbered from 1 in messages, as the planner's are.
    let warned: Vec<usize> = r["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|w| w.as_str()?.strip_prefix("joint ")?.split_once(' ')?.0.parse().ok())
        .collect();
    assert!(!over.is_empty() && warned == over, "{over:?} vs {warned:?}: {r}");
    let text = String::from_utf8_lossy(&pathvel(&["check", "--task", &file]).stdout).into_owned();
    assert!(text.contains("use_urdf_velocity = false") && text.contains("shoulder_pan_joint"), "{text}");
    assert_fails_with(&["check", "--task", "models/tasks/missing.toml"], "cannot read");
}

/// `serve --cluster-key`: a missing or malformed key file is refused by name before anything
/// starts.
#[test]
fn serve_refuses_a_bad_cluster_key() {
    assert_fails_with(
        &["serve", "--cluster-key", "models/tasks/missing.key"],
        "--cluster-key models/tasks/missing.key: cannot read",
    );
    let dir = std::env::temp_dir().join(format!("pathvel-key-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.key");
    std::fs::write(&bad, "not hex\n").unwrap();
    let bad = bad.to_string_lossy().into_owned();
    assert_fails_with(&["serve", "--cluster-key", &bad], "expected 64 hex digits");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `model.identified`: an `identify` report as the controller's model. The model's masses become
/// the URDF's × the identified scale, the simulated robot stays the URDF's × `mass_scale`, and the
/// MPC's online model correction, which finds the 5 % mass error of the plain task, finds none left
/// with the identified model. A report that is missing or not one, and a network task naming a
/// file, are refused by name.
#[test]
fn an_identified_model_is_the_controllers_model() {
    let dir = tmp_dir("identified");
    let rel = "models/tasks/inadmissible_2link.toml";
    let out = pathvel(&["identify", "--task", rel, "--json", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let scale = report["mass_scale_identified"].as_f64().unwrap();
    assert!((scale * 0.95 - 1.0).abs() < 0.01, "identified {scale}, robot 1/0.95");

    let mut table: toml::Table = toml::from_str(&std::fs::read_to_string(root().join(rel)).unwrap()).unwrap();
    let model = table["model"].as_table_mut().unwrap();
    model.insert("urdf".into(), root().join("models/two_link_vertical.urdf").to_string_lossy().into_owned().into());
    let plain = dir.join("plain.toml");
    std::fs::write(&plain, toml::to_string(&table).unwrap()).unwrap();
    table["model"].as_table_mut().unwrap().insert("identified".into(), "identified.json".into());
    let ident = dir.join("ident.toml");
    std::fs::write(&ident, toml::to_string(&table).unwrap()).unwrap();

    let (p, i) = (pathvel::task::Task::from_file(&plain).unwrap(), pathvel::task::Task::from_file(&ident).unwrap());
    for (a, b) in p.model.joints.iter().zip(&i.model.joints) {
        assert!((b.body.mass - scale * a.body.mass).abs() <= 1e-12 * b.body.mass, "model mass × the identified scale");
    }
    for (a, b) in p.plant_model().joints.iter().zip(&i.plant_model().joints) {
        assert!((a.body.mass - b.body.mass).abs() <= 1e-12 * a.body.mass, "the robot is the same");
    }

    let kappa = |task: &std::path::Path| {
        let out = pathvel(&["simulate", "--task", task.to_str().unwrap(), "--controller", "mpc", "--json"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(s["finished"].as_bool().unwrap() && s["max_torque_violation_nm"].as_f64().unwrap() <= 1e-6, "{s}");
        s["model_correction"]["inertia_scale"].as_f64().unwrap()
    };
    let (k_plain, k_ident) = (kappa(&plain), kappa(&ident));
    eprintln!("estimated inertia scale: plain model {k_plain:.4}, identified model {k_ident:.4}");
    assert!((k_plain - 1.0 / 0.95).abs() < 0.01, "the plain model is 5 % light: {k_plain}");
    assert!((k_ident - 1.0).abs() < 0.01, "nothing left to correct: {k_ident}");

    let bad = dir.join("bad.toml");
    table["model"].as_table_mut().unwrap().insert("identified".into(), "missing.json".into());
    std::fs::write(&bad, toml::to_string(&table).unwrap()).unwrap();
    assert_fails_with(&["check", "--task", bad.to_str().unwrap()], "model.identified");
    table["model"].as_table_mut().unwrap().insert("identified".into(), "plain.toml".into());
    std::fs::write(&bad, toml::to_string(&table).unwrap()).unwrap();
    assert_fails_with(&["check", "--task", bad.to_str().unwrap()], "not an identify report");
    let remote = pathvel::commands::client::remote_task_text(&std::fs::read_to_string(&ident).unwrap()).unwrap();
    let err = pathvel::transport::session::RobotSession::from_toml("r", &remote, &pathvel::model::ModelStore::Builtin)
        .err()
        .expect("a network task naming a file is refused");
    assert!(err.detail.contains("may not name a file"), "{err:?}");
    let sent = pathvel::commands::client::with_identified_scale(&remote, scale).unwrap();
    let served = pathvel::transport::session::RobotSession::from_toml("r", &sent, &pathvel::model::ModelStore::Builtin);
    assert!(served.is_ok(), "the scale itself is accepted: {:?}", served.err());
    let _ = std::fs::remove_dir_all(&dir);
}
