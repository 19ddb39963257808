//! Ground station of the swarm planner.
//!
//! The pipeline, in the order data flows: [`scenario`] files are read and
//! validated; [`milp`] plans the virtual leader on HiGHS; [`verify`] checks the
//! result independently; [`corridor`] computes the safe corridor; the
//! [`formation`] search and schedule fit the swarm through it; [`plan`] and
//! [`svg`] write what a user and the drones receive. [`pipeline`] ties the
//! steps together for the CLI. [`station`] is the runtime that uplinks the
//! plan to the drones, launches them and watches the flight.

pub mod budget;
pub mod corridor;
pub mod fly;
pub mod formation;
pub mod geometry;
pub mod long_corridor;
pub mod margin;
pub mod milp;
pub mod pillars;
pub mod pipeline;
pub mod plan;
pub mod rng;
pub mod scenario;
pub mod station;
pub mod svg;
pub mod uplink;
pub mod verify;
