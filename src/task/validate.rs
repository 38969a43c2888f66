//! Validation of a task's values: ranges, signs, dimensions — and an upper bound on every size a
//! task can set (grids, horizons, times, iteration counts), so that no task file can exhaust
//! the memory or the time of the process that reads it. Every error names its field.

use super::build::v3;
use super::schema::{LimitsSection, PathKind, PlannerSection, TaskFile};
use crate::model::RobotModel;
use crate::plan::Limits;
use std::fmt;

/// Most bytes of a task file read \[B\].
pub const MAX_TASK_BYTES: u64 = 1 << 20;
/// Most planner grid intervals (`planner.grid`).
pub const MAX_GRID: usize = 100_000;
/// Most intervals of the MPC's maximum-velocity-curve table (`controller.mvc_grid`).
pub const MAX_MVC_GRID: usize = 100_000;
/// Most IK nodes along a Cartesian path (path length / `path.ik_step`).
pub const MAX_IK_NODES: usize = 200_000;
/// Most control cycles of a run (`rates.max_time_s` and `rates.settle_s` × `rates.control_hz`);
/// the log of a run is reserved for them.
pub const MAX_CYCLES: f64 = 1_000_000.0;
/// Longest run \[s\] (`rates.max_time_s`).
pub const MAX_TIME_S: f64 = 3600.0;
/// Most SQP iterations per cycle (`controller.max_sqp_iterations`).
pub const MAX_SQP_ITERATIONS: usize = 100;
/// Most QP iterations per solve (`controller.max_qp_iterations`).
pub const MAX_QP_ITERATIONS: u32 = 100_000;
/// Most contact surfaces (`environment.walls`, `spheres` and `cylinders` together).
pub const MAX_WALLS: usize = 64;
/// Largest friction coefficient of a contact surface.
pub const MAX_FRICTION: f64 = 2.0;
/// Longest identification experiment \[s\] (`identify.duration_s`).
pub const MAX_IDENTIFY_S: f64 = 600.0;

/// A field with an invalid value.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    /// Dotted field name, e.g. `limits.torque`.
    pub field: String,
    /// What is wrong.
    pub detail: String,
}

impl FieldError {
    /// `field`: `detail`.
    pub fn new(field: &str, detail: impl Into<String>) -> Self {
        Self { field: field.into(), detail: detail.into() }
    }
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.detail)
    }
}

type Check = Result<(), FieldError>;

fn bad(field: &str, detail: String) -> Check {
    Err(FieldError::new(field, detail))
}

fn positive_vec(name: &str, v: &[f64], n: usize) -> Check {
    if v.len() != n {
        return bad(name, format!("has {} entries, the model has {n} joints", v.len()));
    }
    if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
        return bad(name, format!("entry {i} must be finite and positive (omit a limit to have none), got {}", v[i]));
    }
    Ok(())
}

fn positive_scale(name: &str, v: Option<f64>) -> Result<f64, FieldError> {
    match v {
        None => Ok(1.0),
        Some(x) if x.is_finite() && x > 0.0 => Ok(x),
        Some(x) => Err(FieldError::new(name, format!("must be positive, got {x}"))),
    }
}

/// `model.*` beyond the URDF: the plant's deviation.
pub(super) fn model_section(raw: &TaskFile, n: usize) -> Check {
    for (name, v) in
        [("model.plant_viscous", &raw.model.plant_viscous), ("model.plant_coulomb", &raw.model.plant_coulomb)]
    {
        if let Some(v) = v {
            if v.len() != n || v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                return bad(name, format!("needs {n} finite entries ≥ 0, got {v:?}"));
            }
        }
    }
    Ok(())
}

/// `[limits]` resolved against the model (URDF defaults, scales).
pub(super) fn resolve_limits(l: &LimitsSection, model: &RobotModel) -> Result<Limits, FieldError> {
    let n = model.n_dof();
    let torque = l.torque.clone().unwrap_or_else(|| model.effort_limits());
    positive_vec("limits.torque", &torque, n)?;
    let ts = positive_scale("limits.torque_scale", l.torque_scale)?;
    let mut vel = match (&l.joint_velocity, l.use_urdf_velocity) {
        (Some(v), _) => {
            positive_vec("limits.joint_velocity", v, n)?;
            v.clone()
        }
        (None, None | Some(true)) => model.velocity_limits(),
        (None, Some(false)) => vec![f64::INFINITY; n],
    };
    let vs = positive_scale("limits.velocity_scale", l.velocity_scale)?;
    vel.iter_mut().for_each(|v| *v *= vs);
    let acc = match &l.joint_acceleration {
        Some(a) => {
            positive_vec("limits.joint_acceleration", a, n)?;
            a.clone()
        }
        None => vec![f64::INFINITY; n],
    };
    let tool_speed = match l.tool_speed {
        None => f64::INFINITY,
        Some(v) if v > 0.0 => v,
        Some(v) => return Err(FieldError::new("limits.tool_speed", format!("must be positive, got {v}"))),
    };
    Ok(Limits {
        torque: torque.iter().map(|t| t * ts).collect(),
        joint_velocity: vel,
        joint_acceleration: acc,
        tool_speed,
    })
}

/// `[planner]`.
pub(super) fn planner(p: &PlannerSection) -> Check {
    if !(p.torque_fraction > 0.0 && p.torque_fraction <= 1.0) {
        return bad("planner.torque_fraction", format!("must be in (0, 1], got {}", p.torque_fraction));
    }
    if p.grid < 2 || p.grid > MAX_GRID {
        return bad("planner.grid", format!("must be between 2 and {MAX_GRID}, got {}", p.grid));
    }
    for (name, v) in [
        ("planner.gamma_energy", p.gamma_energy),
        ("planner.gamma_rate", p.gamma_rate),
        ("planner.start_speed", p.start_speed),
        ("planner.end_speed", p.end_speed),
    ] {
        if !(v >= 0.0 && v.is_finite()) {
            return bad(name, format!("must be finite and ≥ 0, got {v}"));
        }
    }
    Ok(())
}

/// `[environment]`, `[impedance]`, `[rates]`, `[controller]`, `[robust]`, `[identify]`: ranges
/// and size bounds (the controllers' own settings validate their semantics).
pub(super) fn rest(raw: &TaskFile) -> Check {
    let e = &raw.environment;
    if e.walls.len() > MAX_WALLS {
        return bad("environment.walls", format!("{} walls, at most {MAX_WALLS}", e.walls.len()));
    }
    let count = e.walls.len() + e.spheres.len() + e.cylinders.len();
    if count > MAX_WALLS {
        return bad(
            "environment",
            format!("{count} contact surfaces (walls, spheres, cylinders), at most {MAX_WALLS}"),
        );
    }
    let finite3 = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
    // Spring, damper and friction of each surface, named by its place.
    let spring = |f: &dyn Fn(&str) -> String, k: f64, d: f64, mu: f64| -> Check {
        if !(k >= 0.0 && k.is_finite()) {
            return bad(&f("stiffness"), format!("must be ≥ 0, got {k}"));
        }
        if !(d >= 0.0 && d.is_finite()) {
            return bad(&f("damping"), format!("must be ≥ 0, got {d}"));
        }
        if !((0.0..=MAX_FRICTION).contains(&mu)) {
            return bad(&f("friction"), format!("must be in [0, {MAX_FRICTION}], got {mu}"));
        }
        Ok(())
    };
    let radius = |f: &dyn Fn(&str) -> String, r: f64| -> Check {
        if r > 0.0 && r.is_finite() {
            Ok(())
        } else {
            bad(&f("radius"), format!("must be positive and finite, got {r}"))
        }
    };
    for (i, w) in e.walls.iter().enumerate() {
        let f = |s: &str| format!("environment.walls[{i}].{s}");
        if v3(w.normal).norm() < 1e-9 || !finite3(&w.normal) {
            return bad(&f("normal"), "must be a non-zero finite vector".into());
        }
        if !finite3(&w.point) {
            return bad(&f("point"), "must be finite".into());
        }
        spring(&f, w.stiffness, w.damping, w.friction)?;
    }
    for (i, b) in e.spheres.iter().enumerate() {
        let f = |s: &str| format!("environment.spheres[{i}].{s}");
        if !finite3(&b.center) {
            return bad(&f("center"), "must be finite".into());
        }
        radius(&f, b.radius)?;
        spring(&f, b.stiffness, b.damping, b.friction)?;
    }
    for (i, c) in e.cylinders.iter().enumerate() {
        let f = |s: &str| format!("environment.cylinders[{i}].{s}");
        if !finite3(&c.point) {
            return bad(&f("point"), "must be finite".into());
        }
        if v3(c.axis).norm() < 1e-9 || !finite3(&c.axis) {
            return bad(&f("axis"), "must be a non-zero finite vector".into());
        }
        radius(&f, c.radius)?;
        spring(&f, c.stiffness, c.damping, c.friction)?;
    }
    for (name, v) in [
        ("environment.force_filter_s", e.force_filter_s),
        ("environment.force_noise_n", e.force_noise_n),
        ("environment.encoder_resolution", e.encoder_resolution),
    ] {
        if !(v >= 0.0 && v.is_finite()) {
            return bad(name, format!("must be finite and ≥ 0, got {v}"));
        }
    }
    let imp = &raw.impedance;
    let dims = imp.stiffness.len();
    if !(2..=3).contains(&dims) {
        return bad("impedance.stiffness", format!("needs 2 (planar) or 3 entries, got {dims}"));
    }
    for (name, v) in [("impedance.stiffness", &imp.stiffness), ("impedance.mass", &imp.mass)] {
        if v.len() != dims || v.iter().any(|x| !(*x > 0.0) || !x.is_finite()) {
            return bad(name, format!("needs {dims} positive entries, got {v:?}"));
        }
    }
    if let Some(d) = &imp.damping {
        if d.len() != dims || d.iter().any(|x| !(*x >= 0.0) || !x.is_finite()) {
            return bad("impedance.damping", format!("needs {dims} entries ≥ 0, got {d:?}"));
        }
    }
    if !imp.normal_offset.is_finite() {
        return bad("impedance.normal_offset", "must be finite".into());
    }
    let ji = &raw.joint_impedance;
    if ji.stiffness.is_some() || ji.damping.is_some() {
        if !matches!(raw.path.kind, PathKind::JointSpline | PathKind::JointLinear) {
            return bad(
                "joint_impedance",
                "applies to joint-space paths (joint_spline, joint_linear) only; a Cartesian path runs the [impedance] law"
                    .into(),
            );
        }
        for (name, v) in [("joint_impedance.stiffness", &ji.stiffness), ("joint_impedance.damping", &ji.damping)] {
            if let Some(v) = v {
                if v.len() > 64 || !v.iter().all(|k| *k > 0.0 && *k <= 1e6) {
                    return bad(name, format!("needs one entry in (0, 1e6] per joint, got {v:?}"));
                }
            }
        }
    }
    let r = &raw.rates;
    if !(r.control_hz > 0.0 && r.control_hz <= 100_000.0) {
        return bad("rates.control_hz", format!("must be in (0, 100000], got {}", r.control_hz));
    }
    if r.sim_substeps == 0 || r.sim_substeps > 1000 {
        return bad("rates.sim_substeps", format!("must be 1..=1000, got {}", r.sim_substeps));
    }
    if !(r.settle_s >= 0.0 && r.settle_s <= 600.0) {
        return bad("rates.settle_s", format!("must be in [0, 600], got {}", r.settle_s));
    }
    if r.settle_s * r.control_hz > MAX_CYCLES {
        return bad("rates.settle_s", format!("{} s at {} Hz exceeds {MAX_CYCLES} cycles", r.settle_s, r.control_hz));
    }
    if !(imp.rotational_stiffness > 0.0 && imp.rotational_stiffness.is_finite()) {
        return bad("impedance.rotational_stiffness", "must be positive".into());
    }
    if !(imp.null_damping >= 0.0 && imp.null_damping.is_finite()) {
        return bad("impedance.null_damping", "must be finite and ≥ 0".into());
    }
    if !(imp.null_stiffness >= 0.0 && imp.null_stiffness.is_finite()) {
        return bad("impedance.null_stiffness", "must be finite and ≥ 0".into());
    }
    if !(0.0..0.5).contains(&imp.joint_limit_margin) {
        return bad("impedance.joint_limit_margin", format!("must be in [0, 0.5), got {}", imp.joint_limit_margin));
    }
    if !(imp.joint_limit_stiffness >= 0.0 && imp.joint_limit_stiffness.is_finite()) {
        return bad("impedance.joint_limit_stiffness", "must be finite and ≥ 0".into());
    }
    if !(r.max_time_s > 0.0 && r.max_time_s.is_finite()) {
        return bad("rates.max_time_s", format!("must be positive, got {}", r.max_time_s));
    }
    if r.max_time_s > MAX_TIME_S || r.max_time_s * r.control_hz > MAX_CYCLES {
        return bad(
            "rates.max_time_s",
            format!(
                "{} s at {} Hz: at most {MAX_TIME_S} s and {MAX_CYCLES} control cycles (the run's log is reserved for them)",
                r.max_time_s, r.control_hz
            ),
        );
    }
    let c = &raw.controller;
    if let Some(k) = c.horizon {
        let max = crate::mpc::MAX_HORIZON;
        if k == 0 || k > max {
            return bad("controller.horizon", format!("must be 1..={max}, got {k}"));
        }
    }
    if let Some(g) = c.mvc_grid {
        if g > MAX_MVC_GRID {
            return bad("controller.mvc_grid", format!("must be at most {MAX_MVC_GRID}, got {g}"));
        }
    }
    if let Some(k) = c.max_sqp_iterations {
        if k > MAX_SQP_ITERATIONS {
            return bad("controller.max_sqp_iterations", format!("must be at most {MAX_SQP_ITERATIONS}, got {k}"));
        }
    }
    if let Some(k) = c.max_qp_iterations {
        if k > MAX_QP_ITERATIONS {
            return bad("controller.max_qp_iterations", format!("must be at most {MAX_QP_ITERATIONS}, got {k}"));
        }
    }
    if let Some(d) = raw.identify.duration_s {
        if d > MAX_IDENTIFY_S {
            return bad("identify.duration_s", format!("must be at most {MAX_IDENTIFY_S} s, got {d}"));
        }
    }
    Ok(())
}
