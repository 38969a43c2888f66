//! One MPC cycle (warm start, SQP with rollouts and OSQP solves) at K = 5, 10, 20, 40, at a
//! state 0.1 s into the closed-loop run (accelerating at the torque limits): the two-link wall
//! task and the six-joint UR5 line task.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use pathvel::control::{Command, PathController};
use pathvel::setup::{impedance_for, mpc_for, Scenario};
use pathvel::sim::{Plant, Sensors};
use pathvel::task::ControllerKind;
use pathvel::task::Task;
use std::path::Path;

fn bench_mpc(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut g = c.benchmark_group("mpc_cycle");
    for (name, rel) in [("2link_wall", "models/tasks/wall_2link.toml"), ("ur5_line", "models/tasks/line_ur5.toml")] {
        for k in [5usize, 10, 20, 40] {
            let mut task = Task::from_file(root.join(rel)).unwrap();
            task.raw.controller.horizon = Some(k);
            let mut sc = Scenario::new(task.clone(), ControllerKind::Mpc, None).unwrap();
            let mut mpc = mpc_for(&task, &sc.plan, impedance_for(&task).unwrap().0, Default::default()).unwrap();
            let n = sc.plant.n_dof();
            let mut sensors = Sensors::zeros(n);
            let mut cmd = Command::default();
            let dt = sc.settings.period;
            let mut t = 0.0;
            for _ in 0..100 {
                sc.plant.measure(&mut sensors);
                let m = sc.robot.measured(&sensors);
                PathController::step(&mut mpc, t, &m, &mut cmd);
                sc.robot.torques(&sensors, cmd.sigma_dd);
                sc.plant.advance(sc.robot.tau_app.as_slice(), dt);
                sc.robot.integrate(cmd.sigma_dd, dt);
                t += dt;
            }
            sc.plant.measure(&mut sensors);
            let m = sc.robot.measured(&sensors);
            g.bench_with_input(BenchmarkId::new(name, k), &k, |b, _| {
                b.iter(|| {
                    PathController::step(&mut mpc, t, &m, &mut cmd);
                    std::hint::black_box(cmd.sigma_dd)
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench_mpc);
criterion_main!(benches);
