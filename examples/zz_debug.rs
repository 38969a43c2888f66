use pathvel::control::{Command, PathController};
use pathvel::mpc::qp::reference_solve;
use pathvel::setup::{impedance_for, mpc_for, Scenario};
use pathvel::sim::{Plant, Sensors};
use pathvel::task::{ControllerKind, Task};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let file = args.get(1).map_or("models/tasks/inadmissible_2link.toml", String::as_str);
    let every: usize = args.get(2).map_or(20, |s| s.parse().unwrap());
    let task = Task::from_file(file).unwrap();
    let mut sc = Scenario::new(task.clone(), ControllerKind::Pvc, None).unwrap();
    let mut mpc = mpc_for(&task, &sc.plan, impedance_for(&task).unwrap().0, Default::default()).unwrap();
    let dt = sc.settings.period;
    let oracle = pathvel::plan::NominalProfile::new(&pathvel::setup::oracle_for(&task).unwrap());
    for i in 0..=22 { let x = i as f64 * 0.05; print!(" {x:.2}:{:.2}/{:.2}/{:.2}", mpc.speed_caps().speed(1.05, x), mpc.speed_caps().mvc_speed(1.05, x, x + 0.001), oracle.speed_at(x)); }
    println!();
    let mut sensors = Sensors::zeros(sc.plant.n_dof());
    let mut cmd = Command::default();
    for k in 0..(sc.settings.max_time / dt) as usize {
        let t = k as f64 * dt;
        sc.plant.measure(&mut sensors);
        let m = sc.robot.measured(&sensors);
        mpc.step(t, &m, &mut cmd);
        if cmd.finished { println!("finished at {t}"); break; }
        if k % every == 0 {
            let r = *mpc.report();
            let c = mpc.correction();
            if false { println!("top {} gx1 {:?} gw {:?} hww {:?}", mpc.speed_caps().top_speed(), mpc.ocp().stages[1].gx.as_slice(), mpc.ocp().stages[0].gw.as_slice(), mpc.ocp().stages[0].hww.as_slice()); }
            let oracle_v = oracle.speed_at(m.sigma);
            print!("oracle v {oracle_v:.3} caps {:?}", mpc.caps().iter().map(|v| (v*100.0).round()/100.0).collect::<Vec<_>>());
            for (j, st) in mpc.ocp().stages.iter().enumerate().take(0) {
                for r in &st.rows { println!("  stage {j}: cx={:?} cw={:?} b={:.4}", r.cx.as_slice(), r.cw.as_slice(), r.b); }
            }
            for its in [0usize; 0] {
                let ocp = mpc.ocp();
                let mut ipm = pathvel::mpc::ipm::Ipm::new(ocp.horizon(), ocp.stages[0].rows.capacity(), pathvel::mpc::ipm::IpmSettings { max_iterations: its, tolerance: 1e-12 });
                let w0 = vec![pathvel::mpc::ocp::Vu::zeros(); ocp.horizon()];
                let r = ipm.solve(ocp, &w0);
                print!(" [{its}: u0={:.4} mu={:.1e} res={:.1e} obj={:.5}]", ipm.w[0][0]*mpc.u_scale(), r.mu, r.primal_residual, ocp.objective(&ipm.x, &ipm.w));
            }
            println!();
            let (x, w): (Vec<pathvel::mpc::ocp::Vx>, Vec<pathvel::mpc::ocp::Vu>) = (vec![], vec![pathvel::mpc::ocp::Vu::zeros()]);
            let us = mpc.u_scale();
            if !w.is_empty() && x.len() > 1 {
                let ocp = mpc.ocp();
                let f1 = ocp.objective(&x, &w);
                let v1 = ocp.max_violation(&x, &w);
                let mut w2 = w.clone();
                w2[0][0] = 0.15; w2[0][1] = 0.0;
                let mut x2 = x.clone();
                ocp.simulate(&w2, &mut x2);
                println!("  ref obj {f1:.4} viol {v1:.2e}; clamped obj {:.4} viol {:.2e}; w0={:?} w1={:?}", ocp.objective(&x2, &w2), ocp.max_violation(&x2, &w2), w[0].as_slice(), w[1].as_slice());
            }
            if (t - 0.13).abs() < 1e-9 || (t - 0.12).abs() < 1e-9 {
                let r = mpc.ocp();
                let ipm_w = mpc.warm_start_inputs();
                println!("warm {:?}", ipm_w.iter().map(|v| (v*10.0).round()/10.0).collect::<Vec<_>>());
                for (j, st) in r.stages.iter().enumerate().take(20) {
                    let rows: Vec<String> = st.rows.iter().take(4).map(|r| format!("[{:.3} {:.3} | {:.3} | {:.3}]", r.cx[0], r.cx[1], r.cw[0], r.b)).collect();
                    println!("  stage {j}: {}", rows.join(" "));
                }
            }
            println!("t={t:.3} s={:.4} sd={:.3} u={:8.3} osqp_u0={:8.3} b=[{:.2},{:.2}] cap1={:.3} cap5={:.3} kap={:.4} it={} conv={} slack={:.2e} plan={:?}", m.sigma, m.sigma_d, cmd.sigma_dd, w[0][0]*us, cmd.bounds.lo, cmd.bounds.hi, mpc.caps()[1], mpc.caps()[5], c.kappa, r.qp_iterations, r.converged, r.max_slack, &mpc.plan()[..5].iter().map(|v| (v*100.0).round()/100.0).collect::<Vec<_>>());
            let _ = x;
        }
        sc.robot.torques(&sensors, cmd.sigma_dd);
        sc.plant.advance(sc.robot.tau_app.as_slice(), dt);
        sc.robot.integrate(cmd.sigma_dd, dt);
    }
}
#[allow(dead_code)]
fn caps_probe() {}
