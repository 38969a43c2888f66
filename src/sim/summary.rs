//! The `simulate` summary of a closed-loop run ([`summarize`]): duration, torque violations,
//! cycle counts by status, path and joint errors, contact force over the steady phase, the
//! controller's step times.

use super::closed_loop::SimLog;
use crate::control::CycleStatus;
use crate::path::{JointPath, JointPoint};
use nalgebra::Vector3;
use serde::Serialize;

/// Contact counts as steady after this long without interruption \[s\].
pub const STEADY_CONTACT_S: f64 = 0.5;

/// The `simulate` JSON summary (keys are a contract: extend, never rename).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SimSummary {
    /// Task name.
    pub task: String,
    /// Controller name.
    pub controller: String,
    /// The path end was reached.
    pub finished: bool,
    /// Time to the path end (or the simulated time when not finished) \[s\].
    pub duration_s: f64,
    /// Duration of the offline plan made with the model \[s\].
    pub plan_duration_s: f64,
    /// Control cycles logged.
    pub cycles: usize,
    /// Max over time and joints of requested |τ| beyond its limit \[N m\].
    pub max_torque_violation_nm: f64,
    /// The same, over cycles that were not inadmissible \[N m\].
    pub max_torque_violation_admissible_nm: f64,
    /// Cycles with a requested torque beyond a limit.
    pub torque_violation_cycles: usize,
    /// Cycles with inadmissible acceleration limits.
    pub inadmissible_cycles: usize,
    /// Cycles where the command was limited.
    pub limited_cycles: usize,
    /// First and last limited cycle time \[s\].
    pub limited_first_s: Option<f64>,
    /// Last limited cycle time \[s\].
    pub limited_last_s: Option<f64>,
    /// Max |tangential deviation| (true tool vs reference) \[mm\].
    pub max_tangential_error_mm: f64,
    /// Max |normal deviation| \[mm\].
    pub max_normal_error_mm: f64,
    /// Max |binormal deviation| \[mm\] (0 for a curve in a plane).
    pub max_binormal_error_mm: f64,
    /// Max |x − x_ref|, the whole deviation of the true tool from the reference \[mm\].
    pub max_path_error_mm: f64,
    /// Max angle between the true tool axis and the axis the law holds \[deg\] (null where the
    /// law holds no orientation).
    pub max_orientation_error_deg: Option<f64>,
    /// Cycles in the steady contact phase.
    pub steady_contact_cycles: usize,
    /// Mean |contact force| over the steady contact phase \[N\] (null without contact).
    pub contact_force_mean_n: Option<f64>,
    /// The task's target normal force \[N\]: the steady force of each surface the reference
    /// starts behind, in series with the impedance's stiffness along its normal (null when the
    /// reference touches no surface).
    pub contact_force_target_n: Option<f64>,
    /// Standard deviation of |contact force| over the steady contact phase \[N\].
    pub contact_force_std_n: Option<f64>,
    /// Mean normal force (the contact force without friction) over the steady contact phase
    /// \[N\] (null without contact) — what `contact_force_target_n` predicts.
    pub contact_normal_force_mean_n: Option<f64>,
    /// Its standard deviation \[N\].
    pub contact_normal_force_std_n: Option<f64>,
    /// Predicted inadmissible steps summed over the run, on the warm starts (MPC; 0 otherwise).
    pub predicted_inadmissible_steps: u64,
    /// Cycles that used a fallback command.
    pub fallback_cycles: usize,
    /// Controller step time, median \[µs\].
    pub solve_us_p50: f64,
    /// 99th percentile \[µs\].
    pub solve_us_p99: f64,
    /// Maximum \[µs\].
    pub solve_us_max: f64,
    /// Max over time and joints of |f(σ) − q|, the joint path at the reference position vs
    /// the measured joints \[rad\] (robust's tolerance ε is on this; null when not computed).
    pub max_joint_error_rad: Option<f64>,
    /// Duration of the oracle: the time-optimal plan for the simulated (true) robot \[s\] (null
    /// when not computed).
    pub oracle_duration_s: Option<f64>,
    /// `duration_s / oracle_duration_s − 1` (null without an oracle or when not finished).
    pub optimality_gap: Option<f64>,
    /// Total variation of the commanded σ̈ over the run, `Σ |σ̈_k − σ̈_{k−1}|` \[m/s²\].
    pub sigma_ddot_total_variation: f64,
    /// The same of the oracle's σ̈ sampled at the control period \[m/s²\] (null without one).
    pub oracle_sigma_ddot_total_variation: Option<f64>,
    /// The controller's estimate of how the robot differs from the model at the end of the run
    /// (null for controllers that estimate nothing).
    pub model_correction: Option<ModelCorrection>,
}

/// A controller's online estimate of the robot's deviation from the model.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ModelCorrection {
    /// Inertia scale κ: the robot's masses and inertias ≈ κ × the model's.
    pub inertia_scale: f64,
    /// Per-joint torque the model lacks (friction and other unmodelled torques) \[N m\].
    pub disturbance_nm: Vec<f64>,
    /// κ over the run: smallest and largest estimate.
    pub inertia_scale_range: [f64; 2],
    /// Per-joint viscous friction the model lacks \[N m s/rad\].
    pub viscous_nm_s_per_rad: Vec<f64>,
}

/// Requested torque beyond its limit at cycle `k` (0 when within).
pub fn torque_violation(log: &SimLog, tau_max: &[f64], k: usize) -> f64 {
    log.row(&log.tau_req, k).iter().zip(tau_max).fold(0.0, |m, (t, l)| m.max(t.abs() - l))
}

/// Percentile `p ∈ [0, 1]` of `v` (nearest rank); 0 for an empty slice.
pub fn percentile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let k = ((p * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1;
    s[k]
}

/// Mean and standard deviation (`None` for no samples).
fn mean_std(x: &[f64]) -> (Option<f64>, Option<f64>) {
    if x.is_empty() {
        return (None, None);
    }
    let m = x.iter().sum::<f64>() / x.len() as f64;
    let var = x.iter().map(|f| (f - m).powi(2)).sum::<f64>() / x.len() as f64;
    (Some(m), Some(var.sqrt()))
}

/// Summary of a run; a torque counts as violating beyond its limit + 1e-9 N m (rounding).
pub fn summarize(task: &str, controller: &str, plan_duration: f64, log: &SimLog, tau_max: &[f64]) -> SimSummary {
    let cycles = log.cycles();
    let tol = 1e-9;
    let (mut maxv, mut maxv_adm, mut viol) = (0.0f64, 0.0f64, 0);
    let (mut inad, mut limited, mut fallback) = (0, 0, 0);
    let (mut lf, mut ll) = (None, None);
    let (mut et, mut en, mut eb, mut ep) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut contact_since = log.contact_since_start;
    let mut steady = Vec::new();
    let mut steady_normal = Vec::new();
    for k in 0..cycles {
        let v = torque_violation(log, tau_max, k);
        maxv = maxv.max(v);
        if v > tol {
            viol += 1;
        }
        match log.status[k] {
            CycleStatus::Inadmissible => inad += 1,
            CycleStatus::Fallback => fallback += 1,
            CycleStatus::Limited => {
                limited += 1;
                lf = lf.or(Some(log.t[k]));
                ll = Some(log.t[k]);
            }
            _ => {}
        }
        if log.status[k] != CycleStatus::Inadmissible {
            maxv_adm = maxv_adm.max(v);
        }
        et = et.max(log.error[3 * k].abs());
        en = en.max(log.error[3 * k + 1].abs());
        eb = eb.max(log.error[3 * k + 2].abs());
        let d = Vector3::new(
            log.tool[3 * k] - log.reference[3 * k],
            log.tool[3 * k + 1] - log.reference[3 * k + 1],
            log.tool[3 * k + 2] - log.reference[3 * k + 2],
        );
        ep = ep.max(d.norm());
        let f = Vector3::new(log.force[3 * k], log.force[3 * k + 1], log.force[3 * k + 2]).norm();
        if f > 0.0 {
            let since = *contact_since.get_or_insert(log.t[k]);
            if log.t[k] - since >= STEADY_CONTACT_S - 1e-12 {
                steady.push(f);
                steady_normal.push(log.normal_force.get(k).copied().unwrap_or(f));
            }
        } else {
            contact_since = None;
        }
    }
    let (mean, std) = mean_std(&steady);
    let (normal_mean, normal_std) = mean_std(&steady_normal);
    let duration = log.finish_time.unwrap_or_else(|| log.t.last().copied().unwrap_or(0.0));
    SimSummary {
        task: task.into(),
        controller: controller.into(),
        finished: log.finished,
        duration_s: duration,
        plan_duration_s: plan_duration,
        cycles,
        max_torque_violation_nm: maxv,
        max_torque_violation_admissible_nm: maxv_adm,
        torque_violation_cycles: viol,
        inadmissible_cycles: inad,
        limited_cycles: limited,
        limited_first_s: lf,
        limited_last_s: ll,
        max_tangential_error_mm: et * 1e3,
        max_normal_error_mm: en * 1e3,
        max_binormal_error_mm: eb * 1e3,
        max_path_error_mm: ep * 1e3,
        max_orientation_error_deg: (!log.orientation_error_deg.is_empty())
            .then(|| log.orientation_error_deg.iter().copied().fold(0.0, f64::max)),
        steady_contact_cycles: steady.len(),
        contact_force_mean_n: mean,
        contact_force_target_n: None,
        contact_force_std_n: std,
        contact_normal_force_mean_n: normal_mean,
        contact_normal_force_std_n: normal_std,
        predicted_inadmissible_steps: log.predicted_inadmissible.iter().map(|&p| u64::from(p)).sum(),
        fallback_cycles: fallback,
        solve_us_p50: percentile(&log.solve_us, 0.5),
        solve_us_p99: percentile(&log.solve_us, 0.99),
        solve_us_max: log.solve_us.iter().copied().fold(0.0, f64::max),
        max_joint_error_rad: None,
        oracle_duration_s: None,
        optimality_gap: None,
        sigma_ddot_total_variation: total_variation(&log.sigma_dd[..moving_cycles(log)]),
        oracle_sigma_ddot_total_variation: None,
        model_correction: model_correction(log),
    }
}

/// Largest |f(σ_k) − q_k| per joint over a run: the joint path at the reference position
/// against the measured joints \[rad\].
pub fn joint_errors(path: &dyn JointPath, log: &SimLog) -> Vec<f64> {
    let n = log.n;
    let mut jp = JointPoint::zeros(n);
    let mut e = vec![0.0f64; n];
    for k in 0..log.cycles() {
        path.eval(log.sigma[k], &mut jp);
        for (i, q) in log.row(&log.q, k).iter().enumerate() {
            e[i] = e[i].max((jp.q[i] - q).abs());
        }
    }
    e
}

/// `Σ |x_k − x_{k−1}|` over the finite entries.
pub fn total_variation(x: &[f64]) -> f64 {
    x.windows(2).filter(|w| w[0].is_finite() && w[1].is_finite()).map(|w| (w[1] - w[0]).abs()).sum()
}

fn model_correction(log: &SimLog) -> Option<ModelCorrection> {
    let kappa = *log.inertia_scale.last()?;
    let n = log.n;
    let k = log.inertia_scale.len();
    let last = |v: &[f64]| v.get((k - 1) * n..k * n).map(<[f64]>::to_vec).unwrap_or_default();
    let (disturbance_nm, viscous_nm_s_per_rad) = (last(&log.disturbance), last(&log.viscous));
    let lo = log.inertia_scale.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = log.inertia_scale.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Some(ModelCorrection { inertia_scale: kappa, disturbance_nm, inertia_scale_range: [lo, hi], viscous_nm_s_per_rad })
}

/// Cycles before the finished one (the σ̈ the controller chose while moving).
fn moving_cycles(log: &SimLog) -> usize {
    log.status.iter().position(|s| *s == CycleStatus::Finished).unwrap_or(log.cycles())
}
