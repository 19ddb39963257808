//! MAVLink 2 setpoints and heartbeats with the `mavlink` crate (common
//! dialect), ENU ↔ NED, and the type_mask we send.
//!
//! LOCAL ADAPTER until `onboard`'s host build has its setpoint encoder: the
//! onboard node of this crate ([`crate::node`]) uses these functions.

use mavlink::dialects::common::{
    MavAutopilot, MavFrame, MavMessage, MavModeFlag, MavState, MavType, PositionTargetTypemask,
    HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mavlink::MavHeader;

/// Component id of the onboard computer (MAV_COMP_ID_ONBOARD_COMPUTER).
pub const ONBOARD_COMPID: u8 = 191;
/// Component id of an autopilot (MAV_COMP_ID_AUTOPILOT1).
pub const AUTOPILOT_COMPID: u8 = 1;

/// Position, velocity and acceleration used; yaw and yaw rate ignored;
/// acceleration is an acceleration (FORCE_SET clear): 0x0C00 = 3072.
pub fn setpoint_type_mask() -> PositionTargetTypemask {
    PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
}

/// ENU (x east, y north, z up) → NED (x north, y east, z down).
pub fn enu_to_ned(v: [f64; 3]) -> [f32; 3] {
    [v[1] as f32, v[0] as f32, -v[2] as f32]
}

/// NED → ENU.
pub fn ned_to_enu(v: [f32; 3]) -> [f64; 3] {
    [f64::from(v[1]), f64::from(v[0]), -f64::from(v[2])]
}

/// A SET_POSITION_TARGET_LOCAL_NED for `target_system` from ENU p, v, a.
pub fn setpoint(
    time_boot_ms: u32,
    target_system: u8,
    p: [f64; 3],
    v: [f64; 3],
    a: [f64; 3],
) -> MavMessage {
    let (p, v, a) = (enu_to_ned(p), enu_to_ned(v), enu_to_ned(a));
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        x: p[0],
        y: p[1],
        z: p[2],
        vx: v[0],
        vy: v[1],
        vz: v[2],
        afx: a[0],
        afy: a[1],
        afz: a[2],
        yaw: 0.0,
        yaw_rate: 0.0,
        type_mask: setpoint_type_mask(),
        target_system,
        target_component: AUTOPILOT_COMPID,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
    })
}

/// The onboard computer's HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER).
pub fn onboard_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// The simulated autopilot's HEARTBEAT (a quadrotor in offboard/guided).
pub fn autopilot_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
        base_mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
            | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED,
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// LOCAL_POSITION_NED from ENU state.
pub fn local_position(time_boot_ms: u32, p: [f64; 3], v: [f64; 3]) -> MavMessage {
    let (p, v) = (enu_to_ned(p), enu_to_ned(v));
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms,
        x: p[0],
        y: p[1],
        z: p[2],
        vx: v[0],
        vy: v[1],
        vz: v[2],
    })
}

/// Writes one MAVLink 2 frame into `out`.
pub fn encode(out: &mut Vec<u8>, sysid: u8, compid: u8, seq: &mut u8, msg: &MavMessage) {
    let header = MavHeader {
        system_id: u32::from(sysid),
        component_id: compid,
        sequence: *seq,
    };
    *seq = seq.wrapping_add(1);
    // Writing into a Vec cannot fail.
    let _ = mavlink::write_v2_msg(out, header, msg);
}
