//! Capacity profiles: how many drones and waypoints one build holds.
//!
//! Every fixed buffer of the protocol and of the onboard core is sized from
//! [`BUILD`], picked at build time by a cargo feature the way smoltcp sizes
//! its interfaces (`iface-max-addr-count-*`): the default is the
//! microcontroller's [`EMBEDDED`] profile; `capacity-host` (enabled by
//! onboard's `std` feature, hence by the ground station and SITL) selects
//! [`HOST`]. The wire format is the same in every profile and carries up to
//! [`WIRE`], so a drone of any profile can decode any plan header and answer
//! a plan too large for it with its capacity (`Refusal::Capacity`).
//!
//! The sizes of the uplink's word layout (words per waypoint, per drone and
//! per chunk) live here too: the plan layout, the chunk message and the
//! uplink's message bit set are all sized from them, so they sit below all
//! three.

/// How many drones and waypoints a plan may have.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Capacity {
    /// Most drones M of a formation.
    pub drones: usize,
    /// Most waypoints N of a plan.
    pub waypoints: usize,
}

impl Capacity {
    /// Whether a plan of `drones` drones and `waypoints` waypoints fits.
    pub const fn fits(self, drones: usize, waypoints: usize) -> bool {
        drones <= self.drones && waypoints <= self.waypoints
    }

    /// Whether every plan that fits `other` fits `self`.
    pub const fn covers(self, other: Capacity) -> bool {
        self.fits(other.drones, other.waypoints)
    }
}

impl core::fmt::Display for Capacity {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{} drones × {} waypoints", self.drones, self.waypoints)
    }
}

/// The microcontroller profile (STM32F405 class: the node fits 64 KiB).
pub const EMBEDDED: Capacity = Capacity {
    drones: 16,
    waypoints: 64,
};

/// The companion-computer and laptop profile (the `onboard` binary, the
/// ground station, SITL). The onboard node is ~0.5 MB at this size.
pub const HOST: Capacity = Capacity {
    drones: 64,
    waypoints: 512,
};

/// What the wire format can describe: 255 drones (the MAVLink system id
/// range; drone index 255 means "no index") and 1024 waypoints.
pub const WIRE: Capacity = Capacity {
    drones: 255,
    waypoints: 1024,
};

/// Most inter-drone constraints (other drones' half-planes) the onboard QP
/// holds at one waypoint in the microcontroller profile. Four covers a
/// drone in a row or column with a neighbour on either side and one across.
pub const EMBEDDED_NEIGHBOURS: usize = 4;

/// The same in the host profile: eight covers every lattice neighbour of a
/// drone inside a grid (sides and diagonals), which swarms of 16–64 drones
/// squeezed into two or three columns have.
pub const HOST_NEIGHBOURS: usize = 8;

/// This build's profile.
#[cfg(not(feature = "capacity-host"))]
pub const BUILD: Capacity = EMBEDDED;
/// This build's profile.
#[cfg(feature = "capacity-host")]
pub const BUILD: Capacity = HOST;

/// Most waypoints N of a plan in this build ([`BUILD`]).
pub const MAX_WAYPOINTS: usize = BUILD.waypoints;
/// Most drones M of a formation in this build ([`BUILD`]).
pub const MAX_DRONES: usize = BUILD.drones;

// This build's buffers hold nothing the wire cannot describe.
const _: () = assert!(WIRE.covers(BUILD));

/// This build's most inter-drone constraints per waypoint.
pub const BUILD_NEIGHBOURS: usize = if cfg!(feature = "capacity-host") {
    HOST_NEIGHBOURS
} else {
    EMBEDDED_NEIGHBOURS
};

/// Whether this build is the microcontroller profile (budgets that hold
/// only there, such as the node's 64 KiB, are asserted when it is).
pub const BUILD_IS_EMBEDDED: bool = !cfg!(feature = "capacity-host");

/// Name of this build's profile, for logs and reports.
pub const BUILD_NAME: &str = if cfg!(feature = "capacity-host") {
    "host"
} else {
    "embedded"
};

// ---------------------------------------------------------------------------
// Word layout of the chunked uplink (wire format)
// ---------------------------------------------------------------------------
//
// These sizes are part of the wire format and are needed both by the plan
// layout (`plan`), by the chunk message (`messages`) and by the bit set that
// tracks an uplink's messages (`bits`); they live here, below all three.

/// Words per waypoint: leader p (3) + leader v (3) + corridor (1).
pub const WORDS_PER_WAYPOINT: usize = 7;
/// Words per drone: segment (4).
pub const WORDS_PER_DRONE: usize = 4;
/// `f32` words per plan chunk.
pub const WORDS_PER_CHUNK: usize = 60;

/// Number of words of a plan with `n` waypoints and `m` drones.
pub const fn word_count(n: usize, m: usize) -> usize {
    WORDS_PER_WAYPOINT * n + WORDS_PER_DRONE * m
}

/// Most messages of an uplink the wire can describe: header and chunks of
/// a plan of [`WIRE`] size.
pub const WIRE_MAX_UPLINK_MESSAGES: usize =
    1 + word_count(WIRE.waypoints, WIRE.drones).div_ceil(WORDS_PER_CHUNK);

// Every profile is something the wire can carry, and the host covers the
// microcontroller (a plan made for `embedded` flies on either).
const _: () = assert!(WIRE.covers(HOST) && WIRE.covers(EMBEDDED) && HOST.covers(EMBEDDED));
// A plan needs two waypoints and one drone.
const _: () = assert!(EMBEDDED.waypoints >= 2 && EMBEDDED.drones >= 1);
// A drone has at most drones − 1 neighbours, and the host holds what the
// microcontroller holds.
const _: () = assert!(EMBEDDED_NEIGHBOURS < EMBEDDED.drones && HOST_NEIGHBOURS < HOST.drones);
const _: () = assert!(HOST_NEIGHBOURS >= EMBEDDED_NEIGHBOURS);
// Wire fields: drone indices and counts are u8 (index 255 = none), waypoint
// counts and interval offsets u16.
const _: () = assert!(WIRE.drones <= u8::MAX as usize);
const _: () = assert!(WIRE.waypoints <= u16::MAX as usize);
