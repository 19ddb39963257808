//! `sitl compare` end to end: the table's figures are those recomputed from
//! every method's flight.json with the metric code, the page renders in a
//! headless browser, and bad input writes nothing.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use serde_json::Value;
use sitl::compare::{score, METHODS};
use sitl::flight::Flown;

fn sitl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sitl"))
}

fn small() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/compare-small.toml")
}

fn out_dir(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sitl-compare-{name}-{}", std::process::id()))
}

/// One comparison on the small scenario, shared by the tests: its
/// directory and stdout.
fn compared() -> &'static (PathBuf, String) {
    static RUN: OnceLock<(PathBuf, String)> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = out_dir("small");
        let _ = std::fs::remove_dir_all(&out);
        let run = sitl()
            .arg("compare")
            .arg(small())
            .arg("--out")
            .arg(&out)
            .arg("--quiet")
            .output()
            .unwrap();
        assert_eq!(
            run.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        (out, String::from_utf8_lossy(&run.stdout).into_owned())
    })
}

fn read(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn the_table_is_what_each_flight_json_scores() {
    let (out, stdout) = compared();
    let c = read(&out.join("compare.json"));
    let sc = ground::scenario::Scenario::load(&small()).unwrap();
    let rows = c["methods"].as_array().unwrap();
    assert_eq!(
        rows.iter()
            .map(|r| r["method"].as_str().unwrap())
            .collect::<Vec<_>>(),
        METHODS
    );
    for row in rows {
        let m = row["method"].as_str().unwrap();
        assert_eq!(row["outcome"], "flown", "{m}: {}", row["message"]);
        let f = read(&out.join(m).join("flight.json"));
        // Its flight.mcap beside it (read in full by the sitl_e2e test).
        let mcap = std::fs::read(out.join(m).join("flight.mcap")).unwrap();
        assert!(
            mcap.starts_with(b"\x89MCAP0\r\n") && mcap.ends_with(b"\x89MCAP0\r\n"),
            "{m}: flight.mcap is not an MCAP file"
        );
        let drones = f["drones"].as_array().unwrap();
        assert_eq!(drones.len(), sc.drones.slots.len(), "{m}");
        let flown: Vec<Flown> = drones
            .iter()
            .map(|d| serde_json::from_value(d["flown"].clone()).unwrap())
            .collect();
        assert!(
            flown.iter().all(|f| f.t.len() > 100),
            "{m}: too short a flight"
        );
        // Recomputed from the file with the metric code: the very same
        // numbers, to the bit (serde_json round-trips f64).
        let times: Vec<f64> = serde_json::from_value(f["leader"]["t"].clone()).unwrap();
        let leader: Vec<[f64; 3]> = serde_json::from_value(f["leader"]["p"].clone()).unwrap();
        let again = serde_json::to_value(score::score(&sc, (&times, &leader), &flown)).unwrap();
        assert_eq!(row["scores"], again, "{m}");
        // The stdout table prints the same figure.
        let err = format!("{:.3}", again["formation_error_m2"].as_f64().unwrap());
        let line = stdout.lines().find(|l| l.starts_with(m)).unwrap();
        assert!(line.contains(&err), "{m}: {line} lacks {err}");
        // The methods without a plan say so; ours has its negotiation.
        let online = m == "vector-field" || m.starts_with("dmpc");
        assert_eq!(f["negotiation"].is_null(), online, "{m}");
        assert_eq!(f["uplink"].is_null(), online, "{m}");
        assert_eq!(row["compute"]["step_ms_mean"].is_null(), !online, "{m}");
    }
    // Ours flies this gate without touching anything and arrives (the
    // figures come from the metric code, not from the method).
    let ours = &rows[0]["scores"];
    assert_eq!(
        (ours["collisions"].as_u64(), ours["penetrations"].as_u64()),
        (Some(0), Some(0))
    );
    assert!(ours["arrival_s"].as_f64().is_some() && ours["leader_arrival_s"].as_f64().is_some());
    assert!(c["paper"]["vector_field"][0].as_f64() == Some(96.756));
    // The DMPC row keeps its obstacles hard: no sample in the inflation.
    let dmpc = rows.iter().find(|r| r["method"] == "dmpc").unwrap();
    assert_eq!(dmpc["scores"]["penetrations"].as_u64(), Some(0), "{dmpc}");
    // The winners, recomputed here from the rows.
    let safe_best = rows
        .iter()
        .filter(|r| r["scores"]["penetrations"] == 0 && r["scores"]["collisions"] == 0)
        .min_by(|a, b| {
            let e = |r: &Value| r["scores"]["formation_error_m2"].as_f64().unwrap();
            e(a).total_cmp(&e(b))
        })
        .map(|r| r["method"].clone());
    assert_eq!(
        c["winners"]["safe_formation_error_m2"]
            .as_array()
            .and_then(|w| w.first()),
        safe_best.as_ref(),
        "{}",
        c["winners"]
    );
}

#[test]
fn compare_html_renders_in_headless_chromium() {
    let (out, _) = compared();
    let html = std::fs::read_to_string(out.join("compare.html")).unwrap();
    assert!(!html.contains("src=\"http") && !html.contains("href=\"http"));
    for id in ["id=\"compare\"", "id=\"map\"", "id=\"error\"", "96.756"] {
        assert!(html.contains(id), "compare.html lacks {id}");
    }
    for m in METHODS {
        assert!(
            html.contains(&format!("class=\"flown\" data-method=\"{m}\"")),
            "no path of {m}"
        );
        assert!(
            html.contains(&format!("class=\"error\" data-method=\"{m}\"")),
            "no error curve of {m}"
        );
    }
    let Some(chromium) = ["chromium", "chromium-browser"].into_iter().find(|c| {
        Command::new(c)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    }) else {
        tests::skip(
            "compare_html_renders_in_headless_chromium",
            "chromium not installed (apt-get install -y chromium)",
        );
        return;
    };
    let profile = out_dir("chromium-profile");
    std::fs::create_dir_all(&profile).unwrap();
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
    let png = out.join("compare.png");
    let url = format!("file://{}", out.join("compare.html").display());
    let shot = Command::new(chromium)
        .args(&common)
        .arg("--window-size=1500,1100")
        .arg(format!("--screenshot={}", png.display()))
        .arg(&url)
        .output()
        .unwrap();
    assert!(
        shot.status.success(),
        "{}",
        String::from_utf8_lossy(&shot.stderr)
    );
    let bytes = std::fs::read(&png).unwrap();
    assert!(
        bytes.starts_with(b"\x89PNG") && bytes.len() > 20_000,
        "screenshot is {} bytes",
        bytes.len()
    );
    // The page's script ran, and the page fits a 1400 px window.
    let probe = out.join("compare-probe.html");
    std::fs::write(
        &probe,
        html.replace("</body>", &format!("{FIT_PROBE}</body>")),
    )
    .unwrap();
    let dom = Command::new(chromium)
        .args(&common)
        .args(["--window-size=1400,900", "--dump-dom"])
        .arg(format!("file://{}", probe.display()))
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains("data-compare-ready=\"yes\""),
        "the page's script did not run"
    );
    assert!(dom.contains("data-fit=\"yes\""), "wider than 1400 px");
}

/// Appended to a copy of the page: whether it is wider than the window.
const FIT_PROBE: &str = r#"<script>
const root = document.documentElement;
document.body.setAttribute('data-fit', root.scrollWidth <= root.clientWidth ? 'yes' : 'no');
</script>"#;

#[test]
fn bad_input_exits_2_and_writes_nothing() {
    let dir = out_dir("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(small()).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, text.replace("v_max = 4.0", "v_max = -4.0")).unwrap();
    let out = dir.join("out");
    let good = small();
    let good = good.to_str().unwrap();
    for (args, needle) in [
        (vec!["compare", bad.to_str().unwrap()], "limits.v_max"),
        (vec!["compare", "/nonexistent/scenario.toml"], "cannot read"),
        (vec!["compare", good, "--loss", "1.5"], "network.loss"),
        (vec!["compare", good, "--setpoint-hz", "1"], "--setpoint-hz"),
        (vec!["compare", good, "--cut-off", "7"], "network.cut_off"),
    ] {
        let run = sitl()
            .args(&args)
            .arg("--out")
            .arg(&out)
            .arg("--quiet")
            .output()
            .unwrap();
        assert_eq!(run.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .collect();
    assert!(left.is_empty(), "staging left behind: {left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A scenario the planner refuses (a wall across the whole gate): `sitl
/// compare` exits 3 as `sitl run` does, before anything flies, and writes
/// nothing, not even a staging directory.
#[test]
fn a_scenario_the_planner_refuses_exits_3_and_writes_nothing() {
    let dir = out_dir("refused");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(small()).unwrap();
    let gate = "center = [-7.5, 10.0]\nhalf_size = [5.0, 2.0]";
    assert!(text.contains(gate));
    let wall = dir.join("wall.toml");
    let walled = text.replace(gate, "center = [0.0, 10.0]\nhalf_size = [60.0, 2.0]");
    std::fs::write(&wall, walled).unwrap();
    let out = dir.join("out");
    let run = sitl()
        .arg("compare")
        .arg(&wall)
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(3), "{err}");
    assert!(err.contains("planning failed"), "{err}");
    assert!(!out.exists(), "wrote {}", out.display());
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name() != "wall.toml")
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
