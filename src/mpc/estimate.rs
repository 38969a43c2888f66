//! Online model correction for offset-free prediction (docs/mathematics.md §7): how the robot
//! differs from the model, estimated from its measured response to the torques the known law
//! applied — nothing learned offline.
//!
//! The robot is modelled as `κ M̂(q) q̈ + κ n̂(q, q̇) + F̂(q̇) + w + B q̇ = τ + Jᵀ F`: masses and
//! inertias `κ` × the model's (one scale, shared by all bodies), a per-joint torque `w` and a
//! per-joint viscous friction `B = diag(b_i)` the model lacks. Each control period gives one
//! equation per joint from the applied torque `τ` (the law's, at the previous measured state,
//! under the σ̈ the robot applied, saturated as the drives saturate it; none when it is not known:
//! [`Estimator::forget_torque`]) and the measured mean acceleration
//! `a = (q̇_k − q̇_{k−1})/Δt`:
//!
//! ```text
//! κ φ_i + w_i + b_i q̇_i = y_i,      φ = M̂ a + n̂ = RNEA(q, q̇, a),      y = τ + Jᵀ F − F̂(q̇)
//! ```
//!
//! (without `b` an unmodelled friction, correlated with the speed of an accelerating arm, would
//! be read as inertia).
//!
//! solved by recursive least squares with exponential forgetting (time constant
//! `estimate_time_s`) and a prior (`κ = 1`, `w = 0`) that holds the estimate where the data say
//! nothing (a horizontal arm at rest); each joint's rows are normalised by its torque limit. The
//! estimate is bounded (`κ ∈ [0.7, 1.5]`, `|w_i| ≤ 0.3 τ_max,i`, `0 ≤ b_i ≤ 0.1 τ_max,i` s/rad),
//! so a sensor glitch or an
//! impact cannot throw the prediction off. Allocation-free after [`Estimator::new`].

use super::predict::Correction;
use crate::control::Measured;
use crate::dynamics::{self, Workspace, Wrench};
use crate::model::RobotModel;
use nalgebra::{DMatrix, DVector, Vector3};
use std::sync::Arc;

/// Bounds of the inertia-scale estimate.
pub const KAPPA_RANGE: (f64, f64) = (0.7, 1.5);
/// Bound of the torque estimate, as a fraction of each joint's limit.
pub const W_FRACTION: f64 = 0.3;
/// Bound of the viscous-friction estimate \[s/rad × the joint's limit\].
pub const VISCOUS_FRACTION: f64 = 0.1;
/// Joint speed that normalises the viscous regressor \[rad/s\].
const SPEED_SCALE: f64 = 1.0;

/// The recursive estimator.
#[derive(Debug, Clone)]
pub struct Estimator {
    model: Arc<RobotModel>,
    ws: Workspace,
    n: usize,
    tau_scale: Vec<f64>,
    time_constant: f64,
    info: DMatrix<f64>,
    rhs: DVector<f64>,
    prior: Vec<f64>,
    sol: DMatrix<f64>,
    theta: DVector<f64>,
    /// The estimate in use.
    pub correction: Correction,
    prev_q: DVector<f64>,
    prev_qd: DVector<f64>,
    prev_force: Vector3<f64>,
    prev_tau: DVector<f64>,
    prev_t: f64,
    have_state: bool,
    have_torque: bool,
    acc: DVector<f64>,
    fric: Vec<f64>,
    phi: Vec<f64>,
    y: Vec<f64>,
}

impl Estimator {
    /// For `model` with symmetric torque limits `tau_max`; `time_constant` \[s\] is the
    /// forgetting horizon of the least squares.
    pub fn new(model: Arc<RobotModel>, tau_max: &[f64], time_constant: f64) -> Self {
        let n = model.n_dof();
        let p = 2 * n + 1;
        // The prior in units of normalised samples: κ = 1 as strongly as ~1 sample at a torque
        // of a tenth of the limit, w = 0 and b = 0 as ~20 samples.
        let mut prior = vec![20.0; p];
        prior[0] = 0.01;
        Self {
            ws: Workspace::new(&model),
            model,
            n,
            tau_scale: tau_max.to_vec(),
            time_constant,
            info: DMatrix::zeros(p, p),
            rhs: DVector::zeros(p),
            prior,
            sol: DMatrix::zeros(p, p),
            theta: DVector::zeros(p),
            correction: Correction::none(n),
            prev_q: DVector::zeros(n),
            prev_qd: DVector::zeros(n),
            prev_force: Vector3::zeros(),
            prev_tau: DVector::zeros(n),
            prev_t: 0.0,
            have_state: false,
            have_torque: false,
            acc: DVector::zeros(n),
            fric: vec![0.0; n],
            phi: vec![0.0; n],
            y: vec![0.0; n],
        }
    }

    /// Back to the prior (a new run).
    pub fn reset(&mut self) {
        self.info.fill(0.0);
        self.rhs.fill(0.0);
        self.correction = Correction::none(self.n);
        self.have_state = false;
        self.have_torque = false;
    }

    /// Takes the measured state at time `t` \[s\]: with the previous state and the torque applied
    /// from it, one equation per joint; then remembers this state. Allocation-free.
    pub fn update(&mut self, t: f64, m: &Measured) {
        let n = self.n;
        let dt = t - self.prev_t;
        if self.have_state && self.have_torque && dt > 0.0 && dt.is_finite() {
            for i in 0..n {
                self.acc[i] = (m.qd[i] - self.prev_qd[i]) / dt;
            }
            let (q, qd) = (self.prev_q.as_slice(), self.prev_qd.as_slice());
            let phi = dynamics::rnea(&self.model, &mut self.ws, q, qd, self.acc.as_slice(), None);
            self.phi.copy_from_slice(phi.as_slice());
            let wrench = Wrench::force(self.prev_force);
            // RNEA with the tool force is M̂ a + n̂ − Jᵀ F: the difference is Jᵀ F.
            let with_f = dynamics::rnea(&self.model, &mut self.ws, q, qd, self.acc.as_slice(), Some(&wrench));
            dynamics::friction(&self.model, qd, &mut self.fric);
            for i in 0..n {
                self.y[i] = self.prev_tau[i] + (self.phi[i] - with_f[i]) - self.fric[i];
            }
            let lambda = (-dt / self.time_constant).exp();
            self.info *= lambda;
            self.rhs *= lambda;
            for i in 0..n {
                let s = self.tau_scale[i];
                let (a, b, c, y) = (self.phi[i] / s, 1.0 / s, qd[i] / SPEED_SCALE / s, self.y[i] / s);
                // h = a e_0 + b e_{1+i} + c e_{1+n+i}
                let (iw, ib) = (1 + i, 1 + n + i);
                self.info[(0, 0)] += a * a;
                self.info[(0, iw)] += a * b;
                self.info[(iw, 0)] += a * b;
                self.info[(0, ib)] += a * c;
                self.info[(ib, 0)] += a * c;
                self.info[(iw, iw)] += b * b;
                self.info[(iw, ib)] += b * c;
                self.info[(ib, iw)] += b * c;
                self.info[(ib, ib)] += c * c;
                self.rhs[0] += a * y;
                self.rhs[iw] += b * y;
                self.rhs[ib] += c * y;
            }
            self.solve();
        }
        self.prev_q.as_mut_slice().copy_from_slice(m.q);
        self.prev_qd.as_mut_slice().copy_from_slice(m.qd);
        self.prev_force = m.force;
        self.prev_t = t;
        self.have_state = true;
        self.have_torque = false;
    }

    /// The torque the drives apply from the state last given to [`Estimator::update`] \[N m\].
    pub fn record_torque(&mut self, tau: &[f64]) {
        self.prev_tau.as_mut_slice().copy_from_slice(tau);
        self.have_torque = true;
    }

    /// The torque since the last state is not known (states were missed): the next
    /// [`Estimator::update`] takes its state without a regression sample.
    pub fn forget_torque(&mut self) {
        self.have_torque = false;
    }

    fn solve(&mut self) {
        let (n, p) = (self.n, 2 * self.n + 1);
        self.sol.copy_from(&self.info);
        for d in 0..p {
            let scale = if d == 0 { 1.0 } else { 1.0 / self.tau_scale[(d - 1) % n].powi(2) };
            self.sol[(d, d)] += self.prior[d] * scale;
        }
        // Right-hand side with the prior's mean (κ = 1, w = 0).
        self.theta.copy_from(&self.rhs);
        self.theta[0] += self.prior[0];
        if !dynamics::cholesky_in_place(&mut self.sol) {
            return;
        }
        dynamics::cholesky_solve_in_place(&self.sol, self.theta.as_mut_slice());
        if !self.theta.iter().all(|x| x.is_finite()) {
            return;
        }
        self.correction.kappa = self.theta[0].clamp(KAPPA_RANGE.0, KAPPA_RANGE.1);
        for i in 0..n {
            let bound = W_FRACTION * self.tau_scale[i];
            self.correction.w[i] = self.theta[1 + i].clamp(-bound, bound);
            let vb = VISCOUS_FRACTION * self.tau_scale[i];
            self.correction.viscous[i] = (self.theta[1 + n + i] / SPEED_SCALE).clamp(0.0, vb);
        }
    }
}
