//! What the CLI prints: every table and summary line as a [`fmt::Display`] type, so `main`
//! only prints them.

use super::plan::{PlanSummary, SweepPoint};
use super::tune::TuneRow;
use crate::dynamics::report::DynamicsReport;
use crate::identify::IdentReport;
use crate::sim::summary::SimSummary;
use crate::transport::client::SimClientReport;
use std::fmt;

/// `wrote FILE` lines.
pub struct Files<'a>(pub &'a [String]);

impl fmt::Display for Files<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for file in self.0 {
            writeln!(f, "wrote {file}")?;
        }
        Ok(())
    }
}

/// Simulation summaries as a text table, one row per run.
pub struct SummaryTable<'a>(pub &'a [SimSummary]);

impl fmt::Display for SummaryTable<'_> {
    fn fmt(&self, s: &mut fmt::Formatter<'_>) -> fmt::Result {
        let opt = |v: Option<f64>| v.map(|x| format!("{x:.4}")).unwrap_or_else(|| "-".into());
        writeln!(
            s,
            "{:<10} {:>8} {:>10} {:>9} {:>8} {:>9} {:>11} {:>9} {:>9} {:>9} {:>10} {:>10} {:>9} {:>9} {:>9} {:>9} {:>9}",
            "controller",
            "finished",
            "duration_s",
            "oracle_s",
            "gap_%",
            "cycles",
            "max_viol_nm",
            "viol_cyc",
            "inadm_cyc",
            "limit_cyc",
            "e_t_mm",
            "e_n_mm",
            "Fn_mean_n",
            "Fn_std_n",
            "e_q_mrad",
            "fallback",
            "solve_p99"
        )?;
        for r in self.0 {
            writeln!(
                s,
                "{:<10} {:>8} {:>10.4} {:>9} {:>8} {:>9} {:>11.4} {:>9} {:>9} {:>9} {:>10.4} {:>9.3} {:>9} {:>9} {:>9} {:>9} {:>9.1}",
                r.controller,
                r.finished,
                r.duration_s,
                opt(r.oracle_duration_s),
                r.optimality_gap.map_or_else(|| "-".into(), |g| format!("{:.2}", 100.0 * g)),
                r.cycles,
                r.max_torque_violation_nm,
                r.torque_violation_cycles,
                r.inadmissible_cycles,
                r.limited_cycles,
                r.max_tangential_error_mm,
                r.max_normal_error_mm,
                opt(r.contact_normal_force_mean_n),
                opt(r.contact_normal_force_std_n),
                r.max_joint_error_rad.map_or_else(|| "-".into(), |e| format!("{:.3}", 1e3 * e)),
                r.fallback_cycles,
                r.solve_us_p99
            )?;
        }
        Ok(())
    }
}

/// The horizon study as a text table.
pub struct TuneTable<'a>(pub &'a [TuneRow]);

impl fmt::Display for TuneTable<'_> {
    fn fmt(&self, s: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            s,
            "{:>12} {:>4} {:>10} {:>10} {:>10} {:>10} {:>12} {:>11} {:>8} {:>9} {:>9} {:>9}",
            "linearization",
            "K",
            "p50_us",
            "p99_us",
            "max_us",
            "inadm_cyc",
            "max_viol_nm",
            "duration_s",
            "gap_%",
            "e_t_mm",
            "fallback",
            "finished"
        )?;
        for r in self.0 {
            let m = &r.summary;
            writeln!(
                s,
                "{:>12} {:>4} {:>10.1} {:>10.1} {:>10.1} {:>10} {:>12.4} {:>11.4} {:>8} {:>9.3} {:>9} {:>9}",
                crate::output::tune::lin_name(r.linearization),
                r.horizon,
                m.solve_us_p50,
                m.solve_us_p99,
                m.solve_us_max,
                m.inadmissible_cycles,
                m.max_torque_violation_nm,
                m.duration_s,
                m.optimality_gap.map_or("–".to_string(), |g| format!("{:.2}", 100.0 * g)),
                m.max_tangential_error_mm,
                m.fallback_cycles,
                m.finished
            )?;
        }
        Ok(())
    }
}

/// The one-line summary of `plan`.
pub struct PlanLine<'a>(pub &'a PlanSummary);

impl fmt::Display for PlanLine<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.0;
        writeln!(
            f,
            "{}: {} on {} intervals: duration {:.6} s, status {}, solve {:.2} ms (sampling {:.2} ms), energy {:.6}",
            s.task, s.method, s.grid, s.duration_s, s.status, s.solve_ms, s.sample_ms, s.energy
        )?;
        write!(f, "{}", Files(&s.files))
    }
}

/// The time/energy trade-off of `plan --sweep-energy`.
pub struct SweepTable<'a>(pub &'a [SweepPoint]);

impl fmt::Display for SweepTable<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{:>12} {:>12} {:>12} {:>10} {:>10}  status",
            "gamma_energy", "duration_s", "energy", "T/T0", "E/E0"
        )?;
        for p in self.0 {
            writeln!(
                f,
                "{:>12} {:>12.6} {:>12.6} {:>10.4} {:>10.4}  {}",
                p.gamma_energy, p.duration_s, p.energy, p.duration_ratio, p.energy_ratio, p.status
            )?;
        }
        Ok(())
    }
}

/// The base parameters, mass scale and validation error of `identify`.
pub struct IdentTable<'a>(pub &'a IdentReport);

impl fmt::Display for IdentTable<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = self.0;
        writeln!(f, "{:<22} {:>12} {:>12} {:>12}", "base parameter", "identified", "robot", "model")?;
        for b in &r.base_parameters {
            writeln!(f, "{:<22} {:>12.5} {:>12.5} {:>12.5}", b.name, b.identified, b.plant, b.model)?;
        }
        writeln!(f, "mass scale: identified {:.4}, robot {:.4}", r.mass_scale_identified, r.mass_scale_plant)?;
        let e: Vec<String> = r.validation_rms_error.iter().map(|x| format!("{:.2} %", 100.0 * x)).collect();
        writeln!(
            f,
            "validation torque RMS error per joint: {} (all joints: {:.2} %)",
            e.join(", "),
            100.0 * r.validation_rms_error_total
        )?;
        write!(f, "{}", Files(&r.files))
    }
}

/// A simulator-client run: the summary table, what the link did, the files.
pub struct ClientReportText<'a>(pub &'a SimClientReport);

impl fmt::Display for ClientReportText<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = self.0;
        write!(f, "{}", SummaryTable(std::slice::from_ref(&r.summary)))?;
        let l = &r.link;
        writeln!(
            f,
            "(solve times are round trips over Zenoh) {}: {} states, {} on time, {} late, {} bridged, {} braked, {} overruns, task put {}x",
            l.mode, l.states, l.on_time, l.late, l.bridged, l.braked, l.overruns, l.task_puts
        )?;
        for o in &l.outages {
            let s = |x: Option<f64>| x.map_or("never".to_string(), |v| format!("{v:.3} s"));
            writeln!(f, "outage from {:.3} s: stopped {}, commands again {}", o.start_s, s(o.stopped_s), s(o.end_s))?;
        }
        for (kind, n) in &l.errors {
            writeln!(f, "service errors {kind}: {n}")?;
        }
        for e in l.first_errors.iter().take(5) {
            writeln!(f, "  e.g. {e}")?;
        }
        write!(f, "{}", Files(&r.files))
    }
}

fn row(f: &mut fmt::Formatter<'_>, label: &str, v: &[f64]) -> fmt::Result {
    write!(f, "{label:<15}")?;
    for x in v {
        write!(f, " {x:>12.6}")?;
    }
    writeln!(f)
}

impl fmt::Display for DynamicsReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "model {} ({} joints: {})", self.model, self.joints.len(), self.joints.join(", "))?;
        row(f, "q", &self.q)?;
        row(f, "qd", &self.qd)?;
        row(f, "qdd", &self.qdd)?;
        row(f, "tau [N m]", &self.tau)?;
        if let Some(t) = &self.tau_external {
            row(f, "tau - J^T f", t)?;
        }
        row(f, "friction", &self.friction)?;
        row(f, "bias C qd + G", &self.bias)?;
        row(f, "gravity G", &self.gravity)?;
        writeln!(f, "mass matrix M [kg m^2]")?;
        for r in &self.mass_matrix {
            row(f, "", r)?;
        }
        row(f, "tool position", &self.tool_position)?;
        writeln!(f, "tool rotation")?;
        for r in &self.tool_rotation {
            row(f, "", r)?;
        }
        writeln!(f, "jacobian (rows vx vy vz wx wy wz)")?;
        for r in &self.jacobian {
            row(f, "", r)?;
        }
        row(f, "Jdot qd", &self.jdot_qdot)
    }
}
