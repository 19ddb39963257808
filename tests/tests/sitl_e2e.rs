//! End to end: `sitl run` on paper-corridor, checked from the output files
//! with this file's own geometry (the run's metrics are not trusted).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde_json::Value;

mod time_arrays;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn scenario() -> String {
    root()
        .join("scenarios/paper-corridor.toml")
        .display()
        .to_string()
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sitl-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Runs `sitl run` in-process; returns (exit code, output dir).
fn sitl_run(name: &str, extra: &[&str]) -> (i32, PathBuf) {
    sitl_run_file(name, &scenario(), extra)
}

/// [`sitl_run`] on another scenario file.
fn sitl_run_file(name: &str, scenario: &str, extra: &[&str]) -> (i32, PathBuf) {
    let out = out_dir(name);
    let mut args = vec![
        "sitl".to_string(),
        "run".into(),
        scenario.to_string(),
        "--out".into(),
        out.display().to_string(),
        "--quiet".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    (sitl::cli::main_with(args), out)
}

fn flight(dir: &Path) -> Value {
    let text = std::fs::read_to_string(dir.join("flight.json")).expect("flight.json written");
    serde_json::from_str(&text).expect("flight.json is JSON")
}

/// The default run, shared by the tests that only read it.
pub fn default_run() -> &'static PathBuf {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let (code, out) = sitl_run("default", &[]);
        assert_eq!(code, 0, "sitl run failed");
        out
    })
}

fn v3(v: &Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}

fn list3(v: &Value) -> Vec<[f64; 3]> {
    v.as_array().unwrap().iter().map(v3).collect()
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Inside the open rectangle [x0, y0, x1, y1]?
fn inside(r: &[f64], p: [f64; 3]) -> bool {
    p[0] > r[0] && p[0] < r[2] && p[1] > r[1] && p[1] < r[3]
}

/// Points every 1/8 of each straight piece between consecutive samples.
fn dense(path: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    for w in path.windows(2) {
        for s in 0..8 {
            let u = s as f64 / 8.0;
            out.push([0, 1, 2].map(|c| w[0][c] + u * (w[1][c] - w[0][c])));
        }
    }
    out.extend(path.last());
    out
}

/// Drones whose flown centre enters an inflated obstacle: (drone, depth in m).
fn inflated_intrusions(f: &Value) -> Vec<(usize, f64)> {
    let inflated: Vec<Vec<f64>> = f["obstacles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| nums(&o["inflated"]))
        .collect();
    let mut out = Vec::new();
    for (k, d) in f["drones"].as_array().unwrap().iter().enumerate() {
        let mut deepest: f64 = 0.0;
        for q in dense(&list3(&d["flown"]["p"])) {
            for r in &inflated {
                if inside(r, q) {
                    deepest = deepest.max(
                        (q[0] - r[0])
                            .min(r[2] - q[0])
                            .min(q[1] - r[1])
                            .min(r[3] - q[1]),
                    );
                }
            }
        }
        if deepest > 0.0 {
            out.push((k, deepest));
        }
    }
    out
}

/// Everything issue 6 requires of a flown run, computed here.
fn check_safety(f: &Value, what: &str) {
    assert_eq!(f["outcome"], "flown", "{what}: {}", f["message"]);
    let r_u = f["formation"]["radius"].as_f64().unwrap();
    let v_max = f["formation"]["v_max"].as_f64().unwrap();
    let a_max = f["formation"]["a_max"].as_f64().unwrap();
    let drones = f["drones"].as_array().unwrap();
    assert_eq!(
        drones.len(),
        f["formation"]["slots"].as_array().unwrap().len()
    );
    // Identical timelines, bit for bit.
    let intervals = nums(&f["intervals"]);
    assert_eq!(intervals.len(), 59);
    for d in drones {
        assert_eq!(
            nums(&d["intervals"]),
            intervals,
            "{what}: drone {} has another timeline",
            d["id"]
        );
        assert_eq!(
            nums(&d["t"]),
            nums(&drones[0]["t"]),
            "{what}: waypoint times differ"
        );
        assert_eq!(
            d["flown"]["t"][0].as_f64(),
            Some(0.0),
            "{what}: drone {} launched at another time",
            d["id"]
        );
    }
    assert_eq!(f["negotiation"]["converged"], true);

    // Agreed trajectories within v_max and a_max (discrete kinematics on the agreed intervals).
    for d in drones {
        let p = list3(&d["p"]);
        let s: Vec<[f64; 3]> = (0..intervals.len())
            .map(|i| {
                let q = sub(p[i + 1], p[i]);
                [
                    q[0] / intervals[i],
                    q[1] / intervals[i],
                    q[2] / intervals[i],
                ]
            })
            .collect();
        for (i, v) in s.iter().enumerate() {
            assert!(
                norm(*v) <= v_max * (1.0 + 1e-6),
                "{what}: drone {} interval {i} at {} m/s",
                d["id"],
                norm(*v)
            );
        }
        for i in 1..s.len() {
            let a = norm(sub(s[i], s[i - 1])) / (0.5 * (intervals[i - 1] + intervals[i]));
            assert!(
                a <= a_max * (1.0 + 1e-6),
                "{what}: drone {} waypoint {i} at {a} m/s²",
                d["id"]
            );
        }
    }

    // Flown paths: no drone body touching a raw obstacle (dense along each
    // straight piece between samples); the stricter inflated-obstacle check
    // is `inflated_obstacles_are_never_entered`.
    let raw: Vec<Vec<f64>> = f["obstacles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| nums(&o["raw"]))
        .collect();
    let flown: Vec<Vec<[f64; 3]>> = drones.iter().map(|d| list3(&d["flown"]["p"])).collect();
    let times: Vec<Vec<f64>> = drones.iter().map(|d| nums(&d["flown"]["t"])).collect();
    for (k, path) in flown.iter().enumerate() {
        assert!(
            path.len() > 500,
            "{what}: drone {k} flew {} samples",
            path.len()
        );
        for q in dense(path) {
            for r in &raw {
                let grown = [r[0] - r_u, r[1] - r_u, r[2] + r_u, r[3] + r_u];
                // The body (a disc of r_u) touches the raw rectangle iff the
                // centre is within r_u of it: inside the rounded grown box.
                let dx = (r[0] - q[0]).max(q[0] - r[2]).max(0.0);
                let dy = (r[1] - q[1]).max(q[1] - r[3]).max(0.0);
                assert!(
                    !(inside(&grown, q) && dx.hypot(dy) < r_u),
                    "{what}: drone {k} touches raw obstacle {r:?} at {q:?}"
                );
            }
        }
    }
    let mut closest = f64::INFINITY;
    for a in 0..drones.len() {
        for b in a + 1..drones.len() {
            assert_eq!(times[a], times[b], "{what}: recordings not aligned");
            for i in 1..times[a].len() {
                for s in 0..=8 {
                    let u = s as f64 / 8.0;
                    let pa = [0, 1, 2]
                        .map(|c| flown[a][i - 1][c] + u * (flown[a][i][c] - flown[a][i - 1][c]));
                    let pb = [0, 1, 2]
                        .map(|c| flown[b][i - 1][c] + u * (flown[b][i][c] - flown[b][i - 1][c]));
                    closest = closest.min(norm(sub(pa, pb)));
                }
            }
        }
    }
    assert!(
        closest >= 2.0 * r_u,
        "{what}: drones came {closest} m close (2 r_u = {})",
        2.0 * r_u
    );

    // Arrival about the seed's 12 s. Grids and lines fold into two
    // columns with the assignment-based change (issue #13) and stretch
    // more; the progress ramp (docs/method.md, "Progress ramp") spreads the
    // change over the approach, which measured six-line 12.38 s (13.8 s
    // without it), eight-grid 12.50 s (15.4), sixteen-grid 16.51 s (25.0)
    // and thirty-two-grid 16.16 s (no agreement without it).
    let step = f["leader"]["arrival_step"].as_u64().unwrap() as usize;
    let arrival = nums(&f["times"])[step - 1];
    let latest = if what.starts_with("six-line") || what.starts_with("eight-grid") {
        13.0
    } else if what.starts_with("sixteen-grid") || what.starts_with("thirty-two-grid") {
        17.5
    } else {
        13.5
    };
    assert!(
        (11.5..=latest).contains(&arrival),
        "{what}: arrival at {arrival} s"
    );
    eprintln!(
        "{what}: arrival {arrival:.3} s, closest pair {closest:.3} m, formation error {} m², rounds {}",
        f["metrics"]["formation_error_m2"], f["negotiation"]["rounds"]
    );
}

#[test]
fn paper_corridor_flies_safely() {
    let f = flight(default_run());
    check_safety(&f, "default");
    assert!(default_run().join("report.html").exists());
    assert_eq!(f["metrics"]["collisions"], 0);
}

/// flight.json's arrays sampled at a time array's instants, and how many
/// fewer items they hold (docs/flight-format.md).
const FLIGHT_PARALLEL: [(&str, usize); 5] = [
    ("p", 0),
    ("v", 0),
    ("a", 0),
    ("corridor_radius", 0),
    ("intervals", 1),
];

/// Issue 10: every time array strictly increases (no repeated sample at
/// the launch or the end), and its samples are as many as its times.
fn check_time_arrays(f: &Value, what: &str) {
    let drones = f["drones"].as_array().unwrap().len();
    let (found, faults) = time_arrays::check(f, &FLIGHT_PARALLEL);
    assert!(faults.is_empty(), "{what}: {faults:#?}");
    // leader.t and times, then t and flown.t per drone.
    assert_eq!(found, 2 + 2 * drones, "{what}: time arrays found");
    let phase_s: Vec<f64> = f["phases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["sim_s"].as_f64().unwrap())
        .collect();
    assert!(
        phase_s.windows(2).all(|w| w[0] <= w[1]),
        "{what}: phases end out of order: {phase_s:?}"
    );
}

#[test]
fn flight_json_time_arrays_strictly_increase() {
    check_time_arrays(&flight(default_run()), "default");
}

/// Issue 10: `sitl run` writes the plan it flew beside the flight, the
/// files `ground plan` writes, all of them or none.
#[test]
fn the_plan_it_flew_is_written_beside_the_flight() {
    let dir = default_run();
    let f = flight(dir);
    let text = std::fs::read_to_string(dir.join("plan.json")).expect("plan.json written");
    let plan: Value = serde_json::from_str(&text).expect("plan.json is JSON");
    assert_eq!(plan["scenario"], f["scenario"]);
    assert_eq!(plan["dt"], f["dt"]);
    assert_eq!(plan["leader"]["arrival_step"], f["leader"]["arrival_step"]);
    assert_eq!(plan["d_safe"], f["leader"]["d_safe"]);
    assert_eq!(plan["leader"]["t"], f["leader"]["t"]);
    assert_eq!(plan["leader"]["p"], f["leader"]["p"]);
    assert_eq!(plan["corridor_radius"], f["leader"]["corridor_radius"]);
    assert_eq!(plan["formation"]["slots"], f["formation"]["slots"]);
    assert_eq!(plan["formation"]["narrowest"], f["formation"]["narrowest"]);
    for (k, d) in f["drones"].as_array().unwrap().iter().enumerate() {
        assert_eq!(
            plan["formation"]["positions"][0][k], d["start"],
            "drone {k} started where the plan put it"
        );
    }
    // plan.json's leader.a is per interval: one fewer than the times.
    let (found, faults) = time_arrays::check(&plan, &[("p", 0), ("v", 0), ("a", 1)]);
    assert!(faults.is_empty(), "plan.json: {faults:#?}");
    assert_eq!(found, 1, "plan.json's time arrays: leader.t");
    for svg in ["plan.svg", "formation.svg"] {
        let text = std::fs::read_to_string(dir.join(svg)).expect("svg written");
        assert!(
            text.contains("<svg") && text.trim_end().ends_with("</svg>"),
            "{svg} is not a whole SVG"
        );
    }
    let partial: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".partial"))
        .collect();
    assert!(partial.is_empty(), "staged files left: {partial:?}");
}

/// Issue 6: "no drone inside an inflated obstacle", on the flown path with
/// eight points on every chord between two samples ([`dense`]).
#[test]
fn inflated_obstacles_are_never_entered() {
    let f = flight(default_run());
    let bad = inflated_intrusions(&f);
    assert!(
        bad.is_empty(),
        "drone centres inside inflated obstacles (drone, depth m): {bad:?}"
    );
}

#[test]
fn paper_corridor_with_loss_on_a_ring() {
    let (code, out) = sitl_run(
        "lossy-ring",
        &[
            "--loss",
            "0.2",
            "--topology",
            "ring",
            "--delay-ms",
            "30",
            "--jitter-ms",
            "10",
            "--duplicate",
            "0.05",
            "--reorder",
            "0.05",
            "--seed",
            "7",
        ],
    );
    assert_eq!(code, 0);
    let f = flight(&out);
    check_safety(&f, "loss 0.2, ring");
    check_time_arrays(&f, "loss 0.2, ring");
    assert!(
        f["uplink"]["resent"].as_u64().unwrap() > 0,
        "20 % loss must cause resends"
    );
    // Same plan and timeline as without loss.
    let base = flight(default_run());
    assert_eq!(f["intervals"], base["intervals"]);
    assert_eq!(f["drones"][0]["p"], base["drones"][0]["p"]);
}

#[test]
fn a_cut_off_drone_is_named_and_nobody_flies() {
    let t0 = std::time::Instant::now();
    let (code, out) = sitl_run("cut-off", &["--cut-off", "2"]);
    assert_eq!(code, 6, "uplink failure exit code");
    let f = flight(&out);
    assert_eq!(f["outcome"], "uplink_failed");
    assert!(
        f["message"].as_str().unwrap().contains("[2]"),
        "{}",
        f["message"]
    );
    assert!(f["launch_s"].is_null());
    assert!(f["drones"]
        .as_array()
        .unwrap()
        .iter()
        .all(|d| d["flown"]["t"].as_array().unwrap().is_empty()));
    check_time_arrays(&f, "cut-off");
    assert!(out.join("plan.json").exists(), "the plan is written too");
    assert!(t0.elapsed().as_secs() < 60, "bounded");
}

#[test]
fn processes_mode_cut_off_drone_aborts_the_others() {
    build_onboard();
    let (code, out) = sitl_run("processes-cut-off", &["--processes", "--cut-off", "2"]);
    assert_eq!(code, 6, "uplink failure exit code");
    let f = flight(&out);
    assert_eq!(f["outcome"], "uplink_failed");
    assert!(f["launch_s"].is_null());
    for (k, d) in f["drones"].as_array().unwrap().iter().enumerate() {
        assert!(
            d["flown"]["t"].as_array().unwrap().is_empty(),
            "drone {k} flew"
        );
        // The drones that hear the ground got its Abort: onboard error
        // 0x0800 (ABORTED, 2048), reported in their last heartbeat.
        let state = d["state"].to_string();
        if k != 2 {
            assert!(state.contains("2048"), "drone {k}: {state}");
        }
    }
}

#[test]
fn a_drone_isolated_from_its_peers_holds_everyone() {
    // Drone 3 hears the ground but no other drone: it cannot agree on the timeline.
    let (code, out) = sitl_run("isolated", &["--topology", "edges:0-1,1-2"]);
    assert_eq!(code, 7, "negotiation failure exit code");
    let f = flight(&out);
    assert_eq!(f["outcome"], "negotiation_failed");
    let msg = f["message"].as_str().unwrap();
    assert!(msg.contains("drone 3"), "{msg}");
    assert!(f["launch_s"].is_null());
}

#[test]
fn report_renders_in_headless_chromium() {
    let dir = default_run();
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(
        !html.contains("src=\"http") && !html.contains("href=\"http"),
        "report must be self-contained"
    );
    for id in [
        "id=\"map\"",
        "id=\"speed\"",
        "id=\"accel\"",
        "id=\"metrics\"",
        "70.943",
    ] {
        assert!(html.contains(id), "report lacks {id}");
    }
    let Some(chromium) = ["chromium", "chromium-browser"].into_iter().find(|c| {
        std::process::Command::new(c)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    }) else {
        tests::skip(
            "report_renders_in_headless_chromium",
            "chromium not installed (apt-get install -y chromium)",
        );
        return;
    };
    let profile = out_dir("chromium-profile");
    std::fs::create_dir_all(&profile).unwrap();
    let png = dir.join("report.png");
    let url = format!("file://{}", dir.join("report.html").display());
    let common = [
        "--headless".to_string(),
        "--no-sandbox".into(),
        "--disable-gpu".into(),
        "--disable-quic".into(),
        "--no-first-run".into(),
        "--disable-background-networking".into(),
        "--disable-component-update".into(),
        "--disable-sync".into(),
        format!("--user-data-dir={}", profile.display()),
    ];
    let shot = std::process::Command::new(chromium)
        .args(&common)
        .arg("--window-size=1500,1100")
        .arg(format!("--screenshot={}", png.display()))
        .arg(&url)
        .output()
        .expect("run chromium");
    assert!(
        shot.status.success(),
        "chromium --screenshot failed: {}",
        String::from_utf8_lossy(&shot.stderr)
    );
    let bytes = std::fs::read(&png).expect("screenshot written");
    assert!(
        bytes.starts_with(b"\x89PNG") && bytes.len() > 30_000,
        "screenshot is {} bytes",
        bytes.len()
    );
    // The script ran: it marks the body, and it placed the animated drones on the map.
    let dom = std::process::Command::new(chromium)
        .args(&common)
        .args(["--window-size=1500,1100", "--dump-dom"])
        .arg(&url)
        .output()
        .expect("run chromium");
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains("data-report-ready=\"yes\""),
        "the report's script did not run"
    );
    assert!(
        !dom.contains("cx=\"-10\""),
        "the animation did not place the drones"
    );
    // Issue 10: the page fits a 1400 px wide window (no horizontal scroll
    // bar). A copy of the report measures itself after its own script ran.
    let probe = dir.join("report-probe.html");
    std::fs::write(
        &probe,
        html.replace("</body>", &format!("{FIT_PROBE}</body>")),
    )
    .unwrap();
    let dom = std::process::Command::new(chromium)
        .args(&common)
        .args(["--window-size=1400,900", "--dump-dom"])
        .arg(format!("file://{}", probe.display()))
        .output()
        .expect("run chromium");
    let dom = String::from_utf8_lossy(&dom.stdout);
    let attr = |name: &str| {
        let key = format!("{name}=\"");
        let at = dom.find(&key).map(|i| i + key.len())?;
        Some(dom[at..at + dom[at..].find('"')?].to_string())
    };
    let fits = attr("data-fit").expect("the probe ran");
    assert_eq!(
        fits,
        "yes",
        "at 1400 px: {} (wider than the window: {})",
        attr("data-fit-widths").unwrap_or_default(),
        attr("data-too-wide").unwrap_or_default()
    );
    eprintln!("screenshot: {}", png.display());
}

/// Appended to a copy of report.html: whether the page is wider than the
/// window, and which elements stick out.
const FIT_PROBE: &str = r#"<script>
const root = document.documentElement;
const wide = [...document.querySelectorAll('body *')]
  .filter((e) => e.getBoundingClientRect().right > root.clientWidth + 0.5)
  .map((e) => e.id || e.tagName.toLowerCase());
document.body.setAttribute('data-fit', root.scrollWidth <= root.clientWidth ? 'yes' : 'no');
document.body.setAttribute('data-fit-widths', 'scrollWidth ' + root.scrollWidth + ', clientWidth ' + root.clientWidth);
document.body.setAttribute('data-too-wide', [...new Set(wide)].slice(0, 8).join(' '));
</script>"#;

const RECEIVER: &str = r#"
import json, socket, sys, time
from pymavlink.dialects.v20 import common as mavlink2
base, n, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
socks = []
for k in range(n):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", base + k))
    s.setblocking(False)
    socks.append(s)
parsers = [mavlink2.MAVLink(None) for _ in range(n)]
for p in parsers:
    p.robust_parsing = True
res = [{"setpoints": [], "heartbeats": 0, "types": [], "bad": 0, "sysids": [], "versions": []} for _ in range(n)]
print("ready", flush=True)
start, last = time.time(), None
while True:
    got = False
    for k, s in enumerate(socks):
        while True:
            try:
                data = s.recv(4096)
            except BlockingIOError:
                break
            got = True
            last = time.time()
            for m in parsers[k].parse_buffer(data) or []:
                t = m.get_type()
                if t == "BAD_DATA":
                    res[k]["bad"] += 1
                    continue
                if t not in res[k]["types"]:
                    res[k]["types"].append(t)
                if m.get_srcSystem() not in res[k]["sysids"]:
                    res[k]["sysids"].append(m.get_srcSystem())
                v = 2 if data[0] == 0xFD else 1
                if v not in res[k]["versions"]:
                    res[k]["versions"].append(v)
                if t == "HEARTBEAT":
                    res[k]["heartbeats"] += 1
                elif t == "SET_POSITION_TARGET_LOCAL_NED":
                    res[k]["setpoints"].append([last, m.time_boot_ms, m.x, m.y, m.z, m.vx, m.vy, m.vz,
                        m.afx, m.afy, m.afz, m.type_mask, m.coordinate_frame, m.target_system, m.target_component])
    if last is not None and time.time() - last > 3.0:
        break
    if time.time() - start > 240:
        break
    if not got:
        time.sleep(0.002)
json.dump(res, open(out, "w"))
"#;

/// The Python (`PYTHON`, else `python3`) if it imports `module`; else the
/// test `test` is counted as skipped for `why` (failed under CI) and `None`.
fn python_with(module: &str, test: &str, why: &str) -> Option<String> {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = std::process::Command::new(&python)
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        Some(python)
    } else {
        tests::skip(test, why);
        None
    }
}

#[test]
fn mavlink_stream_decodes_in_pymavlink() {
    let Some(python) = python_with(
        "pymavlink.dialects.v20.common",
        "mavlink_stream_decodes_in_pymavlink",
        "pymavlink not installed (pip install pymavlink)",
    ) else {
        return;
    };
    let dir = out_dir("mavlink");
    std::fs::create_dir_all(&dir).unwrap();
    let script = dir.join("receiver.py");
    std::fs::write(&script, RECEIVER).unwrap();
    let base = 20_000 + (std::process::id() % 5_000) as u16 * 4;
    let result = dir.join("received.json");
    let mut child = std::process::Command::new(&python)
        .arg(&script)
        .args([base.to_string(), "4".into(), result.display().to_string()])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("start the receiver");
    {
        use std::io::BufRead;
        let mut line = String::new();
        std::io::BufReader::new(child.stdout.as_mut().unwrap())
            .read_line(&mut line)
            .unwrap();
        assert_eq!(line.trim(), "ready", "receiver did not start");
    }
    let (code, out) = sitl_run(
        "mavlink-run",
        &["--mavlink", &format!("udpout:127.0.0.1:{base}")],
    );
    assert_eq!(code, 0);
    assert!(child.wait().unwrap().success(), "receiver failed");
    let f = flight(&out);
    let launch = f["launch_s"].as_f64().unwrap();
    let got: Value = serde_json::from_str(&std::fs::read_to_string(&result).unwrap()).unwrap();
    for k in 0..4 {
        let r = &got[k];
        assert_eq!(r["bad"], 0, "drone {k}: CRC or framing errors");
        assert_eq!(
            r["versions"],
            serde_json::json!([2]),
            "drone {k}: MAVLink 2 only"
        );
        assert_eq!(
            r["sysids"],
            serde_json::json!([k + 1]),
            "drone {k}: system id"
        );
        let types: Vec<&str> = r["types"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_str().unwrap())
            .collect();
        assert!(
            types.contains(&"HEARTBEAT") && types.contains(&"SET_POSITION_TARGET_LOCAL_NED"),
            "{types:?}"
        );
        let d = &f["drones"][k];
        let (t_wp, p_wp) = (nums(&d["t"]), list3(&d["p"]));
        let duration = *t_wp.last().unwrap();
        assert!(
            r["heartbeats"].as_u64().unwrap() as f64 >= duration - 2.0,
            "drone {k}: heartbeats at 1 Hz"
        );
        let sps = r["setpoints"].as_array().unwrap();
        // The node's own clock (time_boot_ms), not the receiver's: the
        // rate it streams at does not depend on how busy the machine is.
        let mut flight_clock = Vec::new();
        for sp in sps {
            let s = nums(sp);
            let mask = s[11] as u32;
            assert_eq!(
                mask & 0x03FF,
                0,
                "type_mask {mask:#06x}: position, velocity and acceleration used, no FORCE_SET"
            );
            assert!(
                mask & 0x0800 != 0,
                "type_mask {mask:#06x}: yaw rate ignored"
            );
            assert_eq!(s[12] as u32, 1, "MAV_FRAME_LOCAL_NED");
            assert_eq!(s[13] as usize, k + 1, "target system");
            let tau = s[1] / 1e3 - launch;
            // NED → ENU.
            let enu = [s[3], s[2], -s[4]];
            if tau < 0.0 {
                assert!(
                    norm(sub(enu, p_wp[0])) < 1e-3,
                    "drone {k}: pre-launch setpoint {enu:?} not at the start"
                );
                continue;
            }
            if tau > duration {
                continue;
            }
            flight_clock.push(s[1] / 1e3);
            let i = t_wp.partition_point(|&t| t <= tau).clamp(1, t_wp.len() - 1) - 1;
            let u = (tau - t_wp[i]) / (t_wp[i + 1] - t_wp[i]);
            let lin = [0, 1, 2].map(|c| p_wp[i][c] + u * (p_wp[i + 1][c] - p_wp[i][c]));
            assert!(
                norm(sub(enu, lin)) < 0.05,
                "drone {k} at {tau:.2} s: setpoint {enu:?} vs agreed {lin:?}"
            );
        }
        assert!(
            flight_clock.len() as f64 >= duration * 20.0 * 0.95,
            "drone {k}: {} setpoints in flight",
            flight_clock.len()
        );
        let rate =
            (flight_clock.len() - 1) as f64 / (flight_clock.last().unwrap() - flight_clock[0]);
        assert!(
            (16.0..=24.0).contains(&rate),
            "drone {k}: setpoint rate {rate:.1} Hz (want 20)"
        );
    }
}

#[test]
fn processes_mode_flies_the_same_plan_and_timeline() {
    build_onboard();
    let (code, out) = sitl_run("processes", &["--processes"]);
    assert_eq!(code, 0);
    let f = flight(&out);
    assert_eq!(f["mode"], "processes");
    check_safety(&f, "processes");
    check_time_arrays(&f, "processes");
    assert_same_plan_as_thread_mode(&f);
}

/// Issue: "the same with `--loss 0.2 --topology ring`, and in `--processes`
/// mode". The harness's relay puts thread mode's link model between the
/// processes; the run must still fly safely on one timeline.
#[test]
fn processes_mode_with_loss_on_a_ring() {
    build_onboard();
    let (code, out) = sitl_run(
        "processes-lossy-ring",
        &["--processes", "--loss", "0.2", "--topology", "ring"],
    );
    assert_eq!(code, 0);
    let f = flight(&out);
    assert_eq!(f["mode"], "processes");
    assert_eq!(f["network"]["topology"], "ring");
    check_safety(&f, "processes, loss 0.2, ring");
    check_time_arrays(&f, "processes, loss 0.2, ring");
    assert_eq!(f["metrics"]["collisions"], 0);
    // The loss happened, on every kind of link, at about the asked rate.
    let stats = &f["network_stats"];
    let (sent, lost) = (
        stats["sent"].as_u64().unwrap(),
        stats["lost"].as_u64().unwrap(),
    );
    let rate = lost as f64 / sent as f64;
    assert!(
        sent > 300 && (0.12..=0.28).contains(&rate),
        "{lost} of {sent} datagrams lost"
    );
    assert!(
        f["uplink"]["resent"].as_u64().unwrap() > 0,
        "20 % loss must cause resends"
    );
    assert_same_plan_as_thread_mode(&f);
}

/// The issue: both modes give the same plan and timeline for the scenario.
fn assert_same_plan_as_thread_mode(f: &Value) {
    let base = flight(default_run());
    assert_eq!(
        f["intervals"], base["intervals"],
        "same timeline as thread mode"
    );
    for k in 0..4 {
        assert_eq!(
            f["drones"][k]["p"], base["drones"][k]["p"],
            "drone {k}: same agreed trajectory as thread mode (an ONBOARD_BIN must be built from these sources)"
        );
    }
}

/// `--processes` runs the `onboard` binary next to this test's executable
/// ([`sitl::process::onboard_exe`]): build it (or take `ONBOARD_BIN`).
fn build_onboard() {
    tests::workspace_bin("onboard");
}

/// Issue #14: six drones abreast through the paper corridor. The uniform
/// stretch arrived at 17.28 s; the per-interval reallocation stretches only
/// around the narrow section, agrees within 8 rounds, and a ring with 20 %
/// loss agrees on the same intervals. The report draws the profile.
#[test]
fn six_line_stretches_only_where_needed_and_agrees_under_loss() {
    let file = root().join("scenarios/six-line.toml").display().to_string();
    let (code, out) = sitl_run_file("six-line", &file, &[]);
    assert_eq!(code, 0);
    let f = flight(&out);
    check_safety(&f, "six-line");
    let n = &f["negotiation"];
    assert!(n["rounds"].as_u64().unwrap() <= 8, "{}", n["rounds"]);
    let arrival = f["metrics"]["arrival_time_s"].as_f64().unwrap();
    assert!(arrival < 13.0, "arrival {arrival} s (uniform: 17.28 s)");
    let stretch = nums(&n["stretch"]);
    let dt = f["dt"].as_f64().unwrap();
    let intervals = nums(&f["intervals"]);
    assert_eq!(stretch.len(), intervals.len());
    for (s, t) in stretch.iter().zip(&intervals) {
        assert!((s * dt - t).abs() < 1e-12 && *s >= 1.0, "{s} vs {t}");
    }
    let max = n["max_stretch"].as_f64().unwrap();
    assert!(max > 1.2, "the narrow section needs stretching: {max}");
    let (lo, hi) = (stretch[0], max);
    assert!(hi / lo > 1.2, "one factor everywhere: {lo} .. {hi}");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains(r#"<svg id="intervals""#));
    let (code, lossy) = sitl_run_file(
        "six-line-ring",
        &file,
        &["--loss", "0.2", "--topology", "ring"],
    );
    assert_eq!(code, 0);
    let g = flight(&lossy);
    assert_eq!(
        g["intervals"], f["intervals"],
        "the lossy ring agreed another vector"
    );
    assert!(g["negotiation"]["converged"].as_bool().unwrap());
}

/// Closest approach of two points moving linearly from `a0`, `b0` to `a1`,
/// `b1` over the same interval: exact, not sampled.
fn closest_linear(a0: [f64; 3], a1: [f64; 3], b0: [f64; 3], b1: [f64; 3]) -> f64 {
    let r0 = sub(a0, b0);
    let dr = sub(sub(a1, b1), r0);
    let dd = dr.iter().map(|x| x * x).sum::<f64>();
    let u = if dd == 0.0 {
        0.0
    } else {
        (-(0..3).map(|c| r0[c] * dr[c]).sum::<f64>() / dd).clamp(0.0, 1.0)
    };
    norm([0, 1, 2].map(|c| r0[c] + u * dr[c]))
}

/// Minimum distance over ALL drone pairs of paths sampled at common
/// instants, moving linearly between samples: (metres, drone a, drone b,
/// sample index ending the interval).
fn min_pair_distance(paths: &[Vec<[f64; 3]>]) -> (f64, usize, usize, usize) {
    let mut best = (f64::INFINITY, 0, 0, 0);
    for a in 0..paths.len() {
        for b in a + 1..paths.len() {
            assert_eq!(paths[a].len(), paths[b].len(), "paths not aligned");
            for i in 1..paths[a].len() {
                let d = closest_linear(paths[a][i - 1], paths[a][i], paths[b][i - 1], paths[b][i]);
                if d < best.0 {
                    best = (d, a, b, i);
                }
            }
        }
    }
    best
}

/// Issue #13 part 4: a grid of drones through the paper corridor keeps c_d
/// in the agreed waypoints (linear between them, as the schedule's check)
/// and in the flown 50 Hz samples, over every pair; 0 collisions; and the
/// onboard QP's dropped neighbour constraints are reported per drone.
fn grid_keeps_c_d(name: &str, drones: usize) -> (f64, f64, Vec<(u64, u64)>) {
    let file = root()
        .join(format!("scenarios/{name}.toml"))
        .display()
        .to_string();
    let (code, out) = sitl_run_file(name, &file, &[]);
    assert_eq!(code, 0);
    let f = flight(&out);
    check_safety(&f, name);
    assert_eq!(f["metrics"]["collisions"], 0, "{name}");
    let ds = f["drones"].as_array().unwrap();
    assert_eq!(ds.len(), drones);
    let c_d = f["formation"]["min_separation"].as_f64().unwrap();
    let agreed: Vec<Vec<[f64; 3]>> = ds.iter().map(|d| list3(&d["p"])).collect();
    let flown: Vec<Vec<[f64; 3]>> = ds.iter().map(|d| list3(&d["flown"]["p"])).collect();
    let count = |d: &Value, key: &str| {
        d["qp"][key]
            .as_u64()
            .unwrap_or_else(|| panic!("{name}: drone {} has no {key}", d["id"]))
    };
    // (dropped, of which the solution violates) per drone.
    let dropped: Vec<(u64, u64)> = ds
        .iter()
        .map(|d| {
            let n = count(d, "dropped_neighbour_constraints");
            let v = count(d, "dropped_neighbour_constraints_violated");
            assert!(v <= n, "{name}: drone {}: {v} violated of {n}", d["id"]);
            (n, v)
        })
        .collect();
    let a = min_pair_distance(&agreed);
    let fl = min_pair_distance(&flown);
    eprintln!(
        "{name}: min inter-drone agreed {:.6} m (drones {}, {}, waypoint {}), flown {:.6} m (drones {}, {}, sample {}); dropped neighbour constraints {dropped:?}",
        a.0, a.1, a.2, a.3, fl.0, fl.1, fl.2, fl.3
    );
    assert!(
        a.0 >= c_d,
        "{name}: agreed trajectories {a:?} closer than c_d = {c_d}"
    );
    assert!(
        fl.0 >= c_d,
        "{name}: flown trajectories {fl:?} closer than c_d = {c_d}"
    );
    (a.0, fl.0, dropped)
}

#[test]
fn eight_in_two_rows_keep_c_d_agreed_and_flown() {
    let (_, _, dropped) = grid_keeps_c_d("eight-grid", 8);
    // Seven neighbours: room for all of them in the host profile (eight
    // per waypoint), so nothing is left out.
    assert!(
        dropped.iter().all(|&(n, v)| n == 0 && v == 0),
        "{dropped:?}"
    );
}

#[test]
fn sixteen_in_a_grid_keep_c_d_agreed_and_flown() {
    // Fifteen neighbours, room for eight: some are left out (counted, not
    // silent), and the final solutions meet every left-out constraint.
    let (_, _, dropped) = grid_keeps_c_d("sixteen-grid", 16);
    assert!(dropped.iter().any(|&(n, _)| n > 0), "{dropped:?}");
    assert!(dropped.iter().all(|&(_, v)| v == 0), "{dropped:?}");
}

#[test]
fn thirty_two_in_a_grid_keep_c_d_agreed_and_flown() {
    // Two columns of sixteen at the narrowest point; the progress ramp
    // starts the change early enough for the limits (docs/method.md).
    let (_, _, dropped) = grid_keeps_c_d("thirty-two-grid", 32);
    assert!(dropped.iter().any(|&(n, _)| n > 0), "{dropped:?}");
    assert!(dropped.iter().all(|&(_, v)| v == 0), "{dropped:?}");
}

/// The in-flight monitor in the real `onboard` binary: the simulated
/// autopilot's LOCAL_POSITION_NED goes back to each process, so when drone
/// 1's autopilot stalls for 2 s mid-corridor the swarm holds with it (the
/// drone behind it is not flown into), and the run waits for the pause.
#[test]
fn processes_mode_monitor_holds_the_swarm_for_a_stalled_drone() {
    build_onboard();
    let (code, out) = sitl_run(
        "processes-stall",
        &["--processes", "--model", "px4", "--stall", "1:6:2"],
    );
    assert_eq!(code, 0, "flown");
    let f = flight(&out);
    let m = &f["metrics"];
    assert_eq!(m["collisions"], 0);
    let c_d = f["formation"]["min_separation"].as_f64().unwrap();
    let closest = m["min_inter_drone_m"].as_f64().unwrap();
    assert!(closest >= c_d, "closest pair {closest:.3} m < c_d {c_d}");
    // The stalled drone's pause made every trajectory end later than its
    // intervals add up to, and the run waited for it.
    let flown_until = f["drones"][0]["flown"]["t"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .as_f64()
        .unwrap();
    let intervals: f64 = nums(&f["drones"][0]["intervals"]).iter().sum();
    assert!(
        flown_until > intervals + 2.0,
        "flown {flown_until:.1} s, trajectory {intervals:.1} s: the pause was not waited for"
    );
}

/// Issue #12 item 5: 64 drones in threads mode through a generated wide
/// corridor (`sitl bench --scale`): uplink complete, negotiation converged,
/// flight flown; checked here from flight.json, every pair ≥ c_d agreed and
/// flown, no inflated obstacle entered, and a report of a readable size.
#[test]
fn sixty_four_drones_fly_a_generated_corridor_with_a_readable_report() {
    let out = out_dir("scale-64");
    let args: Vec<String> = [
        "sitl",
        "bench",
        "--scale",
        "--drones",
        "64",
        "--waypoints",
        "60",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([out.display().to_string()])
    .collect();
    assert_eq!(sitl::cli::main_with(args), 0);
    let dir = out.join("scale-64x60");
    let f = flight(&dir);
    assert_eq!(f["outcome"], "flown", "{}", f["message"]);
    assert!(f["negotiation"]["converged"].as_bool().unwrap());
    let ds = f["drones"].as_array().unwrap();
    assert_eq!(ds.len(), 64);
    let c_d = f["formation"]["min_separation"].as_f64().unwrap();
    let agreed: Vec<Vec<[f64; 3]>> = ds.iter().map(|d| list3(&d["p"])).collect();
    let flown: Vec<Vec<[f64; 3]>> = ds.iter().map(|d| list3(&d["flown"]["p"])).collect();
    let (a, fl) = (min_pair_distance(&agreed), min_pair_distance(&flown));
    assert!(a.0 >= c_d && fl.0 >= c_d, "agreed {a:?}, flown {fl:?}");
    assert!(
        inflated_intrusions(&f).is_empty(),
        "{:?}",
        inflated_intrusions(&f)
    );
    let html = std::fs::metadata(dir.join("report.html")).unwrap().len();
    assert!(html < 10_000_000, "report.html is {html} B");
    assert!(dir.join("plan.json").exists() && dir.join("scenario.toml").exists());
}

/// Issue #10: a cluttered map flies end to end, checked from flight.json:
/// twelve pillars (`ground::pillars`, the field `ground bench-pillars`
/// times as 12/1), the leader's plan from the passing form, four drones
/// through it with no body touching a pillar, no inflated pillar entered,
/// the limits and timelines of every other flight.
#[test]
fn a_pillar_field_flies_safely() {
    let (text, _) = ground::pillars::pillar_field(12, 1, false).expect("a field");
    let out = out_dir("pillars-12-1");
    std::fs::create_dir_all(&out).unwrap();
    let file = out.join("pillars-12-1.toml");
    std::fs::write(&file, text).unwrap();
    let (code, dir) = sitl_run_file("pillars-12-1-run", &file.display().to_string(), &[]);
    assert_eq!(code, 0);
    let f = flight(&dir);
    check_safety(&f, "pillars-12-1");
    assert_eq!(f["metrics"]["collisions"], 0);
    let bad = inflated_intrusions(&f);
    assert!(
        bad.is_empty(),
        "inside inflated pillars (drone, depth m): {bad:?}"
    );
    let plan: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("plan.json")).unwrap()).unwrap();
    assert_eq!(plan["milp"]["obstacle_form"], "passes");
}

/// Reads flight.mcap with the `mcap` package from PyPI (not our writer's
/// crate) and prints what the test checks, as JSON.
const MCAP_READER: &str = r#"
import json, sys
from mcap.reader import make_reader
topics, counts, increasing, first_last, positions = {}, {}, True, {}, {}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    last = {}
    for schema, channel, message in reader.iter_messages(log_time_order=False):
        t = channel.topic
        topics[t] = schema.name if schema else ""
        counts[t] = counts.get(t, 0) + 1
        if t in last and message.log_time <= last[t]:
            increasing = False
        last[t] = message.log_time
        lo, hi = first_last.get(t, (message.log_time, message.log_time))
        first_last[t] = (min(lo, message.log_time), max(hi, message.log_time))
        if t.endswith("/pose"):
            p = json.loads(message.data)["pose"]["position"]
            positions.setdefault(t, []).append([p["x"], p["y"], p["z"]])
    metadata = [m.name for m in reader.iter_metadata()]
json.dump({"topics": topics, "counts": counts, "increasing": increasing,
           "span_ns": {t: hi - lo for t, (lo, hi) in first_last.items()},
           "positions": positions, "metadata": metadata}, sys.stdout)
"#;

#[test]
fn flight_mcap_reads_in_the_mcap_package_with_flight_json_positions() {
    let Some(python) = python_with(
        "mcap.reader",
        "flight_mcap_reads_in_the_mcap_package_with_flight_json_positions",
        "the mcap Python package is not installed (pip install mcap)",
    ) else {
        return;
    };
    let dir = default_run();
    let out = std::process::Command::new(&python)
        .args(["-c", MCAP_READER])
        .arg(dir.join("flight.mcap"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got: Value = serde_json::from_slice(&out.stdout).unwrap();
    let f = flight(dir);
    assert_eq!(got["topics"]["/scene"], "foxglove.SceneUpdate");
    assert_eq!(got["topics"]["/leader"], "foxglove.PoseInFrame");
    assert_eq!(
        got["increasing"], true,
        "log times strictly increase per channel"
    );
    assert!(got["metadata"]
        .as_array()
        .unwrap()
        .contains(&Value::from("scenario")));
    for d in f["drones"].as_array().unwrap() {
        let k = d["id"].as_u64().unwrap();
        let topic = format!("/drone{k}/pose");
        assert_eq!(got["topics"][&topic], "foxglove.PoseInFrame", "{topic}");
        assert_eq!(
            got["topics"][format!("/drone{k}/state")],
            "swarm.DroneSample"
        );
        // At least 10 positions per flown second.
        let n = got["counts"][&topic].as_f64().unwrap();
        let span_s = got["span_ns"][&topic].as_f64().unwrap() / 1e9;
        assert!(
            span_s > 1.0 && n / span_s >= 10.0,
            "{topic}: {n} in {span_s} s"
        );
        // Within 1 mm of flight.json's flown positions, sample by sample.
        let flown = d["flown"]["p"].as_array().unwrap();
        let read = got["positions"][&topic].as_array().unwrap();
        assert_eq!(
            read.len(),
            flown.len(),
            "{topic}: one message per flown sample"
        );
        let worst = flown
            .iter()
            .zip(read)
            .map(|(a, b)| {
                let (a, b) = (v3(a), v3(b));
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
            })
            .fold(0.0, f64::max);
        assert!(worst <= 1e-3, "{topic}: {worst} m from flight.json");
    }
}
