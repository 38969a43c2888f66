//! The wire contract and the Zenoh service: every bad input gets its error kind (and a
//! fallback command when a plan runs), the lock-step simulator client over Zenoh reproduces the
//! in-process run exactly, and a robot sending garbage does not disturb another.

mod common;

use pathvel::commands::client::{free_port, sim_client_command, SimClientOptions};
use pathvel::model::ModelStore;
use pathvel::setup::Scenario;
use pathvel::sim::summary::SimSummary;
use pathvel::task::{ControllerKind, Task};
use pathvel::transport::service::{open, Endpoints, Service};
use pathvel::transport::session::RobotSession;
use pathvel::transport::wire::{parse_state, ErrorKind, ErrorMsg, StateMsg, MAX_PAYLOAD};
use std::sync::mpsc::channel;
use std::sync::{Arc, Mutex};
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
        sigma_ddot_applied: None,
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
    let applied = |a: &str| {
        format!(
            r#"{{"seq": 5, "t": 0.1, "sigma": 0, "sigma_dot": 0, "q": [0, 0], "q_dot": [0, 0], "force": [0, 0], "sigma_ddot_applied": {a}}}"#
        )
    };
    assert_eq!(parse_state(applied("-0.5").as_bytes()).unwrap().sigma_ddot_applied, Some(-0.5));
    assert!(parse_state(applied("NaN").as_bytes()).unwrap().sigma_ddot_applied.is_some_and(f64::is_nan));
    assert_eq!(parse_state(applied("\"NaN\"").as_bytes()).unwrap_err().kind, ErrorKind::Malformed);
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
        (StateMsg { sigma_ddot_applied: Some(f64::NAN), ..state(2, 0.001, n, f) }, ErrorKind::NotFinite),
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
            assert!(c.plan.iter().chain(&c.stage_plan).all(|x| *x <= 0.0), "nothing to accelerate with: {c:?}");
        } else {
            assert!(cmd.is_none());
        }
    }
    // Good input is served again; its plan starts at its own time.
    let (cmd, err) = s.handle(&state(9, 0.002, n, f));
    let cmd = cmd.unwrap();
    assert!(err.is_none() && cmd.status != "fallback");
    assert_eq!((cmd.plan_t0, cmd.plan_projected, cmd.plan[0]), (0.002, false, cmd.sigma_ddot), "{cmd:?}");
    // The plan at the MPC's own stages: the first is one control period, the stages sum to the
    // horizon, `stage_plan[0]` is the command.
    assert_eq!(cmd.stage_plan.len(), cmd.stage_s.len());
    assert_eq!((cmd.stage_plan[0], cmd.stage_s[0]), (cmd.sigma_ddot, 0.001), "{cmd:?}");
    assert!(cmd.stage_s.windows(2).all(|w| w[0] <= w[1]) && cmd.stage_s.iter().sum::<f64>() > 0.1, "{cmd:?}");
    // The path end: `finished`, σ̈ = 0 (σ at σ_f).
    let end = task("models/tasks/wall_2link.toml").path.range().1;
    let (cmd, err) = s.handle(&StateMsg { sigma: end, sigma_dot: 0.3, ..state(10, 0.003, n, f) });
    let cmd = cmd.unwrap();
    assert!(err.is_none() && cmd.status == "finished" && cmd.sigma_ddot == 0.0, "{cmd:?}");
    let st = s.status();
    assert_eq!((st.states, st.errors), (12, 9));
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
        keep_session: false,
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

/// The robust controller through the service: the session announces computed torque with the
/// design's gains (Cahill's design run by the service), the simulator client runs that law, and the
/// lock-step run equals the in-process `simulate --controller robust`.
#[test]
fn robust_is_served_and_lockstep_equals_in_process() {
    let rel = "models/tasks/inadmissible_2link.toml";
    let mut table: toml::Table = toml::from_str(&std::fs::read_to_string(common::root().join(rel)).unwrap()).unwrap();
    let urdf = common::root().join("models/two_link_vertical.urdf");
    table["model"].as_table_mut().unwrap().insert("urdf".into(), urdf.to_string_lossy().into_owned().into());
    let controller = table.entry("controller").or_insert(toml::Value::Table(toml::Table::new()));
    controller.as_table_mut().unwrap().insert("kind".into(), "robust".into());
    let dir = std::env::temp_dir().join(format!("pathvel-robust-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("robust.toml");
    std::fs::write(&file, toml::to_string(&table).unwrap()).unwrap();

    let session = RobotSession::new("r", Task::from_file(&file).unwrap()).unwrap();
    assert_eq!(session.robot_side.law, "computed_torque");
    let (kp, kv) = (session.robot_side.kp.clone().unwrap(), session.robot_side.kv.clone().unwrap());
    assert_eq!(kp.len(), 2);
    for (p, v) in kp.iter().zip(&kv) {
        assert!((v - 2.0 * p.sqrt()).abs() < 1e-12 * v, "critically damped: kv = 2 √kp");
    }

    let port = free_port().unwrap();
    let _service = Service::start(open(&endpoints(port, true)).unwrap(), "pathvel").unwrap();
    let o = SimClientOptions { task: file.clone(), ..client_options(rel, "rb", port, "lockstep") };
    let remote = sim_client_command(&o).unwrap();
    assert!(remote.link.errors.is_empty(), "{:?}", remote.link);
    let mut sc = Scenario::new(Task::from_file(&file).unwrap(), ControllerKind::Robust, None).unwrap();
    let log = sc.run(None);
    let local = sc.summarize(&log);
    let r = &remote.summary;
    assert!(r.finished && local.finished);
    assert_eq!(r.controller, "robust");
    assert_eq!((r.cycles, r.duration_s), (local.cycles, local.duration_s));
    assert_eq!(r.max_torque_violation_nm, local.max_torque_violation_nm);
    assert_eq!(r.max_joint_error_rad, local.max_joint_error_rad);
    let _ = std::fs::remove_dir_all(&dir);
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
    // (The session is kept after the run, for its status below.)
    let o = SimClientOptions { keep_session: true, ..client_options(rel, "a", port, "lockstep") };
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
    // Liveliness names the live session: one token, the status's session id.
    let replies = z.liveliness().get("pathvel/a/session/*").wait().unwrap();
    let mut live = Vec::new();
    while let Ok(Ok(reply)) = replies.recv_timeout(Duration::from_secs(5)).map(|r| r.ok_or(())) {
        live.push(reply.result().unwrap().key_expr().as_str().to_string());
    }
    assert_eq!(live, vec![format!("pathvel/a/session/{}", st["session"].as_str().unwrap())]);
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
    // Outside the outage most commands are on time (a loaded machine bridges many cycles).
    assert!(2 * l.on_time > l.states - l.braked && l.braked > 100, "{l:?}");
    eprintln!("real-time run with a 1.3 s outage: {l:?}");
    // Braking cycles do not wait for the silent service: the loop keeps the clock (it waited
    // 0.9 ms every braking cycle and overran on nearly every one, ~1700 per run; the overruns of
    // a loaded machine are any cycle's, so the waits are counted).
    assert!(l.braked_waiting * 10 < l.braked, "{} of {} braking cycles waited", l.braked_waiting, l.braked);
    // The session the client adopted from the restarted service is the one it released.
    assert!(l.released && service.status().released == 1 && service.robots().is_empty(), "{l:?}");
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

/// A lock-step run of `rel` through the service on `port` as `robot`, and the in-process MPC run:
/// the link clean, both finished alike (cycles, duration, torque violation, path error, no
/// fallback). Returns both summaries for the task's own comparisons.
fn lockstep_and_in_process(rel: &str, robot: &str, port: u16) -> (SimSummary, SimSummary) {
    let o = client_options(rel, robot, port, "lockstep");
    let remote = sim_client_command(&o).unwrap();
    let l = &remote.link;
    assert!(l.errors.is_empty() && l.braked == 0 && l.on_time == l.states, "{rel}: {l:?}");
    let mut sc = Scenario::new(task(rel), ControllerKind::Mpc, None).unwrap();
    let log = sc.run(None);
    let local = sc.summarize(&log);
    let r = remote.summary;
    assert!(r.finished && r.fallback_cycles == 0, "{rel}: {r:?}");
    assert_eq!((r.cycles, r.duration_s), (local.cycles, local.duration_s), "{rel}");
    assert_eq!(r.max_torque_violation_nm, local.max_torque_violation_nm, "{rel}");
    assert_eq!(r.max_path_error_mm, local.max_path_error_mm, "{rel}");
    (r, local)
}

/// The vertical arm pressing the floor in its own plane (x–z), through the service: lock-step
/// over Zenoh equals the in-process run — the contact force reaches the service whole (the
/// simulator client sends the world-frame force; a two-entry force would be along x and z).
#[test]
fn lockstep_on_the_vertical_floor_task_equals_in_process() {
    let port = free_port().unwrap();
    let _service = Service::start(open(&endpoints(port, true)).unwrap(), "pathvel").unwrap();
    let (r, local) = lockstep_and_in_process("models/tasks/floor_vertical_2link.toml", "floor", port);
    assert_eq!(r.contact_force_mean_n, local.contact_force_mean_n);
}

/// The surface tasks (a Panda on a sphere, a UR5 on a cylinder, friction, the orientation turning
/// with the path frame), through the service: lock-step over Zenoh equals the in-process run.
#[test]
fn lockstep_on_the_surface_tasks_equals_in_process() {
    let port = free_port().unwrap();
    let _service = Service::start(open(&endpoints(port, true)).unwrap(), "pathvel").unwrap();
    for (rel, robot) in [("models/tasks/surface_panda.toml", "sphere"), ("models/tasks/surface_ur5.toml", "pipe")] {
        let (r, local) = lockstep_and_in_process(rel, robot, port);
        assert_eq!(r.contact_normal_force_mean_n, local.contact_normal_force_mean_n, "{rel}");
        assert_eq!(r.max_orientation_error_deg, local.max_orientation_error_deg, "{rel}");
        let side = pathvel::transport::session::robot_side_of(&task(rel));
        assert!(side.orientation_follows_frame, "{rel}: robot_side says the orientation turns");
    }
}

/// A joint-space path through the service: the session asks the robot side for computed torque
/// along the path with the task's joint gains, and lock-step over Zenoh equals the in-process run.
#[test]
fn lockstep_on_a_joint_space_task_equals_in_process() {
    let rel = "models/tasks/spline_ur5.toml";
    let side = pathvel::transport::session::robot_side_of(&task(rel));
    assert_eq!(side.law, "computed_torque");
    assert_eq!(side.kp.as_deref(), Some(&[400.0; 6][..]));
    let port = free_port().unwrap();
    let _service = Service::start(open(&endpoints(port, true)).unwrap(), "pathvel").unwrap();
    let (r, local) = lockstep_and_in_process(rel, "spline", port);
    assert_eq!(r.max_joint_error_rad, local.max_joint_error_rad);
}

/// The robot side of a lossy link, as the README's bridging rule tells a client to be: the states
/// the link loses never reach the service (network loss, or a newer state replacing them in the
/// keep-latest slot); for them the robot bridges with the last command's `stage_plan` projected
/// onto its own bounds, and every state reports the σ̈ applied in the cycle before it. During an
/// outage the robot brakes and the service restarts (a new session).
struct LossyLink {
    task: Task,
    session: RobotSession,
    guard: pathvel::transport::client::Guard,
    held: Option<pathvel::transport::wire::CommandMsg>,
    seq: u64,
    rng: u64,
    loss: f64,
    outage: Option<(f64, f64)>,
    restarted: bool,
    applied: Option<f64>,
    report: bool,
    lost: usize,
}

impl LossyLink {
    fn new(rel: &str, loss: f64, seed: u64, outage: Option<(f64, f64)>, report: bool) -> Self {
        let task = task(rel);
        let plan = pathvel::setup::plan_for(&task).unwrap();
        let (impedance, _) = pathvel::setup::impedance_for(&task).unwrap();
        let guard = pathvel::transport::client::Guard::new(
            Box::new(impedance),
            &task.limits.torque,
            pathvel::setup::brake_for(&plan),
            task.period(),
        );
        let session = RobotSession::new("lossy", task.clone()).unwrap();
        let rng = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        Self {
            task,
            session,
            guard,
            held: None,
            seq: 0,
            rng,
            loss,
            outage,
            restarted: false,
            applied: None,
            report,
            lost: 0,
        }
    }

    fn lose(&mut self) -> bool {
        // xorshift64*
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        (self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64 <= self.loss
    }

    /// The held command's stage plan at `t` (the README's bridging rule).
    fn bridge(&self, t: f64) -> Option<f64> {
        let c = self.held.as_ref()?;
        let mut end = c.plan_t0;
        for (u, h) in c.stage_plan.iter().zip(&c.stage_s) {
            end += h;
            if t < end - 1e-9 {
                return Some(*u);
            }
        }
        None
    }
}

impl pathvel::control::PathController for LossyLink {
    fn name(&self) -> &str {
        "lossy"
    }

    fn step(&mut self, t: f64, m: &pathvel::control::Measured, out: &mut pathvel::control::Command) {
        use pathvel::control::{Bounds, Command, CycleStatus};
        self.seq += 1;
        let down = self.outage.is_some_and(|(a, b)| t >= a && t < b);
        if !down && self.outage.is_some_and(|(_, b)| t >= b) && !self.restarted {
            self.session = RobotSession::new("lossy", self.task.clone()).unwrap();
            self.held = None;
            self.restarted = true;
        }
        let reached = !down && !self.lose();
        let command = if reached {
            let st = StateMsg {
                seq: self.seq,
                t,
                sigma: m.sigma,
                sigma_dot: m.sigma_d,
                q: m.q.to_vec(),
                q_dot: m.qd.to_vec(),
                force: m.force.as_slice().to_vec(),
                session: None,
                sigma_ddot_applied: self.applied.filter(|_| self.report),
            };
            let (cmd, err) = self.session.handle(&st);
            assert!(err.is_none(), "{err:?}");
            cmd
        } else {
            self.lost += usize::from(!down);
            None
        };
        *out = match command {
            Some(c) => {
                let finished = c.status == "finished";
                let bounds = Bounds {
                    lo: c.bounds[0].unwrap_or(f64::NEG_INFINITY),
                    hi: c.bounds[1].unwrap_or(f64::INFINITY),
                    admissible: c.status != "inadmissible",
                };
                let cmd =
                    Command { sigma_dd: c.sigma_ddot, nominal: c.sigma_ddot, bounds, finished, ..Command::default() };
                self.held = Some(c);
                cmd
            }
            None => {
                let (a, bounds) = match self.bridge(t).filter(|_| !down) {
                    Some(u) => {
                        let (a, b, _) = self.guard.project(m, u);
                        (a, b)
                    }
                    None => self.guard.stop(m),
                };
                Command { sigma_dd: a, nominal: a, bounds, status: CycleStatus::Fallback, ..Command::default() }
            }
        };
        if out.finished {
            out.finish();
        }
        self.applied = Some(out.sigma_dd);
    }
}

/// A lossy link does not cost the limits: with 40 % of the states lost (and a service restart
/// mid-path), whether the robot reports `sigma_ddot_applied` or not, the MPC still stops at the
/// path end within the true robot's torque limits, and without a restart it stays as fast as
/// over a perfect link. (Before the service took lost states into account, a robot that did not
/// report ran the reference into the path end at 0.08 m/s with 40 % loss: 87 N m over the limit
/// on the last cycle — the model correction read the bridged cycles as a disturbance.)
#[test]
fn a_lossy_link_keeps_the_torque_limits_and_the_speed() {
    use pathvel::sim::closed_loop::{self, SimulatedClock};
    let rel = "models/tasks/wall_2link.toml";
    let t = task(rel);
    let plan = pathvel::setup::plan_for(&t).unwrap();
    let oracle = pathvel::setup::oracle_for(&t).unwrap();
    let run = |loss: f64, seed: u64, outage: Option<(f64, f64)>, report: bool| {
        let mut link = LossyLink::new(rel, loss, seed, outage, report);
        let (impedance, q0) = pathvel::setup::impedance_for(&t).unwrap();
        let mut robot = pathvel::setup::robot_side(&t, &impedance, Box::new(impedance.clone()));
        let mut plant = pathvel::setup::plant_for(&t, &q0);
        let settings = pathvel::setup::loop_settings(&t);
        let log = closed_loop::run(&mut link, &mut plant, &mut robot, &settings, &mut SimulatedClock, None);
        let s = pathvel::setup::summary(&t, ControllerKind::Mpc, &plan, Some(&oracle), &log);
        (s, link.lost, link.seq)
    };
    let (perfect, _, _) = run(0.0, 0, None, true);
    assert!(perfect.finished && perfect.max_torque_violation_nm <= 1e-6, "{perfect:?}");
    let mut gaps = Vec::new();
    for seed in 1..=3 {
        for report in [false, true] {
            let (s, lost, states) = run(0.4, seed, None, report);
            assert!((lost as f64) > 0.3 * states as f64, "{lost} of {states} lost");
            assert!(s.finished && s.max_torque_violation_nm <= 1e-6, "seed {seed}, report {report}: {s:?}");
            gaps.push(s.optimality_gap.unwrap());
            let (r, _, _) = run(0.4, seed, Some((0.6 + 0.05 * seed as f64, 2.3)), report);
            assert!(r.finished && r.max_torque_violation_nm <= 1e-6, "restart, seed {seed}, report {report}: {r:?}");
        }
    }
    let perfect_gap = perfect.optimality_gap.unwrap();
    eprintln!("optimality gap: perfect link {perfect_gap:.4}, 40 % lost (unreported, reported) {gaps:.4?}");
    assert!(gaps.iter().all(|g| (g - perfect_gap).abs() < 0.01), "{gaps:?} vs {perfect_gap}");
}

/// Polls `f` every 20 ms for up to 10 s.
fn eventually(mut f: impl FnMut() -> bool) -> bool {
    let end = std::time::Instant::now() + Duration::from_secs(10);
    while std::time::Instant::now() < end {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// One service per robot on a prefix: a second service refuses a robot the first one claims,
/// naming it, and stays silent on that robot's states (the lock-step run through both equals the
/// in-process one); it takes the robot once the first service is gone; two services taking a
/// robot at once end with exactly one — the one with the smaller id.
#[test]
fn a_robot_is_served_by_one_service() {
    let rel = "models/tasks/wall_2link.toml";
    let port = free_port().unwrap();
    let a = Service::start(open(&endpoints(port, true)).unwrap(), "pathvel").unwrap();
    // b listens too (c reaches it when a is gone).
    let port_b = free_port().unwrap();
    let mut eb = endpoints(port_b, true);
    eb.connect = endpoints(port, false).connect;
    let b = Service::start(open(&eb).unwrap(), "pathvel").unwrap();
    let (id_a, id_b) = (a.status().service_id, b.status().service_id);
    assert!(!id_a.is_empty() && id_a != id_b);
    a.add("r1", task(rel)).unwrap();
    assert!(eventually(|| b.owner_of("r1").as_deref() == Some(id_a.as_str())), "b never heard a's claim");
    let err = b.add("r1", task(rel)).unwrap_err();
    assert!(err.contains("claimed") && err.contains(&id_a) && err.contains("one service per robot"), "{err}");
    assert!(b.robots().is_empty());

    // The robot's run goes through a alone: b refuses the task (`claimed`), is silent on the
    // states (no `unknown_robot`), and the result is the in-process one.
    // The robot side reaches both services (peers do not route for each other).
    // (a keeps the session after the run: its claim is tested below.)
    let mut o = SimClientOptions { keep_session: true, ..client_options(rel, "r1", port, "lockstep") };
    o.endpoints.connect.extend(endpoints(port_b, false).connect);
    let remote = sim_client_command(&o).unwrap();
    assert!(remote.link.errors.is_empty(), "{:?}", remote.link);
    let refused = b.status().errors;
    assert!(
        refused.get("claimed") == Some(&1) && refused.len() == 1,
        "b refused the task once, nothing else: {refused:?}"
    );
    let mut sc = Scenario::new(task(rel), ControllerKind::Mpc, None).unwrap();
    let log = sc.run(None);
    let local = sc.summarize(&log);
    assert!(remote.summary.finished);
    assert_eq!((remote.summary.cycles, remote.summary.duration_s), (local.cycles, local.duration_s));

    // A claim heard long after a took the robot — here a forged one, from a peer, with the
    // earliest possible time — never ends a's running session (it only keeps others off).
    let mut ez = endpoints(port, false);
    ez.connect.extend(endpoints(port_b, false).connect);
    let z = open(&ez).unwrap();
    // (Later than the claim window after a's session for r1 began with the client's task.)
    std::thread::sleep(Duration::from_millis(1200));
    let forged = z.liveliness().declare_token("pathvel/claim/r1/0/1").wait().unwrap();
    assert!(eventually(|| b.owner_of("r1").as_deref() == Some("0")), "b hears the forged claim");
    std::thread::sleep(Duration::from_millis(1500));
    assert_eq!(a.robots(), vec!["r1".to_string()], "a keeps its robot");
    drop(forged);
    assert!(eventually(|| b.owner_of("r1").as_deref() == Some(id_a.as_str())));

    // a goes away: its claim ends, and b may take the robot.
    let c = Service::start(open(&endpoints(port_b, false)).unwrap(), "pathvel").unwrap();
    a.close();
    assert!(eventually(|| b.owner_of("r1").is_none()), "a's claim outlived it");
    b.add("r1", task(rel)).unwrap();
    assert!(eventually(|| c.owner_of("r1").as_deref() == Some(id_b.as_str())), "c never heard b's claim");

    // b and c take r2 at the same moment: one keeps it, the smaller id if both took it.
    let id_c = c.status().service_id;
    let (took_b, took_c) = std::thread::scope(|s| {
        let tb = s.spawn(|| b.add("r2", task(rel)).is_ok());
        let tc = s.spawn(|| c.add("r2", task(rel)).is_ok());
        (tb.join().unwrap(), tc.join().unwrap())
    });
    assert!(took_b || took_c);
    let serving = || [&b, &c].iter().filter(|s| s.robots().contains(&"r2".to_string())).count();
    assert!(eventually(|| serving() == 1), "r2 ends with {} services", serving());
    if took_b && took_c {
        let keeper = if b.robots().contains(&"r2".to_string()) { &id_b } else { &id_c };
        assert_eq!(keeper, id_b.as_str().min(id_c.as_str()), "the smaller id keeps the robot");
    }
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(serving(), 1, "still one service for r2");
}

/// Tagged messages as seen: (payload, attachment).
type Recorded = Arc<Mutex<Vec<(Vec<u8>, Vec<u8>)>>>;

/// Records the tagged session announcements on `key` (payload, attachment) — what an
/// eavesdropper can replay.
fn record_announcements(z: &zenoh::Session, key: &str) -> (Recorded, zenoh::pubsub::Subscriber<()>) {
    let seen: Recorded = Arc::default();
    let s = seen.clone();
    let sub = z
        .declare_subscriber(key.to_string())
        .callback(move |m| {
            if let Some(a) = m.attachment() {
                s.lock().unwrap().push((m.payload().to_bytes().into_owned(), a.to_bytes().into_owned()));
            }
        })
        .wait()
        .unwrap();
    (seen, sub)
}

/// An owner service `a` and a hot standby `b` sharing a cluster key, and the options of a
/// simulator client of `rel` as `robot` reaching both.
fn owner_and_standby(rel: &str, robot: &str, mode: &str) -> (Service, Service, SimClientOptions) {
    use pathvel::transport::auth::Secret;
    use pathvel::transport::service::ServiceOptions;
    let key = Secret::generate().unwrap();
    let opts = |standby| ServiceOptions { standby, cluster_key: Some(key.clone()), ..ServiceOptions::default() };
    let (port, port_b) = (free_port().unwrap(), free_port().unwrap());
    let a = Service::start_with(open(&endpoints(port, true)).unwrap(), "pathvel", opts(false)).unwrap();
    let mut eb = endpoints(port_b, true);
    eb.connect = endpoints(port, false).connect;
    let b = Service::start_with(open(&eb).unwrap(), "pathvel", opts(true)).unwrap();
    let mut o = client_options(rel, robot, port, mode);
    o.endpoints.connect.extend(endpoints(port_b, false).connect);
    (a, b, o)
}

/// A hot standby: the owner of a real-time robot ends mid-run; the standby (sharing the cluster
/// key, so it derives the owned session's secret) takes the robot over with the same session —
/// the client never puts its task again, gets tagged commands from the standby and finishes within
/// its torque limits.
#[test]
fn a_standby_takes_a_robot_over_when_its_owner_ends() {
    let rel = "models/tasks/wall_2link.toml";
    let (a, b, o) = owner_and_standby(rel, "rt", "realtime");
    let both = o.endpoints.clone();
    let z = open(&both).unwrap();
    let (announced, _rec) = record_announcements(&z, "pathvel/rt/session");
    std::thread::sleep(Duration::from_millis(300));
    let client = std::thread::spawn(move || sim_client_command(&o));
    assert!(eventually(|| a.robots() == vec!["rt".to_string()]));
    assert!(eventually(|| b.owner_of("rt").is_some()), "the standby never heard the owner's claim");
    assert!(b.robots().is_empty(), "a standby never takes a robot by itself");
    // A forged, untagged announcement of another session (and task) is ignored: the standby
    // continues the owner's verified one.
    let forged = serde_json::json!({
        "robot": "rt", "session": "forged0000000000", "task": "x", "controller": "mpc", "secret": null,
        "robot_side": serde_json::to_value(&RobotSession::new("x", task(rel)).unwrap().robot_side).unwrap(),
        "task_sha256": "0".repeat(64),
    });
    z.put("pathvel/rt/session", forged.to_string()).wait().unwrap();
    // The owner's own tagged announcement replayed as a `released` (both name the robot and the
    // session): not a release — the standby stays ready.
    assert!(eventually(|| !announced.lock().unwrap().is_empty()), "no tagged announcement");
    let (payload, tag) = announced.lock().unwrap()[0].clone();
    z.put("pathvel/rt/released", payload).attachment(tag).wait().unwrap();
    // The wall run takes ~2 s of wall clock: the owner ends at ~0.7 s.
    std::thread::sleep(Duration::from_millis(700));
    a.close();
    let r = client.join().unwrap().unwrap();
    let (s, l) = (&r.summary, &r.link);
    eprintln!("standby takeover: {l:?}");
    assert!(s.finished, "{s:?} {l:?}");
    assert!(s.max_torque_violation_nm <= 1e-6, "{} N m: {l:?}", s.max_torque_violation_nm);
    assert_eq!(l.task_puts, 1, "taken over, not put again: {l:?}");
    assert!(
        l.forged == 0 && !l.errors.contains_key("unknown_robot") && !l.errors.contains_key("stale_session"),
        "{l:?}"
    );
    // The client released its session at the end — to the standby, which ran the robot: the
    // owned session continued there (the release carried the tag of the secret b derived).
    let st = b.status();
    assert!(l.released && st.released == 1 && st.sessions == 0, "{st:?} {l:?}");
}

/// Twenty consecutive runs with one robot id, each from a fresh client: every one equals the
/// in-process run. Each client releases its session at the end, so the next client's task query
/// owns the robot at once (without the release the robot stayed owned until the session timeout
/// and the next query was refused `unauthorized`).
#[test]
fn twenty_consecutive_runs_with_one_robot_id_equal_in_process() {
    let rel = "models/tasks/inadmissible_2link.toml";
    let port = free_port().unwrap();
    let service = Service::start(open(&endpoints(port, true)).unwrap(), "pathvel").unwrap();
    let mut sc = Scenario::new(task(rel), ControllerKind::Mpc, None).unwrap();
    let log = sc.run(None);
    let local = sc.summarize(&log);
    for k in 0..20 {
        let remote = sim_client_command(&client_options(rel, "same", port, "lockstep")).unwrap();
        let (r, l) = (&remote.summary, &remote.link);
        assert!(l.errors.is_empty() && l.on_time == l.states && l.released, "run {k}: {l:?}");
        assert!(r.finished, "run {k}");
        assert_eq!(
            (r.cycles, r.duration_s, r.limited_cycles, r.inadmissible_cycles),
            (local.cycles, local.duration_s, local.limited_cycles, local.inadmissible_cycles),
            "run {k}"
        );
        assert_eq!(
            (r.max_torque_violation_nm, r.max_joint_error_rad, r.max_tangential_error_mm),
            (local.max_torque_violation_nm, local.max_joint_error_rad, local.max_tangential_error_mm),
            "run {k}"
        );
    }
    let st = service.status();
    assert_eq!((st.released, st.sessions, st.expired), (20, 0, 0), "{st:?}");
}

/// A hot standby beside the owner: a session its client released is not taken over when the
/// owner's claim ends a moment later (the `released` announcement comes first), though the
/// robot's last state is recent — not even when the session's own announcement is replayed.
#[test]
fn a_standby_does_not_take_over_a_released_session() {
    let (a, b, o) = owner_and_standby("models/tasks/inadmissible_2link.toml", "rr", "lockstep");
    let z = open(&o.endpoints).unwrap();
    let (announced, _rec) = record_announcements(&z, "pathvel/rr/session");
    std::thread::sleep(Duration::from_millis(300));
    let r = sim_client_command(&o).unwrap();
    assert!(r.summary.finished && r.link.released, "{:?}", r.link);
    assert_eq!(a.status().released, 1);
    // An eavesdropper replays the released session's tagged announcement before the owner's
    // claim ends: the standby remembers the release and does not take that session over.
    let (payload, tag) = announced.lock().unwrap().last().cloned().expect("a tagged announcement");
    z.put("pathvel/rr/session", payload).attachment(tag).wait().unwrap();
    assert!(eventually(|| b.owner_of("rr").is_none()), "the owner's claim outlived the release");
    std::thread::sleep(Duration::from_millis(500));
    assert!(b.robots().is_empty(), "the standby took over a released session: {:?}", b.status());
}
