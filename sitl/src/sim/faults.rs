//! Injected faults: a stalled autopilot, a radio that goes silent, a
//! companion computer that dies, a gust.
//! Times are seconds after the launch (the trajectory's t = 0), so "mid
//! corridor" is the same instant in every run whatever the negotiation took.

use super::limits::MAX_WIND_M_S;

/// One fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// `--stall DRONE:T:DURATION`: from T for DURATION s the drone's
    /// autopilot stops following setpoints (it brakes and hovers where it
    /// is, as PX4 does when it drops out of offboard into position hold),
    /// then takes up the setpoint stream again.
    Stall {
        /// Drone index k.
        drone: usize,
        /// Start, s after the launch.
        t: f64,
        /// Length, s.
        duration: f64,
    },
    /// `--radio-loss DRONE:T`: from T on, nothing the drone's radio sends
    /// reaches anyone and nothing reaches it.
    RadioLoss {
        /// Drone index k.
        drone: usize,
        /// Start, s after the launch.
        t: f64,
    },
    /// `--crash DRONE:T`: from T on the drone's companion computer is dead:
    /// its radio and its setpoints stop, and its autopilot does its
    /// fail-safe (hold where it is, then land).
    Crash {
        /// Drone index k.
        drone: usize,
        /// When, s after the launch.
        t: f64,
    },
    /// `--gust SPEED:T:DURATION`: one 1-cosine gust of peak SPEED m/s on top
    /// of the wind, across the mean wind's direction (+x, across the
    /// corridor, without wind), hitting every drone at once.
    Gust {
        /// Peak, m/s.
        speed: f64,
        /// Start, s after the launch.
        t: f64,
        /// Length, s.
        duration: f64,
    },
}

/// The faults of a run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults(pub Vec<Fault>);

fn numbers(flag: &str, s: &str, n: usize) -> Result<Vec<f64>, String> {
    let parts: Vec<&str> = s.split(':').collect();
    if parts.len() != n {
        return Err(format!(
            "{flag} {s}: expected {} numbers separated by ':'",
            n
        ));
    }
    parts
        .iter()
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("{flag} {s}: {p:?} is not a number"))
        })
        .collect()
}

fn drone_index(flag: &str, s: &str, x: f64) -> Result<usize, String> {
    if x >= 0.0 && x.fract() == 0.0 && x < 256.0 {
        Ok(x as usize)
    } else {
        Err(format!("{flag} {s}: the drone must be an index 0, 1, …"))
    }
}

impl Fault {
    /// Parses `--stall DRONE:T:DURATION`.
    pub fn parse_stall(s: &str) -> Result<Fault, String> {
        let v = numbers("--stall", s, 3)?;
        Ok(Fault::Stall {
            drone: drone_index("--stall", s, v[0])?,
            t: v[1],
            duration: v[2],
        })
    }

    /// Parses `--radio-loss DRONE:T`.
    pub fn parse_radio_loss(s: &str) -> Result<Fault, String> {
        let v = numbers("--radio-loss", s, 2)?;
        Ok(Fault::RadioLoss {
            drone: drone_index("--radio-loss", s, v[0])?,
            t: v[1],
        })
    }

    /// Parses `--crash DRONE:T`.
    pub fn parse_crash(s: &str) -> Result<Fault, String> {
        let v = numbers("--crash", s, 2)?;
        Ok(Fault::Crash {
            drone: drone_index("--crash", s, v[0])?,
            t: v[1],
        })
    }

    /// Parses `--gust SPEED:T:DURATION`.
    pub fn parse_gust(s: &str) -> Result<Fault, String> {
        let v = numbers("--gust", s, 3)?;
        Ok(Fault::Gust {
            speed: v[0],
            t: v[1],
            duration: v[2],
        })
    }

    fn validate(&self, drones: usize) -> Result<(), String> {
        let time = |flag: &str, t: f64| {
            if (0.0..=600.0).contains(&t) {
                Ok(())
            } else {
                Err(format!(
                    "{flag}: T = {t} must be in [0, 600] s after the launch"
                ))
            }
        };
        let length = |flag: &str, d: f64| {
            if d > 0.0 && d <= 600.0 {
                Ok(())
            } else {
                Err(format!("{flag}: DURATION = {d} must be in (0, 600] s"))
            }
        };
        let drone = |flag: &str, k: usize| {
            if k < drones {
                Ok(())
            } else {
                Err(format!(
                    "{flag}: drone {k} does not exist (the scenario has drones 0..{})",
                    drones.saturating_sub(1)
                ))
            }
        };
        match *self {
            Fault::Stall {
                drone: k,
                t,
                duration,
            } => {
                drone("--stall", k)?;
                time("--stall", t)?;
                length("--stall", duration)
            }
            Fault::RadioLoss { drone: k, t } => {
                drone("--radio-loss", k)?;
                time("--radio-loss", t)
            }
            Fault::Crash { drone: k, t } => {
                drone("--crash", k)?;
                time("--crash", t)
            }
            Fault::Gust { speed, t, duration } => {
                if !(0.0..=MAX_WIND_M_S).contains(&speed) {
                    return Err(format!(
                        "--gust: SPEED = {speed} must be in [0, {MAX_WIND_M_S}] m/s"
                    ));
                }
                time("--gust", t)?;
                length("--gust", duration)
            }
        }
    }
}

impl Faults {
    /// No fault.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Checks every fault against the scenario's `drones`.
    pub fn validate(&self, drones: usize) -> Result<(), String> {
        self.0.iter().try_for_each(|f| f.validate(drones))
    }

    /// Drone `k`'s stalls as (start, end), s after the launch.
    pub fn stalls(&self, k: usize) -> Vec<(f64, f64)> {
        self.0
            .iter()
            .filter_map(|f| match *f {
                Fault::Stall { drone, t, duration } if drone == k => Some((t, t + duration)),
                _ => None,
            })
            .collect()
    }

    /// The injected gusts as (peak m/s, start, length), s after the launch.
    pub fn gusts(&self) -> Vec<(f64, f64, f64)> {
        self.0
            .iter()
            .filter_map(|f| match *f {
                Fault::Gust { speed, t, duration } => Some((speed, t, duration)),
                _ => None,
            })
            .collect()
    }

    /// Drones whose radio is silent at `t` s after the launch (lost, or
    /// whose companion computer crashed).
    pub fn radio_silent(&self, t: f64) -> impl Iterator<Item = usize> + '_ {
        self.0.iter().filter_map(move |f| match *f {
            Fault::RadioLoss { drone, t: t0 } | Fault::Crash { drone, t: t0 } if t >= t0 => {
                Some(drone)
            }
            _ => None,
        })
    }

    /// When drone `k`'s companion computer dies, s after the launch.
    pub fn crash(&self, k: usize) -> Option<f64> {
        self.0
            .iter()
            .filter_map(|f| match *f {
                Fault::Crash { drone, t } if drone == k => Some(t),
                _ => None,
            })
            .reduce(f64::min)
    }

    /// Checks that every fault starts before the trajectory's end
    /// (`flight_s` after the launch): one after it would test nothing.
    pub fn validate_times(&self, flight_s: f64) -> Result<(), String> {
        for f in &self.0 {
            let (flag, t) = match *f {
                Fault::Stall { t, .. } => ("--stall", t),
                Fault::RadioLoss { t, .. } => ("--radio-loss", t),
                Fault::Crash { t, .. } => ("--crash", t),
                Fault::Gust { t, .. } => ("--gust", t),
            };
            if t >= flight_s {
                return Err(format!(
                    "{flag}: T = {t} s is past the flight (its trajectory ends {flight_s:.1} s after the launch)"
                ));
            }
        }
        Ok(())
    }

    /// Whether any companion computer crashes.
    pub fn has_crash(&self) -> bool {
        self.0.iter().any(|f| matches!(f, Fault::Crash { .. }))
    }

    /// Whether any radio is lost (thread mode only simulates it).
    pub fn has_radio_loss(&self) -> bool {
        self.0.iter().any(|f| matches!(f, Fault::RadioLoss { .. }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_checks_the_drone() {
        let f = Faults(vec![
            Fault::parse_stall("1:6:2").unwrap(),
            Fault::parse_radio_loss("2:5.5").unwrap(),
            Fault::parse_gust("8:4:2").unwrap(),
        ]);
        f.validate(4).unwrap();
        assert_eq!(f.stalls(1), vec![(6.0, 8.0)]);
        assert_eq!(f.radio_silent(5.0).count(), 0);
        assert_eq!(f.radio_silent(6.0).collect::<Vec<_>>(), vec![2]);
        let e = Faults(vec![Fault::parse_stall("4:6:2").unwrap()])
            .validate(4)
            .unwrap_err();
        assert!(e.contains("drone 4 does not exist"), "{e}");
        assert!(Fault::parse_stall("1:6").is_err());
        assert!(Fault::parse_stall("x:6:2").is_err());
        assert!(Fault::parse_radio_loss("-1:3").is_err());
        let c = Faults(vec![Fault::parse_crash("3:4.5").unwrap()]);
        c.validate(4).unwrap();
        assert_eq!(c.crash(3), Some(4.5));
        assert_eq!(c.crash(2), None);
        assert_eq!(c.radio_silent(4.5).collect::<Vec<_>>(), vec![3]);
        let e = Faults(vec![Fault::parse_crash("7:1").unwrap()])
            .validate(4)
            .unwrap_err();
        assert!(e.contains("--crash: drone 7 does not exist"), "{e}");
        let e = c.validate_times(4.0).unwrap_err();
        assert!(
            e.contains("--crash") && e.contains("past the flight"),
            "{e}"
        );
        c.validate_times(12.0).unwrap();
        assert!(Fault::parse_crash("1").is_err() && Fault::parse_crash("1:x").is_err());
        let e = Faults(vec![Fault::parse_gust("31:1:1").unwrap()])
            .validate(4)
            .unwrap_err();
        assert!(e.contains("SPEED"), "{e}");
    }
}
