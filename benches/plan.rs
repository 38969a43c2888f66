//! Offline planners side by side with the `copp` crate on the same path samples:
//! our reachability and SOCP against copp's TOPP2-RA and COPP2-SOCP, for the 2-link arm
//! (N = 100, 1000) and the UR5 and Panda (N = 1000). Goals on the 2-core reference
//! machine: our SOCP ≤ 1/3 of copp's COPP2-SOCP time, our reach ≤ copp's TOPP2-RA time,
//! durations within 1e-4. Also timed, with no counterpart in copp: both methods on the linear
//! profile (σ̈ linear per interval, every limit certified along each interval).
//!
//! Sampling: ours evaluates the dynamics at interval midpoints (FORMULATION §3); copp
//! takes node samples and enforces each node's row on both neighbouring intervals. Both
//! are sampled from the very same path `q(s)` and model, outside the timed region.

use copp::constraints::AsInputMatrix1D;
use copp::robot::Robot;
use copp::solver::copp2_socp::{copp2_socp, ClarabelOptionsBuilder, Copp2ProblemBuilder, CoppObjective};
use copp::solver::topp2_ra::{s_to_t_topp2, topp2_ra, ReachSet2OptionsBuilder, Topp2ProblemBuilder};
use criterion::{criterion_group, criterion_main, Criterion};
use pathvel::dynamics::{self, Workspace};
use pathvel::path::JointPoint;
use pathvel::plan::{self, Method, PathSamples, PlanSettings, Profile};
use pathvel::task::Task;
use std::hint::black_box;
use std::time::Duration;

/// copp's constraint store from node samples of `tau = m sdd + c sd² + g`.
fn copp_robot(task: &Task, grid: usize) -> (Robot<usize>, Vec<f64>) {
    let model = &task.model;
    let n = model.n_dof();
    let (s0, sf) = task.path.range();
    let s: Vec<f64> = (0..=grid).map(|k| s0 + (sf - s0) * k as f64 / grid as f64).collect();
    let mut ws = Workspace::new(model);
    let mut pt = JointPoint::zeros(n);
    let zeros = vec![0.0; n];
    let (mut m, mut c, mut g) =
        (vec![vec![0.0; grid + 1]; n], vec![vec![0.0; grid + 1]; n], vec![vec![0.0; grid + 1]; n]);
    for (k, &sk) in s.iter().enumerate() {
        task.path.eval(sk, &mut pt);
        let (q, dq, ddq) = (pt.q.as_slice(), pt.dq.as_slice(), pt.ddq.as_slice());
        let mm = dynamics::velocity_product(model, &mut ws, q, &zeros, dq).clone();
        let cc = dynamics::velocity_product(model, &mut ws, q, dq, ddq).clone();
        let gg = dynamics::gravity(model, &mut ws, q).clone();
        for i in 0..n {
            m[i][k] = mm[i];
            c[i][k] = cc[i];
            g[i][k] = gg[i] + model.joints[i].friction.coulomb * dq[i].signum() * f64::from(dq[i] != 0.0);
        }
    }
    let mut robot = Robot::with_capacity(n, 2 * (grid + 1));
    robot.with_s(&s).expect("grid");
    for i in 0..n {
        let t = task.limits.torque[i];
        let upper: Vec<f64> = g[i].iter().map(|g| t - g).collect();
        let lower: Vec<f64> = g[i].iter().map(|g| -t - g).collect();
        robot
            .constraints
            .with_constraint_2order(
                &c[i].as_input_matrix(),
                &m[i].as_input_matrix(),
                &upper.as_input_matrix(),
                0,
                false,
            )
            .expect("upper torque row")
            .with_constraint_2order(&c[i].as_input_matrix(), &m[i].as_input_matrix(), &lower.as_input_matrix(), 0, true)
            .expect("lower torque row");
    }
    (robot, s)
}

fn copp_ra(robot: &Robot<usize>, s: &[f64]) -> f64 {
    let problem = Topp2ProblemBuilder::new(robot, (0, s.len() - 1), (0.0, 0.0)).build().expect("problem");
    let a = topp2_ra(&problem, &ReachSet2OptionsBuilder::new().build().expect("options")).expect("topp2_ra");
    s_to_t_topp2(s, &a, 0.0).expect("time").0
}

fn copp_socp(robot: &Robot<usize>, s: &[f64]) -> f64 {
    let obj = [CoppObjective::Time(1.0)];
    let problem = Copp2ProblemBuilder::new(robot, (0, s.len() - 1), (0.0, 0.0), &obj).build().expect("problem");
    let a = copp2_socp(&problem, &ClarabelOptionsBuilder::new().build().expect("options")).expect("copp2_socp");
    s_to_t_topp2(s, &a, 0.0).expect("time").0
}

fn bench(c: &mut Criterion) {
    let root = env!("CARGO_MANIFEST_DIR");
    for (file, grid) in [("line_2link", 100), ("line_2link", 1000), ("spline_ur5", 1000), ("polyline_panda", 1000)] {
        let mut task = Task::from_file(format!("{root}/models/tasks/{file}.toml")).expect("task");
        // Torque limits only, the case both libraries support in the same form.
        let n = task.model.n_dof();
        task.limits.joint_velocity = vec![f64::INFINITY; n];
        task.limits.tool_speed = f64::INFINITY;
        let samples = PathSamples::new(&task.model, task.path.as_ref(), &task.limits, grid).expect("samples");
        let (robot, s) = copp_robot(&task, grid);
        let reach = PlanSettings { method: Method::Reach, grid, ..PlanSettings::default() };
        let socp = PlanSettings { method: Method::Socp, ..reach };
        let linear = PathSamples::with_kinks(&task.model, task.path.as_ref(), &task.limits, grid).expect("samples");
        let (reach_linear, socp_linear) =
            (PlanSettings { profile: Profile::Linear, ..reach }, PlanSettings { profile: Profile::Linear, ..socp });
        let d = [
            plan::solve(&samples, &reach).expect("reach").duration,
            plan::solve(&samples, &socp).expect("socp").duration,
            copp_ra(&robot, &s),
            copp_socp(&robot, &s),
        ];
        eprintln!(
            "{file} N={grid}: durations reach {:.7} socp {:.7} copp-RA {:.7} copp-SOCP {:.7} (max rel. spread {:.1e})",
            d[0],
            d[1],
            d[2],
            d[3],
            (d.iter().cloned().fold(f64::MIN, f64::max) - d.iter().cloned().fold(f64::MAX, f64::min)) / d[0]
        );
        let mut g = c.benchmark_group(format!("plan {file} N={grid}"));
        g.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3));
        g.bench_function("pathvel reach", |b| b.iter(|| black_box(plan::solve(&samples, &reach).unwrap().duration)));
        g.bench_function("copp TOPP2-RA", |b| b.iter(|| black_box(copp_ra(&robot, &s))));
        g.bench_function("pathvel socp", |b| b.iter(|| black_box(plan::solve(&samples, &socp).unwrap().duration)));
        g.bench_function("copp COPP2-SOCP", |b| b.iter(|| black_box(copp_socp(&robot, &s))));
        g.bench_function("pathvel reach linear", |b| {
            b.iter(|| black_box(plan::solve(&linear, &reach_linear).unwrap().duration))
        });
        g.bench_function("pathvel socp linear", |b| {
            b.iter(|| black_box(plan::solve(&linear, &socp_linear).unwrap().duration))
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
