//! The `--report` file: one JSON object that the `onboard` binary rewrites
//! at every state change and that harnesses (sitl's process mode, a ground
//! station) read back. [`NodeReportFile`] is the one definition of its
//! keys: the binary serialises it and readers deserialise it, strictly, so a
//! renamed or missing key is a parse error rather than a silent 0.

use serde::{Deserialize, Deserializer, Serialize};

use crate::node::{LinkStats, Node, TrajectorySolver};
use crate::time::Instant;

/// What a node holds, as written to its `--report` file.
///
/// Always present: `sysid` … `radio_rejected_in`. The `qp_*` keys appear once
/// the QP has been solved, `waypoints` … `vector_crc` once the intervals are
/// agreed, `start_swarm_us` once launched; an absent key reads as `None`.
/// Unknown keys are refused. Floats that are not finite are written as
/// `null` (JSON has no NaN) and read back as NaN.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeReportFile {
    /// The drone's MAVLink system id.
    pub sysid: u8,
    /// Its index in the formation, from the plan (`null` before a plan).
    // Required although nullable: `deserialize_with` turns off serde's
    // "a missing Option is None".
    #[serde(deserialize_with = "Option::deserialize")]
    pub index: Option<u8>,
    /// The node's `DroneState`, as its `Debug` text (`"Ready"`, `"Flying"`,
    /// `"Error(...)"`, ...).
    pub state: String,
    /// The plan held (0 for none).
    pub plan_id: u32,
    /// Negotiation rounds completed.
    pub rounds: u16,
    /// Radio frames written.
    pub radio_frames_out: u32,
    /// Radio bytes written.
    pub radio_bytes_out: u64,
    /// Radio frames accepted (signature, replay and CRC checks passed).
    pub radio_frames_in: u32,
    /// Radio frame candidates rejected (bad CRC, signature, replay, ...).
    pub radio_rejected_in: u32,
    /// Wall time of the QP solve, ms.
    #[serde(
        default,
        deserialize_with = "some_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub qp_ms: Option<f64>,
    /// QP solver iterations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qp_iterations: Option<u32>,
    /// QP objective value.
    #[serde(
        default,
        deserialize_with = "some_f64",
        skip_serializing_if = "Option::is_none"
    )]
    pub qp_objective: Option<f64>,
    /// Neighbour half-planes the QP could not hold (see
    /// `SolveReport::dropped_neighbour_constraints`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qp_dropped_neighbour_constraints: Option<u32>,
    /// How many of those the solution violates.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qp_dropped_violated: Option<u32>,
    /// The agreed waypoints, `[E, N, U]` m.
    #[serde(
        default,
        deserialize_with = "some_points",
        skip_serializing_if = "Option::is_none"
    )]
    pub waypoints: Option<Vec<[f64; 3]>>,
    /// The agreed intervals, s (the f32 values, widened).
    #[serde(
        default,
        deserialize_with = "some_f64s",
        skip_serializing_if = "Option::is_none"
    )]
    pub intervals: Option<Vec<f64>>,
    /// The agreed intervals' f32 bit patterns.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interval_codes: Option<Vec<u32>>,
    /// CRC of the agreed interval vector.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vector_crc: Option<u32>,
    /// The trajectory's t = 0 on the swarm clock, µs since the MAVLink
    /// signing epoch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_swarm_us: Option<u64>,
    /// Once launched: flight-clock seconds lost so far to holds (the
    /// ground's, or the in-flight monitor's) and their ramps; the
    /// trajectory ends that much later than its intervals add up to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paused_s: Option<f64>,
}

impl NodeReportFile {
    /// The report of `node`: `link` is its radio's counters,
    /// `swarm_clock_at_zero` the swarm clock at the node's `Instant::ZERO`
    /// (µs), `qp_ms` the measured solve time if the host measured one,
    /// `now` the node's time.
    pub fn new<S: TrajectorySolver>(
        node: &Node<S>,
        link: LinkStats,
        swarm_clock_at_zero: u64,
        qp_ms: Option<f64>,
        now: Instant,
    ) -> Self {
        let stats = node.stats();
        let solve = stats.solve;
        let timeline = node.timeline();
        NodeReportFile {
            sysid: node.config().sysid,
            index: node.index(),
            state: format!("{:?}", node.state()),
            plan_id: node.plan_id(),
            rounds: stats.negotiation.rounds,
            radio_frames_out: link.frames_out,
            radio_bytes_out: link.bytes_out,
            radio_frames_in: link.frames_in,
            radio_rejected_in: link.rejected_in,
            qp_ms: solve.map(|_| qp_ms.unwrap_or(0.0)),
            qp_iterations: solve.map(|q| q.iterations),
            qp_objective: solve.map(|q| q.objective),
            qp_dropped_neighbour_constraints: solve.map(|q| q.dropped_neighbour_constraints),
            qp_dropped_violated: solve.map(|q| q.dropped_violated),
            waypoints: timeline.map(|tl| tl.waypoints.points().to_vec()),
            intervals: timeline.map(|tl| {
                let codes = tl.intervals.codes();
                codes
                    .iter()
                    .map(|&c| f64::from(f32::from_bits(c)))
                    .collect()
            }),
            interval_codes: timeline.map(|tl| tl.intervals.codes().to_vec()),
            vector_crc: timeline.map(|tl| tl.intervals.digest()),
            start_swarm_us: node
                .trajectory_start()
                .map(|t0| swarm_clock_at_zero.saturating_add(t0.micros())),
            paused_s: node.trajectory_start().map(|_| node.paused_for(now)),
        }
    }

    /// The file's text.
    pub fn to_json(&self) -> String {
        // serde_json fails only on maps with non-string keys and on
        // Serialize impls that return errors; this struct has neither.
        serde_json::to_string(self).expect("a NodeReportFile always serialises")
    }

    /// Parses a report file's text; any missing required key, unknown key or
    /// wrongly typed value is an error.
    pub fn from_json(text: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str(text)
    }
}

/// A float that may be `null` (written for a non-finite value).
#[derive(Deserialize)]
#[serde(transparent)]
struct NullIsNan(#[serde(deserialize_with = "nan_if_null")] f64);

fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn some_f64<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    Ok(Some(NullIsNan::deserialize(d)?.0))
}

fn some_f64s<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
    let v = Vec::<NullIsNan>::deserialize(d)?;
    Ok(Some(v.into_iter().map(|x| x.0).collect()))
}

fn some_points<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<[f64; 3]>>, D::Error> {
    let v = Vec::<[NullIsNan; 3]>::deserialize(d)?;
    Ok(Some(
        v.into_iter().map(|[a, b, c]| [a.0, b.0, c.0]).collect(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn idle() -> NodeReportFile {
        NodeReportFile {
            sysid: 3,
            index: None,
            state: "Idle".into(),
            plan_id: 0,
            rounds: 0,
            radio_frames_out: 7,
            radio_bytes_out: 301,
            radio_frames_in: 12,
            radio_rejected_in: 1,
            qp_ms: None,
            qp_iterations: None,
            qp_objective: None,
            qp_dropped_neighbour_constraints: None,
            qp_dropped_violated: None,
            waypoints: None,
            intervals: None,
            interval_codes: None,
            vector_crc: None,
            start_swarm_us: None,
            paused_s: None,
        }
    }

    #[test]
    fn absent_groups_are_absent_keys_and_index_is_null() {
        let v: serde_json::Value = serde_json::from_str(&idle().to_json()).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        let mut want = [
            "sysid",
            "index",
            "state",
            "plan_id",
            "rounds",
            "radio_frames_out",
            "radio_bytes_out",
            "radio_frames_in",
            "radio_rejected_in",
        ];
        want.sort_unstable();
        let mut got = keys.clone();
        got.sort_unstable();
        assert_eq!(got, want);
        assert!(v["index"].is_null());
        assert_eq!(
            NodeReportFile::from_json(&idle().to_json()).unwrap(),
            idle()
        );
    }

    #[test]
    fn non_finite_floats_are_null_and_read_back_as_nan() {
        let mut r = idle();
        r.qp_ms = Some(1.5);
        r.qp_objective = Some(f64::INFINITY);
        r.waypoints = Some(vec![[0.0, f64::NAN, 2.0]]);
        r.intervals = Some(vec![f64::NAN, 0.25]);
        let text = r.to_json();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert!(v["qp_objective"].is_null());
        assert!(v["waypoints"][0][1].is_null());
        assert!(v["intervals"][0].is_null());
        let back = NodeReportFile::from_json(&text).unwrap();
        assert!(back.qp_objective.unwrap().is_nan());
        let w = back.waypoints.unwrap();
        assert_eq!((w[0][0], w[0][2]), (0.0, 2.0));
        assert!(w[0][1].is_nan());
        let dt = back.intervals.unwrap();
        assert!(dt[0].is_nan());
        assert_eq!(dt[1], 0.25);
    }

    #[test]
    fn a_renamed_or_missing_key_is_an_error_not_a_zero() {
        let mut r = idle();
        r.plan_id = 9;
        r.start_swarm_us = Some(12);
        let text = r.to_json();
        assert!(text.contains("\"plan_id\":9"), "{text}");
        for (from, to) in [
            ("\"plan_id\"", "\"planid\""),
            ("\"start_swarm_us\"", "\"start_us\""),
            ("\"index\"", "\"drone_index\""),
        ] {
            let renamed = text.replace(from, to);
            assert_ne!(renamed, text);
            let e = NodeReportFile::from_json(&renamed).unwrap_err();
            assert!(e.is_data(), "{from} -> {to}: {e}");
        }
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let mut missing = v.as_object().unwrap().clone();
        missing.remove("rounds");
        let missing = serde_json::to_string(&missing).unwrap();
        assert!(NodeReportFile::from_json(&missing).is_err());
    }
}
