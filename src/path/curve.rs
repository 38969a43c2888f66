//! Cartesian tool paths `x_r(σ)` parameterised by arc length σ \[m\]: straight lines,
//! circle arcs, helices (a spiral on a cylinder), polylines with circular blends, and planar
//! curves through samples.
//!
//! Every curve returns the point and its first three arc-length derivatives
//! (`x'` is the unit tangent, `x''` the curvature vector, `x'''` its rate), which the
//! path frame `R(σ)`, `R'(σ)`, `R''(σ)` of docs/mathematics.md §5 needs.

use super::spline::{CubicSpline, EndCondition};
use super::PathError;
use nalgebra::Vector3;

/// A point of a curve and its arc-length derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CurvePoint {
    /// Position \[m\].
    pub p: Vector3<f64>,
    /// `dx/dσ`: the unit tangent.
    pub d1: Vector3<f64>,
    /// `d²x/dσ²` [1/m].
    pub d2: Vector3<f64>,
    /// `d³x/dσ³` [1/m²].
    pub d3: Vector3<f64>,
}

/// One piece of a piecewise curve.
#[derive(Debug, Clone, PartialEq)]
pub enum Segment {
    /// From `start` along the unit `dir` for `length` metres.
    Line {
        /// Start point \[m\].
        start: Vector3<f64>,
        /// Unit direction.
        dir: Vector3<f64>,
        /// Length \[m\].
        length: f64,
    },
    /// Circle arc: `c + r (cos θ u + sin θ v)`, `θ ∈ [0, sweep]`.
    Arc {
        /// Centre \[m\].
        center: Vector3<f64>,
        /// Radius \[m\].
        radius: f64,
        /// Unit vector from the centre to the start point.
        u: Vector3<f64>,
        /// Unit tangent at the start (direction of travel), orthogonal to `u`.
        v: Vector3<f64>,
        /// Swept angle \[rad\] (> 0).
        sweep: f64,
    },
    /// Helix: `c + r (cos φ u + sin φ v) + h φ w`, `φ ∈ [0, sweep]`, arc length `ℓ φ` with
    /// `ℓ = √(r² + h²)`.
    Helix {
        /// The axis point at the start's height \[m\].
        center: Vector3<f64>,
        /// Radius \[m\].
        radius: f64,
        /// Unit vector from the axis to the start point.
        u: Vector3<f64>,
        /// Unit direction the start point turns towards, `±w × u`.
        v: Vector3<f64>,
        /// Unit axis.
        w: Vector3<f64>,
        /// Advance along `w` per radian turned \[m\] (the pitch / 2π; signed).
        rise: f64,
        /// Swept angle \[rad\] (> 0).
        sweep: f64,
    },
}

impl Segment {
    /// Arc length \[m\].
    pub fn length(&self) -> f64 {
        match self {
            Segment::Line { length, .. } => *length,
            Segment::Arc { radius, sweep, .. } => radius * sweep,
            Segment::Helix { radius, rise, sweep, .. } => radius.hypot(*rise) * sweep,
        }
    }

    /// Point and derivatives at arc length `s` from the segment's start.
    pub fn eval(&self, s: f64) -> CurvePoint {
        match self {
            Segment::Line { start, dir, .. } => {
                CurvePoint { p: start + dir * s, d1: *dir, d2: Vector3::zeros(), d3: Vector3::zeros() }
            }
            Segment::Arc { center, radius, u, v, .. } => {
                let th = s / radius;
                let (sn, cs) = th.sin_cos();
                let radial = u * cs + v * sn;
                let tangent = -u * sn + v * cs;
                CurvePoint {
                    p: center + radial * *radius,
                    d1: tangent,
                    d2: -radial / *radius,
                    d3: -tangent / (radius * radius),
                }
            }
            Segment::Helix { center, radius, u, v, w, rise, .. } => {
                let l = radius.hypot(*rise);
                let phi = s / l;
                let (sn, cs) = phi.sin_cos();
                let radial = u * cs + v * sn;
                let turn = -u * sn + v * cs;
                CurvePoint {
                    p: center + radial * *radius + w * (rise * phi),
                    d1: (turn * *radius + w * *rise) / l,
                    d2: -radial * (radius / (l * l)),
                    d3: -turn * (radius / (l * l * l)),
                }
            }
        }
    }
}

/// A curve made of lines and arcs joined end to end.
#[derive(Debug, Clone, PartialEq)]
pub struct Piecewise {
    /// Arc length at the start of each segment.
    starts: Vec<f64>,
    segments: Vec<Segment>,
    length: f64,
}

fn finite3(what: &str, v: &Vector3<f64>) -> Result<(), PathError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(PathError::Invalid(format!("{what} is not finite")))
    }
}

impl Piecewise {
    fn from_segments(segments: Vec<Segment>) -> Result<Self, PathError> {
        let mut starts = Vec::with_capacity(segments.len());
        let mut length = 0.0;
        for s in &segments {
            starts.push(length);
            length += s.length();
        }
        if !(length > 1e-12) {
            return Err(PathError::ZeroLength);
        }
        Ok(Self { starts, segments, length })
    }

    /// The straight line from `a` to `b`.
    ///
    /// # Errors
    /// Coincident or non-finite points.
    pub fn line(a: Vector3<f64>, b: Vector3<f64>) -> Result<Self, PathError> {
        finite3("line start", &a)?;
        finite3("line end", &b)?;
        let d = b - a;
        let length = d.norm();
        if !(length > 1e-12) {
            return Err(PathError::ZeroLength);
        }
        Self::from_segments(vec![Segment::Line { start: a, dir: d / length, length }])
    }

    /// The arc around `center` starting at `start`, turning by `sweep` \[rad\] about the unit
    /// `normal` (right-hand rule; a negative sweep turns the other way).
    ///
    /// # Errors
    /// Zero radius or sweep, a normal not orthogonal to the radius, non-finite numbers.
    pub fn arc(center: Vector3<f64>, start: Vector3<f64>, normal: Vector3<f64>, sweep: f64) -> Result<Self, PathError> {
        finite3("arc centre", &center)?;
        finite3("arc start", &start)?;
        finite3("arc normal", &normal)?;
        if !sweep.is_finite() || sweep == 0.0 {
            return Err(PathError::Invalid(format!("arc sweep must be finite and non-zero, got {sweep}")));
        }
        let nn = normal.norm();
        if !(nn > 1e-12) {
            return Err(PathError::Invalid("arc normal has zero length".into()));
        }
        let mut axis = normal / nn;
        let r = start - center;
        let radius = r.norm();
        if !(radius > 1e-9) {
            return Err(PathError::Invalid("arc radius is zero".into()));
        }
        let u = r / radius;
        if u.dot(&axis).abs() > 1e-9 {
            return Err(PathError::Invalid("arc normal is not orthogonal to centre → start".into()));
        }
        if sweep < 0.0 {
            axis = -axis;
        }
        let v = axis.cross(&u);
        Self::from_segments(vec![Segment::Arc { center, radius, u, v, sweep: sweep.abs() }])
    }

    /// The helix about the axis through `axis_point` along `axis` from `start`, turning by
    /// `sweep` \[rad\] about `axis` (right-hand rule; negative: the other way) and advancing by
    /// `pitch` \[m\] along `axis` per full turn travelled.
    ///
    /// # Errors
    /// A start on the axis, a zero axis or sweep, a pitch so steep the turns degenerate
    /// (|pitch| > 100 × the circumference), non-finite numbers.
    pub fn helix(
        axis_point: Vector3<f64>,
        axis: Vector3<f64>,
        start: Vector3<f64>,
        sweep: f64,
        pitch: f64,
    ) -> Result<Self, PathError> {
        finite3("helix axis point", &axis_point)?;
        finite3("helix axis", &axis)?;
        finite3("helix start", &start)?;
        if !sweep.is_finite() || sweep == 0.0 {
            return Err(PathError::Invalid(format!("helix sweep must be finite and non-zero, got {sweep}")));
        }
        let an = axis.norm();
        if !(an > 1e-12) {
            return Err(PathError::Invalid("helix axis has zero length".into()));
        }
        let w = axis / an;
        let center = axis_point + w * w.dot(&(start - axis_point));
        let r = start - center;
        let radius = r.norm();
        if !(radius > 1e-9) {
            return Err(PathError::Invalid("helix start is on its axis".into()));
        }
        let circumference = std::f64::consts::TAU * radius;
        if !pitch.is_finite() || pitch.abs() > 100.0 * circumference {
            return Err(PathError::Invalid(format!(
                "helix pitch must be finite and at most 100 circumferences, got {pitch}"
            )));
        }
        let u = r / radius;
        let v = w.cross(&u) * sweep.signum();
        let rise = pitch / std::f64::consts::TAU;
        Self::from_segments(vec![Segment::Helix { center, radius, u, v, w, rise, sweep: sweep.abs() }])
    }

    /// The polyline on a sphere (centre `center`, radius `radius`) through `points` (each
    /// projected radially onto the sphere): great-circle arcs between consecutive points, each
    /// interior corner replaced by the small circle of radius `blend` \[m\] tangent to both great
    /// circles (the spherical analogue of [`Piecewise::polyline`]; a corner without a turn needs
    /// none). In the right spherical triangle of the corner `P`, the blend's pole `C` and its foot
    /// on the incoming great circle, with half the interior angle `β/2` at `P`, the blend's angular
    /// radius `ρ = asin(blend / radius)` gives `sin d = sin ρ / sin(β/2)` (`d = ∠POC`) and the
    /// angular cut `tan x = tan d cos(β/2)` along each great circle.
    ///
    /// # Errors
    /// Fewer than two points, a point at the centre, coincident or antipodal neighbours, a
    /// reversal, a blend that does not fit in the adjacent arcs or is not below the radius.
    pub fn sphere_polyline(
        center: Vector3<f64>,
        radius: f64,
        points: &[Vector3<f64>],
        blend: f64,
    ) -> Result<Self, PathError> {
        finite3("sphere centre", &center)?;
        if !(radius > 1e-9 && radius.is_finite()) {
            return Err(PathError::Invalid(format!("sphere radius must be positive, got {radius}")));
        }
        if points.len() < 2 {
            return Err(PathError::Invalid("a polyline needs at least two points".into()));
        }
        let mut dirs = Vec::with_capacity(points.len());
        for (i, p) in points.iter().enumerate() {
            finite3(&format!("polyline point {i}"), p)?;
            let r = p - center;
            if !(r.norm() > 1e-9) {
                return Err(PathError::Invalid(format!("polyline point {i} is at the sphere's centre")));
            }
            dirs.push(r.normalize());
        }
        let n = dirs.len();
        // Great circle i from dirs[i] to dirs[i+1]: its angle and unit tangents at both ends.
        let mut angle = Vec::with_capacity(n - 1);
        let mut t_start = Vec::with_capacity(n - 1);
        let mut t_end = Vec::with_capacity(n - 1);
        for i in 0..n - 1 {
            let (a, b) = (dirs[i], dirs[i + 1]);
            let axis = a.cross(&b);
            if !(axis.norm() > 1e-9) || a.dot(&b) < -1.0 + 1e-9 {
                return Err(PathError::Invalid(format!(
                    "polyline points {i} and {} coincide or are antipodal on the sphere",
                    i + 1
                )));
            }
            let axis = axis.normalize();
            angle.push(a.dot(&b).clamp(-1.0, 1.0).acos());
            t_start.push(axis.cross(&a));
            t_end.push(axis.cross(&b));
        }
        let mut cut = vec![0.0; n];
        let mut arcs: Vec<Option<Segment>> = vec![None; n];
        for i in 1..n - 1 {
            let (tin, tout, p) = (t_end[i - 1], t_start[i], dirs[i]);
            let cosphi = tin.dot(&tout).clamp(-1.0, 1.0);
            let phi = cosphi.acos();
            if phi < 1e-9 {
                continue;
            }
            if phi > std::f64::consts::PI - 1e-6 {
                return Err(PathError::Invalid(format!("polyline reverses at point {i}")));
            }
            if !(blend > 0.0 && blend < radius) {
                return Err(PathError::Invalid(format!(
                    "polyline corner at point {i} needs a blend radius in (0, {radius}) m (got {blend})"
                )));
            }
            let rho = (blend / radius).asin();
            let half = (std::f64::consts::PI - phi) / 2.0;
            let sd = rho.sin() / half.sin();
            if sd >= 1.0 {
                return Err(PathError::Invalid(format!(
                    "blend radius {blend} m is too large for the corner at point {i}"
                )));
            }
            let d = sd.asin();
            let x = (d.tan() * half.cos()).atan();
            cut[i] = x;
            // The pole: from P along the inward bisector by d; the tangent points x before/after.
            let m = (tout - tin).normalize();
            let pole = p * d.cos() + m * d.sin();
            let t1 = p * x.cos() - tin * x.sin();
            let t2 = p * x.cos() + tout * x.sin();
            let cb = center + pole * (radius * rho.cos());
            let (q1, q2) = (center + t1 * radius, center + t2 * radius);
            let u = (q1 - cb) / blend;
            // The great circle's tangent at the first tangent point (direction of travel).
            let v = (tin * x.cos() + p * x.sin()).normalize();
            let e = (q2 - cb) / blend;
            let sweep = e.dot(&v).atan2(e.dot(&u));
            if !(sweep > 0.0) {
                return Err(PathError::Invalid(format!("no blend fits the corner at point {i}")));
            }
            arcs[i] = Some(Segment::Arc { center: cb, radius: blend, u, v, sweep });
        }
        Self::assemble(
            &angle,
            &cut,
            arcs,
            |i, a| {
                // Start where the previous blend ends: dirs[i] turned by cut[i] along the arc.
                let start = dirs[i] * cut[i].cos() + t_start[i] * cut[i].sin();
                let tangent = t_start[i] * cut[i].cos() - dirs[i] * cut[i].sin();
                Segment::Arc { center, radius, u: start, v: tangent, sweep: a }
            },
            |i| {
                PathError::Invalid(format!(
                    "blend radius {blend} m does not fit the great-circle arc {i} ({:.6} rad)",
                    angle[i]
                ))
            },
        )
    }

    /// Straight segments through `points`, each interior corner replaced by the tangent
    /// circle arc of radius `blend` (a corner where the direction does not change needs
    /// none).
    ///
    /// # Errors
    /// Fewer than two points, repeated points, a blend that does not fit in the adjacent
    /// segments, a non-positive blend radius at a real corner, a reversal (180° corner).
    pub fn polyline(points: &[Vector3<f64>], blend: f64) -> Result<Self, PathError> {
        if points.len() < 2 {
            return Err(PathError::Invalid("a polyline needs at least two points".into()));
        }
        for (i, p) in points.iter().enumerate() {
            finite3(&format!("polyline point {i}"), p)?;
        }
        let n = points.len();
        let mut dirs = Vec::with_capacity(n - 1);
        let mut lens = Vec::with_capacity(n - 1);
        for i in 0..n - 1 {
            let d = points[i + 1] - points[i];
            let l = d.norm();
            if !(l > 1e-12) {
                return Err(PathError::Invalid(format!("polyline points {i} and {} coincide", i + 1)));
            }
            dirs.push(d / l);
            lens.push(l);
        }
        // Tangent length of the blend at every interior corner.
        let mut cut = vec![0.0; n];
        let mut arcs: Vec<Option<Segment>> = vec![None; n];
        for i in 1..n - 1 {
            let (din, dout) = (dirs[i - 1], dirs[i]);
            let cosphi = din.dot(&dout).clamp(-1.0, 1.0);
            let phi = cosphi.acos();
            if phi < 1e-9 {
                continue;
            }
            if phi > std::f64::consts::PI - 1e-6 {
                return Err(PathError::Invalid(format!("polyline reverses at point {i}")));
            }
            if !(blend > 0.0) || !blend.is_finite() {
                return Err(PathError::Invalid(format!(
                    "polyline corner at point {i} needs a positive blend radius (got {blend})"
                )));
            }
            let t = blend * (phi / 2.0).tan();
            cut[i] = t;
            let start = points[i] - din * t;
            let inward = (dout - din * cosphi).normalize();
            let center = start + inward * blend;
            arcs[i] = Some(Segment::Arc { center, radius: blend, u: -inward, v: din, sweep: phi });
        }
        Self::assemble(
            &lens,
            &cut,
            arcs,
            |i, l| Segment::Line { start: points[i] + dirs[i] * cut[i], dir: dirs[i], length: l },
            |i| {
                PathError::Invalid(format!("blend radius {blend} m does not fit segment {i} (length {:.6} m)", lens[i]))
            },
        )
    }

    /// The pieces between corners (`size[i]` less the corners' cuts at both ends, made by
    /// `piece`) and the corners' blends, in order; `misfit(i)` when the blends overlap on piece `i`.
    fn assemble(
        size: &[f64],
        cut: &[f64],
        mut arcs: Vec<Option<Segment>>,
        piece: impl Fn(usize, f64) -> Segment,
        misfit: impl Fn(usize) -> PathError,
    ) -> Result<Self, PathError> {
        let mut segments = Vec::new();
        for i in 0..size.len() {
            let rest = size[i] - cut[i] - cut[i + 1];
            if rest < -1e-12 {
                return Err(misfit(i));
            }
            if rest > 1e-12 {
                segments.push(piece(i, rest));
            }
            if let Some(arc) = arcs[i + 1].take() {
                segments.push(arc);
            }
        }
        Self::from_segments(segments)
    }

    fn eval(&self, s: f64) -> CurvePoint {
        let k = self.starts.partition_point(|&a| a <= s).saturating_sub(1);
        self.segments[k].eval(s - self.starts[k])
    }

    /// The segments.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }
}

/// A planar curve through sample points: a natural cubic spline in the chord-length
/// parameter, re-parameterised by arc length (Gauss–Legendre quadrature and Newton on
/// the arc-length function, to ~1e-13 m).
#[derive(Debug, Clone, PartialEq)]
pub struct Sampled {
    spline: CubicSpline,
    origin: Vector3<f64>,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    /// Arc length at every spline knot.
    cum: Vec<f64>,
}

const GL_X: [f64; 5] =
    [-0.906_179_845_938_664, -0.538_469_310_105_683, 0.0, 0.538_469_310_105_683, 0.906_179_845_938_664];
const GL_W: [f64; 5] =
    [0.236_926_885_056_189, 0.478_628_670_499_366, 0.568_888_888_888_889, 0.478_628_670_499_366, 0.236_926_885_056_189];

impl Sampled {
    /// Curve through 2-D `samples` in the plane through `origin` spanned by the
    /// orthonormal `e1`, `e2`.
    ///
    /// # Errors
    /// Fewer than three samples, repeated consecutive samples, a non-orthonormal plane basis.
    pub fn new(
        samples: &[[f64; 2]],
        origin: Vector3<f64>,
        e1: Vector3<f64>,
        e2: Vector3<f64>,
    ) -> Result<Self, PathError> {
        if samples.len() < 3 {
            return Err(PathError::Invalid("a sampled curve needs at least three samples".into()));
        }
        finite3("plane origin", &origin)?;
        if (e1.norm() - 1.0).abs() > 1e-9 || (e2.norm() - 1.0).abs() > 1e-9 || e1.dot(&e2).abs() > 1e-9 {
            return Err(PathError::Invalid("plane axes must be orthonormal".into()));
        }
        let mut u = vec![0.0];
        for (i, w) in samples.windows(2).enumerate() {
            let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
            if !(d > 1e-12) {
                return Err(PathError::Invalid(format!("samples {i} and {} coincide", i + 1)));
            }
            u.push(u[i] + d);
        }
        let y: Vec<Vec<f64>> = samples.iter().map(|p| vec![p[0], p[1]]).collect();
        let spline = CubicSpline::new(&u, &y, EndCondition::Natural)?;
        let mut me = Self { spline, origin, e1, e2, cum: vec![0.0; u.len()] };
        for k in 0..u.len() - 1 {
            me.cum[k + 1] = me.cum[k] + me.arc_length(u[k], u[k + 1]);
        }
        Ok(me)
    }

    fn speed(&self, u: f64) -> f64 {
        let mut d = [0.0; 2];
        self.spline.eval(u, 1, &mut d);
        d[0].hypot(d[1])
    }

    /// Arc length between two parameters within one spline interval (composite 5-point
    /// Gauss–Legendre on four sub-intervals).
    fn arc_length(&self, a: f64, b: f64) -> f64 {
        let m = 4;
        let h = (b - a) / m as f64;
        let mut sum = 0.0;
        for j in 0..m {
            let mid = a + h * (j as f64 + 0.5);
            for (x, w) in GL_X.iter().zip(GL_W) {
                sum += w * self.speed(mid + 0.5 * h * x);
            }
        }
        sum * 0.5 * h
    }

    /// The spline parameter at arc length `s`.
    fn param(&self, s: f64) -> f64 {
        let knots = self.spline.knots();
        let last = knots.len() - 1;
        let s = s.clamp(0.0, self.cum[last]);
        let k = self.cum.partition_point(|&c| c <= s).saturating_sub(1).min(last - 1);
        let (a, b) = (knots[k], knots[k + 1]);
        let (ca, cb) = (self.cum[k], self.cum[k + 1]);
        let mut u = a + (b - a) * (s - ca) / (cb - ca);
        for _ in 0..30 {
            let f = ca + self.arc_length(a, u) - s;
            let step = f / self.speed(u).max(1e-12);
            u = (u - step).clamp(a, b);
            if step.abs() < 1e-15 * (1.0 + b.abs()) {
                break;
            }
        }
        u
    }

    fn lift(&self, v: [f64; 2]) -> Vector3<f64> {
        self.e1 * v[0] + self.e2 * v[1]
    }

    fn eval(&self, s: f64) -> CurvePoint {
        let u = self.param(s);
        let mut y = [0.0; 2];
        let mut d = [[0.0; 2]; 3];
        self.spline.eval(u, 0, &mut y);
        for (k, dk) in d.iter_mut().enumerate() {
            self.spline.eval(u, k + 1, dk);
        }
        let (xu, xuu, xuuu) = (self.lift(d[0]), self.lift(d[1]), self.lift(d[2]));
        let v = xu.norm();
        let t = xu / v;
        let vu = t.dot(&xuu);
        let tu = (xuu - t * vu) / v;
        let w = xuu - t * vu;
        let wu = xuuu - t * (tu.dot(&xuu) + t.dot(&xuuu)) - tu * vu;
        let d2 = w / (v * v);
        let d3 = (wu / (v * v) - w * (2.0 * vu / (v * v * v))) / v;
        CurvePoint { p: self.origin + self.lift(y), d1: t, d2, d3 }
    }
}

/// A Cartesian path of the tool point, parameterised by arc length σ ∈ [0, length].
#[derive(Debug, Clone, PartialEq)]
pub enum Curve {
    /// Lines and arcs.
    Piecewise(Piecewise),
    /// A spline through planar samples.
    Sampled(Sampled),
}

impl Curve {
    /// Total arc length \[m\].
    pub fn length(&self) -> f64 {
        match self {
            Curve::Piecewise(p) => p.length,
            Curve::Sampled(c) => c.cum[c.cum.len() - 1],
        }
    }

    /// Point and derivatives at arc length `s` (clamped to the curve for sampled curves;
    /// lines and arcs extend their end segments).
    pub fn eval(&self, s: f64) -> CurvePoint {
        match self {
            Curve::Piecewise(p) => p.eval(s),
            Curve::Sampled(c) => c.eval(s),
        }
    }

    /// Arc lengths where the curvature jumps (segment joints).
    pub fn breakpoints(&self) -> Vec<f64> {
        match self {
            Curve::Piecewise(p) => p.starts[1..].to_vec(),
            Curve::Sampled(_) => Vec::new(),
        }
    }
}
