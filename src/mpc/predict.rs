//! The prediction model of the MPC (docs/mathematics.md §7): the closed loop of the robot
//! side's impedance law with the robot as the controller currently believes it is — the model
//! corrected by the online estimate ([`Correction`]: an inertia scale κ and a per-joint torque
//! `w`) — and the environment model, rolled out over the horizon; and the sensitivities of the
//! stage torques to the stage's path state.
//!
//! The state is `ξ = (σ, σ̇, q, q̇, F)`. Per stage of `h` seconds the input `u = σ̈` is held;
//! σ integrates exactly, the joints with the constant-acceleration rule
//! `q⁺ = q + h q̇ + h²/2 q̈`, `q̇⁺ = q̇ + h q̈` (`q̈` the corrected robot's response to the law's
//! torque), and the force sensor's low-pass exactly for the stage's environment force. Every
//! stage records the law's affine form `τ = β1 u + β2` at its predicted state.
//!
//! **Linearisation.** The torques of stage `k` depend on earlier inputs through the stage's
//! state. Under the impedance law the model's tracking error obeys the target impedance, which
//! does not depend on σ̈: an input moves the whole robot along the path with the reference. So
//! the state's response to the inputs is, to first order, `δq = q'(σ) δσ`,
//! `δq̇ = q'(σ) δσ̇ + q''(σ) σ̇ δσ`, and the torque map linearises as
//!
//! ```text
//! τ_k ≈ τ̄_k + β1_k δu_k + P_k δσ_k + V_k δσ̇_k,      δσ_k, δσ̇_k linear in δu_0 … δu_{k−1}
//! ```
//!
//! with `P_k`, `V_k` the directional derivatives of `τ(ū_k)` along the path and along the
//! speed — forward differences of the law (two extra evaluations per stage), one-sided away
//! from the path's breakpoints (curvature jumps are steps of the torque, not slopes). What this
//! leaves out is first order in the model mismatch (a heavier robot lags the reference by
//! `≈ (1 − 1/κ) σ̈ / ω²`); the rollout itself, which the SQP repeats, is the full nonlinear
//! model.

use crate::control::{acceleration_bounds, Bounds, Measured};
use crate::environment::Environment;
use crate::impedance::Impedance;
use crate::path::{JointPath, JointPoint, TabulatedPath};
use crate::plan::reach::max_velocity_curve;
use crate::plan::PathSamples;
use nalgebra::{DVector, Vector3};
use std::sync::Arc;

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
    /// can be passed there at all (e.g. at zero-inertia points, where a joint's torque does
    /// not depend on σ̈ and only the speed keeps it within its limits).
    pub fn mvc_speed(&self, a: f64, b: f64) -> f64 {
        let (lo, hi) = (a.min(b), a.max(b));
        let cell = |x: f64| (((x - self.s0) / self.ds).floor().max(0.0) as usize).min(self.cells - 1);
        self.mvc[cell(lo)..=cell(hi)].iter().copied().fold(f64::INFINITY, f64::min)
    }
}

/// The path dynamics of the model along the path, `τ = m(σ) σ̈ + c(σ) σ̇² + g(σ)` (the robot
/// on the path, the planner's samples), differentiated along σ: the prediction's `∂τ/∂σ`
/// without evaluating the law again (a robot moved along the path with its reference keeps its
/// tracking error, so the law's torque changes like the path dynamics). One-sided at the
/// path's breakpoints, where the curvature and so `c` jump; the Coulomb friction in `g` is a
/// step where a joint reverses (no slope), so it is left out of `∂g/∂σ`.
#[derive(Debug, Clone)]
pub struct PathSlopes {
    mid: Vec<f64>,
    n: usize,
    dm: Vec<f64>,
    dc: Vec<f64>,
    dg: Vec<f64>,
}

impl PathSlopes {
    /// From the planner's samples (intervals not straddling the breakpoints `breaks`) and the
    /// joints' Coulomb friction `coulomb` \[N m\] (the samples' `g` includes it).
    pub fn new(samples: &PathSamples, breaks: &[f64], coulomb: &[f64]) -> Self {
        let (cells, n) = (samples.intervals(), samples.n_dof);
        let mid: Vec<f64> = (0..cells).map(|k| 0.5 * (samples.s[k] + samples.s[k + 1])).collect();
        let crosses = |a: f64, b: f64| breaks.iter().any(|x| *x > a && *x < b);
        let (mut dm, mut dc, mut dg) = (vec![0.0; cells * n], vec![0.0; cells * n], vec![0.0; cells * n]);
        for k in 0..cells {
            let lo = if k > 0 && !crosses(mid[k - 1], mid[k]) { k - 1 } else { k };
            let hi = if k + 1 < cells && !crosses(mid[k], mid[k + 1]) { k + 1 } else { k };
            if hi == lo {
                continue;
            }
            let ds = mid[hi] - mid[lo];
            let smooth_g = |j: usize, i: usize| {
                let dq = samples.dq_mid[j];
                samples.g[j] - coulomb[i] * dq.signum() * f64::from(dq != 0.0)
            };
            for i in 0..n {
                let (a, b) = (lo * n + i, hi * n + i);
                dm[k * n + i] = (samples.m[b] - samples.m[a]) / ds;
                dc[k * n + i] = (samples.c[b] - samples.c[a]) / ds;
                dg[k * n + i] = (smooth_g(b, i) - smooth_g(a, i)) / ds;
            }
        }
        Self { mid, n, dm, dc, dg }
    }

    /// `∂τ/∂σ` per joint at `sigma` for the speed `v` and path acceleration `u`, into `out`.
    pub fn slope(&self, sigma: f64, v: f64, u: f64, out: &mut [f64]) {
        let k = self.mid.partition_point(|x| *x <= sigma).saturating_sub(1).min(self.mid.len() - 1);
        for (i, o) in out.iter_mut().enumerate().take(self.n) {
            let j = k * self.n + i;
            *o = self.dm[j] * u + self.dc[j] * v * v + self.dg[j];
        }
    }
}

/// The controller's belief of how the robot differs from its model.
#[derive(Debug, Clone, PartialEq)]
pub struct Correction {
    /// Inertia scale κ (masses and inertias ≈ κ × the model's).
    pub kappa: f64,
    /// Per-joint torque the model lacks \[N m\].
    pub w: Vec<f64>,
    /// Per-joint viscous friction the model lacks \[N m s/rad\] (its torque `b q̇` adds to `w`).
    pub viscous: Vec<f64>,
}

impl Correction {
    /// The model itself (κ = 1, w = 0, no extra friction) for `n` joints.
    pub fn none(n: usize) -> Self {
        Self { kappa: 1.0, w: vec![0.0; n], viscous: vec![0.0; n] }
    }

    /// The extra torque at joint speeds `qd`, into `out`.
    pub fn torque(&self, qd: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.w[i] + self.viscous[i] * qd[i];
        }
    }
}

/// The closed-loop rollout over the horizon, with every stage's affine torque form and its
/// sensitivities.
#[derive(Debug, Clone)]
pub struct Rollout {
    imp: Impedance,
    env: Environment,
    n: usize,
    /// Stages.
    pub k: usize,
    /// Stage lengths \[s\] (`k`).
    pub steps: Vec<f64>,
    /// The force sensor's decay over each stage.
    decays: Vec<f64>,
    /// Integration sub-steps per stage and the filter's decay over one of them.
    subs: Vec<usize>,
    sub_decays: Vec<f64>,
    tau_lo: Vec<f64>,
    tau_hi: Vec<f64>,
    /// The robot as the prediction believes it is.
    pub correction: Correction,
    path: Option<(Arc<TabulatedPath>, Vec<f64>, PathSlopes)>,
    slope: Vec<f64>,
    jp: JointPoint,
    q: DVector<f64>,
    qd: DVector<f64>,
    qdd: DVector<f64>,
    qda: DVector<f64>,
    /// σ at the stage starts, `k + 1` values.
    pub sigma: Vec<f64>,
    /// σ̇ at the stage starts, `k + 1` values.
    pub sigma_d: Vec<f64>,
    /// `β1` per stage and joint (`k·n + i`).
    pub beta1: Vec<f64>,
    /// `β2` per stage and joint.
    pub beta2: Vec<f64>,
    /// `∂τ/∂σ` along the path at the stage's input, per stage and joint \[N m/m\].
    pub dtau_dsigma: Vec<f64>,
    /// `∂τ/∂σ̇` along the speed, per stage and joint \[N m s/m\].
    pub dtau_dsigma_d: Vec<f64>,
    /// Instantaneous bounds per stage (the actuator limits).
    pub bounds: Vec<Bounds>,
    /// Per stage: the fraction of the stage at which the path passes a breakpoint (a curvature
    /// jump, where the torques jump), NaN when it passes none.
    pub event_fraction: Vec<f64>,
    /// `β1` just after the stage's breakpoint, at the predicted state there, per stage and joint.
    pub event_beta1: Vec<f64>,
    /// `β2` just after the stage's breakpoint.
    pub event_beta2: Vec<f64>,
    /// `∂τ/∂σ̇` just after the stage's breakpoint, at the stage's input (with sensitivities).
    pub event_dtau_dsigma_d: Vec<f64>,
    qe: DVector<f64>,
    qde: DVector<f64>,
    w_eff: Vec<f64>,
}

impl Rollout {
    /// For stages of the lengths `steps` \[s\]; `tau_max` symmetric limits. No sensitivities
    /// until a path is given ([`Rollout::with_path`]).
    pub fn new(imp: Impedance, env: Environment, force_filter: f64, tau_max: &[f64], steps: &[f64]) -> Self {
        let n = tau_max.len();
        let k = steps.len();
        let z = || DVector::zeros(n);
        let decays: Vec<f64> =
            steps.iter().map(|h| if force_filter > 0.0 { (-h / force_filter).exp() } else { 0.0 }).collect();
        Self {
            imp,
            env,
            n,
            k,
            steps: steps.to_vec(),
            subs: vec![1; k],
            sub_decays: decays.clone(),
            decays,
            tau_lo: tau_max.iter().map(|t| -t).collect(),
            tau_hi: tau_max.to_vec(),
            correction: Correction::none(n),
            path: None,
            slope: vec![0.0; n],
            jp: JointPoint::zeros(n),
            q: z(),
            qd: z(),
            qdd: z(),
            qda: z(),
            sigma: vec![0.0; k + 1],
            sigma_d: vec![0.0; k + 1],
            beta1: vec![0.0; k * n],
            beta2: vec![0.0; k * n],
            dtau_dsigma: vec![0.0; k * n],
            dtau_dsigma_d: vec![0.0; k * n],
            bounds: vec![Bounds::FREE; k],
            event_fraction: vec![f64::NAN; k],
            event_beta1: vec![0.0; k * n],
            event_beta2: vec![0.0; k * n],
            event_dtau_dsigma_d: vec![0.0; k * n],
            qe: z(),
            qde: z(),
            w_eff: vec![0.0; n],
        }
    }

    /// Integrates each stage longer than `h_max` \[s\] in equal sub-steps of at most `h_max`,
    /// the law and the model re-evaluated at each (the stage's torques and sensitivities stay
    /// those at its start). The one-step rule is unstable over long stages where the closed loop
    /// has a fast mode (the Panda in stiff contact at 10 ms); `None` or a non-positive value:
    /// one step per stage.
    pub fn with_max_substep(mut self, h_max: Option<f64>) -> Self {
        for (k, &h) in self.steps.iter().enumerate() {
            let subs = match h_max {
                Some(m) if m > 0.0 && h > m => (h / m - 1e-9).ceil() as usize,
                _ => 1,
            };
            self.subs[k] = subs;
            self.sub_decays[k] = self.decays[k].powf(1.0 / subs as f64);
        }
        self
    }

    /// The joint path `q(σ)` the sensitivities move the robot along, and the model's path
    /// dynamics on it (`samples`, the planner's, for `∂τ/∂σ`).
    pub fn with_path(mut self, path: Arc<TabulatedPath>, samples: &PathSamples) -> Self {
        let breaks = path.breakpoints();
        let coulomb: Vec<f64> = self.imp.model().joints.iter().map(|j| j.friction.coulomb).collect();
        let slopes = PathSlopes::new(samples, &breaks, &coulomb);
        self.path = Some((path, breaks, slopes));
        self
    }

    /// The impedance law the prediction uses.
    pub fn impedance(&self) -> &Impedance {
        &self.imp
    }

    /// Joints.
    pub fn n_dof(&self) -> usize {
        self.n
    }

    /// The instantaneous bounds of the law at a measured state.
    pub fn bounds_at(&mut self, m: &Measured) -> Bounds {
        self.imp.affine(m.sigma, m.sigma_d, m.q, m.qd, &m.force);
        acceleration_bounds(self.imp.beta1.as_slice(), self.imp.beta2.as_slice(), &self.tau_lo, &self.tau_hi)
    }

    /// [`Rollout::bounds_at`] taken as the rollout's stage 0 (its `β1`, `β2` and bounds): for
    /// a cycle whose prediction failed before it reached them. `None` when the law's affine
    /// form is not finite there.
    pub fn stage0_at(&mut self, m: &Measured) -> Option<Bounds> {
        let b = self.bounds_at(m);
        let (b1, b2) = (self.imp.beta1.as_slice(), self.imp.beta2.as_slice());
        if !b1.iter().chain(b2).all(|x| x.is_finite()) {
            return None;
        }
        let n = self.n;
        self.beta1[..n].copy_from_slice(b1);
        self.beta2[..n].copy_from_slice(b2);
        self.bounds[0] = b;
        Some(b)
    }

    /// `β1`, `β2` of the last [`Rollout::bounds_at`].
    pub fn affine_form(&self) -> (&[f64], &[f64]) {
        (self.imp.beta1.as_slice(), self.imp.beta2.as_slice())
    }

    /// Rolls the closed loop out from `m0` under the inputs `u` (`k` values); with
    /// `sensitivities` (and a path) also `∂τ/∂σ`, `∂τ/∂σ̇` per stage. Returns `false` when the
    /// prediction leaves the finite numbers (the caller falls back). Allocation-free.
    pub fn run(&mut self, m0: &Measured, u: &[f64], sensitivities: bool) -> bool {
        let n = self.n;
        self.q.as_mut_slice().copy_from_slice(m0.q);
        self.qd.as_mut_slice().copy_from_slice(m0.qd);
        let mut force = m0.force;
        self.sigma[0] = m0.sigma;
        self.sigma_d[0] = m0.sigma_d;
        for k in 0..self.k {
            let h = self.steps[k];
            let (s, v, uk) = (self.sigma[k], self.sigma_d[k], u[k]);
            self.imp.affine(s, v, self.q.as_slice(), self.qd.as_slice(), &force);
            let r = k * n..(k + 1) * n;
            self.beta1[r.clone()].copy_from_slice(self.imp.beta1.as_slice());
            self.beta2[r.clone()].copy_from_slice(self.imp.beta2.as_slice());
            self.bounds[k] =
                acceleration_bounds(self.imp.beta1.as_slice(), self.imp.beta2.as_slice(), &self.tau_lo, &self.tau_hi);
            let dev = self.imp.deviation;
            let f_env: Vector3<f64> = self.env.force(&dev.tool, &dev.tool_velocity);
            self.correction.torque(self.qd.as_slice(), &mut self.w_eff);
            let kappa = self.correction.kappa;
            self.imp.plant_acceleration(uk, &force, &f_env, kappa, &self.w_eff, self.qdd.as_mut_slice());
            if sensitivities && self.path.is_some() {
                self.sensitivities(k, &force, uk);
            }
            self.event(k, &force, uk, sensitivities);
            let subs = self.subs[k];
            let hs = h / subs as f64;
            let mut f_env = f_env;
            for sub in 0..subs {
                if sub > 0 {
                    // The law and the model at the sub-step's state (σ exactly).
                    let ts = sub as f64 * hs;
                    let (ss, vs) = (s + v * ts + 0.5 * uk * ts * ts, v + uk * ts);
                    self.imp.affine(ss, vs, self.q.as_slice(), self.qd.as_slice(), &force);
                    let dev = self.imp.deviation;
                    f_env = self.env.force(&dev.tool, &dev.tool_velocity);
                    self.correction.torque(self.qd.as_slice(), &mut self.w_eff);
                    self.imp.plant_acceleration(uk, &force, &f_env, kappa, &self.w_eff, self.qdd.as_mut_slice());
                }
                for i in 0..n {
                    let a = self.qdd[i];
                    self.q[i] += hs * self.qd[i] + 0.5 * hs * hs * a;
                    self.qd[i] += hs * a;
                }
                force = f_env + (force - f_env) * self.sub_decays[k];
            }
            self.sigma[k + 1] = s + h * v + 0.5 * h * h * uk;
            self.sigma_d[k + 1] = v + h * uk;
            let finite = self.sigma[k + 1].is_finite()
                && self.sigma_d[k + 1].is_finite()
                && self.qd.iter().chain(self.q.iter()).all(|x| x.is_finite())
                && self.beta2[r].iter().all(|x| x.is_finite());
            if !finite {
                return false;
            }
        }
        true
    }

    /// A feasible first guess: rolls out from `m0` choosing each stage's input as `desired(σ,
    /// σ̇)` clamped to the stage's instantaneous bounds at its predicted state (the smaller
    /// bound when they are inadmissible) — instantaneous PVC along the horizon — into `u`.
    /// Returns `false` when the prediction leaves the finite numbers. Allocation-free.
    pub fn run_greedy(&mut self, m0: &Measured, u: &mut [f64], mut desired: impl FnMut(f64, f64, f64) -> f64) -> bool {
        let n = self.n;
        self.q.as_mut_slice().copy_from_slice(m0.q);
        self.qd.as_mut_slice().copy_from_slice(m0.qd);
        let mut force = m0.force;
        let (mut s, mut v) = (m0.sigma, m0.sigma_d);
        for (k, uk) in u.iter_mut().enumerate().take(self.k) {
            let h = self.steps[k];
            let decay = self.decays[k];
            self.imp.affine(s, v, self.q.as_slice(), self.qd.as_slice(), &force);
            let b =
                acceleration_bounds(self.imp.beta1.as_slice(), self.imp.beta2.as_slice(), &self.tau_lo, &self.tau_hi);
            let want = desired(s, v, h);
            let mut a = if b.admissible { want.clamp(b.lo, b.hi) } else { b.lo.min(b.hi) };
            if !a.is_finite() {
                a = 0.0;
            }
            if v + h * a < 0.0 {
                a = -v / h;
            }
            *uk = a;
            let dev = self.imp.deviation;
            let f_env: Vector3<f64> = self.env.force(&dev.tool, &dev.tool_velocity);
            self.correction.torque(self.qd.as_slice(), &mut self.w_eff);
            let kappa = self.correction.kappa;
            self.imp.plant_acceleration(a, &force, &f_env, kappa, &self.w_eff, self.qdd.as_mut_slice());
            for i in 0..n {
                let acc = self.qdd[i];
                self.q[i] += h * self.qd[i] + 0.5 * h * h * acc;
                self.qd[i] += h * acc;
            }
            force = f_env + (force - f_env) * decay;
            s += h * v + 0.5 * h * h * a;
            v = (v + h * a).max(0.0);
            if !(s.is_finite() && v.is_finite() && self.q.iter().chain(self.qd.iter()).all(|x| x.is_finite())) {
                return false;
            }
        }
        true
    }

    /// The law just after a breakpoint the path passes during stage `k` (at the state the
    /// stage's constant accelerations predict there), or NaN in `event_fraction`; with
    /// `sensitivities` also its derivative along the speed there.
    fn event(&mut self, k: usize, force: &Vector3<f64>, u: f64, sensitivities: bool) {
        self.event_fraction[k] = f64::NAN;
        let Some((_, breaks, _)) = &self.path else { return };
        let (s, v, h, n) = (self.sigma[k], self.sigma_d[k], self.steps[k], self.n);
        let s1 = s + h * v + 0.5 * h * h * u;
        let next = breaks.partition_point(|b| *b <= s);
        let Some(&b) = breaks.get(next).filter(|b| **b <= s1) else { return };
        // σ(τ) = s + v τ + u τ²/2 = b.
        let d = b - s;
        let tau = if u.abs() < 1e-12 {
            if v > 0.0 {
                d / v
            } else {
                return;
            }
        } else {
            let disc = v * v + 2.0 * u * d;
            if disc < 0.0 {
                return;
            }
            (-v + disc.sqrt()) / u
        };
        if !(tau.is_finite() && (0.0..=h).contains(&tau)) {
            return;
        }
        for i in 0..n {
            let a = self.qdd[i];
            self.qe[i] = self.q[i] + tau * self.qd[i] + 0.5 * tau * tau * a;
            self.qde[i] = self.qd[i] + tau * a;
        }
        let after = b + 1e-9 * (1.0 + b.abs());
        let ve = v + u * tau;
        self.imp.affine(after, ve, self.qe.as_slice(), self.qde.as_slice(), force);
        let r = k * n..(k + 1) * n;
        self.event_beta1[r.clone()].copy_from_slice(self.imp.beta1.as_slice());
        self.event_beta2[r.clone()].copy_from_slice(self.imp.beta2.as_slice());
        self.event_fraction[k] = tau / h;
        if !sensitivities {
            return;
        }
        // Along the speed at the breakpoint, on the segment after it.
        let dv = self.speed_probe(after, ve, true, force);
        for (j, i) in r.enumerate() {
            let t0 = self.event_beta1[i] * u + self.event_beta2[i];
            let t1 = self.imp.beta1[j] * u + self.imp.beta2[j];
            self.event_dtau_dsigma_d[i] = (t1 - t0) / dv;
        }
    }

    /// `∂τ/∂σ` (from the path dynamics, [`PathSlopes`]) and `∂τ/∂σ̇` (the law at the stage's
    /// placements, speeds moved with the reference's) of stage `k` at its input `u` (the law's
    /// caches are overwritten: call after the stage's own response is taken).
    fn sensitivities(&mut self, k: usize, force: &Vector3<f64>, u: f64) {
        let n = self.n;
        let (s, v) = (self.sigma[k], self.sigma_d[k]);
        let Some((_, _, slopes)) = &self.path else { return };
        slopes.slope(s, v, u, &mut self.slope);
        let r = k * n..(k + 1) * n;
        self.dtau_dsigma[r.clone()].copy_from_slice(&self.slope);
        // Along the speed (β1 does not depend on speeds).
        let dv = self.speed_probe(s, v, false, force);
        for (j, i) in r.enumerate() {
            let t0 = self.beta1[i] * u + self.beta2[i];
            self.dtau_dsigma_d[i] = (self.beta1[i] * u + self.imp.beta2[j] - t0) / dv;
        }
    }

    /// The law's speed-dependent part re-evaluated (into the law's `β2`) at path speed `v + δv`
    /// with the robot's joint speeds moved with the reference's (`q̇ + q'(σ) δv`, from the stage
    /// start's `q̇`, or from the breakpoint's with `at_event`); returns `δv`. Needs a path and a
    /// preceding `affine` at the same placements.
    fn speed_probe(&mut self, sigma: f64, v: f64, at_event: bool, force: &Vector3<f64>) -> f64 {
        let dv = 1e-6 * (1.0 + v.abs());
        if let Some((path, _, _)) = &self.path {
            path.eval(sigma, &mut self.jp);
        }
        let base = if at_event { &self.qde } else { &self.qd };
        for i in 0..self.n {
            self.qda[i] = base[i] + self.jp.dq[i] * dv;
        }
        self.imp.affine_speed(sigma, v + dv, self.qda.as_slice(), force);
        dv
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

    /// The largest torque excess of the last [`Rollout::run`] under its inputs `u`, relative to
    /// the limits (negative: every stage's torques within them), from each stage's torque map at
    /// its predicted state — what the nonlinear closed loop would ask for.
    pub fn max_torque_excess(&self, u: &[f64]) -> f64 {
        let n = self.n;
        let mut worst = f64::NEG_INFINITY;
        for (k, &uk) in u.iter().enumerate().take(self.k) {
            for i in 0..n {
                let tau = self.beta1[k * n + i] * uk + self.beta2[k * n + i];
                let scale = self.tau_hi[i].max(-self.tau_lo[i]);
                worst = worst.max((tau - self.tau_hi[i]).max(self.tau_lo[i] - tau) / scale);
            }
        }
        worst
    }

    /// Stages whose predicted bounds are inadmissible (`σ̈_min > σ̈_max`, or a joint σ̈ cannot
    /// move is beyond its limit).
    pub fn inadmissible_steps(&self) -> u32 {
        self.bounds.iter().filter(|b| !b.admissible).count() as u32
    }
}
