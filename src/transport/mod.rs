//! The Zenoh service and its simulator client: the wire contract ([`wire`]), robot ownership
//! ([`auth`]), one robot's
//! session ([`session`]), the Zenoh edge of `pathvel serve` ([`service`]) and the lock-step
//! remote controller the simulator client uses ([`client`]).

pub mod auth;
pub mod client;
pub mod service;
pub mod session;
pub mod wire;
