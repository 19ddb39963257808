//! A picture of the formation search in the (h, l) plane, as SVG text.
//!
//! Drawn as seen from above with the direction of travel up: the leader at
//! the top, l growing downwards (behind it), +h to the left. The shaded box
//! is [−d_safe, d_safe] × [0, l_max]; hollow dots are the slots S_k, filled
//! dots G_k,min with a dashed circle of half the separation threshold (two
//! circles that do not overlap are far enough apart), lines the segments E_k.

use std::fmt::Write;

const PLOT: f64 = 420.0;
const MARGIN_LEFT: f64 = 60.0;
const MARGIN_TOP: f64 = 64.0;
const MARGIN: f64 = 30.0;

/// The SVG document (a complete `<svg>` element) of slots `slots` (S_k),
/// narrowest-point slots `narrowest` (G_k,min), the box `d_safe` × `l_max`
/// and the separation `threshold` (all m).
pub fn hl_plane_svg(
    slots: &[[f64; 2]],
    narrowest: &[[f64; 2]],
    d_safe: f64,
    l_max: f64,
    threshold: f64,
) -> String {
    let r = threshold / 2.0;
    let pts = slots.iter().chain(narrowest);
    let (mut h_lo, mut h_hi, mut l_lo, mut l_hi) = (-d_safe, d_safe, 0.0f64, l_max);
    for p in pts {
        h_lo = h_lo.min(p[0]);
        h_hi = h_hi.max(p[0]);
        l_lo = l_lo.min(p[1]);
        l_hi = l_hi.max(p[1]);
    }
    let pad = r + 0.5;
    let (h_lo, h_hi, l_lo, l_hi) = (
        (h_lo - pad).floor(),
        (h_hi + pad).ceil(),
        (l_lo - pad).floor(),
        (l_hi + pad).ceil(),
    );
    let scale = PLOT / (h_hi - h_lo).max(l_hi - l_lo);
    let (w, h) = ((h_hi - h_lo) * scale, (l_hi - l_lo) * scale);
    // Screen coordinates: x grows as h falls (left of travel is left).
    let sx = |hh: f64| MARGIN_LEFT + (h_hi - hh) * scale;
    let sy = |ll: f64| MARGIN_TOP + (ll - l_lo) * scale;
    let width = MARGIN_LEFT + w + MARGIN;
    let height = MARGIN_TOP + h + MARGIN + 20.0;

    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.1} {height:.1}" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="18" font-size="13">Formation at the narrowest point, (h, l) plane</text>"#,
        MARGIN_LEFT
    );
    // Frame and ticks every metre (every 2 m for large plots).
    let _ = writeln!(
        s,
        r##"<rect x="{:.1}" y="{:.1}" width="{w:.1}" height="{h:.1}" fill="none" stroke="#444"/>"##,
        MARGIN_LEFT, MARGIN_TOP
    );
    let tick = if (h_hi - h_lo).max(l_hi - l_lo) > 16.0 {
        2.0
    } else {
        1.0
    };
    let mut v = (h_lo / tick).ceil() * tick;
    while v <= h_hi + 1e-9 {
        let x = sx(v);
        let _ = writeln!(
            s,
            r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#ddd"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">{v}</text>"##,
            MARGIN_TOP,
            MARGIN_TOP + h,
            MARGIN_TOP + h + 14.0
        );
        v += tick;
    }
    let mut v = (l_lo / tick).ceil() * tick;
    while v <= l_hi + 1e-9 {
        let y = sy(v);
        let _ = writeln!(
            s,
            r##"<line x1="{:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">{v}</text>"##,
            MARGIN_LEFT,
            MARGIN_LEFT + w,
            MARGIN_LEFT - 6.0,
            y + 4.0
        );
        v += tick;
    }
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">h (m), positive to the left</text>"#,
        MARGIN_LEFT + w / 2.0,
        MARGIN_TOP + h + 30.0
    );
    let _ = writeln!(
        s,
        r#"<text x="14" y="{:.1}" transform="rotate(-90 14 {:.1})" text-anchor="middle">l (m), behind the leader</text>"#,
        MARGIN_TOP + h / 2.0,
        MARGIN_TOP + h / 2.0
    );
    // The box at the narrowest point.
    let _ = writeln!(
        s,
        r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="#cfe8cf" fill-opacity="0.6" stroke="#3a7d3a" stroke-dasharray="4 3"><title>|h| ≤ d_safe = {d_safe:.3} m, 0 ≤ l ≤ l_max = {l_max:.3} m</title></rect>"##,
        sx(d_safe),
        sy(0.0),
        2.0 * d_safe * scale,
        (l_max * scale).max(1.0)
    );
    // The leader.
    let (lx, ly) = (sx(0.0), sy(0.0));
    let _ = writeln!(
        s,
        r#"<path d="M {lx:.1} {:.1} L {:.1} {:.1} L {:.1} {:.1} Z" fill="black"><title>leader</title></path>"#,
        ly - 9.0,
        lx - 6.0,
        ly + 4.0,
        lx + 6.0,
        ly + 4.0
    );
    for (k, (a, g)) in slots.iter().zip(narrowest).enumerate() {
        let _ = writeln!(
            s,
            r##"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#1f5fbf" stroke-width="1.5"/>"##,
            sx(a[0]),
            sy(a[1]),
            sx(g[0]),
            sy(g[1])
        );
        let _ = writeln!(
            s,
            r##"<circle cx="{:.1}" cy="{:.1}" r="{:.1}" fill="none" stroke="#c04040" stroke-dasharray="3 3"/>"##,
            sx(g[0]),
            sy(g[1]),
            r * scale
        );
        let _ = writeln!(
            s,
            r##"<circle cx="{:.1}" cy="{:.1}" r="4" fill="white" stroke="#1f5fbf" stroke-width="1.5"><title>S_{k} = ({:.3}, {:.3})</title></circle>"##,
            sx(a[0]),
            sy(a[1]),
            a[0],
            a[1]
        );
        let _ = writeln!(
            s,
            r##"<circle cx="{:.1}" cy="{:.1}" r="4" fill="#c04040"><title>G_{k},min = ({:.3}, {:.3})</title></circle>"##,
            sx(g[0]),
            sy(g[1]),
            g[0],
            g[1]
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}">{k}</text>"#,
            sx(a[0]) + 6.0,
            sy(a[1]) - 6.0
        );
    }
    let _ = writeln!(
        s,
        r##"<text x="{:.1}" y="34" fill="#555">travel is up, +h is left · hollow: slot S_k · filled: G_k,min</text>"##,
        MARGIN_LEFT
    );
    let _ = writeln!(
        s,
        r##"<text x="{:.1}" y="48" fill="#555">lines: segments E_k · dashed circles: radius {r:.2} m (half the separation)</text>"##,
        MARGIN_LEFT
    );
    s.push_str("</svg>\n");
    s
}
