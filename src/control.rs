//! The interface every path-velocity controller is built on (docs/mathematics.md §6): what a
//! controller sees ([`Measured`]), what it answers ([`Command`]: σ̈, the bounds, the
//! [`CycleStatus`] and its own account of the cycle — solve time, iterations, the
//! [`Fallback`] used, finished), the robot-side torque law it reasons about ([`AffineLaw`],
//! `τ = β1 σ̈ + β2`), the σ̈ bounds that law implies at a state ([`acceleration_bounds`],
//! [`bounds_at`]), what to do when no σ̈ is admissible ([`InadmissiblePolicy`],
//! [`inadmissible_command`]) and where the path ends ([`PathEnd`]).
//!
//! `pvc`, `mpc` and `robust` depend on this module and implement [`PathController`] in their
//! own modules; this module knows none of them. The same closed loop runs any of them
//! in-process, over Zenoh, or against another simulator: `controller.step(t, &input, &mut out)`.

use crate::impedance::Impedance;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The controller's view of the robot and path at one instant.
#[derive(Debug, Clone, Copy)]
pub struct Measured<'a> {
    /// Path position of the reference σ \[m\].
    pub sigma: f64,
    /// Path speed σ̇ \[m/s\].
    pub sigma_d: f64,
    /// Joint positions \[rad\].
    pub q: &'a [f64],
    /// Joint velocities \[rad/s\].
    pub qd: &'a [f64],
    /// Force the environment applies to the tool, world axes \[N\].
    pub force: nalgebra::Vector3<f64>,
}

/// `[σ̈_min, σ̈_max]` at one state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bounds {
    /// Largest lower bound \[m/s²\] (−∞ when unbounded).
    pub lo: f64,
    /// Smallest upper bound \[m/s²\] (+∞ when unbounded).
    pub hi: f64,
    /// Some σ̈ keeps every joint within its limits.
    pub admissible: bool,
}

impl Bounds {
    /// No bound known (and nothing known to be admissible).
    pub const UNKNOWN: Bounds = Bounds { lo: f64::NEG_INFINITY, hi: f64::INFINITY, admissible: false };
    /// No bound at all.
    pub const FREE: Bounds = Bounds { lo: f64::NEG_INFINITY, hi: f64::INFINITY, admissible: true };
}

/// `|β1_i|` below this fraction of `max |β1|` (or absolutely 1e-12) counts as "no influence".
pub const BETA1_EPS: f64 = 1e-9;

/// A stop with σ̇ = 0 closer than this to the path end counts as finished \[m\].
pub const END_TOLERANCE: f64 = 1e-4;

/// The bounds on σ̈ implied by `τ_lo ≤ β1 σ̈ + β2 ≤ τ_hi` (docs/mathematics.md §6).
pub fn acceleration_bounds(beta1: &[f64], beta2: &[f64], tau_lo: &[f64], tau_hi: &[f64]) -> Bounds {
    let scale = beta1.iter().fold(0.0f64, |m, b| m.max(b.abs()));
    let eps = (BETA1_EPS * scale).max(1e-12);
    let (mut lo, mut hi, mut ok) = (f64::NEG_INFINITY, f64::INFINITY, true);
    for i in 0..beta1.len() {
        let (b1, b2) = (beta1[i], beta2[i]);
        if !(b1.is_finite() && b2.is_finite()) {
            ok = false;
            continue;
        }
        if b1.abs() <= eps {
            ok &= b2 >= tau_lo[i] && b2 <= tau_hi[i];
            continue;
        }
        let (a, b) = ((tau_lo[i] - b2) / b1, (tau_hi[i] - b2) / b1);
        let (l, h) = if b1 > 0.0 { (a, b) } else { (b, a) };
        lo = lo.max(l);
        hi = hi.min(h);
    }
    Bounds { lo, hi, admissible: ok && lo <= hi }
}

/// Worst torque-limit violation `max_i max(0, τ_i − τ_hi,i, τ_lo,i − τ_i)` at `σ̈` \[N m\].
pub fn worst_violation(beta1: &[f64], beta2: &[f64], tau_lo: &[f64], tau_hi: &[f64], sigma_dd: f64) -> f64 {
    (0..beta1.len()).fold(0.0, |m, i| {
        let t = beta1[i] * sigma_dd + beta2[i];
        m.max(t - tau_hi[i]).max(tau_lo[i] - t)
    })
}

/// A robot-side torque law affine in the reference path acceleration, `τ = β1 σ̈ + β2` at a
/// measured state: the Cartesian impedance law, or a joint-space tracking law. The robot side
/// applies it; the controllers bound σ̈ with it.
pub trait AffineLaw: Send + fmt::Debug {
    /// Joints.
    fn n_dof(&self) -> usize;
    /// Computes `β1`, `β2` at `m`. Allocation-free.
    fn evaluate(&mut self, m: &Measured);
    /// `β1` of the last [`AffineLaw::evaluate`] \[N m s²/m\].
    fn beta1(&self) -> &[f64];
    /// `β2` of the last [`AffineLaw::evaluate`] \[N m\].
    fn beta2(&self) -> &[f64];
    /// A boxed copy (laws are cloned with the robot side).
    fn clone_box(&self) -> Box<dyn AffineLaw>;
}

impl Clone for Box<dyn AffineLaw> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

impl AffineLaw for Impedance {
    fn n_dof(&self) -> usize {
        self.model().n_dof()
    }
    fn evaluate(&mut self, m: &Measured) {
        self.affine(m.sigma, m.sigma_d, m.q, m.qd, &m.force);
    }
    fn beta1(&self) -> &[f64] {
        self.beta1.as_slice()
    }
    fn beta2(&self) -> &[f64] {
        self.beta2.as_slice()
    }
    fn clone_box(&self) -> Box<dyn AffineLaw> {
        Box::new(self.clone())
    }
}

/// The σ̈ bounds a law implies at a measured state: [`AffineLaw::evaluate`], then
/// [`acceleration_bounds`]. Allocation-free; the law keeps `β1`, `β2` for the caller.
pub fn bounds_at<L: AffineLaw + ?Sized>(law: &mut L, m: &Measured, tau_lo: &[f64], tau_hi: &[f64]) -> Bounds {
    law.evaluate(m);
    acceleration_bounds(law.beta1(), law.beta2(), tau_lo, tau_hi)
}

/// What to command when the bounds are inadmissible.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InadmissiblePolicy {
    /// The σ̈ that minimises the worst torque violation over the joints (exact: bisection on
    /// the violation level of the two-sided constraints).
    #[default]
    #[serde(alias = "least-violation")]
    LeastViolation,
    /// The smaller of the two bounds, `min(σ̈_min, σ̈_max)`: slow down, honouring every upper
    /// bound (Cahill's "decelerate").
    Decelerate,
}

impl FromStr for InadmissiblePolicy {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "least_violation" | "least-violation" => Ok(Self::LeastViolation),
            "decelerate" => Ok(Self::Decelerate),
            other => Err(format!("unknown inadmissible policy \"{other}\" (least_violation, decelerate)")),
        }
    }
}

impl fmt::Display for InadmissiblePolicy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::LeastViolation => "least_violation",
            Self::Decelerate => "decelerate",
        })
    }
}

/// The policy's σ̈ for inadmissible bounds.
pub fn inadmissible_command(
    policy: InadmissiblePolicy,
    beta1: &[f64],
    beta2: &[f64],
    tau_lo: &[f64],
    tau_hi: &[f64],
    bounds: &Bounds,
) -> f64 {
    match policy {
        InadmissiblePolicy::Decelerate => finite_or_zero(bounds.lo.min(bounds.hi)),
        InadmissiblePolicy::LeastViolation => {
            // Smallest v with max_i lo_i(v) ≤ min_i hi_i(v), lo/hi the bounds for limits widened by v.
            let widen = |v: f64| {
                let (mut l, mut h) = (f64::NEG_INFINITY, f64::INFINITY);
                for i in 0..beta1.len() {
                    let b1 = beta1[i];
                    if b1.abs() <= 1e-12 || !b1.is_finite() {
                        continue;
                    }
                    let (a, b) = ((tau_lo[i] - v - beta2[i]) / b1, (tau_hi[i] + v - beta2[i]) / b1);
                    let (x, y) = if b1 > 0.0 { (a, b) } else { (b, a) };
                    l = l.max(x);
                    h = h.min(y);
                }
                (l, h)
            };
            let mid = |(l, h): (f64, f64)| {
                finite_or_zero(if l.is_finite() && h.is_finite() { 0.5 * (l + h) } else { l.min(h) })
            };
            let infeasible = |v: f64| {
                let (l, h) = widen(v);
                l > h
            };
            let (mut a, mut b) = (0.0, 1.0);
            while infeasible(b) && b < 1e9 {
                b *= 2.0;
            }
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if infeasible(m) {
                    a = m;
                } else {
                    b = m;
                }
            }
            mid(widen(b))
        }
    }
}

fn finite_or_zero(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        0.0
    }
}

/// What a path-velocity controller did in one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CycleStatus {
    /// The nominal command was applied.
    #[default]
    Ok,
    /// The command was limited to keep the torques within limits.
    Limited,
    /// No command keeps every torque within limits; the policy's command was applied.
    Inadmissible,
    /// The controller failed and a fallback command was applied.
    Fallback,
    /// The path end is reached.
    Finished,
}

impl CycleStatus {
    /// Wire / CSV name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Limited => "limited",
            Self::Inadmissible => "inadmissible",
            Self::Fallback => "fallback",
            Self::Finished => "finished",
        }
    }
}

impl fmt::Display for CycleStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Which fallback a cycle used (status [`CycleStatus::Fallback`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Fallback {
    /// The previous plan, shifted by the elapsed time.
    ShiftedPlan,
    /// PVC: the nominal clamped to the instantaneous bounds.
    PvcClamp,
    /// The largest admissible deceleration (least violation when none is admissible).
    Decelerate,
}

/// The output of one cycle: the command and the controller's own account of the cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Command {
    /// Commanded path acceleration σ̈ \[m/s²\].
    pub sigma_dd: f64,
    /// The nominal σ̈ (from the offline plan) before limiting.
    pub nominal: f64,
    /// Instantaneous bounds `[σ̈_min, σ̈_max]` at the measured state.
    pub bounds: Bounds,
    /// What was done.
    pub status: CycleStatus,
    /// Predicted steps with inadmissible limits (MPC, under the warm start; 0 otherwise).
    pub predicted_inadmissible: u32,
    /// The controller's own time for this cycle \[µs\] (a remote controller: the round trip).
    pub solve_us: f64,
    /// Solver iterations of this cycle (MPC: QP iterations summed over the SQP; 0 for
    /// closed-form controllers).
    pub iterations: u32,
    /// The fallback used, if any.
    pub fallback: Option<Fallback>,
    /// The path end is reached: the command holds the reference there.
    pub finished: bool,
}

impl Default for Command {
    fn default() -> Self {
        Self {
            sigma_dd: 0.0,
            nominal: 0.0,
            bounds: Bounds::FREE,
            status: CycleStatus::Ok,
            predicted_inadmissible: 0,
            solve_us: 0.0,
            iterations: 0,
            fallback: None,
            finished: false,
        }
    }
}

impl Command {
    /// The command of a finished cycle: σ̈ = 0, status `finished`; the bounds stay those of the
    /// previous cycle.
    pub fn finish(&mut self) {
        self.sigma_dd = 0.0;
        self.nominal = 0.0;
        self.status = CycleStatus::Finished;
        self.predicted_inadmissible = 0;
        self.iterations = 0;
        self.fallback = None;
        self.finished = true;
    }
}

/// The path end as a controller sees it. The end is reached when the reference is at `σ_f`,
/// or when it stopped (σ̇ ≤ 1e-6 m/s) within [`END_TOLERANCE`] of it after a command that no
/// longer pushed on (σ̈ ≤ 1e-3 m/s²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathEnd {
    end: f64,
    last: f64,
}

impl PathEnd {
    /// For a path ending at `end` \[m\].
    pub fn new(end: f64) -> Self {
        Self { end, last: 0.0 }
    }

    /// `σ_f` \[m\].
    pub fn end(&self) -> f64 {
        self.end
    }

    /// The reference at `m` has reached the end (given the last recorded command).
    pub fn reached(&self, m: &Measured) -> bool {
        m.sigma >= self.end - 1e-12
            || (m.sigma_d <= 1e-6 && self.end - m.sigma < END_TOLERANCE && finite_or_zero(self.last) <= 1e-3)
    }

    /// Remembers the σ̈ the robot applies this cycle.
    pub fn record(&mut self, sigma_dd: f64) {
        self.last = sigma_dd;
    }
}

/// A controller's online estimate of how the robot differs from its model.
#[derive(Debug, Clone, Copy)]
pub struct ModelEstimate<'a> {
    /// Inertia scale κ: the robot's masses and inertias ≈ κ × the model's.
    pub inertia_scale: f64,
    /// Per-joint torque the model lacks \[N m\].
    pub disturbance: &'a [f64],
    /// Per-joint viscous friction the model lacks \[N m s/rad\] (empty when not estimated).
    pub viscous: &'a [f64],
}

/// A path-velocity controller: one decision per control cycle, deterministic, synchronous.
pub trait PathController: Send {
    /// Short name (`nominal`, `pvc`, …).
    fn name(&self) -> &str;
    /// Decides σ̈ for the measured state at time `t` \[s\] and reports the cycle in `out`
    /// (status, bounds, solve time, iterations, fallback, finished). In-process controllers
    /// allocate nothing here; a remote one's transport does.
    fn step(&mut self, t: f64, input: &Measured, out: &mut Command);
    /// The planned σ̈ for the next steps and their length \[s\] (predictive controllers;
    /// instantaneous ones have none).
    fn plan(&self) -> (&[f64], f64) {
        (&[], 0.0)
    }
    /// When the plan's first step starts \[s\] (the time of the `step` that made it; `None`: the
    /// last step's own time).
    fn plan_t0(&self) -> Option<f64> {
        None
    }
    /// The plan at the controller's own stages: σ̈ per stage and the stages' lengths \[s\],
    /// from [`PathController::plan_t0`] on (predictive controllers whose first stages are finer
    /// than [`PathController::plan`]'s uniform steps; empty otherwise).
    fn stage_plan(&self) -> (&[f64], &[f64]) {
        (&[], &[])
    }
    /// What the robot applied since the last `step`, as its next state reports it:
    /// `last` — the σ̈ \[m/s²\] of the cycle that ended at the new state (its own bridging or
    /// braking when the command came late; `None`: not reported); `missed` — states in between
    /// never reached the controller, so what was applied over the whole interval is not known.
    /// Called before the next `step` only when either is the case (no call: the last command
    /// was applied). A controller that remembers its command — the MPC's model correction and
    /// its input-rate state — takes it; the default ignores it. Allocation-free.
    fn applied(&mut self, _last: Option<f64>, _missed: bool) {}
    /// The controller's estimate of the robot's deviation from the model after the last step,
    /// if it makes one.
    fn model_estimate(&self) -> Option<ModelEstimate<'_>> {
        None
    }
}
