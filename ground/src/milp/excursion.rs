//! How far one axis of the leader can stray before it must be back.
//!
//! The interval passes of [`super::reach`] bound each waypoint's position
//! from the start forwards and from the goal backwards, but they forget that
//! a position far out also needs the time to come back: a leader can be 20 m
//! to the side at 12 s, or at the goal at 24 s, but not both. Per axis the
//! model is a double integrator whose velocity changes by at most a_max·t_s
//! per step (linearly between waypoints, as the trapezoidal update
//! integrates it) and never exceeds v_max, so every trajectory of the MILP is
//! a continuous-time trajectory with |a| ≤ a_max and |v| ≤ v_max. Its
//! farthest point along the axis is an end or a turn, where the velocity is
//! zero; a turn at X costs at least the least time from the start to (X, 0)
//! plus the least time from (X, 0) to the goal. [`interval`] bounds X by
//! bisection on that sum, which keeps growing once X lies past both ends'
//! stopping points.

/// Bisection steps (the bracket shrinks by 2⁻⁶⁰).
const BISECTIONS: usize = 60;

/// Widening of the bound against rounding, m.
const SLACK: f64 = 1e-7;

/// One axis of the problem: start and goal (position, velocity) and the
/// limits on that axis.
#[derive(Debug, Clone, Copy)]
pub(super) struct Axis {
    /// Start position and velocity.
    pub start: (f64, f64),
    /// Goal position and velocity.
    pub goal: (f64, f64),
    /// Speed limit, m/s.
    pub v_max: f64,
    /// Acceleration limit, m/s².
    pub a_max: f64,
}

/// The least time, s, from (x0, v0) to (x1, v1) with |a| ≤ a and |v| ≤ v_max
/// (both |v0|, |v1| ≤ v_max): accelerate one way, coast at the limit if it is
/// reached, decelerate, in whichever of the two directions is faster.
pub(super) fn least_time(from: (f64, f64), to: (f64, f64), v_max: f64, a: f64) -> f64 {
    let mut best = f64::INFINITY;
    for s in [1.0, -1.0] {
        // Mirrored so that the first arc accelerates by +a.
        let (d, w0, w1) = (s * (to.0 - from.0), s * from.1, s * to.1);
        let floor = w0.max(w1);
        // The turning velocity p of an accelerate-then-decelerate arc:
        // (p² − w0²)/2a + (p² − w1²)/2a = d.
        let p2 = a * d + 0.5 * (w0 * w0 + w1 * w1);
        if p2 < 0.0 {
            continue;
        }
        let root = p2.sqrt();
        let p = if -root >= floor { -root } else { root };
        if p < floor - 1e-12 {
            continue;
        }
        let t = if p <= v_max {
            (2.0 * p - w0 - w1) / a
        } else {
            let ramps = (2.0 * v_max * v_max - w0 * w0 - w1 * w1) / (2.0 * a);
            (2.0 * v_max - w0 - w1) / a + (d - ramps) / v_max
        };
        best = best.min(t);
    }
    best
}

/// The farthest the axis can reach in the positive direction on any
/// trajectory that joins the start to the goal within `t` seconds.
fn farthest(axis: &Axis, t: f64) -> f64 {
    let (x0, v0) = axis.start;
    let (xg, vg) = axis.goal;
    let a = axis.a_max;
    let round_trip = |x: f64| {
        least_time(axis.start, (x, 0.0), axis.v_max, a)
            + least_time((x, 0.0), axis.goal, axis.v_max, a)
    };
    // Past both stopping points the two legs only lengthen with X.
    let knee = (x0 + v0.max(0.0).powi(2) / (2.0 * a)).max(xg + (-vg).max(0.0).powi(2) / (2.0 * a));
    if round_trip(knee) > t {
        return knee + SLACK;
    }
    let mut lo = knee;
    let mut hi = knee + axis.v_max * t + 1.0;
    if round_trip(hi) <= t {
        return hi;
    }
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (lo + hi);
        if round_trip(mid) <= t {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi + SLACK
}

/// Bounds on the axis's position over the whole of any trajectory from the
/// start to the goal that takes at most `t` seconds: (least, greatest).
pub(super) fn interval(axis: &Axis, t: f64) -> (f64, f64) {
    let mirrored = Axis {
        start: (-axis.start.0, -axis.start.1),
        goal: (-axis.goal.0, -axis.goal.1),
        ..*axis
    };
    (-farthest(&mirrored, t), farthest(axis, t))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// Rest to rest over 10 m at a = 1, unbounded speed: 2·√10 s; with
    /// v_max = 2: 2 s up, 2 s down, 6 m of coast at 2 m/s.
    #[test]
    fn least_time_matches_the_textbook_cases() {
        let t = least_time((0.0, 0.0), (10.0, 0.0), 100.0, 1.0);
        assert!((t - 2.0 * 10f64.sqrt()).abs() < 1e-12, "{t}");
        let t = least_time((0.0, 0.0), (10.0, 0.0), 2.0, 1.0);
        assert!((t - 7.0).abs() < 1e-12, "{t}");
        // Moving away at 2 m/s, back to rest at the start: stop in 2 s
        // (2 m out), then 2 m back rest to rest in 2·√2 s.
        let t = least_time((0.0, 2.0), (0.0, 0.0), 100.0, 1.0);
        assert!((t - (2.0 + 2.0 * 2f64.sqrt())).abs() < 1e-12, "{t}");
        // Already there at the right speed.
        assert!(least_time((1.0, 0.5), (1.0, 0.5), 1.0, 1.0).abs() < 1e-12);
    }

    /// Random bang-bang velocity profiles (piecewise linear, |a| ≤ a_max,
    /// clipped at v_max) never reach a state sooner than `least_time` says,
    /// and never stray beyond `interval` for their own duration.
    #[test]
    fn random_profiles_respect_both_bounds() {
        let mut r = SplitMix64::new(7);
        let (v_max, a_max, h) = (4.0, 0.4, 0.05);
        for case in 0..300 {
            let v0 = r.range(-v_max, v_max);
            let (mut x, mut v) = (0.0, v0);
            let steps = 50 + r.below(500) as usize;
            let (mut lo, mut hi) = (0.0f64, 0.0f64);
            let mut acc = r.range(-a_max, a_max);
            for _ in 0..steps {
                if r.unit() < 0.05 {
                    acc = if r.unit() < 0.5 { -a_max } else { a_max };
                }
                let w = (v + acc * h).clamp(-v_max, v_max);
                x += 0.5 * (v + w) * h;
                v = w;
                lo = lo.min(x);
                hi = hi.max(x);
            }
            let t = steps as f64 * h;
            let least = least_time((0.0, v0), (x, v), v_max, a_max);
            assert!(least <= t + 1e-9, "case {case}: {least} > {t}");
            let axis = Axis {
                start: (0.0, v0),
                goal: (x, v),
                v_max,
                a_max,
            };
            let (l, u) = interval(&axis, t);
            assert!(
                l <= lo + 1e-9 && hi <= u + 1e-9,
                "case {case}: [{lo}, {hi}] ⊄ [{l}, {u}]"
            );
        }
    }

    /// Out and back at full acceleration reaches the bound: rest to rest,
    /// 24 s, a = 0.4: 6 s up, 12 s down through the turn, 6 s up to rest
    /// gives 0.4·6² = 14.4 m, which the bound allows and barely exceeds.
    #[test]
    fn the_bound_is_tight_on_a_bang_bang_round_trip() {
        let axis = Axis {
            start: (0.0, 0.0),
            goal: (0.0, 0.0),
            v_max: 10.0,
            a_max: 0.4,
        };
        let (lo, hi) = interval(&axis, 24.0);
        assert!(
            (hi - 14.4).abs() < 1e-6 && (lo + 14.4).abs() < 1e-6,
            "[{lo}, {hi}]"
        );
    }
}
