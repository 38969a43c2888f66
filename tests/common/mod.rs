//! Helpers shared by the integration tests.
#![allow(dead_code)]

use pathvel::model::RobotModel;
use std::path::PathBuf;

/// The shipped models with their tool links.
pub const MODELS: [(&str, &str); 4] =
    [("two_link_planar", "tool"), ("two_link_vertical", "tool"), ("ur5", "tool0"), ("panda", "panda_link8")];

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn model(name: &str) -> RobotModel {
    RobotModel::from_urdf_file(root().join("models").join(format!("{name}.urdf"))).expect("shipped model loads")
}

pub fn read_json(rel: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(root().join(rel)).expect("reference data present");
    serde_json::from_str(&text).expect("reference data is JSON")
}

pub fn vec_of(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

pub fn mat_of(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array().expect("array").iter().map(vec_of).collect()
}

/// Max |a − b| relative to max(1, ‖b‖∞).
pub fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale
}

/// Deterministic pseudo-random numbers (splitmix64) for property tests.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
    pub fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
}

/// One closed-loop control cycle at a time, outside `closed_loop::run` (for the allocation
/// tests: the buffers are made in `new`, the cycles allocate only what the library does).
pub struct Stepper {
    sensors: pathvel::sim::Sensors,
    cmd: pathvel::control::Command,
    dt: f64,
}

impl Stepper {
    pub fn new(sc: &pathvel::sim::scenario::Scenario) -> Self {
        use pathvel::sim::Plant;
        Self {
            sensors: pathvel::sim::Sensors::zeros(sc.plant.n_dof()),
            cmd: pathvel::control::Command::default(),
            dt: sc.settings.period,
        }
    }

    /// Cycle `k`: measure, decide, apply the torques, advance the plant and σ.
    pub fn cycle(&mut self, sc: &mut pathvel::sim::scenario::Scenario, k: usize) {
        use pathvel::sim::Plant;
        sc.plant.measure(&mut self.sensors);
        let m = sc.robot.measured(&self.sensors);
        sc.controller.step(k as f64 * self.dt, &m, &mut self.cmd);
        sc.robot.torques(&self.sensors, self.cmd.sigma_dd);
        sc.plant.advance(sc.robot.tau_app.as_slice(), self.dt);
        sc.robot.integrate(self.cmd.sigma_dd, self.dt);
    }
}
