//! The files of an offline plan: `plan.csv`, `reference.csv` and the figures (torques over s
//! and t with limits, σ̇(s) with the maximum-velocity curve), and the time/energy trade-off of
//! `--sweep-energy` (Verscheure et al., Fig. 10).

use super::plot::{write_png, Panel, Series};
use super::write_file;
use crate::plan::{Method, Plan};
use crate::task::Task;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// The JSON summary of `pathvel plan` (keys are a contract: extend, never rename).
#[derive(Debug, Clone, Serialize)]
pub struct PlanSummary {
    /// Task name.
    pub task: String,
    /// Total time \[s\].
    pub duration_s: f64,
    /// Grid intervals N.
    pub grid: usize,
    /// Whether the grid was adapted (`planner.adapt_grid`, `--adapt-grid`).
    pub adapt_grid: bool,
    /// `socp`, `reach` or `shoot`.
    pub method: Method,
    /// `solved`, `almost_solved`, …
    pub status: String,
    /// The solver of an SOCP plan: `banded` or `clarabel` (null for reach and shoot).
    pub socp_solver: Option<crate::plan::socp::SocpSolver>,
    /// The profile class: `constant` or `linear` (`planner.profile`, `--profile`).
    pub profile: crate::plan::Profile,
    /// Solve time after sampling \[ms\].
    pub solve_ms: f64,
    /// Thermal energy `∫ Σ (τ_i/τ_max,i)² dt` \[s\].
    pub energy: f64,
    /// Time to sample the path dynamics \[ms\].
    pub sample_ms: f64,
    /// Largest torque beyond its limit along the executed profile (σ̈ constant or linear per
    /// interval as `profile` says, checked at 9 points per interval with the full dynamics)
    /// \[N m\].
    pub max_torque_violation_nm: f64,
    /// The executed profile's excesses: torque (N m and relative), joint acceleration and speed
    /// (relative to their limits).
    pub executed: crate::plan::ExecutedViolation,
    /// Path range `[s0, sf]`.
    pub path_range: [f64; 2],
    /// Whose dynamics were planned: `model` (the controller's) or `plant` (the simulated robot,
    /// `--plant`).
    pub robot: String,
    /// Files written.
    pub files: Vec<String>,
}

/// One point of the time/energy trade-off.
#[derive(Debug, Clone, Serialize)]
pub struct SweepPoint {
    /// γ1.
    pub gamma_energy: f64,
    /// Duration \[s\].
    pub duration_s: f64,
    /// Thermal energy \[s\].
    pub energy: f64,
    /// Duration over the time-optimal duration.
    pub duration_ratio: f64,
    /// Energy over the time-optimal plan's energy.
    pub energy_ratio: f64,
    /// Solver status.
    pub status: String,
}

/// Writes `plan.csv`, `reference.csv` and the figures; returns the file names.
///
/// # Errors
/// When a file cannot be written.
pub fn write_plan_outputs(dir: &Path, task: &Task, p: &Plan, period: f64) -> Result<Vec<String>, String> {
    let n = p.tau.len();
    let nj = p.torque_limit.len();
    let mut csv = String::from("s,t,sigma_dot,sigma_ddot");
    for i in 0..nj {
        let _ = write!(csv, ",tau_{}", i + 1);
    }
    csv.push_str(",sigma_dot_max\n");
    for k in 0..=n {
        let j = k.min(n - 1);
        // σ̈ at the node: the start of its interval (the end of the last one at the path end).
        let a = if k < n { p.a[k] } else { p.a_end[n - 1] };
        let _ = write!(csv, "{:.9},{:.9},{:.9},{:.9}", p.s[k], p.t[k], p.b[k].sqrt(), a);
        for i in 0..nj {
            let _ = write!(csv, ",{:.9}", p.tau[j][i]);
        }
        let _ = writeln!(csv, ",{:.9}", p.mvc[j].sqrt());
    }
    let mut files = vec![write_file(&dir.join("plan.csv"), &csv)?];
    let mut r = String::from("t,sigma,sigma_dot,sigma_ddot\n");
    for pt in p.sample(period) {
        let _ = writeln!(r, "{:.9},{:.9},{:.9},{:.9}", pt.t, pt.sigma, pt.sigma_dot, pt.sigma_ddot);
    }
    files.push(write_file(&dir.join("reference.csv"), &r)?);

    let s_mid: Vec<f64> = (0..n).map(|k| 0.5 * (p.s[k] + p.s[k + 1])).collect();
    let t_mid: Vec<f64> = (0..n).map(|k| 0.5 * (p.t[k] + p.t[k + 1])).collect();
    let names = task.model.joint_names();
    let torque_panels = |x: &[f64], x_label: &str, what: &str| -> Vec<Panel> {
        (0..nj)
            .map(|i| {
                let lim = p.torque_limit[i];
                let (x0, x1) = (x[0], x[n - 1]);
                Panel {
                    title: format!("{} — τ{} ({}) {what}", task.name, i + 1, names[i]),
                    x_label: x_label.into(),
                    y_label: "torque [N m]".into(),
                    series: vec![
                        Series::line(format!("τ{}", i + 1), x.iter().zip(&p.tau).map(|(x, t)| (*x, t[i])).collect(), i),
                        Series::dashed("limits", vec![(x0, lim), (x1, lim)], 7),
                        Series::dashed("", vec![(x0, -lim), (x1, -lim)], 7),
                    ],
                }
            })
            .collect()
    };
    let path = dir.join("plan_torque_s.png");
    write_png(&path, &torque_panels(&s_mid, "path position s", "over s"), 900)?;
    files.push(path.display().to_string());
    let path = dir.join("plan_torque_t.png");
    write_png(&path, &torque_panels(&t_mid, "time [s]", "over time"), 900)?;
    files.push(path.display().to_string());
    let speed = Panel {
        title: format!("{} — path speed ({}, T = {:.4} s)", task.name, p.method, p.duration),
        x_label: "path position s".into(),
        y_label: "ds/dt".into(),
        series: vec![
            Series::line("ṡ(s)", p.s.iter().zip(&p.b).map(|(s, b)| (*s, b.sqrt())).collect(), 0),
            Series::dashed(
                "maximum velocity curve",
                s_mid.iter().zip(&p.mvc).filter(|(_, m)| m.is_finite()).map(|(s, m)| (*s, m.sqrt())).collect(),
                1,
            ),
        ],
    };
    let accel = Panel {
        title: "path acceleration".into(),
        x_label: "path position s".into(),
        y_label: "d²s/dt²".into(),
        series: vec![Series::line(
            "s̈(s)",
            s_mid.iter().enumerate().map(|(k, s)| (*s, 0.5 * (p.a[k] + p.a_end[k]))).collect(),
            2,
        )],
    };
    let path = dir.join("plan_speed.png");
    write_png(&path, &[speed, accel], 900)?;
    files.push(path.display().to_string());
    Ok(files)
}

/// Writes `sweep_energy.csv` and `sweep_energy.png` into `dir`; returns the file names.
///
/// # Errors
/// When a file cannot be written.
pub fn write_sweep_outputs(dir: &Path, task: &Task, points: &[SweepPoint]) -> Result<Vec<String>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut csv = String::from("gamma_energy,duration_s,energy,duration_ratio,energy_ratio,status\n");
    for p in points {
        let _ = writeln!(
            csv,
            "{},{:.9},{:.9},{:.9},{:.9},{}",
            p.gamma_energy, p.duration_s, p.energy, p.duration_ratio, p.energy_ratio, p.status
        );
    }
    let mut files = vec![write_file(&dir.join("sweep_energy.csv"), &csv)?];
    let panel = Panel {
        title: format!("{} — time/energy trade-off (Verscheure et al. Fig. 10)", task.name),
        x_label: "normalised thermal energy E/E(γ1=0)".into(),
        y_label: "normalised duration T/T(γ1=0)".into(),
        series: vec![Series::line("γ1 sweep", points.iter().map(|p| (p.energy_ratio, p.duration_ratio)).collect(), 0)],
    };
    let path = dir.join("sweep_energy.png");
    write_png(&path, &[panel], 800)?;
    files.push(path.display().to_string());
    Ok(files)
}
