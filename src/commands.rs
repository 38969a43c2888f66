//! The work behind the CLI verbs (`main.rs` only parses arguments): loading the task,
//! running, writing CSV and PNG outputs, and the JSON summaries scripts read.

use crate::plan::{self, Method, PathSamples, Plan, PlanSettings};
use crate::plot::{write_png, Panel, Series};
use crate::pvc::InadmissiblePolicy;
use crate::sim::closed_loop::SimSummary;
use crate::sim::scenario::{write_outputs, ControllerKind, Scenario};
use crate::task::Task;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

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
}

/// The JSON summary of `pathvel plan` (keys are a contract: extend, never rename).
#[derive(Debug, Clone, Serialize)]
pub struct PlanSummary {
    /// Task name.
    pub task: String,
    /// Total time \[s\].
    pub duration_s: f64,
    /// Grid intervals N.
    pub grid: usize,
    /// `socp`, `reach` or `shoot`.
    pub method: Method,
    /// `solved`, `almost_solved`, …
    pub status: String,
    /// Solve time after sampling \[ms\].
    pub solve_ms: f64,
    /// Thermal energy `∫ Σ (τ_i/τ_max,i)² dt` \[s\].
    pub energy: f64,
    /// Time to sample the path dynamics \[ms\].
    pub sample_ms: f64,
    /// Largest torque beyond its limit at any grid interval \[N m\].
    pub max_torque_violation_nm: f64,
    /// Path range `[s0, sf]`.
    pub path_range: [f64; 2],
    /// Files written.
    pub files: Vec<String>,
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
    if s.method != Method::Socp && o.method.is_none() && (s.gamma_energy > 0.0 || s.gamma_rate > 0.0) {
        s.method = Method::Socp;
    }
    s
}

/// Runs `pathvel plan`.
///
/// # Errors
/// A message for a bad task, an infeasible plan, or unwritable outputs.
pub fn plan_command(o: &PlanOptions) -> Result<(PlanSummary, Plan), String> {
    let task = Task::from_file(&o.task).map_err(|e| e.to_string())?;
    let settings = settings_for(&task, o);
    settings.validate().map_err(|e| e.to_string())?;
    let t0 = std::time::Instant::now();
    let samples = PathSamples::new(&task.model, task.path.as_ref(), &task.plan_limits(), settings.grid)
        .map_err(|e| e.to_string())?;
    let sample_ms = t0.elapsed().as_secs_f64() * 1e3;
    let p = plan::solve(&samples, &settings).map_err(|e| e.to_string())?;
    let mut files = Vec::new();
    if let Some(dir) = &o.out {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let period = o.sample_period.unwrap_or(1.0 / task.raw.rates.control_hz);
        files = write_plan_outputs(dir, &task, &p, period)?;
    }
    let (s0, sf) = task.path.range();
    Ok((
        PlanSummary {
            task: task.name.clone(),
            duration_s: p.duration,
            grid: settings.grid,
            method: settings.method,
            status: p.status.to_string(),
            solve_ms: p.solve_time.as_secs_f64() * 1e3,
            energy: p.energy,
            sample_ms,
            max_torque_violation_nm: p.max_torque_violation(),
            path_range: [s0, sf],
            files,
        },
        p,
    ))
}

fn write_file(path: &Path, text: &str) -> Result<String, String> {
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path.display().to_string())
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
        let _ = write!(csv, "{:.9},{:.9},{:.9},{:.9}", p.s[k], p.t[k], p.b[k].sqrt(), p.a[j]);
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
        series: vec![Series::line("s̈(s)", s_mid.iter().zip(&p.a).map(|(s, a)| (*s, *a)).collect(), 2)],
    };
    let path = dir.join("plan_speed.png");
    write_png(&path, &[speed, accel], 900)?;
    files.push(path.display().to_string());
    Ok(files)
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

/// The γ1 values of the trade-off sweep.
pub const SWEEP_GAMMAS: [f64; 12] = [0.0, 0.003, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0];

/// Runs `pathvel plan --sweep-energy`: SOCP plans over γ1, the normalised trade-off curve
/// (seed 002 Fig. 10) as CSV and PNG in `out` (default `out/<task>`).
///
/// # Errors
/// As [`plan_command`].
pub fn sweep_energy_command(o: &PlanOptions) -> Result<(Vec<SweepPoint>, Vec<String>), String> {
    let task = Task::from_file(&o.task).map_err(|e| e.to_string())?;
    let mut settings = settings_for(&task, o);
    settings.method = Method::Socp;
    settings.gamma_rate = o.gamma_rate.unwrap_or(task.raw.planner.gamma_rate);
    let samples = PathSamples::new(&task.model, task.path.as_ref(), &task.plan_limits(), settings.grid)
        .map_err(|e| e.to_string())?;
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
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut csv = String::from("gamma_energy,duration_s,energy,duration_ratio,energy_ratio,status\n");
    for p in &points {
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
    Ok((points, files))
}

/// Options of `pathvel simulate`.
#[derive(Debug, Clone)]
pub struct SimulateOptions {
    /// Task file.
    pub task: PathBuf,
    /// Controller.
    pub controller: ControllerKind,
    /// Inadmissible policy override.
    pub policy: Option<InadmissiblePolicy>,
    /// MPC horizon override.
    pub horizon: Option<usize>,
    /// Output folder.
    pub out: Option<PathBuf>,
    /// Show progress on stderr.
    pub progress: bool,
}

/// `pathvel simulate`: one closed-loop run; returns the summary and the files written.
///
/// # Errors
/// A message for a bad task, a non-Cartesian path, an infeasible plan or unwritable outputs.
pub fn simulate_command(o: &SimulateOptions) -> Result<(SimSummary, Vec<String>), String> {
    simulate_run(o).map(|(s, f, _)| (s, f))
}

/// As [`simulate_command`], with the robust controller's design when it ran.
///
/// # Errors
/// As [`simulate_command`].
pub fn simulate_run(
    o: &SimulateOptions,
) -> Result<(SimSummary, Vec<String>, Option<crate::robust::RobustDesign>), String> {
    let mut task = Task::from_file(&o.task).map_err(|e| e.to_string())?;
    if o.horizon.is_some() {
        task.raw.controller.horizon = o.horizon;
    }
    if o.progress && o.controller == ControllerKind::Robust {
        eprintln!("robust: designing (runs, disturbance, gains, C_wc)…");
    }
    let mut sc = Scenario::new(task, o.controller, o.policy)?;
    let max = sc.settings.max_time;
    let mut show = |t: f64| {
        eprint!("\r{}: t = {t:6.2} s (max {max:.1} s)", o.controller);
    };
    let log = if o.progress { sc.run(Some(&mut show)) } else { sc.run(None) };
    if o.progress {
        eprintln!();
    }
    let summary = sc.summarize(&log);
    let files = match &o.out {
        Some(dir) => write_outputs(dir, &sc, &log, &o.controller.to_string())?,
        None => Vec::new(),
    };
    Ok((summary, files, sc.robust.take()))
}

/// `pathvel simulate --compare a,b,…`: the same task under each controller, one summary per
/// controller (outputs in `out/<controller>/`).
///
/// # Errors
/// As [`simulate_command`], naming the controller that failed.
pub fn compare_command(
    o: &SimulateOptions,
    kinds: &[ControllerKind],
) -> Result<(Vec<SimSummary>, Vec<String>), String> {
    let mut rows = Vec::new();
    let mut files = Vec::new();
    for (i, k) in kinds.iter().enumerate() {
        if o.progress {
            eprintln!("compare: {k} ({} of {})", i + 1, kinds.len());
        }
        let one = SimulateOptions { controller: *k, out: o.out.as_ref().map(|d| d.join(k.to_string())), ..o.clone() };
        let (s, f) = simulate_command(&one).map_err(|e| format!("{k}: {e}"))?;
        rows.push(s);
        files.extend(f);
    }
    Ok((rows, files))
}

/// A text table of simulation summaries, one row per run.
pub fn summary_table(rows: &[SimSummary]) -> String {
    let opt = |v: Option<f64>| v.map(|x| format!("{x:.4}")).unwrap_or_else(|| "-".into());
    let mut s = format!(
        "{:<10} {:>8} {:>10} {:>9} {:>11} {:>9} {:>9} {:>10} {:>10} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
        "controller",
        "finished",
        "duration_s",
        "cycles",
        "max_viol_nm",
        "viol_cyc",
        "inadm_cyc",
        "limit_cyc",
        "e_t_mm",
        "e_n_mm",
        "F_mean_n",
        "F_std_n",
        "e_q_mrad",
        "solve_p99"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<10} {:>8} {:>10.4} {:>9} {:>11.4} {:>9} {:>9} {:>10} {:>10.4} {:>9.3} {:>9} {:>9} {:>9} {:>9.1}",
            r.controller,
            r.finished,
            r.duration_s,
            r.cycles,
            r.max_torque_violation_nm,
            r.torque_violation_cycles,
            r.inadmissible_cycles,
            r.limited_cycles,
            r.max_tangential_error_mm,
            r.max_normal_error_mm,
            opt(r.contact_force_mean_n),
            opt(r.contact_force_std_n),
            r.max_joint_error_rad.map_or_else(|| "-".into(), |e| format!("{:.3}", 1e3 * e)),
            r.solve_us_p99
        );
    }
    s
}

/// What `pathvel tune-horizon` does.
#[derive(Debug, Clone)]
pub struct TuneOptions {
    /// Task file.
    pub task: PathBuf,
    /// Horizons K to run.
    pub horizons: Vec<usize>,
    /// Output folder for `tune_horizon.csv` and `tune_horizon.png`.
    pub out: Option<PathBuf>,
    /// Show progress on stderr.
    pub progress: bool,
}

/// One row of the horizon study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TuneRow {
    /// Horizon K.
    pub horizon: usize,
    /// The run's summary (the `simulate` keys).
    #[serde(flatten)]
    pub summary: SimSummary,
}

/// Runs the closed loop with the MPC once per horizon; returns the rows and the files written.
///
/// # Errors
/// A message for an unreadable task, bad settings or an unwritable output folder.
pub fn tune_horizon_command(o: &TuneOptions) -> Result<(Vec<TuneRow>, Vec<String>), String> {
    if o.horizons.is_empty() {
        return Err("--horizons: give at least one horizon".into());
    }
    let base = Task::from_file(&o.task).map_err(|e| e.to_string())?;
    let mut rows = Vec::new();
    for (i, &k) in o.horizons.iter().enumerate() {
        let mut task = base.clone();
        task.raw.controller.horizon = Some(k);
        let mut sc = Scenario::new(task, ControllerKind::Mpc, None)?;
        let max = sc.settings.max_time;
        let total = o.horizons.len();
        let mut show = |t: f64| {
            let frac = ((i as f64 + (t / max).min(1.0)) / total as f64 * 30.0) as usize;
            eprint!("\r[{:<30}] K = {k:<4} t = {t:6.2} s", "#".repeat(frac.min(30)));
        };
        let log = if o.progress { sc.run(Some(&mut show)) } else { sc.run(None) };
        rows.push(TuneRow { horizon: k, summary: sc.summarize(&log) });
    }
    if o.progress {
        eprintln!();
    }
    let files = match &o.out {
        Some(dir) => write_tune_outputs(dir, &rows)?,
        None => Vec::new(),
    };
    Ok((rows, files))
}

fn write_tune_outputs(dir: &Path, rows: &[TuneRow]) -> Result<Vec<String>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut csv = String::from(
        "horizon,solve_us_p50,solve_us_p99,solve_us_max,inadmissible_cycles,max_torque_violation_nm,duration_s,max_tangential_error_mm,max_normal_error_mm,predicted_inadmissible_steps,fallback_cycles,finished\n",
    );
    for r in rows {
        let s = &r.summary;
        let _ = writeln!(
            csv,
            "{},{:.3},{:.3},{:.3},{},{:.6},{:.6},{:.6},{:.6},{},{},{}",
            r.horizon,
            s.solve_us_p50,
            s.solve_us_p99,
            s.solve_us_max,
            s.inadmissible_cycles,
            s.max_torque_violation_nm,
            s.duration_s,
            s.max_tangential_error_mm,
            s.max_normal_error_mm,
            s.predicted_inadmissible_steps,
            s.fallback_cycles,
            s.finished
        );
    }
    let csv_path = dir.join("tune_horizon.csv");
    std::fs::write(&csv_path, csv).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    let pts =
        |f: &dyn Fn(&SimSummary) -> f64| rows.iter().map(|r| (r.horizon as f64, f(&r.summary))).collect::<Vec<_>>();
    let panel = |title: &str, y: &str, series: Vec<Series>| Panel {
        title: title.into(),
        x_label: "horizon K".into(),
        y_label: y.into(),
        series,
    };
    let panels = [
        panel(
            "solve time",
            "µs",
            vec![Series::line("p50", pts(&|s| s.solve_us_p50), 0), Series::line("p99", pts(&|s| s.solve_us_p99), 1)],
        ),
        panel(
            "torque limits",
            "cycles / N m",
            vec![
                Series::line("inadmissible cycles", pts(&|s| s.inadmissible_cycles as f64), 0),
                Series::line("max torque violation [N m]", pts(&|s| s.max_torque_violation_nm), 1),
            ],
        ),
        panel("duration", "s", vec![Series::line("duration", pts(&|s| s.duration_s), 0)]),
        panel("path error", "mm", vec![Series::line("max |e_t|", pts(&|s| s.max_tangential_error_mm), 0)]),
    ];
    let png = dir.join("tune_horizon.png");
    crate::plot::write_png(&png, &panels, 900)?;
    Ok(vec![csv_path.display().to_string(), png.display().to_string()])
}

/// The horizon study as a text table.
pub fn tune_table(rows: &[TuneRow]) -> String {
    let mut s = format!(
        "{:>4} {:>10} {:>10} {:>10} {:>10} {:>12} {:>11} {:>9} {:>9} {:>9}\n",
        "K", "p50_us", "p99_us", "max_us", "inadm_cyc", "max_viol_nm", "duration_s", "e_t_mm", "fallback", "finished"
    );
    for r in rows {
        let m = &r.summary;
        let _ = writeln!(
            s,
            "{:>4} {:>10.1} {:>10.1} {:>10.1} {:>10} {:>12.4} {:>11.4} {:>9.3} {:>9} {:>9}",
            r.horizon,
            m.solve_us_p50,
            m.solve_us_p99,
            m.solve_us_max,
            m.inadmissible_cycles,
            m.max_torque_violation_nm,
            m.duration_s,
            m.max_tangential_error_mm,
            m.fallback_cycles,
            m.finished
        );
    }
    s
}

/// What `pathvel sim-client` (and the client half of `pathvel demo`) does.
#[derive(Debug, Clone)]
pub struct SimClientOptions {
    /// Task file (sent to the service as TOML text).
    pub task: PathBuf,
    /// Robot id.
    pub robot: String,
    /// Key prefix.
    pub prefix: String,
    /// Zenoh endpoints of the client (connect to the service).
    pub endpoints: crate::transport::service::Endpoints,
    /// Output folder for sim.csv and the figures.
    pub out: Option<PathBuf>,
    /// Show progress on stderr.
    pub progress: bool,
    /// `lockstep` or `realtime` ([`crate::transport::client::Mode::parse`]).
    pub mode: String,
}

/// The outcome of a simulator-client run.
#[derive(Debug, Clone)]
pub struct SimClientReport {
    /// The `simulate` summary of the run (solve times are the round trips).
    pub summary: SimSummary,
    /// Files written.
    pub files: Vec<String>,
    /// What the link did: on-time, late, bridged and braked cycles, outages, service errors.
    pub link: crate::transport::client::LinkStats,
}

/// Runs the embedded simulator against a pathvel service over Zenoh. Lock-step: each state
/// waits for the command answering it, so the run equals the in-process `simulate`. Real time:
/// the loop runs on the wall clock, late commands are bridged by the last plan and a watchdog
/// stops the robot when commands stop coming (see [`crate::transport::client`]).
///
/// # Errors
/// A message for an unreadable task, a Zenoh failure or a service that does not answer.
pub fn sim_client_command(o: &SimClientOptions) -> Result<SimClientReport, String> {
    use crate::sim::closed_loop;
    use crate::transport::client::{Guard, Mode, RemoteController};
    let text = std::fs::read_to_string(&o.task).map_err(|e| format!("{}: {e}", o.task.display()))?;
    let task = Task::from_file(&o.task).map_err(|e| e.to_string())?;
    let kind = crate::transport::session::controller_kind(&task)?;
    let mut sc = Scenario::new(task, ControllerKind::Pvc, None)?;
    let force_dims = if sc.robot.impedance.dims() == 2 { 2 } else { 3 };
    let brake = sc.plan.a.iter().fold(0.1f64, |m, a| m.max(a.abs()));
    let period = sc.settings.period;
    let mode = Mode::parse(&o.mode, period)?;
    let guard = Guard::new(sc.robot.impedance.clone(), &sc.task.limits.torque, brake, period);
    let z = crate::transport::service::open(&o.endpoints)?;
    let wait = std::time::Duration::from_secs(10);
    let mut remote = RemoteController::connect(z, &o.prefix, &o.robot, &text, force_dims, mode, guard, wait)?;
    let max = sc.settings.max_time;
    let mut show = |t: f64| eprint!("\r{} over Zenoh ({}): t = {t:6.2} s (max {max:.1} s)", kind, o.robot);
    let log = if o.progress {
        closed_loop::run(&mut remote, &mut sc.plant, &mut sc.robot, &sc.settings, Some(&mut show))
    } else {
        closed_loop::run(&mut remote, &mut sc.plant, &mut sc.robot, &sc.settings, None)
    };
    if o.progress {
        eprintln!();
    }
    let summary =
        closed_loop::summarize(&sc.task.name, &kind.to_string(), sc.plan.duration, &log, &sc.task.limits.torque);
    let files = match &o.out {
        Some(dir) => write_outputs(dir, &sc, &log, &kind.to_string())?,
        None => Vec::new(),
    };
    Ok(SimClientReport { summary, files, link: remote.stats.clone() })
}

/// A free TCP port on the loopback interface (for the demo's embedded service).
pub fn free_port() -> Result<u16, String> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(|e| format!("no free port: {e}"))?;
    l.local_addr().map(|a| a.port()).map_err(|e| e.to_string())
}

/// `pathvel demo`: the service and the simulator client in one process over loopback Zenoh.
///
/// # Errors
/// As [`sim_client_command`], and when the service cannot start.
pub fn demo_command(task: &Path, out: Option<PathBuf>, progress: bool, mode: &str) -> Result<SimClientReport, String> {
    use crate::transport::service::{open, Endpoints, Service};
    let port = free_port()?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let base = task.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    let z = open(&Endpoints::listen_on(&endpoint))?;
    let _service = Service::start(z, "pathvel", &base)?;
    let o = SimClientOptions {
        task: task.to_path_buf(),
        robot: "demo".into(),
        prefix: "pathvel".into(),
        endpoints: Endpoints::connect_to(&endpoint),
        out,
        progress,
        mode: mode.into(),
    };
    sim_client_command(&o)
}

/// `pathvel identify`: the identification experiments on the task's true robot, the fit, and
/// (with `out`) `identify.csv`, `identified.json` and `identify_torques.png` (seed 001 Fig. 1:
/// measured vs predicted torques on the validation trajectory).
///
/// # Errors
/// A message for an unreadable task, bad settings or unwritable files.
pub fn identify_command(
    task: &Path,
    out: Option<&Path>,
    progress: bool,
) -> Result<crate::robust::ident::IdentReport, String> {
    let task = Task::from_file(task).map_err(|e| e.to_string())?;
    let mut show = |m: &str| eprintln!("identify {}: {m}", task.name);
    let run = crate::robust::ident::identify_task(&task, if progress { Some(&mut show) } else { None })?;
    let mut report = run.report.clone();
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let n = run.measured.len();
        let k = run.measured.first().map_or(0, Vec::len);
        let mut csv = String::from("t");
        for i in 1..=n {
            let _ = write!(csv, ",tau_measured_{i},tau_predicted_{i}");
        }
        csv.push('\n');
        for s in 0..k {
            let _ = write!(csv, "{:.6}", s as f64 * run.dt);
            for i in 0..n {
                let _ = write!(csv, ",{:.6},{:.6}", run.measured[i][s], run.predicted[i][s]);
            }
            csv.push('\n');
        }
        report.files.push(write_file(&dir.join("identify.csv"), &csv)?);
        let json = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
        report.files.push(write_file(&dir.join("identified.json"), &json)?);
        let panels: Vec<Panel> = (0..n)
            .map(|i| {
                let pts = |v: &[f64]| v.iter().enumerate().map(|(s, x)| (s as f64 * run.dt, *x)).collect::<Vec<_>>();
                Panel {
                    title: format!(
                        "{} — joint {}: validation torque, RMS error {:.2} %",
                        task.name,
                        i + 1,
                        100.0 * report.validation_rms_error[i]
                    ),
                    x_label: "time [s]".into(),
                    y_label: "torque [N m]".into(),
                    series: vec![
                        Series::line("actual (filtered)", pts(&run.measured[i]), 0),
                        Series::dashed("predicted", pts(&run.predicted[i]), 1),
                    ],
                }
            })
            .collect();
        let png = dir.join("identify_torques.png");
        write_png(&png, &panels, 1000)?;
        report.files.push(png.display().to_string());
    }
    Ok(report)
}
