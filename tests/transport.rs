//! The wire contract and the Zenoh service: every bad input gets its error kind (and a
//! fallback command when a plan runs), the lock-step simulator client over Zenoh reproduces the
//! in-process run exactly, and a robot sending garbage does not disturb another.

mod common;

use pathvel::commands::client::{free_port, sim_client_command, SimClientOptions};
use pathvel::model::ModelStore;
use pathvel::setup::Scenario;
use pathvel::task::{ControllerKind, Task};
use pathvel::transport::service::{open, Endpoints, Service};
use pathvel::transport::session::RobotSession;
use pathvel::transport::wire::{parse_state, ErrorKind, ErrorMsg, StateMsg, MAX_PAYLOAD};
use std::sync::mpsc::channel;
use std::time::Duration;
use zenoh::Wait;

fn task(rel: &str) -> Task {
    Task::from_file(common::root().join(rel)).unwrap()
}

fn state(seq: u64, t: f64, n: usize, f: usize) -> StateMsg {
    StateMsg {
        seq,
        t,
        sigma: 0.0,
        sigma_dot: 0.0,
        q: (0..n).map(|i| [0.56, -1.77].get(i).copied().unwrap_or(0.0)).collect(),
        q_dot: vec![0.0; n],
        force: vec![0.0; f],
        session: None,
    }
}

#[test]
fn every_bad_state_gets_its_kind() {
    assert_eq!(parse_state(b"{\"seq\": 3, \"t\": ").unwrap_err().kind, ErrorKind::Malformed);
    let e = parse_state(b"{\"seq\": 4, \"t\": 0.1, \"sigma\": 0}").unwrap_err();
    assert_eq!((e.kind, e.seq), (ErrorKind::Malformed, Some(4)), "missing fields, seq recovered");
    // Non-finite numbers by structure (Python's json writes NaN/Infinity; 1e999 overflows): a
    // state with those entries non-finite, which the session refuses as `not_finite`.
    let state_with = |t: &str, q0: &str| {
        format!(
            r#"{{"seq": 5, "t": {t}, "sigma": 0, "sigma_dot": 0, "q": [{q0}, 0], "q_dot": [0, 0], "force": [0, 0]}}"#
        )
    };
    for (t, q0) in [("NaN", "0"), ("0.1", "-Infinity"), ("1e999", "0"), ("0.1", "Infinity")] {
        let s = parse_state(state_with(t, q0).as_bytes()).unwrap_or_else(|e| panic!("{t} {q0}: {e}"));
        assert_eq!(s.seq, 5);
        assert!(!(s.t.is_finite() && s.q[0].is_finite()), "{t} {q0}: {s:?}");
    }
    // Strings and the sender's own nulls are not numbers: malformed, whatever they spell.
    for (t, q0) in [("\"NaN\"", "0"), ("null", "0"), ("NaN", "null"), ("\"Infinity\"", "NaN"), ("NaNa", "0")] {
        let e = parse_state(state_with(t, q0).as_bytes()).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Malformed, "{t} {q0}");
        // The sequence number is recovered when the rest is JSON.
        let json = serde_json::from_str::<serde_json::Value>(&state_with(t, q0)).is_ok();
        assert_eq!(e.seq, json.then_some(5), "{t} {q0}");
    }
    // A non-finite token outside a number's place does not pay for a sender's `null`.
    let e = parse_state(
        br#"{"seq": 5, "t": null, "sigma": 0, "sigma_dot": 0, "q": [0, 0], "q_dot": [0, 0], "force": [0, 0], "session": NaN}"#,
    )
    .unwrap_err();
    assert_eq!(e.kind, ErrorKind::Malformed);
    assert_eq!(parse_state(&vec![b' '; MAX_PAYLOAD + 1]).unwrap_err().kind, ErrorKind::Oversized);

    let mut s = RobotSession::new("r", task("models/tasks/wall_2link.toml")).unwrap();
    let (n, f) = (s.n_dof(), 2);
    assert_eq!(n, 2);
    assert!(s.arm_plane().is_some(), "a planar task takes two in-plane force entries");
    let (cmd, err) = s.handle(&state(1, 0.0, n, f));
    assert!(cmd.is_some() && err.is_none());
    let cases: Vec<(StateMsg, ErrorKind)> = vec![
        (StateMsg { q: vec![0.0; 3], ..state(2, 0.001, n, f) }, ErrorKind::Dimension),
        (StateMsg { force: vec![0.0; 4], ..state(2, 0.001, n, f) }, ErrorKind::Dimension),
        (StateMsg { force: vec![0.0; 1], ..state(2, 0.001, n, f) }, ErrorKind::Dimension),
        (StateMsg { sigma_dot: -0.1, ..state(2, 0.001, n, f) }, ErrorKind::NegativeSpeed),
        (StateMsg { sigma: 5.0, ..state(2, 0.001, n, f) }, ErrorKind::OutOfRange),
        (StateMsg { q_dot: vec![f64::INFINITY, 0.0], ..state(2, 0.001, n, f) }, ErrorKind::NotFinite),
        (state(1, 0.001, n, f), ErrorKind::NotIncreasing),
        (state(2, 0.0, n, f), ErrorKind::NotIncreasing),
    ];
    for (msg, kind) in cases {
        let (cmd, err) = s.handle(&msg);
        let err = err.unwrap_or_else(|| panic!("{msg:?} accepted"));
        assert_eq!(err.kind, kind, "{msg:?}: {err}");
        assert_eq!(err.seq, Some(msg.seq));
        // A numerically invalid state of a running robot still gets a decelerating command.
        if matches!(kind, ErrorKind::NegativeSpeed | ErrorKind::OutOfRange | ErrorKind::NotFinite) {
            let c = cmd.expect("fallback command");
            assert_eq!(c.status, "fallback");
            assert!(c.sigma_ddot.is_finite() && c.sigma_ddot <= 0.0, "{c:?}");
        } else {
            assert!(cmd.is_none());
        }
    }
    // Good input is served again; its plan starts at its own time.
    let (cmd, err) = s.handle(&state(9, 0.002, n, f));
    let cmd = cmd.unwrap();
    assert!(err.is_none() && cmd.status != "fallback");
    assert_eq!((cmd.plan_t0, cmd.plan_projected, cmd.plan[0]), (0.002, false, cmd.sigma_ddot), "{cmd:?}");
    // The path end: `finished`, σ̈ = 0 (σ at σ_f).
    let end = task("models/tasks/wall_2link.toml").path.range().1;
    let (cmd, err) = s.handle(&StateMsg { sigma: end, sigma_dot: 0.3, ..state(10, 0.003, n, f) });
    let cmd = cmd.unwrap();
    assert!(err.is_none() && cmd.status == "finished" && cmd.sigma_ddot == 0.0, "{cmd:?}");
    let st = s.status();
    assert_eq!((st.states, st.errors), (11, 8));
    assert!(
        RobotSession::from_toml("x", "name = 1", &ModelStore::Builtin).is_err_and(|e| e.kind == ErrorKind::InvalidTask)
    );
}

/// The simulator client of `rel` as robot `robot`, connected to a service on `port`.
fn client_options(rel: &str, robot: &str, port: u16, mode: &str) -> SimClientOptions {
    SimClientOptions {
        task: common::root().join(rel),
        robot: robot.into(),
        prefix: "pathvel".into(),
        endpoints: endpoints(port, false),
        out: None,
        progress: false,
        mode: mode.into(),
    }
}

fn endpoints(port: u16, listen: bool) -> Endpoints {
    let e = format!("tcp/127.0.0.1:{port}");
    if listen {
        Endpoints::listen_on(&e)
    } else {
        Endpoints::connect_to(&e)
    }
}

/// A task whose controller the wire cannot serve is refused with the reason.
#[test]
fn a_robust_task_is_refused_by_the_service_with_its_reason() {
    let mut t = task("models/tasks/inadmissible_2link.toml");
    t.raw.controller.kind = Some(ControllerKind::Robust);
    let err = RobotSession::new("r", t).err().expect("refused");
    assert!(err.contains("not served over Zenoh"), "{err}");
}

/// Lock-step over Zenoh equals the in-process run, while another robot floods the service with
/// malformed, unknown-robot and invalid-task messages (each answered with its error kind).
#[test]
fn lockstep_over_zenoh_equals_in_process_and_robots_are_isolated() {
    let rel = "models/tasks/wall_2link.toml";
    let port = free_port().unwrap();
    let service = Service::start(open(&endpoints(port, true)).unwrap(), "pathvel").unwrap();

    // A second client: garbage for robot "b" and an unknown robot "ghost".
    let z = open(&endpoints(port, false)).unwrap();
    let (tx, rx) = channel();
    let tx2 = tx.clone();
    let _eb = z
        .declare_subscriber("pathvel/b/error")
        .callback(move |s| {
            let _ = tx.send(serde_json::from_slice::<ErrorMsg>(&s.payload().to_bytes()).unwrap());
        })
        .wait()
        .unwrap();
    let _eg = z
        .declare_subscriber("pathvel/ghost/error")
        .callback(move |s| {
            let _ = tx2.send(serde_json::from_slice::<ErrorMsg>(&s.payload().to_bytes()).unwrap());
        })
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    z.put("pathvel/b/task", "this is not toml [").wait().unwrap();
    let got = rx.recv_timeout(Duration::from_secs(10)).expect("an error for the bad task");
    assert_eq!(got.kind, "invalid_task", "{got:?}");
    z.put("pathvel/ghost/state", serde_json::to_string(&state(1, 0.0, 2, 2)).unwrap()).wait().unwrap();
    let got = rx.recv_timeout(Duration::from_secs(5)).expect("an error for the unknown robot");
    assert_eq!((got.kind.as_str(), got.seq), ("unknown_robot", Some(1)));

    let flood = {
        let z = z.clone();
        std::thread::spawn(move || {
            for k in 0..200 {
                let _ = z.put("pathvel/ghost/state", format!("{{\"seq\": {k}, garbage")).wait();
                std::thread::sleep(Duration::from_millis(2));
            }
        })
    };
    let o = client_options(rel, "a", port, "lockstep");
    let remote = sim_client_command(&o).unwrap();
    flood.join().unwrap();
    let l = &remote.link;
    assert!(l.errors.is_empty() && l.braked == 0 && l.on_time == l.states, "{l:?}");
    assert_eq!(service.robots(), vec!["a".to_string()]);

    let mut sc = Scenario::new(task(rel), ControllerKind::Mpc, None).unwrap();
    let log = sc.run(None);
    let local = sc.summarize(&log);
    let r = &remote.summary;
    assert!(r.finished);
    assert_eq!(r.cycles, local.cycles);
    assert_eq!(r.duration_s, local.duration_s);
    assert_eq!(r.max_torque_violation_nm, local.max_torque_violation_nm);
    assert_eq!(r.limited_cycles, local.limited_cycles);
    assert_eq!(r.max_tangential_error_mm, local.max_tangential_error_mm);
    assert_eq!(r.contact_force_mean_n, local.contact_force_mean_n);

    // The status queryable counts what robot "a" did.
    let replies = z.get("pathvel/a/status").wait().unwrap();
    let reply = replies.recv_timeout(Duration::from_secs(5)).unwrap().expect("a status reply");
    let st: serde_json::Value = serde_json::from_slice(&reply.result().unwrap().payload().to_bytes()).unwrap();
    assert_eq!(st["task"], "wall_2link");
    assert_eq!(st["controller"], "mpc");
    let commands = st["commands"].as_u64().unwrap() as usize;
    assert!(commands + 1 >= local.cycles && commands <= local.cycles, "{commands} commands, {} cycles", local.cycles);
    assert_eq!(st["errors"], 0);
    // A wildcard query answers for every robot the service runs.
    let replies = z.get("pathvel/*/status").wait().unwrap();
    let mut seen = Vec::new();
    while let Ok(Some(reply)) = replies.recv_timeout(Duration::from_secs(5)) {
        let st: serde_json::Value = serde_json::from_slice(&reply.result().unwrap().payload().to_bytes()).unwrap();
        seen.push(st["robot"].as_str().unwrap().to_string());
    }
    assert_eq!(seen, vec!["a".to_string()], "pathvel/*/status");
}

/// Real time, and the service restarts mid-run: the client bridges and then brakes within the
/// torque limits its own model gives, stands still while the service is away, puts the task
/// again when the new service answers `unknown_robot`, and finishes the path.
#[test]
fn realtime_client_stops_safely_and_resumes_after_a_service_restart() {
    let rel = "models/tasks/wall_2link.toml";
    let port = free_port().unwrap();
    let service = Service::start(open(&endpoints(port, true)).unwrap(), "pathvel").unwrap();
    let o = client_options(rel, "rt", port, "realtime");
    let client = std::thread::spawn(move || sim_client_command(&o));
    // The wall run takes ~2 s of wall clock; take the service away for 1.3 s from ~0.5 s on
    // (the arm needs ~1 s to stop at its torque-limited deceleration).
    std::thread::sleep(Duration::from_millis(700));
    service.close();
    std::thread::sleep(Duration::from_millis(1300));
    let service = Service::start(open(&endpoints(port, true)).unwrap(), "pathvel").unwrap();
    let r = client.join().unwrap().unwrap();
    let (s, l) = (&r.summary, &r.link);
    assert!(s.finished, "{s:?} {l:?}");
    assert!(s.max_torque_violation_nm <= 1e-6, "{} N m: {l:?}", s.max_torque_violation_nm);
    let o = l.outages.iter().find(|o| o.end_s.is_some_and(|e| e - o.start_s > 0.5)).expect("an outage");
    let (start, stopped, end) =
        (o.start_s, o.stopped_s.unwrap_or_else(|| panic!("stood still: {l:?}")), o.end_s.unwrap());
    assert!(start < stopped && stopped < end, "{o:?}");
    assert!(l.task_puts >= 2 && l.errors.contains_key("unknown_robot"), "{l:?}");
    assert!(l.on_time > l.states / 2 && l.braked > 100, "{l:?}");
    eprintln!("real-time run with a 1.3 s outage: {l:?}");
    // Braking cycles do not wait for the silent service: the loop keeps the clock (it waited
    // 0.9 ms every braking cycle and overran ~1700 times per run).
    assert!(l.overruns * 10 < l.states, "{} overruns in {} cycles", l.overruns, l.states);
    assert_eq!(service.robots(), vec!["rt".to_string()]);
}

/// The force contract: three world-frame entries for every task, or for a planar task two
/// entries along its arm plane's axes. On the vertical arm (the arm plane is x–z) a force given
/// both ways gives the same command; a spatial task refuses two entries.
#[test]
fn force_entries_are_world_or_arm_plane_components() {
    let t = task("models/tasks/inadmissible_2link.toml");
    let [e1, e2] = t.arm_plane.expect("planar");
    assert!(e1.y.abs() < 1e-12 && e2.y.abs() < 1e-12, "the vertical arm's plane is x–z: {e1:?} {e2:?}");
    eprintln!("vertical arm plane axes: e1 {e1:?}, e2 {e2:?}");
    let world = nalgebra::Vector3::new(0.4, 0.0, -1.3);
    let (mut a, mut b) = (RobotSession::new("a", t.clone()).unwrap(), RobotSession::new("b", t).unwrap());
    let n = a.n_dof();
    let mut s3 = state(1, 0.0, n, 3);
    s3.force = vec![world.x, world.y, world.z];
    let mut s2 = state(1, 0.0, n, 2);
    s2.force = vec![world.dot(&e1), world.dot(&e2)];
    let (ca, ea) = a.handle(&s3);
    let (cb, eb) = b.handle(&s2);
    assert!(ea.is_none() && eb.is_none(), "{ea:?} {eb:?}");
    let (ca, cb) = (ca.unwrap(), cb.unwrap());
    let axes = b.status().force_axes.expect("the status states the axes");
    assert_eq!(axes, [[e1.x, e1.y, e1.z], [e2.x, e2.y, e2.z]]);
    assert!((ca.sigma_ddot - cb.sigma_ddot).abs() < 1e-9, "{} vs {}", ca.sigma_ddot, cb.sigma_ddot);
    assert_eq!(ca.bounds, cb.bounds);
    let mut u = RobotSession::new("u", task("models/tasks/line_ur5.toml")).unwrap();
    assert!(u.arm_plane().is_none());
    let (_, e) = u.handle(&state(1, 0.0, 6, 2));
    assert_eq!(e.expect("refused").kind, ErrorKind::Dimension);
}

/// The vertical arm pressing the floor in its own plane (x–z), through the service: lock-step
/// over Zenoh equals the in-process run — the contact force reaches the service whole (the
/// simulator client sends the world-frame force; a two-entry force would be along x and z).
#[test]
fn lockstep_on_the_vertical_floor_task_equals_in_process() {
    let rel = "models/tasks/floor_vertical_2link.toml";
    let port = free_port().unwrap();
    let _service = Service::start(open(&endpoints(port, true)).unwrap(), "pathvel").unwrap();
    let o = client_options(rel, "floor", port, "lockstep");
    let remote = sim_client_command(&o).unwrap();
    let l = &remote.link;
    assert!(l.errors.is_empty() && l.braked == 0 && l.on_time == l.states, "{l:?}");
    let mut sc = Scenario::new(task(rel), ControllerKind::Mpc, None).unwrap();
    let log = sc.run(None);
    let local = sc.summarize(&log);
    let r = &remote.summary;
    assert!(r.finished && r.fallback_cycles == 0, "{r:?}");
    assert_eq!((r.cycles, r.duration_s), (local.cycles, local.duration_s));
    assert_eq!(r.max_torque_violation_nm, local.max_torque_violation_nm);
    assert_eq!(r.contact_force_mean_n, local.contact_force_mean_n);
    assert_eq!(r.max_path_error_mm, local.max_path_error_mm);
}
