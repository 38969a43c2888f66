//! The Zenoh edge of `pathvel serve`. Subscribers decode states and check them — ownership
//! tag, shape, values, order — *before* the hand-over, so every refused message is answered by
//! exactly one error (sent with blocking congestion control: a burst is not dropped) and counted;
//! accepted states reach the robot's synchronous controller through a keep-latest slot (a newer
//! state replaces an unprocessed older one). Task puts and queries go to a bounded pool of
//! planning workers (`busy` when its queue is full); at most `max_robots` sessions exist, idle
//! ones expire. Controllers run on a few shared threads (one per core; a robot with work is
//! queued once) or, with `controller_threads = 0`, on a thread per robot. Robots are isolated:
//! one robot's bad input or panicking controller never reaches another's session, no shared lock
//! is left poisoned by a panic; a long solve occupies one shared thread (with a thread per robot,
//! none of the others').
//!
//! Zenoh's synchronous API (`Wait`) is used from plain threads; Zenoh runs its own
//! multi-thread runtime underneath.

use super::auth::Secret;
use super::session::{RobotSession, StateGate};
use super::wire::{
    parse_state, seq_of, ErrorKind, ReleaseMsg, ReleasedMsg, ServiceStatusMsg, SessionMsg, StateMsg, WireError,
    MAX_PAYLOAD,
};
use crate::model::ModelStore;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{channel, sync_channel, Receiver, RecvTimeoutError, Sender, SyncSender, TrySendError};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use zenoh::qos::CongestionControl;
use zenoh::Wait;

/// Where and how the service talks.
#[derive(Debug, Clone)]
pub struct Endpoints {
    /// Endpoints to listen on (default `tcp/127.0.0.1:7447`).
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// A Zenoh configuration file (JSON5) to start from.
    pub config_file: Option<PathBuf>,
    /// Zenoh mode: `peer` (the embedded default), `client` (through a router) or `router`.
    pub mode: Option<String>,
    /// Certificates for `tls/…` endpoints.
    pub tls: Option<Tls>,
}

/// TLS for `tls/…` endpoints: the CA that the other side's certificate must chain to, this
/// side's certificate and key (a listener's; a connecting side's for mutual TLS), and whether a
/// listener requires client certificates.
#[derive(Debug, Clone)]
pub struct Tls {
    /// CA certificate (PEM).
    pub ca: PathBuf,
    /// This side's certificate and private key (PEM).
    pub cert: Option<(PathBuf, PathBuf)>,
    /// Mutual TLS: listeners require client certificates, connecting sides present `cert`
    /// (Zenoh's `enable_mtls`, on both sides).
    pub mtls: bool,
}

/// The embedded default: the service listens here and clients connect here.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

impl Default for Endpoints {
    fn default() -> Self {
        Self { listen: vec![DEFAULT_ENDPOINT.into()], connect: Vec::new(), config_file: None, mode: None, tls: None }
    }
}

impl Endpoints {
    /// Listening on one endpoint (the service's side).
    pub fn listen_on(endpoint: &str) -> Self {
        Self { listen: vec![endpoint.into()], connect: Vec::new(), config_file: None, mode: None, tls: None }
    }

    /// Connecting to one endpoint (a client's side).
    pub fn connect_to(endpoint: &str) -> Self {
        Self { listen: Vec::new(), connect: vec![endpoint.into()], config_file: None, mode: None, tls: None }
    }
}

/// The embedded default: peer mode, multicast scouting off, the given endpoints.
///
/// # Errors
/// A message for an unreadable file or a rejected setting.
pub fn zenoh_config(e: &Endpoints) -> Result<zenoh::Config, String> {
    // The user's file, as JSON, to see which of the embedded defaults it sets itself.
    let (mut c, given) = match &e.config_file {
        Some(f) => {
            let text = crate::model::read_capped(f, 1 << 20).map_err(|err| format!("{}: {err}", f.display()))?;
            let given: serde_json::Value =
                json5::from_str(&text).map_err(|err| format!("{}: not JSON5: {err}", f.display()))?;
            (zenoh::Config::from_file(f).map_err(|err| format!("{}: {err}", f.display()))?, given)
        }
        None => (zenoh::Config::default(), serde_json::Value::Null),
    };
    let set = |c: &mut zenoh::Config, k: &str, v: String| {
        c.insert_json5(k, &v).map_err(|err| format!("zenoh config {k}: {err}"))
    };
    // The embedded defaults, merged under a user's file (a key the file sets wins).
    let defaults: [(&str, &str); 4] = [
        ("mode", "\"peer\""),
        ("scouting/multicast/enabled", "false"),
        // A star (the service, its clients): no gossip, so a client that comes or goes does
        // not make every other client connect to it and re-route (a 43 ms stall measured).
        ("scouting/gossip/enabled", "false"),
        // A client whose service restarts reconnects within ~0.1 s, not Zenoh's 1–4 s.
        ("connect/retry", r#"{"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 1.5}"#),
    ];
    for (key, value) in defaults {
        if given.pointer(&format!("/{key}")).is_none() {
            set(&mut c, key, value.into())?;
        }
    }
    if let Some(m) = &e.mode {
        if !matches!(m.as_str(), "peer" | "client" | "router") {
            return Err(format!("zenoh mode \"{m}\": peer, client or router"));
        }
        set(&mut c, "mode", format!("\"{m}\""))?;
    }
    if let Some(t) = &e.tls {
        let path = |p: &PathBuf| serde_json::json!(p.display().to_string()).to_string();
        set(&mut c, "transport/link/tls/root_ca_certificate", path(&t.ca))?;
        if let Some((cert, key)) = &t.cert {
            for side in ["listen", "connect"] {
                set(&mut c, &format!("transport/link/tls/{side}_certificate"), path(cert))?;
                set(&mut c, &format!("transport/link/tls/{side}_private_key"), path(key))?;
            }
        }
        set(&mut c, "transport/link/tls/enable_mtls", t.mtls.to_string())?;
    }
    if !e.listen.is_empty() {
        set(&mut c, "listen/endpoints", serde_json::json!(e.listen).to_string())?;
    }
    if !e.connect.is_empty() {
        set(&mut c, "connect/endpoints", serde_json::json!(e.connect).to_string())?;
    }
    Ok(c)
}

/// Opens a Zenoh session.
///
/// # Errors
/// Zenoh's error, as text.
pub fn open(e: &Endpoints) -> Result<zenoh::Session, String> {
    zenoh::open(zenoh_config(e)?).wait().map_err(|err| format!("zenoh: {err}"))
}

/// Longest robot id \[bytes\]; ids are ASCII letters, digits, `_`, `-` and `.`.
pub const MAX_ROBOT_ID: usize = 64;

/// The service's bounds and policies (`pathvel serve` flags).
#[derive(Debug, Clone)]
pub struct ServiceOptions {
    /// Where remote tasks find their models (`--models`; default the built-in shipped ones).
    pub models: ModelStore,
    /// Most robots with a session (`--max-robots`).
    pub max_robots: usize,
    /// A session without a state for this long is closed (`--session-timeout`; zero: never).
    pub session_timeout: Duration,
    /// Planning worker threads (`--planners`).
    pub planners: usize,
    /// Most task puts waiting for a planner (`--plan-queue`).
    pub plan_queue: usize,
    /// Refuse sessions without an owner: tasks only as queries (`--require-owner`).
    pub require_owner: bool,
    /// Controller threads shared by every robot (`--controller-threads`; default: one per core);
    /// 0: one thread per robot.
    pub controller_threads: usize,
    /// Hot standby (`--standby`): plan the tasks of robots other services own, and take a robot
    /// over when its owner's claim ends.
    pub standby: bool,
    /// The key owned sessions' secrets are derived from (`--cluster-key FILE`: 64 hex digits);
    /// `None`: random secrets (a standby then takes over open sessions only).
    pub cluster_key: Option<Secret>,
}

impl Default for ServiceOptions {
    fn default() -> Self {
        Self {
            models: ModelStore::Builtin,
            max_robots: 64,
            session_timeout: Duration::from_secs(60),
            planners: 2,
            plan_queue: 16,
            require_owner: false,
            controller_threads: std::thread::available_parallelism().map_or(2, |n| n.get().clamp(2, MAX_PLANNERS)),
            standby: false,
            cluster_key: None,
        }
    }
}

/// Upper bounds of [`ServiceOptions`]' sizes.
const MAX_ROBOTS: usize = 4096;
const MAX_PLANNERS: usize = 64;
const MAX_PLAN_QUEUE: usize = 4096;

impl ServiceOptions {
    /// Checks the sizes (each bounded, named by its flag).
    ///
    /// # Errors
    /// The flag and its bound.
    pub fn validate(&self) -> Result<(), String> {
        let check = |flag: &str, v: usize, max: usize| {
            if v == 0 || v > max {
                Err(format!("--{flag} must be in 1..={max}, got {v}"))
            } else {
                Ok(())
            }
        };
        check("max-robots", self.max_robots, MAX_ROBOTS)?;
        check("planners", self.planners, MAX_PLANNERS)?;
        check("plan-queue", self.plan_queue, MAX_PLAN_QUEUE)?;
        if self.controller_threads > MAX_PLANNERS {
            return Err(format!(
                "--controller-threads must be at most {MAX_PLANNERS}, got {}",
                self.controller_threads
            ));
        }
        if self.session_timeout > Duration::from_secs(7 * 24 * 3600) {
            return Err("--session-timeout must be at most a week".into());
        }
        Ok(())
    }
}

/// A lock that a panicking holder does not poison for everybody else.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// What the controller thread is handed.
enum Work {
    /// An accepted state: its command.
    Step(StateMsg),
    /// A numerically invalid state of a running robot: a fallback command.
    Fallback(StateMsg),
}

/// The keep-latest hand-over between the Zenoh edge and a robot's thread.
#[derive(Default)]
struct Slot {
    work: Mutex<(Option<Work>, bool)>,
    ready: Condvar,
}

/// A robot's counters as the edge sees them.
#[derive(Default)]
struct Counters {
    states: AtomicU64,
    errors: AtomicU64,
    unauthorized: AtomicU64,
}

/// A robot's controller and its way back: what turns one piece of work into a command.
struct Runner {
    session: Arc<Mutex<RobotSession>>,
    commands: zenoh::pubsub::Publisher<'static>,
    errors: zenoh::pubsub::Publisher<'static>,
    owner: Option<Secret>,
    buf: Vec<u8>,
    tag: [u8; super::auth::HEX_LEN],
}

impl Runner {
    fn new(
        z: &zenoh::Session,
        key: &str,
        owner: Option<Secret>,
        session: Arc<Mutex<RobotSession>>,
    ) -> Result<Self, String> {
        // Declared publishers (the key is resolved once), express: a command is never held back
        // to be batched with others; commands and errors block rather than drop when a queue
        // is full (a lock-step client waits for every command; a router under load dropped one).
        let declare = |suffix: &str| z.declare_publisher(format!("{key}/{suffix}")).express(true);
        let commands = declare("command")
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(|e| format!("zenoh publisher: {e}"))?;
        let errors = declare("error")
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(|e| format!("zenoh publisher: {e}"))?;
        Ok(Self { session, commands, errors, owner, buf: Vec::with_capacity(1024), tag: [0; super::auth::HEX_LEN] })
    }

    fn send(&mut self, error: bool) {
        let p = if error { &self.errors } else { &self.commands };
        let put = p.put(self.buf.as_slice());
        let _ = match &self.owner {
            Some(o) => {
                o.tag_into(&self.buf, &mut self.tag);
                put.attachment(self.tag.to_vec()).wait()
            }
            None => put.wait(),
        };
    }

    /// Answers one piece of work; `false` when the controller panicked (answered `internal`).
    fn run(&mut self, work: &Work) -> bool {
        let result = catch_unwind(AssertUnwindSafe(|| {
            let mut s = lock(&self.session);
            match work {
                Work::Step(state) => s.step(state),
                Work::Fallback(state) => s.fallback(state),
            }
        }));
        self.buf.clear();
        match result {
            Ok(cmd) => {
                if serde_json::to_writer(&mut self.buf, &cmd).is_ok() {
                    self.send(false);
                }
                true
            }
            Err(_) => {
                let (Work::Step(s) | Work::Fallback(s)) = work;
                let e = WireError::new(
                    ErrorKind::Internal,
                    "the robot's controller failed (a bug); put the task again",
                    Some(s.seq),
                );
                if serde_json::to_writer(&mut self.buf, &e.to_msg()).is_ok() {
                    self.send(true);
                }
                false
            }
        }
    }
}

/// What the edge and the controller thread of one robot share.
struct Core {
    slot: Slot,
    runner: Mutex<Runner>,
    failed: AtomicBool,
    /// In the shared pool's queue or being run there (pool mode only).
    scheduled: AtomicBool,
}

impl Core {
    /// One turn (pool mode): runs the slot's work, if any; `true` when more work is waiting and
    /// the robot stays scheduled — the caller queues it again, behind the other robots, so a robot
    /// that sends faster than its steps take cannot hold a shared thread. `scheduled` is cleared
    /// only when no work is left, so a state handed over meanwhile is never stranded.
    fn turn(&self) -> bool {
        let work = {
            let mut g = lock(&self.slot.work);
            if g.1 {
                return false;
            }
            g.0.take()
        };
        if let Some(w) = work {
            if !lock(&self.runner).run(&w) {
                self.failed.store(true, Ordering::Relaxed);
                return false;
            }
        }
        self.scheduled.store(false, Ordering::SeqCst);
        let more = {
            let g = lock(&self.slot.work);
            g.0.is_some() && !g.1
        };
        // Unless the edge has queued the robot again itself.
        more && !self.scheduled.swap(true, Ordering::SeqCst)
    }
}

/// A robot's own controller thread (thread-per-robot mode).
fn robot_thread(core: Arc<Core>) {
    loop {
        let work = {
            let mut g = lock(&core.slot.work);
            while g.0.is_none() && !g.1 {
                g = core.slot.ready.wait(g).unwrap_or_else(PoisonError::into_inner);
            }
            match (g.1, g.0.take()) {
                (false, Some(w)) => w,
                _ => return,
            }
        };
        if !lock(&core.runner).run(&work) {
            core.failed.store(true, Ordering::Relaxed);
            return;
        }
    }
}

/// A shared controller thread (pool mode): runs whichever robot has work, one state per turn.
fn pool_thread(shared: Arc<Shared>, ready: Arc<Mutex<Receiver<Arc<Core>>>>, again: Sender<Arc<Core>>) {
    while !shared.closing.load(Ordering::Relaxed) {
        let core = match lock(&ready).recv_timeout(Duration::from_millis(100)) {
            Ok(c) => c,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => return,
        };
        if core.turn() {
            let _ = again.send(core);
        }
    }
}

struct Robot {
    session_id: String,
    owner: Option<Secret>,
    session: Arc<Mutex<RobotSession>>,
    gate: Mutex<StateGate>,
    core: Arc<Core>,
    counters: Counters,
    /// Milliseconds since the service started, at the last message.
    last_active: AtomicU64,
    worker: Mutex<Option<JoinHandle<()>>>,
    _token: zenoh::liveliness::LivelinessToken,
    /// `{prefix}/claim/{robot}/{service}/{t_ms}`: this service owns the robot on the prefix.
    _claim: zenoh::liveliness::LivelinessToken,
    /// `{prefix}/{robot}/session/{id}`: this session lives.
    _session_token: zenoh::liveliness::LivelinessToken,
    /// The claim's time (ms since the Unix epoch) and when it was made (ms since the service
    /// started).
    claimed_at: u64,
    installed_ms: u64,
    /// The session id the owned session's secret derives from (`--cluster-key`).
    key_session: Option<String>,
}

impl Robot {
    /// Tells the robot's controller to stop (without waiting for it).
    fn halt(&self) {
        lock(&self.core.slot.work).1 = true;
        self.core.slot.ready.notify_all();
    }

    fn stop(&self) {
        self.halt();
        if let Some(w) = lock(&self.worker).take() {
            let _ = w.join();
        }
    }
}

/// A release's answer: the [`ReleasedMsg`] as sent, and its tag for an owned session.
struct Released {
    json: Vec<u8>,
    tag: Option<String>,
}

/// A task waiting for a planner.
struct Job {
    robot: String,
    text: Vec<u8>,
    tag: Option<Vec<u8>>,
    /// The query to answer (a task query), `None` for a put.
    query: Option<zenoh::query::Query>,
    /// The operator's own (`serve --task`): allowed an open session under `--require-owner`.
    local: bool,
    /// A standby's takeover: the owner's announcement to continue.
    takeover: Option<Announced>,
}

struct Shared {
    z: zenoh::Session,
    prefix: String,
    opts: ServiceOptions,
    robots: Mutex<HashMap<String, Arc<Robot>>>,
    epoch: Instant,
    expired: AtomicU64,
    released: AtomicU64,
    /// Released sessions, halted and out of the map, whose liveliness tokens end after the given
    /// time (ms since the service started): the `released` announcement goes out first, so a
    /// standby never reads the end of the claim as its owner's death.
    retiring: Mutex<Vec<(u64, String, Arc<Robot>)>>,
    pending: AtomicUsize,
    errors: Mutex<BTreeMap<&'static str, u64>>,
    closing: AtomicBool,
    /// The shared controller threads' queue of robots with work (`None`: a thread per robot).
    /// (Unbounded, yet bounded in fact: a robot is queued at most once at a time.)
    pool: Option<Sender<Arc<Core>>>,
    /// This service's id on the prefix (its Zenoh session id).
    service_id: String,
    /// Robots claimed by other services on the prefix (liveliness
    /// `{prefix}/claim/{robot}/{id}/{t_ms}`): robot → their service ids → claim times.
    /// Bounded: [`MAX_CLAIMS`] entries.
    claims: Mutex<HashMap<String, BTreeSet<(String, u64)>>>,
    /// Robots this service serves that a service with a smaller id claims too: handed over by
    /// the expiry thread.
    contested: Mutex<Vec<String>>,
    /// Standby: the robots other services own, each with its session planned here and the
    /// owner's session id; at most `max_robots`.
    shadows: Mutex<HashMap<String, Shadow>>,
    /// Standby: robots whose owner's claim ended, to be taken over by the expiry thread.
    takeovers: Mutex<Vec<String>>,
    /// The expiry thread (woken for a takeover).
    expiry: std::sync::OnceLock<std::thread::Thread>,
}

/// A robot a standby service is ready to take over.
#[derive(Default)]
struct Shadow {
    /// Sessions planned from the robot's recent tasks, by the hash of the task text (at most
    /// [`SHADOW_PLANS`]; the oldest goes first).
    plans: Vec<(String, RobotSession)>,
    /// The owner's latest announcement: session id, the id its secret derives from (owned),
    /// the task's hash. Once an owned announcement verified, an open one never replaces it.
    announced: Option<Announced>,
    /// When the robot's last state arrived, and when the shadow was last touched (ms since the
    /// service started).
    last_state_ms: u64,
    touched_ms: u64,
    /// Being installed (its states are still not answered `unknown_robot`).
    taking_over: bool,
    /// Sessions their owners released (the latest [`RELEASED_KEPT`]): a replayed announcement
    /// of one never makes it the one to take over.
    released: Vec<String>,
}

/// An owner's session announcement as a standby keeps it.
#[derive(Clone)]
struct Announced {
    session: String,
    key_session: Option<String>,
    task_sha256: String,
}

/// Planned sessions kept per shadowed robot.
const SHADOW_PLANS: usize = 3;

/// Released sessions remembered per shadowed robot.
const RELEASED_KEPT: usize = 4;

/// The most claims by other services kept (robot, service pairs); beyond, a claim is not
/// recorded (a peer flooding tokens cannot grow the service's memory).
const MAX_CLAIMS: usize = 4096;

/// Two claims of one robot whose times differ by less than this are simultaneous (the smaller
/// service id keeps the robot); otherwise the earlier claim does. A claim heard more than this
/// after this service took the robot never ends its session \[ms\].
const CLAIM_WINDOW_MS: u64 = 1000;

/// A standby takes a robot over only if one of its states arrived this recently \[ms\] (an
/// owner that ended an idle session on purpose is not revived).
const TAKEOVER_ACTIVE_MS: u64 = 2000;

/// A released session's liveliness tokens end this long after its `released` announcement \[ms\]
/// (at the expiry thread's next round).
const RETIRE_MS: u64 = 50;

/// Whether claim `a` = (time, id) keeps the robot against claim `b`.
fn claim_wins(a: (u64, &str), b: (u64, &str)) -> bool {
    if a.0.abs_diff(b.0) < CLAIM_WINDOW_MS {
        a.1 < b.1
    } else {
        a.0 < b.0
    }
}

/// Milliseconds since the Unix epoch (claim times).
fn wall_ms() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}

/// A service id as Zenoh writes it: 1–32 lowercase hex digits.
fn valid_service_id(id: &str) -> bool {
    (1..=32).contains(&id.len()) && id.bytes().all(|c| c.is_ascii_digit() || (b'a'..=b'f').contains(&c))
}

/// Hex SHA-256 of a task's text (what binds a standby's planned session to an announcement).
fn task_hash(text: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(text).iter().map(|b| format!("{b:02x}")).collect()
}

/// The running service. Dropping it stops every robot's thread.
pub struct Service {
    shared: Arc<Shared>,
    jobs: Option<SyncSender<Job>>,
    threads: Vec<JoinHandle<()>>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _queryables: Vec<zenoh::query::Queryable<()>>,
}

fn robot_of<'a>(key: &'a str, prefix: &str, suffix: &str) -> Option<&'a str> {
    let id = key.strip_prefix(prefix)?.strip_prefix('/')?.strip_suffix(suffix)?.strip_suffix('/')?;
    valid_robot_id(id).then_some(id)
}

/// Robot ids: 1 to [`MAX_ROBOT_ID`] ASCII letters, digits, `_`, `-`, `.`.
pub fn valid_robot_id(id: &str) -> bool {
    !id.is_empty()
        && id.len() <= MAX_ROBOT_ID
        && id.bytes().all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
}

impl Shared {
    fn now_ms(&self) -> u64 {
        self.epoch.elapsed().as_millis() as u64
    }

    fn count(&self, kind: ErrorKind) {
        *lock(&self.errors).entry(kind.as_str()).or_default() += 1;
    }

    /// Sends an error on `{robot}/error` (tagged for an owned robot), or on `{robot}/rejected`
    /// for an unauthorized message; blocking congestion control, so a burst is not dropped.
    fn send_error(&self, robot: &str, owner: Option<&Secret>, e: &WireError) {
        self.count(e.kind);
        let Ok(json) = serde_json::to_vec(&e.to_msg()) else { return };
        // Refusals a third party can provoke go to `rejected`, off the owner's error stream.
        let suffix = if matches!(e.kind, ErrorKind::Unauthorized | ErrorKind::Claimed) { "rejected" } else { "error" };
        let put = self.z.put(format!("{}/{robot}/{suffix}", self.prefix), json.clone());
        let put = put.congestion_control(CongestionControl::Block);
        let _ = match owner.filter(|_| e.kind != ErrorKind::Unauthorized) {
            Some(o) => put.attachment(o.tag(&json)).wait(),
            None => put.wait(),
        };
    }

    /// Answers a refused task: on the query when there is one (its sender alone). A put is
    /// answered on `error` — tagged when it is the owner's own (its tag verifies under the
    /// robot's current secret) — except that a put for an owned robot without the owner's tag is
    /// refused `unauthorized` on `rejected`, whatever else is wrong with it: a third party never
    /// reaches the owner's error stream.
    fn refuse(&self, job: &Job, e: &WireError) {
        if let Some(q) = &job.query {
            return self.reply_error(q, e);
        }
        match self.robot(&job.robot).and_then(|r| r.owner.clone()) {
            Some(o) if o.verify(&job.text, job.tag.as_deref()) => self.send_error(&job.robot, Some(&o), e),
            Some(_) => {
                let e = WireError::new(
                    ErrorKind::Unauthorized,
                    "the robot's session is owned: a task for it needs its secret's tag (attachment)",
                    None,
                );
                self.send_error(&job.robot, None, &e);
            }
            None => self.send_error(&job.robot, None, e),
        }
    }

    /// Answers a query with an error reply (its sender alone), counted by kind.
    fn reply_error(&self, q: &zenoh::query::Query, e: &WireError) {
        self.count(e.kind);
        if let Ok(json) = serde_json::to_vec(&e.to_msg()) {
            let _ = q.reply_err(json).wait();
        }
    }

    fn robot(&self, id: &str) -> Option<Arc<Robot>> {
        lock(&self.robots).get(id).cloned()
    }

    /// One state payload from the edge.
    fn on_state(&self, robot: &str, bytes: &[u8], tag: Option<&[u8]>) {
        let Some(rb) = self.robot(robot) else {
            let shadowed = self.opts.standby && {
                let mut shadows = lock(&self.shadows);
                match shadows.get_mut(robot) {
                    Some(sh) => {
                        sh.last_state_ms = self.now_ms();
                        !sh.plans.is_empty() || sh.taking_over
                    }
                    None => false,
                }
            };
            if shadowed || self.claimed_by(robot).is_some() {
                // Another service on the prefix runs this robot (or this standby is taking it
                // over): its states are not ours.
                return;
            }
            let e = WireError::new(
                ErrorKind::UnknownRobot,
                format!("no session for \"{robot}\": put a task on {}/{robot}/task", self.prefix),
                seq_of(bytes),
            );
            return self.send_error(robot, None, &e);
        };
        if let Some(owner) = &rb.owner {
            if !owner.verify(bytes, tag) {
                rb.counters.unauthorized.fetch_add(1, Ordering::Relaxed);
                let e = WireError::new(
                    ErrorKind::Unauthorized,
                    "the robot's session is owned: a state needs its secret's tag (attachment)",
                    None,
                );
                return self.send_error(robot, None, &e);
            }
        }
        rb.last_active.store(self.now_ms(), Ordering::Relaxed);
        rb.counters.states.fetch_add(1, Ordering::Relaxed);
        let owner = rb.owner.as_ref();
        let reject = |e: WireError| {
            rb.counters.errors.fetch_add(1, Ordering::Relaxed);
            self.send_error(robot, owner, &e);
        };
        if rb.core.failed.load(Ordering::Relaxed) {
            return reject(WireError::new(
                ErrorKind::Internal,
                "the robot's controller failed; put the task again",
                seq_of(bytes),
            ));
        }
        let work = match parse_state(bytes) {
            Err(e) => return reject(e),
            // A state names its session (an owned session's states must: with it in the tagged
            // payload, a state replayed from an earlier session of the same owner is refused).
            Ok(s)
                if s.session.as_deref() != Some(rb.session_id.as_str())
                    && (rb.owner.is_some() || s.session.is_some()) =>
            {
                return reject(WireError::new(
                    ErrorKind::StaleSession,
                    format!(
                        "state for session {:?}, the robot's session is {}{}",
                        s.session.as_deref().unwrap_or_default().chars().take(32).collect::<String>(),
                        rb.session_id,
                        if rb.owner.is_some() { ": an owned session's states carry its id" } else { "" }
                    ),
                    Some(s.seq),
                ))
            }
            Ok(s) => {
                let mut gate = lock(&rb.gate);
                match gate.check(&s) {
                    Ok(()) => {
                        gate.accept(&s);
                        Work::Step(s)
                    }
                    Err(e) => {
                        let fallback = gate.wants_fallback(&s, &e);
                        drop(gate);
                        reject(e);
                        if !fallback {
                            return;
                        }
                        Work::Fallback(s)
                    }
                }
            }
        };
        lock(&rb.core.slot.work).0 = Some(work);
        match &self.pool {
            None => rb.core.slot.ready.notify_one(),
            Some(pool) => {
                if !rb.core.scheduled.swap(true, Ordering::SeqCst) {
                    // At most one entry per robot at a time.
                    let _ = pool.send(rb.core.clone());
                }
            }
        }
    }

    /// A task from the edge: refused at once when it cannot succeed, else queued for a planner.
    fn on_task(&self, job: Job, jobs: &SyncSender<Job>) {
        if job.text.len() > MAX_PAYLOAD {
            let e = WireError::new(
                ErrorKind::Oversized,
                format!("task of {} bytes, at most {MAX_PAYLOAD}", job.text.len()),
                None,
            );
            return self.refuse(&job, &e);
        }
        let existing = self.robot(&job.robot);
        // Released sessions still retiring count against the cap (a create-and-release loop
        // cannot hold more than `max_robots` sessions' worth of tokens and threads).
        let sessions = lock(&self.robots).len() + self.retiring_others(&job.robot);
        let shadowed = self.opts.standby && existing.is_none();
        if !shadowed {
            if let Err(e) = self.may_install(&job, existing.as_deref(), sessions) {
                return self.refuse(&job, &e);
            }
        }
        self.pending.fetch_add(1, Ordering::Relaxed);
        match jobs.try_send(job) {
            Ok(()) => {}
            Err(TrySendError::Full(job)) | Err(TrySendError::Disconnected(job)) => {
                self.pending.fetch_sub(1, Ordering::Relaxed);
                let e = WireError::new(
                    ErrorKind::Busy,
                    format!("{} tasks are waiting for a planner (serve --plan-queue): try again", self.opts.plan_queue),
                    None,
                );
                self.refuse(&job, &e);
            }
        }
    }

    /// Whether `job` may create or replace its robot's session; `sessions` robots exist.
    fn may_install(&self, job: &Job, existing: Option<&Robot>, sessions: usize) -> Result<(), WireError> {
        let unauthorized = |d: &str| WireError::new(ErrorKind::Unauthorized, d, None);
        match existing.and_then(|r| r.owner.as_ref()) {
            Some(owner) if !owner.verify(&job.text, job.tag.as_deref()) => {
                let idle_s = existing.map_or(0.0, |r| {
                    self.now_ms().saturating_sub(r.last_active.load(Ordering::Relaxed)) as f64 / 1e3
                });
                let ends = if self.opts.session_timeout.is_zero() {
                    "it never expires (--session-timeout 0)".to_string()
                } else {
                    let t = self.opts.session_timeout.as_secs_f64();
                    format!("it ends {t:.0} s after its last state, {idle_s:.1} s ago")
                };
                return Err(unauthorized(&format!(
                    "the robot's session is owned: replacing its task needs its secret's tag (attachment); \
                     its owner frees the robot id with a release on {}/{}/release, else {ends}",
                    self.prefix, job.robot
                )));
            }
            Some(_) => {}
            None if self.opts.require_owner && job.query.is_none() && !job.local => {
                return Err(unauthorized(
                    "this service runs owned sessions only (serve --require-owner): send the task as a query",
                ))
            }
            // A tagged put for a robot that has no owned session (it expired, or the service
            // restarted): the sender believes it owns one; it must not get an open session.
            None if job.query.is_none() && job.tag.is_some() && !job.local => {
                return Err(unauthorized(
                    "a tagged task for a robot without an owned session (it expired or the service restarted): send the task as a query",
                ))
            }
            None => {}
        }
        if existing.is_none() {
            if let Some(other) = self.claimed_by(&job.robot) {
                return Err(WireError::new(
                    ErrorKind::Claimed,
                    format!(
                        "robot \"{}\" is served by service {other} on {} (one service per robot; this is {})",
                        job.robot, self.prefix, self.service_id
                    ),
                    None,
                ));
            }
        }
        if existing.is_none() && sessions >= self.opts.max_robots {
            return Err(WireError::new(
                ErrorKind::Capacity,
                format!("the service runs {sessions} robots (released ones count until they retire, within a second), its maximum (serve --max-robots)"),
                None,
            ));
        }
        Ok(())
    }

    /// A planner's work on one job: the session, installed, and the answer.
    fn plan(&self, job: Job) {
        let built = catch_unwind(AssertUnwindSafe(|| {
            let text = std::str::from_utf8(&job.text)
                .map_err(|e| WireError::new(ErrorKind::InvalidTask, format!("not UTF-8: {e}"), None))?;
            RobotSession::from_toml(&job.robot, text, &self.opts.models)
        }))
        .unwrap_or_else(|_| Err(WireError::new(ErrorKind::Internal, "planning the task failed (a bug)", None)));
        let session = match built {
            Ok(s) => s,
            Err(e) => return self.refuse(&job, &e),
        };
        if self.opts.standby && self.robot(&job.robot).is_none() {
            // A standby never takes a robot by itself: it is ready to take it over, and refuses
            // it (`claimed`) when it knows the owner — else it stays silent.
            let hash = task_hash(&job.text);
            let now = self.now_ms();
            self.shadow(&job.robot, |sh| {
                sh.plans.retain(|(h, _)| *h != hash);
                if sh.plans.len() >= SHADOW_PLANS {
                    sh.plans.remove(0);
                }
                sh.plans.push((hash, session));
                sh.touched_ms = now;
            });
            if let Some(other) = self.claimed_by(&job.robot) {
                let e = WireError::new(
                    ErrorKind::Claimed,
                    format!(
                        "robot \"{}\" is served by service {other} on {} (one service per robot; this standby, {}, takes it over should that service end)",
                        job.robot, self.prefix, self.service_id
                    ),
                    None,
                );
                self.refuse(&job, &e);
            }
            return;
        }
        match self.install(&job, session) {
            Ok(reply) => {
                if let Some(q) = &job.query {
                    if let Ok(json) = serde_json::to_vec(&reply) {
                        let _ = q.reply(format!("{}/{}/task", self.prefix, job.robot), json).wait();
                    }
                }
            }
            Err(e) => self.refuse(&job, &e),
        }
    }

    /// Installs (or replaces) a robot's session, checking ownership and capacity again.
    fn install(&self, job: &Job, session: RobotSession) -> Result<SessionMsg, WireError> {
        let internal = |d: String| WireError::new(ErrorKind::Internal, d, None);
        let robot = job.robot.clone();
        // Checked here, the Zenoh declarations made without the lock, checked again under it.
        let checked_owner = {
            let map = lock(&self.robots);
            let existing = map.get(&robot);
            self.may_install(job, existing.map(Arc::as_ref), map.len() + self.retiring_others(&robot))?;
            (existing.and_then(|r| r.owner.clone()), existing.and_then(|r| r.key_session.clone()))
        };
        let (checked_owner, existing_key_session) = checked_owner;
        let session_id = match &job.takeover {
            Some(a) => a.session.clone(),
            None => Secret::generate().map_err(internal)?.as_str()[..16].to_string(),
        };
        // The id an owned session's secret derives from (with a cluster key): a replacement
        // keeps its predecessor's secret and so its key session.
        let key_session = match (&job.takeover, &self.opts.cluster_key) {
            (Some(a), _) => a.key_session.clone(),
            (None, None) => None,
            (None, Some(_)) if checked_owner.is_some() => existing_key_session,
            (None, Some(_)) => job.query.is_some().then(|| session_id.clone()),
        };
        let owner = match (&checked_owner, &self.opts.cluster_key, &key_session) {
            (Some(o), _, _) => Some(o.clone()),
            (None, Some(key), Some(ks)) => Some(key.derive(&robot, ks)),
            (None, None, _) if job.query.is_some() => Some(Secret::generate().map_err(internal)?),
            _ => None,
        };
        let task_sha256 = match &job.takeover {
            Some(a) => a.task_sha256.clone(),
            None => task_hash(&job.text),
        };
        let owner_tag = owner.clone();
        let token = self
            .z
            .liveliness()
            .declare_token(format!("{}/alive/{robot}", self.prefix))
            .wait()
            .map_err(|e| internal(format!("zenoh liveliness: {e}")))?;
        // Liveliness per session: `{prefix}/{robot}/session/{id}` lives while that session does.
        let session_token = self
            .z
            .liveliness()
            .declare_token(format!("{}/{robot}/session/{session_id}", self.prefix))
            .wait()
            .map_err(|e| internal(format!("zenoh liveliness: {e}")))?;
        let claimed_at = wall_ms();
        let claim = self
            .z
            .liveliness()
            .declare_token(format!("{}/claim/{robot}/{}/{claimed_at}", self.prefix, self.service_id))
            .wait()
            .map_err(|e| internal(format!("zenoh liveliness: {e}")))?;
        let mut session = session;
        session.session_id = session_id.clone();
        let reply = SessionMsg {
            robot: robot.clone(),
            session: session_id.clone(),
            task: session.task.clone(),
            controller: session.status().controller,
            secret: job.query.as_ref().and(owner.as_ref()).map(|o| o.as_str().to_string()),
            robot_side: session.robot_side.clone(),
            key_session: key_session.clone(),
            task_sha256: Some(task_sha256.clone()),
        };
        let gate = session.gate();
        let session = Arc::new(Mutex::new(session));
        let runner = Runner::new(&self.z, &format!("{}/{robot}", self.prefix), owner.clone(), session.clone())
            .map_err(internal)?;
        let core = Arc::new(Core {
            slot: Slot::default(),
            runner: Mutex::new(runner),
            failed: AtomicBool::new(false),
            scheduled: AtomicBool::new(false),
        });
        let worker = match self.pool {
            Some(_) => None,
            None => {
                let core = core.clone();
                let t = std::thread::Builder::new()
                    .name(format!("pathvel-{robot}"))
                    .spawn(move || robot_thread(core))
                    .map_err(|e| internal(format!("cannot start the robot's thread: {e}")))?;
                Some(t)
            }
        };
        let new = Arc::new(Robot {
            session_id,
            owner,
            session,
            gate: Mutex::new(gate),
            core,
            counters: Counters::default(),
            last_active: AtomicU64::new(self.now_ms()),
            worker: Mutex::new(worker),
            _token: token,
            _claim: claim,
            _session_token: session_token,
            claimed_at,
            installed_ms: self.now_ms(),
            key_session: key_session.clone(),
        });
        let mut map = lock(&self.robots);
        let existing = map.get(&robot).cloned();
        let recheck =
            self.may_install(job, existing.as_deref(), map.len() + self.retiring_others(&robot)).and_then(|()| {
                if existing.as_ref().and_then(|r| r.owner.clone()) == checked_owner {
                    Ok(())
                } else {
                    Err(WireError::new(ErrorKind::Busy, "the robot's session changed meanwhile: try again", None))
                }
            });
        if let Err(e) = recheck {
            drop(map);
            new.stop();
            return Err(e);
        }
        let old = map.insert(robot.clone(), new);
        drop(map);
        if let Some(old) = old {
            old.stop();
        }
        // The robot's released sessions still retiring end now: its new claim is declared, so
        // no standby reads the end of theirs as the owner's death.
        self.stop_retiring(|_, id| id == robot);
        // Announced to everyone on `{robot}/session` (never with the secret).
        let public = SessionMsg { secret: None, ..reply.clone() };
        if let Ok(json) = serde_json::to_vec(&public) {
            let put = self.z.put(format!("{}/{robot}/session", self.prefix), json.clone());
            let put = put.congestion_control(CongestionControl::Block);
            let _ = match &owner_tag {
                Some(o) => put.attachment(o.tag(&json)).wait(),
                None => put.wait(),
            };
        }
        Ok(reply)
    }

    /// The id of another service claiming `robot` (the earliest claim), if any.
    fn claimed_by(&self, robot: &str) -> Option<String> {
        let claims = lock(&self.claims);
        let ids = claims.get(robot)?;
        ids.iter().reduce(|a, b| if claim_wins((b.1, &b.0), (a.1, &a.0)) { b } else { a }).map(|(id, _)| id.clone())
    }

    /// A claim token of another service appeared (`alive`) or ended.
    fn on_claim(&self, key: &str, alive: bool) {
        let Some(rest) = key.strip_prefix(&self.prefix).and_then(|k| k.strip_prefix("/claim/")) else { return };
        let mut parts = rest.split('/');
        let (Some(robot), Some(id), Some(t), None) = (parts.next(), parts.next(), parts.next(), parts.next()) else {
            return;
        };
        let Ok(t) = t.parse::<u64>() else { return };
        if id == self.service_id || !valid_robot_id(robot) || !valid_service_id(id) {
            return;
        }
        let mut claims = lock(&self.claims);
        if alive {
            let total: usize = claims.values().map(BTreeSet::len).sum();
            if total >= MAX_CLAIMS {
                return;
            }
            claims.entry(robot.to_string()).or_default().insert((id.to_string(), t));
            drop(claims);
            // Taken by two services at about the same time: the claim order decides. A claim
            // heard long after this service took the robot never ends a running session.
            if let Some(rb) = self.robot(robot) {
                let fresh = self.now_ms().saturating_sub(rb.installed_ms) <= CLAIM_WINDOW_MS;
                if fresh && claim_wins((t, id), (rb.claimed_at, self.service_id.as_str())) {
                    lock(&self.contested).push(robot.to_string());
                }
            }
        } else if let Some(ids) = claims.get_mut(robot) {
            // One token per session: a replacement's new claim comes before or after the end
            // of its predecessor's.
            ids.remove(&(id.to_string(), t));
            if ids.is_empty() {
                claims.remove(robot);
                drop(claims);
                if self.opts.standby && lock(&self.shadows).get(robot).is_some_and(|s| !s.plans.is_empty()) {
                    lock(&self.takeovers).push(robot.to_string());
                    if let Some(t) = self.expiry.get() {
                        t.unpark();
                    }
                }
            }
        }
    }

    /// Updates (or starts, within `max_robots`) the standby's shadow of `robot`.
    fn shadow(&self, robot: &str, f: impl FnOnce(&mut Shadow)) {
        let mut shadows = lock(&self.shadows);
        if !shadows.contains_key(robot) && shadows.len() >= self.opts.max_robots {
            return;
        }
        f(shadows.entry(robot.to_string()).or_default());
    }

    /// A session announcement of another service (standby): what a takeover continues. An
    /// owned session's announcement counts only with a tag that verifies under the secret the
    /// cluster key derives from its `key_session`; an untagged one never replaces a verified
    /// owned one (no one else can make a standby continue a session of their making).
    fn on_session(&self, robot: &str, bytes: &[u8], tag: Option<&[u8]>) {
        if bytes.len() > MAX_PAYLOAD || self.robot(robot).is_some() {
            return;
        }
        let Ok(msg) = serde_json::from_slice::<SessionMsg>(bytes) else { return };
        let Some(sha) = msg.task_sha256.clone().filter(|h| h.len() == 64) else { return };
        if msg.robot != robot || msg.session.is_empty() || msg.session.len() > 64 {
            return;
        }
        let announced =
            Announced { session: msg.session.clone(), key_session: msg.key_session.clone(), task_sha256: sha };
        let verified = match (tag, &self.opts.cluster_key, &msg.key_session) {
            (None, _, _) => false,
            (Some(_), Some(key), Some(ks)) if key.derive(robot, ks).verify(bytes, tag) => true,
            // Owned, and not derivable here: no takeover (it could not tag its commands).
            (Some(_), _, _) => {
                self.shadow(robot, |sh| sh.announced = None);
                return;
            }
        };
        let now = self.now_ms();
        self.shadow(robot, |sh| {
            if sh.released.contains(&announced.session) {
                // A replay of a session its owner released.
                return;
            }
            let owned_before = sh.announced.as_ref().is_some_and(|a| a.key_session.is_some());
            if verified || !owned_before {
                sh.announced = Some(Announced {
                    key_session: if verified { announced.key_session.clone() } else { None },
                    ..announced
                });
            }
            sh.touched_ms = now;
        });
    }

    /// Standby: takes over each robot whose owner is gone and whose robot side is active — the
    /// session planned from the announced task (its hash), with the owner's session id (and,
    /// for an owned session, the secret the cluster key derives), so the robot side's next
    /// state gets a command.
    fn take_over(&self) {
        let robots: Vec<String> = std::mem::take(&mut *lock(&self.takeovers));
        let now = self.now_ms();
        for robot in robots {
            if self.claimed_by(&robot).is_some() || self.robot(&robot).is_some() {
                continue;
            }
            let taken = {
                let mut shadows = lock(&self.shadows);
                let Some(sh) = shadows.get_mut(&robot) else { continue };
                let active = now.saturating_sub(sh.last_state_ms) <= TAKEOVER_ACTIVE_MS && sh.last_state_ms > 0;
                let plan = sh.announced.clone().filter(|_| active).and_then(|a| {
                    let at = sh.plans.iter().position(|(h, _)| *h == a.task_sha256)?;
                    Some((a, sh.plans.remove(at).1))
                });
                sh.taking_over = plan.is_some();
                plan
            };
            if let Some((announced, session)) = taken {
                let job = Job {
                    robot: robot.clone(),
                    text: Vec::new(),
                    tag: None,
                    query: None,
                    local: true,
                    takeover: Some(announced),
                };
                if let Err(e) = self.install(&job, session) {
                    self.count(e.kind);
                }
            }
            lock(&self.shadows).remove(&robot);
        }
    }

    /// Standby: forgets shadows nothing touched for a session timeout (60 s when sessions
    /// never expire).
    fn forget_shadows(&self) {
        let limit = match self.opts.session_timeout.as_millis() as u64 {
            0 => 60_000,
            l => l,
        };
        let now = self.now_ms();
        lock(&self.shadows)
            .retain(|_, sh| sh.taking_over || now.saturating_sub(sh.touched_ms.max(sh.last_state_ms)) <= limit);
    }

    /// Hands over every contested robot: its session ends here, with a `claimed` error naming
    /// the service that keeps it.
    fn resolve_claims(&self) {
        let contested: Vec<String> = std::mem::take(&mut *lock(&self.contested));
        for robot in contested {
            let Some(rb) = self.robot(&robot) else { continue };
            let winner = {
                let claims = lock(&self.claims);
                claims.get(&robot).and_then(|ids| {
                    ids.iter()
                        .find(|(id, t)| claim_wins((*t, id.as_str()), (rb.claimed_at, self.service_id.as_str())))
                        .map(|(id, _)| id.clone())
                })
            };
            let Some(other) = winner else { continue };
            let removed = {
                let mut map = lock(&self.robots);
                match map.get(&robot) {
                    Some(r) if Arc::ptr_eq(r, &rb) => map.remove(&robot),
                    _ => None,
                }
            };
            let Some(rb) = removed else { continue };
            rb.stop();
            let e = WireError::new(
                ErrorKind::Claimed,
                format!(
                    "robot \"{robot}\" was taken by two services at once; service {other} keeps it, this one ({}) ended its session {}",
                    self.service_id, rb.session_id
                ),
                None,
            );
            self.send_error(&robot, rb.owner.as_ref(), &e);
        }
    }

    /// Closes the sessions idle for longer than the timeout.
    fn expire(&self) {
        let limit = self.opts.session_timeout.as_millis() as u64;
        if limit == 0 {
            return;
        }
        let now = self.now_ms();
        let idle: Vec<Arc<Robot>> = {
            let mut map = lock(&self.robots);
            let ids: Vec<String> = map
                .iter()
                .filter(|(_, r)| now.saturating_sub(r.last_active.load(Ordering::Relaxed)) > limit)
                .map(|(id, _)| id.clone())
                .collect();
            ids.iter().filter_map(|id| map.remove(id)).collect()
        };
        self.expired.fetch_add(idle.len() as u64, Ordering::Relaxed);
        for r in idle {
            r.stop();
        }
    }

    /// A release query for `robot`: ends its session when the payload names it and, for an owned
    /// session, carries the secret's tag (checked first: a third party learns nothing else). The
    /// robot id is free at once; the session's liveliness tokens end a moment later, after the
    /// `released` announcement. `None`: not this service's robot and another service's (stay
    /// silent, as for its states).
    fn on_release(&self, robot: &str, bytes: &[u8], tag: Option<&[u8]>) -> Option<Result<Released, WireError>> {
        if bytes.len() > MAX_PAYLOAD {
            let d = format!("release of {} bytes, at most {MAX_PAYLOAD}", bytes.len());
            return Some(Err(WireError::new(ErrorKind::Oversized, d, None)));
        }
        let Some(rb) = self.robot(robot) else {
            if self.claimed_by(robot).is_some() {
                // Another service's robot: its owner answers.
                return None;
            }
            let d = format!("no session for \"{robot}\" to release (it ended, expired or was never made)");
            return Some(Err(WireError::new(ErrorKind::UnknownRobot, d, None)));
        };
        if let Some(owner) = &rb.owner {
            if !owner.verify(bytes, tag) {
                rb.counters.unauthorized.fetch_add(1, Ordering::Relaxed);
                let d = "the robot's session is owned: releasing it needs its secret's tag (attachment)";
                return Some(Err(WireError::new(ErrorKind::Unauthorized, d, None)));
            }
        }
        let msg = match serde_json::from_slice::<ReleaseMsg>(bytes) {
            Ok(m) => m,
            Err(e) => {
                let d = format!("a release is {{\"session\": \"…\"}}: {e}");
                return Some(Err(WireError::new(ErrorKind::Malformed, d, None)));
            }
        };
        let stale = || {
            let d = format!(
                "release of session {:?}; the robot's session is {}",
                msg.session.chars().take(32).collect::<String>(),
                rb.session_id
            );
            WireError::new(ErrorKind::StaleSession, d, None)
        };
        if msg.session != rb.session_id {
            return Some(Err(stale()));
        }
        let removed = {
            let mut map = lock(&self.robots);
            match map.get(robot) {
                Some(r) if Arc::ptr_eq(r, &rb) => map.remove(robot),
                _ => None,
            }
        };
        let Some(rb) = removed else {
            // Ended or replaced meanwhile.
            return Some(Err(match self.robot(robot) {
                Some(now) => WireError::new(
                    ErrorKind::StaleSession,
                    format!("release of session {}; the robot's session is now {}", rb.session_id, now.session_id),
                    None,
                ),
                None => WireError::new(
                    ErrorKind::UnknownRobot,
                    format!("no session for \"{robot}\" to release (it just ended)"),
                    None,
                ),
            }));
        };
        rb.halt();
        self.released.fetch_add(1, Ordering::Relaxed);
        let out = ReleasedMsg { robot: robot.to_string(), session: rb.session_id.clone() };
        let json = serde_json::to_vec(&out).unwrap_or_default();
        let tag = rb.owner.as_ref().map(|o| o.tag(&json));
        let put = self.z.put(format!("{}/{robot}/released", self.prefix), json.clone());
        let put = put.congestion_control(CongestionControl::Block);
        let _ = match &tag {
            Some(t) => put.attachment(t.clone()).wait(),
            None => put.wait(),
        };
        lock(&self.retiring).push((self.now_ms() + RETIRE_MS, robot.to_string(), rb));
        Some(Ok(Released { json, tag }))
    }

    /// Released sessions of robots other than `robot` still retiring (they count against
    /// `max_robots`; a robot's own are superseded by its next session).
    fn retiring_others(&self, robot: &str) -> usize {
        lock(&self.retiring).iter().filter(|(_, id, _)| id != robot).count()
    }

    /// Ends the liveliness of released sessions whose announcement has had its head start.
    fn retire(&self) {
        let now = self.now_ms();
        self.stop_retiring(|t, _| t <= now);
    }

    /// Stops (ends the tokens of) the retiring sessions `which(end time, robot id)` selects.
    fn stop_retiring(&self, which: impl Fn(u64, &str) -> bool) {
        let due: Vec<Arc<Robot>> = {
            let mut retiring = lock(&self.retiring);
            let (due, keep): (Vec<_>, Vec<_>) = retiring.drain(..).partition(|(t, id, _)| which(*t, id));
            *retiring = keep;
            due.into_iter().map(|(_, _, r)| r).collect()
        };
        for r in due {
            r.stop();
        }
    }

    /// Standby: another service's session was released by its owner — not to be taken over when
    /// its claim ends. For an owned session the announcement counts only with the tag the cluster
    /// key gives (no one else can make a standby drop its readiness).
    fn on_released(&self, robot: &str, bytes: &[u8], tag: Option<&[u8]>) {
        if bytes.len() > MAX_PAYLOAD || self.robot(robot).is_some() {
            return;
        }
        let Ok(msg) = serde_json::from_slice::<ReleasedMsg>(bytes) else { return };
        if msg.robot != robot {
            return;
        }
        let mut shadows = lock(&self.shadows);
        let Some(sh) = shadows.get_mut(robot) else { return };
        let Some(a) = sh.announced.as_ref().filter(|a| a.session == msg.session) else { return };
        let genuine = match (&a.key_session, &self.opts.cluster_key) {
            (None, _) => true,
            (Some(ks), Some(key)) => key.derive(robot, ks).verify(bytes, tag),
            (Some(_), None) => false,
        };
        if genuine {
            sh.announced = None;
            if sh.released.len() >= RELEASED_KEPT {
                sh.released.remove(0);
            }
            sh.released.push(msg.session);
        }
    }

    fn status(&self) -> ServiceStatusMsg {
        let (sessions, owned) = {
            let map = lock(&self.robots);
            (map.len(), map.values().filter(|r| r.owner.is_some()).count())
        };
        let (threads, rss_bytes) = process_usage();
        ServiceStatusMsg {
            sessions,
            owned,
            max_robots: self.opts.max_robots,
            session_timeout_s: self.opts.session_timeout.as_secs_f64(),
            expired: self.expired.load(Ordering::Relaxed),
            released: self.released.load(Ordering::Relaxed),
            planners: self.opts.planners,
            plans_pending: self.pending.load(Ordering::Relaxed),
            plan_queue: self.opts.plan_queue,
            require_owner: self.opts.require_owner,
            service_id: self.service_id.clone(),
            errors: lock(&self.errors).iter().map(|(k, v)| ((*k).to_string(), *v)).collect(),
            threads,
            rss_bytes,
        }
    }
}

/// Threads and resident bytes of this process (Linux; zeros elsewhere).
pub fn process_usage() -> (u64, u64) {
    let text = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next()?.parse::<u64>().ok())
            .unwrap_or(0)
    };
    (field("Threads:"), field("VmRSS:") * 1024)
}

fn planner(shared: Arc<Shared>, jobs: Arc<Mutex<Receiver<Job>>>) {
    while !shared.closing.load(Ordering::Relaxed) {
        let job = match lock(&jobs).recv_timeout(Duration::from_millis(100)) {
            Ok(j) => j,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => return,
        };
        shared.pending.fetch_sub(1, Ordering::Relaxed);
        shared.plan(job);
    }
}

impl Service {
    /// Starts the service on `z` under `prefix` with the default [`ServiceOptions`].
    ///
    /// # Errors
    /// Zenoh's declaration errors, as text.
    pub fn start(z: zenoh::Session, prefix: &str) -> Result<Self, String> {
        Self::start_with(z, prefix, ServiceOptions::default())
    }

    /// Starts the service on `z` under `prefix`.
    ///
    /// # Errors
    /// Invalid options, Zenoh's declaration errors and thread start failures, as text.
    pub fn start_with(z: zenoh::Session, prefix: &str, opts: ServiceOptions) -> Result<Self, String> {
        opts.validate()?;
        let prefix = prefix.trim_end_matches('/').to_string();
        let (pool_tx, pool_rx) = if opts.controller_threads > 0 {
            let (tx, rx) = channel::<Arc<Core>>();
            (Some(tx), Some(Arc::new(Mutex::new(rx))))
        } else {
            (None, None)
        };
        let shared = Arc::new(Shared {
            z: z.clone(),
            prefix: prefix.clone(),
            robots: Mutex::new(HashMap::new()),
            epoch: Instant::now(),
            expired: AtomicU64::new(0),
            released: AtomicU64::new(0),
            retiring: Mutex::new(Vec::new()),
            pending: AtomicUsize::new(0),
            errors: Mutex::new(BTreeMap::new()),
            closing: AtomicBool::new(false),
            pool: pool_tx,
            service_id: z.zid().to_string(),
            claims: Mutex::new(HashMap::new()),
            contested: Mutex::new(Vec::new()),
            shadows: Mutex::new(HashMap::new()),
            takeovers: Mutex::new(Vec::new()),
            expiry: std::sync::OnceLock::new(),
            opts,
        });
        let (tx, rx) = sync_channel::<Job>(shared.opts.plan_queue);
        let rx = Arc::new(Mutex::new(rx));
        let mut threads = Vec::new();
        if let Some(rx) = pool_rx {
            for i in 0..shared.opts.controller_threads {
                let (sh, rx) = (shared.clone(), rx.clone());
                let again = sh.pool.clone().ok_or("the controller pool has no queue")?;
                let t = std::thread::Builder::new()
                    .name(format!("pathvel-ctrl-{i}"))
                    .spawn(move || pool_thread(sh, rx, again))
                    .map_err(|e| format!("cannot start a controller thread: {e}"))?;
                threads.push(t);
            }
        }
        for i in 0..shared.opts.planners {
            let (sh, rx) = (shared.clone(), rx.clone());
            let t = std::thread::Builder::new()
                .name(format!("pathvel-planner-{i}"))
                .spawn(move || planner(sh, rx))
                .map_err(|e| format!("cannot start a planning thread: {e}"))?;
            threads.push(t);
        }
        {
            let sh = shared.clone();
            let every = (sh.opts.session_timeout / 4).clamp(Duration::from_millis(20), Duration::from_secs(1));
            let t = std::thread::Builder::new()
                .name("pathvel-expiry".into())
                .spawn(move || {
                    let _ = sh.expiry.set(std::thread::current());
                    while !sh.closing.load(Ordering::Relaxed) {
                        std::thread::park_timeout(every);
                        sh.take_over();
                        sh.resolve_claims();
                        sh.forget_shadows();
                        sh.expire();
                        sh.retire();
                    }
                })
                .map_err(|e| format!("cannot start the expiry thread: {e}"))?;
            threads.push(t);
        }
        // Per-robot topics `{prefix}/*/{suffix}`: the robot id, the payload and its tag.
        let robot_topic = |suffix: &'static str, on: fn(&Shared, &str, &[u8], Option<&[u8]>)| {
            let sh = shared.clone();
            z.declare_subscriber(format!("{prefix}/*/{suffix}"))
                .callback(move |sample| {
                    let Some(robot) = robot_of(sample.key_expr().as_str(), &sh.prefix, suffix) else { return };
                    let bytes = sample.payload().to_bytes();
                    let tag = sample.attachment().map(|a| a.to_bytes());
                    on(&sh, robot, &bytes, tag.as_deref());
                })
                .wait()
                .map_err(|e| format!("zenoh subscriber: {e}"))
        };
        let mut subscribers = vec![robot_topic("state", Shared::on_state)?];
        if shared.opts.standby {
            // Only a standby follows other services' session announcements and releases.
            subscribers.push(robot_topic("session", Shared::on_session)?);
            subscribers.push(robot_topic("released", Shared::on_released)?);
        }
        let claims = {
            let sh = shared.clone();
            z.liveliness()
                .declare_subscriber(format!("{prefix}/claim/*/*/*"))
                .history(true)
                .callback(move |sample| {
                    sh.on_claim(sample.key_expr().as_str(), sample.kind() == zenoh::sample::SampleKind::Put);
                })
                .wait()
                .map_err(|e| format!("zenoh liveliness subscriber: {e}"))?
        };
        let tasks = {
            let (sh, jobs) = (shared.clone(), tx.clone());
            z.declare_subscriber(format!("{prefix}/*/task"))
                .callback(move |sample| {
                    let Some(robot) = robot_of(sample.key_expr().as_str(), &sh.prefix, "task") else { return };
                    let job = Job {
                        robot: robot.to_string(),
                        text: sample.payload().to_bytes().into_owned(),
                        tag: sample.attachment().map(|a| a.to_bytes().into_owned()),
                        query: None,
                        local: false,
                        takeover: None,
                    };
                    sh.on_task(job, &jobs);
                })
                .wait()
                .map_err(|e| format!("zenoh subscriber: {e}"))?
        };
        let task_queries = {
            let (sh, jobs) = (shared.clone(), tx.clone());
            z.declare_queryable(format!("{prefix}/*/task"))
                .callback(move |query| {
                    let Some(robot) = robot_of(query.key_expr().as_str(), &sh.prefix, "task").map(str::to_string)
                    else {
                        return;
                    };
                    let job = Job {
                        robot,
                        text: query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default(),
                        tag: query.attachment().map(|a| a.to_bytes().into_owned()),
                        query: Some(query),
                        local: false,
                        takeover: None,
                    };
                    sh.on_task(job, &jobs);
                })
                .wait()
                .map_err(|e| format!("zenoh queryable: {e}"))?
        };
        let releases = {
            let sh = shared.clone();
            z.declare_queryable(format!("{prefix}/*/release"))
                .callback(move |query| {
                    let Some(robot) = robot_of(query.key_expr().as_str(), &sh.prefix, "release") else { return };
                    let bytes = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
                    let tag = query.attachment().map(|a| a.to_bytes().into_owned());
                    match sh.on_release(robot, &bytes, tag.as_deref()) {
                        None => {}
                        Some(Ok(r)) => {
                            let reply = query.reply(format!("{}/{robot}/release", sh.prefix), r.json);
                            let _ = match r.tag {
                                Some(t) => reply.attachment(t).wait(),
                                None => reply.wait(),
                            };
                        }
                        Some(Err(e)) => sh.reply_error(&query, &e),
                    }
                })
                .wait()
                .map_err(|e| format!("zenoh queryable: {e}"))?
        };
        let status = {
            let sh = shared.clone();
            z.declare_queryable(format!("{prefix}/*/status"))
                .callback(move |query| {
                    // One reply per robot whose status key the query's key expression matches
                    // (`pathvel/r1/status`, or a wildcard such as `pathvel/*/status`).
                    let asked = query.key_expr().clone();
                    let robots: Vec<(String, Arc<Robot>)> =
                        lock(&sh.robots).iter().map(|(id, r)| (id.clone(), r.clone())).collect();
                    for (robot, rb) in robots {
                        let key = format!("{}/{robot}/status", sh.prefix);
                        let Ok(ke) = zenoh::key_expr::KeyExpr::try_from(key.clone()) else { continue };
                        if !asked.intersects(&ke) {
                            continue;
                        }
                        let mut st = lock(&rb.session).status();
                        st.states = rb.counters.states.load(Ordering::Relaxed);
                        st.errors = rb.counters.errors.load(Ordering::Relaxed);
                        st.unauthorized = rb.counters.unauthorized.load(Ordering::Relaxed);
                        st.session = rb.session_id.clone();
                        st.owned = rb.owner.is_some();
                        if let Ok(json) = serde_json::to_string(&st) {
                            let _ = query.reply(key, json).wait();
                        }
                    }
                })
                .wait()
                .map_err(|e| format!("zenoh queryable: {e}"))?
        };
        let service_status = {
            let sh = shared.clone();
            z.declare_queryable(format!("{prefix}/service"))
                .callback(move |query| {
                    if let Ok(json) = serde_json::to_string(&sh.status()) {
                        let _ = query.reply(format!("{}/service", sh.prefix), json).wait();
                    }
                })
                .wait()
                .map_err(|e| format!("zenoh queryable: {e}"))?
        };
        Ok(Self {
            shared,
            jobs: Some(tx),
            threads,
            _subscribers: subscribers.into_iter().chain([tasks, claims]).collect(),
            _queryables: vec![task_queries, releases, status, service_status],
        })
    }

    /// Adds a session for a task read from a file (the `--task FILE[=ROBOT]` of `serve`); it is
    /// not owned (the operator's own).
    ///
    /// # Errors
    /// A message for an invalid task or a robot id the wire cannot carry.
    pub fn add(&self, robot: &str, task: crate::task::Task) -> Result<(), String> {
        if !valid_robot_id(robot) {
            return Err(format!("robot id \"{robot}\": 1 to {MAX_ROBOT_ID} ASCII letters, digits, `_`, `-` or `.`"));
        }
        let s = RobotSession::new(robot, task)?;
        let job = Job { robot: robot.into(), text: Vec::new(), tag: None, query: None, local: true, takeover: None };
        self.shared.install(&job, s).map(|_| ()).map_err(|e| e.to_string())
    }

    /// The id of another service on the prefix that claims `robot` (the smallest, should two),
    /// as far as this service has heard (liveliness); `None` when no other service does.
    pub fn owner_of(&self, robot: &str) -> Option<String> {
        self.shared.claimed_by(robot)
    }

    /// Robot ids with a session.
    pub fn robots(&self) -> Vec<String> {
        let mut v: Vec<String> = lock(&self.shared.robots).keys().cloned().collect();
        v.sort();
        v
    }

    /// The service's status (what `{prefix}/service` answers).
    pub fn status(&self) -> ServiceStatusMsg {
        self.shared.status()
    }

    /// Stops every robot's session and closes the Zenoh session (its listeners and links).
    pub fn close(self) {
        let z = self.shared.z.clone();
        drop(self);
        let _ = z.close().wait();
    }
}

impl Drop for Service {
    fn drop(&mut self) {
        self.shared.closing.store(true, Ordering::Relaxed);
        self._subscribers.clear();
        self._queryables.clear();
        self.jobs = None;
        for t in self.threads.drain(..) {
            t.thread().unpark();
            let _ = t.join();
        }
        let robots: Vec<Arc<Robot>> = lock(&self.shared.robots).drain().map(|(_, r)| r).collect();
        for r in robots {
            r.stop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two services judging the same two claims agree on the keeper: within the window the
    /// smaller id, beyond it the earlier claim — whichever side judges; and a claim never beats
    /// itself.
    #[test]
    fn claim_order_is_the_same_from_both_sides() {
        let cases = [
            ((1_000, "b"), (1_500, "a")), // within the window: "a"
            ((1_000, "a"), (1_999, "b")), // within: "a"
            ((1_000, "b"), (2_000, "a")), // beyond: the earlier, "b"
            ((5_000, "a"), (1, "0")),     // beyond: the forged earliest, "0"
            ((7, "c"), (7, "c")),
        ];
        for (x, y) in cases {
            let (xy, yx) = (claim_wins(x, y), claim_wins(y, x));
            if x == y {
                assert!(!xy && !yx, "{x:?} does not beat itself");
            } else {
                assert!(xy != yx, "exactly one keeps the robot: {x:?} vs {y:?}");
            }
        }
        assert!(claim_wins((1_500, "a"), (1_000, "b")) && claim_wins((1_000, "b"), (2_000, "a")));
        assert!(valid_service_id("0") && valid_service_id("9f3a") && !valid_service_id("") && !valid_service_id("G1"));
        assert!(!valid_service_id(&"a".repeat(33)) && !valid_service_id("a/b"));
    }

    /// A user's `--zenoh-config` keeps what it sets; the embedded defaults fill the rest, and
    /// `listen` comes from the file unless given.
    #[test]
    fn embedded_defaults_merge_under_a_users_file() {
        let file = std::env::temp_dir().join(format!("pathvel-zenoh-{}.json5", std::process::id()));
        std::fs::write(
            &file,
            "// a router deployment\n{ mode: 'client', scouting: { gossip: { enabled: true } }, listen: { endpoints: ['tcp/127.0.0.1:7999'] } }",
        )
        .unwrap();
        let e = Endpoints { config_file: Some(file.clone()), listen: Vec::new(), ..Endpoints::default() };
        let c = zenoh_config(&e).unwrap();
        let get = |k: &str| c.get_json(k).unwrap();
        assert_eq!(get("mode"), "\"client\"");
        assert_eq!(get("scouting/gossip/enabled"), "true");
        assert_eq!(get("scouting/multicast/enabled"), "false");
        let retry: serde_json::Value = serde_json::from_str(&get("connect/retry")).unwrap();
        assert_eq!(retry["period_init_ms"], 50, "{retry}");
        assert!(get("listen/endpoints").contains("7999"), "{}", get("listen/endpoints"));
        let _ = std::fs::remove_file(&file);
    }
}
