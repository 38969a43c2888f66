//! `pathvel simulate`: one closed-loop run on the embedded simulator, or one per controller
//! (`--compare`).

use crate::control::InadmissiblePolicy;
use crate::output::sim::write_outputs;
use crate::robust::RobustDesign;
use crate::setup::Scenario;
use crate::sim::summary::SimSummary;
use crate::task::{ControllerKind, Task};
use std::path::PathBuf;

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
    /// Perturb the true robot's initial joints by this much \[rad\], seeded: `(eps, seed)`.
    pub perturb: Option<(f64, u64)>,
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
pub fn simulate_run(o: &SimulateOptions) -> Result<(SimSummary, Vec<String>, Option<RobustDesign>), String> {
    let mut task = Task::from_file(&o.task).map_err(|e| e.to_string())?;
    if o.horizon.is_some() {
        task.raw.controller.horizon = o.horizon;
    }
    if o.progress && o.controller == ControllerKind::Robust {
        eprintln!("robust: designing (runs, disturbance, gains, C_wc)…");
    }
    let mut sc = Scenario::new(task, o.controller, o.policy)?;
    if let Some((eps, seed)) = o.perturb {
        if !(0.0..=0.1).contains(&eps) {
            return Err(format!("--perturb must be in [0, 0.1] rad, got {eps}"));
        }
        sc.perturb(eps, seed);
    }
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
        Some(dir) => write_outputs(dir, &sc.task, &sc.plan, sc.robust.as_ref(), &log, &o.controller.to_string())?,
        None => Vec::new(),
    };
    Ok((summary, files, sc.robust.take()))
}

/// What `pathvel simulate --compare` produced: one summary per controller that ran, the files,
/// and why the others could not run (`"<controller>: <reason>"`).
#[derive(Debug, Clone, Default)]
pub struct Comparison {
    /// The summaries, in the order asked.
    pub rows: Vec<SimSummary>,
    /// Files written.
    pub files: Vec<String>,
    /// The controllers that could not run the task, with the reason.
    pub failed: Vec<String>,
}

/// `pathvel simulate --compare a,b,…`: the same task under each controller, one summary per
/// controller (outputs in `out/<controller>/`). A controller that fails (e.g. `robust` on a
/// contact task) is reported in `failed`; the others still run (the CLI prints them and exits
/// non-zero).
///
/// # Errors
/// When no controller could run the task (every reason, named by controller).
pub fn compare_command(o: &SimulateOptions, kinds: &[ControllerKind]) -> Result<Comparison, String> {
    let mut c = Comparison::default();
    for (i, k) in kinds.iter().enumerate() {
        if o.progress {
            eprintln!("compare: {k} ({} of {})", i + 1, kinds.len());
        }
        let one = SimulateOptions { controller: *k, out: o.out.as_ref().map(|d| d.join(k.to_string())), ..o.clone() };
        match simulate_command(&one) {
            Ok((s, f)) => {
                c.rows.push(s);
                c.files.extend(f);
            }
            Err(e) => c.failed.push(format!("{k}: {e}")),
        }
    }
    if c.rows.is_empty() {
        return Err(c.failed.join("; "));
    }
    Ok(c)
}
