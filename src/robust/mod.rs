//! Robust time-optimal path tracking after Cahill (docs/mathematics.md §9; Cahill 1995): the
//! joint-space tracking laws ([`law`]), the acceleration disturbance, gain selection,
//! compensation torques and the worst-case controllable region ([`mod@design`]), and the online
//! trajectory generation ([`online`]). The offline design iteration, which runs the closed loop
//! on the simulator, is [`crate::setup::robust`]; the identification experiments are
//! [`crate::identify`].

pub mod design;
pub mod law;
pub mod online;

use design::Cwc;
use serde::Serialize;

/// Settings of the robust method (task section `[robust]`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustSettings {
    /// Joint tracking tolerance ε \[rad\]: the gains bring max |e| to ε ± 10 %.
    pub tolerance_rad: f64,
    /// Runs of run → disturbance → gains → replan before the reported run.
    pub iterations: usize,
    /// Computed-torque gain of the first run \[1/s²\] (`kv = 2 √kp`).
    pub initial_kp: f64,
    /// Half-width of the compensation envelope in samples (Cahill: 50).
    pub envelope_samples: usize,
    /// Table step of `C_wc` \[m\] (Cahill: 0.001).
    pub cwc_ds: f64,
    /// Fraction of each torque limit held back besides the envelope when computing `C_wc`
    /// (not in Cahill: the boundary runs along the maximum-velocity curve, where the
    /// admissible interval closes within a few cycles of any unmodelled torque).
    pub torque_margin: f64,
}

/// Most design iterations a task may ask for.
pub const MAX_ITERATIONS: usize = 20;

impl Default for RobustSettings {
    fn default() -> Self {
        Self {
            tolerance_rad: 2e-3,
            iterations: 3,
            initial_kp: 400.0,
            envelope_samples: 50,
            cwc_ds: 1e-3,
            torque_margin: 0.02,
        }
    }
}

impl RobustSettings {
    /// Checks the ranges; `length` is the path length.
    ///
    /// # Errors
    /// A message naming the `[robust]` key.
    pub fn validate(&self, length: f64) -> Result<(), String> {
        if !(0.0..0.5).contains(&self.torque_margin) {
            return Err(format!("[robust] torque_margin must be in [0, 0.5), got {}", self.torque_margin));
        }
        let bad = |k: &str, v: f64| Err(format!("[robust] {k} must be finite and positive, got {v}"));
        if !(self.tolerance_rad.is_finite() && self.tolerance_rad > 0.0) {
            return bad("tolerance_rad", self.tolerance_rad);
        }
        if !(self.initial_kp.is_finite() && self.initial_kp > 0.0) {
            return bad("initial_kp", self.initial_kp);
        }
        if !(self.cwc_ds.is_finite() && self.cwc_ds >= 1e-7 * length.max(1.0) && self.cwc_ds <= length) {
            return Err(format!("[robust] cwc_ds must lie in [1e-7 × path length, path length], got {}", self.cwc_ds));
        }
        if self.iterations > MAX_ITERATIONS {
            return Err(format!("[robust] iterations = {} (at most {MAX_ITERATIONS})", self.iterations));
        }
        if self.envelope_samples > MAX_ENVELOPE_SAMPLES {
            return Err(format!(
                "[robust] envelope_samples = {} (at most {MAX_ENVELOPE_SAMPLES})",
                self.envelope_samples
            ));
        }
        Ok(())
    }
}

/// Widest compensation envelope half-width a task may ask for \[samples\].
pub const MAX_ENVELOPE_SAMPLES: usize = 100_000;

/// One run of the design iteration.
#[derive(Debug, Clone, Serialize)]
pub struct Iteration {
    /// Gains of this run \[1/s²\].
    pub kp: Vec<f64>,
    /// Largest compensation envelope this run planned with, per joint \[N m\].
    pub envelope_max_nm: Vec<f64>,
    /// The run reached the path end.
    pub finished: bool,
    /// Duration \[s\].
    pub duration_s: f64,
    /// Largest joint error per joint \[rad\].
    pub max_joint_error_rad: Vec<f64>,
    /// Largest torque violation \[N m\].
    pub max_torque_violation_nm: f64,
    /// Gains chosen from this run's disturbance for the next one, and the largest error they
    /// predict per joint \[rad\] (the Euler model's, scaled by the measured/predicted ratio of
    /// the runs so far).
    pub next_kp: Vec<f64>,
    /// See [`Iteration::next_kp`].
    pub predicted_error_rad: Vec<f64>,
    /// The Euler model's own prediction for the next gains \[rad\].
    pub euler_error_rad: Vec<f64>,
}

/// The outcome of the design: the gains and `C_wc` of the reported run.
#[derive(Debug, Clone, Serialize)]
pub struct RobustDesign {
    /// Settings used.
    pub settings: RobustSettings,
    /// The runs that led here.
    pub iterations: Vec<Iteration>,
    /// Final gains \[1/s²\].
    pub kp: Vec<f64>,
    /// Largest compensation envelope per joint \[N m\].
    pub envelope_max_nm: Vec<f64>,
    /// Duration of the robust offline trajectory (Bobrow's shooting, Euler at the sample
    /// period, limits reduced by the envelope, under `C_wc`) \[s\]; null if it stalls.
    pub robust_plan_duration_s: Option<f64>,
    /// The final region.
    #[serde(skip)]
    pub cwc: Cwc,
}

/// Segments of the tabulated joint path the control loop follows.
pub const PATH_SEGMENTS: usize = 4000;
