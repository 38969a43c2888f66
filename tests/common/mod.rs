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

/// One closed-loop control cycle at a time, through the loop's own body
/// ([`pathvel::sim::closed_loop::ClosedLoop::cycle`]), for the allocation tests.
pub struct Stepper {
    cl: pathvel::sim::closed_loop::ClosedLoop,
}

impl Stepper {
    pub fn new(sc: &pathvel::setup::Scenario) -> Self {
        use pathvel::sim::Plant;
        Self { cl: pathvel::sim::closed_loop::ClosedLoop::new(sc.plant.n_dof(), sc.settings) }
    }

    /// The next cycle: measure, decide, apply the torques, log, advance the plant and σ
    /// (nothing once the run is over: `false`).
    pub fn cycle(&mut self, sc: &mut pathvel::setup::Scenario) -> bool {
        let clock = &mut pathvel::sim::closed_loop::SimulatedClock;
        self.cl.cycle(sc.controller.as_mut(), &mut sc.plant, &mut sc.robot, clock)
    }
}

/// A shipped task with only its torque (and acceleration, tool-speed) limits: the URDF's joint
/// speed limits off, as `limits.use_urdf_velocity = false` would have it — for tests of what the
/// torque limits alone do.
pub fn torque_limited(rel: &str) -> pathvel::task::Task {
    let mut t = pathvel::task::Task::from_file(root().join(rel)).expect("task loads");
    t.limits.joint_velocity.fill(f64::INFINITY);
    t
}

/// Commands a constant σ̈ = 0: the reference moves at its initial speed (holds it from rest).
pub struct Coast;

impl pathvel::control::PathController for Coast {
    fn name(&self) -> &str {
        "coast"
    }
    fn step(&mut self, _t: f64, _input: &pathvel::control::Measured, out: &mut pathvel::control::Command) {
        *out = pathvel::control::Command::default();
    }
}

/// A task file of the repository.
pub fn task(rel: &str) -> pathvel::task::Task {
    pathvel::task::Task::from_file(root().join(rel)).expect("task loads")
}

/// The summary of one closed-loop run of a task (the true robot's start perturbed by 1e-9 rad
/// with `perturb`'s seed).
pub fn run(rel: &str, kind: pathvel::task::ControllerKind, perturb: Option<u64>) -> pathvel::sim::summary::SimSummary {
    let mut sc = pathvel::setup::Scenario::new(task(rel), kind, None).unwrap();
    if let Some(seed) = perturb {
        sc.perturb(1e-9, seed);
    }
    let log = sc.run(None);
    sc.summarize(&log)
}

/// How far random states reach from the path start: joints ± `q` \[rad\], speeds ± `qd`
/// \[rad/s\], force components ± `force` \[N\] (0: none), path speed in `[0, sigma_d]`.
pub struct Spread {
    pub q: f64,
    pub qd: f64,
    pub force: f64,
    pub sigma_d: f64,
}

/// The law's affine form `β1 σ̈ + β2` against its direct evaluation `τ(σ̈)` (inverse dynamics)
/// at `samples` random states around `q0` on the task's path, for each σ̈ in `sdds` (1e-10).
pub fn assert_affine_matches_torque(
    rel: &str,
    imp: &mut pathvel::impedance::Impedance,
    q0: &[f64],
    range: (f64, f64),
    spread: &Spread,
    (seed, samples): (u64, usize),
    sdds: &[f64],
) {
    let n = q0.len();
    let mut rng = Rng(seed);
    let (mut tau, mut direct) = (vec![0.0; n], vec![0.0; n]);
    for _ in 0..samples {
        let q: Vec<f64> = q0.iter().map(|x| x + rng.uniform(-spread.q, spread.q)).collect();
        let qd = rng.vec(n, -spread.qd, spread.qd);
        let f = spread.force;
        let force = if f > 0.0 {
            nalgebra::Vector3::new(rng.uniform(-f, f), rng.uniform(-f, f), rng.uniform(-f, f))
        } else {
            nalgebra::Vector3::zeros()
        };
        let (sigma, sigma_d) = (rng.uniform(range.0, range.1), rng.uniform(0.0, spread.sigma_d));
        imp.affine(sigma, sigma_d, &q, &qd, &force);
        for &sdd in sdds {
            imp.torque_from_affine(sdd, &mut tau);
            imp.torque(sigma, sigma_d, &q, &qd, &force, sdd, &mut direct);
            for i in 0..n {
                let scale = direct[i].abs().max(1.0);
                assert!((tau[i] - direct[i]).abs() <= 1e-10 * scale, "{rel}: joint {i}: {} vs {}", tau[i], direct[i]);
            }
        }
    }
}
