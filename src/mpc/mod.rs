//! Predictive path velocity control (docs/mathematics.md §7; Jia et al. 2023, "predictive
//! velocity control and impedance control", Fig. 8): a receding-horizon sequential QP on OSQP that keeps the
//! joint torques within limits along the whole horizon, so the path speed drops *before*
//! the instantaneous limits of §6 become inadmissible.
//!
//! Each cycle, from the measured `ξ_0 = (σ, σ̇, q, q̇, F)`:
//! 1. warm start: the previous plan shifted by the elapsed time (first cycle: the reference);
//! 2. roll the closed loop out on the model ([`predict::Rollout`]): every stage's affine torque
//!    form and σ̈ bounds at its predicted state; speed caps at the predicted positions (the
//!    plan's curve, the maximum-velocity curve of [`predict::PathTable`]);
//! 3. solve the QP ([`qp::Qp`]: tracking of the reference speed, input and input-rate
//!    penalties, the stage bounds softened by an exact-penalty slack, the caps, `σ̇ ≥ 0`,
//!    `σ ≤ σ_f`);
//! 4. repeat 2–3 until the input step is below the tolerance, the iteration limit or the
//!    optional time budget is reached;
//! 5. apply `u_0`, projected onto the exact instantaneous bounds at `ξ_0` when those are
//!    admissible (the QP's stage-0 row is the same constraint, up to OSQP's tolerance).
//!
//! Within one stage of creep travel of σ_f a critically damped approach replaces the horizon.
//! Failures (QP infeasible / not converged / over budget, a non-finite prediction or input)
//! fall back, in this order, to the shifted previous plan, the PVC clamp of the nominal, and
//! maximal admissible deceleration; the status is then `fallback`. The next cycle starts
//! afresh: failures are not sticky.
//!
//! # Memory allocation
//! Everything is allocated in [`Mpc::new`]; its [`PathController::step`] allocates nothing (the OSQP
//! workspace is set up once; each cycle only its vectors change).

pub mod predict;
pub mod qp;

use crate::control::{
    acceleration_bounds, inadmissible_command, Bounds, Command, CycleStatus, Fallback, InadmissiblePolicy, Measured,
    PathController, PathEnd, END_TOLERANCE,
};
use crate::environment::Environment;
use crate::impedance::Impedance;
use crate::plan::NominalProfile;
use crate::plan::PathSamples;
use predict::{PathTable, Rollout};
use qp::{Qp, QpData, QpFailure, QpSettings, Weights};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Set-up errors of the MPC.
#[derive(Debug, Error, PartialEq)]
pub enum MpcError {
    /// A setting is out of range.
    #[error("mpc: {0}")]
    Invalid(String),
    /// OSQP could not be set up.
    #[error("mpc: {0}")]
    Solver(String),
}

/// Longest horizon K \[stages\].
pub const MAX_HORIZON: usize = 400;

/// MPC settings (`[controller]` in the task file; defaults in [`MpcSettings::default`]).
#[derive(Debug, Clone, PartialEq)]
pub struct MpcSettings {
    /// Horizon K (stages).
    pub horizon: usize,
    /// Stage length h \[s\].
    pub step: f64,
    /// Speed-tracking weight `w_v` (residuals normalised by `h U`).
    pub w_speed: f64,
    /// Input weight `w_u` (on `û = u / U`).
    pub w_input: f64,
    /// Input-rate weight `w_Δ` (on `û`).
    pub w_rate: f64,
    /// Exact-penalty weight ρ per unit of torque slack (fractions of the limits).
    pub slack_penalty: f64,
    /// Robustness to a heavier robot than the model: at the predicted stages `k ≥ 1` the
    /// inertial torque `β1 u` counts `1 + μ` times (stage 0, measured, counts once). Unlike a
    /// cut of the limits it costs nothing at rest (a gravity-loaded arm is not held back).
    pub inertia_margin: f64,
    /// Quadratic slack weight ρ₂ (with the ℓ1 term it keeps the slack's curvature positive).
    pub slack_quadratic: f64,
    /// Fraction of the maximum-velocity-curve speed kept free (the MVC is the model's; the
    /// robot and its tracking error are not).
    pub mvc_margin: f64,
    /// SQP iterations per cycle at most.
    pub max_sqp_iterations: usize,
    /// SQP stops when no input changes by more than this \[m/s²\].
    pub sqp_tolerance: f64,
    /// Optional time budget per cycle \[µs\] (`None`: bounded by iteration counts only, so a
    /// closed-loop result is the same on every machine).
    pub time_budget_us: Option<f64>,
    /// OSQP absolute tolerance.
    pub eps_abs: f64,
    /// OSQP relative tolerance.
    pub eps_rel: f64,
    /// OSQP iteration limit per QP.
    pub max_qp_iterations: u32,
    /// OSQP iterations between rho adaptations (fixed for determinism).
    pub rho_interval: u32,
    /// OSQP's Ruiz scaling iterations (0: off — the QP is normalised by construction).
    pub osqp_scaling: u32,
    /// OSQP's initial ADMM step rho.
    pub osqp_rho: f64,
    /// An OSQP solve that runs out of iterations is still used when its primal residual
    /// (normalised: fractions of the torque limits, stage speeds) is at most this (0: never).
    pub accept_residual: f64,
    /// Grid of the maximum-velocity-curve table (intervals).
    pub mvc_grid: usize,
}

impl Default for MpcSettings {
    fn default() -> Self {
        Self {
            horizon: 20,
            step: 0.01,
            w_speed: 1.0,
            w_input: 1e-4,
            w_rate: 1e-3,
            slack_penalty: 1000.0,
            slack_quadratic: 100.0,
            inertia_margin: 0.0,
            mvc_margin: 0.03,
            max_sqp_iterations: 3,
            sqp_tolerance: 1e-2,
            time_budget_us: None,
            eps_abs: 1e-4,
            eps_rel: 1e-4,
            max_qp_iterations: 400,
            rho_interval: 25,
            osqp_scaling: 0,
            osqp_rho: 0.1,
            accept_residual: 1e-2,
            mvc_grid: 500,
        }
    }
}

impl MpcSettings {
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
        if !pos(self.w_speed)
            || !nonneg(self.w_input)
            || !nonneg(self.w_rate)
            || !pos(self.slack_penalty)
            || !pos(self.slack_quadratic)
        {
            return bad("w_speed, slack_penalty and slack_quadratic must be > 0, w_input and w_rate ≥ 0");
        }
        if !(nonneg(self.inertia_margin) && self.inertia_margin <= 1.0) {
            return bad("inertia_margin must be in [0, 1]");
        }
        if !(nonneg(self.mvc_margin) && self.mvc_margin < 1.0) {
            return bad("mvc_margin must be in [0, 1)");
        }
        if self.max_sqp_iterations == 0 || !pos(self.sqp_tolerance) {
            return bad("max_sqp_iterations must be ≥ 1 and sqp_tolerance > 0");
        }
        if let Some(b) = self.time_budget_us {
            if !pos(b) {
                return bad("time_budget_us must be > 0");
            }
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

/// What the last cycle did, beyond the [`Command`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MpcReport {
    /// Predicted inadmissible stages under the warm start.
    pub inadmissible_warm: u32,
    /// Predicted inadmissible stages on the last SQP linearisation (the warm start when one
    /// iteration sufficed; the applied plan's own count is the next cycle's warm start).
    pub inadmissible_final: u32,
    /// SQP iterations.
    pub sqp_iterations: u32,
    /// OSQP iterations, summed over the SQP iterations.
    pub qp_iterations: u32,
    /// A QP ran out of iterations and its (primal feasible) iterate was used.
    pub approximate: bool,
    /// Why the QP failed, when it did.
    pub failure: Option<QpFailure>,
    /// The fallback used, if any.
    pub fallback: Option<Fallback>,
    /// Time of the cycle \[µs\].
    pub solve_us: f64,
    /// Largest σ̈ slack in the plan \[m/s²\] (> 0: predicted torque violation).
    pub max_slack: f64,
}

/// The predictive path-velocity controller.
pub struct Mpc {
    settings: MpcSettings,
    rollout: Rollout,
    table: PathTable,
    nominal: NominalProfile,
    qp: Qp,
    data: QpData,
    tau_lo: Vec<f64>,
    tau_hi: Vec<f64>,
    /// Inadmissible policy of the last fallback stage.
    pub policy: InadmissiblePolicy,
    /// Linearisation point / current plan (K inputs).
    u_bar: Vec<f64>,
    /// Instantaneous bounds at every predicted stage of the applied plan.
    plan_bounds: Vec<Bounds>,
    /// The plan published: inputs and their start time.
    plan: Vec<f64>,
    plan_t: f64,
    plan_valid: bool,
    u_applied: f64,
    beta1_scaled: Vec<f64>,
    v_ref: Vec<f64>,
    a_ref: Vec<f64>,
    u_warm: Vec<f64>,
    end: f64,
    final_deceleration: f64,
    lambda: f64,
    brake: f64,
    v_creep: f64,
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
    /// filter `force_filter` \[s\], the nominal from the offline plan, the sensitivity table
    /// from `samples` (the planner's path dynamics on the same model), symmetric limits.
    ///
    /// # Errors
    /// [`MpcError`] for bad settings, dimensions, or when OSQP cannot be set up.
    pub fn new(
        impedance: Impedance,
        env: Environment,
        force_filter: f64,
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
        let (k, h) = (settings.horizon, settings.step);
        let table = PathTable::new(samples);
        let rollout = Rollout::new(impedance, env, force_filter, tau_max, k, h);
        let mut data = QpData::new(k);
        data.h = h;
        data.sigma_f = nominal.end();
        data.u_scale = nominal.max_accel().max(0.1);
        let weights = Weights {
            speed: settings.w_speed,
            input: settings.w_input,
            rate: settings.w_rate,
            slack: settings.slack_penalty,
            slack_quadratic: settings.slack_quadratic,
        };
        let qps = QpSettings {
            eps_abs: settings.eps_abs,
            eps_rel: settings.eps_rel,
            max_iter: settings.max_qp_iterations,
            rho_interval: settings.rho_interval,
            check_termination: 5,
            scaling: settings.osqp_scaling,
            rho: settings.osqp_rho,
            accept_residual: settings.accept_residual,
        };
        let qp = Qp::new(k, &data, weights, &qps).map_err(MpcError::Solver)?;
        let brake = nominal_brake(&nominal);
        let v_creep = 0.02 * top_speed(&nominal);
        Ok(Self {
            path_end: PathEnd::new(nominal.end()),
            end: nominal.end(),
            final_deceleration: nominal.final_deceleration(),
            lambda: 1.0,
            brake,
            v_creep,
            settings,
            rollout,
            table,
            nominal,
            qp,
            data,
            tau_lo: tau_max.iter().map(|t| -t).collect(),
            tau_hi: tau_max.to_vec(),
            policy: InadmissiblePolicy::default(),
            u_bar: vec![0.0; k],
            plan_bounds: vec![Bounds::FREE; k],
            plan: vec![0.0; k],
            plan_t: 0.0,
            plan_valid: false,
            u_applied: 0.0,
            beta1_scaled: vec![0.0; n],
            v_ref: vec![0.0; k],
            a_ref: vec![0.0; k],
            u_warm: vec![0.0; k],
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

    /// The planned σ̈ sequence of the last cycle (one value per stage of [`Self::plan_dt`]).
    pub fn plan(&self) -> &[f64] {
        &self.plan
    }

    /// Stage length of the plan \[s\].
    pub fn plan_dt(&self) -> f64 {
        self.settings.step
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

    /// The QP data of the last linearisation (reference speeds, speed caps, limits).
    pub fn qp_data(&self) -> &QpData {
        &self.data
    }

    /// The QP of the last cycle (diagnostics).
    pub fn qp(&self) -> &Qp {
        &self.qp
    }

    /// The previous plan's input at time `t` (`None` when there is none or it has run out).
    fn shifted(&self, t: f64) -> Option<f64> {
        if !self.plan_valid {
            return None;
        }
        let j = ((t - self.plan_t) / self.settings.step + 1e-9).floor();
        if !(j >= 0.0) || j as usize >= self.settings.horizon {
            return None;
        }
        Some(self.plan[j as usize])
    }

    /// The speed reference of this cycle (the tracking objective), rolled out stage by stage
    /// from the measured `(σ, σ̇)`: the acceleration that reaches the plan's speed
    /// `σ̇_nom(σ) = √b(σ)` one stage ahead, `a = (b(σ + Δ) − σ̇²)/(2Δ)`, `Δ = max(σ̇, 1 mm/s) h`
    /// (on the plan, the plan's own σ̈), limited to `±2U`, with a creep below `v_creep`
    /// (2 % of the plan's top speed, at most the remaining distance per stage) so a robot that
    /// stopped short of σ_f still arrives. The speed cap ([`speed_cap`]) keeps the MPC on or
    /// below the plan's curve at every position.
    fn reference(&mut self, m: &Measured) {
        let (h, end, us) = (self.settings.step, self.end, self.data.u_scale);
        let (mut s, mut v) = (m.sigma.min(end), m.sigma_d.max(0.0));
        for k in 0..self.settings.horizon {
            let ahead = v.max(1e-3) * h;
            let mut a = (self.nominal.b_at((s + ahead).min(end)) - v * v) / (2.0 * ahead);
            // Creep (never overshooting the end within the stage); within the finishing
            // tolerance the tracker brakes to the stop.
            let creep = self.v_creep.min((end - s) / h);
            if v <= self.v_creep && end - s > END_TOLERANCE {
                a = a.max((creep - v) / h);
            }
            // Never past the path end within the stage (a reference that jumps to the end and
            // stops there would ask for σ̇ = 0 at the stage end and never arrive).
            a = a.clamp(-2.0 * us, 2.0 * us).min((end - s - v * h) / (h * h));
            if !a.is_finite() {
                a = 0.0;
            }
            if v + h * a < 0.0 {
                a = -v / h;
            }
            let v1 = (v + h * a).max(0.0);
            let s1 = s + 0.5 * (v + v1) * h;
            if s1 >= end {
                s = end;
                v = 0.0;
            } else {
                s = s1;
                v = v1;
            }
            self.a_ref[k] = a;
            self.v_ref[k] = v;
        }
    }

    /// λ of the final-deceleration cap for the measured state.
    fn cap_scale(&self, m: &Measured) -> f64 {
        if m.sigma < self.final_deceleration {
            return 1.0;
        }
        let b0 = self.nominal.b_at(m.sigma);
        if b0 <= 1e-12 {
            return 1.0;
        }
        let creep = self.v_creep.min(((self.end - m.sigma) / self.settings.step).max(0.0));
        ((m.sigma_d * m.sigma_d).max(creep * creep) / b0).min(1.0)
    }

    /// Fills the warm start `u_bar` for time `t`.
    fn warm_start(&mut self, t: f64, _m: &Measured) {
        let k = self.settings.horizon;
        if self.plan_valid {
            let h = self.settings.step;
            let last = self.plan[k - 1];
            for j in 0..k {
                let tj = t + j as f64 * h;
                self.u_bar[j] = self.shifted(tj).unwrap_or(last);
            }
        } else {
            self.u_bar.copy_from_slice(&self.a_ref);
        }
    }

    /// Fills the QP data from the current rollout: every stage's σ̈ bounds at its predicted
    /// state (the inertial torque counted `1 + μ` times beyond stage 0), the reference
    /// speeds, and the speed caps at the predicted positions.
    fn linearise(&mut self) {
        let (k, n) = (self.settings.horizon, self.rollout.n_dof());
        let r = &self.rollout;
        let d = &mut self.data;
        d.sigma0 = r.sigma[0];
        d.sigma_d0 = r.sigma_d[0];
        d.u_prev = self.u_applied;
        let mu = self.settings.inertia_margin;
        let cap = |x: f64| speed_cap(&self.nominal, self.final_deceleration, self.lambda, x);
        for s in 0..k {
            let inertia = if s == 0 { 1.0 } else { 1.0 + mu };
            let (b1, b2) = (&r.beta1[s * n..(s + 1) * n], &r.beta2[s * n..(s + 1) * n]);
            let b = if inertia == 1.0 {
                r.bounds[s]
            } else {
                for i in 0..n {
                    self.beta1_scaled[i] = b1[i] * inertia;
                }
                acceleration_bounds(&self.beta1_scaled, b2, &self.tau_lo, &self.tau_hi)
            };
            d.lo[s] = b.lo;
            d.hi[s] = b.hi;
            d.slack_scale[s] = (0..n).fold(1e-9, |m, i| m.max(b1[i].abs() * inertia / self.tau_hi[i]));
            d.v_ref[s] = self.v_ref[s];
            // The speed cap of state s + 1 at its predicted position; the maximum-velocity
            // curve anywhere the path passes during this stage and the next (events between
            // stage nodes, e.g. zero-inertia points).
            let at = r.sigma[s + 1].clamp(self.nominal.start(), self.end);
            let far = if s + 2 <= k { r.sigma[s + 2] } else { 2.0 * r.sigma[s + 1] - r.sigma[s] };
            let mvc = self.table.mvc_speed(r.sigma[s], far.clamp(self.nominal.start(), self.end));
            d.cap[s] = cap(at).min(mvc * (1.0 - self.settings.mvc_margin));
        }
    }

    /// The fallback chain for time `t`; `bounds` are the instantaneous bounds when known.
    fn fallback(&mut self, t: f64, m: &Measured, bounds: Option<Bounds>) -> (f64, Fallback) {
        // The previous plan still carries the look-ahead (where to brake): follow it, projected
        // onto the instantaneous bounds when they are known and admissible.
        if let Some(u) = self.shifted(t).filter(|u| u.is_finite()) {
            match bounds {
                None => return (u, Fallback::ShiftedPlan),
                Some(b) if b.admissible => return (u.clamp(b.lo, b.hi), Fallback::ShiftedPlan),
                Some(_) => {}
            }
        }
        if let Some(b) = bounds {
            let nominal = self.nominal.accel(m.sigma, m.sigma_d, self.settings.step);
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
                inadmissible_command(self.policy, b1, b2, &self.tau_lo, &self.tau_hi, &b)
            };
            if u.is_finite() {
                return (u, Fallback::Decelerate);
            }
        }
        // Nothing is known about the torques: brake with the plan's hardest deceleration.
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

    /// One cycle at time `t` \[s\]; see the module docs. Allocation-free.
    fn cycle(&mut self, t: f64, m: &Measured, out: &mut Command, start: Instant) {
        let budget = self.settings.time_budget_us.map(|us| Duration::from_secs_f64(us * 1e-6));
        self.report = MpcReport::default();
        let nominal = self.nominal.accel(m.sigma, m.sigma_d, self.settings.step);
        if !self.input_ok(m) {
            let (u, fb) = self.fallback(t, m, None);
            self.finish_fallback(t, u, fb, nominal, Bounds::UNKNOWN, out, start);
            return;
        }
        if self.end - m.sigma < self.v_creep * self.settings.step && m.sigma_d < self.v_creep {
            self.terminal(t, m, nominal, out, start);
            return;
        }
        self.reference(m);
        self.lambda = self.cap_scale(m);
        self.warm_start(t, m);
        self.u_warm.copy_from_slice(&self.u_bar);
        let mut failure = None;
        let mut bounds0 = None;
        let k = self.settings.horizon;
        for it in 0..self.settings.max_sqp_iterations {
            if !self.rollout.run(m, &self.u_bar) {
                failure = Some(QpFailure::Invalid);
                break;
            }
            if it == 0 {
                bounds0 = Some(self.rollout.bounds[0]);
                self.report.inadmissible_warm = self.rollout.inadmissible_steps();
            }
            self.linearise();
            if let Err(f) = self.qp.update(&self.data) {
                failure = Some(f);
                break;
            }
            self.qp.warm_start(&self.u_bar, false);
            if let Some(b) = budget {
                let left = b.saturating_sub(start.elapsed());
                if left.is_zero() {
                    failure = Some(QpFailure::OverBudget);
                    break;
                }
                self.qp.set_time_limit(Some(left));
            }
            let res = self.qp.solve();
            self.report.qp_iterations += self.qp.iterations;
            self.report.approximate |= self.qp.approximate;
            self.report.sqp_iterations = it as u32 + 1;
            if let Err(f) = res {
                failure = Some(f);
                break;
            }
            let mut step: f64 = 0.0;
            for s in 0..k {
                let u = self.qp.input(s);
                step = step.max((u - self.u_bar[s]).abs());
                self.u_bar[s] = u;
            }
            if step < self.settings.sqp_tolerance || budget.is_some_and(|b| start.elapsed() >= b) {
                break;
            }
        }
        let b0 = bounds0.unwrap_or(Bounds::UNKNOWN);
        if let Some(f) = failure {
            self.report.failure = Some(f);
            let (u, fb) = self.fallback(t, m, bounds0);
            self.finish_fallback(t, u, fb, nominal, b0, out, start);
            return;
        }
        self.report.inadmissible_final = self.rollout.inadmissible_steps();
        let mut limited = false;
        let mut max_slack: f64 = 0.0;
        for s in 0..k {
            max_slack = max_slack.max(self.qp.slack(s));
            limited |= self.qp.bound_dual(s) > 1e-7;
        }
        self.report.max_slack = max_slack;
        let u_qp = self.u_bar[0];
        let (u, status) = if b0.admissible {
            // The stage-0 row is the instantaneous constraint itself: project onto it exactly.
            let u = u_qp.clamp(b0.lo, b0.hi);
            let st = if limited || u != u_qp { CycleStatus::Limited } else { CycleStatus::Ok };
            (u, st)
        } else {
            (u_qp, CycleStatus::Inadmissible)
        };
        let predicted = self.report.inadmissible_warm;
        let cmd = Command { sigma_dd: u, nominal, bounds: b0, status, predicted_inadmissible: predicted, ..*out };
        self.publish(t, u, cmd, out, start);
    }

    /// Makes `u_bar` (with `u` first) the plan of time `t` and writes the command.
    fn publish(&mut self, t: f64, u: f64, cmd: Command, out: &mut Command, start: Instant) {
        self.plan.copy_from_slice(&self.u_bar);
        self.plan[0] = u;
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

    /// The last millimetre: closer to σ_f than one stage at creep speed, the horizon's stages
    /// are too coarse to resolve the approach. A critically damped approach (bandwidth
    /// `1/(2h)`) to just beyond σ_f, within the instantaneous bounds, brings the reference to
    /// the end at a few mm/s.
    fn terminal(&mut self, t: f64, m: &Measured, nominal: f64, out: &mut Command, start: Instant) {
        let h = self.settings.step;
        let omega = 0.5 / h;
        let target = self.end + 0.5 * END_TOLERANCE;
        self.u_bar.fill(0.0);
        let ok = self.rollout.run(m, &self.u_bar);
        let b = if ok { self.rollout.bounds[0] } else { Bounds::UNKNOWN };
        let us = self.data.u_scale;
        let mut u = (omega * omega * (target - m.sigma) - 2.0 * omega * m.sigma_d).clamp(-2.0 * us, 2.0 * us);
        let status = if b.admissible {
            let c = u.clamp(b.lo, b.hi);
            let st = if c == u { CycleStatus::Ok } else { CycleStatus::Limited };
            u = c;
            st
        } else {
            let n = self.rollout.n_dof();
            u = inadmissible_command(
                self.policy,
                &self.rollout.beta1[..n],
                &self.rollout.beta2[..n],
                &self.tau_lo,
                &self.tau_hi,
                &b,
            );
            CycleStatus::Inadmissible
        };
        let predicted = self.rollout.inadmissible_steps();
        let cmd = Command { sigma_dd: u, nominal, bounds: b, status, predicted_inadmissible: predicted, ..*out };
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

/// The speed cap at position σ: the plan's speed `√b(σ)`, in the final deceleration
/// scaled to the curve `√(λ b(σ))` through the measured state (`λ ≤ 1`, at least what the
/// creep speed needs) — it ends at σ_f with σ̇ = 0 from wherever the robot is.
fn speed_cap(nominal: &NominalProfile, final_deceleration: f64, lambda: f64, sigma: f64) -> f64 {
    let b = nominal.b_at(sigma);
    if sigma >= final_deceleration {
        (lambda * b).sqrt()
    } else {
        b.sqrt()
    }
}

/// The plan's top speed \[m/s\].
fn top_speed(nominal: &NominalProfile) -> f64 {
    let (s0, sf) = (nominal.start(), nominal.end());
    (0..=400).map(|j| nominal.speed_at(s0 + (sf - s0) * j as f64 / 400.0)).fold(0.0, f64::max)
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
            out.finish();
            out.solve_us = start.elapsed().as_secs_f64() * 1e6;
        } else {
            self.cycle(t, m, out, start);
        }
        self.path_end.record(out.sigma_dd);
    }

    fn plan(&self) -> (&[f64], f64) {
        (&self.plan, self.settings.step)
    }
}
