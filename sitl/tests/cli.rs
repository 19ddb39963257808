//! The `sitl` binary's command line (this file also makes `cargo test`
//! build the binary). `--processes` runs the `onboard` binary, built with
//! `cargo build --release -p onboard --features std`.

use std::process::Command;

fn sitl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sitl"))
}

#[test]
fn help_lists_the_commands() {
    let out = sitl().arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("run") && text.contains("bench"), "{text}");
}

#[test]
fn bad_options_exit_2_with_the_option_named() {
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/paper-corridor.toml"
    );
    for (args, needle) in [
        (vec!["run", scenario, "--loss", "1.5"], "network.loss"),
        (vec!["run", scenario, "--topology", "star"], "topology"),
        (
            vec!["run", scenario, "--mavlink", "tcp:1.2.3.4:5"],
            "--mavlink",
        ),
        (vec!["run", "/nonexistent.toml"], "/nonexistent.toml"),
    ] {
        let out = sitl().args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn network_section_of_a_scenario_is_read_and_checked() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/paper-corridor.toml"
    ))
    .unwrap();
    let dir = std::env::temp_dir().join(format!("sitl-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad-network.toml");
    std::fs::write(
        &bad,
        format!("{text}\n[network]\nloss = 0.2\ntopology = \"ring\"\nlatency = 3\n"),
    )
    .unwrap();
    let out = sitl()
        .args(["run", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("network.latency"));
    // Not a table: refused by the one scenario loader, naming the table.
    let not_table = dir.join("network-not-a-table.toml");
    std::fs::write(
        &not_table,
        format!(
            "network = 5
{text}"
        ),
    )
    .unwrap();
    let out = sitl()
        .args(["run", not_table.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("expected a [network] table"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Bad input exits 2 naming what is wrong, and writes nothing: not the
/// plan, the flight or the report, not even the output directory.
#[test]
fn bad_input_writes_nothing() {
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/paper-corridor.toml"
    );
    let text = std::fs::read_to_string(scenario).unwrap();
    assert!(text.contains("v_max = 4.0"));
    let dir = std::env::temp_dir().join(format!("sitl-cli-nothing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad-limit.toml");
    std::fs::write(&bad, text.replace("v_max = 4.0", "v_max = -4.0")).unwrap();
    let out = dir.join("out");
    let out_arg = out.to_str().unwrap();
    for (args, needle) in [
        (vec!["run", bad.to_str().unwrap()], "limits.v_max"),
        (vec!["run", scenario, "--loss", "1.5"], "network.loss"),
        (vec!["run", scenario, "--setpoint-hz", "1"], "--setpoint-hz"),
    ] {
        let run = sitl()
            .args(&args)
            .args(["--out", out_arg, "--quiet"])
            .output()
            .unwrap();
        assert_eq!(run.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
