//! `pathvel identify`: the identification experiments on the task's true robot and the fit.

use crate::identify::IdentReport;
use crate::output::identify::write_identify_outputs;
use crate::task::Task;
use std::path::Path;

/// `pathvel identify`: the identification experiments on the task's true robot, the fit, and
/// (with `out`) `identify.csv`, `identified.json` and `identify_torques.png` (Cahill's Fig. 1:
/// measured vs predicted torques on the validation trajectory).
///
/// # Errors
/// A message for an unreadable task, bad settings or unwritable files.
pub fn identify_command(task: &Path, out: Option<&Path>, progress: bool) -> Result<IdentReport, String> {
    let task = Task::from_file(task).map_err(|e| e.to_string())?;
    let mut show = |m: &str| eprintln!("identify {}: {m}", task.name);
    let run = crate::setup::identify_task(&task, if progress { Some(&mut show) } else { None })?;
    let mut report = run.report.clone();
    if let Some(dir) = out {
        write_identify_outputs(dir, &task.name, &run, &mut report)?;
    }
    Ok(report)
}
