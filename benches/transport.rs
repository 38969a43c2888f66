//! Round trips over loopback Zenoh at 1 kHz (`cargo bench --bench transport`): a raw Zenoh echo
//! beside the pathvel service (PVC on `wall_2link`, so the solve is ~1 µs), in the same run; an
//! owned session (tagged states and commands) over TCP and over mutual TLS, before and after
//! 10 000 robot ids were put at the service; then 8 robots at 1 kHz at once. Prints
//! p50/p99/max and the share of replies later than 1 ms.

use pathvel::commands::client::{free_port, remote_task_text};
use pathvel::transport::auth::Secret;
use pathvel::transport::client::{put_when_matched, request_session};
use pathvel::transport::service::{open, Endpoints, Service, ServiceOptions, Tls};
use pathvel::transport::wire::{CommandMsg, StateMsg};
use std::path::Path;
use std::sync::mpsc::channel;
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};
use zenoh::Wait;

fn endpoints(port: u16, listen: bool) -> Endpoints {
    let e = format!("tcp/127.0.0.1:{port}");
    if listen {
        Endpoints::listen_on(&e)
    } else {
        Endpoints::connect_to(&e)
    }
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
}

fn report(name: &str, v: &mut [f64]) {
    let late = v.iter().filter(|x| **x > 1000.0).count() as f64 / v.len() as f64;
    println!(
        "{name:<34} n = {:5}  p50 {:7.1} µs  p99 {:7.1} µs  max {:8.1} µs  later than 1 ms {:.3} %",
        v.len(),
        pct(v, 0.5),
        pct(v, 0.99),
        pct(v, 1.0),
        100.0 * late
    );
}

/// A wall_2link task served with PVC (the transport's cost, not the solver's), as sent.
fn task_text(root: &Path) -> String {
    let t = std::fs::read_to_string(root.join("models/tasks/wall_2link.toml")).unwrap();
    remote_task_text(&t.replace("[rates]", "[controller]\nkind = \"pvc\"\n\n[rates]")).unwrap()
}

/// One robot's lock-step loop at 1 kHz: `cycles` states, the round trips and solve times. The
/// robots declare their keys, meet at `barrier`, run, and meet again before undeclaring: a
/// declaration reroutes the whole session (tens of ms, see below), not part of steady state.
fn robot_loop(
    z: &zenoh::Session,
    robot: &str,
    cycles: usize,
    barrier: &Barrier,
    mut echo: Option<&mut Echo>,
    secret: Option<&(Secret, String)>,
) -> (Vec<f64>, Vec<f64>) {
    let (tx, rx) = channel();
    let _sub = z
        .declare_subscriber(format!("pathvel/{robot}/command"))
        .callback(move |s| {
            let at = Instant::now();
            if let Ok(c) = serde_json::from_slice::<CommandMsg>(&s.payload().to_bytes()) {
                let _ = tx.send((at, c));
            }
        })
        .wait()
        .unwrap();
    let states = z.declare_publisher(format!("pathvel/{robot}/state")).express(true).wait().unwrap();
    let (mut rtt, mut solve) = (Vec::new(), Vec::new());
    barrier.wait();
    std::thread::sleep(Duration::from_millis(300));
    let start = Instant::now();
    for k in 1..=cycles {
        // Sleep (not spin) to the next millisecond: eight spinning clients would take the two
        // cores from the service.
        let due = start + Duration::from_millis(k as u64);
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
        let msg = StateMsg {
            seq: k as u64,
            t: k as f64 * 1e-3,
            sigma: 0.0,
            sigma_dot: 0.0,
            q: vec![0.56, -1.77],
            q_dot: vec![0.0, 0.0],
            force: vec![0.0, 0.0],
            session: secret.map(|(_, id)| id.clone()),
            sigma_ddot_applied: None,
        };
        let sent = Instant::now();
        let payload = serde_json::to_string(&msg).unwrap();
        match secret {
            Some((s, _)) => states.put(payload.clone()).attachment(s.tag(payload.as_bytes())).wait().unwrap(),
            None => states.put(payload).wait().unwrap(),
        }
        while let Ok((at, c)) = rx.recv_timeout(Duration::from_millis(50)) {
            if c.seq == k as u64 {
                rtt.push((at - sent).as_secs_f64() * 1e6);
                solve.push(c.solve_us);
                break;
            }
        }
        // Half a period later, the same payload through the raw echo.
        if let Some(e) = echo.as_deref_mut() {
            std::thread::sleep((due + Duration::from_micros(500)).saturating_duration_since(Instant::now()));
            let sent = Instant::now();
            e.ping.put(e.payload.clone()).wait().unwrap();
            let v = e.rx.recv_timeout(Duration::from_millis(50)).map_or(f64::NAN, |at| (at - sent).as_secs_f64() * 1e6);
            e.rtt.push(v);
        }
    }
    barrier.wait();
    (rtt, solve)
}

/// Puts the task once the service subscribes and waits until the robot's session is alive.
fn put_task(z: &zenoh::Session, robot: &str, task: &str) {
    put_when_matched(z, &format!("pathvel/{robot}/task"), task, Duration::from_secs(10)).unwrap();
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(20) {
        let replies = z.liveliness().get(format!("pathvel/alive/{robot}")).wait().unwrap();
        if let Ok(Some(_)) = replies.recv_timeout(Duration::from_millis(200)) {
            return;
        }
    }
    panic!("no session for {robot}");
}

/// Creates an owned session for `robot` (a task query) and returns its secret and id.
fn own_task(z: &zenoh::Session, robot: &str, task: &str) -> (Secret, String) {
    let s = request_session(z, &format!("pathvel/{robot}/task"), task, None, Duration::from_secs(20)).unwrap();
    (Secret::parse(&s.secret.unwrap()).unwrap(), s.session)
}

#[path = "../tests/common/pki.rs"]
mod pki;

/// Test certificates (a CA; `localhost` leaves for the service and a robot) in a temporary folder.
fn tls_files() -> (std::path::PathBuf, Vec<(std::path::PathBuf, std::path::PathBuf)>) {
    let dir = std::env::temp_dir().join(format!("pathvel-bench-tls-{}", std::process::id()));
    pki::pki(&dir, &["pathvel-service", "robot"])
}

/// `n` robots at 1 kHz at once on the service at `port` (tasks put through `client`), each on its
/// own client session, 2000 cycles each: the round trips and how many states went unanswered.
fn robots_at_once(client: &zenoh::Session, port: u16, n: usize, what: &str, root: &Path) {
    for r in 1..=n {
        put_task(client, &format!("r{r}"), &task_text(root));
    }
    let barrier = Arc::new(Barrier::new(n));
    let handles: Vec<_> = (1..=n)
        .map(|r| {
            let z = open(&endpoints(port, false)).unwrap();
            let b = barrier.clone();
            std::thread::spawn(move || robot_loop(&z, &format!("r{r}"), 2000, &b, None, None).0)
        })
        .collect();
    let (mut all, mut lost) = (Vec::new(), 0);
    for h in handles {
        let v = h.join().unwrap();
        lost += 2000 - v.len();
        all.extend(v);
    }
    report(&format!("{n} {what}"), &mut all);
    println!("{n} {what}: {lost} of {} states without a command within 50 ms", n * 2000);
}

/// A raw Zenoh echo probed beside the service: same payload, same QoS, same pacing.
struct Echo {
    ping: zenoh::pubsub::Publisher<'static>,
    rx: std::sync::mpsc::Receiver<Instant>,
    payload: String,
    rtt: Vec<f64>,
}

/// Environment variable that makes this bench the intruding client (`intrude`) and exit.
const INTRUDER: &str = "PATHVEL_TRANSPORT_BENCH_INTRUDER";

/// A client that comes and goes: opens a session, subscribes, sends garbage, closes.
fn intrude(endpoint: &str, k: usize) {
    let z = open(&Endpoints::connect_to(endpoint)).unwrap();
    let _s = z.declare_subscriber("pathvel/intruder/error").callback(|_| {}).wait().unwrap();
    z.put("pathvel/intruder/state", format!("{{\"seq\": {k}")).wait().unwrap();
    std::thread::sleep(Duration::from_millis(100));
    z.close().wait().unwrap();
}

fn main() {
    if let Ok(endpoint) = std::env::var(INTRUDER) {
        intrude(&endpoint, 0);
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cycles = 3000;
    // Raw echo.
    let port = free_port().unwrap();
    let server = open(&endpoints(port, true)).unwrap();
    // The echo uses the service's QoS (declared express publishers both ways).
    let pong = server.declare_publisher("bench/pong").express(true).wait().unwrap();
    let _echo = server
        .declare_subscriber("bench/ping")
        .callback(move |s| {
            let _ = pong.put(s.payload().clone()).wait();
        })
        .wait()
        .unwrap();
    let client = open(&endpoints(port, false)).unwrap();
    let (tx, rx) = channel();
    let _pong = client
        .declare_subscriber("bench/pong")
        .callback(move |_| {
            let _ = tx.send(Instant::now());
        })
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let payload = serde_json::to_string(&StateMsg {
        seq: 1,
        t: 0.0,
        sigma: 0.0,
        sigma_dot: 0.0,
        q: vec![0.56, -1.77],
        q_dot: vec![0.0, 0.0],
        force: vec![0.0, 0.0],
        session: None,
        sigma_ddot_applied: None,
    })
    .unwrap();
    let ping = client.declare_publisher("bench/ping").express(true).wait().unwrap();
    let mut echo = Echo { ping, rx, payload, rtt: Vec::new() };
    // The service, one robot; each cycle's round trip is followed by a raw echo.
    // PATHVEL_BENCH_CONTROLLER_THREADS: the main service's --controller-threads (default: the
    // service's, one shared thread per core; 0 is a thread per robot).
    let mut opts = ServiceOptions::default();
    if let Some(n) = std::env::var("PATHVEL_BENCH_CONTROLLER_THREADS").ok().and_then(|v| v.parse().ok()) {
        opts.controller_threads = n;
    }
    let _service = Service::start_with(server.clone(), "pathvel", opts).unwrap();
    put_task(&client, "r0", &task_text(root));
    let (mut rtt, solve) = robot_loop(&client, "r0", cycles, &Barrier::new(1), Some(&mut echo), None);
    let mut echo: Vec<f64> = echo.rtt.into_iter().filter(|x| x.is_finite()).collect();
    let mut overhead: Vec<f64> = rtt.iter().zip(&solve).map(|(r, s)| r - s).collect();
    println!("loopback tcp, 1 kHz, {cycles} round trips each");
    report("raw Zenoh echo", &mut echo);
    report("pathvel service (PVC), round trip", &mut rtt);
    report("  minus the controller's solve", &mut overhead);
    println!(
        "service overhead beyond the raw echo, p50: {:.1} µs",
        pct(&mut overhead.clone(), 0.5) - pct(&mut echo.clone(), 0.5)
    );
    // An owned session: tagged states and commands.
    let secret = own_task(&client, "o0", &task_text(root));
    let (mut owned, _) = robot_loop(&client, "o0", cycles, &Barrier::new(1), None, Some(&secret));
    report("owned session (tcp), round trip", &mut owned);
    // The same over mutual TLS, on its own service.
    {
        let (ca, leaves) = tls_files();
        let tport = free_port().unwrap();
        let tls = |leaf: usize| Some(Tls { ca: ca.clone(), cert: Some(leaves[leaf].clone()), mtls: true });
        let server =
            open(&Endpoints { tls: tls(0), ..Endpoints::listen_on(&format!("tls/localhost:{tport}")) }).unwrap();
        let _tls_service = Service::start(server, "pathvel").unwrap();
        let tclient =
            open(&Endpoints { tls: tls(1), ..Endpoints::connect_to(&format!("tls/localhost:{tport}")) }).unwrap();
        std::thread::sleep(Duration::from_millis(300));
        let secret = own_task(&tclient, "t0", &task_text(root));
        let (mut tls_rtt, _) = robot_loop(&tclient, "t0", cycles, &Barrier::new(1), None, Some(&secret));
        report("owned session (mutual tls), round trip", &mut tls_rtt);
    }
    // 8 robots at once, each on its own client session: shared controller threads (the
    // default), then a service with a thread per robot.
    let n = 8;
    robots_at_once(&client, port, n, "robots at 1 kHz, round trip", root);
    {
        let pport = free_port().unwrap();
        let opts = ServiceOptions { controller_threads: 0, ..ServiceOptions::default() };
        let _pooled = Service::start_with(open(&endpoints(pport, true)).unwrap(), "pathvel", opts).unwrap();
        let pclient = open(&endpoints(pport, false)).unwrap();
        robots_at_once(&pclient, pport, n, "robots, a controller thread each", root);
    }

    // Isolation: 2 robots at 1 kHz while another client opens a session, subscribes, sends a
    // garbage state and closes, ten times over — in this process (sharing Zenoh's runtime
    // with the robots' clients) and as separate processes (as on a real network).
    for (round, external) in [(0, false), (1, true)] {
        let m = 2;
        for r in 1..=m {
            put_task(&client, &format!("i{round}{r}"), &task_text(root));
        }
        let barrier = Arc::new(Barrier::new(m + 1));
        let handles: Vec<_> = (1..=m)
            .map(|r| {
                let z = open(&endpoints(port, false)).unwrap();
                let b = barrier.clone();
                std::thread::spawn(move || robot_loop(&z, &format!("i{round}{r}"), 3000, &b, None, None).0)
            })
            .collect();
        barrier.wait();
        std::thread::sleep(Duration::from_millis(500));
        for k in 0..10 {
            if external {
                let exe = std::env::current_exe().unwrap();
                let status =
                    std::process::Command::new(exe).env(INTRUDER, format!("tcp/127.0.0.1:{port}")).status().unwrap();
                assert!(status.success());
            } else {
                intrude(&format!("tcp/127.0.0.1:{port}"), k);
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        barrier.wait();
        let mut all = Vec::new();
        for h in handles {
            all.extend(h.join().unwrap());
        }
        let lost = m * 3000 - all.len();
        let what = if external { "another process" } else { "this process" };
        report(&format!("{m} robots, a client in {what} x10"), &mut all);
        println!("{m} robots: {lost} of {} states without a command within 50 ms", m * 3000);
    }
    // Through a Zenoh router (in this process), service and client in client mode.
    {
        let rport = free_port().unwrap();
        let _router =
            open(&Endpoints { mode: Some("router".into()), ..Endpoints::listen_on(&format!("tcp/127.0.0.1:{rport}")) })
                .unwrap();
        let via = Endpoints { mode: Some("client".into()), ..Endpoints::connect_to(&format!("tcp/127.0.0.1:{rport}")) };
        let _routed = Service::start(open(&via).unwrap(), "pathvel").unwrap();
        let rclient = open(&via).unwrap();
        std::thread::sleep(Duration::from_millis(300));
        let secret = own_task(&rclient, "v0", &task_text(root));
        let (mut routed, _) = robot_loop(&rclient, "v0", cycles, &Barrier::new(1), None, Some(&secret));
        report("owned session through a router", &mut routed);
    }
    // Peer mode through a Zenoh router (Zenoh's defaults, as zenohd): the router introduces the
    // peers (models/deploy/peer-via-router.json5), which then connect directly.
    {
        let rport = free_port().unwrap();
        let mut rc = zenoh::Config::default();
        rc.insert_json5("mode", "\"router\"").unwrap();
        rc.insert_json5("listen/endpoints", &format!("[\"tcp/127.0.0.1:{rport}\"]")).unwrap();
        rc.insert_json5("scouting/multicast/enabled", "false").unwrap();
        let _router = zenoh::open(rc).wait().unwrap();
        let via = Endpoints {
            config_file: Some(root.join("models/deploy/peer-via-router.json5")),
            ..Endpoints::connect_to(&format!("tcp/127.0.0.1:{rport}"))
        };
        let _peered = Service::start(open(&via).unwrap(), "pathvel").unwrap();
        let pclient = open(&via).unwrap();
        std::thread::sleep(Duration::from_millis(500));
        let secret = own_task(&pclient, "w0", &task_text(root));
        let (mut peered, _) = robot_loop(&pclient, "w0", cycles, &Barrier::new(1), None, Some(&secret));
        report("owned session, peers introduced by a router", &mut peered);
    }
    // 10 000 robot ids put at the service (all but the cap refused), then the active robot again.
    let later = own_task(&client, "o1", &task_text(root));
    let t = Instant::now();
    // PATHVEL_BENCH_IDS: how many (default 10 000).
    let ids: usize = std::env::var("PATHVEL_BENCH_IDS").ok().and_then(|v| v.parse().ok()).unwrap_or(10_000);
    for i in 0..ids {
        let _ = client
            .put(format!("pathvel/x{i}/task"), task_text(root))
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait();
    }
    std::thread::sleep(Duration::from_secs(3));
    let st = _service.status();
    println!(
        "{ids} robot ids put in {:.1} s: {} sessions (max {}), refused {:?}, {} threads, RSS {:.0} MiB",
        t.elapsed().as_secs_f64(),
        st.sessions,
        st.max_robots,
        st.errors,
        st.threads,
        st.rss_bytes as f64 / 1048576.0
    );
    // From a fresh client session (the putting one has 10 000 more keys in its own tables).
    let fresh = open(&endpoints(port, false)).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let (mut after, _) = robot_loop(&fresh, "o1", cycles, &Barrier::new(1), None, Some(&later));
    report(&format!("owned session after {ids} ids, round trip"), &mut after);
    println!(
        "active robot after {ids} ids vs before, p50: {:+.1} %",
        100.0 * (pct(&mut after.clone(), 0.5) / pct(&mut owned.clone(), 0.5) - 1.0)
    );
}
