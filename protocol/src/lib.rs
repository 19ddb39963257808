//! Wire protocol between the ground station and the drones, and among the
//! drones, of the swarm formation planner.
//!
//! Everything that crosses a radio goes through this crate. Frames are
//! genuine MAVLink 2 frames (start byte 0xFD, CRC-16/MCRF4XX with a
//! per-message CRC_EXTRA, optional MAVLink 2 signature) whose payloads are a
//! protocol-version byte followed by a postcard body, under a private range
//! of message ids; `docs/protocol.md` has the byte layouts and the reasons.
//!
//! Layers, bottom up:
//! - [`crc`], [`frame`], [`sign`]: checksums, frame layout and [`Encoder`],
//!   MAVLink 2 signing and the replay guard;
//! - [`capacity`]: the build's capacity profile (how many drones and
//!   waypoints every buffer holds), what the wire can carry, and the sizes
//!   of the uplink's word layout;
//! - [`bits`]: the drone and message bit sets;
//! - [`messages`]: the catalogue, with stable ids and compile-time maximum sizes;
//! - [`decode`]: the streaming [`Decoder`];
//! - [`plan`], [`uplink`]: the per-drone plan, its chunked uplink
//!   ([`PlanUplink`]) and reassembly ([`PlanAssembler`]);
//! - [`negotiation`]: splitting and reassembling time-reallocation proposals.
//!
//! Contracts: no heap and no `unsafe`; every buffer is either inside a
//! fixed-size type or handed in by the caller; time and keys are always
//! passed in. Decoding untrusted bytes never panics, and a plan is handed out
//! only once complete and valid.
//!
//! # Example
//!
//! The ground uplinks a plan over a signed link; the drone decodes the
//! frames and reassembles the plan.
//!
//! ```
//! use protocol::{Decoder, DronePlan, Encoder, PlanAssembler, PlanUplink, SigningKey, Timestamp, MAX_FRAME_LEN};
//!
//! let key = SigningKey::new([7; 32]); // from configuration, never compiled in
//! let mut plan = DronePlan::zeroed();
//! plan.plan_id = 1;
//! plan.n_waypoints = 2;
//! plan.n_drones = 1;
//! plan.dt = 0.4;
//! plan.params.v_max = 4.0;
//! plan.params.a_max = 0.4;
//! plan.params.v_ref = 3.5;
//! plan.params.stretch_factor = 1.0001;
//!
//! // Ground: system id 255, uplink to the drone with system id 3.
//! let uplink = PlanUplink::new(&plan, 3).expect("valid plan");
//! let mut ground = Encoder::with_signing(255, 190, key.clone(), 0);
//! let mut air = Vec::new();
//! for i in uplink.to_send(None) {
//!     let mut frame = [0u8; MAX_FRAME_LEN];
//!     let now = Timestamp::from_ticks(1_000 + i as u64);
//!     let n = ground.encode(&uplink.message(i).unwrap(), now, &mut frame).unwrap();
//!     air.extend_from_slice(&frame[..n]);
//! }
//!
//! // Drone.
//! let mut decoder = Decoder::with_key(key);
//! let mut assembler = PlanAssembler::new(3);
//! for event in decoder.feed(&air) {
//!     let frame = event.expect("genuine frame");
//!     assembler.handle(&frame.message).expect("consistent plan");
//! }
//! assert_eq!(assembler.plan(), Some(&plan));
//! let ack = assembler.ack().unwrap(); // sent back; the ground then resends nothing
//! assert!(uplink.to_send(Some(&ack)).is_empty());
//! ```

#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod bits;
pub mod capacity;
pub mod crc;
pub mod decode;
pub mod frame;
pub mod messages;
pub mod negotiation;
pub mod plan;
pub mod sign;
pub mod uplink;

// The root defines nothing of its own: every item lives in the layer it
// belongs to and is re-exported here, so no module depends on the root.
pub use bits::{DroneMask, MessageMask};
pub use capacity::{Capacity, MAX_DRONES, MAX_WAYPOINTS};
pub use decode::{DecodeError, Decoder, Frame, Frames, SignatureInfo};
pub use frame::{EncodeError, Encoder, MAX_FRAME_LEN, MAX_PAYLOAD_LEN};
pub use messages::{
    AckStatus, Command, CommandAction, Commit, DroneState, Heartbeat, Message, MessageId, PlanAck,
    PlanChunk, PlanHeader, Proposal, ProposalAck, Refusal, PROTOCOL_VERSION,
};
pub use negotiation::{split_proposal, ProposalMeta};
pub use plan::{DronePlan, PlanError, QpParams};
pub use sign::{ReplayError, ReplayGuard, SigningKey, Timestamp};
pub use uplink::{PlanAssembler, PlanUplink};
