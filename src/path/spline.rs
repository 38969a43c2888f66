//! Joint paths through waypoints: vector-valued cubic splines identical to scipy's
//! `scipy.interpolate.CubicSpline` (same slope system, same end conditions, same
//! piecewise-polynomial coefficients and interval choice), and piecewise-linear paths.

use super::{JointPath, JointPoint, PathError};

/// End condition of a cubic spline (scipy's `bc_type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EndCondition {
    /// Second derivative zero at the ends (`'natural'`).
    Natural,
    /// Third derivative continuous at the second and the second-to-last knot (`'not-a-knot'`,
    /// scipy's default).
    NotAKnot,
    /// First derivative zero at the ends (`'clamped'`): a rest-to-rest path.
    Clamped,
}

/// A cubic spline `y(x)` with values in `R^dim`, stored as scipy's `PPoly`: on interval
/// `i`, `y = c0 (x−x_i)³ + c1 (x−x_i)² + c2 (x−x_i) + c3`.
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline {
    x: Vec<f64>,
    dim: usize,
    /// `coef[i * dim + d] = [c0, c1, c2, c3]`.
    coef: Vec<[f64; 4]>,
}

fn check_knots(x: &[f64], rows: usize) -> Result<(), PathError> {
    if x.len() < 2 {
        return Err(PathError::Invalid("a path needs at least two waypoints".into()));
    }
    if rows != x.len() {
        return Err(PathError::Invalid(format!("{} knots but {} waypoints", x.len(), rows)));
    }
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(PathError::Invalid(format!("knot {i} is not finite")));
    }
    if let Some(i) = x.windows(2).position(|w| !(w[1] > w[0])) {
        return Err(PathError::Invalid(format!(
            "knots must increase strictly (knot {} = {} ≥ knot {} = {})",
            i,
            x[i],
            i + 1,
            x[i + 1]
        )));
    }
    Ok(())
}

fn check_values(y: &[Vec<f64>]) -> Result<usize, PathError> {
    let dim = y.first().map_or(0, |r| r.len());
    if dim == 0 {
        return Err(PathError::Invalid("waypoints are empty".into()));
    }
    for (i, r) in y.iter().enumerate() {
        if r.len() != dim {
            return Err(PathError::Invalid(format!("waypoint {i} has {} entries, waypoint 0 has {dim}", r.len())));
        }
        if let Some(k) = r.iter().position(|v| !v.is_finite()) {
            return Err(PathError::Invalid(format!("waypoint {i} entry {k} is not finite")));
        }
    }
    Ok(dim)
}

/// Solves a tridiagonal system in place (Thomas algorithm): `sub[i] x[i−1] + diag[i] x[i] +
/// sup\[i\] x[i+1] = rhs\[i\]`.
fn solve_tridiagonal(sub: &[f64], diag: &mut [f64], sup: &[f64], rhs: &mut [f64]) {
    let n = diag.len();
    for i in 1..n {
        let w = sub[i] / diag[i - 1];
        diag[i] -= w * sup[i - 1];
        rhs[i] -= w * rhs[i - 1];
    }
    rhs[n - 1] /= diag[n - 1];
    for i in (0..n - 1).rev() {
        rhs[i] = (rhs[i] - sup[i] * rhs[i + 1]) / diag[i];
    }
}

impl CubicSpline {
    /// Interpolates `y[k]` at `x[k]` with the given end condition, exactly as
    /// `CubicSpline(x, y, bc_type=...)` does.
    ///
    /// # Errors
    /// Fewer than two points, non-increasing or non-finite knots, ragged or non-finite values.
    pub fn new(x: &[f64], y: &[Vec<f64>], end: EndCondition) -> Result<Self, PathError> {
        check_knots(x, y.len())?;
        let dim = check_values(y)?;
        let n = x.len();
        let dx: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
        let mut coef = vec![[0.0; 4]; (n - 1) * dim];
        for d in 0..dim {
            let yv: Vec<f64> = y.iter().map(|r| r[d]).collect();
            let slope: Vec<f64> = (0..n - 1).map(|i| (yv[i + 1] - yv[i]) / dx[i]).collect();
            let s = Self::slopes(x, &dx, &slope, &yv, end);
            for i in 0..n - 1 {
                let t = (s[i] + s[i + 1] - 2.0 * slope[i]) / dx[i];
                coef[i * dim + d] = [t / dx[i], (slope[i] - s[i]) / dx[i] - t, s[i], yv[i]];
            }
        }
        Ok(Self { x: x.to_vec(), dim, coef })
    }

    /// The knot slopes `y'(x_k)` (scipy's `s`).
    fn slopes(x: &[f64], dx: &[f64], slope: &[f64], y: &[f64], end: EndCondition) -> Vec<f64> {
        let n = x.len();
        // scipy: two points and not-a-knot → first derivative equal to the chord slope.
        if n == 2 && end == EndCondition::NotAKnot {
            return vec![slope[0]; 2];
        }
        if n == 3 && end == EndCondition::NotAKnot {
            // scipy builds the parabola through the three points.
            let a = nalgebra::Matrix3::new(
                1.0,
                1.0,
                0.0, //
                dx[1],
                2.0 * (dx[0] + dx[1]),
                dx[0], //
                0.0,
                1.0,
                1.0,
            );
            let b = nalgebra::Vector3::new(2.0 * slope[0], 3.0 * (dx[0] * slope[1] + dx[1] * slope[0]), 2.0 * slope[1]);
            let s = a.lu().solve(&b).unwrap_or(b);
            return vec![s[0], s[1], s[2]];
        }
        let mut sub = vec![0.0; n];
        let mut diag = vec![0.0; n];
        let mut sup = vec![0.0; n];
        let mut rhs = vec![0.0; n];
        for i in 1..n - 1 {
            diag[i] = 2.0 * (dx[i - 1] + dx[i]);
            sup[i] = dx[i - 1];
            sub[i] = dx[i];
            rhs[i] = 3.0 * (dx[i] * slope[i - 1] + dx[i - 1] * slope[i]);
        }
        match end {
            EndCondition::NotAKnot => {
                let d = x[2] - x[0];
                diag[0] = dx[1];
                sup[0] = d;
                rhs[0] = ((dx[0] + 2.0 * d) * dx[1] * slope[0] + dx[0] * dx[0] * slope[1]) / d;
                let d = x[n - 1] - x[n - 3];
                diag[n - 1] = dx[n - 3];
                sub[n - 1] = d;
                rhs[n - 1] =
                    (dx[n - 2] * dx[n - 2] * slope[n - 3] + (2.0 * d + dx[n - 2]) * dx[n - 3] * slope[n - 2]) / d;
            }
            EndCondition::Natural => {
                diag[0] = 2.0 * dx[0];
                sup[0] = dx[0];
                rhs[0] = 3.0 * (y[1] - y[0]);
                diag[n - 1] = 2.0 * dx[n - 2];
                sub[n - 1] = dx[n - 2];
                rhs[n - 1] = 3.0 * (y[n - 1] - y[n - 2]);
            }
            EndCondition::Clamped => {
                diag[0] = 1.0;
                sup[0] = 0.0;
                rhs[0] = 0.0;
                diag[n - 1] = 1.0;
                sub[n - 1] = 0.0;
                rhs[n - 1] = 0.0;
            }
        }
        solve_tridiagonal(&sub, &mut diag, &sup, &mut rhs);
        rhs
    }

    /// Knots.
    pub fn knots(&self) -> &[f64] {
        &self.x
    }

    /// Dimension of the values.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The interval scipy's `PPoly` uses at `x` (`searchsorted(side='right') − 1`, clipped):
    /// the one to the right of an interior knot; outside the range, the end intervals
    /// (extrapolation).
    pub fn interval(&self, x: f64) -> usize {
        let n = self.x.len();
        let i = self.x.partition_point(|&k| k <= x);
        i.saturating_sub(1).min(n - 2)
    }

    /// Writes the `order`-th derivative (0–3) of every component at `x` into `out`.
    ///
    /// # Panics
    /// If `out.len() != dim` or `order > 3`.
    pub fn eval(&self, x: f64, order: usize, out: &mut [f64]) {
        assert_eq!(out.len(), self.dim, "output has the wrong length");
        let i = self.interval(x);
        let h = x - self.x[i];
        for (d, o) in out.iter_mut().enumerate() {
            let [c0, c1, c2, c3] = self.coef[i * self.dim + d];
            *o = match order {
                0 => ((c0 * h + c1) * h + c2) * h + c3,
                1 => (3.0 * c0 * h + 2.0 * c1) * h + c2,
                2 => 6.0 * c0 * h + 2.0 * c1,
                3 => 6.0 * c0,
                _ => panic!("derivative order {order} > 3"),
            };
        }
    }

    /// Value, first and second derivative of every component at `x`.
    pub fn eval_all(&self, x: f64, y: &mut [f64], dy: &mut [f64], ddy: &mut [f64]) {
        let i = self.interval(x);
        let h = x - self.x[i];
        for d in 0..self.dim {
            let [c0, c1, c2, c3] = self.coef[i * self.dim + d];
            y[d] = ((c0 * h + c1) * h + c2) * h + c3;
            dy[d] = (3.0 * c0 * h + 2.0 * c1) * h + c2;
            ddy[d] = 6.0 * c0 * h + 2.0 * c1;
        }
    }
}

/// A joint path `q(s)` interpolating waypoints with a [`CubicSpline`].
#[derive(Debug, Clone, PartialEq)]
pub struct JointSpline {
    spline: CubicSpline,
}

impl JointSpline {
    /// Spline through `waypoints[k]` at `s = knots[k]`.
    ///
    /// # Errors
    /// As [`CubicSpline::new`].
    pub fn new(knots: &[f64], waypoints: &[Vec<f64>], end: EndCondition) -> Result<Self, PathError> {
        Ok(Self { spline: CubicSpline::new(knots, waypoints, end)? })
    }

    /// The underlying spline.
    pub fn spline(&self) -> &CubicSpline {
        &self.spline
    }
}

impl JointPath for JointSpline {
    fn n_dof(&self) -> usize {
        self.spline.dim
    }

    fn range(&self) -> (f64, f64) {
        (self.spline.x[0], *self.spline.x.last().unwrap_or(&0.0))
    }

    fn eval(&self, s: f64, out: &mut JointPoint) {
        self.spline.eval_all(s, out.q.as_mut_slice(), out.dq.as_mut_slice(), out.ddq.as_mut_slice());
    }
}

/// A joint path of straight segments between waypoints (`q'` jumps at the waypoints,
/// `q'' = 0`): a path along which a time-optimal motion must stop at every corner.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLinear {
    x: Vec<f64>,
    y: Vec<Vec<f64>>,
}

impl JointLinear {
    /// Segments through `waypoints[k]` at `s = knots[k]`.
    ///
    /// # Errors
    /// As [`CubicSpline::new`].
    pub fn new(knots: &[f64], waypoints: &[Vec<f64>]) -> Result<Self, PathError> {
        check_knots(knots, waypoints.len())?;
        check_values(waypoints)?;
        Ok(Self { x: knots.to_vec(), y: waypoints.to_vec() })
    }

    /// Knots (the waypoints' path positions).
    pub fn knots(&self) -> &[f64] {
        &self.x
    }
}

impl JointPath for JointLinear {
    fn n_dof(&self) -> usize {
        self.y[0].len()
    }

    fn range(&self) -> (f64, f64) {
        (self.x[0], self.x[self.x.len() - 1])
    }

    fn eval(&self, s: f64, out: &mut JointPoint) {
        let n = self.x.len();
        let i = self.x.partition_point(|&k| k <= s).saturating_sub(1).min(n - 2);
        let h = self.x[i + 1] - self.x[i];
        let u = s - self.x[i];
        for d in 0..self.n_dof() {
            let slope = (self.y[i + 1][d] - self.y[i][d]) / h;
            out.q[d] = self.y[i][d] + slope * u;
            out.dq[d] = slope;
            out.ddq[d] = 0.0;
        }
    }

    fn breakpoints(&self) -> Vec<f64> {
        self.x[1..self.x.len() - 1].to_vec()
    }
}
