//! The `pathvel` command: parses arguments and calls into the library.

use clap::{Args, Parser, Subcommand};
use pathvel::commands::{client, dynamics, identify, plan, serve, simulate, tune};
use pathvel::control::InadmissiblePolicy;
use pathvel::model::ModelStore;
use pathvel::output::tables::{ClientReportText, Files, IdentTable, PlanLine, SummaryTable, SweepTable, TuneTable};
use pathvel::plan::socp::SocpSolver;
use pathvel::plan::Method;
use pathvel::task::ControllerKind;
use pathvel::transport::service::{Endpoints, ServiceOptions, Tls};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "pathvel", version, about = "Predictive path-velocity control of robot manipulators")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Rigid-body dynamics of a model at one state: tau, M, bias, gravity, tool pose, J.
    Dynamics(DynamicsArgs),
    /// Offline time-optimal plan of a task (SOCP, reachability or shooting).
    Plan(PlanArgs),
    /// Closed-loop run on the embedded simulator (true robot, walls, sensors).
    Simulate(SimulateArgs),
    /// Closed-loop MPC runs over several horizons K: solve times, violations, duration, error.
    TuneHorizon(TuneArgs),
    /// The pathvel service over Zenoh (embedded peer, no router needed).
    Serve(ServeArgs),
    /// The embedded simulator as a Zenoh client of a running service.
    SimClient(SimClientArgs),
    /// Service and simulator client in one process over loopback Zenoh.
    Demo(DemoArgs),
    /// Identifies the dynamic model on the simulated robot (Cahill's experiments and fit).
    Identify(IdentifyArgs),
    /// What a task asks of its robot: path length, start joints, peak speeds and torques against
    /// the limits, warnings.
    Check(CheckArgs),
}

#[derive(Args)]
struct CheckArgs {
    #[command(flatten)]
    task: TaskArg,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

/// `--task FILE`.
#[derive(Args)]
struct TaskArg {
    /// Task file (TOML).
    #[arg(long)]
    task: PathBuf,
}

/// `--json` and `--out DIR`.
#[derive(Args)]
struct OutputArgs {
    /// Print the JSON summary.
    #[arg(long)]
    json: bool,
    /// Output folder for the CSV and PNG files.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// `--connect EP`, `--prefix P`: where a client finds the service.
#[derive(Args)]
struct ClientArgs {
    /// Zenoh endpoint of the service or a router (repeatable; default tcp/127.0.0.1:7447 without
    /// --zenoh-config; with one, the file's endpoints).
    #[arg(long)]
    connect: Vec<String>,
    /// A Zenoh configuration file (JSON5): its keys win over the embedded defaults; --connect and
    /// --zenoh-mode win over its own (e.g. models/deploy/peer-via-router.json5).
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// Key prefix.
    #[arg(long, default_value = "pathvel")]
    prefix: String,
    /// Zenoh mode: peer (default; straight to the service) or client (through a router).
    #[arg(long)]
    zenoh_mode: Option<String>,
    #[command(flatten)]
    tls: TlsArgs,
}

/// TLS for `tls/…` endpoints (Zenoh's TLS link, rustls).
#[derive(Args)]
struct TlsArgs {
    /// CA certificate (PEM) that the other side's certificate must chain to.
    #[arg(long)]
    tls_ca: Option<PathBuf>,
    /// This side's certificate (PEM): the listener's, and the client's for mutual TLS.
    #[arg(long, requires = "tls_key")]
    tls_cert: Option<PathBuf>,
    /// This side's private key (PEM).
    #[arg(long, requires = "tls_cert")]
    tls_key: Option<PathBuf>,
    /// Mutual TLS: a listener accepts only peers whose certificate chains to --tls-ca, and a
    /// connecting side presents its --tls-cert (set it on both sides).
    #[arg(long, requires = "tls_ca")]
    mtls: bool,
}

impl TlsArgs {
    fn tls(self) -> Option<Tls> {
        let ca = self.tls_ca?;
        Some(Tls { ca, cert: self.tls_cert.zip(self.tls_key), mtls: self.mtls })
    }
}

#[derive(Args)]
struct IdentifyArgs {
    #[command(flatten)]
    task: TaskArg,
    #[command(flatten)]
    output: OutputArgs,
}

#[derive(Args)]
struct ServeArgs {
    /// A task to serve from the start: FILE or FILE=ROBOT (robot id default: the task's name). Repeatable.
    #[arg(long)]
    task: Vec<String>,
    /// Zenoh endpoint to listen on (repeatable; `none`: do not listen). Default
    /// tcp/127.0.0.1:7447 unless --connect or --zenoh-config says where to be.
    #[arg(long)]
    listen: Vec<String>,
    /// Zenoh endpoint to connect to (repeatable).
    #[arg(long)]
    connect: Vec<String>,
    /// Zenoh configuration file (JSON5) to start from.
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// Key prefix.
    #[arg(long, default_value = "pathvel")]
    prefix: String,
    /// Zenoh mode: peer (default, the embedded case) or client (through a router).
    #[arg(long)]
    zenoh_mode: Option<String>,
    #[command(flatten)]
    tls: TlsArgs,
    /// Folder of the URDF models that tasks sent over Zenoh name (`model.urdf = "ur5.urdf"`);
    /// default: the shipped models, built into the binary.
    #[arg(long)]
    models: Option<PathBuf>,
    /// Deprecated (kept for scripts): the model folder is this folder's parent.
    #[arg(long, hide = true)]
    task_base: Option<PathBuf>,
    /// Most robots with a session; more are refused with `capacity`.
    #[arg(long, default_value_t = 64)]
    max_robots: usize,
    /// A session without a state for this long [s] is closed (0: never).
    #[arg(long, default_value_t = 60.0)]
    session_timeout: f64,
    /// Planning worker threads.
    #[arg(long, default_value_t = 2)]
    planners: usize,
    /// Most tasks waiting for a planner; more are refused with `busy`.
    #[arg(long, default_value_t = 16)]
    plan_queue: usize,
    /// Run owned sessions only: tasks must come as queries (a put is refused `unauthorized`).
    #[arg(long)]
    require_owner: bool,
    /// Controller threads shared by all robots (default: one per core); 0: one thread per robot.
    #[arg(long)]
    controller_threads: Option<usize>,
    /// Hot standby: plan the tasks of robots other services on the prefix own, and take a robot
    /// over (same session id) when its owner's liveliness ends.
    #[arg(long)]
    standby: bool,
    /// A file holding 64 hex digits: owned sessions' secrets are derived from it, so services
    /// sharing it can take over each other's owned sessions (`--standby`).
    #[arg(long, value_name = "FILE")]
    cluster_key: Option<PathBuf>,
}

#[derive(Args)]
struct SimClientArgs {
    #[command(flatten)]
    task: TaskArg,
    /// Robot id.
    #[arg(long)]
    robot: String,
    /// lockstep (each step waits for its command) or realtime (steps on the clock; late commands
    /// bridged by the last plan; a watchdog stops the robot when commands stop coming).
    #[arg(long, default_value = "lockstep")]
    mode: String,
    /// Leave the session on the service after the run (its status stays queryable and the robot
    /// id owned until the service's --session-timeout); by default the client releases it.
    #[arg(long)]
    keep_session: bool,
    #[command(flatten)]
    client: ClientArgs,
    #[command(flatten)]
    output: OutputArgs,
}

#[derive(Args)]
struct DemoArgs {
    /// Task file (TOML).
    #[arg(long, default_value = "models/tasks/wall_2link.toml")]
    task: PathBuf,
    /// Output folder for sim.csv and the figures.
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// Print the JSON summary.
    #[arg(long)]
    json: bool,
    /// lockstep (deterministic: equals the in-process `simulate`) or realtime.
    #[arg(long, default_value = "lockstep")]
    mode: String,
}

#[derive(Args)]
struct TuneArgs {
    #[command(flatten)]
    task: TaskArg,
    /// Comma-separated horizons K.
    #[arg(long, value_delimiter = ',', default_value = "1,2,5,10,20,40")]
    horizons: Vec<usize>,
    /// Comma-separated linearisations (first_order, zero_order), each run at every horizon.
    #[arg(long, value_delimiter = ',', default_value = "first_order,zero_order", value_parser = parse_linearization)]
    linearizations: Vec<pathvel::mpc::Linearization>,
    #[command(flatten)]
    output: OutputArgs,
}

fn parse_linearization(s: &str) -> Result<pathvel::mpc::Linearization, String> {
    match s {
        "first_order" => Ok(pathvel::mpc::Linearization::FirstOrder),
        "zero_order" => Ok(pathvel::mpc::Linearization::ZeroOrder),
        other => Err(format!("unknown linearization \"{other}\" (first_order, zero_order)")),
    }
}

#[derive(Args)]
struct SimulateArgs {
    #[command(flatten)]
    task: TaskArg,
    /// nominal | pvc | mpc | robust.
    #[arg(long, default_value = "pvc")]
    controller: ControllerKind,
    /// Runs several controllers on the task and prints one table (e.g. nominal,pvc,mpc,robust).
    #[arg(long, value_delimiter = ',')]
    compare: Option<Vec<ControllerKind>>,
    /// MPC horizon K in stages (overrides the task's `controller.horizon`).
    #[arg(long)]
    horizon: Option<usize>,
    /// PVC's policy for inadmissible limits: least_violation | decelerate (overrides the task).
    #[arg(long)]
    inadmissible: Option<InadmissiblePolicy>,
    /// Perturbs the true robot's initial joints by up to EPS rad each (uniform, seeded by --seed).
    #[arg(long, value_name = "EPS")]
    perturb: Option<f64>,
    /// Seed of --perturb.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    output: OutputArgs,
}

#[derive(Args)]
struct PlanArgs {
    #[command(flatten)]
    task: TaskArg,
    /// Grid intervals N (overrides planner.grid).
    #[arg(long)]
    grid: Option<usize>,
    /// socp | reach | shoot (overrides planner.method).
    #[arg(long)]
    method: Option<Method>,
    /// γ1, weight of the thermal energy (socp).
    #[arg(long)]
    gamma_energy: Option<f64>,
    /// γ2, weight of the torque variation (socp).
    #[arg(long)]
    gamma_rate: Option<f64>,
    /// Sample period of reference.csv \[s\] (default: the task's control period).
    #[arg(long)]
    sample_period: Option<f64>,
    /// Write the time/energy trade-off curve (CSV + PNG) instead of one plan.
    #[arg(long)]
    sweep_energy: bool,
    /// Place the grid's intervals where a first time-optimal pass has its σ̈ change fast
    /// (overrides planner.adapt_grid)
    #[arg(long)]
    adapt_grid: bool,
    /// banded | clarabel: the SOCP's solver (overrides planner.socp_solver).
    #[arg(long)]
    socp_solver: Option<SocpSolver>,
    /// constant | linear: σ̈ constant per interval (toppra's scheme) or linear with every limit
    /// certified along each interval (overrides planner.profile).
    #[arg(long)]
    profile: Option<pathvel::plan::Profile>,
    /// Plan for the task's simulated robot (masses × model.mass_scale, plant friction) within the
    /// full limits: the oracle of the closed-loop summaries.
    #[arg(long)]
    plant: bool,
    #[command(flatten)]
    output: OutputArgs,
}

#[derive(Args)]
struct DynamicsArgs {
    /// URDF model file.
    #[arg(long)]
    model: PathBuf,
    /// Tool link (default: the leaf of the chain).
    #[arg(long)]
    tool: Option<String>,
    /// Joint positions, comma separated \[rad or m\].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true)]
    q: Vec<f64>,
    /// Joint velocities (default zeros).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    qd: Option<Vec<f64>>,
    /// Joint accelerations (default zeros).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    qdd: Option<Vec<f64>>,
    /// External force (and moment) on the tool, world axes: fx,fy,fz[,mx,my,mz] [N, N m].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    force: Option<Vec<f64>>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

fn progress() -> bool {
    std::io::stderr().is_terminal()
}

/// Prints `value` as pretty JSON.
fn print_json(value: &impl Serialize) -> Result<(), String> {
    println!("{}", serde_json::to_string_pretty(value).map_err(|e| e.to_string())?);
    Ok(())
}

/// A summary with `extra` keys added at the top level.
fn with_keys(value: &impl Serialize, extra: &[(&str, serde_json::Value)]) -> Result<serde_json::Value, String> {
    let mut v = serde_json::to_value(value).map_err(|e| e.to_string())?;
    for (k, x) in extra {
        v[*k] = x.clone();
    }
    Ok(v)
}

fn to_value(value: &impl Serialize) -> Result<serde_json::Value, String> {
    serde_json::to_value(value).map_err(|e| e.to_string())
}

fn identify_verb(a: IdentifyArgs) -> Result<(), String> {
    let r = identify::identify_command(&a.task.task, a.output.out.as_deref(), progress())?;
    if a.output.json {
        return print_json(&r);
    }
    print!("{}", IdentTable(&r));
    Ok(())
}

fn serve_verb(a: ServeArgs) -> Result<(), String> {
    let listen: Vec<String> = if a.listen.is_empty() {
        if a.connect.is_empty() && a.zenoh_config.is_none() {
            vec![pathvel::transport::service::DEFAULT_ENDPOINT.into()]
        } else {
            Vec::new()
        }
    } else {
        a.listen.iter().filter(|e| e.as_str() != "none").cloned().collect()
    };
    let o = serve::ServeOptions {
        tasks: a.task,
        endpoints: Endpoints {
            listen: listen.clone(),
            connect: a.connect,
            config_file: a.zenoh_config.clone(),
            mode: a.zenoh_mode,
            tls: a.tls.tls(),
        },
        prefix: a.prefix.clone(),
        service: ServiceOptions {
            models: match (a.models, a.task_base) {
                (Some(d), _) => ModelStore::Dir(d),
                (None, Some(b)) => {
                    ModelStore::Dir(b.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("..")))
                }
                (None, None) => ModelStore::Builtin,
            },
            max_robots: a.max_robots,
            session_timeout: if a.session_timeout.is_finite() && a.session_timeout >= 0.0 {
                std::time::Duration::from_secs_f64(a.session_timeout.min(7.0 * 24.0 * 3600.0 + 1.0))
            } else {
                return Err(format!(
                    "--session-timeout must be a non-negative number of seconds, got {}",
                    a.session_timeout
                ));
            },
            planners: a.planners,
            plan_queue: a.plan_queue,
            require_owner: a.require_owner,
            controller_threads: a.controller_threads.unwrap_or(ServiceOptions::default().controller_threads),
            standby: a.standby,
            cluster_key: match &a.cluster_key {
                None => None,
                Some(f) => Some(read_cluster_key(f)?),
            },
        },
    };
    let service = serve::serve_command(&o)?;
    eprintln!(
        "pathvel serve: prefix {}, listening on {}, robots [{}] (put a task on {}/<robot>/task for more; Ctrl-C ends)",
        a.prefix,
        match (&listen[..], &a.zenoh_config) {
            ([], Some(f)) => format!("what {} says", f.display()),
            ([], None) => "nothing (connecting)".to_string(),
            (l, _) => l.join(", "),
        },
        service.robots().join(", "),
        a.prefix
    );
    loop {
        std::thread::park();
    }
}

fn print_client_report(r: &pathvel::transport::client::SimClientReport, json: bool) -> Result<(), String> {
    if json {
        return print_json(&with_keys(
            &r.summary,
            &[("files", serde_json::json!(r.files)), ("link", to_value(&r.link)?)],
        )?);
    }
    print!("{}", ClientReportText(r));
    Ok(())
}

fn sim_client_verb(a: SimClientArgs) -> Result<(), String> {
    let o = client::SimClientOptions {
        task: a.task.task,
        robot: a.robot,
        prefix: a.client.prefix,
        endpoints: Endpoints {
            listen: Vec::new(),
            connect: if a.client.connect.is_empty() && a.client.zenoh_config.is_none() {
                vec![pathvel::transport::service::DEFAULT_ENDPOINT.to_string()]
            } else {
                a.client.connect
            },
            config_file: a.client.zenoh_config,
            mode: a.client.zenoh_mode,
            tls: a.client.tls.tls(),
        },
        out: a.output.out,
        progress: progress(),
        mode: a.mode,
        keep_session: a.keep_session,
    };
    let r = client::sim_client_command(&o)?;
    print_client_report(&r, a.output.json)
}

fn demo_verb(a: DemoArgs) -> Result<(), String> {
    let r = client::demo_command(&a.task, Some(a.out), progress(), &a.mode)?;
    print_client_report(&r, a.json)
}

fn tune_verb(a: TuneArgs) -> Result<(), String> {
    let opts = tune::TuneOptions {
        task: a.task.task,
        horizons: a.horizons,
        linearizations: a.linearizations,
        out: a.output.out,
        progress: progress(),
    };
    let (rows, files) = tune::tune_horizon_command(&opts)?;
    if a.output.json {
        return print_json(&serde_json::json!({ "runs": rows, "files": files }));
    }
    print!("{}{}", TuneTable(&rows), Files(&files));
    Ok(())
}

fn simulate_verb(a: SimulateArgs) -> Result<(), String> {
    let opts = simulate::SimulateOptions {
        task: a.task.task,
        controller: a.controller,
        policy: a.inadmissible,
        horizon: a.horizon,
        out: a.output.out,
        progress: progress(),
        perturb: a.perturb.map(|e| (e, a.seed)),
    };
    if let Some(kinds) = &a.compare {
        let c = simulate::compare_command(&opts, kinds)?;
        // The controllers that could not run the task are named on stderr; the others' results stand.
        for f in &c.failed {
            eprintln!("not run: {f}");
        }
        if a.output.json {
            print_json(&c.rows)?;
        } else {
            print!("{}{}", SummaryTable(&c.rows), Files(&c.files));
        }
        if !c.failed.is_empty() {
            return Err(format!("{} of {} controllers did not run (above)", c.failed.len(), kinds.len()));
        }
        return Ok(());
    }
    let (summary, files, robust) = simulate::simulate_run(&opts)?;
    if a.output.json {
        let mut extra = vec![("files", serde_json::json!(files))];
        if let Some(d) = robust {
            extra.push(("robust", to_value(&d)?));
        }
        return print_json(&with_keys(&summary, &extra)?);
    }
    print!("{}{}", SummaryTable(&[summary]), Files(&files));
    Ok(())
}

fn check_verb(a: CheckArgs) -> Result<(), String> {
    let r = pathvel::commands::check::check_command(&a.task.task)?;
    if a.json {
        return print_json(&r);
    }
    println!(
        "{}: {} joints, path length {:.4} ({}), plan {} in {:.4} s",
        r.task,
        r.joints,
        r.path_length,
        if r.cartesian { "Cartesian, m" } else { "joint space" },
        r.plan_status,
        r.plan_duration_s
    );
    let q: Vec<String> = r.q_start.iter().map(|x| format!("{x:.4}")).collect();
    let how = if r.cartesian { "inverse kinematics on q_init's branch" } else { "the joint path at its start" };
    println!("start joints ({how}): [{}]", q.join(", "));
    if let Some(v) = r.peak_tool_speed_m_s {
        let lim = r.tool_speed_limit_m_s.map_or("none".to_string(), |l| format!("{l}"));
        println!("peak tool speed {v:.4} m/s (limit {lim})");
    }
    let opt = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.3}"));
    println!(
        "{:<22} {:>9} {:>20} {:>20} {:>9} {:>7} {:>7} {:>9} {:>7}",
        "joint", "q_start", "q along path", "position limits", "peak q̇", "limit", "URDF", "peak τ", "limit"
    );
    for j in &r.joint {
        let lims = j.position_limits.map_or("-".to_string(), |[a, b]| format!("[{a:.3}, {b:.3}]"));
        println!(
            "{:<22} {:>9.4} {:>20} {:>20} {:>9.3} {:>7} {:>7} {:>9.3} {:>7.2}",
            j.name,
            j.q_start,
            format!("[{:.3}, {:.3}]", j.q_range[0], j.q_range[1]),
            lims,
            j.peak_speed,
            opt(j.speed_limit),
            opt(j.urdf_speed_limit),
            j.peak_torque,
            j.torque_limit
        );
    }
    for w in &r.warnings {
        println!("warning: {w}");
    }
    Ok(())
}

fn plan_verb(a: PlanArgs) -> Result<(), String> {
    let opts = plan::PlanOptions {
        task: a.task.task,
        grid: a.grid,
        method: a.method,
        gamma_energy: a.gamma_energy,
        gamma_rate: a.gamma_rate,
        out: a.output.out,
        sample_period: a.sample_period,
        plant: a.plant,
        adapt_grid: a.adapt_grid,
        socp_solver: a.socp_solver,
        profile: a.profile,
    };
    if a.sweep_energy {
        let (points, files) = plan::sweep_energy_command(&opts)?;
        if a.output.json {
            return print_json(&serde_json::json!({ "sweep": points, "files": files }));
        }
        print!("{}{}", SweepTable(&points), Files(&files));
        return Ok(());
    }
    let (summary, _) = plan::plan_command(&opts)?;
    if a.output.json {
        return print_json(&summary);
    }
    print!("{}", PlanLine(&summary));
    Ok(())
}

fn dynamics_verb(a: DynamicsArgs) -> Result<(), String> {
    let report = dynamics::dynamics_command(
        &a.model,
        a.tool.as_deref(),
        &a.q,
        a.qd.as_deref(),
        a.qdd.as_deref(),
        a.force.as_deref(),
    )?;
    if a.json {
        return print_json(&report);
    }
    print!("{report}");
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Dynamics(a) => dynamics_verb(a),
        Command::Plan(a) => plan_verb(a),
        Command::Check(a) => check_verb(a),
        Command::Simulate(a) => simulate_verb(a),
        Command::TuneHorizon(a) => tune_verb(a),
        Command::Serve(a) => serve_verb(a),
        Command::SimClient(a) => sim_client_verb(a),
        Command::Demo(a) => demo_verb(a),
        Command::Identify(a) => identify_verb(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The `--cluster-key` file: 64 hex digits (surrounding whitespace allowed), at most 1 KiB.
fn read_cluster_key(file: &std::path::Path) -> Result<pathvel::transport::auth::Secret, String> {
    let meta = std::fs::metadata(file).map_err(|e| format!("--cluster-key {}: cannot read: {e}", file.display()))?;
    if meta.len() > 1024 {
        return Err(format!("--cluster-key {}: {} bytes, expected 64 hex digits", file.display(), meta.len()));
    }
    let text =
        std::fs::read_to_string(file).map_err(|e| format!("--cluster-key {}: cannot read: {e}", file.display()))?;
    pathvel::transport::auth::Secret::parse(text.trim()).ok_or_else(|| {
        format!("--cluster-key {}: expected 64 hex digits (e.g. `openssl rand -hex 32`)", file.display())
    })
}
