//! The files of `tune-horizon`: `tune_horizon.csv` and `tune_horizon.png` (solve time, limits,
//! duration and path error against the horizon K).

use super::plot::{write_png, Panel, Series};
use crate::sim::summary::SimSummary;
use std::fmt::Write as _;
use std::path::Path;

/// One row of the horizon study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TuneRow {
    /// Horizon K.
    pub horizon: usize,
    /// The run's summary (the `simulate` keys).
    #[serde(flatten)]
    pub summary: SimSummary,
}

/// Writes the horizon study into `dir`; returns the file names.
///
/// # Errors
/// When a file cannot be written.
pub fn write_tune_outputs(dir: &Path, rows: &[TuneRow]) -> Result<Vec<String>, String> {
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
    write_png(&png, &panels, 900)?;
    Ok(vec![csv_path.display().to_string(), png.display().to_string()])
}
