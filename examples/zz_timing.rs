use pathvel::setup::impedance_for;
use pathvel::task::Task;
use std::time::Instant;
fn main() {
    for rel in ["models/tasks/wall_2link.toml", "models/tasks/line_ur5.toml", "models/tasks/polyline_panda.toml"] {
        let t = Task::from_file(rel).unwrap();
        let (mut imp, q0) = impedance_for(&t).unwrap();
        let qd = vec![0.1; q0.len()];
        let f = nalgebra::Vector3::zeros();
        let n = 20000;
        let st = Instant::now();
        for k in 0..n {
            imp.affine(0.01 + 1e-6 * k as f64, 0.3, &q0, &qd, &f);
        }
        let us = st.elapsed().as_secs_f64() * 1e6 / n as f64;
        let mut out = vec![0.0; q0.len()];
        let st = Instant::now();
        for _ in 0..n {
            imp.closed_loop_acceleration(1.0, &f, &f, &mut out);
        }
        let us2 = st.elapsed().as_secs_f64() * 1e6 / n as f64;
        println!("{rel}: affine {us:.2} us, cl acc {us2:.3} us");
    }
}
