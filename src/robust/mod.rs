//! Robust time-optimal path tracking after Cahill (seed 001, FORMULATION §9): model
//! identification on the simulator ([`ident`]), the joint-space tracking laws ([`law`]), the
//! acceleration disturbance, gain selection, compensation torques and the worst-case
//! controllable region ([`mod@design`]), and the online trajectory generation ([`online`]).

pub mod design;
pub mod ident;
pub mod law;
pub mod online;

use crate::plan::PathSamples;
use crate::sim::closed_loop::{self, LoopSettings, RobotSide, SimLog};
use crate::task::Task;
use design::{Cwc, Envelope};
use law::{JointTracking, LawKind};
use nalgebra::DVector;
use online::Robust;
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
    /// Half-width of the compensation envelope in samples (seed: 50).
    pub envelope_samples: usize,
    /// Table step of `C_wc` \[m\] (seed: 0.001).
    pub cwc_ds: f64,
    /// Fraction of each torque limit held back besides the envelope when computing `C_wc`
    /// (not in the seed: the boundary runs along the maximum-velocity curve, where the
    /// admissible interval closes within a few cycles of any unmodelled torque).
    pub torque_margin: f64,
}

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

/// `[robust]` keys; all optional.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RobustSection {
    tolerance_rad: Option<f64>,
    iterations: Option<usize>,
    initial_kp: Option<f64>,
    envelope_samples: Option<usize>,
    cwc_ds: Option<f64>,
    torque_margin: Option<f64>,
}

/// The robust settings of a task: defaults, overridden by `[robust]`.
///
/// # Errors
/// A message naming an unknown or invalid key.
pub fn settings_for(task: &Task) -> Result<RobustSettings, String> {
    let sec: RobustSection = toml::Value::Table(task.raw.robust.clone())
        .try_into()
        .map_err(|e| format!("{}: [robust]: {e}", task.file.display()))?;
    let d = RobustSettings::default();
    let s = RobustSettings {
        tolerance_rad: sec.tolerance_rad.unwrap_or(d.tolerance_rad),
        iterations: sec.iterations.unwrap_or(d.iterations),
        initial_kp: sec.initial_kp.unwrap_or(d.initial_kp),
        envelope_samples: sec.envelope_samples.unwrap_or(d.envelope_samples),
        cwc_ds: sec.cwc_ds.unwrap_or(d.cwc_ds),
        torque_margin: sec.torque_margin.unwrap_or(d.torque_margin),
    };
    if !(0.0..0.5).contains(&s.torque_margin) {
        return Err(format!(
            "{}: [robust] torque_margin must be in [0, 0.5), got {}",
            task.file.display(),
            s.torque_margin
        ));
    }
    let bad =
        |k: &str, v: f64| Err(format!("{}: [robust] {k} must be finite and positive, got {v}", task.file.display()));
    if !(s.tolerance_rad.is_finite() && s.tolerance_rad > 0.0) {
        return bad("tolerance_rad", s.tolerance_rad);
    }
    if !(s.initial_kp.is_finite() && s.initial_kp > 0.0) {
        return bad("initial_kp", s.initial_kp);
    }
    let (s0, sf) = task.path.range();
    if !(s.cwc_ds.is_finite() && s.cwc_ds >= 1e-7 * (sf - s0).max(1.0) && s.cwc_ds <= sf - s0) {
        return Err(format!(
            "{}: [robust] cwc_ds must lie in [1e-7 × path length, path length], got {}",
            task.file.display(),
            s.cwc_ds
        ));
    }
    if s.iterations > 20 {
        return Err(format!("{}: [robust] iterations = {} (at most 20)", task.file.display(), s.iterations));
    }
    Ok(s)
}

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

/// Largest |f(σ_k) − q_k| per joint over a run.
pub fn joint_errors(path: &dyn crate::path::JointPath, log: &SimLog) -> Vec<f64> {
    let n = log.n;
    let mut jp = crate::path::JointPoint::zeros(n);
    let mut e = vec![0.0f64; n];
    for k in 0..log.cycles() {
        path.eval(log.sigma[k], &mut jp);
        for (i, q) in log.row(&log.q, k).iter().enumerate() {
            e[i] = e[i].max((jp.q[i] - q).abs());
        }
    }
    e
}

fn rows(v: &[f64], n: usize) -> Vec<DVector<f64>> {
    v.chunks(n).map(DVector::from_column_slice).collect()
}

/// What the design needs to run the closed loop: a fresh plant per run and the robot side.
pub struct Bench<'a> {
    /// The task.
    pub task: &'a Task,
    /// A fresh true robot at the start.
    pub plant: &'a dyn Fn() -> crate::sim::SimPlant,
    /// The robot side (impedance for the Cartesian reference, σ integration).
    pub robot: RobotSide,
    /// Loop timing.
    pub settings: LoopSettings,
    /// The task's joint path tabulated for the loop ([`crate::path::TabulatedPath`]).
    pub path: std::sync::Arc<dyn crate::path::JointPath>,
}

/// Segments of the tabulated joint path the control loop follows.
pub const PATH_SEGMENTS: usize = 4000;

impl Bench<'_> {
    /// The computed-torque law along the task's joint path with `kp`, `kv = 2 √kp`.
    pub fn law(&self, kp: &[f64]) -> JointTracking {
        JointTracking::new(
            self.task.model.clone(),
            self.path.clone(),
            LawKind::ComputedTorque,
            kp.to_vec(),
            JointTracking::critically_damped(kp),
        )
    }

    /// Robot side and controller for gains and a region.
    pub fn build(&self, kp: &[f64], cwc: Cwc) -> (RobotSide, Robust) {
        let mut robot = self.robot.clone();
        robot.joint_law = Some(self.law(kp));
        (robot, Robust::new(self.law(kp), &self.task.limits.torque, cwc, self.settings.period))
    }
}

/// The path samples with torque limits reduced by an envelope.
fn reduced(samples: &PathSamples, tau_max: &[f64], env: &Envelope, margin: f64) -> Result<PathSamples, String> {
    let mut s = samples.clone();
    s.set_torque_bounds(|sm, i| {
        let m = (tau_max[i] * (1.0 - margin) - env.at(sm, i)).max(0.0);
        (-m, m)
    })
    .map_err(|e| e.to_string())?;
    Ok(s)
}

/// Cahill's iteration (seed 001 §4–6): run the closed loop, take its acceleration
/// disturbance, choose per joint the computed-torque gain whose predicted error is ε ± 10 %,
/// compute the compensation torques and their envelope over s, reduce the torque limits by
/// it, recompute `C_wc` (and the robust offline plan), run again.
///
/// # Errors
/// Bad settings, a region that cannot be computed (the envelope eats the torque limits).
pub fn design(bench: &Bench, mut progress: Option<&mut dyn FnMut(&str)>) -> Result<RobustDesign, String> {
    let task = bench.task;
    let s = settings_for(task)?;
    let n = task.model.n_dof();
    let dt = bench.settings.period;
    let tau_max = &task.limits.torque;
    let samples = PathSamples::new(&task.model, task.path.as_ref(), &task.plan_limits(), task.plan_settings().grid)
        .map_err(|e| format!("{}: robust path samples: {e}", task.file.display()))?;
    let mut env = Envelope::zero(n);
    let mut kp = vec![s.initial_kp; n];
    let mut correction = vec![1.0; n];
    let mut iterations: Vec<Iteration> = Vec::new();
    let ctx = |e: String| format!("{}: robust: {e}", task.file.display());
    loop {
        let it = iterations.len();
        let red = reduced(&samples, tau_max, &env, s.torque_margin).map_err(ctx)?;
        let cwc = Cwc::new(&red, dt, s.cwc_ds).map_err(ctx)?;
        let env_max: Vec<f64> = (0..n).map(|i| env.env.iter().fold(0.0f64, |m, e| m.max(e[i]))).collect();
        if it == s.iterations {
            let robust_plan_duration_s = design::shoot_duration(&red, &cwc, dt);
            return Ok(RobustDesign {
                settings: s,
                iterations,
                kp,
                envelope_max_nm: env_max,
                robust_plan_duration_s,
                cwc,
            });
        }
        if let Some(p) = progress.as_mut() {
            p(&format!("design run {} of {}", it + 1, s.iterations));
        }
        let (mut robot, mut ctl) = bench.build(&kp, cwc);
        let mut plant = (bench.plant)();
        let log = closed_loop::run(&mut ctl, &mut plant, &mut robot, &bench.settings, None);
        let sum = closed_loop::summarize(&task.name, "robust", 0.0, &log, tau_max);
        let q = rows(&log.q, n);
        let tau = rows(&log.tau_app, n);
        let qdd_d = design::acceleration_disturbance(&task.model, &q, &tau, dt);
        let measured = joint_errors(task.path.as_ref(), &log);
        // The Euler model of the error dynamics misses the sampled loop's own lag: scale the
        // target by how far the last prediction was from what this run measured (not in the
        // seed; 1 on the first run, so that run is the seed's plain bisection).
        if let Some(prev) = iterations.last() {
            for i in 0..n {
                correction[i] = (measured[i] / prev.euler_error_rad[i].max(1e-12)).clamp(0.5, 2.0);
            }
        }
        let mut next = vec![0.0; n];
        let mut predicted = vec![0.0; n];
        let mut euler = vec![0.0; n];
        let mut e = Vec::with_capacity(n);
        let mut ed = Vec::with_capacity(n);
        for i in 0..n {
            let d: Vec<f64> = qdd_d.iter().map(|v| v[i]).collect();
            let (k, peak) = design::select_gain(&d, s.tolerance_rad / correction[i], dt, design::GAIN_BAND);
            let (ei, edi) = design::error_response(&d, k, dt);
            next[i] = k;
            predicted[i] = peak * correction[i];
            euler[i] = peak;
            e.push(ei);
            ed.push(edi);
        }
        let tau_pd = design::compensation_torques(&task.model, &q, &next, &e, &ed);
        env = Envelope::new(&log.sigma, &tau_pd, s.envelope_samples);
        iterations.push(Iteration {
            kp: kp.clone(),
            envelope_max_nm: env_max,
            finished: sum.finished,
            duration_s: sum.duration_s,
            max_joint_error_rad: measured,
            max_torque_violation_nm: sum.max_torque_violation_nm,
            next_kp: next.clone(),
            predicted_error_rad: predicted,
            euler_error_rad: euler,
        });
        kp = next;
    }
}
