//! Identification of the dynamic model on the embedded simulator (docs/mathematics.md §9;
//! Cahill 1995 §2). Not part of the robust controller: it is an experiment on a plant, whose
//! result the robust design (or a user) may take.
//!
//! `τ = W(q, q̇, q̈) Φ` with `Φ` the inertial parameters of every body
//! ([`crate::dynamics::regressor`]) and viscous/Coulomb friction per joint, reduced to the
//! identifiable base set. Experiments track Cahill's slow and fast excitation trajectories
//! (eqs. 7 and 9, rescaled to radians) with the PD law (8), plus the model's gravity torque,
//! on the true robot; q̇ and q̈ are
//! Euler differences of the measured q, both sides are low-pass filtered (first order,
//! bilinear transform), and `Φ = pinv(W_f) τ_f` — friction from the slow run first, the rest
//! from the fast run.

use crate::dynamics::{self, Workspace, BODY_PARAMETERS};
use crate::environment::Environment;
use crate::model::RobotModel;
use crate::sim::{Plant, SensorSettings, Sensors, SimPlant};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// Settings of the identification experiments (task section `[identify]`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IdentSettings {
    /// Low-pass cut-off \[rad/s\] (Cahill: 60).
    pub cutoff_rad_s: f64,
    /// Length of each experiment \[s\] (Cahill: 12).
    pub duration_s: f64,
    /// Scale of the slow trajectory (7) \[rad per unit\]; Cahill's 60000 counts are π/3.
    pub slow_amplitude_rad: f64,
    /// Scale of the fast trajectory (9) \[rad per unit\]; Cahill's 30000 counts are π/6.
    pub fast_amplitude_rad: f64,
    /// PD gains of law (8); default from the model's inertia at the start,
    /// `kp = M_ii ω²`, `kv = 2 M_ii ω` with ω = [`PD_BANDWIDTH`].
    pub kp: Option<Vec<f64>>,
    /// Derivative gains of law (8).
    pub kv: Option<Vec<f64>>,
    /// Sample period of the experiments \[s\] (the task's control period).
    pub period: f64,
}

impl IdentSettings {
    /// Cahill's defaults at a control period.
    pub fn new(period: f64) -> Self {
        Self {
            cutoff_rad_s: 60.0,
            duration_s: 12.0,
            slow_amplitude_rad: 0.3,
            fast_amplitude_rad: 0.06,
            kp: None,
            kv: None,
            period,
        }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// A message naming the first bad value.
    pub fn validate(&self, n: usize) -> Result<(), String> {
        let pos = |v: f64, what: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("[identify] {what} must be finite and positive, got {v}"))
            }
        };
        pos(self.cutoff_rad_s, "cutoff_rad_s")?;
        pos(self.duration_s, "duration_s")?;
        pos(self.slow_amplitude_rad, "slow_amplitude_rad")?;
        pos(self.fast_amplitude_rad, "fast_amplitude_rad")?;
        pos(self.period, "period")?;
        if self.duration_s < 100.0 * self.period {
            return Err(format!("[identify] duration_s = {} is under 100 samples", self.duration_s));
        }
        for (name, g) in [("kp", &self.kp), ("kv", &self.kv)] {
            if let Some(g) = g {
                if g.len() != n || g.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                    return Err(format!("[identify] {name} needs {n} finite non-negative entries, got {g:?}"));
                }
            }
        }
        Ok(())
    }
}

/// The excitation trajectories.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Excitation {
    /// Cahill eq. (7): `[sin 0.1t + cos 0.25t, sin 0.25t + sin 0.4t]`.
    Slow,
    /// Cahill eq. (9): `[3 (sin 1.5t − cos 2t), 3 (sin t − cos 2.5t) + 4 sin 0.3t]`.
    Fast,
    /// A trajectory neither fit saw: (9) at 0.8 of its pace, shifted by 1 s.
    Validation,
}

/// `Σ c_k sin(w_k t + φ_k)` — one joint's reference shape and its derivative.
fn shape(terms: &[(f64, f64, f64)], t: f64) -> (f64, f64) {
    terms.iter().fold((0.0, 0.0), |(x, v), &(c, w, p)| (x + c * (w * t + p).sin(), v + c * w * (w * t + p).cos()))
}

impl Excitation {
    /// Joint `i`'s shape terms `(c, ω, φ)`; joints beyond Cahill's two reuse its shapes at
    /// 1 + 0.17 k of the pace (k = i / 2), so no two joints move alike.
    fn terms(self, i: usize) -> Vec<(f64, f64, f64)> {
        use std::f64::consts::FRAC_PI_2 as H;
        let base: Vec<(f64, f64, f64)> = match (self, i % 2) {
            (Self::Slow, 0) => vec![(1.0, 0.1, 0.0), (1.0, 0.25, H)],
            (Self::Slow, _) => vec![(1.0, 0.25, 0.0), (1.0, 0.4, 0.0)],
            (_, 0) => vec![(3.0, 1.5, 0.0), (-3.0, 2.0, H)],
            (_, _) => vec![(3.0, 1.0, 0.0), (-3.0, 2.5, H), (4.0, 0.3, 0.0)],
        };
        let pace = 1.0 + 0.17 * (i / 2) as f64;
        let (pace, shift) = if self == Self::Validation { (0.8 * pace, 1.0) } else { (pace, 0.0) };
        base.into_iter().map(|(c, w, p)| (c, w * pace, p + w * pace * shift)).collect()
    }

    /// Reference offset from the start and its rate for joint `i` at `t` (zero at t = 0).
    pub fn reference(self, i: usize, amplitude: f64, t: f64) -> (f64, f64) {
        let terms = self.terms(i);
        let (x0, _) = shape(&terms, 0.0);
        let (x, v) = shape(&terms, t);
        (amplitude * (x - x0), amplitude * v)
    }
}

/// One experiment: what the controller measured and applied, every sample.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// Which trajectory.
    pub excitation: Excitation,
    /// Sample period \[s\].
    pub dt: f64,
    /// Measured joint positions, one vector per sample.
    pub q: Vec<DVector<f64>>,
    /// Applied joint torques, one vector per sample.
    pub tau: Vec<DVector<f64>>,
    /// Largest tracking error of the PD law \[rad\].
    pub max_tracking_error: f64,
    /// Samples where a drive saturated.
    pub saturated: usize,
}

/// Bandwidth of the default identification PD law \[rad/s\]: slow enough that the measured
/// motion is smooth at the sample period (at 15 rad/s the UR5's base-joint torque came out 4 %
/// off, at 5 rad/s 1.7 %), fast enough to follow the excitation (errors ≤ 0.3 rad).
pub const PD_BANDWIDTH: f64 = 5.0;

/// Default PD gains of law (8): critically damped at [`PD_BANDWIDTH`] on the diagonal of the
/// model's inertia at `q0` (a wrist with 10⁻⁴ kg m² and a shoulder with 3 kg m² both track;
/// gains from the torque limits alone make the wrist's discrete loop unstable).
pub fn default_gains(model: &RobotModel, q0: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut ws = Workspace::new(model);
    let m = dynamics::crba(model, &mut ws, q0);
    let w = PD_BANDWIDTH;
    let kp: Vec<f64> = (0..model.n_dof()).map(|i| m[(i, i)].max(1e-6) * w * w).collect();
    let kv = kp.iter().map(|k| 2.0 * k / w).collect();
    (kp, kv)
}

/// Runs one excitation on the true robot (free space, the task's sensors) with law (8) plus
/// the model's gravity torque: `τ = kp (q_r − q) + kv (q̇_r − q̇) + G(q)`, q̇ the Euler
/// difference of the measured q, the torque saturated at the drives' limits. (Cahill's SCARA
/// moves in a horizontal plane; on a vertical arm pure PD sags by up to 1.4 rad, or needs gains
/// whose fast motion the Euler differences then mis-estimate.)
#[allow(clippy::too_many_arguments)]
pub fn run_experiment(
    model: &RobotModel,
    plant_model: &RobotModel,
    sensors: SensorSettings,
    q0: &[f64],
    tau_max: &[f64],
    substeps: usize,
    excitation: Excitation,
    s: &IdentSettings,
) -> Experiment {
    let n = plant_model.n_dof();
    let dt = s.period;
    let mut plant =
        SimPlant::new(plant_model.clone(), Environment::default(), sensors, q0, dt / substeps.max(1) as f64);
    let (kp0, kv0) = default_gains(model, q0);
    let kp = s.kp.clone().unwrap_or(kp0);
    let kv = s.kv.clone().unwrap_or(kv0);
    let amp = if excitation == Excitation::Slow { s.slow_amplitude_rad } else { s.fast_amplitude_rad };
    let steps = (s.duration_s / dt).round() as usize + 1;
    let mut sens = Sensors::zeros(n);
    let mut out = Experiment {
        excitation,
        dt,
        q: Vec::with_capacity(steps),
        tau: Vec::with_capacity(steps),
        max_tracking_error: 0.0,
        saturated: 0,
    };
    let mut prev: Option<DVector<f64>> = None;
    let mut tau = DVector::zeros(n);
    let mut ws = Workspace::new(model);
    for k in 0..steps {
        let t = k as f64 * dt;
        plant.measure(&mut sens);
        let q = sens.q.clone();
        let qd = prev.as_ref().map_or_else(|| DVector::zeros(n), |p| (&q - p) / dt);
        let g = dynamics::gravity(model, &mut ws, q.as_slice());
        let mut sat = false;
        for i in 0..n {
            let (dr, vr) = excitation.reference(i, amp, t);
            let e = q0[i] + dr - q[i];
            out.max_tracking_error = out.max_tracking_error.max(e.abs());
            let u = kp[i] * e + kv[i] * (vr - qd[i]) + g[i];
            tau[i] = u.clamp(-tau_max[i], tau_max[i]);
            sat |= u.abs() > tau_max[i];
        }
        out.saturated += usize::from(sat);
        out.q.push(q.clone());
        out.tau.push(tau.clone());
        plant.advance(tau.as_slice(), dt);
        prev = Some(q);
    }
    out
}

/// First-order low-pass `ω_c / (s + ω_c)` discretised by the bilinear transform (MATLAB's
/// `bilinear` + `filter`, zero initial state).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lowpass {
    b: f64,
    a: f64,
}

impl Lowpass {
    /// Cut-off `wc` \[rad/s\] at sample period `dt` \[s\].
    pub fn new(wc: f64, dt: f64) -> Self {
        let k = 2.0 / dt;
        Self { b: wc / (k + wc), a: (wc - k) / (k + wc) }
    }

    /// Filters a sequence: `y_k = b (x_k + x_{k−1}) − a y_{k−1}`.
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        let (mut xp, mut yp) = (0.0, 0.0);
        x.iter()
            .map(|&xk| {
                let y = self.b * (xk + xp) - self.a * yp;
                xp = xk;
                yp = y;
                y
            })
            .collect()
    }
}

/// Number of friction parameters per joint (viscous, Coulomb).
const FRICTION: usize = 2;

/// The full regressor: inertial columns then `q̇_i`, `sgn q̇_i` per joint (n × 12 n).
pub fn full_regressor(
    model: &RobotModel,
    ws: &mut Workspace,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    inertial: &mut DMatrix<f64>,
    out: &mut DMatrix<f64>,
) {
    let n = model.n_dof();
    dynamics::regressor(model, ws, q, qd, qdd, inertial);
    out.fill(0.0);
    out.view_mut((0, 0), (n, 10 * n)).copy_from(inertial);
    for i in 0..n {
        out[(i, 10 * n + FRICTION * i)] = qd[i];
        out[(i, 10 * n + FRICTION * i + 1)] = if qd[i] > 0.0 {
            1.0
        } else if qd[i] < 0.0 {
            -1.0
        } else {
            0.0
        };
    }
}

/// The full parameter vector of a model: inertial parameters, then viscous and Coulomb
/// friction per joint.
pub fn full_parameters(model: &RobotModel) -> Vec<f64> {
    let mut phi = dynamics::inertial_parameters(model);
    for j in &model.joints {
        phi.push(j.friction.viscous);
        phi.push(j.friction.coulomb);
    }
    phi
}

/// Names of the full parameters (`m_1`, `mcx_1`, …, `fv_1`, `fc_1`, …).
pub fn full_names(n: usize) -> Vec<String> {
    let mut v: Vec<String> =
        (0..n).flat_map(|i| BODY_PARAMETERS.iter().map(move |p| format!("{p}_{}", i + 1))).collect();
    for i in 0..n {
        v.push(format!("fv_{}", i + 1));
        v.push(format!("fc_{}", i + 1));
    }
    v
}

/// The identifiable base parameters: independent regressor columns and how the others
/// fold into them, `Φ_b = C Φ` (numerical reduction on random states, Gautier 1990).
#[derive(Debug, Clone)]
pub struct BaseParameters {
    /// Indices of the independent columns in the full parameter vector.
    pub columns: Vec<usize>,
    /// `r × p` map from the full to the base parameters.
    pub combination: DMatrix<f64>,
    /// Names: the independent column's, with `+…` when others fold into it.
    pub names: Vec<String>,
}

impl BaseParameters {
    /// Determines the base set of `model` from random states (deterministic seed).
    pub fn new(model: &RobotModel) -> Self {
        let n = model.n_dof();
        let p = (10 + FRICTION) * n;
        let samples = 40 * p / n + 20;
        let mut rng = crate::sim::Rng::new(7);
        let mut ws = Workspace::new(model);
        let mut wi = DMatrix::zeros(n, 10 * n);
        let mut w = DMatrix::zeros(n, p);
        let mut stack = DMatrix::zeros(samples * n, p);
        let pick = |rng: &mut crate::sim::Rng, a: f64| (2.0 * rng.uniform() - 1.0) * a;
        for k in 0..samples {
            let q: Vec<f64> = (0..n).map(|_| pick(&mut rng, 3.0)).collect();
            let qd: Vec<f64> = (0..n).map(|_| pick(&mut rng, 2.0)).collect();
            let qdd: Vec<f64> = (0..n).map(|_| pick(&mut rng, 5.0)).collect();
            full_regressor(model, &mut ws, &q, &qd, &qdd, &mut wi, &mut w);
            stack.view_mut((k * n, 0), (n, p)).copy_from(&w);
        }
        // Greedy Gram–Schmidt in column order: keep a column whose residual is not
        // negligible against its own norm.
        let mut basis: Vec<DVector<f64>> = Vec::new();
        let mut columns = Vec::new();
        for j in 0..p {
            let c = stack.column(j).into_owned();
            let norm = c.norm();
            if norm < 1e-9 * (samples as f64).sqrt() {
                continue;
            }
            let mut r = c.clone();
            for b in &basis {
                let d = b.dot(&r);
                r -= b * d;
            }
            if r.norm() > 1e-7 * norm {
                basis.push(&r / r.norm());
                columns.push(j);
            }
        }
        // Dependent columns as combinations of the independent ones (least squares).
        let wb = DMatrix::from_fn(stack.nrows(), columns.len(), |r, c| stack[(r, columns[c])]);
        let svd = wb.clone().svd(true, true);
        let beta = svd.solve(&stack, 1e-12).unwrap_or_else(|_| DMatrix::zeros(columns.len(), p));
        let mut combination = beta;
        combination.iter_mut().for_each(|x| {
            if x.abs() < 1e-9 {
                *x = 0.0;
            }
        });
        let full = full_names(n);
        let names = columns
            .iter()
            .enumerate()
            .map(|(r, &j)| {
                let folded = (0..p).filter(|&c| c != j && combination[(r, c)] != 0.0).count();
                if folded > 0 {
                    format!("{} (+{folded})", full[j])
                } else {
                    full[j].clone()
                }
            })
            .collect();
        Self { columns, combination, names }
    }

    /// Number of base parameters.
    pub fn len(&self) -> usize {
        self.columns.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.columns.is_empty()
    }

    /// Base values of a full parameter vector.
    pub fn of(&self, full: &[f64]) -> Vec<f64> {
        (&self.combination * DVector::from_column_slice(full)).iter().copied().collect()
    }
}

/// The filtered regression data of an experiment: `W_b` rows and torques.
struct Regression {
    w: DMatrix<f64>,
    tau: DVector<f64>,
}

/// Euler differences (Cahill eq. 3), the base regressor at every sample, both sides filtered.
fn regression(model: &RobotModel, base: &BaseParameters, ex: &Experiment, lp: &Lowpass) -> Regression {
    let n = model.n_dof();
    let p = (10 + FRICTION) * n;
    let k = ex.q.len();
    let r = base.len();
    let mut ws = Workspace::new(model);
    let mut wi = DMatrix::zeros(n, 10 * n);
    let mut w = DMatrix::zeros(n, p);
    // Column-major per joint: signal[i][col] over time.
    let mut raw = vec![vec![vec![0.0; k]; r]; n];
    let mut tau = vec![vec![0.0; k]; n];
    let mut qd_prev = DVector::zeros(n);
    for s in 0..k {
        let qd = if s == 0 { DVector::zeros(n) } else { (&ex.q[s] - &ex.q[s - 1]) / ex.dt };
        let qdd = if s == 0 { DVector::zeros(n) } else { (&qd - &qd_prev) / ex.dt };
        full_regressor(model, &mut ws, ex.q[s].as_slice(), qd.as_slice(), qdd.as_slice(), &mut wi, &mut w);
        for i in 0..n {
            for (c, &j) in base.columns.iter().enumerate() {
                raw[i][c][s] = w[(i, j)];
            }
            tau[i][s] = ex.tau[s.saturating_sub(1)][i];
        }
        qd_prev = qd;
    }
    let mut wf = DMatrix::zeros(n * k, r);
    let mut tf = DVector::zeros(n * k);
    for i in 0..n {
        for c in 0..r {
            for (s, v) in lp.apply(&raw[i][c]).into_iter().enumerate() {
                wf[(s * n + i, c)] = v;
            }
        }
        for (s, v) in lp.apply(&tau[i]).into_iter().enumerate() {
            tf[s * n + i] = v;
        }
    }
    Regression { w: wf, tau: tf }
}

/// `pinv(W) τ`, each joint's rows weighted by the inverse RMS of its torque so that a wrist
/// with 0.1 N m counts as much as a shoulder with 50 N m (rows are sample-major, `n` joints).
fn least_squares(w: &DMatrix<f64>, tau: &DVector<f64>, n: usize) -> DVector<f64> {
    let k = tau.len() / n;
    let weight: Vec<f64> = (0..n)
        .map(|i| {
            let ms = (0..k).map(|s| tau[s * n + i].powi(2)).sum::<f64>() / k.max(1) as f64;
            1.0 / ms.sqrt().max(1e-6)
        })
        .collect();
    let w = DMatrix::from_fn(w.nrows(), w.ncols(), |r, c| w[(r, c)] * weight[r % n]);
    let tau = DVector::from_fn(tau.len(), |r, _| tau[r] * weight[r % n]);
    let svd = w.svd(true, true);
    let tol = 1e-10 * svd.singular_values.max();
    svd.solve(&tau, tol).unwrap_or_else(|_| DVector::zeros(svd.v_t.as_ref().map_or(0, |v| v.ncols())))
}

/// Identified base parameters.
#[derive(Debug, Clone)]
pub struct Identified {
    /// The base set.
    pub base: BaseParameters,
    /// Their identified values.
    pub values: Vec<f64>,
}

impl Identified {
    /// Two-stage fit (Cahill §2): every base parameter from the slow run, of which the
    /// friction ones are kept; the rest from the fast run with friction's torque removed.
    pub fn fit(model: &RobotModel, slow: &Experiment, fast: &Experiment, cutoff: f64) -> Self {
        let n = model.n_dof();
        let base = BaseParameters::new(model);
        let lp = Lowpass::new(cutoff, slow.dt);
        let is_friction: Vec<bool> = base.columns.iter().map(|&j| j >= 10 * n).collect();
        let rs = regression(model, &base, slow, &lp);
        let phi_slow = least_squares(&rs.w, &rs.tau, n);
        let rf = regression(model, &base, fast, &Lowpass::new(cutoff, fast.dt));
        let fric: DVector<f64> = DVector::from_fn(base.len(), |c, _| if is_friction[c] { phi_slow[c] } else { 0.0 });
        let rest_tau = &rf.tau - &rf.w * &fric;
        let rest: Vec<usize> = (0..base.len()).filter(|&c| !is_friction[c]).collect();
        let w_rest = DMatrix::from_fn(rf.w.nrows(), rest.len(), |r, c| rf.w[(r, rest[c])]);
        let phi_rest = least_squares(&w_rest, &rest_tau, n);
        let mut values = fric.iter().copied().collect::<Vec<f64>>();
        for (c, &j) in rest.iter().enumerate() {
            values[j] = phi_rest[c];
        }
        Self { base, values }
    }

    /// Filtered measured and predicted torques of an experiment, per joint and sample.
    pub fn predict(&self, model: &RobotModel, ex: &Experiment, cutoff: f64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let n = model.n_dof();
        let r = regression(model, &self.base, ex, &Lowpass::new(cutoff, ex.dt));
        let pred = &r.w * DVector::from_column_slice(&self.values);
        let k = ex.q.len();
        let split = |v: &DVector<f64>| (0..n).map(|i| (0..k).map(|s| v[s * n + i]).collect()).collect();
        (split(&r.tau), split(&pred))
    }
}

/// RMS of `a − b` relative to the RMS of `a`.
pub fn relative_rms(a: &[f64], b: &[f64]) -> f64 {
    let e: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    let m: f64 = a.iter().map(|x| x * x).sum();
    (e / m.max(1e-300)).sqrt()
}

/// The least-squares scale `κ` with `Φ_b,identified ≈ κ Φ_b,model` over the inertial base
/// parameters (friction excluded): the identified mass scale of the robot.
pub fn mass_scale_estimate(base: &BaseParameters, identified: &[f64], model: &[f64], n: usize) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (c, &j) in base.columns.iter().enumerate() {
        if j < 10 * n {
            num += identified[c] * model[c];
            den += model[c] * model[c];
        }
    }
    num / den.max(1e-300)
}

/// One base parameter: identified, the true robot's, the model's.
#[derive(Debug, Clone, Serialize)]
pub struct BaseRow {
    /// Name (`+k`: k other parameters fold into it).
    pub name: String,
    /// Identified value.
    pub identified: f64,
    /// The simulated robot's value (ground truth).
    pub plant: f64,
    /// The controller model's value.
    pub model: f64,
}

/// One experiment's tracking.
#[derive(Debug, Clone, Serialize)]
pub struct ExperimentRow {
    /// Trajectory.
    pub excitation: Excitation,
    /// Samples.
    pub samples: usize,
    /// Largest PD tracking error \[rad\].
    pub max_tracking_error_rad: f64,
    /// Samples with a saturated drive.
    pub saturated_samples: usize,
}

/// The JSON summary of `pathvel identify` (keys are a contract: extend, never rename).
#[derive(Debug, Clone, Serialize)]
pub struct IdentReport {
    /// Task name.
    pub task: String,
    /// Settings used.
    pub settings: IdentSettings,
    /// The experiments.
    pub experiments: Vec<ExperimentRow>,
    /// Base parameters.
    pub base_parameters: Vec<BaseRow>,
    /// The robot's mass scale relative to the model (the task's `model.mass_scale`).
    pub mass_scale_plant: f64,
    /// The least-squares scale of the identified inertial base parameters over the model's.
    pub mass_scale_identified: f64,
    /// Validation: RMS of predicted − measured torque relative to the measured RMS, per joint.
    pub validation_rms_error: Vec<f64>,
    /// The same over all joints' torques together.
    pub validation_rms_error_total: f64,
    /// Validation: RMS of the measured torque per joint \[N m\] (what the relative errors are of).
    pub validation_rms_torque_nm: Vec<f64>,
    /// Files written.
    pub files: Vec<String>,
}

/// Everything `identify` computed, for the report and the figure.
pub struct IdentRun {
    /// The summary.
    pub report: IdentReport,
    /// The fit.
    pub identified: Identified,
    /// Validation: filtered measured torques per joint.
    pub measured: Vec<Vec<f64>>,
    /// Validation: filtered predicted torques per joint.
    pub predicted: Vec<Vec<f64>>,
    /// Sample period \[s\].
    pub dt: f64,
}

/// What an identification runs on: the model structure, the true robot and how it is sensed,
/// where the experiments start and the drives' limits.
pub struct Bench<'a> {
    /// Name of the task (for the report).
    pub task: &'a str,
    /// The controller's model (the structure fitted, and the gains' inertia).
    pub model: &'a RobotModel,
    /// The simulated true robot.
    pub plant: &'a RobotModel,
    /// Its sensors.
    pub sensors: SensorSettings,
    /// Start configuration \[rad\].
    pub q0: &'a [f64],
    /// Symmetric torque limits \[N m\].
    pub tau_max: &'a [f64],
    /// Integration steps per sample period.
    pub substeps: usize,
    /// The true robot's mass scale relative to the model (reported beside the estimate).
    pub mass_scale: f64,
}

/// Runs the slow, fast and validation experiments on the bench's true robot and fits the
/// base parameters on the model structure.
///
/// # Errors
/// A message for bad settings.
pub fn identify(b: &Bench, s: &IdentSettings, progress: Option<&mut dyn FnMut(&str)>) -> Result<IdentRun, String> {
    let model = b.model;
    let n = model.n_dof();
    s.validate(n)?;
    let plant = b.plant;
    let mut note = progress;
    let mut run = |ex: Excitation| {
        if let Some(p) = note.as_mut() {
            p(&format!("{ex:?} experiment ({:.0} s)", s.duration_s).to_lowercase());
        }
        run_experiment(model, plant, b.sensors, b.q0, b.tau_max, b.substeps, ex, s)
    };
    let slow = run(Excitation::Slow);
    let fast = run(Excitation::Fast);
    let val = run(Excitation::Validation);
    let identified = Identified::fit(model, &slow, &fast, s.cutoff_rad_s);
    let (measured, predicted) = identified.predict(model, &val, s.cutoff_rad_s);
    let base = &identified.base;
    let plant_b = base.of(&full_parameters(plant));
    let model_b = base.of(&full_parameters(model));
    let rows = base
        .names
        .iter()
        .enumerate()
        .map(|(c, name)| BaseRow {
            name: name.clone(),
            identified: identified.values[c],
            plant: plant_b[c],
            model: model_b[c],
        })
        .collect();
    let experiments = [&slow, &fast, &val]
        .iter()
        .map(|e| ExperimentRow {
            excitation: e.excitation,
            samples: e.q.len(),
            max_tracking_error_rad: e.max_tracking_error,
            saturated_samples: e.saturated,
        })
        .collect();
    let report = IdentReport {
        task: b.task.to_string(),
        settings: s.clone(),
        experiments,
        base_parameters: rows,
        mass_scale_plant: b.mass_scale,
        mass_scale_identified: mass_scale_estimate(base, &identified.values, &model_b, n),
        validation_rms_error: measured.iter().zip(&predicted).map(|(m, p)| relative_rms(m, p)).collect(),
        validation_rms_error_total: relative_rms(&measured.concat(), &predicted.concat()),
        validation_rms_torque_nm: measured
            .iter()
            .map(|m| (m.iter().map(|x| x * x).sum::<f64>() / m.len().max(1) as f64).sqrt())
            .collect(),
        files: Vec::new(),
    };
    Ok(IdentRun { report, identified, measured, predicted, dt: s.period })
}
