//! The formation schedule is written once (`onboard::geometry`) and used
//! on both sides: the ground's Cartesian targets (`formation.positions`)
//! and each drone's QP targets, built onboard from the uplinked plan, are
//! the same points. Checked on grids where the progress ramp is active.

use std::path::PathBuf;

use ground::milp::MilpOptions;
use onboard::node::build_qp;
use onboard::qp::QpInput;

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(format!("scenarios/{name}.toml"))
}

fn check(name: &str) {
    let planned = ground::pipeline::plan_file(&scenario(name), &MilpOptions::default())
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let positions = &planned.formation.positions;
    let plans = planned.drone_plans().unwrap();
    let mut input = Box::new(QpInput::empty());
    let mut worst: f64 = 0.0;
    for (k, plan) in plans.iter().enumerate() {
        build_qp(plan, &mut input).unwrap_or_else(|e| panic!("{name} drone {k}: {e}"));
        for (t, row) in input.target[..input.n_waypoints]
            .iter()
            .zip(positions)
            .skip(1)
        {
            let g = row[k];
            let d = (f64::from(t[0]) - g[0]).hypot(f64::from(t[1]) - g[1]);
            worst = worst.max(d);
        }
    }
    eprintln!("{name}: onboard targets within {worst:.2e} m of formation.positions");
    // The plan travels in f32 (leader, corridor, segments): a few µm at
    // corridor scale, never a different progress (one ramp step moves a
    // drone by centimetres).
    assert!(
        worst < 1e-3,
        "{name}: onboard targets {worst} m from the ground's"
    );
}

#[test]
fn ground_and_onboard_targets_agree_on_the_grids() {
    for name in [
        "paper-corridor",
        "eight-grid",
        "sixteen-grid",
        "thirty-two-grid",
    ] {
        check(name);
    }
}
