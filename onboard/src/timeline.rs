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

use crate::vec3::{norm, scale, sub};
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
