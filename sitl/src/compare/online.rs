//! The harness of the online baselines: every drone's controller runs at
//! the setpoint rate on the measured state its autopilot reports, talks to
//! its neighbours through the simulated network ([`crate::net`], so loss,
//! delay, duplication, reordering and topology apply), and sends its
//! setpoint as MAVLink bytes to the same simulated autopilot `sitl run`
//! flies ([`crate::autopilot`]). The autopilot's LOCAL_POSITION_NED reports
//! are parsed back by the `mavlink` crate: a controller sees what a real
//! companion computer would, never the simulator's state.
//!
//! Lockstep on one simulated clock like [`crate::runner`]: a 5 ms physics
//! tick, controllers on their setpoint ticks, flown states recorded by
//! [`DroneRun::record`] at 50 Hz. Everything is deterministic for a seed
//! except the measured compute times.

use std::time::Instant;

use onboard::host::{AutopilotListener, AutopilotReport};

use crate::autopilot::{Autopilot, AutopilotParams, AutopilotStats};
use onboard::mavlink_out::{
    AutopilotFrame, CompanionStatus, MavlinkEncoder, PositionTargetNed, MAVLINK_MAX_FRAME,
};
use onboard::setpoint::Setpoint;

use crate::fleet::DroneRun;
use crate::mav::ned_to_enu;
use crate::net::{drone_node, NetStats, Network, NetworkConfig};

/// A drone's state as its autopilot reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Position, ENU m.
    pub p: [f64; 3],
    /// Velocity, ENU m/s.
    pub v: [f64; 3],
}

/// What a controller asks for at one control step.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// Position setpoint, ENU m.
    pub p: [f64; 3],
    /// Velocity setpoint, m/s.
    pub v: [f64; 3],
    /// Feed-forward acceleration, m/s².
    pub a: [f64; 3],
    /// Bytes to broadcast to the radio neighbours, if any.
    pub broadcast: Option<Vec<u8>>,
    /// Whether this step computed a new command (a DMPC solves every 0.2 s
    /// and samples its plan in between); only those steps are timed.
    pub computed: bool,
}

/// One drone's online controller.
pub trait Controller: Send {
    /// One control step at `t` (s from the launch) with the drone's last
    /// reported state and the datagrams its radio received since the last
    /// step.
    fn step(&mut self, t: f64, own: State, inbox: &[Vec<u8>]) -> Command;
}

/// Everything an online flight produced.
pub struct OnlineRun {
    /// Per drone: the flown samples (times from the launch) and autopilot
    /// counters.
    pub drones: Vec<DroneRun>,
    /// Per drone, the wall time of every control step, ms.
    pub step_ms: Vec<Vec<f64>>,
    /// Network counters.
    pub net: NetStats,
    /// Simulated time flown, s.
    pub flown_s: f64,
    /// Wall time, s.
    pub wall_s: f64,
}

/// How to fly.
pub struct FlySettings<'a> {
    /// The network.
    pub network: &'a NetworkConfig,
    /// Setpoint (control) rate, Hz.
    pub setpoint_hz: f64,
    /// Fly at least this long, s.
    pub min_s: f64,
    /// Never longer, s.
    pub max_s: f64,
}

/// Flies `controllers` from `starts` (with the start velocity `v0`) for at
/// least `min_s`, then until `done` says so (asked once per simulated
/// second with what was flown) or `max_s`.
pub fn fly(
    settings: &FlySettings<'_>,
    starts: &[[f64; 3]],
    v0: [f64; 3],
    mut controllers: Vec<Box<dyn Controller>>,
    done: impl Fn(&[DroneRun]) -> bool,
) -> Result<OnlineRun, String> {
    let wall0 = Instant::now();
    let k_count = controllers.len();
    settings.network.validate(k_count)?;
    let tick_s = 0.005;
    let ap_params = AutopilotParams {
        rate_hz: 1.0 / tick_s,
        ..AutopilotParams::default()
    };
    let record_s = 0.02;
    let control_every = ((1.0 / settings.setpoint_hz) / tick_s).round().max(1.0) as u64;
    let mut net = Network::new(settings.network.clone(), k_count);
    let mut aps: Vec<Autopilot> = (0..k_count)
        .map(|k| Autopilot::new((k + 1) as u8, ap_params))
        .collect();
    let mut readers: Vec<AutopilotListener> =
        (0..k_count).map(|_| AutopilotListener::default()).collect();
    let mut runs: Vec<DroneRun> = starts.iter().map(|&s| DroneRun::at(s)).collect();
    let mut states: Vec<State> = starts.iter().map(|&p| State { p, v: v0 }).collect();
    let mut inboxes: Vec<Vec<Vec<u8>>> = vec![Vec::new(); k_count];
    let mut step_ms: Vec<Vec<f64>> = vec![Vec::new(); k_count];
    // The same MAVLink encoder as the onboard node (its type_mask, ids and
    // frame), one per drone.
    let mut mav: Vec<MavlinkEncoder> = (0..k_count)
        .map(|k| MavlinkEncoder::new((k + 1) as u8))
        .collect();
    let frame = AutopilotFrame {
        origin_enu: [0.0; 3],
        yaw: 0.0,
    };
    for (k, ap) in aps.iter_mut().enumerate() {
        ap.spawn(0.0, starts[k], v0);
        runs[k].record(ap, record_s);
    }
    let second = (1.0 / tick_s).round() as u64;
    let mut tick: u64 = 0;
    loop {
        let now = tick as f64 * tick_s;
        let now_us = (now * 1e6).round() as u64;
        for d in net.deliver(now_us) {
            if d.to >= 1 && d.to <= k_count {
                inboxes[d.to - 1].push(d.bytes);
            }
        }
        if tick.is_multiple_of(control_every) {
            for k in 0..k_count {
                let inbox = std::mem::take(&mut inboxes[k]);
                let t0 = Instant::now();
                let cmd = controllers[k].step(now, states[k], &inbox);
                if cmd.computed {
                    step_ms[k].push(t0.elapsed().as_secs_f64() * 1e3);
                }
                let sp = Setpoint {
                    t: now,
                    position: cmd.p,
                    velocity: cmd.v,
                    acceleration: cmd.a,
                };
                let target = PositionTargetNed::from_setpoint(&sp, &frame, (now * 1e3) as u32);
                let mut bytes = Vec::new();
                let mut buf = [0u8; MAVLINK_MAX_FRAME];
                // A heartbeat every second, as the onboard node sends.
                if tick.is_multiple_of(second) {
                    let n = mav[k].heartbeat(CompanionStatus::Active, &mut buf);
                    bytes.extend_from_slice(&buf[..n]);
                }
                let n = mav[k].setpoint(&target, &mut buf);
                bytes.extend_from_slice(&buf[..n]);
                aps[k].receive(now, &bytes);
                if let Some(b) = cmd.broadcast {
                    for n in net.drone_neighbours(drone_node(k)) {
                        net.send(now_us, drone_node(k), n, &b);
                    }
                }
            }
        }
        let next = now + tick_s;
        for k in 0..k_count {
            let mut back = Vec::new();
            aps[k].advance(next, &mut back);
            runs[k].record(&aps[k], record_s);
            let state = &mut states[k];
            readers[k].feed(&back, |r| {
                if let AutopilotReport::Position { ned, v_ned } = r {
                    *state = State {
                        p: ned_to_enu(ned),
                        v: ned_to_enu(v_ned),
                    };
                }
            });
        }
        tick += 1;
        let t = tick as f64 * tick_s;
        if t >= settings.max_s - 1e-9
            || (t >= settings.min_s - 1e-9 && tick.is_multiple_of(second) && done(&runs))
        {
            break;
        }
    }
    let stats: Vec<AutopilotStats> = aps.iter().map(|a| a.stats).collect();
    for (r, s) in runs.iter_mut().zip(stats) {
        r.autopilot = s;
    }
    Ok(OnlineRun {
        drones: runs,
        step_ms,
        net: net.stats,
        flown_s: tick as f64 * tick_s,
        wall_s: wall0.elapsed().as_secs_f64(),
    })
}

/// Little-endian f64s, for the baselines' radio messages.
pub fn encode_f64s(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The f64s of [`encode_f64s`]; `None` if the length is not a multiple of 8.
pub fn decode_f64s(bytes: &[u8]) -> Option<Vec<f64>> {
    if !bytes.len().is_multiple_of(8) {
        return None;
    }
    Some(
        bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect(),
    )
}
