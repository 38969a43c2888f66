//! The prediction model of the MPC: the closed loop of the impedance law on the
//! controller's robot model with the environment model (FORMULATION §7), rolled out over
//! the horizon, and the sensitivities of the torque map.
//!
//! The state is `ξ = (σ, σ̇, q, q̇, F)`. Per stage of `h` seconds the input `u = σ̈` is held;
//! σ integrates exactly, the joints with the same second-order (constant-acceleration) rule
//! `q⁺ = q + h q̇ + h²/2 q̈`, `q̇⁺ = q̇ + h q̈` so that joints and path stay consistent, and the
//! force sensor's low-pass exactly for the stage's environment force.
//!
//! Torque sensitivities. `τ_k = β1(ξ_k) u_k + β2(ξ_k)`: the coefficient of `u_k` is `β1`
//! of the rollout, exact. The states depend on the earlier inputs mainly through `σ_k, σ̇_k`:
//! the impedance law makes the deviation dynamics in the path frame independent of σ̈
//! (seed 000 eqs. 17–20), so the joints move with the path and the deviation rides along.
//! `∂τ/∂σ` and `∂τ/∂σ̇` are therefore taken from the path-projected dynamics
//! `τ = m(σ) σ̈ + c(σ) σ̇² + g(σ) + F_v q'(σ) σ̇` ([`PathSamples`], the planner's tables):
//! analytic, free at run time, exact for perfect tracking. The constraint *values* always come
//! from the nonlinear rollout, so a converged SQP point satisfies the nonlinear constraints.

use crate::impedance::{Impedance, Measured};
use crate::plan::reach::max_velocity_curve;
use crate::plan::PathSamples;
use crate::pvc::{acceleration_bounds, Bounds};
use crate::sim::Environment;
use nalgebra::{DVector, Vector3};

/// Path-projected torque coefficients on a uniform grid (per interval midpoint).
#[derive(Debug, Clone)]
pub struct PathTable {
    s0: f64,
    ds: f64,
    cells: usize,
    n: usize,
    m: Vec<f64>,
    c: Vec<f64>,
    g: Vec<f64>,
    dq: Vec<f64>,
    viscous: Vec<f64>,
    /// Maximum-velocity curve per interval \[m/s\] (∞ where none or no speed is feasible).
    mvc: Vec<f64>,
}

impl PathTable {
    /// From the planner's samples and the model's viscous friction.
    pub fn new(samples: &PathSamples, viscous: Vec<f64>) -> Self {
        let cells = samples.s.len() - 1;
        let s0 = samples.s[0];
        let ds = (samples.s[cells] - s0) / cells as f64;
        Self {
            s0,
            ds,
            cells,
            n: samples.n_dof,
            m: samples.m.clone(),
            c: samples.c.clone(),
            g: samples.g.clone(),
            dq: samples.dq_mid.clone(),
            viscous,
            mvc: max_velocity_curve(samples).into_iter().map(|b| b.map_or(f64::INFINITY, f64::sqrt)).collect(),
        }
    }

    /// The smallest maximum-velocity-curve speed over `[a, b]` \[m/s\]: the fastest the path
    /// can be passed there on the model at all (e.g. at zero-inertia points, where a joint's
    /// torque does not depend on σ̈ and only the speed keeps it within its limits).
    pub fn mvc_speed(&self, a: f64, b: f64) -> f64 {
        let (lo, hi) = (a.min(b), a.max(b));
        let cell = |x: f64| (((x - self.s0) / self.ds).floor().max(0.0) as usize).min(self.cells - 1);
        self.mvc[cell(lo)..=cell(hi)].iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Cell index and weight of the linear interpolation between midpoints at `σ`.
    fn locate(&self, sigma: f64) -> (usize, usize, f64) {
        let x = ((sigma - self.s0) / self.ds - 0.5).clamp(0.0, (self.cells - 1) as f64);
        let k = (x.floor() as usize).min(self.cells.saturating_sub(2));
        let k1 = (k + 1).min(self.cells - 1);
        (k, k1, (x - k as f64).clamp(0.0, 1.0))
    }

    fn value(&self, t: &[f64], at: (usize, usize, f64), i: usize) -> f64 {
        let (k, k1, w) = at;
        let (a, b) = (t[k * self.n + i], t[k1 * self.n + i]);
        a + w * (b - a)
    }

    /// `∂τ/∂σ` and `∂τ/∂σ̇` at `(σ, σ̇, u)`, into `d_sigma`, `d_speed`. The σ-slopes are
    /// secants over `window` (at least one cell): the distance a stage travels, the scale the
    /// linearisation is used on — a tangent at a curvature jump (a blend's end) would be huge
    /// and meaningless one stage away.
    pub fn sensitivities(
        &self,
        sigma: f64,
        sigma_d: f64,
        u: f64,
        window: f64,
        d_sigma: &mut [f64],
        d_speed: &mut [f64],
    ) {
        let half = 0.5 * window.max(self.ds);
        let (lo, hi) = (sigma - half, sigma + half);
        let (a0, a1, am) = (self.locate(lo), self.locate(hi), self.locate(sigma));
        let v2 = sigma_d * sigma_d;
        for i in 0..self.n {
            let slope = |t: &[f64]| (self.value(t, a1, i) - self.value(t, a0, i)) / (hi - lo);
            d_sigma[i] =
                slope(&self.m) * u + slope(&self.c) * v2 + slope(&self.g) + self.viscous[i] * slope(&self.dq) * sigma_d;
            d_speed[i] = 2.0 * self.value(&self.c, am, i) * sigma_d + self.viscous[i] * self.value(&self.dq, am, i);
        }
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
            bounds: vec![Bounds { lo: f64::NEG_INFINITY, hi: f64::INFINITY, admissible: true }; k],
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
            let m = Measured {
                sigma: self.sigma[k],
                sigma_d: self.sigma_d[k],
                q: self.q.as_slice(),
                qd: self.qd.as_slice(),
                force,
            };
            self.imp.affine(&m);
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
