//! The wire contract (JSON payloads; the names are a contract for other clients — extend,
//! never rename). Per robot `{robot}` under the prefix (default `pathvel`):
//!
//! * `{prefix}/{robot}/state` — client → service: [`StateMsg`];
//! * `{prefix}/{robot}/command` — service → client, one per accepted state: [`CommandMsg`];
//! * `{prefix}/{robot}/error` — service → client, one per rejected message: [`ErrorMsg`];
//! * `{prefix}/{robot}/task` — a put of a task (TOML text) creates or replaces the session;
//! * `{prefix}/{robot}/status` — queryable: [`StatusMsg`]; liveliness `{prefix}/alive/{robot}`.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Largest accepted payload \[bytes\].
pub const MAX_PAYLOAD: usize = 64 * 1024;

/// A robot state (client → service).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateMsg {
    /// Sequence number, strictly increasing per robot.
    pub seq: u64,
    /// Time \[s\], strictly increasing per robot.
    pub t: f64,
    /// Reference path position σ \[m\].
    pub sigma: f64,
    /// Reference path speed σ̇ \[m/s\].
    pub sigma_dot: f64,
    /// Joint positions \[rad\].
    pub q: Vec<f64>,
    /// Joint velocities \[rad/s\].
    pub q_dot: Vec<f64>,
    /// Force the environment applies to the tool, world frame \[N\] (2 entries planar, 3 otherwise).
    pub force: Vec<f64>,
}

/// The answer to an accepted state (service → client).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandMsg {
    /// The state's sequence number.
    pub seq: u64,
    /// The state's time \[s\].
    pub t: f64,
    /// Commanded path acceleration σ̈ \[m/s²\].
    pub sigma_ddot: f64,
    /// The planned σ̈ for the next steps (empty for instantaneous controllers).
    pub plan: Vec<f64>,
    /// Length of one plan step \[s\].
    pub plan_dt: f64,
    /// Instantaneous bounds `[σ̈_min, σ̈_max]` (`null`: unbounded or unknown).
    pub bounds: [Option<f64>; 2],
    /// `ok` | `limited` | `inadmissible` | `fallback` | `finished`.
    pub status: String,
    /// Predicted steps with inadmissible limits.
    pub predicted_inadmissible: u32,
    /// The controller's time for this state \[µs\].
    pub solve_us: f64,
}

/// A rejected message (service → client).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorMsg {
    /// The message's sequence number, when it could be read.
    pub seq: Option<u64>,
    /// What was wrong ([`ErrorKind::as_str`]).
    pub kind: String,
    /// Human-readable detail.
    pub detail: String,
}

/// The status queryable's reply.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StatusMsg {
    /// Robot id.
    pub robot: String,
    /// Task name.
    pub task: String,
    /// Controller name.
    pub controller: String,
    /// States received (accepted or not).
    pub states: u64,
    /// Commands sent.
    pub commands: u64,
    /// Errors sent.
    pub errors: u64,
    /// Commands that were fallbacks.
    pub fallbacks: u64,
    /// Controller step time, median over the last 4096 commands \[µs\].
    pub solve_us_p50: f64,
    /// 99th percentile \[µs\].
    pub solve_us_p99: f64,
    /// Maximum \[µs\].
    pub solve_us_max: f64,
    /// A planar task's arm-plane axes `[e1, e2]` (world frame): a two-entry `force` is
    /// `[F·e1, F·e2]`; `null` for a spatial task (three world-frame entries only).
    #[serde(default)]
    pub force_axes: Option<[[f64; 3]; 2]>,
}

/// Why a message was rejected (the `kind` of [`ErrorMsg`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// Not JSON, or not the message's fields.
    Malformed,
    /// Larger than [`MAX_PAYLOAD`].
    Oversized,
    /// A vector has the wrong length for the robot.
    Dimension,
    /// NaN or infinity.
    NotFinite,
    /// σ̇ < 0.
    NegativeSpeed,
    /// σ outside the path.
    OutOfRange,
    /// `seq` or `t` not increasing.
    NotIncreasing,
    /// No session for this robot (no task was put).
    UnknownRobot,
    /// The task failed validation.
    InvalidTask,
}

impl ErrorKind {
    /// Wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Malformed => "malformed",
            Self::Oversized => "oversized",
            Self::Dimension => "dimension",
            Self::NotFinite => "not_finite",
            Self::NegativeSpeed => "negative_speed",
            Self::OutOfRange => "out_of_range",
            Self::NotIncreasing => "not_increasing",
            Self::UnknownRobot => "unknown_robot",
            Self::InvalidTask => "invalid_task",
        }
    }
}

/// A rejection: kind, detail and the sequence number when known.
#[derive(Debug, Clone, PartialEq)]
pub struct WireError {
    /// What was wrong.
    pub kind: ErrorKind,
    /// Detail for the client.
    pub detail: String,
    /// The message's sequence number, when it could be read.
    pub seq: Option<u64>,
}

impl WireError {
    /// A rejection.
    pub fn new(kind: ErrorKind, detail: impl Into<String>, seq: Option<u64>) -> Self {
        Self { kind, detail: detail.into(), seq }
    }

    /// As the wire message.
    pub fn to_msg(&self) -> ErrorMsg {
        ErrorMsg { seq: self.seq, kind: self.kind.as_str().into(), detail: self.detail.clone() }
    }
}

impl fmt::Display for WireError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.kind.as_str(), self.detail)
    }
}

/// Parses a state payload (size and JSON shape only; [`crate::transport::session`] checks the
/// values against the robot).
///
/// # Errors
/// [`ErrorKind::Oversized`] or [`ErrorKind::Malformed`] (with the `seq` when it can be read).
pub fn parse_state(bytes: &[u8]) -> Result<StateMsg, WireError> {
    if bytes.len() > MAX_PAYLOAD {
        return Err(WireError::new(
            ErrorKind::Oversized,
            format!("{} bytes, at most {MAX_PAYLOAD}", bytes.len()),
            None,
        ));
    }
    serde_json::from_slice::<StateMsg>(bytes).map_err(|e| {
        // Recover the sequence number for the reply when the rest is wrong.
        let seq = serde_json::from_slice::<serde_json::Value>(bytes).ok().and_then(|v| v.get("seq")?.as_u64());
        let text = String::from_utf8_lossy(bytes);
        // JSON has no NaN/Infinity; some encoders (Python's json) write them anyway.
        if text.contains("NaN") || text.contains("Infinity") {
            let seq = seq.or_else(|| seq_prefix(&text));
            return WireError::new(ErrorKind::NotFinite, "NaN or Infinity in the state", seq);
        }
        WireError::new(ErrorKind::Malformed, e.to_string(), seq)
    })
}

/// `"seq": N` read off the text when the JSON as a whole does not parse.
fn seq_prefix(text: &str) -> Option<u64> {
    let i = text.find("\"seq\"")?;
    let rest = text[i + 5..].trim_start().strip_prefix(':')?.trim_start();
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    digits.parse().ok()
}
