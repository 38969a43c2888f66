//! `pathvel tune-horizon`: the closed loop with the MPC once per linearisation and horizon K.

use crate::mpc::Linearization;
use crate::output::tune::{write_tune_outputs, TuneRow};
use crate::setup::Scenario;
use crate::task::{ControllerKind, Task};
use std::path::PathBuf;

/// What `pathvel tune-horizon` does.
#[derive(Debug, Clone)]
pub struct TuneOptions {
    /// Task file.
    pub task: PathBuf,
    /// Horizons K to run.
    pub horizons: Vec<usize>,
    /// Linearisations to run each horizon with.
    pub linearizations: Vec<Linearization>,
    /// Output folder for `tune_horizon.csv` and `tune_horizon.png`.
    pub out: Option<PathBuf>,
    /// Show progress on stderr.
    pub progress: bool,
}

/// Runs the closed loop with the MPC once per linearisation and horizon; returns the rows (by
/// linearisation, then horizon) and the files written.
///
/// # Errors
/// A message for an unreadable task, bad settings or an unwritable output folder.
pub fn tune_horizon_command(o: &TuneOptions) -> Result<(Vec<TuneRow>, Vec<String>), String> {
    if o.horizons.is_empty() {
        return Err("--horizons: give at least one horizon".into());
    }
    if o.linearizations.is_empty() {
        return Err("--linearizations: give at least one (first_order, zero_order)".into());
    }
    let base = Task::from_file(&o.task).map_err(|e| e.to_string())?;
    let mut rows = Vec::new();
    let runs: Vec<(Linearization, usize)> =
        o.linearizations.iter().flat_map(|l| o.horizons.iter().map(move |k| (*l, *k))).collect();
    let total = runs.len();
    for (i, &(linearization, k)) in runs.iter().enumerate() {
        let mut task = base.clone();
        task.raw.controller.horizon = Some(k);
        task.raw.controller.linearization = Some(linearization);
        let mut sc = Scenario::new(task, ControllerKind::Mpc, None)?;
        let max = sc.settings.max_time;
        let mut show = |t: f64| {
            let frac = ((i as f64 + (t / max).min(1.0)) / total as f64 * 30.0) as usize;
            eprint!("\r[{:<30}] {linearization:?} K = {k:<4} t = {t:6.2} s", "#".repeat(frac.min(30)));
        };
        let log = if o.progress { sc.run(Some(&mut show)) } else { sc.run(None) };
        rows.push(TuneRow { horizon: k, linearization, summary: sc.summarize(&log) });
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
