//! A closed-loop scenario built from a task file: the offline plan (made with the
//! controller's model — optimistic), the true plant with its environment, the robot side and
//! a path-velocity controller; [`Scenario::run`] simulates it and [`write_outputs`] writes the
//! CSV log and the figures of seed 000.

use super::closed_loop::{self, LoopSettings, RobotSide, SimLog, SimSummary};
use super::{Environment, SensorSettings, SimPlant, Wall};
use crate::control::PathController;
use crate::impedance::{Impedance, ImpedanceSettings};
use crate::mpc::{Mpc, MpcSettings};
use crate::path::{FrameNormal, JointPoint};
use crate::plan::{self, PathSamples, Plan};
use crate::plot::{write_png, Panel, Series};
use crate::pvc::{InadmissiblePolicy, NominalProfile, Pvc};
use crate::task::Task;
use nalgebra::Vector3;
use serde::Deserialize;
use std::fmt::{self, Write as _};
use std::path::Path;
use std::str::FromStr;

/// Which path-velocity controller closes the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerKind {
    /// Follows the offline plan, ignoring the torque limits.
    Nominal,
    /// Instantaneous PVC (FORMULATION §6).
    Pvc,
    /// Predictive PVC: sequential QP over a horizon (FORMULATION §7).
    Mpc,
    /// Cahill's robust time-optimal tracking: computed torque, `C_wc` (FORMULATION §9).
    Robust,
}

impl FromStr for ControllerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "nominal" => Ok(Self::Nominal),
            "pvc" => Ok(Self::Pvc),
            "mpc" => Ok(Self::Mpc),
            "robust" => Ok(Self::Robust),
            other => Err(format!("unknown controller \"{other}\" (nominal, pvc, mpc, robust)")),
        }
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Nominal => "nominal",
            Self::Pvc => "pvc",
            Self::Mpc => "mpc",
            Self::Robust => "robust",
        })
    }
}

/// Everything a closed-loop run needs, built from a task.
pub struct Scenario {
    /// The task.
    pub task: Task,
    /// The offline plan (controller's model).
    pub plan: Plan,
    /// The true robot.
    pub plant: SimPlant,
    /// Robot-side controller and σ integrator.
    pub robot: RobotSide,
    /// The path-velocity controller.
    pub controller: Box<dyn PathController>,
    /// Loop timing.
    pub settings: LoopSettings,
    /// The controller's kind.
    pub kind: ControllerKind,
    /// The robust controller's design (gains, envelope, the iteration), for `robust`.
    pub robust: Option<crate::robust::RobustDesign>,
}

/// The impedance settings of a task.
pub fn impedance_settings(task: &Task) -> ImpedanceSettings {
    let imp = &task.raw.impedance;
    let mut s = ImpedanceSettings::critically_damped(imp.stiffness.clone(), imp.mass.clone());
    if let Some(d) = &imp.damping {
        s.damping = d.clone();
    }
    s.normal_offset = imp.normal_offset;
    s.rotational_stiffness = imp.rotational_stiffness;
    s.null_damping = imp.null_damping;
    s
}

/// The impedance controller of a task on its model.
///
/// # Errors
/// A message when the path is not Cartesian or the impedance does not fit the arm.
pub fn impedance_for(task: &Task) -> Result<(Impedance, Vec<f64>), String> {
    let (curve, normal) = match (&task.curve, task.frame_normal) {
        (Some(c), Some(n)) => (c.clone(), n),
        _ => {
            return Err(format!(
                "{}: closed-loop simulation needs a Cartesian path (kind = line, arc, polyline or samples)",
                task.file.display()
            ))
        }
    };
    let mut jp = JointPoint::zeros(task.model.n_dof());
    task.path.eval(task.path.range().0, &mut jp);
    let q0: Vec<f64> = jp.q.iter().copied().collect();
    let imp = Impedance::new(task.model.clone(), curve, normal, impedance_settings(task), &q0)
        .map_err(|e| format!("{}: {e}", task.file.display()))?;
    Ok((imp, q0))
}

/// `[controller]` keys of the MPC (besides `horizon`); all optional.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct MpcSection {
    step_s: Option<f64>,
    w_speed: Option<f64>,
    w_input: Option<f64>,
    w_rate: Option<f64>,
    slack_penalty: Option<f64>,
    slack_quadratic: Option<f64>,
    inertia_margin: Option<f64>,
    mvc_margin: Option<f64>,
    max_sqp_iterations: Option<usize>,
    sqp_tolerance: Option<f64>,
    time_budget_us: Option<f64>,
    eps_abs: Option<f64>,
    eps_rel: Option<f64>,
    max_qp_iterations: Option<u32>,
    rho_interval: Option<u32>,
    osqp_scaling: Option<u32>,
    osqp_rho: Option<f64>,
    accept_residual: Option<f64>,
    mvc_grid: Option<usize>,
}

/// The MPC settings of a task: defaults, overridden by `[controller]`.
///
/// # Errors
/// A message naming an unknown or invalid key.
pub fn mpc_settings(task: &Task) -> Result<MpcSettings, String> {
    let c = &task.raw.controller;
    let sec: MpcSection = toml::Value::Table(c.extra.clone())
        .try_into()
        .map_err(|e| format!("{}: [controller]: {e}", task.file.display()))?;
    let mut s = MpcSettings::default();
    if let Some(k) = c.horizon {
        s.horizon = k;
    }
    macro_rules! set {
        ($($f:ident => $g:ident),*) => { $( if let Some(v) = sec.$f { s.$g = v; } )* };
    }
    set!(step_s => step, w_speed => w_speed, w_input => w_input, w_rate => w_rate,
        slack_penalty => slack_penalty, slack_quadratic => slack_quadratic, inertia_margin => inertia_margin, mvc_margin => mvc_margin,
        max_sqp_iterations => max_sqp_iterations, sqp_tolerance => sqp_tolerance,
        eps_abs => eps_abs, eps_rel => eps_rel, max_qp_iterations => max_qp_iterations,
        rho_interval => rho_interval, osqp_scaling => osqp_scaling, osqp_rho => osqp_rho,
        accept_residual => accept_residual, mvc_grid => mvc_grid);
    s.time_budget_us = sec.time_budget_us.or(s.time_budget_us);
    s.validate().map_err(|e| format!("{}: [controller]: {e}", task.file.display()))?;
    Ok(s)
}

/// The MPC of a task: prediction on the task's model, environment and force filter.
///
/// # Errors
/// A message for invalid settings or when the path samples or OSQP cannot be set up.
pub fn mpc_for(task: &Task, plan: &Plan, impedance: Impedance, policy: InadmissiblePolicy) -> Result<Mpc, String> {
    let settings = mpc_settings(task)?;
    let samples = PathSamples::new(&task.model, task.path.as_ref(), &task.plan_limits(), settings.mvc_grid)
        .map_err(|e| format!("{}: mpc path samples: {e}", task.file.display()))?;
    let (env, sensors) = environment(task);
    let mut mpc = Mpc::new(
        impedance,
        env,
        sensors.force_filter_s,
        NominalProfile::new(plan),
        &samples,
        &task.limits.torque,
        settings,
    )
    .map_err(|e| format!("{}: {e}", task.file.display()))?;
    mpc.policy = policy;
    Ok(mpc)
}

/// The contact environment and sensors of a task.
pub fn environment(task: &Task) -> (Environment, SensorSettings) {
    let e = &task.raw.environment;
    let walls = e
        .walls
        .iter()
        .map(|w| Wall {
            point: Vector3::from(w.point),
            normal: Vector3::from(w.normal).normalize(),
            stiffness: w.stiffness,
            damping: w.damping,
        })
        .collect();
    let sensors = SensorSettings {
        force_filter_s: e.force_filter_s,
        force_noise_n: e.force_noise_n,
        encoder_resolution: e.encoder_resolution,
        seed: e.seed,
    };
    (Environment { walls }, sensors)
}

impl Scenario {
    /// Builds the scenario; `policy` overrides the task's inadmissible policy.
    ///
    /// # Errors
    /// A message for a non-Cartesian path, an infeasible plan or bad settings.
    pub fn new(task: Task, kind: ControllerKind, policy: Option<InadmissiblePolicy>) -> Result<Self, String> {
        let (impedance, q0) = impedance_for(&task)?;
        let plan = plan::plan(&task.model, task.path.as_ref(), &task.plan_limits(), &task.plan_settings())
            .map_err(|e| format!("{}: offline plan: {e}", task.file.display()))?;
        let r = &task.raw.rates;
        let period = 1.0 / r.control_hz;
        let (env, sensors) = environment(&task);
        let substep = period / r.sim_substeps as f64;
        let plant_model = task.plant_model();
        let new_plant = || SimPlant::new(plant_model.clone(), env.clone(), sensors, &q0, substep);
        let plant = new_plant();
        let (s0, sf) = task.path.range();
        let mut robot = RobotSide::new(impedance.clone(), s0, sf, &task.limits.torque);
        let mut pvc =
            Pvc::new(impedance, NominalProfile::new(&plan), &task.limits.torque, kind == ControllerKind::Pvc, period);
        pvc.policy = match (policy, &task.raw.controller.inadmissible) {
            (Some(p), _) => p,
            (None, Some(s)) => s.parse()?,
            (None, None) => InadmissiblePolicy::default(),
        };
        let settings = LoopSettings { period, max_time: r.max_time_s, settle_time: r.settle_s };
        let mut robust = None;
        let controller: Box<dyn PathController> = match kind {
            ControllerKind::Mpc => Box::new(mpc_for(&task, &plan, pvc.impedance.clone(), pvc.policy)?),
            ControllerKind::Robust => {
                if !task.raw.environment.walls.is_empty() {
                    return Err(format!(
                        "{}: controller robust tracks the joint path under computed torque (free motion); \
                         the task has walls — use pvc or mpc for contact tasks",
                        task.file.display()
                    ));
                }
                let path: std::sync::Arc<dyn crate::path::JointPath> = std::sync::Arc::new(
                    crate::path::TabulatedPath::new(task.path.as_ref(), crate::robust::PATH_SEGMENTS),
                );
                let bench =
                    crate::robust::Bench { task: &task, plant: &new_plant, robot: robot.clone(), settings, path };
                let d = crate::robust::design(&bench, None)?;
                let (r, ctl) = bench.build(&d.kp, d.cwc.clone());
                robot = r;
                robust = Some(d);
                Box::new(ctl)
            }
            _ => Box::new(pvc),
        };
        Ok(Self { task, plan, plant, robot, controller, settings, kind, robust })
    }

    /// Runs the closed loop.
    pub fn run(&mut self, progress: Option<&mut dyn FnMut(f64)>) -> SimLog {
        closed_loop::run(self.controller.as_mut(), &mut self.plant, &mut self.robot, &self.settings, progress)
    }

    /// The summary of a run of this scenario.
    pub fn summarize(&self, log: &SimLog) -> SimSummary {
        let mut s = closed_loop::summarize(
            &self.task.name,
            &self.kind.to_string(),
            self.plan.duration,
            log,
            &self.task.limits.torque,
        );
        let e = crate::robust::joint_errors(self.task.path.as_ref(), log);
        s.max_joint_error_rad = Some(e.iter().fold(0.0, |m, x| m.max(*x)));
        s
    }
}

fn write_file(path: &Path, text: &str) -> Result<String, String> {
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path.display().to_string())
}

/// Writes `sim.csv` and the figures (`sim_speed.png`, `sim_torque.png`, `sim_contact.png`,
/// `sim_path.png`, and for `robust` the phase plane `sim_phase.png`) into `dir`; returns the
/// file names.
///
/// # Errors
/// When a file cannot be written.
pub fn write_outputs(dir: &Path, sc: &Scenario, log: &SimLog, label: &str) -> Result<Vec<String>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let n = log.n;
    let nominal = NominalProfile::new(&sc.plan);
    let mut csv = String::from("t,sigma,sigma_dot,sigma_dot_nominal,sigma_ddot,sigma_ddot_nominal,sigma_ddot_min,sigma_ddot_max,status,solve_us");
    for what in ["q", "qd", "tau_req", "tau_app"] {
        for i in 0..n {
            let _ = write!(csv, ",{what}_{}", i + 1);
        }
    }
    csv.push_str(",fx,fy,fz,fx_meas,fy_meas,fz_meas,e_t,e_n,e_b,x,y,z,x_ref,y_ref,z_ref\n");
    for k in 0..log.cycles() {
        let _ = write!(
            csv,
            "{:.6},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{},{:.2}",
            log.t[k],
            log.sigma[k],
            log.sigma_d[k],
            nominal.speed_at(log.sigma[k]),
            log.sigma_dd[k],
            log.nominal[k],
            log.lo[k],
            log.hi[k],
            log.status[k],
            log.solve_us[k]
        );
        for v in [&log.q, &log.qd, &log.tau_req, &log.tau_app] {
            for x in log.row(v, k) {
                let _ = write!(csv, ",{x:.9}");
            }
        }
        for v in [&log.force, &log.force_meas, &log.error, &log.tool, &log.reference] {
            for x in &v[3 * k..3 * k + 3] {
                let _ = write!(csv, ",{x:.9}");
            }
        }
        csv.push('\n');
    }
    let mut files = vec![write_file(&dir.join("sim.csv"), &csv)?];
    let name = &sc.task.name;
    let t = &log.t;
    let series = |v: &[f64]| t.iter().zip(v).map(|(a, b)| (*a, *b)).collect::<Vec<_>>();
    let plan_ref: Vec<(f64, f64)> = sc.plan.sample(1e-3).iter().map(|p| (p.t, p.sigma_dot)).collect();
    let nominal_at: Vec<f64> = log.sigma.iter().map(|s| nominal.speed_at(*s)).collect();
    let finite = |v: &[f64]| {
        t.iter().zip(v).filter(|(_, b)| b.is_finite() && b.abs() < 1e6).map(|(a, b)| (*a, *b)).collect::<Vec<_>>()
    };
    let speed = Panel {
        title: format!("{name} — {label}: path speed"),
        x_label: "time [s]".into(),
        y_label: "dσ/dt [m/s]".into(),
        series: vec![
            Series::line("σ̇(t)", series(&log.sigma_d), 0),
            Series::dashed("nominal σ̇_nom(σ(t))", series(&nominal_at), 1),
            Series::dashed("offline plan σ̇(t)", plan_ref, 7),
        ],
    };
    let accel = Panel {
        title: "path acceleration and instantaneous bounds".into(),
        x_label: "time [s]".into(),
        y_label: "d²σ/dt² [m/s²]".into(),
        series: vec![
            Series::line("σ̈ command", series(&log.sigma_dd), 0),
            Series::dashed("nominal", series(&log.nominal), 1),
            Series::dashed("σ̈_min", finite(&log.lo), 2),
            Series::dashed("σ̈_max", finite(&log.hi), 3),
        ],
    };
    let path = dir.join("sim_speed.png");
    write_png(&path, &[speed, accel], 900)?;
    files.push(path.display().to_string());

    let names = sc.task.model.joint_names();
    let t_end = t.last().copied().unwrap_or(0.0);
    let panels: Vec<Panel> = (0..n)
        .map(|i| {
            let lim = sc.task.limits.torque[i];
            let col = |v: &[f64]| (0..log.cycles()).map(|k| (t[k], v[k * n + i])).collect::<Vec<_>>();
            Panel {
                title: format!("{name} — {label}: τ{} ({})", i + 1, names[i]),
                x_label: "time [s]".into(),
                y_label: "torque [N m]".into(),
                series: vec![
                    Series::line("requested", col(&log.tau_req), 0),
                    Series::line("applied", col(&log.tau_app), 2),
                    Series::dashed("limits", vec![(0.0, lim), (t_end, lim)], 7),
                    Series::dashed("", vec![(0.0, -lim), (t_end, -lim)], 7),
                ],
            }
        })
        .collect();
    let path = dir.join("sim_torque.png");
    write_png(&path, &panels, 900)?;
    files.push(path.display().to_string());

    let comp =
        |v: &[f64], j: usize, scale: f64| (0..log.cycles()).map(|k| (t[k], v[3 * k + j] * scale)).collect::<Vec<_>>();
    let fnorm: Vec<(f64, f64)> = (0..log.cycles())
        .map(|k| (t[k], Vector3::new(log.force[3 * k], log.force[3 * k + 1], log.force[3 * k + 2]).norm()))
        .collect();
    let fmeas: Vec<(f64, f64)> = (0..log.cycles())
        .map(|k| {
            (t[k], Vector3::new(log.force_meas[3 * k], log.force_meas[3 * k + 1], log.force_meas[3 * k + 2]).norm())
        })
        .collect();
    let force = Panel {
        title: format!("{name} — {label}: contact force"),
        x_label: "time [s]".into(),
        y_label: "|F| [N]".into(),
        series: vec![Series::line("true", fnorm, 0), Series::dashed("measured", fmeas, 1)],
    };
    let err = Panel {
        title: "deviation in the path frame".into(),
        x_label: "time [s]".into(),
        y_label: "[mm]".into(),
        series: vec![
            Series::line("tangential e_t", comp(&log.error, 0, 1e3), 0),
            Series::line("normal e_n", comp(&log.error, 1, 1e3), 1),
        ],
    };
    let path = dir.join("sim_contact.png");
    write_png(&path, &[force, err], 900)?;
    files.push(path.display().to_string());

    // Tool path in the task plane, axes as close to the world's as possible.
    let (u, v) = plot_axes(sc.task.frame_normal);
    let proj = |arr: &[f64]| {
        (0..log.cycles())
            .map(|k| {
                let p = Vector3::new(arr[3 * k], arr[3 * k + 1], arr[3 * k + 2]);
                (p.dot(&u), p.dot(&v))
            })
            .collect::<Vec<_>>()
    };
    let tool = proj(&log.tool);
    let mut series = vec![Series::line("tool", tool.clone(), 0), Series::dashed("reference", proj(&log.reference), 1)];
    if let (Some(FrameNormal::InPlane(p)), Some(first)) = (sc.task.frame_normal, tool.first()) {
        let env_walls = environment(&sc.task).0.walls;
        let extent = tool.iter().fold(0.0f64, |m, (a, b)| m.max((a - first.0).hypot(b - first.1))).max(0.1);
        for (w, wall) in env_walls.iter().enumerate() {
            let dir = p.cross(&wall.normal);
            if dir.norm() < 1e-9 {
                continue;
            }
            let dir = dir.normalize();
            let c = Vector3::new(first.0, first.1, 0.0);
            let origin = wall.point + dir * (c - wall.point).dot(&dir);
            let a = origin - dir * 1.2 * extent;
            let b = origin + dir * 1.2 * extent;
            let label = if w == 0 { "wall" } else { "" };
            series.push(Series::dashed(label, vec![(a.dot(&u), a.dot(&v)), (b.dot(&u), b.dot(&v))], 7));
        }
    }
    let tool_panel = Panel {
        title: format!("{name} — {label}: tool path (task plane)"),
        x_label: "[m]".into(),
        y_label: "[m]".into(),
        series,
    };
    let path = dir.join("sim_path.png");
    write_png(&path, &[tool_panel], 700)?;
    files.push(path.display().to_string());
    if let Some(d) = &sc.robust {
        // Cahill's phase plane: the run, the worst-case controllable region's boundary, the
        // model plan and its maximum-velocity curve.
        let c = &d.cwc;
        let cwc: Vec<(f64, f64)> = c.sd.iter().enumerate().map(|(k, v)| (c.s0 + k as f64 * c.ds, *v)).collect();
        let mid = |k: usize| 0.5 * (sc.plan.s[k] + sc.plan.s[k + 1]);
        let top = cwc.iter().fold(0.0f64, |m, p| m.max(p.1)) * 1.5;
        let mvc: Vec<(f64, f64)> = (0..sc.plan.mvc.len())
            .filter(|k| sc.plan.mvc[*k].is_finite() && sc.plan.mvc[*k].sqrt() < top)
            .map(|k| (mid(k), sc.plan.mvc[k].sqrt()))
            .collect();
        let plan: Vec<(f64, f64)> = sc.plan.s.iter().zip(&sc.plan.b).map(|(s, b)| (*s, b.max(0.0).sqrt())).collect();
        let run: Vec<(f64, f64)> = log.sigma.iter().zip(&log.sigma_d).map(|(a, b)| (*a, *b)).collect();
        let panel = Panel {
            title: format!("{name} — {label}: phase plane (ε = {} mrad)", 1e3 * d.settings.tolerance_rad),
            x_label: "σ [m]".into(),
            y_label: "dσ/dt [m/s]".into(),
            series: vec![
                Series::line("run σ̇(σ)", run, 0),
                Series::dashed("C_wc boundary (reduced limits)", cwc, 3),
                Series::dashed("model plan", plan, 7),
                Series::dashed("maximum-velocity curve (model)", mvc, 2),
            ],
        };
        let path = dir.join("sim_phase.png");
        write_png(&path, &[panel], 1000)?;
        files.push(path.display().to_string());
    }
    Ok(files)
}

/// Plot axes of the task plane: world x (or y) projected into the plane, and normal × it.
fn plot_axes(normal: Option<FrameNormal>) -> (Vector3<f64>, Vector3<f64>) {
    match normal {
        Some(FrameNormal::InPlane(p)) => {
            let p = p.normalize();
            let u = if p.x.abs() < 0.9 { Vector3::x() - p * p.x } else { Vector3::y() - p * p.y };
            let u = u.normalize();
            (u, p.cross(&u))
        }
        _ => (Vector3::x(), Vector3::y()),
    }
}
