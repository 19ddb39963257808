//! The MAVLink bytes we produce, decoded by the `mavlink` crate's own
//! parser: message, fields, ENU → NED, the type_mask, frame, ids, CRC.
#![cfg(feature = "std")]

use mavlink::dialects::common::{
    MavCmd, MavFrame, MavMessage, MavState, MavType, PositionTargetTypemask,
};
use mavlink::{MavlinkReader, MavlinkVersion};
use onboard::mavlink_out::{
    enu_to_ned, ned_yaw_of_enu, type_mask, AutopilotFrame, CompanionStatus, MavlinkEncoder,
    PositionTargetNed, MAVLINK_MAX_FRAME, MAV_COMP_ID_ONBOARD_COMPUTER,
};
use onboard::setpoint::Setpoint;

fn decode(bytes: &[u8]) -> (mavlink::MavHeader, MavMessage) {
    MavlinkReader::new(bytes)
        .read_message::<MavMessage>(MavlinkVersion::V2)
        .expect("valid MAVLink 2 frame")
}

#[test]
fn setpoint_decodes_with_ned_fields_frame_and_mask() {
    let sp = Setpoint {
        t: 3.0,
        position: [1.5, 10.25, 4.0], // east, north, up
        velocity: [0.5, 3.5, 0.25],
        acceleration: [0.1, -0.2, 0.05],
    };
    let frame = AutopilotFrame {
        origin_enu: [0.5, 0.25, 1.0],
        yaw: ned_yaw_of_enu([0.0, 1.0, 0.0]),
    };
    let t = PositionTargetNed::from_setpoint(&sp, &frame, 123_456);
    let mut enc = MavlinkEncoder::new(7);
    let mut buf = [0u8; MAVLINK_MAX_FRAME];
    let n = enc.setpoint(&t, &mut buf);
    assert_eq!(buf[0], 0xFD, "MAVLink 2");
    let (h, msg) = decode(&buf[..n]);
    assert_eq!(h.system_id, 7);
    assert_eq!(h.component_id, MAV_COMP_ID_ONBOARD_COMPUTER);
    assert_eq!(buf[2] & 0x01, 0, "no 32-bit sysid / signing flags");
    let MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) = msg else {
        panic!("wrong message {msg:?}");
    };
    assert_eq!(d.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
    assert_eq!(d.target_system, 7);
    assert_eq!(d.target_component, 1);
    assert_eq!(d.time_boot_ms, 123_456);
    // North = ENU y − origin y, east = ENU x − origin x, down = −(z − origin z).
    assert_eq!((d.x, d.y, d.z), (10.0, 1.0, -3.0));
    assert_eq!((d.vx, d.vy, d.vz), (3.5, 0.5, -0.25));
    assert_eq!((d.afx, d.afy, d.afz), (-0.2f64 as f32, 0.1, -0.05));
    assert_eq!(d.yaw, 0.0, "heading north");
    // Position, velocity, acceleration and yaw used; yaw rate ignored; not force.
    assert_eq!(
        d.type_mask,
        PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
    );
    assert_eq!(d.type_mask.bits(), type_mask::SETPOINT);
    assert_eq!(type_mask::SETPOINT, 0x0800);
    for ignored in [
        PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE,
        PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VZ_IGNORE,
        PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AZ_IGNORE,
        PositionTargetTypemask::POSITION_TARGET_TYPEMASK_FORCE_SET,
        PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE,
    ] {
        assert!(!d.type_mask.contains(ignored));
    }
    // Our constants are the dialect's.
    assert_eq!(
        type_mask::YAW_RATE_IGNORE,
        PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE.bits()
    );
    assert_eq!(
        type_mask::FORCE_SET,
        PositionTargetTypemask::POSITION_TARGET_TYPEMASK_FORCE_SET.bits()
    );
    assert_eq!(
        onboard::mavlink_out::MAV_FRAME_LOCAL_NED,
        MavFrame::MAV_FRAME_LOCAL_NED as u8
    );
}

#[test]
fn enu_to_ned_and_yaw() {
    assert_eq!(enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0]);
    let east = ned_yaw_of_enu([1.0, 0.0, 0.0]);
    assert!((east - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
    let west = ned_yaw_of_enu([-1.0, 0.0, 0.0]);
    assert!((west + std::f32::consts::FRAC_PI_2).abs() < 1e-6);
}

#[test]
fn heartbeat_and_land_decode() {
    let mut enc = MavlinkEncoder::new(255);
    let mut buf = [0u8; MAVLINK_MAX_FRAME];
    let n = enc.heartbeat(CompanionStatus::Active, &mut buf);
    let (h, msg) = decode(&buf[..n]);
    assert_eq!(h.system_id, 255);
    assert_eq!(h.sequence, 0);
    let MavMessage::HEARTBEAT(d) = msg else {
        panic!("{msg:?}")
    };
    assert_eq!(d.mavtype, MavType::MAV_TYPE_ONBOARD_CONTROLLER);
    assert_eq!(d.system_status, MavState::MAV_STATE_ACTIVE);
    assert_eq!(d.mavlink_version, 3);
    let n = enc.land(0, &mut buf);
    let (h, msg) = decode(&buf[..n]);
    assert_eq!(h.sequence, 1, "sequence numbers advance");
    let MavMessage::COMMAND_LONG(d) = msg else {
        panic!("{msg:?}")
    };
    assert_eq!(d.command, MavCmd::MAV_CMD_NAV_LAND);
    assert_eq!(d.target_system, 255);
}

#[test]
fn corrupted_frame_is_refused_by_the_reference_parser() {
    let mut enc = MavlinkEncoder::new(3);
    let mut buf = [0u8; MAVLINK_MAX_FRAME];
    let sp = Setpoint::hold(0.0, [1.0, 2.0, 3.0]);
    let n = enc.setpoint(
        &PositionTargetNed::from_setpoint(&sp, &AutopilotFrame::default(), 0),
        &mut buf,
    );
    buf[12] ^= 0x40;
    assert!(MavlinkReader::new(&buf[..n])
        .read_message::<MavMessage>(MavlinkVersion::V2)
        .is_err());
}
