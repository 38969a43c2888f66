//! The prediction model of the MPC: the closed loop of the impedance law on the
//! controller's robot model with the environment model (docs/mathematics.md §7), rolled out over
//! the horizon, and the sensitivities of the torque map.
//!
//! The state is `ξ = (σ, σ̇, q, q̇, F)`. Per stage of `h` seconds the input `u = σ̈` is held;
//! σ integrates exactly, the joints with the same second-order (constant-acceleration) rule
//! `q⁺ = q + h q̇ + h²/2 q̈`, `q̇⁺ = q̇ + h q̈` so that joints and path stay consistent, and the
//! force sensor's low-pass exactly for the stage's environment force.
//!
//! Every stage records the affine torque form `τ = β1 u + β2` at its predicted state and
//! the instantaneous σ̈ bounds it implies (Jia et al. eq. 15); the controller bounds the
//! stage's input by them. The speed dependence of the future torques enters through the SQP
//! (each iteration rolls out the new plan) and through the speed caps — the plan's curve and
//! the path's maximum-velocity curve ([`PathTable`]) at the predicted positions.

use crate::control::{acceleration_bounds, Bounds, Measured};
use crate::environment::Environment;
use crate::impedance::Impedance;
use crate::plan::reach::max_velocity_curve;
use crate::plan::PathSamples;
use nalgebra::{DVector, Vector3};

/// The path's maximum-velocity curve (the model's, from the planner's samples) per interval.
#[derive(Debug, Clone)]
pub struct PathTable {
    s0: f64,
    ds: f64,
    cells: usize,
    /// Maximum-velocity curve per interval \[m/s\] (∞ where none or no speed is feasible).
    mvc: Vec<f64>,
}

impl PathTable {
    /// From the planner's samples.
    pub fn new(samples: &PathSamples) -> Self {
        let cells = samples.s.len() - 1;
        let s0 = samples.s[0];
        let ds = (samples.s[cells] - s0) / cells as f64;
        let mvc = max_velocity_curve(samples).into_iter().map(|b| b.map_or(f64::INFINITY, f64::sqrt)).collect();
        Self { s0, ds, cells, mvc }
    }

    /// The smallest maximum-velocity-curve speed over `[a, b]` \[m/s\]: the fastest the path
    /// can be passed there on the model at all (e.g. at zero-inertia points, where a joint's
    /// torque does not depend on σ̈ and only the speed keeps it within its limits).
    pub fn mvc_speed(&self, a: f64, b: f64) -> f64 {
        let (lo, hi) = (a.min(b), a.max(b));
        let cell = |x: f64| (((x - self.s0) / self.ds).floor().max(0.0) as usize).min(self.cells - 1);
        self.mvc[cell(lo)..=cell(hi)].iter().copied().fold(f64::INFINITY, f64::min)
    }
}

/// The closed-loop rollout over the horizon, with every stage's affine torque form.
#[derive(Debug, Clone)]
pub struct Rollout {
    imp: Impedance,
    env: Environment,
    /// Force-sensor time constant \[s\] (0: no filter).
    force_filter: f64,
    n: usize,
    /// Stages.
    pub k: usize,
    /// Stage length \[s\].
    pub h: f64,
    tau_lo: Vec<f64>,
    tau_hi: Vec<f64>,
    q: DVector<f64>,
    qd: DVector<f64>,
    qdd: DVector<f64>,
    /// σ at the stage starts, `k + 1` values.
    pub sigma: Vec<f64>,
    /// σ̇ at the stage starts, `k + 1` values.
    pub sigma_d: Vec<f64>,
    /// `β1` per stage and joint (`k·n + i`).
    pub beta1: Vec<f64>,
    /// `β2` per stage and joint.
    pub beta2: Vec<f64>,
    /// Instantaneous bounds per stage (the actuator limits).
    pub bounds: Vec<Bounds>,
}

impl Rollout {
    /// For `k` stages of `h` seconds; `tau_max` symmetric limits.
    pub fn new(imp: Impedance, env: Environment, force_filter: f64, tau_max: &[f64], k: usize, h: f64) -> Self {
        let n = tau_max.len();
        Self {
            imp,
            env,
            force_filter,
            n,
            k,
            h,
            tau_lo: tau_max.iter().map(|t| -t).collect(),
            tau_hi: tau_max.to_vec(),
            q: DVector::zeros(n),
            qd: DVector::zeros(n),
            qdd: DVector::zeros(n),
            sigma: vec![0.0; k + 1],
            sigma_d: vec![0.0; k + 1],
            beta1: vec![0.0; k * n],
            beta2: vec![0.0; k * n],
            bounds: vec![Bounds::FREE; k],
        }
    }

    /// The impedance law the prediction uses.
    pub fn impedance(&self) -> &Impedance {
        &self.imp
    }

    /// Joints.
    pub fn n_dof(&self) -> usize {
        self.n
    }

    /// Rolls the closed loop out from `m0` under the inputs `u` (`k` values). Returns `false`
    /// when the prediction leaves the finite numbers (the caller falls back). Allocation-free.
    pub fn run(&mut self, m0: &Measured, u: &[f64]) -> bool {
        let (n, h) = (self.n, self.h);
        self.q.as_mut_slice().copy_from_slice(m0.q);
        self.qd.as_mut_slice().copy_from_slice(m0.qd);
        let mut force = m0.force;
        self.sigma[0] = m0.sigma;
        self.sigma_d[0] = m0.sigma_d;
        let decay = if self.force_filter > 0.0 { (-h / self.force_filter).exp() } else { 0.0 };
        for k in 0..self.k {
            self.imp.affine(self.sigma[k], self.sigma_d[k], self.q.as_slice(), self.qd.as_slice(), &force);
            let (b1, b2) = (&self.imp.beta1, &self.imp.beta2);
            self.beta1[k * n..(k + 1) * n].copy_from_slice(b1.as_slice());
            self.beta2[k * n..(k + 1) * n].copy_from_slice(b2.as_slice());
            self.bounds[k] = acceleration_bounds(b1.as_slice(), b2.as_slice(), &self.tau_lo, &self.tau_hi);
            let dev = self.imp.deviation;
            let f_env: Vector3<f64> = self.env.force(&dev.tool, &dev.tool_velocity);
            let uk = u[k];
            self.imp.closed_loop_acceleration(uk, &force, &f_env, self.qdd.as_mut_slice());
            for i in 0..n {
                let a = self.qdd[i];
                self.q[i] += h * self.qd[i] + 0.5 * h * h * a;
                self.qd[i] += h * a;
            }
            force = f_env + (force - f_env) * decay;
            let (s, v) = (self.sigma[k], self.sigma_d[k]);
            self.sigma[k + 1] = s + h * v + 0.5 * h * h * uk;
            self.sigma_d[k + 1] = v + h * uk;
            let finite = self.sigma[k + 1].is_finite()
                && self.sigma_d[k + 1].is_finite()
                && self.qd.iter().chain(self.q.iter()).all(|x| x.is_finite())
                && self.imp.beta2.iter().all(|x| x.is_finite());
            if !finite {
                return false;
            }
        }
        true
    }

    /// Joint positions and velocities at the end of the last rollout (after `k` stages).
    pub fn final_joints(&self) -> (&[f64], &[f64]) {
        (self.q.as_slice(), self.qd.as_slice())
    }

    /// Predicted torque of stage `k`, joint `i` under input `u`.
    pub fn torque(&self, k: usize, i: usize, u: f64) -> f64 {
        let j = k * self.n + i;
        self.beta1[j] * u + self.beta2[j]
    }

    /// Stages whose predicted bounds are inadmissible (`σ̈_min > σ̈_max`, or a joint σ̈ cannot
    /// move is beyond its limit).
    pub fn inadmissible_steps(&self) -> u32 {
        self.bounds.iter().filter(|b| !b.admissible).count() as u32
    }
}
