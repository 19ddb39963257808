//! MAVLink output to the autopilot: setpoints as SET_POSITION_TARGET_LOCAL_NED,
//! a HEARTBEAT at 1 Hz, and a land command on abort (`docs/mavlink.md`).
//!
//! Split: the core always produces the *numbers* ([`PositionTargetNed`]:
//! ENU → NED, the autopilot's local origin, the explicit `type_mask` and
//! frame, yaw). The *bytes* come from the `mavlink` crate's `common` dialect
//! in `MavlinkEncoder`, in the host build (`std`) or, without `std`, with
//! the `mavlink-embedded` feature (the crate's `embedded` flavour), so a companion MCU can encode on
//! target, and the host build (`std`) turns it on. The bare core leaves it
//! out because the generated dialect costs ~30 s of build time on 2 cores
//! for every configuration that compiles it.

use crate::setpoint::Setpoint;

/// `MAV_FRAME_LOCAL_NED`.
pub const MAV_FRAME_LOCAL_NED: u8 = 1;
/// `MAV_COMP_ID_ONBOARD_COMPUTER`: our component id on the vehicle.
pub const MAV_COMP_ID_ONBOARD_COMPUTER: u8 = 191;
/// `MAV_COMP_ID_AUTOPILOT1`: the flight controller.
pub const MAV_COMP_ID_AUTOPILOT1: u8 = 1;

/// `POSITION_TARGET_TYPEMASK` bits.
pub mod type_mask {
    /// Ignore x / y / z position.
    pub const X_IGNORE: u16 = 1;
    /// Ignore y position.
    pub const Y_IGNORE: u16 = 2;
    /// Ignore z position.
    pub const Z_IGNORE: u16 = 4;
    /// Ignore x velocity.
    pub const VX_IGNORE: u16 = 8;
    /// Ignore y velocity.
    pub const VY_IGNORE: u16 = 16;
    /// Ignore z velocity.
    pub const VZ_IGNORE: u16 = 32;
    /// Ignore x acceleration.
    pub const AX_IGNORE: u16 = 64;
    /// Ignore y acceleration.
    pub const AY_IGNORE: u16 = 128;
    /// Ignore z acceleration.
    pub const AZ_IGNORE: u16 = 256;
    /// Acceleration fields are forces (never set by us).
    pub const FORCE_SET: u16 = 512;
    /// Ignore yaw.
    pub const YAW_IGNORE: u16 = 1024;
    /// Ignore yaw rate.
    pub const YAW_RATE_IGNORE: u16 = 2048;

    /// What we send: position, velocity and acceleration on all three axes
    /// and an absolute yaw are used; only the yaw rate is ignored. 0x0800.
    pub const SETPOINT: u16 = YAW_RATE_IGNORE;
}

/// Where the autopilot's local frame is and how the drone is pointed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutopilotFrame {
    /// The autopilot's local origin (EKF origin) in plan ENU coordinates, m;
    /// subtracted before the axis swap.
    pub origin_enu: [f64; 3],
    /// Heading to hold, NED yaw in rad (0 = north, clockwise positive).
    pub yaw: f32,
}

impl Default for AutopilotFrame {
    fn default() -> Self {
        AutopilotFrame {
            origin_enu: [0.0; 3],
            yaw: 0.0,
        }
    }
}

/// SET_POSITION_TARGET_LOCAL_NED's numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionTargetNed {
    /// ms since this computer's boot (wraps).
    pub time_boot_ms: u32,
    /// North, east, down position, m.
    pub position: [f32; 3],
    /// North, east, down velocity, m/s.
    pub velocity: [f32; 3],
    /// North, east, down acceleration, m/s².
    pub acceleration: [f32; 3],
    /// Yaw, rad.
    pub yaw: f32,
    /// Yaw rate, rad/s (ignored per `type_mask`).
    pub yaw_rate: f32,
    /// `POSITION_TARGET_TYPEMASK`.
    pub type_mask: u16,
    /// `MAV_FRAME`.
    pub coordinate_frame: u8,
}

/// ENU (x east, y north, z up) → NED (x north, y east, z down).
pub fn enu_to_ned(v: [f64; 3]) -> [f32; 3] {
    [v[1] as f32, v[0] as f32, -v[2] as f32]
}

/// NED yaw of a horizontal ENU direction (0 = north, π/2 = east).
pub fn ned_yaw_of_enu(v: [f64; 3]) -> f32 {
    libm::atan2(v[0], v[1]) as f32
}

impl PositionTargetNed {
    /// The setpoint in the autopilot's local NED frame.
    pub fn from_setpoint(sp: &Setpoint, frame: &AutopilotFrame, time_boot_ms: u32) -> Self {
        let o = frame.origin_enu;
        let p = [
            sp.position[0] - o[0],
            sp.position[1] - o[1],
            sp.position[2] - o[2],
        ];
        PositionTargetNed {
            time_boot_ms,
            position: enu_to_ned(p),
            velocity: enu_to_ned(sp.velocity),
            acceleration: enu_to_ned(sp.acceleration),
            yaw: frame.yaw,
            yaw_rate: 0.0,
            type_mask: type_mask::SETPOINT,
            coordinate_frame: MAV_FRAME_LOCAL_NED,
        }
    }
}

/// What the companion's HEARTBEAT says (MAV_STATE).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CompanionStatus {
    /// Waiting, planning, negotiating or ready: `MAV_STATE_STANDBY`.
    Standby,
    /// Streaming a trajectory or holding: `MAV_STATE_ACTIVE`.
    Active,
    /// Error or abort: `MAV_STATE_CRITICAL`.
    Critical,
}

#[cfg(any(feature = "std", feature = "mavlink-embedded"))]
pub use encoder::{MavlinkEncoder, MAVLINK_MAX_FRAME};

#[cfg(any(feature = "std", feature = "mavlink-embedded"))]
mod encoder {
    use super::{CompanionStatus, PositionTargetNed, MAV_COMP_ID_ONBOARD_COMPUTER};
    use mavlink::dialects::common::{
        MavAutopilot, MavCmd, MavFrame, MavMessage, MavModeFlag, MavState, MavType,
        PositionTargetTypemask, COMMAND_LONG_DATA, HEARTBEAT_DATA,
        SET_POSITION_TARGET_LOCAL_NED_DATA,
    };
    use mavlink::{MAVLinkV2MessageRaw, MavHeader};

    /// Longest MAVLink 2 frame.
    pub const MAVLINK_MAX_FRAME: usize = 280;

    /// Frames MAVLink 2 messages of the companion computer (its own
    /// sequence numbers), addressed to one autopilot.
    #[derive(Debug, Clone)]
    pub struct MavlinkEncoder {
        /// Our system id: the vehicle's (u8, so ≤ 255 by type).
        pub system_id: u8,
        /// Our component id (default `MAV_COMP_ID_ONBOARD_COMPUTER`).
        pub component_id: u8,
        /// The autopilot's system id.
        pub target_system: u8,
        /// The autopilot's component id.
        pub target_component: u8,
        seq: u8,
    }

    impl MavlinkEncoder {
        /// An encoder for the companion of vehicle `system_id`, talking to
        /// its autopilot (component 1).
        pub const fn new(system_id: u8) -> Self {
            MavlinkEncoder {
                system_id,
                component_id: MAV_COMP_ID_ONBOARD_COMPUTER,
                target_system: system_id,
                target_component: super::MAV_COMP_ID_AUTOPILOT1,
                seq: 0,
            }
        }

        fn frame(&mut self, msg: &MavMessage, out: &mut [u8; MAVLINK_MAX_FRAME]) -> usize {
            let header = MavHeader {
                // A u8 widened: never sets the 32-bit system id flag.
                system_id: u32::from(self.system_id),
                component_id: self.component_id,
                sequence: self.seq,
            };
            self.seq = self.seq.wrapping_add(1);
            let mut raw = MAVLinkV2MessageRaw::new();
            raw.serialize_message(header, msg);
            let bytes = raw.raw_bytes();
            out[..bytes.len()].copy_from_slice(bytes);
            bytes.len()
        }

        /// SET_POSITION_TARGET_LOCAL_NED.
        pub fn setpoint(
            &mut self,
            t: &PositionTargetNed,
            out: &mut [u8; MAVLINK_MAX_FRAME],
        ) -> usize {
            // `coordinate_frame` is always MAV_FRAME_LOCAL_NED (the only
            // frame `PositionTargetNed::from_setpoint` produces).
            let frame = MavFrame::MAV_FRAME_LOCAL_NED;
            let msg =
                MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
                    time_boot_ms: t.time_boot_ms,
                    x: t.position[0],
                    y: t.position[1],
                    z: t.position[2],
                    vx: t.velocity[0],
                    vy: t.velocity[1],
                    vz: t.velocity[2],
                    afx: t.acceleration[0],
                    afy: t.acceleration[1],
                    afz: t.acceleration[2],
                    yaw: t.yaw,
                    yaw_rate: t.yaw_rate,
                    type_mask: PositionTargetTypemask::from_bits_truncate(t.type_mask),
                    target_system: self.target_system,
                    target_component: self.target_component,
                    coordinate_frame: frame,
                });
            self.frame(&msg, out)
        }

        /// HEARTBEAT of an onboard controller.
        pub fn heartbeat(
            &mut self,
            status: CompanionStatus,
            out: &mut [u8; MAVLINK_MAX_FRAME],
        ) -> usize {
            let msg = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
                autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: MavModeFlag::empty(),
                system_status: match status {
                    CompanionStatus::Standby => MavState::MAV_STATE_STANDBY,
                    CompanionStatus::Active => MavState::MAV_STATE_ACTIVE,
                    CompanionStatus::Critical => MavState::MAV_STATE_CRITICAL,
                },
                mavlink_version: 3,
            });
            self.frame(&msg, out)
        }

        /// COMMAND_LONG MAV_CMD_NAV_LAND at the current position.
        pub fn land(&mut self, confirmation: u8, out: &mut [u8; MAVLINK_MAX_FRAME]) -> usize {
            let msg = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: 0.0,
                param2: 0.0,
                param3: 0.0,
                param4: f32::NAN, // yaw: keep
                param5: f32::NAN, // latitude: here
                param6: f32::NAN, // longitude: here
                param7: 0.0,
                command: MavCmd::MAV_CMD_NAV_LAND,
                target_system: self.target_system,
                target_component: self.target_component,
                confirmation,
            });
            self.frame(&msg, out)
        }
    }
}
/// Plan ENU of a LOCAL_POSITION_NED position in the autopilot's frame.
pub fn enu_of_local_ned(ned: [f32; 3], frame: &AutopilotFrame) -> [f64; 3] {
    let o = frame.origin_enu;
    [
        o[0] + f64::from(ned[1]),
        o[1] + f64::from(ned[0]),
        o[2] - f64::from(ned[2]),
    ]
}
