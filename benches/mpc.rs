//! Whole closed-loop MPC runs on the embedded simulator — every control cycle of a task, from
//! rest to the path end (the plant, the robot side and the log included; planning and set-up
//! excluded) — for the two-link, UR5 and Panda tasks at K = 20, with both linearisations and
//! both QP engines, and the horizon sweep on the hard two-link task. Divide by the run's cycles
//! (printed once per case) for the mean cycle; the in-run histogram (`simulate --json`,
//! `solve_us_p50/p99/max`) gives the controller's own step times.

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use pathvel::mpc::{Linearization, QpSolver};
use pathvel::setup::Scenario;
use pathvel::task::{ControllerKind, Task};
use std::path::Path;

fn scenario(rel: &str, k: usize, lin: Linearization, solver: QpSolver) -> Scenario {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut task = Task::from_file(root.join(rel)).unwrap();
    task.raw.controller.horizon = Some(k);
    task.raw.controller.linearization = Some(lin);
    task.raw.controller.qp_solver = Some(solver);
    Scenario::new(task, ControllerKind::Mpc, None).unwrap()
}

fn bench_runs(c: &mut Criterion) {
    let mut g = c.benchmark_group("mpc_closed_loop_run");
    g.sample_size(10);
    let cases = [
        ("inadmissible_2link", "models/tasks/inadmissible_2link.toml"),
        ("wall_2link", "models/tasks/wall_2link.toml"),
        ("line_ur5", "models/tasks/line_ur5.toml"),
        ("arc_ur5", "models/tasks/arc_ur5.toml"),
        ("arc_panda", "models/tasks/arc_panda.toml"),
        ("surface_panda", "models/tasks/surface_panda.toml"),
        ("surface_ur5", "models/tasks/surface_ur5.toml"),
        ("spline_ur5", "models/tasks/spline_ur5.toml"),
    ];
    let variants = [
        ("first_order_ipm", Linearization::FirstOrder, QpSolver::Ipm),
        ("zero_order_ipm", Linearization::ZeroOrder, QpSolver::Ipm),
        ("first_order_osqp", Linearization::FirstOrder, QpSolver::Osqp),
    ];
    for (name, rel) in cases {
        for (vname, lin, solver) in variants {
            // OSQP only where it is the design's cross-check (the two-link tasks): it is the
            // slow engine, and the interior point is tested against it on the same QPs.
            if solver == QpSolver::Osqp && !name.ends_with("2link") {
                continue;
            }
            let mut probe = scenario(rel, 20, lin, solver);
            let cycles = probe.run(None).cycles();
            eprintln!("{name} {vname}: {cycles} cycles per run");
            g.bench_with_input(BenchmarkId::new(name, vname), &(), |b, _| {
                b.iter_batched(
                    || scenario(rel, 20, lin, solver),
                    |mut sc| std::hint::black_box(sc.run(None).cycles()),
                    BatchSize::LargeInput,
                )
            });
        }
    }
    g.finish();
    let mut g = c.benchmark_group("mpc_horizon_run");
    g.sample_size(10);
    for k in [5usize, 10, 20, 40] {
        let rel = "models/tasks/inadmissible_2link.toml";
        g.bench_with_input(BenchmarkId::new("inadmissible_2link", k), &k, |b, &k| {
            b.iter_batched(
                || scenario(rel, k, Linearization::FirstOrder, QpSolver::Ipm),
                |mut sc| std::hint::black_box(sc.run(None).cycles()),
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, bench_runs);
criterion_main!(benches);
