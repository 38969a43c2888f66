//! RNEA, CRBA, Jacobian (and forward dynamics) for every shipped model.
//! Goal on the 2-core reference machine: 6-DOF RNEA ≤ 1 µs, CRBA ≤ 2 µs.

use criterion::{criterion_group, criterion_main, Criterion};
use pathvel::dynamics::{self, Workspace};
use pathvel::model::RobotModel;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for name in ["two_link_planar", "ur5", "panda"] {
        let path = format!("{}/models/{name}.urdf", env!("CARGO_MANIFEST_DIR"));
        let m = RobotModel::from_urdf_file(&path).expect("model");
        let n = m.n_dof();
        let mut ws = Workspace::new(&m);
        let q: Vec<f64> = (0..n).map(|i| 0.3 * i as f64 - 0.7).collect();
        let qd: Vec<f64> = (0..n).map(|i| 0.5 - 0.1 * i as f64).collect();
        let qdd: Vec<f64> = (0..n).map(|i| 0.2 * i as f64 + 0.1).collect();
        let mut g = c.benchmark_group(format!("{name} ({n} dof)"));
        g.bench_function("rnea", |b| b.iter(|| black_box(dynamics::rnea(&m, &mut ws, &q, &qd, &qdd, None)[0])));
        g.bench_function("crba", |b| b.iter(|| black_box(dynamics::crba(&m, &mut ws, &q)[(0, 0)])));
        g.bench_function("jacobian", |b| b.iter(|| black_box(dynamics::jacobian(&m, &mut ws, &q)[(0, 0)])));
        g.bench_function("forward_dynamics", |b| {
            b.iter(|| black_box(dynamics::forward_dynamics(&m, &mut ws, &q, &qd, &qdd, None)[0]))
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
