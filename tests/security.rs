//! Security and resource bounds of the service, over Zenoh: an intruder without the session
//! secret cannot change an owned robot's run (task replacements, spoofed states, forged
//! commands and errors); hostile messages are each answered by exactly one error and counted,
//! while a neighbouring robot's run equals the in-process run; remote tasks cannot reach host
//! files; robot ids beyond the cap are refused with bounded threads, and idle sessions expire.

mod common;
#[path = "common/pki.rs"]
mod pki;

use pathvel::commands::client::{free_port, remote_task_text, sim_client_command, SimClientOptions};
use pathvel::model::read_capped;
use pathvel::setup::Scenario;
use pathvel::task::{ControllerKind, Task};
use pathvel::transport::service::{open, process_usage, Endpoints, Service, ServiceOptions};
use pathvel::transport::wire::{CommandMsg, ErrorMsg, ServiceStatusMsg, StateMsg, StatusMsg, MAX_PAYLOAD};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::qos::CongestionControl;
use zenoh::Wait;

const WALL: &str = "models/tasks/wall_2link.toml";

fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// Connecting to `port`: a service's listener (peer mode), or a router's (client mode).
fn connecting(port: u16, router: bool) -> Endpoints {
    Endpoints { mode: router.then(|| "client".to_string()), ..Endpoints::connect_to(&endpoint(port)) }
}

fn client(port: u16) -> zenoh::Session {
    open(&connecting(port, false)).unwrap()
}

fn client_options(robot: &str, port: u16) -> SimClientOptions {
    client_options_via(robot, port, false)
}

fn client_options_via(robot: &str, port: u16, router: bool) -> SimClientOptions {
    SimClientOptions {
        task: common::root().join(WALL),
        robot: robot.into(),
        prefix: "pathvel".into(),
        endpoints: connecting(port, router),
        out: None,
        progress: false,
        mode: "lockstep".into(),
        keep_session: false,
    }
}

/// The in-process summary of the wall run, as JSON without the timing fields.
fn comparable(s: &pathvel::sim::summary::SimSummary) -> serde_json::Value {
    let mut v = serde_json::to_value(s).unwrap();
    // Timing (a remote client's are round trips). The model correction is compared: commands carry it.
    for k in ["solve_us_p50", "solve_us_p99", "solve_us_max"] {
        v.as_object_mut().unwrap().remove(k);
    }
    v
}

fn in_process() -> serde_json::Value {
    let mut sc = Scenario::new(Task::from_file(common::root().join(WALL)).unwrap(), ControllerKind::Mpc, None).unwrap();
    let log = sc.run(None);
    comparable(&sc.summarize(&log))
}

/// A forged command answering `st`: σ̈ = 1000 m/s², a plan of the same.
fn forged_command(st: &StateMsg) -> CommandMsg {
    CommandMsg {
        seq: st.seq,
        t: st.t,
        session: String::new(),
        sigma_ddot: 1000.0,
        plan: vec![1000.0; 10],
        plan_dt: 0.01,
        plan_t0: st.t,
        plan_projected: false,
        stage_plan: Vec::new(),
        stage_s: Vec::new(),
        bounds: [None, None],
        status: "ok".into(),
        predicted_inadmissible: 0,
        solve_us: 1.0,
        model_estimate: None,
    }
}

fn state(seq: u64, t: f64) -> StateMsg {
    StateMsg {
        seq,
        t,
        sigma: 0.0,
        sigma_dot: 0.0,
        q: vec![0.56, -1.77],
        q_dot: vec![0.0; 2],
        force: vec![0.0; 2],
        session: None,
        sigma_ddot_applied: None,
    }
}

fn get_json<T: serde::de::DeserializeOwned>(z: &zenoh::Session, key: &str) -> Vec<T> {
    let replies = z.get(key).timeout(Duration::from_secs(5)).wait().unwrap();
    let mut v = Vec::new();
    while let Ok(r) = replies.recv() {
        if let Ok(s) = r.result() {
            v.push(serde_json::from_slice(&s.payload().to_bytes()).unwrap());
        }
    }
    v
}

fn put_blocking(z: &zenoh::Session, key: &str, payload: Vec<u8>) {
    z.put(key, payload).congestion_control(CongestionControl::Block).wait().unwrap();
}

/// The messages of type `T` on `key`, as they arrive.
fn receive<T: serde::de::DeserializeOwned + Send + 'static>(
    z: &zenoh::Session,
    key: &str,
) -> (std::sync::mpsc::Receiver<T>, zenoh::pubsub::Subscriber<()>) {
    let (tx, rx) = std::sync::mpsc::channel();
    let sub = z
        .declare_subscriber(key.to_string())
        .callback(move |s| {
            let _ = tx.send(serde_json::from_slice::<T>(&s.payload().to_bytes()).unwrap());
        })
        .wait()
        .unwrap();
    (rx, sub)
}

/// Counts the errors on `pathvel/*/error` (and `…/rejected`) by kind.
fn count_errors(
    z: &zenoh::Session,
    suffix: &str,
) -> (Arc<Mutex<BTreeMap<String, u64>>>, zenoh::pubsub::Subscriber<()>) {
    let counts: Arc<Mutex<BTreeMap<String, u64>>> = Arc::default();
    let c = counts.clone();
    let sub = z
        .declare_subscriber(format!("pathvel/*/{suffix}"))
        .callback(move |s| {
            let e: ErrorMsg = serde_json::from_slice(&s.payload().to_bytes()).unwrap();
            *c.lock().unwrap().entry(e.kind).or_default() += 1;
        })
        .wait()
        .unwrap();
    (counts, sub)
}

fn total(c: &Mutex<BTreeMap<String, u64>>) -> u64 {
    c.lock().unwrap().values().sum()
}

/// Waits until `f` holds (or the timeout passes) and returns whether it did.
fn wait_until(timeout: Duration, f: impl Fn() -> bool) -> bool {
    let start = Instant::now();
    while !f() {
        if start.elapsed() > timeout {
            return false;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    true
}

/// An intruder without the secret replaces the task (put and query), spoofs states (huge `seq`,
/// no tag or a wrong one), forges commands for every state it sees (the victim's own `seq`,
/// σ̈ = 1000) and forges errors: the victim's lock-step run equals the in-process run — with
/// the service as the peer everybody connects to, and through a Zenoh router (where the
/// intruder's commands and errors do reach the victim, and its guard drops them).
#[test]
fn an_intruder_without_the_secret_cannot_change_an_owned_run() {
    intrude(false);
}

#[test]
fn an_intruder_through_a_router_cannot_change_an_owned_run() {
    intrude(true);
}

fn intrude(via_router: bool) {
    let port = free_port().unwrap();
    let _router = via_router.then(|| {
        let e = Endpoints { mode: Some("router".into()), ..Endpoints::listen_on(&endpoint(port)) };
        open(&e).unwrap()
    });
    let service_side = if via_router { connecting(port, true) } else { Endpoints::listen_on(&endpoint(port)) };
    let service = Service::start(open(&service_side).unwrap(), "pathvel").unwrap();
    let z = open(&connecting(port, via_router)).unwrap();
    let (rejected, _r) = count_errors(&z, "rejected");
    let other =
        remote_task_text(&read_capped(&common::root().join("models/tasks/inadmissible_2link.toml"), 1 << 20).unwrap())
            .unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let forged = Arc::new(AtomicU64::new(0));
    // Forged commands answering each of the victim's states as soon as it is seen.
    let _spy = {
        let (zc, forged) = (z.clone(), forged.clone());
        z.declare_subscriber("pathvel/victim/state")
            .callback(move |s| {
                let Ok(st) = serde_json::from_slice::<StateMsg>(&s.payload().to_bytes()) else { return };
                let c = forged_command(&st);
                let _ = zc
                    .put("pathvel/victim/command", serde_json::to_vec(&c).unwrap())
                    .attachment("00".repeat(32))
                    .wait();
                forged.fetch_add(1, Ordering::Relaxed);
            })
            .wait()
            .unwrap()
    };
    // The victim claims its robot id first (the first task query owns it).
    // (The session is kept after the run, for its status below.)
    let o = SimClientOptions { keep_session: true, ..client_options_via("victim", port, via_router) };
    let victim = std::thread::spawn(move || sim_client_command(&o));
    assert!(wait_until(Duration::from_secs(20), || service.robots().contains(&"victim".to_string())));
    let attack = {
        let (z, stop, other) = (z.clone(), stop.clone(), other.clone());
        std::thread::spawn(move || {
            let mut k = 0u64;
            while !stop.load(Ordering::Relaxed) {
                k += 1;
                put_blocking(&z, "pathvel/victim/task", other.clone().into_bytes());
                let _ = z.get("pathvel/victim/task").payload(other.clone()).callback(|_| {}).wait();
                let spoof = serde_json::to_vec(&state(u64::MAX - k, 1e9)).unwrap();
                put_blocking(&z, "pathvel/victim/state", spoof.clone());
                let _ = z.put("pathvel/victim/state", spoof).attachment("ab".repeat(32)).wait();
                let e = ErrorMsg { seq: Some(k), kind: "unknown_robot".into(), detail: "forged".into() };
                put_blocking(&z, "pathvel/victim/error", serde_json::to_vec(&e).unwrap());
                let e = ErrorMsg { seq: Some(k), kind: "not_increasing".into(), detail: "forged".into() };
                put_blocking(&z, "pathvel/victim/error", serde_json::to_vec(&e).unwrap());
                std::thread::sleep(Duration::from_millis(3));
            }
            k
        })
    };
    let report = victim.join().unwrap().unwrap();
    stop.store(true, Ordering::Relaxed);
    let rounds = attack.join().unwrap();
    assert!(rounds > 20, "the attack ran {rounds} rounds");
    assert_eq!(comparable(&report.summary), in_process(), "the victim's run moved");
    let l = &report.link;
    if via_router {
        // Through the router the forgeries arrive: every one is dropped by the client's guard.
        assert!(l.forged >= forged.load(Ordering::Relaxed) / 2 && l.forged > 100, "{l:?}");
        assert!(l.errors.keys().all(|k| k == "unknown_robot"), "only the untagged hint gets through: {l:?}");
    }
    assert_eq!(l.on_time, l.states, "{l:?}");
    let st: Vec<StatusMsg> = get_json(&z, "pathvel/victim/status");
    assert_eq!(st.len(), 1);
    assert!(st[0].owned && st[0].errors == 0 && st[0].task == "wall_2link", "{:?}", st[0]);
    assert!(st[0].unauthorized >= 2 * rounds - 2, "{} unauthorized states of {rounds} rounds", st[0].unauthorized);
    // Per round: the task put and the two states on `rejected` (the query's refusal is its reply).
    assert!(wait_until(Duration::from_secs(5), || total(&rejected) >= 3 * rounds - 3), "{rounds}: {rejected:?}");
    assert!(rejected.lock().unwrap().keys().all(|k| k == "unauthorized"));
    drop(service);
}

/// 10 000 hostile messages of ten kinds and a 2 000-message burst at robot "h" (and unknown
/// robots): exactly one error per message, by kind, counted in the status — while robot "n"
/// runs beside it and gets the in-process result.
#[test]
fn every_hostile_message_gets_exactly_one_error_and_the_neighbour_is_untouched() {
    let port = free_port().unwrap();
    let service = Service::start(open(&Endpoints::listen_on(&endpoint(port))).unwrap(), "pathvel").unwrap();
    let z = client(port);
    let (errors, _e) = count_errors(&z, "error");
    std::thread::sleep(Duration::from_millis(300));
    let wall = remote_task_text(&read_capped(&common::root().join(WALL), 1 << 20).unwrap()).unwrap();
    put_blocking(&z, "pathvel/h/task", wall.into_bytes());
    assert!(wait_until(Duration::from_secs(20), || service.robots().contains(&"h".to_string())));
    put_blocking(&z, "pathvel/h/state", serde_json::to_vec(&state(1, 0.0)).unwrap());
    let neighbour = std::thread::spawn(move || sim_client_command(&client_options("n", port)));

    let nan = br#"{"seq": 7, "t": NaN, "sigma": 0, "sigma_dot": 0, "q": [0, 0], "q_dot": [0, 0], "force": [0, 0]}"#;
    let big = vec![b' '; MAX_PAYLOAD + 1];
    let mut expect: BTreeMap<&str, u64> = BTreeMap::new();
    let mut task_errors = 0;
    for i in 0..10_000u64 {
        let (key, payload, kind): (String, Vec<u8>, &str) = match i % 10 {
            0 => ("pathvel/h/state".into(), format!("{{\"seq\": {i}, garbage").into_bytes(), "malformed"),
            1 => ("pathvel/h/state".into(), nan.to_vec(), "not_finite"),
            2 => ("pathvel/h/state".into(), big.clone(), "oversized"),
            3 => (
                "pathvel/h/state".into(),
                serde_json::to_vec(&StateMsg { q: vec![0.0; 3], ..state(i + 2, 1.0) }).unwrap(),
                "dimension",
            ),
            4 => (
                "pathvel/h/state".into(),
                serde_json::to_vec(&StateMsg { sigma_dot: -1.0, ..state(i + 2, 1.0) }).unwrap(),
                "negative_speed",
            ),
            5 => (
                "pathvel/h/state".into(),
                serde_json::to_vec(&StateMsg { sigma: 9.0, ..state(i + 2, 1.0) }).unwrap(),
                "out_of_range",
            ),
            6 => ("pathvel/h/state".into(), serde_json::to_vec(&state(1, 0.0)).unwrap(), "not_increasing"),
            7 => (format!("pathvel/ghost{i}/state"), serde_json::to_vec(&state(1, 0.0)).unwrap(), "unknown_robot"),
            8 => ("pathvel/h/task".into(), b"[model\nurdf = ".to_vec(), "task"),
            _ => ("pathvel/h/state".into(), br#"{"seq": 3, "t": "NaN"}"#.to_vec(), "malformed"),
        };
        if kind == "task" {
            task_errors += 1;
        } else {
            *expect.entry(kind).or_default() += 1;
        }
        put_blocking(&z, &key, payload);
        if i % 50 == 0 {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    // The burst: back to back, no pause.
    for i in 0..2_000u64 {
        put_blocking(&z, "pathvel/h/state", format!("[{i}, burst").into_bytes());
    }
    *expect.entry("malformed").or_default() += 2_000;
    let want: u64 = expect.values().sum::<u64>() + task_errors;
    let arrived = wait_until(Duration::from_secs(60), || total(&errors) >= want);
    std::thread::sleep(Duration::from_millis(500));
    let got = errors.lock().unwrap().clone();
    assert!(arrived && total(&errors) == want, "{} errors for {want} messages: {got:?}", total(&errors));
    for (kind, n) in &expect {
        assert_eq!(got.get(*kind).copied().unwrap_or(0), *n, "{kind}: {got:?}");
    }
    let tasks = got.get("invalid_task").copied().unwrap_or(0) + got.get("busy").copied().unwrap_or(0);
    assert_eq!(tasks, task_errors, "{got:?}");
    // Counted: robot h's status and the service's.
    let st: Vec<StatusMsg> = get_json(&z, "pathvel/h/status");
    let state_errors = want - task_errors - expect["unknown_robot"];
    assert_eq!((st[0].states, st[0].errors), (state_errors + 1, state_errors), "{:?}", st[0]);
    let sv: Vec<ServiceStatusMsg> = get_json(&z, "pathvel/service");
    assert_eq!(sv[0].errors.values().sum::<u64>(), want, "{:?}", sv[0]);

    let report = neighbour.join().unwrap().unwrap();
    assert_eq!(comparable(&report.summary), in_process(), "the neighbour's run moved");
    assert!(report.link.errors.is_empty() && report.link.on_time == report.link.states, "{:?}", report.link);
}

/// A task sent over the network names its model inside the service's model store: host paths
/// are refused, and the refusal reads the same whether the file exists or not.
#[test]
fn remote_tasks_cannot_reach_host_files() {
    let port = free_port().unwrap();
    let _service = Service::start(open(&Endpoints::listen_on(&endpoint(port))).unwrap(), "pathvel").unwrap();
    let z = client(port);
    let wall = read_capped(&common::root().join(WALL), 1 << 20).unwrap();
    let with = |urdf: &str| wall.replace("urdf = \"../two_link_planar.urdf\"", &format!("urdf = \"{urdf}\""));
    assert_ne!(with("x"), wall);
    let refusal = |urdf: &str| -> String {
        let replies = z.get("pathvel/s/task").payload(with(urdf)).timeout(Duration::from_secs(20)).wait().unwrap();
        let r = replies.recv().unwrap();
        let e: ErrorMsg = serde_json::from_slice(&r.result().expect_err("refused").payload().to_bytes()).unwrap();
        assert_eq!(e.kind, "invalid_task");
        e.detail.split_once("\": ").map(|(_, why)| why.to_string()).unwrap_or(e.detail)
    };
    let missing = refusal("missing.urdf");
    assert!(
        missing.contains("available: panda.urdf, two_link_planar.urdf, two_link_vertical.urdf, ur5.urdf"),
        "{missing}"
    );
    for host in ["/etc/passwd", "/dev/zero", "../two_link_planar.urdf", "../../../../etc/hostname", "tasks/../ur5.urdf"]
    {
        assert_eq!(refusal(host), missing, "{host}");
    }
    // The model by name works.
    let replies =
        z.get("pathvel/s/task").payload(with("two_link_planar.urdf")).timeout(Duration::from_secs(20)).wait().unwrap();
    assert!(replies.recv().unwrap().result().is_ok());
}

/// This process's threads of robots `r<digits>` (the service names a robot's thread
/// `pathvel-<robot>`; other tests in this process use other ids).
fn robot_threads() -> usize {
    std::fs::read_dir("/proc/self/task")
        .map(|it| {
            it.filter_map(Result::ok)
                .filter_map(|t| std::fs::read_to_string(t.path().join("comm")).ok())
                .filter(|name| {
                    name.trim()
                        .strip_prefix("pathvel-r")
                        .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
                })
                .count()
        })
        .unwrap_or(0)
}

/// 10 000 robot ids put in a loop: at most `max_robots` sessions, every other put answered
/// `capacity` or `busy`, threads bounded; idle sessions expire.
#[test]
fn robot_ids_beyond_the_cap_are_refused_and_idle_sessions_expire() {
    let port = free_port().unwrap();
    // A thread per robot (with shared controller threads, the default, sessions cost none).
    let opts = ServiceOptions {
        max_robots: 16,
        session_timeout: Duration::from_secs(4),
        controller_threads: 0,
        ..ServiceOptions::default()
    };
    let service = Service::start_with(open(&Endpoints::listen_on(&endpoint(port))).unwrap(), "pathvel", opts).unwrap();
    let z = client(port);
    let (errors, _e) = count_errors(&z, "error");
    std::thread::sleep(Duration::from_millis(300));
    let (threads0, rss0) = process_usage();
    assert_eq!(robot_threads(), 0);
    let mut t: toml::Table =
        toml::from_str(&remote_task_text(&read_capped(&common::root().join(WALL), 1 << 20).unwrap()).unwrap()).unwrap();
    t.entry("controller")
        .or_insert(toml::Value::Table(Default::default()))
        .as_table_mut()
        .unwrap()
        .insert("kind".into(), "pvc".into());
    let pvc = toml::to_string(&t).unwrap();
    let n = 10_000u64;
    let mut peak_threads = 0;
    for i in 0..n {
        put_blocking(&z, &format!("pathvel/r{i}/task"), pvc.clone().into_bytes());
        if i % 500 == 0 {
            peak_threads = peak_threads.max(robot_threads());
        }
    }
    let settled = wait_until(Duration::from_secs(60), || total(&errors) + service.robots().len() as u64 >= n);
    let (threads1, rss1) = process_usage();
    let got = errors.lock().unwrap().clone();
    let sessions = service.robots().len() as u64;
    eprintln!(
        "{n} robot ids: {sessions} sessions, errors {got:?}, robot threads peak {peak_threads}; process threads {threads0} → {threads1}, RSS {:.0} → {:.0} MiB (other tests share the process)",
        rss0 as f64 / 1048576.0,
        rss1 as f64 / 1048576.0
    );
    assert!(settled && sessions + total(&errors) == n, "{sessions} sessions + {got:?} for {n} puts");
    assert_eq!(service.status().expired, 0, "none expired yet: the test is too slow for its timeout");
    assert!(sessions <= 16 && sessions > 0, "{sessions}");
    assert!(got.keys().all(|k| k == "capacity" || k == "busy"), "{got:?}");
    // At most the cap, plus one being started per planner (refused at the final check).
    let planners = ServiceOptions::default().planners;
    assert!(robot_threads() <= 16, "robot threads now {}", robot_threads());
    assert!(peak_threads <= 16 + planners, "robot threads: peak {peak_threads}");
    // Nobody sends states: every session expires, and their threads end.
    assert!(wait_until(Duration::from_secs(15), || service.robots().is_empty()), "{:?}", service.robots());
    let st = service.status();
    assert_eq!((st.sessions, st.expired), (0, sessions), "{st:?}");
    assert!(wait_until(Duration::from_secs(5), || robot_threads() == 0), "{} robot threads left", robot_threads());
}

/// A TLS endpoint with mutual TLS: the lock-step run equals the in-process one; a peer whose
/// certificate does not chain to the service's CA (or that has none) gets no session.
#[test]
fn mutual_tls_carries_the_run_and_refuses_foreign_certificates() {
    use pathvel::transport::service::Tls;
    let dir = std::env::temp_dir().join(format!("pathvel-tls-{}", std::process::id()));
    let (ca, leaves) = pki::pki(&dir.join("ours"), &["pathvel-service", "robot-a"]);
    let (other_ca, other) = pki::pki(&dir.join("theirs"), &["intruder"]);
    let port = free_port().unwrap();
    let tls = |ca: &std::path::PathBuf, cert: Option<&(std::path::PathBuf, std::path::PathBuf)>| Tls {
        ca: ca.clone(),
        cert: cert.cloned(),
        mtls: true,
    };
    let listen =
        Endpoints { tls: Some(tls(&ca, Some(&leaves[0]))), ..Endpoints::listen_on(&format!("tls/localhost:{port}")) };
    let service = Service::start(open(&listen).unwrap(), "pathvel").unwrap();
    let connect = |t: Tls| Endpoints { tls: Some(t), ..Endpoints::connect_to(&format!("tls/localhost:{port}")) };
    let o = SimClientOptions { endpoints: connect(tls(&ca, Some(&leaves[1]))), ..client_options("tls", port) };
    let report = sim_client_command(&o).unwrap();
    assert_eq!(comparable(&report.summary), in_process());
    // A foreign certificate, or none: the TLS handshake fails, nothing answers.
    for foreign in [tls(&other_ca, Some(&other[0])), tls(&ca, None)] {
        let answered = open(&connect(foreign.clone())).is_ok_and(|z| {
            let replies = z.get("pathvel/service").timeout(Duration::from_millis(1500)).wait().unwrap();
            replies.recv().is_ok()
        });
        assert!(!answered, "{foreign:?} got an answer");
    }
    service.close();
    let _ = std::fs::remove_dir_all(&dir);
}

/// The secured deployment of `models/deploy/router.json5` (its certificate paths and endpoint
/// replaced by a test PKI and a free port): service and robots reach each other only through
/// the router over mutual TLS, the run equals the in-process one, and an authenticated robot
/// that forges commands for another is stopped at the router by its access control (the victim
/// never even sees them).
#[test]
fn the_deployment_router_lets_only_the_service_publish_commands() {
    assert_eq!(deployment_run(false), 0, "the router let forged commands through");
    // The check can fail: with the service's rule granted to every robot, forgeries arrive.
    assert!(deployment_run(true) > 100, "a permissive router passes forged commands");
}

/// The victim's forged-command count through the deployment router (`permissive`: with its
/// service-only rule granted to every authenticated peer).
fn deployment_run(permissive: bool) -> u64 {
    use pathvel::transport::service::Tls;
    let dir = std::env::temp_dir().join(format!("pathvel-deploy-{}-{permissive}", std::process::id()));
    let (ca, leaves) = pki::pki(&dir, &["router", "pathvel-service", "robot-a", "robot-b"]);
    let port = free_port().unwrap();
    let mut router = zenoh::Config::from_file(common::root().join("models/deploy/router.json5")).unwrap();
    let set = |c: &mut zenoh::Config, k: &str, v: String| c.insert_json5(k, &v).unwrap();
    let path = |p: &std::path::PathBuf| serde_json::json!(p.display().to_string()).to_string();
    set(&mut router, "listen/endpoints", format!("[\"tls/localhost:{port}\"]"));
    set(&mut router, "transport/link/tls/root_ca_certificate", path(&ca));
    set(&mut router, "transport/link/tls/listen_certificate", path(&leaves[0].0));
    set(&mut router, "transport/link/tls/listen_private_key", path(&leaves[0].1));
    if permissive {
        let all = r#"[{"rules": ["robots-publish", "everyone-asks", "everyone-subscribes", "service-output-delivered", "service-output-accepted"], "subjects": ["authenticated"]}]"#;
        set(&mut router, "access_control/policies", all.to_string());
    }
    let router = zenoh::open(router).wait().unwrap();
    let via = |leaf: usize| Endpoints {
        mode: Some("client".into()),
        tls: Some(Tls { ca: ca.clone(), cert: Some(leaves[leaf].clone()), mtls: true }),
        ..Endpoints::connect_to(&format!("tls/localhost:{port}"))
    };
    let service = Service::start(open(&via(1)).unwrap(), "pathvel").unwrap();
    let intruder = open(&via(3)).unwrap();
    let forged = Arc::new(AtomicU64::new(0));
    let _spy = {
        let (zc, forged) = (intruder.clone(), forged.clone());
        intruder
            .declare_subscriber("pathvel/victim/state")
            .callback(move |s| {
                let Ok(st) = serde_json::from_slice::<StateMsg>(&s.payload().to_bytes()) else { return };
                let c = forged_command(&st);
                let _ = zc.put("pathvel/victim/command", serde_json::to_vec(&c).unwrap()).wait();
                forged.fetch_add(1, Ordering::Relaxed);
            })
            .wait()
            .unwrap()
    };
    let o = SimClientOptions { endpoints: via(2), ..client_options("victim", port) };
    let report = sim_client_command(&o).unwrap();
    // (The permissive control only shows that forgeries then arrive: under the doubled traffic
    // through the router a lock-step cycle occasionally waits out a lost message there.)
    if !permissive {
        assert_eq!(comparable(&report.summary), in_process(), "{:?}", report.link);
        // The ACL lets the release through (query and tagged reply).
        assert!(report.link.released, "{:?}", report.link);
    }
    assert!(forged.load(Ordering::Relaxed) > 100, "the intruder saw {} states", forged.load(Ordering::Relaxed));
    // Close in order, the edges first (Zenoh 1.10's TLS link can crash when links close while
    // traffic races on them: see the README).
    drop(_spy);
    let _ = intruder.close().wait();
    service.close();
    let _ = router.close().wait();
    let _ = std::fs::remove_dir_all(&dir);
    report.link.forged
}

/// Username/password authentication is compiled in and enforced: with a dictionary on the
/// service's side, a peer with a wrong password gets no answer, the right one does.
#[test]
fn username_and_password_are_enforced() {
    let dir = std::env::temp_dir().join(format!("pathvel-usrpwd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let dict = dir.join("users.txt");
    std::fs::write(&dict, "robot-a:correct horse\npathvel-service:service pw\n").unwrap();
    let port = free_port().unwrap();
    let with_user = |e: &Endpoints, user: &str, password: &str| {
        let mut c = pathvel::transport::service::zenoh_config(e).unwrap();
        c.insert_json5("transport/auth/usrpwd/user", &serde_json::json!(user).to_string()).unwrap();
        c.insert_json5("transport/auth/usrpwd/password", &serde_json::json!(password).to_string()).unwrap();
        c
    };
    let mut server = with_user(&Endpoints::listen_on(&endpoint(port)), "pathvel-service", "service pw");
    server
        .insert_json5(
            "transport/auth/usrpwd/dictionary_file",
            &serde_json::json!(dict.display().to_string()).to_string(),
        )
        .unwrap();
    let _service = Service::start(zenoh::open(server).wait().unwrap(), "pathvel").unwrap();
    let answers = |password: &str| {
        zenoh::open(with_user(&Endpoints::connect_to(&endpoint(port)), "robot-a", password)).wait().is_ok_and(|z| {
            let replies = z.get("pathvel/service").timeout(Duration::from_millis(1500)).wait().unwrap();
            replies.recv().is_ok_and(|r| r.result().is_ok())
        })
    };
    assert!(!answers("wrong"), "a wrong password got an answer");
    assert!(answers("correct horse"), "the right password got no answer");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--require-owner`: a task put (which cannot return a secret) is refused `unauthorized` and
/// creates nothing; the same task as a query creates an owned session.
#[test]
fn require_owner_refuses_puts_and_serves_queries() {
    let port = free_port().unwrap();
    let opts = ServiceOptions { require_owner: true, ..ServiceOptions::default() };
    let service = Service::start_with(open(&Endpoints::listen_on(&endpoint(port))).unwrap(), "pathvel", opts).unwrap();
    let z = client(port);
    let (rejected, _r) = count_errors(&z, "rejected");
    std::thread::sleep(Duration::from_millis(300));
    let wall = remote_task_text(&read_capped(&common::root().join(WALL), 1 << 20).unwrap()).unwrap();
    put_blocking(&z, "pathvel/p/task", wall.clone().into_bytes());
    assert!(wait_until(Duration::from_secs(5), || total(&rejected) == 1), "{rejected:?}");
    assert!(service.robots().is_empty());
    let s = pathvel::transport::client::request_session(&z, "pathvel/p/task", &wall, None, Duration::from_secs(20))
        .unwrap();
    assert!(s.secret.as_ref().is_some_and(|x| x.len() == 64) && s.task == "wall_2link", "{s:?}");
    assert_eq!(service.robots(), vec!["p".to_string()]);
    assert!(service.status().require_owner && service.status().owned == 1);
}

/// Shared controller threads (`serve --controller-threads 1`; the default is one per core, 0 a
/// thread per robot): three robots in lock-step at once on one controller thread each get the
/// in-process result — and so with a thread each.
#[test]
fn robots_sharing_one_controller_thread_each_equal_in_process() {
    for threads in [1, 0] {
        three_robots_at_once(threads);
    }
}

fn three_robots_at_once(controller_threads: usize) {
    let port = free_port().unwrap();
    let opts = ServiceOptions { controller_threads, ..ServiceOptions::default() };
    let _service = Service::start_with(open(&Endpoints::listen_on(&endpoint(port))).unwrap(), "pathvel", opts).unwrap();
    let runs: Vec<_> = ["p1", "p2", "p3"]
        .iter()
        .map(|r| {
            let o = client_options(r, port);
            std::thread::spawn(move || sim_client_command(&o).unwrap())
        })
        .collect();
    let local = in_process();
    for h in runs {
        let remote = h.join().unwrap();
        let l = &remote.link;
        assert!(l.errors.is_empty() && l.on_time == l.states, "{l:?}");
        assert_eq!(comparable(&remote.summary), local, "controller_threads = {controller_threads}");
    }
}

/// A robot preloaded with `serve --task FILE=ROBOT`: the simulator client's first run under
/// that id gets the in-process result (its task query replaces the open preloaded session with
/// its own; the first state is not refused `not_increasing`).
#[test]
fn a_preloaded_robot_gives_the_in_process_result_on_its_first_run() {
    let port = free_port().unwrap();
    let service = Service::start(open(&Endpoints::listen_on(&endpoint(port))).unwrap(), "pathvel").unwrap();
    service.add("pre", Task::from_file(common::root().join(WALL)).unwrap()).unwrap();
    let o = SimClientOptions { keep_session: true, ..client_options("pre", port) };
    let report = sim_client_command(&o).unwrap();
    let l = &report.link;
    assert!(l.errors.is_empty() && l.on_time == l.states && !l.released, "{l:?}");
    assert_eq!(comparable(&report.summary), in_process());
    assert!(service.status().owned == 1, "the client owns the robot now (it kept its session)");
}

/// Every session is announced on `pathvel/{robot}/session` with the robot side's law and start —
/// the values of the task file and its URDF (read here independently) — and never the secret;
/// commands carry the session id, and a state naming another session is refused `stale_session`.
#[test]
fn sessions_are_announced_with_the_robot_side_and_stale_states_are_refused() {
    use pathvel::transport::wire::SessionMsg;
    let port = free_port().unwrap();
    let _service = Service::start(open(&Endpoints::listen_on(&endpoint(port))).unwrap(), "pathvel").unwrap();
    let z = client(port);
    let (rx, _s) = receive::<SessionMsg>(&z, "pathvel/an/session");
    let (errors, _e) = count_errors(&z, "error");
    let (crx, _c) = receive::<CommandMsg>(&z, "pathvel/an/command");
    std::thread::sleep(Duration::from_millis(300));
    let text = read_capped(&common::root().join(WALL), 1 << 20).unwrap();
    put_blocking(&z, "pathvel/an/task", remote_task_text(&text).unwrap().into_bytes());
    let m = rx.recv_timeout(Duration::from_secs(20)).expect("a session announcement");
    // The task file's own numbers.
    let toml: toml::Table = toml::from_str(&text).unwrap();
    let num = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).unwrap();
    let nums = |v: &toml::Value| v.as_array().unwrap().iter().map(num).collect::<Vec<f64>>();
    let r = &m.robot_side;
    assert_eq!((m.robot.as_str(), m.task.as_str(), m.secret.as_deref()), ("an", "wall_2link", None));
    assert_eq!(r.law, "impedance");
    assert_eq!(r.control_hz, num(&toml["rates"]["control_hz"]));
    assert_eq!(r.settle_s, num(&toml["rates"]["settle_s"]));
    assert_eq!(r.stiffness, nums(&toml["impedance"]["stiffness"]));
    assert_eq!(r.mass, nums(&toml["impedance"]["mass"]));
    // The law's model: the URDF's own (no `model.identified`), under standard gravity along −z.
    assert_eq!((r.model_mass_scale, r.gravity), (1.0, [0.0, 0.0, -9.81]));
    // Critical damping D = 2 √(K M) when the file gives none.
    for ((d, k), m) in r.damping.iter().zip(&r.stiffness).zip(&r.mass) {
        assert!((d - 2.0 * (k * m).sqrt()).abs() < 1e-12, "{d} {k} {m}");
    }
    let start = nums(&toml["path"]["start"]);
    let end = nums(&toml["path"]["end"]);
    let length = start.iter().zip(&end).map(|(a, b)| (b - a).powi(2)).sum::<f64>().sqrt();
    assert!(r.path_range[0] == 0.0 && (r.path_range[1] - length).abs() < 1e-9, "{:?} vs {length}", r.path_range);
    // The start joints reach the path start (planar forward kinematics of the 1 m + 1 m arm).
    let (q1, q2) = (r.q_start[0], r.q_start[1]);
    let tip = [q1.cos() + (q1 + q2).cos(), q1.sin() + (q1 + q2).sin()];
    assert!((tip[0] - start[0]).abs() < 1e-6 && (tip[1] - start[1]).abs() < 1e-6, "{tip:?} vs {start:?}");
    assert!(q2 < 0.0, "the q_init branch (elbow q2 < 0)");
    assert_eq!(r.arm_plane, Some([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]));
    // two_link_planar.urdf: `<dynamics damping="0" friction="0"/>`, effort 10 N m (the task sets no limits).
    assert_eq!((r.friction_viscous.clone(), r.friction_coulomb.clone()), (vec![0.0; 2], vec![0.0; 2]));
    assert_eq!(r.torque_limit, vec![10.0, 10.0]);
    // Commands carry the session; a state for another session is refused.
    put_blocking(
        &z,
        "pathvel/an/state",
        serde_json::to_vec(&StateMsg { session: Some(m.session.clone()), ..state(1, 0.0) }).unwrap(),
    );
    let c = crx.recv_timeout(Duration::from_secs(5)).expect("a command");
    assert_eq!(c.session, m.session);
    put_blocking(
        &z,
        "pathvel/an/state",
        serde_json::to_vec(&StateMsg { session: Some("old".into()), ..state(2, 0.001) }).unwrap(),
    );
    assert!(wait_until(Duration::from_secs(5), || total(&errors) == 1));
    assert_eq!(errors.lock().unwrap().get("stale_session"), Some(&1));
}

/// Through a Zenoh router (in-process, router mode) with the service and the simulator client
/// connected only to it in client mode (`--zenoh-mode client`), the lock-step run equals the
/// in-process one. (Peer mode through a router gets no answer in this Zenoh: see the README.)
#[test]
fn lockstep_through_a_router_equals_in_process() {
    let port = free_port().unwrap();
    let _router = open(&Endpoints { mode: Some("router".into()), ..Endpoints::listen_on(&endpoint(port)) }).unwrap();
    let via = Endpoints { mode: Some("client".into()), ..Endpoints::connect_to(&endpoint(port)) };
    let _service = Service::start(open(&via).unwrap(), "pathvel").unwrap();
    let o = SimClientOptions { endpoints: via.clone(), ..client_options("via-router", port) };
    let report = sim_client_command(&o).unwrap();
    assert_eq!(comparable(&report.summary), in_process());
}

/// The holes a review found, closed: an owned session's states must name it (a state replayed
/// from an earlier session of the same owner is refused `stale_session`); a client that gets two
/// answers to its task query (an impostor's queryable beside the service) refuses rather than
/// adopt either secret; a tagged put for a robot whose owned session has gone does not create an
/// open one.
#[test]
fn replays_impostors_and_expired_owners_are_refused() {
    use pathvel::transport::auth::Secret;
    use pathvel::transport::client::request_session;
    use pathvel::transport::wire::SessionMsg;
    let port = free_port().unwrap();
    let opts = ServiceOptions { session_timeout: Duration::from_secs(1), ..ServiceOptions::default() };
    let service = Service::start_with(open(&Endpoints::listen_on(&endpoint(port))).unwrap(), "pathvel", opts).unwrap();
    let z = client(port);
    let (errors, _e) = count_errors(&z, "error");
    let (rejected, _r) = count_errors(&z, "rejected");
    std::thread::sleep(Duration::from_millis(300));
    let wall = remote_task_text(&read_capped(&common::root().join(WALL), 1 << 20).unwrap()).unwrap();
    let s = request_session(&z, "pathvel/o/task", &wall, None, Duration::from_secs(20)).unwrap();
    let secret = Secret::parse(s.secret.as_deref().unwrap()).unwrap();
    let tagged = |state: &StateMsg| {
        let payload = serde_json::to_vec(state).unwrap();
        let tag = secret.tag(&payload);
        z.put("pathvel/o/state", payload).attachment(tag).congestion_control(CongestionControl::Block).wait().unwrap();
    };
    tagged(&state(1, 0.0)); // tagged, but without the session id
    tagged(&StateMsg { session: Some("0123456789abcdef".into()), ..state(2, 0.001) });
    assert!(wait_until(Duration::from_secs(5), || total(&errors) == 2), "{errors:?}");
    assert_eq!(errors.lock().unwrap().get("stale_session"), Some(&2));
    // The session expires (1 s without a valid state); the owner's tagged put must not reopen it.
    assert!(wait_until(Duration::from_secs(5), || service.robots().is_empty()));
    let tag = secret.tag(wall.as_bytes());
    z.put("pathvel/o/task", wall.clone()).attachment(tag).congestion_control(CongestionControl::Block).wait().unwrap();
    assert!(wait_until(Duration::from_secs(5), || total(&rejected) == 1), "{rejected:?}");
    assert!(service.robots().is_empty());
    // Through a router (where a third party's queryable is reachable), an impostor answers task
    // queries for robot "imp" with its own secret: two answers, refused.
    let rport = free_port().unwrap();
    let _router = open(&Endpoints { mode: Some("router".into()), ..Endpoints::listen_on(&endpoint(rport)) }).unwrap();
    let _routed = Service::start(open(&connecting(rport, true)).unwrap(), "pathvel").unwrap();
    let z = open(&connecting(rport, true)).unwrap();
    let impostor = open(&connecting(rport, true)).unwrap();
    let _q = impostor
        .declare_queryable("pathvel/imp/task")
        .callback(|q| {
            let fake = SessionMsg {
                robot: "imp".into(),
                session: "fake".into(),
                task: "wall_2link".into(),
                controller: "mpc".into(),
                secret: Some("f".repeat(64)),
                key_session: None,
                task_sha256: None,
                robot_side: serde_json::from_value(serde_json::json!({
                    "law": "impedance", "control_hz": 1000.0, "settle_s": 0.0, "q_start": [], "path_range": [0.0, 1.0],
                    "stiffness": [], "damping": [], "mass": [], "normal_offset": 0.0, "rotational_stiffness": 0.0,
                    "null_damping": 0.0, "null_stiffness": 0.0, "friction_viscous": [], "friction_coulomb": [],
                    "torque_limit": [], "arm_plane": null
                }))
                .unwrap(),
            };
            let _ = q.reply("pathvel/imp/task", serde_json::to_vec(&fake).unwrap()).wait();
        })
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let err = request_session(&z, "pathvel/imp/task", &wall, None, Duration::from_secs(20)).unwrap_err();
    assert!(err.contains("more than one answer"), "{err}");
}

/// A release ends a session only for its owner: without the secret's tag it is `unauthorized`
/// (the session runs on), naming another session `stale_session`, not the release's JSON
/// `malformed`, for a robot without a session `unknown_robot`. The owner's release is answered
/// (tagged) and announced on `released`, frees the robot id at once — the next task query owns it
/// with a new session and secret — and the same release again is `unknown_robot`.
#[test]
fn only_the_owner_releases_a_session() {
    use pathvel::transport::auth::Secret;
    use pathvel::transport::client::request_session;
    use pathvel::transport::wire::{ReleaseMsg, ReleasedMsg};
    let port = free_port().unwrap();
    let service = Service::start(open(&Endpoints::listen_on(&endpoint(port))).unwrap(), "pathvel").unwrap();
    let z = client(port);
    let (announced, _a) = receive::<ReleasedMsg>(&z, "pathvel/rel/released");
    std::thread::sleep(Duration::from_millis(300));
    let wall = remote_task_text(&read_capped(&common::root().join(WALL), 1 << 20).unwrap()).unwrap();
    let s = request_session(&z, "pathvel/rel/task", &wall, None, Duration::from_secs(20)).unwrap();
    let secret = Secret::parse(s.secret.as_deref().unwrap()).unwrap();
    // One release query: the reply's payload and tag, or the error reply.
    let release = |robot: &str, payload: &[u8], tag: Option<String>| -> Result<(Vec<u8>, Option<Vec<u8>>), ErrorMsg> {
        let get = z.get(format!("pathvel/{robot}/release")).payload(payload.to_vec()).timeout(Duration::from_secs(5));
        let get = match tag {
            Some(t) => get.attachment(t),
            None => get,
        };
        let reply = get.wait().unwrap().recv().expect("an answer to the release");
        match reply.result() {
            Ok(sample) => {
                Ok((sample.payload().to_bytes().into_owned(), sample.attachment().map(|a| a.to_bytes().into_owned())))
            }
            Err(e) => Err(serde_json::from_slice(&e.payload().to_bytes()).unwrap()),
        }
    };
    let ours = serde_json::to_vec(&ReleaseMsg { session: s.session.clone() }).unwrap();
    let other = serde_json::to_vec(&ReleaseMsg { session: "0123456789abcdef".into() }).unwrap();
    let bad = br#"{"session": 1}"#.to_vec();
    let kind = |r: Result<(Vec<u8>, Option<Vec<u8>>), ErrorMsg>| r.map(|_| ()).unwrap_err().kind;
    assert_eq!(kind(release("rel", &ours, None)), "unauthorized");
    assert_eq!(kind(release("rel", &ours, Some(Secret::generate().unwrap().tag(&ours)))), "unauthorized");
    assert_eq!(kind(release("rel", &other, Some(secret.tag(&other)))), "stale_session");
    assert_eq!(kind(release("rel", &bad, Some(secret.tag(&bad)))), "malformed");
    assert_eq!(kind(release("nobody", &ours, None)), "unknown_robot");
    // None of them touched the session.
    let st: Vec<StatusMsg> = get_json(&z, "pathvel/rel/status");
    assert!(st.len() == 1 && st[0].session == s.session && st[0].unauthorized == 2, "{st:?}");
    assert_eq!(service.status().released, 0);

    let (bytes, tag) = release("rel", &ours, Some(secret.tag(&ours))).expect("the owner's release");
    assert!(secret.verify(&bytes, tag.as_deref()), "the answer carries the session's tag");
    let m: ReleasedMsg = serde_json::from_slice(&bytes).unwrap();
    assert_eq!(m, ReleasedMsg { robot: "rel".into(), session: s.session.clone() });
    assert_eq!(announced.recv_timeout(Duration::from_secs(5)).expect("the release announced"), m);
    assert!(service.robots().is_empty() && service.status().released == 1, "{:?}", service.status());
    assert_eq!(kind(release("rel", &ours, Some(secret.tag(&ours)))), "unknown_robot");
    // The robot id is free at once: a new owner, a new session and secret.
    let s2 = request_session(&z, "pathvel/rel/task", &wall, None, Duration::from_secs(20)).unwrap();
    assert!(s2.session != s.session && s2.secret != s.secret && s2.secret.is_some(), "{s2:?}");
    assert_eq!(service.robots(), vec!["rel".to_string()]);
}

/// Peer mode through a router: the router (Zenoh's defaults, as `zenohd` runs) introduces the
/// service and the simulator client — both peers with `models/deploy/peer-via-router.json5` and
/// only the router's endpoint — which then connect to each other directly; the lock-step run
/// equals the in-process one. (With the embedded defaults, gossip off, nothing arrives.)
#[test]
fn lockstep_in_peer_mode_through_a_router_equals_in_process() {
    let port = free_port().unwrap();
    let mut router = zenoh::Config::default();
    router.insert_json5("mode", "\"router\"").unwrap();
    router.insert_json5("listen/endpoints", &format!("[\"{}\"]", endpoint(port))).unwrap();
    router.insert_json5("scouting/multicast/enabled", "false").unwrap();
    let router = zenoh::open(router).wait().unwrap();
    let via = Endpoints {
        config_file: Some(common::root().join("models/deploy/peer-via-router.json5")),
        ..Endpoints::connect_to(&endpoint(port))
    };
    let service = Service::start(open(&via).unwrap(), "pathvel").unwrap();
    let o = SimClientOptions { endpoints: via.clone(), ..client_options("peer-via-router", port) };
    let report = sim_client_command(&o).unwrap();
    assert_eq!(comparable(&report.summary), in_process(), "{:?}", report.link);
    assert!(report.link.released, "{:?}", report.link);
    // Another peer of the same configuration is introduced to the service and connects to it
    // directly (the service's id among its peers, beside the router).
    let z = open(&via).unwrap();
    let id = service.status().service_id;
    assert!(
        wait_until(Duration::from_secs(5), || z.info().peers_zid().wait().any(|p| p.to_string() == id)),
        "the service is not among a peer's direct links"
    );
    drop(router);
}

/// Released sessions count against `--max-robots` until their liveliness tokens end (a
/// create-and-release loop over many ids cannot hold more than the cap): with a cap of one, robot
/// b is refused `capacity` right after a's release and served a moment later; a's own next
/// session is served at once (it supersedes a's retiring one).
#[test]
fn released_sessions_count_against_the_cap_until_they_retire() {
    use pathvel::transport::auth::Secret;
    use pathvel::transport::client::request_session;
    use pathvel::transport::wire::ReleaseMsg;
    let port = free_port().unwrap();
    let opts = ServiceOptions { max_robots: 1, ..ServiceOptions::default() };
    let service = Service::start_with(open(&Endpoints::listen_on(&endpoint(port))).unwrap(), "pathvel", opts).unwrap();
    let z = client(port);
    std::thread::sleep(Duration::from_millis(300));
    let wall = remote_task_text(&read_capped(&common::root().join(WALL), 1 << 20).unwrap()).unwrap();
    let task =
        |robot: &str| request_session(&z, &format!("pathvel/{robot}/task"), &wall, None, Duration::from_secs(20));
    let release = |robot: &str, s: &pathvel::transport::wire::SessionMsg| {
        let secret = Secret::parse(s.secret.as_deref().unwrap()).unwrap();
        let payload = serde_json::to_vec(&ReleaseMsg { session: s.session.clone() }).unwrap();
        let replies = z
            .get(format!("pathvel/{robot}/release"))
            .payload(payload.clone())
            .attachment(secret.tag(&payload))
            .timeout(Duration::from_secs(5))
            .wait()
            .unwrap();
        assert!(replies.recv().unwrap().result().is_ok(), "the release is answered");
    };
    let a = task("a").unwrap();
    release("a", &a);
    let refused = task("b").unwrap_err();
    assert!(refused.contains("capacity"), "{refused}");
    // a's own next session at once, and released again.
    let a2 = task("a").unwrap();
    release("a", &a2);
    assert!(wait_until(Duration::from_secs(3), || task("b").is_ok()), "b never served after a's tokens retired");
    assert_eq!(service.robots(), vec!["b".to_string()]);
}
