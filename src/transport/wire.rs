//! The wire contract (JSON payloads; the names are a contract for other clients — extend,
//! never rename). Per robot `{robot}` under the prefix (default `pathvel`):
//!
//! * `{prefix}/{robot}/state` — client → service: [`StateMsg`];
//! * `{prefix}/{robot}/command` — service → client, one per accepted state: [`CommandMsg`];
//! * `{prefix}/{robot}/error` — service → client, one per rejected message: [`ErrorMsg`];
//! * `{prefix}/{robot}/task` — a put of a task (TOML text) creates or replaces the session; a
//!   query with the task as payload does the same and is answered by a [`SessionMsg`] (with
//!   the secret of an owned session, see [`crate::transport::auth`]) or an [`ErrorMsg`];
//! * `{prefix}/{robot}/rejected` — service → anyone: [`ErrorMsg`] for a message refused as
//!   `unauthorized` (kept off `error`, so a third party cannot fill the owner's error stream);
//! * `{prefix}/{robot}/release` — a query with [`ReleaseMsg`] ends the session (tagged for an
//!   owned session), answered by [`ReleasedMsg`] or an [`ErrorMsg`]; the service then puts the
//!   same [`ReleasedMsg`] on `{prefix}/{robot}/released` (tagged for an owned session);
//! * `{prefix}/{robot}/status` — queryable: [`StatusMsg`]; liveliness `{prefix}/alive/{robot}`
//!   and `{prefix}/claim/{robot}/{service_id}/{t_ms}` (one service per robot);
//! * `{prefix}/service` — queryable: [`ServiceStatusMsg`].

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
    /// The session the state is for (optional): a state for an older session is refused
    /// `stale_session`, never answered by the new session's command.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub session: Option<String>,
    /// The σ̈ the robot applied in the cycle that ended at this state \[m/s²\] (optional): its
    /// own bridging or braking when the command for the previous state came late, else that
    /// command. The service's model correction and its input-rate state take it; absent, the
    /// service assumes its own command for the previous state was applied.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_ddot_applied: Option<f64>,
}

/// The answer to an accepted state (service → client).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandMsg {
    /// The state's sequence number.
    pub seq: u64,
    /// The state's time \[s\].
    pub t: f64,
    /// The session that answered.
    #[serde(default)]
    pub session: String,
    /// Commanded path acceleration σ̈ \[m/s²\].
    pub sigma_ddot: f64,
    /// The planned σ̈ for the next steps (empty for instantaneous controllers).
    pub plan: Vec<f64>,
    /// Length of one plan step \[s\].
    pub plan_dt: f64,
    /// When `plan[0]` starts \[s\]: `plan[i]` covers `[plan_t0 + i·plan_dt, plan_t0 + (i+1)·plan_dt)`
    /// (the state's own `t`, or an earlier one while the service follows a shifted plan).
    #[serde(default)]
    pub plan_t0: f64,
    /// Whether the plan's entries are projected onto the σ̈ bounds at the states they will meet;
    /// `false`: they are the predicted inputs — a client that bridges with them projects each onto
    /// the bounds its own law gives at the measured state.
    #[serde(default)]
    pub plan_projected: bool,
    /// The plan at the controller's own stages (optional; empty for instantaneous
    /// controllers): `stage_plan[i]` covers `[plan_t0 + Σ_{j<i} stage_s[j], plan_t0 + Σ_{j≤i}
    /// stage_s[j])`. The predictive controller's first stages are one control period long, finer
    /// than `plan_dt`: a client that bridges uses these when present.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stage_plan: Vec<f64>,
    /// The stages' lengths \[s\] (as many as `stage_plan`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stage_s: Vec<f64>,
    /// Instantaneous bounds `[σ̈_min, σ̈_max]` (`null`: unbounded or unknown).
    pub bounds: [Option<f64>; 2],
    /// `ok` | `limited` | `inadmissible` | `fallback` | `finished`.
    pub status: String,
    /// Predicted steps with inadmissible limits.
    pub predicted_inadmissible: u32,
    /// The controller's time for this state \[µs\].
    pub solve_us: f64,
    /// The predictive controller's online model correction after this state (absent for the
    /// other controllers): what `simulate` reports as `model_correction`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_estimate: Option<ModelEstimateMsg>,
}

/// The online model correction of the predictive controller (docs/mathematics.md §7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelEstimateMsg {
    /// Inertia scale κ: the robot's masses and inertias ≈ κ × the model's.
    pub inertia_scale: f64,
    /// Per-joint torque the model lacks \[N m\].
    pub disturbance_nm: Vec<f64>,
    /// Per-joint viscous friction the model lacks \[N m s/rad\] (empty when not estimated).
    pub viscous_nm_s_per_rad: Vec<f64>,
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
    /// The session's id (a new one for every task put that creates or replaces it).
    #[serde(default)]
    pub session: String,
    /// Whether the session is owned (created by a task query; its messages carry tags).
    #[serde(default)]
    pub owned: bool,
    /// Messages for this robot refused as `unauthorized` (not counted in `states`).
    #[serde(default)]
    pub unauthorized: u64,
}

/// The reply to a task query on `{prefix}/{robot}/task`: the session it created or replaced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionMsg {
    /// Robot id.
    pub robot: String,
    /// The new session's id.
    pub session: String,
    /// Task name.
    pub task: String,
    /// Controller name.
    pub controller: String,
    /// The session's secret (64 hex digits): the key of every message's tag. Only in the reply
    /// to the task query that created the session (Zenoh routes it to the querier alone).
    #[serde(default)]
    pub secret: Option<String>,
    /// What the robot side must run (the law the controller predicts).
    pub robot_side: RobotSideMsg,
    /// With `serve --cluster-key`: the session id the owned session's secret derives from
    /// (a replacement keeps its predecessor's secret); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub key_session: Option<String>,
    /// Hex SHA-256 of the task text the session was created from (empty text: a task the
    /// service read itself).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task_sha256: Option<String>,
}

/// A query on `{prefix}/{robot}/release`: ends the named session now (an owned session's release
/// carries its tag), so the robot id is free for the next client at once rather than after the
/// session timeout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReleaseMsg {
    /// The session to end (the id its task query's reply gave).
    pub session: String,
}

/// The answer to a release, and what the service then puts on `{prefix}/{robot}/released`.
/// Exactly these fields: no other tagged message (a session announcement also names a robot and
/// a session) parses as one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReleasedMsg {
    /// Robot id.
    pub robot: String,
    /// The session that ended.
    pub session: String,
}

/// The robot side of a session: the law and the start that the controller's predictions assume.
/// A plant runs this law at `control_hz` with the commanded σ̈ (docs/mathematics.md §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotSideMsg {
    /// `impedance`: Cartesian impedance in the path frame; `computed_torque` (controller
    /// `robust`, and every controller on a joint-space path): joint-space computed torque along
    /// the task's joint path with [`Self::kp`], [`Self::kv`].
    pub law: String,
    /// Control rate \[Hz\].
    pub control_hz: f64,
    /// The robot holds the path start under the law for this long before σ moves \[s\].
    pub settle_s: f64,
    /// Joints at the path start (the inverse kinematics on `model.q_init`'s branch) \[rad\]:
    /// where the robot must stand when the run begins.
    pub q_start: Vec<f64>,
    /// The path's range `[σ_0, σ_f]` \[m\].
    pub path_range: [f64; 2],
    /// `diag(K_v)` along the path frame's (tangent, normal\[, binormal\]) \[N/m\].
    pub stiffness: Vec<f64>,
    /// `diag(D_v)` \[N s/m\].
    pub damping: Vec<f64>,
    /// `diag(M_v)` \[kg\].
    pub mass: Vec<f64>,
    /// Reference offset along the path-frame normal \[m\].
    pub normal_offset: f64,
    /// Orientation stiffness (6+ joint arms on 3D paths) \[1/s²\].
    pub rotational_stiffness: f64,
    /// The held tool orientation turns with the path frame (a curve on a sphere or cylinder:
    /// `R_d(σ) = R(σ) R(σ_0)ᵀ R_tool(q_start)`, the feed-forward `ω_d = w σ̇`,
    /// `ω̇_d = w σ̈ + w' σ̇²`); `false`: the start orientation, fixed in the world.
    #[serde(default)]
    pub orientation_follows_frame: bool,
    /// Null-space joint damping \[1/s\] and posture stiffness \[1/s²\] (redundant arms).
    pub null_damping: f64,
    /// See `null_damping`.
    pub null_stiffness: f64,
    /// Redundant arms' joint-limit guard: the band next to each limit, a fraction of the range
    /// (`q̈_N` gains `−k_l (q − sat(q))`, `sat` clamping to the band's inner edges).
    #[serde(default = "limit_margin")]
    pub joint_limit_margin: f64,
    /// The guard's `k_l` \[1/s²\].
    #[serde(default = "limit_stiffness")]
    pub joint_limit_stiffness: f64,
    /// The friction the law compensates, per joint: the model's viscous \[N m s/rad\] …
    pub friction_viscous: Vec<f64>,
    /// … and Coulomb \[N m\] terms (`τ += F_v q̇ + F_s sgn(q̇)`).
    pub friction_coulomb: Vec<f64>,
    /// Torque limits the controller keeps \[N m\].
    pub torque_limit: Vec<f64>,
    /// A planar task's arm-plane axes `[e1, e2]` (the two-entry force's meaning), else `null`.
    pub arm_plane: Option<[[f64; 3]; 2]>,
    /// The law's model is the URDF's with its masses and inertias × this (1; with
    /// `model.identified` the identified scale, which the controller's model shares).
    #[serde(default = "one")]
    pub model_mass_scale: f64,
    /// Gravity in the world frame \[m/s²\] (the law's and the controller's model).
    #[serde(default = "standard_gravity")]
    pub gravity: [f64; 3],
    /// Computed torque's position gains per joint \[1/s²\] (`law = "computed_torque"` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kp: Option<Vec<f64>>,
    /// Computed torque's velocity gains per joint \[1/s\] (`law = "computed_torque"` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kv: Option<Vec<f64>>,
}

fn limit_margin() -> f64 {
    0.1
}

fn limit_stiffness() -> f64 {
    100.0
}

fn one() -> f64 {
    1.0
}

fn standard_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// The service's own status (queryable `{prefix}/service`): its sessions and its bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServiceStatusMsg {
    /// Robots with a session.
    pub sessions: usize,
    /// Of them, owned.
    pub owned: usize,
    /// Most robots (`serve --max-robots`).
    pub max_robots: usize,
    /// Idle sessions expire after this long without a state \[s\] (`serve --session-timeout`).
    pub session_timeout_s: f64,
    /// Sessions expired so far.
    pub expired: u64,
    /// Sessions their owners released so far (`{prefix}/{robot}/release`).
    #[serde(default)]
    pub released: u64,
    /// Planning workers (`serve --planners`).
    pub planners: usize,
    /// Task puts waiting for a planning worker, and the most that may wait.
    pub plans_pending: usize,
    /// The most task puts that may wait (`busy` beyond).
    pub plan_queue: usize,
    /// Whether a task put without the session secret is refused (`serve --require-owner`).
    pub require_owner: bool,
    /// This service's id (its Zenoh session id): what a `claimed` error names.
    pub service_id: String,
    /// Messages refused by kind, over every robot (including `unknown_robot`, `capacity`, `busy`).
    pub errors: std::collections::BTreeMap<String, u64>,
    /// The process's threads (Linux `/proc/self/status`; 0 elsewhere).
    pub threads: u64,
    /// The process's resident memory \[bytes\] (Linux; 0 elsewhere).
    pub rss_bytes: u64,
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
    /// The state names a session that is no longer the robot's.
    StaleSession,
    /// The robot's session is owned and the message does not carry its secret's tag.
    Unauthorized,
    /// The service runs as many robots as `serve --max-robots` allows.
    Capacity,
    /// Every planning worker is busy and the queue of task puts is full: try again.
    Busy,
    /// The robot is served by another service on the prefix (one service per robot); the
    /// message names it.
    Claimed,
    /// The robot's controller failed (a bug): its session is closed; put the task again.
    Internal,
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
            Self::Claimed => "claimed",
            Self::InvalidTask => "invalid_task",
            Self::StaleSession => "stale_session",
            Self::Unauthorized => "unauthorized",
            Self::Capacity => "capacity",
            Self::Busy => "busy",
            Self::Internal => "internal",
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
/// values against the robot). Non-finite numbers are recognised by structure, not by text: the
/// tokens `NaN`, `Infinity`, `-Infinity` (as Python's `json` writes them) and literals that
/// overflow a double (`1e999`) in a number's place give a state with those entries NaN/±∞, so
/// the session answers `not_finite` (with its fallback command); a string such as `"NaN"` is
/// `malformed`.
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
    let strict = match serde_json::from_slice::<StateMsg>(bytes) {
        Ok(s) => return Ok(s),
        Err(e) => e,
    };
    if let Some(s) = parse_non_finite(bytes) {
        return Ok(s);
    }
    // Recover the sequence number for the reply when the rest is wrong.
    Err(WireError::new(ErrorKind::Malformed, strict.to_string(), seq_of(bytes)))
}

/// The `"seq"` of a payload that is JSON but not a valid state (for an error's `seq`); `None`
/// beyond [`MAX_PAYLOAD`] (never parsed).
pub fn seq_of(bytes: &[u8]) -> Option<u64> {
    if bytes.len() > MAX_PAYLOAD {
        return None;
    }
    serde_json::from_slice::<serde_json::Value>(bytes).ok().and_then(|v| v.get("seq")?.as_u64())
}

/// What a non-finite number token is replaced by before the lenient parse: a string no state
/// field holds (the session id is checked against it), so only a number's place accepts it.
const NON_FINITE: &str = "\u{0}non-finite";

/// A number, or the marker of a non-finite token in its place (never a sender's `null`).
#[derive(Deserialize)]
#[serde(untagged)]
enum Num {
    Finite(f64),
    Marker(String),
}

impl Num {
    fn value(self) -> Option<f64> {
        match self {
            Self::Finite(x) => Some(x),
            Self::Marker(m) if m == NON_FINITE => Some(f64::NAN),
            Self::Marker(_) => None,
        }
    }
}

/// A state's fields with numbers that may be non-finite markers.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LenientState {
    seq: u64,
    t: Num,
    sigma: Num,
    sigma_dot: Num,
    q: Vec<Num>,
    q_dot: Vec<Num>,
    force: Vec<Num>,
    #[serde(default)]
    session: Option<String>,
    #[serde(default)]
    sigma_ddot_applied: Option<Num>,
}

/// The state when the payload is well formed but for non-finite number tokens (each becomes NaN:
/// the session refuses the state whichever non-finite value it was).
fn parse_non_finite(bytes: &[u8]) -> Option<StateMsg> {
    let text = std::str::from_utf8(bytes).ok()?;
    let mut out = String::with_capacity(text.len() + 16);
    let mut replaced = false;
    let (mut in_string, mut escaped) = (false, false);
    let mut chars = text.char_indices().peekable();
    let marker = serde_json::to_string(NON_FINITE).ok()?;
    while let Some((i, c)) = chars.next() {
        if in_string {
            out.push(c);
            match (escaped, c) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_string = false,
                _ => {}
            }
            continue;
        }
        if c == '"' {
            in_string = true;
            out.push(c);
            continue;
        }
        if !(c.is_ascii_alphanumeric() || c == '-' || c == '+' || c == '.') {
            out.push(c);
            continue;
        }
        let mut end = i + c.len_utf8();
        while let Some(&(j, d)) = chars.peek() {
            if d.is_ascii_alphanumeric() || d == '-' || d == '+' || d == '.' {
                end = j + d.len_utf8();
                chars.next();
            } else {
                break;
            }
        }
        let token = &text[i..end];
        let non_finite = match token {
            "NaN" | "-NaN" | "Infinity" | "+Infinity" | "-Infinity" => true,
            _ if token.starts_with(|d: char| d.is_ascii_digit() || d == '-') => {
                token.parse::<f64>().is_ok_and(|x| x.is_infinite())
            }
            _ => false,
        };
        if non_finite {
            replaced = true;
            out.push_str(&marker);
        } else {
            out.push_str(token);
        }
    }
    if !replaced {
        return None;
    }
    let l: LenientState = serde_json::from_str(&out).ok()?;
    if l.session.as_deref().is_some_and(|s| s.contains(NON_FINITE)) {
        return None;
    }
    let all = |v: Vec<Num>| v.into_iter().map(Num::value).collect::<Option<Vec<f64>>>();
    Some(StateMsg {
        seq: l.seq,
        t: l.t.value()?,
        sigma: l.sigma.value()?,
        sigma_dot: l.sigma_dot.value()?,
        q: all(l.q)?,
        q_dot: all(l.q_dot)?,
        force: all(l.force)?,
        session: l.session,
        sigma_ddot_applied: match l.sigma_ddot_applied {
            Some(a) => Some(a.value()?),
            None => None,
        },
    })
}
