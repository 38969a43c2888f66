//! The simulator's side of the wire: a [`PathController`] that sends each measured state to
//! the service and applies the command answering it, so the embedded simulator's closed loop
//! ([`crate::sim::closed_loop::run`]) runs unchanged against a remote pathvel. It is the one
//! controller whose step does I/O (its transport allocates; its own buffers are reused).
//!
//! Two modes:
//! - [`Mode::Lockstep`]: each step waits for the command answering its state (deterministic:
//!   the run equals the in-process `simulate`).
//! - [`Mode::Realtime`]: the loop runs on a [`crate::sim::closed_loop::WallClock`]. A command that misses the cycle's deadline is
//!   bridged by the last received plan (the service's σ̈ for the coming stages, from its own
//!   or a late command); when the plan runs out or arrived longer ago than the watchdog, or an
//!   outage has not ended yet, the robot decelerates to a stop along the path. Both
//!   are projected onto the σ̈ bounds the robot side computes from its own impedance model, so
//!   no bridged or braking cycle asks for more torque than the drives have. When the service
//!   returns (a restart answers `unknown_robot`), the task is put again and the run resumes.

use super::auth::{Secret, HEX_LEN};
use super::wire::{CommandMsg, ErrorMsg, ReleaseMsg, ReleasedMsg, SessionMsg, StateMsg, MAX_PAYLOAD};
use crate::control::{
    bounds_at, inadmissible_command, AffineLaw, Bounds, Command, CycleStatus, Fallback, InadmissiblePolicy, Measured,
    PathController, PathEnd,
};
use serde::Serialize;
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// How the client paces its steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Each step waits (up to `timeout`) for the command answering its state.
    Lockstep {
        /// Longest wait for a command before the cycle brakes.
        timeout: Duration,
    },
    /// Steps on the clock.
    Realtime {
        /// The part of the control period a command may take before the cycle is bridged.
        deadline: Duration,
        /// Without a command for this long the robot decelerates to a stop, plan or not.
        watchdog: Duration,
    },
}

impl Mode {
    /// Parses `lockstep` / `realtime` with the defaults for a control period: lock-step waits
    /// 2 s; real time gives a command 90 % of the period and stops after 50 ms without one.
    ///
    /// # Errors
    /// An unknown mode, named.
    pub fn parse(s: &str, period: f64) -> Result<Self, String> {
        match s {
            "lockstep" => Ok(Self::Lockstep { timeout: Duration::from_secs(2) }),
            "realtime" => Ok(Self::Realtime {
                deadline: Duration::from_secs_f64(0.9 * period),
                watchdog: Duration::from_millis(50),
            }),
            other => Err(format!("unknown --mode \"{other}\" (lockstep, realtime)")),
        }
    }
}

/// The robot side's own safety net: σ̈ bounds from its own torque law and torque limits.
#[derive(Debug, Clone)]
pub struct Guard {
    law: Box<dyn AffineLaw>,
    tau_lo: Vec<f64>,
    tau_hi: Vec<f64>,
    /// Deceleration used to stop when the bounds allow more \[m/s²\].
    pub brake: f64,
    period: f64,
}

impl Guard {
    /// A guard on the robot side's law for symmetric torque limits; `brake` is the
    /// deceleration magnitude used to stop (the plan's largest acceleration is a good choice),
    /// `period` the control period.
    pub fn new(law: Box<dyn AffineLaw>, tau_max: &[f64], brake: f64, period: f64) -> Self {
        Self {
            law,
            tau_lo: tau_max.iter().map(|t| -t).collect(),
            tau_hi: tau_max.to_vec(),
            brake: brake.abs().max(1e-3),
            period,
        }
    }

    /// The instantaneous σ̈ bounds at the measured state.
    pub fn bounds(&mut self, m: &Measured) -> Bounds {
        bounds_at(self.law.as_mut(), m, &self.tau_lo, &self.tau_hi)
    }

    /// `a` projected onto the bounds (inadmissible bounds: the smaller one, Cahill's
    /// decelerate), with the cycle's status.
    pub fn project(&mut self, m: &Measured, a: f64) -> (f64, Bounds, CycleStatus) {
        let b = self.bounds(m);
        if !b.admissible {
            let (b1, b2) = (self.law.beta1(), self.law.beta2());
            let v = inadmissible_command(InadmissiblePolicy::Decelerate, b1, b2, &self.tau_lo, &self.tau_hi, &b);
            return (v, b, CycleStatus::Inadmissible);
        }
        let v = a.clamp(b.lo, b.hi);
        let status = if v == a { CycleStatus::Ok } else { CycleStatus::Limited };
        (v, b, status)
    }

    /// A stop along the path: `−brake` (at most what stops within this period), projected onto
    /// the bounds; zero at rest.
    pub fn stop(&mut self, m: &Measured) -> (f64, Bounds) {
        let want = if m.sigma_d > 0.0 { (-self.brake).max(-m.sigma_d / self.period) } else { 0.0 };
        let (a, b, _) = self.project(m, want);
        (a, b)
    }
}

/// An interval without fresh commands in a real-time run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Outage {
    /// First cycle that braked for want of commands \[s\].
    pub start_s: f64,
    /// The robot stood still (σ̇ = 0) from here on \[s\]; `None` if the commands came back first.
    pub stopped_s: Option<f64>,
    /// First cycle with a command again \[s\]; `None` if they never came back.
    pub end_s: Option<f64>,
}

/// What the link did over a run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LinkStats {
    /// `lockstep` or `realtime`.
    pub mode: String,
    /// States sent.
    pub states: u64,
    /// Cycles with their own command in time.
    pub on_time: u64,
    /// Commands that arrived after their cycle was bridged or braked.
    pub late: u64,
    /// Cycles bridged by the last plan.
    pub bridged: u64,
    /// Cycles that braked: in real time when no fresh plan covered the cycle (the watchdog,
    /// a plan run out, an outage not yet over); in lock-step when no answer came.
    pub braked: u64,
    /// Braking cycles that first waited for a command until the deadline (in real time the
    /// first of an outage, and the first after a late command shows the service is back; the
    /// others brake at once and keep the clock).
    pub braked_waiting: u64,
    /// Real time: cycles that started later than one period behind the clock (the loop's
    /// [`crate::sim::closed_loop::WallClock`] counts them).
    pub overruns: u64,
    /// Times the task was put (the first, and after every service restart).
    pub task_puts: u64,
    /// Commands and errors dropped because their tag was not the session's (forged, or from
    /// an old session).
    pub forged: u64,
    /// Intervals without commands.
    pub outages: Vec<Outage>,
    /// Errors the service sent, by kind.
    pub errors: std::collections::BTreeMap<String, u64>,
    /// The first few errors in full (kind: detail).
    pub first_errors: Vec<String>,
    /// Whether the service confirmed the end of the session (`{prefix}/{robot}/release`), so
    /// the robot id is free for the next client at once.
    pub released: bool,
}

/// The outcome of a simulator-client run.
#[derive(Debug, Clone)]
pub struct SimClientReport {
    /// The `simulate` summary of the run (solve times are the round trips).
    pub summary: crate::sim::summary::SimSummary,
    /// Files written.
    pub files: Vec<String>,
    /// What the link did: on-time, late, bridged and braked cycles, outages, service errors.
    pub link: LinkStats,
}

/// What arrives from the service.
enum Incoming {
    Command(CommandMsg),
    Error(ErrorMsg),
    /// A message on the robot's keys without the session's tag.
    Forged,
}

/// The session the client holds: its secret and id (replaced when a restarted service gives a
/// new one).
type SharedSecret = Arc<Mutex<Option<(Secret, String)>>>;

fn held(s: &SharedSecret) -> Option<(Secret, String)> {
    s.lock().unwrap_or_else(PoisonError::into_inner).clone()
}

/// Whether a sample from the service carries the held secret's tag (never before the session's
/// reply has brought the secret: nothing for this client can come earlier).
fn authentic(secret: &SharedSecret, sample: &zenoh::sample::Sample, payload: &[u8]) -> bool {
    held(secret).is_some_and(|(s, _)| s.verify(payload, sample.attachment().map(|a| a.to_bytes()).as_deref()))
}

/// The one session among a task query's answers: a second answer (another service, or an
/// impostor's queryable) is refused rather than guessed between.
fn one_session(sessions: Vec<SessionMsg>) -> Result<Option<SessionMsg>, String> {
    let mut it = sessions.into_iter();
    match (it.next(), it.next()) {
        (Some(s), None) => Ok(Some(s)),
        (None, _) => Ok(None),
        (Some(_), Some(_)) => {
            Err("more than one answer to the task query (two services on this prefix, or an impostor): \
             refused — run one service per robot and restrict who may answer (models/deploy/router.json5)"
                .into())
        }
    }
}

/// Collects a background task query's answers; when the query ends (Zenoh drops its callback),
/// adopts the session if exactly one came.
struct Adopt {
    held: SharedSecret,
    sessions: Vec<SessionMsg>,
}

impl Drop for Adopt {
    fn drop(&mut self) {
        if let Ok(Some(s)) = one_session(std::mem::take(&mut self.sessions)) {
            if let Some(secret) = s.secret.as_deref().and_then(Secret::parse) {
                *self.held.lock().unwrap_or_else(PoisonError::into_inner) = Some((secret, s.session));
            }
        }
    }
}

/// Sends a task as a query on `key` and returns the session it created (with its secret), retrying
/// while no service answers or its planners are busy; `tag_with` signs a replacement.
///
/// # Errors
/// Zenoh errors, the service's refusal (kind: detail), or no answer within `timeout`.
pub fn request_session(
    z: &zenoh::Session,
    key: &str,
    task_toml: &str,
    tag_with: Option<&Secret>,
    timeout: Duration,
) -> Result<SessionMsg, String> {
    let start = Instant::now();
    loop {
        let left = timeout.saturating_sub(start.elapsed());
        let get = z.get(key).payload(task_toml.to_string()).timeout(left);
        let get = match tag_with {
            Some(s) => get.attachment(s.tag(task_toml.as_bytes())),
            None => get,
        };
        // Every answer, unconsolidated: more than one session is refused (see `one_session`).
        let get = get.target(zenoh::query::QueryTarget::All).consolidation(zenoh::query::ConsolidationMode::None);
        let replies = get.wait().map_err(|e| format!("zenoh query: {e}"))?;
        let (mut sessions, mut refusal) = (Vec::new(), None);
        while let Ok(reply) = replies.recv() {
            match reply.result() {
                Ok(sample) => sessions.push(
                    serde_json::from_slice::<SessionMsg>(&sample.payload().to_bytes())
                        .map_err(|e| format!("the service's session reply: {e}"))?,
                ),
                Err(err) => {
                    let e = serde_json::from_slice::<ErrorMsg>(&err.payload().to_bytes())
                        .map_err(|_| "the service refused the task (unreadable reply)".to_string())?;
                    if e.kind != "busy" {
                        refusal = Some(format!("the service rejected the task: {}: {}", e.kind, e.detail));
                    }
                }
            }
        }
        if let Some(s) = one_session(sessions)? {
            return Ok(s);
        }
        if let Some(r) = refusal {
            return Err(r);
        }
        if start.elapsed() > timeout {
            return Err(format!(
                "no pathvel service answered the task on {key} after {:.1} s (is `pathvel serve` running and reachable?)",
                timeout.as_secs_f64()
            ));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The last plan received: σ̈ per stage from the state time `t`.
#[derive(Debug, Default)]
struct HeldPlan {
    seq: u64,
    t: f64,
    dt: f64,
    values: Vec<f64>,
    /// The plan at the controller's own stages (used when present) and their lengths \[s\].
    stages: Vec<f64>,
    stage_s: Vec<f64>,
    /// When it arrived (a late command's plan is as fresh as its arrival).
    received: Option<Instant>,
}

impl HeldPlan {
    fn at(&self, t: f64) -> Option<f64> {
        if t < self.t {
            return None;
        }
        if !self.stages.is_empty() {
            // The stage containing `t` (its start at or before `t`, to 1 ns).
            let mut end = self.t;
            for (u, h) in self.stages.iter().zip(&self.stage_s) {
                end += h;
                if t < end - 1e-9 {
                    return Some(*u);
                }
            }
            return None;
        }
        if self.values.is_empty() || self.dt <= 0.0 {
            return None;
        }
        let i = ((t - self.t) / self.dt + 1e-9).floor() as usize;
        self.values.get(i).copied()
    }
}

/// Puts `payload` on `key` once a subscriber for it is known (a put that leaves before the
/// service's subscription has reached this session is dropped).
///
/// # Errors
/// Zenoh errors, or no subscriber within `timeout`.
pub fn put_when_matched(z: &zenoh::Session, key: &str, payload: &str, timeout: Duration) -> Result<(), String> {
    let p = z.declare_publisher(key.to_string()).wait().map_err(|e| format!("zenoh publisher: {e}"))?;
    let start = Instant::now();
    while !p.matching_status().wait().map_err(|e| format!("zenoh matching: {e}"))?.matching() {
        if start.elapsed() > timeout {
            return Err(format!(
                "nobody subscribes to {key} after {:.1} s (is `pathvel serve` running and reachable?)",
                timeout.as_secs_f64()
            ));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    p.put(payload.to_string()).wait().map_err(|e| format!("zenoh put: {e}"))
}

/// Keeps at most this many errors in full.
const FIRST_ERRORS: usize = 20;
/// Puts the task again at most this often while the service answers `unknown_robot`.
const REPUT_INTERVAL: Duration = Duration::from_secs(1);

/// Who the remote controller is for: the robot and how its states look.
#[derive(Debug, Clone)]
pub struct Link {
    /// Key prefix.
    pub prefix: String,
    /// Robot id.
    pub robot: String,
    /// Entries of the force vector the service expects (2 planar, 3 otherwise).
    pub force_dims: usize,
    /// Pacing and bridging.
    pub mode: Mode,
    /// Path end σ_f \[m\] (the robot side knows when it is there).
    pub end: f64,
}

/// A remote controller over Zenoh.
pub struct RemoteController {
    z: zenoh::Session,
    states: zenoh::pubsub::Publisher<'static>,
    task_key: String,
    task_toml: String,
    rx: Receiver<Incoming>,
    secret: SharedSecret,
    tag: [u8; HEX_LEN],
    /// A late command arrived since the last cycle (the service answers again).
    heard: bool,
    /// When the last authentic command arrived.
    last_command: Instant,
    /// The session the states are sent for (secret and id).
    session: Option<(Secret, String)>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    force_dims: usize,
    mode: Mode,
    guard: Guard,
    plan: HeldPlan,
    path_end: PathEnd,
    msg: StateMsg,
    buf: Vec<u8>,
    last_put: Instant,
    /// What the session asks the robot side to run (from the task query's answer).
    robot_side: super::wire::RobotSideMsg,
    /// The link's counters.
    pub stats: LinkStats,
    /// Whether [`RemoteController::release`] ran (it runs at most once; dropping the
    /// controller runs it if nobody did).
    release_tried: bool,
    /// The service's last model correction (inertia scale, disturbance, viscous friction).
    estimate: (Option<f64>, Vec<f64>, Vec<f64>),
}

impl Drop for RemoteController {
    fn drop(&mut self) {
        let _ = self.release();
    }
}

impl RemoteController {
    /// Subscribes to the robot's commands and errors, sends the task as a query and keeps the
    /// owned session's secret (waiting up to `wait_ready` for the service): states are tagged
    /// with it, and commands and errors without its tag are dropped as forged.
    ///
    /// # Errors
    /// Zenoh errors, or when no session comes up in time (with the service's error, if any).
    pub fn connect(
        z: zenoh::Session,
        link: &Link,
        task_toml: &str,
        guard: Guard,
        wait_ready: Duration,
    ) -> Result<Self, String> {
        let (prefix, robot, mode) = (link.prefix.as_str(), link.robot.as_str(), link.mode);
        let (tx, rx) = channel();
        let base = format!("{prefix}/{robot}");
        let secret: SharedSecret = Arc::default();
        let tx2 = tx.clone();
        let sec = secret.clone();
        let cmd = z
            .declare_subscriber(format!("{base}/command"))
            .callback(move |s| {
                let bytes = s.payload().to_bytes();
                // Authentic, and of the session held (an old session's command, tagged with the
                // same secret, is not this one's).
                let tag = s.attachment().map(|a| a.to_bytes());
                let parsed =
                    if bytes.len() <= MAX_PAYLOAD { serde_json::from_slice::<CommandMsg>(&bytes).ok() } else { None };
                let msg = match (parsed, held(&sec)) {
                    (Some(c), Some((secret, id))) if id == c.session && secret.verify(&bytes, tag.as_deref()) => {
                        Incoming::Command(c)
                    }
                    _ => Incoming::Forged,
                };
                let _ = tx.send(msg);
            })
            .wait()
            .map_err(|e| format!("zenoh subscriber: {e}"))?;
        let sec = secret.clone();
        let err = z
            .declare_subscriber(format!("{base}/error"))
            .callback(move |s| {
                let bytes = s.payload().to_bytes();
                let msg = match serde_json::from_slice::<ErrorMsg>(&bytes) {
                    Ok(e) if authentic(&sec, &s, &bytes) => Incoming::Error(e),
                    // A restarted service does not know the robot (nor its secret): untagged.
                    Ok(e) if e.kind == "unknown_robot" && s.attachment().is_none() => Incoming::Error(e),
                    _ => Incoming::Forged,
                };
                let _ = tx2.send(msg);
            })
            .wait()
            .map_err(|e| format!("zenoh subscriber: {e}"))?;
        let task_key = format!("{base}/task");
        let session = request_session(&z, &task_key, task_toml, None, wait_ready)?;
        let owned = session.secret.as_deref().and_then(Secret::parse).ok_or("the session reply has no secret")?;
        *secret.lock().unwrap_or_else(PoisonError::into_inner) = Some((owned, session.session.clone()));
        let mode_name = match mode {
            Mode::Lockstep { .. } => "lockstep",
            Mode::Realtime { .. } => "realtime",
        };
        let states = z
            .declare_publisher(format!("{base}/state"))
            .express(true)
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .map_err(|e| format!("zenoh publisher: {e}"))?;
        // Through a router a new publisher learns its subscribers a moment later, and a state put
        // before that is dropped at the source: wait (briefly) until the service's subscription
        // is known, so the first state is not lost.
        let start = Instant::now();
        while !states.matching_status().wait().is_ok_and(|m| m.matching()) && start.elapsed() < wait_ready {
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(Self {
            z,
            states,
            task_key,
            task_toml: task_toml.to_string(),
            rx,
            secret,
            tag: [0; HEX_LEN],
            heard: false,
            last_command: Instant::now(),
            session: None,
            _subs: vec![cmd, err],
            force_dims: link.force_dims,
            mode,
            guard,
            plan: HeldPlan::default(),
            path_end: PathEnd::new(link.end),
            msg: StateMsg {
                seq: 0,
                t: 0.0,
                sigma: 0.0,
                sigma_dot: 0.0,
                q: Vec::new(),
                q_dot: Vec::new(),
                force: Vec::with_capacity(3),
                session: None,
                sigma_ddot_applied: None,
            },
            buf: Vec::with_capacity(1024),
            last_put: Instant::now(),
            robot_side: session.robot_side,
            stats: LinkStats { mode: mode_name.into(), task_puts: 1, ..LinkStats::default() },
            release_tried: false,
            estimate: (None, Vec::with_capacity(16), Vec::with_capacity(16)),
        })
    }

    /// Ends the held session on the service (a tagged query on `{prefix}/{robot}/release`), so the
    /// robot id is free for the next client at once rather than after the session timeout. Once:
    /// a second call, and dropping the controller afterwards, do nothing.
    ///
    /// # Errors
    /// No session held, Zenoh errors, the service's refusal (kind: detail) or no answer in 2 s.
    pub fn release(&mut self) -> Result<(), String> {
        if std::mem::replace(&mut self.release_tried, true) {
            return Ok(());
        }
        let (secret, session) = held(&self.secret).ok_or("no session to release")?;
        let key = format!("{}/release", self.task_key.trim_end_matches("/task"));
        let payload = serde_json::to_vec(&ReleaseMsg { session: session.clone() }).map_err(|e| e.to_string())?;
        let replies = self
            .z
            .get(&key)
            .payload(payload.clone())
            .attachment(secret.tag(&payload))
            .target(zenoh::query::QueryTarget::All)
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(Duration::from_secs(2))
            .wait()
            .map_err(|e| format!("zenoh query: {e}"))?;
        let mut refusal = None;
        while let Ok(reply) = replies.recv() {
            match reply.result() {
                Ok(sample) => {
                    let bytes = sample.payload().to_bytes();
                    let tag = sample.attachment().map(|a| a.to_bytes());
                    let ok = serde_json::from_slice::<ReleasedMsg>(&bytes).is_ok_and(|r| r.session == session);
                    if ok && secret.verify(&bytes, tag.as_deref()) {
                        self.stats.released = true;
                        return Ok(());
                    }
                }
                Err(err) => {
                    refusal = Some(match serde_json::from_slice::<ErrorMsg>(&err.payload().to_bytes()) {
                        Ok(e) => format!("the service refused the release: {}: {}", e.kind, e.detail),
                        Err(_) => "the service refused the release (unreadable reply)".to_string(),
                    });
                }
            }
        }
        Err(refusal.unwrap_or_else(|| format!("no answer to the release on {key} within 2 s")))
    }

    /// Leaves the session on the service when the controller is dropped (no release).
    pub fn keep_session(&mut self) {
        self.release_tried = true;
    }

    /// What the session asks the robot side to run (its law and gains, start, rate).
    pub fn robot_side(&self) -> &super::wire::RobotSideMsg {
        &self.robot_side
    }

    /// Replaces the law the guard evaluates for its torque-limited bridging and braking (the
    /// robot side's own law, when the session's differs from the one the guard was built on).
    pub fn set_guard_law(&mut self, law: Box<dyn AffineLaw>) {
        self.guard.law = law;
    }

    fn note_error(&mut self, e: &ErrorMsg) {
        *self.stats.errors.entry(e.kind.clone()).or_default() += 1;
        if self.stats.first_errors.len() < FIRST_ERRORS {
            self.stats.first_errors.push(format!("{}: {}", e.kind, e.detail));
        }
        // A restarted service does not know the robot: give it the task again. The untagged
        // `unknown_robot` is only a hint (anyone can send it): acted on only when no authentic
        // command has come for a second, and the new session is adopted only when exactly one
        // answer comes (a query without a tag: if the session in fact still exists it is owned
        // and the service refuses, leaving the run alone). The answer comes in the background.
        if e.kind == "unknown_robot"
            && self.last_put.elapsed() >= REPUT_INTERVAL
            && self.last_command.elapsed() >= REPUT_INTERVAL
        {
            self.last_put = Instant::now();
            let adopt = Mutex::new(Adopt { held: self.secret.clone(), sessions: Vec::new() });
            let asked = self
                .z
                .get(&self.task_key)
                .payload(self.task_toml.clone())
                .target(zenoh::query::QueryTarget::All)
                .consolidation(zenoh::query::ConsolidationMode::None)
                .callback(move |reply| {
                    let Ok(sample) = reply.result() else { return };
                    if let Ok(m) = serde_json::from_slice::<SessionMsg>(&sample.payload().to_bytes()) {
                        adopt.lock().unwrap_or_else(PoisonError::into_inner).sessions.push(m);
                    }
                });
            if asked.wait().is_ok() {
                self.stats.task_puts += 1;
            }
        }
    }

    /// Keeps the newest plan of a command (its own cycle's or a late one).
    fn hold(&mut self, c: &CommandMsg) {
        if c.seq >= self.plan.seq {
            self.plan.seq = c.seq;
            // `plan[0]` starts at `plan_t0` (a service without the field: the state's time).
            self.plan.t = if c.plan_t0 > 0.0 || c.t == 0.0 { c.plan_t0 } else { c.t };
            self.plan.dt = c.plan_dt;
            self.plan.received = Some(Instant::now());
            self.plan.values.clear();
            self.plan.values.extend_from_slice(&c.plan);
            self.plan.stages.clear();
            self.plan.stage_s.clear();
            // Stages only when they are consistent (finite, positive lengths, one per value).
            let ok = c.stage_plan.len() == c.stage_s.len()
                && c.stage_s.iter().all(|h| h.is_finite() && *h > 0.0)
                && c.stage_plan.iter().all(|u| u.is_finite());
            if ok {
                self.plan.stages.extend_from_slice(&c.stage_plan);
                self.plan.stage_s.extend_from_slice(&c.stage_s);
            }
        }
    }

    /// Waits until `until` for the command answering the current state; handles errors and
    /// late commands on the way.
    fn wait_for(&mut self, until: Instant) -> Option<CommandMsg> {
        loop {
            let left = until.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok(Incoming::Command(c)) => {
                    self.last_command = Instant::now();
                    self.hold(&c);
                    if c.seq == self.msg.seq {
                        return Some(c);
                    }
                    if c.seq < self.msg.seq {
                        self.stats.late += 1;
                        self.heard = true;
                    }
                }
                Ok(Incoming::Error(e)) => self.note_error(&e),
                Ok(Incoming::Forged) => self.stats.forged += 1,
                Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => return None,
            }
        }
    }

    fn outage_open(&self) -> bool {
        self.stats.outages.last().is_some_and(|o| o.end_s.is_none())
    }
}

impl PathController for RemoteController {
    fn name(&self) -> &str {
        "remote"
    }

    fn step(&mut self, t: f64, m: &Measured, out: &mut Command) {
        let sent = Instant::now();
        if self.path_end.reached(m) {
            out.finish();
            out.solve_us = 0.0;
            return;
        }
        self.exchange(t, m, out, sent);
        self.path_end.record(out.sigma_dd);
        // The next state reports what this cycle applied (the service's command or this side's
        // bridging or braking).
        self.msg.sigma_ddot_applied = Some(out.sigma_dd).filter(|a| a.is_finite());
        out.solve_us = sent.elapsed().as_secs_f64() * 1e6;
    }

    fn plan(&self) -> (&[f64], f64) {
        (&self.plan.values, self.plan.dt)
    }

    fn model_estimate(&self) -> Option<crate::control::ModelEstimate<'_>> {
        let (kappa, disturbance, viscous) = &self.estimate;
        kappa.map(|inertia_scale| crate::control::ModelEstimate { inertia_scale, disturbance, viscous })
    }
}

impl RemoteController {
    /// Sends the state, waits for its command (bridging or braking when it is late).
    fn exchange(&mut self, t: f64, m: &Measured, out: &mut Command, sent: Instant) {
        self.stats.states += 1;
        // The session to speak for (a new one after a service restart); copied only on change.
        {
            let g = self.secret.lock().unwrap_or_else(PoisonError::into_inner);
            if let Some((s, id)) = g.as_ref() {
                if self.msg.session.as_deref() != Some(id.as_str()) {
                    self.msg.session = Some(id.clone());
                    self.session = Some((s.clone(), id.clone()));
                }
            }
        }
        let msg = &mut self.msg;
        msg.seq += 1;
        msg.t = t;
        msg.sigma = m.sigma;
        msg.sigma_dot = m.sigma_d;
        msg.q.clear();
        msg.q.extend_from_slice(m.q);
        msg.q_dot.clear();
        msg.q_dot.extend_from_slice(m.qd);
        msg.force.clear();
        msg.force.extend_from_slice(&m.force.as_slice()[..self.force_dims]);
        self.buf.clear();
        if serde_json::to_writer(&mut self.buf, &self.msg).is_ok() {
            let put = self.states.put(self.buf.as_slice());
            let _ = match &self.session {
                Some((s, _)) => {
                    s.tag_into(&self.buf, &mut self.tag);
                    put.attachment(self.tag.to_vec()).wait()
                }
                None => put.wait(),
            };
        }
        let (deadline, watchdog) = match self.mode {
            Mode::Lockstep { timeout } => (timeout, Duration::ZERO),
            Mode::Realtime { deadline, watchdog } => (deadline, watchdog),
        };
        // Real time, during an outage (braking): a cycle does not wait for a service that has
        // been silent — it takes what has arrived and brakes at once, so the loop keeps the
        // clock. A (late) command for an earlier state shows the service is back: the next
        // cycle waits again.
        let silent =
            matches!(self.mode, Mode::Realtime { .. }) && self.outage_open() && !std::mem::take(&mut self.heard);
        let deadline = if silent { Duration::ZERO } else { deadline };
        if let Some(c) = self.wait_for(sent + deadline) {
            self.stats.on_time += 1;
            if let Some(e) = &c.model_estimate {
                // The service's model correction, as `simulate` logs it (copied into kept buffers).
                let est = &mut self.estimate;
                est.0 = Some(e.inertia_scale);
                est.1.clear();
                est.1.extend_from_slice(&e.disturbance_nm);
                est.2.clear();
                est.2.extend_from_slice(&e.viscous_nm_s_per_rad);
            }
            if let Some(o) = self.stats.outages.last_mut() {
                if o.end_s.is_none() {
                    o.end_s = Some(t);
                }
            }
            let status = status_of(&c.status);
            *out = Command {
                sigma_dd: c.sigma_ddot,
                nominal: c.sigma_ddot,
                bounds: Bounds {
                    lo: c.bounds[0].unwrap_or(f64::NEG_INFINITY),
                    hi: c.bounds[1].unwrap_or(f64::INFINITY),
                    admissible: c.status != "inadmissible",
                },
                status,
                predicted_inadmissible: c.predicted_inadmissible,
                finished: status == CycleStatus::Finished,
                ..Command::default()
            };
            return;
        }
        // No command in time: bridge with the plan while it is fresh, else stop.
        let fresh = matches!(self.mode, Mode::Realtime { .. })
            && self.plan.received.is_some_and(|r| r.elapsed() < watchdog)
            && !self.outage_open();
        if let Some(a) = self.plan.at(t).filter(|_| fresh) {
            let (a, bounds, status) = self.guard.project(m, a);
            self.stats.bridged += 1;
            *out = Command { sigma_dd: a, nominal: a, bounds, status, ..Command::default() };
            return;
        }
        let (a, bounds) = self.guard.stop(m);
        self.stats.braked += 1;
        self.stats.braked_waiting += u64::from(!deadline.is_zero());
        if !self.outage_open() {
            self.stats.outages.push(Outage { start_s: t, stopped_s: None, end_s: None });
        }
        if let Some(o) = self.stats.outages.last_mut() {
            if o.stopped_s.is_none() && m.sigma_d <= 0.0 {
                o.stopped_s = Some(t);
            }
        }
        *out = Command {
            sigma_dd: a,
            nominal: a,
            bounds,
            status: CycleStatus::Fallback,
            fallback: Some(Fallback::Decelerate),
            ..Command::default()
        };
    }
}

fn status_of(s: &str) -> CycleStatus {
    match s {
        "limited" => CycleStatus::Limited,
        "inadmissible" => CycleStatus::Inadmissible,
        "fallback" => CycleStatus::Fallback,
        "finished" => CycleStatus::Finished,
        _ => CycleStatus::Ok,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn held_plan_indexes_by_stage() {
        let p = HeldPlan { seq: 3, t: 1.0, dt: 0.01, values: vec![1.0, 2.0, 3.0], ..HeldPlan::default() };
        assert_eq!(p.at(0.99), None);
        assert_eq!(p.at(1.0), Some(1.0));
        assert_eq!(p.at(1.0099), Some(1.0));
        assert_eq!(p.at(1.01), Some(2.0));
        assert_eq!(p.at(1.025), Some(3.0));
        assert_eq!(p.at(1.03), None);
        assert_eq!(HeldPlan::default().at(1.0), None);
    }

    #[test]
    fn held_plan_prefers_the_controllers_own_stages() {
        // Stages of 1, 2 and 4 ms from t = 3.3 s (times that are not exact in binary).
        let p = HeldPlan {
            t: 3.3,
            dt: 0.01,
            values: vec![1.0; 3],
            stages: vec![-1.0, -2.0, -3.0],
            stage_s: vec![0.001, 0.002, 0.004],
            ..HeldPlan::default()
        };
        assert_eq!(p.at(3.299), None);
        assert_eq!(p.at(3.3), Some(-1.0));
        assert_eq!(p.at(3.301), Some(-2.0), "the next control cycle is the second stage");
        assert_eq!(p.at(3.302), Some(-2.0));
        assert_eq!(p.at(3.303), Some(-3.0));
        assert_eq!(p.at(3.3069), Some(-3.0));
        assert_eq!(p.at(3.307), None, "past the stages: no bridging from the coarse plan");
    }

    #[test]
    fn modes_parse_and_unknown_ones_are_named() {
        assert_eq!(Mode::parse("lockstep", 1e-3).unwrap(), Mode::Lockstep { timeout: Duration::from_secs(2) });
        let Mode::Realtime { deadline, watchdog } = Mode::parse("realtime", 1e-3).unwrap() else { panic!() };
        assert_eq!((deadline, watchdog), (Duration::from_micros(900), Duration::from_millis(50)));
        assert!(Mode::parse("fast", 1e-3).unwrap_err().contains("\"fast\""));
    }
}
