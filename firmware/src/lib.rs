//! The onboard node on a microcontroller image, and the same replay on the
//! host.
//!
//! [`script`] is the recorded input (what drone 0's radio received during
//! a recorded run of the paper corridor, then corrupted frames);
//! [`session`] is one drone's real `onboard` node with its signed link;
//! [`replay`] steps that session over the script and prints a report:
//! QP status, iterations, objective, hashes of the waypoints, the committed
//! intervals, the first setpoints and every frame the node sent, and the
//! link's rejections; [`resolve`] then re-solves the flying node's QP
//! with the in-flight path (the f32 ADMM). `src/main.rs` runs it on a Cortex-M4F image (QEMU
//! `netduinoplus2`, semihosting) and on the host; `.ci/qemu-onboard`
//! compares the two reports.
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod replay;
pub mod resolve;
pub mod script;
pub mod session;

/// The recorded paper-corridor session (`tests/recording.rs` writes it).
pub const PAPER_CORRIDOR: &[u8] = include_bytes!("../data/paper-corridor.replay");
