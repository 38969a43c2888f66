//! Writes MPC problems from a closed-loop run as JSON, for the CasADi + IPOPT comparison
//! (`benches/casadi_mpc.py`): every `--every` cycles, the measured state, the warm start,
//! the QP data (reference speeds, speed caps, scales, weights), pathvel's first input and
//! its solve time. Usage: `cargo run --release --example mpc_states -- TASK [EVERY] > FILE`.

use pathvel::control::{Command, PathController};
use pathvel::setup::{impedance_for, mpc_for, Scenario};
use pathvel::sim::{Plant, Sensors};
use pathvel::task::ControllerKind;
use pathvel::task::Task;
use serde_json::json;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let file = args.get(1).map_or("models/tasks/wall_2link.toml", String::as_str);
    let every: usize = args.get(2).map_or(100, |s| s.parse().expect("EVERY: a number"));
    let task = Task::from_file(file).expect("task");
    let mut sc = Scenario::new(task.clone(), ControllerKind::Pvc, None).expect("scenario");
    let mut mpc = mpc_for(&task, &sc.plan, impedance_for(&task).unwrap().0, Default::default()).expect("mpc");
    let dt = sc.settings.period;
    let n = sc.plant.n_dof();
    let mut sensors = Sensors::zeros(n);
    for _ in 0..(sc.settings.settle_time / dt).round() as usize {
        sc.plant.measure(&mut sensors);
        sc.robot.torques(&sensors, 0.0);
        sc.plant.advance(sc.robot.tau_app.as_slice(), dt);
    }
    let s = mpc.settings().clone();
    let mut cmd = Command::default();
    let mut out = Vec::new();
    let mut u_prev = 0.0;
    for k in 0..(sc.settings.max_time / dt) as usize {
        let t = k as f64 * dt;
        sc.plant.measure(&mut sensors);
        let m = sc.robot.measured(&sensors);
        let start = Instant::now();
        PathController::step(&mut mpc, t, &m, &mut cmd);
        let us = start.elapsed().as_secs_f64() * 1e6;
        let r = *mpc.report();
        if k % every == 0 && r.fallback.is_none() && k > 0 {
            let d = mpc.qp_data();
            out.push(json!({
                "t": t, "sigma": m.sigma, "sigma_dot": m.sigma_d, "q": m.q, "q_dot": m.qd,
                "force": [m.force.x, m.force.y, m.force.z], "u_prev": u_prev,
                "warm_start": mpc.warm_start_inputs(), "v_ref": d.v_ref, "cap": d.cap, "u_scale": d.u_scale,
                "sigma_f": d.sigma_f, "u0": cmd.sigma_dd, "plan": mpc.plan(), "bounds": [cmd.bounds.lo, cmd.bounds.hi],
                "solve_us": us, "sqp_iterations": r.sqp_iterations, "qp_iterations": r.qp_iterations,
            }));
        }
        u_prev = cmd.sigma_dd;
        if cmd.finished {
            break;
        }
        sc.robot.torques(&sensors, cmd.sigma_dd);
        sc.plant.advance(sc.robot.tau_app.as_slice(), dt);
        sc.robot.integrate(cmd.sigma_dd, dt);
    }
    let doc = json!({
        "task": task.name, "horizon": s.horizon, "step": s.step, "w_speed": s.w_speed, "w_input": s.w_input,
        "w_rate": s.w_rate, "slack_penalty": s.slack_penalty, "slack_quadratic": s.slack_quadratic,
        "inertia_margin": s.inertia_margin, "tau_max": task.limits.torque, "states": out,
    });
    println!("{}", serde_json::to_string_pretty(&doc).expect("json"));
}
