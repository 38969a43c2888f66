//! The `pathvel` command: parses arguments and calls into the library.

use clap::{Parser, Subcommand};
use nalgebra::Vector3;
use pathvel::dynamics::Wrench;
use pathvel::model::RobotModel;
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
}

#[derive(clap::Args)]
struct DynamicsArgs {
    /// URDF model file.
    #[arg(long)]
    model: PathBuf,
    /// Tool link (default: the leaf of the chain).
    #[arg(long)]
    tool: Option<String>,
    /// Joint positions, comma separated [rad or m].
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
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
