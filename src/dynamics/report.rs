//! What `pathvel dynamics` reports: every quantity of docs/mathematics.md §1 at one state
//! `(q, qd, qdd)`, with the JSON keys users' scripts rely on (`tau`, `friction`,
//! `mass_matrix`, `bias`, `gravity`, `tool_position`, `jacobian`).

use super::{self as dynamics, Workspace, Wrench};
use crate::model::RobotModel;
use nalgebra::Vector3;
use serde::Serialize;

/// Dynamics of one state.
#[derive(Debug, Clone, Serialize)]
pub struct DynamicsReport {
    /// Robot name.
    pub model: String,
    /// Joint names in chain order.
    pub joints: Vec<String>,
    /// Joint positions \[rad or m\].
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Joint accelerations.
    pub qdd: Vec<f64>,
    /// Rigid-body inverse dynamics `M qdd + C qd + G`, without friction \[N m\].
    pub tau: Vec<f64>,
    /// Friction torque `Fv qd + Fs sgn(qd)` \[N m\].
    pub friction: Vec<f64>,
    /// `tau − Jᵀ f_ext` when an external wrench was given \[N m\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau_external: Option<Vec<f64>>,
    /// `M(q)`, row-major \[kg m²\].
    pub mass_matrix: Vec<Vec<f64>>,
    /// `C(q, qd) qd + G(q)` \[N m\].
    pub bias: Vec<f64>,
    /// `G(q)` \[N m\].
    pub gravity: Vec<f64>,
    /// Tool position, world frame \[m\].
    pub tool_position: [f64; 3],
    /// Tool orientation, row-major rotation matrix.
    pub tool_rotation: [[f64; 3]; 3],
    /// Geometric Jacobian of the tool point, rows `[vx vy vz wx wy wz]`, world axes.
    pub jacobian: Vec<Vec<f64>>,
    /// `J̇ q̇`, the tool's acceleration at `qdd = 0`.
    pub jdot_qdot: [f64; 6],
}

/// Computes the report; `qd`, `qdd` default to zeros.
///
/// # Errors
/// A wrong number of entries or a non-finite value, named.
pub fn dynamics_report(
    model: &RobotModel,
    q: &[f64],
    qd: Option<&[f64]>,
    qdd: Option<&[f64]>,
    wrench: Option<&Wrench>,
) -> Result<DynamicsReport, String> {
    let n = model.n_dof();
    let zeros = vec![0.0; n];
    let qd = qd.unwrap_or(&zeros);
    let qdd = qdd.unwrap_or(&zeros);
    model.check_vector("q", q)?;
    model.check_vector("qd", qd)?;
    model.check_vector("qdd", qdd)?;
    if let Some(w) = wrench {
        if w.force.iter().chain(w.torque.iter()).any(|v| !v.is_finite()) {
            return Err("the external wrench is not finite".into());
        }
    }
    let mut ws = Workspace::new(model);
    let tau = dynamics::rnea(model, &mut ws, q, qd, qdd, None).as_slice().to_vec();
    let tau_external = wrench.map(|w| dynamics::rnea(model, &mut ws, q, qd, qdd, Some(w)).as_slice().to_vec());
    let mut friction = vec![0.0; n];
    dynamics::friction(model, qd, &mut friction);
    let mass = dynamics::crba(model, &mut ws, q);
    let mass_matrix = (0..n).map(|r| (0..n).map(|c| mass[(r, c)]).collect()).collect();
    let bias = dynamics::bias(model, &mut ws, q, qd).as_slice().to_vec();
    let gravity = dynamics::gravity(model, &mut ws, q).as_slice().to_vec();
    let pose = dynamics::tool_pose(model, &mut ws, q);
    let rot = pose.rotation.to_rotation_matrix();
    let jac = dynamics::jacobian(model, &mut ws, q);
    let jacobian = (0..6).map(|r| (0..n).map(|c| jac[(r, c)]).collect()).collect();
    let a = dynamics::jdot_qdot(model, &mut ws, q, qd);
    let p: Vector3<f64> = pose.translation.vector;
    Ok(DynamicsReport {
        model: model.name.clone(),
        joints: model.joint_names().iter().map(|s| s.to_string()).collect(),
        q: q.to_vec(),
        qd: qd.to_vec(),
        qdd: qdd.to_vec(),
        tau,
        friction,
        tau_external,
        mass_matrix,
        bias,
        gravity,
        tool_position: [p.x, p.y, p.z],
        tool_rotation: std::array::from_fn(|r| std::array::from_fn(|c| rot[(r, c)])),
        jacobian,
        jdot_qdot: std::array::from_fn(|k| a[k]),
    })
}
