//! Offline time-optimal path parameterisation (docs/mathematics.md §2–4).
//!
//! Given a joint path `q(s)` and limits, find the fastest `ṡ(s)` with
//! `tau = m(s) s̈ + c(s) ṡ² + g(s)` within the torque limits (plus joint speed,
//! joint acceleration and tool speed limits), in the variables `a = s̈`, `b = ṡ²`:
//!
//! * [`Method::Socp`] — Verscheure et al.'s convex program on Clarabel, with the optional
//!   thermal-energy (γ1) and torque-rate (γ2) terms ([`socp`]).
//! * [`Method::Reach`] — TOPP-RA reachability: controllable sets backward, greedy forward;
//!   the fast path for the pure time-optimal problem ([`reach`]).
//! * [`Method::Shoot`] — Bobrow shooting with switching points, for cross-checking ([`shoot`]).
//!
//! All three read one [`PathSamples`] and so solve the same discrete problem. The result
//! is a [`Plan`]: grid `s_k`, `b_k`, `a_k`, midpoint torques, time stamps
//! `t_{k+1} = t_k + 2Δs_k/(√b_k + √b_{k+1})`, the maximum-velocity curve, and a
//! time-indexed reference `(σ, σ̇, σ̈)` at any sample period ([`Plan::sample`]).

pub mod cone;
pub mod nominal;
pub mod reach;
pub mod samples;
pub mod shoot;
pub mod socp;

pub use nominal::NominalProfile;
pub use samples::{PathSamples, Profile};

use crate::model::RobotModel;
use crate::path::JointPath;
use serde::Serialize;
use std::time::{Duration, Instant};

/// Resolved limits, one entry per joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    /// Symmetric torque limits \[N m\].
    pub torque: Vec<f64>,
    /// Joint speed limits \[rad/s\] (∞: none).
    pub joint_velocity: Vec<f64>,
    /// Joint acceleration limits \[rad/s²\] (∞: none).
    pub joint_acceleration: Vec<f64>,
    /// Tool speed limit \[m/s\] (∞: none).
    pub tool_speed: f64,
}

impl Limits {
    /// Torque limits only (from the model's URDF efforts).
    pub fn torque_only(model: &RobotModel) -> Self {
        let n = model.n_dof();
        Self {
            torque: model.effort_limits(),
            joint_velocity: vec![f64::INFINITY; n],
            joint_acceleration: vec![f64::INFINITY; n],
            tool_speed: f64::INFINITY,
        }
    }
}

/// Planning method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Second-order cone program (Verscheure), Clarabel.
    Socp,
    /// Reachability (TOPP-RA).
    Reach,
    /// Bobrow shooting.
    Shoot,
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "socp" => Ok(Method::Socp),
            "reach" => Ok(Method::Reach),
            "shoot" => Ok(Method::Shoot),
            other => Err(format!("unknown method \"{other}\" (socp, reach, shoot)")),
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Method::Socp => "socp",
            Method::Reach => "reach",
            Method::Shoot => "shoot",
        })
    }
}

/// Outcome of a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// Solved to full accuracy.
    Solved,
    /// Clarabel's reduced-accuracy solution: usable, but say so.
    AlmostSolved,
    /// Iteration or time limit reached.
    MaxIterations,
    /// The solver found the problem infeasible.
    Infeasible,
    /// The solver failed numerically.
    NumericalError,
    /// The method finished but its own profile exceeds a torque limit by more than
    /// [`LIMIT_TOLERANCE`] of it at the grid's sample points (`shoot` can: its switching points
    /// are found by integration, not by the constraints) — a number to read, not to execute.
    ViolatesLimits,
}

/// Relative torque excess beyond which a finished plan is reported `violates_limits`.
pub const LIMIT_TOLERANCE: f64 = 1e-6;

impl std::fmt::Display for PlanStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = serde_json::to_value(self).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default();
        f.write_str(&s)
    }
}

/// Why planning failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// No feasible speed at a path position.
    #[error("infeasible at path position s = {s:.6}: {detail}")]
    Infeasible {
        /// The first position found infeasible.
        s: f64,
        /// Why.
        detail: String,
    },
    /// The path has zero length.
    #[error("the path has zero length")]
    ZeroLength,
    /// `q'(s) = 0`: the path does not move the joints there.
    #[error("degenerate path: q'(s) = 0 at s = {s:.6} (the path does not move the joints; remove the segment)")]
    Degenerate {
        /// Where.
        s: f64,
    },
    /// Bad arguments.
    #[error("{0}")]
    Invalid(String),
    /// The solver rejected the problem.
    #[error("{0}")]
    Solver(String),
}

/// Planner settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanSettings {
    /// Method.
    pub method: Method,
    /// Grid intervals N.
    pub grid: usize,
    /// γ1 (SOCP only).
    pub gamma_energy: f64,
    /// γ2 (SOCP only).
    pub gamma_rate: f64,
    /// Path speed at the start.
    pub start_speed: f64,
    /// Path speed at the end.
    pub end_speed: f64,
    /// Place the `grid` intervals where a first time-optimal pass on the uniform grid has its
    /// σ̈ change fast ([`adapted_samples`]) instead of uniformly.
    pub adapt_grid: bool,
    /// The SOCP's solver.
    pub socp_solver: socp::SocpSolver,
    /// The profile class: constant σ̈ per interval (toppra's scheme) or linear σ̈ with every
    /// limit certified along each interval.
    pub profile: Profile,
}

impl Default for PlanSettings {
    fn default() -> Self {
        Self {
            method: Method::Reach,
            grid: 1000,
            gamma_energy: 0.0,
            gamma_rate: 0.0,
            start_speed: 0.0,
            end_speed: 0.0,
            adapt_grid: false,
            socp_solver: socp::SocpSolver::Banded,
            profile: Profile::Constant,
        }
    }
}

impl PlanSettings {
    /// Checks the settings.
    ///
    /// # Errors
    /// A message naming the bad setting.
    pub fn validate(&self) -> Result<(), PlanError> {
        if self.grid < 2 {
            return Err(PlanError::Invalid(format!("grid must be at least 2, got {}", self.grid)));
        }
        for (name, v) in [
            ("gamma_energy", self.gamma_energy),
            ("gamma_rate", self.gamma_rate),
            ("start_speed", self.start_speed),
            ("end_speed", self.end_speed),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(PlanError::Invalid(format!("{name} must be finite and ≥ 0, got {v}")));
            }
        }
        if self.method == Method::Shoot && self.profile == Profile::Linear {
            return Err(PlanError::Invalid(
                "the shoot method integrates a constant σ̈ per interval: use profile = \"constant\" with it, or the reach or socp method".into(),
            ));
        }
        if self.method != Method::Socp && (self.gamma_energy > 0.0 || self.gamma_rate > 0.0) {
            return Err(PlanError::Invalid(format!(
                "gamma_energy and gamma_rate need the socp method ({} is time-optimal only)",
                self.method
            )));
        }
        Ok(())
    }
}

/// A time-parameterised path.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// Method used.
    pub method: Method,
    /// Outcome.
    pub status: PlanStatus,
    /// Grid nodes `s_k`.
    pub s: Vec<f64>,
    /// `b_k = ṡ²` on the nodes.
    pub b: Vec<f64>,
    /// `a_k = s̈` at the start of each interval.
    pub a: Vec<f64>,
    /// `s̈` at the end of each interval (equal to `a` with the constant profile; σ̈ runs
    /// linearly from `a_k` to `a_end_k` over interval `k`, and `b = σ̇²` follows
    /// `b_k + 2 a_k ξ + (a_end_k − a_k) ξ² / Δs_k`).
    pub a_end: Vec<f64>,
    /// The profile class.
    pub profile: Profile,
    /// Time at every node \[s\].
    pub t: Vec<f64>,
    /// Torques at every interval midpoint, `tau[k][i]` \[N m\].
    pub tau: Vec<Vec<f64>>,
    /// The maximum-velocity curve in `b` per interval (∞ when unbounded).
    pub mvc: Vec<f64>,
    /// Symmetric torque limits used.
    pub torque_limit: Vec<f64>,
    /// Total time \[s\].
    pub duration: f64,
    /// Thermal energy `∫ Σ (τ_i/τ_max,i)² dt` \[s\].
    pub energy: f64,
    /// Wall-clock time of the solve (after sampling).
    #[serde(skip)]
    pub solve_time: Duration,
    /// The solver of an SOCP plan (`None` for the other methods).
    pub socp_solver: Option<socp::SocpSolver>,
}

/// One sample of a time-indexed reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RefPoint {
    /// Time \[s\].
    pub t: f64,
    /// Path position σ.
    pub sigma: f64,
    /// Path speed σ̇.
    pub sigma_dot: f64,
    /// Path acceleration σ̈.
    pub sigma_ddot: f64,
}

/// How far a plan, executed as the reference executes it (σ̈ constant or linear per interval as
/// its profile class says, `b = σ̇²` accordingly linear or quadratic in `s` within it), goes beyond the limits it was planned for — checked densely in `s`
/// with the full inverse dynamics (RNEA and the joints' friction), not at the planner's samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct ExecutedViolation {
    /// Largest torque beyond its limit \[N m\] (0 when none).
    pub torque_nm: f64,
    /// The largest torque excess as a fraction of its limit.
    pub torque_relative: f64,
    /// The largest joint acceleration excess as a fraction of its limit (0 without limits).
    pub acceleration_relative: f64,
    /// The largest joint speed excess as a fraction of its limit (0 without limits).
    pub speed_relative: f64,
}

/// Checks `plan` on `path` for `model` at `per_interval` points per interval (both nodes
/// included) against `limits`.
pub fn executed_violation(
    model: &RobotModel,
    path: &dyn JointPath,
    plan: &Plan,
    limits: &Limits,
    per_interval: usize,
) -> ExecutedViolation {
    let n = model.n_dof();
    let mut ws = crate::dynamics::Workspace::new(model);
    let mut pt = crate::path::JointPoint::zeros(n);
    let (mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n]);
    let mut out = ExecutedViolation::default();
    let m = per_interval.max(2);
    for k in 0..plan.a.len() {
        let (s0, s1) = (plan.s[k], plan.s[k + 1]);
        for p in 0..m {
            // The ends a hair inside the interval: at a breakpoint or a friction reversal the
            // path dynamics jump, and each interval runs on its own side of the jump.
            let u = (p as f64 / (m - 1) as f64).clamp(ONE_SIDED, 1.0 - ONE_SIDED);
            let s = s0 + u * (s1 - s0);
            let (a, b) = (plan.accel_in(k, s - s0), plan.b_in(k, s - s0));
            path.eval(s, &mut pt);
            let v = b.sqrt();
            for i in 0..n {
                qd[i] = pt.dq[i] * v;
                qdd[i] = pt.dq[i] * a + pt.ddq[i] * b;
            }
            let tau = crate::dynamics::rnea(model, &mut ws, pt.q.as_slice(), &qd, &qdd, None);
            for i in 0..n {
                let t = tau[i] + samples::coulomb_torque(model, i, pt.dq[i]) + model.joints[i].friction.viscous * qd[i];
                let lim = limits.torque[i];
                out.torque_nm = out.torque_nm.max(t.abs() - lim);
                out.torque_relative = out.torque_relative.max((t.abs() - lim) / lim);
                let (am, vm) = (limits.joint_acceleration[i], limits.joint_velocity[i]);
                if am.is_finite() {
                    out.acceleration_relative = out.acceleration_relative.max((qdd[i].abs() - am) / am);
                }
                if vm.is_finite() {
                    out.speed_relative = out.speed_relative.max((qd[i].abs() - vm) / vm);
                }
            }
        }
    }
    out
}

/// How far inside an interval [`executed_violation`] checks its ends, as a fraction of its width.
const ONE_SIDED: f64 = 1e-9;

/// Plans on a path: samples the dynamics, then solves.
///
/// # Errors
/// [`PlanError`]: infeasible task (naming the first infeasible position), zero-length or
/// degenerate path, bad settings.
pub fn plan(
    model: &RobotModel,
    path: &dyn JointPath,
    limits: &Limits,
    settings: &PlanSettings,
) -> Result<Plan, PlanError> {
    settings.validate()?;
    solve(&samples(model, path, limits, settings)?, settings)
}

/// The path samples [`plan`] solves on: the grid of `settings` (uniform, or adapted with
/// `adapt_grid`) with nodes on both sides of every breakpoint (the constant profile) or a node at
/// each, read one-sidedly (the linear profile: [`PathSamples::with_kinks`]).
///
/// # Errors
/// As [`plan`].
pub fn samples(
    model: &RobotModel,
    path: &dyn JointPath,
    limits: &Limits,
    settings: &PlanSettings,
) -> Result<PathSamples, PlanError> {
    match (settings.adapt_grid, settings.profile) {
        (true, _) => adapted_samples(model, path, limits, settings),
        (false, Profile::Constant) => PathSamples::with_breakpoints(model, path, limits, settings.grid),
        (false, Profile::Linear) => PathSamples::with_kinks(model, path, limits, settings.grid),
    }
}

/// Path samples on a grid adapted to the problem: a first time-optimal pass (reachability) on
/// the uniform grid, then the same number of intervals placed with density
/// `ρ ∝ √(|σ̈'| / (σ̇² + 0.01 σ̇²_max)^1.5)`, at least a quarter of the mean (docs/mathematics.md §3).
///
/// # Errors
/// As [`plan`].
pub fn adapted_samples(
    model: &RobotModel,
    path: &dyn JointPath,
    limits: &Limits,
    settings: &PlanSettings,
) -> Result<PathSamples, PlanError> {
    let first = PathSamples::with_breakpoints(model, path, limits, settings.grid)?;
    let (b0, bn) = (settings.start_speed.powi(2), settings.end_speed.powi(2));
    let b = reach::solve(&first, b0, bn)?;
    let nodes = adapted_nodes(&first.s, &b, settings.grid);
    match settings.profile {
        Profile::Constant => PathSamples::with_breakpoints_on(model, path, limits, nodes),
        Profile::Linear => PathSamples::with_kinks_on(model, path, limits, nodes),
    }
}

/// `grid + 1` nodes from `s[0]` to `s[N]` for the profile `b` on the nodes `s`, with density
/// `ρ ∝ √(|σ̈'| / (b + 0.01 b_max)^1.5)`, at least a quarter of the mean.
///
/// Why: a constant σ̈ per interval that holds a limit at both of its ends falls short of a
/// σ̈ that follows the limit by `~|σ̈'| Δs / 2`, so each interval loses `~|σ̈'| Δs²` of speed²,
/// and a loss of speed² costs time as `b^{-3/2}`. Equidistributing that cost over the
/// intervals gives the density (the optimum of `Σ w_k Δs_k²` at fixed `N` has `Δs ∝ w^{-1/2}`).
/// The floor bounds every interval to 4 × the uniform width, so the limits between the nodes
/// hold about as well as on the uniform grid. Measured on six random joint splines: the excess
/// over the continuous optimum falls 2.2–2.9 × at every N (tests/plan.rs).
fn adapted_nodes(s: &[f64], b: &[f64], grid: usize) -> Vec<f64> {
    let n = s.len() - 1;
    let ds = |k: usize| s[k + 1] - s[k];
    let a: Vec<f64> = (0..n).map(|k| (b[k + 1] - b[k]) / (2.0 * ds(k))).collect();
    let b_max = b.iter().fold(0.0f64, |m, &x| m.max(x));
    let mut rho: Vec<f64> = (0..n)
        .map(|k| {
            let left = if k > 0 { (a[k] - a[k - 1]).abs() } else { 0.0 };
            let right = if k + 1 < n { (a[k + 1] - a[k]).abs() } else { 0.0 };
            let slope = left.max(right) / ds(k);
            let speed2 = 0.5 * (b[k] + b[k + 1]) + ADAPT_SPEED_FLOOR * b_max;
            (slope / speed2.powf(1.5)).sqrt()
        })
        .map(|r| if r.is_finite() { r } else { 0.0 })
        .collect();
    let length = s[n] - s[0];
    // The floor, against the mean it raises (a fixed point: each pass shrinks the error 4 ×).
    for _ in 0..12 {
        let mean = (0..n).map(|k| rho[k] * ds(k)).sum::<f64>() / length;
        let floor = if mean > 0.0 { ADAPT_DENSITY_FLOOR * mean } else { 1.0 };
        rho.iter_mut().for_each(|r| *r = r.max(floor));
    }
    let mut cum = vec![0.0; n + 1];
    for k in 0..n {
        cum[k + 1] = cum[k] + rho[k] * ds(k);
    }
    let mut out = Vec::with_capacity(grid + 1);
    out.push(s[0]);
    let mut k = 0;
    for j in 1..grid {
        let target = cum[n] * j as f64 / grid as f64;
        while k + 1 < n && cum[k + 1] <= target {
            k += 1;
        }
        out.push((s[k] + (target - cum[k]) / rho[k]).min(s[k + 1]));
    }
    out.push(s[n]);
    out.dedup_by(|x, y| *x <= *y);
    out
}

/// The speed² below which [`adapted_nodes`] weighs a loss as at this fraction of the peak.
const ADAPT_SPEED_FLOOR: f64 = 0.01;
/// The least node density of [`adapted_nodes`], relative to the mean.
const ADAPT_DENSITY_FLOOR: f64 = 0.25;

/// Solves on already sampled path dynamics.
///
/// # Errors
/// As [`plan`].
pub fn solve(samples: &PathSamples, settings: &PlanSettings) -> Result<Plan, PlanError> {
    settings.validate()?;
    let (b0, bn) = (settings.start_speed.powi(2), settings.end_speed.powi(2));
    let start = Instant::now();
    let mut socp_solver = None;
    let linear = settings.profile == Profile::Linear;
    let (b, m, status) = match settings.method {
        Method::Reach if linear => {
            let (b, m) = reach::solve_linear(samples, b0, bn)?;
            (b, m, PlanStatus::Solved)
        }
        Method::Reach => (reach::solve(samples, b0, bn)?, Vec::new(), PlanStatus::Solved),
        Method::Shoot => (shoot::solve(samples, b0, bn)?, Vec::new(), PlanStatus::Solved),
        Method::Socp => {
            if let Some((s, detail)) = reach::first_infeasible(samples) {
                return Err(PlanError::Infeasible { s, detail });
            }
            let w = socp::Weights { energy: settings.gamma_energy, rate: settings.gamma_rate };
            let sol = socp::solve(samples, b0, bn, w, settings.socp_solver, settings.profile)?;
            if sol.status == PlanStatus::Infeasible {
                // Name the position with the reachability analysis.
                reach::solve(samples, b0, bn)?;
            }
            socp_solver = Some(sol.solver);
            (sol.b, sol.m, sol.status)
        }
    };
    let solve_time = start.elapsed();
    let mut plan = Plan::from_profile(samples, settings.method, status, b, &m, solve_time);
    plan.socp_solver = socp_solver;
    // Judged where the method was asked to hold the limits (the sample points).
    let excess = (0..samples.intervals())
        .map(|k| match linear {
            true => samples.relative_excess_linear(k, plan.b[k], m[k], plan.b[k + 1]),
            false => samples.relative_excess(k, plan.a[k], plan.b[k], plan.b[k + 1]),
        })
        .fold(0.0, f64::max);
    if plan.status == PlanStatus::Solved && excess > LIMIT_TOLERANCE {
        plan.status = PlanStatus::ViolatesLimits;
    }
    Ok(plan)
}

/// The time to run the first fraction `frac` ∈ [0, 1] of an interval of width `ds` whose
/// `b = σ̇²` is the quadratic Bézier with control points `b0, m, b1` (σ̈ linear from
/// `(m − b0)/ds` to `(b1 − m)/ds`): `∫ dξ / √b(ξ)`. Exact for a constant σ̈, `m = (b0 + b1)/2`
/// (`2ξ / (√b0 + √b(ξ))`); otherwise Gauss–Legendre on sub-ranges graded towards a small end
/// (within 5.3e-13 of a 40-digit quadrature at starts, stops and near-stops). ∞ when the
/// interval is never crossed.
pub fn interval_time(b0: f64, m: f64, b1: f64, ds: f64, frac: f64) -> f64 {
    let x = frac * ds;
    if m == 0.5 * (b0 + b1) {
        let bx = b0 + (b1 - b0) * frac;
        let denom = b0.max(0.0).sqrt() + bx.max(0.0).sqrt();
        return if denom > 0.0 {
            2.0 * x / denom
        } else if x > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
    }
    ds * graded_time(b0, m, b1, frac)
}

/// `∫₀^f dt / √P(t)` for the quadratic Bézier `P = b0 (1−t)² + 2m t(1−t) + b1 t²` (every term
/// ≥ 0 for `m ≥ 0`: no cancellation where `P` is small). Each end gets sub-ranges growing
/// geometrically (× 4) from the scale on which `P` changes there (`P/|P'|`, or `2|P'|/|P''|`
/// where `P` vanishes), up to the middle; each sub-range is 16-point Gauss–Legendre after the
/// substitution `t = t0 + (t1 − t0)(3w² − 2w³)`, which keeps the integrand smooth where `P`
/// vanishes at an end (a start or a stop at rest); the half next to `f` runs in the distance
/// from it. Within 5.3e-13 of mpmath's 40-digit quadrature on starts, stops and near-stops down
/// to end values 1e-20 of the other end's (`tests/plan.rs::interval_times_match_mpmath`).
/// ∞ where `P` and `P'` vanish together at an end (rest that is never left).
fn graded_time(b0: f64, m: f64, b1: f64, f: f64) -> f64 {
    if !(f > 0.0) {
        return 0.0;
    }
    let p = |t: f64| b0 * (1.0 - t) * (1.0 - t) + 2.0 * m * t * (1.0 - t) + b1 * t * t;
    let dp = |t: f64| 2.0 * (m - b0) * (1.0 - t) + 2.0 * (b1 - m) * t;
    let ddp = 2.0 * (b0 - 2.0 * m + b1);
    let scale = |t: f64| {
        let (v, d) = (p(t), dp(t).abs());
        let mut h = f64::INFINITY;
        if v > 0.0 && d > 0.0 {
            h = h.min(v / d);
        }
        if d > 0.0 && ddp != 0.0 {
            h = h.min(2.0 * d / ddp.abs());
        }
        if v <= 0.0 && d == 0.0 {
            0.0
        } else {
            h
        }
    };
    let (left, right) = (scale(0.0), scale(f));
    if left == 0.0 || right == 0.0 {
        return f64::INFINITY;
    }
    // 16-point Gauss–Legendre of `1/√q` over `[x0, x1]` after the smoothstep substitution.
    let gauss = |q: &dyn Fn(f64) -> f64, x0: f64, x1: f64| {
        let mut sum = 0.0;
        for (&node, &weight) in GAUSS16_NODES.iter().zip(&GAUSS16_WEIGHTS) {
            let w = 0.5 * (1.0 + node);
            let (phi, dphi) = (w * w * (3.0 - 2.0 * w), 6.0 * w * (1.0 - w));
            let v = q(x0 + (x1 - x0) * phi);
            if !(v > 0.0) {
                return f64::INFINITY;
            }
            sum += 0.5 * weight * dphi / v.sqrt();
        }
        (x1 - x0) * sum
    };
    // The half next to each end in the distance from that end (so that `1 − t` near a stop at
    // `t = 1` keeps its digits): `P(t)` and `P(f − d)` through the mirrored Bézier in `u = 1 − t`.
    let mid = 0.5 * f;
    let tail = 1.0 - f;
    let p_from_end = |d: f64| {
        let u = tail + d;
        b1 * (1.0 - u) * (1.0 - u) + 2.0 * m * u * (1.0 - u) + b0 * u * u
    };
    let mut total = 0.0;
    for (q, h0) in [(&p as &dyn Fn(f64) -> f64, left), (&p_from_end as &dyn Fn(f64) -> f64, right)] {
        let mut cuts = [0.0; GRADES + 2];
        let mut n = 1;
        let mut h = h0;
        while n <= GRADES && h < mid {
            cuts[n] = h;
            n += 1;
            h *= 4.0;
        }
        cuts[n] = mid;
        total += cuts[..=n].windows(2).filter(|w| w[1] > w[0]).map(|w| gauss(q, w[0], w[1])).sum::<f64>();
    }
    total
}

/// The most sub-ranges [`graded_time`] gives an end (scales down to 4⁻⁴⁰ of the range).
const GRADES: usize = 40;

/// Gauss–Legendre nodes on [−1, 1] (16 points).
const GAUSS16_NODES: [f64; 16] = [
    -0.9894009349916499,
    -0.9445750230732326,
    -0.8656312023878318,
    -0.755404408355003,
    -0.6178762444026438,
    -0.45801677765722737,
    -0.2816035507792589,
    -0.09501250983763744,
    0.09501250983763744,
    0.2816035507792589,
    0.45801677765722737,
    0.6178762444026438,
    0.755404408355003,
    0.8656312023878318,
    0.9445750230732326,
    0.9894009349916499,
];

/// Gauss–Legendre weights for [`GAUSS16_NODES`].
const GAUSS16_WEIGHTS: [f64; 16] = [
    0.027152459411754176,
    0.062253523938647456,
    0.0951585116824926,
    0.12462897125553407,
    0.1495959888165767,
    0.16915651939500265,
    0.18260341504492364,
    0.18945061045506864,
    0.18945061045506864,
    0.18260341504492364,
    0.16915651939500265,
    0.1495959888165767,
    0.12462897125553407,
    0.0951585116824926,
    0.062253523938647456,
    0.027152459411754176,
];

impl Plan {
    /// Builds a plan from `b` on the nodes and, for the linear profile, each interval's
    /// Bézier control point `m_k` (empty: the constant profile): accelerations, torques, times,
    /// energy.
    pub fn from_profile(
        samples: &PathSamples,
        method: Method,
        status: PlanStatus,
        b: Vec<f64>,
        m: &[f64],
        solve_time: Duration,
    ) -> Self {
        let n = samples.intervals();
        let nj = samples.n_dof;
        let profile = if m.is_empty() { Profile::Constant } else { Profile::Linear };
        let (mut a, mut a_end) = (vec![0.0; n], vec![0.0; n]);
        let mut t = vec![0.0; n + 1];
        let mut tau = vec![vec![0.0; nj]; n];
        let mut energy = 0.0;
        for k in 0..n {
            let ds = samples.ds(k);
            let b_mid = if m.is_empty() {
                a[k] = (b[k + 1] - b[k]) / (2.0 * ds);
                a_end[k] = a[k];
                0.5 * (b[k] + b[k + 1])
            } else {
                a[k] = (m[k] - b[k]) / ds;
                a_end[k] = (b[k + 1] - m[k]) / ds;
                0.25 * (b[k] + 2.0 * m[k] + b[k + 1])
            };
            let mk = if m.is_empty() { 0.5 * (b[k] + b[k + 1]) } else { m[k] };
            let dt = interval_time(b[k], mk, b[k + 1], ds, 1.0);
            t[k + 1] = t[k] + dt;
            samples.torque_mid(k, 0.5 * (a[k] + a_end[k]), b_mid, &mut tau[k]);
            energy += tau[k].iter().zip(&samples.tau_max).map(|(x, m)| (x / m).powi(2)).sum::<f64>() * dt;
        }
        let mvc = reach::max_velocity_curve(samples).into_iter().map(|v| v.unwrap_or(0.0)).collect();
        Self {
            method,
            status,
            s: samples.s.clone(),
            duration: t[n],
            b,
            a,
            a_end,
            profile,
            t,
            tau,
            mvc,
            torque_limit: samples.tau_max.clone(),
            energy,
            solve_time,
            socp_solver: None,
        }
    }

    /// The interval of path position `s` (clamped to the path) and the offset into it.
    fn locate(&self, s: f64) -> (usize, f64) {
        let n = self.s.len() - 1;
        let s = s.clamp(self.s[0], self.s[n]);
        let k = self.s.partition_point(|&x| x <= s).saturating_sub(1).min(n - 1);
        (k, s - self.s[k])
    }

    /// `b = σ̇²` at offset `xi` into interval `k`.
    pub fn b_in(&self, k: usize, xi: f64) -> f64 {
        let ds = self.s[k + 1] - self.s[k];
        (self.b[k] + 2.0 * self.a[k] * xi + (self.a_end[k] - self.a[k]) * xi * xi / ds).max(0.0)
    }

    /// σ̈ at offset `xi` into interval `k`.
    pub fn accel_in(&self, k: usize, xi: f64) -> f64 {
        let ds = self.s[k + 1] - self.s[k];
        self.a[k] + (self.a_end[k] - self.a[k]) * (xi / ds).clamp(0.0, 1.0)
    }

    /// Path speed `ṡ` at the nodes.
    pub fn speed(&self) -> Vec<f64> {
        self.b.iter().map(|b| b.sqrt()).collect()
    }

    /// Nominal path speed at path position `s` (the profile's exact `√b`). Clamped to the path.
    pub fn speed_at(&self, s: f64) -> f64 {
        let (k, xi) = self.locate(s);
        self.b_in(k, xi).sqrt()
    }

    /// Nominal path acceleration at `s`.
    pub fn accel_at(&self, s: f64) -> f64 {
        let (k, xi) = self.locate(s);
        self.accel_in(k, xi)
    }

    /// Time-indexed reference sampled every `period` seconds from 0 to the duration
    /// (the last sample at the end). With the constant profile `s̈ = a_k` within an interval, so
    /// `σ(t)` is exactly quadratic there; with the linear one `σ(t)` solves the interval's time
    /// map ([`interval_time`]) for the offset, and `σ̇`, `σ̈` are the profile's there.
    pub fn sample(&self, period: f64) -> Vec<RefPoint> {
        let mut out = Vec::new();
        if !(period > 0.0) || !self.duration.is_finite() {
            return out;
        }
        let n = self.s.len() - 1;
        let steps = (self.duration / period).floor() as usize;
        let mut k = 0;
        for i in 0..=steps {
            let t = (i as f64 * period).min(self.duration);
            while k + 1 < n && self.t[k + 1] <= t {
                k += 1;
            }
            let tau = t - self.t[k];
            let point = if self.a[k] == self.a_end[k] {
                let v0 = self.b[k].sqrt();
                RefPoint {
                    t,
                    sigma: (self.s[k] + v0 * tau + 0.5 * self.a[k] * tau * tau).min(self.s[n]),
                    sigma_dot: (v0 + self.a[k] * tau).max(0.0),
                    sigma_ddot: self.a[k],
                }
            } else {
                let xi = self.offset_at(k, tau);
                RefPoint {
                    t,
                    sigma: (self.s[k] + xi).min(self.s[n]),
                    sigma_dot: self.b_in(k, xi).sqrt(),
                    sigma_ddot: self.accel_in(k, xi),
                }
            };
            out.push(point);
        }
        if out.last().is_some_and(|p| p.t < self.duration) {
            out.push(RefPoint {
                t: self.duration,
                sigma: self.s[n],
                sigma_dot: self.b[n].sqrt(),
                sigma_ddot: self.a_end[n - 1],
            });
        }
        out
    }

    /// The offset into interval `k` reached `tau` seconds after its start: Newton's method on
    /// the interval's time map (which rises with the offset at the rate `1/σ̇`), kept within a
    /// bracket that bisection narrows whenever a step leaves it.
    fn offset_at(&self, k: usize, tau: f64) -> f64 {
        let ds = self.s[k + 1] - self.s[k];
        let m = self.b[k] + ds * self.a[k];
        let time = |x: f64| interval_time(self.b[k], m, self.b[k + 1], ds, x / ds);
        if tau >= self.t[k + 1] - self.t[k] {
            return ds;
        }
        let (mut lo, mut hi) = (0.0, ds);
        let v0 = self.b[k].sqrt();
        let mut x = if v0 > 0.0 { (v0 * tau).min(ds) } else { 0.5 * ds };
        let tol = 1e-14 * (self.t[k + 1] - self.t[k]);
        for _ in 0..60 {
            let f = time(x) - tau;
            if f.abs() <= tol {
                break;
            }
            if f > 0.0 {
                hi = x;
            } else {
                lo = x;
            }
            let step = x - f * self.b_in(k, x).sqrt();
            x = if step > lo && step < hi { step } else { 0.5 * (lo + hi) };
            if hi - lo <= 1e-15 * ds {
                break;
            }
        }
        x
    }

    /// Largest violation of the nominal symmetric torque limits over all intervals \[N m\]
    /// (0 when none).
    pub fn max_torque_violation(&self) -> f64 {
        self.tau.iter().flat_map(|row| row.iter().zip(&self.torque_limit).map(|(t, m)| t.abs() - m)).fold(0.0, f64::max)
    }

    /// The largest torque excess as a fraction of its limit.
    pub fn max_relative_torque_violation(&self) -> f64 {
        self.tau
            .iter()
            .flat_map(|row| row.iter().zip(&self.torque_limit).map(|(t, m)| (t.abs() - m) / m))
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `∫₀¹ Δ dt / √(α t² + β t + γ)` in closed form (Gradshteyn & Ryzhik 2.261), for `α ≠ 0`.
    fn closed_form(b0: f64, m: f64, b1: f64, ds: f64, frac: f64) -> f64 {
        let (al, be, ga) = (b0 - 2.0 * m + b1, 2.0 * (m - b0), b0);
        let p = |t: f64| al * t * t + be * t + ga;
        let f = |t: f64| {
            if al > 0.0 {
                (2.0 * (al * p(t)).sqrt() + 2.0 * al * t + be).ln() / al.sqrt()
            } else {
                -((2.0 * al * t + be) / (be * be - 4.0 * al * ga).sqrt()).clamp(-1.0, 1.0).asin() / (-al).sqrt()
            }
        };
        ds * (f(frac) - f(0.0))
    }

    /// The interval time against its closed form on well-conditioned cases: accelerating and
    /// decelerating, a start at rest and a stop at rest (where the integrand is singular), whole
    /// and partial intervals; exact for a constant σ̈ (near-stops: `tests/plan.rs`, against
    /// mpmath).
    #[test]
    fn interval_times_match_the_closed_form() {
        let ds = 0.01;
        // (b0, m, b1): α > 0, α < 0, start at rest, stop at rest.
        let cases = [(0.5, 0.6, 0.9), (0.5, 0.8, 0.9), (0.0, 0.02, 0.03), (0.04, 0.03, 0.0), (1.0, 0.7, 0.6)];
        for (b0, m, b1) in cases {
            for frac in [0.25, 0.5, 1.0] {
                let ours = interval_time(b0, m, b1, ds, frac);
                let exact = closed_form(b0, m, b1, ds, frac);
                assert!((ours - exact).abs() <= 1e-10 * exact, "({b0}, {m}, {b1}) frac {frac}: {ours} vs {exact}");
            }
        }
        let (b0, a) = (0.3, 2.0);
        let b1 = b0 + 2.0 * a * ds;
        let exact = 2.0 * ds / (b0.sqrt() + b1.sqrt());
        assert!((interval_time(b0, 0.5 * (b0 + b1), b1, ds, 1.0) - exact).abs() < 1e-15);
        assert_eq!(interval_time(0.0, 0.0, 0.0, ds, 1.0), f64::INFINITY);
        // At rest with σ̈ rising from 0: never leaves.
        assert_eq!(interval_time(0.0, 0.0, 3.0 * ds * ds, ds, 1.0), f64::INFINITY);
    }
}
