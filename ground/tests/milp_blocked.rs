//! Random maps that no trajectory can fly: each is refused before the
//! search, with its cause named (issue 32, item 2).
//!
//! Four kinds, drawn from the documented ranges of milp_random.rs (v_max
//! 1–10 m/s, a_max 0.2–4 m/s², t_s 0.1–1 s, 10–64 waypoints), the leader
//! flying north from (0, 0) at rest sideways:
//! - a wall of 2–4 pieces across the path with one gap narrower than the
//!   inflated drone, at a random place along it;
//! - a wall of 1–3 overlapping pieces across the path, no gap at all;
//! - a goal farther than v_max times the horizon;
//! - a start inside an inflated obstacle.
//!
//! Why the walls block, by the test's own argument rather than the
//! planner's: the walls reach L = 1.05·a_max·T²/16 + 1 m to either side,
//! T the horizon's last waypoint. Going round an end means a sideways
//! excursion to L and back to x = 0, at rest sideways at both ends; with
//! |a_x| ≤ a_max that takes at least 4·√(L/a_max) > T. Through the gap, the
//! leader's centre would have to keep the inflation plus the drone radius
//! from both sides, which a gap narrower than twice that does not allow.
//!
//! The search gets a budget of one LP iteration, so a verdict that relied
//! on HiGHS would come out as "no solution": every refusal here is the
//! presolve's, whatever the machine's load. The same walls with their gap
//! widened on the straight line are never refused (the map has a trajectory:
//! the straight flight through the gap).

mod common;

use common::Limits;
use ground::milp::{solve, MilpError, MilpOptions};
use ground::rng::SplitMix64;
use ground::scenario::Scenario;
use ground::verify::verify;

/// Inflation of every obstacle and the drone radius, m.
const INFLATION: f64 = 0.2;
const RADIUS: f64 = 0.16;
/// The least raw gap the leader's centre can pass: both inflations and
/// two radii.
const NEED: f64 = 2.0 * (INFLATION + RADIUS);

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    NarrowGap,
    Across,
    FarGoal,
    StartInside,
}

/// What a case expects, to check the cause against.
#[derive(Debug)]
enum Expect {
    /// The gap between these two obstacles, of this raw width, in a wall
    /// of this many pieces.
    Gap(usize, usize, f64, usize),
    /// These obstacles lie across.
    Across(usize),
    /// The goal out of reach.
    Far,
    /// The start inside this obstacle.
    Inside(usize),
}

struct Case {
    text: String,
    expect: Expect,
}

/// One map of `kind`; with `widen` the narrow gap is widened to let the
/// straight flight through and moved onto it. Draws again (from a seed
/// derived from `seed`) while a wall would cover the start or the goal.
fn case(seed: u64, kind: Kind, widen: bool) -> Case {
    (0u64..)
        .find_map(|attempt| draw(seed ^ (attempt << 40), kind, widen))
        .expect("some draw fits")
}

fn draw(seed: u64, kind: Kind, widen: bool) -> Option<Case> {
    let mut r = SplitMix64::new(seed);
    let Limits {
        v_max,
        a_max,
        dt,
        steps,
        window,
    } = Limits::draw(&mut r);
    let horizon = (steps - 1) as f64 * dt;
    let cruise = v_max * r.range(0.3, 0.95);
    let k = steps - 1 - r.below(window as u64) as usize;
    let mut length = cruise * k as f64 * dt;
    if kind == Kind::FarGoal {
        length = v_max * horizon * r.range(1.05, 2.0);
    }
    let reach = 1.05 * a_max * horizon * horizon / 16.0 + 1.0;
    let y = length * r.range(0.35, 0.65);
    let hy = (length * 0.1).clamp(0.05, 4.0);
    let walled = matches!(kind, Kind::NarrowGap | Kind::Across);
    let clear = hy + INFLATION + RADIUS + 0.1;
    if walled && (y - clear < 0.0 || y + clear > length) {
        return None;
    }
    let mut obstacles: Vec<([f64; 2], [f64; 2])> = Vec::new();
    let mut start_y = 0.0;
    let expect = match kind {
        Kind::NarrowGap => {
            let pieces = 2 + r.below(3) as usize;
            let (gap, at) = if widen {
                // Free width beyond the inflated edges: the step margin's
                // v_max·t_s/2 on either side of the straight line, and more.
                let free = v_max * dt + 0.2;
                (NEED + free, 0.0)
            } else {
                (r.range(0.02, NEED - 0.02), r.range(-0.5, 0.5) * reach)
            };
            // The wall spans ±R with the gap cut out at `at`; each side is
            // drawn as pieces that overlap their neighbours, as drawn walls
            // do, by at most a third of a piece.
            let span = reach.max(at.abs() + gap + 2.0);
            let left = 1 + r.below(pieces as u64 - 1) as usize;
            let sides = [
                (-span, at - gap / 2.0, left),
                (at + gap / 2.0, span, pieces - left),
            ];
            for (lo, hi, count) in sides {
                let part = (hi - lo) / count as f64;
                for j in 0..count {
                    let a = lo + j as f64 * part
                        - if j > 0 {
                            r.range(0.05, 0.33) * part
                        } else {
                            0.0
                        };
                    let b = lo + (j + 1) as f64 * part;
                    obstacles.push(([0.5 * (a + b), y], [0.5 * (b - a), hy]));
                }
            }
            let narrow = left - 1;
            Expect::Gap(narrow, narrow + 1, gap, pieces)
        }
        Kind::Across => {
            let pieces = 1 + r.below(3) as usize;
            for j in 0..pieces {
                let w = 2.0 * reach / pieces as f64;
                let lo = -reach + j as f64 * w - 0.5;
                obstacles.push(([lo + 0.5 * (w + 1.0), y], [0.5 * (w + 1.0), hy]));
            }
            Expect::Across(pieces)
        }
        Kind::FarGoal => Expect::Far,
        Kind::StartInside => {
            // Inside the inflated box; half the time inside the raw one too.
            let half = [r.range(0.5, 3.0), r.range(0.5, 3.0)];
            start_y = half[1] + 10.0;
            let bottom = if r.unit() < 0.5 {
                start_y + r.range(0.01, 0.99) * (INFLATION + RADIUS)
            } else {
                start_y - r.range(0.05, 0.95) * 2.0 * half[1]
            };
            let cx = r.range(-0.9, 0.9) * half[0];
            obstacles.push(([cx, bottom + half[1]], half));
            length = length.max(start_y + 4.0 * half[1] + 5.0);
            Expect::Inside(0)
        }
    };
    let mut text = format!(
        "name = \"blocked-{seed}\"\n\
         [leader]\nstart = [0.0, {start_y}, 2.0]\nstart_velocity = [0.0, {cruise}, 0.0]\n\
         goal = [0.0, {length}, 2.0]\ngoal_velocity = [0.0, {cruise}, 0.0]\n\
         [limits]\nv_max = {v_max}\na_max = {a_max}\n\
         [horizon]\nsteps = {steps}\ndt = {dt}\narrival_window = {window}\n\
         [drones]\nradius = {RADIUS}\nmin_separation = 1.0\nslots = [[0.0, 0.0]]\n"
    );
    for ([cx, cy], [hx, hy]) in obstacles {
        text.push_str(&format!(
            "[[obstacles]]\ncenter = [{cx}, {cy}]\nhalf_size = [{hx}, {hy}]\ninflation = {INFLATION}\n"
        ));
    }
    Some(Case { text, expect })
}

fn plan(text: &str) -> Result<Result<(), MilpError>, String> {
    let mut s = Scenario::from_toml(text, std::path::Path::new("blocked.toml"))
        .map_err(|e| e.to_string())?;
    s.milp.threads = 1;
    s.milp.time_limit_s = 120.0;
    let options = MilpOptions {
        search_lp_iterations: Some(1),
        ..MilpOptions::default()
    };
    Ok(solve(&s, &options).map(|(leader, _)| {
        verify(&s, &leader).expect("a returned trajectory passes the verifier");
    }))
}

/// The width a cause states for the gap between obstacles[a] and [b].
fn stated_width(cause: &str, a: usize, b: usize) -> Option<f64> {
    let head = format!("the gap between obstacles[{a}] and obstacles[{b}] at ");
    let rest = &cause[cause.find(&head)? + head.len()..];
    let rest = &rest[rest.find(") is ")? + 5..];
    rest.split(' ').next()?.parse().ok()
}

/// Whether `cause` says that the first `pieces` obstacles lie across the
/// way, or that some waypoint's box lies wholly inside them (one piece,
/// near the start or goal, for every arrival step): both are proofs.
fn blocks(cause: &str, pieces: usize) -> bool {
    let names: Vec<String> = (0..pieces).map(|k| format!("obstacles[{k}]")).collect();
    let across = cause.contains(&format!("inflated {} l", names.join(", ")))
        && cause.contains("across the whole way");
    across
        || names.iter().any(|n| {
            cause.starts_with(&format!("inflated {n} blocks the way"))
                || cause.contains(&format!("can only stand inside inflated {n}"))
        })
}

#[test]
fn blocked_maps_are_refused_before_the_search_with_their_cause() {
    let kinds = [
        Kind::NarrowGap,
        Kind::Across,
        Kind::FarGoal,
        Kind::StartInside,
    ];
    let (mut gaps, mut gaps_named) = (0, 0);
    for n in 0..200u64 {
        let kind = kinds[(n % 4) as usize];
        let seed = 0xB10C_0000 + n;
        let Case { text, expect } = case(seed, kind, false);
        let what = format!("case {n} ({kind:?}, seed {seed:#x})\n{text}");
        match (plan(&text), expect) {
            (Ok(Err(MilpError::Infeasible { likely_cause })), Expect::Gap(a, b, width, pieces)) => {
                gaps += 1;
                match stated_width(&likely_cause, a, b) {
                    Some(stated) => {
                        gaps_named += 1;
                        assert!(
                            (stated - width).abs() < 1e-3,
                            "{what}: width {stated} vs {width}"
                        );
                        assert!(
                            likely_cause.contains(&format!("{NEED:.3} m")),
                            "{what}: {likely_cause}"
                        );
                    }
                    None => assert!(blocks(&likely_cause, pieces), "{what}: {likely_cause}"),
                }
            }
            (Ok(Err(MilpError::Infeasible { likely_cause })), Expect::Across(pieces)) => {
                assert!(blocks(&likely_cause, pieces), "{what}: {likely_cause}")
            }
            (Ok(Err(MilpError::GoalUnreachable { .. })), Expect::Far) => {}
            (Err(refusal), Expect::Inside(k)) => assert!(
                refusal.contains("leader.start")
                    && refusal.contains(&format!("inside obstacles[{k}]")),
                "{what}: {refusal}"
            ),
            (outcome, expect) => panic!("{what}: expected {expect:?}, got {outcome:?}"),
        }
    }
    eprintln!("{gaps_named} of {gaps} narrow gaps named as the cause, the rest blocked by a piece");
    // The gap is the cause to name wherever the leader could reach it; a
    // piece that no waypoint can swerve round is named only on short hops.
    assert!(gaps_named * 10 >= gaps * 8, "{gaps_named} of {gaps}");
}

#[test]
fn the_same_walls_with_a_passable_gap_are_never_refused() {
    let mut passed = 0;
    for n in 0..60u64 {
        let seed = 0xB10C_0000 + 4 * n;
        let Case { text, .. } = case(seed, Kind::NarrowGap, true);
        match plan(&text).expect("a valid scenario") {
            Err(e @ (MilpError::Infeasible { .. } | MilpError::GoalUnreachable { .. })) => {
                panic!("case {n}: a map with a straight flight through refused: {e}\n{text}")
            }
            Ok(()) => passed += 1,
            Err(_) => {}
        }
    }
    eprintln!("{passed} of 60 planned within one LP iteration of search");
}

/// The issue's map: two 20 m walls 3 m deep with a 0.5 m gap, 22 m ahead
/// of a leader at 3.5 m/s. It used to run out the 5 s limit with no verdict.
#[test]
fn the_issues_half_metre_gap_is_named() {
    let mut text = String::from(
        "name = \"half-metre-gap\"\n\
         [leader]\nstart = [0.0, 0.0, 2.0]\nstart_velocity = [0.0, 3.5, 0.0]\n\
         goal = [1.0, 44.0, 2.0]\ngoal_velocity = [0.0, 3.5, 0.0]\n\
         [limits]\nv_max = 4.0\na_max = 0.4\n\
         [horizon]\nsteps = 60\ndt = 0.4\narrival_window = 30\n\
         [drones]\nradius = 0.16\nmin_separation = 1.0\n\
         slots = [[-1.5, 1.0], [0.0, 0.0], [1.5, 1.0]]\nmax_longitudinal = 2.5\n",
    );
    for x in [-9.75, 10.75] {
        text.push_str(&format!(
            "[[obstacles]]\ncenter = [{x}, 22.0]\nhalf_size = [10.0, 1.5]\ninflation = 0.2\n"
        ));
    }
    match plan(&text) {
        Ok(Err(MilpError::Infeasible { likely_cause })) => {
            assert!(
                likely_cause.starts_with(
                    "the gap between obstacles[0] and obstacles[1] at (0.50, 22.00) is 0.500 m, \
                     narrower than the 0.720 m"
                ),
                "{likely_cause}"
            );
        }
        other => panic!("expected infeasible, got {other:?}"),
    }
}
