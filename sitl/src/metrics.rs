//! The measurements of a run, as defined in `docs/metrics.md`.
//!
//! Everything is computed from what the drones flew (the simulated
//! autopilots' recorded states) and from the agreed trajectories, never
//! from what a drone claims about itself.

use serde::Serialize;

use crate::result::RunResult;
use crate::trajectory::discrete_limits;

/// The seed's cumulative formation error for its method, m².
pub const SEED_FORMATION_ERROR_M2: f64 = 70.943;
/// The seed's figure for a vector field, m².
pub const SEED_VECTOR_FIELD_M2: f64 = 96.756;
/// The seed's figure for distributed MPC, m².
pub const SEED_DMPC_M2: f64 = 79.402;
/// The seed's arrival time, s.
pub const SEED_ARRIVAL_S: f64 = 12.0;

/// The metric table (flight.json's `metrics`).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Metrics {
    /// Cumulative formation error of the flown paths, m².
    pub formation_error_m2: f64,
    /// The same on the agreed trajectories, m².
    pub formation_error_agreed_m2: f64,
    /// Samples summed (every t_s from the launch to the arrival).
    pub formation_error_samples: usize,
    /// Agreed time of the arrival waypoint after the launch, s.
    pub arrival_time_s: f64,
    /// The leader's arrival on the nominal intervals, s.
    pub arrival_time_nominal_s: f64,
    /// Smallest clearance of any drone centre from any inflated obstacle
    /// (continuous over the flown path; negative = inside), m.
    pub min_obstacle_clearance_m: f64,
    /// Smallest gap between any drone body (radius r_u) and any raw obstacle, m.
    pub min_raw_obstacle_clearance_m: f64,
    /// Per drone, the inflated clearance, m.
    pub min_obstacle_clearance_per_drone_m: Vec<f64>,
    /// Smallest centre distance between two drones (continuous), m.
    pub min_inter_drone_m: f64,
    /// 2 r_u, m.
    pub contact_distance_m: f64,
    /// Contacts: drone pairs closer than 2 r_u, plus drones whose body
    /// touches a raw obstacle (each counted once per episode).
    pub collisions: usize,
    /// Largest flown speed, m/s.
    pub max_speed: f64,
    /// Largest flown acceleration, m/s².
    pub max_accel: f64,
    /// Largest speed of the agreed trajectories (discrete), m/s.
    pub agreed_max_speed: f64,
    /// Largest acceleration of the agreed trajectories (discrete), m/s².
    pub agreed_max_accel: f64,
    /// v_max, m/s.
    pub v_max: f64,
    /// a_max, m/s².
    pub a_max: f64,
    /// Largest distance between the flown position and the agreed one on
    /// the drone's own flight clock (its pauses taken out), m.
    pub tracking_error_max_m: f64,
    /// Root mean square of that distance over all samples, m.
    pub tracking_error_rms_m: f64,
    /// Per drone, the largest tracking error, m.
    pub tracking_error_max_per_drone_m: Vec<f64>,
    /// The seed's figures, for the table.
    pub seed: SeedFigures,
}

/// The seed's numbers.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SeedFigures {
    /// Its method, m².
    pub formation_error_m2: f64,
    /// Vector field, m².
    pub vector_field_m2: f64,
    /// Distributed MPC, m².
    pub distributed_mpc_m2: f64,
    /// Arrival, s.
    pub arrival_time_s: f64,
}

/// Linear interpolation of a sampled path at time `t` (clamped).
pub fn interpolate(ts: &[f64], ps: &[[f64; 3]], t: f64) -> [f64; 3] {
    if ts.is_empty() {
        return [f64::NAN; 3];
    }
    if t <= ts[0] {
        return ps[0];
    }
    if t >= ts[ts.len() - 1] {
        return ps[ps.len() - 1];
    }
    let i = ts.partition_point(|&x| x <= t) - 1;
    let u = (t - ts[i]) / (ts[i + 1] - ts[i]);
    let (a, b) = (ps[i], ps[i + 1]);
    [
        a[0] + u * (b[0] - a[0]),
        a[1] + u * (b[1] - a[1]),
        a[2] + u * (b[2] - a[2]),
    ]
}

// The distances below are this file's own, not `onboard::vec3`: the
// metrics check the plan's safety claims (collisions, separation,
// clearance, speeds flown), and a shared helper's bug would hide itself.
fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    norm([a[0] - b[0], a[1] - b[1], a[2] - b[2]])
}

/// Smallest distance between two points moving linearly from a0 to a1 and
/// b0 to b1 over the same interval.
pub fn closest_approach(a0: [f64; 3], a1: [f64; 3], b0: [f64; 3], b1: [f64; 3]) -> f64 {
    let r0 = [a0[0] - b0[0], a0[1] - b0[1], a0[2] - b0[2]];
    let d = [
        a1[0] - b1[0] - r0[0],
        a1[1] - b1[1] - r0[1],
        a1[2] - b1[2] - r0[2],
    ];
    let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let s = if dd > 0.0 {
        (-(r0[0] * d[0] + r0[1] * d[1] + r0[2] * d[2]) / dd).clamp(0.0, 1.0)
    } else {
        0.0
    };
    norm([r0[0] + s * d[0], r0[1] + s * d[1], r0[2] + s * d[2]])
}

/// Cumulative formation error of positions `at(k, t)` sampled every `dt`
/// from 0 to `until` (inclusive): Σ_samples mean_pairs (d_ij(t) − d_ij(0))².
pub fn formation_error(
    k_count: usize,
    dt: f64,
    until: f64,
    at: impl Fn(usize, f64) -> [f64; 3],
) -> (f64, usize) {
    let pairs: Vec<(usize, usize)> = (0..k_count)
        .flat_map(|i| (i + 1..k_count).map(move |j| (i, j)))
        .collect();
    if pairs.is_empty() {
        return (0.0, 0);
    }
    let d0: Vec<f64> = pairs
        .iter()
        .map(|&(i, j)| dist(at(i, 0.0), at(j, 0.0)))
        .collect();
    let samples = (until / dt + 1e-9).floor() as usize + 1;
    let mut sum = 0.0;
    for s in 0..samples {
        let t = s as f64 * dt;
        let mean: f64 = pairs
            .iter()
            .zip(&d0)
            .map(|(&(i, j), d0)| (dist(at(i, t), at(j, t)) - d0).powi(2))
            .sum::<f64>()
            / pairs.len() as f64;
        sum += mean;
    }
    (sum, samples)
}

/// Signed clearance of the moving segment a→b from rectangle `r`: the
/// distance when disjoint, otherwise minus the deepest endpoint penetration
/// (0 when it only crosses a corner region).
pub fn segment_clearance(r: &ground::geometry::Rect, a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = r.segment_distance(a, b);
    if d > 0.0 {
        return d;
    }
    let depth = |p: [f64; 2]| (-r.side_clearance(p)).max(0.0);
    -(depth(a).max(depth(b)))
}

/// One drone's recorded flight, times on any common clock.
#[derive(Debug, Clone, Copy)]
pub struct FlownPath<'a> {
    /// Sample times, s.
    pub t: &'a [f64],
    /// Positions, ENU m.
    pub p: &'a [[f64; 3]],
    /// Velocities, m/s.
    pub v: &'a [[f64; 3]],
    /// Accelerations, m/s².
    pub a: &'a [[f64; 3]],
}

/// The figures that need nothing but the flown paths and the map: what
/// `sitl compare` scores every method with, and the flown part of
/// [`Metrics`].
#[derive(Debug, Clone, PartialEq)]
pub struct FlownFigures {
    /// Cumulative formation error, m² ([`formation_error`]).
    pub formation_error_m2: f64,
    /// Samples summed.
    pub formation_error_samples: usize,
    /// Smallest signed clearance of a drone centre from an inflated obstacle, m.
    pub min_obstacle_clearance_m: f64,
    /// Smallest gap between a drone body and a raw obstacle, m.
    pub min_raw_obstacle_clearance_m: f64,
    /// Per drone, the inflated clearance, m.
    pub min_obstacle_clearance_per_drone_m: Vec<f64>,
    /// Episodes of a drone centre inside an inflated obstacle.
    pub penetrations: usize,
    /// Smallest centre distance between two drones (continuous), m.
    pub min_inter_drone_m: f64,
    /// Contact episodes: drone pairs closer than 2 r_u, and drone bodies
    /// touching a raw obstacle.
    pub collisions: usize,
    /// Largest flown speed, m/s.
    pub max_speed: f64,
    /// Largest flown acceleration, m/s².
    pub max_accel: f64,
}

/// Scores flown paths on `sc`'s map: the formation error sampled every
/// `dt` from `launch` (t = 0) to `launch + until`, and every clearance,
/// contact and limit figure over the whole recording.
pub fn flown_figures(
    sc: &ground::scenario::Scenario,
    paths: &[FlownPath<'_>],
    launch: f64,
    dt: f64,
    until: f64,
) -> FlownFigures {
    let k_count = paths.len();
    let r_u = sc.drones.radius;
    let flown_at = |k: usize, t: f64| interpolate(paths[k].t, paths[k].p, launch + t);
    let (formation_error_m2, formation_error_samples) =
        formation_error(k_count, dt, until, flown_at);
    let inflated = sc.inflated_obstacles();
    let raw = sc.raw_obstacles();
    let mut min_inf = f64::INFINITY;
    let mut min_raw = f64::INFINITY;
    let mut per_drone = Vec::new();
    let (mut collisions, mut penetrations) = (0, 0);
    let mut max_speed: f64 = 0.0;
    let mut max_accel: f64 = 0.0;
    for d in paths {
        let mut m_k = f64::INFINITY;
        let (mut touching, mut inside) = (false, false);
        for w in d.p.windows(2) {
            let (a, b) = ([w[0][0], w[0][1]], [w[1][0], w[1][1]]);
            let mut seg = f64::INFINITY;
            for r in &inflated {
                seg = seg.min(segment_clearance(r, a, b));
            }
            m_k = m_k.min(seg);
            if seg < 0.0 && !inside {
                penetrations += 1;
            }
            inside = seg < 0.0;
            let mut gap = f64::INFINITY;
            for r in &raw {
                gap = gap.min(segment_clearance(r, a, b) - r_u);
            }
            min_raw = min_raw.min(gap);
            if gap < 0.0 && !touching {
                collisions += 1;
            }
            touching = gap < 0.0;
        }
        min_inf = min_inf.min(m_k);
        per_drone.push(m_k);
        for v in d.v {
            max_speed = max_speed.max(norm(*v));
        }
        for a in d.a {
            max_accel = max_accel.max(norm(*a));
        }
    }
    let mut min_pair = f64::INFINITY;
    for i in 0..k_count {
        for j in i + 1..k_count {
            let (a, b) = (&paths[i], &paths[j]);
            let mut touching = false;
            for s in 1..a.t.len() {
                let (t0, t1) = (a.t[s - 1], a.t[s]);
                let (b0, b1) = (interpolate(b.t, b.p, t0), interpolate(b.t, b.p, t1));
                let m = closest_approach(a.p[s - 1], a.p[s], b0, b1);
                min_pair = min_pair.min(m);
                if m < 2.0 * r_u && !touching {
                    collisions += 1;
                }
                touching = m < 2.0 * r_u;
            }
        }
    }
    FlownFigures {
        formation_error_m2,
        formation_error_samples,
        min_obstacle_clearance_m: min_inf,
        min_raw_obstacle_clearance_m: min_raw,
        min_obstacle_clearance_per_drone_m: per_drone,
        penetrations,
        min_inter_drone_m: min_pair,
        collisions,
        max_speed,
        max_accel,
    }
}

/// The flight clock's pause at shared time `t`, s, from a node's
/// `paused_log` (linear between entries, 0 before the first).
pub fn paused_at(log: &[(f64, f64)], t: f64) -> f64 {
    let i = log.partition_point(|e| e.0 <= t);
    match (i.checked_sub(1).map(|j| log[j]), log.get(i)) {
        (None, _) => 0.0,
        (Some((_, p)), None) => p,
        (Some((t0, p0)), Some(&(t1, p1))) => p0 + (p1 - p0) * (t - t0) / (t1 - t0),
    }
}

/// Computes every metric of a flown run.
pub fn compute(run: &RunResult) -> Metrics {
    let sc = &run.ground.planned.scenario;
    let k_count = run.drones.len();
    let launch = run.launch_s.unwrap_or(0.0);
    let dt_nominal = run.ground.planned.leader.dt;
    let arrival_idx = run.ground.planned.leader.arrival_step - 1;
    let traj = |k: usize| run.drones[k].report.trajectory.as_ref();
    let arrival_time_s = traj(0).map_or(f64::NAN, |t| t.t[arrival_idx.min(t.t.len() - 1)]);
    let paths: Vec<FlownPath<'_>> = run
        .drones
        .iter()
        .map(|d| FlownPath {
            t: &d.flown_t,
            p: &d.flown_p,
            v: &d.flown_v,
            a: &d.flown_a,
        })
        .collect();
    let flown = flown_figures(sc, &paths, launch, dt_nominal, arrival_time_s);
    let agreed_at = |k: usize, t: f64| traj(k).map_or([f64::NAN; 3], |tr| tr.sample(t).0);
    let (formation_error_agreed_m2, _) =
        formation_error(k_count, dt_nominal, arrival_time_s, agreed_at);

    let mut track_max = Vec::new();
    let (mut sq, mut n_sq) = (0.0, 0usize);
    for (k, d) in run.drones.iter().enumerate() {
        let mut tm: f64 = 0.0;
        if let Some(tr) = traj(k) {
            for (t, p) in d.flown_t.iter().zip(&d.flown_p) {
                let tau = t - launch - paused_at(&d.report.paused_log, *t);
                let e = dist(*p, tr.sample(tau).0);
                tm = tm.max(e);
                sq += e * e;
                n_sq += 1;
            }
        }
        track_max.push(tm);
    }
    let (mut agreed_max_speed, mut agreed_max_accel): (f64, f64) = (0.0, 0.0);
    for k in 0..k_count {
        if let Some(tr) = traj(k) {
            let (s, a) = discrete_limits(&tr.p, &tr.dt);
            agreed_max_speed = s.iter().fold(agreed_max_speed, |m, &x| m.max(x));
            agreed_max_accel = a.iter().fold(agreed_max_accel, |m, &x| m.max(x));
        }
    }
    Metrics {
        formation_error_m2: flown.formation_error_m2,
        formation_error_agreed_m2,
        formation_error_samples: flown.formation_error_samples,
        arrival_time_s,
        arrival_time_nominal_s: run.ground.planned.leader.arrival_time_s(),
        min_obstacle_clearance_m: flown.min_obstacle_clearance_m,
        min_raw_obstacle_clearance_m: flown.min_raw_obstacle_clearance_m,
        min_obstacle_clearance_per_drone_m: flown.min_obstacle_clearance_per_drone_m,
        min_inter_drone_m: flown.min_inter_drone_m,
        contact_distance_m: 2.0 * sc.drones.radius,
        collisions: flown.collisions,
        max_speed: flown.max_speed,
        max_accel: flown.max_accel,
        agreed_max_speed,
        agreed_max_accel,
        v_max: sc.limits.v_max,
        a_max: sc.limits.a_max,
        tracking_error_max_m: track_max.iter().fold(0.0, |m: f64, &x| m.max(x)),
        tracking_error_rms_m: if n_sq > 0 {
            (sq / n_sq as f64).sqrt()
        } else {
            f64::NAN
        },
        tracking_error_max_per_drone_m: track_max,
        seed: SeedFigures {
            formation_error_m2: SEED_FORMATION_ERROR_M2,
            vector_field_m2: SEED_VECTOR_FIELD_M2,
            distributed_mpc_m2: SEED_DMPC_M2,
            arrival_time_s: SEED_ARRIVAL_S,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pause_is_linear_between_its_entries_and_holds_after_the_last() {
        let log = [(10.0, 0.0), (12.0, 2.0), (14.0, 2.0), (15.0, 2.5)];
        assert_eq!(paused_at(&log, 5.0), 0.0);
        assert_eq!(paused_at(&[], 5.0), 0.0);
        assert_eq!(paused_at(&log, 11.0), 1.0);
        assert_eq!(paused_at(&log, 13.0), 2.0);
        assert_eq!(paused_at(&log, 14.5), 2.25);
        assert_eq!(paused_at(&log, 99.0), 2.5);
    }

    #[test]
    fn closest_approach_between_samples() {
        // Two drones crossing: 1 m apart at both samples, touching in between.
        let m = closest_approach(
            [0.0, -0.5, 0.0],
            [0.0, 0.5, 0.0],
            [0.0, 0.5, 0.0],
            [0.0, -0.5, 0.0],
        );
        assert!(m < 1e-12);
        let m = closest_approach([0.0; 3], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [1.0, 2.0, 0.0]);
        assert!((m - 2.0).abs() < 1e-12);
    }

    #[test]
    fn formation_error_of_a_rigid_motion_is_zero_and_of_a_squeeze_is_not() {
        let rigid = |k: usize, t: f64| [k as f64, 3.0 * t, 2.0];
        assert_eq!(formation_error(3, 0.4, 12.0, rigid).0, 0.0);
        assert_eq!(formation_error(3, 0.4, 12.0, rigid).1, 31);
        let squeeze = |k: usize, t: f64| [k as f64 * (1.0 - 0.01 * t), 3.0 * t, 2.0];
        assert!(formation_error(3, 0.4, 12.0, squeeze).0 > 0.0);
    }

    #[test]
    fn segment_clearance_sees_a_corner_cut() {
        let r = ground::geometry::Rect::new([0.0, 0.0], [1.0, 1.0]);
        // Both endpoints outside and clear, the segment clips the corner.
        let c = segment_clearance(&r, [0.5, 1.4], [1.4, 0.5]);
        assert!(c <= 0.0);
        assert!(segment_clearance(&r, [2.0, -1.0], [2.0, 1.0]) == 1.0);
    }
}
