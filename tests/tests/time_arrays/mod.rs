//! What tools that read our JSON logs assume (np.interp, pandas, plotters):
//! every time array strictly increases, and the arrays sampled at those
//! times are as long as it. Checked by walking the JSON generically, so a
//! time array added later is checked too.

use serde_json::{Map, Value};

/// A key that names a time array: `t`, `time`, `times`, or `*_t`.
fn is_time_key(key: &str) -> bool {
    matches!(key, "t" | "time" | "times") || key.ends_with("_t")
}

/// The faults of every time array in `doc`, and how many there are.
///
/// `parallel` names the arrays sampled at a time array's instants, found
/// beside it in the same object, with how many fewer items they hold than
/// the times (1 for the intervals between N times).
pub fn check(doc: &Value, parallel: &[(&str, usize)]) -> (usize, Vec<String>) {
    let mut found = 0;
    let mut faults = Vec::new();
    walk(doc, "", parallel, &mut found, &mut faults);
    (found, faults)
}

fn walk(
    v: &Value,
    path: &str,
    parallel: &[(&str, usize)],
    found: &mut usize,
    faults: &mut Vec<String>,
) {
    match v {
        Value::Object(map) => {
            for (key, item) in map {
                let here = format!("{path}.{key}");
                if is_time_key(key) {
                    *found += 1;
                    check_times(map, key, &here, parallel, faults);
                }
                walk(item, &here, parallel, found, faults);
            }
        }
        Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                walk(item, &format!("{path}[{i}]"), parallel, found, faults);
            }
        }
        _ => {}
    }
}

fn check_times(
    map: &Map<String, Value>,
    key: &str,
    path: &str,
    parallel: &[(&str, usize)],
    faults: &mut Vec<String>,
) {
    let Some(items) = map[key].as_array() else {
        faults.push(format!("{path} is not an array: {}", map[key]));
        return;
    };
    let times: Vec<Option<f64>> = items.iter().map(Value::as_f64).collect();
    if let Some(i) = times.iter().position(|t| !t.is_some_and(f64::is_finite)) {
        faults.push(format!("{path}[{i}] = {} is not a finite number", items[i]));
        return;
    }
    let times: Vec<f64> = times.into_iter().flatten().collect();
    if let Some(i) = times.windows(2).position(|w| w[1] <= w[0]) {
        faults.push(format!(
            "{path} does not strictly increase at {}: {} then {} (first items {:?})",
            i + 1,
            times[i],
            times[i + 1],
            &times[..times.len().min(4)]
        ));
    }
    for &(name, fewer) in parallel {
        let Some(other) = map.get(name).and_then(Value::as_array) else {
            continue;
        };
        let want = times.len().saturating_sub(fewer);
        if other.len() != want {
            faults.push(format!(
                "{path} has {} times but its sibling `{name}` {} items (want {want})",
                times.len(),
                other.len()
            ));
        }
    }
}

#[test]
fn a_repeated_first_sample_and_a_short_sibling_are_faults() {
    let doc: Value = serde_json::from_str(
        r#"{"a": {"t": [0.0, 0.0, 0.02], "p": [1, 2, 3]},
            "b": [{"times": [0, 1, 2], "intervals": [1, 1], "p": [1]}],
            "c": {"start_t": [0, null]}, "d": {"ok_t": [0, 1], "v": [0, 0]}}"#,
    )
    .unwrap();
    let (found, faults) = check(&doc, &[("p", 0), ("v", 0), ("intervals", 1)]);
    assert_eq!(found, 4);
    assert_eq!(faults.len(), 3, "{faults:#?}");
    assert!(faults[0].starts_with(".a.t does not strictly increase at 1"));
    assert!(faults[1].contains("`p` 1 items"));
    assert!(faults[2].contains(".c.start_t[1] = null"));
}
