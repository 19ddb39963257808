//! From one drone's plan data to its [`QpInput`], through the Frenet map.
//!
//! Time frame: waypoint w is at t_w = w·t_s. The target is
//! T_w = Ψ(G_k,w, t_w) with G_k,w from the schedule rule (one shared
//! progress σ_w for all drones, [`shared_progress`]). The lateral strip of waypoint w is centred on the
//! leader point the target is attached to, Π(t_w − l/v_ref), with that
//! point's normal, so the strip constrains exactly the Frenet h of the
//! drone (|h| ≤ d_w,safe) even for drones l metres behind the leader.
//! Altitudes are fixed: z_w is the leader's altitude at the same delayed
//! time (z_0 is the drone's own start altitude).
//!
//! Inter-drone avoidance, per pair (k, k') and waypoint w: both drones map
//! their segments E_k, E_k' (from G_·,w to G_·,min) to Cartesian at t_w,
//! take the closest pair of points a ∈ E_k, b ∈ E_k' (distance D) and use
//! the same separating line, through (a + b)/2 with normal u = (a − b)/D.
//! Drone k keeps u·P ≥ u·(a + b)/2 + ρ and drone k' keeps the mirror
//! image, with ρ = min(c_d, D)/2, so their waypoints are at least min(c_d, D)
//! apart whatever the other drone does within its own QP. ρ ≤ D/2 keeps the
//! own target feasible (it lies on E_k, at least D/2 from the line); with
//! D ≥ c_d nothing is relaxed. Where the segments come closer than c_d (an
//! assignment-based change lets them cross: the drones pass the crossing at
//! different times) the two targets of the waypoint give the line instead,
//! when they are farther apart. D ≈ 0 gives no line: the half-plane is
//! dropped and counted. See docs/method.md.

use core::fmt;

use super::check::{self, Candidate};
use super::problem::{wide, HalfPlane, Lateral, QpInput, Weights, MAX_NEIGHBOURS};
use crate::frenet::{FrenetError, FrenetMap, Leader, LeaderError};
use crate::geometry::{
    closest_points_segment_segment_3d, progress_step_limit, ramp_progress, shared_progress,
    slot_at_progress,
};
use crate::{MAX_DRONES, MAX_WAYPOINTS};

/// Segments closer than this (m) give no separating direction.
pub const MIN_SEPARATING_DISTANCE: f64 = 1e-9;

/// What the half-planes keep beyond c_d (m), for the flown path: the
/// waypoints keep min(c_d + this, D), and between waypoints the drones fly
/// chords and blends that the QP does not see. Two chords whose ends keep
/// c_d dip below it by about L²/(8·c_d) for a relative move L per interval
/// (1.6 mm seen on the 4 × 8 grid, L ≈ 0.11 m); 1 cm covers L up to
/// 0.28 m.
pub const FLOWN_MARGIN: f64 = 0.01;

/// The plan data one drone's QP needs, in f64 (the protocol's `DronePlan`
/// converts field by field).
#[derive(Debug, Clone, Copy)]
pub struct DronePlanView<'a> {
    /// k, this drone's index.
    pub drone_index: usize,
    /// t_s (s).
    pub dt: f64,
    /// v_max (m/s).
    pub v_max: f64,
    /// a_max (m/s²).
    pub a_max: f64,
    /// Objective weights.
    pub weights: Weights,
    /// c_d, the minimum separation between drones (m, centre to centre).
    pub min_separation: f64,
    /// v_ref of the Frenet map (m/s).
    pub v_ref: f64,
    /// This drone's start (m).
    pub start: [f64; 3],
    /// Leader positions p_i (N).
    pub leader_p: &'a [[f64; 3]],
    /// Leader velocities v_i (N).
    pub leader_v: &'a [[f64; 3]],
    /// d_i,safe per waypoint (N).
    pub corridor: &'a [f64],
    /// Every drone's E_k as [S_h, S_l, G_min,h, G_min,l] (n_drones).
    pub segments: &'a [[f64; 4]],
}

/// A protocol [`DronePlan`](protocol::plan::DronePlan) widened to f64: the
/// storage a [`DronePlanView`] borrows (4 KB; build it where it is needed
/// and drop it after the solve).
#[derive(Debug, Clone)]
pub struct PlanF64 {
    /// N.
    pub n_waypoints: usize,
    /// Number of drones.
    pub n_drones: usize,
    /// k.
    pub drone_index: usize,
    /// t_s (s).
    pub dt: f64,
    /// v_max, a_max, c_d, v_ref.
    pub v_max: f64,
    /// a_max (m/s²).
    pub a_max: f64,
    /// c_d (m).
    pub min_separation: f64,
    /// v_ref (m/s).
    pub v_ref: f64,
    /// Objective weights.
    pub weights: Weights,
    /// Start (m).
    pub start: [f64; 3],
    /// Leader positions.
    pub leader_p: [[f64; 3]; MAX_WAYPOINTS],
    /// Leader velocities.
    pub leader_v: [[f64; 3]; MAX_WAYPOINTS],
    /// d_i,safe.
    pub corridor: [f64; MAX_WAYPOINTS],
    /// Every drone's E_k.
    pub segments: [[f64; 4]; MAX_DRONES],
}

impl PlanF64 {
    /// Widens `plan` (counts are checked; values are checked by
    /// [`build_input`]).
    pub fn from_plan(plan: &protocol::plan::DronePlan) -> Result<Self, BuildError> {
        let n = usize::from(plan.n_waypoints);
        let nd = usize::from(plan.n_drones);
        if !(3..=MAX_WAYPOINTS).contains(&n) {
            return Err(BuildError::WaypointCount(n));
        }
        if nd == 0 || nd > MAX_DRONES || usize::from(plan.drone_index) >= nd {
            return Err(BuildError::DroneIndex);
        }
        let w3 = |v: [f32; 3]| [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])];
        let p = &plan.params;
        Ok(Self {
            n_waypoints: n,
            n_drones: nd,
            drone_index: usize::from(plan.drone_index),
            dt: f64::from(plan.dt),
            v_max: f64::from(p.v_max),
            a_max: f64::from(p.a_max),
            min_separation: f64::from(p.min_separation),
            v_ref: f64::from(p.v_ref),
            weights: Weights {
                track: f64::from(p.track_weight),
                smooth: f64::from(p.smooth_weight),
                speed_slack: f64::from(p.speed_slack_weight),
                accel_slack: f64::from(p.accel_slack_weight),
            },
            start: w3(plan.start),
            leader_p: core::array::from_fn(|i| w3(plan.leader_p[i])),
            leader_v: core::array::from_fn(|i| w3(plan.leader_v[i])),
            corridor: core::array::from_fn(|i| f64::from(plan.corridor[i])),
            segments: core::array::from_fn(|d| {
                let e = plan.segments[d];
                [
                    f64::from(e[0]),
                    f64::from(e[1]),
                    f64::from(e[2]),
                    f64::from(e[3]),
                ]
            }),
        })
    }

    /// The view [`build_input`] takes.
    pub fn view(&self) -> DronePlanView<'_> {
        DronePlanView {
            drone_index: self.drone_index,
            dt: self.dt,
            v_max: self.v_max,
            a_max: self.a_max,
            weights: self.weights,
            min_separation: self.min_separation,
            v_ref: self.v_ref,
            start: self.start,
            leader_p: &self.leader_p[..self.n_waypoints],
            leader_v: &self.leader_v[..self.n_waypoints],
            corridor: &self.corridor[..self.n_waypoints],
            segments: &self.segments[..self.n_drones],
        }
    }
}

/// Why a plan could not become a QP input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BuildError {
    /// The leader trajectory is unusable.
    Leader(LeaderError),
    /// The Frenet map is unusable (v_ref).
    Frenet(FrenetError),
    /// N is outside 3..=MAX_WAYPOINTS, or the corridor length differs.
    WaypointCount(usize),
    /// The drone count is 0 or above MAX_DRONES, or the index is outside it.
    DroneIndex,
    /// A scalar or a segment is not finite, or c_d is negative.
    NotFinite,
}

impl fmt::Display for BuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Leader(e) => write!(f, "leader: {e}"),
            Self::Frenet(e) => write!(f, "frenet map: {e}"),
            Self::WaypointCount(n) => write!(f, "{n} waypoints (or corridor length mismatch)"),
            Self::DroneIndex => write!(f, "drone index or drone count out of range"),
            Self::NotFinite => write!(f, "a plan value is not finite (or c_d < 0)"),
        }
    }
}

impl core::error::Error for BuildError {}

/// What the builder had to change or leave out.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BuildReport {
    /// Half-planes kept.
    pub half_planes: usize,
    /// Pairs whose segments are closer than c_d: ρ was reduced to D/2.
    pub relaxed: usize,
    /// Pairs whose segments touch: no half-plane.
    pub degenerate: usize,
    /// Half-planes provably inactive at the optimum (farther from the
    /// target than any optimal waypoint can be), left out.
    pub pruned_inactive: usize,
    /// Half-planes left out because a waypoint had more than
    /// MAX_NEIGHBOURS (the farthest ones go). 0 means nothing is missing.
    pub truncated: usize,
}

/// Fills `out` with drone `view.drone_index`'s QP.
pub fn build_input(view: &DronePlanView<'_>, out: &mut QpInput) -> Result<BuildReport, BuildError> {
    build_input_ranked(view, out, None)
}

/// [`build_input`], keeping at each waypoint w the MAX_NEIGHBOURS
/// half-planes nearest to `rank[w]` (a previous solution's waypoints)
/// instead of nearest to the target: an outer pass that brings in the
/// constraints a first solution violated.
pub fn build_input_ranked(
    view: &DronePlanView<'_>,
    out: &mut QpInput,
    rank: Option<&[[f64; 2]; MAX_WAYPOINTS]>,
) -> Result<BuildReport, BuildError> {
    let n = view.leader_p.len();
    if !(3..=MAX_WAYPOINTS).contains(&n) || view.corridor.len() != n {
        return Err(BuildError::WaypointCount(n));
    }
    let nd = view.segments.len();
    if nd == 0 || nd > MAX_DRONES || view.drone_index >= nd {
        return Err(BuildError::DroneIndex);
    }
    let finite = view.segments.iter().flatten().all(|x| x.is_finite())
        && view.corridor.iter().all(|x| x.is_finite())
        && view.start.iter().all(|x| x.is_finite())
        && view.min_separation.is_finite()
        && view.min_separation >= 0.0;
    if !finite {
        return Err(BuildError::NotFinite);
    }
    let leader = Leader::new(view.leader_p, view.leader_v, view.dt).map_err(BuildError::Leader)?;
    let map = FrenetMap::new(leader, view.v_ref).map_err(BuildError::Frenet)?;
    let k = view.drone_index;
    let sigma = progress_profile(view);

    out.clear();
    out.n_waypoints = n;
    out.dt = view.dt;
    out.v_max = view.v_max;
    out.a_max = view.a_max;
    out.weights = view.weights;
    out.start = [view.start[0], view.start[1]];
    out.altitude[0] = view.start[2];
    for w in 0..n {
        let t = w as f64 * view.dt;
        let (g, _) = slot_at(view, k, sigma[w]);
        let frame = map.frame(g[1], t);
        let p = frame.point(g[0]);
        out.target[w] = [p[0] as f32, p[1] as f32];
        if w > 0 {
            out.altitude[w] = frame.origin[2];
        }
        out.lateral[w] = Lateral {
            point: [frame.origin[0] as f32, frame.origin[1] as f32],
            normal: [frame.normal[0] as f32, frame.normal[1] as f32],
            half_width: view.corridor[w] as f32,
        };
    }

    // Radius around each target that every optimal waypoint stays within:
    // J(optimum) ≤ J(targets with their slacks), and λ_o‖P_w − T_w‖² is at
    // most what that leaves above the objective's lower bound.
    let prune_radius = prune_radius(out);

    let mut report = BuildReport::default();
    for w in 1..n {
        let mut cand = [(0.0, NO_HALF_PLANE); MAX_DRONES];
        let at = rank.map(|r| r[w]);
        let cand = neighbour_half_planes(
            view,
            &map,
            out,
            prune_radius,
            w,
            sigma[w],
            at,
            &mut report,
            &mut cand,
        );
        for (i, (_, h)) in cand.iter().enumerate() {
            if i >= MAX_NEIGHBOURS || out.push_half_plane(*h).is_err() {
                report.truncated += 1;
            } else {
                report.half_planes += 1;
            }
        }
    }
    Ok(report)
}

const NO_HALF_PLANE: HalfPlane = HalfPlane {
    waypoint: 0,
    normal: [1.0, 0.0],
    offset: 0.0,
};

/// σ_w of every waypoint: the least shared progress that fits each
/// waypoint's lateral limit, ramped so the formation changes no faster than
/// [`progress_step_limit`] allows (the ground's schedule does the same).
pub fn progress_profile(view: &DronePlanView<'_>) -> [f64; MAX_WAYPOINTS] {
    let mut sigma = [0.0; MAX_WAYPOINTS];
    let n = view.corridor.len().min(MAX_WAYPOINTS);
    for (s, &d) in sigma.iter_mut().zip(&view.corridor[..n]) {
        *s = shared_progress(view.segments, d);
    }
    let step = progress_step_limit(view.segments, view.dt, view.v_max);
    ramp_progress(&mut sigma[..n], step);
    sigma
}

/// Drone d's slot at shared progress σ, and its narrowest-point slot.
fn slot_at(view: &DronePlanView<'_>, d: usize, sigma: f64) -> ([f64; 2], [f64; 2]) {
    let e = view.segments[d];
    let g_min = [e[2], e[3]];
    (slot_at_progress([e[0], e[1]], g_min, sigma), g_min)
}

/// The inter-drone half-planes of waypoint w that are not provably
/// inactive, nearest first (by the margin of this drone's target, or of
/// `at` if given), in `cand`; what was relaxed, degenerate or pruned is
/// counted in `report`.
#[allow(clippy::too_many_arguments)]
fn neighbour_half_planes<'c>(
    view: &DronePlanView<'_>,
    map: &FrenetMap,
    out: &QpInput,
    prune_radius: f64,
    w: usize,
    sigma: f64,
    at: Option<[f64; 2]>,
    report: &mut BuildReport,
    cand: &'c mut [(f64, HalfPlane); MAX_DRONES],
) -> &'c [(f64, HalfPlane)] {
    let k = view.drone_index;
    let nd = view.segments.len();
    let c_d = view.min_separation;
    let t = w as f64 * view.dt;
    let mut n_cand = 0;
    let (gk, gk_min) = slot_at(view, k, sigma);
    let ek = [map.psi(gk[0], gk[1], t), map.psi(gk_min[0], gk_min[1], t)];
    for other in (0..nd).filter(|&d| d != k) {
        let (go, go_min) = slot_at(view, other, sigma);
        let eo = [map.psi(go[0], go[1], t), map.psi(go_min[0], go_min[1], t)];
        let flat = |p: [f64; 3]| [p[0], p[1], 0.0];
        let (mut a, mut b) =
            closest_points_segment_segment_3d(flat(ek[0]), flat(ek[1]), flat(eo[0]), flat(eo[1]));
        let (mut ux, mut uy) = (a[0] - b[0], a[1] - b[1]);
        let mut dist = libm::sqrt(ux * ux + uy * uy);
        if dist < c_d {
            // Segments of an assignment-based change may cross: the
            // drones pass the crossing at different times, moving in
            // step. Then the line between the two targets of this
            // waypoint separates them (both drones decide alike: the
            // distances are symmetric).
            let (tx, ty) = (ek[0][0] - eo[0][0], ek[0][1] - eo[0][1]);
            let at_targets = libm::sqrt(tx * tx + ty * ty);
            if at_targets > dist {
                (a, b) = (flat(ek[0]), flat(eo[0]));
                (ux, uy, dist) = (tx, ty, at_targets);
            }
        }
        if dist < MIN_SEPARATING_DISTANCE {
            report.degenerate += 1;
            continue;
        }
        if dist < c_d {
            report.relaxed += 1;
        }
        let u = [ux / dist, uy / dist];
        let rho = 0.5 * (c_d + FLOWN_MARGIN).min(dist);
        let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
        let offset = u[0] * mid[0] + u[1] * mid[1] + rho;
        let tw = wide(out.target[w]);
        let margin = u[0] * tw[0] + u[1] * tw[1] - offset;
        if margin > prune_radius {
            report.pruned_inactive += 1;
            continue;
        }
        let key = at.map_or(margin, |p| u[0] * p[0] + u[1] * p[1] - offset);
        cand[n_cand] = (
            key,
            HalfPlane {
                waypoint: w as u8,
                normal: [u[0] as f32, u[1] as f32],
                offset: offset as f32,
            },
        );
        n_cand += 1;
    }
    // Keep the MAX_NEIGHBOURS closest lines (insertion sort, ≤ 15 items).
    let cand = &mut cand[..n_cand];
    for i in 1..cand.len() {
        let mut j = i;
        while j > 0 && cand[j - 1].0 > cand[j].0 {
            cand.swap(j - 1, j);
            j -= 1;
        }
    }
    cand
}

/// How many of the half-planes that [`build_input`] left out (more than
/// MAX_NEIGHBOURS at a waypoint) the waypoints `p` of a solution of `input`
/// violate by more than `tol` (m); `rank` as given to
/// [`build_input_ranked`]. 0 means the solution satisfies the full
/// set of neighbour constraints: the QP with all of them has the same
/// optimum (a relaxation's optimum that is feasible for the full problem
/// is optimal for it).
pub fn violated_dropped(
    view: &DronePlanView<'_>,
    input: &QpInput,
    p: &[[f64; 2]; MAX_WAYPOINTS],
    rank: Option<&[[f64; 2]; MAX_WAYPOINTS]>,
    tol: f64,
) -> Result<usize, BuildError> {
    let leader = Leader::new(view.leader_p, view.leader_v, view.dt).map_err(BuildError::Leader)?;
    let map = FrenetMap::new(leader, view.v_ref).map_err(BuildError::Frenet)?;
    let prune_radius = prune_radius(input);
    let sigma = progress_profile(view);
    let mut report = BuildReport::default();
    let mut violated = 0;
    for w in 1..input.n_waypoints {
        let mut cand = [(0.0, NO_HALF_PLANE); MAX_DRONES];
        let cand = neighbour_half_planes(
            view,
            &map,
            input,
            prune_radius,
            w,
            sigma[w],
            rank.map(|r| r[w]),
            &mut report,
            &mut cand,
        );
        for (_, h) in cand.iter().skip(MAX_NEIGHBOURS) {
            let u = wide(h.normal);
            if u[0] * p[w][0] + u[1] * p[w][1] < f64::from(h.offset) - tol {
                violated += 1;
            }
        }
    }
    Ok(violated)
}

/// Radius R with ‖P_w − T_w‖ ≤ R at the optimum of `inp` for every w
/// (infinite when the argument does not apply: λ_o = 0, or the targets
/// violate their own lateral strips).
pub fn prune_radius(inp: &QpInput) -> f64 {
    let n = inp.n_waypoints;
    let w = &inp.weights;
    if w.track <= 0.0 {
        return f64::INFINITY;
    }
    let mut p = inp.target.map(wide);
    p[0] = inp.start;
    let mut delta = [1.0; MAX_WAYPOINTS];
    let mut eps = [1.0; MAX_WAYPOINTS];
    let z = &inp.altitude;
    for i in 1..n {
        let l = &inp.lateral[i];
        let (normal, point) = (wide(l.normal), wide(l.point));
        let off = normal[0] * (p[i][0] - point[0]) + normal[1] * (p[i][1] - point[1]);
        if off.abs() > f64::from(l.half_width) {
            return f64::INFINITY;
        }
        let d = [
            p[i][0] - p[i - 1][0],
            p[i][1] - p[i - 1][1],
            z[i] - z[i - 1],
        ];
        let v = libm::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) / inp.dt;
        delta[i] = (v / inp.v_max).max(1.0);
    }
    for i in 1..n - 1 {
        let d = [
            p[i + 1][0] - 2.0 * p[i][0] + p[i - 1][0],
            p[i + 1][1] - 2.0 * p[i][1] + p[i - 1][1],
            z[i + 1] - 2.0 * z[i] + z[i - 1],
        ];
        let a = libm::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) / (inp.dt * inp.dt);
        eps[i] = (a / inp.a_max).max(1.0);
    }
    let j0 = check::objective(
        inp,
        Candidate {
            waypoints: &p,
            speed_slack: &delta,
            accel_slack: &eps,
        },
    );
    let d0 = [
        inp.start[0] - f64::from(inp.target[0][0]),
        inp.start[1] - f64::from(inp.target[0][1]),
    ];
    let lower = w.track * (d0[0] * d0[0] + d0[1] * d0[1])
        + w.speed_slack * (n - 1) as f64
        + w.accel_slack * (n - 2) as f64;
    // A little slack for rounding; the bound only has to be conservative.
    libm::sqrt(((j0 - lower).max(0.0) / w.track) * (1.0 + 1e-9)) + 1e-6
}
