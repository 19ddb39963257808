//! How the baselines' gains of `sitl compare` were chosen (issue #15): a
//! small grid on `scenarios/tuning-chicane.toml`, a map no comparison
//! reports. Rule: the fewest penetrations of an inflated obstacle plus
//! contacts; among those, the lowest cumulative formation error; ties
//! (within 1 %) by the earlier arrival. Run it with
//! `cargo run --release -p sitl --example tune_baselines`; the result is in
//! docs/method.md, "Baselines of `sitl compare`", and the chosen values are
//! the defaults of `VfGains` and `DmpcGains`.

use std::path::Path;

use sitl::compare::dmpc::DmpcGains;
use sitl::compare::vector_field::VfGains;
use sitl::compare::{run_online, score::Scores, CompareOptions};

fn key(s: &Scores) -> (usize, f64, f64) {
    (
        s.penetrations + s.collisions,
        s.formation_error_m2,
        s.arrival_s.unwrap_or(f64::INFINITY),
    )
}

fn better(a: &Scores, b: &Scores) -> bool {
    let (ka, kb) = (key(a), key(b));
    if ka.0 != kb.0 {
        return ka.0 < kb.0;
    }
    if (ka.1 - kb.1).abs() > 0.01 * ka.1.max(kb.1) {
        return ka.1 < kb.1;
    }
    ka.2 < kb.2
}

fn line(s: &Scores) -> String {
    format!(
        "err {:8.3} m²  arrival {:>6}  pen {}  col {}  clear {:6.3}",
        s.formation_error_m2,
        s.arrival_s.map_or("—".into(), |a| format!("{a:.2}")),
        s.penetrations,
        s.collisions,
        s.min_clearance_inflated_m
    )
}

fn main() -> Result<(), String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/tuning-chicane.toml");
    let sc = ground::scenario::Scenario::load(&path).map_err(|e| e.to_string())?;
    let base = CompareOptions::default();
    let mut best: Option<(VfGains, Scores)> = None;
    for k_f in [0.5, 0.8, 1.2, 2.0] {
        for k_o in [0.3, 1.0, 3.0, 10.0] {
            for r_s in [1.0, 1.5, 2.5, 4.0] {
                for k_n in [0.3, 1.0] {
                    let vf = VfGains {
                        k_f,
                        k_o,
                        r_s,
                        k_n,
                        ..VfGains::default()
                    };
                    let opts = CompareOptions { vf, ..base.clone() };
                    let (row, _) = run_online("vector-field", &sc, &opts)?;
                    let s = row.scores.ok_or("no scores")?;
                    println!("vf k_f {k_f} k_o {k_o} r_s {r_s} k_n {k_n}: {}", line(&s));
                    if best.as_ref().is_none_or(|(_, b)| better(&s, b)) {
                        best = Some((vf, s));
                    }
                }
            }
        }
    }
    if let Some((g, s)) = &best {
        println!("best vector field: {g:?}\n  {}", line(s));
    }
    let mut best: Option<(DmpcGains, Scores)> = None;
    for w_terminal in [3.0, 10.0, 30.0] {
        for w_vel in [0.1, 0.5, 2.0] {
            for w_jerk in [0.5, 2.0] {
                let dmpc = DmpcGains {
                    w_terminal,
                    w_vel,
                    w_jerk,
                    ..DmpcGains::default()
                };
                let opts = CompareOptions {
                    dmpc,
                    ..base.clone()
                };
                let (row, _) = run_online("dmpc", &sc, &opts)?;
                let s = row.scores.ok_or("no scores")?;
                println!(
                    "dmpc w_terminal {w_terminal} w_vel {w_vel} w_jerk {w_jerk}: {}",
                    line(&s)
                );
                if best.as_ref().is_none_or(|(_, b)| better(&s, b)) {
                    best = Some((dmpc, s));
                }
            }
        }
    }
    if let Some((g, s)) = &best {
        println!("best DMPC: {g:?}\n  {}", line(s));
    }
    Ok(())
}
