//! Software in the loop: fly the whole swarm on one machine.
//!
//! `sitl run` plans on the ground ([`plans`]), uplinks every drone's plan in
//! `protocol` frames over a seeded simulated network ([`net`]), runs the
//! real onboard node (`onboard::OnboardNode`) per drone on its own thread
//! ([`onboard_node`], [`drone`]), feeds each
//! instance's MAVLink setpoints to a simulated autopilot ([`autopilot`]),
//! records what every drone flew, measures it ([`metrics`]) and writes
//! `flight.json` ([`flight`]), `report.html` ([`report`]) and `flight.mcap`
//! for Foxglove ([`mcap_file`]).
//! [`runner`] ties it together: [`options`] say how to run, [`ground_station`]
//! runs `ground::station`'s ground station and [`fleet`] the autopilots the
//! same way in both modes, [`phases`] logs the progress and [`result`] is
//! what a run produced. `--processes`
//! runs the real `onboard` binary per drone instead ([`process`]), the same
//! network between them as a UDP relay ([`relay`]). `sitl compare` flies
//! our method against the basic MILP and two online baselines ([`compare`]). [`sim`] is the
//! simulated world beyond the ideal point mass (a PX4-like multicopter,
//! wind, estimate noise, faults); `sitl sweep` ([`sweep`]) flies one plan
//! in many seeded worlds and reports a success rate. `sitl bench --scale`
//! ([`scale`]) times every stage over swarm sizes and horizons.

pub mod autopilot;
pub mod cli;
pub mod compare;
pub mod drone;
pub mod fleet;
pub mod flight;
pub mod ground_station;
pub mod mav;
pub mod mcap_file;
pub mod metrics;
pub mod net;
pub mod onboard_node;
pub mod options;
pub mod phases;
pub mod plans;
pub mod process;
pub mod relay;
pub mod report;
pub mod result;
pub mod runner;
pub mod scale;
pub mod sim;
pub mod sweep;
pub mod trajectory;
