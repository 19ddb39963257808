//! From the ground plan to what each drone receives: one
//! [`protocol::DronePlan`] per drone, ready for [`protocol::PlanUplink`].

use std::fmt;

use protocol::{DronePlan, QpParams, MAX_DRONES, MAX_WAYPOINTS};

use crate::formation::FormationPlan;
use crate::milp::LeaderTrajectory;
use crate::scenario::Scenario;

/// Why the plan cannot be put on the wire.
#[derive(Debug, Clone, PartialEq)]
pub enum UplinkError {
    /// More waypoints or drones than the onboard capacity.
    Capacity {
        /// What overflowed.
        what: &'static str,
        /// The count.
        count: usize,
        /// The capacity.
        max: usize,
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
            UplinkError::Capacity { what, count, max } => {
                write!(f, "{count} {what} exceed the onboard capacity of {max}")
            }
            UplinkError::Invalid { drone, reason } => {
                write!(f, "the plan for drone {drone} is invalid: {reason}")
            }
        }
    }
}

impl std::error::Error for UplinkError {}

/// A plan id that names the plan's content: FNV-1a over the leader and
/// formation numbers, never 0. The same plan gives the same id; a changed
/// plan, a different one.
pub fn plan_id(leader: &LeaderTrajectory, formation: &FormationPlan) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    let mut eat = |x: f64| {
        for b in x.to_le_bytes() {
            h ^= u32::from(b);
            h = h.wrapping_mul(0x0100_0193);
        }
    };
    eat(leader.dt);
    leader
        .p
        .iter()
        .chain(&leader.v)
        .flatten()
        .for_each(|&x| eat(x));
    formation
        .waypoint_slots
        .iter()
        .flatten()
        .flatten()
        .chain(formation.narrowest.iter().flatten())
        .chain(formation.d_i_safe.iter())
        .for_each(|&x| eat(x));
    h.max(1)
}

/// One plan per drone, each validated by the protocol before it is returned.
pub fn drone_plans(
    scenario: &Scenario,
    leader: &LeaderTrajectory,
    formation: &FormationPlan,
) -> Result<Vec<DronePlan>, UplinkError> {
    let n = leader.p.len();
    let k_count = formation.slots.len();
    if n > MAX_WAYPOINTS {
        return Err(UplinkError::Capacity {
            what: "waypoints",
            count: n,
            max: MAX_WAYPOINTS,
        });
    }
    if k_count > MAX_DRONES {
        return Err(UplinkError::Capacity {
            what: "drones",
            count: k_count,
            max: MAX_DRONES,
        });
    }
    let id = plan_id(leader, formation);
    let h_max = formation
        .slots
        .iter()
        .map(|s| s[0].abs())
        .fold(0.0, f64::max);
    let params = QpParams {
        v_max: scenario.limits.v_max as f32,
        a_max: scenario.limits.a_max as f32,
        track_weight: scenario.qp.track_weight as f32,
        smooth_weight: scenario.qp.smooth_weight as f32,
        speed_slack_weight: scenario.qp.speed_slack_weight as f32,
        accel_slack_weight: scenario.qp.accel_slack_weight as f32,
        min_separation: scenario.drones.min_separation as f32,
        radius: scenario.drones.radius as f32,
        v_ref: formation.v_ref as f32,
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
        plan.plan_id = id;
        plan.drone_index = k as u8;
        plan.n_drones = k_count as u8;
        plan.n_waypoints = n as u8;
        plan.dt = leader.dt as f32;
        plan.params = params;
        plan.start = f3(formation.positions[0][k]);
        plan.h_max = h_max as f32;
        for i in 0..n {
            plan.leader_p[i] = f3(leader.p[i]);
            plan.leader_v[i] = f3(leader.v[i]);
            plan.corridor[i] = formation.d_i_safe[i] as f32;
            plan.slots[i] = formation.waypoint_slots[i][k].map(|x| x as f32);
        }
        for j in 0..k_count {
            let (s, g) = (formation.slots[j], formation.narrowest[j]);
            plan.segments[j] = [s[0], s[1], g[0], g[1]].map(|x| x as f32);
            plan.segment_distance[j] = formation.segment_min_distance[k][j] as f32;
        }
        plan.validate().map_err(|e| UplinkError::Invalid {
            drone: k,
            reason: format!("{e:?}"),
        })?;
        plans.push(plan);
    }
    Ok(plans)
}
