//! `sweep.html`: the world as a table, the rates (the contract first), the
//! distribution table and one histogram per
//! distribution, drawn in the page by its own script from the embedded
//! `sweep.json` (self-contained: no network).

use super::stats::{Distribution, SweepReport};

fn pct(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

fn cell(x: Option<f64>) -> String {
    x.map_or("–".into(), |v| format!("{v:.3}"))
}

/// The page.
pub fn render(r: &SweepReport) -> String {
    let d = &r.distributions;
    let rows: Vec<(&str, &str, &Distribution, Option<f64>)> = vec![
        (
            "tracking",
            "tracking error max (m)",
            &d.tracking_error_max_m,
            None,
        ),
        (
            "separation",
            "min separation (m)",
            &d.min_separation_m,
            Some(r.min_separation_m),
        ),
        (
            "clearance",
            "min clearance to inflated walls (m)",
            &d.min_clearance_m,
            Some(0.0),
        ),
        (
            "raw",
            "min clearance, body to raw walls (m)",
            &d.min_raw_clearance_m,
            Some(0.0),
        ),
        (
            "arrival",
            "arrival (s after launch)",
            &d.arrival_time_s,
            None,
        ),
    ];
    let mut table = String::new();
    let mut charts = String::new();
    for (id, name, dist, line) in &rows {
        table.push_str(&format!(
            "<tr><td>{name}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            dist.n,
            cell(dist.min),
            cell(dist.p5),
            cell(dist.p50),
            cell(dist.p95),
            cell(dist.max)
        ));
        charts.push_str(&format!(
            "<figure><figcaption>{name}</figcaption><svg class=\"hist\" id=\"hist-{id}\" data-key=\"{key}\" data-line=\"{line}\" viewBox=\"0 0 420 180\" width=\"420\" height=\"180\"></svg></figure>\n",
            key = match *id {
                "tracking" => "tracking_error_max_m",
                "separation" => "min_separation_m",
                "clearance" => "min_clearance_m",
                "raw" => "min_raw_clearance_m",
                _ => "arrival_time_s",
            },
            line = line.map_or(String::new(), |v| v.to_string()),
        ));
    }
    let json = serde_json::to_string(r)
        .unwrap_or_else(|_| "{}".into())
        .replace("</", "<\\/");
    format!(
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>sweep: {scenario}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 1.5em; max-width: 1350px; }}
table {{ border-collapse: collapse; margin: 1em 0; }}
td, th {{ border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }}
td:first-child {{ text-align: left; }}
.rates td {{ font-size: 1.1em; }}
figure {{ display: inline-block; margin: 0.5em 1em 0.5em 0; }}
figcaption {{ font-size: 0.9em; color: #333; }}
svg.hist {{ background: #fafafa; border: 1px solid #ddd; }}
</style></head>
<body data-sweep-ready="no">
<h1>Sweep: {scenario}, {runs} runs</h1>
<p>Run i uses seed {seed} + i. Planned once ({plan:.1} s), flown in {fly:.1} s on {jobs} threads.</p>
<table class="world" id="world">
<tr><th>world</th><th>value</th><th>unit</th></tr>
{world}</table>
<table class="rates" id="rates">
<tr><th>rate</th><th>value</th></tr>
<tr><td><b>kept the contract</b>: every pair ≥ c_d = {cd} m apart, no body touching a raw wall</td><td id="contract-rate"><b>{contract}</b></td></tr>
<tr><td>no collision: no pair below 2 r_u = {contact:.2} m, no body on a raw wall</td><td id="no-collision-rate">{nocollision}</td></tr>
<tr><td>kept c_d</td><td>{cdrate}</td></tr>
<tr><td>bodies off the raw walls</td><td>{rawrate}</td></tr>
<tr><td>centres out of the inflated walls</td><td>{wallrate}</td></tr>
<tr><td>in-flight monitor trips (runs)</td><td>{trips} ({tripruns})</td></tr>
<tr><td>holds entered by nodes</td><td>{nodeholds}</td></tr>
<tr><td>autopilot fail-safe holds (runs)</td><td>{holds} ({holdruns})</td></tr>
<tr><td>onboard nodes ending in a hold</td><td>{nodes}</td></tr>
</table>
<table id="distributions">
<tr><th>figure</th><th>runs</th><th>min</th><th>p5</th><th>p50</th><th>p95</th><th>max</th></tr>
{table}</table>
<div id="charts">
{charts}</div>
<script id="sweep-data" type="application/json">{json}</script>
<script>
const data = JSON.parse(document.getElementById('sweep-data').textContent);
const NS = 'http://www.w3.org/2000/svg';
let bars = 0;
function el(name, attrs, parent) {{
  const e = document.createElementNS(NS, name);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  parent.appendChild(e);
  return e;
}}
for (const svg of document.querySelectorAll('svg.hist')) {{
  const values = data.distributions[svg.dataset.key].values;
  if (!values.length) continue;
  const line = svg.dataset.line === '' ? null : Number(svg.dataset.line);
  let lo = Math.min(...values), hi = Math.max(...values);
  if (line !== null) {{ lo = Math.min(lo, line); hi = Math.max(hi, line); }}
  if (hi - lo < 1e-9) {{ lo -= 0.5; hi += 0.5; }}
  const bins = 20, counts = new Array(bins).fill(0);
  for (const v of values) counts[Math.min(bins - 1, Math.floor((v - lo) / (hi - lo) * bins))]++;
  const top = Math.max(...counts), x0 = 40, w = 360, h = 130, y0 = 150;
  const x = (v) => x0 + (v - lo) / (hi - lo) * w;
  counts.forEach((c, i) => {{
    if (!c) return;
    const bh = c / top * h;
    el('rect', {{ x: x0 + i * w / bins + 1, y: y0 - bh, width: w / bins - 2, height: bh, fill: '#4a7bd0', class: 'bar' }}, svg);
    bars++;
  }});
  el('line', {{ x1: x0, y1: y0, x2: x0 + w, y2: y0, stroke: '#333' }}, svg);
  for (const [v, anchor] of [[lo, 'start'], [hi, 'end']]) {{
    const t = el('text', {{ x: x(v), y: y0 + 18, 'font-size': 11, 'text-anchor': anchor }}, svg);
    t.textContent = v.toFixed(3);
  }}
  const t = el('text', {{ x: x0, y: 14, 'font-size': 11 }}, svg);
  t.textContent = 'runs per bin (tallest ' + top + ')';
  if (line !== null) {{
    el('line', {{ x1: x(line), y1: 20, x2: x(line), y2: y0, stroke: '#c33', 'stroke-dasharray': '4 3', class: 'limit' }}, svg);
  }}
}}
document.body.setAttribute('data-bars', String(bars));
document.body.setAttribute('data-sweep-ready', 'yes');
</script>
</body></html>
"#,
        scenario = r.scenario,
        runs = r.runs,
        world = world_rows(&r.world),
        seed = r.seed,
        plan = r.plan_wall_s,
        fly = r.fly_wall_s,
        jobs = r.jobs,
        contact = r.contact_distance_m,
        contract = pct(r.contract_rate),
        nocollision = pct(r.no_collision_rate),
        cd = r.min_separation_m,
        cdrate = pct(r.min_separation_rate),
        rawrate = pct(r.raw_clearance_rate),
        wallrate = pct(r.inflated_clearance_rate),
        holds = r.failsafes.autopilot_holds,
        trips = r.failsafes.monitor_trips,
        tripruns = r.failsafes.runs_with_monitor_trip,
        nodeholds = r.failsafes.holds,
        holdruns = r.failsafes.runs_with_autopilot_hold,
        nodes = r.failsafes.nodes_holding,
    )
}

/// The unit a world key ends with (`wind_m_s`), and the name before it.
const UNITS: [(&str, &str); 8] = [
    ("_m_per_sqrt_s", "m/√s"),
    ("_n_per_m_s", "N/(m/s)"),
    ("_m_s", "m/s"),
    ("_deg", "°"),
    ("_kg", "kg"),
    ("_ms", "ms"),
    ("_m", "m"),
    ("_s", "s"),
];

/// One table row per world setting: its name in words, its value, its unit.
fn world_rows(world: &std::collections::BTreeMap<String, serde_json::Value>) -> String {
    let mut rows = String::new();
    for (key, value) in world {
        let (name, unit) = UNITS
            .iter()
            .find_map(|(suffix, unit)| Some((key.strip_suffix(suffix)?, *unit)))
            .unwrap_or((key.as_str(), ""));
        let value = match value {
            serde_json::Value::String(s) if s == "[]" => "none".to_string(),
            serde_json::Value::String(s) => s.clone(),
            // Four decimals at most, no trailing zeros: 0.45, not 0.44999999999999996.
            serde_json::Value::Number(n) => n.as_f64().map_or(n.to_string(), |x| {
                let s = format!("{x:.4}");
                s.trim_end_matches('0').trim_end_matches('.').to_string()
            }),
            other => other.to_string(),
        };
        rows.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{unit}</td></tr>\n",
            html_escape(&name.replace('_', " ")),
            html_escape(&value)
        ));
    }
    rows
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
