//! `plan.svg`: a top-down picture of the plan, axes in metres.

use std::fmt::Write as _;

use crate::geometry::Rect;

/// A polyline with a colour and a label, drawn over the corridor.
#[derive(Debug, Clone)]
pub struct Track {
    /// Legend text.
    pub label: String,
    /// CSS colour.
    pub color: String,
    /// Horizontal points, m.
    pub points: Vec<[f64; 2]>,
}

/// What to draw.
#[derive(Debug, Clone)]
pub struct TopView<'a> {
    /// Title line.
    pub title: String,
    /// Raw obstacles.
    pub raw: &'a [Rect],
    /// Inflated obstacles.
    pub inflated: &'a [Rect],
    /// Leader waypoints (horizontal).
    pub leader: Vec<[f64; 2]>,
    /// Corridor radius per waypoint.
    pub corridor_radius: &'a [f64],
    /// Further tracks (drone slots), drawn as dotted lines with markers.
    pub tracks: Vec<Track>,
    /// 0-based index of the arrival waypoint: later waypoints are drawn faint.
    pub arrival: Option<usize>,
}

struct Frame {
    x0: f64,
    y0: f64,
    scale: f64,
    margin: f64,
    height: f64,
}

impl Frame {
    fn px(&self, p: [f64; 2]) -> (f64, f64) {
        (
            self.margin + (p[0] - self.x0) * self.scale,
            self.height - self.margin - (p[1] - self.y0) * self.scale,
        )
    }
}

fn nice_step(span: f64) -> f64 {
    let raw = span / 8.0;
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag)
}

/// Renders the picture as SVG text.
pub fn render(view: &TopView) -> String {
    let mut xs: Vec<f64> = view.leader.iter().map(|p| p[0]).collect();
    let mut ys: Vec<f64> = view.leader.iter().map(|p| p[1]).collect();
    for r in view.inflated {
        xs.extend([r.x_min, r.x_max]);
        ys.extend([r.y_min, r.y_max]);
    }
    for t in &view.tracks {
        xs.extend(t.points.iter().map(|p| p[0]));
        ys.extend(t.points.iter().map(|p| p[1]));
    }
    let (x_lo, x_hi) = bounds(&xs);
    let (y_lo, y_hi) = bounds(&ys);
    let pad = 0.05 * (x_hi - x_lo).max(y_hi - y_lo).max(1.0);
    let (x0, x1, y0, y1) = (x_lo - pad, x_hi + pad, y_lo - pad, y_hi + pad);
    let margin = 60.0;
    let target = 900.0;
    let scale = target / (x1 - x0).max(y1 - y0);
    let legend_w = 230.0;
    let width = (x1 - x0) * scale + 2.0 * margin + legend_w;
    let height = (y1 - y0) * scale + 2.0 * margin;
    let f = Frame {
        x0,
        y0,
        scale,
        margin,
        height,
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.1} {height:.1}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{margin}" y="24" font-size="15">{}</text>"#,
        escape(&view.title)
    );
    // Axes with ticks.
    let step = nice_step((x1 - x0).min(y1 - y0).max(1.0) * 1.5);
    let (bx0, by0) = f.px([x0, y0]);
    let (bx1, by1) = f.px([x1, y1]);
    let _ = writeln!(
        s,
        r##"<rect x="{bx0:.1}" y="{by1:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#444"/>"##,
        bx1 - bx0,
        by0 - by1
    );
    let mut t = (x0 / step).ceil() * step;
    while t <= x1 {
        let (px, _) = f.px([t, y0]);
        let _ = writeln!(
            s,
            r##"<line x1="{px:.1}" y1="{by0:.1}" x2="{px:.1}" y2="{:.1}" stroke="#444"/><text x="{px:.1}" y="{:.1}" text-anchor="middle">{}</text><line x1="{px:.1}" y1="{by0:.1}" x2="{px:.1}" y2="{by1:.1}" stroke="#eee"/>"##,
            by0 + 5.0,
            by0 + 18.0,
            tick(t)
        );
        t += step;
    }
    let mut t = (y0 / step).ceil() * step;
    while t <= y1 {
        let (_, py) = f.px([x0, t]);
        let _ = writeln!(
            s,
            r##"<line x1="{bx0:.1}" y1="{py:.1}" x2="{:.1}" y2="{py:.1}" stroke="#444"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text><line x1="{bx0:.1}" y1="{py:.1}" x2="{bx1:.1}" y2="{py:.1}" stroke="#eee"/>"##,
            bx0 - 5.0,
            bx0 - 8.0,
            py + 4.0,
            tick(t)
        );
        t += step;
    }
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">x east (m)</text>"#,
        (bx0 + bx1) / 2.0,
        by0 + 40.0
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" transform="rotate(-90 {:.1} {:.1})">y north (m)</text>"#,
        bx0 - 42.0,
        (by0 + by1) / 2.0,
        bx0 - 42.0,
        (by0 + by1) / 2.0
    );
    let _ = writeln!(
        s,
        r#"<clipPath id="plot"><rect x="{bx0:.1}" y="{by1:.1}" width="{:.1}" height="{:.1}"/></clipPath><g clip-path="url(#plot)">"#,
        bx1 - bx0,
        by0 - by1
    );
    // Corridor circles under everything else.
    for (p, r) in view.leader.iter().zip(view.corridor_radius) {
        let (cx, cy) = f.px(*p);
        let _ = writeln!(
            s,
            r##"<circle cx="{cx:.1}" cy="{cy:.1}" r="{:.1}" fill="#4caf50" fill-opacity="0.04" stroke="#4caf50" stroke-opacity="0.5" stroke-width="0.7"/>"##,
            r * scale
        );
    }
    for r in view.inflated {
        let _ = writeln!(
            s,
            "{}",
            rect(
                &f,
                r,
                r##"fill="none" stroke="#c62828" stroke-dasharray="5 3""##
            )
        );
    }
    for r in view.raw {
        let _ = writeln!(s, "{}", rect(&f, r, r##"fill="#9e9e9e" stroke="#424242""##));
    }
    for t in &view.tracks {
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="1.2" stroke-dasharray="2 2"/>"#,
            points(&f, &t.points),
            t.color
        );
        for p in &t.points {
            let (cx, cy) = f.px(*p);
            let _ = writeln!(
                s,
                r#"<circle cx="{cx:.1}" cy="{cy:.1}" r="1.8" fill="{}"/>"#,
                t.color
            );
        }
    }
    let split = view
        .arrival
        .map_or(view.leader.len(), |a| (a + 1).min(view.leader.len()));
    let _ = writeln!(
        s,
        r##"<polyline points="{}" fill="none" stroke="#1565c0" stroke-width="2"/>"##,
        points(&f, &view.leader[..split])
    );
    if split < view.leader.len() {
        let _ = writeln!(
            s,
            r##"<polyline points="{}" fill="none" stroke="#1565c0" stroke-opacity="0.35" stroke-width="1.5"/>"##,
            points(&f, &view.leader[split - 1..])
        );
    }
    for (i, p) in view.leader.iter().enumerate() {
        let (cx, cy) = f.px(*p);
        let opacity = if i < split { 1.0 } else { 0.35 };
        let _ = writeln!(
            s,
            r##"<circle cx="{cx:.1}" cy="{cy:.1}" r="2.5" fill="#1565c0" fill-opacity="{opacity}"/>"##
        );
    }
    if let Some(goal) = view.arrival.and_then(|a| view.leader.get(a)) {
        let (cx, cy) = f.px(*goal);
        let _ = writeln!(
            s,
            r##"<circle cx="{cx:.1}" cy="{cy:.1}" r="6" fill="none" stroke="#e65100" stroke-width="2"/>"##
        );
    }
    s.push_str("</g>\n");
    // Legend.
    let mut ly = margin + 10.0;
    let mut legend = |s: &mut String, color: &str, text: &str| {
        let _ = writeln!(
            s,
            r#"<rect x="{:.1}" y="{:.1}" width="14" height="4" fill="{color}"/><text x="{:.1}" y="{:.1}">{}</text>"#,
            width - legend_w - 10.0,
            ly - 4.0,
            width - legend_w + 10.0,
            ly,
            escape(text)
        );
        ly += 16.0;
    };
    legend(&mut s, "#1565c0", "leader path and waypoints");
    legend(&mut s, "#e65100", "arrival at the goal");
    legend(&mut s, "#4caf50", "safe corridor circles d_i");
    legend(&mut s, "#9e9e9e", "obstacles");
    legend(&mut s, "#c62828", "inflated obstacles");
    for t in &view.tracks {
        legend(&mut s, &t.color, &t.label);
    }
    s.push_str("</svg>\n");
    s
}

fn tick(t: f64) -> String {
    let t = if t.abs() < 1e-9 { 0.0 } else { t };
    format!("{}", (t * 1000.0).round() / 1000.0)
}

fn bounds(v: &[f64]) -> (f64, f64) {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if lo.is_finite() && hi.is_finite() {
        (lo, hi.max(lo + 1.0))
    } else {
        (0.0, 1.0)
    }
}

fn rect(f: &Frame, r: &Rect, style: &str) -> String {
    let (x, y) = f.px([r.x_min, r.y_max]);
    format!(
        r#"<rect x="{x:.1}" y="{y:.1}" width="{:.1}" height="{:.1}" {style}/>"#,
        (r.x_max - r.x_min) * f.scale,
        (r.y_max - r.y_min) * f.scale
    )
}

fn points(f: &Frame, pts: &[[f64; 2]]) -> String {
    pts.iter()
        .map(|p| {
            let (x, y) = f.px(*p);
            format!("{x:.1},{y:.1}")
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Escapes text for SVG/XML content.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}
