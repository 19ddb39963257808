//! The drone's timed trajectory: its waypoints P_0..P_{N−1} (from the QP,
//! 3D) and the interval vector Δt_0..Δt_{N−2} that all drones agree on, with
//! the kinematic checks against the hard limits and the local stretch rule
//! of the time reallocation.
//!
//! Intervals travel and are compared as `u32` *codes*: the IEEE-754 bits of
//! the `f32` value Δt_j. For positive finite floats the order of the bits is
//! the numeric order, so max-consensus on codes is max-consensus on values,
//! bit for bit on every drone. Values are computed in `f64` and rounded
//! *up* to the next `f32` ([`encode_interval`]), so a stretch never comes out
//! shorter than required.
//!
//! The kinematics checked are those of the trajectory that is flown (see
//! `setpoint`): on interval j the velocity is u_j = (P_{j+1} − P_j)/Δt_j;
//! around interior waypoint i the velocity blends linearly from u_{i−1} to
//! u_i over r_i = min(Δt_{i−1}, Δt_i), centred on the waypoint's time, so the
//! acceleration there is ‖u_i − u_{i−1}‖ / r_i. That is never less than the
//! non-uniform second difference 2‖u_i − u_{i−1}‖/(Δt_{i−1} + Δt_i) (equal
//! for equal intervals), so a trajectory that passes this check passes the
//! second-difference check too; both are reported.

use core::fmt;

/// Most intervals of a trajectory (N − 1 for this build's most waypoints):
/// the protocol's, so a vector always fits a proposal.
pub use protocol::messages::MAX_INTERVALS;

use crate::MAX_WAYPOINTS;

// Counts are u16 (a u8 wrapped at 256: the host profile's 512 waypoints
// read as 0 and failed the timeline setup).
const _: () = assert!(MAX_WAYPOINTS <= u16::MAX as usize);

/// Relative safety margin put on the uniform stretch, so that rounding
/// (f32 codes, f64 arithmetic) cannot leave a stretched interval a hair short.
pub const STRETCH_MARGIN: f64 = 1e-5;

/// Why a timeline could not be formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimelineError {
    /// No intervals, or more than [`MAX_INTERVALS`].
    Length,
    /// A code is not a positive finite `f32`.
    BadCode,
    /// Waypoints and intervals do not match (N waypoints need N − 1 intervals).
    Mismatch,
    /// A waypoint coordinate is not finite.
    NotFinite,
    /// Meeting the limits needs an interval longer than peers accept
    /// (`negotiation::MAX_INTERVAL_STRETCH` × t_s).
    TooLong,
}

impl fmt::Display for TimelineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            TimelineError::Length => "interval count out of range",
            TimelineError::BadCode => "interval is not a positive finite f32",
            TimelineError::Mismatch => "waypoint and interval counts do not match",
            TimelineError::NotFinite => "waypoint is not finite",
            TimelineError::TooLong => "the limits need an interval longer than peers accept",
        })
    }
}

impl core::error::Error for TimelineError {}

/// The smallest `f32` not below `seconds` (positive finite input), as a code.
pub fn encode_interval(seconds: f64) -> u32 {
    let f = seconds as f32;
    let bits = f.to_bits();
    if (f as f64) < seconds && f.is_finite() {
        bits + 1 // next f32 up (positive floats: bits are ordered)
    } else {
        bits
    }
}

/// The interval a code stands for, s.
pub fn decode_interval(code: u32) -> f64 {
    f32::from_bits(code) as f64
}

/// Whether `code` is a positive finite `f32`.
pub fn valid_code(code: u32) -> bool {
    let f = f32::from_bits(code);
    f.is_finite() && f > 0.0
}

/// An interval vector Δt as codes (fixed capacity).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Intervals {
    n: u16,
    codes: [u32; MAX_INTERVALS],
}

impl fmt::Debug for Intervals {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list()
            .entries(self.codes().iter().map(|&c| f32::from_bits(c)))
            .finish()
    }
}

impl Intervals {
    /// An empty vector (placeholder before a plan).
    pub const EMPTY: Intervals = Intervals {
        n: 0,
        codes: [0; MAX_INTERVALS],
    };

    /// `n` intervals of `dt` seconds each.
    pub fn uniform(n: usize, dt: f32) -> Result<Self, TimelineError> {
        if n == 0 || n > MAX_INTERVALS {
            return Err(TimelineError::Length);
        }
        if !valid_code(dt.to_bits()) {
            return Err(TimelineError::BadCode);
        }
        let mut codes = [0; MAX_INTERVALS];
        codes[..n].fill(dt.to_bits());
        Ok(Intervals { n: n as u16, codes })
    }

    /// From codes, each checked to be a positive finite `f32`.
    pub fn from_codes(codes: &[u32]) -> Result<Self, TimelineError> {
        if codes.is_empty() || codes.len() > MAX_INTERVALS {
            return Err(TimelineError::Length);
        }
        if !codes.iter().all(|&c| valid_code(c)) {
            return Err(TimelineError::BadCode);
        }
        let mut out = Intervals::EMPTY;
        out.n = codes.len() as u16;
        out.codes[..codes.len()].copy_from_slice(codes);
        Ok(out)
    }

    /// Number of intervals.
    pub fn len(&self) -> usize {
        usize::from(self.n)
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The codes.
    pub fn codes(&self) -> &[u32] {
        &self.codes[..self.len()]
    }

    /// Δt_j in seconds.
    pub fn seconds(&self, j: usize) -> f64 {
        decode_interval(self.codes[j])
    }

    /// Sum of all intervals, s.
    pub fn total(&self) -> f64 {
        (0..self.len()).map(|j| self.seconds(j)).sum()
    }

    /// CRC-32 of the codes (the protocol's `vector_crc`).
    pub fn digest(&self) -> u32 {
        protocol::negotiation::vector_crc(self.codes())
    }

    /// Interval-by-interval maximum with `other` (codes of `self.codes()[offset..]`);
    /// returns whether anything grew. Codes must have been checked with [`valid_code`].
    pub fn merge_max(&mut self, offset: usize, other: &[u32]) -> bool {
        let mut grew = false;
        let n = self.len();
        for (mine, &theirs) in self.codes[..n].iter_mut().skip(offset).zip(other) {
            if theirs > *mine {
                *mine = theirs;
                grew = true;
            }
        }
        grew
    }

    /// The code of Δt_j.
    pub(crate) fn code(&self, j: usize) -> u32 {
        self.codes[j]
    }

    /// Raises the code of Δt_j to `code` if that is larger; whether it grew.
    pub(crate) fn raise_code(&mut self, j: usize, code: u32) -> bool {
        let grew = code > self.codes[j];
        if grew {
            self.codes[j] = code;
        }
        grew
    }

    /// The largest code (0 when empty).
    pub fn max_code(&self) -> u32 {
        self.codes().iter().copied().max().unwrap_or(0)
    }

    fn set(&mut self, j: usize, seconds: f64) {
        let code = encode_interval(seconds);
        if code > self.codes[j] {
            self.codes[j] = code;
        }
    }
}

/// A drone's waypoints P_0..P_{N−1}, ENU m, in `f64` (fixed capacity).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoints {
    n: u16,
    p: [[f64; 3]; MAX_WAYPOINTS],
}

impl Waypoints {
    /// No waypoints.
    pub const EMPTY: Waypoints = Waypoints {
        n: 0,
        p: [[0.0; 3]; MAX_WAYPOINTS],
    };

    /// From points (2..=MAX_WAYPOINTS, all finite).
    pub fn from_points(points: &[[f64; 3]]) -> Result<Self, TimelineError> {
        if points.len() < 2 || points.len() > MAX_WAYPOINTS {
            return Err(TimelineError::Length);
        }
        if !points.iter().flatten().all(|x| x.is_finite()) {
            return Err(TimelineError::NotFinite);
        }
        let mut w = Waypoints::EMPTY;
        w.n = points.len() as u16;
        w.p[..points.len()].copy_from_slice(points);
        Ok(w)
    }

    /// `n` points (2..=MAX_WAYPOINTS) from `point(i)`, all finite.
    pub fn from_fn(
        n: usize,
        mut point: impl FnMut(usize) -> [f64; 3],
    ) -> Result<Self, TimelineError> {
        if !(2..=MAX_WAYPOINTS).contains(&n) {
            return Err(TimelineError::Length);
        }
        let mut w = Waypoints::EMPTY;
        w.n = n as u16;
        for (i, p) in w.p[..n].iter_mut().enumerate() {
            *p = point(i);
        }
        if !w.points().iter().flatten().all(|x| x.is_finite()) {
            return Err(TimelineError::NotFinite);
        }
        Ok(w)
    }

    /// Number of waypoints N.
    pub fn len(&self) -> usize {
        usize::from(self.n)
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The points.
    pub fn points(&self) -> &[[f64; 3]] {
        &self.p[..self.len()]
    }
}

/// Hard kinematic limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// v_max, m/s.
    pub v_max: f64,
    /// a_max, m/s².
    pub a_max: f64,
}

/// Relative amount taken off the plan's f32 limits before they are used.
/// A limit written as a decimal (4.0, 0.4) reaches the drone as the nearest
/// f32, which can be up to 0.06 ppm *above* the decimal; checking against
/// the f32 less 1 ppm makes the agreed trajectory respect the decimal limit
/// too, which is what independent checkers (SITL, the ground) use.
pub const LIMIT_MARGIN: f64 = 1e-6;

impl Limits {
    /// The limits used onboard for a plan's f32 `v_max` and `a_max`.
    pub fn from_plan(v_max: f32, a_max: f32) -> Self {
        Limits {
            v_max: f64::from(v_max) * (1.0 - LIMIT_MARGIN),
            a_max: f64::from(a_max) * (1.0 - LIMIT_MARGIN),
        }
    }
}

/// Result of checking a timed trajectory against [`Limits`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Check {
    /// Largest ‖u_j‖ (m/s).
    pub max_speed: f64,
    /// Largest blend acceleration ‖u_i − u_{i−1}‖/min(Δt_{i−1}, Δt_i) (m/s²).
    pub max_accel: f64,
    /// Largest non-uniform second difference 2‖u_i − u_{i−1}‖/(Δt_{i−1} + Δt_i) (m/s²).
    pub max_second_difference: f64,
    /// Intervals whose speed exceeds v_max.
    pub speed_violations: u8,
    /// Interior waypoints whose acceleration exceeds a_max.
    pub accel_violations: u8,
}

impl Check {
    /// Whether every limit holds (false if anything is NaN).
    pub fn ok(&self) -> bool {
        self.speed_violations == 0 && self.accel_violations == 0
    }
}

/// `x <= limit`, false for NaN.
fn within(x: f64, limit: f64) -> bool {
    x <= limit
}

/// Speed ‖P_{j+1} − P_j‖/Δt_j of interval j flown in `dt` seconds.
pub(crate) fn speed_of(p: &[[f64; 3]], j: usize, dt: f64) -> f64 {
    norm(scale(sub(p[j + 1], p[j]), 1.0 / dt))
}

/// Blend acceleration and non-uniform second difference at interior
/// waypoint i when interval i − 1 lasts `t0` and interval i lasts `t1`.
/// [`Timeline::check`] and the per-interval stretch both decide with this
/// one function, so they never disagree on a rounding.
pub(crate) fn corner_accel(p: &[[f64; 3]], i: usize, t0: f64, t1: f64) -> (f64, f64) {
    let u0 = scale(sub(p[i], p[i - 1]), 1.0 / t0);
    let u1 = scale(sub(p[i + 1], p[i]), 1.0 / t1);
    let dv = norm(sub(u1, u0));
    (dv / t0.min(t1), 2.0 * dv / (t0 + t1))
}

/// Whether waypoint i meets a_max (both measures) with these intervals.
pub(crate) fn corner_ok(p: &[[f64; 3]], i: usize, t0: f64, t1: f64, a_max: f64) -> bool {
    let (a, sd) = corner_accel(p, i, t0, t1);
    within(a, a_max) && within(sd, a_max)
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn norm(a: [f64; 3]) -> f64 {
    libm::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// The waypoints flown on the intervals: the drone's timed trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeline {
    /// P_0..P_{N−1}.
    pub waypoints: Waypoints,
    /// Δt_0..Δt_{N−2}.
    pub intervals: Intervals,
}

impl Timeline {
    /// Pairs waypoints with intervals (N waypoints, N − 1 intervals).
    pub fn new(waypoints: Waypoints, intervals: Intervals) -> Result<Self, TimelineError> {
        if waypoints.len() != intervals.len() + 1 {
            return Err(TimelineError::Mismatch);
        }
        Ok(Timeline {
            waypoints,
            intervals,
        })
    }

    /// u_j = (P_{j+1} − P_j)/Δt_j.
    pub fn velocity(&self, j: usize) -> [f64; 3] {
        let p = self.waypoints.points();
        scale(sub(p[j + 1], p[j]), 1.0 / self.intervals.seconds(j))
    }

    /// Blend duration r_i = min(Δt_{i−1}, Δt_i) at interior waypoint i.
    pub fn blend(&self, i: usize) -> f64 {
        self.intervals.seconds(i - 1).min(self.intervals.seconds(i))
    }

    /// Acceleration of the blend at interior waypoint i, (u_i − u_{i−1})/r_i.
    pub fn blend_accel(&self, i: usize) -> [f64; 3] {
        scale(
            sub(self.velocity(i), self.velocity(i - 1)),
            1.0 / self.blend(i),
        )
    }

    /// T_i, the time of waypoint i from the start (sum in index order, the
    /// same on every drone).
    pub fn time_of(&self, i: usize) -> f64 {
        (0..i).map(|j| self.intervals.seconds(j)).sum()
    }

    /// Duration T_{N−1}.
    pub fn duration(&self) -> f64 {
        self.intervals.total()
    }

    /// Checks speed and acceleration on every interval and interior waypoint.
    pub fn check(&self, limits: Limits) -> Check {
        let n = self.waypoints.len();
        let p = self.waypoints.points();
        let mut c = Check::default();
        for j in 0..n - 1 {
            let v = speed_of(p, j, self.intervals.seconds(j));
            c.max_speed = c.max_speed.max(v);
            if !within(v, limits.v_max) {
                c.speed_violations = c.speed_violations.saturating_add(1);
            }
        }
        for i in 1..n - 1 {
            let (t0, t1) = (self.intervals.seconds(i - 1), self.intervals.seconds(i));
            let (a, sd) = corner_accel(p, i, t0, t1);
            c.max_accel = c.max_accel.max(a);
            c.max_second_difference = c.max_second_difference.max(sd);
            if !within(a, limits.a_max) || !within(sd, limits.a_max) {
                c.accel_violations = c.accel_violations.saturating_add(1);
            }
        }
        c
    }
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
/// [`crate::stretch::raise`] from `base`, at most
/// [`crate::stretch::MAX_SWEEPS`] of them. The result is a monotone function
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
        let sweep = crate::stretch::raise(waypoints, &mut x, limits);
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
        uniform.set(j, t.intervals.seconds(j) * s);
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

    #[test]
    fn codes_round_up_and_keep_order() {
        for x in [0.1, 0.4, 0.400_000_01, 1.0 / 3.0, 7.25] {
            let c = encode_interval(x);
            assert!(decode_interval(c) >= x);
            assert!((f32::from_bits(c - 1) as f64) < x);
            assert!(encode_interval(x * 1.001) >= c);
        }
        assert!(
            !valid_code(0) && !valid_code(f32::NAN.to_bits()) && !valid_code((-1.0f32).to_bits())
        );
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
