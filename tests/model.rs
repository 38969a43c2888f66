//! Model loading: shipped models, and bad model files (tests/data/bad_models/) that must
//! give a clear error naming the file and the element, never a panic.

mod common;

use common::{model, root, MODELS};
use pathvel::model::{JointKind, RobotModel};

#[test]
fn shipped_models_load_with_limits_and_tools() {
    for (name, tool) in MODELS {
        let m = model(name);
        assert_eq!(m.tool_link, tool);
        assert!(m.joints.iter().all(|j| j.kind == JointKind::Revolute));
        assert!(m.joints.iter().all(|j| j.limits.effort > 0.0 && j.limits.velocity > 0.0));
        assert!(m.total_mass() > 0.0);
    }
    assert_eq!(model("two_link_planar").effort_limits(), vec![10.0, 10.0]);
    assert_eq!(model("ur5").effort_limits(), vec![150.0, 150.0, 150.0, 28.0, 28.0, 28.0]);
    assert_eq!(model("panda").effort_limits(), vec![87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]);
    // The Panda's Coulomb friction comes from <dynamics friction>.
    assert!(model("panda").joints.iter().all(|j| j.friction.coulomb > 0.1));
}

#[test]
fn a_named_tool_link_must_be_on_the_chain() {
    let path = root().join("models/ur5.urdf");
    let m = RobotModel::from_urdf_file_with_tool(&path, Some("wrist_3_link")).unwrap();
    assert_eq!(m.tool_link, "wrist_3_link");
    let err = RobotModel::from_urdf_file_with_tool(&path, Some("no_such_link")).unwrap_err().to_string();
    assert!(err.contains("no_such_link"), "{err}");
    let err = RobotModel::from_urdf_file_with_tool(&path, Some("upper_arm_link")).unwrap_err().to_string();
    assert!(err.contains("beyond the tool"), "{err}");
}

#[test]
fn bad_model_files_name_file_and_element() {
    let cases = [
        ("missing_inertial", "link \"arm\"", "no <inertial>"),
        ("non_serial", "link \"base\"", "serial chain"),
        ("unknown_joint_type", "joint \"twist\"", "unknown joint type \"screw\""),
        ("floating_joint", "joint \"free\"", "not supported"),
        ("nan_mass", "link \"heavy\"", "not finite"),
        ("nan_origin", "joint \"elbow\"", "not finite"),
        ("negative_inertia", "link \"odd\"", "positive semi-definite"),
        ("no_effort_limit", "joint \"weak\"", "effort"),
        ("unknown_link", "joint \"j1\"", "unknown link \"ghost\""),
        ("malformed_xml", "malformed_xml.urdf", "not a valid URDF"),
    ];
    for (file, element, detail) in cases {
        let path = root().join(format!("tests/data/bad_models/{file}.urdf"));
        let err = RobotModel::from_urdf_file(&path).expect_err(file).to_string();
        assert!(err.contains(&format!("{file}.urdf")), "{file}: error names the file: {err}");
        assert!(err.contains(element), "{file}: error names {element}: {err}");
        assert!(err.contains(detail), "{file}: error says {detail}: {err}");
    }
    let err = RobotModel::from_urdf_file(root().join("tests/data/bad_models/absent.urdf")).unwrap_err().to_string();
    assert!(err.contains("absent.urdf") && err.contains("cannot read"), "{err}");
}
