//! Guides the leader can fly: a search over lateral manoeuvres along the
//! start–goal line, for the warm start where no shortest path fits.
//!
//! The shortest path around the obstacles ([`super::guide`]) bends at
//! corners that a leader at cruise speed with a small a_max cannot follow,
//! and sampling it at a constant pace fixes when each obstacle is passed. In
//! a dense field no such guide fits the limits. This search proposes only
//! what the limits allow:
//!
//! - the progress along the start–goal line and the height follow fixed
//!   velocity profiles that reach the goal exactly at the chosen arrival
//!   step (trapezoidal integration, as in the model): the start's speed held
//!   for [`HOLDS`] steps, so that the first obstacles get the whole
//!   acceleration, then ramps at a share of a_max ([`RAMP_SHARES`]) to a
//!   cruise speed found by bisection and on to the goal's;
//! - the lateral offset from that line is found by dynamic programming over
//!   (offset, lateral speed), the speed on a grid of a_max·t_s /
//!   [`GRID_PER_ACCEL`], within what the speed and acceleration polytopes
//!   (their facets, inside the model's margin) leave after the fixed
//!   profiles. It keeps the margin from every obstacle at every waypoint
//!   (step-margin guard) or beyond one common side for both ends of every
//!   segment (shared sides), drops states that could not close on the
//!   goal's offset and lateral speed even in open space, and among the end
//!   states within [`END_TOLERANCE_M`] of the goal takes the nearest.
//!
//! The result is only a guide: the warm start fixes the binaries from where
//! its points stand, and the LP finds the best trajectory that keeps them
//! (or none, which costs that one LP).

use std::collections::HashMap;

use onboard::vec3::dot;

use super::polytope::Facet;
use crate::geometry::Rect;

/// Resolution of the offset at which two lattice states count as the same.
const OFFSET_BIN_M: f64 = 0.05;
/// Largest lateral offset searched, m.
const OFFSET_MAX_M: f64 = 30.0;
/// How far the guide's end may miss the goal laterally, m, counting
/// [`END_SPEED_S`] of its lateral speed error as distance (the LP closes
/// the rest; measured on the pillar fields, guides that missed by 0.235 m
/// or more never fitted).
pub const END_TOLERANCE_M: f64 = 0.1;
const END_SPEED_S: f64 = 1.0;
/// Weight of the total lateral speed change (m/s) against the miss (m)
/// when choosing among the end states.
const END_COST_WEIGHT: f64 = 0.01;
/// The lateral speed's grid step is a_max·t_s divided by this.
const GRID_PER_ACCEL: f64 = 8.0;
/// Shares of a_max that the ramps of the progress and the height profiles
/// use, the gentlest first: the first pair whose profiles reach the goal in
/// time and leave lateral room everywhere is searched (at (0.5, 0.1),
/// about 0.86·a_max is left for the lateral manoeuvres).
const RAMP_SHARES: [(f64, f64); 6] = [
    (0.5, 0.1),
    (0.5, 0.25),
    (0.7, 0.1),
    (0.7, 0.25),
    (0.85, 0.1),
    (0.85, 0.25),
];
/// Steps the start's progress and height speeds are held before the ramps
/// (6 steps, then 3, then none if those fail): the first obstacles get the
/// whole acceleration for the lateral manoeuvre.
const HOLDS: [usize; 3] = [6, 3, 0];
/// States kept per waypoint, the cheapest first (bounds the search time).
const STATES_MAX: usize = 40_000;

/// Per waypoint the range of lateral speed, per interval the range of its
/// change, m/s.
type Budgets = (Vec<(f64, f64)>, Vec<(f64, f64)>);

/// The leader's fixed states and limits, as the MILP sees them.
#[derive(Debug, Clone, Copy)]
pub struct Flight<'a> {
    pub start: ([f64; 3], [f64; 3]),
    pub goal: ([f64; 3], [f64; 3]),
    /// The speed and acceleration polytopes (in units of the limits), their
    /// facets' relative margins, and the limits.
    pub speed: (&'a [Facet], f64, f64),
    pub accel: (&'a [Facet], f64, f64),
    pub dt: f64,
}

/// The range of t for which `fixed + t·dir` lies in the polytope `facets`
/// scaled by `scale`, or `None` if it is empty.
fn line_range(facets: &[Facet], scale: f64, fixed: [f64; 3], dir: [f64; 3]) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for f in facets {
        let room = f.offset * scale - dot(f.normal, fixed);
        let k = dot(f.normal, dir);
        if k.abs() < 1e-12 {
            if room < 0.0 {
                return None;
            }
        } else if k > 0.0 {
            hi = hi.min(room / k);
        } else {
            lo = lo.max(room / k);
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// Velocities u_0..=u_j along one axis from `v0` to `vg` whose trapezoidal
/// integral over `j` steps of `dt` is `dist`: ramps at `rate` from `v0` to
/// a cruise speed and from it to `vg`, `v0` held for the first `hold`
/// steps. The cruise speed is found by bisection: the profile is the cruise
/// speed clamped between what both ends can ramp to, so the distance grows
/// with it. `None` if no cruise speed in [−`v_cap`, `v_cap`] covers the
/// distance.
fn profile(
    (v0, vg): (f64, f64),
    dist: f64,
    (j, dt): (usize, f64),
    (rate, hold): (f64, usize),
    v_cap: f64,
) -> Option<Vec<f64>> {
    if j < 2 + hold {
        return None;
    }
    let step = rate * dt;
    // The slowest and fastest speeds at w that both ends can ramp to, the
    // start's held for `hold` steps.
    let out = |w: usize| step * w.saturating_sub(hold) as f64;
    let lower = |w: usize| (v0 - out(w)).max(vg - step * (j - w) as f64);
    let upper = |w: usize| (v0 + out(w)).min(vg + step * (j - w) as f64);
    if (0..=j).any(|w| lower(w) > upper(w)) {
        return None;
    }
    // The cruise speed clamped between them: monotone in vc.
    let shape = |vc: f64| -> Vec<f64> { (0..=j).map(|w| vc.clamp(lower(w), upper(w))).collect() };
    let covered = |v: &[f64]| v.windows(2).map(|w| (w[0] + w[1]) * dt / 2.0).sum::<f64>();
    let (mut lo, mut hi) = (-v_cap, v_cap);
    if covered(&shape(lo)) > dist || covered(&shape(hi)) < dist {
        return None;
    }
    for _ in 0..60 {
        let mid = (lo + hi) / 2.0;
        if covered(&shape(mid)) < dist {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let v = shape((lo + hi) / 2.0);
    ((covered(&v) - dist).abs() < 1e-6).then_some(v)
}

/// The horizontal part of `u` along the unit `axis`.
fn along(u: [f64; 3], axis: [f64; 2]) -> f64 {
    u[0] * axis[0] + u[1] * axis[1]
}

#[derive(Clone, Copy)]
struct State {
    /// Lateral offset, m, and lateral speed in grid steps.
    e: f64,
    k: i32,
    cost: f64,
    parent: u32,
}

/// The guide's horizontal positions at waypoints 0..=`arrival` for an
/// arrival at step `arrival`, keeping `margin` from `obstacles`, or `None`
/// if the profiles do not fit the limits or no lateral manoeuvre of the
/// lattice keeps clear.
pub fn lattice_path(
    obstacles: &[Rect],
    flight: &Flight,
    arrival: usize,
    margin: f64,
    shared: bool,
) -> Option<Vec<[f64; 2]>> {
    let (p0, u0) = flight.start;
    let (pg, ug) = flight.goal;
    let dt = flight.dt;
    let d = [pg[0] - p0[0], pg[1] - p0[1]];
    let dist = d[0].hypot(d[1]);
    if dist < 1e-9 {
        return None;
    }
    let fwd = [d[0] / dist, d[1] / dist];
    let lat = [-fwd[1], fwd[0]];
    let (v_max, a_max) = (flight.speed.2, flight.accel.2);
    let axes = (fwd, lat);
    // Every hold and pair of ramp rates in turn, until one leaves room for
    // a lateral speed and acceleration everywhere and its lateral search
    // keeps clear: a pair with room can still have no lateral way through
    // where a steeper or gentler one has.
    HOLDS.iter().find_map(|&hold| {
        RAMP_SHARES.iter().find_map(|&(r, rz)| {
            let steps = (arrival, dt);
            let ends = (along(u0, fwd), along(ug, fwd));
            let vs = profile(ends, dist, steps, (a_max * r, hold), v_max)?;
            let vz = profile(
                (u0[2], ug[2]),
                pg[2] - p0[2],
                steps,
                (a_max * rz, hold),
                v_max,
            )?;
            let room = budgets(flight, arrival, axes, (&vs, &vz))?;
            lateral(obstacles, flight, arrival, margin, shared, axes, &vs, &room)
        })
    })
}

/// [`lattice_path`] for each of `arrivals`, the searches side by side
/// (one thread each), the results in the order of `arrivals`: each search
/// is deterministic, so they are what one search after the other gives.
pub fn lattice_paths(
    obstacles: &[Rect],
    flight: &Flight,
    arrivals: &[usize],
    margin: f64,
    shared: bool,
) -> Vec<Option<Vec<[f64; 2]>>> {
    let search = |j: usize| lattice_path(obstacles, flight, j, margin, shared);
    if arrivals.len() < 2 {
        return arrivals.iter().map(|&j| search(j)).collect();
    }
    std::thread::scope(|scope| {
        let running: Vec<_> = arrivals
            .iter()
            .map(|&j| scope.spawn(move || search(j)))
            .collect();
        // A search that panicked (none should) counts as finding nothing.
        running
            .into_iter()
            .map(|h| h.join().ok().flatten())
            .collect()
    })
}

/// What fixed progress and height profiles leave of the polytopes: per
/// waypoint the range of lateral speed (the fixed start's is unused), per
/// interval the range of lateral speed change, or `None` where nothing is
/// left.
fn budgets(
    flight: &Flight,
    arrival: usize,
    (fwd, lat): ([f64; 2], [f64; 2]),
    (vs, vz): (&[f64], &[f64]),
) -> Option<Budgets> {
    let dt = flight.dt;
    let dir = [lat[0], lat[1], 0.0];
    let (speed, speed_margin, v_max) = flight.speed;
    let (accel, accel_margin, a_max) = flight.accel;
    let mut speed_left = vec![(0.0, 0.0); arrival + 1];
    for w in 1..=arrival {
        let fixed = [vs[w] * fwd[0], vs[w] * fwd[1], vz[w]];
        let (lo, hi) = line_range(speed, 1.0 - speed_margin, fixed.map(|c| c / v_max), dir)?;
        speed_left[w] = (lo * v_max, hi * v_max);
    }
    let mut accel_left = Vec::with_capacity(arrival);
    for w in 0..arrival {
        let fixed = [
            (vs[w + 1] - vs[w]) * fwd[0],
            (vs[w + 1] - vs[w]) * fwd[1],
            vz[w + 1] - vz[w],
        ];
        let (lo, hi) = line_range(
            accel,
            1.0 - accel_margin,
            fixed.map(|c| c / (a_max * dt)),
            dir,
        )?;
        if lo > 0.0 || hi < 0.0 {
            return None;
        }
        accel_left.push((lo * a_max * dt, hi * a_max * dt));
    }
    Some((speed_left, accel_left))
}

/// The lateral search of [`lattice_path`] for fixed progress and height
/// profiles.
#[allow(clippy::too_many_arguments)]
fn lateral(
    obstacles: &[Rect],
    flight: &Flight,
    arrival: usize,
    margin: f64,
    shared: bool,
    (fwd, lat): ([f64; 2], [f64; 2]),
    vs: &[f64],
    (speed_left, accel_left): &Budgets,
) -> Option<Vec<[f64; 2]>> {
    let (p0, u0) = flight.start;
    let ug = flight.goal.1;
    let dt = flight.dt;
    let a_max = flight.accel.2;
    let q = a_max * dt / GRID_PER_ACCEL;
    // Per interval, the grid steps of lateral speed change that fit.
    let controls: Vec<(i32, i32)> = accel_left
        .iter()
        .map(|&(lo, hi)| ((lo / q).ceil() as i32, (hi / q).floor() as i32))
        .collect();
    // The offset is measured from the start–goal line: 0 at both ends.
    let (ev0, evg) = (along(u0, lat), along(ug, lat));
    let mut s = vec![0.0; arrival + 1];
    for w in 1..=arrival {
        s[w] = s[w - 1] + (vs[w - 1] + vs[w]) * dt / 2.0;
    }
    let at = |w: usize, e: f64| {
        [
            p0[0] + s[w] * fwd[0] + e * lat[0],
            p0[1] + s[w] * fwd[1] + e * lat[1],
        ]
    };
    // The obstacles that waypoint w's line of offsets comes within `margin`
    // of.
    let near: Vec<Vec<&Rect>> = (0..=arrival)
        .map(|w| {
            let (a, b) = (at(w, -OFFSET_MAX_M), at(w, OFFSET_MAX_M));
            obstacles
                .iter()
                .filter(|o| o.grown(margin).segment_intersects(a, b))
                .collect()
        })
        .collect();
    let clear = |w: usize, p: [f64; 2]| near[w].iter().all(|o| o.side_clearance(p) >= margin);
    // Both ends beyond one common side of every obstacle near either.
    let share = |w: usize, a: [f64; 2], b: [f64; 2]| {
        near[w]
            .iter()
            .chain(&near[w + 1])
            .all(|o| o.shared_side_clearance(a, b) >= margin)
    };
    // The most lateral acceleration any interval from w on allows, m/s².
    let mut reach_a = vec![0.0f64; arrival + 1];
    for w in (0..arrival).rev() {
        let (lo, hi) = accel_left[w];
        reach_a[w] = reach_a[w + 1].max(hi.max(-lo) / dt);
    }
    // Whether a state at waypoint w can still close on the goal's offset and
    // lateral speed with that acceleration and no obstacles: a necessary
    // condition, so the pruning loses no guide the search could end on.
    let closable = |w: usize, e: f64, ev: f64| {
        let t = (arrival - w) as f64 * dt;
        let a = reach_a[w];
        let slack = END_TOLERANCE_M + a * dt * dt;
        let dv = evg - ev;
        if dv.abs() > a * t + END_TOLERANCE_M / END_SPEED_S {
            return false;
        }
        if a * t <= dv.abs() {
            let mean = (ev + evg) / 2.0 * t;
            return (e + mean).abs() <= slack + (a * t * t);
        }
        // Bang-bang: the farthest offsets with the speed ending on evg.
        let area = |sign: f64| {
            let t1 = (sign * dv + a * t) / (2.0 * a);
            let peak = ev + sign * a * t1;
            (ev + peak) / 2.0 * t1 + (peak + evg) / 2.0 * (t - t1)
        };
        let (lo, hi) = (e + area(-1.0), e + area(1.0));
        lo - slack <= 0.0 && 0.0 <= hi + slack
    };
    let mut nodes: Vec<State> = vec![State {
        e: 0.0,
        k: 0,
        cost: 0.0,
        parent: u32::MAX,
    }];
    let mut layer: Vec<u32> = vec![0];
    for w in 0..arrival {
        let mut best: HashMap<(i64, i32), u32> = HashMap::new();
        for &id in &layer {
            let n = nodes[id as usize];
            let ev = ev0 + n.k as f64 * q;
            let pa = at(w, n.e);
            for c in controls[w].0..=controls[w].1 {
                let k = n.k + c;
                let ev1 = ev0 + k as f64 * q;
                let (lo, hi) = speed_left[w + 1];
                if ev1 < lo || ev1 > hi {
                    continue;
                }
                let e = n.e + (ev + ev1) * dt / 2.0;
                if e.abs() > OFFSET_MAX_M {
                    continue;
                }
                if !closable(w + 1, e, ev1) {
                    continue;
                }
                let pb = at(w + 1, e);
                let ok = if shared {
                    share(w, pa, pb)
                } else {
                    clear(w + 1, pb)
                };
                if !ok {
                    continue;
                }
                let cost = n.cost + (c as f64 * q).abs();
                let key = ((e / OFFSET_BIN_M).round() as i64, k);
                match best.get(&key) {
                    Some(&old) if nodes[old as usize].cost <= cost => {}
                    Some(&old) => {
                        nodes[old as usize] = State {
                            e,
                            k,
                            cost,
                            parent: id,
                        };
                    }
                    None => {
                        nodes.push(State {
                            e,
                            k,
                            cost,
                            parent: id,
                        });
                        best.insert(key, (nodes.len() - 1) as u32);
                    }
                }
            }
        }
        // In key order, so that ties are broken the same way every run.
        let mut keyed: Vec<((i64, i32), u32)> = best.into_iter().collect();
        keyed.sort_unstable_by_key(|&(key, _)| key);
        layer = keyed.into_iter().map(|(_, id)| id).collect();
        if layer.is_empty() {
            return None;
        }
        if layer.len() > STATES_MAX {
            layer.sort_by(|&a, &b| nodes[a as usize].cost.total_cmp(&nodes[b as usize].cost));
            layer.truncate(STATES_MAX);
        }
    }
    // The end state nearest the goal's offset and lateral speed (a second
    // of the speed's error counts as its distance), the cheaper among
    // equals; the LP closes what is left or rejects the guide.
    let miss = |id: u32| {
        let n = nodes[id as usize];
        n.e.abs() + (ev0 + n.k as f64 * q - evg).abs() * END_SPEED_S
    };
    let rank = |id: u32| miss(id) + END_COST_WEIGHT * nodes[id as usize].cost;
    let end = layer
        .iter()
        .copied()
        .min_by(|&a, &b| rank(a).total_cmp(&rank(b)))?;
    if miss(end) > END_TOLERANCE_M {
        return None;
    }
    let mut offsets = vec![0.0; arrival + 1];
    let mut id = end;
    for w in (0..=arrival).rev() {
        let n = nodes[id as usize];
        offsets[w] = n.e;
        id = n.parent;
    }
    Some((0..=arrival).map(|w| at(w, offsets[w])).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facets() -> &'static [Facet] {
        static F: std::sync::OnceLock<Vec<Facet>> = std::sync::OnceLock::new();
        F.get_or_init(|| crate::milp::polytope::inscribed_facets(8, 4))
    }

    fn flight() -> Flight<'static> {
        Flight {
            start: ([0.0, 0.0, 2.0], [0.0, 3.5, 0.0]),
            goal: ([3.0, 40.0, 5.0], [0.0, 3.5, 0.0]),
            speed: (facets(), 1e-5, 4.0),
            accel: (facets(), 1e-5, 0.4),
            dt: 0.4,
        }
    }

    #[test]
    fn profiles_integrate_to_the_distance_and_hold_the_start() {
        let dt = 0.4;
        for (j, hold) in [(29, 0), (29, 6), (33, 6)] {
            let v = profile((3.5, 3.0), 40.0, (j, dt), (0.2, hold), 4.0).unwrap();
            let dist: f64 = v.windows(2).map(|w| (w[0] + w[1]) * dt / 2.0).sum();
            assert!((dist - 40.0).abs() < 1e-6, "{dist}");
            assert_eq!((v[0], v[j]), (3.5, 3.0));
            assert!(v[..=hold].iter().all(|&x| x == 3.5), "{v:?}");
            for w in v.windows(2) {
                assert!((w[1] - w[0]).abs() <= 0.2 * dt + 1e-12, "{v:?}");
            }
        }
        // 40 m in 38 steps of 0.4 s averages 2.63 m/s: the cruise is slower.
        let v = profile((3.5, 3.5), 40.0, (38, dt), (0.34, 6), 4.0).unwrap();
        assert!(v[22] < 2.63, "{}", v[22]);
        // Ramps too gentle to slow down in time.
        assert!(profile((3.5, 3.5), 40.0, (38, dt), (0.2, 6), 4.0).is_none());
    }

    /// Checks a guide independently of the search: the horizontal
    /// velocities recovered from its positions by inverting the trapezoidal
    /// rule from the start velocity keep within v_max and a_max (the
    /// polytopes lie inside those balls), every waypoint keeps the margin,
    /// and the end is on the goal within the tolerance.
    fn check(path: &[[f64; 2]], obstacles: &[Rect], margin: f64, f: &Flight) {
        let dt = f.dt;
        let mut u = vec![[f.start.1[0], f.start.1[1]]];
        for w in path.windows(2) {
            let last = *u.last().unwrap();
            u.push([0, 1].map(|a| 2.0 * (w[1][a] - w[0][a]) / dt - last[a]));
        }
        for v in &u[1..] {
            assert!(v[0].hypot(v[1]) <= f.speed.2 * (1.0 + 1e-9), "{v:?}");
        }
        for w in u.windows(2) {
            let a = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) / dt;
            assert!(a <= f.accel.2 * (1.0 + 1e-9), "{a} m/s²");
        }
        for p in &path[1..] {
            for o in obstacles {
                assert!(o.side_clearance(*p) >= margin - 1e-9, "{p:?} near {o:?}");
            }
        }
        let end = path.last().unwrap();
        assert!((end[0] - f.goal.0[0]).hypot(end[1] - f.goal.0[1]) <= END_TOLERANCE_M + 1e-9);
    }

    #[test]
    fn open_space_gives_a_path_to_the_goal() {
        let f = flight();
        let path = lattice_path(&[], &f, 29, 0.8, false).expect("open space");
        assert_eq!(path.len(), 30);
        assert_eq!(path[0], [0.0, 0.0]);
        check(&path, &[], 0.8, &f);
    }

    #[test]
    fn a_pillar_on_the_line_is_passed_within_the_limits() {
        let f = flight();
        // On the start–goal line halfway.
        let pillar = Rect::new([1.5, 20.0], [0.7, 0.7]);
        for shared in [false, true] {
            let path = lattice_path(&[pillar], &f, 29, 0.8, shared).expect("around");
            check(&path, &[pillar], 0.8, &f);
            // It leaves the line by more than the pillar's half width plus
            // the margin.
            let off = path
                .iter()
                .map(|p| (p[0] - 0.075 * p[1]).abs())
                .fold(0.0, f64::max);
            assert!(off > 1.4, "{off}");
            if shared {
                for w in path.windows(2) {
                    assert!(!pillar.grown(0.8).segment_intersects(w[0], w[1]));
                }
            }
        }
    }

    /// The shared-sides guide at `arrival` with no margin, which must exist,
    /// checked as [`check`] does and with every segment's ends beyond one
    /// common side of every obstacle.
    fn checked_weave(obstacles: &[Rect], f: &Flight, arrival: usize) {
        let path = lattice_path(obstacles, f, arrival, 0.0, true).expect("a way through");
        check(&path, obstacles, 0.0, f);
        for w in path.windows(2) {
            for o in obstacles {
                assert!(o.shared_side_clearance(w[0], w[1]) >= -1e-9, "{w:?} {o:?}");
            }
        }
    }

    /// The twenty-pillar field of seed 4 (`crate::pillars`), where only slow
    /// weaves get through: at arrival step 54 the search finds one with the
    /// start's speed held for 3 steps (held for 6, or not at all, no pair of
    /// ramps has a lateral way through).
    #[test]
    fn a_slow_weave_through_twenty_pillars_holds_the_start_for_three_steps() {
        let (_, s) = crate::pillars::pillar_field(20, 4, false).unwrap();
        let obstacles = s.inflated_obstacles();
        let f = flight();
        assert_eq!(
            (f.start, f.goal),
            (
                (s.leader.start, s.leader.start_velocity),
                (s.leader.goal, s.leader.goal_velocity)
            )
        );
        checked_weave(&obstacles, &f, 54);
    }

    /// The same pillars grown by 0.7 m instead of 0.86 m (no drone radius):
    /// at arrival step 38, for every hold, the gentlest pair of ramps that
    /// leaves lateral room everywhere has no lateral way through, and a
    /// steeper pair has. (Of 30 pillar fields at both growths and arrival
    /// steps 28–59, this is the one case where going on past the first
    /// pair with room finds a guide that stopping there misses.)
    #[test]
    fn a_pair_of_ramps_without_a_way_through_is_passed_over() {
        let (_, s) = crate::pillars::pillar_field(20, 4, false).unwrap();
        let obstacles: Vec<Rect> = s
            .obstacles
            .iter()
            .map(|o| Rect::new(o.center, [0.7, 0.7]))
            .collect();
        checked_weave(&obstacles, &flight(), 38);
    }

    /// Side by side, the searches give what one after the other gives, in
    /// the order asked (the 0.86 m field above, where only the later
    /// arrival steps find a weave).
    #[test]
    fn searches_side_by_side_keep_their_order() {
        let (_, s) = crate::pillars::pillar_field(20, 4, false).unwrap();
        let obstacles = s.inflated_obstacles();
        let f = flight();
        let steps: Vec<usize> = (30..60).step_by(3).collect();
        let alone: Vec<_> = steps
            .iter()
            .map(|&j| lattice_path(&obstacles, &f, j, 0.0, true))
            .collect();
        assert!(alone.iter().any(Option::is_some) && alone.iter().any(Option::is_none));
        for width in [2, 3, steps.len()] {
            let together: Vec<_> = steps
                .chunks(width)
                .flat_map(|batch| lattice_paths(&obstacles, &f, batch, 0.0, true))
                .collect();
            assert_eq!(together, alone, "{width} at a time");
        }
    }

    #[test]
    fn a_wall_across_the_way_has_no_path() {
        let f = flight();
        let wall = Rect::new([1.5, 20.0], [40.0, 0.5]);
        assert!(lattice_path(&[wall], &f, 29, 0.0, true).is_none());
    }

    #[test]
    fn an_arrival_too_early_for_the_limits_has_no_path() {
        // 40 m in 10 steps of 0.4 s needs 10 m/s.
        assert!(lattice_path(&[], &flight(), 10, 0.0, false).is_none());
    }
}
