//! Inverse kinematics along a Cartesian path: `q(s)`, `q'(s)`, `q''(s)` from `x_r(s)`.
//!
//! The task fixes `m` tool coordinates ([`TaskSpace`]): the position in a plane (2, planar
//! arms), the position (3), or position and a fixed orientation (6). Joints beyond the
//! task are *locked* at their initial value, so the augmented task Jacobian `A` (task rows
//! plus one selector row per locked joint) is square and `q(s)` is a well-defined smooth
//! function of `s`:
//!
//! ```text
//! task(q(s)) = x_r(s)             A q' = [x_r'; 0]          A q'' = [x_r'' − J̇(q, q') q'; 0]
//! ```
//!
//! Positions come in closed form for a planar two-link arm and from a damped
//! least-squares Newton iteration (`Δq = Aᵀ (A Aᵀ + λ² I)⁻¹ e`, λ → 0 near the
//! solution) otherwise, converged to 1e-13.

use super::curve::{Curve, CurvePoint};
use super::frame::{FrameNormal, PathFrame};
use super::{JointPath, JointPoint, PathError};
use crate::dynamics::{self, Workspace};
use crate::model::{JointKind, RobotModel};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use std::f64::consts::PI;
use std::sync::Arc;

/// Which tool coordinates a Cartesian path prescribes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TaskSpace {
    /// Tool position in the plane through `origin` spanned by the orthonormal `e1`, `e2`
    /// (a planar arm's working plane): 2 equations.
    Planar {
        /// A point of the plane \[m\].
        origin: Vector3<f64>,
        /// First in-plane axis.
        e1: Vector3<f64>,
        /// Second in-plane axis.
        e2: Vector3<f64>,
    },
    /// Tool position: 3 equations.
    Position,
    /// Tool position and the fixed orientation `rotation` (world): 6 equations.
    Pose {
        /// The tool's orientation along the whole path.
        rotation: Matrix3<f64>,
    },
}

impl TaskSpace {
    /// Number of task equations.
    pub fn dim(&self) -> usize {
        match self {
            TaskSpace::Planar { .. } => 2,
            TaskSpace::Position => 3,
            TaskSpace::Pose { .. } => 6,
        }
    }

    /// The plane normal of a planar task.
    pub fn plane_normal(&self) -> Option<Vector3<f64>> {
        match self {
            TaskSpace::Planar { e1, e2, .. } => Some(e1.cross(e2)),
            _ => None,
        }
    }
}

/// Closed-form IK of a planar two-link arm (parallel revolute axes).
#[derive(Debug, Clone, PartialEq)]
struct Planar2R {
    o1: [f64; 2],
    l1: f64,
    l2: f64,
    phi1: f64,
    phi2: f64,
    s1: f64,
    s2: f64,
}

fn wrap_near(angle: f64, near: f64) -> f64 {
    angle + 2.0 * PI * ((near - angle) / (2.0 * PI)).round()
}

impl Planar2R {
    fn detect(model: &RobotModel, task: &TaskSpace) -> Option<Self> {
        let TaskSpace::Planar { origin, e1, e2 } = *task else { return None };
        if model.n_dof() != 2 || model.joints.iter().any(|j| j.kind != JointKind::Revolute) {
            return None;
        }
        let p = e1.cross(&e2);
        let mut ws = Workspace::new(model);
        dynamics::forward_kinematics(model, &mut ws, &[0.0, 0.0]);
        let tool = dynamics::tool_position(model, &mut ws, &[0.0, 0.0]);
        dynamics::jacobian(model, &mut ws, &[0.0, 0.0]);
        let z1 = Vector3::new(ws.jac[(3, 0)], ws.jac[(4, 0)], ws.jac[(5, 0)]);
        let z2 = Vector3::new(ws.jac[(3, 1)], ws.jac[(4, 1)], ws.jac[(5, 1)]);
        if (z1.dot(&p).abs() - 1.0).abs() > 1e-12 || (z2.dot(&p).abs() - 1.0).abs() > 1e-12 {
            return None;
        }
        // Joint origins from the Jacobian's linear rows: J_lin,i = z_i × (tool − o_i).
        let proj = |v: Vector3<f64>| [v.dot(&e1), v.dot(&e2)];
        let rel = |i: usize, z: Vector3<f64>| {
            // tool − o_i projected on the plane: rotate J_lin,i by −90° about z.
            let j = Vector3::new(ws.jac[(0, i)], ws.jac[(1, i)], ws.jac[(2, i)]);
            j.cross(&z)
        };
        let d1 = proj(rel(0, z1)); // tool − o1 in the plane
        let d2 = proj(rel(1, z2)); // tool − o2 in the plane
        let t = proj(tool - origin);
        let o1 = [t[0] - d1[0], t[1] - d1[1]];
        let a = [d1[0] - d2[0], d1[1] - d2[1]]; // o2 − o1
        let (l1, l2) = (a[0].hypot(a[1]), d2[0].hypot(d2[1]));
        if l1 < 1e-9 || l2 < 1e-9 {
            return None;
        }
        Some(Self {
            o1,
            l1,
            l2,
            phi1: a[1].atan2(a[0]),
            phi2: d2[1].atan2(d2[0]),
            s1: z1.dot(&p).signum(),
            s2: z2.dot(&p).signum(),
        })
    }

    fn solve(&self, target: [f64; 2], seed: &[f64], out: &mut [f64]) -> Result<(), String> {
        let d = [target[0] - self.o1[0], target[1] - self.o1[1]];
        let r2 = d[0] * d[0] + d[1] * d[1];
        let c = (r2 - self.l1 * self.l1 - self.l2 * self.l2) / (2.0 * self.l1 * self.l2);
        if !(c.abs() <= 1.0) {
            return Err(format!(
                "target at distance {:.6} m is out of reach ({:.6}–{:.6} m)",
                r2.sqrt(),
                (self.l1 - self.l2).abs(),
                self.l1 + self.l2
            ));
        }
        let gamma_seed = wrap_near(self.phi2 - self.phi1 + self.s2 * seed[1], 0.0);
        let gamma = if gamma_seed >= 0.0 { c.acos() } else { -c.acos() };
        let th1 = d[1].atan2(d[0]) - (self.l2 * gamma.sin()).atan2(self.l1 + self.l2 * gamma.cos());
        out[0] = wrap_near(self.s1 * (th1 - self.phi1), seed[0]);
        out[1] = wrap_near(self.s2 * (gamma - (self.phi2 - self.phi1)), seed[1]);
        Ok(())
    }
}

/// The rotation vector (axis × angle) of a rotation matrix, robust to rounding near 0
/// and π.
pub fn rotation_log(r: &Matrix3<f64>) -> Vector3<f64> {
    let v = Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]) * 0.5;
    let sin = v.norm();
    let cos = ((r.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let angle = sin.atan2(cos);
    if angle < 1e-6 {
        return v * (1.0 + angle * angle / 6.0);
    }
    if angle < PI - 1e-6 {
        return v * (angle / sin);
    }
    // Near π: the axis from the symmetric part, R + I = 2 a aᵀ (for angle = π).
    let b = (r + Matrix3::identity()) * 0.5;
    let k = (0..3).max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)])).unwrap_or(0);
    let mut axis = b.column(k).into_owned() / b[(k, k)].max(1e-300).sqrt();
    axis.normalize_mut();
    if axis.dot(&v) < 0.0 {
        axis = -axis;
    }
    axis * angle
}

/// Inverse kinematics for one model and task.
#[derive(Debug, Clone)]
pub struct IkSolver {
    model: Arc<RobotModel>,
    task: TaskSpace,
    locked: Vec<usize>,
    analytic: Option<Planar2R>,
}

/// Convergence tolerance of the Newton iteration (task error norm) [m, rad].
pub const IK_TOLERANCE: f64 = 1e-13;

impl IkSolver {
    /// A solver for `task`, holding the joints `locked` (indices) fixed.
    ///
    /// # Errors
    /// When `n_dof − task.dim()` differs from the number of locked joints, a locked index
    /// is out of range or repeated, or the planar task's axes are not orthonormal.
    pub fn new(model: Arc<RobotModel>, task: TaskSpace, locked: &[usize]) -> Result<Self, PathError> {
        let n = model.n_dof();
        let m = task.dim();
        if let TaskSpace::Planar { e1, e2, .. } = &task {
            if (e1.norm() - 1.0).abs() > 1e-9 || (e2.norm() - 1.0).abs() > 1e-9 || e1.dot(e2).abs() > 1e-9 {
                return Err(PathError::Invalid("the task plane's axes must be orthonormal".into()));
            }
        }
        if let TaskSpace::Pose { rotation } = &task {
            if ((rotation.transpose() * rotation) - Matrix3::identity()).norm() > 1e-9
                || (rotation.determinant() - 1.0).abs() > 1e-9
            {
                return Err(PathError::Invalid("the task orientation is not a rotation matrix".into()));
            }
        }
        if n < m {
            return Err(PathError::Invalid(format!("the task needs {m} coordinates but the arm has {n} joints")));
        }
        let mut sorted = locked.to_vec();
        sorted.sort_unstable();
        sorted.dedup();
        if sorted.len() != locked.len() || sorted.iter().any(|&k| k >= n) {
            return Err(PathError::Invalid(format!("locked joints {locked:?} must be distinct indices below {n}")));
        }
        if n - m != locked.len() {
            return Err(PathError::Invalid(format!(
                "the arm has {n} joints and the task {m} coordinates: lock exactly {} joints (got {})",
                n - m,
                locked.len()
            )));
        }
        let analytic = Planar2R::detect(&model, &task);
        Ok(Self { model, task, locked: sorted, analytic })
    }

    /// The default locked joints for a model and task: the last `n − m` joints (for the
    /// Panda with a pose task, its flange joint 7, as in Franka's analytic IK).
    pub fn default_locks(n_dof: usize, task: &TaskSpace) -> Vec<usize> {
        (task.dim().min(n_dof)..n_dof).collect()
    }

    /// Whether positions come in closed form.
    pub fn is_analytic(&self) -> bool {
        self.analytic.is_some()
    }

    /// The task.
    pub fn task(&self) -> &TaskSpace {
        &self.task
    }

    /// The locked joints.
    pub fn locked(&self) -> &[usize] {
        &self.locked
    }

    /// The model.
    pub fn model(&self) -> &Arc<RobotModel> {
        &self.model
    }

    /// Task error `target − task(q)` (orientation: rotation vector of `R_target R(q)ᵀ`) and
    /// the lock errors `lock_values − q_locked`; returns the norm.
    fn residual(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        target: &Vector3<f64>,
        rotation: Option<&Matrix3<f64>>,
        lock_values: &[f64],
        e: &mut DVector<f64>,
    ) -> f64 {
        let pose = dynamics::tool_pose(&self.model, ws, q);
        let dx = target - pose.translation.vector;
        let m = self.task.dim();
        match &self.task {
            TaskSpace::Planar { e1, e2, .. } => {
                e[0] = e1.dot(&dx);
                e[1] = e2.dot(&dx);
            }
            TaskSpace::Position => e.rows_mut(0, 3).copy_from(&dx),
            TaskSpace::Pose { rotation: fixed } => {
                e.rows_mut(0, 3).copy_from(&dx);
                let cur = pose.rotation.to_rotation_matrix().into_inner();
                let err = rotation_log(&(rotation.unwrap_or(fixed) * cur.transpose()));
                e.rows_mut(3, 3).copy_from(&err);
            }
        }
        for (k, &j) in self.locked.iter().enumerate() {
            e[m + k] = lock_values[k] - q[j];
        }
        e.norm()
    }

    /// The augmented task Jacobian `A` at `q` (square, n × n).
    fn augmented_jacobian(&self, ws: &mut Workspace, q: &[f64], a: &mut DMatrix<f64>) {
        let jac = dynamics::jacobian(&self.model, ws, q);
        let m = self.task.dim();
        a.fill(0.0);
        match &self.task {
            TaskSpace::Planar { e1, e2, .. } => {
                for c in 0..jac.ncols() {
                    let v = Vector3::new(jac[(0, c)], jac[(1, c)], jac[(2, c)]);
                    a[(0, c)] = e1.dot(&v);
                    a[(1, c)] = e2.dot(&v);
                }
            }
            TaskSpace::Position => a.rows_mut(0, 3).copy_from(&jac.rows(0, 3)),
            TaskSpace::Pose { .. } => a.rows_mut(0, 6).copy_from(jac),
        }
        for (k, &j) in self.locked.iter().enumerate() {
            a[(m + k, j)] = 1.0;
        }
    }

    /// Solves `task(q) = target` (with locked joints at `lock_values`) starting from `seed`.
    ///
    /// # Errors
    /// Out of reach, or no convergence (singular or far from the seed); the message says which.
    pub fn solve(
        &self,
        ws: &mut Workspace,
        target: &Vector3<f64>,
        seed: &[f64],
        lock_values: &[f64],
        q: &mut [f64],
    ) -> Result<(), String> {
        self.solve_oriented(ws, target, None, seed, lock_values, q)
    }

    /// [`Self::solve`] with the orientation target `rotation` in place of the task's fixed one
    /// (a `Pose` task whose orientation varies along the path; ignored by the other tasks).
    ///
    /// # Errors
    /// As [`Self::solve`].
    pub fn solve_oriented(
        &self,
        ws: &mut Workspace,
        target: &Vector3<f64>,
        rotation: Option<&Matrix3<f64>>,
        seed: &[f64],
        lock_values: &[f64],
        q: &mut [f64],
    ) -> Result<(), String> {
        let n = self.model.n_dof();
        if let (Some(a), TaskSpace::Planar { origin, e1, e2 }) = (&self.analytic, &self.task) {
            let d = target - origin;
            a.solve([d.dot(e1), d.dot(e2)], seed, q)?;
            // The plane offset of the tool is fixed by the arm's geometry.
            let tool = dynamics::tool_position(&self.model, ws, q);
            let off = (target - tool).norm();
            if off > 1e-9 {
                return Err(format!("target is {off:.3e} m off the arm's working plane"));
            }
            return Ok(());
        }
        q.copy_from_slice(seed);
        let mut e = DVector::zeros(n);
        let mut a = DMatrix::zeros(n, n);
        let mut err = self.residual(ws, q, target, rotation, lock_values, &mut e);
        for _ in 0..200 {
            if err < IK_TOLERANCE {
                return Ok(());
            }
            self.augmented_jacobian(ws, q, &mut a);
            let lambda2 = if err > 1e-3 { 1e-4 } else { 0.0 };
            let aat = &a * a.transpose() + DMatrix::identity(n, n) * lambda2;
            let Some(y) = aat.lu().solve(&e) else { return Err("singular task Jacobian".into()) };
            let dq = a.transpose() * y;
            // Backtracking: accept the step only if the error decreases.
            let mut t = 1.0;
            let mut trial = vec![0.0; n];
            loop {
                for i in 0..n {
                    trial[i] = q[i] + t * dq[i];
                }
                let et = self.residual(ws, &trial, target, rotation, lock_values, &mut e);
                if et < err || t < 1e-4 {
                    q.copy_from_slice(&trial);
                    err = et;
                    break;
                }
                t *= 0.5;
            }
        }
        if err < 1e-10 {
            Ok(())
        } else {
            Err(format!("no convergence (task error {err:.3e})"))
        }
    }

    /// Solves `A q' = [x'; 0]` and `A q'' = [x'' − J̇(q, q') q'; 0]` at a solved `q`.
    ///
    /// # Errors
    /// When `A` is singular (a kinematic singularity on the path).
    pub fn derivatives(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        x1: &Vector3<f64>,
        x2: &Vector3<f64>,
        dq: &mut [f64],
        ddq: &mut [f64],
    ) -> Result<(), String> {
        let zero = Vector3::zeros();
        self.derivatives_oriented(ws, q, [x1, x2], [&zero, &zero], dq, ddq)
    }

    /// [`Self::derivatives`] for an orientation that turns along the path: `w[0]` the tool's
    /// angular velocity per path speed, `w[1]` its derivative (`J q' = [x'; w]`,
    /// `J q'' = [x''; w'] − J̇(q, q') q'`).
    ///
    /// # Errors
    /// When `A` is singular (a kinematic singularity on the path).
    pub fn derivatives_oriented(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        x: [&Vector3<f64>; 2],
        w: [&Vector3<f64>; 2],
        dq: &mut [f64],
        ddq: &mut [f64],
    ) -> Result<(), String> {
        let [x1, x2] = x;
        let n = self.model.n_dof();
        let mut a = DMatrix::zeros(n, n);
        self.augmented_jacobian(ws, q, &mut a);
        let lu = a.lu();
        let mut rhs = DVector::zeros(n);
        self.task_vector(x1, w[0], &mut rhs);
        let sol = lu.solve(&rhs).ok_or("singular task Jacobian (kinematic singularity)")?;
        if sol.iter().any(|v| !v.is_finite() || v.abs() > 1e8) {
            return Err("singular task Jacobian (kinematic singularity)".into());
        }
        dq.copy_from_slice(sol.as_slice());
        let jdq = dynamics::jdot_qdot(&self.model, ws, q, dq);
        let lin = Vector3::new(jdq[0], jdq[1], jdq[2]);
        let ang = Vector3::new(jdq[3], jdq[4], jdq[5]);
        self.task_vector(&(x2 - lin), &(w[1] - ang), &mut rhs);
        let sol = lu.solve(&rhs).ok_or("singular task Jacobian (kinematic singularity)")?;
        ddq.copy_from_slice(sol.as_slice());
        Ok(())
    }

    fn task_vector(&self, lin: &Vector3<f64>, ang: &Vector3<f64>, out: &mut DVector<f64>) {
        out.fill(0.0);
        match &self.task {
            TaskSpace::Planar { e1, e2, .. } => {
                out[0] = e1.dot(lin);
                out[1] = e2.dot(lin);
            }
            TaskSpace::Position => out.rows_mut(0, 3).copy_from(lin),
            TaskSpace::Pose { .. } => {
                out.rows_mut(0, 3).copy_from(lin);
                out.rows_mut(3, 3).copy_from(ang);
            }
        }
    }
}

/// A joint path obtained from a Cartesian curve by inverse kinematics.
///
/// On construction the IK is solved by continuation at nodes at most `step` apart (from
/// the initial configuration along the curve), which fixes the solution branch and
/// checks the whole path: reachability, singularities, joint limits. [`JointPath::eval`]
/// then refines a Hermite prediction from the nodes to [`IK_TOLERANCE`].
/// Evaluation allocates: use it at set-up (planning), not in a control loop.
#[derive(Debug, Clone)]
pub struct CartesianJointPath {
    curve: Curve,
    ik: IkSolver,
    lock_values: Vec<f64>,
    nodes: Vec<f64>,
    node_q: Vec<Vec<f64>>,
    node_dq: Vec<Vec<f64>>,
    /// The path frame a `Pose` task's orientation turns with, and that orientation in it.
    follow: Option<(FrameNormal, Matrix3<f64>)>,
}

/// The orientation target at `s` when it turns with the path frame: `R_d = R(s) H` and the
/// frame's turning rate `w`, `w'` (zero and the fixed target otherwise).
fn oriented_target(
    follow: &Option<(FrameNormal, Matrix3<f64>)>,
    pt: &CurvePoint,
) -> Option<(Matrix3<f64>, Vector3<f64>, Vector3<f64>)> {
    let (normal, held) = follow.as_ref()?;
    let f = PathFrame::at(pt, *normal);
    let (w, w1) = f.turn_rate();
    Some((f.r * held, w, w1))
}

impl CartesianJointPath {
    /// IK along `curve` starting near `q_init` (which also gives the locked joints'
    /// values and the solution branch), with nodes at most `step` \[m\] apart.
    ///
    /// # Errors
    /// A point out of reach, a singular configuration, or a joint limit crossed — naming
    /// the arc length where it happens.
    pub fn new(curve: Curve, ik: IkSolver, q_init: &[f64], step: f64) -> Result<Self, PathError> {
        Self::with_frame(curve, ik, q_init, step, None)
    }

    /// [`Self::new`]; with `frame` (a `Pose` task only) the orientation target turns with the
    /// path frame of that normal rule: the task's orientation at `s = 0`, kept in the frame
    /// (`R_d(s) = R(s) R(0)ᵀ R_0`: on a surface the tool axis follows the normal).
    ///
    /// # Errors
    /// As [`Self::new`].
    pub fn with_frame(
        curve: Curve,
        ik: IkSolver,
        q_init: &[f64],
        step: f64,
        frame: Option<FrameNormal>,
    ) -> Result<Self, PathError> {
        let follow = match (frame, ik.task()) {
            (Some(normal), TaskSpace::Pose { rotation }) => {
                let r0 = PathFrame::at(&curve.eval(0.0), normal).r;
                Some((normal, r0.transpose() * rotation))
            }
            _ => None,
        };
        let model = ik.model().clone();
        model.check_vector("initial configuration", q_init).map_err(PathError::Invalid)?;
        if !(step > 0.0) {
            return Err(PathError::Invalid("the IK node spacing must be positive".into()));
        }
        let n = model.n_dof();
        let lock_values: Vec<f64> = ik.locked().iter().map(|&j| q_init[j]).collect();
        let length = curve.length();
        let count = ((length / step).ceil() as usize).max(2);
        let mut ws = Workspace::new(&model);
        let mut nodes = Vec::with_capacity(count + 1);
        let mut node_q: Vec<Vec<f64>> = Vec::with_capacity(count + 1);
        let mut node_dq: Vec<Vec<f64>> = Vec::with_capacity(count + 1);
        let mut q = vec![0.0; n];
        let mut dq = vec![0.0; n];
        let mut ddq = vec![0.0; n];
        for k in 0..=count {
            let s = length * k as f64 / count as f64;
            let seed: Vec<f64> = match (node_q.last(), node_dq.last(), nodes.last()) {
                (Some(pq), Some(pd), Some(&ps)) => pq.iter().zip(pd).map(|(a, b)| a + b * (s - ps)).collect(),
                _ => q_init.to_vec(),
            };
            let pt = curve.eval(s);
            let rot = oriented_target(&follow, &pt);
            let zero = Vector3::zeros();
            let (w1, w2) = rot.as_ref().map_or((&zero, &zero), |(_, a, b)| (a, b));
            ik.solve_oriented(&mut ws, &pt.p, rot.as_ref().map(|r| &r.0), &seed, &lock_values, &mut q)
                .map_err(|detail| PathError::Unreachable { s, detail })?;
            ik.derivatives_oriented(&mut ws, &q, [&pt.d1, &pt.d2], [w1, w2], &mut dq, &mut ddq)
                .map_err(|detail| PathError::Singular { s, detail })?;
            for (j, joint) in model.joints.iter().enumerate() {
                if q[j] < joint.limits.lower - 1e-9 || q[j] > joint.limits.upper + 1e-9 {
                    return Err(PathError::JointLimit { s, joint: joint.name.clone(), value: q[j] });
                }
            }
            nodes.push(s);
            node_q.push(q.clone());
            node_dq.push(dq.clone());
        }
        Ok(Self { curve, ik, lock_values, nodes, node_q, node_dq, follow })
    }

    /// The Cartesian curve.
    pub fn curve(&self) -> &Curve {
        &self.curve
    }

    /// The IK solver.
    pub fn ik(&self) -> &IkSolver {
        &self.ik
    }

    fn predict(&self, s: f64, out: &mut [f64]) {
        let k = self.nodes.partition_point(|&a| a <= s).saturating_sub(1).min(self.nodes.len() - 2);
        let (s0, s1) = (self.nodes[k], self.nodes[k + 1]);
        let h = s1 - s0;
        let t = ((s - s0) / h).clamp(0.0, 1.0);
        let (h00, h10, h01, h11) = (
            2.0 * t * t * t - 3.0 * t * t + 1.0,
            t * t * t - 2.0 * t * t + t,
            -2.0 * t * t * t + 3.0 * t * t,
            t * t * t - t * t,
        );
        for (j, o) in out.iter_mut().enumerate() {
            *o = h00 * self.node_q[k][j]
                + h10 * h * self.node_dq[k][j]
                + h01 * self.node_q[k + 1][j]
                + h11 * h * self.node_dq[k + 1][j];
        }
    }
}

impl JointPath for CartesianJointPath {
    fn n_dof(&self) -> usize {
        self.ik.model().n_dof()
    }

    fn range(&self) -> (f64, f64) {
        (0.0, self.curve.length())
    }

    fn eval(&self, s: f64, out: &mut JointPoint) {
        let model = self.ik.model();
        let n = model.n_dof();
        let mut ws = Workspace::new(model);
        let mut seed = vec![0.0; n];
        self.predict(s, &mut seed);
        let pt = self.curve.eval(s);
        let rot = oriented_target(&self.follow, &pt);
        let zero = Vector3::zeros();
        let (w1, w2) = rot.as_ref().map_or((&zero, &zero), |(_, a, b)| (a, b));
        let target = rot.as_ref().map(|r| &r.0);
        if self.ik.solve_oriented(&mut ws, &pt.p, target, &seed, &self.lock_values, out.q.as_mut_slice()).is_err() {
            out.q.copy_from_slice(&seed);
        }
        let q: Vec<f64> = out.q.iter().copied().collect();
        let (dq, ddq) = (out.dq.as_mut_slice(), out.ddq.as_mut_slice());
        if self.ik.derivatives_oriented(&mut ws, &q, [&pt.d1, &pt.d2], [w1, w2], dq, ddq).is_err() {
            out.dq.fill(0.0);
            out.ddq.fill(0.0);
        }
    }

    fn breakpoints(&self) -> Vec<f64> {
        self.curve.breakpoints()
    }
}
