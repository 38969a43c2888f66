//! `pathvel plan`: the offline time-optimal plan of a task, and its time/energy trade-off.

use crate::output::plan::{write_plan_outputs, write_sweep_outputs, PlanSummary, SweepPoint};
use crate::plan::socp::SocpSolver;
use crate::plan::{self, Method, Plan, PlanSettings};
use crate::task::Task;
use std::path::PathBuf;

/// Options of `pathvel plan`.
#[derive(Debug, Clone, Default)]
pub struct PlanOptions {
    /// Task file.
    pub task: PathBuf,
    /// Overrides `planner.grid`.
    pub grid: Option<usize>,
    /// Overrides `planner.method`.
    pub method: Option<Method>,
    /// Overrides `planner.gamma_energy`.
    pub gamma_energy: Option<f64>,
    /// Overrides `planner.gamma_rate`.
    pub gamma_rate: Option<f64>,
    /// Output folder for CSV and PNG files.
    pub out: Option<PathBuf>,
    /// Sample period of the time-indexed reference in `reference.csv` \[s\] (default: the
    /// task's control period).
    pub sample_period: Option<f64>,
    /// Plan for the task's simulated robot (masses × `model.mass_scale`, the plant's friction)
    /// within the full limits: the oracle's problem.
    pub plant: bool,
    /// Adapt the grid (sets `planner.adapt_grid`).
    pub adapt_grid: bool,
    /// The SOCP's solver (overrides `planner.socp_solver`).
    pub socp_solver: Option<SocpSolver>,
    /// The profile class (overrides `planner.profile`).
    pub profile: Option<plan::Profile>,
}

fn settings_for(task: &Task, o: &PlanOptions) -> PlanSettings {
    let mut s = task.plan_settings();
    if let Some(g) = o.grid {
        s.grid = g;
    }
    if let Some(m) = o.method {
        s.method = m;
    }
    if let Some(g) = o.gamma_energy {
        s.gamma_energy = g;
    }
    if let Some(g) = o.gamma_rate {
        s.gamma_rate = g;
    }
    s.adapt_grid |= o.adapt_grid;
    if let Some(v) = o.socp_solver {
        s.socp_solver = v;
    }
    if let Some(v) = o.profile {
        s.profile = v;
    }
    if s.method != Method::Socp && o.method.is_none() && (s.gamma_energy > 0.0 || s.gamma_rate > 0.0) {
        s.method = Method::Socp;
    }
    s
}

/// Points per interval (both nodes included) at which the executed profile is checked.
pub const EXECUTED_POINTS: usize = 9;

/// Runs `pathvel plan`.
///
/// # Errors
/// A message for a bad task, an infeasible plan, or unwritable outputs.
pub fn plan_command(o: &PlanOptions) -> Result<(PlanSummary, Plan), String> {
    let task = Task::from_file(&o.task).map_err(|e| e.to_string())?;
    let settings = settings_for(&task, o);
    settings.validate().map_err(|e| e.to_string())?;
    let t0 = std::time::Instant::now();
    let (model, limits) =
        if o.plant { (task.plant_model(), task.limits.clone()) } else { ((*task.model).clone(), task.plan_limits()) };
    let samples = plan::samples(&model, task.path.as_ref(), &limits, &settings).map_err(|e| e.to_string())?;
    let sample_ms = t0.elapsed().as_secs_f64() * 1e3;
    let p = plan::solve(&samples, &settings).map_err(|e| e.to_string())?;
    // The profile as the reference executes it, checked densely with the full dynamics.
    let executed = plan::executed_violation(&model, task.path.as_ref(), &p, &limits, EXECUTED_POINTS);
    let mut files = Vec::new();
    if let Some(dir) = &o.out {
        let period = o.sample_period.unwrap_or(1.0 / task.raw.rates.control_hz);
        // Bounded like every size a user gives: at most 10⁷ reference samples.
        if !(period.is_finite() && period > 0.0) || p.duration / period > 1e7 {
            return Err(format!(
                "--sample-period must be a positive number of seconds giving at most 10^7 samples of the {:.4} s plan, got {period}",
                p.duration
            ));
        }
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        files = write_plan_outputs(dir, &task, &p, period)?;
    }
    let (s0, sf) = task.path.range();
    Ok((
        PlanSummary {
            task: task.name.clone(),
            duration_s: p.duration,
            grid: settings.grid,
            adapt_grid: settings.adapt_grid,
            method: settings.method,
            status: p.status.to_string(),
            socp_solver: p.socp_solver,
            profile: settings.profile,
            solve_ms: p.solve_time.as_secs_f64() * 1e3,
            energy: p.energy,
            sample_ms,
            max_torque_violation_nm: executed.torque_nm,
            executed,
            path_range: [s0, sf],
            robot: if o.plant { "plant" } else { "model" }.into(),
            files,
        },
        p,
    ))
}

/// The γ1 values of the trade-off sweep.
pub const SWEEP_GAMMAS: [f64; 12] = [0.0, 0.003, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0];

/// Runs `pathvel plan --sweep-energy`: SOCP plans over γ1, the normalised trade-off curve
/// (Verscheure et al. 2009, Fig. 10) as CSV and PNG in `out` (default `out/<task>`).
///
/// # Errors
/// As [`plan_command`].
pub fn sweep_energy_command(o: &PlanOptions) -> Result<(Vec<SweepPoint>, Vec<String>), String> {
    let task = Task::from_file(&o.task).map_err(|e| e.to_string())?;
    let mut settings = settings_for(&task, o);
    settings.method = Method::Socp;
    settings.gamma_rate = o.gamma_rate.unwrap_or(task.raw.planner.gamma_rate);
    let samples =
        plan::samples(&task.model, task.path.as_ref(), &task.plan_limits(), &settings).map_err(|e| e.to_string())?;
    let mut points: Vec<SweepPoint> = Vec::new();
    for &g in &SWEEP_GAMMAS {
        settings.gamma_energy = g;
        let p = plan::solve(&samples, &settings).map_err(|e| e.to_string())?;
        let (t0, e0) = points.first().map_or((p.duration, p.energy), |f| (f.duration_s, f.energy));
        points.push(SweepPoint {
            gamma_energy: g,
            duration_s: p.duration,
            energy: p.energy,
            duration_ratio: p.duration / t0,
            energy_ratio: p.energy / e0,
            status: p.status.to_string(),
        });
    }
    let dir = o.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&task.name));
    let files = write_sweep_outputs(&dir, &task, &points)?;
    Ok((points, files))
}
