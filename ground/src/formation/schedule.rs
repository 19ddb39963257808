//! The formation schedule: each drone's slot G_k,i at every leader waypoint.
//!
//! At waypoint i (time t_i = i·dt) a drone with longitudinal offset l sits
//! at the leader's position of time t_i − l/v_ref, so the formation covers
//! the stretch of path flown between t_i − l_hi/v_ref and t_i − l_lo/v_ref
//! (l_lo ≤ 0 ≤ l_hi: the extent of all slots and narrowest-point slots).
//! The drones also fly on towards the next waypoint's stretch while they
//! converge on the slots, so the window is widened by `margin_steps` whole
//! steps on both sides. d_i,safe is the smallest corridor radius of the
//! waypoints in that window (rounded outwards to whole waypoints; times
//! before the start or after the end use the first or last waypoint).
//! Then every drone sits at the same progress σ_i along its segment E_k
//! ([`shared_progress`](onboard::geometry::shared_progress)): the least σ at
//! which every drone fits ±d_i,safe, 0 while the whole formation fits. The
//! formation thus narrows before the tight part reaches its front and
//! widens only after it has left its rear, and the drones move in step,
//! which the assignment-based change needs (see `capt`).

use std::fmt;

use onboard::frenet::FrenetMap;
use onboard::geometry::{progress_step_limit, ramp_progress, shared_progress, slot_at_progress};

use super::problem::TOLERANCE;

/// Whole time steps added to both ends of each waypoint's window.
pub const DEFAULT_MARGIN_STEPS: usize = 1;

/// The schedule: per waypoint, the lateral limit and every drone's slot.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// d_i,safe per waypoint (m).
    pub d_i_safe: Vec<f64>,
    /// G_k,i = [h, l] (m): `waypoint_slots[i][k]`.
    pub waypoint_slots: Vec<Vec<[f64; 2]>>,
    /// σ_i ∈ [0, 1], the progress along E_k shared by every drone.
    pub progress: Vec<f64>,
}

/// Why a schedule cannot be made.
#[derive(Debug, Clone, PartialEq)]
pub enum ScheduleError {
    /// Not one corridor radius per leader waypoint.
    RadiusCount {
        /// Leader waypoints.
        expected: usize,
        /// Radii given.
        got: usize,
    },
    /// A corridor radius is negative or not finite.
    BadRadius {
        /// The waypoint (0-based).
        waypoint: usize,
        /// Its radius.
        value: f64,
    },
    /// Not one narrowest-point slot per slot.
    SlotCount {
        /// Slots.
        slots: usize,
        /// Narrowest-point slots.
        narrowest: usize,
    },
    /// A scheduled slot does not fit its waypoint's lateral limit (the
    /// narrowest-point formation is wider than the corridor somewhere).
    OutsideCorridor {
        /// The waypoint (0-based).
        waypoint: usize,
        /// The drone (0-based).
        drone: usize,
        /// Its lateral offset (m).
        h: f64,
        /// The waypoint's limit (m).
        d_i_safe: f64,
    },
}

impl fmt::Display for ScheduleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::RadiusCount { expected, got } => {
                write!(f, "{got} corridor radii for {expected} leader waypoints")
            }
            Self::BadRadius { waypoint, value } => write!(
                f,
                "corridor radius at waypoint {waypoint} is {value}: must be finite and ≥ 0"
            ),
            Self::SlotCount { slots, narrowest } => {
                write!(f, "{narrowest} narrowest-point slots for {slots} slots")
            }
            Self::OutsideCorridor {
                waypoint,
                drone,
                h,
                d_i_safe,
            } => write!(
                f,
                "waypoint {waypoint}: drone {drone} would fly at |h| = {:.4} m but the corridor \
                 allows only {d_i_safe:.4} m there",
                h.abs()
            ),
        }
    }
}

impl std::error::Error for ScheduleError {}

/// The longitudinal extent [l_lo, l_hi] (m) of a formation: every slot and
/// narrowest-point slot, and the leader (l = 0).
pub fn longitudinal_extent(slots: &[[f64; 2]], narrowest: &[[f64; 2]]) -> (f64, f64) {
    slots
        .iter()
        .chain(narrowest)
        .fold((0.0, 0.0), |(lo, hi), s| {
            (f64::min(lo, s[1]), f64::max(hi, s[1]))
        })
}

/// d_i,safe for every waypoint of `map`'s leader (see the module doc).
pub fn lateral_limits(
    map: &FrenetMap<'_>,
    corridor_radius: &[f64],
    extent: (f64, f64),
    margin_steps: usize,
) -> Result<Vec<f64>, ScheduleError> {
    let n = map.leader().waypoint_count();
    if corridor_radius.len() != n {
        return Err(ScheduleError::RadiusCount {
            expected: n,
            got: corridor_radius.len(),
        });
    }
    if let Some((waypoint, &value)) = corridor_radius
        .iter()
        .enumerate()
        .find(|(_, r)| !(r.is_finite() && **r >= 0.0))
    {
        return Err(ScheduleError::BadRadius { waypoint, value });
    }
    // The window in units of steps, relative to the waypoint.
    let step_distance = map.v_ref() * map.leader().dt();
    let back = (extent.1 / step_distance - 1e-9).ceil() + margin_steps as f64;
    let ahead = (-extent.0 / step_distance - 1e-9).ceil() + margin_steps as f64;
    let last = (n - 1) as f64;
    Ok((0..n)
        .map(|i| {
            let lo = (i as f64 - back).clamp(0.0, last) as usize;
            let hi = (i as f64 + ahead).clamp(0.0, last) as usize;
            corridor_radius[lo..=hi]
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min)
        })
        .collect())
}

/// The schedule of `slots` (S_k) towards `narrowest` (G_k,min) along
/// `map`'s leader, given one corridor radius per waypoint; checked so that
/// every G_k,i fits its d_i,safe. The progress is ramped
/// ([`ramp_progress`]) so that no drone moves relative to the formation
/// faster than [`CHANGE_SPEED_SHARE`](onboard::geometry::CHANGE_SPEED_SHARE)
/// of `v_max` (infinite: no ramp), exactly as the onboard QP builder does.
pub fn schedule(
    map: &FrenetMap<'_>,
    corridor_radius: &[f64],
    slots: &[[f64; 2]],
    narrowest: &[[f64; 2]],
    margin_steps: usize,
    v_max: f64,
) -> Result<Schedule, ScheduleError> {
    if slots.len() != narrowest.len() {
        return Err(ScheduleError::SlotCount {
            slots: slots.len(),
            narrowest: narrowest.len(),
        });
    }
    let extent = longitudinal_extent(slots, narrowest);
    let d_i_safe = lateral_limits(map, corridor_radius, extent, margin_steps)?;
    let segments: Vec<[f64; 4]> = slots
        .iter()
        .zip(narrowest)
        .map(|(s, g)| [s[0], s[1], g[0], g[1]])
        .collect();
    let mut progress: Vec<f64> = d_i_safe
        .iter()
        .map(|&d| shared_progress(&segments, d))
        .collect();
    ramp_progress(
        &mut progress,
        progress_step_limit(&segments, map.leader().dt(), v_max),
    );
    let mut waypoint_slots = Vec::with_capacity(d_i_safe.len());
    for (waypoint, (&d, &sigma)) in d_i_safe.iter().zip(&progress).enumerate() {
        let row: Vec<[f64; 2]> = slots
            .iter()
            .zip(narrowest)
            .map(|(s, g)| slot_at_progress(*s, *g, sigma))
            .collect();
        if let Some((drone, g)) = row
            .iter()
            .enumerate()
            .find(|(_, g)| g[0].abs() > d + TOLERANCE)
        {
            return Err(ScheduleError::OutsideCorridor {
                waypoint,
                drone,
                h: g[0],
                d_i_safe: d,
            });
        }
        waypoint_slots.push(row);
    }
    Ok(Schedule {
        d_i_safe,
        waypoint_slots,
        progress,
    })
}

/// Ψ(G_k,i) at t_i = i·dt: the Cartesian target of every drone at every
/// waypoint, `[waypoint][drone]` → [x, y, z] (m).
pub fn cartesian_slots(
    map: &FrenetMap<'_>,
    waypoint_slots: &[Vec<[f64; 2]>],
) -> Vec<Vec<[f64; 3]>> {
    let dt = map.leader().dt();
    waypoint_slots
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let t = i as f64 * dt;
            row.iter().map(|g| map.psi(g[0], g[1], t)).collect()
        })
        .collect()
}
