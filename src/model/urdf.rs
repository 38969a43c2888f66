//! URDF → [`RobotModel`]: chain extraction, fixed-joint merging and validation.

use super::{
    pose_from_xyz_rpy, BodyInertia, Friction, Joint, JointCache, JointKind, JointLimits, ModelError, RobotModel,
    STANDARD_GRAVITY,
};
use nalgebra::{Isometry3, Matrix3, Point3, SymmetricEigen, Vector3};
use std::collections::{HashMap, HashSet};

/// One start tag of the raw XML: its name and attributes.
struct Tag<'a> {
    name: &'a str,
    attrs: &'a str,
    closes: bool,
    self_closing: bool,
}

fn strip_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(start) = rest.find("<!--") {
        out.push_str(&rest[..start]);
        match rest[start..].find("-->") {
            Some(end) => rest = &rest[start + end + 3..],
            None => return out,
        }
    }
    out.push_str(rest);
    out
}

fn tags(text: &str) -> impl Iterator<Item = Tag<'_>> {
    text.split('<').skip(1).filter_map(|chunk| {
        let end = chunk.find('>')?;
        let body = &chunk[..end];
        if body.starts_with('?') || body.starts_with('!') {
            return None;
        }
        let closes = body.starts_with('/');
        let body = body.trim_start_matches('/');
        let self_closing = body.ends_with('/');
        let body = body.trim_end_matches('/');
        let (name, attrs) = body.split_once(char::is_whitespace).unwrap_or((body, ""));
        Some(Tag { name, attrs, closes, self_closing })
    })
}

fn attr<'a>(attrs: &'a str, key: &str) -> Option<&'a str> {
    for quote in ['"', '\''] {
        let pat = format!("{key}={quote}");
        let mut from = 0;
        while let Some(pos) = attrs[from..].find(&pat) {
            let at = from + pos;
            let boundary = at == 0 || attrs[..at].ends_with(char::is_whitespace);
            let start = at + pat.len();
            if boundary {
                let len = attrs[start..].find(quote)?;
                return Some(&attrs[start..start + len]);
            }
            from = start;
        }
    }
    None
}

/// What the raw XML says that urdf-rs hides: which links have an `<inertial>` element
/// and the literal joint types.
struct RawFacts {
    links_with_inertial: HashSet<String>,
    joint_types: Vec<(String, String)>,
}

fn raw_facts(text: &str) -> RawFacts {
    let text = strip_comments(text);
    let mut links_with_inertial = HashSet::new();
    let mut joint_types = Vec::new();
    let mut current_link: Option<String> = None;
    for tag in tags(&text) {
        match (tag.name, tag.closes) {
            ("link", false) => {
                let name = attr(tag.attrs, "name").unwrap_or_default().to_string();
                current_link = if tag.self_closing { None } else { Some(name) };
            }
            ("link", true) => current_link = None,
            ("inertial", false) => {
                if let Some(l) = &current_link {
                    links_with_inertial.insert(l.clone());
                }
            }
            ("joint", false) if current_link.is_none() => {
                // `<joint>` inside `<transmission>` has no type; skip those.
                if let Some(ty) = attr(tag.attrs, "type") {
                    joint_types.push((attr(tag.attrs, "name").unwrap_or_default().to_string(), ty.to_string()));
                }
            }
            _ => {}
        }
    }
    RawFacts { links_with_inertial, joint_types }
}

/// Parses URDF text into a serial-chain model. `file` names the source in errors.
///
/// # Errors
/// See [`RobotModel::from_urdf_file`].
pub fn parse_urdf(text: &str, file: &str, tool_link: Option<&str>) -> Result<RobotModel, ModelError> {
    let invalid = |element: String, detail: String| ModelError::Invalid { file: file.to_string(), element, detail };
    let facts = raw_facts(text);
    for (name, ty) in &facts.joint_types {
        match ty.as_str() {
            "revolute" | "continuous" | "prismatic" | "fixed" => {}
            "floating" | "planar" | "spherical" => {
                return Err(invalid(
                    format!("joint \"{name}\""),
                    format!("joint type \"{ty}\" is not supported (serial chains of revolute, continuous, prismatic and fixed joints only)"),
                ))
            }
            other => return Err(invalid(format!("joint \"{name}\""), format!("unknown joint type \"{other}\""))),
        }
    }
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| ModelError::Parse { file: file.to_string(), detail: e.to_string() })?;
    if robot.links.is_empty() {
        return Err(invalid("robot".into(), "no <link> elements".into()));
    }

    let links: HashMap<&str, &urdf_rs::Link> = robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    let mut has_parent: HashSet<&str> = HashSet::new();
    for j in &robot.joints {
        for end in [&j.parent.link, &j.child.link] {
            if !links.contains_key(end.as_str()) {
                return Err(invalid(format!("joint \"{}\"", j.name), format!("refers to unknown link \"{end}\"")));
            }
        }
        if !has_parent.insert(j.child.link.as_str()) {
            return Err(invalid(format!("link \"{}\"", j.child.link), "is the child of more than one joint".into()));
        }
        children.entry(j.parent.link.as_str()).or_default().push(j);
        check_joint_numbers(j).map_err(|d| invalid(format!("joint \"{}\"", j.name), d))?;
    }
    for l in &robot.links {
        check_link_numbers(l).map_err(|d| invalid(format!("link \"{}\"", l.name), d))?;
    }
    let roots: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).filter(|n| !has_parent.contains(n)).collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => return Err(invalid("robot".into(), "the joints form a cycle: no root link".into())),
        many => return Err(invalid("robot".into(), format!("several root links ({}): not one tree", many.join(", ")))),
    };

    // Does the subtree below `link` contain a moving joint?
    fn moves(link: &str, children: &HashMap<&str, Vec<&urdf_rs::Joint>>) -> bool {
        children.get(link).is_some_and(|js| {
            js.iter().any(|j| j.joint_type != urdf_rs::JointType::Fixed || moves(&j.child.link, children))
        })
    }
    // Does the subtree below `link` contain `target`?
    fn contains(link: &str, target: &str, children: &HashMap<&str, Vec<&urdf_rs::Joint>>) -> bool {
        link == target
            || children.get(link).is_some_and(|js| js.iter().any(|j| contains(&j.child.link, target, children)))
    }
    if let Some(tool) = tool_link {
        if !links.contains_key(tool) {
            return Err(invalid(format!("link \"{tool}\""), "the tool link is not in the file".into()));
        }
    }

    // Walk the chain from the root: at each link take the one branch that moves (or leads
    // to the tool); side branches must be rigid and are merged into the current body.
    let mut joints: Vec<Joint> = Vec::new();
    let mut to_link = Isometry3::identity(); // current link frame in the last joint frame (or base)
    let mut link = root;
    loop {
        let here = links[link];
        if let Some(j) = joints.last_mut() {
            let body = link_body(here, &to_link);
            j.body = j.body.merged(&body);
        }
        let kids: &[&urdf_rs::Joint] = children.get(link).map(|v| v.as_slice()).unwrap_or(&[]);
        let at_tool = tool_link == Some(link);
        let moving: Vec<&urdf_rs::Joint> = kids
            .iter()
            .copied()
            .filter(|j| j.joint_type != urdf_rs::JointType::Fixed || moves(&j.child.link, &children))
            .collect();
        let next: Option<&urdf_rs::Joint> = if at_tool {
            if let Some(j) = moving.first() {
                return Err(invalid(
                    format!("link \"{link}\""),
                    format!("joint \"{}\" moves beyond the tool link", j.name),
                ));
            }
            None
        } else if let Some(t) = tool_link {
            kids.iter().copied().find(|j| contains(&j.child.link, t, &children))
        } else {
            match (moving.as_slice(), kids) {
                ([one], _) => Some(*one),
                ([], []) => None,
                ([], [one]) => Some(*one),
                ([], _) => {
                    return Err(invalid(
                        format!("link \"{link}\""),
                        "several rigid leaf branches: name the tool link".into(),
                    ))
                }
                (many, _) => {
                    return Err(invalid(
                        format!("link \"{link}\""),
                        format!(
                            "the tree branches into several moving chains (joints {}): not a serial chain",
                            many.iter().map(|j| j.name.as_str()).collect::<Vec<_>>().join(", ")
                        ),
                    ))
                }
            }
        };
        // Rigid side branches carry mass; a moving side branch is not a serial chain.
        for side in kids.iter().filter(|j| next.is_none_or(|n| n.name != j.name)) {
            if side.joint_type != urdf_rs::JointType::Fixed || moves(&side.child.link, &children) {
                return Err(invalid(
                    format!("link \"{link}\""),
                    format!("joint \"{}\" starts a second moving branch: not a serial chain", side.name),
                ));
            }
            if let Some(j) = joints.last_mut() {
                let mut stack = vec![(*side, to_link)];
                while let Some((sj, parent_pose)) = stack.pop() {
                    let pose = parent_pose * origin(sj);
                    j.body = j.body.merged(&link_body(links[sj.child.link.as_str()], &pose));
                    for c in children.get(sj.child.link.as_str()).into_iter().flatten() {
                        stack.push((c, pose));
                    }
                }
            }
        }
        // The tool: either named, or the leaf where a fixed-only chain (possibly empty) ends.
        let Some(joint) = next else {
            if joints.is_empty() {
                return Err(invalid("robot".into(), "no moving joint".into()));
            }
            break;
        };
        match joint.joint_type {
            urdf_rs::JointType::Fixed => {
                to_link *= origin(joint);
            }
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous | urdf_rs::JointType::Prismatic => {
                let axis = Vector3::from(joint.axis.xyz.0);
                let norm = axis.norm();
                if !(norm > 1e-12) {
                    return Err(invalid(format!("joint \"{}\"", joint.name), "axis has zero length".into()));
                }
                let continuous = joint.joint_type == urdf_rs::JointType::Continuous;
                let lim = &joint.limit;
                if !(lim.effort > 0.0) {
                    return Err(invalid(
                        format!("joint \"{}\"", joint.name),
                        format!("<limit effort> must be positive, got {}", lim.effort),
                    ));
                }
                let velocity = if lim.velocity > 0.0 { lim.velocity } else { f64::INFINITY };
                let (lower, upper) = if continuous || lim.lower >= lim.upper {
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    (lim.lower, lim.upper)
                };
                let friction = joint
                    .dynamics
                    .as_ref()
                    .map(|d| Friction { viscous: d.damping, coulomb: d.friction })
                    .unwrap_or_default();
                if friction.viscous < 0.0 || friction.coulomb < 0.0 {
                    return Err(invalid(
                        format!("joint \"{}\"", joint.name),
                        "<dynamics damping friction> must not be negative".into(),
                    ));
                }
                let placement = to_link * origin(joint);
                let axis = axis / norm;
                joints.push(Joint {
                    name: joint.name.clone(),
                    link: joint.child.link.clone(),
                    kind: if joint.joint_type == urdf_rs::JointType::Prismatic {
                        JointKind::Prismatic
                    } else {
                        JointKind::Revolute
                    },
                    placement,
                    axis,
                    limits: JointLimits { lower, upper, effort: lim.effort, velocity },
                    friction,
                    body: BodyInertia::zero(),
                    cache: JointCache::new(&placement, &axis),
                });
                to_link = Isometry3::identity();
            }
            ref other => {
                return Err(invalid(
                    format!("joint \"{}\"", joint.name),
                    format!("joint type {other:?} is not supported"),
                ))
            }
        }
        link = joint.child.link.as_str();
    }
    if let Some(t) = tool_link {
        if link != t {
            return Err(invalid(format!("link \"{t}\""), "the tool link is not on the chain".into()));
        }
    }
    for (k, j) in joints.iter().enumerate() {
        // A moving body must carry mass, or M(q) is singular.
        let last_moves = joints[k..].iter().any(|b| b.body.mass > 0.0);
        if !last_moves || (k + 1 == joints.len() && j.body.mass <= 0.0 && j.body.inertia_com.norm() == 0.0) {
            let why = if facts.links_with_inertial.contains(&j.link) {
                "has zero mass and nothing after it moves with mass"
            } else {
                "has no <inertial> element and nothing after it carries mass"
            };
            return Err(invalid(format!("link \"{}\"", j.link), format!("moved by joint \"{}\", {why}", j.name)));
        }
    }
    Ok(RobotModel {
        name: robot.name.clone(),
        source: None,
        base_link: root.to_string(),
        tool_link: link.to_string(),
        joints,
        tool: to_link,
        gravity: STANDARD_GRAVITY,
    })
}

fn origin(j: &urdf_rs::Joint) -> Isometry3<f64> {
    pose_from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0)
}

/// The link's inertial, expressed in the frame `pose` (the link frame's placement in it).
fn link_body(link: &urdf_rs::Link, pose: &Isometry3<f64>) -> BodyInertia {
    let i = &link.inertial;
    let frame = pose * pose_from_xyz_rpy(i.origin.xyz.0, i.origin.rpy.0);
    let r = frame.rotation.to_rotation_matrix();
    let r = r.matrix();
    let inertia = Matrix3::new(
        i.inertia.ixx,
        i.inertia.ixy,
        i.inertia.ixz, //
        i.inertia.ixy,
        i.inertia.iyy,
        i.inertia.iyz, //
        i.inertia.ixz,
        i.inertia.iyz,
        i.inertia.izz,
    );
    BodyInertia { mass: i.mass.value, com: (frame * Point3::origin()).coords, inertia_com: r * inertia * r.transpose() }
}

fn finite(what: &str, v: &[f64]) -> Result<(), String> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(format!("{what} is not finite ({x})")),
        None => Ok(()),
    }
}

fn check_joint_numbers(j: &urdf_rs::Joint) -> Result<(), String> {
    finite("<origin xyz>", &j.origin.xyz.0)?;
    finite("<origin rpy>", &j.origin.rpy.0)?;
    if j.joint_type != urdf_rs::JointType::Fixed {
        finite("<axis xyz>", &j.axis.xyz.0)?;
        let l = &j.limit;
        for (name, v) in [("effort", l.effort), ("velocity", l.velocity)] {
            if v.is_nan() {
                return Err(format!("<limit {name}> is NaN"));
            }
        }
        if l.lower.is_nan() || l.upper.is_nan() {
            return Err("<limit lower/upper> is NaN".into());
        }
        if let Some(d) = &j.dynamics {
            finite("<dynamics damping friction>", &[d.damping, d.friction])?;
        }
    }
    Ok(())
}

fn check_link_numbers(l: &urdf_rs::Link) -> Result<(), String> {
    let i = &l.inertial;
    finite("<inertial><origin xyz>", &i.origin.xyz.0)?;
    finite("<inertial><origin rpy>", &i.origin.rpy.0)?;
    finite("<mass value>", &[i.mass.value])?;
    let t = &i.inertia;
    finite("<inertia>", &[t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz])?;
    if i.mass.value < 0.0 {
        return Err(format!("<mass value> is negative ({})", i.mass.value));
    }
    let m = Matrix3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
    let eig = SymmetricEigen::new(m).eigenvalues;
    let scale = m.norm().max(1e-300);
    if eig.iter().any(|&e| e < -1e-9 * scale) {
        return Err(format!(
            "<inertia> is not positive semi-definite (eigenvalues {:.3e}, {:.3e}, {:.3e})",
            eig[0], eig[1], eig[2]
        ));
    }
    Ok(())
}
