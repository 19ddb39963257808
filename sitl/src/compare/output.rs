//! What `sitl compare` prints and writes: the stdout table, and the
//! output directory staged and renamed into place.

use std::path::{Path, PathBuf};

use super::file::{CompareFile, Comparison, METHODS};
use super::html;

fn fmt(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "—".into(),
    }
}

/// The table on stdout.
pub fn summary(c: &CompareFile) -> String {
    let mut s = format!(
        "{:<13} {:>9} {:>8} {:>7} {:>9} {:>9} {:>4} {:>9} {:>4} {:>7} {:>7} {:>9} {:>9}\n",
        "method",
        "form.err",
        "arrival",
        "leader",
        "clear.inf",
        "clear.raw",
        "pen",
        "min.pair",
        "col",
        "v.max",
        "a.max",
        "offline",
        "step ms"
    );
    s.push_str(&format!(
        "{:<13} {:>9} {:>8} {:>7} {:>9} {:>9} {:>4} {:>9} {:>4} {:>7} {:>7} {:>9} {:>9}\n",
        "", "m²", "s", "s", "m", "m", "", "m", "", "m/s", "m/s²", "s", "mean/max"
    ));
    for r in &c.methods {
        let Some(sc) = &r.scores else {
            s.push_str(&format!("{:<13} did not fly: {}\n", r.method, r.outcome));
            continue;
        };
        let step = match (r.compute.step_ms_mean, r.compute.step_ms_max) {
            (Some(a), Some(b)) => format!("{a:.2}/{b:.2}"),
            _ => "—".into(),
        };
        s.push_str(&format!(
            "{:<13} {:>9.3} {:>8} {:>7} {:>9.3} {:>9.3} {:>4} {:>9.3} {:>4} {:>7.3} {:>7.3} {:>9.3} {:>9}\n",
            r.method,
            sc.formation_error_m2,
            fmt(sc.arrival_s, 2),
            fmt(sc.leader_arrival_s, 2),
            sc.min_clearance_inflated_m,
            sc.min_clearance_raw_m,
            sc.penetrations,
            sc.min_inter_drone_m,
            sc.collisions,
            sc.max_speed,
            sc.max_accel,
            r.compute.offline_s,
            step,
        ));
    }
    let p = &c.paper;
    s.push_str(&format!(
        "paper (its corridor): vector field {:.3} m² ~{:.0} s · distributed MPC {:.3} m² {:.1} s · its method {:.3} m² {:.1} s\n",
        p.vector_field.0, p.vector_field.1, p.dmpc.0, p.dmpc.1, p.ours.0, p.ours.1
    ));
    let w = &c.winners;
    let names = |v: &[String]| {
        if v.is_empty() {
            "—".to_string()
        } else {
            v.join(", ")
        }
    };
    s.push_str(&format!(
        "lowest formation error: {} · among rows with 0 penetrations and 0 collisions: {} (earliest of those: {})\n",
        names(&w.formation_error_m2),
        names(&w.safe_formation_error_m2),
        names(&w.safe_arrival_s)
    ));
    s
}

/// Writes compare.json, compare.html, `<method>/flight.json` and
/// `<method>/flight.mcap` into `out`: staged in a sibling temporary
/// directory and renamed into place, so a failure leaves nothing
/// half-written.
pub fn write(out: &Path, c: &Comparison) -> Result<Vec<PathBuf>, String> {
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    files.push((
        "compare.json".into(),
        serde_json::to_vec_pretty(&c.file).map_err(|e| e.to_string())?,
    ));
    for (m, f) in METHODS.iter().zip(&c.flights) {
        if let Some(f) = f {
            files.push((
                format!("{m}/flight.json"),
                serde_json::to_vec(f).map_err(|e| e.to_string())?,
            ));
            files.push((format!("{m}/flight.mcap"), crate::mcap_file::render(f)?));
        }
    }
    files.push((
        "compare.html".into(),
        html::render(&c.file, &c.flights).into_bytes(),
    ));
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "out".into());
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let io = |e: std::io::Error, p: &Path| format!("{}: {e}", p.display());
    std::fs::create_dir_all(&parent).map_err(|e| io(e, &parent))?;
    let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
    let stage = || -> Result<(), String> {
        for (rel, content) in &files {
            let p = tmp.join(rel);
            if let Some(d) = p.parent() {
                std::fs::create_dir_all(d).map_err(|e| io(e, d))?;
            }
            std::fs::write(&p, content).map_err(|e| io(e, &p))?;
        }
        Ok(())
    };
    if let Err(e) = stage() {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    let result = if out.exists() {
        // Replace what a previous comparison wrote, entry by entry.
        (|| -> Result<(), String> {
            for entry in std::fs::read_dir(&tmp).map_err(|e| io(e, &tmp))? {
                let entry = entry.map_err(|e| io(e, &tmp))?;
                let dest = out.join(entry.file_name());
                if dest.is_dir() {
                    std::fs::remove_dir_all(&dest).map_err(|e| io(e, &dest))?;
                }
                std::fs::rename(entry.path(), &dest).map_err(|e| io(e, &dest))?;
            }
            Ok(())
        })()
    } else {
        std::fs::rename(&tmp, out).map_err(|e| io(e, out))
    };
    let _ = std::fs::remove_dir_all(&tmp);
    result?;
    Ok(files.iter().map(|(rel, _)| out.join(rel)).collect())
}
