//! A joint path tabulated once and evaluated without allocation: quintic Hermite
//! interpolation of `q(s)` from `q`, `q'`, `q''` at the nodes (so `q''` is continuous inside
//! each segment and exact at the nodes), with the path's breakpoints as nodes (curvature
//! jumps stay jumps). For control loops over paths whose own evaluation solves inverse
//! kinematics.

use super::{JointPath, JointPoint};

/// `q`, `q'`, `q''` at both ends of one segment.
#[derive(Debug, Clone)]
struct Ends {
    a: JointPoint,
    b: JointPoint,
}

/// A tabulated joint path.
#[derive(Debug, Clone)]
pub struct TabulatedPath {
    nodes: Vec<f64>,
    segments: Vec<Ends>,
    n: usize,
    breaks: Vec<f64>,
}

impl TabulatedPath {
    /// Tabulates `path` on `segments` uniform segments plus its breakpoints (at a breakpoint
    /// the segment to its left ends with the left-hand limit).
    ///
    /// # Panics
    /// If `segments` is zero or the path has no length.
    pub fn new(path: &dyn JointPath, segments: usize) -> Self {
        assert!(segments > 0, "at least one segment");
        let (s0, sf) = path.range();
        assert!(sf > s0, "the path has no length: [{s0}, {sf}]");
        // The left-hand limit at a breakpoint is taken `tiny` before it; no two nodes are closer
        // than twice that (a sliver would end before it starts).
        let tiny = 1e-9 * (sf - s0);
        let breaks = path.breakpoints();
        let inner: Vec<f64> = breaks.iter().copied().filter(|b| *b > s0 + 2.0 * tiny && *b < sf - 2.0 * tiny).collect();
        // Uniform nodes, except those a breakpoint replaces, then the breakpoints themselves.
        let mut nodes: Vec<f64> = (0..=segments)
            .map(|k| s0 + (sf - s0) * k as f64 / segments as f64)
            .filter(|x| !inner.iter().any(|b| (b - x).abs() <= 2.0 * tiny))
            .collect();
        nodes.extend(&inner);
        nodes.sort_by(f64::total_cmp);
        nodes.dedup_by(|a, b| (*a - *b).abs() <= 2.0 * tiny);
        let n = path.n_dof();
        let eval = |s: f64| {
            let mut p = JointPoint::zeros(n);
            path.eval(s, &mut p);
            p
        };
        let segments = nodes
            .windows(2)
            .map(|w| {
                let is_break = breaks.iter().any(|b| (b - w[1]).abs() <= 2.0 * tiny);
                Ends { a: eval(w[0]), b: eval(if is_break { w[1] - tiny } else { w[1] }) }
            })
            .collect();
        Self { nodes, segments, n, breaks }
    }
}

impl JointPath for TabulatedPath {
    fn n_dof(&self) -> usize {
        self.n
    }

    fn range(&self) -> (f64, f64) {
        (self.nodes[0], *self.nodes.last().unwrap_or(&self.nodes[0]))
    }

    fn eval(&self, s: f64, out: &mut JointPoint) {
        let last = self.segments.len() - 1;
        let k = self.nodes.partition_point(|x| *x <= s).saturating_sub(1).min(last);
        let (a, b) = (self.nodes[k], self.nodes[k + 1]);
        let h = b - a;
        let t = ((s - a) / h).clamp(0.0, 1.0);
        let (t2, t3) = (t * t, t * t * t);
        let (t4, t5) = (t3 * t, t3 * t2);
        let p = [
            1.0 - 10.0 * t3 + 15.0 * t4 - 6.0 * t5,
            t - 6.0 * t3 + 8.0 * t4 - 3.0 * t5,
            0.5 * t2 - 1.5 * t3 + 1.5 * t4 - 0.5 * t5,
            10.0 * t3 - 15.0 * t4 + 6.0 * t5,
            -4.0 * t3 + 7.0 * t4 - 3.0 * t5,
            0.5 * t3 - t4 + 0.5 * t5,
        ];
        let d = [
            -30.0 * t2 + 60.0 * t3 - 30.0 * t4,
            1.0 - 18.0 * t2 + 32.0 * t3 - 15.0 * t4,
            t - 4.5 * t2 + 6.0 * t3 - 2.5 * t4,
            30.0 * t2 - 60.0 * t3 + 30.0 * t4,
            -12.0 * t2 + 28.0 * t3 - 15.0 * t4,
            1.5 * t2 - 4.0 * t3 + 2.5 * t4,
        ];
        let dd = [
            -60.0 * t + 180.0 * t2 - 120.0 * t3,
            -36.0 * t + 96.0 * t2 - 60.0 * t3,
            1.0 - 9.0 * t + 18.0 * t2 - 10.0 * t3,
            60.0 * t - 180.0 * t2 + 120.0 * t3,
            -24.0 * t + 84.0 * t2 - 60.0 * t3,
            3.0 * t - 12.0 * t2 + 10.0 * t3,
        ];
        let e = &self.segments[k];
        for i in 0..self.n {
            let c = [e.a.q[i], h * e.a.dq[i], h * h * e.a.ddq[i], e.b.q[i], h * e.b.dq[i], h * h * e.b.ddq[i]];
            let dot = |w: &[f64; 6]| w.iter().zip(&c).map(|(x, y)| x * y).sum::<f64>();
            out.q[i] = dot(&p);
            out.dq[i] = dot(&d) / h;
            out.ddq[i] = dot(&dd) / (h * h);
        }
    }

    fn breakpoints(&self) -> Vec<f64> {
        self.breaks.clone()
    }
}
