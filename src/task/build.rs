//! Path building: the `[path]` section → the joint path `q(s)` (joint splines, or a Cartesian
//! curve mapped to joints by inverse kinematics), the Cartesian curve and its frame normal.

use super::schema::{PathKind, PathSection, PathSurfaceSection, TaskSpaceKind};
use super::validate::{FieldError, MAX_IK_NODES};
use crate::dynamics::{self, Workspace};
use crate::environment::Shape;
use crate::model::RobotModel;
use crate::path::{
    CartesianJointPath, Curve, EndCondition, FrameNormal, IkSolver, JointLinear, JointPath, JointSpline, PathError,
    PathFrame, Piecewise, Sampled, TaskSpace,
};
use nalgebra::{Matrix3, Vector3};
use std::sync::Arc;

/// IK node spacing along a Cartesian path when `path.ik_step` is not given \[m\].
pub const DEFAULT_IK_STEP: f64 = 0.002;

pub(super) fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// Why a path could not be built: a field, or the geometry on this robot.
pub(super) enum BuildError {
    Field(FieldError),
    Path(PathError),
}

impl From<FieldError> for BuildError {
    fn from(e: FieldError) -> Self {
        Self::Field(e)
    }
}

impl From<PathError> for BuildError {
    fn from(e: PathError) -> Self {
        Self::Path(e)
    }
}

/// The built path.
pub(super) struct Built {
    pub path: Arc<dyn JointPath>,
    pub curve: Option<Curve>,
    pub frame_normal: Option<FrameNormal>,
    pub arm_plane: Option<[Vector3<f64>; 2]>,
}

/// Builds the joint path of `[path]` on `model`.
pub(super) fn joint_path(model: &Arc<RobotModel>, p: &PathSection) -> Result<Built, BuildError> {
    let n = model.n_dof();
    match p.kind {
        PathKind::JointSpline | PathKind::JointLinear => {
            if p.surface.is_some() {
                return Err(FieldError::new("path.surface", "applies to Cartesian paths only").into());
            }
            let waypoints = need(&p.waypoints, "path.waypoints")?;
            let k = knots_or_uniform(&p.knots, waypoints.len());
            check_waypoints(waypoints, n).map_err(|d| FieldError::new("path.waypoints", d))?;
            let path: Arc<dyn JointPath> = if p.kind == PathKind::JointSpline {
                let end = p.end_condition.unwrap_or(EndCondition::NotAKnot);
                Arc::new(JointSpline::new(&k, waypoints, end)?)
            } else {
                Arc::new(JointLinear::new(&k, waypoints)?)
            };
            Ok(Built { path, curve: None, frame_normal: None, arm_plane: None })
        }
        _ => {
            let curve = cartesian_curve(p)?;
            let q_init = need(&p.q_init, "path.q_init")?;
            model.check_vector("q_init", q_init).map_err(|d| FieldError::new("path.q_init", d))?;
            let (mut task_space, mut normal) = task_space(model, p, q_init);
            if p.surface.is_some() && matches!(task_space, TaskSpace::Planar { .. }) {
                return Err(FieldError::new(
                    "path.surface",
                    "needs a spatial task (task_space = position or pose, and three impedance.stiffness entries); \
                     a planar task presses surfaces with environment.walls alone",
                )
                .into());
            }
            if let Some(surface) = &p.surface {
                normal = surface_normal(surface, &curve)?;
                if let TaskSpace::Pose { rotation } = &mut task_space {
                    // The tool axis (z) into the surface at the start: q_init's orientation
                    // turned by the smallest rotation that takes its z onto −n.
                    let n0 = PathFrame::at(&curve.eval(0.0), normal).r.column(1).into_owned();
                    *rotation = align_axis(rotation, &(-n0));
                }
            }
            let arm_plane = match &task_space {
                TaskSpace::Planar { e1, e2, .. } => Some([*e1, *e2]),
                _ => None,
            };
            let locks = p.lock_joints.clone().unwrap_or_else(|| IkSolver::default_locks(n, &task_space));
            let solver = IkSolver::new(model.clone(), task_space, &locks)?;
            let step = p.ik_step.unwrap_or(DEFAULT_IK_STEP);
            if !(step > 0.0 && step.is_finite()) {
                return Err(FieldError::new("path.ik_step", format!("must be positive, got {step}")).into());
            }
            let nodes = curve.length() / step;
            if nodes > MAX_IK_NODES as f64 {
                return Err(FieldError::new(
                    "path.ik_step",
                    format!(
                        "{step} m gives {nodes:.0} IK nodes on a {:.4} m path (at most {MAX_IK_NODES})",
                        curve.length()
                    ),
                )
                .into());
            }
            let follow = normal.is_curved_surface().then_some(normal);
            let jp = CartesianJointPath::with_frame(curve.clone(), solver, q_init, step, follow)?;
            Ok(Built { path: Arc::new(jp), curve: Some(curve), frame_normal: Some(normal), arm_plane })
        }
    }
}

/// `r` turned by the smallest rotation that takes its z axis onto the unit vector `target`.
fn align_axis(r: &Matrix3<f64>, target: &Vector3<f64>) -> Matrix3<f64> {
    let z = r.column(2).into_owned();
    match nalgebra::Rotation3::rotation_between(&z, target) {
        Some(turn) => turn.into_inner() * r,
        // Opposite axes: half a turn about the tool's x axis.
        None => r * nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI).into_inner(),
    }
}

/// Points of the curve checked against its surface.
const SURFACE_CHECKS: usize = 400;

/// The path frame of a curve on `[path.surface]`, after checking that the curve lies on it
/// (within 1e-6 m, and tangent to it: a plane's normal ⟂ every tangent).
fn surface_normal(surface: &PathSurfaceSection, curve: &Curve) -> Result<FrameNormal, BuildError> {
    let bad = |d: String| BuildError::Field(FieldError::new("path.surface", d));
    let positive = |r: f64| r > 0.0 && r.is_finite();
    let finite = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
    let unit = |v: [f64; 3], what: &str| {
        let v = v3(v);
        if finite(&[v.x, v.y, v.z]) && v.norm() > 1e-9 {
            Ok(v.normalize())
        } else {
            Err(bad(format!("{what} must be a finite non-zero vector")))
        }
    };
    // The frame's normal rule and the same surface as a contact shape (its outward normal and
    // the penetration of a point).
    let (normal, shape) = match *surface {
        PathSurfaceSection::Plane { point, normal } => {
            if !finite(&point) {
                return Err(bad("point must be finite".into()));
            }
            let n = unit(normal, "normal")?;
            (FrameNormal::Surface(n), Shape::Plane { point: v3(point), normal: n })
        }
        PathSurfaceSection::Sphere { center, radius } => {
            if !finite(&center) || !positive(radius) {
                return Err(bad(format!("needs a finite centre and a positive radius, got {radius}")));
            }
            (FrameNormal::Sphere { center: v3(center), radius }, Shape::Sphere { center: v3(center), radius })
        }
        PathSurfaceSection::Cylinder { point, axis, radius } => {
            if !finite(&point) || !positive(radius) {
                return Err(bad(format!("needs a finite axis point and a positive radius, got {radius}")));
            }
            let (point, axis) = (v3(point), unit(axis, "axis")?);
            (FrameNormal::Cylinder { point, axis, radius }, Shape::Cylinder { point, axis, radius })
        }
    };
    let length = curve.length();
    for k in 0..=SURFACE_CHECKS {
        let s = length * k as f64 / SURFACE_CHECKS as f64;
        let pt = curve.eval(s);
        let (n, depth) = shape.contact(&pt.p);
        let (off, tangent) = (-depth, pt.d1.dot(&n));
        if off.abs() > 1e-6 || tangent.abs() > 1e-6 {
            return Err(bad(format!(
                "the curve leaves the surface at s = {s:.4} m ({:.3e} m off it, its tangent {:.2e} along the normal)",
                off, tangent
            )));
        }
    }
    Ok(normal)
}

fn knots_or_uniform(knots: &Option<Vec<f64>>, n: usize) -> Vec<f64> {
    knots.clone().unwrap_or_else(|| (0..n).map(|k| k as f64 / (n.max(2) - 1) as f64).collect())
}

fn check_waypoints(w: &[Vec<f64>], n: usize) -> Result<(), String> {
    for (i, row) in w.iter().enumerate() {
        if row.len() != n {
            return Err(format!("waypoint {i} has {} entries, the model has {n} joints", row.len()));
        }
    }
    Ok(())
}

fn need<'a, T>(v: &'a Option<T>, name: &str) -> Result<&'a T, FieldError> {
    v.as_ref().ok_or_else(|| FieldError::new(name, "is required for this path kind"))
}

fn cartesian_curve(p: &PathSection) -> Result<Curve, BuildError> {
    if p.pitch.is_some() && p.kind != PathKind::Helix {
        return Err(FieldError::new("path.pitch", "applies to kind = helix only").into());
    }
    let need = |v: Option<[f64; 3]>, name: &str| {
        v.map(v3).ok_or_else(|| BuildError::Field(FieldError::new(name, "is required for this path kind")))
    };
    let path = |r: Result<Piecewise, PathError>| r.map(Curve::Piecewise).map_err(BuildError::Path);
    match p.kind {
        PathKind::Line => path(Piecewise::line(need(p.start, "path.start")?, need(p.end, "path.end")?)),
        PathKind::Arc => {
            let sweep = p.sweep_deg.ok_or_else(|| FieldError::new("path.sweep_deg", "is required for an arc"))?;
            let normal = p.normal.map(v3).unwrap_or_else(Vector3::z);
            path(Piecewise::arc(
                need(p.center, "path.center")?,
                need(p.start, "path.start")?,
                normal,
                sweep.to_radians(),
            ))
        }
        PathKind::Helix => {
            let sweep = p.sweep_deg.ok_or_else(|| FieldError::new("path.sweep_deg", "is required for a helix"))?;
            let pitch = p.pitch.ok_or_else(|| FieldError::new("path.pitch", "is required for a helix"))?;
            let axis = p.normal.map(v3).unwrap_or_else(Vector3::z);
            path(Piecewise::helix(
                need(p.center, "path.center")?,
                axis,
                need(p.start, "path.start")?,
                sweep.to_radians(),
                pitch,
            ))
        }
        PathKind::Polyline => {
            let pts = p.points.as_ref().ok_or_else(|| FieldError::new("path.points", "is required for a polyline"))?;
            let pts: Vec<Vector3<f64>> = pts.iter().map(|q| v3(*q)).collect();
            let blend = p.blend_radius.unwrap_or(0.0);
            match p.surface {
                // On a sphere: the points projected onto it, great circles between them.
                Some(PathSurfaceSection::Sphere { center, radius }) => {
                    path(Piecewise::sphere_polyline(v3(center), radius, &pts, blend))
                }
                _ => path(Piecewise::polyline(&pts, blend)),
            }
        }
        PathKind::Samples => {
            let samples =
                p.samples.as_ref().ok_or_else(|| FieldError::new("path.samples", "is required for kind = samples"))?;
            let (o, e1, e2) = match &p.samples_plane {
                Some(pl) => (v3(pl.origin), v3(pl.e1), v3(pl.e2)),
                None => (Vector3::zeros(), Vector3::x(), Vector3::y()),
            };
            Ok(Curve::Sampled(Sampled::new(samples, o, e1, e2)?))
        }
        PathKind::JointSpline | PathKind::JointLinear => Err(PathError::Invalid("not a Cartesian path".into()).into()),
    }
}

fn task_space(model: &RobotModel, ik: &PathSection, q_init: &[f64]) -> (TaskSpace, FrameNormal) {
    let n = model.n_dof();
    let kind = ik.task_space.unwrap_or(if n == 2 { TaskSpaceKind::Planar } else { TaskSpaceKind::Pose });
    let mut ws = Workspace::new(model);
    let pose = dynamics::tool_pose(model, &mut ws, q_init);
    match kind {
        TaskSpaceKind::Planar => {
            let (origin, e1, e2) = match &ik.plane {
                Some(p) => (v3(p.origin), v3(p.e1), v3(p.e2)),
                None => {
                    // Normal to the first joint axis at q_init, world axes completing it.
                    let jac = dynamics::jacobian(model, &mut ws, q_init);
                    let z = Vector3::new(jac[(3, 0)], jac[(4, 0)], jac[(5, 0)]);
                    let e1 = if z.x.abs() < 0.9 { (Vector3::x() - z * z.x).normalize() } else { Vector3::y() };
                    (Vector3::zeros(), e1, z.cross(&e1))
                }
            };
            let normal = e1.cross(&e2);
            (TaskSpace::Planar { origin, e1, e2 }, FrameNormal::InPlane(normal))
        }
        TaskSpaceKind::Position | TaskSpaceKind::Pose => {
            let rot: Matrix3<f64> = pose.rotation.to_rotation_matrix().into_inner();
            let normal = ik.plane.as_ref().map(|p| v3(p.e1).cross(&v3(p.e2))).unwrap_or_else(Vector3::z);
            let ts = if kind == TaskSpaceKind::Pose { TaskSpace::Pose { rotation: rot } } else { TaskSpace::Position };
            (ts, FrameNormal::InPlane(normal))
        }
    }
}
