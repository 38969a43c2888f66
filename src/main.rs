//! The `pathvel` command: parses arguments and calls into the library.

use clap::{Parser, Subcommand};
use nalgebra::Vector3;
use pathvel::commands::{PlanOptions, SimulateOptions, TuneOptions};
use pathvel::dynamics::Wrench;
use pathvel::model::RobotModel;
use pathvel::plan::Method;
use pathvel::pvc::InadmissiblePolicy;
use pathvel::sim::scenario::ControllerKind;
use std::path::PathBuf;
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
}

#[derive(clap::Args)]
struct IdentifyArgs {
    /// Task file (TOML): the model, the true robot and `[identify]` settings.
    #[arg(long)]
    task: PathBuf,
    /// Output folder for identify.csv, identified.json and identify_torques.png.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the JSON summary.
    #[arg(long)]
    json: bool,
}

fn identify(args: IdentifyArgs) -> Result<(), String> {
    use std::io::IsTerminal;
    let r = pathvel::commands::identify_command(&args.task, args.out.as_deref(), std::io::stderr().is_terminal())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?);
        return Ok(());
    }
    println!("{:<22} {:>12} {:>12} {:>12}", "base parameter", "identified", "robot", "model");
    for b in &r.base_parameters {
        println!("{:<22} {:>12.5} {:>12.5} {:>12.5}", b.name, b.identified, b.plant, b.model);
    }
    println!("mass scale: identified {:.4}, robot {:.4}", r.mass_scale_identified, r.mass_scale_plant);
    let e: Vec<String> = r.validation_rms_error.iter().map(|x| format!("{:.2} %", 100.0 * x)).collect();
    println!(
        "validation torque RMS error per joint: {} (all joints: {:.2} %)",
        e.join(", "),
        100.0 * r.validation_rms_error_total
    );
    for f in &r.files {
        println!("wrote {f}");
    }
    Ok(())
}

#[derive(clap::Args)]
struct ServeArgs {
    /// A task to serve from the start: FILE or FILE=ROBOT (robot id default: the task's name). Repeatable.
    #[arg(long)]
    task: Vec<String>,
    /// Zenoh endpoint to listen on (repeatable).
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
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
    /// Folder that relative paths in tasks put over Zenoh resolve against.
    #[arg(long, default_value = "models/tasks")]
    task_base: PathBuf,
}

#[derive(clap::Args)]
struct SimClientArgs {
    /// Task file (TOML), sent to the service.
    #[arg(long)]
    task: PathBuf,
    /// Robot id.
    #[arg(long)]
    robot: String,
    /// lockstep (each step waits for its command) or realtime (steps on the clock; late commands
    /// bridged by the last plan; a watchdog stops the robot when commands stop coming).
    #[arg(long, default_value = "lockstep")]
    mode: String,
    /// Zenoh endpoint of the service (repeatable).
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    connect: Vec<String>,
    /// Key prefix.
    #[arg(long, default_value = "pathvel")]
    prefix: String,
    /// Print the JSON summary.
    #[arg(long)]
    json: bool,
    /// Output folder for sim.csv and the figures.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(clap::Args)]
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

fn print_client_report(r: &pathvel::commands::SimClientReport, json: bool) -> Result<(), String> {
    if json {
        let mut v = serde_json::to_value(&r.summary).map_err(|e| e.to_string())?;
        v["files"] = serde_json::json!(r.files);
        v["link"] = serde_json::to_value(&r.link).map_err(|e| e.to_string())?;
        println!("{}", serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?);
    } else {
        print!("{}", pathvel::commands::summary_table(std::slice::from_ref(&r.summary)));
        let l = &r.link;
        println!(
            "(solve times are round trips over Zenoh) {}: {} states, {} on time, {} late, {} bridged, {} braked, {} overruns, task put {}x",
            l.mode, l.states, l.on_time, l.late, l.bridged, l.braked, l.overruns, l.task_puts
        );
        for o in &l.outages {
            let s = |x: Option<f64>| x.map_or("never".to_string(), |v| format!("{v:.3} s"));
            println!("outage from {:.3} s: stopped {}, commands again {}", o.start_s, s(o.stopped_s), s(o.end_s));
        }
        for (kind, n) in &l.errors {
            println!("service errors {kind}: {n}");
        }
        for e in l.first_errors.iter().take(5) {
            println!("  e.g. {e}");
        }
        for f in &r.files {
            println!("wrote {f}");
        }
    }
    Ok(())
}

fn serve(args: ServeArgs) -> Result<(), String> {
    use pathvel::transport::service::{open, Endpoints, Service};
    let e = Endpoints { listen: args.listen.clone(), connect: args.connect, config_file: args.zenoh_config };
    let z = open(&e)?;
    let service = Service::start(z, &args.prefix, &args.task_base)?;
    for spec in &args.task {
        let (file, robot) = match spec.split_once('=') {
            Some((f, r)) => (f.to_string(), Some(r.to_string())),
            None => (spec.clone(), None),
        };
        let task = pathvel::task::Task::from_file(&file).map_err(|e| e.to_string())?;
        let robot = robot.unwrap_or_else(|| task.name.clone());
        service.add(&robot, task)?;
    }
    eprintln!(
        "pathvel serve: prefix {}, listening on {}, robots [{}] (put a task on {}/<robot>/task for more; Ctrl-C ends)",
        args.prefix,
        args.listen.join(", "),
        service.robots().join(", "),
        args.prefix
    );
    loop {
        std::thread::park();
    }
}

fn sim_client(args: SimClientArgs) -> Result<(), String> {
    use std::io::IsTerminal;
    let o = pathvel::commands::SimClientOptions {
        task: args.task,
        robot: args.robot,
        prefix: args.prefix,
        endpoints: pathvel::transport::service::Endpoints {
            listen: Vec::new(),
            connect: args.connect,
            config_file: None,
        },
        out: args.out,
        progress: std::io::stderr().is_terminal(),
        mode: args.mode,
    };
    let r = pathvel::commands::sim_client_command(&o)?;
    print_client_report(&r, args.json)
}

fn demo(args: DemoArgs) -> Result<(), String> {
    use std::io::IsTerminal;
    let r = pathvel::commands::demo_command(&args.task, Some(args.out), std::io::stderr().is_terminal(), &args.mode)?;
    print_client_report(&r, args.json)
}

#[derive(clap::Args)]
struct TuneArgs {
    /// Task file (TOML) with a Cartesian path.
    #[arg(long)]
    task: PathBuf,
    /// Comma-separated horizons K.
    #[arg(long, value_delimiter = ',', default_value = "1,2,5,10,20,40")]
    horizons: Vec<usize>,
    /// Print the rows as JSON.
    #[arg(long)]
    json: bool,
    /// Output folder for tune_horizon.csv and tune_horizon.png.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn tune_horizon(args: TuneArgs) -> Result<(), String> {
    use std::io::IsTerminal;
    let opts = TuneOptions {
        task: args.task,
        horizons: args.horizons,
        out: args.out,
        progress: std::io::stderr().is_terminal(),
    };
    let (rows, files) = pathvel::commands::tune_horizon_command(&opts)?;
    if args.json {
        let v = serde_json::json!({ "runs": rows, "files": files });
        println!("{}", serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?);
    } else {
        print!("{}", pathvel::commands::tune_table(&rows));
        for f in files {
            println!("wrote {f}");
        }
    }
    Ok(())
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// Task file (TOML) with a Cartesian path.
    #[arg(long)]
    task: PathBuf,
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
    /// Print the JSON summary.
    #[arg(long)]
    json: bool,
    /// Output folder for sim.csv and the figures.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn simulate(args: SimulateArgs) -> Result<(), String> {
    use std::io::IsTerminal;
    let opts = SimulateOptions {
        task: args.task,
        controller: args.controller,
        policy: args.inadmissible,
        horizon: args.horizon,
        out: args.out,
        progress: std::io::stderr().is_terminal(),
    };
    if let Some(kinds) = &args.compare {
        let (rows, files) = pathvel::commands::compare_command(&opts, kinds)?;
        if args.json {
            println!("{}", serde_json::to_string_pretty(&rows).map_err(|e| e.to_string())?);
        } else {
            print!("{}", pathvel::commands::summary_table(&rows));
            for f in files {
                println!("wrote {f}");
            }
        }
        return Ok(());
    }
    let (summary, files, robust) = pathvel::commands::simulate_run(&opts)?;
    if args.json {
        let mut v = serde_json::to_value(&summary).map_err(|e| e.to_string())?;
        v["files"] = serde_json::json!(files);
        if let Some(d) = robust {
            v["robust"] = serde_json::to_value(&d).map_err(|e| e.to_string())?;
        }
        println!("{}", serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?);
    } else {
        print!("{}", pathvel::commands::summary_table(&[summary]));
        for f in files {
            println!("wrote {f}");
        }
    }
    Ok(())
}

#[derive(clap::Args)]
struct PlanArgs {
    /// Task file (TOML).
    #[arg(long)]
    task: PathBuf,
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
    /// Print a JSON summary.
    #[arg(long)]
    json: bool,
    /// Output folder for CSV and PNG files.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn plan(args: PlanArgs) -> Result<(), String> {
    let opts = PlanOptions {
        task: args.task,
        grid: args.grid,
        method: args.method,
        gamma_energy: args.gamma_energy,
        gamma_rate: args.gamma_rate,
        out: args.out,
        sample_period: args.sample_period,
    };
    if args.sweep_energy {
        let (points, files) = pathvel::commands::sweep_energy_command(&opts)?;
        if args.json {
            let v = serde_json::json!({ "sweep": points, "files": files });
            println!("{}", serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?);
        } else {
            println!(
                "{:>12} {:>12} {:>12} {:>10} {:>10}  status",
                "gamma_energy", "duration_s", "energy", "T/T0", "E/E0"
            );
            for p in &points {
                println!(
                    "{:>12} {:>12.6} {:>12.6} {:>10.4} {:>10.4}  {}",
                    p.gamma_energy, p.duration_s, p.energy, p.duration_ratio, p.energy_ratio, p.status
                );
            }
            for f in files {
                println!("wrote {f}");
            }
        }
        return Ok(());
    }
    let (summary, _) = pathvel::commands::plan_command(&opts)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?);
    } else {
        println!(
            "{}: {} on {} intervals: duration {:.6} s, status {}, solve {:.2} ms (sampling {:.2} ms), energy {:.6}",
            summary.task,
            summary.method,
            summary.grid,
            summary.duration_s,
            summary.status,
            summary.solve_ms,
            summary.sample_ms,
            summary.energy
        );
        for f in &summary.files {
            println!("wrote {f}");
        }
    }
    Ok(())
}

#[derive(clap::Args)]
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

fn dynamics(args: DynamicsArgs) -> Result<(), String> {
    let model = RobotModel::from_urdf_file_with_tool(&args.model, args.tool.as_deref()).map_err(|e| e.to_string())?;
    let wrench = match args.force.as_deref() {
        None => None,
        Some([fx, fy, fz]) => Some(Wrench::force(Vector3::new(*fx, *fy, *fz))),
        Some([fx, fy, fz, mx, my, mz]) => {
            Some(Wrench { force: Vector3::new(*fx, *fy, *fz), torque: Vector3::new(*mx, *my, *mz) })
        }
        Some(other) => return Err(format!("--force takes 3 or 6 numbers, got {}", other.len())),
    };
    let report =
        pathvel::report::dynamics_report(&model, &args.q, args.qd.as_deref(), args.qdd.as_deref(), wrench.as_ref())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?);
    } else {
        print!("{report}");
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Dynamics(args) => dynamics(args),
        Command::Plan(args) => plan(args),
        Command::Simulate(args) => simulate(args),
        Command::TuneHorizon(args) => tune_horizon(args),
        Command::Serve(args) => serve(args),
        Command::SimClient(args) => sim_client(args),
        Command::Demo(args) => demo(args),
        Command::Identify(args) => identify(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
