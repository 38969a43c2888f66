//! Joint-space tracking of the path `q_r = f(σ)` (docs/mathematics.md §9; Cahill 1995 §3): the
//! PD law (11) and the computed-torque law (12). Both are affine in the path acceleration, `τ = β1 σ̈ + β2`, like
//! the impedance law, so the robot side and the robust controller share this one code (the
//! controller evaluates it on its model for its bounds, the robot side applies it).

use crate::control::{AffineLaw, Measured};
use crate::dynamics::{self, Workspace};
use crate::model::RobotModel;
use crate::path::{JointPath, JointPoint};
use nalgebra::{DMatrix, DVector};
use std::sync::Arc;

/// Which joint-space law.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LawKind {
    /// (11): `τ = kp (q_r − q) + kv (q̇_r − q̇)`.
    Pd,
    /// (12): `τ = M(q) (q̈_r + kv ė + kp e) + n(q, q̇)`.
    ComputedTorque,
}

/// A joint-space tracking law on a model, following `f(σ)`.
#[derive(Debug, Clone)]
pub struct JointTracking {
    model: Arc<RobotModel>,
    path: Arc<dyn JointPath>,
    /// The law.
    pub kind: LawKind,
    /// Position gains per joint (computed torque: \[1/s²\]; PD: \[N m/rad\]).
    pub kp: Vec<f64>,
    /// Velocity gains per joint.
    pub kv: Vec<f64>,
    ws: Workspace,
    jp: JointPoint,
    /// `τ = β1 σ̈ + β2` of the last [`JointTracking::affine`].
    pub beta1: DVector<f64>,
    /// See [`JointTracking::beta1`].
    pub beta2: DVector<f64>,
    /// Position error `e = f(σ) − q` of the last evaluation \[rad\].
    pub error: DVector<f64>,
    /// Velocity error `ė = f'(σ) σ̇ − q̇` \[rad/s\].
    pub error_d: DVector<f64>,
    /// The feedback part `M (kv ė + kp e)` (computed torque) or `kp e + kv ė` (PD) \[N m\].
    pub feedback: DVector<f64>,
    acc: DVector<f64>,
    fric: Vec<f64>,
}

impl JointTracking {
    /// The law on `model` along `path` with gains per joint.
    ///
    /// # Panics
    /// If the gains or the path do not have one entry per joint.
    pub fn new(model: Arc<RobotModel>, path: Arc<dyn JointPath>, kind: LawKind, kp: Vec<f64>, kv: Vec<f64>) -> Self {
        let n = model.n_dof();
        assert!(kp.len() == n && kv.len() == n && path.n_dof() == n, "one gain and path entry per joint");
        let z = || DVector::zeros(n);
        Self {
            ws: Workspace::new(&model),
            jp: JointPoint::zeros(n),
            model,
            path,
            kind,
            kp,
            kv,
            beta1: z(),
            beta2: z(),
            error: z(),
            error_d: z(),
            feedback: z(),
            acc: z(),
            fric: vec![0.0; n],
        }
    }

    /// Critically damped computed-torque gains `kv = 2 √kp`.
    pub fn critically_damped(kp: &[f64]) -> Vec<f64> {
        kp.iter().map(|k| 2.0 * k.max(0.0).sqrt()).collect()
    }

    /// The model the law runs on.
    pub fn model(&self) -> &Arc<RobotModel> {
        &self.model
    }

    /// The joint path.
    pub fn path(&self) -> &Arc<dyn JointPath> {
        &self.path
    }

    /// The reference `f(σ)`, `f'(σ)`, `f''(σ)` of the last evaluation.
    pub fn reference(&self) -> &JointPoint {
        &self.jp
    }

    /// Computes `β1`, `β2`, the errors and the feedback torque at the reference state
    /// `(σ, σ̇)` and the measured `(q, q̇)`. Allocation-free.
    pub fn affine(&mut self, sigma: f64, sigma_d: f64, q: &[f64], qd: &[f64]) {
        let n = self.kp.len();
        self.path.eval(sigma, &mut self.jp);
        for i in 0..n {
            self.error[i] = self.jp.q[i] - q[i];
            self.error_d[i] = self.jp.dq[i] * sigma_d - qd[i];
        }
        match self.kind {
            LawKind::Pd => {
                self.beta1.fill(0.0);
                for i in 0..n {
                    self.feedback[i] = self.kp[i] * self.error[i] + self.kv[i] * self.error_d[i];
                    self.beta2[i] = self.feedback[i];
                }
            }
            LawKind::ComputedTorque => {
                let m = &self.model;
                dynamics::forward_kinematics(m, &mut self.ws, q);
                dynamics::crba_after_fk(m, &mut self.ws);
                dynamics::bias_after_fk(m, &mut self.ws, qd);
                dynamics::friction(m, qd, &mut self.fric);
                let mass: &DMatrix<f64> = &self.ws.mass;
                // β1 = M f'; feedback = M (kv ė + kp e); β2 = M f'' σ̇² + feedback + n.
                mass.mul_to(&self.jp.dq, &mut self.beta1);
                for i in 0..n {
                    self.acc[i] = self.kv[i] * self.error_d[i] + self.kp[i] * self.error[i];
                }
                mass.mul_to(&self.acc, &mut self.feedback);
                for i in 0..n {
                    self.acc[i] = self.jp.ddq[i] * sigma_d * sigma_d;
                }
                mass.mul_to(&self.acc, &mut self.beta2);
                for i in 0..n {
                    self.beta2[i] += self.feedback[i] + self.ws.tau[i] + self.fric[i];
                }
            }
        }
    }

    /// `τ = β1 σ̈ + β2` into `out`.
    pub fn torque(&self, sigma_dd: f64, out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.beta1[i] * sigma_dd + self.beta2[i];
        }
    }
}

impl AffineLaw for JointTracking {
    fn n_dof(&self) -> usize {
        self.kp.len()
    }
    fn evaluate(&mut self, m: &Measured) {
        self.affine(m.sigma, m.sigma_d, m.q, m.qd);
    }
    fn beta1(&self) -> &[f64] {
        self.beta1.as_slice()
    }
    fn beta2(&self) -> &[f64] {
        self.beta2.as_slice()
    }
    fn clone_box(&self) -> Box<dyn AffineLaw> {
        Box::new(self.clone())
    }
}
