//! `ground bench-formation`: the whole formation stage (search, schedule,
//! Cartesian targets, independent separation check) for 8 to 64 drones.
//!
//! Layouts (c_d = 1 m, r_u = 0.16 m, neighbours 1.5 m apart unless said):
//! - `grid→2 columns`: four columns × K/4 rows into a box 1.94 m wide (the
//!   paper corridor's), which holds two columns at √2 m;
//! - `2 rows→column`: two rows of K/2 into a box 1 m wide: one column;
//! - `line abreast`: K in a row into the 1.94 m box;
//! - `V`: apex at the leader, two arms 1.2 m apart sideways and back per
//!   drone, into the 1.94 m box.
//!
//! The leader flies straight north at 3 m/s (t_s = 0.4 s, 64 waypoints);
//! the corridor is 5 m wide except around waypoints 28–35, where it is the
//! layout's box. Each row is the median of `runs` timed runs of
//! [`plan`](super::plan) with the assignment method (release build).

use std::fmt::Write;
use std::time::Instant;

use super::schedule::DEFAULT_MARGIN_STEPS;
use super::{plan, FormationInput, GaParams, Method};

/// One row of the table.
#[derive(Debug, Clone)]
pub struct Row {
    /// Layout name.
    pub layout: &'static str,
    /// Drones.
    pub drones: usize,
    /// Median wall-clock time of the stage (ms).
    pub median_ms: f64,
    /// Largest time (ms).
    pub max_ms: f64,
    /// Σ‖G_k,min − S_k‖ (m).
    pub total_change: f64,
    /// Closest approach of two scheduled targets over the schedule (m).
    pub min_distance: f64,
    /// Whether the assignment's guarantee conditions held (else the GA ran).
    pub conditions_held: bool,
    /// "assignment" or "ga", or the error.
    pub outcome: String,
}

/// The layouts and the box half-width each is squeezed into.
pub fn layout(name: &str, k: usize) -> Option<(Vec<[f64; 2]>, f64)> {
    let s = 1.5;
    let slots: Vec<[f64; 2]> = match name {
        "grid→2 columns" => (0..k)
            .map(|i| [((i % 4) as f64 - 1.5) * s, (i / 4) as f64 * s])
            .collect(),
        "2 rows→column" => {
            let half = k.div_ceil(2);
            (0..k)
                .map(|i| {
                    let c = (i % half) as f64 - 0.5 * (half - 1) as f64;
                    [c * s, (i / half) as f64 * s]
                })
                .collect()
        }
        "line abreast" => (0..k)
            .map(|i| [(i as f64 - 0.5 * (k - 1) as f64) * s, 0.0])
            .collect(),
        "V" => (0..k)
            .map(|i| {
                let arm = i.div_ceil(2) as f64;
                let side = if i % 2 == 1 { -1.0 } else { 1.0 };
                [side * 1.2 * arm, 1.2 * arm]
            })
            .collect(),
        _ => return None,
    };
    let half_width = if name == "2 rows→column" { 0.5 } else { 0.97 };
    Some((slots, half_width))
}

/// Layout names in table order.
pub const LAYOUTS: [&str; 4] = ["grid→2 columns", "2 rows→column", "line abreast", "V"];

/// Drone counts in table order.
pub const DRONES: [usize; 4] = [8, 16, 32, 64];

/// Runs every layout × drone count `runs` times.
pub fn table(runs: usize) -> Vec<Row> {
    let mut rows = Vec::new();
    for name in LAYOUTS {
        for k in DRONES {
            rows.push(run(name, k, runs.max(1)));
        }
    }
    rows
}

fn run(name: &'static str, k: usize, runs: usize) -> Row {
    let (slots, d) = layout(name, k).expect("a listed layout");
    let n = 64;
    let (dt, speed) = (0.4, 3.0);
    let lp: Vec<[f64; 3]> = (0..n).map(|i| [0.0, speed * dt * i as f64, 2.0]).collect();
    let lv = vec![[0.0, speed, 0.0]; n];
    let radius: Vec<f64> = (0..n)
        .map(|i| if (28..=35).contains(&i) { d } else { 5.0 })
        .collect();
    // Room for the column the box forces: one per √2 m, plus the slots'.
    let columns = if d < 0.75 { 1 } else { 2 };
    let l_need = (k.div_ceil(columns) - 1) as f64 * std::f64::consts::SQRT_2 * 1.0001;
    let l_slots = slots.iter().map(|s| s[1]).fold(0.0, f64::max);
    let input = FormationInput {
        leader_p: &lp,
        leader_v: &lv,
        dt,
        arrival_step: n,
        d_safe: 5.0,
        corridor_radius: &radius,
        slots: &slots,
        min_separation: 1.0,
        radius: 0.16,
        max_longitudinal: l_need.max(l_slots),
        v_max: 4.0,
        v_ref: None,
        margin_steps: DEFAULT_MARGIN_STEPS,
        method: Method::Assignment,
    };
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..runs {
        let started = Instant::now();
        let out = plan(&input, &GaParams::default());
        times.push(started.elapsed().as_secs_f64() * 1e3);
        last = Some(out);
    }
    times.sort_by(f64::total_cmp);
    let mut row = Row {
        layout: name,
        drones: k,
        median_ms: times[times.len() / 2],
        max_ms: times[times.len() - 1],
        total_change: f64::NAN,
        min_distance: f64::NAN,
        conditions_held: false,
        outcome: String::new(),
    };
    match last.expect("runs ≥ 1") {
        Ok(p) => {
            row.total_change = p.total_change;
            row.min_distance = p.min_target_distance.map_or(f64::INFINITY, |c| c.distance);
            row.conditions_held = p.assignment.is_some_and(|a| a.conditions.held);
            row.outcome = p.method.as_str().to_string();
        }
        Err(e) => row.outcome = format!("error: {e}"),
    }
    row
}

/// The table as Markdown.
pub fn render(rows: &[Row]) -> String {
    let mut s = String::from(
        "| layout | K | median ms | max ms | total change m | min distance m | conditions held | method |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {:.2} | {:.2} | {:.3} | {} | {} |",
            r.layout,
            r.drones,
            r.median_ms,
            r.max_ms,
            r.total_change,
            r.min_distance,
            if r.conditions_held { "yes" } else { "no" },
            r.outcome
        );
    }
    s
}
