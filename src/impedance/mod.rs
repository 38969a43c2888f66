//! Cartesian impedance control along a path, in the rotating path frame
//! (docs/mathematics.md §5).
//!
//! Reference `x_r(σ) = c(σ) + δ n(σ)` (the curve `c`, optionally offset by `δ` along the
//! path-frame normal, e.g. into a wall). With the path frame `R(σ)` (first `d` columns:
//! tangent, normal[, binormal]; `d = 2` for a curve in a plane, `3` for a curve on a
//! surface), the deviation `e = x(q) − x_r(σ)` is regulated in the path frame to the target
//!
//! ```text
//! M_v ë_D + D_v ė_D + K_v e_D = f_D,      e_D = Rᵀ e,  f_D = Rᵀ F
//! ```
//!
//! which gives the desired tool acceleration
//! `ẍ* = x_r' σ̈ + x_r'' σ̇² + R (ë_D* − R̈ᵀ e − 2 Ṙᵀ ė)` with `Ṙ = R' σ̇`,
//! `R̈ = R' σ̈ + R'' σ̇²`. Arms with at least six joints on a 3D path also hold the tool
//! orientation (an acceleration-level PD on the rotation error to the orientation at the
//! path's start); joints beyond the task dimension are damped in the null space. The task
//! acceleration maps to joints with the model, `q̈* = J⁺ (a* − J̇ q̇)` (minimum norm), and
//!
//! ```text
//! τ = M̂ q̈* + Ĉ q̇ + Ĝ + F̂(q̇) − Jᵀ F  =  β1(q, σ) σ̈ + β2(σ, σ̇, q, q̇, F)      (6)
//! ```
//!
//! [`PathReference`] is the reference geometry alone (the closed loop logs the deviation from
//! it whatever law runs). [`Impedance::affine`] computes `β1, β2` (CRBA + RNEA bias);
//! [`Impedance::torque`] evaluates `τ(σ̈)` directly (inverse dynamics by RNEA) and serves
//! as the independent check of the affine form. Both allocate nothing after
//! [`Impedance::new`].

use crate::dynamics::{self, Workspace, Wrench};
use crate::model::RobotModel;
use crate::path::{rotation_log, Curve, CurvePoint, FrameNormal, JointPath, JointPoint, PathFrame, Transported};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use std::sync::Arc;
use thiserror::Error;

/// Set-up errors of the impedance controller.
#[derive(Debug, Error, PartialEq)]
pub enum ImpedanceError {
    /// A setting is out of range.
    #[error("impedance: {0}")]
    Invalid(String),
}

/// Target impedance and the gains of the remaining task directions.
#[derive(Debug, Clone, PartialEq)]
pub struct ImpedanceSettings {
    /// `diag(K_v)` along (tangent, normal[, binormal]) \[N/m\] (Jia et al.: 750, 30).
    pub stiffness: Vec<f64>,
    /// `diag(D_v)` \[N s/m\].
    pub damping: Vec<f64>,
    /// `diag(M_v)` \[kg\].
    pub mass: Vec<f64>,
    /// Reference offset `δ` along the path-frame normal \[m\].
    pub normal_offset: f64,
    /// Orientation stiffness, acceleration level \[1/s²\] (6+ joint arms on 3D paths).
    pub rotational_stiffness: f64,
    /// Null-space joint damping \[1/s\] (redundant arms).
    pub null_damping: f64,
    /// Null-space posture stiffness \[1/s²\] towards the planned joint path (redundant arms
    /// with [`Impedance::with_posture`]; 0: damping only).
    pub null_stiffness: f64,
    /// Joint-limit guard of redundant arms: the band next to each limit the null space pushes
    /// out of, as a fraction of the joint's range (0: none).
    pub joint_limit_margin: f64,
    /// The guard's stiffness \[1/s²\]: `−k_l (q − sat(q))`, `sat` the clamp to the band's inner edges.
    pub joint_limit_stiffness: f64,
}

impl Default for ImpedanceSettings {
    fn default() -> Self {
        Self::critically_damped(vec![750.0, 30.0], vec![1.0, 1.0])
    }
}

impl ImpedanceSettings {
    /// Stiffness and mass with critical damping `D = 2 √(K M)`.
    pub fn critically_damped(stiffness: Vec<f64>, mass: Vec<f64>) -> Self {
        let damping = stiffness.iter().zip(&mass).map(|(k, m)| 2.0 * (k * m).sqrt()).collect();
        Self {
            stiffness,
            damping,
            mass,
            normal_offset: 0.0,
            rotational_stiffness: 400.0,
            null_damping: 10.0,
            null_stiffness: 25.0,
            joint_limit_margin: 0.1,
            joint_limit_stiffness: 100.0,
        }
    }

    /// Checks dimensions (2 or 3, all equal) and signs.
    ///
    /// # Errors
    /// [`ImpedanceError::Invalid`] naming the setting.
    pub fn validate(&self) -> Result<(), ImpedanceError> {
        let d = self.stiffness.len();
        let bad = |s: String| Err(ImpedanceError::Invalid(s));
        if !(2..=3).contains(&d) {
            return bad(format!("stiffness needs 2 (planar) or 3 entries, got {d}"));
        }
        if self.damping.len() != d || self.mass.len() != d {
            return bad(format!("stiffness, damping and mass need {d} entries each"));
        }
        let pos = |v: &[f64]| v.iter().all(|x| x.is_finite() && *x > 0.0);
        if !pos(&self.stiffness) || !pos(&self.mass) || !self.damping.iter().all(|x| x.is_finite() && *x >= 0.0) {
            return bad("stiffness and mass must be positive, damping ≥ 0".into());
        }
        let finite = self.normal_offset.is_finite()
            && self.rotational_stiffness.is_finite()
            && self.rotational_stiffness > 0.0
            && self.null_damping.is_finite()
            && self.null_damping >= 0.0
            && self.null_stiffness.is_finite()
            && self.null_stiffness >= 0.0
            && (0.0..0.5).contains(&self.joint_limit_margin)
            && self.joint_limit_stiffness.is_finite()
            && self.joint_limit_stiffness >= 0.0;
        if !finite {
            return bad(
                "normal offset, rotational stiffness, null damping, null stiffness and the joint-limit guard must be finite (rotational stiffness > 0, the others ≥ 0, the margin below 0.5)"
                    .into(),
            );
        }
        Ok(())
    }

    /// Task dimension `d`.
    pub fn dims(&self) -> usize {
        self.stiffness.len()
    }
}

/// The reference `x_r(σ) = c(σ) + δ n(σ)` along a curve and its path frame, clamped to the
/// path: the geometry of the impedance law, and what the closed loop measures the tool
/// against (whatever law the robot runs).
#[derive(Debug, Clone)]
pub struct PathReference {
    geometry: Geometry,
    range: (f64, f64),
    dims: usize,
    /// The tool orientation the law holds, when it holds one.
    held: Option<HeldOrientation>,
}

/// Where the reference point comes from (one per law, never in bulk: the variants' sizes do not
/// matter).
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
enum Geometry {
    /// A Cartesian curve with its path frame.
    Curve {
        curve: Curve,
        normal: FrameNormal,
        offset: f64,
        /// The rotation-minimising frame of a curve that leaves the plane ⟂ the frame normal.
        transported: Option<Transported>,
    },
    /// The tool point along a joint path, `x_r(σ) = x(q_r(σ))`, tabulated (world axes).
    Tool(ToolTable),
}

/// The tool point `x(q_r(σ))` and its σ-derivative `J q_r'` on a uniform grid, cubic Hermite
/// between the nodes.
#[derive(Debug, Clone)]
struct ToolTable {
    s0: f64,
    ds: f64,
    p: Vec<Vector3<f64>>,
    d: Vec<Vector3<f64>>,
}

impl ToolTable {
    fn new(model: &RobotModel, path: &dyn JointPath, segments: usize) -> Self {
        let (s0, sf) = path.range();
        let ds = (sf - s0) / segments as f64;
        let mut ws = Workspace::new(model);
        let mut jp = JointPoint::zeros(model.n_dof());
        let (mut p, mut d) = (Vec::with_capacity(segments + 1), Vec::with_capacity(segments + 1));
        for k in 0..=segments {
            path.eval(s0 + ds * k as f64, &mut jp);
            let q: Vec<f64> = jp.q.iter().copied().collect();
            p.push(dynamics::tool_position(model, &mut ws, &q));
            let jac = dynamics::jacobian(model, &mut ws, &q);
            let mut v = Vector3::zeros();
            for (i, dq) in jp.dq.iter().enumerate() {
                v += Vector3::new(jac[(0, i)], jac[(1, i)], jac[(2, i)]) * *dq;
            }
            d.push(v);
        }
        Self { s0, ds, p, d }
    }

    fn at(&self, s: f64) -> (Vector3<f64>, Vector3<f64>) {
        let last = self.p.len() - 1;
        let x = ((s - self.s0) / self.ds).clamp(0.0, last as f64);
        let k = (x.floor() as usize).min(last - 1);
        let t = x - k as f64;
        let h = self.ds;
        let (t2, t3) = (t * t, t * t * t);
        let p = self.p[k] * (2.0 * t3 - 3.0 * t2 + 1.0)
            + self.d[k] * (h * (t3 - 2.0 * t2 + t))
            + self.p[k + 1] * (-2.0 * t3 + 3.0 * t2)
            + self.d[k + 1] * (h * (t3 - t2));
        let d = (self.p[k] - self.p[k + 1]) * ((6.0 * t2 - 6.0 * t) / h)
            + self.d[k] * (3.0 * t2 - 4.0 * t + 1.0)
            + self.d[k + 1] * (3.0 * t2 - 2.0 * t);
        (p, d)
    }
}

/// The tool orientation an arm with six or more joints holds on a 3D path: its orientation at
/// the path start, fixed in the world — or, on a curve on a surface, fixed in the path frame
/// (`R_d(σ) = R(σ) R(σ_0)ᵀ R_tool(q_0)`, the tool axis following the surface normal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldOrientation {
    /// `R_tool(q_0)` (world), or `R(σ_0)ᵀ R_tool(q_0)` (path frame) when `follows_frame`.
    pub rotation: Matrix3<f64>,
    /// The orientation turns with the path frame.
    pub follows_frame: bool,
}

/// The held orientation at σ: `R_d`, and its turning rate per arc length `w` and `w'`
/// (`ω_d = w σ̇`, `ω̇_d = w σ̈ + w' σ̇²`; zero for a world-fixed orientation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientationReference {
    /// `R_d(σ)` (world).
    pub r: Matrix3<f64>,
    /// `w(σ)` \[rad/m\].
    pub w: Vector3<f64>,
    /// `w'(σ)` \[rad/m²\].
    pub w1: Vector3<f64>,
}

impl PathReference {
    /// The curve with its frame normal, offset `δ` \[m\] along the frame normal, and the task
    /// dimension `dims` (2: planar, the binormal is not regulated; 3: spatial).
    pub fn new(curve: Curve, normal: FrameNormal, offset: f64, dims: usize) -> Self {
        let range = (0.0, curve.length());
        let transported = match (&curve, normal) {
            (Curve::Piecewise(pw), FrameNormal::InPlane(p)) if Transported::needed(pw, &p) => {
                Some(Transported::new(pw, &p))
            }
            _ => None,
        };
        Self { geometry: Geometry::Curve { curve, normal, offset, transported }, range, dims, held: None }
    }

    /// The tool point along a joint path, `x_r(σ) = x(q_r(σ))` (tabulated on `segments`
    /// intervals, cubic Hermite between them): there is no path frame — the frame is the world's,
    /// so the deviation's three entries are its world x, y, z components.
    pub fn along_joints(model: &RobotModel, path: &dyn JointPath, segments: usize) -> Self {
        Self {
            range: path.range(),
            geometry: Geometry::Tool(ToolTable::new(model, path, segments.max(1))),
            dims: 3,
            held: None,
        }
    }

    /// Whether the reference is the tool point of a joint path (no path frame).
    pub fn is_joint_space(&self) -> bool {
        matches!(self.geometry, Geometry::Tool(_))
    }

    /// Holds the tool orientation `held` along the path.
    pub fn with_orientation(mut self, held: HeldOrientation) -> Self {
        self.held = Some(held);
        self
    }

    /// The held orientation, when the law holds one.
    pub fn held(&self) -> Option<HeldOrientation> {
        self.held
    }

    /// The held orientation at σ (clamped to the path), `None` when none is held.
    pub fn orientation_at(&self, sigma: f64) -> Option<OrientationReference> {
        let h = self.held?;
        if !h.follows_frame {
            return Some(OrientationReference { r: h.rotation, w: Vector3::zeros(), w1: Vector3::zeros() });
        }
        let (_, f) = self.at(sigma);
        // Beyond the path's ends the reference stands still: R_d frozen, no turning.
        let inside = (self.range.0..=self.range.1).contains(&sigma);
        let (w, w1) = if inside { f.turn_rate() } else { (Vector3::zeros(), Vector3::zeros()) };
        Some(OrientationReference { r: f.r * h.rotation, w, w1 })
    }

    /// Reference point, its σ-derivatives and the frame at `σ` (clamped to the path).
    pub fn at(&self, sigma: f64) -> (CurvePoint, PathFrame) {
        let s = sigma.clamp(self.range.0, self.range.1);
        let (curve, normal, off, transported) = match &self.geometry {
            Geometry::Curve { curve, normal, offset, transported } => (curve, *normal, *offset, transported),
            Geometry::Tool(t) => {
                let (p, d1) = t.at(s);
                let z = Vector3::zeros();
                let frame = PathFrame { r: Matrix3::identity(), dr: Matrix3::zeros(), ddr: Matrix3::zeros() };
                return (CurvePoint { p, d1, d2: z, d3: z }, frame);
            }
        };
        let cp = curve.eval(s);
        let f = match transported {
            Some(t) => t.at(s),
            None => PathFrame::at(&cp, normal),
        };
        let point = CurvePoint {
            p: cp.p + f.r.column(1) * off,
            d1: cp.d1 + f.dr.column(1) * off,
            d2: cp.d2 + f.ddr.column(1) * off,
            d3: cp.d3,
        };
        (point, f)
    }

    /// Task dimension (2 planar, 3 spatial).
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// The path frame's normal rule (`None` along a joint path: no path frame).
    pub fn frame_normal(&self) -> Option<FrameNormal> {
        match &self.geometry {
            Geometry::Curve { normal, .. } => Some(*normal),
            Geometry::Tool(_) => None,
        }
    }

    /// `e_D = Rᵀ (x − x_r(σ))` for a tool position `x` (the binormal entry zero for a planar
    /// task) and the reference point `x_r(σ)`.
    pub fn deviation(&self, sigma: f64, x: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let (xr, frame) = self.at(sigma);
        let mut e = frame.r.transpose() * (x - xr.p);
        if self.dims == 2 {
            e.z = 0.0;
        }
        (e, xr.p)
    }
}

/// Deviation from the reference in the path frame (entries beyond `d` are zero).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Deviation {
    /// `e_D = Rᵀ (x − x_r)` \[m\].
    pub e: Vector3<f64>,
    /// `ė_D` \[m/s\].
    pub ed: Vector3<f64>,
    /// Reference point `x_r(σ)` \[m\].
    pub reference: Vector3<f64>,
    /// Tool position `x(q)` \[m\].
    pub tool: Vector3<f64>,
    /// Tool velocity `ẋ = J q̇` \[m/s\].
    pub tool_velocity: Vector3<f64>,
}

/// Cartesian impedance controller on a model (the controller's or, for tests, the plant's).
#[derive(Debug, Clone)]
pub struct Impedance {
    model: Arc<RobotModel>,
    reference: PathReference,
    settings: ImpedanceSettings,
    d: usize,
    /// Fixed world basis of the translational task space (columns; `d` used).
    basis: Matrix3<f64>,
    /// Whether the orientation is controlled (the reference's [`HeldOrientation`]).
    orientation: bool,
    /// The orientation reference at the last evaluated σ, and σ̇ there.
    rot_ref: OrientationReference,
    rot_sd: f64,
    ws: Workspace,
    /// Task Jacobian, `m × n`.
    jt: DMatrix<f64>,
    /// `J Jᵀ + λ I`, then its Cholesky factor.
    gram: DMatrix<f64>,
    rhs: DVector<f64>,
    x0: DVector<f64>,
    x1: DVector<f64>,
    tmp: DVector<f64>,
    fric: DVector<f64>,
    /// Cholesky factor of the mass matrix (closed-loop prediction).
    chol: DMatrix<f64>,
    /// `n̂ = Ĉ q̇ + Ĝ` of the last [`Impedance::affine`] call \[N m\].
    bias: DVector<f64>,
    /// `β1` of the last [`Impedance::affine`] call \[N m s²/m\].
    pub beta1: DVector<f64>,
    /// `β2` of the last [`Impedance::affine`] call \[N m\].
    pub beta2: DVector<f64>,
    /// Deviation of the last call.
    pub deviation: Deviation,
    /// Kinematics of the last [`Impedance::affine`] (reused by [`Impedance::affine_speed`]).
    kin: Option<Kin>,
    /// The planned joint path the null space follows (redundant arms), its point at the last
    /// σ, and `q − q_ref(σ)` there.
    posture: Option<Arc<dyn JointPath>>,
    posture_point: JointPoint,
    posture_err: DVector<f64>,
    /// The joints of the last evaluation (the joint-limit guard).
    q_now: DVector<f64>,
    /// The joint-space law's gains `(k_p, k_v)` per joint (a joint path: [`Impedance::joint_space`]).
    joint: Option<(Vec<f64>, Vec<f64>)>,
}

/// The reference state and the measured force of one evaluation.
struct LawInput {
    sigma: f64,
    sigma_d: f64,
    force: Vector3<f64>,
}

/// Kinematic quantities of one evaluation.
#[derive(Debug, Clone, Copy)]
struct Kin {
    x: Vector3<f64>,
    xd: Vector3<f64>,
    omega: Vector3<f64>,
    rot: Matrix3<f64>,
    jdqd_lin: Vector3<f64>,
    jdqd_ang: Vector3<f64>,
}

impl Impedance {
    /// Builds the controller; `q_start` is the arm at the path start (orientation reference).
    ///
    /// # Errors
    /// [`ImpedanceError`] for bad settings or a task dimension the arm cannot serve.
    pub fn new(
        model: Arc<RobotModel>,
        curve: Curve,
        normal: FrameNormal,
        settings: ImpedanceSettings,
        q_start: &[f64],
    ) -> Result<Self, ImpedanceError> {
        settings.validate()?;
        let n = model.n_dof();
        let d = settings.dims();
        if q_start.len() != n {
            return Err(ImpedanceError::Invalid(format!("q_start has {} entries, the model {n}", q_start.len())));
        }
        if n < d {
            return Err(ImpedanceError::Invalid(format!("{d}-dimensional impedance needs ≥ {d} joints, got {n}")));
        }
        let r0 = PathFrame::at(&curve.eval(0.0), normal).r;
        let basis = match (d, normal) {
            (2, FrameNormal::InPlane(_)) => r0,
            (2, _) => {
                return Err(ImpedanceError::Invalid(
                    "2 stiffness entries (planar) need a planar path frame; give 3 for a surface".into(),
                ))
            }
            _ => Matrix3::identity(),
        };
        let mut ws = Workspace::new(&model);
        let mut reference = PathReference::new(curve, normal, settings.normal_offset, d);
        let orientation = d == 3 && n >= 6;
        if orientation {
            let tool = dynamics::tool_pose(&model, &mut ws, q_start).rotation.to_rotation_matrix().into_inner();
            let follows_frame = normal.is_curved_surface();
            let rotation = if follows_frame { reference.at(0.0).1.r.transpose() * tool } else { tool };
            reference = reference.with_orientation(HeldOrientation { rotation, follows_frame });
        }
        let m = d + if orientation { 3 } else { 0 };
        Ok(Self::with_buffers(model, reference, settings, d, basis, orientation, m))
    }

    /// The law with its buffers for `m` task rows (no posture path, the Cartesian law).
    fn with_buffers(
        model: Arc<RobotModel>,
        reference: PathReference,
        settings: ImpedanceSettings,
        d: usize,
        basis: Matrix3<f64>,
        orientation: bool,
        m: usize,
    ) -> Self {
        let n = model.n_dof();
        Self {
            reference,
            settings,
            d,
            basis,
            orientation,
            rot_ref: OrientationReference { r: Matrix3::identity(), w: Vector3::zeros(), w1: Vector3::zeros() },
            rot_sd: 0.0,
            ws: Workspace::new(&model),
            jt: DMatrix::zeros(m, n),
            gram: DMatrix::zeros(m, m),
            rhs: DVector::zeros(m),
            x0: DVector::zeros(n),
            x1: DVector::zeros(n),
            tmp: DVector::zeros(n),
            fric: DVector::zeros(n),
            chol: DMatrix::zeros(n, n),
            bias: DVector::zeros(n),
            beta1: DVector::zeros(n),
            beta2: DVector::zeros(n),
            deviation: Deviation::default(),
            kin: None,
            posture: None,
            posture_point: JointPoint::zeros(n),
            posture_err: DVector::zeros(n),
            q_now: DVector::zeros(n),
            joint: None,
            model,
        }
    }

    /// The joint-space impedance law along a joint path `q_r(σ)` (a task without a Cartesian
    /// curve): `q̈* = q_r'' σ̇² + q_r' σ̈ + k_v (q_r' σ̇ − q̇) + k_p (q_r − q)` per joint and
    /// `τ = M̂ q̈* + Ĉ q̇ + Ĝ + F̂(q̇)` — computed torque along the path (Cahill's (12)), affine
    /// in σ̈ with `β1 = M̂ q_r'`. Free motion: the measured force is not compensated. The
    /// reference the run is measured against is the tool point along the path
    /// ([`PathReference::along_joints`]); `segments` tabulates it.
    ///
    /// # Errors
    /// Gains that are not one finite, non-negative entry per joint (`k_p > 0`), or a path with
    /// other joints than the model's.
    pub fn joint_space(
        model: Arc<RobotModel>,
        path: Arc<dyn JointPath>,
        kp: Vec<f64>,
        kv: Vec<f64>,
        segments: usize,
    ) -> Result<Self, ImpedanceError> {
        let n = model.n_dof();
        if path.n_dof() != n || kp.len() != n || kv.len() != n {
            return Err(ImpedanceError::Invalid(format!(
                "the joint path and the joint gains need {n} entries (path {}, k_p {}, k_v {})",
                path.n_dof(),
                kp.len(),
                kv.len()
            )));
        }
        let ok = kp.iter().all(|k| k.is_finite() && *k > 0.0) && kv.iter().all(|k| k.is_finite() && *k >= 0.0);
        if !ok {
            return Err(ImpedanceError::Invalid("joint stiffness must be finite and > 0, joint damping ≥ 0".into()));
        }
        let settings = ImpedanceSettings::critically_damped(vec![1.0; 3], vec![1.0; 3]);
        let reference = PathReference::along_joints(&model, path.as_ref(), segments);
        let mut law = Self::with_buffers(model, reference, settings, 3, Matrix3::identity(), false, 3);
        law.posture = Some(path);
        law.joint = Some((kp, kv));
        Ok(law)
    }

    /// The joint-space law's gains `(k_p [1/s²], k_v [1/s])`, `None` for the Cartesian law.
    pub fn joint_gains(&self) -> Option<(&[f64], &[f64])> {
        self.joint.as_ref().map(|(kp, kv)| (kp.as_slice(), kv.as_slice()))
    }

    /// Joint-space law: `x1 = q_r'`, `x0 = q_r'' σ̇² + k_v (q_r' σ̇ − q̇) − k_p (q − q_r)` at the
    /// posture point of the last [`Self::posture_at`]; and the deviation of the tool.
    fn joint_accelerations(&mut self, sigma: f64, sigma_d: f64, qd: &[f64], k: &Kin) {
        let Some((kp, kv)) = &self.joint else { return };
        let p = &self.posture_point;
        for i in 0..qd.len() {
            self.x1[i] = p.dq[i];
            self.x0[i] =
                p.ddq[i] * sigma_d * sigma_d + kv[i] * (p.dq[i] * sigma_d - qd[i]) - kp[i] * self.posture_err[i];
        }
        let (xr, _) = self.reference.at(sigma);
        self.deviation =
            Deviation { e: k.x - xr.p, ed: k.xd - xr.d1 * sigma_d, reference: xr.p, tool: k.x, tool_velocity: k.xd };
    }

    /// `β2 = M̂ x0 + Ĉ q̇ + Ĝ + F̂` of the joint-space law (after the mass matrix).
    fn joint_speed_part(&mut self, qd: &[f64]) {
        dynamics::friction(&self.model, qd, self.fric.as_mut_slice());
        let bias = dynamics::bias_after_fk(&self.model, &mut self.ws, qd);
        self.bias.copy_from(bias);
        self.ws.mass.mul_to(&self.x0, &mut self.beta2);
        self.beta2 += &self.bias;
        self.beta2 += &self.fric;
    }

    /// The model the torques are computed with.
    pub fn model(&self) -> &Arc<RobotModel> {
        &self.model
    }

    /// Task dimension `d` (2 planar, 3 spatial).
    pub fn dims(&self) -> usize {
        self.d
    }

    /// Settings in use.
    pub fn settings(&self) -> &ImpedanceSettings {
        &self.settings
    }

    /// The fixed world basis of the translational task space (first `d` columns).
    pub fn basis(&self) -> &Matrix3<f64> {
        &self.basis
    }

    /// Reference point, its σ-derivatives and the frame at `σ` (clamped to the path).
    pub fn reference(&self, sigma: f64) -> (CurvePoint, PathFrame) {
        self.reference.at(sigma)
    }

    /// The planned joint path `q(σ)` as the null-space posture of a redundant arm: the null
    /// space then tracks `q(σ)`, `q'(σ) σ̇` with stiffness `null_stiffness` and damping
    /// `null_damping` (so the arm moves as the plan assumed), instead of damping alone. No
    /// effect on arms without a null space.
    ///
    /// # Errors
    /// When the path's joints differ from the model's.
    pub fn with_posture(mut self, path: Arc<dyn JointPath>) -> Result<Self, ImpedanceError> {
        if path.n_dof() != self.model.n_dof() {
            return Err(ImpedanceError::Invalid(format!(
                "posture path has {} joints, the model {}",
                path.n_dof(),
                self.model.n_dof()
            )));
        }
        self.posture = Some(path);
        Ok(self)
    }

    /// The arm has joints beyond the task's dimensions (a null space).
    pub fn redundant(&self) -> bool {
        let (m, n) = self.jt.shape();
        self.joint.is_none() && m < n
    }

    /// The reference geometry.
    pub fn path_reference(&self) -> &PathReference {
        &self.reference
    }

    /// The tool orientation the law holds at the path start (world frame; arms with six or
    /// more joints on a 3D path), `None` when it holds none; along the path see
    /// [`PathReference::orientation_at`].
    pub fn held_orientation(&self) -> Option<Matrix3<f64>> {
        self.reference.orientation_at(self.reference.range.0).map(|o| o.r)
    }

    fn mask(&self, mut v: Vector3<f64>) -> Vector3<f64> {
        if self.d == 2 {
            v.z = 0.0;
        }
        v
    }

    fn kinematics(&mut self, q: &[f64], qd: &[f64]) -> Kin {
        // One forward kinematics for everything at this q (affine() also evaluates the bias
        // and the mass matrix at these placements).
        dynamics::forward_kinematics(&self.model, &mut self.ws, q);
        let pose = dynamics::tool_pose_after_fk(&self.model, &self.ws);
        dynamics::jacobian_after_fk(&self.model, &mut self.ws);
        let mut k = Kin {
            x: pose.translation.vector,
            xd: Vector3::zeros(),
            omega: Vector3::zeros(),
            rot: pose.rotation.to_rotation_matrix().into_inner(),
            jdqd_lin: Vector3::zeros(),
            jdqd_ang: Vector3::zeros(),
        };
        self.velocities(&mut k, qd);
        // Task Jacobian rows: basis-projected translation, then rotation.
        let n = q.len();
        for i in 0..n {
            let lin = Vector3::new(self.ws.jac[(0, i)], self.ws.jac[(1, i)], self.ws.jac[(2, i)]);
            for r in 0..self.d {
                self.jt[(r, i)] = self.basis.column(r).dot(&lin);
            }
            if self.orientation {
                for r in 0..3 {
                    self.jt[(self.d + r, i)] = self.ws.jac[(r + 3, i)];
                }
            }
        }
        k
    }

    /// The target impedance (5) solved for `ë_D`.
    fn target(&self, e_d: &Vector3<f64>, ed_d: &Vector3<f64>, f_d: &Vector3<f64>) -> Vector3<f64> {
        let s = &self.settings;
        let mut edd_d = Vector3::zeros();
        for i in 0..self.d {
            edd_d[i] = (f_d[i] - s.damping[i] * ed_d[i] - s.stiffness[i] * e_d[i]) / s.mass[i];
        }
        edd_d
    }

    /// Desired tool accelerations split in the σ̈-free part and the σ̈ coefficient, plus
    /// the deviation. Uses the frame at σ.
    fn task_acceleration(&mut self, x: &LawInput, k: &Kin) -> (Vector3<f64>, Vector3<f64>) {
        let (xr, f) = self.reference(x.sigma);
        let sd = x.sigma_d;
        self.set_rotation_reference(x.sigma, sd);
        let e = k.x - xr.p;
        let ed = k.xd - xr.d1 * sd;
        let rd = f.dr * sd;
        let e_d = self.mask(f.r.transpose() * e);
        let ed_d = self.mask(rd.transpose() * e + f.r.transpose() * ed);
        let f_d = self.mask(f.r.transpose() * x.force);
        let edd_d = self.target(&e_d, &ed_d, &f_d);
        // ë = R (ë_D − R̈ᵀ e − 2 Ṙᵀ ė), R̈ = R' σ̈ + R'' σ̇².
        let free = f.r * self.mask(edd_d - (f.ddr * (sd * sd)).transpose() * e - 2.0 * rd.transpose() * ed);
        let coef = -(f.r * self.mask(f.dr.transpose() * e));
        self.deviation = Deviation { e: e_d, ed: ed_d, reference: xr.p, tool: k.x, tool_velocity: k.xd };
        (xr.d2 * (sd * sd) + free, xr.d1 + coef)
    }

    /// The held orientation's reference at σ (and σ̇) for the rotational rows.
    fn set_rotation_reference(&mut self, sigma: f64, sigma_d: f64) {
        if let Some(o) = self.reference.orientation_at(sigma) {
            self.rot_ref = o;
            self.rot_sd = sigma_d;
        }
    }

    /// Fills `rhs` with the task-space right-hand side for a desired tool acceleration: the
    /// rotational rows hold the orientation PD `ω̇* = w' σ̇² − k_r log(R R_dᵀ) − 2√k_r (ω −
    /// w σ̇) − J̇q̇_ω` (`with_bias`), or its σ̈ coefficient `w`.
    fn task_rhs(&mut self, xdd: &Vector3<f64>, k: &Kin, with_bias: bool) {
        let lin = if with_bias { xdd - k.jdqd_lin } else { *xdd };
        for r in 0..self.d {
            self.rhs[r] = self.basis.column(r).dot(&lin);
        }
        if self.orientation {
            let d = self.d;
            let o = &self.rot_ref;
            let alpha = if with_bias {
                let err = rotation_log(&(k.rot * o.r.transpose()));
                let kr = self.settings.rotational_stiffness;
                let sd = self.rot_sd;
                o.w1 * (sd * sd) - err * kr - (k.omega - o.w * sd) * (2.0 * kr.sqrt()) - k.jdqd_ang
            } else {
                o.w
            };
            for r in 0..3 {
                self.rhs[d + r] = alpha[r];
            }
        }
    }

    /// Factorises `J Jᵀ + λ I` (λ tiny: regularises singular configurations).
    fn factor(&mut self) {
        let (m, n) = self.jt.shape();
        let mut scale: f64 = 0.0;
        for r in 0..m {
            for c in 0..=r {
                let mut v = 0.0;
                for i in 0..n {
                    v += self.jt[(r, i)] * self.jt[(c, i)];
                }
                self.gram[(r, c)] = v;
                self.gram[(c, r)] = v;
            }
            scale = scale.max(self.gram[(r, r)]);
        }
        let lambda = 1e-12 * scale.max(1e-12);
        for r in 0..m {
            self.gram[(r, r)] += lambda;
        }
        dynamics::cholesky_in_place(&mut self.gram);
    }

    /// `out = J⁺ rhs` with the factor of [`Self::factor`].
    fn min_norm(&mut self, which: u8) {
        dynamics::cholesky_solve_in_place(&self.gram, self.rhs.as_mut_slice());
        let out = if which == 0 { &mut self.x0 } else { &mut self.x1 };
        out.fill(0.0);
        let (m, n) = self.jt.shape();
        for i in 0..n {
            for r in 0..m {
                out[i] += self.jt[(r, i)] * self.rhs[r];
            }
        }
    }

    /// Adds the null-space damping `(I − J⁺J)(−k q̇)` to `x0` (redundant arms only).
    fn null_space(&mut self, qd: &[f64], sigma_d: f64) {
        let (m, n) = self.jt.shape();
        let kd = self.settings.null_damping;
        let kp = if self.posture.is_some() { self.settings.null_stiffness } else { 0.0 };
        let (margin, kl) = (self.settings.joint_limit_margin, self.settings.joint_limit_stiffness);
        if m >= n || (kd == 0.0 && kp == 0.0 && self.posture.is_none() && (margin == 0.0 || kl == 0.0)) {
            return;
        }
        // q̈_N = q''(σ) σ̇² − k_d (q̇ − q'(σ) σ̇) − k_p (q − q(σ)) − k_l (q − sat(q)) (without a
        // posture path: −k_d q̇ − k_l (q − sat(q)); its σ̈ part q'(σ) σ̈ is in β1), projected onto
        // the task's null space; `sat` clamps to the band `margin` × range inside each limit.
        let p = &self.posture_point;
        for i in 0..n {
            self.tmp[i] = p.ddq[i] * sigma_d * sigma_d - kd * (qd[i] - p.dq[i] * sigma_d) - kp * self.posture_err[i];
            let lim = &self.model.joints[i].limits;
            let band = margin * (lim.upper - lim.lower);
            if kl > 0.0 && band.is_finite() && band > 0.0 {
                let q = self.q_now[i];
                let inside = q.clamp(lim.lower + band, lim.upper - band);
                self.tmp[i] -= kl * (q - inside);
            }
        }
        self.add_null_projection(false);
    }

    /// `x += v − J⁺ J v` for `v` in `tmp`, into `x1` (`coefficient`) or `x0`.
    fn add_null_projection(&mut self, coefficient: bool) {
        let (m, n) = self.jt.shape();
        for r in 0..m {
            let mut v = 0.0;
            for i in 0..n {
                v += self.jt[(r, i)] * self.tmp[i];
            }
            self.rhs[r] = v;
        }
        dynamics::cholesky_solve_in_place(&self.gram, self.rhs.as_mut_slice());
        let x = if coefficient { &mut self.x1 } else { &mut self.x0 };
        for i in 0..n {
            let mut proj = 0.0;
            for r in 0..m {
                proj += self.jt[(r, i)] * self.rhs[r];
            }
            x[i] += self.tmp[i] - proj;
        }
    }

    /// The posture's σ̈ coefficient `q'(σ)` in the null space, added to `x1`.
    fn null_coefficient(&mut self) {
        if self.posture.is_none() || !self.redundant() {
            return;
        }
        let n = self.tmp.len();
        for i in 0..n {
            self.tmp[i] = self.posture_point.dq[i];
        }
        self.add_null_projection(true);
    }

    /// The posture path's point at σ and the joints' error from it (redundant arms).
    fn posture_at(&mut self, sigma: f64, q: &[f64]) {
        self.q_now.as_mut_slice().copy_from_slice(q);
        if let Some(path) = &self.posture {
            let (s0, sf) = path.range();
            path.eval(sigma.clamp(s0, sf), &mut self.posture_point);
            for (i, e) in self.posture_err.iter_mut().enumerate() {
                *e = q[i] - self.posture_point.q[i];
            }
        }
    }

    fn check(&self, q: &[f64], qd: &[f64]) -> bool {
        let n = self.model.n_dof();
        q.len() == n && qd.len() == n
    }

    /// Computes `β1`, `β2` of (6) into [`Self::beta1`], [`Self::beta2`] (and the deviation) at
    /// the reference state `(σ, σ̇)` \[m, m/s\], the joints `(q, q̇)` and the measured force `F`
    /// on the tool (world axes) \[N\].
    ///
    /// # Panics
    /// If `q` or `qd` do not have one entry per joint (callers validate inputs).
    pub fn affine(&mut self, sigma: f64, sigma_d: f64, q: &[f64], qd: &[f64], force: &Vector3<f64>) {
        assert!(self.check(q, qd), "impedance: q/qd length differs from the model's joints");
        let k = self.kinematics(q, qd);
        self.kin = Some(k);
        self.posture_at(sigma, q);
        if self.joint.is_some() {
            self.joint_accelerations(sigma, sigma_d, qd, &k);
            dynamics::crba_after_fk(&self.model, &mut self.ws);
            self.ws.mass.mul_to(&self.x1, &mut self.beta1);
            self.joint_speed_part(qd);
            return;
        }
        self.factor();
        let x = LawInput { sigma, sigma_d, force: *force };
        let (free, coef) = self.task_acceleration(&x, &k);
        self.task_rhs(&coef, &k, false);
        self.min_norm(1);
        self.null_coefficient();
        dynamics::crba_after_fk(&self.model, &mut self.ws);
        self.ws.mass.mul_to(&self.x1, &mut self.beta1);
        self.speed_part(&free, &k, qd, sigma_d, force);
    }

    /// `β2` of [`Self::affine`] at the same σ and joint positions for a new speed `(σ̇, q̇)`:
    /// the position-dependent parts of the last `affine` (placements, Jacobian and its
    /// factorisation, mass matrix, `β1`, which does not depend on speeds) are reused, only the
    /// speed-dependent terms (`J̇ q̇`, the damping, `Ĉ q̇`, friction) are evaluated again — the
    /// speed sensitivity of a prediction at the cost of one velocity pass.
    ///
    /// # Panics
    /// Without a preceding [`Self::affine`], or if `qd` has the wrong length.
    pub fn affine_speed(&mut self, sigma: f64, sigma_d: f64, qd: &[f64], force: &Vector3<f64>) {
        let mut k = self.kin.expect("impedance: affine_speed needs a preceding affine");
        assert!(qd.len() == self.x0.len(), "impedance: qd length differs from the model's joints");
        self.velocities(&mut k, qd);
        if self.joint.is_some() {
            self.joint_accelerations(sigma, sigma_d, qd, &k);
            self.joint_speed_part(qd);
            return;
        }
        let x = LawInput { sigma, sigma_d, force: *force };
        let (free, _) = self.task_acceleration(&x, &k);
        self.speed_part(&free, &k, qd, sigma_d, force);
    }

    /// Tool velocity, angular velocity and `J̇ q̇` at the placements of the last kinematics.
    fn velocities(&mut self, k: &mut Kin, qd: &[f64]) {
        let jd = dynamics::jdot_qdot_after_fk(&self.model, &mut self.ws, qd);
        k.jdqd_lin = Vector3::new(jd[0], jd[1], jd[2]);
        k.jdqd_ang = Vector3::new(jd[3], jd[4], jd[5]);
        let (mut xd, mut omega) = (Vector3::zeros(), Vector3::zeros());
        for (i, &v) in qd.iter().enumerate() {
            for r in 0..3 {
                xd[r] += self.ws.jac[(r, i)] * v;
                omega[r] += self.ws.jac[(r + 3, i)] * v;
            }
        }
        k.xd = xd;
        k.omega = omega;
    }

    /// `β2 = M̂ x0 + Ĉ q̇ + Ĝ + F̂ − Jᵀ F` for the σ̈-free task acceleration `free` (the mass
    /// matrix of the last `affine`).
    fn speed_part(&mut self, free: &Vector3<f64>, k: &Kin, qd: &[f64], sigma_d: f64, force: &Vector3<f64>) {
        self.task_rhs(free, k, true);
        self.min_norm(0);
        self.null_space(qd, sigma_d);
        dynamics::friction(&self.model, qd, self.fric.as_mut_slice());
        let bias = dynamics::bias_after_fk(&self.model, &mut self.ws, qd);
        self.bias.copy_from(bias);
        self.tmp.copy_from(bias);
        self.tmp += &self.fric;
        // ws.jac still holds the Jacobian: bias and crba write only tau and mass.
        for i in 0..self.tmp.len() {
            let col = Vector3::new(self.ws.jac[(0, i)], self.ws.jac[(1, i)], self.ws.jac[(2, i)]);
            self.tmp[i] -= col.dot(force);
        }
        self.ws.mass.mul_to(&self.x0, &mut self.beta2);
        self.beta2 += &self.tmp;
    }

    /// Evaluates `τ(σ̈)` directly — `R̈` and `ẍ_r` with this σ̈, inverse dynamics by RNEA
    /// with the measured force as tool wrench — into `out`. Independent of [`Self::affine`]
    /// (which it verifies).
    ///
    /// # Panics
    /// If `q`, `qd` or `out` do not have one entry per joint.
    #[allow(clippy::too_many_arguments)]
    pub fn torque(
        &mut self,
        sigma: f64,
        sigma_d: f64,
        q: &[f64],
        qd: &[f64],
        force: &Vector3<f64>,
        sigma_dd: f64,
        out: &mut [f64],
    ) {
        assert!(self.check(q, qd) && out.len() == q.len(), "impedance: wrong vector length");
        let k = self.kinematics(q, qd);
        if self.joint.is_some() {
            self.posture_at(sigma, q);
            self.joint_accelerations(sigma, sigma_d, qd, &k);
            for i in 0..q.len() {
                self.x0[i] += self.x1[i] * sigma_dd;
            }
            let tau = dynamics::rnea(&self.model, &mut self.ws, q, qd, self.x0.as_slice(), None);
            out.copy_from_slice(tau.as_slice());
            dynamics::friction(&self.model, qd, self.fric.as_mut_slice());
            for (o, f) in out.iter_mut().zip(self.fric.iter()) {
                *o += f;
            }
            return;
        }
        self.factor();
        let (xr, f) = self.reference(sigma);
        let sd = sigma_d;
        let e = k.x - xr.p;
        let ed = k.xd - xr.d1 * sd;
        let rd = f.dr * sd;
        let rdd = f.dr * sigma_dd + f.ddr * (sd * sd);
        let e_d = self.mask(f.r.transpose() * e);
        let ed_d = self.mask(rd.transpose() * e + f.r.transpose() * ed);
        let f_d = self.mask(f.r.transpose() * force);
        let edd_d = self.target(&e_d, &ed_d, &f_d);
        let edd = f.r * self.mask(edd_d - rdd.transpose() * e - 2.0 * rd.transpose() * ed);
        let xdd = xr.d1 * sigma_dd + xr.d2 * (sd * sd) + edd;
        self.set_rotation_reference(sigma, sd);
        self.task_rhs(&xdd, &k, true);
        if self.orientation {
            for r in 0..3 {
                self.rhs[self.d + r] += self.rot_ref.w[r] * sigma_dd;
            }
        }
        self.min_norm(0);
        self.posture_at(sigma, q);
        self.null_space(qd, sigma_d);
        if self.posture.is_some() && self.redundant() {
            for i in 0..self.tmp.len() {
                self.tmp[i] = self.posture_point.dq[i] * sigma_dd;
            }
            self.add_null_projection(false);
        }
        let wrench = Wrench::force(*force);
        let tau = dynamics::rnea(&self.model, &mut self.ws, q, qd, self.x0.as_slice(), Some(&wrench));
        out.copy_from_slice(tau.as_slice());
        dynamics::friction(&self.model, qd, self.fric.as_mut_slice());
        for (o, f) in out.iter_mut().zip(self.fric.iter()) {
            *o += f;
        }
    }

    /// The closed loop on the model after [`Self::affine`]: the joint accelerations the model
    /// arm has under `τ = β1 σ̈ + β2` when the environment applies `f_env` (the law
    /// compensated the measured `F`): `q̈ = q̈*(σ̈) + M̂⁻¹ Jᵀ (f_env − F)`, into `out`.
    /// `force` is the measured force the affine form was computed with.
    ///
    /// # Panics
    /// If `out` does not have one entry per joint.
    pub fn closed_loop_acceleration(
        &mut self,
        sigma_dd: f64,
        force: &Vector3<f64>,
        f_env: &Vector3<f64>,
        out: &mut [f64],
    ) {
        let n = self.x0.len();
        assert_eq!(out.len(), n, "impedance: wrong vector length");
        for i in 0..n {
            out[i] = self.x1[i] * sigma_dd + self.x0[i];
        }
        let df = self.uncompensated(f_env, force);
        if df.norm_squared() == 0.0 {
            return;
        }
        // ws.mass and ws.jac still hold M̂ and J of the affine call.
        self.chol.copy_from(&self.ws.mass);
        dynamics::cholesky_in_place(&mut self.chol);
        for i in 0..n {
            let col = Vector3::new(self.ws.jac[(0, i)], self.ws.jac[(1, i)], self.ws.jac[(2, i)]);
            self.tmp[i] = col.dot(&df);
        }
        dynamics::cholesky_solve_in_place(&self.chol, self.tmp.as_mut_slice());
        for i in 0..n {
            out[i] += self.tmp[i];
        }
    }

    /// The joint accelerations of a robot that is `κ` × the model (masses and inertias, so
    /// `M = κ M̂`, `n = κ n̂`) with an extra joint torque `w` (friction and other torques the
    /// model lacks), under `τ = β1 σ̈ + β2` of the last [`Self::affine`] call, when the
    /// environment applies `f_env` (the law compensated the measured `force`):
    /// `q̈ = (q̈*(σ̈) + M̂⁻¹((1 − κ) n̂ − w + Jᵀ(f_env − F))) / κ`, into `out`. With `κ = 1`,
    /// `w = 0` this is [`Self::closed_loop_acceleration`].
    ///
    /// # Panics
    /// If `out` or `w` do not have one entry per joint.
    pub fn plant_acceleration(
        &mut self,
        sigma_dd: f64,
        force: &Vector3<f64>,
        f_env: &Vector3<f64>,
        kappa: f64,
        w: &[f64],
        out: &mut [f64],
    ) {
        if kappa == 1.0 && w.iter().all(|x| *x == 0.0) {
            self.closed_loop_acceleration(sigma_dd, force, f_env, out);
            return;
        }
        let n = self.x0.len();
        assert!(out.len() == n && w.len() == n, "impedance: wrong vector length");
        let df = self.uncompensated(f_env, force);
        self.chol.copy_from(&self.ws.mass);
        dynamics::cholesky_in_place(&mut self.chol);
        for i in 0..n {
            let col = Vector3::new(self.ws.jac[(0, i)], self.ws.jac[(1, i)], self.ws.jac[(2, i)]);
            self.tmp[i] = (1.0 - kappa) * self.bias[i] - w[i] + col.dot(&df);
        }
        dynamics::cholesky_solve_in_place(&self.chol, self.tmp.as_mut_slice());
        for i in 0..n {
            out[i] = (self.x1[i] * sigma_dd + self.x0[i] + self.tmp[i]) / kappa;
        }
    }

    /// The part of the environment's force `f_env` the law does not cancel: `f_env − F` for the
    /// Cartesian law (it compensated the measured `F`), all of `f_env` for the joint-space law
    /// (which compensates no force).
    fn uncompensated(&self, f_env: &Vector3<f64>, force: &Vector3<f64>) -> Vector3<f64> {
        if self.joint.is_some() {
            *f_env
        } else {
            f_env - force
        }
    }

    /// `τ = β1 σ̈ + β2` from the last [`Self::affine`] call, into `out`.
    pub fn torque_from_affine(&self, sigma_dd: f64, out: &mut [f64]) {
        for ((o, b1), b2) in out.iter_mut().zip(self.beta1.iter()).zip(self.beta2.iter()) {
            *o = b1 * sigma_dd + b2;
        }
    }
}
