//! The files of `tune-horizon`: `tune_horizon.csv` and `tune_horizon.png` (solve time, limits,
//! duration and optimality gap against the horizon K, one line per linearisation).

use super::plot::{write_png, Panel, Series};
use crate::mpc::Linearization;
use crate::sim::summary::SimSummary;
use std::fmt::Write as _;
use std::path::Path;

/// One row of the horizon study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TuneRow {
    /// Horizon K.
    pub horizon: usize,
    /// How the stage torques entered the QP.
    pub linearization: Linearization,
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
        "horizon,solve_us_p50,solve_us_p99,solve_us_max,inadmissible_cycles,max_torque_violation_nm,duration_s,max_tangential_error_mm,max_normal_error_mm,predicted_inadmissible_steps,fallback_cycles,finished,linearization,optimality_gap\n",
    );
    for r in rows {
        let s = &r.summary;
        let _ = writeln!(
            csv,
            "{},{:.3},{:.3},{:.3},{},{:.6},{:.6},{:.6},{:.6},{},{},{},{},{}",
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
            s.finished,
            lin_name(r.linearization),
            s.optimality_gap.map_or(String::new(), |g| format!("{g:.6}"))
        );
    }
    let csv_path = dir.join("tune_horizon.csv");
    std::fs::write(&csv_path, csv).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    let lins: Vec<Linearization> = rows.iter().fold(Vec::new(), |mut v, r| {
        if !v.contains(&r.linearization) {
            v.push(r.linearization);
        }
        v
    });
    // One line per linearisation and metric.
    let lines = |label: &str, f: &dyn Fn(&SimSummary) -> f64, color: usize| {
        lins.iter()
            .enumerate()
            .map(|(li, l)| {
                let pts: Vec<(f64, f64)> =
                    rows.iter().filter(|r| r.linearization == *l).map(|r| (r.horizon as f64, f(&r.summary))).collect();
                let name = format!("{label} ({})", lin_name(*l));
                if li == 0 {
                    Series::line(&name, pts, color)
                } else {
                    Series::dashed(&name, pts, color)
                }
            })
            .collect::<Vec<_>>()
    };
    let panel = |title: &str, y: &str, series: Vec<Series>| Panel {
        title: title.into(),
        x_label: "horizon K".into(),
        y_label: y.into(),
        series,
    };
    let cat = |a: Vec<Series>, b: Vec<Series>| a.into_iter().chain(b).collect::<Vec<_>>();
    let panels = [
        panel("solve time", "µs", cat(lines("p50", &|s| s.solve_us_p50, 0), lines("p99", &|s| s.solve_us_p99, 1))),
        panel(
            "torque limits",
            "cycles / N m",
            cat(
                lines("inadmissible cycles", &|s| s.inadmissible_cycles as f64, 0),
                lines("max torque violation [N m]", &|s| s.max_torque_violation_nm, 1),
            ),
        ),
        panel(
            "optimality gap (duration / oracle − 1)",
            "%",
            lines("gap", &|s| 100.0 * s.optimality_gap.unwrap_or(f64::NAN), 0),
        ),
        panel("path error", "mm", lines("max |e_t|", &|s| s.max_tangential_error_mm, 0)),
    ];
    let png = dir.join("tune_horizon.png");
    write_png(&png, &panels, 900)?;
    Ok(vec![csv_path.display().to_string(), png.display().to_string()])
}

/// The task-file spelling of a linearisation.
pub fn lin_name(l: Linearization) -> &'static str {
    match l {
        Linearization::FirstOrder => "first_order",
        Linearization::ZeroOrder => "zero_order",
    }
}
