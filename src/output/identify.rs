//! The files of `identify`: `identify.csv` (filtered measured and predicted torques of the
//! validation run), `identified.json` (the report) and `identify_torques.png` (Cahill's Fig. 1).

use super::plot::{write_png, Panel, Series};
use super::write_file;
use crate::identify::{IdentReport, IdentRun};
use std::fmt::Write as _;
use std::path::Path;

/// Writes the identification files into `dir`, adding their names to `report.files`.
///
/// # Errors
/// When a file cannot be written.
pub fn write_identify_outputs(dir: &Path, name: &str, run: &IdentRun, report: &mut IdentReport) -> Result<(), String> {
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
                    name,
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

    Ok(())
}
