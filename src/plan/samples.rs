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

/// The profile class of a plan: how σ̈ runs over each grid interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// Constant σ̈ per interval (`b` linear in `s`), every limit held at both of its ends:
    /// toppra's scheme; the duration converges at first order in the grid.
    #[default]
    Constant,
    /// σ̈ linear over each interval (`b` a quadratic Bézier), every torque, acceleration and
    /// speed limit certified along the whole interval by Bernstein bounds
    /// ([`PathSamples::bernstein_rows`]); the duration converges at second order.
    Linear,
}

impl std::str::FromStr for Profile {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "constant" => Ok(Profile::Constant),
            "linear" => Ok(Profile::Linear),
            other => Err(format!("unknown profile \"{other}\" (constant, linear)")),
        }
    }
}

impl std::fmt::Display for Profile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Profile::Constant => "constant",
            Profile::Linear => "linear",
        })
    }
}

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
    /// Joint speed limits (∞: none).
    pub qd_max: Vec<f64>,
    /// Per node: `|J q'|² / v_tool²` (empty without a tool speed limit): `b ≤ 1 / tool_w`.
    pub tool_w_node: Vec<f64>,
    /// Per interval: the same at the midpoint.
    pub tool_w_mid: Vec<f64>,
    /// The nodes at a breakpoint of the path or a friction reversal (increasing), with the
    /// dynamics just before and just after (the linear profile's interpolation runs on each
    /// interval's own side of such a jump). Sampled by [`PathSamples::with_kinks`]; empty
    /// otherwise.
    pub kinks: Vec<Kink>,
}

/// The path dynamics on both sides of a node where they jump ([`PathSamples::kinks`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Kink {
    /// The node.
    pub node: usize,
    /// `[m, c, g, q', q'']` per joint just before the node (the interval that ends there).
    pub before: [Vec<f64>; 5],
    /// The same just after (the interval that starts there).
    pub after: [Vec<f64>; 5],
    /// `|J q'|² / v_tool²` just before and just after (0 without a tool speed limit).
    pub tool: [f64; 2],
}

/// How far before and after a kink its one-sided dynamics are sampled, relative to the path
/// length (a ten-thousandth of the breakpoint slivers' width).
const KINK_SIDE: f64 = 1e-10;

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
        s: Vec<f64>,
    ) -> Result<Self, PlanError> {
        Self::with_jumps_on(model, path, limits, s, true)
    }

    /// The samples of the linear profile class on `grid` uniform intervals: a node at every
    /// breakpoint of the path and every reversal of a joint with Coulomb friction — a [`Kink`],
    /// where each side's interval reads its own side's dynamics — and no slivers around them
    /// (a linear σ̈ needs none, and their width would cost the rows their conditioning).
    ///
    /// # Errors
    /// As [`PathSamples::new`].
    pub fn with_kinks(
        model: &RobotModel,
        path: &dyn JointPath,
        limits: &Limits,
        grid: usize,
    ) -> Result<Self, PlanError> {
        Self::with_kinks_on(model, path, limits, uniform_nodes(path, grid)?)
    }

    /// [`PathSamples::with_kinks`] on the increasing nodes `s` instead of a uniform grid.
    ///
    /// # Errors
    /// As [`PathSamples::on_nodes`].
    pub fn with_kinks_on(
        model: &RobotModel,
        path: &dyn JointPath,
        limits: &Limits,
        s: Vec<f64>,
    ) -> Result<Self, PlanError> {
        Self::with_jumps_on(model, path, limits, s, false)
    }

    /// A node at every jump of the path dynamics (breakpoints, friction reversals): with a sliver
    /// on each side (`slivers`), or displacing its neighbouring nodes closer to it than a quarter
    /// of the local spacing, with the one-sided dynamics at each such node ([`Kink`]).
    fn with_jumps_on(
        model: &RobotModel,
        path: &dyn JointPath,
        limits: &Limits,
        mut s: Vec<f64>,
        slivers: bool,
    ) -> Result<Self, PlanError> {
        let (s0, sf) = path.range();
        if !(sf - s0 > 1e-12) {
            return Err(PlanError::ZeroLength);
        }
        if s.len() < 2 {
            return Err(PlanError::Invalid("the grid nodes must increase".into()));
        }
        let eps = 1e-6 * (sf - s0);
        // The ends are the path's own (a uniform grid's last node can miss `sf` by rounding).
        let last = s.len() - 1;
        (s[0], s[last]) = (s0, sf);
        let mut breaks = path.breakpoints();
        breaks.extend(friction_reversals(model, path, &s));
        breaks.retain(|&b| b > s0 + 2.0 * eps && b < sf - 2.0 * eps);
        if slivers {
            // The grid's nodes within 2ε of a jump give way to its sliver nodes.
            s.retain(|x| breaks.iter().all(|b| (x - b).abs() > 2.0 * eps));
        } else {
            // A jump displaces the grid's node next to it on either side when that node is
            // closer than a quarter of the local spacing (never an end of the path).
            let mut keep = vec![true; s.len()];
            for &b in &breaks {
                let i = s.partition_point(|&x| x < b);
                if i == 0 || i > last {
                    continue;
                }
                let h = s[i] - s[i - 1];
                if i - 1 > 0 && b - s[i - 1] < 0.25 * h {
                    keep[i - 1] = false;
                }
                if i < last && s[i] - b < 0.25 * h {
                    keep[i] = false;
                }
            }
            let mut at = 0;
            s.retain(|_| {
                at += 1;
                keep[at - 1]
            });
        }
        for &b in &breaks {
            if slivers {
                s.extend([b - eps, b, b + eps]);
            } else {
                s.push(b);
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
        let mut me = Self::on_nodes(model, path, limits, s)?;
        if !slivers {
            // Only the linear class reads a node's two sides (the slivers give the constant one
            // an interval on each).
            me.sample_kinks(model, path, limits, &breaks);
        }
        Ok(me)
    }

    /// The one-sided dynamics at every interior node that is one of `breaks` ([`Kink`]).
    fn sample_kinks(&mut self, model: &RobotModel, path: &dyn JointPath, limits: &Limits, breaks: &[f64]) {
        let n = self.n_dof;
        let nn = self.intervals();
        let side = KINK_SIDE * (self.s[nn] - self.s[0]);
        let mut ws = Workspace::new(model);
        let mut pt = JointPoint::zeros(n);
        let zeros = vec![0.0; n];
        let mut nodes: Vec<usize> = breaks
            .iter()
            .filter_map(|b| self.s.binary_search_by(|x| x.total_cmp(b)).ok())
            .filter(|&j| j > 0 && j < nn)
            .collect();
        nodes.sort_unstable();
        nodes.dedup();
        for node in nodes {
            let mut sides =
                [[vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]], Default::default()];
            sides[1] = sides[0].clone();
            let mut tool = [0.0; 2];
            let points = [self.s[node] - side, self.s[node] + side];
            for ((at, out), w) in points.into_iter().zip(sides.iter_mut()).zip(tool.iter_mut()) {
                path.eval(at, &mut pt);
                let [m, c, g, dq, ddq] = out;
                path_dynamics(model, &mut ws, &pt, &zeros, [m, c, g, dq, ddq], 0);
                if limits.tool_speed.is_finite() {
                    *w = tool_speed2(model, &mut ws, &pt) / limits.tool_speed.powi(2);
                }
            }
            let [before, after] = sides;
            self.kinks.push(Kink { node, before, after, tool });
        }
    }

    /// `[m, c, g, q', q'']` of joint `i` at node `j` as interval `k` (ending or starting there)
    /// sees it: one-sided at a kink.
    fn node_sample(&self, k: usize, j: usize, i: usize) -> [f64; 5] {
        if let Ok(at) = self.kinks.binary_search_by_key(&j, |kink| kink.node) {
            let side = if j == k { &self.kinks[at].after } else { &self.kinks[at].before };
            return side.each_ref().map(|v| v[i]);
        }
        let jn = j * self.n_dof + i;
        [self.m_node[jn], self.c_node[jn], self.g_node[jn], self.dq_node[jn], self.ddq_node[jn]]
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
            qd_max: limits.joint_velocity.clone(),
            tool_w_node: Vec::new(),
            tool_w_mid: Vec::new(),
            kinks: Vec::new(),
        };
        let tool = limits.tool_speed.is_finite();
        if tool {
            me.tool_w_node = vec![0.0; grid + 1];
            me.tool_w_mid = vec![0.0; grid];
        }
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
            if tool {
                me.tool_w_mid[k] = tool_speed2(model, &mut ws, &pt) / limits.tool_speed.powi(2);
            }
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
            if tool {
                let speed2 = tool_speed2(model, &mut ws, &pt);
                me.tool_w_node[k] = speed2 / limits.tool_speed.powi(2);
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

    /// The largest torque excess of interval `k` under the linear class at `(b_k, m_k, b_{k+1})`,
    /// relative to the nominal limits, at its two nodes and its midpoint (where the samples are).
    pub fn relative_excess_linear(&self, k: usize, b0: f64, m: f64, b1: f64) -> f64 {
        let n = self.n_dof;
        let d = self.ds(k);
        let (u, v) = ((m - b0) / d, (b1 - m) / d);
        let mut worst = f64::NEG_INFINITY;
        for i in 0..n {
            let j = k * n + i;
            let ([m0, c0, g0, ..], [m1, c1, g1, ..]) = (self.node_sample(k, k, i), self.node_sample(k, k + 1, i));
            let taus = [
                m0 * u + c0 * b0 + g0,
                self.m[j] * 0.5 * (u + v) + self.c[j] * 0.25 * (b0 + 2.0 * m + b1) + self.g[j],
                m1 * v + c1 * b1 + g1,
            ];
            for t in taus {
                worst = worst.max((t - self.tau_hi[j]).max(self.tau_lo[j] - t) / self.tau_max[i]);
            }
        }
        worst
    }

    /// Torques of interval `k` at its midpoint for the σ̈ `a` and `b` there, into `out`.
    pub fn torque_mid(&self, k: usize, a: f64, b: f64, out: &mut [f64]) {
        let n = self.n_dof;
        for i in 0..n {
            let j = k * n + i;
            out[i] = self.m[j] * a + self.c[j] * b + self.g[j];
        }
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

/// `|J(q) q'|²` at `pt`: the tool speed² per unit `b`.
fn tool_speed2(model: &RobotModel, ws: &mut Workspace, pt: &JointPoint) -> f64 {
    let n = model.n_dof();
    let jac = dynamics::jacobian(model, ws, pt.q.as_slice());
    (0..3).map(|r| (0..n).map(|c| jac[(r, c)] * pt.dq[c]).sum::<f64>().powi(2)).sum()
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

/// One linear constraint of the linear profile class over interval `k`:
/// `x b_k + m m_k + y b_{k+1} ≤ h` (`m_k` the interval's Bézier control point of `b`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row3 {
    /// Coefficient of `b_k`.
    pub x: f64,
    /// Coefficient of `m_k`.
    pub m: f64,
    /// Coefficient of `b_{k+1}`.
    pub y: f64,
    /// Right-hand side.
    pub h: f64,
}

/// A linear form `c₀ b_k + c₁ m_k + c₂ b_{k+1} + c₃`.
type Form = [f64; 4];

const BINOM: [[f64; 7]; 7] = [
    [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0],
    [1.0, 3.0, 3.0, 1.0, 0.0, 0.0, 0.0],
    [1.0, 4.0, 6.0, 4.0, 1.0, 0.0, 0.0],
    [1.0, 5.0, 10.0, 10.0, 5.0, 1.0, 0.0],
    [1.0, 6.0, 15.0, 20.0, 15.0, 6.0, 1.0],
];

/// The Bernstein coefficients of the product of a polynomial with constant Bernstein
/// coefficients `p` and one with linear-form coefficients `q`.
fn bernstein_mul(p: &[f64], q: &[Form]) -> Vec<Form> {
    let (dp, dq) = (p.len() - 1, q.len() - 1);
    let mut out = vec![[0.0; 4]; dp + dq + 1];
    for (i, &pi) in p.iter().enumerate() {
        for (j, qj) in q.iter().enumerate() {
            let w = BINOM[dp][i] * BINOM[dq][j] / BINOM[dp + dq][i + j] * pi;
            for c in 0..4 {
                out[i + j][c] += w * qj[c];
            }
        }
    }
    out
}

/// The Bernstein coefficients of the square of a polynomial with Bernstein coefficients `p`.
fn bernstein_square(p: &[f64]) -> Vec<f64> {
    let d = p.len() - 1;
    let mut out = vec![0.0; 2 * d + 1];
    for (i, &pi) in p.iter().enumerate() {
        for (j, &pj) in p.iter().enumerate() {
            out[i + j] += BINOM[d][i] * BINOM[d][j] / BINOM[2 * d][i + j] * pi * pj;
        }
    }
    out
}

/// Raises a Bernstein polynomial's degree by one (same polynomial).
fn bernstein_elevate(p: &[Form]) -> Vec<Form> {
    let d = p.len() - 1;
    let e = (d + 1) as f64;
    (0..=d + 1)
        .map(|i| {
            let mut f = [0.0; 4];
            for c in 0..4 {
                let lo = if i > 0 { p[i - 1][c] * i as f64 / e } else { 0.0 };
                let hi = if i <= d { p[i][c] * (1.0 - i as f64 / e) } else { 0.0 };
                f[c] = lo + hi;
            }
            f
        })
        .collect()
}

impl PathSamples {
    /// The rows of interval `k` for the linear profile class, into `out`: σ̈ linear in `s` over
    /// the interval, `b` its quadratic Bézier `(b_k, m_k, b_{k+1})`, the path coefficients
    /// `m, c, g, q', q''` interpolated quadratically through the interval's two nodes and its
    /// midpoint. Each torque and joint acceleration is then a polynomial of degree 4 in the
    /// interval's parameter, and its Bernstein coefficients bound it (the convex-hull property):
    /// every coefficient within the limits holds the limit everywhere on the interval. With
    /// `m_k ≥ 0`, `b ≥ 0` on the whole interval.
    pub fn bernstein_rows(&self, k: usize, out: &mut Vec<Row3>) {
        out.clear();
        let n = self.n_dof;
        let d = self.ds(k);
        let a: [Form; 2] = [[-1.0 / d, 1.0 / d, 0.0, 0.0], [0.0, -1.0 / d, 1.0 / d, 0.0]];
        let b: [Form; 3] = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]];
        let quad = |f0: f64, fh: f64, f1: f64| [f0, 2.0 * fh - 0.5 * (f0 + f1), f1];
        let mut push = |coef: Vec<Form>, lo: f64, hi: f64| {
            for f in coef {
                out.push(Row3 { x: f[0], m: f[1], y: f[2], h: hi - f[3] });
                out.push(Row3 { x: -f[0], m: -f[1], y: -f[2], h: f[3] - lo });
            }
        };
        for i in 0..n {
            let jm = k * n + i;
            let ([m0, c0, g0, ..], [m1, c1, g1, ..]) = (self.node_sample(k, k, i), self.node_sample(k, k + 1, i));
            let mq = quad(m0, self.m[jm], m1);
            let cq = quad(c0, self.c[jm], c1);
            let gq = quad(g0, self.g[jm], g1);
            let ma = bernstein_elevate(&bernstein_mul(&mq, &a));
            let cb = bernstein_mul(&cq, &b);
            let g: Vec<Form> = gq.iter().map(|&x| [0.0, 0.0, 0.0, x]).collect();
            let g = bernstein_elevate(&bernstein_elevate(&g));
            let tau: Vec<Form> = (0..5).map(|l| std::array::from_fn(|c| ma[l][c] + cb[l][c] + g[l][c])).collect();
            push(tau, self.tau_lo[jm], self.tau_hi[jm]);
        }
        for i in 0..n {
            let lim = self.qdd_max[i];
            if lim.is_finite() {
                let jm = k * n + i;
                let ([.., dq0, ddq0], [.., dq1, ddq1]) = (self.node_sample(k, k, i), self.node_sample(k, k + 1, i));
                let dq = quad(dq0, self.dq_mid[jm], dq1);
                let ddq = quad(ddq0, self.ddq_mid[jm], ddq1);
                let qa = bernstein_elevate(&bernstein_mul(&dq, &a));
                let qb = bernstein_mul(&ddq, &b);
                let acc: Vec<Form> = (0..5).map(|l| std::array::from_fn(|c| qa[l][c] + qb[l][c])).collect();
                push(acc, -lim, lim);
            }
        }
        // Speeds: `q'_i² b ≤ v_i²` and `|J q'|² b ≤ v_tool²` (upper rows only: both sides are ≥ 0).
        let mut upper = |coef: Vec<Form>| {
            for f in coef {
                out.push(Row3 { x: f[0], m: f[1], y: f[2], h: 1.0 - f[3] });
            }
        };
        for i in 0..n {
            let v = self.qd_max[i];
            if v.is_finite() {
                let jm = k * n + i;
                let (dq0, dq1) = (self.node_sample(k, k, i)[3], self.node_sample(k, k + 1, i)[3]);
                let dq = quad(dq0 / v, self.dq_mid[jm] / v, dq1 / v);
                upper(bernstein_mul(&bernstein_square(&dq), &b));
            }
        }
        if !self.tool_w_mid.is_empty() {
            let side = |j: usize, at: usize| match self.kinks.binary_search_by_key(&j, |kink| kink.node) {
                Ok(i) => self.kinks[i].tool[at],
                Err(_) => self.tool_w_node[j],
            };
            let w = quad(side(k, 1), self.tool_w_mid[k], side(k + 1, 0));
            upper(bernstein_mul(&w, &b));
        }
        // b ≥ 0 on the interval (its control point).
        out.push(Row3 { x: 0.0, m: -1.0, y: 0.0, h: 0.0 });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::{EndCondition, JointSpline};

    /// Lagrange: the quadratic through `(0, f0)`, `(½, fh)`, `(1, f1)` at `t`.
    fn lagrange(f0: f64, fh: f64, f1: f64, t: f64) -> f64 {
        f0 * 2.0 * (t - 0.5) * (t - 1.0) - fh * 4.0 * t * (t - 1.0) + f1 * 2.0 * t * (t - 0.5)
    }

    /// The Bernstein basis polynomial `B_{l,d}(t)`.
    fn basis(l: usize, d: usize, t: f64) -> f64 {
        BINOM[d][l] * t.powi(l as i32) * (1.0 - t).powi((d - l) as i32)
    }

    /// The rows' Bernstein coefficients are those of the interval's torque and joint acceleration:
    /// against a direct evaluation (Lagrange interpolation of the path coefficients, σ̈ linear,
    /// `b` the quadratic Bézier) on a two-link spline at random profiles, and every coefficient's
    /// bound (the convex hull) above the polynomial's maximum over the interval.
    #[test]
    fn bernstein_rows_are_the_torque_polynomials() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let model = RobotModel::from_urdf_file(root.join("models/two_link_vertical.urdf")).unwrap();
        let knots = [0.0, 0.3, 0.55, 1.0];
        let points = [vec![-0.4, 0.9], vec![0.3, 1.4], vec![0.1, 0.2], vec![0.8, -0.3]];
        let path = JointSpline::new(&knots, &points, EndCondition::NotAKnot).unwrap();
        let mut limits = Limits::torque_only(&model);
        limits.joint_velocity = vec![2.0, 2.5];
        limits.joint_acceleration = vec![20.0, 30.0];
        let sm = PathSamples::with_kinks(&model, &path, &limits, 40).unwrap();
        let mut rows = Vec::new();
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for k in [0, 7, 19, 39] {
            sm.bernstein_rows(k, &mut rows);
            let (b0, m, b1) = (2.0 * rnd(), 2.0 * rnd(), 2.0 * rnd());
            let d = sm.ds(k);
            let (u, v) = ((m - b0) / d, (b1 - m) / d);
            for i in 0..2 {
                // Rows come as (upper, lower) per coefficient: 5 torque coefficients per joint,
                // then 5 acceleration coefficients per joint.
                let coef = |r: &Row3, shift: f64| r.x * b0 + r.m * m + r.y * b1 + shift - r.h;
                let j = k * 2 + i;
                let torque: Vec<f64> = (0..5).map(|l| coef(&rows[i * 10 + 2 * l], sm.tau_hi[j])).collect();
                let accel: Vec<f64> =
                    (0..5).map(|l| coef(&rows[20 + i * 10 + 2 * l], 20.0 + 10.0 * i as f64)).collect();
                let mut peak = f64::NEG_INFINITY;
                for q in 0..=20 {
                    let t = q as f64 / 20.0;
                    let a = u * (1.0 - t) + v * t;
                    let bb = b0 * (1.0 - t).powi(2) + 2.0 * m * t * (1.0 - t) + b1 * t * t;
                    let at = |node: &[f64], mid: &[f64]| lagrange(node[k * 2 + i], mid[j], node[(k + 1) * 2 + i], t);
                    let tau = at(&sm.m_node, &sm.m) * a + at(&sm.c_node, &sm.c) * bb + at(&sm.g_node, &sm.g);
                    let qdd = at(&sm.dq_node, &sm.dq_mid) * a + at(&sm.ddq_node, &sm.ddq_mid) * bb;
                    let bern = |c: &[f64]| (0..5).map(|l| c[l] * basis(l, 4, t)).sum::<f64>();
                    assert!((bern(&torque) - tau).abs() <= 1e-9 * (1.0 + tau.abs()), "k {k} joint {i} t {t}: torque");
                    assert!((bern(&accel) - qdd).abs() <= 1e-9 * (1.0 + qdd.abs()), "k {k} joint {i} t {t}: q̈");
                    peak = peak.max(tau);
                }
                assert!(torque.iter().fold(f64::NEG_INFINITY, |x, &y| x.max(y)) >= peak - 1e-9, "convex hull");
            }
        }
    }

    /// The linear class's nodes: the path's own ends (a uniform grid's last node can miss the end
    /// by rounding, and a breakpoint near it must not displace it), one node at each breakpoint
    /// with its one-sided dynamics, and no interval narrower than a quarter of the spacing but
    /// between two jumps.
    #[test]
    fn kink_nodes_keep_the_path_ends() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let model = RobotModel::from_urdf_file(root.join("models/two_link_vertical.urdf")).unwrap();
        // 0.2503 lies 3e-4 past the grid node 0.25 (spacing 2e-3): that node gives way to it.
        let knots = [0.1, 0.2503, 0.2996, 0.3];
        let points = [vec![-0.4, 0.9], vec![0.3, 1.4], vec![0.1, 0.2], vec![0.2, 0.1]];
        let path = crate::path::JointLinear::new(&knots, &points).unwrap();
        let limits = Limits::torque_only(&model);
        let sm = PathSamples::with_kinks(&model, &path, &limits, 100).unwrap();
        assert_eq!((sm.s[0], *sm.s.last().unwrap()), (0.1, 0.3), "the path's ends");
        for b in [0.2503, 0.2996] {
            let j = sm.s.iter().position(|&x| x == b).expect("a node at the breakpoint");
            let kink = sm.kinks.iter().find(|k| k.node == j).expect("its one-sided dynamics");
            assert!(kink.before[3] != kink.after[3], "q' jumps at a corner of a linear path");
        }
        let spacing = 0.2 / 100.0;
        for w in sm.s.windows(2) {
            let near_jump = [0.2996, 0.3].contains(&w[1]) && w[0] == 0.2996;
            assert!(w[1] - w[0] >= 0.25 * spacing - 1e-15 || near_jump, "interval [{}, {}]", w[0], w[1]);
        }
    }

    /// The Bernstein product, square and degree elevation against direct evaluation.
    #[test]
    fn bernstein_algebra_is_exact() {
        let p = [0.3, -1.2, 2.0];
        let q: Vec<Form> = vec![[1.0, 0.5, -0.25, 0.1], [-0.7, 0.2, 0.3, 0.0]];
        let pq = bernstein_mul(&p, &q);
        let sq = bernstein_square(&p);
        let up = bernstein_elevate(&pq);
        for s in 0..=10 {
            let t = s as f64 / 10.0;
            let ev = |c: &[f64]| (0..c.len()).map(|l| c[l] * basis(l, c.len() - 1, t)).sum::<f64>();
            for c in 0..4 {
                let qc: Vec<f64> = q.iter().map(|f| f[c]).collect();
                let pqc: Vec<f64> = pq.iter().map(|f| f[c]).collect();
                let upc: Vec<f64> = up.iter().map(|f| f[c]).collect();
                assert!((ev(&pqc) - ev(&p) * ev(&qc)).abs() < 1e-12);
                assert!((ev(&upc) - ev(&pqc)).abs() < 1e-12);
            }
            assert!((ev(&sq) - ev(&p).powi(2)).abs() < 1e-12);
        }
    }
}
