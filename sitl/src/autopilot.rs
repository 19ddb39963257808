//! The simulated autopilot: a MAVLink 2 byte stream in (parsed by the
//! `mavlink` crate's reader, exactly as a real link would be), a vehicle
//! out ([`crate::sim::vehicle::Vehicle`]: the ideal point mass of
//! [`crate::sim::point_mass`], or the PX4-like multicopter), stepped at
//! `rate_hz` (≥ 100). Between setpoints the last
//! one is extrapolated with its own velocity and acceleration (as a
//! trajectory, not a step); when none has arrived for `setpoint_timeout_s`
//! the autopilot fails safe: it holds where it is (what PX4 does when the
//! offboard stream stops) and counts the event; if the stream stays away
//! for `land_after_s` more, it lands (descends at `land_speed` to z = 0).
//!
//! Only SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED, addressed to
//! this system, with a type_mask that uses position and velocity (the
//! acceleration is the feed-forward unless its bits say ignore; FORCE_SET
//! is refused; yaw bits do not matter to a point mass), is obeyed; anything
//! else is counted and ignored.

use std::collections::VecDeque;
use std::io::Read;

use mavlink::dialects::common::{MavFrame, MavMessage};
use mavlink::{MavlinkReader, MavlinkVersion};

use crate::mav::{self, ned_to_enu};
use crate::sim::multicopter::Multicopter;
use crate::sim::point_mass::PointMass;
use crate::sim::vehicle::{Target, TimedSetpoint, Vehicle};
use crate::sim::{Model, SimConfig};

/// Controller and physics settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutopilotParams {
    /// Physics and control rate, Hz (≥ 100).
    pub rate_hz: f64,
    /// Position gain k_p, 1/s².
    pub kp: f64,
    /// Velocity gain k_d, 1/s.
    pub kd: f64,
    /// Acceleration saturation a_sat, m/s².
    pub a_sat: f64,
    /// Fail-safe hold after this long without a setpoint, s.
    pub setpoint_timeout_s: f64,
    /// A fail-safe hold lasting this long becomes a landing, s.
    pub land_after_s: f64,
    /// Descent speed of that landing, m/s (PX4's MPC_LAND_SPEED).
    pub land_speed: f64,
    /// LOCAL_POSITION_NED report rate, Hz.
    pub report_hz: f64,
}

impl Default for AutopilotParams {
    fn default() -> Self {
        // ω = 2 rad/s, critically damped.
        AutopilotParams {
            rate_hz: 200.0,
            kp: 4.0,
            kd: 4.0,
            a_sat: 3.0,
            setpoint_timeout_s: 0.5,
            land_after_s: 5.0,
            land_speed: 0.7,
            report_hz: 50.0,
        }
    }
}

/// Bytes waiting for the reader: `read` returns what is there, 0 when empty.
#[derive(Debug, Default)]
pub struct ByteQueue(VecDeque<u8>);

impl ByteQueue {
    /// Appends `bytes`.
    pub fn extend(&mut self, bytes: &[u8]) {
        self.0.extend(bytes);
    }
}

impl Read for ByteQueue {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = buf.len().min(self.0.len());
        for (i, b) in self.0.drain(..n).enumerate() {
            buf[i] = b;
        }
        Ok(n)
    }
}

/// What the autopilot counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AutopilotStats {
    /// Setpoints obeyed.
    pub setpoints: u64,
    /// HEARTBEATs from the onboard computer.
    pub heartbeats: u64,
    /// Other messages, or setpoints with another frame, mask or target.
    pub ignored: u64,
    /// Fail-safe holds entered.
    pub failsafes: u64,
}

/// One simulated vehicle.
pub struct Autopilot {
    sysid: u8,
    params: AutopilotParams,
    reader: MavlinkReader<ByteQueue>,
    /// Simulated time, s.
    pub t: f64,
    /// Position, ENU m.
    pub p: [f64; 3],
    /// Velocity, ENU m/s.
    pub v: [f64; 3],
    /// Acceleration of the last step, ENU m/s².
    pub a: [f64; 3],
    setpoint: Option<TimedSetpoint>,
    /// The fail-safe hold: where, and since when (autopilot s).
    hold: Option<([f64; 3], f64)>,
    spawned: bool,
    seq: u8,
    next_report: f64,
    next_heartbeat: f64,
    /// Counters.
    pub stats: AutopilotStats,
    /// The vehicle the autopilot flies.
    vehicle: Box<dyn Vehicle>,
    spawn_t: f64,
}

impl Autopilot {
    /// A vehicle with MAVLink system id `sysid`, on the ground (not
    /// simulated) until [`spawn`](Self::spawn).
    pub fn new(sysid: u8, params: AutopilotParams) -> Autopilot {
        assert!(
            params.rate_hz >= 100.0,
            "the autopilot runs at 100 Hz or faster"
        );
        Autopilot {
            sysid,
            params,
            reader: MavlinkReader::new(ByteQueue::default()),
            t: 0.0,
            p: [0.0; 3],
            v: [0.0; 3],
            a: [0.0; 3],
            setpoint: None,
            hold: None,
            spawned: false,
            seq: 0,
            next_report: 0.0,
            next_heartbeat: 0.0,
            stats: AutopilotStats::default(),
            vehicle: Box::new(PointMass::new(params.kp, params.kd, params.a_sat)),
            spawn_t: 0.0,
        }
    }

    /// Drone `k`'s vehicle in the world `sim`: the point mass when
    /// `sim.model` is ideal, else the PX4-like multicopter with its wind,
    /// estimate and faults.
    pub fn with_sim(sysid: u8, params: AutopilotParams, sim: &SimConfig, k: usize) -> Autopilot {
        let mut ap = Autopilot::new(sysid, params);
        if sim.model == Model::Px4 {
            ap.vehicle = Box::new(Multicopter::new(sim, k));
        }
        ap
    }

    /// The physics step, s.
    pub fn step_s(&self) -> f64 {
        1.0 / self.params.rate_hz
    }

    /// Places the vehicle in the air at time `t` (a flying start: the
    /// scenario's start velocity is the formation's speed as it enters the
    /// planning horizon).
    pub fn spawn(&mut self, t: f64, p: [f64; 3], v: [f64; 3]) {
        self.t = t;
        self.p = p;
        self.v = v;
        self.spawned = true;
        self.next_report = t;
        self.spawn_t = t;
        self.vehicle.spawn(p, v);
    }

    /// Whether the vehicle is simulated.
    pub fn is_flying(&self) -> bool {
        self.spawned
    }

    /// Bytes from the onboard computer's link; parsed at once.
    pub fn receive(&mut self, now: f64, bytes: &[u8]) {
        self.reader.get_mut().0.extend(bytes);
        loop {
            match self.reader.read_message::<MavMessage>(MavlinkVersion::V2) {
                Ok((_header, msg)) => self.handle(now, msg),
                Err(e) if is_eof(&e) => break,
                // A bad candidate: the reader resumes after it.
                Err(_) => self.stats.ignored += 1,
            }
        }
    }

    fn handle(&mut self, now: f64, msg: MavMessage) {
        match msg {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) => {
                // Position and velocity must be used, and the acceleration
                // must not be a force; yaw is irrelevant to a point mass.
                let bits = d.type_mask.bits();
                if d.target_system != self.sysid
                    || d.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED
                    || bits & 0x023F != 0
                {
                    self.stats.ignored += 1;
                    return;
                }
                self.stats.setpoints += 1;
                self.hold = None;
                let sp = TimedSetpoint {
                    t: now,
                    p: ned_to_enu([d.x, d.y, d.z]),
                    v: ned_to_enu([d.vx, d.vy, d.vz]),
                    a: if bits & 0x01C0 == 0 {
                        ned_to_enu([d.afx, d.afy, d.afz])
                    } else {
                        [0.0; 3]
                    },
                };
                // The PX4-like model: the setpoint crosses the link's latency first.
                if let Some(sp) = self.vehicle.receive(now, sp) {
                    self.setpoint = Some(sp);
                }
            }
            MavMessage::HEARTBEAT(_) => self.stats.heartbeats += 1,
            _ => self.stats.ignored += 1,
        }
    }

    /// Runs physics steps up to `until` (s). Returns the MAVLink bytes the
    /// autopilot sends back meanwhile (state reports, heartbeats).
    pub fn advance(&mut self, until: f64, out: &mut Vec<u8>) {
        let h = self.step_s();
        if !self.spawned {
            self.t = until;
            return;
        }
        while self.t + h <= until + 1e-12 {
            self.physics_step(h);
            if self.t >= self.next_report {
                self.next_report += 1.0 / self.params.report_hz;
                // What the autopilot believes, as a real one reports it.
                let (p, v) = self.vehicle.estimate();
                let msg = mav::local_position((self.t * 1e3) as u32, p, v);
                mav::encode(out, self.sysid, mav::AUTOPILOT_COMPID, &mut self.seq, &msg);
            }
            if self.t >= self.next_heartbeat {
                self.next_heartbeat = self.t + 1.0;
                mav::encode(
                    out,
                    self.sysid,
                    mav::AUTOPILOT_COMPID,
                    &mut self.seq,
                    &mav::autopilot_heartbeat(),
                );
            }
        }
    }

    /// One physics step: setpoints that crossed the link, a stall's hold,
    /// the setpoint logic on what the vehicle believes, then the vehicle.
    fn physics_step(&mut self, h: f64) {
        let now = self.t;
        if let Some(sp) = self.vehicle.arrived(now) {
            self.hold = None;
            self.setpoint = Some(sp);
        }
        let flight_t = now - self.spawn_t;
        let (p, v, a) = match self.vehicle.stalled(flight_t) {
            // Stalled: the stream still arrives (so no fail-safe), unfollowed.
            Some(here) => (here, [0.0; 3], [0.0; 3]),
            None => self.target(self.vehicle.estimate().0),
        };
        self.vehicle.step(h, flight_t, Target { p, v, a });
        (self.p, self.v, self.a) = self.vehicle.state();
        self.t += h;
    }

    /// What the controller follows now: the hold, or the last setpoint
    /// extrapolated, or (none for `setpoint_timeout_s`) a new fail-safe hold.
    /// `here` is where the vehicle believes it is.
    fn target(&mut self, here: [f64; 3]) -> ([f64; 3], [f64; 3], [f64; 3]) {
        match (self.setpoint, self.hold) {
            (_, Some((hold, since))) => {
                let descent = self.t - since - self.params.land_after_s;
                if descent <= 0.0 {
                    return (hold, [0.0; 3], [0.0; 3]);
                }
                // Landing: straight down at land_speed, then on the ground.
                let z = (hold[2] - self.params.land_speed * descent).max(0.0);
                let vz = if z > 0.0 {
                    -self.params.land_speed
                } else {
                    0.0
                };
                ([hold[0], hold[1], z], [0.0, 0.0, vz], [0.0; 3])
            }
            (Some(s), None) if self.t - s.t <= self.params.setpoint_timeout_s => {
                let tau = self.t - s.t;
                let mut p = [0.0; 3];
                let mut v = [0.0; 3];
                for c in 0..3 {
                    p[c] = s.p[c] + s.v[c] * tau + 0.5 * s.a[c] * tau * tau;
                    v[c] = s.v[c] + s.a[c] * tau;
                }
                (p, v, s.a)
            }
            _ => {
                self.stats.failsafes += 1;
                self.hold = Some((here, self.t));
                (here, [0.0; 3], [0.0; 3])
            }
        }
    }
}

fn is_eof(e: &mavlink::error::MessageReadError) -> bool {
    matches!(e, mavlink::error::MessageReadError::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof)
}

#[cfg(test)]
mod tests {
    use super::*;
    use onboard::mavlink_out::{
        AutopilotFrame, CompanionStatus, MavlinkEncoder, PositionTargetNed, MAVLINK_MAX_FRAME,
        MAV_COMP_ID_ONBOARD_COMPUTER,
    };
    use onboard::setpoint::Setpoint;

    /// What drone `sysid`'s onboard node sends: its own MAVLink encoder.
    struct Node(MavlinkEncoder);

    impl Node {
        fn new(sysid: u8) -> Node {
            Node(MavlinkEncoder::new(sysid))
        }

        fn setpoint(&mut self, p: [f64; 3], v: [f64; 3]) -> Vec<u8> {
            let sp = Setpoint {
                t: 0.0,
                position: p,
                velocity: v,
                acceleration: [0.0; 3],
            };
            let frame = AutopilotFrame {
                origin_enu: [0.0; 3],
                yaw: 0.0,
            };
            let mut buf = [0u8; MAVLINK_MAX_FRAME];
            let n = self
                .0
                .setpoint(&PositionTargetNed::from_setpoint(&sp, &frame, 0), &mut buf);
            buf[..n].to_vec()
        }

        fn heartbeat(&mut self) -> Vec<u8> {
            let mut buf = [0u8; MAVLINK_MAX_FRAME];
            let n = self.0.heartbeat(CompanionStatus::Active, &mut buf);
            buf[..n].to_vec()
        }
    }

    #[test]
    fn parses_bytes_in_any_chunking_and_ignores_garbage() {
        let mut node = Node::new(3);
        let mut bytes = vec![0xFD, 0x07, 0x00, 0x55];
        bytes.extend(node.heartbeat());
        for _ in 0..2 {
            bytes.extend(node.setpoint([1.0, 2.0, 3.0], [0.0, 3.5, 0.0]));
        }
        for chunk in [1, 3, 7, 64] {
            let mut ap = Autopilot::new(3, AutopilotParams::default());
            for c in bytes.chunks(chunk) {
                ap.receive(0.0, c);
            }
            assert_eq!(ap.stats.setpoints, 2, "chunk {chunk}");
            assert_eq!(ap.stats.heartbeats, 1, "chunk {chunk}");
        }
    }

    #[test]
    fn other_target_or_frame_is_ignored() {
        let mut ap = Autopilot::new(3, AutopilotParams::default());
        // Drone 4's node addresses drone 4's autopilot.
        let mut bytes = Node::new(4).setpoint([0.0; 3], [0.0; 3]);
        // A body-frame setpoint for this drone (not what our node sends).
        let body = MavMessage::SET_POSITION_TARGET_LOCAL_NED(
            mavlink::dialects::common::SET_POSITION_TARGET_LOCAL_NED_DATA {
                target_system: 3,
                target_component: 1,
                coordinate_frame: MavFrame::MAV_FRAME_BODY_FRD,
                ..Default::default()
            },
        );
        mav::encode(&mut bytes, 3, MAV_COMP_ID_ONBOARD_COMPUTER, &mut 0, &body);
        ap.receive(0.0, &bytes);
        assert_eq!((ap.stats.setpoints, ap.stats.ignored), (0, 2));
    }

    #[test]
    fn tracks_a_constant_velocity_setpoint_stream() {
        let mut ap = Autopilot::new(1, AutopilotParams::default());
        ap.spawn(0.0, [0.5, 0.0, 2.0], [0.0, 3.0, 0.0]);
        let mut node = Node::new(1);
        let mut out = Vec::new();
        for i in 0..200 {
            let t = i as f64 * 0.05;
            ap.receive(t, &node.setpoint([0.0, 3.0 * t, 2.0], [0.0, 3.0, 0.0]));
            ap.advance(t + 0.05, &mut out);
        }
        let err = ((ap.p[0]).powi(2) + (ap.p[1] - 3.0 * 10.0).powi(2)).sqrt();
        assert!(err < 0.2, "tracking error {err}");
        assert!(!out.is_empty());
        assert_eq!(ap.stats.failsafes, 0);
    }

    #[test]
    fn holds_when_the_stream_stops() {
        let mut ap = Autopilot::new(1, AutopilotParams::default());
        ap.spawn(0.0, [0.0; 3], [0.0, 1.0, 0.0]);
        ap.receive(0.0, &Node::new(1).setpoint([0.0; 3], [0.0, 1.0, 0.0]));
        let mut out = Vec::new();
        ap.advance(5.0, &mut out);
        assert_eq!(ap.stats.failsafes, 1);
        assert!(onboard::vec3::norm(ap.v) < 0.05);
    }

    #[test]
    fn a_hold_without_setpoints_becomes_a_landing() {
        let mut ap = Autopilot::new(1, AutopilotParams::default());
        ap.spawn(0.0, [0.0, 0.0, 2.0], [0.0; 3]);
        ap.receive(0.0, &Node::new(1).setpoint([0.0, 0.0, 2.0], [0.0; 3]));
        let mut out = Vec::new();
        // Holding: still at 2 m until land_after_s past the fail-safe.
        ap.advance(5.0, &mut out);
        assert!((ap.p[2] - 2.0).abs() < 0.05, "z {}", ap.p[2]);
        // Then down at 0.7 m/s, and on the ground 2 / 0.7 s later.
        ap.advance(7.0, &mut out);
        assert!(ap.p[2] < 2.0 - 0.7, "z {}", ap.p[2]);
        ap.advance(12.0, &mut out);
        assert!(ap.p[2].abs() < 0.05, "z {}", ap.p[2]);
        assert_eq!(ap.stats.failsafes, 1);
    }
}
