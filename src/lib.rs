//! # pathvel — predictive path-velocity control of robot manipulators
//!
//! A robot follows a geometric path under Cartesian impedance control; pathvel decides,
//! every control cycle, how fast to move along the path. This crate is the library
//! behind the `pathvel` command. The mathematics is restated in one notation in
//! `FORMULATION.md` (shared design notes); each module names the section it implements.
//!
//! * [`model`] — URDF → immutable serial-chain [`model::RobotModel`] (§1).
//! * [`dynamics`] — RNEA, CRBA, bias, gravity, friction, forward dynamics, tool
//!   kinematics, Jacobian and `J̇q̇` on a preallocated [`dynamics::Workspace`] (§1).
//! * [`path`] — joint splines (identical to scipy's `CubicSpline`), Cartesian tool
//!   paths parameterised by arc length, inverse kinematics and the path frame (§2, §5).
//! * [`plan`] — offline time-optimal planning: Verscheure's SOCP (Clarabel), TOPP-RA
//!   reachability and Bobrow shooting (§3–4).
//! * [`impedance`] — Cartesian impedance control in the rotating path frame and its affine
//!   form `τ = β1 σ̈ + β2` (§5).
//! * [`pvc`] — instantaneous path velocity control: σ̈ bounds, inadmissible limits (§6).
//! * [`mpc`] — predictive PVC: sequential QP on OSQP over a horizon of the closed-loop
//!   impedance dynamics (§7).
//! * [`control`] — the per-cycle interface of every path-velocity controller.
//! * [`sim`] — the embedded simulator: true robot, contact walls, sensors, closed loop (§8).
//! * [`task`] — the TOML task file every command reads.
//! * [`transport`] — the Zenoh service, its wire contract and the simulator client.
//! * [`report`] — the values `pathvel dynamics` prints; [`commands`] — the CLI verbs' work;
//!   [`plot`] — PNG figures.

pub mod commands;
pub mod control;
pub mod dynamics;
pub mod impedance;
pub mod model;
pub mod mpc;
pub mod path;
pub mod plan;
pub mod plot;
pub mod pvc;
pub mod report;
pub mod robust;
pub mod sim;
pub mod task;
pub mod transport;
