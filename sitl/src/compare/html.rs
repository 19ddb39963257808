//! `compare.html`: one self-contained page (inline SVG, a line of JS, no
//! external resources) with the comparison table beside the paper's row,
//! the methods' flown paths over the obstacles, and each method's
//! cumulative formation error against time (the same
//! [`crate::metrics::formation_error`] the table sums).

use std::fmt::Write;

use super::file::{CompareFile, METHODS};
use crate::flight::FlightFile;
use crate::metrics::{formation_error, interpolate};

const COLORS: [&str; 5] = ["#d62728", "#ff7f0e", "#1f77b4", "#2ca02c", "#9467bd"];

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn num(v: Option<f64>, d: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.d$}"),
        _ => "—".into(),
    }
}

fn table(c: &CompareFile) -> String {
    let mut h = String::from(
        r#"<table id="compare"><tr><th>method</th><th>formation error (m²)</th><th>arrival, formation / leader (s)</th><th>min clearance inflated / raw (m)</th><th>penetrations</th><th>min inter-drone (m)</th><th>collisions</th><th>max speed (m/s)</th><th>max accel (m/s²)</th><th>offline (s)</th><th>per step per drone, mean / max (ms)</th></tr>"#,
    );
    for (i, r) in c.methods.iter().enumerate() {
        let sw = format!(
            r#"<span style="color:{}">■</span> "#,
            COLORS[i % COLORS.len()]
        );
        let Some(s) = &r.scores else {
            let _ = write!(
                h,
                r#"<tr><td>{sw}{}</td><td colspan="10">did not fly: {}</td></tr>"#,
                esc(&r.method),
                esc(&r.message)
            );
            continue;
        };
        let step = match (r.compute.step_ms_mean, r.compute.step_ms_max) {
            (Some(a), Some(b)) => format!("{a:.3} / {b:.3}"),
            _ => match r.compute.onboard_once_ms {
                Some(q) => format!("— (QP once: {q:.2})"),
                None => "—".into(),
            },
        };
        let _ = write!(
            h,
            r#"<tr><td>{sw}{}</td><td>{:.3}</td><td>{} / {}</td><td>{:.3} / {:.3}</td><td>{}</td><td>{:.3}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{step}</td></tr>"#,
            esc(&r.method),
            s.formation_error_m2,
            num(s.arrival_s, 2),
            num(s.leader_arrival_s, 2),
            s.min_clearance_inflated_m,
            s.min_clearance_raw_m,
            s.penetrations,
            s.min_inter_drone_m,
            s.collisions,
            s.max_speed,
            s.max_accel,
            r.compute.offline_s,
        );
    }
    let p = &c.paper;
    let _ = write!(
        h,
        r#"<tr class="paper"><td>paper (its corridor)</td><td>vector field {:.3}<br>distributed MPC {:.3}<br>its method {:.3}</td><td>~{:.0}<br>{:.1}<br>{:.1}</td><td colspan="8">reference figures from the paper's own experiment, not this scenario</td></tr></table>"#,
        p.vector_field.0, p.dmpc.0, p.ours.0, p.vector_field.1, p.dmpc.1, p.ours.1
    );
    h
}

fn map(flights: &[Option<FlightFile>]) -> String {
    let Some(any) = flights.iter().flatten().next() else {
        return String::new();
    };
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for f in flights.iter().flatten() {
        for d in &f.drones {
            for p in &d.flown.p {
                x0 = x0.min(p[0]);
                x1 = x1.max(p[0]);
                y0 = y0.min(p[1]);
                y1 = y1.max(p[1]);
            }
        }
    }
    for o in &any.obstacles {
        x0 = x0.min(o.inflated[0]).max(x0 - 4.0);
        x1 = x1.max(o.inflated[2]).min(x1 + 4.0);
    }
    let (x0, x1, y0, y1) = (x0 - 1.0, x1 + 1.0, y0 - 1.0, y1 + 1.0);
    let scale = (1300.0 / (y1 - y0)).min(480.0 / (x1 - x0));
    let (w, h) = ((y1 - y0) * scale + 20.0, (x1 - x0) * scale + 20.0);
    // North to the right, east down, as report.html draws it.
    let px = |x: f64, y: f64| (10.0 + (y - y0) * scale, 10.0 + (x - x0) * scale);
    let mut s = format!(
        r##"<svg id="map" xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" viewBox="0 0 {w:.0} {h:.0}"><rect width="{w:.0}" height="{h:.0}" fill="#fff"/><defs><clipPath id="frame"><rect width="{w:.0}" height="{h:.0}"/></clipPath></defs><g clip-path="url(#frame)">"##
    );
    for o in &any.obstacles {
        for (r, fill) in [(&o.inflated, "#ffe0b2"), (&o.raw, "#9e9e9e")] {
            let (ax, ay) = px(r[0], r[1]);
            let (bx, by) = px(r[2], r[3]);
            let _ = write!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{fill}"/>"#,
                ax.min(bx),
                ay.min(by),
                (bx - ax).abs(),
                (by - ay).abs()
            );
        }
    }
    for (i, f) in flights.iter().enumerate() {
        let Some(f) = f else { continue };
        for d in &f.drones {
            let mut path = String::new();
            for (j, p) in d.flown.p.iter().enumerate() {
                let (x, y) = px(p[0], p[1]);
                let _ = write!(path, "{}{x:.1},{y:.1}", if j == 0 { "M" } else { " L" });
            }
            let _ = write!(
                s,
                r#"<path class="flown" data-method="{}" d="{path}" fill="none" stroke="{}" stroke-width="1.6" opacity="0.85"/>"#,
                METHODS[i],
                COLORS[i % COLORS.len()]
            );
        }
    }
    s.push_str("</g></svg>");
    s
}

/// Cumulative formation error at every t_s up to the end of the arrival
/// window of each method.
fn error_chart(c: &CompareFile, flights: &[Option<FlightFile>]) -> String {
    let (w, h) = (640.0, 300.0);
    let mut series = Vec::new();
    for (i, f) in flights.iter().enumerate() {
        let (Some(f), Some(s)) = (f, c.methods.get(i).and_then(|r| r.scores.as_ref())) else {
            continue;
        };
        let until = s.arrival_s.unwrap_or(s.flown_s);
        let at = |k: usize, t: f64| interpolate(&f.drones[k].flown.t, &f.drones[k].flown.p, t);
        let n = (until / f.dt + 1e-9).floor() as usize;
        let pts: Vec<(f64, f64)> = (0..=n)
            .map(|j| {
                let t = j as f64 * f.dt;
                (t, formation_error(f.drones.len(), f.dt, t, at).0)
            })
            .collect();
        series.push((i, pts));
    }
    let t_max = series
        .iter()
        .flat_map(|(_, p)| p.last().map(|x| x.0))
        .fold(1.0, f64::max);
    let e_max = series
        .iter()
        .flat_map(|(_, p)| p.last().map(|x| x.1))
        .fold(1.0, f64::max)
        * 1.05;
    let px = |t: f64, e: f64| {
        (
            50.0 + t / t_max * (w - 70.0),
            h - 30.0 - e / e_max * (h - 50.0),
        )
    };
    let mut s = format!(
        r##"<svg id="error" xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11"><rect width="{w}" height="{h}" fill="#fff"/><text x="50" y="14" font-weight="bold">cumulative formation error (m²) against time (s), to each method's arrival</text><line x1="50" y1="{b}" x2="{r}" y2="{b}" stroke="#000"/><line x1="50" y1="20" x2="50" y2="{b}" stroke="#000"/>"##,
        b = h - 30.0,
        r = w - 20.0
    );
    for i in 0..=4 {
        let (t, e) = (t_max * i as f64 / 4.0, e_max * i as f64 / 4.0);
        let (x, _) = px(t, 0.0);
        let (_, y) = px(0.0, e);
        let _ = write!(
            s,
            r#"<text x="{x:.1}" y="{:.1}" text-anchor="middle">{t:.1}</text><text x="46" y="{:.1}" text-anchor="end">{e:.0}</text>"#,
            h - 14.0,
            y + 4.0
        );
    }
    for (i, pts) in &series {
        let mut d = String::new();
        for (j, (t, e)) in pts.iter().enumerate() {
            let (x, y) = px(*t, *e);
            let _ = write!(d, "{}{x:.1},{y:.1}", if j == 0 { "M" } else { " L" });
        }
        let _ = write!(
            s,
            r#"<path class="error" data-method="{}" d="{d}" fill="none" stroke="{}" stroke-width="2"/>"#,
            METHODS[*i],
            COLORS[*i % COLORS.len()]
        );
    }
    s.push_str("</svg>");
    s
}

/// The page.
pub fn render(c: &CompareFile, flights: &[Option<FlightFile>]) -> String {
    let mut h = format!(
        r#"<!DOCTYPE html><html><head><meta charset="utf-8"><title>sitl compare: {name}</title><style>
body {{ font-family: sans-serif; margin: 16px; max-width: 1400px; }}
svg {{ max-width: 100%; height: auto; border: 1px solid #ccc; }}
table {{ border-collapse: collapse; font-size: 13px; }}
td, th {{ border: 1px solid #ccc; padding: 3px 6px; text-align: right; }}
td:first-child, th:first-child {{ text-align: left; }}
tr.paper td {{ color: #555; font-style: italic; }}
</style></head><body><h1>sitl compare: {name}</h1>
<p>Five methods on the same scenario, flown by the same simulated autopilots over the same network (seed {seed}, loss {loss}, delay {delay} ms, {topo}), scored by the same code from each method's flight.json. Setpoints at {hz} Hz.</p>"#,
        name = esc(&c.scenario),
        seed = c.network.seed,
        loss = c.network.loss,
        delay = c.network.delay_ms,
        topo = esc(&c.network.topology),
        hz = c.setpoint_hz,
    );
    h.push_str(&table(c));
    h.push_str("<h2>Flown paths over the obstacles</h2><p>grey: obstacles, orange: inflated by inflation + r_u; north to the right. ");
    for (i, m) in METHODS.iter().enumerate() {
        let _ = write!(
            h,
            r#"<span style="color:{}">■ {m}</span> "#,
            COLORS[i % COLORS.len()]
        );
    }
    h.push_str("</p>");
    h.push_str(&map(flights));
    h.push_str("<h2>Formation error over time</h2>");
    h.push_str(&error_chart(c, flights));
    h.push_str(
        "<script>document.body.setAttribute('data-compare-ready', document.querySelectorAll('path.flown').length > 0 ? 'yes' : 'no');</script></body></html>\n",
    );
    h
}
