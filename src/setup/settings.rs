//! The task's sections as the controllers' and experiments' settings: each section's keys
//! override the module's defaults, then the module validates (errors name the file and key).

use crate::identify::{self, IdentRun, IdentSettings};
use crate::impedance::ImpedanceSettings;
use crate::mpc::MpcSettings;
use crate::robust::RobustSettings;
use crate::task::Task;

/// The impedance settings of a task.
pub fn impedance_settings(task: &Task) -> ImpedanceSettings {
    let imp = &task.raw.impedance;
    let mut s = ImpedanceSettings::critically_damped(imp.stiffness.clone(), imp.mass.clone());
    if let Some(d) = &imp.damping {
        s.damping = d.clone();
    }
    s.normal_offset = imp.normal_offset;
    s.rotational_stiffness = imp.rotational_stiffness;
    s.null_damping = imp.null_damping;
    s.null_stiffness = imp.null_stiffness;
    s.joint_limit_margin = imp.joint_limit_margin;
    s.joint_limit_stiffness = imp.joint_limit_stiffness;
    s
}

/// The MPC settings of a task: defaults, overridden by `[controller]`.
///
/// # Errors
/// A message naming an invalid key.
pub fn mpc_settings(task: &Task) -> Result<MpcSettings, String> {
    let c = &task.raw.controller;
    let mut s = MpcSettings::default();
    macro_rules! set {
        ($($f:ident => $g:ident),*) => { $( if let Some(v) = c.$f { s.$g = v; } )* };
    }
    set!(horizon => horizon, step_s => step, w_speed => w_speed, w_input => w_input, w_rate => w_rate,
        slack_penalty => slack_penalty, slack_quadratic => slack_quadratic, inertia_margin => inertia_margin, torque_margin => torque_margin,
        mvc_margin => mvc_margin, max_sqp_iterations => max_sqp_iterations, sqp_tolerance => sqp_tolerance,
        sqp_excess_tolerance => sqp_excess_tolerance, second_order_correction => second_order_correction,
        eps_abs => eps_abs, eps_rel => eps_rel, max_qp_iterations => max_qp_iterations,
        rho_interval => rho_interval, osqp_scaling => osqp_scaling, osqp_rho => osqp_rho,
        accept_residual => accept_residual, mvc_grid => mvc_grid, w_progress => w_progress,
        cap_margin => cap_margin, linearization => linearization, qp_solver => qp_solver,
        ipm_iterations => ipm_iterations, torque_rows => torque_rows, estimate => estimate,
        estimate_time_s => estimate_time_s, first_step_s => first_step, step_growth => step_growth,
        cap_torque_margin => cap_torque_margin);
    s.time_budget_us = c.time_budget_us.or(s.time_budget_us);
    s.max_substep_s = c.max_substep_s.or(s.max_substep_s);
    s.validate().map_err(|e| format!("{}: [controller]: {e}", task.file.display()))?;
    Ok(s)
}

/// The robust settings of a task: defaults, overridden by `[robust]`.
///
/// # Errors
/// A message naming an invalid key.
pub fn robust_settings(task: &Task) -> Result<RobustSettings, String> {
    let sec = &task.raw.robust;
    let d = RobustSettings::default();
    let s = RobustSettings {
        tolerance_rad: sec.tolerance_rad.unwrap_or(d.tolerance_rad),
        iterations: sec.iterations.unwrap_or(d.iterations),
        initial_kp: sec.initial_kp.unwrap_or(d.initial_kp),
        envelope_samples: sec.envelope_samples.unwrap_or(d.envelope_samples),
        cwc_ds: sec.cwc_ds.unwrap_or(d.cwc_ds),
        torque_margin: sec.torque_margin.unwrap_or(d.torque_margin),
    };
    let (s0, sf) = task.path.range();
    s.validate(sf - s0).map_err(|e| format!("{}: {e}", task.file.display()))?;
    Ok(s)
}

/// The identification settings of a task: Cahill's defaults at the task's control period,
/// overridden by `[identify]`.
///
/// # Errors
/// A message naming an invalid key.
pub fn identify_settings(task: &Task) -> Result<IdentSettings, String> {
    let sec = &task.raw.identify;
    let mut s = IdentSettings::new(task.period());
    s.cutoff_rad_s = sec.cutoff_rad_s.unwrap_or(s.cutoff_rad_s);
    s.duration_s = sec.duration_s.unwrap_or(s.duration_s);
    s.slow_amplitude_rad = sec.slow_amplitude_rad.unwrap_or(s.slow_amplitude_rad);
    s.fast_amplitude_rad = sec.fast_amplitude_rad.unwrap_or(s.fast_amplitude_rad);
    s.kp = sec.kp.clone();
    s.kv = sec.kv.clone();
    s.validate(task.model.n_dof()).map_err(|e| format!("{}: {e}", task.file.display()))?;
    Ok(s)
}

/// Runs the identification experiments on the task's true robot (see [`identify::identify`]).
///
/// # Errors
/// A message for bad `[identify]` settings.
pub fn identify_task(task: &Task, progress: Option<&mut dyn FnMut(&str)>) -> Result<IdentRun, String> {
    let s = identify_settings(task)?;
    let plant = task.plant_model();
    let (_, sensors) = super::environment(task);
    let q0 = super::start_joints(task);
    let bench = identify::Bench {
        task: &task.name,
        model: task.model.as_ref(),
        plant: &plant,
        sensors,
        q0: &q0,
        tau_max: &task.limits.torque,
        substeps: task.raw.rates.sim_substeps,
        mass_scale: task.raw.model.mass_scale,
    };
    identify::identify(&bench, &s, progress).map_err(|e| format!("{}: {e}", task.file.display()))
}
