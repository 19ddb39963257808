//! Onboard cost of one negotiation round: `stretch::propose` with the
//! per-interval stretch (forward–backward sweeps, `onboard::stretch`), per
//! drone and per round, on the QP trajectories of the four corridors of
//! `onboard/tests/data/stretch_scenarios.rs`.
//!
//! `cargo bench -p onboard --features std --bench stretch` (a plain
//! `harness = false` benchmark: the rounds are replayed as the negotiation
//! runs them, B_{r+1} = max_k propose_k(B_r), and each drone's proposal of
//! each round is timed `STRETCH_BENCH_RUNS` times, default 200; the table
//! gives the median and the slowest round's median). Target: ≤ 0.2 ms per
//! round per drone.

use std::time::Instant;

use onboard::negotiation::DEFAULT_UNIFORM_FROM_ROUND;
use onboard::stretch::{propose, StretchMode};
use onboard::timeline::{Intervals, Limits, Waypoints};

#[path = "../tests/data/stretch_scenarios.rs"]
#[allow(dead_code)] // the arrival step is for the tests
mod stretch_scenarios;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let runs: usize = std::env::var("STRETCH_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    println!("per-interval stretch, one proposal per drone and round; {runs} runs each");
    println!(
        "{:>15} {:>6} {:>6} {:>12} {:>12}",
        "scenario", "drones", "rounds", "median[us]", "worst[us]"
    );
    let mut worst_all = 0.0f64;
    for sc in &stretch_scenarios::SCENARIOS {
        let limits = Limits::from_plan(sc.v_max, sc.a_max);
        let k_e = f64::from(1.0001f32);
        let w: Vec<Waypoints> = sc
            .waypoints
            .iter()
            .map(|p| Waypoints::from_points(p).unwrap())
            .collect();
        let mut base = Intervals::uniform(w[0].len() - 1, sc.dt).unwrap();
        let (mut all, mut worst, mut rounds) = (Vec::new(), 0.0f64, 0);
        for round in 0..DEFAULT_UNIFORM_FROM_ROUND + 2 {
            rounds = round + 1;
            let mode = if round >= DEFAULT_UNIFORM_FROM_ROUND {
                StretchMode::Uniform
            } else {
                StretchMode::PerInterval
            };
            let mut next = base;
            for wk in &w {
                let mut t = Vec::with_capacity(runs);
                let mut c = base;
                for _ in 0..runs {
                    let start = Instant::now();
                    c = propose(wk, &base, limits, k_e, mode).unwrap();
                    t.push(start.elapsed().as_secs_f64() * 1e6);
                }
                let m = median(&mut t);
                worst = worst.max(m);
                all.push(m);
                next.merge_max(0, c.codes());
            }
            if round >= 1 && next == base {
                break;
            }
            base = next;
        }
        worst_all = worst_all.max(worst);
        println!(
            "{:>15} {:>6} {:>6} {:>12.1} {:>12.1}",
            sc.name,
            w.len(),
            rounds,
            median(&mut all),
            worst
        );
    }
    println!("slowest proposal (median over runs): {worst_all:.1} us (target 200 us)");
}
