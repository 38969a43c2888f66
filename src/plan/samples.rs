//! The path dynamics sampled on the planning grid (docs/mathematics.md §2–3).
//!
//! On a uniform grid `s_0 < … < s_N` every interval `k` carries the projected dynamics
//! at its midpoint `s_{k+½}`: `tau = m a_k + c b_mid + g` with `b_mid = (b_k + b_{k+1})/2
//! = b_k + Δs a_k`, `m = M q'`, `c = M q'' + C(q, q') q'`, `g = G + Fs sgn(q')`. With
//! `b_{k+1} = b_k + 2 Δs a_k` every constraint of the interval is a linear row in
//! `(a_k, b_k)`: `L a_k + K b_k ≤ h` ([`Row`]). Nodes carry the speed bounds
//! `b_k ≤ b_max,k` from joint speed and tool speed limits. The SOCP, reachability and
//! shooting planners all read this one structure, so they solve the same discrete problem.

use crate::dynamics::{self, Workspace};
use crate::model::RobotModel;
use crate::path::{JointPath, JointPoint};
use crate::plan::{Limits, PlanError};

/// One linear constraint `L a + K b ≤ h` of an interval, in `(a_k, b_k)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Coefficient of `a_k`.
    pub l: f64,
    /// Coefficient of `b_k`.
    pub k: f64,
    /// Right-hand side.
    pub h: f64,
}

/// Path dynamics on the grid.
#[derive(Debug, Clone)]
pub struct PathSamples {
    /// Grid nodes `s_0 … s_N`.
    pub s: Vec<f64>,
    /// Number of joints.
    pub n_dof: usize,
    /// Per interval and joint: `m_i(s_{k+½})` (`k * n + i`).
    pub m: Vec<f64>,
    /// Per interval and joint: `c_i(s_{k+½})`.
    pub c: Vec<f64>,
    /// Per interval and joint: `g_i(s_{k+½})` (gravity and Coulomb friction).
    pub g: Vec<f64>,
    /// Per interval and joint: `q_i'(s_{k+½})`.
    pub dq_mid: Vec<f64>,
    /// Per interval and joint: `q_i''(s_{k+½})`.
    pub ddq_mid: Vec<f64>,
    /// Per node and joint: `m_i(s_k)`, `c_i(s_k)`, `g_i(s_k)`, `q_i'(s_k)`, `q_i''(s_k)`
    /// (`k * n + i`; empty: the intervals' constraints at their midpoints only). With them every
    /// interval's torque and acceleration constraints also hold at its two end nodes under its
    /// constant `a_k` — the executed profile, not just the midpoint sample.
    pub m_node: Vec<f64>,
    /// See `m_node`.
    pub c_node: Vec<f64>,
    /// See `m_node`.
    pub g_node: Vec<f64>,
    /// See `m_node`.
    pub dq_node: Vec<f64>,
    /// See `m_node`.
    pub ddq_node: Vec<f64>,
    /// Per node: the speed bound `b_max,k` (∞ when none).
    pub b_max: Vec<f64>,
    /// Nominal symmetric torque limits (the energy term's normalisation).
    pub tau_max: Vec<f64>,
    /// Per interval and joint: the lower torque bound at the midpoint (`−tau_max` unless
    /// changed by [`PathSamples::set_torque_bounds`]).
    pub tau_lo: Vec<f64>,
    /// Per interval and joint: the upper torque bound at the midpoint.
    pub tau_hi: Vec<f64>,
    /// Symmetric joint acceleration limits (∞: none).
    pub qdd_max: Vec<f64>,
}

/// Tolerance of the joint position limits \[rad or m\] (rounding of a path that starts or ends
/// exactly at a limit).
const POSITION_TOLERANCE: f64 = 1e-9;

/// `q` (the path at `s`) within the URDF's joint position limits, or the error naming the
/// joint, the limit and where.
fn within_position_limits(model: &RobotModel, s: f64, q: &[f64]) -> Result<(), PlanError> {
    for (i, (j, &qi)) in model.joints.iter().zip(q).enumerate() {
        let (a, b) = (j.limits.lower, j.limits.upper);
        if qi < a - POSITION_TOLERANCE || qi > b + POSITION_TOLERANCE {
            return Err(PlanError::Invalid(format!(
                "joint {} ({}) leaves its URDF position limits [{a:.4}, {b:.4}] at s = {s:.6}: q = {qi:.4}",
                i + 1,
                j.name
            )));
        }
    }
    Ok(())
}

/// The Coulomb friction torque of joint `i` moving with `q_i' = dq` along the path (none at rest).
pub(crate) fn coulomb_torque(model: &RobotModel, i: usize, dq: f64) -> f64 {
    model.joints[i].friction.coulomb * dq.signum() * f64::from(dq != 0.0)
}

/// The path dynamics at `pt` — `m = M q'`, `c = M q'' + C(q, q') q'`, `g` (gravity and Coulomb
/// friction), `q'`, `q''` — into entries `at..at + n` of `out`'s five slices in that order.
fn path_dynamics(
    model: &RobotModel,
    ws: &mut Workspace,
    pt: &JointPoint,
    zeros: &[f64],
    out: [&mut [f64]; 5],
    at: usize,
) {
    let (q, dq, ddq) = (pt.q.as_slice(), pt.dq.as_slice(), pt.ddq.as_slice());
    let [m, c, g, dq_out, ddq_out] = out;
    let n = model.n_dof();
    m[at..at + n].copy_from_slice(dynamics::velocity_product(model, ws, q, zeros, dq).as_slice());
    c[at..at + n].copy_from_slice(dynamics::velocity_product(model, ws, q, dq, ddq).as_slice());
    g[at..at + n].copy_from_slice(dynamics::gravity(model, ws, q).as_slice());
    for i in 0..n {
        g[at + i] += coulomb_torque(model, i, dq[i]);
    }
    dq_out[at..at + n].copy_from_slice(dq);
    ddq_out[at..at + n].copy_from_slice(ddq);
}

/// `grid + 1` uniform nodes over the path's range.
fn uniform_nodes(path: &dyn JointPath, grid: usize) -> Result<Vec<f64>, PlanError> {
    if grid < 1 {
        return Err(PlanError::Invalid("the grid needs at least one interval".into()));
    }
    let (s0, sf) = path.range();
    if !(sf - s0 > 1e-12) {
        return Err(PlanError::ZeroLength);
    }
    Ok((0..=grid).map(|k| s0 + (sf - s0) * k as f64 / grid as f64).collect())
}

/// Where a joint with Coulomb friction reverses along the path (`q_i'` changes sign between two
/// of `nodes`; the root by bisection): its friction torque jumps there by twice its Coulomb
/// torque, a breakpoint of the path dynamics as much as a corner is.
fn friction_reversals(model: &RobotModel, path: &dyn JointPath, nodes: &[f64]) -> Vec<f64> {
    let n = model.n_dof();
    let joints: Vec<usize> = (0..n).filter(|&i| model.joints[i].friction.coulomb != 0.0).collect();
    let mut out = Vec::new();
    if joints.is_empty() || nodes.len() < 2 {
        return out;
    }
    let mut pt = JointPoint::zeros(n);
    let mut dq = |s: f64, i: usize| {
        path.eval(s, &mut pt);
        pt.dq[i]
    };
    for w in nodes.windows(2) {
        for &i in &joints {
            let (mut a, mut b) = (w[0], w[1]);
            let (fa, fb) = (dq(a, i), dq(b, i));
            if !(fa * fb < 0.0) {
                continue;
            }
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if dq(m, i) * fa > 0.0 {
                    a = m;
                } else {
                    b = m;
                }
            }
            out.push(0.5 * (a + b));
        }
    }
    out
}

impl PathSamples {
    /// Samples `path` for `model` on `grid` intervals.
    ///
    /// # Errors
    /// [`PlanError::ZeroLength`] for an empty range; [`PlanError::Degenerate`] where
    /// `q'(s) = 0` (the path does not move the joints, so the path speed is unbounded).
    pub fn new(model: &RobotModel, path: &dyn JointPath, limits: &Limits, grid: usize) -> Result<Self, PlanError> {
        Self::on_nodes(model, path, limits, uniform_nodes(path, grid)?)
    }

    /// As [`PathSamples::new`] on `grid` uniform intervals plus a sliver on each side of every
    /// breakpoint of the path (where `q''` jumps) and of every reversal of a joint with Coulomb
    /// friction: the dynamics just before and just after each jump get an interval of their own,
    /// so what changes at a corner is not averaged away.
    ///
    /// # Errors
    /// As [`PathSamples::new`].
    pub fn with_breakpoints(
        model: &RobotModel,
        path: &dyn JointPath,
        limits: &Limits,
        grid: usize,
    ) -> Result<Self, PlanError> {
        Self::with_breakpoints_on(model, path, limits, uniform_nodes(path, grid)?)
    }

    /// [`PathSamples::with_breakpoints`] on the increasing nodes `s` (from the path's start to
    /// its end) instead of a uniform grid.
    ///
    /// # Errors
    /// As [`PathSamples::on_nodes`].
    pub fn with_breakpoints_on(
        model: &RobotModel,
        path: &dyn JointPath,
        limits: &Limits,
        mut s: Vec<f64>,
    ) -> Result<Self, PlanError> {
        let (s0, sf) = path.range();
        if !(sf - s0 > 1e-12) {
            return Err(PlanError::ZeroLength);
        }
        let eps = 1e-6 * (sf - s0);
        let mut breaks = path.breakpoints();
        breaks.extend(friction_reversals(model, path, &s));
        for b in breaks {
            if b > s0 + 2.0 * eps && b < sf - 2.0 * eps {
                s.retain(|x| (x - b).abs() > 2.0 * eps);
                s.extend([b - eps, b, b + eps]);
            }
        }
        s.sort_by(f64::total_cmp);
        s.dedup_by(|a, b| (*a - *b).abs() <= 0.5 * eps);
        // A node within 0.5 ε of the end stands for the end (the dedup keeps the earlier).
        if let Some(last) = s.last_mut() {
            if (sf - *last).abs() <= 0.5 * eps {
                *last = sf;
            }
        }
        Self::on_nodes(model, path, limits, s)
    }

    /// Samples `path` on the increasing nodes `s` (from the path's start to its end).
    ///
    /// # Errors
    /// As [`PathSamples::new`]; non-increasing nodes or nodes beyond the path are invalid.
    pub fn on_nodes(model: &RobotModel, path: &dyn JointPath, limits: &Limits, s: Vec<f64>) -> Result<Self, PlanError> {
        let n = model.n_dof();
        if path.n_dof() != n {
            return Err(PlanError::Invalid(format!("the path has {} joints, the model {n}", path.n_dof())));
        }
        if limits.torque.len() != n || limits.joint_velocity.len() != n || limits.joint_acceleration.len() != n {
            return Err(PlanError::Invalid("limits need one entry per joint".into()));
        }
        if s.len() < 2 || s.windows(2).any(|w| !(w[1] > w[0])) {
            return Err(PlanError::Invalid("the grid nodes must increase".into()));
        }
        let grid = s.len() - 1;
        let mut ws = Workspace::new(model);
        let mut pt = JointPoint::zeros(n);
        let zeros = vec![0.0; n];
        let mut me = Self {
            s,
            n_dof: n,
            m: vec![0.0; grid * n],
            c: vec![0.0; grid * n],
            g: vec![0.0; grid * n],
            dq_mid: vec![0.0; grid * n],
            ddq_mid: vec![0.0; grid * n],
            m_node: vec![0.0; (grid + 1) * n],
            c_node: vec![0.0; (grid + 1) * n],
            g_node: vec![0.0; (grid + 1) * n],
            dq_node: vec![0.0; (grid + 1) * n],
            ddq_node: vec![0.0; (grid + 1) * n],
            b_max: vec![f64::INFINITY; grid + 1],
            tau_max: limits.torque.clone(),
            tau_lo: (0..grid * n).map(|j| -limits.torque[j % n]).collect(),
            tau_hi: (0..grid * n).map(|j| limits.torque[j % n]).collect(),
            qdd_max: limits.joint_acceleration.clone(),
        };
        let scale = path_scale(path, &mut pt);
        for k in 0..grid {
            let sm = 0.5 * (me.s[k] + me.s[k + 1]);
            path.eval(sm, &mut pt);
            within_position_limits(model, sm, pt.q.as_slice())?;
            if pt.dq.amax() <= 1e-9 * scale {
                return Err(PlanError::Degenerate { s: sm });
            }
            let out = [&mut me.m[..], &mut me.c[..], &mut me.g[..], &mut me.dq_mid[..], &mut me.ddq_mid[..]];
            path_dynamics(model, &mut ws, &pt, &zeros, out, k * n);
        }
        for k in 0..=grid {
            path.eval(me.s[k], &mut pt);
            within_position_limits(model, me.s[k], pt.q.as_slice())?;
            let out =
                [&mut me.m_node[..], &mut me.c_node[..], &mut me.g_node[..], &mut me.dq_node[..], &mut me.ddq_node[..]];
            path_dynamics(model, &mut ws, &pt, &zeros, out, k * n);
            let mut bmax = f64::INFINITY;
            for i in 0..n {
                let v = limits.joint_velocity[i];
                if v.is_finite() && pt.dq[i].abs() > 0.0 {
                    bmax = bmax.min((v / pt.dq[i]).powi(2));
                }
            }
            if limits.tool_speed.is_finite() {
                let jac = dynamics::jacobian(model, &mut ws, pt.q.as_slice());
                let mut v = [0.0; 3];
                for r in 0..3 {
                    v[r] = (0..n).map(|c| jac[(r, c)] * pt.dq[c]).sum();
                }
                let speed2 = v.iter().map(|x| x * x).sum::<f64>();
                if speed2 > 0.0 {
                    bmax = bmax.min(limits.tool_speed.powi(2) / speed2);
                }
            }
            me.b_max[k] = bmax;
        }
        Ok(me)
    }

    /// Replaces the torque bounds by path-dependent ones: `bounds(s, i) = (lo, hi)` at
    /// every interval midpoint (e.g. limits reduced by a compensation-torque envelope).
    ///
    /// # Errors
    /// A bound that is not finite or has `lo > hi`, named by position and joint.
    pub fn set_torque_bounds(&mut self, bounds: impl Fn(f64, usize) -> (f64, f64)) -> Result<(), PlanError> {
        let n = self.n_dof;
        for k in 0..self.intervals() {
            let sm = 0.5 * (self.s[k] + self.s[k + 1]);
            for i in 0..n {
                let (lo, hi) = bounds(sm, i);
                if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                    return Err(PlanError::Invalid(format!(
                        "torque bounds of joint {} at s = {sm:.6} are invalid: [{lo}, {hi}]",
                        i + 1
                    )));
                }
                self.tau_lo[k * n + i] = lo;
                self.tau_hi[k * n + i] = hi;
            }
        }
        Ok(())
    }

    /// Number of intervals N.
    pub fn intervals(&self) -> usize {
        self.s.len() - 1
    }

    /// Width of interval `k`.
    pub fn ds(&self, k: usize) -> f64 {
        self.s[k + 1] - self.s[k]
    }

    /// Whether the end nodes' samples are there (see `m_node`).
    pub fn has_nodes(&self) -> bool {
        self.m_node.len() == self.s.len() * self.n_dof
    }

    /// The linear rows of interval `k` in `(a_k, b_k)` (torque, then joint acceleration), written
    /// into `out`: at the interval's two end nodes under its constant `a_k` when the node samples
    /// are there (what the executed profile meets: between them the torque is smooth, within
    /// ~1e-5 of the limit at N = 1000), else at its midpoint.
    pub fn rows(&self, k: usize, out: &mut Vec<Row>) {
        out.clear();
        let n = self.n_dof;
        let d = self.ds(k);
        // At a point where b = b_k + w a (w = Δ, 0, 2Δ: the midpoint, the start node, the end
        // node): τ = (m + c w) a + c b_k + g, q̈ = (q' + q'' w) a + q'' b_k.
        let nodes = self.has_nodes();
        let points = [(0usize, d, false), (k, 0.0, true), (k + 1, 2.0 * d, true)];
        for &(at, w, node) in points.iter().filter(|p| p.2 == nodes) {
            for i in 0..n {
                let j = k * n + i;
                let (m, c, g) = if node {
                    let jn = at * n + i;
                    (self.m_node[jn], self.c_node[jn], self.g_node[jn])
                } else {
                    (self.m[j], self.c[j], self.g[j])
                };
                out.push(Row { l: m + c * w, k: c, h: self.tau_hi[j] - g });
                out.push(Row { l: -(m + c * w), k: -c, h: g - self.tau_lo[j] });
            }
        }
        for &(at, w, node) in points.iter().filter(|p| p.2 == nodes) {
            for i in 0..n {
                let a = self.qdd_max[i];
                if a.is_finite() {
                    let (dq, ddq) = if node {
                        let jn = at * n + i;
                        (self.dq_node[jn], self.ddq_node[jn])
                    } else {
                        let j = k * n + i;
                        (self.dq_mid[j], self.ddq_mid[j])
                    };
                    out.push(Row { l: dq + ddq * w, k: ddq, h: a });
                    out.push(Row { l: -(dq + ddq * w), k: -ddq, h: a });
                }
            }
        }
    }

    /// The largest torque excess over the constrained points of interval `k` at `(a_k, b_k,
    /// b_{k+1})`, relative to the nominal limits (the end nodes with node samples, else the
    /// midpoint).
    pub fn relative_excess(&self, k: usize, a: f64, b0: f64, b1: f64) -> f64 {
        let n = self.n_dof;
        let mut worst = f64::NEG_INFINITY;
        for i in 0..n {
            let j = k * n + i;
            let taus = if self.has_nodes() {
                let (j0, j1) = (k * n + i, (k + 1) * n + i);
                [
                    self.m_node[j0] * a + self.c_node[j0] * b0 + self.g_node[j0],
                    self.m_node[j1] * a + self.c_node[j1] * b1 + self.g_node[j1],
                ]
            } else {
                let t = self.m[j] * a + self.c[j] * 0.5 * (b0 + b1) + self.g[j];
                [t, t]
            };
            for t in taus {
                let e = (t - self.tau_hi[j]).max(self.tau_lo[j] - t) / self.tau_max[i];
                worst = worst.max(e);
            }
        }
        worst
    }

    /// Torques of interval `k` at `(a_k, b_k, b_{k+1})`, into `out`.
    pub fn torque(&self, k: usize, a: f64, b0: f64, b1: f64, out: &mut [f64]) {
        let n = self.n_dof;
        for i in 0..n {
            let j = k * n + i;
            out[i] = self.m[j] * a + self.c[j] * 0.5 * (b0 + b1) + self.g[j];
        }
    }
}

fn path_scale(path: &dyn JointPath, pt: &mut JointPoint) -> f64 {
    let (s0, sf) = path.range();
    let mut m: f64 = 0.0;
    for k in 0..=16 {
        path.eval(s0 + (sf - s0) * k as f64 / 16.0, pt);
        m = m.max(pt.dq.amax());
    }
    m.max(1e-300)
}
