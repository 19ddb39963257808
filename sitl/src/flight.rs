//! `flight.json`: what a run planned, agreed and flew (see
//! `docs/flight-format.md`).

use serde::Serialize;

use crate::metrics::Metrics;
use crate::result::RunResult;

/// The whole file.
#[derive(Debug, Clone, Serialize)]
pub struct FlightFile {
    /// Format version.
    pub format: u32,
    /// Scenario name.
    pub scenario: String,
    /// `threads` or `processes`.
    pub mode: String,
    /// `flown`, `uplink_failed` or `negotiation_failed`.
    pub outcome: String,
    /// Human-readable outcome.
    pub message: String,
    /// The network used.
    pub network: NetworkInfo,
    /// Nominal t_s, s.
    pub dt: f64,
    /// Shared-clock launch time, s (null if nobody flew).
    pub launch_s: Option<f64>,
    /// The agreed Δt_i (N − 1), s; empty if not agreed.
    pub intervals: Vec<f64>,
    /// The agreed waypoint times T_i from the launch (N), s.
    pub times: Vec<f64>,
    /// Leader on the nominal intervals.
    pub leader: LeaderInfo,
    /// The obstacles.
    pub obstacles: Vec<ObstacleInfo>,
    /// Formation stage results.
    pub formation: FormationInfo,
    /// Per drone.
    pub drones: Vec<DroneInfo>,
    /// The metric table (null if nobody flew).
    pub metrics: Option<Metrics>,
    /// Negotiation totals (null for a method without one: `sitl compare`'s
    /// online baselines).
    pub negotiation: Option<NegotiationInfo>,
    /// Uplink totals (null for a method without a plan uplink).
    pub uplink: Option<UplinkInfo>,
    /// Network counters.
    pub network_stats: NetStatsInfo,
    /// Timing.
    pub timing: TimingInfo,
    /// Phases, with their end times.
    pub phases: Vec<PhaseInfo>,
    /// The simulated world when it is not the ideal one (`sitl::sim`); absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub world: Option<std::collections::BTreeMap<String, serde_json::Value>>,
}

/// Network settings.
#[derive(Debug, Clone, Serialize)]
pub struct NetworkInfo {
    /// Seed.
    pub seed: u64,
    /// Loss probability.
    pub loss: f64,
    /// Mean delay, ms.
    pub delay_ms: f64,
    /// Jitter, ms.
    pub jitter_ms: f64,
    /// Duplication probability.
    pub duplicate: f64,
    /// Reordering probability.
    pub reorder: f64,
    /// Topology.
    pub topology: String,
    /// Cut-off drones.
    pub cut_off: Vec<usize>,
}

/// Leader.
#[derive(Debug, Clone, Serialize)]
pub struct LeaderInfo {
    /// Times, s.
    pub t: Vec<f64>,
    /// Positions, ENU m.
    pub p: Vec<[f64; 3]>,
    /// Arrival waypoint, 1-based.
    pub arrival_step: usize,
    /// d_safe, m.
    pub d_safe: f64,
    /// Corridor radius per waypoint, m.
    pub corridor_radius: Vec<f64>,
}

/// One obstacle.
#[derive(Debug, Clone, Serialize)]
pub struct ObstacleInfo {
    /// Raw rectangle [x_min, y_min, x_max, y_max], m.
    pub raw: [f64; 4],
    /// Grown by inflation + r_u: the region no drone centre may enter, m.
    pub inflated: [f64; 4],
}

/// Formation.
#[derive(Debug, Clone, Serialize)]
pub struct FormationInfo {
    /// S_k.
    pub slots: Vec<[f64; 2]>,
    /// G_k,min.
    pub narrowest: Vec<[f64; 2]>,
    /// d_i,safe.
    pub d_i_safe: Vec<f64>,
    /// r_u, m.
    pub radius: f64,
    /// c_d, m.
    pub min_separation: f64,
    /// v_max, m/s.
    pub v_max: f64,
    /// a_max, m/s².
    pub a_max: f64,
}

/// One drone.
#[derive(Debug, Clone, Serialize)]
pub struct DroneInfo {
    /// Index k.
    pub id: usize,
    /// MAVLink system id.
    pub sysid: u8,
    /// Final state of the onboard instance.
    pub state: String,
    /// Start, ENU m.
    pub start: [f64; 3],
    /// When this drone started its trajectory (shared clock, s).
    pub launch_s: Option<f64>,
    /// Agreed waypoint times from the launch, s.
    pub t: Vec<f64>,
    /// Agreed waypoints, ENU m.
    pub p: Vec<[f64; 3]>,
    /// This drone's own committed intervals, s (equal for all drones).
    pub intervals: Vec<f64>,
    /// What the simulated autopilot flew.
    pub flown: Flown,
    /// QP figures.
    pub qp: Option<QpInfo>,
    /// Negotiation figures of this drone (null without a negotiation).
    pub negotiation: Option<DroneNegotiationInfo>,
    /// Autopilot counters.
    pub autopilot: AutopilotInfo,
}

/// Flown samples.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Flown {
    /// Times from the launch, s.
    pub t: Vec<f64>,
    /// Positions, ENU m.
    pub p: Vec<[f64; 3]>,
    /// Velocities, ENU m/s.
    pub v: Vec<[f64; 3]>,
    /// Accelerations, ENU m/s².
    pub a: Vec<[f64; 3]>,
}

/// QP.
#[derive(Debug, Clone, Serialize)]
pub struct QpInfo {
    /// Build + solve, ms.
    pub ms: f64,
    /// Status.
    pub status: String,
    /// Iterations.
    pub iterations: u32,
    /// Objective.
    pub objective: f64,
    /// Inter-drone half-planes the onboard QP could not hold (more
    /// neighbours within reach at a waypoint than `MAX_NEIGHBOURS`); 0
    /// means every c_d constraint was in this drone's QP.
    pub dropped_neighbour_constraints: u32,
    /// How many of those the QP's solution violates; 0 means the waypoints
    /// are the optimum of the QP with every neighbour constraint.
    pub dropped_neighbour_constraints_violated: u32,
}

/// A drone's negotiation.
#[derive(Debug, Clone, Serialize)]
pub struct DroneNegotiationInfo {
    /// Its round when it committed.
    pub rounds: u16,
    /// Frames sent.
    pub messages: u64,
    /// Bytes sent.
    pub bytes: u64,
    /// Commit time, shared clock, s.
    pub committed_at_s: Option<f64>,
    /// CRC-32 of the committed codes.
    pub vector_crc: u32,
    /// Saw every drone's commit.
    pub all_committed: bool,
}

/// Autopilot counters.
#[derive(Debug, Clone, Serialize)]
pub struct AutopilotInfo {
    /// Setpoints obeyed.
    pub setpoints: u64,
    /// Heartbeats received.
    pub heartbeats: u64,
    /// Ignored messages.
    pub ignored: u64,
    /// Fail-safe holds.
    pub failsafes: u64,
}

/// Negotiation totals.
#[derive(Debug, Clone, Serialize)]
pub struct NegotiationInfo {
    /// Largest round.
    pub rounds: u16,
    /// Frames, all drones.
    pub messages: u64,
    /// Bytes, all drones.
    pub bytes: u64,
    /// Every drone committed the same vector.
    pub converged: bool,
    /// From the first QP to the last commit, ms (shared clock).
    pub duration_ms: f64,
    /// The agreed interval profile Δt_i / t_s (N − 1 values; empty if not
    /// agreed).
    pub stretch: Vec<f64>,
    /// How many agreed intervals are more than 1 ppm longer than t_s (t_s
    /// itself travels as an `f32`, a few 1e-8 above the decimal value).
    pub stretched: usize,
    /// Largest Δt_i / t_s (null if not agreed).
    pub max_stretch: f64,
}

/// Uplink totals.
#[derive(Debug, Clone, Serialize)]
pub struct UplinkInfo {
    /// Frames.
    pub frames: u64,
    /// Resends.
    pub resent: u64,
    /// Bytes.
    pub bytes: u64,
    /// Last confirmation, s.
    pub complete_s: Option<f64>,
}

/// Network counters.
#[derive(Debug, Clone, Serialize)]
pub struct NetStatsInfo {
    /// Datagrams sent.
    pub sent: u64,
    /// Lost.
    pub lost: u64,
    /// Duplicated.
    pub duplicated: u64,
    /// Reordered.
    pub reordered: u64,
    /// Delivered.
    pub delivered: u64,
}

/// Timing.
#[derive(Debug, Clone, Serialize)]
pub struct TimingInfo {
    /// MILP, s.
    pub milp_s: f64,
    /// Formation search, s.
    pub ga_s: f64,
    /// QP per drone, ms.
    pub qp_ms: Vec<f64>,
    /// Negotiation, ms of the shared clock.
    pub negotiation_ms: f64,
    /// Whole run, wall s.
    pub wall_s: f64,
}

/// A phase.
#[derive(Debug, Clone, Serialize)]
pub struct PhaseInfo {
    /// Name.
    pub name: String,
    /// Shared clock at its end, s.
    pub sim_s: f64,
    /// Wall clock at its end, s.
    pub wall_s: f64,
}

fn rect(r: &ground::geometry::Rect) -> [f64; 4] {
    [r.x_min, r.y_min, r.x_max, r.y_max]
}

/// Negotiation totals of a run.
pub fn negotiation(run: &RunResult) -> NegotiationInfo {
    let reps: Vec<_> = run.drones.iter().map(|d| &d.report).collect();
    let crcs: Vec<Option<u32>> = reps
        .iter()
        .map(|r| r.negotiation.committed_at.map(|_| r.negotiation.vector_crc))
        .collect();
    let converged = crcs.iter().all(|c| c.is_some() && *c == crcs[0]);
    let first_qp = reps
        .iter()
        .filter_map(|r| r.plan_at)
        .fold(f64::INFINITY, f64::min);
    let last_commit = reps
        .iter()
        .filter_map(|r| r.negotiation.committed_at)
        .fold(f64::NEG_INFINITY, f64::max);
    let dt = run.ground.planned.leader.dt;
    let stretch: Vec<f64> = reps
        .iter()
        .find_map(|r| r.trajectory.as_ref())
        .map_or(Vec::new(), |t| t.dt.iter().map(|&x| x / dt).collect());
    NegotiationInfo {
        stretched: stretch.iter().filter(|&&s| s > 1.0 + 1e-6).count(),
        max_stretch: stretch.iter().copied().reduce(f64::max).unwrap_or(f64::NAN),
        stretch,
        rounds: reps.iter().map(|r| r.negotiation.rounds).max().unwrap_or(0),
        messages: reps.iter().map(|r| r.negotiation.messages).sum(),
        bytes: reps.iter().map(|r| r.negotiation.bytes).sum(),
        converged,
        duration_ms: if converged {
            (last_commit - first_qp) * 1e3
        } else {
            f64::NAN
        },
    }
}

/// Builds the file content.
pub fn build(run: &RunResult, mode: &str, metrics: Option<Metrics>) -> FlightFile {
    let g = &run.ground;
    let sc = &g.planned.scenario;
    let n = &run.ground.planned;
    let launch = run.launch_s.unwrap_or(0.0);
    let agreed = run.drones.iter().find_map(|d| d.report.trajectory.as_ref());
    let net = &run.ground_network;
    let outcome = run.outcome.as_str();
    FlightFile {
        format: 1,
        scenario: sc.name.clone(),
        mode: mode.into(),
        outcome: outcome.into(),
        message: run.outcome.message(),
        network: NetworkInfo {
            seed: net.seed,
            loss: net.loss,
            delay_ms: net.delay_ms,
            jitter_ms: net.jitter_ms,
            duplicate: net.duplicate,
            reorder: net.reorder,
            topology: net.topology.to_string(),
            cut_off: net.cut_off.clone(),
        },
        dt: n.leader.dt,
        launch_s: run.launch_s,
        intervals: agreed.map_or(Vec::new(), |t| t.dt.clone()),
        times: agreed.map_or(Vec::new(), |t| t.t.clone()),
        leader: LeaderInfo {
            t: n.leader.times(),
            p: n.leader.p.clone(),
            arrival_step: n.leader.arrival_step,
            d_safe: n.leader.d_safe,
            corridor_radius: n.corridor_radius.clone(),
        },
        obstacles: sc
            .obstacles
            .iter()
            .map(|o| ObstacleInfo {
                raw: rect(&o.raw()),
                inflated: rect(&o.inflated(sc.drones.radius)),
            })
            .collect(),
        formation: FormationInfo {
            slots: g.formation.slots.clone(),
            narrowest: g.formation.narrowest.clone(),
            d_i_safe: g.formation.d_i_safe.clone(),
            radius: sc.drones.radius,
            min_separation: sc.drones.min_separation,
            v_max: sc.limits.v_max,
            a_max: sc.limits.a_max,
        },
        drones: run
            .drones
            .iter()
            .enumerate()
            .map(|(k, d)| {
                let r = &d.report;
                DroneInfo {
                    id: k,
                    sysid: (k + 1) as u8,
                    state: format!("{:?}", r.state),
                    start: d.start,
                    launch_s: r.launch_at,
                    t: r.trajectory.as_ref().map_or(Vec::new(), |t| t.t.clone()),
                    p: r.trajectory.as_ref().map_or(Vec::new(), |t| t.p.clone()),
                    intervals: r
                        .negotiation
                        .intervals
                        .iter()
                        .map(|&x| f64::from(x))
                        .collect(),
                    flown: Flown {
                        t: d.flown_t.iter().map(|t| t - launch).collect(),
                        p: d.flown_p.clone(),
                        v: d.flown_v.clone(),
                        a: d.flown_a.clone(),
                    },
                    qp: r.qp.as_ref().map(|q| QpInfo {
                        ms: q.ms,
                        status: q.status.clone(),
                        iterations: q.iterations,
                        objective: q.objective,
                        dropped_neighbour_constraints: q.dropped_neighbour_constraints,
                        dropped_neighbour_constraints_violated: q
                            .dropped_neighbour_constraints_violated,
                    }),
                    negotiation: Some(DroneNegotiationInfo {
                        rounds: r.negotiation.rounds,
                        messages: r.negotiation.messages,
                        bytes: r.negotiation.bytes,
                        committed_at_s: r.negotiation.committed_at,
                        vector_crc: r.negotiation.vector_crc,
                        all_committed: r.negotiation.all_committed,
                    }),
                    autopilot: AutopilotInfo {
                        setpoints: d.autopilot.setpoints,
                        heartbeats: d.autopilot.heartbeats,
                        ignored: d.autopilot.ignored,
                        failsafes: d.autopilot.failsafes,
                    },
                }
            })
            .collect(),
        metrics,
        negotiation: Some(negotiation(run)),
        uplink: Some(UplinkInfo {
            frames: run.uplink.frames,
            resent: run.uplink.resent,
            bytes: run.uplink.bytes,
            complete_s: run.uplink.complete_s,
        }),
        network_stats: NetStatsInfo {
            sent: run.net.sent,
            lost: run.net.lost,
            duplicated: run.net.duplicated,
            reordered: run.net.reordered,
            delivered: run.net.delivered,
        },
        timing: TimingInfo {
            milp_s: g.milp_s,
            ga_s: g.ga_s,
            qp_ms: run
                .drones
                .iter()
                .map(|d| d.report.qp.as_ref().map_or(f64::NAN, |q| q.ms))
                .collect(),
            negotiation_ms: negotiation(run).duration_ms,
            wall_s: run.wall_s,
        },
        phases: run
            .phases
            .iter()
            .map(|p| PhaseInfo {
                name: p.name.clone(),
                sim_s: p.sim_s,
                wall_s: p.wall_s,
            })
            .collect(),
        world: None,
    }
}
