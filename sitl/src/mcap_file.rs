//! `flight.mcap`: the flight of `flight.json` as an MCAP log that Foxglove
//! opens as it is (issue 34, item 1, in part).
//!
//! Every message is JSON with a JSON Schema named after one of Foxglove's
//! well-known schemas, so the 3D panel and the plots need no setup:
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/scene` | `foxglove.SceneUpdate` | once, at the launch: the raw obstacles (grey) and inflated by inflation + r_u (orange, translucent) as cubes, the corridor as a circle of radius d_i at each waypoint, the leader's and each drone's planned path as line strips |
//! | `/leader` | `foxglove.PoseInFrame` | the virtual leader, every t_s |
//! | `/drone{k}/pose` | `foxglove.PoseInFrame` | drone k's flown position, every recorded sample |
//! | `/drone{k}/state` | `swarm.DroneSample` | the same instant: velocity, speed, distance to the closest other drone |
//!
//! Times are the swarm clock of the run: the launch is the MAVLink signing
//! epoch (2015-01-01T00:00:00Z) plus the launch's offset in the flight
//! file, and every channel's log times strictly increase (a sample that
//! would not is left out). The frame is `world`: ENU metres, x east, y
//! north, z up, as flight.json. A metadata record `scenario` names the
//! scenario, the outcome and the file this was written from.

use std::collections::BTreeMap;
use std::io::Cursor;

use mcap::records::{MessageHeader, Metadata};
use mcap::write::Writer;
use serde_json::{json, Value};

use crate::flight::FlightFile;

/// Unix nanoseconds of the swarm clock's epoch.
const EPOCH_NS: u64 = protocol::sign::SIGNING_EPOCH_UNIX_SECS * 1_000_000_000;

/// The frame every message is in.
const FRAME: &str = "world";

const POSE_IN_FRAME: &str = r#"{"title":"foxglove.PoseInFrame","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame_id":{"type":"string"},"pose":{"type":"object","properties":{"position":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"orientation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}}}"#;

const SCENE_UPDATE: &str = r#"{"title":"foxglove.SceneUpdate","type":"object","properties":{"deletions":{"type":"array"},"entities":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object"},"frame_id":{"type":"string"},"id":{"type":"string"},"lifetime":{"type":"object"},"frame_locked":{"type":"boolean"},"cubes":{"type":"array"},"cylinders":{"type":"array"},"lines":{"type":"array"}}}}}}"#;

const DRONE_SAMPLE: &str = r#"{"title":"swarm.DroneSample","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"velocity":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"speed":{"type":"number"},"closest_other_m":{"type":"number"}}}"#;

/// Log time of `t` s after the launch, ns on the swarm clock.
fn log_time(launch_s: f64, t: f64) -> u64 {
    let s = (launch_s + t).max(0.0);
    EPOCH_NS + (s * 1e9).round() as u64
}

fn stamp(ns: u64) -> Value {
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

fn xyz(p: [f64; 3]) -> Value {
    json!({ "x": p[0], "y": p[1], "z": p[2] })
}

/// An upright pose at `p` (identity orientation).
fn at(p: [f64; 3]) -> Value {
    json!({ "position": xyz(p), "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 } })
}

fn pose(ns: u64, p: [f64; 3]) -> Value {
    json!({ "timestamp": stamp(ns), "frame_id": FRAME, "pose": at(p) })
}

fn colour(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({ "r": r, "g": g, "b": b, "a": a })
}

/// A box [x_min, y_min, x_max, y_max] from the ground to `height` m.
fn cube(r: [f64; 4], height: f64, c: Value) -> Value {
    json!({
        "pose": at([(r[0] + r[2]) / 2.0, (r[1] + r[3]) / 2.0, height / 2.0]),
        "size": xyz([r[2] - r[0], r[3] - r[1], height]),
        "color": c,
    })
}

fn line_strip(points: &[[f64; 3]], c: Value) -> Value {
    json!({
        "type": 0,
        "pose": at([0.0; 3]),
        "thickness": 0.05,
        "scale_invariant": false,
        "points": points.iter().map(|&p| xyz(p)).collect::<Vec<_>>(),
        "color": c,
        "colors": [],
        "indices": [],
    })
}

fn entity(ns: u64, id: &str, body: Value) -> Value {
    let mut e = json!({
        "timestamp": stamp(ns),
        "frame_id": FRAME,
        "id": id,
        "lifetime": { "sec": 0, "nsec": 0 },
        "frame_locked": false,
        "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [],
        "triangles": [], "texts": [], "models": [],
    });
    if let (Some(e), Some(b)) = (e.as_object_mut(), body.as_object()) {
        for (k, v) in b {
            e.insert(k.clone(), v.clone());
        }
    }
    e
}

/// The scene: obstacles, corridor, planned paths.
fn scene(f: &FlightFile, ns: u64) -> Value {
    let top = f
        .leader
        .p
        .iter()
        .chain(f.drones.iter().flat_map(|d| d.flown.p.iter()))
        .map(|p| p[2])
        .fold(0.0, f64::max)
        + 1.0;
    let raw: Vec<Value> = f
        .obstacles
        .iter()
        .map(|o| cube(o.raw, top, colour(0.5, 0.5, 0.5, 1.0)))
        .collect();
    let inflated: Vec<Value> = f
        .obstacles
        .iter()
        .map(|o| cube(o.inflated, top, colour(1.0, 0.5, 0.0, 0.3)))
        .collect();
    let corridor: Vec<Value> = f
        .leader
        .p
        .iter()
        .zip(&f.leader.corridor_radius)
        .map(|(&p, &r)| {
            json!({
                "pose": at(p),
                "size": xyz([2.0 * r, 2.0 * r, 0.02]),
                "bottom_scale": 1.0, "top_scale": 1.0,
                "color": colour(0.2, 0.6, 1.0, 0.15),
            })
        })
        .collect();
    let mut entities = vec![
        entity(ns, "obstacles/raw", json!({ "cubes": raw })),
        entity(ns, "obstacles/inflated", json!({ "cubes": inflated })),
        entity(ns, "corridor", json!({ "cylinders": corridor })),
        entity(
            ns,
            "leader/plan",
            json!({ "lines": [line_strip(&f.leader.p, colour(0.0, 0.0, 0.0, 1.0))] }),
        ),
    ];
    for d in &f.drones {
        entities.push(entity(
            ns,
            &format!("drone{}/plan", d.id),
            json!({ "lines": [line_strip(&d.p, colour(0.1, 0.4, 0.9, 1.0))] }),
        ));
    }
    json!({ "deletions": [], "entities": entities })
}

/// The closest other drone to drone `k` at its sample `i`, m (the others'
/// samples at the same index: every drone is recorded on one grid).
fn closest_other(f: &FlightFile, k: usize, i: usize) -> f64 {
    let p = f.drones[k].flown.p[i];
    f.drones
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != k)
        .filter_map(|(_, d)| d.flown.p.get(i))
        .map(|q| onboard::vec3::dist(p, *q))
        .fold(f64::INFINITY, f64::min)
}

/// The samples at `t` (s after the launch) that a channel logs: (index,
/// log time), each time later than the one before (a sample that is not
/// is left out).
fn increasing(launch_s: f64, t: &[f64]) -> Vec<(usize, u64)> {
    let mut last = None;
    t.iter()
        .enumerate()
        .filter_map(|(i, &t)| {
            let ns = log_time(launch_s, t);
            let later = last.is_none_or(|l| ns > l);
            later.then(|| {
                last = Some(ns);
                (i, ns)
            })
        })
        .collect()
}

fn err(e: impl std::fmt::Display) -> String {
    format!("flight.mcap: {e}")
}

/// One message on `channel`, its `seq`-th, logged and published at `ns`.
fn put<W: std::io::Write + std::io::Seek>(
    w: &mut Writer<W>,
    channel: u16,
    seq: u32,
    ns: u64,
    v: &Value,
) -> Result<(), String> {
    let data = serde_json::to_vec(v).map_err(err)?;
    let header = MessageHeader {
        channel_id: channel,
        sequence: seq,
        log_time: ns,
        publish_time: ns,
    };
    w.write_to_known_channel(&header, &data).map_err(err)
}

/// Writes `f` as MCAP.
pub fn render(f: &FlightFile) -> Result<Vec<u8>, String> {
    let mut w = Writer::new(Cursor::new(Vec::new())).map_err(err)?;
    let launch = f.launch_s.unwrap_or(0.0);
    let t0 = log_time(launch, 0.0);
    let none = BTreeMap::new();
    let mut schema = |name: &str, data: &str| {
        w.add_schema(name, "jsonschema", data.as_bytes())
            .map_err(err)
    };
    let pose_schema = schema("foxglove.PoseInFrame", POSE_IN_FRAME)?;
    let scene_schema = schema("foxglove.SceneUpdate", SCENE_UPDATE)?;
    let sample_schema = schema("swarm.DroneSample", DRONE_SAMPLE)?;
    let scene_ch = w
        .add_channel(scene_schema, "/scene", "json", &none)
        .map_err(err)?;
    put(&mut w, scene_ch, 0, t0, &scene(f, t0))?;
    let leader_ch = w
        .add_channel(pose_schema, "/leader", "json", &none)
        .map_err(err)?;
    let n = f.leader.t.len().min(f.leader.p.len());
    for (seq, (i, ns)) in increasing(launch, &f.leader.t[..n]).into_iter().enumerate() {
        put(&mut w, leader_ch, seq as u32, ns, &pose(ns, f.leader.p[i]))?;
    }
    for (k, d) in f.drones.iter().enumerate() {
        let pose_ch = w
            .add_channel(pose_schema, &format!("/drone{}/pose", d.id), "json", &none)
            .map_err(err)?;
        let state_ch = w
            .add_channel(
                sample_schema,
                &format!("/drone{}/state", d.id),
                "json",
                &none,
            )
            .map_err(err)?;
        let n = d.flown.t.len().min(d.flown.p.len());
        for (seq, (i, ns)) in increasing(launch, &d.flown.t[..n]).into_iter().enumerate() {
            let seq = seq as u32;
            put(&mut w, pose_ch, seq, ns, &pose(ns, d.flown.p[i]))?;
            let v = d.flown.v.get(i).copied().unwrap_or([f64::NAN; 3]);
            let sample = json!({
                "timestamp": stamp(ns),
                "velocity": xyz(v),
                "speed": onboard::vec3::norm(v),
                "closest_other_m": finite_or_null(closest_other(f, k, i)),
            });
            put(&mut w, state_ch, seq, ns, &sample)?;
        }
    }
    let mut meta = BTreeMap::new();
    meta.insert("scenario".to_string(), f.scenario.clone());
    meta.insert("outcome".to_string(), f.outcome.clone());
    meta.insert("written_from".to_string(), "flight.json".to_string());
    w.write_metadata(&Metadata {
        name: "scenario".into(),
        metadata: meta,
    })
    .map_err(err)?;
    w.finish().map_err(err)?;
    Ok(w.into_inner().into_inner())
}

fn finite_or_null(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}
