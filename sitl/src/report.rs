//! `report.html`: one self-contained page (inline SVG, a little JS, no
//! external resources): the top-down corridor with the leader path and
//! every drone's planned and flown path, the formation at several moments
//! and an animation of the swarm, speed and acceleration against time with
//! the limits, and the metric table beside the seed's numbers. The plots
//! keep their drawn size on a wide page and scale down (viewBox, CSS
//! `max-width: 100%`) to fit a narrower one, with no horizontal scroll bar.

use std::fmt::Write;

use onboard::vec3;

use crate::flight::FlightFile;
use crate::metrics::interpolate;

const COLORS: [&str; 8] = [
    "#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2",
];

fn color(k: usize) -> &'static str {
    COLORS[k % COLORS.len()]
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Maps world (x east, y north) to the map's pixels: north to the right,
/// east down (the top-down view turned a quarter clockwise, so that the
/// long corridor fits the page's width).
struct MapView {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    scale: f64,
}

const MAP_LEFT: f64 = 50.0;
const MAP_TOP: f64 = 10.0;

impl MapView {
    fn px(&self, x: f64, y: f64) -> (f64, f64) {
        (
            MAP_LEFT + (y - self.y0) * self.scale,
            MAP_TOP + (x - self.x0) * self.scale,
        )
    }
    fn width(&self) -> f64 {
        MAP_LEFT + (self.y1 - self.y0) * self.scale + 20.0
    }
    fn height(&self) -> f64 {
        MAP_TOP + (self.x1 - self.x0) * self.scale + 40.0
    }
    fn rect(&self, r: &[f64; 4]) -> (f64, f64, f64, f64) {
        let (ax, ay) = self.px(r[0], r[1]);
        let (bx, by) = self.px(r[2], r[3]);
        (ax.min(bx), ay.min(by), (bx - ax).abs(), (by - ay).abs())
    }
    fn path(&self, pts: impl Iterator<Item = [f64; 3]>) -> String {
        polyline(pts.map(|p| self.px(p[0], p[1])))
    }
}

/// Pixels a drawn vertex may be from the last one kept before it is left
/// out: the drawing is thinned to what the page can show (a 64-drone,
/// 100 s flight has 320 000 flown samples), the first and last kept.
const THIN_PX: f64 = 0.5;

/// An SVG path through pixel points, thinned by [`THIN_PX`].
fn polyline(pts: impl Iterator<Item = (f64, f64)>) -> String {
    let mut d = String::new();
    let mut last: Option<(f64, f64)> = None;
    let mut pending = None;
    for (x, y) in pts {
        match last {
            Some((lx, ly)) if (x - lx).abs() < THIN_PX && (y - ly).abs() < THIN_PX => {
                pending = Some((x, y));
            }
            _ => {
                let _ = write!(
                    d,
                    "{}{x:.1},{y:.1}",
                    if last.is_none() { "M" } else { " L" }
                );
                last = Some((x, y));
                pending = None;
            }
        }
    }
    if let Some((x, y)) = pending {
        let _ = write!(d, " L{x:.1},{y:.1}");
    }
    d
}

fn map_svg(f: &FlightFile) -> String {
    let v = map_svg_transform(f);
    let scale = v.scale;
    let (width, height) = (v.width(), v.height());
    let mut s = String::new();
    let _ = write!(
        s,
        r##"<svg id="map" xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif" font-size="11">
<rect x="0" y="0" width="{width:.0}" height="{height:.0}" fill="#fcfcf8"/>
<defs><clipPath id="mapclip"><rect x="{MAP_LEFT}" y="{MAP_TOP}" width="{w2:.0}" height="{h2:.0}"/></clipPath></defs>
<g clip-path="url(#mapclip)">"##,
        w2 = width - MAP_LEFT - 20.0,
        h2 = height - MAP_TOP - 40.0
    );
    for o in &f.obstacles {
        let (x, y, w, h) = v.rect(&o.inflated);
        let _ = write!(
            s,
            r##"<rect x="{x:.1}" y="{y:.1}" width="{w:.1}" height="{h:.1}" fill="#f3d9b1" stroke="#c98b2e" stroke-dasharray="4 3"/>"##
        );
        let (x, y, w, h) = v.rect(&o.raw);
        let _ = write!(
            s,
            r##"<rect x="{x:.1}" y="{y:.1}" width="{w:.1}" height="{h:.1}" fill="#8a8a8a" stroke="#555"/>"##
        );
    }
    let _ = write!(
        s,
        r##"<path d="{}" fill="none" stroke="#000" stroke-width="1.5" stroke-dasharray="6 4"/>"##,
        v.path(f.leader.p.iter().copied())
    );
    for (i, p) in f.leader.p.iter().enumerate() {
        let (x, y) = v.px(p[0], p[1]);
        let r = if i + 1 == f.leader.arrival_step {
            4.0
        } else {
            1.6
        };
        let _ = write!(
            s,
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="{r}" fill="#000"/>"##
        );
    }
    for d in &f.drones {
        let c = color(d.id);
        let _ = write!(
            s,
            r##"<path class="planned" d="{}" fill="none" stroke="{c}" stroke-width="1" stroke-dasharray="3 3" opacity="0.9"/>"##,
            v.path(d.p.iter().copied())
        );
        let _ = write!(
            s,
            r##"<path class="flown" d="{}" fill="none" stroke="{c}" stroke-width="2" opacity="0.75"/>"##,
            v.path(d.flown.p.iter().copied())
        );
    }
    // The formation at several moments: polygons through the drones in slot order.
    let arrival = f.metrics.as_ref().map_or(0.0, |m| m.arrival_time_s);
    let end = f
        .drones
        .iter()
        .filter_map(|d| d.flown.t.last())
        .fold(0.0f64, |m, &t| m.max(t));
    let moments: Vec<f64> = [0.0, 0.25, 0.5, 0.75, 1.0]
        .iter()
        .map(|u| u * arrival)
        .chain([end])
        .collect();
    for (i, &t) in moments.iter().enumerate() {
        let pts: Vec<[f64; 3]> = f
            .drones
            .iter()
            .map(|d| interpolate(&d.flown.t, &d.flown.p, t))
            .collect();
        if pts.iter().any(|p| p[0].is_nan()) {
            continue;
        }
        let mut d = v.path(pts.iter().copied());
        d.push_str(" Z");
        let _ = write!(
            s,
            r##"<path d="{d}" fill="#3060c0" fill-opacity="0.08" stroke="#3060c0" stroke-width="1"/>"##
        );
        for (k, p) in pts.iter().enumerate() {
            let (x, y) = v.px(p[0], p[1]);
            let _ = write!(
                s,
                r##"<circle cx="{x:.1}" cy="{y:.1}" r="{:.1}" fill="{}" stroke="#000" stroke-width="0.5"/>"##,
                (f.formation.radius * scale).max(2.5),
                color(k)
            );
        }
        let (lx, ly) = v.px(
            pts.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max),
            pts.iter().map(|p| p[1]).sum::<f64>() / pts.len() as f64,
        );
        let _ = write!(
            s,
            r##"<text x="{lx:.1}" y="{:.1}" fill="#3060c0" text-anchor="middle">t = {t:.1} s{}</text>"##,
            ly + 16.0,
            if i == 4 { " (arrival)" } else { "" }
        );
    }
    // Animated swarm (moved by the script).
    for d in &f.drones {
        let _ = write!(
            s,
            r##"<circle class="anim" id="anim{}" r="{:.1}" cx="-10" cy="-10" fill="{}" stroke="#000" stroke-width="1.5"/>"##,
            d.id,
            (f.formation.radius * scale).max(3.5),
            color(d.id)
        );
    }
    s.push_str("</g>");
    // Axes: y north along the bottom, x east down the left side.
    let (bottom, right) = (height - 40.0, width - 20.0);
    let _ = write!(
        s,
        r##"<line x1="{MAP_LEFT}" y1="{bottom:.1}" x2="{right:.1}" y2="{bottom:.1}" stroke="#333"/><line x1="{MAP_LEFT}" y1="{MAP_TOP}" x2="{MAP_LEFT}" y2="{bottom:.1}" stroke="#333"/>"##
    );
    let step = 5.0;
    // + 0.0 turns the -0.0 that ceil gives for (-1, 0) into 0.0: no "-0" tick.
    let mut y = (v.y0 / step).ceil() * step + 0.0;
    while y <= v.y1 {
        let (px, _) = v.px(v.x0, y);
        let _ = write!(
            s,
            r##"<line x1="{px:.1}" y1="{bottom:.1}" x2="{px:.1}" y2="{:.1}" stroke="#333"/><text x="{px:.1}" y="{:.1}" text-anchor="middle">{y:.0}</text>"##,
            bottom + 4.0,
            bottom + 15.0
        );
        y += step;
    }
    let mut x = (v.x0 / step).ceil() * step + 0.0;
    while x <= v.x1 {
        let (_, py) = v.px(x, v.y0);
        let _ = write!(
            s,
            r##"<line x1="{:.1}" y1="{py:.1}" x2="{MAP_LEFT}" y2="{py:.1}" stroke="#333"/><text x="{:.1}" y="{:.1}" text-anchor="end">{x:.0}</text>"##,
            MAP_LEFT - 4.0,
            MAP_LEFT - 6.0,
            py + 4.0
        );
        x += step;
    }
    let _ = write!(
        s,
        r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">y north (m) →</text><text x="12" y="{:.1}" transform="rotate(-90 12 {:.1})" text-anchor="middle">← x east (m), east is down</text></svg>"##,
        (MAP_LEFT + right) / 2.0,
        height - 6.0,
        (MAP_TOP + bottom) / 2.0,
        (MAP_TOP + bottom) / 2.0
    );
    s
}

/// A line chart of one quantity per drone against time, with a limit line.
fn chart(
    f: &FlightFile,
    id: &str,
    title: &str,
    unit: &str,
    limit: f64,
    series: impl Fn(usize) -> Vec<(f64, f64)>,
) -> String {
    let (w, h) = (440.0, 220.0);
    let all: Vec<Vec<(f64, f64)>> = (0..f.drones.len()).map(&series).collect();
    let t_max = all.iter().flatten().map(|p| p.0).fold(1.0f64, f64::max);
    let y_max = all
        .iter()
        .flatten()
        .map(|p| p.1)
        .fold(limit * 1.15, f64::max);
    let px = |t: f64, y: f64| {
        (
            50.0 + t / t_max * (w - 70.0),
            h - 30.0 - y / y_max * (h - 50.0),
        )
    };
    let mut s = format!(
        r##"<svg id="{id}" xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11"><rect width="{w}" height="{h}" fill="#fff"/><text x="50" y="14" font-weight="bold">{}</text>"##,
        esc(title)
    );
    for (k, pts) in all.iter().enumerate() {
        let d = polyline(pts.iter().map(|&(t, y)| px(t, y)));
        let _ = write!(
            s,
            r##"<path d="{d}" fill="none" stroke="{}" stroke-width="1.3"/>"##,
            color(k)
        );
    }
    let (_, ly) = px(0.0, limit);
    let _ = write!(
        s,
        r##"<line x1="50" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}" stroke="#000" stroke-dasharray="6 3"/><text x="{:.1}" y="{:.1}" text-anchor="end">limit {limit} {unit}</text>"##,
        w - 20.0,
        w - 22.0,
        ly - 4.0
    );
    let _ = write!(
        s,
        r##"<line x1="50" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#333"/><line x1="50" y1="20" x2="50" y2="{:.1}" stroke="#333"/>"##,
        h - 30.0,
        w - 20.0,
        h - 30.0,
        h - 30.0
    );
    let mut t = 0.0;
    while t <= t_max + 1e-9 {
        let (x, y) = px(t, 0.0);
        let _ = write!(
            s,
            r##"<text x="{x:.1}" y="{:.1}" text-anchor="middle">{t:.0}</text>"##,
            y + 14.0
        );
        t += 4.0;
    }
    y_ticks(&mut s, y_max, |y| px(0.0, y).1);
    let _ = write!(
        s,
        r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">time since launch (s)</text><text x="8" y="{:.1}" transform="rotate(-90 8 {:.1})" text-anchor="middle">{}</text></svg>"##,
        w / 2.0,
        h - 3.0,
        h / 2.0,
        h / 2.0,
        esc(unit)
    );
    s
}

/// The agreed interval profile: one bar per Δt_i, in units of t_s, with
/// t_s dashed, and the rounds the negotiation took in the title.
fn interval_chart(f: &FlightFile) -> String {
    let Some(neg) = f.negotiation.as_ref() else {
        return String::new();
    };
    let (w, h) = (440.0, 220.0);
    let n = neg.stretch.len().max(1);
    let y_max = neg.stretch.iter().fold(1.2f64, |m, &s| m.max(s * 1.05));
    let px = |i: f64, y: f64| {
        (
            50.0 + i / n as f64 * (w - 70.0),
            h - 30.0 - y / y_max * (h - 50.0),
        )
    };
    let mut s = format!(
        r##"<svg id="intervals" xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11"><rect width="{w}" height="{h}" fill="#fff"/><text x="50" y="14" font-weight="bold">agreed Δt_i / t_s ({} rounds, {} of {} stretched)</text>"##,
        neg.rounds,
        neg.stretched,
        neg.stretch.len()
    );
    for (i, &r) in neg.stretch.iter().enumerate() {
        let (x0, y) = px(i as f64, r);
        let (x1, y0) = px(i as f64 + 0.85, 0.0);
        let _ = write!(
            s,
            r##"<rect x="{x0:.1}" y="{y:.1}" width="{:.1}" height="{:.1}" fill="{}"><title>Δt_{i} = {:.4} s</title></rect>"##,
            x1 - x0,
            y0 - y,
            if r > 1.0 + 1e-6 { "#d9822b" } else { "#8aa4c8" },
            r * f.dt
        );
    }
    let (_, ly) = px(0.0, 1.0);
    let _ = write!(
        s,
        r##"<line x1="50" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}" stroke="#000" stroke-dasharray="6 3"/><text x="{:.1}" y="{:.1}" text-anchor="end">t_s = {} s</text>"##,
        w - 20.0,
        w - 22.0,
        ly - 4.0,
        f.dt
    );
    y_ticks(&mut s, y_max, |y| px(0.0, y).1);
    let _ = write!(
        s,
        r##"<line x1="50" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#333"/><text x="{:.1}" y="{:.1}" text-anchor="middle">interval i (0 … {})</text></svg>"##,
        h - 30.0,
        w - 20.0,
        h - 30.0,
        w / 2.0,
        h - 10.0,
        n - 1
    );
    s
}

/// Renders the page.
pub fn render(f: &FlightFile) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        r##"<!doctype html><html lang="en"><head><meta charset="utf-8"><title>SITL report: {name}</title>
<style>
body {{ font-family: sans-serif; margin: 16px; color: #222; background: #f4f4f0; }}
h1 {{ font-size: 20px; margin: 0 0 4px 0; }}
.sub {{ color: #555; margin-bottom: 10px; }}
.row {{ display: flex; gap: 16px; align-items: flex-start; flex-wrap: wrap; }}
.card {{ background: #fff; border: 1px solid #ddd; padding: 8px; }}
table {{ border-collapse: collapse; font-size: 13px; }}
td, th {{ border-bottom: 1px solid #e3e3e3; padding: 3px 8px; text-align: right; }}
td:first-child, th:first-child {{ text-align: left; }}
.ok {{ color: #1a7f37; font-weight: bold; }} .bad {{ color: #c00; font-weight: bold; }}
.legend span {{ display: inline-block; margin-right: 10px; }}
svg {{ display: block; max-width: 100%; height: auto; }}
</style></head><body>
<h1>SITL report: {name}</h1>
<div class="sub">mode {mode} · network: seed {seed}, loss {loss}, delay {delay} ms ± {jit} ms, duplicate {dup}, reorder {reo}, topology {topo} · outcome: <span class="{oc}">{outcome}</span></div>
"##,
        name = esc(&f.scenario),
        mode = f.mode,
        seed = f.network.seed,
        loss = f.network.loss,
        delay = f.network.delay_ms,
        jit = f.network.jitter_ms,
        dup = f.network.duplicate,
        reo = f.network.reorder,
        topo = esc(&f.network.topology),
        oc = if f.outcome == "flown" { "ok" } else { "bad" },
        outcome = esc(&f.message),
    );
    h.push_str(r#"<div class="card">"#);
    h.push_str(&map_svg(f));
    h.push_str(r#"<div class="legend">"#);
    for d in &f.drones {
        let _ = write!(
            h,
            r#"<span style="color:{}">■ drone {}</span>"#,
            color(d.id),
            d.id
        );
    }
    h.push_str(r#"<br>dashed: planned (agreed) · solid: flown · black dashed: leader · grey: obstacles, orange: inflated by inflation + r_u · blue: formation at several moments</div>"#);
    h.push_str(r#"<div><button id="play">▶ play</button> <input id="slider" type="range" min="0" max="1000" value="0" style="width:320px"> <span id="clock">t = 0.0 s</span></div></div><div class="row" style="margin-top:12px">"#);
    if let (Some(m), Some(neg)) = (&f.metrics, &f.negotiation) {
        let pass = |ok: bool| {
            if ok {
                r#"<span class="ok">✓</span>"#
            } else {
                r#"<span class="bad">✗</span>"#
            }
        };
        let _ = write!(
            h,
            r#"<div class="card"><table id="metrics"><tr><th>metric</th><th>ours</th><th>seed</th><th></th></tr>
<tr><td>cumulative formation error (m²)</td><td>{:.3}</td><td>70.943 (its method)<br>96.756 (vector field)<br>79.402 (distributed MPC)</td><td></td></tr>
<tr><td>formation error of the agreed plan (m²)</td><td>{:.3}</td><td></td><td></td></tr>
<tr><td>arrival time (s)</td><td>{:.2}</td><td>12.0</td><td></td></tr>
<tr><td>min clearance to inflated obstacles (m)</td><td>{:.3}</td><td></td><td>{}</td></tr>
<tr><td>min gap body–raw obstacle (m)</td><td>{:.3}</td><td></td><td>{}</td></tr>
<tr><td>min inter-drone distance (m)</td><td>{:.3}</td><td>≥ 2 r_u = {:.2}</td><td>{}</td></tr>
<tr><td>collisions</td><td>{}</td><td>0</td><td>{}</td></tr>
<tr><td>max speed agreed / flown (m/s)</td><td>{:.3} / {:.3}</td><td>v_max {}</td><td>{}</td></tr>
<tr><td>max accel agreed / flown (m/s²)</td><td>{:.3} / {:.3}</td><td>a_max {}</td><td>{}</td></tr>
<tr><td>tracking error max / rms (m)</td><td>{:.3} / {:.3}</td><td></td><td></td></tr>
<tr><td>QP per drone (ms)</td><td>{}</td><td>≈ 10</td><td></td></tr>
<tr><td>negotiation rounds / messages / bytes</td><td>{} / {} / {}</td><td>20 rounds</td><td>{}</td></tr>
<tr><td>MILP / GA (s)</td><td>{:.3} / {:.4}</td><td>5.163 / 1.5</td><td></td></tr>
</table></div>"#,
            m.formation_error_m2,
            m.formation_error_agreed_m2,
            m.arrival_time_s,
            m.min_obstacle_clearance_m,
            pass(m.min_obstacle_clearance_m >= 0.0),
            m.min_raw_obstacle_clearance_m,
            pass(m.min_raw_obstacle_clearance_m >= 0.0),
            m.min_inter_drone_m,
            m.contact_distance_m,
            pass(m.min_inter_drone_m >= m.contact_distance_m),
            m.collisions,
            pass(m.collisions == 0),
            m.agreed_max_speed,
            m.max_speed,
            m.v_max,
            pass(m.agreed_max_speed <= m.v_max * (1.0 + 1e-6)),
            m.agreed_max_accel,
            m.max_accel,
            m.a_max,
            pass(m.agreed_max_accel <= m.a_max * (1.0 + 1e-6)),
            m.tracking_error_max_m,
            m.tracking_error_rms_m,
            f.timing
                .qp_ms
                .iter()
                .map(|x| format!("{x:.2}"))
                .collect::<Vec<_>>()
                .join(" · "),
            neg.rounds,
            neg.messages,
            neg.bytes,
            pass(neg.converged),
            f.timing.milp_s,
            f.timing.ga_s,
        );
    }
    let speed = chart(
        f,
        "speed",
        "speed (flown: solid) against time",
        "m/s",
        f.formation.v_max,
        |k| {
            let d = &f.drones[k];
            d.flown
                .t
                .iter()
                .zip(&d.flown.v)
                .map(|(&t, v)| (t, vec3::norm(*v)))
                .collect()
        },
    );
    let accel = chart(
        f,
        "accel",
        "acceleration of the agreed trajectory (per waypoint)",
        "m/s²",
        f.formation.a_max,
        |k| {
            let d = &f.drones[k];
            let (_, a) = crate::trajectory::discrete_limits(&d.p, &d.intervals);
            a.iter()
                .enumerate()
                .map(|(i, &a)| (d.t[i + 1], a))
                .collect()
        },
    );
    let accel_flown = chart(
        f,
        "accel-flown",
        "acceleration flown (autopilot command after saturation)",
        "m/s²",
        f.formation.a_max,
        |k| {
            let d = &f.drones[k];
            d.flown
                .t
                .iter()
                .zip(&d.flown.a)
                .map(|(&t, a)| (t, vec3::norm(*a)))
                .collect()
        },
    );
    h.push_str(
        r#"<div class="card"><table><tr><th>phase</th><th>sim t (s)</th><th>wall (s)</th></tr>"#,
    );
    for p in &f.phases {
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{:.3}</td><td>{:.3}</td></tr>",
            esc(&p.name),
            p.sim_s,
            p.wall_s
        );
    }
    h.push_str("</table></div></div>");
    let _ = write!(
        h,
        r#"<div class="row" style="margin-top:12px"><div class="card">{speed}</div><div class="card">{accel}</div><div class="card">{accel_flown}</div><div class="card">{}</div></div>"#,
        interval_chart(f)
    );
    // Animation data: flown positions at 10 Hz, in map pixels.
    let mut data = String::from("[");
    let anim_dt = 0.1;
    let end = f
        .drones
        .iter()
        .filter_map(|d| d.flown.t.last())
        .fold(0.0f64, |m, &t| m.max(t));
    let steps = (end / anim_dt).ceil() as usize;
    // Recompute the map transform the same way map_svg does.
    let probe = map_svg_transform(f);
    for d in &f.drones {
        data.push('[');
        for i in 0..=steps {
            let p = interpolate(&d.flown.t, &d.flown.p, i as f64 * anim_dt);
            let (x, y) = probe.px(p[0], p[1]);
            let _ = write!(data, "{x:.1},{y:.1},");
        }
        data.push_str("],");
    }
    data.push(']');
    let _ = write!(
        h,
        r#"<script>
const TRACKS = {data};
const DT = {anim_dt}, STEPS = {steps};
let frame = 0, playing = false, last = null;
function show(i) {{
  frame = Math.max(0, Math.min(STEPS, i));
  TRACKS.forEach((tr, k) => {{
    const c = document.getElementById('anim' + k);
    if (c && tr.length >= 2 * frame + 2) {{ c.setAttribute('cx', tr[2 * frame]); c.setAttribute('cy', tr[2 * frame + 1]); }}
  }});
  document.getElementById('clock').textContent = 't = ' + (frame * DT).toFixed(1) + ' s';
  document.getElementById('slider').value = Math.round(1000 * frame / Math.max(1, STEPS));
}}
function tick(ts) {{
  if (!playing) return;
  if (last === null) last = ts;
  const adv = Math.floor((ts - last) / (1000 * DT));
  if (adv > 0) {{ last += adv * 1000 * DT; show(frame + adv); }}
  if (frame >= STEPS) {{ playing = false; document.getElementById('play').textContent = '▶ play'; return; }}
  requestAnimationFrame(tick);
}}
document.getElementById('play').onclick = () => {{
  playing = !playing; last = null;
  if (playing && frame >= STEPS) show(0);
  document.getElementById('play').textContent = playing ? '❚❚ pause' : '▶ play';
  if (playing) requestAnimationFrame(tick);
}};
document.getElementById('slider').oninput = (e) => {{ playing = false; show(Math.round(e.target.value / 1000 * STEPS)); }};
show(Math.round(STEPS * 0.5));
document.body.setAttribute('data-report-ready', 'yes');
</script></body></html>
"#
    );
    h
}

fn map_svg_transform(f: &FlightFile) -> MapView {
    let pts = f
        .leader
        .p
        .iter()
        .chain(f.drones.iter().flat_map(|d| d.flown.p.iter()));
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in pts {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    for o in &f.obstacles {
        x0 = x0.min(o.inflated[0]);
        x1 = x1.max(o.inflated[2]);
    }
    let (x0, x1, y0, y1) = (x0 - 1.0, x1 + 1.0, y0 - 2.0, y1 + 2.0);
    let scale = (1380.0 / (y1 - y0)).min(520.0 / (x1 - x0));
    MapView {
        x0,
        x1,
        y0,
        y1,
        scale,
    }
}

/// Five labels on a plot's y axis, 0 to `y_max`; `y_px` maps a value to its
/// pixel row.
fn y_ticks(s: &mut String, y_max: f64, y_px: impl Fn(f64) -> f64) {
    for i in 0..=4 {
        let yv = y_max * i as f64 / 4.0;
        let _ = write!(
            s,
            r##"<text x="46" y="{:.1}" text-anchor="end">{yv:.2}</text>"##,
            y_px(yv) + 4.0
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polylines_keep_the_ends_and_drop_only_sub_pixel_steps() {
        // 1000 samples along a 10 px line, then a corner and 5 px down.
        let pts: Vec<(f64, f64)> = (0..=1000)
            .map(|i| (i as f64 * 0.01, 0.0))
            .chain((1..=500).map(|i| (10.0, i as f64 * 0.01)))
            .collect();
        let d = polyline(pts.iter().copied());
        let vertices: Vec<(f64, f64)> = d
            .split(['M', 'L'])
            .filter(|s| !s.trim().is_empty())
            .map(|s| {
                let (x, y) = s.trim().split_once(',').unwrap();
                (x.parse().unwrap(), y.parse().unwrap())
            })
            .collect();
        assert_eq!(vertices.first(), Some(&(0.0, 0.0)));
        assert_eq!(vertices.last(), Some(&(10.0, 5.0)));
        assert!(vertices.len() < 40, "{} vertices", vertices.len());
        // Every sample lies within THIN_PX of some kept vertex.
        for p in &pts {
            let near = vertices.iter().any(|v| {
                (v.0 - p.0).abs() <= THIN_PX + 0.05 && (v.1 - p.1).abs() <= THIN_PX + 0.05
            });
            assert!(near, "{p:?} far from every vertex");
        }
        // Steps of a pixel or more are all kept.
        let coarse: Vec<(f64, f64)> = (0..20).map(|i| (i as f64, 0.0)).collect();
        assert_eq!(polyline(coarse.into_iter()).matches('L').count(), 19);
    }
}
