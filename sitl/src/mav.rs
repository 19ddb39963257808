//! What the simulated autopilot sends, with the `mavlink` crate (common
//! dialect): its HEARTBEAT and LOCAL_POSITION_NED, and ENU ↔ NED. What the
//! companion computer sends (setpoints, its heartbeat) comes from the
//! onboard node's own encoder, `onboard::mavlink_out`, everywhere in sitl.

use mavlink::dialects::common::{
    MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
    LOCAL_POSITION_NED_DATA,
};
use mavlink::MavHeader;

/// Component id of an autopilot (MAV_COMP_ID_AUTOPILOT1).
pub const AUTOPILOT_COMPID: u8 = 1;

/// ENU (x east, y north, z up) → NED (x north, y east, z down).
pub fn enu_to_ned(v: [f64; 3]) -> [f32; 3] {
    [v[1] as f32, v[0] as f32, -v[2] as f32]
}

/// NED → ENU.
pub fn ned_to_enu(v: [f32; 3]) -> [f64; 3] {
    [f64::from(v[1]), f64::from(v[0]), -f64::from(v[2])]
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
