//! The per-drone plan as the receiver holds it once reassembled, and the
//! checks a plan must pass before anyone may fly it.
//!
//! [`DronePlan`] is a fixed-capacity structure (no heap): arrays are sized by
//! [`MAX_WAYPOINTS`] and [`MAX_DRONES`], and only the first `n_waypoints` /
//! `n_drones` entries are meaningful. Positions are ENU metres, formation
//! coordinates are the Frenet pair `(h, l)` (lateral, longitudinal). All wire
//! floats are `f32`.
//!
//! The plan also defines its *word layout*: the order in which its arrays are
//! flattened into `f32` words for the chunked uplink (see [`crate::uplink`]).

use serde::{Deserialize, Serialize};

use crate::capacity::{Capacity, BUILD, MAX_DRONES, MAX_WAYPOINTS};

/// Parameters of the onboard trajectory QP and of the time reallocation.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Default,
    Serialize,
    Deserialize,
    postcard::experimental::max_size::MaxSize,
)]
pub struct QpParams {
    /// Speed limit v_max, m/s. Must be > 0.
    pub v_max: f32,
    /// Acceleration limit a_max, m/s². Must be > 0.
    pub a_max: f32,
    /// Weight of formation tracking (λ_o). Must be ≥ 0.
    pub track_weight: f32,
    /// Weight of smoothness, second differences (λ_as). Must be ≥ 0.
    pub smooth_weight: f32,
    /// Weight of the speed slack δ (λ_vr). Must be ≥ 0.
    pub speed_slack_weight: f32,
    /// Weight of the acceleration slack ε (λ_ar). Must be ≥ 0.
    pub accel_slack_weight: f32,
    /// Minimum separation the QP keeps between drones, m: c_d, or c_d + 2·b
    /// with a tracking budget b. Must be ≥ 0.
    pub min_separation: f32,
    /// Radius reserved around each drone, m: r_u, or r_u + b with a
    /// tracking budget, so that the monitor's trip threshold
    /// `min_separation − 2·radius` stays c_d − 2·r_u. Must be ≥ 0.
    pub radius: f32,
    /// Reference speed v_ref used by the Frenet-to-Cartesian mapping, m/s. Must be > 0.
    pub v_ref: f32,
    /// Interval stretch factor of the time reallocation (k_e). Must be ≥ 1.
    pub stretch_factor: f32,
    /// Upper bound on negotiation rounds.
    pub max_rounds: u16,
}

/// One drone's complete plan, as uplinked by the ground and reassembled by
/// [`crate::uplink::PlanAssembler`].
///
/// Shapes (N = `n_waypoints`, M = `n_drones`; entries past N / M are unused
/// and zero in an assembled plan).
#[derive(Debug, Clone, PartialEq)]
pub struct DronePlan {
    /// Plan identifier chosen by the ground; 0 is reserved for "no plan".
    pub plan_id: u32,
    /// This drone's index k in the formation, `< n_drones`.
    pub drone_index: u8,
    /// Number of drones M, `1..=MAX_DRONES`.
    pub n_drones: u8,
    /// Number of waypoints N, `2..=MAX_WAYPOINTS`.
    pub n_waypoints: u16,
    /// Nominal time step t_s between waypoints, s. Must be > 0.
    pub dt: f32,
    /// Onboard QP and negotiation parameters.
    pub params: QpParams,
    /// This drone's start position, ENU m.
    pub start: [f32; 3],
    /// Virtual-leader positions P_i, ENU m. N × 3.
    pub leader_p: [[f32; 3]; MAX_WAYPOINTS],
    /// Virtual-leader velocities U_i, m/s. N × 3.
    pub leader_v: [[f32; 3]; MAX_WAYPOINTS],
    /// Lateral safety margin d_i,safe per waypoint, m (≥ 0). N.
    pub corridor: [f32; MAX_WAYPOINTS],
    /// Every drone's transformation segment E_k: `[S_h, S_l, G_min_h, G_min_l]`. M × 4.
    pub segments: [[f32; 4]; MAX_DRONES],
}

impl DronePlan {
    /// An all-zero plan (invalid until filled in: plan id 0, no waypoints).
    pub const fn zeroed() -> Self {
        DronePlan {
            plan_id: 0,
            drone_index: 0,
            n_drones: 0,
            n_waypoints: 0,
            dt: 0.0,
            params: QpParams {
                v_max: 0.0,
                a_max: 0.0,
                track_weight: 0.0,
                smooth_weight: 0.0,
                speed_slack_weight: 0.0,
                accel_slack_weight: 0.0,
                min_separation: 0.0,
                radius: 0.0,
                v_ref: 0.0,
                stretch_factor: 0.0,
                max_rounds: 0,
            },
            start: [0.0; 3],
            leader_p: [[0.0; 3]; MAX_WAYPOINTS],
            leader_v: [[0.0; 3]; MAX_WAYPOINTS],
            corridor: [0.0; MAX_WAYPOINTS],
            segments: [[0.0; 4]; MAX_DRONES],
        }
    }

    /// Number of waypoints as a `usize`.
    pub fn waypoints(&self) -> usize {
        usize::from(self.n_waypoints)
    }

    /// Number of drones as a `usize`.
    pub fn drones(&self) -> usize {
        usize::from(self.n_drones)
    }

    /// Checks the counts that the word layout depends on: plan id, number of
    /// waypoints and drones, and the drone index.
    pub fn check_dimensions(&self) -> Result<(), PlanError> {
        check_dimensions(
            self.plan_id,
            self.n_waypoints,
            self.n_drones,
            self.drone_index,
            BUILD,
        )
    }

    /// Full validation: [`check_dimensions`](Self::check_dimensions), every used
    /// value finite, and the documented ranges (dt > 0, limits > 0, weights,
    /// distances and corridor radii ≥ 0, stretch factor ≥ 1).
    pub fn validate(&self) -> Result<(), PlanError> {
        self.check_dimensions()?;
        let n = self.waypoints();
        let m = self.drones();
        positive(self.dt, PlanField::Dt)?;
        let p = &self.params;
        positive(p.v_max, PlanField::VMax)?;
        positive(p.a_max, PlanField::AMax)?;
        non_negative(p.track_weight, PlanField::TrackWeight)?;
        non_negative(p.smooth_weight, PlanField::SmoothWeight)?;
        non_negative(p.speed_slack_weight, PlanField::SpeedSlackWeight)?;
        non_negative(p.accel_slack_weight, PlanField::AccelSlackWeight)?;
        non_negative(p.min_separation, PlanField::MinSeparation)?;
        non_negative(p.radius, PlanField::Radius)?;
        positive(p.v_ref, PlanField::VRef)?;
        finite(p.stretch_factor, PlanField::StretchFactor)?;
        if p.stretch_factor < 1.0 {
            return Err(PlanError::OutOfRange(PlanField::StretchFactor));
        }
        all_finite(self.start.iter(), PlanField::Start)?;
        all_finite(self.leader_p[..n].iter().flatten(), PlanField::LeaderP)?;
        all_finite(self.leader_v[..n].iter().flatten(), PlanField::LeaderV)?;
        for &d in &self.corridor[..n] {
            non_negative(d, PlanField::Corridor)?;
        }
        all_finite(self.segments[..m].iter().flatten(), PlanField::Segments)?;
        Ok(())
    }
}

impl Default for DronePlan {
    fn default() -> Self {
        Self::zeroed()
    }
}

/// Checks the counts against `capacity` (the build's for a plan in memory,
/// the wire's for a header just received).
pub(crate) fn check_dimensions(
    plan_id: u32,
    n_waypoints: u16,
    n_drones: u8,
    drone_index: u8,
    capacity: Capacity,
) -> Result<(), PlanError> {
    if plan_id == 0 {
        return Err(PlanError::ZeroPlanId);
    }
    if !(2..=capacity.waypoints).contains(&usize::from(n_waypoints)) {
        return Err(PlanError::WaypointCount);
    }
    if !(1..=capacity.drones).contains(&usize::from(n_drones)) {
        return Err(PlanError::DroneCount);
    }
    if drone_index >= n_drones {
        return Err(PlanError::DroneIndex);
    }
    Ok(())
}

fn finite(x: f32, field: PlanField) -> Result<(), PlanError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(PlanError::NonFinite(field))
    }
}

fn positive(x: f32, field: PlanField) -> Result<(), PlanError> {
    finite(x, field)?;
    if x > 0.0 {
        Ok(())
    } else {
        Err(PlanError::OutOfRange(field))
    }
}

fn non_negative(x: f32, field: PlanField) -> Result<(), PlanError> {
    finite(x, field)?;
    if x >= 0.0 {
        Ok(())
    } else {
        Err(PlanError::OutOfRange(field))
    }
}

fn all_finite<'a>(
    mut xs: impl Iterator<Item = &'a f32>,
    field: PlanField,
) -> Result<(), PlanError> {
    if xs.all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(PlanError::NonFinite(field))
    }
}

/// Which part of a plan a [`PlanError`] is about.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    postcard::experimental::max_size::MaxSize,
)]
#[allow(missing_docs)] // names mirror the `DronePlan` / `QpParams` fields
pub enum PlanField {
    Dt,
    VMax,
    AMax,
    TrackWeight,
    SmoothWeight,
    SpeedSlackWeight,
    AccelSlackWeight,
    MinSeparation,
    Radius,
    VRef,
    StretchFactor,
    Start,
    LeaderP,
    LeaderV,
    Corridor,
    Segments,
}

/// Why a plan is not acceptable. Sent back to the ground in a rejecting
/// [`crate::messages::PlanAck`], so it is part of the wire format.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    postcard::experimental::max_size::MaxSize,
)]
pub enum PlanError {
    /// Plan id 0 is reserved for "no plan".
    ZeroPlanId,
    /// `n_waypoints` not in `2..=MAX_WAYPOINTS` (a plan in memory) or
    /// `2..=WIRE.waypoints` (a header; a larger plan that the wire can
    /// carry is refused with `Refusal::Capacity` instead).
    WaypointCount,
    /// `n_drones` not in `1..=MAX_DRONES` (a plan in memory) or
    /// `1..=WIRE.drones` (a header).
    DroneCount,
    /// `drone_index >= n_drones`.
    DroneIndex,
    /// A value is NaN or infinite.
    NonFinite(PlanField),
    /// A finite value outside its documented range.
    OutOfRange(PlanField),
    /// The chunks do not match the content digest announced in the header.
    ContentMismatch,
}

impl core::fmt::Display for PlanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PlanError::ZeroPlanId => f.write_str("plan id 0 is reserved"),
            PlanError::WaypointCount => write!(f, "number of waypoints not in 2..={MAX_WAYPOINTS}"),
            PlanError::DroneCount => write!(f, "number of drones not in 1..={MAX_DRONES}"),
            PlanError::DroneIndex => f.write_str("drone index not below number of drones"),
            PlanError::NonFinite(field) => write!(f, "non-finite value in {field:?}"),
            PlanError::OutOfRange(field) => write!(f, "value out of range in {field:?}"),
            PlanError::ContentMismatch => {
                f.write_str("plan chunks do not match the header's digest")
            }
        }
    }
}

impl core::error::Error for PlanError {}

// ---------------------------------------------------------------------------
// Word layout (wire format of the chunked uplink)
// ---------------------------------------------------------------------------

pub use crate::capacity::{word_count, WORDS_PER_DRONE, WORDS_PER_WAYPOINT};

/// Largest number of `f32` words a plan flattens into.
pub const MAX_PLAN_WORDS: usize = WORDS_PER_WAYPOINT * MAX_WAYPOINTS + WORDS_PER_DRONE * MAX_DRONES;

/// Where word `w` lives. The sections follow each other in this order, each
/// row-major: leader_p (N×3), leader_v (N×3), corridor (N), segments (M×4).
fn locate(n: usize, m: usize, w: usize) -> Option<(Section, usize, usize)> {
    let mut rest = w;
    for (section, rows, cols) in [
        (Section::LeaderP, n, 3),
        (Section::LeaderV, n, 3),
        (Section::Corridor, n, 1),
        (Section::Segments, m, 4),
    ] {
        let len = rows * cols;
        if rest < len {
            return Some((section, rest / cols, rest % cols));
        }
        rest -= len;
    }
    None
}

#[derive(Clone, Copy)]
enum Section {
    LeaderP,
    LeaderV,
    Corridor,
    Segments,
}

impl DronePlan {
    /// Word `w` of the layout for this plan's N and M, or `None` past the end
    /// (or if the dimensions exceed the capacities).
    pub fn word(&self, w: usize) -> Option<f32> {
        let (n, m) = (self.waypoints(), self.drones());
        if n > MAX_WAYPOINTS || m > MAX_DRONES {
            return None;
        }
        Some(match locate(n, m, w)? {
            (Section::LeaderP, r, c) => self.leader_p[r][c],
            (Section::LeaderV, r, c) => self.leader_v[r][c],
            (Section::Corridor, r, _) => self.corridor[r],
            (Section::Segments, r, c) => self.segments[r][c],
        })
    }

    /// Mutable access to word `w`, as [`word`](Self::word).
    pub fn word_mut(&mut self, w: usize) -> Option<&mut f32> {
        let (n, m) = (self.waypoints(), self.drones());
        if n > MAX_WAYPOINTS || m > MAX_DRONES {
            return None;
        }
        Some(match locate(n, m, w)? {
            (Section::LeaderP, r, c) => &mut self.leader_p[r][c],
            (Section::LeaderV, r, c) => &mut self.leader_v[r][c],
            (Section::Corridor, r, _) => &mut self.corridor[r],
            (Section::Segments, r, c) => &mut self.segments[r][c],
        })
    }

    /// CRC-32 over the little-endian bits of every word in layout order: the
    /// digest the plan header announces and the receiver checks.
    pub fn content_crc(&self) -> u32 {
        let total = word_count(self.waypoints(), self.drones());
        let mut crc = crate::crc::Crc32::new();
        for w in 0..total {
            crc = crc.update_u32(self.word(w).map_or(0, f32::to_bits));
        }
        crc.value()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_visits_every_used_entry_exactly_once() {
        let mut plan = DronePlan::zeroed();
        plan.n_waypoints = 5;
        plan.n_drones = 3;
        let total = word_count(5, 3);
        for w in 0..total {
            *plan.word_mut(w).unwrap() += (w + 1) as f32;
        }
        assert!(plan.word(total).is_none());
        let mut seen = [false; MAX_PLAN_WORDS + 1];
        let used = plan.leader_p[..5]
            .iter()
            .flatten()
            .chain(plan.leader_v[..5].iter().flatten())
            .chain(plan.corridor[..5].iter())
            .chain(plan.segments[..3].iter().flatten());
        for &v in used {
            let k = v as usize;
            assert!(
                k >= 1 && k <= total && !seen[k],
                "word {k} placed twice or never"
            );
            seen[k] = true;
        }
        // Nothing outside the used ranges was touched.
        assert!(plan.leader_p[5..].iter().flatten().all(|&v| v == 0.0));
        assert!(plan.segments[3..].iter().flatten().all(|&v| v == 0.0));
        // Order: first word is leader_p[0].x, last is segments[M-1][3].
        assert_eq!(plan.leader_p[0][0], 1.0);
        assert_eq!(plan.segments[2][3], total as f32);
    }

    #[test]
    fn max_plan_word_count() {
        assert_eq!(
            MAX_PLAN_WORDS,
            WORDS_PER_WAYPOINT * BUILD.waypoints + WORDS_PER_DRONE * BUILD.drones
        );
        assert_eq!(word_count(64, 16), 7 * 64 + 4 * 16);
    }
}
