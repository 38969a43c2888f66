//! `pathvel dynamics`: the rigid-body dynamics of a model at one state.

use crate::dynamics::report::{dynamics_report, DynamicsReport};
use crate::dynamics::Wrench;
use crate::model::RobotModel;
use nalgebra::Vector3;
use std::path::Path;

/// Loads the model (with an optional tool link) and reports its dynamics at `(q, q̇, q̈)`
/// (defaults zero) with an optional tool force `fx,fy,fz` or wrench `fx,fy,fz,mx,my,mz`.
///
/// # Errors
/// An unreadable model, wrong lengths, non-finite numbers, a force of neither 3 nor 6 numbers.
pub fn dynamics_command(
    model: &Path,
    tool: Option<&str>,
    q: &[f64],
    qd: Option<&[f64]>,
    qdd: Option<&[f64]>,
    force: Option<&[f64]>,
) -> Result<DynamicsReport, String> {
    let model = RobotModel::from_urdf_file_with_tool(model, tool).map_err(|e| e.to_string())?;
    let wrench = match force {
        None => None,
        Some([fx, fy, fz]) => Some(Wrench::force(Vector3::new(*fx, *fy, *fz))),
        Some([fx, fy, fz, mx, my, mz]) => {
            Some(Wrench { force: Vector3::new(*fx, *fy, *fz), torque: Vector3::new(*mx, *my, *mz) })
        }
        Some(other) => return Err(format!("--force takes 3 or 6 numbers, got {}", other.len())),
    };
    dynamics_report(&model, q, qd, qdd, wrench.as_ref())
}
