//! Rigid-body dynamics and kinematics of a serial chain (docs/mathematics.md §1).
//!
//! ```text
//! tau = M(q) qdd + C(q, qd) qd + Fv qd + Fs sgn(qd) + G(q) - J(q)^T f_ext
//! ```
//!
//! Algorithms are free functions in the style of Pinocchio: they take the immutable
//! [`RobotModel`] and write into a [`Workspace`] built from it once. After
//! [`Workspace::new`] no function of this module allocates.
//!
//! * [`rnea`] — recursive Newton–Euler inverse dynamics `M qdd + C qd + G − Jᵀ f_ext`
//!   (rigid body only, no friction), Luh–Walker–Paul recursion in local link frames.
//! * [`crba`] — composite rigid body algorithm for `M(q)`.
//! * [`bias`] `C qd + G`, [`gravity`] `G`, [`velocity_product`] `C(q, v) v` (no gravity),
//!   [`friction`] `Fv qd + Fs sgn(qd)`.
//! * [`forward_dynamics`] — solves `M qdd = tau − C qd − G − F(qd) + Jᵀ f_ext` by Cholesky.
//! * [`forward_kinematics`], [`tool_pose`], [`jacobian`] (geometric, world axes, tool
//!   point; rows: linear then angular), [`jdot_qdot`] (`J̇ q̇`, the tool's classical
//!   acceleration at `qdd = 0`).
//!
//! Frames: joint `i`'s frame is its child link frame; `R_i`, `p_i` place it in joint
//! `i − 1`'s frame at position `q_i`; vectors of the recursions are in local frames.
//!
//! # Panics
//! Every function panics when a slice argument does not have `model.n_dof()` entries:
//! dimensions are checked where data enters the library (CLI, task files, messages).

pub mod report;

use crate::model::{JointCache, JointKind, RobotModel};
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6};

/// A wrench the environment applies to the tool, at the tool point, world axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Force \[N\].
    pub force: Vector3<f64>,
    /// Moment about the tool point \[N m\].
    pub torque: Vector3<f64>,
}

impl Wrench {
    /// A pure force at the tool point \[N\].
    pub fn force(force: Vector3<f64>) -> Self {
        Self { force, torque: Vector3::zeros() }
    }
}

/// Preallocated buffers for one model: every per-call quantity lives here.
#[derive(Debug, Clone)]
pub struct Workspace {
    n: usize,
    /// Rotation of frame i in frame i−1.
    rot: Vec<Matrix3<f64>>,
    /// Origin of frame i in frame i−1 \[m\].
    pos: Vec<Vector3<f64>>,
    /// Rotation of frame i in the world.
    world_rot: Vec<Matrix3<f64>>,
    /// Origin of frame i in the world \[m\].
    world_pos: Vec<Vector3<f64>>,
    omega: Vec<Vector3<f64>>,
    domega: Vec<Vector3<f64>>,
    acc: Vec<Vector3<f64>>,
    force: Vec<Vector3<f64>>,
    moment: Vec<Vector3<f64>>,
    comp_mass: Vec<f64>,
    comp_first: Vec<Vector3<f64>>,
    comp_inertia: Vec<Matrix3<f64>>,
    zeros: Vec<f64>,
    /// Joint torques of the last [`rnea`]/[`bias`]/[`gravity`]/[`friction`] call.
    pub tau: DVector<f64>,
    /// Joint accelerations of the last [`forward_dynamics`] call.
    pub qdd: DVector<f64>,
    /// Joint-space inertia matrix of the last [`crba`] call.
    pub mass: DMatrix<f64>,
    /// Geometric Jacobian (6 × n) of the last [`jacobian`] call.
    pub jac: DMatrix<f64>,
    chol: DMatrix<f64>,
    rhs: DVector<f64>,
}

impl Workspace {
    /// Allocates every buffer for `model`.
    pub fn new(model: &RobotModel) -> Self {
        let n = model.n_dof();
        Self {
            n,
            rot: vec![Matrix3::identity(); n],
            pos: vec![Vector3::zeros(); n],
            world_rot: vec![Matrix3::identity(); n],
            world_pos: vec![Vector3::zeros(); n],
            omega: vec![Vector3::zeros(); n],
            domega: vec![Vector3::zeros(); n],
            acc: vec![Vector3::zeros(); n],
            force: vec![Vector3::zeros(); n],
            moment: vec![Vector3::zeros(); n],
            comp_mass: vec![0.0; n],
            comp_first: vec![Vector3::zeros(); n],
            comp_inertia: vec![Matrix3::zeros(); n],
            zeros: vec![0.0; n],
            tau: DVector::zeros(n),
            qdd: DVector::zeros(n),
            mass: DMatrix::zeros(n, n),
            jac: DMatrix::zeros(6, n),
            chol: DMatrix::zeros(n, n),
            rhs: DVector::zeros(n),
        }
    }

    /// Number of joints this workspace was built for.
    pub fn n_dof(&self) -> usize {
        self.n
    }
}

fn check(ws: &Workspace, model: &RobotModel, what: &str, v: &[f64]) {
    assert!(
        v.len() == ws.n && ws.n == model.n_dof(),
        "{what}: expected {} entries (model {}), got {}",
        ws.n,
        model.n_dof(),
        v.len()
    );
}

/// Rotation by `angle` about the joint's unit axis (Rodrigues: `c I + s [a]× + (1 − c) a aᵀ`).
#[inline]
fn axis_rotation(cache: &JointCache, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::from_diagonal_element(c) + cache.axis_cross * s + cache.axis_outer * (1.0 - c)
}

/// Places every joint frame at `q` (local and world placements).
pub fn forward_kinematics(model: &RobotModel, ws: &mut Workspace, q: &[f64]) {
    check(ws, model, "q", q);
    let mut r0 = Matrix3::identity();
    let mut p0 = Vector3::zeros();
    for (i, j) in model.joints.iter().enumerate() {
        let e = &j.cache.placement_rot;
        let t = j.placement.translation.vector;
        let (r, p) = match j.kind {
            JointKind::Revolute => (e * axis_rotation(&j.cache, q[i]), t),
            JointKind::Prismatic => (*e, t + e * (j.axis * q[i])),
        };
        p0 += r0 * p;
        r0 *= r;
        ws.rot[i] = r;
        ws.pos[i] = p;
        ws.world_rot[i] = r0;
        ws.world_pos[i] = p0;
    }
}

/// World pose of the tool frame at the placements of the last [`forward_kinematics`].
pub fn tool_pose_after_fk(model: &RobotModel, ws: &Workspace) -> Isometry3<f64> {
    let n = ws.n - 1;
    let r_t = model.tool.rotation.to_rotation_matrix().into_inner();
    let r = ws.world_rot[n] * r_t;
    let p = ws.world_pos[n] + ws.world_rot[n] * model.tool.translation.vector;
    Isometry3::from_parts(
        Translation3::from(p),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    )
}

/// World pose of the tool frame at `q`.
pub fn tool_pose(model: &RobotModel, ws: &mut Workspace, q: &[f64]) -> Isometry3<f64> {
    forward_kinematics(model, ws, q);
    tool_pose_after_fk(model, ws)
}

/// World position of the tool point at `q` \[m\].
pub fn tool_position(model: &RobotModel, ws: &mut Workspace, q: &[f64]) -> Vector3<f64> {
    forward_kinematics(model, ws, q);
    let n = ws.n - 1;
    ws.world_pos[n] + ws.world_rot[n] * model.tool.translation.vector
}

/// Forward velocity/acceleration recursion (after [`forward_kinematics`]); `base_acc` is
/// the base frame's linear acceleration (−g for gravity).
fn forward_pass(model: &RobotModel, ws: &mut Workspace, qd: &[f64], qdd: &[f64], base_acc: Vector3<f64>) {
    let mut w = Vector3::zeros();
    let mut dw = Vector3::zeros();
    let mut a = base_acc;
    for (i, j) in model.joints.iter().enumerate() {
        let r = &ws.rot[i];
        let p = &ws.pos[i];
        let a_prev = a + dw.cross(p) + w.cross(&w.cross(p));
        let w_in = r.tr_mul(&w);
        let dw_in = r.tr_mul(&dw);
        let a_in = r.tr_mul(&a_prev);
        match j.kind {
            JointKind::Revolute => {
                let wq = j.axis * qd[i];
                w = w_in + wq;
                dw = dw_in + j.axis * qdd[i] + w_in.cross(&wq);
                a = a_in;
            }
            JointKind::Prismatic => {
                let vq = j.axis * qd[i];
                w = w_in;
                dw = dw_in;
                a = a_in + j.axis * qdd[i] + 2.0 * w_in.cross(&vq);
            }
        }
        ws.omega[i] = w;
        ws.domega[i] = dw;
        ws.acc[i] = a;
    }
}

fn rnea_impl(
    model: &RobotModel,
    ws: &mut Workspace,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    with_gravity: bool,
    f_ext: Option<&Wrench>,
) {
    forward_kinematics(model, ws, q);
    rnea_after_fk(model, ws, qd, qdd, with_gravity, f_ext);
}

fn rnea_after_fk(
    model: &RobotModel,
    ws: &mut Workspace,
    qd: &[f64],
    qdd: &[f64],
    with_gravity: bool,
    f_ext: Option<&Wrench>,
) {
    let base_acc = if with_gravity { -model.gravity } else { Vector3::zeros() };
    forward_pass(model, ws, qd, qdd, base_acc);
    let n = ws.n;
    // The wrench the tool exerts on the environment, in the last joint frame, at its origin.
    let (mut f, mut m) = match f_ext {
        Some(w) => {
            let rn = &ws.world_rot[n - 1];
            let f_loc = -rn.tr_mul(&w.force);
            let m_loc = -rn.tr_mul(&w.torque) + model.tool.translation.vector.cross(&f_loc);
            (f_loc, m_loc)
        }
        None => (Vector3::zeros(), Vector3::zeros()),
    };
    for i in (0..n).rev() {
        let j = &model.joints[i];
        let b = &j.body;
        let (w, dw, a) = (ws.omega[i], ws.domega[i], ws.acc[i]);
        let a_c = a + dw.cross(&b.com) + w.cross(&w.cross(&b.com));
        let f_body = a_c * b.mass;
        let n_body = b.inertia_com * dw + w.cross(&(b.inertia_com * w));
        // `f`, `m` arrive already expressed in frame i at its origin.
        let fi = f_body + f;
        let mi = n_body + b.com.cross(&f_body) + m;
        ws.force[i] = fi;
        ws.moment[i] = mi;
        ws.tau[i] = match j.kind {
            JointKind::Revolute => j.axis.dot(&mi),
            JointKind::Prismatic => j.axis.dot(&fi),
        };
        // Transmit to the parent frame i−1.
        let r = &ws.rot[i];
        let p = &ws.pos[i];
        f = r * fi;
        m = r * mi + p.cross(&f);
    }
}

/// Inertial parameters per body in the regressor's order: `m, m cx, m cy, m cz, Ixx, Ixy,
/// Ixz, Iyy, Iyz, Izz` (first moment and rotational inertia about the joint frame's origin,
/// joint frame axes).
pub const BODY_PARAMETERS: [&str; 10] = ["m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz"];

/// The model's inertial parameters `Φ` (10 per body, [`BODY_PARAMETERS`] order), so that
/// [`regressor`]` · Φ` equals [`rnea`] without the external wrench.
pub fn inertial_parameters(model: &RobotModel) -> Vec<f64> {
    let mut phi = Vec::with_capacity(10 * model.n_dof());
    for j in &model.joints {
        let b = &j.body;
        let h = b.first_moment();
        let i = b.inertia_origin();
        phi.extend_from_slice(&[
            b.mass,
            h.x,
            h.y,
            h.z,
            i[(0, 0)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 1)],
            i[(1, 2)],
            i[(2, 2)],
        ]);
    }
    phi
}

/// The joint-torque regressor `W(q, q̇, q̈)` (n × 10 n) of the rigid-body dynamics, linear in
/// the inertial parameters: `rnea(q, q̇, q̈) = W Φ` for every `Φ` ([`inertial_parameters`]).
///
/// Newton–Euler per parameter: a body's wrench about its frame origin is
/// `f = m a + ω̇ × h + ω × (ω × h)`, `n = I ω̇ + ω × (I ω) + h × a` with `h = m c` and `I`
/// about the origin, so each parameter's unit wrench is propagated down the chain and
/// projected on every joint axis it passes.
///
/// # Panics
/// If a vector or `out` has the wrong size.
pub fn regressor(model: &RobotModel, ws: &mut Workspace, q: &[f64], qd: &[f64], qdd: &[f64], out: &mut DMatrix<f64>) {
    check(ws, model, "qd", qd);
    check(ws, model, "qdd", qdd);
    let n = ws.n;
    assert!(out.nrows() == n && out.ncols() == 10 * n, "regressor: out must be {n} × {}", 10 * n);
    forward_kinematics(model, ws, q);
    forward_pass(model, ws, qd, qdd, -model.gravity);
    out.fill(0.0);
    let unit = |k: usize| {
        let mut e = Matrix3::zeros();
        let (a, b) = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)][k];
        e[(a, b)] = 1.0;
        e[(b, a)] = 1.0;
        e
    };
    for i in 0..n {
        let (w, dw, a) = (ws.omega[i], ws.domega[i], ws.acc[i]);
        for p in 0..10 {
            let (mut f, mut m) = match p {
                0 => (a, Vector3::zeros()),
                1..=3 => {
                    let h = Vector3::ith(p - 1, 1.0);
                    (dw.cross(&h) + w.cross(&w.cross(&h)), h.cross(&a))
                }
                _ => {
                    let e = unit(p - 4);
                    (Vector3::zeros(), e * dw + w.cross(&(e * w)))
                }
            };
            for j in (0..=i).rev() {
                let jt = &model.joints[j];
                out[(j, 10 * i + p)] = match jt.kind {
                    JointKind::Revolute => jt.axis.dot(&m),
                    JointKind::Prismatic => jt.axis.dot(&f),
                };
                let (r, pos) = (&ws.rot[j], &ws.pos[j]);
                f = r * f;
                m = r * m + pos.cross(&f);
            }
        }
    }
}

/// Inverse dynamics `tau = M qdd + C qd + G − Jᵀ f_ext` (no friction) \[N m\]; the result is
/// also left in `ws.tau`.
pub fn rnea<'w>(
    model: &RobotModel,
    ws: &'w mut Workspace,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    f_ext: Option<&Wrench>,
) -> &'w DVector<f64> {
    check(ws, model, "qd", qd);
    check(ws, model, "qdd", qdd);
    rnea_impl(model, ws, q, qd, qdd, true, f_ext);
    &ws.tau
}

/// `C(q, qd) qd + G(q)` \[N m\].
pub fn bias<'w>(model: &RobotModel, ws: &'w mut Workspace, q: &[f64], qd: &[f64]) -> &'w DVector<f64> {
    check(ws, model, "qd", qd);
    let zeros = std::mem::take(&mut ws.zeros);
    rnea_impl(model, ws, q, qd, &zeros, true, None);
    ws.zeros = zeros;
    &ws.tau
}

/// `C(q, qd) qd + G(q)` at the placements of the last [`forward_kinematics`] \[N m\] (for
/// callers that evaluate several quantities at one `q`).
pub fn bias_after_fk<'w>(model: &RobotModel, ws: &'w mut Workspace, qd: &[f64]) -> &'w DVector<f64> {
    check(ws, model, "qd", qd);
    let zeros = std::mem::take(&mut ws.zeros);
    rnea_after_fk(model, ws, qd, &zeros, true, None);
    ws.zeros = zeros;
    &ws.tau
}

/// `G(q)` \[N m\].
pub fn gravity<'w>(model: &RobotModel, ws: &'w mut Workspace, q: &[f64]) -> &'w DVector<f64> {
    let zeros = std::mem::take(&mut ws.zeros);
    rnea_impl(model, ws, q, &zeros, &zeros, true, None);
    ws.zeros = zeros;
    &ws.tau
}

/// `M(q) a + C(q, v) v` without gravity or friction \[N m\]: with `v = q'(s)`, `a = q''(s)`
/// this is the path coefficient `c(s)` of docs/mathematics.md §2; with `v = 0`, `a = q'(s)` it is `m(s)`.
pub fn velocity_product<'w>(
    model: &RobotModel,
    ws: &'w mut Workspace,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> &'w DVector<f64> {
    check(ws, model, "v", v);
    check(ws, model, "a", a);
    rnea_impl(model, ws, q, v, a, false, None);
    &ws.tau
}

/// Joint friction `Fv qd + Fs sgn(qd)` \[N m\] (sgn(0) = 0), written into `out`.
pub fn friction(model: &RobotModel, qd: &[f64], out: &mut [f64]) {
    assert_eq!(qd.len(), model.n_dof(), "qd: expected {} entries", model.n_dof());
    assert_eq!(out.len(), model.n_dof(), "out: expected {} entries", model.n_dof());
    for ((o, j), &v) in out.iter_mut().zip(&model.joints).zip(qd) {
        let sgn = if v > 0.0 {
            1.0
        } else if v < 0.0 {
            -1.0
        } else {
            0.0
        };
        *o = j.friction.viscous * v + j.friction.coulomb * sgn;
    }
}

/// Joint-space inertia matrix `M(q)` by the composite rigid body algorithm \[kg m²\].
pub fn crba<'w>(model: &RobotModel, ws: &'w mut Workspace, q: &[f64]) -> &'w DMatrix<f64> {
    forward_kinematics(model, ws, q);
    crba_after_fk(model, ws)
}

/// `M(q)` at the placements of the last [`forward_kinematics`] \[kg m²\].
pub fn crba_after_fk<'w>(model: &RobotModel, ws: &'w mut Workspace) -> &'w DMatrix<f64> {
    let n = ws.n;
    for i in (0..n).rev() {
        let b = &model.joints[i].body;
        let mut m = b.mass;
        let mut h = b.first_moment();
        let mut inertia = b.inertia_origin();
        if i + 1 < n {
            let (r, p) = (&ws.rot[i + 1], &ws.pos[i + 1]);
            let mc = ws.comp_mass[i + 1];
            let hc = r * ws.comp_first[i + 1];
            let px = p.cross_matrix();
            let hx = hc.cross_matrix();
            inertia += r * ws.comp_inertia[i + 1] * r.transpose() - mc * px * px - px * hx - hx * px;
            h += mc * p + hc;
            m += mc;
        }
        ws.comp_mass[i] = m;
        ws.comp_first[i] = h;
        ws.comp_inertia[i] = inertia;
    }
    for i in 0..n {
        let ji = &model.joints[i];
        let a = ji.axis;
        let (mut f, mut mo) = match ji.kind {
            JointKind::Revolute => (a.cross(&ws.comp_first[i]), ws.comp_inertia[i] * a),
            JointKind::Prismatic => (a * ws.comp_mass[i], ws.comp_first[i].cross(&a)),
        };
        for k in (0..=i).rev() {
            if k < i {
                let (r, p) = (&ws.rot[k + 1], &ws.pos[k + 1]);
                f = r * f;
                mo = r * mo + p.cross(&f);
            }
            let jk = &model.joints[k];
            let v = match jk.kind {
                JointKind::Revolute => jk.axis.dot(&mo),
                JointKind::Prismatic => jk.axis.dot(&f),
            };
            ws.mass[(k, i)] = v;
            ws.mass[(i, k)] = v;
        }
    }
    &ws.mass
}

/// Geometric Jacobian of the tool point, world axes, rows `[v; ω]` (6 × n).
pub fn jacobian<'w>(model: &RobotModel, ws: &'w mut Workspace, q: &[f64]) -> &'w DMatrix<f64> {
    forward_kinematics(model, ws, q);
    jacobian_after_fk(model, ws);
    &ws.jac
}

/// The geometric Jacobian at the placements of the last [`forward_kinematics`], into `ws.jac`.
pub fn jacobian_after_fk(model: &RobotModel, ws: &mut Workspace) {
    let n = ws.n;
    let p_tool = ws.world_pos[n - 1] + ws.world_rot[n - 1] * model.tool.translation.vector;
    for (i, j) in model.joints.iter().enumerate() {
        let z = ws.world_rot[i] * j.axis;
        let (lin, ang) = match j.kind {
            JointKind::Revolute => (z.cross(&(p_tool - ws.world_pos[i])), z),
            JointKind::Prismatic => (z, Vector3::zeros()),
        };
        for r in 0..3 {
            ws.jac[(r, i)] = lin[r];
            ws.jac[(r + 3, i)] = ang[r];
        }
    }
}

/// `J̇(q, qd) qd`: the tool's classical linear and angular acceleration at `qdd = 0`,
/// world axes, `[a; α]`.
pub fn jdot_qdot(model: &RobotModel, ws: &mut Workspace, q: &[f64], qd: &[f64]) -> Vector6<f64> {
    forward_kinematics(model, ws, q);
    jdot_qdot_after_fk(model, ws, qd)
}

/// [`jdot_qdot`] at the placements of the last [`forward_kinematics`].
pub fn jdot_qdot_after_fk(model: &RobotModel, ws: &mut Workspace, qd: &[f64]) -> Vector6<f64> {
    check(ws, model, "qd", qd);
    let zeros = std::mem::take(&mut ws.zeros);
    forward_pass(model, ws, qd, &zeros, Vector3::zeros());
    ws.zeros = zeros;
    let n = ws.n - 1;
    let pt = model.tool.translation.vector;
    let (w, dw) = (ws.omega[n], ws.domega[n]);
    let a_loc = ws.acc[n] + dw.cross(&pt) + w.cross(&w.cross(&pt));
    let r = ws.world_rot[n];
    let a = r * a_loc;
    let alpha = r * dw;
    Vector6::new(a.x, a.y, a.z, alpha.x, alpha.y, alpha.z)
}

/// Velocity twist of the tool `[v; ω]` (world axes) at `(q, qd)`.
pub fn tool_velocity(model: &RobotModel, ws: &mut Workspace, q: &[f64], qd: &[f64]) -> Vector6<f64> {
    check(ws, model, "qd", qd);
    jacobian(model, ws, q);
    let mut out = Vector6::zeros();
    for (i, &v) in qd.iter().enumerate() {
        for r in 0..6 {
            out[r] += ws.jac[(r, i)] * v;
        }
    }
    out
}

/// Forward dynamics: `qdd = M⁻¹ (tau − C qd − G − Fv qd − Fs sgn(qd) + Jᵀ f_ext)` \[rad/s²\];
/// the result is also left in `ws.qdd`.
pub fn forward_dynamics<'w>(
    model: &RobotModel,
    ws: &'w mut Workspace,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    f_ext: Option<&Wrench>,
) -> &'w DVector<f64> {
    check(ws, model, "tau", tau);
    check(ws, model, "qd", qd);
    let n = ws.n;
    let zeros = std::mem::take(&mut ws.zeros);
    rnea_impl(model, ws, q, qd, &zeros, true, f_ext);
    ws.zeros = zeros;
    {
        let rhs = ws.rhs.as_mut_slice();
        friction(model, qd, rhs);
        for i in 0..n {
            rhs[i] = tau[i] - ws.tau[i] - rhs[i];
        }
    }
    crba(model, ws, q);
    ws.chol.copy_from(&ws.mass);
    cholesky_in_place(&mut ws.chol);
    ws.qdd.copy_from(&ws.rhs);
    cholesky_solve_in_place(&ws.chol, ws.qdd.as_mut_slice());
    &ws.qdd
}

/// In-place Cholesky factorisation `A = L Lᵀ` of a symmetric positive definite matrix;
/// `L` is written into the lower triangle. Returns `false` if `A` is not positive definite.
pub fn cholesky_in_place(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if !(d > 0.0) {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / d;
        }
    }
    true
}

/// Solves `L Lᵀ x = b` in place with the factor from [`cholesky_in_place`].
pub fn cholesky_solve_in_place(l: &DMatrix<f64>, b: &mut [f64]) {
    let n = l.nrows();
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// Kinetic energy `½ qdᵀ M(q) qd` \[J\].
pub fn kinetic_energy(model: &RobotModel, ws: &mut Workspace, q: &[f64], qd: &[f64]) -> f64 {
    crba(model, ws, q);
    let mut e = 0.0;
    for i in 0..ws.n {
        for k in 0..ws.n {
            e += qd[i] * ws.mass[(i, k)] * qd[k];
        }
    }
    0.5 * e
}

/// Potential energy in the gravity field `−Σ m_i gᵀ c_i` \[J\] (zero at the base origin).
pub fn potential_energy(model: &RobotModel, ws: &mut Workspace, q: &[f64]) -> f64 {
    forward_kinematics(model, ws, q);
    let mut e = 0.0;
    for (i, j) in model.joints.iter().enumerate() {
        let c = ws.world_pos[i] + ws.world_rot[i] * j.body.com;
        e -= j.body.mass * model.gravity.dot(&c);
    }
    e
}
