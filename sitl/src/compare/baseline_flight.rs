//! The `flight.json` of an online baseline, in `sitl run`'s format: what
//! does not apply to a method without a plan, a negotiation or an uplink
//! is empty or null (docs/compare.md).

use ground::scenario::Scenario;

use super::guide::Guide;
use super::online::OnlineRun;
use super::score;
use crate::flight::{self, FlightFile};
use crate::metrics::{self, Metrics, SeedFigures};
use crate::net::NetworkConfig;

fn rect(r: &ground::geometry::Rect) -> [f64; 4] {
    [r.x_min, r.y_min, r.x_max, r.y_max]
}

/// The flight.json of an online baseline: what applies to a method without
/// a plan, a negotiation or an uplink is empty or null.
pub(crate) fn online_flight(
    sc: &Scenario,
    method: &str,
    run: &OnlineRun,
    guide: &Guide,
    net: &NetworkConfig,
) -> FlightFile {
    let (lt, lp) = guide.samples(sc.horizon.dt, run.flown_s);
    let flown: Vec<flight::Flown> = run
        .drones
        .iter()
        .map(|d| flight::Flown {
            t: d.flown_t.clone(),
            p: d.flown_p.clone(),
            v: d.flown_v.clone(),
            a: d.flown_a.clone(),
        })
        .collect();
    let s = score::score(sc, (&lt, &lp), &flown);
    let nan = f64::NAN;
    let metrics = Metrics {
        formation_error_m2: s.formation_error_m2,
        formation_error_agreed_m2: nan,
        formation_error_samples: s.formation_error_samples,
        arrival_time_s: s.arrival_s.unwrap_or(nan),
        arrival_time_nominal_s: nan,
        min_obstacle_clearance_m: s.min_clearance_inflated_m,
        min_raw_obstacle_clearance_m: s.min_clearance_raw_m,
        min_obstacle_clearance_per_drone_m: metrics::flown_figures(
            sc,
            &flown
                .iter()
                .map(|f| metrics::FlownPath {
                    t: &f.t,
                    p: &f.p,
                    v: &f.v,
                    a: &f.a,
                })
                .collect::<Vec<_>>(),
            0.0,
            sc.horizon.dt,
            0.0,
        )
        .min_obstacle_clearance_per_drone_m,
        min_inter_drone_m: s.min_inter_drone_m,
        contact_distance_m: 2.0 * sc.drones.radius,
        collisions: s.collisions,
        max_speed: s.max_speed,
        max_accel: s.max_accel,
        agreed_max_speed: nan,
        agreed_max_accel: nan,
        v_max: sc.limits.v_max,
        a_max: sc.limits.a_max,
        tracking_error_max_m: nan,
        tracking_error_rms_m: nan,
        tracking_error_max_per_drone_m: Vec::new(),
        seed: SeedFigures {
            formation_error_m2: metrics::SEED_FORMATION_ERROR_M2,
            vector_field_m2: metrics::SEED_VECTOR_FIELD_M2,
            distributed_mpc_m2: metrics::SEED_DMPC_M2,
            arrival_time_s: metrics::SEED_ARRIVAL_S,
        },
    };
    FlightFile {
        format: 1,
        scenario: sc.name.clone(),
        mode: format!("online:{method}"),
        // The baselines fly the ideal autopilot.
        world: None,
        outcome: "flown".into(),
        message: format!(
            "{method}: {:.2} s flown by {} drones, online controller at the setpoint rate (no plan, no negotiation)",
            run.flown_s,
            run.drones.len()
        ),
        network: network_info(net),
        dt: sc.horizon.dt,
        launch_s: Some(0.0),
        intervals: Vec::new(),
        times: Vec::new(),
        leader: flight::LeaderInfo {
            t: lt.clone(),
            p: lp.clone(),
            arrival_step: 0,
            d_safe: nan,
            corridor_radius: Vec::new(),
        },
        obstacles: sc
            .obstacles
            .iter()
            .map(|o| flight::ObstacleInfo {
                raw: rect(&o.raw()),
                inflated: rect(&o.inflated(sc.drones.radius)),
            })
            .collect(),
        formation: flight::FormationInfo {
            slots: sc.drones.slots.clone(),
            narrowest: Vec::new(),
            d_i_safe: Vec::new(),
            radius: sc.drones.radius,
            min_separation: sc.drones.min_separation,
            v_max: sc.limits.v_max,
            a_max: sc.limits.a_max,
        },
        drones: run
            .drones
            .iter()
            .zip(flown)
            .enumerate()
            .map(|(k, (d, fl))| flight::DroneInfo {
                id: k,
                sysid: (k + 1) as u8,
                state: "Online".into(),
                start: d.start,
                launch_s: Some(0.0),
                t: Vec::new(),
                p: Vec::new(),
                intervals: Vec::new(),
                flown: fl,
                qp: None,
                negotiation: None,
                autopilot: flight::AutopilotInfo {
                    setpoints: d.autopilot.setpoints,
                    heartbeats: d.autopilot.heartbeats,
                    ignored: d.autopilot.ignored,
                    failsafes: d.autopilot.failsafes,
                },
            })
            .collect(),
        metrics: Some(metrics),
        negotiation: None,
        uplink: None,
        network_stats: flight::NetStatsInfo {
            sent: run.net.sent,
            lost: run.net.lost,
            duplicated: run.net.duplicated,
            reordered: run.net.reordered,
            delivered: run.net.delivered,
        },
        timing: flight::TimingInfo {
            milp_s: nan,
            ga_s: nan,
            qp_ms: Vec::new(),
            negotiation_ms: nan,
            wall_s: run.wall_s,
        },
        phases: vec![flight::PhaseInfo {
            name: "flight".into(),
            sim_s: run.flown_s,
            wall_s: run.wall_s,
        }],
    }
}

pub(crate) fn network_info(net: &NetworkConfig) -> flight::NetworkInfo {
    flight::NetworkInfo {
        seed: net.seed,
        loss: net.loss,
        delay_ms: net.delay_ms,
        jitter_ms: net.jitter_ms,
        duplicate: net.duplicate,
        reorder: net.reorder,
        topology: net.topology.to_string(),
        cut_off: net.cut_off.clone(),
    }
}
