//! `pathvel check`: what a task asks of its robot, before anything runs — the path length, the
//! start configuration the inverse kinematics gives on `q_init`'s branch, the offline plan's peak
//! joint speeds, torques and tool speed against every limit (the task's and the URDF's), the
//! joints' travel against their position limits, and warnings for what the other commands would
//! trip over (URDF velocity limits not applied, a start at a joint limit, a path the closed-loop
//! commands cannot run, a controller the service cannot serve).

use crate::path::JointPoint;
use crate::setup;
use crate::task::Task;
use serde::Serialize;
use std::path::Path;

/// One joint's figures.
#[derive(Debug, Clone, Serialize)]
pub struct JointCheck {
    /// URDF joint name.
    pub name: String,
    /// At the path start \[rad or m\].
    pub q_start: f64,
    /// Smallest and largest position along the path \[rad or m\].
    pub q_range: [f64; 2],
    /// URDF position limits (`null`: none, a continuous joint).
    pub position_limits: Option<[f64; 2]>,
    /// Peak |q̇| of the offline plan \[rad/s or m/s\].
    pub peak_speed: f64,
    /// The speed limit the planner applied (`null`: none).
    pub speed_limit: Option<f64>,
    /// The URDF's velocity limit (`null`: none given).
    pub urdf_speed_limit: Option<f64>,
    /// Peak |τ| of the offline plan \[N m or N\].
    pub peak_torque: f64,
    /// The torque limit \[N m or N\].
    pub torque_limit: f64,
}

/// What `pathvel check` reports.
#[derive(Debug, Clone, Serialize)]
pub struct CheckReport {
    /// Task name.
    pub task: String,
    /// Joints of the model.
    pub joints: usize,
    /// Path length (Cartesian: arc length \[m\]; joint space: the parameter range).
    pub path_length: f64,
    /// Whether the path is Cartesian (else a joint-space path: computed torque along it in closed loop).
    pub cartesian: bool,
    /// The joints at the path start (inverse kinematics on `q_init`'s branch) \[rad\].
    pub q_start: Vec<f64>,
    /// The offline plan's status and duration \[s\].
    pub plan_status: String,
    /// See `plan_status`.
    pub plan_duration_s: f64,
    /// Peak tool speed of the plan (σ̇ on a Cartesian path) \[m/s\].
    pub peak_tool_speed_m_s: Option<f64>,
    /// The tool-speed limit (`null`: none).
    pub tool_speed_limit_m_s: Option<f64>,
    /// Per joint.
    pub joint: Vec<JointCheck>,
    /// Things to look at.
    pub warnings: Vec<String>,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// Checks a task file.
///
/// # Errors
/// The task's own error (an invalid file) or a plan that cannot be made at all.
pub fn check_command(file: &Path) -> Result<CheckReport, String> {
    let task = Task::from_file(file).map_err(|e| e.to_string())?;
    let plan = setup::plan_for(&task)?;
    let n = task.model.n_dof();
    let (s0, sf) = task.path.range();
    let mut jp = JointPoint::zeros(n);
    let (mut lo, mut hi, mut speed) = (vec![f64::INFINITY; n], vec![f64::NEG_INFINITY; n], vec![0.0f64; n]);
    for (k, &s) in plan.s.iter().enumerate() {
        task.path.eval(s, &mut jp);
        let sd = plan.b[k].max(0.0).sqrt();
        for i in 0..n {
            lo[i] = lo[i].min(jp.q[i]);
            hi[i] = hi[i].max(jp.q[i]);
            speed[i] = speed[i].max((jp.dq[i] * sd).abs());
        }
    }
    let mut torque = vec![0.0f64; n];
    for tau in &plan.tau {
        for i in 0..n {
            torque[i] = torque[i].max(tau[i].abs());
        }
    }
    let q_start = setup::start_joints(&task);
    let mut warnings = Vec::new();
    let joint: Vec<JointCheck> = (0..n)
        .map(|i| {
            let j = &task.model.joints[i];
            let l = j.limits;
            let position_limits = (l.lower.is_finite() && l.upper.is_finite()).then_some([l.lower, l.upper]);
            let speed_limit = finite(task.limits.joint_velocity[i]);
            let urdf_speed_limit = finite(l.velocity).filter(|v| *v > 0.0);
            if let Some([a, b]) = position_limits {
                if lo[i] < a || hi[i] > b {
                    warnings.push(format!(
                        "joint {} ({}) travels [{:.4}, {:.4}] beyond its URDF limits [{a:.4}, {b:.4}] (the planners refuse the path)",
                        i + 1,
                        j.name,
                        lo[i],
                        hi[i]
                    ));
                } else if (q_start[i] - a).abs() < 1e-3 || (b - q_start[i]).abs() < 1e-3 {
                    warnings.push(format!("joint {} ({}) starts at its limit: q = {:.4}", i + 1, j.name, q_start[i]));
                }
            }
            if let (None, Some(v)) = (speed_limit, urdf_speed_limit) {
                if speed[i] > v {
                    warnings.push(format!(
                        "joint {} ({}): the plan reaches {:.3} rad/s, beyond the URDF's velocity limit {v:.3}, which the task does not apply (limits.use_urdf_velocity = false; remove it to apply the URDF's limits)",
                        i + 1,
                        j.name,
                        speed[i]
                    ));
                }
            }
            JointCheck {
                name: j.name.clone(),
                q_start: q_start[i],
                q_range: [lo[i], hi[i]],
                position_limits,
                peak_speed: speed[i],
                speed_limit,
                urdf_speed_limit,
                peak_torque: torque[i],
                torque_limit: task.limits.torque[i],
            }
        })
        .collect();
    let cartesian = task.curve.is_some();
    if !cartesian && !crate::setup::environment(&task).0.is_empty() {
        warnings.push(
            "a joint-space path with contact surfaces: plan works, the closed loop (computed torque along the joint path, free motion) refuses contact"
                .into(),
        );
    }
    if let Err(e) = crate::transport::session::controller_kind(&task) {
        warnings.push(format!("serve: {e}"));
    }
    let status = plan.status.to_string();
    if status != "solved" {
        warnings.push(format!("the offline plan is {status}"));
    }
    let peak_tool = cartesian.then(|| plan.b.iter().fold(0.0f64, |m, b| m.max(b.max(0.0).sqrt())));
    Ok(CheckReport {
        task: task.name.clone(),
        joints: n,
        path_length: sf - s0,
        cartesian,
        q_start,
        plan_status: status,
        plan_duration_s: plan.duration,
        peak_tool_speed_m_s: peak_tool,
        tool_speed_limit_m_s: finite(task.limits.tool_speed),
        joint,
        warnings,
    })
}
