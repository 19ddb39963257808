//! From the ground plan to what each drone receives: one
//! [`protocol::DronePlan`] per drone, ready for [`protocol::PlanUplink`].

use std::fmt;

use protocol::capacity::{self, Capacity};
use protocol::{DronePlan, QpParams};

use crate::formation::FormationPlan;
use crate::milp::LeaderTrajectory;
use crate::scenario::Scenario;

/// Which drones a plan is made for (`--target`): the capacity profile it
/// must fit ([`protocol::capacity`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Target {
    /// Microcontroller drones (16 drones × 64 waypoints).
    Embedded,
    /// Companion computers running the `onboard` binary, and SITL
    /// (64 drones × 512 waypoints; also this ground station's own limit).
    #[default]
    Host,
}

impl Target {
    /// The capacity a plan for this target must fit.
    pub const fn capacity(self) -> Capacity {
        match self {
            Target::Embedded => capacity::EMBEDDED,
            Target::Host => capacity::HOST,
        }
    }

    /// The name on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Target::Embedded => "embedded",
            Target::Host => "host",
        }
    }

    /// Checks that a plan of `drones` drones and `waypoints` waypoints fits
    /// this target, before anything is planned or uplinked.
    pub fn check(self, drones: usize, waypoints: usize) -> Result<(), UplinkError> {
        if self.capacity().fits(drones, waypoints) {
            Ok(())
        } else {
            Err(UplinkError::Capacity {
                target: self,
                drones,
                waypoints,
            })
        }
    }
}

// The ground holds every plan it can make for either target.
const _: () = assert!(capacity::BUILD.covers(capacity::HOST));

/// Why the plan cannot be put on the wire.
#[derive(Debug, Clone, PartialEq)]
pub enum UplinkError {
    /// More waypoints or drones than the target's capacity.
    Capacity {
        /// The target whose capacity is exceeded.
        target: Target,
        /// The plan's drones.
        drones: usize,
        /// The plan's waypoints.
        waypoints: usize,
    },
    /// The parts of the plan do not fit together (a hand-edited plan.json).
    Inconsistent {
        /// What does not match.
        what: String,
    },
    /// The protocol's own validation refused a drone's plan.
    Invalid {
        /// The drone.
        drone: usize,
        /// The protocol's reason.
        reason: String,
    },
}

impl fmt::Display for UplinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UplinkError::Capacity {
                target,
                drones,
                waypoints,
            } => {
                let c = target.capacity();
                write!(
                    f,
                    "the plan has {drones} drones × {waypoints} waypoints; the {} target holds \
                     at most {} drones × {} waypoints (--target)",
                    target.name(),
                    c.drones,
                    c.waypoints
                )
            }
            UplinkError::Inconsistent { what } => write!(f, "the plan is inconsistent: {what}"),
            UplinkError::Invalid { drone, reason } => {
                write!(f, "the plan for drone {drone} is invalid: {reason}")
            }
        }
    }
}

impl std::error::Error for UplinkError {}

/// The id every plan leaves the planner with. The ground station stamps
/// the uplink's own id ([`crate::station::PlanIds`]) on every plan it sends;
/// an id that named the content would not always increase, and drones take
/// only a greater id.
pub const PROVISIONAL_PLAN_ID: u32 = 1;

/// What the drones' plans are made of: the leader and the formation's
/// segments, corridor and starts, from a fresh plan or from `plan.json`.
#[derive(Debug, Clone, Copy)]
pub struct UplinkSource<'a> {
    /// Time step t_s, s.
    pub dt: f64,
    /// Leader positions, ENU m.
    pub leader_p: &'a [[f64; 3]],
    /// Leader velocities, m/s.
    pub leader_v: &'a [[f64; 3]],
    /// d_i,safe per waypoint, m.
    pub corridor: &'a [f64],
    /// S_k per drone, [h, l] m.
    pub slots: &'a [[f64; 2]],
    /// G_k,min per drone, [h, l] m.
    pub narrowest: &'a [[f64; 2]],
    /// Each drone's start, ENU m.
    pub starts: &'a [[f64; 3]],
    /// The Frenet map's reference speed, m/s.
    pub v_ref: f64,
    /// The separation the QP's neighbour half-planes keep, m: c_d, or more
    /// where the plan reserved a tracking budget (`crate::budget`).
    pub min_separation: f64,
}

impl<'a> UplinkSource<'a> {
    /// The source of a plan just computed, whose formation keeps
    /// `min_separation` (m).
    pub fn of(
        leader: &'a LeaderTrajectory,
        formation: &'a FormationPlan,
        min_separation: f64,
    ) -> UplinkSource<'a> {
        UplinkSource {
            dt: leader.dt,
            leader_p: &leader.p,
            leader_v: &leader.v,
            corridor: &formation.d_i_safe,
            slots: &formation.slots,
            narrowest: &formation.narrowest,
            starts: formation.positions.first().map_or(&[], |p| p.as_slice()),
            v_ref: formation.v_ref,
            min_separation,
        }
    }
}

/// One plan per drone, each validated by the protocol before it is
/// returned; the formation keeps `min_separation` (m).
pub fn drone_plans(
    scenario: &Scenario,
    leader: &LeaderTrajectory,
    formation: &FormationPlan,
    min_separation: f64,
) -> Result<Vec<DronePlan>, UplinkError> {
    plans_from(
        scenario,
        &UplinkSource::of(leader, formation, min_separation),
    )
}

/// One plan per drone from `src`, each validated by the protocol.
pub fn plans_from(scenario: &Scenario, src: &UplinkSource) -> Result<Vec<DronePlan>, UplinkError> {
    let n = src.leader_p.len();
    let k_count = src.slots.len();
    let mismatch = |what: &str, count: usize, want: usize| UplinkError::Inconsistent {
        what: format!("{count} {what} for {want}"),
    };
    if src.leader_v.len() != n || src.corridor.len() != n {
        return Err(mismatch(
            "leader velocities or corridor radii",
            src.leader_v.len().min(src.corridor.len()),
            n,
        ));
    }
    if src.narrowest.len() != k_count || src.starts.len() != k_count {
        return Err(mismatch(
            "narrowest slots or starts",
            src.narrowest.len().min(src.starts.len()),
            k_count,
        ));
    }
    // The largest target; `ground plan/fly --target` checks the chosen one
    // before planning.
    Target::Host.check(k_count, n)?;
    // With a tracking budget the QP keeps the separation the formation
    // kept (c_d + 2·b), and each drone reserves its body plus b: the
    // monitor trips at min_separation − 2·radius, which so stays at
    // c_d − 2·r_u. Raising the separation alone loosened the monitor to
    // 0.98 m, and a stalled drone's follower closed to 0.92 m (< c_d).
    let c_d = scenario.drones.min_separation;
    let separation = src.min_separation.max(c_d);
    let reserved_radius = scenario.drones.radius + 0.5 * (separation - c_d);
    let params = QpParams {
        v_max: scenario.limits.v_max as f32,
        a_max: scenario.limits.a_max as f32,
        track_weight: scenario.qp.track_weight as f32,
        smooth_weight: scenario.qp.smooth_weight as f32,
        speed_slack_weight: scenario.qp.speed_slack_weight as f32,
        accel_slack_weight: scenario.qp.accel_slack_weight as f32,
        min_separation: separation as f32,
        radius: reserved_radius as f32,
        v_ref: src.v_ref as f32,
        stretch_factor: scenario.time_reallocation.stretch_factor as f32,
        max_rounds: scenario
            .time_reallocation
            .max_rounds
            .min(u32::from(u16::MAX)) as u16,
    };
    let f3 = |v: [f64; 3]| v.map(|x| x as f32);
    let mut plans = Vec::with_capacity(k_count);
    for k in 0..k_count {
        let mut plan = DronePlan::zeroed();
        plan.plan_id = PROVISIONAL_PLAN_ID;
        plan.drone_index = k as u8;
        plan.n_drones = k_count as u8;
        plan.n_waypoints = n as u16;
        plan.dt = src.dt as f32;
        plan.params = params;
        plan.start = f3(src.starts[k]);
        for i in 0..n {
            plan.leader_p[i] = f3(src.leader_p[i]);
            plan.leader_v[i] = f3(src.leader_v[i]);
            plan.corridor[i] = src.corridor[i] as f32;
        }
        for j in 0..k_count {
            let (s, g) = (src.slots[j], src.narrowest[j]);
            plan.segments[j] = [s[0], s[1], g[0], g[1]].map(|x| x as f32);
        }
        plan.validate().map_err(|e| UplinkError::Invalid {
            drone: k,
            reason: format!("{e:?}"),
        })?;
        plans.push(plan);
    }
    Ok(plans)
}
