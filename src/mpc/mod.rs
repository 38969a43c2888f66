//! Predictive path velocity control (docs/mathematics.md §7; Jia et al. 2023, "predictive
//! velocity control and impedance control", Fig. 8): a receding-horizon sequential QP that
//! keeps the joint torques within limits along the whole horizon, so the path speed drops
//! *before* the instantaneous limits of §6 would become inadmissible — while going as fast as
//! the robot allows.
//!
//! Each cycle, from the measured `ξ_0 = (σ, σ̇, q, q̇, F)`:
//! 1. the model correction ([`estimate`]) takes the robot's response to the last torque;
//! 2. warm start: the previous plan shifted by the elapsed time (first cycle: the speed cap
//!    followed from the measured state);
//! 3. the rollout ([`predict::Rollout`]) of the robot side's impedance law on the corrected
//!    model: every stage's torque map `τ = β1 u + β2`, and (first-order linearisation) its
//!    sensitivities `∂τ/∂σ`, `∂τ/∂σ̇` along the path, so the QP sees how an earlier input moves
//!    every later stage's torques;
//! 4. the QP ([`ocp`]: state `(σ, σ̇, u_prev)` scaled to O(1), inputs `(u, s_τ, s_c)`): reward
//!    progress (`−Σ σ̇`), penalise input and input rate, keep each stage's linearised torques
//!    of the tightest joints within their limits (softened by an exact-penalty slack `s_τ`
//!    in fractions of the limits), `σ̇ ≥ 0`, `σ ≤ σ_f` and the speed at every stage end below
//!    the cap of [`caps`] (soft, `s_c`) — solved by the Riccati interior point of [`ipm`]
//!    (or OSQP, [`qp`]);
//! 5. repeat 3–4 up to `max_sqp_iterations` (1: real-time iteration) times, each further round
//!    only while the nonlinear re-rollout of the plan exceeds a torque limit at some stage (the
//!    sensitivities of the first linearisation are kept: Gauss–Newton with a frozen Jacobian) —
//!    at most a fixed amount of work per cycle;
//! 6. the second-order correction (first-order rows, interior point): the plan re-rolled on
//!    the nonlinear model, each torque row's residual beyond its linearisation lowers the row's
//!    bound, and the solution moves by its first-order response to that shift (the Newton system
//!    at the last iterate solved with and without it, [`ipm::Ipm::correct`]) — the later
//!    stages' predicted torques back on their limits for one rollout, one factorisation and two
//!    back-substitutions;
//! 7. apply `u_0`, projected onto the exact instantaneous bounds at `ξ_0` when those are
//!    admissible (the QP's stage-0 rows are the same constraint, to the solver's accuracy).
//!
//! The end approach is planned: the position constraint makes the QP brake at the limit to
//! stop at `σ_f`; once the stop fits within one stage, the exact constant deceleration
//! `σ̈ = −σ̇²/(2(σ_f − σ))` (within the bounds) lands the reference on `σ_f`. Failures (a
//! non-finite prediction, input or solution; OSQP's infeasibility) fall back, in this order, to
//! the shifted previous plan, the PVC clamp of the nominal, and maximal admissible
//! deceleration; the status is then `fallback`. The next cycle starts afresh.
//!
//! `linearization = "zero_order"` keeps each stage's torque rows at their predicted state
//! without the sensitivities (the SQP then only re-rolls and re-bounds) — the previous
//! generation's approach, kept to show the difference.
//!
//! # Memory allocation
//! Everything is allocated in [`Mpc::new`]; its [`PathController::step`] allocates nothing
//! (the OSQP workspace is set up once; each cycle only its values change).

pub mod caps;
pub mod estimate;
pub mod ipm;
pub mod ocp;
pub mod predict;
pub mod qp;

use crate::control::{
    inadmissible_command, Bounds, Command, CycleStatus, Fallback, InadmissiblePolicy, Measured, ModelEstimate,
    PathController, PathEnd, END_TOLERANCE,
};
use crate::environment::Environment;
use crate::impedance::Impedance;
use crate::path::TabulatedPath;
use crate::plan::{NominalProfile, PathSamples};
use caps::{CapMargins, SpeedCaps};
use estimate::Estimator;
use ipm::{Ipm, IpmSettings};
use ocp::{Mxx, Ocp, Penalty, Vx};
use predict::Rollout;
use qp::{OsqpQp, QpFailure, QpSettings};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::{Duration, Instant};
use thiserror::Error;

/// Set-up errors of the MPC.
#[derive(Debug, Error, PartialEq)]
pub enum MpcError {
    /// A setting is out of range.
    #[error("mpc: {0}")]
    Invalid(String),
    /// The QP engine or the caps could not be set up.
    #[error("mpc: {0}")]
    Solver(String),
}

/// Longest horizon K \[stages\].
pub const MAX_HORIZON: usize = 400;

/// How the stage torques enter the QP (`controller.linearization`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Linearization {
    /// Each stage's torques as linear functions of the stage's input and path state, hence of
    /// every earlier input.
    #[default]
    FirstOrder,
    /// Each stage's torques at its predicted state, in the stage's input only.
    ZeroOrder,
}

/// The QP engine (`controller.qp_solver`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpSolver {
    /// The structure-exploiting interior point ([`ipm`]).
    #[default]
    Ipm,
    /// OSQP 0.6.3 ([`qp`]).
    Osqp,
}

/// MPC settings (`[controller]` in the task file; defaults in [`MpcSettings::default`]).
#[derive(Debug, Clone, PartialEq)]
pub struct MpcSettings {
    /// Horizon K (stages).
    pub horizon: usize,
    /// Longest stage length h \[s\] (the far part of the horizon).
    pub step: f64,
    /// First stage length \[s\] (0: the control period): the stages grow from it
    /// geometrically by `step_growth` up to `step`, so the first inputs are decided at the
    /// rate they are applied (a switch from accelerating to braking, a breakpoint, the end
    /// approach) and the horizon still reaches far.
    pub first_step: f64,
    /// Growth factor of consecutive stage lengths (1: uniform stages of `first_step`).
    pub step_growth: f64,
    /// Progress reward `w_p` on `Σ_k (σ_k − σ_0) / (v_top h)` (the time-optimal drive).
    pub w_progress: f64,
    /// Weight of tracking the speed cap, `w_v (σ̇ − cap)²` on scaled speeds (0: none).
    pub w_speed: f64,
    /// Input weight `w_u` (on `û = u / U`).
    pub w_input: f64,
    /// Input-rate weight `w_Δ` (on `û`).
    pub w_rate: f64,
    /// Exact-penalty weight ρ per unit of torque slack (fractions of the limits) and of cap
    /// slack (scaled speed).
    pub slack_penalty: f64,
    /// Quadratic slack weight ρ₂ (with the ℓ1 term it keeps the slack's curvature positive).
    pub slack_quadratic: f64,
    /// At the predicted stages `k ≥ 1` the inertial torque `β1 u` counts `1 + μ` times.
    pub inertia_margin: f64,
    /// Fraction of the torque limits kept free at the predicted stages `k ≥ 1` (constraint
    /// tightening: the prediction's errors, e.g. near zero-inertia points where the admissible
    /// σ̈ is most sensitive to the state, eat into it rather than into the limits).
    pub torque_margin: f64,
    /// Share of the maximum-velocity curve's speed kept free in the caps (where the speed is
    /// limited by the curve itself: dips, zero-inertia points).
    pub mvc_margin: f64,
    /// The caps are read at the estimated inertia scale × (1 + this).
    pub cap_margin: f64,
    /// Share of the torque limits the caps keep free where their boundary cannot brake (the
    /// arm driven along the path, or the maximum-velocity curve close): there the closed
    /// loop's own feedback torque — tracking errors of a robot that differs from its model —
    /// decides whether the path stays feasible.
    pub cap_torque_margin: f64,
    /// SQP iterations per cycle at most: the first, and each further one only while the
    /// nonlinear re-rollout of the plan asks some stage for more than `1 + sqp_excess_tolerance`
    /// times a torque limit (or stopped below `sqp_tolerance`).
    pub max_sqp_iterations: usize,
    /// The torque excess, relative to the limits, of the re-rolled plan that calls for another
    /// SQP iteration (0: any excess; negative: every iteration runs).
    pub sqp_excess_tolerance: f64,
    /// SQP stops early when no input changes by more than this \[m/s²\] (0: never).
    pub sqp_tolerance: f64,
    /// After the last QP, one second-order correction (first-order linearisation and interior
    /// point only; [`Ipm::correct`]): the plan re-rolled on the nonlinear model, each torque
    /// row's residual beyond its linearisation shifted into the row, the solution moved by its
    /// first-order response — the later stages' predicted torques back on their limits for one
    /// rollout, one factorisation and two back-substitutions. Skipped where a residual exceeds [`SOC_LIMIT`] of a limit (the
    /// linearisation is not to be trusted that far) or the step [`SOC_STEP_LIMIT`].
    pub second_order_correction: bool,
    /// Optional wall-clock budget per cycle \[µs\] (`None`: the work is bounded by the
    /// iteration counts alone, so a closed-loop result is the same on every machine); a cycle
    /// over it follows the shifted plan.
    pub time_budget_us: Option<f64>,
    /// The prediction integrates stages longer than this \[s\] in sub-steps of at most it
    /// (`None`: one step per stage). Long horizons over fast closed-loop modes need it — the
    /// Panda in stiff contact at K ≥ 28 (`Rollout::with_max_substep`) — at up to 1.5 × the
    /// prediction's cost.
    pub max_substep_s: Option<f64>,
    /// How the stage torques enter the QP.
    pub linearization: Linearization,
    /// The QP engine.
    pub qp_solver: QpSolver,
    /// Interior-point iterations per QP at most.
    pub ipm_iterations: usize,
    /// Torque rows per stage and side (the tightest joints at the linearisation point).
    pub torque_rows: usize,
    /// Estimate the robot's deviation from the model online and predict with it.
    pub estimate: bool,
    /// Forgetting horizon of the estimate \[s\].
    pub estimate_time_s: f64,
    /// OSQP absolute tolerance.
    pub eps_abs: f64,
    /// OSQP relative tolerance.
    pub eps_rel: f64,
    /// OSQP iteration limit per QP.
    pub max_qp_iterations: u32,
    /// OSQP iterations between rho adaptations (fixed for determinism).
    pub rho_interval: u32,
    /// OSQP's Ruiz scaling iterations (0: off, the default — the variables are scaled by
    /// construction, and equilibrating the exact-penalty rows stalls ADMM).
    pub osqp_scaling: u32,
    /// OSQP's initial ADMM step rho.
    pub osqp_rho: f64,
    /// Kept for task files of the previous generation; no effect (OSQP's own status decides).
    pub accept_residual: f64,
    /// Grid of the caps' and maximum-velocity-curve tables (intervals).
    pub mvc_grid: usize,
}

impl Default for MpcSettings {
    fn default() -> Self {
        Self {
            horizon: 20,
            step: 0.01,
            first_step: 0.0,
            step_growth: 1.5,
            w_progress: 1.0,
            w_speed: 0.0,
            w_input: 1e-4,
            w_rate: 5e-3,
            slack_penalty: 1000.0,
            slack_quadratic: 100.0,
            inertia_margin: 0.0,
            torque_margin: 0.0,
            mvc_margin: 0.0,
            cap_margin: 0.015,
            cap_torque_margin: 0.05,
            max_sqp_iterations: 1,
            sqp_excess_tolerance: 0.0,
            sqp_tolerance: 0.0,
            second_order_correction: true,
            time_budget_us: None,
            max_substep_s: None,
            linearization: Linearization::FirstOrder,
            qp_solver: QpSolver::Ipm,
            ipm_iterations: 15,
            torque_rows: 1,
            estimate: true,
            estimate_time_s: 0.2,
            eps_abs: 1e-5,
            eps_rel: 1e-5,
            max_qp_iterations: 4000,
            rho_interval: 25,
            osqp_scaling: 0,
            osqp_rho: 0.1,
            accept_residual: 1e-2,
            mvc_grid: 2000,
        }
    }
}

impl MpcSettings {
    /// The stage lengths \[s\]: `first_step` (`step` when 0) growing by `step_growth` up to
    /// `step`, each a whole number of first steps (the stage nodes fall on control cycles).
    pub fn stage_lengths(&self) -> Vec<f64> {
        let h0 = if self.first_step > 0.0 { self.first_step } else { self.step };
        let mut h = h0;
        (0..self.horizon)
            .map(|_| {
                let this = ((h / h0).round().max(1.0) * h0).min(self.step);
                h *= self.step_growth;
                this
            })
            .collect()
    }

    /// The factor on `β1` in stage `j`'s torque rows: the measured stage exact, the predicted
    /// ones with `inertia_margin`.
    fn stage_inertia(&self, j: usize) -> f64 {
        if j == 0 {
            1.0
        } else {
            1.0 + self.inertia_margin
        }
    }

    /// Checks ranges.
    ///
    /// # Errors
    /// [`MpcError::Invalid`] naming the setting.
    pub fn validate(&self) -> Result<(), MpcError> {
        let bad = |s: &str| Err(MpcError::Invalid(s.into()));
        let pos = |x: f64| x.is_finite() && x > 0.0;
        let nonneg = |x: f64| x.is_finite() && x >= 0.0;
        if !(1..=MAX_HORIZON).contains(&self.horizon) {
            return Err(MpcError::Invalid(format!("horizon must be 1 … {MAX_HORIZON} stages")));
        }
        if !pos(self.step) || self.step > 1.0 {
            return bad("step_s must be in (0, 1] s");
        }
        if !(nonneg(self.first_step) && self.first_step <= self.step) {
            return bad("first_step_s must be in [0, step_s] (0: the control period)");
        }
        if !(self.step_growth.is_finite() && (1.0..=4.0).contains(&self.step_growth)) {
            return bad("step_growth must be in [1, 4]");
        }
        if !nonneg(self.w_progress)
            || !nonneg(self.w_speed)
            || !nonneg(self.w_input)
            || !nonneg(self.w_rate)
            || !pos(self.slack_penalty)
            || !pos(self.slack_quadratic)
        {
            return bad("w_progress, w_speed, w_input and w_rate must be ≥ 0, slack_penalty and slack_quadratic > 0");
        }
        if !(nonneg(self.inertia_margin) && self.inertia_margin <= 1.0) {
            return bad("inertia_margin must be in [0, 1]");
        }
        if !(nonneg(self.torque_margin) && self.torque_margin < 0.5) {
            return bad("torque_margin must be in [0, 0.5)");
        }
        if !(nonneg(self.mvc_margin) && self.mvc_margin < 1.0 && nonneg(self.cap_margin) && self.cap_margin <= 0.5) {
            return bad("mvc_margin must be in [0, 1) and cap_margin in [0, 0.5]");
        }
        if !(nonneg(self.cap_torque_margin) && self.cap_torque_margin < 0.5) {
            return bad("cap_torque_margin must be in [0, 0.5)");
        }
        if self.max_sqp_iterations == 0 || !nonneg(self.sqp_tolerance) {
            return bad("max_sqp_iterations must be ≥ 1 and sqp_tolerance ≥ 0");
        }
        if !self.sqp_excess_tolerance.is_finite() {
            return bad("sqp_excess_tolerance must be finite");
        }
        if let Some(b) = self.time_budget_us {
            if !pos(b) {
                return bad("time_budget_us must be > 0");
            }
        }
        if let Some(h) = self.max_substep_s {
            if !(h.is_finite() && h >= 1e-4) {
                return bad("max_substep_s must be at least 1e-4 s");
            }
        }
        if self.ipm_iterations == 0 || self.ipm_iterations > 200 || self.torque_rows == 0 || self.torque_rows > 64 {
            return bad("ipm_iterations must be 1 … 200 and torque_rows 1 … 64");
        }
        if !pos(self.estimate_time_s) || self.estimate_time_s > 100.0 {
            return bad("estimate_time_s must be in (0, 100] s");
        }
        if !pos(self.eps_abs) || !nonneg(self.eps_rel) || self.max_qp_iterations == 0 || self.rho_interval == 0 {
            return bad("OSQP tolerances must be > 0, max_qp_iterations and rho_interval ≥ 1");
        }
        if !pos(self.osqp_rho) || self.osqp_scaling > 100 || !nonneg(self.accept_residual) {
            return bad("osqp_rho must be > 0, osqp_scaling ≤ 100, accept_residual ≥ 0");
        }
        if self.mvc_grid < 2 {
            return bad("mvc_grid must be ≥ 2");
        }
        Ok(())
    }
}

/// Why a cycle's QP gave no usable solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// A non-finite prediction, input or solution.
    Invalid,
    /// OSQP reported infeasibility.
    Infeasible,
    /// OSQP ran out of iterations, or the interior point's Newton system broke down.
    NotConverged,
    /// The optional time budget was spent.
    OverBudget,
}

/// What the last cycle did, beyond the [`Command`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MpcReport {
    /// Predicted inadmissible stages under the warm start.
    pub inadmissible_warm: u32,
    /// Predicted inadmissible stages on the last rollout.
    pub inadmissible_final: u32,
    /// SQP iterations.
    pub sqp_iterations: u32,
    /// QP iterations (interior point or OSQP), summed over the SQP iterations.
    pub qp_iterations: u32,
    /// The last interior-point solve reached its tolerance.
    pub converged: bool,
    /// Why the QP failed, when it did.
    pub failure: Option<Failure>,
    /// The fallback used, if any.
    pub fallback: Option<Fallback>,
    /// Time of the cycle \[µs\].
    pub solve_us: f64,
    /// Largest torque slack in the plan (fraction of the limit; > 0: predicted violation).
    pub max_slack: f64,
    /// The cycle used the exact end-approach deceleration.
    pub terminal: bool,
    /// The second-order correction was applied.
    pub corrected: bool,
    /// With a correction: the largest torque slack of the plan before it (`max_slack` is the
    /// corrected plan's against the shifted rows).
    pub uncorrected_slack: f64,
    /// Largest torque-row residual, relative to the limits, of the plan re-rolled for the
    /// correction (before it; NaN: not re-rolled).
    pub correction_residual: f64,
}

/// Rows per stage besides the torque rows: `σ̇ ≥ 0`, the cap's tangent and its two dip rows,
/// the path end, and on the last stage two more tangents.
const OTHER_ROWS: usize = 7;
/// The exact stop takes over this many cycles before the reference would stop at σ_f.
const TERMINAL_CYCLES: f64 = 4.0;

/// Torque rows at a breakpoint inside a stage (the tightest joint per side).
const EVENT_ROWS: usize = 2;

/// The largest torque-row residual (relative to the limit) the second-order correction takes
/// on: beyond it the plan is too far from its linearisation for a Newton step with the same
/// curvature, and the next cycle's linearisation does the work.
pub const SOC_LIMIT: f64 = 0.05;

/// The largest change of a scaled input (`σ̈ / U`) the second-order correction may make: the
/// rows' scaled sensitivities to their own input are O(1) where it has authority, so residuals
/// within [`SOC_LIMIT`] move the inputs by about as much; a step ten times that is a
/// near-degenerate factorisation's, and is discarded.
pub const SOC_STEP_LIMIT: f64 = 10.0 * SOC_LIMIT;

/// What a torque row of the QP bounds: `sign · τ_joint / τ_max ≤ bound` (+ slack) at the
/// stage's start, or just after its breakpoint (`event`).
#[derive(Debug, Clone, Copy, Default)]
struct TorqueRowOf {
    joint: usize,
    sign: f64,
    bound: f64,
    event: bool,
}

/// The predictive path-velocity controller.
pub struct Mpc {
    settings: MpcSettings,
    rollout: Rollout,
    caps: SpeedCaps,
    estimator: Estimator,
    nominal: NominalProfile,
    ocp: Ocp,
    ipm: Ipm,
    osqp: Option<OsqpQp>,
    w0: Vec<f64>,
    /// Torque rows (first in each stage).
    torque_count: Vec<usize>,
    /// Rows per stage at most (the interior point's capacity).
    row_cap: usize,
    /// The torque rows' joints and sides (`row_cap` per stage).
    row_of: Vec<TorqueRowOf>,
    /// The second-order correction's right-hand-side shifts (`row_cap` per stage, `K + 1`).
    shift: Vec<f64>,
    /// The last QP's plan before the correction \[m/s²\].
    u_uncorrected: Vec<f64>,
    /// Stage lengths \[s\] and the stage nodes' times from the cycle \[s\] (`K + 1`).
    steps: Vec<f64>,
    times: Vec<f64>,
    /// The plan resampled at `step` (what [`PathController::plan`] publishes).
    plan_out: Vec<f64>,
    tau_max: Vec<f64>,
    tau_lo: Vec<f64>,
    /// Inadmissible policy of the last fallback stage.
    pub policy: InadmissiblePolicy,
    /// Linearisation point / current plan (K inputs) \[m/s²\].
    u_bar: Vec<f64>,
    plan_bounds: Vec<Bounds>,
    plan: Vec<f64>,
    plan_t: f64,
    plan_valid: bool,
    u_applied: f64,
    u_warm: Vec<f64>,
    cap: Vec<f64>,
    tight: Vec<(f64, usize, f64)>,
    tau_rec: Vec<f64>,
    /// The law's affine form `τ = β₁ σ̈ + β₂` behind `tau_rec` (for [`PathController::applied`]).
    rec_beta1: Vec<f64>,
    rec_beta2: Vec<f64>,
    /// `tau_rec` was recorded this cycle.
    have_record: bool,
    u_scale: f64,
    end: f64,
    brake: f64,
    path_end: PathEnd,
    report: MpcReport,
}

impl std::fmt::Debug for Mpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mpc").field("settings", &self.settings).finish_non_exhaustive()
    }
}

impl Mpc {
    /// Builds the controller: the prediction on `impedance`'s model with `env` and the force
    /// filter `force_filter` \[s\], the joint path `path` the sensitivities move along, the
    /// nominal from the offline plan (reported, and PVC's fallback), the caps from `samples`
    /// (the path dynamics on the same model within the full limits), symmetric limits.
    ///
    /// # Errors
    /// [`MpcError`] for bad settings, dimensions, or when the caps or OSQP cannot be set up.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        impedance: Impedance,
        env: Environment,
        force_filter: f64,
        path: Arc<TabulatedPath>,
        nominal: NominalProfile,
        samples: &PathSamples,
        tau_max: &[f64],
        settings: MpcSettings,
    ) -> Result<Self, MpcError> {
        settings.validate()?;
        let n = impedance.model().n_dof();
        if tau_max.len() != n || samples.n_dof != n {
            return Err(MpcError::Invalid(format!("torque limits and path samples need {n} joints")));
        }
        if !tau_max.iter().all(|t| t.is_finite() && *t > 0.0) {
            return Err(MpcError::Invalid("torque limits must be finite and > 0".into()));
        }
        if !(force_filter.is_finite() && force_filter >= 0.0) {
            return Err(MpcError::Invalid("force filter time constant must be ≥ 0".into()));
        }
        let k = settings.horizon;
        let steps = settings.stage_lengths();
        let u_scale = nominal.max_accel().max(0.1);
        let margins = CapMargins { mvc: settings.mvc_margin, torque: settings.cap_torque_margin, accel: u_scale };
        let caps =
            SpeedCaps::new(samples, tau_max, 0.0, margins).map_err(|e| MpcError::Solver(format!("caps: {e}")))?;
        let estimator = Estimator::new(impedance.model().clone(), tau_max, settings.estimate_time_s);
        let rollout = Rollout::new(impedance, env, force_filter, tau_max, &steps)
            .with_path(path, samples)
            .with_max_substep(settings.max_substep_s);
        let rows = 2 * settings.torque_rows.min(n) + 1 + OTHER_ROWS + EVENT_ROWS;
        let mut ocp = Ocp::new(k, rows);
        // x = (σ̂, v̂, p̂) with σ̂ = (σ − σ_0)/(h² U), v̂ = σ̇/(h U) (h the longest stage), p̂ the
        // previous û; the input û = σ̈/U; a stage of r h seconds: σ̂⁺ = σ̂ + r v̂ + r² û/2,
        // v̂⁺ = v̂ + r û, p̂⁺ = û.
        for (st, hk) in ocp.stages.iter_mut().zip(&steps) {
            let r = hk / settings.step;
            st.a = Mxx::new(1.0, r, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0);
            st.b = Vx::new(0.5 * r * r, r, 1.0);
        }
        let mut times = vec![0.0; k + 1];
        for j in 0..k {
            times[j + 1] = times[j] + steps[j];
        }
        let ipm = Ipm::new(k, rows, IpmSettings { max_iterations: settings.ipm_iterations, tolerance: 1e-9 });
        let osqp = match settings.qp_solver {
            QpSolver::Osqp => {
                let qs = QpSettings {
                    eps_abs: settings.eps_abs,
                    eps_rel: settings.eps_rel,
                    max_iter: settings.max_qp_iterations,
                    rho_interval: settings.rho_interval,
                    scaling: settings.osqp_scaling,
                    rho: settings.osqp_rho,
                    polish: false,
                };
                Some(OsqpQp::new(&ocp, rows, &qs).map_err(MpcError::Solver)?)
            }
            QpSolver::Ipm => None,
        };
        let brake = nominal_brake(&nominal);
        Ok(Self {
            end: nominal.end(),
            path_end: PathEnd::new(nominal.end()),
            brake,
            u_scale,
            settings,
            rollout,
            caps,
            estimator,
            nominal,
            ocp,
            ipm,
            osqp,
            w0: vec![0.0; k],
            torque_count: vec![0; k + 1],
            row_cap: rows,
            row_of: vec![TorqueRowOf::default(); (k + 1) * rows],
            shift: vec![0.0; (k + 1) * rows],
            u_uncorrected: vec![0.0; k],
            plan_out: vec![0.0; k],
            steps,
            times,
            tau_lo: tau_max.iter().map(|t| -t).collect(),
            tau_max: tau_max.to_vec(),
            policy: InadmissiblePolicy::default(),
            u_bar: vec![0.0; k],
            plan_bounds: vec![Bounds::FREE; k],
            plan: vec![0.0; k],
            plan_t: 0.0,
            plan_valid: false,
            u_applied: 0.0,
            u_warm: vec![0.0; k],
            cap: vec![0.0; k + 1],
            tight: Vec::with_capacity(2 * n),
            tau_rec: vec![0.0; n],
            rec_beta1: vec![0.0; n],
            rec_beta2: vec![0.0; n],
            have_record: false,
            report: MpcReport::default(),
        })
    }

    /// Settings in use.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// The last cycle's report.
    pub fn report(&self) -> &MpcReport {
        &self.report
    }

    /// The planned σ̈ of the last cycle, one value per stage of [`Self::stage_lengths`].
    pub fn plan(&self) -> &[f64] {
        &self.plan
    }

    /// The stages' lengths \[s\].
    pub fn stage_lengths(&self) -> &[f64] {
        &self.steps
    }

    /// The stage nodes' times from the cycle \[s\] (`K + 1`, the first 0).
    pub fn stage_times(&self) -> &[f64] {
        &self.times
    }

    /// The instantaneous bounds at every predicted stage of the last plan.
    pub fn plan_bounds(&self) -> &[Bounds] {
        &self.plan_bounds
    }

    /// The warm start (linearisation point of the first SQP iteration) of the last cycle
    /// \[m/s²\].
    pub fn warm_start_inputs(&self) -> &[f64] {
        &self.u_warm
    }

    /// The last cycle's QP plan before and after its second-order correction, when one was
    /// taken (K inputs each, the first not yet projected onto the instantaneous bounds) \[m/s²\].
    pub fn correction_plans(&self) -> Option<(&[f64], &[f64])> {
        self.report.corrected.then_some((&self.u_uncorrected[..], &self.u_bar[..]))
    }

    /// The speed caps at the stage nodes of the last QP \[m/s\] (`K + 1`; the first unused).
    pub fn caps(&self) -> &[f64] {
        &self.cap
    }

    /// The QP of the last SQP iteration (its data and dimensions).
    pub fn ocp(&self) -> &Ocp {
        &self.ocp
    }

    /// How many of stage `j`'s rows in [`Mpc::ocp`] are torque rows (they come first; the rest
    /// are the speed, cap and position rows).
    pub fn torque_rows(&self, j: usize) -> usize {
        self.torque_count.get(j).copied().unwrap_or(0)
    }

    /// The input scale `U` of the QP's variables \[m/s²\].
    pub fn u_scale(&self) -> f64 {
        self.u_scale
    }

    /// The current model correction.
    pub fn correction(&self) -> &predict::Correction {
        &self.estimator.correction
    }

    /// The speed-cap family.
    pub fn speed_caps(&self) -> &SpeedCaps {
        &self.caps
    }

    /// The previous plan's input at time `t` (`None` when there is none or it has run out).
    fn shifted(&self, t: f64) -> Option<f64> {
        if !self.plan_valid {
            return None;
        }
        let dt = t - self.plan_t + 1e-9;
        if !(dt >= 0.0) || dt >= self.times[self.settings.horizon] {
            return None;
        }
        let j = self.times.partition_point(|x| *x <= dt).saturating_sub(1);
        Some(self.plan[j])
    }

    /// κ at which the caps are read.
    fn cap_kappa(&self) -> f64 {
        self.rollout.correction.kappa * (1.0 + self.settings.cap_margin)
    }

    /// Fills the warm start `u_bar` for time `t`: the previous plan shifted, else
    /// instantaneous PVC along the horizon towards the cap (a torque-feasible first guess).
    fn warm_start(&mut self, t: f64, m: &Measured) -> bool {
        let (k, us) = (self.settings.horizon, self.u_scale);
        if self.plan_valid {
            // The previous plan at each new stage's middle.
            let last = self.plan[k - 1];
            for j in 0..k {
                let mid = 0.5 * (self.times[j] + self.times[j + 1]);
                self.u_bar[j] = self.shifted(t + mid).unwrap_or(last);
            }
            return true;
        }
        let kappa = self.cap_kappa();
        let (caps, end) = (&self.caps, self.end);
        self.rollout.run_greedy(m, &mut self.u_bar, |s, v, h| {
            let ahead = (s + v.max(1e-3) * h).min(end);
            let want = caps.speed(kappa, ahead);
            ((want - v) / h).clamp(-2.0 * us, 2.0 * us).min(((end - s) / h - v) / h)
        })
    }

    /// Fills the QP from the current rollout (see the module docs).
    fn build(&mut self, m: &Measured) {
        let s = &self.settings;
        let (k, n, h, us) = (s.horizon, self.rollout.n_dof(), s.step, self.u_scale);
        let (vs, ps) = (h * us, h * h * us);
        let first_order = s.linearization == Linearization::FirstOrder;
        let kappa = self.cap_kappa();
        let r = &self.rollout;
        let (s0, sf) = (self.nominal.start(), self.end);
        self.ocp.clear();
        self.ocp.x0 = Vx::new(0.0, m.sigma_d / vs, self.u_applied / us);
        // Caps: every stage end inside the controllable set of the robot as estimated (its
        // boundary σ̇ ≤ c(σ) = √b_cap(σ) — the braking curves of every slow-down ahead and the
        // maximum-velocity curve — by its tangent at the predicted position; the set is convex
        // where the boundary is concave, e.g. along every braking curve), and below the
        // smallest boundary value over the stage's travel when a notch lies inside it (events
        // between the nodes, e.g. zero-inertia points).
        for j in 1..=k {
            let (a, b) = (r.sigma[j - 1].clamp(s0, sf), r.sigma[j].clamp(s0, sf));
            self.cap[j] = self.caps.min_speed(kappa, a, b);
        }
        let dk = (r.sigma_d[k].max(0.0) * self.steps[k - 1]).max(1e-3 * (sf - s0));
        // Progress: the reward Σ_j (σ_j − σ_0) in stages of top-speed travel — an earlier arrival
        // scores more (a sum of speeds would not care when, within the horizon, σ_f is reached).
        let progress = s.w_progress * ps / (self.caps.top_speed().max(1e-3) * h);
        let sigma_f = (sf - m.sigma) / ps;
        let pos_scale = 1.0 / (k as f64);
        // The path end bounds the horizon only when it can be reached (at twice the top speed).
        let horizon_s = self.times[k];
        let reach = (m.sigma_d.max(self.caps.top_speed()) * 2.0 + 0.5 * us * horizon_s) * horizon_s;
        let end_in_reach = m.sigma + reach >= sf;
        // σ̇ ≥ 0 can bind only where the plan may stop: the end in reach, or a cap in the
        // horizon near zero (else the caps and the progress reward keep the speed positive).
        let low_cap = self.cap[1..].iter().any(|c| *c < 0.05 * self.caps.top_speed());
        let may_stop = end_in_reach || low_cap || m.sigma_d < 0.05 * self.caps.top_speed();
        // Slack penalties: torque rows in fractions of the limits, cap rows in scaled speed.
        let torque_pen = Penalty { linear: s.slack_penalty, quadratic: 2.0 * s.slack_quadratic };
        let speed_pen = |scale: f64| Penalty {
            linear: s.slack_penalty / scale,
            quadratic: 2.0 * s.slack_quadratic / (scale * scale),
        };
        for j in 0..=k {
            let stage = &mut self.ocp.stages[j];
            // This stage's length in units of h.
            let rj = if j < k { self.steps[j] / h } else { 0.0 };
            if j >= 1 {
                // State j: progress reward (weighted by the time until the next node) and the
                // optional cap tracking.
                stage.gx[0] -= progress * self.steps[j - 1] / h;
                stage.hxx[(1, 1)] += 2.0 * s.w_speed;
                stage.gx[1] -= 2.0 * s.w_speed * self.cap[j] / vs;
            }
            if j == k {
                break;
            }
            stage.huu = 2.0 * (s.w_input * rj + s.w_rate);
            stage.hux[2] = -2.0 * s.w_rate;
            stage.hxx[(2, 2)] += 2.0 * s.w_rate;
            // Torque rows of the tightest joints, linearised at (ū_j, σ̄_j, σ̄̇_j).
            let inertia = s.stage_inertia(j);
            // The margin where σ̈ has little authority over the joint's torque (|cu| = |β1| U /
            // τ_max small: the row bounds the speed, and a small state error moves the joint's
            // admissible σ̈ far), none where it has full authority.
            let margin = |cu: f64| if j == 0 { 0.0 } else { s.torque_margin * (1.0 - cu.abs() / 0.5).max(0.0) };
            let (sbar, vbar, ubar) = ((r.sigma[j] - m.sigma) / ps, r.sigma_d[j] / vs, self.u_bar[j] / us);
            self.tight.clear();
            for i in 0..n {
                let idx = j * n + i;
                let b1 = r.beta1[idx] * inertia;
                let tbar = r.beta2[idx] + b1 * self.u_bar[j];
                let tau = self.tau_max[i];
                let cu = b1 * us / tau;
                let scale = cu.abs().max(1e-9);
                // Each side's distance to its limit in scaled σ̈ (rows σ̈ cannot move: by torque).
                self.tight.push(((1.0 - tbar / tau) / scale, i, 1.0));
                self.tight.push(((1.0 + tbar / tau) / scale, i, -1.0));
            }
            let rows_per_side = s.torque_rows.min(n);
            // The tightest rows bounding û from above, then from below (an O(n) selection
            // by repeated minimum: n ≤ a few dozen).
            for side in [1.0, -1.0] {
                for _ in 0..rows_per_side {
                    let mut best: Option<usize> = None;
                    for (t, &(d, i, sgn)) in self.tight.iter().enumerate() {
                        let b1 = r.beta1[j * n + i];
                        if d.is_nan() || sgn * b1.signum() != side {
                            continue;
                        }
                        if best.is_none_or(|b| d < self.tight[b].0) {
                            best = Some(t);
                        }
                    }
                    let Some(t) = best else { break };
                    let (_, i, sgn) = self.tight[t];
                    self.tight[t].0 = f64::NAN;
                    let idx = j * n + i;
                    let tau = self.tau_max[i];
                    let b1 = r.beta1[idx] * inertia;
                    let tbar = r.beta2[idx] + b1 * self.u_bar[j];
                    let (p, v) =
                        if first_order && j > 0 { (r.dtau_dsigma[idx], r.dtau_dsigma_d[idx]) } else { (0.0, 0.0) };
                    let (cu, cs, cv) = (b1 * us / tau, p * ps / tau, v * vs / tau);
                    let lin = cu * ubar + cs * sbar + cv * vbar;
                    // sgn·τ/τ_max ≤ 1 + s.
                    let cx = Vx::new(sgn * cs, sgn * cv, 0.0);
                    let bound = 1.0 - margin(cu);
                    self.row_of[j * self.row_cap + stage.rows.len()] =
                        TorqueRowOf { joint: i, sign: sgn, bound, event: false };
                    stage.push_soft(cx, sgn * cu, bound - sgn * (tbar / tau - lin), torque_pen);
                }
            }
            // A breakpoint inside the stage: the torques just after it, at the speed there
            // (v + f h u, linear in the stage's state and input; its position is the breakpoint's).
            let f = r.event_fraction[j];
            if f.is_finite() {
                for side in [1.0, -1.0] {
                    let mut best: Option<(f64, usize)> = None;
                    for i in 0..n {
                        let idx = j * n + i;
                        let tbar = r.event_beta2[idx] + r.event_beta1[idx] * inertia * self.u_bar[j];
                        let d = 1.0 - side * tbar / self.tau_max[i];
                        if best.is_none_or(|(b, _)| d < b) {
                            best = Some((d, i));
                        }
                    }
                    let Some((_, i)) = best else { continue };
                    let idx = j * n + i;
                    let tau = self.tau_max[i];
                    let b1 = r.event_beta1[idx] * inertia;
                    let tbar = r.event_beta2[idx] + b1 * self.u_bar[j];
                    let v = if first_order { r.event_dtau_dsigma_d[idx] } else { 0.0 };
                    let (cu, cv) = (b1 * us / tau, v * vs / tau);
                    // τ ≈ τ̄ + β1 U (û − ū̂) + V h U (v̂ + f r û − v̄̂ − f r ū̂).
                    let fr = f * rj;
                    let lin = cu * ubar + cv * (vbar + fr * ubar);
                    let bound = 1.0 - margin(cu);
                    self.row_of[j * self.row_cap + stage.rows.len()] =
                        TorqueRowOf { joint: i, sign: side, bound, event: true };
                    let rhs = bound - side * (tbar / tau - lin);
                    stage.push_soft(Vx::new(0.0, side * cv, 0.0), side * (cu + cv * fr), rhs, torque_pen);
                }
            }
            self.torque_count[j] = stage.rows.len();
            // The next state x_{j+1} = (σ̂ + r v̂ + r² û/2, v̂ + r û): σ̇ ≥ 0, the caps (soft),
            // σ ≤ σ_f.
            let next_row = |cs: f64, cv: f64| (Vx::new(cs, cs * rj + cv, 0.0), 0.5 * cs * rj * rj + cv * rj);
            if may_stop {
                let (cx, cu) = next_row(0.0, -1.0);
                stage.push(cx, cu, 0.0);
            }
            let next = r.sigma[j + 1].clamp(s0, sf);
            let offsets: &[f64] = if j + 1 == k { &[0.0, -1.0, 1.0] } else { &[0.0] };
            for &o in offsets {
                // Short of the end, where the boundary is still positive.
                let at = (next + o * dk).clamp(s0, sf - 1e-4 * (sf - s0));
                if o != 0.0 && at <= m.sigma {
                    // A tangent behind the robot (a short horizon at the start) bounds nothing
                    // ahead; where the boundary is zero there, it would hold the robot.
                    continue;
                }
                let (b, db) = self.caps.b_and_slope(kappa, at);
                if b > 1e-12 {
                    let cap = b.sqrt();
                    let slope = db / (2.0 * b.sqrt());
                    // v − c'(σ − at) ≤ c, normalised (its slack in scaled speed: ÷ norm·h U).
                    let (cv, cs) = (vs, -slope * ps);
                    let norm = 1.0 / (cv.abs() + cs.abs());
                    let rhs = (cap - slope * (at - m.sigma)) * norm;
                    let (cx, cu) = next_row(cs * norm, cv * norm);
                    stage.push_soft(cx, cu, rhs, speed_pen(norm * vs));
                } else {
                    // At the boundary's zero (the end): σ ≤ at.
                    let rhs = ((at - m.sigma) / ps) * pos_scale;
                    let (cx, cu) = next_row(pos_scale, 0.0);
                    stage.push(cx, cu, rhs);
                }
            }
            // A notch of the boundary within the stage's travel, below the tangent's value: both
            // the stage's start and end speed below it (the speed passing the notch lies between).
            let at_next = self.caps.speed(kappa, next);
            if self.cap[j + 1] < 0.95 * at_next {
                let dip = self.cap[j + 1] / vs;
                let (cx, cu) = next_row(0.0, 1.0);
                stage.push_soft(cx, cu, dip, speed_pen(1.0));
                if j > 0 {
                    stage.push_soft(Vx::new(0.0, 1.0, 0.0), 0.0, dip, speed_pen(1.0));
                }
            }
            if end_in_reach {
                let (cx, cu) = next_row(pos_scale, 0.0);
                stage.push(cx, cu, (sigma_f * pos_scale).max(0.0));
            }
            self.w0[j] = ubar;
        }
    }

    /// Takes the last QP's solution as the plan; returns the largest change of an input
    /// \[m/s²\] (`None`: not finite). Also reports the plan's largest torque slack (against
    /// the rows moved by the second-order correction's shifts when `corrected`).
    fn adopt(&mut self, corrected: bool) -> Option<f64> {
        let (x, w) = match self.osqp.as_ref() {
            Some(o) => (&o.x, &o.inputs),
            None => (&self.ipm.x, &self.ipm.u),
        };
        if !w.iter().all(|v| v.is_finite()) {
            return None;
        }
        let mut step: f64 = 0.0;
        let mut slack: f64 = 0.0;
        for j in 0..self.settings.horizon {
            let u = w[j] * self.u_scale;
            step = step.max((u - self.u_bar[j]).abs());
            let rows = &self.ocp.stages[j].rows[..self.torque_count[j]];
            let shift = &self.shift[j * self.row_cap..];
            for (r, row) in rows.iter().enumerate() {
                let e = if corrected { shift[r] } else { 0.0 };
                slack = slack.max(row.value(&x[j], w[j]) - row.b + e);
            }
            self.u_bar[j] = u;
        }
        self.report.max_slack = slack;
        Some(step)
    }

    /// The second-order correction of the last QP's solution
    /// ([`MpcSettings::second_order_correction`]): the plan re-rolled on the nonlinear model,
    /// each torque row's residual — the re-rolled torque against the row's linearisation at the
    /// solution — shifted into the rows (those that bind or come within [`SOC_LIMIT`] of it),
    /// the solution moved by its first-order response ([`Ipm::correct`]). Skipped when the
    /// re-rolled plan is not finite; `Err` when the corrected inputs are not.
    fn correct(&mut self, m: &Measured) -> Result<(), Failure> {
        let (k, cap) = (self.settings.horizon, self.row_cap);
        if !self.rollout.run(m, &self.u_bar, false) {
            // The plan leaves the finite numbers somewhere in the horizon: no correction (the
            // QP's plan stands; its first input is checked against the exact bounds).
            return Ok(());
        }
        let n = self.rollout.n_dof();
        let r = &self.rollout;
        let (x, w) = (&self.ipm.x, &self.ipm.u);
        self.shift.fill(0.0);
        let mut worst: f64 = 0.0;
        for j in 0..k {
            let inertia = self.settings.stage_inertia(j);
            let event_known = r.event_fraction[j].is_finite();
            let rows = &self.ocp.stages[j].rows[..self.torque_count[j]];
            for (ri, row) in rows.iter().enumerate() {
                let of = self.row_of[j * cap + ri];
                let idx = j * n + of.joint;
                let (b1, b2) = match (of.event, event_known) {
                    (false, _) => (r.beta1[idx], r.beta2[idx]),
                    (true, true) => (r.event_beta1[idx], r.event_beta2[idx]),
                    // The re-rolled stage no longer crosses the breakpoint.
                    (true, false) => continue,
                };
                let tau = b2 + b1 * inertia * self.u_bar[j];
                let linear = row.value(&x[j], w[j]) - row.b;
                let e = of.sign * tau / self.tau_max[of.joint] - of.bound - linear;
                if !e.is_finite() {
                    worst = f64::INFINITY;
                } else if linear.max(linear + e) > -SOC_LIMIT {
                    // Rows that bind or come near it either way; one far inside its limit on
                    // both counts bounds nothing the correction could move.
                    worst = worst.max(e.abs());
                    self.shift[j * cap + ri] = e;
                }
            }
        }
        self.report.correction_residual = worst;
        if !(worst > 0.0 && worst <= SOC_LIMIT) {
            return Ok(());
        }
        if !self.ipm.correct(&self.ocp, &self.shift) {
            return Ok(());
        }
        // A step far beyond what the residuals call for: a near-degenerate factorisation, not
        // a correction.
        let us = self.u_scale;
        if (0..k).any(|j| !((self.ipm.u[j] - self.u_bar[j] / us).abs() <= SOC_STEP_LIMIT)) {
            return Ok(());
        }
        self.u_uncorrected.copy_from_slice(&self.u_bar);
        let uncorrected = self.report.max_slack;
        if self.adopt(true).is_none() {
            return Err(Failure::Invalid);
        }
        self.report.corrected = true;
        self.report.uncorrected_slack = uncorrected;
        Ok(())
    }

    /// The fallback chain for time `t`; `bounds` are the instantaneous bounds when known.
    fn fallback(&mut self, t: f64, m: &Measured, bounds: Option<Bounds>) -> (f64, Fallback) {
        if let Some(u) = self.shifted(t).filter(|u| u.is_finite()) {
            match bounds {
                None => return (u, Fallback::ShiftedPlan),
                Some(b) if b.admissible => return (u.clamp(b.lo, b.hi), Fallback::ShiftedPlan),
                Some(_) => {}
            }
        }
        if let Some(b) = bounds {
            let nominal = self.nominal.accel(m.sigma, m.sigma_d, self.steps[0]);
            if b.admissible && nominal.is_finite() {
                return (nominal.clamp(b.lo, b.hi), Fallback::PvcClamp);
            }
            let n = self.rollout.n_dof();
            let (b1, b2) = (&self.rollout.beta1[..n], &self.rollout.beta2[..n]);
            let u = if b.admissible {
                if m.sigma_d > 0.0 {
                    b.lo.max(-self.brake * 4.0)
                } else {
                    0.0
                }
            } else {
                inadmissible_command(self.policy, b1, b2, &self.tau_lo, &self.tau_max, &b)
            };
            if u.is_finite() {
                return (u, Fallback::Decelerate);
            }
        }
        let u = if m.sigma_d.is_finite() && m.sigma_d > 0.0 { -self.brake } else { 0.0 };
        (u, Fallback::Decelerate)
    }

    fn input_ok(&self, m: &Measured) -> bool {
        let n = self.rollout.n_dof();
        m.q.len() == n
            && m.qd.len() == n
            && m.sigma.is_finite()
            && m.sigma_d.is_finite()
            && m.sigma_d >= 0.0
            && m.q.iter().chain(m.qd.iter()).all(|x| x.is_finite())
            && m.force.iter().all(|x| x.is_finite())
    }

    /// Remembers the torque the drives apply from the measured state under `u` for the
    /// estimator: the law's affine form at the measured state, from the rollout's stage 0
    /// (`from_rollout`) or from the last [`Rollout::bounds_at`].
    fn record(&mut self, u: f64, from_rollout: bool) {
        let n = self.rollout.n_dof();
        let (b1, b2) = if from_rollout {
            (&self.rollout.beta1[..n], &self.rollout.beta2[..n])
        } else {
            self.rollout.affine_form()
        };
        for i in 0..n {
            self.tau_rec[i] = (b1[i] * u + b2[i]).clamp(-self.tau_max[i], self.tau_max[i]);
            self.rec_beta1[i] = b1[i];
            self.rec_beta2[i] = b2[i];
        }
        self.have_record = self.tau_rec.iter().all(|x| x.is_finite());
        if self.have_record {
            self.estimator.record_torque(&self.tau_rec);
        }
    }

    /// One cycle at time `t` \[s\]; see the module docs. Allocation-free.
    fn cycle(&mut self, t: f64, m: &Measured, out: &mut Command, start: Instant) {
        let budget = self.settings.time_budget_us.map(|us| Duration::from_secs_f64(us * 1e-6));
        self.report = MpcReport { correction_residual: f64::NAN, ..MpcReport::default() };
        self.have_record = false;
        let nominal = self.nominal.accel(m.sigma, m.sigma_d, self.steps[0]);
        if !self.input_ok(m) {
            // The estimator does not see this state: no sample may span it.
            self.estimator.forget_torque();
            let (u, fb) = self.fallback(t, m, None);
            self.finish_fallback(t, u, fb, nominal, Bounds::UNKNOWN, out, start);
            return;
        }
        if self.settings.estimate {
            self.estimator.update(t, m);
            self.rollout.correction.kappa = self.estimator.correction.kappa;
            self.rollout.correction.w.copy_from_slice(&self.estimator.correction.w);
            self.rollout.correction.viscous.copy_from_slice(&self.estimator.correction.viscous);
        }
        let h = self.steps[0];
        let d = self.end - m.sigma;
        // The last cycles of the approach (the stop at constant deceleration takes
        // 2d/σ̇ ≤ TERMINAL_CYCLES h), and the reference at rest within the end tolerance:
        // planned exactly.
        let at_rest = m.sigma_d <= 1e-6 && d < END_TOLERANCE;
        if (m.sigma_d > 0.0 && 2.0 * d <= TERMINAL_CYCLES * m.sigma_d * h) || at_rest {
            self.terminal(t, m, nominal, out, start);
            return;
        }
        let mut failure = (!self.warm_start(t, m)).then_some(Failure::Invalid);
        self.u_warm.copy_from_slice(&self.u_bar);
        let mut bounds0 = None;
        let first_order = self.settings.linearization == Linearization::FirstOrder;
        let iterations = if failure.is_some() { 0 } else { self.settings.max_sqp_iterations };
        for it in 0..iterations {
            if !self.rollout.run(m, &self.u_bar, first_order && it == 0) {
                failure = Some(Failure::Invalid);
                break;
            }
            if it == 0 {
                bounds0 = Some(self.rollout.bounds[0]);
                self.report.inadmissible_warm = self.rollout.inadmissible_steps();
            } else if self.settings.sqp_excess_tolerance >= 0.0
                && self.rollout.max_torque_excess(&self.u_bar) <= self.settings.sqp_excess_tolerance
            {
                // The re-rolled plan keeps every stage's torques: nothing left to correct.
                break;
            }
            self.build(m);
            let solved = match self.osqp.as_mut() {
                Some(o) => match o.solve(&self.ocp, &self.w0) {
                    Ok(()) => {
                        self.report.qp_iterations += o.iterations;
                        Ok(())
                    }
                    Err(QpFailure::Infeasible) => Err(Failure::Infeasible),
                    Err(QpFailure::NotConverged) => Err(Failure::NotConverged),
                    Err(QpFailure::Invalid) => Err(Failure::Invalid),
                },
                None => {
                    let r = self.ipm.solve(&self.ocp, &self.w0);
                    self.report.qp_iterations += r.iterations;
                    self.report.converged = r.converged;
                    if r.breakdown {
                        Err(Failure::NotConverged)
                    } else {
                        Ok(())
                    }
                }
            };
            self.report.sqp_iterations = it as u32 + 1;
            if let Err(f) = solved {
                failure = Some(f);
                break;
            }
            let Some(step) = self.adopt(false) else {
                failure = Some(Failure::Invalid);
                break;
            };
            if budget.is_some_and(|b| start.elapsed() >= b) {
                failure = Some(Failure::OverBudget);
                break;
            }
            if step < self.settings.sqp_tolerance {
                break;
            }
        }
        // The correction needs the first-order rows: with zero-order ones its residuals hold the
        // missing sensitivities too, far beyond a second-order error.
        if failure.is_none() && self.settings.second_order_correction && self.osqp.is_none() && first_order {
            failure = self.correct(m).err();
            if failure.is_none() && budget.is_some_and(|b| start.elapsed() >= b) {
                failure = Some(Failure::OverBudget);
            }
        }
        if let Some(f) = failure {
            self.report.failure = Some(f);
            // The measured state is valid here: the fallback keeps to its exact bounds even
            // where the prediction failed before giving them.
            let b0 = bounds0.or_else(|| self.rollout.stage0_at(m));
            let (u, fb) = self.fallback(t, m, b0);
            if b0.is_some() {
                self.record(u, true);
            }
            self.finish_fallback(t, u, fb, nominal, b0.unwrap_or(Bounds::UNKNOWN), out, start);
            return;
        }
        let b0 = bounds0.unwrap_or(Bounds::UNKNOWN);
        self.report.inadmissible_final = self.rollout.inadmissible_steps();
        let u_qp = self.u_bar[0];
        let (u, status) = if b0.admissible {
            let u = u_qp.clamp(b0.lo, b0.hi);
            // Limited: the projection moved it, or a stage-0 torque bound is active.
            let active = (b0.hi - u).abs() <= 1e-6 * (1.0 + u.abs()) || (u - b0.lo).abs() <= 1e-6 * (1.0 + u.abs());
            (u, if active || u != u_qp { CycleStatus::Limited } else { CycleStatus::Ok })
        } else {
            // No σ̈ keeps every joint within its limits at the measured state: the policy's
            // answer over all joints (the QP saw only the tightest rows).
            let n = self.rollout.n_dof();
            let (b1, b2) = (&self.rollout.beta1[..n], &self.rollout.beta2[..n]);
            (inadmissible_command(self.policy, b1, b2, &self.tau_lo, &self.tau_max, &b0), CycleStatus::Inadmissible)
        };
        self.record(u, true);
        let predicted = self.report.inadmissible_warm;
        let cmd = Command { sigma_dd: u, nominal, bounds: b0, status, predicted_inadmissible: predicted, ..*out };
        self.publish(t, u, cmd, out, start);
    }

    /// Makes `u_bar` (with `u` first) the plan of time `t` and writes the command.
    fn publish(&mut self, t: f64, u: f64, cmd: Command, out: &mut Command, start: Instant) {
        self.plan.copy_from_slice(&self.u_bar);
        self.plan[0] = u;
        // Published at `step` (uniform): the plan at each sample's time.
        let k = self.settings.horizon;
        for i in 0..k {
            let ti = i as f64 * self.settings.step + 1e-9;
            let j = self.times.partition_point(|x| *x <= ti).saturating_sub(1).min(k - 1);
            self.plan_out[i] = self.plan[j];
        }
        self.plan_bounds.copy_from_slice(&self.rollout.bounds);
        self.plan_t = t;
        self.plan_valid = true;
        self.u_applied = u;
        self.report.solve_us = start.elapsed().as_secs_f64() * 1e6;
        *out = Command {
            solve_us: self.report.solve_us,
            iterations: self.report.qp_iterations,
            fallback: None,
            finished: false,
            ..cmd
        };
    }

    /// The end approach once the stop fits within one stage: the constant deceleration that
    /// stops the reference exactly at σ_f, within the instantaneous bounds.
    fn terminal(&mut self, t: f64, m: &Measured, nominal: f64, out: &mut Command, start: Instant) {
        self.report.terminal = true;
        let b = self.rollout.bounds_at(m);
        let d = (self.end - m.sigma).max(1e-12);
        // σ̈ = −σ̇²/(2d) stops the reference on σ_f (at rest: nothing left to do).
        let want = if m.sigma_d > 1e-6 { -m.sigma_d * m.sigma_d / (2.0 * d) } else { 0.0 };
        let (u, status) = if b.admissible {
            let u = want.clamp(b.lo, b.hi);
            (u, if u == want { CycleStatus::Ok } else { CycleStatus::Limited })
        } else {
            let (b1, b2) = self.rollout.affine_form();
            (inadmissible_command(self.policy, b1, b2, &self.tau_lo, &self.tau_max, &b), CycleStatus::Inadmissible)
        };
        self.record(u, false);
        self.u_bar.fill(0.0);
        self.u_bar[0] = u;
        let cmd = Command { sigma_dd: u, nominal, bounds: b, status, predicted_inadmissible: 0, ..*out };
        self.publish(t, u, cmd, out, start);
    }

    #[allow(clippy::too_many_arguments)]
    fn finish_fallback(
        &mut self,
        t: f64,
        u: f64,
        fb: Fallback,
        nominal: f64,
        bounds: Bounds,
        out: &mut Command,
        start: Instant,
    ) {
        self.report.fallback = Some(fb);
        // The shifted plan stays the plan (it is still being followed); otherwise there is none.
        if fb != Fallback::ShiftedPlan {
            self.plan_valid = false;
            self.plan.fill(u);
            self.plan_out.fill(u);
            self.plan_t = t;
        }
        self.u_applied = u;
        self.report.solve_us = start.elapsed().as_secs_f64() * 1e6;
        *out = Command {
            sigma_dd: u,
            nominal: if nominal.is_finite() { nominal } else { 0.0 },
            bounds,
            status: CycleStatus::Fallback,
            predicted_inadmissible: self.report.inadmissible_warm,
            solve_us: self.report.solve_us,
            iterations: self.report.qp_iterations,
            fallback: Some(fb),
            finished: false,
        };
    }
}

/// The hardest deceleration of the plan \[m/s²\] (≥ 0.1).
fn nominal_brake(nominal: &NominalProfile) -> f64 {
    let (s0, sf) = (nominal.start(), nominal.end());
    let mut a: f64 = 0.1;
    for j in 0..200 {
        let s = s0 + (sf - s0) * j as f64 / 200.0;
        let v = nominal.speed_at(s);
        a = a.max(-nominal.accel(s, v, 1e-3));
    }
    a
}

impl PathController for Mpc {
    fn name(&self) -> &str {
        "mpc"
    }

    /// One cycle at time `t` \[s\]: see the module docs. Allocation-free.
    fn step(&mut self, t: f64, m: &Measured, out: &mut Command) {
        let start = Instant::now();
        if self.input_ok(m) && self.path_end.reached(m) {
            self.report = MpcReport::default();
            self.estimator.forget_torque();
            self.have_record = false;
            out.finish();
            out.solve_us = start.elapsed().as_secs_f64() * 1e6;
        } else {
            self.cycle(t, m, out, start);
        }
        self.path_end.record(out.sigma_dd);
    }

    fn plan(&self) -> (&[f64], f64) {
        (&self.plan_out, self.settings.step)
    }

    fn plan_t0(&self) -> Option<f64> {
        Some(self.plan_t)
    }

    fn stage_plan(&self) -> (&[f64], &[f64]) {
        (&self.plan, &self.steps)
    }

    fn applied(&mut self, last: Option<f64>, missed: bool) {
        let last = last.filter(|a| a.is_finite());
        if let Some(a) = last {
            self.u_applied = a;
        }
        if missed || !self.have_record {
            // The torques over the gap are not known (states missed, or the last one was not a
            // cycle that recorded its torque): no regression across it (a sample from the last
            // command's torque alone reads the robot's bridging as a disturbance).
            self.estimator.forget_torque();
            return;
        }
        let Some(a) = last else { return };
        // The torque the drives applied: the law's affine form at the last measured state under
        // the applied σ̈ (saturated as the drives saturate it).
        for i in 0..self.rec_beta1.len() {
            self.tau_rec[i] = (self.rec_beta1[i] * a + self.rec_beta2[i]).clamp(-self.tau_max[i], self.tau_max[i]);
        }
        if self.have_record && self.tau_rec.iter().all(|x| x.is_finite()) {
            self.estimator.record_torque(&self.tau_rec);
        }
    }

    fn model_estimate(&self) -> Option<ModelEstimate<'_>> {
        self.settings.estimate.then(|| ModelEstimate {
            inertia_scale: self.estimator.correction.kappa,
            disturbance: &self.estimator.correction.w,
            viscous: &self.estimator.correction.viscous,
        })
    }
}
