//! Helpers shared by the ground integration tests. The checks here are written
//! from the scenario's definitions, not with the planner's own code.

#![allow(dead_code)]

use std::path::PathBuf;

pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("ground lives in the workspace")
        .to_path_buf()
}

pub fn reference_scenario() -> PathBuf {
    workspace_root().join("scenarios/paper-corridor.toml")
}

pub fn reference_text() -> String {
    std::fs::read_to_string(reference_scenario()).expect("reference scenario")
}

/// Distance from a point to an axis-aligned box given by centre and half size.
pub fn box_distance(p: [f64; 2], center: [f64; 2], half: [f64; 2]) -> f64 {
    let dx = ((p[0] - center[0]).abs() - half[0]).max(0.0);
    let dy = ((p[1] - center[1]).abs() - half[1]).max(0.0);
    (dx * dx + dy * dy).sqrt()
}

/// Smallest distance from the segment a–b to the box, by dense sampling
/// (an upper bound on the true minimum, exact to about 1 mm for 1.6 m steps).
pub fn segment_box_distance(a: [f64; 2], b: [f64; 2], center: [f64; 2], half: [f64; 2]) -> f64 {
    (0..=1600)
        .map(|k| {
            let t = k as f64 / 1600.0;
            box_distance(
                [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])],
                center,
                half,
            )
        })
        .fold(f64::INFINITY, f64::min)
}

pub fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// A unique scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ground-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// Runs `ground plan` on `text` (plus `extra` arguments): (exit code,
/// stderr, plan.json if written).
pub fn plan(name: &str, text: &str, extra: &[&str]) -> (i32, String, Option<serde_json::Value>) {
    let dir = scratch(name);
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_ground"))
        .args([
            "plan",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(extra)
        .output()
        .expect("ground runs");
    let json = std::fs::read_to_string(out.join("plan.json"))
        .ok()
        .map(|t| serde_json::from_str(&t).unwrap());
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        json,
    )
}

/// The documented ranges of random scenarios (docs/method.md, item 11),
/// drawn in one order so that a seed gives the same limits in every test.
pub struct Limits {
    /// m/s, 1–10.
    pub v_max: f64,
    /// m/s², 0.2–4.
    pub a_max: f64,
    /// t_s, s, 0.1–1.
    pub dt: f64,
    /// Waypoints, 10–64.
    pub steps: usize,
    /// The arrival window: half the waypoints.
    pub window: usize,
}

impl Limits {
    pub fn draw(r: &mut ground::rng::SplitMix64) -> Limits {
        let v_max = r.range(1.0, 10.0);
        let a_max = r.range(0.2, 4.0);
        let dt = r.range(0.1, 1.0);
        let steps = 10 + r.below(55) as usize;
        Limits {
            v_max,
            a_max,
            dt,
            steps,
            window: (steps / 2).max(1),
        }
    }
}
