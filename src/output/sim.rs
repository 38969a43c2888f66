//! The files of a closed-loop run: `sim.csv` (every cycle) and the figures of Jia et al.'s
//! Figs. 5–7 (path speed and acceleration with the bounds, torques with limits, contact force
//! and deviation, the tool path), plus Cahill's phase plane for `robust`.

use super::plot::{write_png, write_png_equal, Panel, Series};
use super::write_file;
use crate::environment::Shape;
use crate::path::FrameNormal;
use crate::plan::NominalProfile;
use crate::plan::Plan;
use crate::robust::RobustDesign;
use crate::setup::environment;
use crate::sim::closed_loop::SimLog;
use crate::task::Task;
use nalgebra::Vector3;
use std::fmt::Write as _;
use std::path::Path;

/// Writes `sim.csv` and the figures (`sim_speed.png`, `sim_torque.png`, `sim_contact.png`,
/// `sim_path.png`, and for `robust` the phase plane `sim_phase.png`) into `dir`; returns the
/// file names.
///
/// # Errors
/// When a file cannot be written.
pub fn write_outputs(
    dir: &Path,
    task: &Task,
    plan: &Plan,
    robust: Option<&RobustDesign>,
    log: &SimLog,
    label: &str,
) -> Result<Vec<String>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let n = log.n;
    let nominal = NominalProfile::new(plan);
    let mut csv = String::from("t,sigma,sigma_dot,sigma_dot_nominal,sigma_ddot,sigma_ddot_nominal,sigma_ddot_min,sigma_ddot_max,status,solve_us");
    for what in ["q", "qd", "tau_req", "tau_app"] {
        for i in 0..n {
            let _ = write!(csv, ",{what}_{}", i + 1);
        }
    }
    csv.push_str(",fx,fy,fz,fx_meas,fy_meas,fz_meas,e_t,e_n,e_b,x,y,z,x_ref,y_ref,z_ref,f_normal");
    // The tool axis against the held one, where the law holds an orientation.
    let held = log.orientation_error_deg.len() == log.cycles();
    if held {
        csv.push_str(",orientation_error_deg");
    }
    // The controller's model correction (MPC), when it estimates one.
    let estimated = log.inertia_scale.len() == log.cycles();
    if estimated {
        csv.push_str(",inertia_scale");
        for what in ["disturbance", "viscous"] {
            for i in 0..n {
                let _ = write!(csv, ",{what}_{}", i + 1);
            }
        }
    }
    csv.push('\n');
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
        let _ = write!(csv, ",{:.9}", log.normal_force.get(k).copied().unwrap_or(0.0));
        if held {
            let _ = write!(csv, ",{:.6}", log.orientation_error_deg[k]);
        }
        if estimated {
            let _ = write!(csv, ",{:.9}", log.inertia_scale[k]);
            for v in [&log.disturbance, &log.viscous] {
                for x in log.row(v, k) {
                    let _ = write!(csv, ",{x:.9}");
                }
            }
        }
        csv.push('\n');
    }
    let mut files = vec![write_file(&dir.join("sim.csv"), &csv)?];
    let name = &task.name;
    let t = &log.t;
    let series = |v: &[f64]| t.iter().zip(v).map(|(a, b)| (*a, *b)).collect::<Vec<_>>();
    let plan_ref: Vec<(f64, f64)> = plan.sample(1e-3).iter().map(|p| (p.t, p.sigma_dot)).collect();
    let nominal_at: Vec<f64> = log.sigma.iter().map(|s| nominal.speed_at(*s)).collect();
    let finite = |v: &[f64]| {
        t.iter().zip(v).filter(|(_, b)| b.is_finite() && b.abs() < 1e6).map(|(a, b)| (*a, *b)).collect::<Vec<_>>()
    };
    let speed = Panel {
        title: format!("{name} — {label}: path speed"),
        x_label: "time [s]".into(),
        y_label: "dσ/dt [m/s]".into(),
        series: vec![
            Series::line("dσ/dt (t)", series(&log.sigma_d), 0),
            Series::dashed("nominal dσ/dt at σ(t)", series(&nominal_at), 1),
            Series::dashed("offline plan dσ/dt (t)", plan_ref, 7),
        ],
    };
    let accel = Panel {
        title: "path acceleration and instantaneous bounds".into(),
        x_label: "time [s]".into(),
        y_label: "d²σ/dt² [m/s²]".into(),
        series: vec![
            Series::line("d²σ/dt² command", series(&log.sigma_dd), 0),
            Series::dashed("nominal", series(&log.nominal), 1),
            Series::dashed("lower bound", finite(&log.lo), 2),
            Series::dashed("upper bound", finite(&log.hi), 3),
        ],
    };
    let path = dir.join("sim_speed.png");
    write_png(&path, &[speed, accel], 900)?;
    files.push(path.display().to_string());

    let names = task.model.joint_names();
    let t_end = t.last().copied().unwrap_or(0.0);
    let panels: Vec<Panel> = (0..n)
        .map(|i| {
            let lim = task.limits.torque[i];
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
        series: {
            let friction = log.normal_force.iter().zip(&fnorm).any(|(a, b)| (a - b.1).abs() > 1e-9);
            let mut v = vec![Series::line("true", fnorm, 0), Series::dashed("measured", fmeas, 1)];
            if friction {
                // With friction: the normal part, which the target predicts.
                let normal = (0..log.normal_force.len()).map(|k| (t[k], log.normal_force[k])).collect();
                v.push(Series::line("true, normal part", normal, 2));
            }
            if let Some(target) = crate::setup::scenario::contact_force_target(task) {
                let (a, b) = (t.first().copied().unwrap_or(0.0), t.last().copied().unwrap_or(0.0));
                v.push(Series::dashed("target", vec![(a, target), (b, target)], 7));
            }
            v
        },
    };
    let whole: Vec<(f64, f64)> = (0..log.cycles())
        .map(|k| {
            let d = Vector3::new(
                log.tool[3 * k] - log.reference[3 * k],
                log.tool[3 * k + 1] - log.reference[3 * k + 1],
                log.tool[3 * k + 2] - log.reference[3 * k + 2],
            );
            (t[k], d.norm() * 1e3)
        })
        .collect();
    let mut dev = vec![
        Series::line("tangential e_t", comp(&log.error, 0, 1e3), 0),
        Series::line("normal e_n", comp(&log.error, 1, 1e3), 1),
    ];
    if task.arm_plane.is_none() {
        dev.push(Series::line("binormal e_b", comp(&log.error, 2, 1e3), 2));
    }
    dev.push(Series::dashed("|x − x_ref|", whole, 7));
    let err = Panel {
        title: format!("{name} — {label}: deviation of the tool from the reference, path frame"),
        x_label: "time [s]".into(),
        y_label: "[mm]".into(),
        series: dev,
    };
    // The tool axis against the held one, where the law holds an orientation.
    let orientation = (log.orientation_error_deg.len() == log.cycles()).then(|| Panel {
        title: format!("{name} — {label}: tool axis against the held axis (the surface normal on a surface)"),
        x_label: "time [s]".into(),
        y_label: "[deg]".into(),
        series: vec![Series::line(
            "orientation error",
            (0..log.cycles()).map(|k| (t[k], log.orientation_error_deg[k])).collect(),
            0,
        )],
    });
    // The contact figure only where there is contact; the deviation alone otherwise.
    let touched = log.force.iter().any(|f| *f != 0.0);
    let mut panels = if touched { vec![force, err] } else { vec![err] };
    panels.extend(orientation);
    let p = dir.join(if touched { "sim_contact.png" } else { "sim_deviation.png" });
    write_png(&p, &panels, 900)?;
    let path = p;
    files.push(path.display().to_string());

    // Tool path in its plane (a planar task's arm plane), or a 3D path from above and from the
    // side; equal scales on both axes.
    let views: Vec<(Vector3<f64>, Vector3<f64>, String)> = match task.arm_plane {
        Some([e1, e2]) => vec![(e1, e2, "arm plane".into())],
        None => match task.frame_normal {
            Some(FrameNormal::InPlane(p)) if curve_in_plane(log, &p) => {
                let (u, v) = plot_axes(Some(FrameNormal::InPlane(p)));
                vec![(u, v, "path plane".into())]
            }
            _ => vec![
                (Vector3::x(), Vector3::y(), "from above (x–y)".into()),
                (Vector3::x(), Vector3::z(), "from the side (x–z)".into()),
            ],
        },
    };
    let axis_name = |a: &Vector3<f64>| {
        let names = [(Vector3::x(), "x"), (Vector3::y(), "y"), (Vector3::z(), "z")];
        names
            .iter()
            .find_map(|(w, n)| {
                if (a - w).norm() < 1e-9 {
                    Some(format!("{n} [m]"))
                } else if (a + w).norm() < 1e-9 {
                    Some(format!("−{n} [m]"))
                } else {
                    None
                }
            })
            .unwrap_or_else(|| format!("along ({:.2}, {:.2}, {:.2}) [m]", a.x, a.y, a.z))
    };
    let surfaces = environment(task).0.surfaces;
    let mut panels = Vec::new();
    for (u, v, what) in views {
        let proj = |arr: &[f64]| {
            (0..log.cycles())
                .map(|k| {
                    let p = Vector3::new(arr[3 * k], arr[3 * k + 1], arr[3 * k + 2]);
                    (p.dot(&u), p.dot(&v))
                })
                .collect::<Vec<_>>()
        };
        let tool = proj(&log.tool);
        let mut series =
            vec![Series::line("tool", tool.clone(), 0), Series::dashed("reference", proj(&log.reference), 1)];
        let normal = u.cross(&v);
        if let Some(first) = tool.first() {
            let extent = tool.iter().fold(0.0f64, |m, (a, b)| m.max((a - first.0).hypot(b - first.1))).max(0.1);
            let c = u * first.0 + v * first.1;
            let line = |o: Vector3<f64>, dir: Vector3<f64>| {
                let (a, b) = (o - dir * 1.2 * extent, o + dir * 1.2 * extent);
                vec![(a.dot(&u), a.dot(&v)), (b.dot(&u), b.dot(&v))]
            };
            let circle = |o: Vector3<f64>, r: f64| {
                (0..=96)
                    .map(|k| {
                        let a = std::f64::consts::TAU * k as f64 / 96.0;
                        (o.dot(&u) + r * a.cos(), o.dot(&v) + r * a.sin())
                    })
                    .collect::<Vec<_>>()
            };
            let mut traces = Vec::new();
            for sf in &surfaces {
                match sf.shape {
                    // A plane seen edge-on in this view: its trace, a line through the view's plane.
                    Shape::Plane { point, normal: n } => {
                        let dir = normal.cross(&n);
                        if dir.norm() > 1e-9 {
                            let dir = dir.normalize();
                            traces.push(line(point + dir * (c - point).dot(&dir), dir));
                        }
                    }
                    // A ball's outline.
                    Shape::Sphere { center, radius } => traces.push(circle(center, radius)),
                    // A cylinder seen along its axis: a circle; across it: its two edges.
                    Shape::Cylinder { point, axis, radius } => {
                        if axis.cross(&normal).norm() < 1e-9 {
                            traces.push(circle(point, radius));
                        } else if axis.dot(&normal).abs() < 1e-9 {
                            let side = normal.cross(&axis).normalize() * radius;
                            let o = point + axis * (c - point).dot(&axis);
                            traces.push(line(o + side, axis));
                            traces.push(line(o - side, axis));
                        }
                    }
                }
            }
            for (w, t) in traces.into_iter().enumerate() {
                series.push(Series::dashed(if w == 0 { "surface" } else { "" }, t, 7));
            }
        }
        panels.push(Panel {
            title: format!("{name} — {label}: tool path, {what}"),
            x_label: axis_name(&u),
            y_label: axis_name(&v),
            series,
        });
    }
    let path = dir.join("sim_path.png");
    write_png_equal(&path, &panels, 700)?;
    files.push(path.display().to_string());
    if let Some(d) = robust {
        // Cahill's phase plane: the run, the worst-case controllable region's boundary, the
        // model plan and its maximum-velocity curve.
        let c = &d.cwc;
        let cwc: Vec<(f64, f64)> = c.sd.iter().enumerate().map(|(k, v)| (c.s0 + k as f64 * c.ds, *v)).collect();
        let mid = |k: usize| 0.5 * (plan.s[k] + plan.s[k + 1]);
        let top = cwc.iter().fold(0.0f64, |m, p| m.max(p.1)) * 1.5;
        let mvc: Vec<(f64, f64)> = (0..plan.mvc.len())
            .filter(|k| plan.mvc[*k].is_finite() && plan.mvc[*k].sqrt() < top)
            .map(|k| (mid(k), plan.mvc[k].sqrt()))
            .collect();
        let plan_curve: Vec<(f64, f64)> = plan.s.iter().zip(&plan.b).map(|(s, b)| (*s, b.max(0.0).sqrt())).collect();
        let run: Vec<(f64, f64)> = log.sigma.iter().zip(&log.sigma_d).map(|(a, b)| (*a, *b)).collect();
        let panel = Panel {
            title: format!("{name} — {label}: phase plane (ε = {} mrad)", 1e3 * d.settings.tolerance_rad),
            x_label: "σ [m]".into(),
            y_label: "dσ/dt [m/s]".into(),
            series: vec![
                Series::line("run dσ/dt (σ)", run, 0),
                Series::dashed("C_wc boundary (reduced limits)", cwc, 3),
                Series::dashed("model plan", plan_curve, 7),
                Series::dashed("maximum-velocity curve (model)", mvc, 2),
            ],
        };
        let path = dir.join("sim_phase.png");
        write_png(&path, &[panel], 1000)?;
        files.push(path.display().to_string());
    }
    Ok(files)
}

/// Whether the logged tool path stays within 1 mm of the plane through its start ⟂ `p`.
fn curve_in_plane(log: &SimLog, p: &Vector3<f64>) -> bool {
    let Some(x0) = log.reference.get(..3).map(|x| Vector3::new(x[0], x[1], x[2])) else { return true };
    let n = p.normalize();
    (0..log.cycles()).all(|k| {
        let x = Vector3::new(log.reference[3 * k], log.reference[3 * k + 1], log.reference[3 * k + 2]);
        (x - x0).dot(&n).abs() < 1e-3
    })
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
