//! Cross-crate integration tests live in `tests/tests/`. This library is
//! what they share: the workspace binaries they run, and how a test that
//! cannot run says so.
//!
//! A skip is never silent: [`skip`] writes `SKIPPED <test>: <reason>`
//! straight to the process's stderr (past the test harness's capture, so
//! `cargo test` shows it for a passing test too) and appends the same line
//! to [`skips_file`], which `.ci/run` empties before the tests and reports
//! after them. Under CI (`CI` set) a skip fails the test instead, since
//! `.ci/run` installs every tool.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// Where the skips are counted: `TEST_SKIPS_FILE` if set, else
/// `test-skips.txt` in the build profile's directory (`target/release/`
/// for `cargo test --release`).
pub fn skips_file() -> PathBuf {
    if let Some(p) = std::env::var_os("TEST_SKIPS_FILE") {
        return p.into();
    }
    profile_dir()
        .unwrap_or_else(std::env::temp_dir)
        .join("test-skips.txt")
}

/// Records that `test` did not run, and why (what is missing and how to
/// install it). Fails the test under CI. The caller returns after it.
pub fn skip(test: &str, reason: &str) {
    if std::env::var_os("CI").is_some() {
        panic!("required under CI: {test}: {reason}");
    }
    let line = format!("SKIPPED {test}: {reason}");
    let file = skips_file();
    let counted = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&file)
        .and_then(|mut f| writeln!(f, "{line}"));
    let note = match counted {
        Ok(()) => format!("(counted in {})", file.display()),
        Err(e) => format!("(could not count it in {}: {e})", file.display()),
    };
    // Straight to the file descriptor: `eprintln!` would be captured.
    let _ = writeln!(std::io::stderr(), "\n*** {line} {note}\n");
}

/// The directory of this test build's profile (`target/release`): the
/// parent of the `deps/` that holds the test executable.
fn profile_dir() -> Option<PathBuf> {
    let me = std::env::current_exe().ok()?;
    let deps = me.parent()?;
    let dir = if deps.file_name()? == "deps" {
        deps.parent()?
    } else {
        deps
    };
    Some(dir.to_path_buf())
}

/// The workspace binaries the end-to-end tests run, each with the package
/// and features it needs.
const BINARIES: [(&str, &str, &str); 2] = [("ground", "ground", ""), ("onboard", "onboard", "std")];

/// The workspace binary `name` (`ground` or `onboard`) of this test's
/// profile, up to date: the first call runs `cargo build` for both (a
/// no-op when they are fresh), since `cargo test -p tests` builds only this
/// crate's own. `GROUND_BIN` / `ONBOARD_BIN` name a binary to use instead.
///
/// # Panics
/// When the binary cannot be built or found; the message says how to get
/// it.
pub fn workspace_bin(name: &str) -> PathBuf {
    let var = format!("{}_BIN", name.to_uppercase());
    if let Some(p) = std::env::var_os(&var) {
        return p.into();
    }
    assert!(
        BINARIES.iter().any(|b| b.0 == name),
        "workspace_bin: {name} is not one of {BINARIES:?}"
    );
    static BUILT: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let dir = BUILT.get_or_init(build_binaries);
    let exe = dir
        .as_ref()
        .map(|d| d.join(format!("{name}{}", std::env::consts::EXE_SUFFIX)));
    match exe {
        Ok(p) if p.is_file() => p,
        Ok(p) => panic!(
            "{}: not there after the build; {}",
            p.display(),
            how_to_build(&var)
        ),
        Err(e) => panic!("{e}; {}", how_to_build(&var)),
    }
}

fn how_to_build(var: &str) -> String {
    format!(
        "build the binaries with `cargo build --release -p ground -p onboard --features onboard/std` \
         (the profile of this test), or set {var} to one"
    )
}

/// The cargo profile flag of the directory this test was built into.
fn profile_args(dir: &Path) -> Vec<String> {
    match dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") => vec![],
        Some("release") => vec!["--release".into()],
        Some(other) => vec!["--profile".into(), other.into()],
        None => vec![],
    }
}

/// `cargo build` of [`BINARIES`] into this test's target directory and
/// profile; the directory the binaries are in.
fn build_binaries() -> Result<PathBuf, String> {
    let dir = profile_dir().ok_or("cannot find this test's build directory")?;
    // `target/<profile>` (or `target/<triple>/<profile>`): the target
    // directory is the one above a profile directory without a triple.
    let target = dir
        .parent()
        .ok_or("cannot find the target directory")?
        .to_path_buf();
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("../Cargo.toml");
    let mut cmd = Command::new(&cargo);
    cmd.arg("build")
        .args(profile_args(&dir))
        .arg("--manifest-path")
        .arg(&manifest)
        .arg("--target-dir")
        .arg(&target);
    for (_, package, features) in BINARIES {
        cmd.args(["-p", package]);
        if !features.is_empty() {
            cmd.arg("--features").arg(format!("{package}/{features}"));
        }
    }
    cmd.arg("--bins");
    let _ = writeln!(
        std::io::stderr(),
        "building the workspace binaries for the end-to-end tests: {cmd:?}"
    );
    // Cargo's progress goes straight to the terminal: a wait for its lock
    // shows as such.
    let status = cmd
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::inherit())
        .status()
        .map_err(|e| format!("cannot run {}: {e}", cargo.to_string_lossy()))?;
    if !status.success() {
        return Err(format!("{cmd:?} failed ({status})"));
    }
    Ok(dir)
}
