//! The per-cycle interface every path-velocity controller implements (nominal, PVC, and
//! later MPC and robust), so that the same closed loop runs in-process, over Zenoh or
//! against another simulator: `controller.step(&input, &mut output)`.

use crate::impedance::Measured;
use crate::pvc::{Bounds, Pvc};
use serde::Serialize;
use std::fmt;

/// What a path-velocity controller did in one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CycleStatus {
    /// The nominal command was applied.
    #[default]
    Ok,
    /// The command was limited to keep the torques within limits.
    Limited,
    /// No command keeps every torque within limits; the policy's command was applied.
    Inadmissible,
    /// The controller failed and a fallback command was applied.
    Fallback,
    /// The path end is reached.
    Finished,
}

impl CycleStatus {
    /// Wire / CSV name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Limited => "limited",
            Self::Inadmissible => "inadmissible",
            Self::Fallback => "fallback",
            Self::Finished => "finished",
        }
    }
}

impl fmt::Display for CycleStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The output of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Command {
    /// Commanded path acceleration σ̈ \[m/s²\].
    pub sigma_dd: f64,
    /// The nominal σ̈ (from the offline plan) before limiting.
    pub nominal: f64,
    /// Instantaneous bounds `[σ̈_min, σ̈_max]` at the measured state.
    pub bounds: Bounds,
    /// What was done.
    pub status: CycleStatus,
    /// Predicted steps with inadmissible limits (MPC, under the warm start; 0 otherwise).
    pub predicted_inadmissible: u32,
}

impl Default for Command {
    fn default() -> Self {
        Self {
            sigma_dd: 0.0,
            nominal: 0.0,
            bounds: Bounds { lo: f64::NEG_INFINITY, hi: f64::INFINITY, admissible: true },
            status: CycleStatus::Ok,
            predicted_inadmissible: 0,
        }
    }
}

/// A path-velocity controller: one decision per control cycle, deterministic, synchronous.
pub trait PathController: Send {
    /// Short name (`nominal`, `pvc`, …).
    fn name(&self) -> &str;
    /// Decides σ̈ for the measured state at time `t` \[s\]. Must not allocate.
    fn step(&mut self, t: f64, input: &Measured, out: &mut Command);
    /// The planned σ̈ for the next steps and their length \[s\] (predictive controllers;
    /// instantaneous ones have none).
    fn plan(&self) -> (&[f64], f64) {
        (&[], 0.0)
    }
    /// Called at the top of each cycle, before the sensors are read: a controller that runs
    /// on the wall clock (the real-time simulator client) waits here for the cycle's start.
    fn wait_cycle(&mut self, _t: f64) {}
}

impl PathController for Pvc {
    fn name(&self) -> &str {
        if self.clamp {
            "pvc"
        } else {
            "nominal"
        }
    }

    fn step(&mut self, _t: f64, input: &Measured, out: &mut Command) {
        let o = Pvc::step(self, input);
        *out = Command {
            sigma_dd: o.sigma_dd,
            nominal: o.nominal,
            bounds: o.bounds,
            status: o.status,
            predicted_inadmissible: 0,
        };
    }
}
