//! Onboard core of the swarm planner: what runs on each drone.
//!
//! The core is `no_std` without `alloc`: every buffer has a named capacity,
//! time is passed in by the caller, and nothing here owns a clock, a socket
//! or a random generator. The `std` feature adds the host build.
//!
//! Math that the ground station needs too (the leader interpolation and the
//! Frenet map, segment geometry) lives here once and is used by both sides.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

/// Largest number of leader waypoints a plan may have, and largest number
/// of drones in a formation: this build's capacity profile, defined once in
/// [`protocol::capacity`] (16 × 64 by default, 64 × 512 with `std`, which
/// enables `protocol/capacity-host`). Every buffer of the core is sized from
/// them.
pub use protocol::{MAX_DRONES, MAX_WAYPOINTS};

pub mod frenet;
pub mod geometry;
#[cfg(feature = "std")]
pub mod host;
pub mod mavlink_out;
pub mod monitor;
pub mod negotiation;
pub mod node;
pub mod qp;
pub mod reception;
pub mod setpoint;
pub mod stretch;
pub mod time;
pub mod timeline;
pub mod vec3;

pub use node::{Node, NodeConfig, OnboardNode, Output};
pub use time::{Duration, Instant};

#[cfg(test)]
mod radio_limits;
