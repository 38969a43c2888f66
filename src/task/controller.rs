//! The task file's controller sections: `[controller]` (which controller, PVC's policy, the
//! MPC's settings), `[robust]` and `[identify]`, and the controller kinds. Every key is
//! optional; [`crate::setup::settings`] turns them into the modules' settings.

use crate::control::InadmissiblePolicy;
use serde::Deserialize;
use std::fmt;
use std::str::FromStr;

/// Which path-velocity controller closes the loop (`controller.kind`, `--controller`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Follows the offline plan, ignoring the torque limits.
    Nominal,
    /// Instantaneous PVC.
    Pvc,
    /// Predictive PVC: sequential QP over a horizon.
    Mpc,
    /// Cahill's robust time-optimal tracking: computed torque, `C_wc`.
    Robust,
}

impl FromStr for ControllerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "nominal" => Ok(Self::Nominal),
            "pvc" => Ok(Self::Pvc),
            "mpc" => Ok(Self::Mpc),
            "robust" => Ok(Self::Robust),
            other => Err(format!("unknown controller \"{other}\" (nominal, pvc, mpc, robust)")),
        }
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Nominal => "nominal",
            Self::Pvc => "pvc",
            Self::Mpc => "mpc",
            Self::Robust => "robust",
        })
    }
}

/// `[controller]`: settings of the path-velocity controllers (PVC, MPC). Every key is
/// optional; the MPC's defaults are [`crate::mpc::MpcSettings::default`].
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    /// The controller the service runs for this task (default `mpc`).
    #[serde(default)]
    pub kind: Option<ControllerKind>,
    /// Prediction horizon K (MPC).
    #[serde(default)]
    pub horizon: Option<usize>,
    /// PVC's policy for inadmissible limits (default `least_violation`).
    #[serde(default)]
    pub inadmissible: Option<InadmissiblePolicy>,
    /// MPC stage length \[s\].
    #[serde(default)]
    pub step_s: Option<f64>,
    /// MPC speed-tracking weight.
    #[serde(default)]
    pub w_speed: Option<f64>,
    /// MPC input weight.
    #[serde(default)]
    pub w_input: Option<f64>,
    /// MPC input-rate weight.
    #[serde(default)]
    pub w_rate: Option<f64>,
    /// MPC exact-penalty weight of the torque slack.
    #[serde(default)]
    pub slack_penalty: Option<f64>,
    /// MPC quadratic slack weight.
    #[serde(default)]
    pub slack_quadratic: Option<f64>,
    /// MPC: extra share of the inertial torque counted at predicted stages.
    #[serde(default)]
    pub inertia_margin: Option<f64>,
    /// MPC: share of the torque limits the caps keep free where they cannot brake.
    #[serde(default)]
    pub cap_torque_margin: Option<f64>,
    /// MPC: first stage length \[s\] (0 or absent: the control period).
    #[serde(default)]
    pub first_step_s: Option<f64>,
    /// MPC: growth factor of consecutive stage lengths.
    #[serde(default)]
    pub step_growth: Option<f64>,
    /// MPC: fraction of the torque limits kept free at the predicted stages.
    #[serde(default)]
    pub torque_margin: Option<f64>,
    /// MPC: share of the maximum-velocity-curve speed kept free.
    #[serde(default)]
    pub mvc_margin: Option<f64>,
    /// MPC: SQP iterations per cycle at most.
    #[serde(default)]
    pub max_sqp_iterations: Option<usize>,
    /// MPC: SQP step tolerance \[m/s²\].
    #[serde(default)]
    pub sqp_tolerance: Option<f64>,
    /// MPC: the re-rolled plan's torque excess (relative) that calls for another SQP iteration.
    #[serde(default)]
    pub sqp_excess_tolerance: Option<f64>,
    /// MPC: one second-order correction step after the last QP (interior point only).
    #[serde(default)]
    pub second_order_correction: Option<bool>,
    /// MPC: the prediction's longest integration sub-step \[s\].
    #[serde(default)]
    pub max_substep_s: Option<f64>,
    /// MPC: time budget per cycle \[µs\].
    #[serde(default)]
    pub time_budget_us: Option<f64>,
    /// OSQP absolute tolerance.
    #[serde(default)]
    pub eps_abs: Option<f64>,
    /// OSQP relative tolerance.
    #[serde(default)]
    pub eps_rel: Option<f64>,
    /// OSQP iterations per QP at most.
    #[serde(default)]
    pub max_qp_iterations: Option<u32>,
    /// OSQP iterations between rho adaptations.
    #[serde(default)]
    pub rho_interval: Option<u32>,
    /// OSQP's Ruiz scaling iterations.
    #[serde(default)]
    pub osqp_scaling: Option<u32>,
    /// OSQP's initial rho.
    #[serde(default)]
    pub osqp_rho: Option<f64>,
    /// Largest primal residual of an OSQP iterate that ran out of iterations and is still used.
    #[serde(default)]
    pub accept_residual: Option<f64>,
    /// Intervals of the MPC's maximum-velocity-curve table.
    #[serde(default)]
    pub mvc_grid: Option<usize>,
    /// MPC: progress reward.
    #[serde(default)]
    pub w_progress: Option<f64>,
    /// MPC: the caps are read at the estimated inertia scale × (1 + this).
    #[serde(default)]
    pub cap_margin: Option<f64>,
    /// MPC: `first_order` (default) or `zero_order`.
    #[serde(default)]
    pub linearization: Option<crate::mpc::Linearization>,
    /// MPC: `ipm` (default) or `osqp`.
    #[serde(default)]
    pub qp_solver: Option<crate::mpc::QpSolver>,
    /// MPC: interior-point iterations per QP at most.
    #[serde(default)]
    pub ipm_iterations: Option<usize>,
    /// MPC: torque rows per stage and side.
    #[serde(default)]
    pub torque_rows: Option<usize>,
    /// MPC: estimate the robot's deviation from the model online.
    #[serde(default)]
    pub estimate: Option<bool>,
    /// MPC: forgetting horizon of the estimate \[s\].
    #[serde(default)]
    pub estimate_time_s: Option<f64>,
}

/// `[robust]`: Cahill's robust time-optimal tracking; every key optional (defaults:
/// [`crate::robust::RobustSettings::default`]).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustSection {
    /// Joint tracking tolerance ε \[rad\].
    #[serde(default)]
    pub tolerance_rad: Option<f64>,
    /// Design runs before the reported run.
    #[serde(default)]
    pub iterations: Option<usize>,
    /// Computed-torque gain of the first run \[1/s²\].
    #[serde(default)]
    pub initial_kp: Option<f64>,
    /// Half-width of the compensation envelope \[samples\].
    #[serde(default)]
    pub envelope_samples: Option<usize>,
    /// Table step of `C_wc` \[m\].
    #[serde(default)]
    pub cwc_ds: Option<f64>,
    /// Share of each torque limit held back besides the envelope.
    #[serde(default)]
    pub torque_margin: Option<f64>,
}

/// `[identify]`: the identification experiments; every key optional (defaults:
/// [`crate::identify::IdentSettings::new`]).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifySection {
    /// Low-pass cut-off \[rad/s\].
    #[serde(default)]
    pub cutoff_rad_s: Option<f64>,
    /// Length of each experiment \[s\].
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// Scale of the slow trajectory \[rad\].
    #[serde(default)]
    pub slow_amplitude_rad: Option<f64>,
    /// Scale of the fast trajectory \[rad\].
    #[serde(default)]
    pub fast_amplitude_rad: Option<f64>,
    /// PD gains of the experiments' law.
    #[serde(default)]
    pub kp: Option<Vec<f64>>,
    /// Derivative gains of the experiments' law.
    #[serde(default)]
    pub kv: Option<Vec<f64>>,
}
