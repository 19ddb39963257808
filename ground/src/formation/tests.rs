//! Behaviour of the formation stage as a whole: search, schedule, plan.

use onboard::frenet::{FrenetMap, Leader};
use onboard::geometry::{distance_2d, slot_at_progress};

use super::check::{check_configuration, CheckError};
use super::exhaustive::branch_and_bound;
use super::ga::{search, SearchError, StopReason};
use super::params::GaParams;
use super::problem::{Problem, ProblemError};
use super::schedule::{cartesian_slots, schedule, ScheduleError, DEFAULT_MARGIN_STEPS};
use super::{plan, FormationError, FormationInput, Method};

const PAPER_SLOTS: [[f64; 2]; 4] = [[-2.0, 2.0], [-2.0, 0.0], [2.0, 0.0], [2.0, 2.0]];

fn problem(slots: &[[f64; 2]], d_safe: f64, l_max: f64) -> Problem {
    Problem::new(slots.to_vec(), d_safe, l_max, 1.0, 0.16).unwrap()
}

/// A leader flying north in a straight line at `speed`, `n` waypoints.
fn straight_leader(n: usize, speed: f64, dt: f64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let p = (0..n).map(|i| [10.0, speed * dt * i as f64, 2.0]).collect();
    let v = vec![[0.0, speed, 0.0]; n];
    (p, v)
}

#[test]
fn reference_case_moves_sideways_only() {
    // The MILP's d_safe on paper-corridor is about 1.0 m.
    let p = problem(&PAPER_SLOTS, 1.02, 2.0);
    let out = search(&p, &GaParams::default()).unwrap();
    assert_eq!(out.stop, StopReason::ProjectionOptimal);
    assert_eq!(
        out.narrowest,
        vec![[-1.02, 2.0], [-1.02, 0.0], [1.02, 0.0], [1.02, 2.0]]
    );
    // The GA alone, from a random population, finds the same within a cell.
    let raw = GaParams {
        seed_projection: false,
        ..GaParams::default()
    };
    let out = search(&p, &raw).unwrap();
    for (g, s) in out.narrowest.iter().zip(PAPER_SLOTS) {
        assert!((g[0].abs() - 1.02).abs() <= 0.01 + 1e-12, "{g:?}");
        assert!((g[1] - s[1]).abs() <= 0.01 + 1e-12, "{g:?}");
        assert_eq!(g[0].signum(), s[0].signum());
    }
    assert!(out.shape_cost <= p.shape_lower_bound() + 0.04);
}

#[test]
fn wide_corridor_keeps_the_formation() {
    let p = problem(&PAPER_SLOTS, 3.0, 2.0);
    let out = search(&p, &GaParams::default()).unwrap();
    assert_eq!(out.narrowest, PAPER_SLOTS.to_vec());
    assert_eq!(out.shape_cost, 0.0);

    let (lp, lv) = straight_leader(30, 3.0, 0.4);
    let leader = Leader::new(&lp, &lv, 0.4).unwrap();
    let map = FrenetMap::new(leader, 3.0).unwrap();
    let sched = schedule(&map, &[3.5; 30], &PAPER_SLOTS, &out.narrowest, 1, 4.0).unwrap();
    assert!(sched
        .waypoint_slots
        .iter()
        .all(|row| row == &PAPER_SLOTS.to_vec()));
    assert!(sched.d_i_safe.iter().all(|&d| d == 3.5));
}

#[test]
fn line_abreast_that_cannot_fit_staggers() {
    // Three abreast 2 m apart; only 1.2 m of lateral room, c_d = 1 m: at most
    // two fit side by side, so the formation must use its 2 m of depth.
    let slots = [[-2.0, 0.0], [0.0, 0.0], [2.0, 0.0]];
    let p = problem(&slots, 0.6, 2.0);
    let out = search(&p, &GaParams::default()).unwrap();
    let g = &out.narrowest;
    assert!(g.iter().all(|g| g[0].abs() <= 0.6 + 1e-12));
    // The centre drone keeps its slot; the outer ones fall back about 0.8 m
    // (the least that keeps 1 m from it at |h| = 0.6).
    assert_eq!(g[1], [0.0, 0.0]);
    for k in [0, 2] {
        assert!((g[k][0].abs() - 0.6).abs() < 1e-12, "{g:?}");
        assert!(g[k][1] >= 0.8 - 1e-12 && g[k][1] <= 0.82, "{g:?}");
    }
    let spread = g.iter().map(|g| g[1]).fold(0.0, f64::max)
        - g.iter().map(|g| g[1]).fold(f64::INFINITY, f64::min);
    assert!(spread >= 0.8 - 1e-12, "staggered by {spread}");
    let report = check_configuration(&p, g).unwrap();
    assert!(report.min_pair_distance.unwrap() >= 1.0 - 1e-9);

    // Without depth to stagger in (l_max = 0) three cannot fit at all.
    let flat = Problem::new(slots.to_vec(), 0.6, 0.0, 1.0, 0.16).unwrap_err();
    assert!(matches!(
        flat,
        ProblemError::TooManyDrones {
            drones: 3,
            capacity: 2,
            ..
        }
    ));
}

#[test]
fn same_seed_gives_the_same_bytes() {
    let slots = [
        [-2.0, 0.0],
        [0.0, 0.0],
        [2.0, 0.0],
        [-2.0, 2.0],
        [0.0, 2.0],
        [2.0, 2.0],
    ];
    let p = problem(&slots, 0.88, 3.0);
    let params = GaParams {
        generations: 60,
        seed: 7,
        ..GaParams::default()
    };
    let a = search(&p, &params).unwrap();
    let b = search(&p, &params).unwrap();
    let bits = |v: &[[f64; 2]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.narrowest), bits(&b.narrowest));
    assert_eq!(a.fitness.to_bits(), b.fitness.to_bits());
    assert_eq!(
        (a.generations, a.evaluations),
        (b.generations, b.evaluations)
    );
    // Another seed explores differently (evaluation counts differ).
    let c = search(&p, &GaParams { seed: 8, ..params }).unwrap();
    assert_ne!(a.evaluations, c.evaluations);
}

#[test]
fn ga_reaches_the_exact_grid_optimum() {
    // Branch and bound proves the optimum on a 2 cm grid; the GA, on the
    // same grid, must reach the same shape change.
    let cases: [(&[[f64; 2]], f64, f64); 2] = [
        (
            &[[-3.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [3.0, 0.0]],
            0.88,
            2.0,
        ),
        (
            &[
                [-2.0, 0.0],
                [0.0, 0.0],
                [2.0, 0.0],
                [-2.0, 2.0],
                [0.0, 2.0],
                [2.0, 2.0],
            ],
            0.88,
            3.0,
        ),
    ];
    for (slots, d, l_max) in cases {
        let p = problem(slots, d, l_max);
        let params = GaParams {
            grid_step: 0.02,
            generations: 200,
            ..GaParams::default()
        };
        let ga = search(&p, &params).unwrap();
        let exact = branch_and_bound(&p, 0.02, None, 10_000_000).unwrap();
        assert!(check_configuration(&p, &exact.narrowest).is_ok());
        assert!(
            (ga.shape_cost - exact.shape_cost).abs() < 1e-9,
            "GA {} vs exact {}",
            ga.shape_cost,
            exact.shape_cost
        );
        assert!(
            exact.shape_cost > p.shape_lower_bound() + 0.1,
            "not a trivial case"
        );
    }
}

#[test]
fn impossible_formations_are_refused_with_numbers() {
    // Five abreast in a 0.6 m wide, 2 m deep box: the strip bound says 3.
    let slots: Vec<[f64; 2]> = (0..5).map(|i| [2.0 * i as f64 - 4.0, 0.0]).collect();
    let e = Problem::new(slots, 0.3, 2.0, 1.0, 0.16).unwrap_err();
    let text = e.to_string();
    assert!(text.contains("5 drones cannot fit"), "{text}");
    assert!(
        text.contains("0.600 m wide") && text.contains("2.000 m long"),
        "{text}"
    );
    assert!(
        text.contains("1.000 m between drones") && text.contains("at most 3 fit"),
        "{text}"
    );

    // Eight drones whose inner slots wall the outer ones off: the inner slots
    // of the two rows are 2 m apart, so their 1 m clearance disks touch and
    // no straight segment from an outer slot can get past them. The area
    // bound cannot see that; the search fails and says so.
    let slots: Vec<[f64; 2]> = (0..8)
        .map(|i| [-3.0 + 2.0 * (i % 4) as f64, 2.0 * (i / 4) as f64])
        .collect();
    let p = problem(&slots, 0.88, 4.0);
    let params = GaParams {
        generations: 40,
        ..GaParams::default()
    };
    match search(&p, &params).unwrap_err() {
        e @ SearchError::Unsafe { .. } => {
            let text = e.to_string();
            assert!(
                text.contains("no safe formation found for 8 drones"),
                "{text}"
            );
            assert!(text.contains("1.760 m × 4.000 m"), "{text}");
            assert!(text.contains("after 40 generations"), "{text}");
            if let SearchError::Unsafe {
                candidate, reason, ..
            } = e
            {
                assert_eq!(candidate.len(), 8);
                assert!(check_configuration(&p, &candidate).is_err());
                assert!(matches!(
                    reason,
                    CheckError::TooClose { .. } | CheckError::SegmentsTooClose { .. }
                ));
            }
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn stops_at_convergence_and_time_limit() {
    let slots = [[-2.0, 0.0], [0.0, 0.0], [2.0, 0.0]];
    let p = problem(&slots, 0.6, 2.0);
    let params = GaParams {
        convergence_generations: 5,
        generations: 10_000,
        ..GaParams::default()
    };
    let out = search(&p, &params).unwrap();
    assert_eq!(out.stop, StopReason::Converged);
    assert!(out.generations < 10_000);
    let params = GaParams {
        time_limit_s: 1e-9,
        ..GaParams::default()
    };
    match search(&p, &params) {
        Ok(out) => assert_eq!((out.stop, out.generations), (StopReason::TimeLimit, 0)),
        Err(SearchError::Unsafe { stop, .. }) => assert_eq!(stop, StopReason::TimeLimit),
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn ga_params_parse_with_defaults_and_are_validated() {
    let p: GaParams = toml::from_str("population = 40\nmutation_rate = 0.05\nseed = 3").unwrap();
    assert_eq!((p.population, p.mutation_rate, p.seed), (40, 0.05, 3));
    assert_eq!(p.generations, 500);
    assert_eq!(p.shape_weight, 1.0);
    assert!(p.validate().is_ok());
    assert!(toml::from_str::<GaParams>("populaton = 40").is_err());
    let bad = |s: &str| {
        toml::from_str::<GaParams>(s)
            .unwrap()
            .validate()
            .unwrap_err()
    };
    assert_eq!(bad("population = 1").field, "ga.population");
    assert_eq!(bad("mutation_rate = 1.5").field, "ga.mutation_rate");
    assert_eq!(bad("elitism = 30").field, "ga.elitism");
    assert_eq!(bad("safety_weight = 0").field, "ga.safety_weight");
    assert_eq!(bad("grid_step = -0.1").field, "ga.grid_step");
    assert_eq!(bad("time_limit_s = 0").field, "ga.time_limit_s");
    assert_eq!(
        bad("tournament_size = 0").to_string(),
        "ga.tournament_size = 0: must be within 1..=ga.population"
    );
}

/// A straight leader at 2 m/s (dt = 0.5 s: one step is 1 m) in a corridor
/// 5 m wide except at waypoints 30..=35 (0.9 m): (positions, velocities,
/// radius per waypoint).
fn step_corridor(n: usize) -> (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<f64>) {
    let (lp, lv) = straight_leader(n, 2.0, 0.5);
    let radius = (0..n)
        .map(|i| if (30..=35).contains(&i) { 0.9 } else { 5.0 })
        .collect();
    (lp, lv, radius)
}

/// The paper formation squeezed to ±0.9 m for [`step_corridor`].
const STEP_NARROWEST: [[f64; 2]; 4] = [[-0.9, 2.0], [-0.9, 0.0], [0.9, 0.0], [0.9, 2.0]];

#[test]
fn schedule_narrows_before_the_tight_part_and_widens_after() {
    // 2 m/s, dt = 0.5 s: one step is 1 m. The corridor is 5 m wide except at
    // waypoints 30..=35 (0.9 m). The formation is 2 m deep, so the window of
    // waypoint i is [i − 2 − 1, i + 1].
    let n = 60;
    let (lp, lv, radius) = step_corridor(n);
    let leader = Leader::new(&lp, &lv, 0.5).unwrap();
    let map = FrenetMap::new(leader, 2.0).unwrap();
    let narrowest = STEP_NARROWEST;
    let s = schedule(
        &map,
        &radius,
        &PAPER_SLOTS,
        &narrowest,
        DEFAULT_MARGIN_STEPS,
        f64::INFINITY,
    )
    .unwrap();
    for i in 0..n {
        let tight = (29..=38).contains(&i);
        assert_eq!(s.d_i_safe[i], if tight { 0.9 } else { 5.0 }, "waypoint {i}");
        let expect = if tight {
            narrowest.to_vec()
        } else {
            PAPER_SLOTS.to_vec()
        };
        for (g, e) in s.waypoint_slots[i].iter().zip(&expect) {
            assert!(distance_2d(*g, *e) < 1e-12, "waypoint {i}: {g:?} vs {e:?}");
        }
    }

    // A funnel: the radius shrinks 0.2 m per step from 2.5 m to 0.9 m and
    // grows back. The slots pass through intermediate widths, never wider
    // than the limit, monotonically in and out.
    let radius: Vec<f64> = (0..n)
        .map(|i| (0.9 + 0.2 * (i as f64 - 30.0).abs()).min(2.5))
        .collect();
    let s = schedule(&map, &radius, &PAPER_SLOTS, &narrowest, 1, f64::INFINITY).unwrap();
    let widths: Vec<f64> = s
        .waypoint_slots
        .iter()
        .map(|row| row.iter().map(|g| g[0].abs()).fold(0.0, f64::max))
        .collect();
    for (w, d) in widths.iter().zip(&s.d_i_safe) {
        assert!(w <= &(d + 1e-12));
    }
    let narrowest_at = (0..n)
        .min_by(|&a, &b| widths[a].total_cmp(&widths[b]))
        .unwrap();
    assert!(widths[..narrowest_at].windows(2).all(|w| w[1] <= w[0]));
    assert!(widths[narrowest_at..].windows(2).all(|w| w[1] >= w[0]));
    assert!(
        widths.iter().any(|&w| w > 0.95 && w < 1.95),
        "intermediate widths"
    );
    // It narrows before the tight waypoint: at waypoint 30 − 1 the window
    // already reaches waypoint 30 (one step ahead).
    assert_eq!(s.d_i_safe[29], 0.9);
    // And widens only after the rear (2 m = 2 steps behind) has left it.
    assert_eq!(s.d_i_safe[33], 0.9);
    assert!(s.d_i_safe[34] > 0.9);
}

#[test]
fn a_ramped_schedule_starts_early_and_matches_the_onboard_rule() {
    // The step corridor of the test above: the raw progress jumps 0 → 1 in
    // one waypoint. With v_max = 2 m/s the drone moving farthest (1.1 m
    // here) may move at most 1 m/s relative to the formation, so the change
    // spreads over several waypoints on either side.
    let n = 60;
    let (lp, lv, radius) = step_corridor(n);
    let leader = Leader::new(&lp, &lv, 0.5).unwrap();
    let map = FrenetMap::new(leader, 2.0).unwrap();
    let narrowest = STEP_NARROWEST;
    let raw = schedule(&map, &radius, &PAPER_SLOTS, &narrowest, 1, f64::INFINITY).unwrap();
    let s = schedule(&map, &radius, &PAPER_SLOTS, &narrowest, 1, 2.0).unwrap();
    let segments: Vec<[f64; 4]> = PAPER_SLOTS
        .iter()
        .zip(&narrowest)
        .map(|(a, b)| [a[0], a[1], b[0], b[1]])
        .collect();
    let step = onboard::geometry::progress_step_limit(&segments, 0.5, 2.0);
    let d = distance_2d(PAPER_SLOTS[0], narrowest[0]);
    assert!((step - onboard::geometry::CHANGE_SPEED_SHARE * 2.0 * 0.5 / d).abs() < 1e-12);
    let mut expect = raw.progress.clone();
    onboard::geometry::ramp_progress(&mut expect, step);
    assert_eq!(s.progress, expect, "the onboard rule, value for value");
    for w in 0..n {
        assert!(s.progress[w] >= raw.progress[w]);
        if w > 0 {
            assert!((s.progress[w] - s.progress[w - 1]).abs() <= step + 1e-12);
        }
        // Every drone at the shared progress, inside the limit.
        for (k, g) in s.waypoint_slots[w].iter().enumerate() {
            let e = slot_at_progress(PAPER_SLOTS[k], narrowest[k], s.progress[w]);
            assert!(distance_2d(*g, e) < 1e-12);
            assert!(g[0].abs() <= s.d_i_safe[w] + 1e-9);
        }
    }
    // The raw schedule jumps; the ramp starts earlier and ends later.
    let first = |p: &[f64]| p.iter().position(|&x| x > 0.0).unwrap();
    let last = |p: &[f64]| p.iter().rposition(|&x| x > 0.0).unwrap();
    assert!(first(&s.progress) + 2 <= first(&raw.progress));
    assert!(last(&s.progress) >= last(&raw.progress) + 2);
}

#[test]
fn schedule_refuses_a_corridor_narrower_than_the_narrowest_formation() {
    let (lp, lv) = straight_leader(10, 2.0, 0.5);
    let leader = Leader::new(&lp, &lv, 0.5).unwrap();
    let map = FrenetMap::new(leader, 2.0).unwrap();
    let narrowest = [[-0.9, 2.0], [-0.9, 0.0], [0.9, 0.0], [0.9, 2.0]];
    let mut radius = vec![5.0; 10];
    radius[6] = 0.5;
    let e = schedule(&map, &radius, &PAPER_SLOTS, &narrowest, 1, f64::INFINITY).unwrap_err();
    assert!(matches!(e, ScheduleError::OutsideCorridor { d_i_safe, .. } if d_i_safe == 0.5));
    assert_eq!(
        schedule(
            &map,
            &radius[..9],
            &PAPER_SLOTS,
            &narrowest,
            1,
            f64::INFINITY
        )
        .unwrap_err(),
        ScheduleError::RadiusCount {
            expected: 10,
            got: 9
        }
    );
    radius[2] = f64::NAN;
    assert!(matches!(
        schedule(&map, &radius, &PAPER_SLOTS, &narrowest, 1, f64::INFINITY).unwrap_err(),
        ScheduleError::BadRadius { waypoint: 2, .. }
    ));
}

#[test]
fn cartesian_slots_follow_the_frenet_map() {
    // North at 2 m/s: +h is west (−x), l is south (−y).
    let (lp, lv) = straight_leader(10, 2.0, 0.5);
    let leader = Leader::new(&lp, &lv, 0.5).unwrap();
    let map = FrenetMap::new(leader, 2.0).unwrap();
    let rows = vec![vec![[1.0, 2.0], [-0.5, 0.0]]; 10];
    let xyz = cartesian_slots(&map, &rows);
    for (i, row) in xyz.iter().enumerate() {
        let y = i as f64; // 1 m per step
        assert!(distance_2d([row[0][0], row[0][1]], [9.0, y - 2.0]) < 1e-12);
        assert!(distance_2d([row[1][0], row[1][1]], [10.5, y]) < 1e-12);
        assert_eq!(row[0][2], 2.0);
    }
}

fn input<'a>(
    lp: &'a [[f64; 3]],
    lv: &'a [[f64; 3]],
    radius: &'a [f64],
    slots: &'a [[f64; 2]],
) -> FormationInput<'a> {
    FormationInput {
        leader_p: lp,
        leader_v: lv,
        dt: 0.5,
        arrival_step: 40,
        d_safe: 1.0,
        corridor_radius: radius,
        slots,
        min_separation: 1.0,
        radius: 0.16,
        max_longitudinal: 2.0,
        v_max: f64::INFINITY,
        v_ref: None,
        margin_steps: DEFAULT_MARGIN_STEPS,
        method: Method::Ga,
    }
}

#[test]
fn plan_runs_search_schedule_and_mapping() {
    let n = 50;
    let (lp, lv) = straight_leader(n, 2.0, 0.5);
    let radius: Vec<f64> = (0..n)
        .map(|i| if (20..=24).contains(&i) { 0.95 } else { 4.0 })
        .collect();
    let inp = input(&lp, &lv, &radius, &PAPER_SLOTS);
    let out = plan(&inp, &GaParams::default()).unwrap();
    assert_eq!(out.v_ref, 2.0);
    assert_eq!(out.lateral_limit, 0.95, "min(d_safe, smallest radius)");
    assert_eq!(
        out.narrowest,
        vec![[-0.95, 2.0], [-0.95, 0.0], [0.95, 0.0], [0.95, 2.0]]
    );
    assert_eq!(out.waypoint_slots.len(), n);
    assert_eq!(out.positions.len(), n);
    assert_eq!(out.d_i_safe.len(), n);
    assert_eq!(out.segment_min_distance.len(), 4);
    assert!((out.segment_min_distance[1][2] - 1.9).abs() < 1e-12);
    assert!(out.summary().contains("G_k,min"));
    // Same inputs, same bytes (the timing lives in `ga`, not serialised).
    let again = plan(&inp, &GaParams::default()).unwrap();
    assert_eq!(
        serde_json::to_string(&out).unwrap(),
        serde_json::to_string(&again).unwrap()
    );
    let json = serde_json::to_value(&out).unwrap();
    for key in [
        "slots",
        "narrowest",
        "waypoint_slots",
        "segment_min_distance",
        "d_i_safe",
    ] {
        assert!(json.get(key).is_some(), "{key}");
    }
}

#[test]
fn plan_reports_bad_inputs() {
    let (lp, lv) = straight_leader(50, 2.0, 0.5);
    let radius = vec![4.0; 50];
    let mut inp = input(&lp, &lv, &radius, &PAPER_SLOTS);
    inp.arrival_step = 1;
    assert!(matches!(
        plan(&inp, &GaParams::default()).unwrap_err(),
        FormationError::ArrivalStep {
            step: 1,
            waypoints: 50
        }
    ));
    inp.arrival_step = 40;
    inp.v_ref = Some(-1.0);
    assert!(matches!(
        plan(&inp, &GaParams::default()).unwrap_err(),
        FormationError::ReferenceSpeed(_)
    ));
    inp.v_ref = None;
    inp.d_safe = 0.0;
    assert!(matches!(
        plan(&inp, &GaParams::default()).unwrap_err(),
        FormationError::LateralLimit { .. }
    ));
    inp.d_safe = 1.0;
    let bad = GaParams {
        population: 1,
        ..GaParams::default()
    };
    assert!(matches!(
        plan(&inp, &bad).unwrap_err(),
        FormationError::Params(p) if p.field == "ga.population"
    ));
    let still = vec![[0.0; 3]; 50];
    let inp = input(&still, &still, &radius, &PAPER_SLOTS);
    let e = plan(&inp, &GaParams::default()).unwrap_err();
    assert!(e.to_string().contains("leader must move"), "{e}");
}

#[test]
fn svg_shows_slots_targets_and_segments() {
    let narrowest = [[-0.9, 2.0], [-0.9, 0.0], [0.9, 0.0], [0.9, 2.0]];
    let svg = super::svg::hl_plane_svg(&PAPER_SLOTS, &narrowest, 0.9, 2.0, 1.0);
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert_eq!(svg.matches("<circle").count(), 3 * 4);
    assert_eq!(svg.matches("<title>S_").count(), 4);
    assert_eq!(svg.matches("<title>G_").count(), 4);
    assert!(svg.contains("G_2,min = (0.900, 0.000)"));
    assert!(svg.contains("h (m), positive to the left"));
    assert_eq!(svg.matches('<').count(), svg.matches('>').count());
}

#[test]
fn configuration_error_measures_distance_to_the_nearest_optimum() {
    use super::bench::{configuration_error, Reference};
    let best = vec![[-0.88, 2.0], [-0.88, 0.0], [0.88, 0.0], [0.88, 2.0]];
    let reference = Reference {
        configurations: vec![best.clone()],
        shape_cost: 4.48,
        method: "projection",
    };
    assert_eq!(configuration_error(&best, &reference), 0.0);
    let mut off = best.clone();
    off[2] = [0.84, 0.0]; // the seed's answer for drones 2 and 3
    off[3] = [0.84, 2.0];
    assert!((configuration_error(&off, &reference) - 0.02).abs() < 1e-12);
}

#[test]
fn benchmark_cases_are_the_documented_ones() {
    let cases = super::bench::cases();
    let names: Vec<&str> = cases.iter().map(|c| c.name).collect();
    assert_eq!(names, ["paper-4", "grid-6", "grid-8", "line-4", "grid-32"]);
    let drones: Vec<usize> = cases.iter().map(|c| c.problem.drones()).collect();
    assert_eq!(drones, [4, 6, 8, 4, 32]);
    // Only the seed's own case is solved by the projection.
    for c in &cases {
        let safe = check_configuration(&c.problem, &c.problem.projection()).is_ok();
        assert_eq!(safe, c.name == "paper-4", "{}", c.name);
    }
}
