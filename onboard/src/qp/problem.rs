//! The per-drone trajectory QP: its input data and its conic form.
//!
//! [`QpInput`] holds one drone's problem in Cartesian terms, in fixed arrays
//! (waypoints are 0-based: waypoint 0 is the start, the paper's i = 1). The
//! solver and the host reference both read the problem through the
//! [`Layout`] and the row functions of this module, so they solve exactly
//! the same conic program:
//!
//! minimise ½·xᵀPx + qᵀx + c  subject to  A·x + s = b,  s ∈ ℝ₊^m × (Q⁴)^k.
//!
//! x holds, in order, the offsets d_w = P_w − T_w of the free waypoints
//! w = 1..N−1 (x and y interleaved: 2(N−1)), the speed slacks δ_w of the
//! intervals ending at w = 1..N−1 (N−1), and the acceleration slacks ε_w of
//! the interior waypoints w = 1..N−2 (N−2). Working in offsets from the
//! targets keeps the objective's constant small, so relative gaps measure
//! the objective that matters.
//!
//! Rows: the nonnegative block first (δ ≥ 1, ε ≥ 1, the two sides of every
//! lateral strip, then the inter-drone half-planes), then one Q⁴ block per
//! slack: (v_max·δ_w, ΔP_w/t_s, Δz_w/t_s) for speed and
//! (a_max·ε_w, Δ²P_w/t_s², Δ²z_w/t_s²) for acceleration, in m/s and m/s².

use core::fmt;

use crate::MAX_WAYPOINTS;

/// Most inter-drone half-planes on one waypoint that the QP keeps (the
/// capacity profile's: 4 embedded, 8 host).
pub const MAX_NEIGHBOURS: usize = protocol::capacity::BUILD_NEIGHBOURS;
/// Free waypoints (the start is fixed).
pub const MAX_STAGES: usize = MAX_WAYPOINTS - 1;
/// Position unknowns: (x, y) of each free waypoint.
pub const MAX_POSITIONS: usize = 2 * MAX_STAGES;
/// Slack unknowns: N − 1 speed and N − 2 acceleration slacks.
pub const MAX_SLACKS: usize = 2 * MAX_WAYPOINTS - 3;
/// All unknowns.
pub const MAX_VARS: usize = MAX_POSITIONS + MAX_SLACKS;
/// Inter-drone half-planes over the whole horizon.
pub const MAX_HALF_PLANES: usize = MAX_NEIGHBOURS * MAX_STAGES;
/// Rows of the nonnegative block.
pub const MAX_LINEAR_ROWS: usize = MAX_SLACKS + 2 * MAX_STAGES + MAX_HALF_PLANES;
/// Second-order-cone blocks (one per slack).
pub const MAX_SOC: usize = MAX_SLACKS;
// Row indices are u16.
const _: () = assert!(MAX_VARS <= u16::MAX as usize);
/// Half-bandwidth of the reduced normal matrix: waypoints two steps apart
/// meet in the smoothness and acceleration terms, (x, y) interleaved.
pub const HALF_BANDWIDTH: usize = 5;

/// Objective weights (the paper's λ_o, λ_as, λ_vr, λ_ar).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// λ_o, on Σ‖P_w − T_w‖² (m⁻²; seed 10).
    pub track: f64,
    /// λ_as, on Σ‖P_{w+1} − 2P_w + P_{w−1}‖² (seed 1).
    pub smooth: f64,
    /// λ_vr, on Σδ_w (seed 1).
    pub speed_slack: f64,
    /// λ_ar, on Σε_w (seed 100).
    pub accel_slack: f64,
}

impl Default for Weights {
    fn default() -> Self {
        DEFAULT_WEIGHTS
    }
}

/// The lateral strip at one waypoint: |n·(P − L)| ≤ `half_width`.
///
/// Stored in f32, like the plan it comes from (the wire format is f32):
/// half the bytes of f64, and at ≤ 1 km from the origin the rounding is
/// below 0.1 mm. The rows are formed in f64 (`f64::from` at use), so our
/// solver and the reference solve exactly the same program.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lateral {
    /// L, the leader-path point the strip is centred on (m).
    pub point: [f32; 2],
    /// n, the unit horizontal normal of the leader path at L.
    pub normal: [f32; 2],
    /// d_i,safe (m).
    pub half_width: f32,
}

impl Lateral {
    const NONE: Self = Self {
        point: [0.0; 2],
        normal: [1.0, 0.0],
        half_width: 0.0,
    };
}

/// An inter-drone half-plane on one waypoint: `normal · P_w ≥ offset`.
///
/// f32 like [`Lateral`] (16 B instead of 32 B; up to `MAX_HALF_PLANES`
/// of them are the largest part of a [`QpInput`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfPlane {
    /// Waypoint index w, 1..N−1.
    pub waypoint: u8,
    /// Unit normal u (pointing to the side this drone must stay on).
    pub normal: [f32; 2],
    /// c in u·P ≥ c (m).
    pub offset: f32,
}

impl HalfPlane {
    const NONE: Self = Self {
        waypoint: 0,
        normal: [1.0, 0.0],
        offset: 0.0,
    };
}

/// The weights an empty [`QpInput`] starts with (the paper's seed values).
const DEFAULT_WEIGHTS: Weights = Weights {
    track: 10.0,
    smooth: 1.0,
    speed_slack: 1.0,
    accel_slack: 100.0,
};

/// One drone's trajectory QP in Cartesian data (fixed capacity).
///
/// Fields past `n_waypoints` (and past `n_half_planes`) are ignored.
#[derive(Debug, Clone, PartialEq)]
pub struct QpInput {
    /// N, the number of waypoints including the start (3..=MAX_WAYPOINTS).
    pub n_waypoints: usize,
    /// t_s, the time step (s).
    pub dt: f64,
    /// v_max (m/s), a soft limit through δ.
    pub v_max: f64,
    /// a_max (m/s²), a soft limit through ε.
    pub a_max: f64,
    /// Objective weights.
    pub weights: Weights,
    /// P_0, the fixed horizontal start (m).
    pub start: [f64; 2],
    /// T_w = Ψ(G_k,w), the horizontal targets (m, f32 like [`Lateral`]; the
    /// unknowns are f64 offsets from them); `target[0]` only enters the
    /// objective's constant.
    pub target: [[f32; 2]; MAX_WAYPOINTS],
    /// z_w, the fixed altitude of every waypoint (m); it enters the speed and
    /// acceleration cones as a known vertical component.
    pub altitude: [f64; MAX_WAYPOINTS],
    /// The lateral strip of every waypoint (`lateral[0]` is ignored: the
    /// start is fixed).
    pub lateral: [Lateral; MAX_WAYPOINTS],
    /// Inter-drone half-planes, any order.
    pub half_planes: [HalfPlane; MAX_HALF_PLANES],
    /// How many entries of `half_planes` are used.
    pub n_half_planes: usize,
}

impl QpInput {
    /// An input with no waypoints; fill it in before solving.
    pub const fn empty() -> Self {
        Self {
            n_waypoints: 0,
            dt: 0.0,
            v_max: 0.0,
            a_max: 0.0,
            weights: DEFAULT_WEIGHTS,
            start: [0.0; 2],
            target: [[0.0; 2]; MAX_WAYPOINTS],
            altitude: [0.0; MAX_WAYPOINTS],
            lateral: [Lateral::NONE; MAX_WAYPOINTS],
            half_planes: [HalfPlane::NONE; MAX_HALF_PLANES],
            n_half_planes: 0,
        }
    }

    /// Resets `self` to [`QpInput::empty`] in place (no temporary of the
    /// input's size on the stack, which `*self = QpInput::empty()` may
    /// build: ~85 KB in the host profile).
    pub fn clear(&mut self) {
        self.n_waypoints = 0;
        self.dt = 0.0;
        self.v_max = 0.0;
        self.a_max = 0.0;
        self.weights = DEFAULT_WEIGHTS;
        self.start = [0.0; 2];
        self.target.fill([0.0; 2]);
        self.altitude.fill(0.0);
        self.lateral.fill(Lateral::NONE);
        self.half_planes.fill(HalfPlane::NONE);
        self.n_half_planes = 0;
    }

    /// Appends a half-plane; hands it back when the buffer is full.
    pub fn push_half_plane(&mut self, h: HalfPlane) -> Result<(), HalfPlane> {
        if self.n_half_planes >= MAX_HALF_PLANES {
            return Err(h);
        }
        self.half_planes[self.n_half_planes] = h;
        self.n_half_planes += 1;
        Ok(())
    }

    /// Dimension and value checks done at solver setup.
    pub fn validate(&self) -> Result<Layout, SetupError> {
        let n = self.n_waypoints;
        if !(3..=MAX_WAYPOINTS).contains(&n) {
            return Err(SetupError::WaypointCount(n));
        }
        if self.n_half_planes > MAX_HALF_PLANES {
            return Err(SetupError::HalfPlaneCount(self.n_half_planes));
        }
        for (name, v) in [
            ("dt", self.dt),
            ("v_max", self.v_max),
            ("a_max", self.a_max),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SetupError::NotPositive(name));
            }
        }
        let w = &self.weights;
        for (name, v) in [
            ("weights.track", w.track),
            ("weights.smooth", w.smooth),
            ("weights.speed_slack", w.speed_slack),
            ("weights.accel_slack", w.accel_slack),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SetupError::Negative(name));
            }
        }
        let finite2 = |p: [f64; 2]| p[0].is_finite() && p[1].is_finite();
        if !finite2(self.start) {
            return Err(SetupError::NotFinite("start"));
        }
        for i in 0..n {
            if !finite2(wide(self.target[i])) {
                return Err(SetupError::NotFinite("target"));
            }
            if !self.altitude[i].is_finite() {
                return Err(SetupError::NotFinite("altitude"));
            }
        }
        for l in &self.lateral[1..n] {
            if !(finite2(wide(l.point)) && l.half_width.is_finite()) {
                return Err(SetupError::NotFinite("lateral"));
            }
            if !is_unit(l.normal) {
                return Err(SetupError::NotUnitNormal("lateral"));
            }
        }
        for h in &self.half_planes[..self.n_half_planes] {
            if !(h.offset.is_finite()) {
                return Err(SetupError::NotFinite("half_planes"));
            }
            if !is_unit(h.normal) {
                return Err(SetupError::NotUnitNormal("half_planes"));
            }
            let wp = usize::from(h.waypoint);
            if wp == 0 || wp >= n {
                return Err(SetupError::HalfPlaneWaypoint(wp));
            }
        }
        Ok(Layout::new(n, self.n_half_planes))
    }
}

/// Unit to f32 rounding (a unit vector rounded to f32 is off by ≤ 2.4e-7).
fn is_unit(n: [f32; 2]) -> bool {
    let n = wide(n);
    let r = n[0] * n[0] + n[1] * n[1];
    r.is_finite() && (r - 1.0).abs() <= 1e-6
}

/// An f32 pair widened to f64.
#[inline]
pub fn wide(v: [f32; 2]) -> [f64; 2] {
    [f64::from(v[0]), f64::from(v[1])]
}

/// A problem the solver refuses at setup (nothing was solved).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetupError {
    /// `n_waypoints` is outside 3..=MAX_WAYPOINTS.
    WaypointCount(usize),
    /// `n_half_planes` exceeds MAX_HALF_PLANES.
    HalfPlaneCount(usize),
    /// A half-plane names waypoint 0 (the fixed start) or one past N − 1.
    HalfPlaneWaypoint(usize),
    /// The named field must be finite and positive.
    NotPositive(&'static str),
    /// The named weight must be finite and non-negative.
    Negative(&'static str),
    /// The named field holds a NaN or an infinity.
    NotFinite(&'static str),
    /// The named field has a normal that is not of unit length.
    NotUnitNormal(&'static str),
    /// The solver settings are invalid.
    Settings(super::SettingsError),
    /// The first-order re-solve's settings are invalid.
    AdmmSettings(super::AdmmSettingsError),
}

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::WaypointCount(n) => {
                write!(f, "{n} waypoints; the QP needs 3..={MAX_WAYPOINTS}")
            }
            Self::HalfPlaneCount(n) => {
                write!(f, "{n} half-planes; at most {MAX_HALF_PLANES} fit")
            }
            Self::HalfPlaneWaypoint(w) => write!(f, "half-plane on waypoint {w}, not a free one"),
            Self::NotPositive(name) => write!(f, "`{name}` must be finite and positive"),
            Self::Negative(name) => write!(f, "`{name}` must be finite and non-negative"),
            Self::NotFinite(name) => write!(f, "`{name}` is not finite"),
            Self::NotUnitNormal(name) => write!(f, "`{name}` has a normal that is not unit"),
            Self::Settings(e) => write!(f, "invalid settings: {e}"),
            Self::AdmmSettings(e) => write!(f, "invalid re-solve settings: {e}"),
        }
    }
}

impl core::error::Error for SetupError {}

/// Sizes and index map of one problem (all derived from N and the number of
/// half-planes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Layout {
    /// N.
    pub n_waypoints: usize,
    /// 2(N − 1) position unknowns.
    pub n_pos: usize,
    /// N − 1 speed slacks.
    pub n_speed: usize,
    /// N − 2 acceleration slacks.
    pub n_accel: usize,
    /// Slacks, = SOC blocks = slack-bound rows.
    pub n_slack: usize,
    /// All unknowns.
    pub n_var: usize,
    /// Inter-drone half-planes.
    pub n_half: usize,
    /// Rows of the nonnegative block.
    pub n_lin: usize,
}

impl Layout {
    /// No problem laid out yet (every count 0).
    pub const EMPTY: Layout = Layout {
        n_waypoints: 0,
        n_pos: 0,
        n_speed: 0,
        n_accel: 0,
        n_slack: 0,
        n_var: 0,
        n_half: 0,
        n_lin: 0,
    };

    fn new(n: usize, n_half: usize) -> Self {
        let n_pos = 2 * (n - 1);
        let n_speed = n - 1;
        let n_accel = n - 2;
        let n_slack = n_speed + n_accel;
        Self {
            n_waypoints: n,
            n_pos,
            n_speed,
            n_accel,
            n_slack,
            n_var: n_pos + n_slack,
            n_half,
            n_lin: n_slack + n_pos + n_half,
        }
    }

    /// Index of coordinate `c` of free waypoint `w` ≥ 1.
    #[inline]
    pub fn pos(&self, w: usize, c: usize) -> usize {
        2 * (w - 1) + c
    }

    /// Index of slack `j` (speed slacks first).
    #[inline]
    pub fn slack(&self, j: usize) -> usize {
        self.n_pos + j
    }

    /// Cone degree ν (nonnegative rows + SOC blocks).
    pub fn degree(&self) -> usize {
        self.n_lin + self.n_slack
    }
}

/// One row of A (at most 3 nonzeros) with its b: the row's slack is
/// s = b − a·x.
#[derive(Debug, Clone, Copy, Default)]
pub struct Row {
    /// Values of the nonzeros.
    pub val: [f64; 3],
    /// b.
    pub b: f64,
    /// Column indices of the nonzeros.
    pub idx: [u16; 3],
    /// How many nonzeros are used.
    pub len: u8,
}

impl Row {
    /// a·v.
    #[inline]
    pub fn dot(&self, v: &[f64]) -> f64 {
        let mut s = 0.0;
        for k in 0..usize::from(self.len) {
            s += self.val[k] * v[usize::from(self.idx[k])];
        }
        s
    }

    /// out += y·a.
    #[inline]
    pub fn add_scaled_to(&self, y: f64, out: &mut [f64]) {
        for k in 0..usize::from(self.len) {
            out[usize::from(self.idx[k])] += y * self.val[k];
        }
    }
}

/// Builds a row from the affine form s = h + Σ coef·(unknown), with
/// positions substituted as P_w = T_w + d_w (or the fixed start for w = 0).
struct Affine<'a> {
    inp: &'a QpInput,
    lay: &'a Layout,
    row: Row,
}

impl<'a> Affine<'a> {
    fn new(inp: &'a QpInput, lay: &'a Layout, h: f64) -> Self {
        let row = Row {
            b: h,
            ..Row::default()
        };
        Self { inp, lay, row }
    }

    fn var(mut self, idx: usize, coef: f64) -> Self {
        let r = &mut self.row;
        let k = usize::from(r.len);
        r.idx[k] = idx as u16;
        r.val[k] = -coef;
        r.len += 1;
        self
    }

    fn pos(self, w: usize, c: usize, coef: f64) -> Self {
        if w == 0 {
            let mut me = self;
            me.row.b += coef * me.inp.start[c];
            me
        } else {
            let idx = self.lay.pos(w, c);
            let t = f64::from(self.inp.target[w][c]);
            let mut me = self.var(idx, coef);
            me.row.b += coef * t;
            me
        }
    }
}

/// Which free waypoint slack `j` belongs to, and whether it is a speed slack.
#[inline]
pub fn slack_waypoint(lay: &Layout, j: usize) -> (usize, bool) {
    if j < lay.n_speed {
        (j + 1, true)
    } else {
        (j - lay.n_speed + 1, false)
    }
}

/// T_w, or the fixed start for w = 0 (the constant part of P_w).
#[inline]
fn anchor(inp: &QpInput, w: usize, c: usize) -> f64 {
    if w == 0 {
        inp.start[c]
    } else {
        f64::from(inp.target[w][c])
    }
}

/// Row `r` of the nonnegative block.
#[inline]
pub fn linear_row(inp: &QpInput, lay: &Layout, r: usize) -> Row {
    if r < lay.n_slack {
        // slack − 1 ≥ 0
        return Row {
            idx: [lay.slack(r) as u16, 0, 0],
            val: [-1.0, 0.0, 0.0],
            len: 1,
            b: -1.0,
        };
    }
    let r2 = r - lay.n_slack;
    let (w, n, b) = if r2 < lay.n_pos {
        let w = r2 / 2 + 1;
        let l = &inp.lateral[w];
        let (normal, point) = (wide(l.normal), wide(l.point));
        // side 0: d − n·(P − L) ≥ 0; side 1: d + n·(P − L) ≥ 0
        let sg = if r2.is_multiple_of(2) { -1.0 } else { 1.0 };
        let t = wide(inp.target[w]);
        let off = normal[0] * (t[0] - point[0]) + normal[1] * (t[1] - point[1]);
        (
            w,
            [sg * normal[0], sg * normal[1]],
            f64::from(l.half_width) + sg * off,
        )
    } else {
        // u·P − c ≥ 0
        let h = &inp.half_planes[r2 - lay.n_pos];
        let w = usize::from(h.waypoint);
        let t = wide(inp.target[w]);
        let normal = wide(h.normal);
        (
            w,
            normal,
            normal[0] * t[0] + normal[1] * t[1] - f64::from(h.offset),
        )
    };
    // s = b − a·d with a = −n on (x_w, y_w)
    Row {
        idx: [lay.pos(w, 0) as u16, lay.pos(w, 1) as u16, 0],
        val: [-n[0], -n[1], 0.0],
        len: 2,
        b,
    }
}

/// A of SOC block `j` as a stencil, the form the solver's passes use
/// ([`soc_rows`] is the same rows in generic form, for the reference):
/// row 0 is −bound at the slack; rows 1 and 2 are the x and y parts of
/// Σ_t coef_t·d_{w_t} over up to three waypoints (newest first; unused taps
/// have coefficient 0 and repeat tap 0's index); row 3 (the vertical part)
/// has no unknowns.
#[derive(Debug, Clone, Copy)]
pub struct SocStencil {
    /// Index of the slack in x.
    pub slack: usize,
    /// v_max or a_max: row 0 of A is −bound at the slack.
    pub bound: f64,
    /// Index of the x offset of each tap's waypoint (y is the next one).
    pub pos: [usize; 3],
    /// A's coefficient of each tap (0 for unused taps).
    pub coef: [f64; 3],
    /// Taps in use (1..=3), in decreasing `pos`.
    pub taps: usize,
}

impl SocStencil {
    /// A·v over the block's four rows.
    #[inline(always)]
    pub fn a_mul(&self, v: &[f64]) -> [f64; 4] {
        let [x, y] = self.xy_dot(v);
        [-self.bound * v[self.slack], x, y, 0.0]
    }

    /// Rows 1 and 2 (x and y) of A·v.
    #[inline(always)]
    pub fn xy_dot(&self, v: &[f64]) -> [f64; 2] {
        let (p, c) = (&self.pos, &self.coef);
        [
            c[0] * v[p[0]] + c[1] * v[p[1]] + c[2] * v[p[2]],
            c[0] * v[p[0] + 1] + c[1] * v[p[1] + 1] + c[2] * v[p[2] + 1],
        ]
    }

    /// out += Aᵀ·y over the four rows.
    #[inline(always)]
    pub fn add_at(&self, y: &[f64; 4], out: &mut [f64]) {
        out[self.slack] -= self.bound * y[0];
        self.xy_add([y[1], y[2]], out);
    }

    /// out += (rows 1 and 2)ᵀ·y.
    #[inline(always)]
    pub fn xy_add(&self, y: [f64; 2], out: &mut [f64]) {
        for t in 0..3 {
            let (p, c) = (self.pos[t], self.coef[t]);
            out[p] += c * y[0];
            out[p + 1] += c * y[1];
        }
    }
}

/// The stencil of SOC block `j` (the block of slack `j`); `inv_dt` is
/// 1/t_s, passed in so that loops over the blocks divide once.
#[inline(always)]
pub fn soc_stencil(inp: &QpInput, lay: &Layout, inv_dt: f64, j: usize) -> SocStencil {
    // s = b − A·x; a position term coef·P_v contributes −coef to A. Taps
    // on waypoint 0 (the fixed start) are dropped.
    let k = inv_dt;
    if j < lay.n_speed {
        // w = j + 1: (P_w − P_{w−1})/t_s
        let p0 = 2 * j;
        let older = j >= 1;
        SocStencil {
            slack: lay.n_pos + j,
            bound: inp.v_max,
            pos: [p0, if older { p0 - 2 } else { p0 }, p0],
            coef: [-k, if older { k } else { 0.0 }, 0.0],
            taps: 1 + usize::from(older),
        }
    } else {
        // w = j − n_speed + 1: (P_{w+1} − 2P_w + P_{w−1})/t_s²
        let i = j - lay.n_speed;
        let k2 = k * k;
        let p0 = 2 * (i + 1);
        let oldest = i >= 1;
        SocStencil {
            slack: lay.n_pos + j,
            bound: inp.a_max,
            pos: [p0, p0 - 2, if oldest { p0 - 4 } else { p0 }],
            coef: [-k2, 2.0 * k2, if oldest { -k2 } else { 0.0 }],
            taps: 2 + usize::from(oldest),
        }
    }
}

/// b of SOC block `j`: 0 for the slack row, the fixed part (targets or the
/// start) of the x and y rows, and the vertical component (`inv_dt` as
/// for [`soc_stencil`]).
#[inline(always)]
pub fn soc_b(inp: &QpInput, lay: &Layout, inv_dt: f64, j: usize) -> [f64; 4] {
    let (w, speed) = slack_waypoint(lay, j);
    let z = &inp.altitude;
    let mut b = [0.0; 4];
    if speed {
        let k = inv_dt;
        for c in 0..2 {
            b[c + 1] = k * (anchor(inp, w, c) - anchor(inp, w - 1, c));
        }
        b[3] = (z[w] - z[w - 1]) * k;
    } else {
        let k = inv_dt * inv_dt;
        for c in 0..2 {
            b[c + 1] =
                k * (anchor(inp, w + 1, c) - 2.0 * anchor(inp, w, c) + anchor(inp, w - 1, c));
        }
        b[3] = (z[w + 1] - 2.0 * z[w] + z[w - 1]) * k;
    }
    b
}

/// The four rows of SOC block `j` (the block of slack `j`) in generic form:
/// [`soc_stencil`] and [`soc_b`] as [`Row`]s.
pub fn soc_rows(inp: &QpInput, lay: &Layout, j: usize) -> [Row; 4] {
    let inv_dt = 1.0 / inp.dt;
    let st = soc_stencil(inp, lay, inv_dt, j);
    let b = soc_b(inp, lay, inv_dt, j);
    let mut rows = [Row::default(); 4];
    rows[0] = Row {
        idx: [st.slack as u16, 0, 0],
        val: [-st.bound, 0.0, 0.0],
        len: 1,
        b: 0.0,
    };
    for c in 0..2 {
        let r = &mut rows[c + 1];
        for t in 0..st.taps {
            r.idx[t] = (st.pos[t] + c) as u16;
            r.val[t] = st.coef[t];
        }
        r.len = st.taps as u8;
        r.b = b[c + 1];
    }
    rows[3].b = b[3];
    rows
}

/// Smoothness term `t` (waypoint w = t + 1), coordinate `c`, as a row whose
/// value a·x + r is the second difference (the Row's `b` holds r).
pub fn smooth_term(inp: &QpInput, lay: &Layout, t: usize, c: usize) -> Row {
    let w = t + 1;
    let r = Affine::new(inp, lay, 0.0)
        .pos(w + 1, c, 1.0)
        .pos(w, c, -2.0)
        .pos(w - 1, c, 1.0)
        .row;
    // Affine stores −coef; flip back so that value = a·x + r.
    let mut out = r;
    for v in out.val.iter_mut() {
        *v = -*v;
    }
    out
}

/// P·v (positions only; P is 2λ_o·I + 2λ_as·Σ aaᵀ over smoothness terms,
/// a the second difference of the free waypoints).
pub fn p_mul(inp: &QpInput, lay: &Layout, v: &[f64], out: &mut [f64]) {
    out[..lay.n_var].fill(0.0);
    p_mul_add(inp, lay, v, out);
}

/// out += P·v.
pub fn p_mul_add(inp: &QpInput, lay: &Layout, v: &[f64], out: &mut [f64]) {
    let two_track = 2.0 * inp.weights.track;
    for (o, x) in out[..lay.n_pos].iter_mut().zip(&v[..lay.n_pos]) {
        *o += two_track * x;
    }
    let two_smooth = 2.0 * inp.weights.smooth;
    let n = lay.n_waypoints;
    for c in 0..2 {
        // second difference at interior waypoint w of the free offsets
        // (the start is fixed: its offset contributes nothing to P).
        let at = |w: usize| if w == 0 { 0.0 } else { v[lay.pos(w, c)] };
        for w in 1..n - 1 {
            let dd = two_smooth * (at(w + 1) - 2.0 * at(w) + at(w - 1));
            out[lay.pos(w + 1, c)] += dd;
            out[lay.pos(w, c)] -= 2.0 * dd;
            if w >= 2 {
                out[lay.pos(w - 1, c)] += dd;
            }
        }
    }
}

/// q (into `out`) and the objective's constant c.
pub fn q_and_constant(inp: &QpInput, lay: &Layout, out: &mut [f64]) -> f64 {
    for o in &mut out[..lay.n_var] {
        *o = 0.0;
    }
    for j in 0..lay.n_slack {
        out[lay.slack(j)] = if j < lay.n_speed {
            inp.weights.speed_slack
        } else {
            inp.weights.accel_slack
        };
    }
    let d0 = [
        inp.start[0] - f64::from(inp.target[0][0]),
        inp.start[1] - f64::from(inp.target[0][1]),
    ];
    let mut constant = inp.weights.track * (d0[0] * d0[0] + d0[1] * d0[1]);
    let ws = inp.weights.smooth;
    for t in 0..lay.n_accel {
        for c in 0..2 {
            let a = smooth_term(inp, lay, t, c);
            a.add_scaled_to(2.0 * ws * a.b, out);
            constant += ws * a.b * a.b;
        }
    }
    constant
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clear_is_empty() {
        let mut inp = std::boxed::Box::new(QpInput::empty());
        inp.n_waypoints = 9;
        inp.dt = 0.4;
        inp.weights.track = 3.0;
        inp.target[3] = [1.0, 2.0];
        inp.altitude[MAX_WAYPOINTS - 1] = 5.0;
        inp.lateral[2].half_width = 1.5;
        inp.push_half_plane(HalfPlane {
            waypoint: 4,
            normal: [0.0, 1.0],
            offset: 2.0,
        })
        .unwrap();
        inp.clear();
        assert_eq!(*inp, QpInput::empty());
    }

    /// b − A·x of every Q⁴ block, from the stencil, against the cone's
    /// definition in positions P_w = T_w + d_w (P_0 the start).
    #[test]
    fn stencil_rows_are_the_kinematic_cones() {
        let mut inp = QpInput::empty();
        let n = 7;
        inp.n_waypoints = n;
        inp.dt = 0.4;
        inp.v_max = 3.0;
        inp.a_max = 1.5;
        inp.start = [0.25, -0.5];
        for w in 0..n {
            inp.target[w] = [1.1 * w as f32, 0.3 * (w as f32).sin()];
            inp.altitude[w] = 2.0 + 0.1 * (w * w) as f64;
            inp.lateral[w].half_width = 1.0;
        }
        let lay = inp.validate().unwrap();
        let x: [f64; MAX_VARS] = core::array::from_fn(|i| 0.1 * (i as f64 * 0.7).cos());
        let p = |w: usize, c: usize| -> f64 {
            if w == 0 {
                inp.start[c]
            } else {
                f64::from(inp.target[w][c]) + x[lay.pos(w, c)]
            }
        };
        let z = &inp.altitude;
        let inv_dt = 1.0 / inp.dt;
        for j in 0..lay.n_slack {
            let st = soc_stencil(&inp, &lay, inv_dt, j);
            let b = soc_b(&inp, &lay, inv_dt, j);
            let ax = st.a_mul(&x);
            let s: [f64; 4] = core::array::from_fn(|i| b[i] - ax[i]);
            let (w, speed) = slack_waypoint(&lay, j);
            let want = if speed {
                let k = 1.0 / inp.dt;
                [
                    inp.v_max * x[lay.slack(j)],
                    k * (p(w, 0) - p(w - 1, 0)),
                    k * (p(w, 1) - p(w - 1, 1)),
                    k * (z[w] - z[w - 1]),
                ]
            } else {
                let k = 1.0 / (inp.dt * inp.dt);
                let dd = |c: usize| k * (p(w + 1, c) - 2.0 * p(w, c) + p(w - 1, c));
                [
                    inp.a_max * x[lay.slack(j)],
                    dd(0),
                    dd(1),
                    k * (z[w + 1] - 2.0 * z[w] + z[w - 1]),
                ]
            };
            for i in 0..4 {
                assert!(
                    (s[i] - want[i]).abs() < 1e-9,
                    "block {j} row {i}: {s:?} {want:?}"
                );
            }
            // Aᵀ is the transpose of A, and the generic rows are the same.
            let y = [0.3, -1.1, 0.7, 2.0];
            let mut aty = [0.0; MAX_VARS];
            st.add_at(&y, &mut aty);
            let lhs: f64 = (0..MAX_VARS).map(|i| aty[i] * x[i]).sum();
            let rhs: f64 = (0..4).map(|i| y[i] * ax[i]).sum();
            assert!((lhs - rhs).abs() < 1e-9);
            for (r, row) in soc_rows(&inp, &lay, j).iter().enumerate() {
                assert!((row.dot(&x) - ax[r]).abs() < 1e-12 && row.b == b[r]);
            }
        }
    }
}
