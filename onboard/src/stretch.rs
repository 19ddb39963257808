//! The per-interval stretch of the time reallocation: from the common vector
//! B, the least interval vector X ≥ B (interval by interval, on `f32` codes)
//! that this drone's own fixed waypoints can fly within v_max and a_max.
//!
//! The waypoints stay where the QP put them, so the velocity of interval j
//! is u_j = d_j/Δt_j with d_j = P_{j+1} − P_j, and the acceleration at
//! interior waypoint i (a *corner*) couples Δt_{i−1} and Δt_i. The set of
//! feasible pairs is not upward-closed: lengthening one interval slows it
//! and so makes a speed step at its corners. It is, after two restrictions,
//! a *lattice* (closed under element-wise min and max), and on a lattice the
//! least feasible vector above any base exists and is a monotone function
//! of the base, which is what makes max-consensus of the drones' proposals
//! converge to the least common vector.
//!
//! Per corner, with ρ = ‖d_i‖/‖d_{i−1}‖ (the ratio of the two intervals at
//! equal speed) and c the cosine of the turn: for a fixed Δt_{i−1} the
//! acceleration falls as Δt_i grows while interval i is faster than the
//! projection of u_{i−1} on its direction (Δt_i < ρ Δt_{i−1}/c), and for a
//! fixed Δt_i it falls as Δt_{i−1} grows while Δt_{i−1} < Δt_i/(ρ c). Any
//! ray Δt_i = σ Δt_{i−1} in the wedge ρ c ≤ σ ≤ ρ/c therefore splits the
//! plane into a half where only lengthening interval i can help and one
//! where only lengthening interval i − 1 can, and on the ray itself the
//! corner is feasible from a point q on (scaling both intervals by s
//! divides the acceleration by s²). We take σ as near the uniform ray
//! (σ = 1) as the wedge allows, so that a corner the uniform t_s already
//! satisfies costs nothing, and restrict the corner to
//!
//! - both intervals at least q (closed form:
//!   q_{i−1} = √(‖d_i/σ − d_{i−1}‖ / (a_max min(1, σ))), q_i = σ q_{i−1});
//! - the ratio Δt_i/Δt_{i−1} within a factor [`SPEED_BAND`] of σ.
//!
//! Corners with ρ outside [1/[`SPEED_BAND`], [`SPEED_BAND`]], a turn of 90°
//! or more, or a step shorter than [`MIN_STEP`] use a box instead: both
//! intervals at least √((‖d_{i−1}‖ + ‖d_i‖)/a_max), which bounds
//! ‖u_i − u_{i−1}‖ ≤ ‖u_i‖ + ‖u_{i−1}‖ whatever the directions.
//!
//! Above q the corner accepts Δt_i ≥ λ(Δt_{i−1}) below the ray and
//! Δt_{i−1} ≥ μ(Δt_i) above it; the acceleration falls strictly towards the
//! ray, so λ and μ are found exactly by bisection on the codes (the least
//! `f32` whose check passes). Each corner step returns the least pair above
//! its input that the corner accepts; sweeps forward and backward over the
//! corners repeat until nothing moves. docs/method.md ("Per-interval
//! stretch") has the argument and what the restrictions cost.
//!
//! Every feasibility decision is [`crate::timeline::corner_ok`], the same
//! arithmetic as [`crate::timeline::Timeline::check`], so a vector this
//! module accepts is one the check accepts, bit for bit.

use crate::timeline::{
    corner_ok, decode_interval, encode_interval, speed_of, Intervals, Limits, Timeline,
    TimelineError, Waypoints, STRETCH_MARGIN,
};
use crate::vec3::{norm, sub};
use crate::MAX_WAYPOINTS;

/// Forward–backward sweeps per proposal. A sweep that changes nothing ends
/// the proposal early; one cut short is still a valid (monotone) proposal,
/// and the next round goes on from it.
pub const MAX_SWEEPS: usize = 16;

/// Largest factor between the ratio of two neighbouring intervals and the
/// split ray σ that the per-interval stretch considers (and the largest ρ
/// or 1/ρ a corner may have to use the ray at all). At a_max Δt ≪ v
/// neighbouring speeds differ by a few per cent, so the band never binds
/// on a flyable trajectory.
pub const SPEED_BAND: f64 = 2.0;

/// Steps shorter than this (m) count as standing still: their corner uses
/// the box rule.
pub const MIN_STEP: f64 = 1e-6;

/// Relative margin on the corner's lower bound q, so that the rounding of a
/// ray point to `f32` (< 6e-8 relative) cannot push it over the limit.
const Q_MARGIN: f64 = 1e-6;

/// What [`raise`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sweeps {
    /// Forward–backward sweeps run.
    pub sweeps: u8,
    /// Intervals raised (counting each raise of each interval).
    pub raises: u16,
    /// The last sweep changed nothing: the vector is this drone's least
    /// feasible vector above the base.
    pub settled: bool,
    /// A corner's bisection found no feasible end (a rounding corner case
    /// that the margins are there to prevent): the caller must use the
    /// uniform stretch instead.
    pub fallback: bool,
}

/// How one corner bounds its two intervals (codes are lower bounds).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Corner {
    /// The split ray Δt_i = σ Δt_{i−1} and the lower bounds q of both
    /// intervals.
    Ray { sigma: f64, q0: u32, q1: u32 },
    /// Both intervals at least `tau`.
    Box { tau: u32 },
}

fn corner(p: &[[f64; 3]], i: usize, a_max: f64) -> Corner {
    let (d0, d1) = (sub(p[i], p[i - 1]), sub(p[i + 1], p[i]));
    let (l0, l1) = (norm(d0), norm(d1));
    let ratio = l1 / l0;
    let cos = (d0[0] * d1[0] + d0[1] * d1[1] + d0[2] * d1[2]) / (l0 * l1);
    let in_band = ratio <= SPEED_BAND && ratio * SPEED_BAND >= 1.0;
    if !(l0 > MIN_STEP && l1 > MIN_STEP && in_band && cos > 0.0) {
        let tau = libm::sqrt((l0 + l1) / a_max) * (1.0 + Q_MARGIN);
        return Corner::Box {
            tau: bound_code(tau),
        };
    }
    // The split ray Δt_i = σ Δt_{i−1}: as near the uniform ray as the
    // wedge [ρ c, ρ/c] allows.
    let c = cos.min(1.0);
    let sigma = 1.0f64.clamp(ratio * c, ratio / c);
    let e = [
        d1[0] / sigma - d0[0],
        d1[1] / sigma - d0[1],
        d1[2] / sigma - d0[2],
    ];
    let q0 = libm::sqrt(norm(e) / (a_max * sigma.min(1.0))) * (1.0 + Q_MARGIN);
    Corner::Ray {
        sigma,
        q0: bound_code(q0),
        q1: bound_code(q0 * sigma),
    }
}

/// A lower bound as a code; NaN (a_max = 0) becomes +∞, which no
/// interval cap accepts.
fn bound_code(seconds: f64) -> u32 {
    if seconds.is_nan() {
        f32::INFINITY.to_bits()
    } else {
        encode_interval(seconds)
    }
}

/// The least code in `(lo, hi]` that `ok` accepts, given that it rejects
/// `lo` and accepts `hi` and is monotone in between (codes of positive
/// floats are ordered like their values).
fn least_code(mut lo: u32, mut hi: u32, ok: impl Fn(f64) -> bool) -> Option<u32> {
    if hi <= lo || !ok(decode_interval(hi)) {
        return None;
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if ok(decode_interval(mid)) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// Raises interval j to the least code whose speed meets v_max.
fn settle_speed(p: &[[f64; 3]], x: &mut Intervals, j: usize, v_max: f64) -> bool {
    let fast = |dt: f64| speed_of(p, j, dt) > v_max || dt.is_nan();
    let mut grew = false;
    if fast(x.seconds(j)) {
        let mut code = encode_interval(norm(sub(p[j + 1], p[j])) / v_max);
        // The division rounds; a few codes up at most.
        while fast(decode_interval(code)) && code < f32::INFINITY.to_bits() {
            code += 1;
        }
        grew = x.raise_code(j, code);
    }
    grew
}

/// Raises intervals i − 1 and i to the least pair above them that corner i
/// accepts; `Err` if the bisection found no feasible end.
fn settle_corner(
    p: &[[f64; 3]],
    x: &mut Intervals,
    i: usize,
    c: Corner,
    a_max: f64,
) -> Result<bool, ()> {
    let mut grew = false;
    match c {
        Corner::Box { tau } => {
            grew |= x.raise_code(i - 1, tau);
            grew |= x.raise_code(i, tau);
            if !corner_ok(p, i, x.seconds(i - 1), x.seconds(i), a_max) {
                return Err(());
            }
        }
        Corner::Ray { sigma, q0, q1 } => {
            grew |= x.raise_code(i - 1, q0);
            grew |= x.raise_code(i, q1);
            let (t0, t1) = (x.seconds(i - 1), x.seconds(i));
            grew |= x.raise_code(i, encode_interval(sigma * t0 / SPEED_BAND));
            grew |= x.raise_code(i - 1, encode_interval(t1 / (sigma * SPEED_BAND)));
            let (t0, t1) = (x.seconds(i - 1), x.seconds(i));
            if corner_ok(p, i, t0, t1, a_max) {
                return Ok(grew);
            }
            if t1 < sigma * t0 {
                // Below the ray: only lengthening interval i helps.
                let hi = encode_interval(sigma * t0);
                let ok = |t: f64| corner_ok(p, i, t0, t, a_max);
                let code = least_code(x.code(i), hi, ok).ok_or(())?;
                grew |= x.raise_code(i, code);
            } else {
                // Above the ray: only lengthening interval i − 1 helps.
                let hi = encode_interval(t1 / sigma);
                let ok = |t: f64| corner_ok(p, i, t, t1, a_max);
                let code = least_code(x.code(i - 1), hi, ok).ok_or(())?;
                grew |= x.raise_code(i - 1, code);
            }
        }
    }
    Ok(grew)
}

/// Raises `x` (on entry the base B) to the least vector above it that this
/// drone's trajectory accepts, by forward–backward sweeps over the corners,
/// at most [`MAX_SWEEPS`]. Never lowers an interval; leaves `x` unchanged
/// exactly when it is already feasible for this drone (within the
/// restrictions of the module doc).
///
/// `x` must have one interval fewer than `waypoints` has points.
pub fn raise(waypoints: &Waypoints, x: &mut Intervals, limits: Limits) -> Sweeps {
    let p = waypoints.points();
    let n = p.len();
    debug_assert_eq!(x.len() + 1, n);
    let mut out = Sweeps::default();
    let mut corners = [Corner::Box { tau: 0 }; MAX_WAYPOINTS];
    for (i, c) in corners.iter_mut().enumerate().take(n - 1).skip(1) {
        *c = corner(p, i, limits.a_max);
    }
    // Speed bounds are constants: once is enough.
    for j in 0..n - 1 {
        out.raises += u16::from(settle_speed(p, x, j, limits.v_max));
    }
    while usize::from(out.sweeps) < MAX_SWEEPS {
        out.sweeps += 1;
        let mut moved = false;
        let forward = 1..n - 1;
        for i in forward.clone().chain(forward.rev()) {
            match settle_corner(p, x, i, corners[i], limits.a_max) {
                Ok(grew) => {
                    moved |= grew;
                    out.raises = out.raises.saturating_add(u16::from(grew));
                }
                Err(()) => {
                    out.fallback = true;
                    return out;
                }
            }
        }
        if !moved {
            out.settled = true;
            break;
        }
    }
    out
}

/// How a drone turns violations into a proposal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StretchMode {
    /// Raise each interval just as much as this drone's trajectory needs
    /// (the least vector above the base in the drone's monotone feasible
    /// set, see [`crate::stretch`]): max-consensus of these proposals
    /// converges to the least common vector.
    PerInterval,
    /// Stretch every interval by one factor (the fallback that always
    /// converges: speed scales with 1/s and acceleration with 1/s²).
    Uniform,
}

/// The drone's proposal for one negotiation round: `base` (the vector all
/// drones agreed on in the previous round) raised until this drone's own
/// trajectory meets `limits`.
///
/// [`StretchMode::PerInterval`]: the forward–backward sweeps of
/// [`raise`] from `base`, at most
/// [`MAX_SWEEPS`] of them. The result is a monotone function
/// of `base` (a larger base never gives a smaller proposal), never below
/// `base`, and equal to `base` exactly when `base` lies in the drone's
/// feasible set; it may still violate when the sweeps were cut short, and
/// the next round continues from there. `k_e` plays no part: a minimum step
/// would break monotonicity.
///
/// [`StretchMode::Uniform`]: `base` itself if it meets the limits, else one
/// factor s (at least `k_e`) on every interval, which divides every speed
/// by s and every acceleration by s²: a function of `base` alone whose
/// maximum over several drones is the largest of them, which satisfies
/// every one.
///
/// `base` must have one interval fewer than `waypoints` has points.
pub fn propose(
    waypoints: &Waypoints,
    base: &Intervals,
    limits: Limits,
    k_e: f64,
    mode: StretchMode,
) -> Result<Intervals, TimelineError> {
    let k_e = if k_e.is_finite() && k_e >= 1.0 {
        k_e
    } else {
        1.0
    };
    let t = Timeline::new(*waypoints, *base)?;
    if mode == StretchMode::PerInterval {
        let mut x = *base;
        let sweep = raise(waypoints, &mut x, limits);
        // A sweep that cannot place an interval (a rounding corner case)
        // or that leaves an infeasible base unchanged would stall or commit
        // a violation: this drone then asks for the uniform stretch.
        let stuck = x == *base && !t.check(limits).ok();
        if !sweep.fallback && !stuck {
            return Ok(x);
        }
    } else if t.check(limits).ok() {
        return Ok(*base);
    }
    Ok(uniform_stretch(&t, limits, k_e))
}

/// `t`'s intervals times the [`uniform_factor`]: always meets the limits,
/// and keeps the shape of the intervals, so it adds no speed steps of its own.
fn uniform_stretch(t: &Timeline, limits: Limits, k_e: f64) -> Intervals {
    let s = uniform_factor(t, limits, k_e);
    let mut uniform = t.intervals;
    for j in 0..uniform.len() {
        uniform.raise_code(j, encode_interval(t.intervals.seconds(j) * s));
    }
    uniform
}

/// The factor s ≥ 1 that, applied to every interval of `t`, meets the limits
/// (with the margin, and at least `k_e` when anything violates).
fn uniform_factor(t: &Timeline, limits: Limits, k_e: f64) -> f64 {
    let c = t.check(limits);
    if c.ok() {
        return 1.0;
    }
    let s_v = c.max_speed / limits.v_max;
    let s_a = libm::sqrt(c.max_accel.max(c.max_second_difference) / limits.a_max);
    let s = s_v.max(s_a).max(1.0) * (1.0 + STRETCH_MARGIN);
    if s.is_finite() {
        s.max(k_e)
    } else {
        k_e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize, step: f64) -> Waypoints {
        let mut pts = [[0.0; 3]; MAX_WAYPOINTS];
        for (i, p) in pts.iter_mut().enumerate().take(n) {
            *p = [0.0, step * i as f64, 2.0];
        }
        Waypoints::from_points(&pts[..n]).unwrap()
    }

    const LIM: Limits = Limits {
        v_max: 4.0,
        a_max: 0.4,
    };

    /// A trajectory along y at `v` m/s per 0.4 s whose x swings by `amp`.
    fn wiggle(n: usize, amp: f64, v: f64) -> Waypoints {
        Waypoints::from_fn(n, |i| {
            let s = i as f64 / (n - 1) as f64;
            let bump = libm::exp(-((s - 0.5) * 8.0).powi(2));
            [amp * bump, v * 0.4 * i as f64, 2.0]
        })
        .unwrap()
    }

    #[test]
    fn settled_result_passes_the_check_and_is_least() {
        let w = wiggle(40, 1.5, 3.5);
        let base = Intervals::uniform(39, 0.4).unwrap();
        assert!(!Timeline::new(w, base).unwrap().check(LIM).ok());
        let mut x = base;
        let s = raise(&w, &mut x, LIM);
        assert!(s.settled && !s.fallback, "{s:?}");
        assert!(Timeline::new(w, x).unwrap().check(LIM).ok());
        // Least: 10 ppm less on any raised interval breaks a limit (the
        // bound q carries a 1 ppm margin, a few codes).
        for j in 0..x.len() {
            if x.code(j) > base.code(j) {
                let mut c = [0u32; 64];
                c[..x.len()].copy_from_slice(x.codes());
                c[j] = encode_interval(x.seconds(j) * (1.0 - 1e-5));
                let y = Intervals::from_codes(&c[..x.len()]).unwrap();
                assert!(
                    !Timeline::new(w, y).unwrap().check(LIM).ok(),
                    "interval {j}"
                );
            }
        }
        // Only the intervals near the swing need stretching.
        assert_eq!(x.code(0), base.code(0));
        assert_eq!(x.code(38), base.code(38));
    }

    #[test]
    fn feasible_base_is_a_fixed_point() {
        let w = wiggle(30, 0.0, 3.5);
        let base = Intervals::uniform(29, 0.4).unwrap();
        let mut x = base;
        let s = raise(&w, &mut x, LIM);
        assert!(s.settled && s.raises == 0 && x == base);
    }

    #[test]
    fn raise_is_monotone_in_the_base() {
        // x ≤ y element-wise ⇒ raise(x) ≤ raise(y), on random bases.
        let w = wiggle(30, 1.2, 3.5);
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..200 {
            let mut a = Intervals::uniform(29, 0.4).unwrap();
            let mut b = a;
            for j in 0..29 {
                let t = 0.4 * (1.0 + 0.6 * next());
                a.raise_code(j, encode_interval(t));
                b.raise_code(j, encode_interval(t * (1.0 + 0.2 * next())));
            }
            let (mut ra, mut rb) = (a, b);
            raise(&w, &mut ra, LIM);
            raise(&w, &mut rb, LIM);
            for j in 0..29 {
                assert!(ra.code(j) <= rb.code(j), "interval {j}: {ra:?} vs {rb:?}");
            }
        }
    }

    #[test]
    fn speed_violation_is_fixed_in_one_proposal() {
        // 2 m per 0.4 s = 5 m/s > 4 m/s everywhere: a uniform need.
        let w = line(10, 2.0);
        let base = Intervals::uniform(9, 0.4).unwrap();
        let lim = Limits {
            v_max: 4.0,
            a_max: 0.4,
        };
        assert!(!Timeline::new(w, base).unwrap().check(lim).ok());
        let p = propose(&w, &base, lim, 1.0001, StretchMode::PerInterval).unwrap();
        let c = Timeline::new(w, p).unwrap().check(lim);
        assert!(c.ok(), "{c:?}");
        assert!(
            c.max_speed > 4.0 * 0.999,
            "stretched far more than needed: {c:?}"
        );
    }

    #[test]
    fn feasible_base_is_kept_bit_for_bit() {
        let w = line(5, 1.0);
        let base = Intervals::uniform(4, 0.4).unwrap();
        let lim = Limits {
            v_max: 4.0,
            a_max: 0.4,
        };
        assert_eq!(
            propose(&w, &base, lim, 1.0001, StretchMode::PerInterval).unwrap(),
            base
        );
    }

    #[test]
    fn uniform_mode_meets_the_limits() {
        let mut pts = [[0.0; 3]; 8];
        for (i, p) in pts.iter_mut().enumerate() {
            *p = [if i % 2 == 0 { 0.0 } else { 0.5 }, i as f64, 2.0];
        }
        let w = Waypoints::from_points(&pts).unwrap();
        let base = Intervals::uniform(7, 0.4).unwrap();
        let lim = Limits {
            v_max: 4.0,
            a_max: 0.4,
        };
        let p = propose(&w, &base, lim, 1.0001, StretchMode::Uniform).unwrap();
        assert!(Timeline::new(w, p).unwrap().check(lim).ok());
        let q = propose(&w, &base, lim, 1.0001, StretchMode::PerInterval).unwrap();
        assert!(Timeline::new(w, q).unwrap().check(lim).ok());
    }
}
