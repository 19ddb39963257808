//! The vehicle under the simulated autopilot, behind one trait: the ideal
//! point mass ([`super::point_mass`]) and the PX4-like multicopter
//! ([`super::multicopter`]) take the same setpoints and the same targets,
//! so the autopilot's MAVLink handling, setpoint extrapolation and
//! fail-safe are written once (`sitl/src/autopilot.rs`) for both.

/// A setpoint and when it became the autopilot's.
#[derive(Debug, Clone, Copy)]
pub struct TimedSetpoint {
    /// When it took effect, s.
    pub t: f64,
    /// Position, ENU m.
    pub p: [f64; 3],
    /// Velocity, m/s.
    pub v: [f64; 3],
    /// Acceleration, m/s².
    pub a: [f64; 3],
}

/// What the position controller is asked to follow at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Position, ENU m.
    pub p: [f64; 3],
    /// Velocity feed-forward, m/s.
    pub v: [f64; 3],
    /// Acceleration feed-forward, m/s².
    pub a: [f64; 3],
}

/// One simulated vehicle: its controller and physics, stepped by the
/// autopilot at its physics rate. Times `flight_t` are seconds after the
/// spawn (the faults' clock).
pub trait Vehicle: Send {
    /// Starts flying at `p` with velocity `v`.
    fn spawn(&mut self, p: [f64; 3], v: [f64; 3]);

    /// A setpoint received from the companion computer at `now`: returned
    /// when it reaches the controller at once, else held in transit until
    /// [`arrived`](Self::arrived) hands it over.
    fn receive(&mut self, now: f64, sp: TimedSetpoint) -> Option<TimedSetpoint>;

    /// The newest setpoint that reached the controller by `now`, if any
    /// (older ones that arrived with it are superseded).
    fn arrived(&mut self, now: f64) -> Option<TimedSetpoint>;

    /// Where the vehicle holds while its autopilot ignores setpoints at
    /// `flight_t`; `None` while it follows them.
    fn stalled(&mut self, flight_t: f64) -> Option<[f64; 3]>;

    /// What the vehicle believes: (position ENU m, velocity m/s).
    fn estimate(&self) -> ([f64; 3], [f64; 3]);

    /// One physics step of `h` s at `flight_t`, following `target`.
    fn step(&mut self, h: f64, flight_t: f64, target: Target);

    /// The true state after the last step: (position, velocity, acceleration).
    fn state(&self) -> ([f64; 3], [f64; 3], [f64; 3]);
}
