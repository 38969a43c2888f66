//! The Zenoh edge of `pathvel serve`: subscribers decode states and tasks, each robot's
//! synchronous controller runs on its own thread fed by a keep-latest slot (a newer state
//! replaces an unprocessed older one), commands, errors and status go back over Zenoh. Robots
//! are isolated: one robot's bad input or slow solve never reaches another's thread.
//!
//! Zenoh's synchronous API (`Wait`) is used from plain threads; Zenoh runs its own
//! multi-thread runtime underneath.

use super::session::RobotSession;
use super::wire::{parse_state, ErrorKind, StateMsg, WireError, MAX_PAYLOAD};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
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
}

impl Default for Endpoints {
    fn default() -> Self {
        Self { listen: vec!["tcp/127.0.0.1:7447".into()], connect: Vec::new(), config_file: None }
    }
}

impl Endpoints {
    /// Listening on one endpoint (the service's side).
    pub fn listen_on(endpoint: &str) -> Self {
        Self { listen: vec![endpoint.into()], connect: Vec::new(), config_file: None }
    }

    /// Connecting to one endpoint (a client's side).
    pub fn connect_to(endpoint: &str) -> Self {
        Self { listen: Vec::new(), connect: vec![endpoint.into()], config_file: None }
    }
}

/// The embedded default: peer mode, multicast scouting off, the given endpoints.
///
/// # Errors
/// A message for an unreadable file or a rejected setting.
pub fn zenoh_config(e: &Endpoints) -> Result<zenoh::Config, String> {
    let mut c = match &e.config_file {
        Some(f) => zenoh::Config::from_file(f).map_err(|err| format!("{}: {err}", f.display()))?,
        None => zenoh::Config::default(),
    };
    let set = |c: &mut zenoh::Config, k: &str, v: String| {
        c.insert_json5(k, &v).map_err(|err| format!("zenoh config {k}: {err}"))
    };
    if e.config_file.is_none() {
        set(&mut c, "mode", "\"peer\"".into())?;
        set(&mut c, "scouting/multicast/enabled", "false".into())?;
        // A star (the service, its clients): no gossip, so a client that comes or goes does
        // not make every other client connect to it and re-route (a 43 ms stall measured).
        set(&mut c, "scouting/gossip/enabled", "false".into())?;
        // A client whose service restarts reconnects within ~0.1 s, not Zenoh's 1–4 s.
        set(
            &mut c,
            "connect/retry",
            r#"{"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 1.5}"#.into(),
        )?;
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

/// The keep-latest hand-over between the Zenoh edge and a robot's thread.
#[derive(Default)]
struct Slot {
    state: Mutex<(Option<StateMsg>, bool)>,
    ready: Condvar,
}

struct Robot {
    session: Arc<Mutex<RobotSession>>,
    slot: Arc<Slot>,
    worker: Option<JoinHandle<()>>,
    _token: zenoh::liveliness::LivelinessToken,
}

impl Robot {
    fn stop(&mut self) {
        self.slot.state.lock().expect("slot").1 = true;
        self.slot.ready.notify_all();
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

type Robots = Arc<Mutex<HashMap<String, Robot>>>;

/// The running service. Dropping it stops every robot's thread.
pub struct Service {
    z: zenoh::Session,
    prefix: String,
    robots: Robots,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _queryable: zenoh::query::Queryable<()>,
}

fn robot_of<'a>(key: &'a str, prefix: &str, suffix: &str) -> Option<&'a str> {
    let id = key.strip_prefix(prefix)?.strip_prefix('/')?.strip_suffix(suffix)?.strip_suffix('/')?;
    (!id.is_empty() && !id.contains('/')).then_some(id)
}

fn send_error(z: &zenoh::Session, prefix: &str, robot: &str, e: &WireError) {
    if let Ok(json) = serde_json::to_string(&e.to_msg()) {
        let _ = z.put(format!("{prefix}/{robot}/error"), json).wait();
    }
}

fn worker(z: zenoh::Session, prefix: String, robot: String, session: Arc<Mutex<RobotSession>>, slot: Arc<Slot>) {
    // Declared publishers (the key is resolved once), express: a command is never held back
    // to be batched with others.
    let declare = |suffix: &str| z.declare_publisher(format!("{prefix}/{robot}/{suffix}")).express(true).wait();
    let (Ok(commands), Ok(errors)) = (declare("command"), declare("error")) else {
        eprintln!("pathvel serve: robot {robot}: cannot declare its publishers; its session will not answer");
        return;
    };
    let mut buf = Vec::with_capacity(1024);
    loop {
        let state = {
            let mut g = slot.state.lock().expect("slot");
            while g.0.is_none() && !g.1 {
                g = slot.ready.wait(g).expect("slot");
            }
            if g.1 {
                return;
            }
            g.0.take().expect("state")
        };
        let (cmd, err) = session.lock().expect("session").handle(&state);
        if let Some(e) = err {
            buf.clear();
            if serde_json::to_writer(&mut buf, &e.to_msg()).is_ok() {
                let _ = errors.put(buf.as_slice()).wait();
            }
        }
        if let Some(c) = cmd {
            buf.clear();
            if serde_json::to_writer(&mut buf, &c).is_ok() {
                let _ = commands.put(buf.as_slice()).wait();
            }
        }
    }
}

/// Installs (or replaces) a robot's session.
fn install(z: &zenoh::Session, prefix: &str, robots: &Robots, session: RobotSession) -> Result<(), String> {
    let robot = session.robot.clone();
    let token = z
        .liveliness()
        .declare_token(format!("{prefix}/alive/{robot}"))
        .wait()
        .map_err(|e| format!("zenoh liveliness: {e}"))?;
    let session = Arc::new(Mutex::new(session));
    let slot = Arc::new(Slot::default());
    let w = {
        let (z, prefix, robot, session, slot) =
            (z.clone(), prefix.to_string(), robot.clone(), session.clone(), slot.clone());
        std::thread::Builder::new()
            .name(format!("pathvel-{robot}"))
            .spawn(move || worker(z, prefix, robot, session, slot))
            .map_err(|e| e.to_string())?
    };
    let new = Robot { session, slot, worker: Some(w), _token: token };
    let old = robots.lock().expect("robots").insert(robot, new);
    if let Some(mut old) = old {
        old.stop();
    }
    Ok(())
}

impl Service {
    /// Starts the service on `z` under `prefix`; tasks put over Zenoh resolve their relative
    /// paths against `task_base`.
    ///
    /// # Errors
    /// Zenoh's declaration errors, as text.
    pub fn start(z: zenoh::Session, prefix: &str, task_base: &Path) -> Result<Self, String> {
        let robots: Robots = Arc::new(Mutex::new(HashMap::new()));
        let prefix = prefix.trim_end_matches('/').to_string();
        let states = {
            let (zc, p, r) = (z.clone(), prefix.clone(), robots.clone());
            z.declare_subscriber(format!("{prefix}/*/state"))
                .callback(move |sample| {
                    let key = sample.key_expr().as_str();
                    let Some(robot) = robot_of(key, &p, "state") else { return };
                    let bytes = sample.payload().to_bytes();
                    let parsed = parse_state(&bytes);
                    let map = r.lock().expect("robots");
                    let Some(rb) = map.get(robot) else {
                        let seq = parsed.as_ref().ok().map(|s| s.seq).or(parsed.as_ref().err().and_then(|e| e.seq));
                        let e = WireError::new(
                            ErrorKind::UnknownRobot,
                            format!("no session for \"{robot}\": put a task on {p}/{robot}/task"),
                            seq,
                        );
                        drop(map);
                        send_error(&zc, &p, robot, &e);
                        return;
                    };
                    match parsed {
                        Ok(state) => {
                            let mut g = rb.slot.state.lock().expect("slot");
                            g.0 = Some(state);
                            rb.slot.ready.notify_one();
                        }
                        Err(e) => {
                            {
                                let mut s = rb.session.lock().expect("session");
                                s.states += 1;
                                s.errors += 1;
                            }
                            drop(map);
                            send_error(&zc, &p, robot, &e);
                        }
                    }
                })
                .wait()
                .map_err(|e| format!("zenoh subscriber: {e}"))?
        };
        let tasks = {
            let (zc, p, r, base) = (z.clone(), prefix.clone(), robots.clone(), task_base.to_path_buf());
            z.declare_subscriber(format!("{prefix}/*/task"))
                .callback(move |sample| {
                    let key = sample.key_expr().as_str();
                    let Some(robot) = robot_of(key, &p, "task").map(str::to_string) else { return };
                    let bytes = sample.payload().to_bytes().into_owned();
                    let (zc, p, r, base) = (zc.clone(), p.clone(), r.clone(), base.clone());
                    // Planning takes milliseconds to seconds: off Zenoh's callback thread.
                    std::thread::spawn(move || {
                        let result = if bytes.len() > MAX_PAYLOAD {
                            Err(WireError::new(
                                ErrorKind::Oversized,
                                format!("task of {} bytes, at most {MAX_PAYLOAD}", bytes.len()),
                                None,
                            ))
                        } else {
                            match std::str::from_utf8(&bytes) {
                                Ok(text) => RobotSession::from_toml(&robot, text, &base),
                                Err(e) => Err(WireError::new(ErrorKind::InvalidTask, format!("not UTF-8: {e}"), None)),
                            }
                        };
                        match result.and_then(|s| {
                            install(&zc, &p, &r, s).map_err(|e| WireError::new(ErrorKind::InvalidTask, e, None))
                        }) {
                            Ok(()) => {}
                            Err(e) => send_error(&zc, &p, &robot, &e),
                        }
                    });
                })
                .wait()
                .map_err(|e| format!("zenoh subscriber: {e}"))?
        };
        let queryable = {
            let (p, r) = (prefix.clone(), robots.clone());
            z.declare_queryable(format!("{prefix}/*/status"))
                .callback(move |query| {
                    // One reply per robot whose status key the query's key expression matches
                    // (`pathvel/r1/status`, or a wildcard such as `pathvel/*/status`).
                    let asked = query.key_expr().clone();
                    let replies: Vec<(String, String)> = r
                        .lock()
                        .expect("robots")
                        .iter()
                        .filter_map(|(robot, rb)| {
                            let key = format!("{p}/{robot}/status");
                            let ke = zenoh::key_expr::KeyExpr::try_from(key.clone()).ok()?;
                            if !asked.intersects(&ke) {
                                return None;
                            }
                            let status = rb.session.lock().expect("session").status();
                            serde_json::to_string(&status).ok().map(|json| (key, json))
                        })
                        .collect();
                    for (key, json) in replies {
                        let _ = query.reply(key, json).wait();
                    }
                })
                .wait()
                .map_err(|e| format!("zenoh queryable: {e}"))?
        };
        Ok(Self { z, prefix, robots, _subscribers: vec![states, tasks], _queryable: queryable })
    }

    /// Adds a session for a task read from a file (the `--task FILE[=ROBOT]` of `serve`).
    ///
    /// # Errors
    /// A message for an invalid task.
    pub fn add(&self, robot: &str, task: crate::task::Task) -> Result<(), String> {
        let s = RobotSession::new(robot, task)?;
        install(&self.z, &self.prefix, &self.robots, s)
    }

    /// Robot ids with a session.
    pub fn robots(&self) -> Vec<String> {
        let mut v: Vec<String> = self.robots.lock().expect("robots").keys().cloned().collect();
        v.sort();
        v
    }
}

impl Service {
    /// Stops every robot's session and closes the Zenoh session (its listeners and links).
    pub fn close(self) {
        let z = self.z.clone();
        drop(self);
        let _ = z.close().wait();
    }
}

impl Drop for Service {
    fn drop(&mut self) {
        let mut map = self.robots.lock().expect("robots");
        for (_, r) in map.iter_mut() {
            r.stop();
        }
        map.clear();
    }
}
