//! The physical limits the world's settings are checked against, shared by
//! the `[sim]` table ([`super::SimConfig::validate`]) and the fault flags
//! ([`super::faults`]).

/// The largest wind or gust speed accepted, m/s (a small multirotor cannot
/// fly in more; the number guards against unit mistakes).
pub const MAX_WIND_M_S: f64 = 30.0;
