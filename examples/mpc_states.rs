//! Writes MPC problems from a closed-loop run as JSON, for the CasADi + IPOPT comparison
//! (`benches/casadi_mpc.py`): every `EVERY` cycles, the measured state, the model correction,
//! the stage lengths and scales, the QP pathvel solved (objective blocks and rows in its scaled
//! variables, the torque rows marked — the comparison replaces them by the nonlinear torques),
//! the linearisation inputs, pathvel's plan, first input and solve time — per cycle the fastest
//! of `REPEAT` runs of the same deterministic closed loop (the controller's own cost, as
//! `examples/cycle_times.rs` measures it; a single run also counts the VM's preemptions).
//! Usage: `cargo run --release --example mpc_states -- TASK [EVERY] [REPEAT] > FILE`.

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
    let repeat: usize = args.get(3).map_or(5, |s| s.parse().expect("REPEAT: a number"));
    let task = Task::from_file(file).expect("task");
    let (mut doc, mut fastest) = run(&task, every);
    for _ in 1..repeat {
        let (_, times) = run(&task, every);
        fastest.iter_mut().zip(&times).for_each(|(a, b)| *a = a.min(*b));
    }
    for st in doc["states"].as_array_mut().expect("states") {
        let k = st["cycle"].as_u64().expect("cycle") as usize;
        st["solve_us"] = json!(fastest[k]);
    }
    println!("{}", serde_json::to_string_pretty(&doc).expect("json"));
}

/// One closed-loop run: the document (states every `every` cycles) and every cycle's time.
fn run(task: &Task, every: usize) -> (serde_json::Value, Vec<f64>) {
    let task = task.clone();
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
    let mut times = Vec::new();
    let mut u_prev = 0.0;
    for k in 0..(sc.settings.max_time / dt) as usize {
        let t = k as f64 * dt;
        sc.plant.measure(&mut sensors);
        let m = sc.robot.measured(&sensors);
        let start = Instant::now();
        PathController::step(&mut mpc, t, &m, &mut cmd);
        let us = start.elapsed().as_secs_f64() * 1e6;
        times.push(us);
        let r = *mpc.report();
        if k % every == 0 && r.fallback.is_none() && !r.terminal && k > 0 {
            let qp = mpc.ocp();
            let stages: Vec<_> = qp
                .stages
                .iter()
                .enumerate()
                .map(|(j, st)| {
                    let rows: Vec<_> = st
                        .rows
                        .iter()
                        .enumerate()
                        .map(|(i, row)| {
                            json!({
                                "cx": row.cx.as_slice(), "cu": row.cu, "b": row.b,
                                "soft": row.soft.map(|p| [p.linear, p.quadratic]), "torque": i < mpc.torque_rows(j),
                            })
                        })
                        .collect();
                    json!({
                        "a": st.a.transpose().as_slice(), "b": st.b.as_slice(), "c": st.c.as_slice(),
                        "hxx": st.hxx.transpose().as_slice(), "gx": st.gx.as_slice(), "huu": st.huu,
                        "hux": st.hux.as_slice(), "gu": st.gu, "rows": rows,
                    })
                })
                .collect();
            let c = mpc.correction();
            out.push(json!({
                "t": t, "cycle": k, "sigma": m.sigma, "sigma_dot": m.sigma_d, "q": m.q, "q_dot": m.qd,
                "force": [m.force.x, m.force.y, m.force.z], "u_prev": u_prev,
                "kappa": c.kappa, "w": c.w, "viscous": c.viscous,
                "stage_lengths": mpc.stage_lengths(), "u_scale": mpc.u_scale(), "x0": qp.x0.as_slice(),
                "linearised_at": mpc.warm_start_inputs(), "stages": stages,
                "u0": cmd.sigma_dd, "bounds": [cmd.bounds.lo, cmd.bounds.hi], "plan": mpc.plan(), "solve_us": us,
                "sqp_iterations": r.sqp_iterations, "qp_iterations": r.qp_iterations,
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
        "task": task.name, "horizon": s.horizon, "step": s.step, "w_progress": s.w_progress, "w_speed": s.w_speed,
        "w_input": s.w_input, "w_rate": s.w_rate, "slack_penalty": s.slack_penalty,
        "slack_quadratic": s.slack_quadratic, "tau_max": task.limits.torque,
        "force_filter_s": task.raw.environment.force_filter_s, "states": out,
    });
    (doc, times)
}
