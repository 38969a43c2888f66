//! The embedded simulator (docs/mathematics.md §8): the **true** robot behind the [`Plant`]
//! trait, so that the same closed loop runs in-process, over Zenoh, or against another
//! simulator.
//!
//! [`SimPlant`] is the model file with the task's deviations (masses and inertias scaled by
//! `mass_scale`; friction as in the file), integrated with classical RK4 at a fixed step
//! finer than the control period, torques held over each control period (zero-order hold).
//! The [`Environment`] applies its contact forces to the tool point.
//! The force-torque sensor is a first-order low-pass `Ḟ = (f − F)/T_f` (exact discretisation
//! per integration step) with optional seeded Gaussian noise; encoders optionally quantise
//! `q` (then `q̇` is the difference of quantised positions over the control period, as a
//! drive would compute it).
//!
//! [`closed_loop`] runs any path-velocity controller against a plant, with any affine robot-side
//! law, and logs every cycle; [`summary`] reduces a log to the `simulate` summary.

pub mod closed_loop;
pub mod summary;

use crate::dynamics::{self, Workspace, Wrench};
use crate::environment::Environment;
use crate::model::RobotModel;
use nalgebra::{DVector, Vector3};

/// Readings of the robot's sensors.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensors {
    /// Joint positions \[rad\].
    pub q: DVector<f64>,
    /// Joint velocities \[rad/s\].
    pub qd: DVector<f64>,
    /// Force the environment applies to the tool, world axes \[N\].
    pub force: Vector3<f64>,
}

impl Sensors {
    /// Zero readings for `n` joints.
    pub fn zeros(n: usize) -> Self {
        Self { q: DVector::zeros(n), qd: DVector::zeros(n), force: Vector3::zeros() }
    }
}

/// Ground truth a simulator can report (a real robot reports none).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Truth {
    /// Tool position \[m\].
    pub tool: Vector3<f64>,
    /// Tool velocity \[m/s\].
    pub tool_velocity: Vector3<f64>,
    /// Contact force on the tool \[N\].
    pub contact_force: Vector3<f64>,
    /// Its normal part, summed over the surfaces in contact (friction excluded) \[N\].
    pub normal_force: f64,
    /// The tool frame's z axis in the world (unit).
    pub tool_axis: Vector3<f64>,
    /// Kinetic + potential energy \[J\].
    pub energy: f64,
}

/// A robot that can be commanded torques: the simulator, a Zenoh peer, another simulator.
pub trait Plant {
    /// Number of joints.
    fn n_dof(&self) -> usize;
    /// Plant time \[s\].
    fn time(&self) -> f64;
    /// Reads the sensors into `out`.
    fn measure(&mut self, out: &mut Sensors);
    /// Advances by `dt` seconds holding the joint torques `tau` \[N m\].
    fn advance(&mut self, tau: &[f64], dt: f64);
    /// Ground truth, when known.
    fn truth(&mut self) -> Option<Truth>;
}

/// Sensor imperfections.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorSettings {
    /// Force low-pass time constant T_f \[s\] (0: none).
    pub force_filter_s: f64,
    /// Force noise standard deviation \[N\].
    pub force_noise_n: f64,
    /// Encoder resolution \[rad\] (0: exact).
    pub encoder_resolution: f64,
    /// Seed of the noise.
    pub seed: u64,
}

/// A small seeded generator (SplitMix64) with Gaussian samples (Box–Muller).
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// From a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed ^ 0x9E37_79B9_7F4A_7C15)
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal.
    pub fn gaussian(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// Coulomb friction is smoothed as `F_s tanh(q̇ / COULOMB_SMOOTHING)` in the plant (a sign
/// function would chatter at rest under a fixed-step integrator) \[rad/s\].
pub const COULOMB_SMOOTHING: f64 = 1e-2;

/// The simulated true robot with its environment and sensors.
#[derive(Debug, Clone)]
pub struct SimPlant {
    model: RobotModel,
    /// Joint friction of the true robot (applied by the plant, smoothed).
    friction: Vec<crate::model::Friction>,
    tau_net: DVector<f64>,
    env: Environment,
    sensors: SensorSettings,
    substep: f64,
    t: f64,
    q: DVector<f64>,
    qd: DVector<f64>,
    filtered: Vector3<f64>,
    last_quantised: DVector<f64>,
    have_last: bool,
    last_measure_t: f64,
    rng: Rng,
    ws: Workspace,
    k_q: [DVector<f64>; 4],
    k_qd: [DVector<f64>; 4],
    yq: DVector<f64>,
    yqd: DVector<f64>,
}

impl SimPlant {
    /// A plant at rest at `q0`; `substep` is the fixed RK4 step \[s\].
    ///
    /// # Panics
    /// If `q0` does not have one entry per joint or the step is not positive.
    pub fn new(model: RobotModel, env: Environment, sensors: SensorSettings, q0: &[f64], substep: f64) -> Self {
        let n = model.n_dof();
        assert_eq!(q0.len(), n, "q0 length");
        assert!(substep > 0.0, "substep must be positive");
        let z = || DVector::zeros(n);
        let friction: Vec<crate::model::Friction> = model.joints.iter().map(|j| j.friction).collect();
        let model = model.with_friction(&vec![crate::model::Friction::default(); n]);
        let mut p = Self {
            friction,
            tau_net: z(),
            ws: Workspace::new(&model),
            model,
            env,
            rng: Rng::new(sensors.seed),
            sensors,
            substep,
            t: 0.0,
            q: DVector::from_column_slice(q0),
            qd: z(),
            filtered: Vector3::zeros(),
            last_quantised: z(),
            have_last: false,
            last_measure_t: 0.0,
            k_q: [z(), z(), z(), z()],
            k_qd: [z(), z(), z(), z()],
            yq: z(),
            yqd: z(),
        };
        p.filtered = p.contact_force();
        p
    }

    /// Sets the joint state (e.g. for tests).
    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) {
        self.q.copy_from_slice(q);
        self.qd.copy_from_slice(qd);
        self.filtered = self.contact_force();
        self.have_last = false;
    }

    /// True joint positions and velocities.
    pub fn state(&self) -> (&DVector<f64>, &DVector<f64>) {
        (&self.q, &self.qd)
    }

    /// The true robot's model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Contact force at the current state \[N\].
    pub fn contact_force(&mut self) -> Vector3<f64> {
        let (x, xd) = self.tool(true);
        self.env.force(&x, &xd)
    }

    fn tool(&mut self, current: bool) -> (Vector3<f64>, Vector3<f64>) {
        let (q, qd) = if current { (&self.q, &self.qd) } else { (&self.yq, &self.yqd) };
        let v = dynamics::tool_velocity(&self.model, &mut self.ws, q.as_slice(), qd.as_slice());
        let x = dynamics::tool_position(&self.model, &mut self.ws, q.as_slice());
        (x, Vector3::new(v[0], v[1], v[2]))
    }

    /// `q̈` at the scratch state `(yq, yqd)` into `k_qd[slot]`, `q̇` into `k_q[slot]`.
    fn derivative(&mut self, tau: &[f64], slot: usize) {
        let wrench = if self.env.is_empty() {
            None
        } else {
            let (x, xd) = self.tool(false);
            Some(Wrench::force(self.env.force(&x, &xd)))
        };
        for i in 0..tau.len() {
            let (f, v) = (&self.friction[i], self.yqd[i]);
            self.tau_net[i] = tau[i] - f.viscous * v - f.coulomb * (v / COULOMB_SMOOTHING).tanh();
        }
        let qdd = dynamics::forward_dynamics(
            &self.model,
            &mut self.ws,
            self.yq.as_slice(),
            self.yqd.as_slice(),
            self.tau_net.as_slice(),
            wrench.as_ref(),
        );
        self.k_qd[slot].copy_from(qdd);
        self.k_q[slot].copy_from(&self.yqd);
    }

    fn rk4(&mut self, tau: &[f64], h: f64) {
        self.yq.copy_from(&self.q);
        self.yqd.copy_from(&self.qd);
        self.derivative(tau, 0);
        for (slot, c) in [(1, 0.5), (2, 0.5), (3, 1.0)] {
            self.yq.copy_from(&self.q);
            self.yq.axpy(c * h, &self.k_q[slot - 1], 1.0);
            self.yqd.copy_from(&self.qd);
            self.yqd.axpy(c * h, &self.k_qd[slot - 1], 1.0);
            self.derivative(tau, slot);
        }
        for (slot, w) in [(0, 1.0), (1, 2.0), (2, 2.0), (3, 1.0)] {
            self.q.axpy(w * h / 6.0, &self.k_q[slot], 1.0);
            self.qd.axpy(w * h / 6.0, &self.k_qd[slot], 1.0);
        }
        self.t += h;
        // Force sensor: exact first-order low-pass over the step.
        let f = self.contact_force();
        let tf = self.sensors.force_filter_s;
        if tf > 0.0 {
            let alpha = 1.0 - (-h / tf).exp();
            self.filtered += (f - self.filtered) * alpha;
        } else {
            self.filtered = f;
        }
    }
}

impl Plant for SimPlant {
    fn n_dof(&self) -> usize {
        self.model.n_dof()
    }

    fn time(&self) -> f64 {
        self.t
    }

    fn measure(&mut self, out: &mut Sensors) {
        let res = self.sensors.encoder_resolution;
        if res > 0.0 {
            for i in 0..self.q.len() {
                out.q[i] = (self.q[i] / res).round() * res;
            }
            let dt = self.t - self.last_measure_t;
            if self.have_last && dt > 0.0 {
                for i in 0..out.q.len() {
                    out.qd[i] = (out.q[i] - self.last_quantised[i]) / dt;
                }
            } else {
                out.qd.copy_from(&self.qd);
            }
            self.last_quantised.copy_from(&out.q);
            self.have_last = true;
        } else {
            out.q.copy_from(&self.q);
            out.qd.copy_from(&self.qd);
        }
        self.last_measure_t = self.t;
        out.force = self.filtered;
        let sd = self.sensors.force_noise_n;
        if sd > 0.0 {
            for i in 0..3 {
                out.force[i] += sd * self.rng.gaussian();
            }
        }
    }

    fn advance(&mut self, tau: &[f64], dt: f64) {
        assert_eq!(tau.len(), self.q.len(), "tau length");
        let steps = (dt / self.substep).round().max(1.0) as usize;
        let h = dt / steps as f64;
        for _ in 0..steps {
            self.rk4(tau, h);
        }
    }

    fn truth(&mut self) -> Option<Truth> {
        let (x, xd) = self.tool(true);
        // `tool` left the workspace at the current placements.
        let axis = dynamics::tool_pose_after_fk(&self.model, &self.ws).rotation * Vector3::z();
        let f = self.env.force(&x, &xd);
        let normal_force = self.env.surfaces.iter().map(|s| s.normal_force(&x, &xd).0).sum();
        let energy = dynamics::kinetic_energy(&self.model, &mut self.ws, self.q.as_slice(), self.qd.as_slice())
            + dynamics::potential_energy(&self.model, &mut self.ws, self.q.as_slice());
        Some(Truth { tool: x, tool_velocity: xd, contact_force: f, normal_force, tool_axis: axis, energy })
    }
}
