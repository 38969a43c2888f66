//! `pathvel sim-client` and `pathvel demo`: the embedded simulator as a Zenoh client of a
//! running service (lock-step or real time), and both in one process.

use crate::model::read_capped;
use crate::output::sim::write_outputs;
use crate::setup;
use crate::task::validate::MAX_TASK_BYTES;
use crate::task::Task;
use std::path::{Path, PathBuf};

/// What `pathvel sim-client` (and the client half of `pathvel demo`) does.
#[derive(Debug, Clone)]
pub struct SimClientOptions {
    /// Task file (sent to the service as TOML text).
    pub task: PathBuf,
    /// Robot id.
    pub robot: String,
    /// Key prefix.
    pub prefix: String,
    /// Zenoh endpoints of the client (connect to the service).
    pub endpoints: crate::transport::service::Endpoints,
    /// Output folder for sim.csv and the figures.
    pub out: Option<PathBuf>,
    /// Show progress on stderr.
    pub progress: bool,
    /// `lockstep` or `realtime` ([`crate::transport::client::Mode::parse`]).
    pub mode: String,
    /// Leave the session on the service after the run (else it is released: the robot id is
    /// free for the next client at once).
    pub keep_session: bool,
}

/// Runs the embedded simulator against a pathvel service over Zenoh. Lock-step: each state
/// waits for the command answering it, so the run equals the in-process `simulate`. Real time:
/// the loop runs on the wall clock, late commands are bridged by the last plan and a watchdog
/// stops the robot when commands stop coming (see [`crate::transport::client`]).
///
/// # Errors
/// A message for an unreadable task, a Zenoh failure or a service that does not answer.
pub fn sim_client_command(o: &SimClientOptions) -> Result<crate::transport::client::SimClientReport, String> {
    use crate::sim::closed_loop::{self, Clock, SimulatedClock, WallClock};
    use crate::transport::client::{Guard, Link, Mode, RemoteController, SimClientReport};
    let file = o.task.display().to_string();
    let text = read_capped(&o.task, MAX_TASK_BYTES).map_err(|e| format!("{file}: {e}"))?;
    let task = Task::from_toml(&text, &file, o.task.parent().unwrap_or(Path::new("."))).map_err(|e| e.to_string())?;
    let kind = crate::transport::session::controller_kind(&task)?;
    let plan = setup::plan_for(&task)?;
    let (impedance, q0) = setup::impedance_for(&task)?;
    // The full world-frame force (3 entries are accepted for every task).
    let force_dims = 3;
    let brake = setup::brake_for(&plan);
    let settings = setup::loop_settings(&task);
    let period = settings.period;
    let mode = Mode::parse(&o.mode, period)?;
    let mut robot = setup::robot_side(&task, &impedance, Box::new(impedance.clone()));
    let mut plant = setup::plant_for(&task, &q0);
    let guard = Guard::new(Box::new(impedance), &task.limits.torque, brake, period);
    let z = crate::transport::service::open(&o.endpoints)?;
    let wait = std::time::Duration::from_secs(10);
    let link = Link { prefix: o.prefix.clone(), robot: o.robot.clone(), force_dims, mode, end: task.path.range().1 };
    let mut wire_text = remote_task_text(&text)?;
    if task.raw.model.identified.is_some() {
        wire_text = with_identified_scale(&wire_text, task.identified_scale)?;
    }
    let mut remote = RemoteController::connect(z, &link, &wire_text, guard, wait)?;
    // The law the session asks for: the task's impedance, or computed torque with the gains
    // the service's robust design chose.
    match remote.robot_side().law.as_str() {
        "impedance" => {}
        "computed_torque" => {
            let law = computed_torque_law(&task, remote.robot_side())?;
            robot.law = Box::new(law.clone());
            remote.set_guard_law(Box::new(law));
        }
        other => {
            return Err(format!("the session asks for robot-side law \"{other}\", which this client does not run"))
        }
    }
    let mut clock: Box<dyn Clock> =
        if matches!(mode, Mode::Realtime { .. }) { Box::new(WallClock::new(period)) } else { Box::new(SimulatedClock) };
    let max = settings.max_time;
    let mut show = |t: f64| eprint!("\r{} over Zenoh ({}): t = {t:6.2} s (max {max:.1} s)", kind, o.robot);
    let progress: Option<&mut dyn FnMut(f64)> = if o.progress { Some(&mut show) } else { None };
    let log = closed_loop::run(&mut remote, &mut plant, &mut robot, &settings, clock.as_mut(), progress);
    if o.progress {
        eprintln!();
    }
    // The robot id is free for the next run at once (else only after the session timeout).
    if o.keep_session {
        remote.keep_session();
    } else if let Err(e) = remote.release() {
        eprintln!("warning: {e} (the service ends the session after its --session-timeout)");
    }
    let oracle = setup::oracle_for(&task).ok();
    let summary = setup::summary(&task, kind, &plan, oracle.as_ref(), &log);
    let files = match &o.out {
        Some(dir) => write_outputs(dir, &task, &plan, None, &log, &kind.to_string())?,
        None => Vec::new(),
    };
    let mut link = remote.stats.clone();
    link.overruns = clock.overruns();
    Ok(SimClientReport { summary, files, link })
}

/// The computed-torque law of a `robust` session: along the task's joint path (tabulated as the
/// service's controller tabulates it) with the session's gains.
///
/// # Errors
/// Gains missing, of the wrong length or not finite and positive.
fn computed_torque_law(
    task: &Task,
    side: &crate::transport::wire::RobotSideMsg,
) -> Result<crate::robust::law::JointTracking, String> {
    use crate::robust::law::{JointTracking, LawKind};
    let n = task.model.n_dof();
    let gains = |g: &Option<Vec<f64>>, name: &str| match g {
        Some(v) if v.len() == n && v.iter().all(|x| x.is_finite() && *x > 0.0 && *x <= 1e6) => Ok(v.clone()),
        _ => Err(format!("the session's computed-torque `{name}` must be {n} numbers in (0, 1e6], got {g:?}")),
    };
    let (kp, kv) = (gains(&side.kp, "kp")?, gains(&side.kv, "kv")?);
    let path: std::sync::Arc<dyn crate::path::JointPath> =
        std::sync::Arc::new(crate::path::TabulatedPath::new(task.path.as_ref(), crate::robust::PATH_SEGMENTS));
    Ok(JointTracking::new(task.model.clone(), path, LawKind::ComputedTorque, kp, kv))
}

/// A task's text as it is sent to a service: `model.urdf` reduced to its file name (a service
/// finds models by name in its model directory, never by a path of the client's machine).
///
/// # Errors
/// A message when the text is not a TOML table with a `model.urdf` string.
pub fn remote_task_text(text: &str) -> Result<String, String> {
    let mut t: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
    let model = t.get_mut("model").and_then(|m| m.as_table_mut()).ok_or("the task has no [model] table")?;
    let urdf = model.get("urdf").and_then(|u| u.as_str()).ok_or("the task has no model.urdf")?;
    let name = Path::new(urdf).file_name().and_then(|n| n.to_str()).ok_or("model.urdf has no file name")?;
    model.insert("urdf".into(), toml::Value::String(name.to_string()));
    toml::to_string(&t).map_err(|e| e.to_string())
}

/// A task's wire text with its `model.identified` report replaced by the scale read from it
/// (`model.identified_mass_scale`): a service reads no files a remote task names.
///
/// # Errors
/// A message when the text is not a TOML table with a `[model]` table.
pub fn with_identified_scale(text: &str, scale: f64) -> Result<String, String> {
    let mut t: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
    let model = t.get_mut("model").and_then(|m| m.as_table_mut()).ok_or("the task has no [model] table")?;
    model.remove("identified");
    model.insert("identified_mass_scale".into(), toml::Value::Float(scale));
    toml::to_string(&t).map_err(|e| e.to_string())
}

/// A free TCP port on the loopback interface (for the demo's embedded service).
pub fn free_port() -> Result<u16, String> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(|e| format!("no free port: {e}"))?;
    l.local_addr().map(|a| a.port()).map_err(|e| e.to_string())
}

/// `pathvel demo`: the service and the simulator client in one process over loopback Zenoh.
///
/// # Errors
/// As [`sim_client_command`], and when the service cannot start.
pub fn demo_command(
    task: &Path,
    out: Option<PathBuf>,
    progress: bool,
    mode: &str,
) -> Result<crate::transport::client::SimClientReport, String> {
    use crate::model::ModelStore;
    use crate::transport::service::{open, Endpoints, Service, ServiceOptions};
    let port = free_port()?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    // The service offers the models of the task's own model folder.
    let local = Task::from_file(task).map_err(|e| e.to_string())?;
    let urdf = local.model.source.clone().unwrap_or_default();
    let opts = ServiceOptions { models: ModelStore::around(&urdf), ..ServiceOptions::default() };
    let z = open(&Endpoints::listen_on(&endpoint))?;
    let _service = Service::start_with(z, "pathvel", opts)?;
    let o = SimClientOptions {
        task: task.to_path_buf(),
        robot: "demo".into(),
        prefix: "pathvel".into(),
        endpoints: Endpoints::connect_to(&endpoint),
        out,
        progress,
        mode: mode.into(),
        keep_session: false,
    };
    sim_client_command(&o)
}
