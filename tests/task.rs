//! The task file: every size a task can set has an upper bound and an error naming the field,
//! string choices are enumerations (a wrong one is named with the choices), and model files are
//! read only when they are regular files of bounded size.

mod common;

use pathvel::task::Task;

/// A valid planar task; `extra` adds sections (and `path` lines) to it.
fn task_with(path_extra: &str, extra: &str) -> Result<Task, String> {
    let text = format!(
        "[model]\nurdf = \"../two_link_planar.urdf\"\n[path]\nkind = \"line\"\nstart = [1.2, -0.2, 0.0]\n\
         end = [1.2, 0.2, 0.0]\nq_init = [0.75, -1.83]\n{path_extra}\n{extra}\n"
    );
    Task::from_toml(&text, "t.toml", &common::root().join("models/tasks")).map_err(|e| e.to_string())
}

#[test]
fn the_base_task_is_valid() {
    let t = task_with("", "").unwrap();
    assert_eq!(t.model.n_dof(), 2);
}

#[test]
fn every_size_field_is_bounded_by_name() {
    let cases = [
        ("", "[planner]\ngrid = 100000000", "planner.grid"),
        ("", "[controller]\nmvc_grid = 100000000", "controller.mvc_grid"),
        ("", "[controller]\nhorizon = 100000", "controller.horizon"),
        ("", "[controller]\nmax_sqp_iterations = 1000000", "controller.max_sqp_iterations"),
        ("", "[controller]\nmax_qp_iterations = 4000000000", "controller.max_qp_iterations"),
        ("", "[rates]\nmax_time_s = 1e9", "rates.max_time_s"),
        ("", "[rates]\nmax_time_s = 3000.0\ncontrol_hz = 100000.0", "rates.max_time_s"),
        ("", "[rates]\nsettle_s = 600.0\ncontrol_hz = 100000.0", "rates.settle_s"),
        ("", "[rates]\nsim_substeps = 100000", "rates.sim_substeps"),
        ("", "[identify]\nduration_s = 1e6", "identify.duration_s"),
        ("ik_step = 1e-9", "", "path.ik_step"),
        ("ik_step = 0.0", "", "path.ik_step"),
    ];
    for (path, extra, field) in cases {
        let err = task_with(path, extra).expect_err(field);
        assert!(err.contains(&format!("`{field}`")), "{field}: {err}");
    }
    let walls: String = (0..65)
        .map(|_| "[[environment.walls]]\npoint = [1.0, 0.0, 0.0]\nnormal = [-1.0, 0.0, 0.0]\nstiffness = 5.0\n")
        .collect();
    let err = task_with("", &walls).unwrap_err();
    assert!(err.contains("`environment.walls`"), "{err}");
}

#[test]
fn string_choices_are_enumerations() {
    for (extra, bad, choice) in [
        ("[planner]\nmethod = \"fast\"", "fast", "reach"),
        ("[controller]\nkind = \"magic\"", "magic", "mpc"),
        ("[controller]\ninadmissible = \"pray\"", "pray", "decelerate"),
    ] {
        let err = task_with("", extra).unwrap_err();
        assert!(err.contains(bad) && err.contains(choice), "{extra}: {err}");
    }
    let err = task_with("task_space = \"joint\"", "").unwrap_err();
    assert!(err.contains("joint") && err.contains("planar"), "{err}");
    // The documented spellings parse.
    let t =
        task_with("task_space = \"planar\"", "[controller]\nkind = \"pvc\"\ninadmissible = \"decelerate\"").unwrap();
    assert_eq!(t.raw.controller.kind, Some(pathvel::task::ControllerKind::Pvc));
    assert_eq!(t.raw.controller.inadmissible, Some(pathvel::control::InadmissiblePolicy::Decelerate));
}

#[test]
fn model_files_must_be_regular_and_bounded() {
    let text = |urdf: &str| {
        format!(
            "[model]\nurdf = \"{urdf}\"\n[path]\nkind = \"line\"\nstart = [1.2, -0.2, 0.0]\nend = [1.2, 0.2, 0.0]\n\
             q_init = [0.75, -1.83]\n"
        )
    };
    // A device that never ends: refused before a byte is read.
    let err = Task::from_toml(&text("/dev/zero"), "t.toml", &common::root()).unwrap_err().to_string();
    assert!(err.contains("not a regular file"), "{err}");
    // A file beyond the cap: refused after reading at most the cap.
    let big = std::env::temp_dir().join(format!("pathvel-big-{}.urdf", std::process::id()));
    std::fs::write(&big, vec![b' '; (pathvel::model::MAX_URDF_BYTES + 1) as usize]).unwrap();
    let err = Task::from_toml(&text(big.to_str().unwrap()), "t.toml", &common::root()).unwrap_err().to_string();
    let _ = std::fs::remove_file(&big);
    assert!(err.contains("larger than"), "{err}");
    // The same for task files.
    let err = Task::from_file("/dev/zero").unwrap_err().to_string();
    assert!(err.contains("not a regular file"), "{err}");
}

/// Limits are finite and positive: an infinite torque, speed or acceleration limit is refused by
/// name (omitting the key is how a task has no speed or acceleration limit), so no planner
/// returns a meaningless time-optimal duration for an unbounded robot.
#[test]
fn limits_must_be_finite() {
    for (extra, field) in [
        ("[limits]\ntorque = [inf, inf]", "limits.torque"),
        ("[limits]\ntorque = [10.0, nan]", "limits.torque"),
        ("[limits]\njoint_velocity = [inf, 1.0]", "limits.joint_velocity"),
        ("[limits]\njoint_acceleration = [1.0, -1.0]", "limits.joint_acceleration"),
    ] {
        let err = task_with("", extra).expect_err(field);
        assert!(err.contains(&format!("`{field}`")) && err.contains("finite and positive"), "{field}: {err}");
    }
}
