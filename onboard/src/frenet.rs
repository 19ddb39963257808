//! The virtual leader's trajectory between waypoints, and the Frenet map Ψ.
//!
//! [`Leader`] borrows the MILP's waypoints (positions p_i and velocities v_i
//! at t_i = i·dt, 0-based) and interpolates them the way the MILP's
//! kinematics define them: velocity varies linearly within each interval, so
//! position is the quadratic p(t) = p_i + v_i·τ + (v_{i+1} − v_i)·τ²/(2·dt),
//! τ = t − t_i, which passes through both waypoints. Before the first and
//! after the last waypoint the leader moves on in a straight line at the
//! first / last velocity.
//!
//! [`FrenetMap`] turns a formation slot (h, l) at time t into a Cartesian
//! point: the leader's position at the delayed time t − l/v_ref, shifted by h
//! along the horizontal left normal of the leader's heading at that time:
//! Ψ(h, l, t) = Π(t − l/v_ref) + h·[−sin θ, cos θ, 0]. The ground station and
//! every drone use this one implementation; all transcendental functions come
//! from `libm`, so both sides compute the same bits from the same inputs.
//!
//! Nothing here allocates, reads a clock or panics: time is always an
//! argument, and storage is borrowed from the caller.

use core::fmt;

use libm::{atan2, cos, floor, sin, sqrt};

use crate::geometry::{distance_3d, point_segment_distance_3d};
use crate::vec3::{axpy, norm};

/// Below this horizontal speed (m/s) the velocity's direction is not trusted
/// as a heading and [`Leader::heading`] falls back to a neighbouring
/// waypoint's heading.
pub const MIN_HEADING_SPEED: f64 = 1e-3;

/// Heading (rad, ENU: 0 = east, counter-clockwise) used when the leader never
/// moves horizontally at all, so that no waypoint gives a direction.
pub const DEFAULT_HEADING: f64 = 0.0;

/// Why a waypoint list cannot be used as a leader trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LeaderError {
    /// Positions and velocities have different lengths.
    LengthMismatch {
        /// Number of positions given.
        positions: usize,
        /// Number of velocities given.
        velocities: usize,
    },
    /// Fewer than two waypoints: nothing to interpolate.
    TooFewWaypoints {
        /// Number of waypoints given.
        len: usize,
    },
    /// The time step is not a finite number greater than zero.
    InvalidTimeStep,
    /// A position or velocity component is NaN or infinite.
    NonFinite {
        /// 0-based index of the first bad waypoint.
        index: usize,
    },
}

impl fmt::Display for LeaderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::LengthMismatch {
                positions,
                velocities,
            } => write!(
                f,
                "leader has {positions} positions but {velocities} velocities"
            ),
            Self::TooFewWaypoints { len } => {
                write!(f, "leader needs at least 2 waypoints, got {len}")
            }
            Self::InvalidTimeStep => write!(f, "leader time step must be finite and > 0"),
            Self::NonFinite { index } => {
                write!(f, "leader waypoint {index} has a non-finite component")
            }
        }
    }
}

impl core::error::Error for LeaderError {}

/// The virtual leader's trajectory Π(t), borrowed from the plan's waypoints.
///
/// Contract: once built by [`Leader::new`], no method panics, and every
/// method returns finite values for finite `t`.
#[derive(Debug, Clone, Copy)]
pub struct Leader<'a> {
    p: &'a [[f64; 3]],
    v: &'a [[f64; 3]],
    dt: f64,
}

/// Where a time falls on the waypoint grid.
enum Span {
    /// Before the first waypoint, by this many seconds (≤ 0).
    Before(f64),
    /// Inside interval `j` (from waypoint j to j + 1), at `tau` ∈ [0, dt].
    Inside(usize, f64),
    /// After the last waypoint, by this many seconds (≥ 0).
    After(f64),
}

impl<'a> Leader<'a> {
    /// Checks and borrows the waypoints: `p[i]`, `v[i]` are the leader's
    /// position (m) and velocity (m/s) at t = i·`dt` (s).
    pub fn new(p: &'a [[f64; 3]], v: &'a [[f64; 3]], dt: f64) -> Result<Self, LeaderError> {
        if p.len() != v.len() {
            return Err(LeaderError::LengthMismatch {
                positions: p.len(),
                velocities: v.len(),
            });
        }
        if p.len() < 2 {
            return Err(LeaderError::TooFewWaypoints { len: p.len() });
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(LeaderError::InvalidTimeStep);
        }
        for (index, (pi, vi)) in p.iter().zip(v).enumerate() {
            if pi.iter().chain(vi).any(|x| !x.is_finite()) {
                return Err(LeaderError::NonFinite { index });
            }
        }
        Ok(Self { p, v, dt })
    }

    /// Number of waypoints (at least 2).
    pub fn waypoint_count(&self) -> usize {
        self.p.len()
    }

    /// Time step between waypoints (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Time of the last waypoint (s): (count − 1)·dt.
    pub fn duration(&self) -> f64 {
        (self.p.len() - 1) as f64 * self.dt
    }

    /// The waypoint positions.
    pub fn positions(&self) -> &'a [[f64; 3]] {
        self.p
    }

    /// The waypoint velocities.
    pub fn velocities(&self) -> &'a [[f64; 3]] {
        self.v
    }

    fn span(&self, t: f64) -> Span {
        let end = self.duration();
        if t < 0.0 {
            Span::Before(t)
        } else if t > end {
            Span::After(t - end)
        } else {
            // `as usize` saturates, and NaN maps to 0: no panic on bad input.
            let j = (floor(t / self.dt) as usize).min(self.p.len() - 2);
            Span::Inside(j, t - j as f64 * self.dt)
        }
    }

    /// Kinematic residual of interval j: zero when the waypoints satisfy the
    /// trapezoidal update exactly; spread linearly over the interval so that
    /// both waypoints are still hit when a solver leaves a tiny mismatch.
    fn residual(&self, j: usize) -> [f64; 3] {
        let (p0, p1, v0, v1) = (self.p[j], self.p[j + 1], self.v[j], self.v[j + 1]);
        let h = 0.5 * self.dt;
        [
            p1[0] - p0[0] - (v0[0] + v1[0]) * h,
            p1[1] - p0[1] - (v0[1] + v1[1]) * h,
            p1[2] - p0[2] - (v0[2] + v1[2]) * h,
        ]
    }

    /// Π(t): the leader's position (m) at time `t` (s).
    pub fn position(&self, t: f64) -> [f64; 3] {
        match self.span(t) {
            Span::Before(s) => axpy(self.p[0], s, self.v[0]),
            Span::After(s) => {
                let n = self.p.len() - 1;
                axpy(self.p[n], s, self.v[n])
            }
            Span::Inside(j, tau) => {
                let (v0, v1, r) = (self.v[j], self.v[j + 1], self.residual(j));
                let dt = self.dt;
                let mut out = [0.0; 3];
                // Evaluate from the nearer waypoint so that both are
                // reproduced exactly and rounding stays symmetric.
                if tau <= 0.5 * dt {
                    let p0 = self.p[j];
                    for c in 0..3 {
                        out[c] = p0[c]
                            + v0[c] * tau
                            + (v1[c] - v0[c]) * tau * tau / (2.0 * dt)
                            + r[c] * tau / dt;
                    }
                } else {
                    let p1 = self.p[j + 1];
                    let s = dt - tau;
                    for c in 0..3 {
                        out[c] = p1[c] - v1[c] * s + (v1[c] - v0[c]) * s * s / (2.0 * dt)
                            - r[c] * s / dt;
                    }
                }
                out
            }
        }
    }

    /// Π'(t): the leader's velocity (m/s), the exact derivative of
    /// [`Leader::position`]. Equal to the waypoint velocities at the
    /// waypoints when the waypoints satisfy the MILP's kinematics.
    pub fn velocity(&self, t: f64) -> [f64; 3] {
        match self.span(t) {
            Span::Before(_) => self.v[0],
            Span::After(_) => self.v[self.p.len() - 1],
            Span::Inside(j, tau) => self.interval_velocity(j, tau / self.dt),
        }
    }

    /// Velocity in interval j at fraction `s` ∈ [0, 1] of it.
    fn interval_velocity(&self, j: usize, s: f64) -> [f64; 3] {
        let (v0, v1, r) = (self.v[j], self.v[j + 1], self.residual(j));
        let dt = self.dt;
        [
            v0[0] + (v1[0] - v0[0]) * s + r[0] / dt,
            v0[1] + (v1[1] - v0[1]) * s + r[1] / dt,
            v0[2] + (v1[2] - v0[2]) * s + r[2] / dt,
        ]
    }

    /// θ(t): the leader's heading (rad, ENU, 0 = east, counter-clockwise),
    /// atan2(v_y, v_x) of the interpolated velocity.
    ///
    /// When the horizontal speed is below [`MIN_HEADING_SPEED`] the direction
    /// of travel is undefined; the heading is then the last valid one: that
    /// of the latest waypoint at or before `t` whose horizontal speed is at
    /// least the threshold. If there is none (the leader starts at rest), the
    /// first valid waypoint after `t`; if the leader never moves horizontally,
    /// [`DEFAULT_HEADING`]. Slowing to a stop therefore keeps the approach
    /// direction, and a start from rest faces the first direction of motion.
    pub fn heading(&self, t: f64) -> f64 {
        let v = self.velocity(t);
        if let Some(theta) = heading_of(v) {
            return theta;
        }
        let n = self.p.len();
        let at_or_before = match self.span(t) {
            Span::Before(_) => None,
            Span::Inside(j, _) => Some(j),
            Span::After(_) => Some(n - 1),
        };
        if let Some(j) = at_or_before {
            if let Some(theta) = self.v[..=j].iter().rev().find_map(|&v| heading_of(v)) {
                return theta;
            }
        }
        let from = at_or_before.map_or(0, |j| j + 1);
        self.v[from..]
            .iter()
            .find_map(|&v| heading_of(v))
            .unwrap_or(DEFAULT_HEADING)
    }

    /// The leader's mean speed (m/s) from the start to waypoint
    /// `arrival_index` (0-based): the length of the waypoint polyline p_0 …
    /// p_arrival (3D) divided by the arrival time `arrival_index`·dt. This is
    /// the default reference speed v_ref of the Frenet map.
    ///
    /// `None` when `arrival_index` is 0 or past the last waypoint, or when the
    /// leader does not move before it.
    pub fn mean_speed(&self, arrival_index: usize) -> Option<f64> {
        if arrival_index == 0 || arrival_index >= self.p.len() {
            return None;
        }
        let length: f64 = self.p[..=arrival_index]
            .windows(2)
            .map(|w| distance_3d(w[0], w[1]))
            .sum();
        let speed = length / (arrival_index as f64 * self.dt);
        (speed > 0.0).then_some(speed)
    }

    /// The smallest and largest speed (m/s) of the interpolated trajectory
    /// over all time (extrapolation included). The minimum is exact within
    /// each interval, where the velocity moves on a straight line: it is that
    /// line segment's distance from the origin.
    pub fn speed_range(&self) -> (f64, f64) {
        let mut lo = f64::INFINITY;
        let mut hi: f64 = 0.0;
        for j in 0..self.p.len() - 1 {
            let a = self.interval_velocity(j, 0.0);
            let b = self.interval_velocity(j, 1.0);
            lo = lo.min(point_segment_distance_3d([0.0; 3], a, b));
            hi = hi.max(norm(a)).max(norm(b));
        }
        let (first, last) = (norm(self.v[0]), norm(self.v[self.p.len() - 1]));
        (lo.min(first).min(last), hi.max(first).max(last))
    }
}

fn heading_of(v: [f64; 3]) -> Option<f64> {
    let speed = sqrt(v[0] * v[0] + v[1] * v[1]);
    (speed >= MIN_HEADING_SPEED).then(|| atan2(v[1], v[0]))
}

/// Why a Frenet map cannot be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrenetError {
    /// The reference speed is not a finite number greater than zero.
    InvalidReferenceSpeed,
}

impl fmt::Display for FrenetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::InvalidReferenceSpeed => {
                write!(f, "Frenet reference speed must be finite and > 0")
            }
        }
    }
}

impl core::error::Error for FrenetError {}

/// The local frame of the leader's path at one delayed time: where Ψ(h, l, t)
/// lands for every h at a fixed (l, t).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrenetFrame {
    /// The delayed time t − l/v_ref (s).
    pub time: f64,
    /// Π(time): the point with h = 0 (m).
    pub origin: [f64; 3],
    /// θ(time) (rad).
    pub heading: f64,
    /// Unit horizontal direction of travel [cos θ, sin θ, 0].
    pub tangent: [f64; 3],
    /// Unit horizontal left normal [−sin θ, cos θ, 0]: the direction of +h.
    pub normal: [f64; 3],
}

impl FrenetFrame {
    /// The Cartesian point at lateral offset `h` (m) in this frame.
    pub fn point(&self, h: f64) -> [f64; 3] {
        axpy(self.origin, h, self.normal)
    }

    /// Signed lateral offset (m) of a Cartesian point from this frame's
    /// origin, along the left normal (the h that `point` inverts).
    pub fn lateral_offset(&self, p: [f64; 3]) -> f64 {
        (p[0] - self.origin[0]) * self.normal[0] + (p[1] - self.origin[1]) * self.normal[1]
    }
}

/// The Frenet map Ψ: formation slots (h, l) at time t to Cartesian points.
///
/// h (m) is positive to the left of the leader's direction of travel; l (m)
/// is the distance behind the leader, turned into the time delay l/v_ref.
#[derive(Debug, Clone, Copy)]
pub struct FrenetMap<'a> {
    leader: Leader<'a>,
    v_ref: f64,
}

impl<'a> FrenetMap<'a> {
    /// A map over `leader` with reference speed `v_ref` (m/s), usually
    /// [`Leader::mean_speed`] at the arrival waypoint.
    pub fn new(leader: Leader<'a>, v_ref: f64) -> Result<Self, FrenetError> {
        if !(v_ref.is_finite() && v_ref > 0.0) {
            return Err(FrenetError::InvalidReferenceSpeed);
        }
        Ok(Self { leader, v_ref })
    }

    /// The leader trajectory.
    pub fn leader(&self) -> &Leader<'a> {
        &self.leader
    }

    /// The reference speed (m/s).
    pub fn v_ref(&self) -> f64 {
        self.v_ref
    }

    /// The frame at longitudinal offset `l` (m) and time `t` (s).
    pub fn frame(&self, l: f64, t: f64) -> FrenetFrame {
        let time = t - l / self.v_ref;
        let heading = self.leader.heading(time);
        let (s, c) = (sin(heading), cos(heading));
        FrenetFrame {
            time,
            origin: self.leader.position(time),
            heading,
            tangent: [c, s, 0.0],
            normal: [-s, c, 0.0],
        }
    }

    /// Ψ(h, l, t) = Π(t − l/v_ref) + h·[−sin θ, cos θ, 0], θ = θ(t − l/v_ref).
    pub fn psi(&self, h: f64, l: f64, t: f64) -> [f64; 3] {
        self.frame(l, t).point(h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|c| (a[c] - b[c]).abs() <= tol)
    }

    /// A leader that follows the MILP's kinematics exactly: accelerations a_i
    /// per interval, p integrated with the trapezoid rule.
    fn integrate(
        p0: [f64; 3],
        v0: [f64; 3],
        acc: &[[f64; 3]],
        dt: f64,
    ) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let mut p = vec![p0];
        let mut v = vec![v0];
        for a in acc {
            let (pl, vl) = (*p.last().unwrap(), *v.last().unwrap());
            let vn = [vl[0] + a[0] * dt, vl[1] + a[1] * dt, vl[2] + a[2] * dt];
            let pn = [
                pl[0] + (vl[0] + vn[0]) * dt / 2.0,
                pl[1] + (vl[1] + vn[1]) * dt / 2.0,
                pl[2] + (vl[2] + vn[2]) * dt / 2.0,
            ];
            p.push(pn);
            v.push(vn);
        }
        (p, v)
    }

    fn turning_leader() -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let acc: Vec<[f64; 3]> = (0..30)
            .map(|i| {
                let phase = i as f64 * 0.3;
                [0.4 * cos(phase), -0.3 * sin(phase), 0.05]
            })
            .collect();
        integrate([1.0, -2.0, 2.0], [0.0, 3.5, 0.0], &acc, 0.4)
    }

    #[test]
    fn rejects_bad_waypoints() {
        let p = [[0.0; 3]; 3];
        let v = [[0.0; 3]; 2];
        assert_eq!(
            Leader::new(&p, &v, 0.4).unwrap_err(),
            LeaderError::LengthMismatch {
                positions: 3,
                velocities: 2
            }
        );
        assert_eq!(
            Leader::new(&p[..1], &v[..1], 0.4).unwrap_err(),
            LeaderError::TooFewWaypoints { len: 1 }
        );
        assert_eq!(
            Leader::new(&p[..2], &v, 0.0).unwrap_err(),
            LeaderError::InvalidTimeStep
        );
        assert_eq!(
            Leader::new(&p[..2], &v, f64::NAN).unwrap_err(),
            LeaderError::InvalidTimeStep
        );
        let bad = [[0.0; 3], [0.0, f64::INFINITY, 0.0]];
        assert_eq!(
            Leader::new(&p[..2], &bad, 0.4).unwrap_err(),
            LeaderError::NonFinite { index: 1 }
        );
        let leader = Leader::new(&p[..2], &v, 0.4).unwrap();
        assert_eq!(
            FrenetMap::new(leader, 0.0).unwrap_err(),
            FrenetError::InvalidReferenceSpeed
        );
        assert!(FrenetMap::new(leader, f64::INFINITY).is_err());
    }

    #[test]
    fn psi_reproduces_waypoints_on_the_leader() {
        let (p, v) = turning_leader();
        let leader = Leader::new(&p, &v, 0.4).unwrap();
        let map = FrenetMap::new(leader, leader.mean_speed(p.len() - 1).unwrap()).unwrap();
        for (i, (pi, vi)) in p.iter().zip(&v).enumerate() {
            let t = i as f64 * 0.4;
            assert!(close(map.psi(0.0, 0.0, t), *pi, 1e-12), "waypoint {i}");
            assert!(close(leader.velocity(t), *vi, 1e-12), "velocity {i}");
        }
    }

    #[test]
    fn interpolation_is_the_kinematic_quadratic() {
        // Within an interval the velocity is linear, so the midpoint position
        // is p_i + (3 v_i + v_{i+1})·dt/8 — Simpson's rule on the velocity.
        let (p, v) = turning_leader();
        let leader = Leader::new(&p, &v, 0.4).unwrap();
        for i in 0..p.len() - 1 {
            let t = (i as f64 + 0.5) * 0.4;
            let expect = [0, 1, 2].map(|c| p[i][c] + (3.0 * v[i][c] + v[i + 1][c]) * 0.4 / 8.0);
            assert!(close(leader.position(t), expect, 1e-12), "interval {i}");
            let vmid = [0, 1, 2].map(|c| (v[i][c] + v[i + 1][c]) / 2.0);
            assert!(close(leader.velocity(t), vmid, 1e-12));
        }
        // Continuity across every waypoint.
        for i in 1..p.len() - 1 {
            let t = i as f64 * 0.4;
            assert!(close(
                leader.position(t - 1e-9),
                leader.position(t + 1e-9),
                1e-8
            ));
        }
    }

    #[test]
    fn lateral_offset_is_perpendicular_with_length_h() {
        let (p, v) = turning_leader();
        let leader = Leader::new(&p, &v, 0.4).unwrap();
        let map = FrenetMap::new(leader, 3.0).unwrap();
        for k in 0..40 {
            let t = k as f64 * 0.31;
            let l = (k % 5) as f64 * 0.7;
            let h = -2.0 + (k % 7) as f64 * 0.6;
            let base = map.psi(0.0, l, t);
            let q = map.psi(h, l, t);
            let off = [q[0] - base[0], q[1] - base[1], q[2] - base[2]];
            assert!((norm(off) - h.abs()).abs() < 1e-12);
            assert_eq!(off[2], 0.0);
            // Perpendicular to the leader's horizontal velocity at t − l/v_ref,
            // and to the left for h > 0.
            let vel = leader.velocity(t - l / 3.0);
            let dot = off[0] * vel[0] + off[1] * vel[1];
            let cross = vel[0] * off[1] - vel[1] * off[0];
            assert!(dot.abs() < 1e-12 * norm(vel).max(1.0), "dot {dot}");
            assert!(cross * h >= 0.0);
            assert!((map.frame(l, t).lateral_offset(q) - h).abs() < 1e-12);
        }
    }

    #[test]
    fn straight_leader_gives_exact_points() {
        // Flying north at 2 m/s: heading π/2, left is west (−x).
        let p: Vec<[f64; 3]> = (0..11).map(|i| [5.0, 2.0 * i as f64, 3.0]).collect();
        let v = vec![[0.0, 2.0, 0.0]; 11];
        let leader = Leader::new(&p, &v, 1.0).unwrap();
        assert_eq!(leader.mean_speed(10), Some(2.0));
        let map = FrenetMap::new(leader, 2.0).unwrap();
        let q = map.psi(1.5, 4.0, 6.0); // delayed to t = 4 s: y = 8
        assert!(close(q, [3.5, 8.0, 3.0], 1e-12), "{q:?}");
        let q = map.psi(-1.0, 1.0, 2.25); // t' = 1.75 s: y = 3.5, right = east
        assert!(close(q, [6.0, 3.5, 3.0], 1e-12), "{q:?}");
        assert!((leader.heading(3.3) - core::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert_eq!(leader.speed_range(), (2.0, 2.0));
    }

    #[test]
    fn extrapolates_linearly_outside_the_plan() {
        let (p, v) = turning_leader();
        let leader = Leader::new(&p, &v, 0.4).unwrap();
        let n = p.len() - 1;
        let end = leader.duration();
        assert!(close(
            leader.position(-2.0),
            [p[0][0], p[0][1] - 7.0, p[0][2]],
            1e-12
        ));
        let later = leader.position(end + 1.5);
        let expect = [0, 1, 2].map(|c| p[n][c] + 1.5 * v[n][c]);
        assert!(close(later, expect, 1e-12));
        assert_eq!(leader.velocity(end + 3.0), v[n]);
        assert_eq!(leader.velocity(-3.0), v[0]);
        // A drone far behind at the start sits behind the start point.
        let map = FrenetMap::new(leader, 3.5).unwrap();
        assert!(close(
            map.psi(0.0, 3.5, 0.0),
            [p[0][0], p[0][1] - 3.5, p[0][2]],
            1e-12
        ));
    }

    #[test]
    fn slow_and_stopped_leader_keeps_a_heading() {
        // East at 1 m/s, decelerating to a stop at waypoint 2, waiting, then
        // leaving north.
        let v = [
            [1.0, 0.0, 0.0],
            [0.5, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [0.0, 0.5, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let (p, _) = {
            let mut p = vec![[0.0; 3]];
            for j in 0..5 {
                let l = p[j];
                p.push([0, 1, 2].map(|c| l[c] + (v[j][c] + v[j + 1][c]) / 2.0));
            }
            (p, ())
        };
        let leader = Leader::new(&p, &v, 1.0).unwrap();
        let east = 0.0;
        let north = core::f64::consts::FRAC_PI_2;
        assert_eq!(leader.heading(0.5), east);
        assert_eq!(leader.heading(2.0), east, "stopped: last valid heading");
        assert_eq!(leader.heading(2.7), east, "still stopped");
        assert_eq!(leader.heading(3.0), east, "departure instant, speed 0");
        assert_eq!(leader.heading(3.5), north, "moving again");
        // Ψ at the stop stays finite and offset to the north (left of east).
        let map = FrenetMap::new(leader, 0.5).unwrap();
        let q = map.psi(1.0, 0.0, 2.5);
        assert!(close(q, [p[2][0], p[2][1] + 1.0, 0.0], 1e-12), "{q:?}");
        // The slowest speed is zero, the fastest 1 m/s.
        assert_eq!(leader.speed_range(), (0.0, 1.0));

        // Starting from rest: face the first direction of motion.
        let v0 = [[0.0; 3], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0]];
        let p0 = [[0.0; 3], [0.0, -0.5, 0.0], [0.0, -1.5, 0.0]];
        let l0 = Leader::new(&p0, &v0, 1.0).unwrap();
        assert_eq!(l0.heading(-1.0), -north);
        assert_eq!(l0.heading(0.0), -north);
        // Never moving horizontally (a vertical climb): the default.
        let vz = [[0.0, 0.0, 1.0]; 2];
        let pz = [[0.0; 3], [0.0, 0.0, 1.0]];
        let lz = Leader::new(&pz, &vz, 1.0).unwrap();
        assert_eq!(lz.heading(0.5), DEFAULT_HEADING);
        assert_eq!(lz.mean_speed(1), Some(1.0));
        let still = [[0.0; 3]; 2];
        assert_eq!(
            Leader::new(&still, &still, 1.0).unwrap().mean_speed(1),
            None
        );
    }

    #[test]
    fn reversal_uses_the_last_heading_at_the_turning_point() {
        let v = [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]];
        let p = [[0.0; 3], [0.0; 3]];
        let leader = Leader::new(&p, &v, 2.0).unwrap();
        assert_eq!(leader.heading(0.5), 0.0);
        assert_eq!(leader.heading(1.0), 0.0, "zero speed mid-interval");
        assert!((leader.heading(1.5) - core::f64::consts::PI).abs() < 1e-15);
    }

    #[test]
    fn inconsistent_waypoints_are_still_interpolated_through() {
        // Velocities that do not match the positions (a solver's tolerance,
        // exaggerated): the residual term keeps both waypoints exact.
        let p = [[0.0; 3], [1.0, 0.2, 0.0]];
        let v = [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
        let leader = Leader::new(&p, &v, 1.0).unwrap();
        assert!(close(leader.position(0.0), p[0], 0.0));
        assert!(close(leader.position(1.0), p[1], 1e-15));
        let mid = leader.position(0.5);
        assert!((mid[1] - 0.1).abs() < 1e-15);
    }
}
