//! # pathvel — predictive path-velocity control of robot manipulators
//!
//! A robot follows a geometric path under Cartesian impedance control; pathvel decides,
//! every control cycle, how fast to move along the path. This crate is the library
//! behind the `pathvel` command. The mathematics as implemented is in the repository's
//! `docs/mathematics.md`; each module names the section it implements.
//!
//! The modules form layers; each uses only the ones above it:
//!
//! | layer | modules |
//! |---|---|
//! | robot | [`model`] (URDF → immutable [`model::RobotModel`]), [`dynamics`] (RNEA, CRBA, kinematics on a [`dynamics::Workspace`]) |
//! | geometry | [`path`] (joint splines, Cartesian curves, IK, the path frame) |
//! | offline planning | [`plan`] (Verscheure's SOCP on Clarabel, TOPP-RA reachability, Bobrow shooting) |
//! | robot-side law and world | [`impedance`] (`τ = β1 σ̈ + β2`), [`environment`] (contact walls) |
//! | control interface | [`control`] (`Measured`, `Bounds`, `Command`, `PathController`, `AffineLaw`) |
//! | controllers | [`pvc`] (instantaneous), [`mpc`] (predictive, OSQP), [`robust`] (Cahill) |
//! | simulation | [`sim`] (the true robot behind a `Plant` trait, the closed loop), [`identify`] (experiments and fit) |
//! | set-up | [`task`] (the TOML task file), [`setup`] (task → plan, law, plant, controller: the one factory) |
//! | edges | [`transport`] (Zenoh service and client), [`commands`] (CLI verbs), [`output`] (CSV, PNG, tables) |

pub mod commands;
pub mod control;
pub mod dynamics;
pub mod environment;
pub mod identify;
pub mod impedance;
pub mod model;
pub mod mpc;
pub mod output;
pub mod path;
pub mod plan;
pub mod pvc;
pub mod robust;
pub mod setup;
pub mod sim;
pub mod task;
pub mod transport;
