//! The SOCP planner's two solvers side by side: the banded interior point (the default) and
//! Clarabel on the same presolved program, per task, grid and objective (time; γ1 = 0.5;
//! γ2 = 0.05, which goes to Clarabel in both). Prints each solver's status, duration and time
//! (fastest of three), which solver produced the plan, and their relative duration and profile
//! differences.
//!
//! ```sh
//! cargo run --release --example socp_solvers -- 100,1000 models/tasks/*.toml
//! ```

use pathvel::plan::{self, socp::SocpSolver, Method, Plan, PlanSettings};
use pathvel::task::Task;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((grids, files)) = args.split_first() else {
        eprintln!("usage: socp_solvers N[,N…] TASK.toml…");
        std::process::exit(2);
    };
    let grids: Vec<usize> = grids.split(',').map(|s| s.parse().expect("grid sizes")).collect();
    println!("task grid gamma_energy gamma_rate | banded: status solver duration_s ms | clarabel: status duration_s ms | rel_duration rel_profile time_ratio");
    for file in files {
        let task = Task::from_file(file).unwrap_or_else(|e| panic!("{file}: {e}"));
        for &grid in &grids {
            for (energy, rate) in [(0.0, 0.0), (0.5, 0.0), (0.0, 0.05)] {
                let mut base = task.plan_settings();
                (base.method, base.grid, base.gamma_energy, base.gamma_rate) = (Method::Socp, grid, energy, rate);
                let samples =
                    plan::samples(&task.model, task.path.as_ref(), &task.plan_limits(), &base).expect("samples");
                let run = |solver| {
                    let s = PlanSettings { socp_solver: solver, ..base };
                    let mut best = f64::INFINITY;
                    let mut plan: Option<Plan> = None;
                    for _ in 0..3 {
                        let t = Instant::now();
                        let p = plan::solve(&samples, &s).expect("plan");
                        best = best.min(t.elapsed().as_secs_f64() * 1e3);
                        plan = Some(p);
                    }
                    (plan.expect("three runs"), best)
                };
                let ((a, ta), (b, tb)) = (run(SocpSolver::Banded), run(SocpSolver::Clarabel));
                let peak = b.b.iter().fold(0.0f64, |m, &x| m.max(x));
                let gap = a.b.iter().zip(&b.b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
                println!(
                    "{} {grid} {energy} {rate} | {} {} {:.9} {:.3} | {} {:.9} {:.3} | {:.1e} {:.1e} {:.2}",
                    task.name,
                    a.status,
                    a.socp_solver.map_or("-".into(), |s| s.to_string()),
                    a.duration,
                    ta,
                    b.status,
                    b.duration,
                    tb,
                    (a.duration - b.duration) / b.duration,
                    gap / peak,
                    ta / tb
                );
            }
        }
    }
}
