//! The task file: one TOML format read by every command (`plan`, `simulate`, `serve`, …).
//!
//! A task names the robot model (and how the simulated plant deviates from it), the path,
//! the limits, the offline planner's settings and — for the closed-loop commands — the
//! contact environment, impedance gains, controller settings and rates. Paths in the file
//! are relative to the file. [`Task::from_file`] parses ([`schema`], [`controller`]), validates ([`validate`]:
//! errors name the field, every size has an upper bound) and builds the model and the joint
//! path ([`build`]); the README documents every field. Turning sections into the
//! controllers' settings is [`crate::setup`]'s work.

pub mod build;
pub mod controller;
pub mod schema;
pub mod validate;

pub use crate::plan::Limits;
pub use schema::*;

use crate::model::{parse_urdf, read_capped, Friction, ModelError, ModelStore, RobotModel};
use crate::path::{Curve, FrameNormal, JointPath, PathError};
use crate::plan::PlanSettings;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use validate::{FieldError, MAX_TASK_BYTES};

/// Why a task could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// TOML syntax or an unknown/mistyped field.
    #[error("{file}: {detail}")]
    Syntax {
        /// The file.
        file: String,
        /// The parser's message (it names the key and line).
        detail: String,
    },
    /// A field has an invalid value.
    #[error("{file}: field `{field}`: {detail}")]
    Field {
        /// The file.
        file: String,
        /// Dotted field name, e.g. `limits.torque`.
        field: String,
        /// What is wrong.
        detail: String,
    },
    /// The model file is bad.
    #[error("{0}")]
    Model(#[from] ModelError),
    /// The path cannot be built on this robot.
    #[error("{file}: field `path`: {source}")]
    Path {
        /// The file.
        file: String,
        /// Why.
        source: PathError,
    },
}

/// Where a task's `model.urdf` is looked up.
#[derive(Debug, Clone, Copy)]
pub enum ModelSource<'a> {
    /// A file path, relative ones against this folder (the task file's): local use.
    Files(&'a Path),
    /// A name in a model store, nothing else (a task from the network).
    Store(&'a ModelStore),
}

/// A loaded, validated task.
#[derive(Debug, Clone)]
pub struct Task {
    /// Task name (the file stem if not given).
    pub name: String,
    /// Where it was read from.
    pub file: PathBuf,
    /// The file's contents.
    pub raw: TaskFile,
    /// The controller's model.
    pub model: Arc<RobotModel>,
    /// The joint path `q(s)`.
    pub path: Arc<dyn JointPath>,
    /// The Cartesian curve when the path is Cartesian.
    pub curve: Option<Curve>,
    /// The frame normal of a Cartesian path.
    pub frame_normal: Option<FrameNormal>,
    /// A planar task's arm plane: its two in-plane axes `e1`, `e2` (world frame; `path.plane`,
    /// or normal to the first joint axis at `q_init`, `e1` the world x axis where it lies in the
    /// plane). Two-entry forces on the wire are components along them.
    pub arm_plane: Option<[nalgebra::Vector3<f64>; 2]>,
    /// Resolved limits.
    pub limits: Limits,
    /// The controller's model is the URDF's × this (`model.identified`; 1 without).
    pub identified_scale: f64,
}

impl Task {
    /// Reads and validates a task file.
    ///
    /// # Errors
    /// [`TaskError`] naming the file and the field.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, TaskError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = read_capped(path, MAX_TASK_BYTES).map_err(|source| TaskError::Io { file: file.clone(), source })?;
        let base = path.parent().unwrap_or(Path::new("."));
        Self::from_toml(&text, &file, base)
    }

    /// Parses task TOML text; `file` names it in errors and `base` resolves relative paths.
    ///
    /// # Errors
    /// [`TaskError`] naming the file and the field.
    pub fn from_toml(text: &str, file: &str, base: &Path) -> Result<Self, TaskError> {
        Self::from_toml_in(text, file, &ModelSource::Files(base))
    }

    /// Parses task TOML text whose model comes from `models`: a local file path
    /// ([`ModelSource::Files`]) or a name in a [`ModelStore`] (a task from the network).
    ///
    /// # Errors
    /// [`TaskError`] naming the file and the field.
    pub fn from_toml_in(text: &str, file: &str, models: &ModelSource) -> Result<Self, TaskError> {
        let raw: TaskFile =
            toml::from_str(text).map_err(|e| TaskError::Syntax { file: file.into(), detail: e.to_string() })?;
        let field = |e: FieldError| TaskError::Field { file: file.into(), field: e.field, detail: e.detail };
        if !(raw.model.mass_scale.is_finite() && raw.model.mass_scale > 0.0) {
            return Err(field(FieldError::new(
                "model.mass_scale",
                format!("must be positive, got {}", raw.model.mass_scale),
            )));
        }
        let tool = raw.model.tool_link.as_deref();
        let identified = identified_scale(&raw, models).map_err(|(f, d)| field(FieldError::new(f, d)))?;
        let urdf_model = match models {
            ModelSource::Files(base) => {
                let urdf =
                    if raw.model.urdf.is_absolute() { raw.model.urdf.clone() } else { base.join(&raw.model.urdf) };
                RobotModel::from_urdf_file_with_tool(&urdf, tool)?
            }
            ModelSource::Store(store) => {
                let (text, name) = store.read(&raw.model.urdf)?;
                parse_urdf(&text, &name, tool)?
            }
        };
        let model = Arc::new(if identified == 1.0 { urdf_model } else { urdf_model.with_mass_scale(identified) });
        validate::model_section(&raw, model.n_dof()).map_err(field)?;
        let limits = validate::resolve_limits(&raw.limits, &model).map_err(field)?;
        validate::planner(&raw.planner).map_err(field)?;
        validate::rest(&raw).map_err(field)?;
        let built = build::joint_path(&model, &raw.path).map_err(|e| match e {
            build::BuildError::Field(e) => field(e),
            build::BuildError::Path(source) => TaskError::Path { file: file.into(), source },
        })?;
        let name = raw.name.clone().unwrap_or_else(|| {
            Path::new(file).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "task".into())
        });
        Ok(Self {
            name,
            file: PathBuf::from(file),
            raw,
            model,
            path: built.path,
            curve: built.curve,
            frame_normal: built.frame_normal,
            arm_plane: built.arm_plane,
            limits,
            identified_scale: identified,
        })
    }

    /// The planner settings of the file.
    pub fn plan_settings(&self) -> PlanSettings {
        let p = &self.raw.planner;
        PlanSettings {
            method: p.method,
            grid: p.grid,
            gamma_energy: p.gamma_energy,
            gamma_rate: p.gamma_rate,
            start_speed: p.start_speed,
            end_speed: p.end_speed,
            adapt_grid: p.adapt_grid,
            socp_solver: p.socp_solver,
            profile: p.profile,
        }
    }

    /// The limits the offline plan uses: the task's, torques scaled by `planner.torque_fraction`.
    pub fn plan_limits(&self) -> Limits {
        let mut l = self.limits.clone();
        l.torque.iter_mut().for_each(|t| *t *= self.raw.planner.torque_fraction);
        l
    }

    /// The simulated plant: the URDF's model with the task's deviations (masses, friction) —
    /// independent of an identified controller model.
    pub fn plant_model(&self) -> RobotModel {
        let m = self.model.with_mass_scale(self.raw.model.mass_scale / self.identified_scale);
        let mut friction: Vec<Friction> = m.joints.iter().map(|j| j.friction).collect();
        if let Some(v) = &self.raw.model.plant_viscous {
            friction.iter_mut().zip(v).for_each(|(f, v)| f.viscous = *v);
        }
        if let Some(c) = &self.raw.model.plant_coulomb {
            friction.iter_mut().zip(c).for_each(|(f, c)| f.coulomb = *c);
        }
        m.with_friction(&friction)
    }

    /// The control period `1 / rates.control_hz` \[s\].
    pub fn period(&self) -> f64 {
        1.0 / self.raw.rates.control_hz
    }
}

/// The identified mass scale of the controller's model (`model.identified`, a local `identify`
/// report, or `model.identified_mass_scale`); 1 without either.
fn identified_scale(raw: &TaskFile, models: &ModelSource) -> Result<f64, (&'static str, String)> {
    let range = |f: &'static str, v: f64| {
        if v.is_finite() && (0.1..=10.0).contains(&v) {
            Ok(v)
        } else {
            Err((f, format!("the identified mass scale must be within [0.1, 10], got {v}")))
        }
    };
    match (&raw.model.identified, raw.model.identified_mass_scale) {
        (Some(_), Some(_)) => {
            Err(("model.identified", "give either the report or `identified_mass_scale`, not both".into()))
        }
        (None, Some(v)) => range("model.identified_mass_scale", v),
        (None, None) => Ok(1.0),
        (Some(file), None) => {
            let ModelSource::Files(base) = models else {
                return Err((
                    "model.identified",
                    "a task from the network may not name a file; send `model.identified_mass_scale` instead".into(),
                ));
            };
            let path = if file.is_absolute() { file.clone() } else { base.join(file) };
            let text =
                read_capped(&path, 1 << 20).map_err(|e| ("model.identified", format!("{}: {e}", path.display())))?;
            let v: serde_json::Value = serde_json::from_str(&text)
                .map_err(|e| ("model.identified", format!("{}: not an identify report: {e}", path.display())))?;
            let scale = v["mass_scale_identified"].as_f64().ok_or((
                "model.identified",
                format!("{}: no `mass_scale_identified` (write it with `pathvel identify --out DIR`)", path.display()),
            ))?;
            range("model.identified", scale)
        }
    }
}
