//! Pillar fields for the MILP benchmark: the reference scenario's start,
//! goal, limits and drones with its corridor walls replaced by `count` 1 m
//! square pillars (inflation 0.2 m) scattered over the corridor's length.
//!
//! Pillars stand at y ∈ [6, 30] m and x ∈ [−6, 9] m, at least 2.2 m apart
//! on either axis, so the last 10 m before the goal stay clear (a pillar
//! there leaves no trajectory at these limits: `blocker` adds one at
//! (3, 37), 3 m before the goal). The same count and seed give the same
//! field.

use std::path::Path;

use crate::scenario::{Scenario, ScenarioError};

const REFERENCE: &str = include_str!("../../scenarios/paper-corridor.toml");

use crate::rng::SplitMix64;

/// The pillar centres of a field.
pub fn centres(count: usize, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = SplitMix64::new(seed.wrapping_mul(1000).wrapping_add(count as u64));
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(count);
    for _ in 0..100_000 {
        if out.len() == count {
            break;
        }
        let p = [-6.0 + 15.0 * rng.unit(), 6.0 + 24.0 * rng.unit()];
        if out
            .iter()
            .all(|q| (p[0] - q[0]).abs() >= 2.2 || (p[1] - q[1]).abs() >= 2.2)
        {
            out.push(p);
        }
    }
    out
}

/// The scenario of a field, as TOML text and parsed.
pub fn pillar_field(
    count: usize,
    seed: u64,
    blocker: bool,
) -> Result<(String, Scenario), ScenarioError> {
    let head = REFERENCE
        .split("[[obstacles]]")
        .next()
        .unwrap_or(REFERENCE)
        .replace(
            "name = \"paper-corridor\"",
            &format!("name = \"pillars-{count}-seed-{seed}\""),
        );
    let mut text = head;
    let mut pillars = centres(count, seed);
    if blocker {
        pillars.push([3.0, 37.0]);
    }
    for c in pillars {
        text.push_str(&format!(
            "[[obstacles]]\ncenter = [{:.3}, {:.3}]\nhalf_size = [0.5, 0.5]\ninflation = 0.2\n\n",
            c[0], c[1]
        ));
    }
    let scenario = Scenario::from_toml(&text, Path::new("pillars.toml"))?;
    Ok((text, scenario))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_reproducible_and_spaced() {
        let a = centres(20, 3);
        assert_eq!(a, centres(20, 3));
        assert_eq!(a.len(), 20);
        assert_ne!(a, centres(20, 4));
        for (i, p) in a.iter().enumerate() {
            assert!((6.0..=30.0).contains(&p[1]) && (-6.0..=9.0).contains(&p[0]));
            for q in &a[..i] {
                assert!((p[0] - q[0]).abs() >= 2.2 || (p[1] - q[1]).abs() >= 2.2);
            }
        }
        let (_, s) = pillar_field(8, 1, true).expect("valid");
        assert_eq!(s.obstacles.len(), 9);
    }
}
