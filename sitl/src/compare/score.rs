//! One scoring for every method: the figures of a comparison row, computed
//! from nothing but the scenario and the flown samples a method's
//! `flight.json` holds (so anyone can recompute them from the files), with
//! the metric code of `sitl run` ([`crate::metrics::flown_figures`]).
//!
//! *Arrival* here is flown, the same for every method: drone k arrives at
//! the instant its flown path (straight between samples) comes closest to
//! its goal slot g_k, if that is within [`arrival_radius`] of it; the
//! formation has arrived when its last drone has. (A plane-crossing rule
//! missed the basic MILP, whose flight ends on the goal: its last drones
//! stop a few millimetres short of the plane.) g_k is slot
//! (h, l) about the goal at the goal velocity's heading: h to the left, l
//! behind. A goal at rest is reached when the drone first comes within the
//! radius. The cumulative formation error sums every t_s from the launch
//! to that arrival (to the end of the flight if it never arrives).

use ground::scenario::Scenario;
use serde::Serialize;

use crate::flight::Flown;
use crate::metrics::{flown_figures, FlownFigures, FlownPath};
use onboard::vec3::norm;

/// The figures of one method on one scenario.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Scores {
    /// Cumulative formation error, m² (the paper's definition).
    pub formation_error_m2: f64,
    /// Samples summed.
    pub formation_error_samples: usize,
    /// When the last drone reached its goal slot, s after the launch (null: never).
    pub arrival_s: Option<f64>,
    /// When the method's virtual leader (flight.json's `leader`: the MILP's
    /// on the nominal intervals, or the baselines' guide) came closest to
    /// the goal, if within the arrival radius, s.
    pub leader_arrival_s: Option<f64>,
    /// Smallest clearance of a drone centre from an inflated obstacle, m.
    pub min_clearance_inflated_m: f64,
    /// Smallest gap between a drone body and a raw obstacle, m.
    pub min_clearance_raw_m: f64,
    /// Episodes of a drone centre inside an inflated obstacle.
    pub penetrations: usize,
    /// Smallest centre distance between two drones, m.
    pub min_inter_drone_m: f64,
    /// Contact episodes (pairs closer than 2 r_u, bodies touching a raw obstacle).
    pub collisions: usize,
    /// Largest flown speed, m/s.
    pub max_speed: f64,
    /// Largest flown acceleration, m/s².
    pub max_accel: f64,
    /// Length of the recording, s.
    pub flown_s: f64,
}

/// Drone k's goal slot g_k and the unit direction of travel at the goal
/// (`None` for a goal at rest).
pub fn goal_slots(sc: &Scenario) -> (Vec<[f64; 3]>, Option<[f64; 3]>) {
    let (goal, gv) = (sc.leader.goal, sc.leader.goal_velocity);
    let moving = norm(gv) > 0.1;
    let d = [
        goal[0] - sc.leader.start[0],
        goal[1] - sc.leader.start[1],
        goal[2] - sc.leader.start[2],
    ];
    let th = if gv[0].hypot(gv[1]) > 0.1 {
        gv[1].atan2(gv[0])
    } else {
        d[1].atan2(d[0])
    };
    let (s, c) = th.sin_cos();
    let slots = sc
        .drones
        .slots
        .iter()
        .map(|h| {
            [
                goal[0] - h[0] * s - h[1] * c,
                goal[1] + h[0] * c - h[1] * s,
                goal[2],
            ]
        })
        .collect();
    (slots, moving.then(|| gv.map(|x| x / norm(gv))))
}

/// How close to its goal slot a drone must pass, m.
pub fn arrival_radius(sc: &Scenario) -> f64 {
    sc.drones.min_separation.max(1.0)
}

/// When drone paths `t`, `p` (one per drone) have all arrived (see the
/// module doc), s on their clock.
pub fn arrival(sc: &Scenario, paths: &[(&[f64], &[[f64; 3]])]) -> Option<f64> {
    let (slots, dir) = goal_slots(sc);
    let r = arrival_radius(sc);
    let mut last: f64 = f64::NEG_INFINITY;
    for (k, (ts, ps)) in paths.iter().enumerate() {
        let g = slots[k];
        let when = match dir {
            Some(_) => closest_approach(ts, ps, g)
                .filter(|&(_, d)| d <= r)
                .map(|(t, _)| t),
            None => ts
                .iter()
                .zip(ps.iter())
                .find(|(_, p)| norm([p[0] - g[0], p[1] - g[1], p[2] - g[2]]) <= r)
                .map(|(t, _)| *t),
        };
        last = last.max(when?);
    }
    last.is_finite().then_some(last)
}

/// When a path, straight between samples, comes closest to `g`, and how
/// close (the first such instant).
fn closest_approach(ts: &[f64], ps: &[[f64; 3]], g: [f64; 3]) -> Option<(f64, f64)> {
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let mut best: Option<(f64, f64)> = ps.first().map(|p| (ts[0], norm(sub(*p, g))));
    for i in 1..ps.len() {
        let (a, b) = (ps[i - 1], ps[i]);
        let ab = sub(b, a);
        let len2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
        let ag = sub(g, a);
        let u = if len2 > 0.0 {
            ((ag[0] * ab[0] + ag[1] * ab[1] + ag[2] * ab[2]) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = [a[0] + u * ab[0], a[1] + u * ab[1], a[2] + u * ab[2]];
        let d = norm(sub(q, g));
        if best.is_none_or(|(_, bd)| d < bd) {
            best = Some((ts[i - 1] + u * (ts[i] - ts[i - 1]), d));
        }
    }
    best
}

/// Scores the flown samples of a `flight.json` (times from the launch) and
/// its leader's samples.
pub fn score(sc: &Scenario, leader: (&[f64], &[[f64; 3]]), flown: &[Flown]) -> Scores {
    let leader_arrival_s = closest_approach(leader.0, leader.1, sc.leader.goal)
        .filter(|&(_, d)| d <= arrival_radius(sc))
        .map(|(t, _)| t);
    let paths: Vec<(&[f64], &[[f64; 3]])> = flown
        .iter()
        .map(|f| (f.t.as_slice(), f.p.as_slice()))
        .collect();
    let arrival_s = arrival(sc, &paths);
    let flown_s = flown
        .iter()
        .filter_map(|f| f.t.last().copied())
        .fold(0.0, f64::max);
    let fp: Vec<FlownPath<'_>> = flown
        .iter()
        .map(|f| FlownPath {
            t: &f.t,
            p: &f.p,
            v: &f.v,
            a: &f.a,
        })
        .collect();
    let FlownFigures {
        formation_error_m2,
        formation_error_samples,
        min_obstacle_clearance_m,
        min_raw_obstacle_clearance_m,
        penetrations,
        min_inter_drone_m,
        collisions,
        max_speed,
        max_accel,
        ..
    } = flown_figures(sc, &fp, 0.0, sc.horizon.dt, arrival_s.unwrap_or(flown_s));
    Scores {
        formation_error_m2,
        formation_error_samples,
        arrival_s,
        leader_arrival_s,
        min_clearance_inflated_m: min_obstacle_clearance_m,
        min_clearance_raw_m: min_raw_obstacle_clearance_m,
        penetrations,
        min_inter_drone_m,
        collisions,
        max_speed,
        max_accel,
        flown_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrival_is_the_last_drone_crossing_its_goal_plane() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/paper-corridor.toml");
        let sc = ground::scenario::Scenario::load(&path).unwrap();
        let (slots, dir) = goal_slots(&sc);
        assert_eq!(dir, Some([0.0, 1.0, 0.0]));
        // Every drone flies north through its goal slot at 2 m/s, drone k
        // k seconds later than drone 0 (samples every 0.1 s; drone 3 passes
        // between two of them).
        let ts: Vec<f64> = (0..200).map(|i| i as f64 * 0.1).collect();
        let ps: Vec<Vec<[f64; 3]>> = slots
            .iter()
            .enumerate()
            .map(|(k, g)| {
                ts.iter()
                    .map(|t| {
                        [
                            g[0],
                            g[1] + 2.0 * (t - 5.0 - k as f64 - 0.01 * (k / 3) as f64 * 3.0),
                            g[2],
                        ]
                    })
                    .collect()
            })
            .collect();
        let paths: Vec<(&[f64], &[[f64; 3]])> =
            ps.iter().map(|p| (ts.as_slice(), p.as_slice())).collect();
        let t = arrival(&sc, &paths).unwrap();
        assert!((t - 8.03).abs() < 1e-9, "{t}");
        // A drone passing 3 m beside its slot never arrives; one that stops
        // 0.5 m short of it arrives where it stops.
        let mut wide = ps.clone();
        for p in &mut wide[2] {
            p[0] += 3.0;
        }
        let paths: Vec<(&[f64], &[[f64; 3]])> =
            wide.iter().map(|p| (ts.as_slice(), p.as_slice())).collect();
        assert_eq!(arrival(&sc, &paths), None);
        let mut short = ps.clone();
        for (t, p) in ts.iter().zip(&mut short[1]) {
            p[1] = slots[1][1] + (2.0 * (t - 6.0)).min(-0.5);
        }
        let paths: Vec<(&[f64], &[[f64; 3]])> = short
            .iter()
            .map(|p| (ts.as_slice(), p.as_slice()))
            .collect();
        let t = arrival(&sc, &paths).unwrap();
        assert!((t - 8.03).abs() < 1e-9, "{t}");
    }
}
