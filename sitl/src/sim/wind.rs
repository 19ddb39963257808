//! The wind a drone flies in: a steady mean, discrete 1-cosine gusts and
//! Dryden-like turbulence.
//!
//! The mean and the gusts are one field shared by the swarm (a gust is tens
//! of metres across, the formation a few): every drone builds the same gust
//! schedule from the run's seed. The turbulence is the small-scale part and
//! differs per drone: per axis a first-order Gauss–Markov process (the
//! Dryden longitudinal spectrum is first order) with time constant L / V,
//! L the length scale and V the drone's airspeed (at least 1 m/s).

use ground::rng::SplitMix64;

use super::{GaussMarkov, SimConfig};

/// How far ahead the random gust schedule reaches, s after the launch.
const GUST_HORIZON_S: f64 = 600.0;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Gust {
    start: f64,
    length: f64,
    /// Peak velocity, ENU m/s.
    peak: [f64; 3],
}

impl Gust {
    fn at(&self, t: f64) -> [f64; 3] {
        let u = (t - self.start) / self.length;
        if !(0.0..=1.0).contains(&u) {
            return [0.0; 3];
        }
        let s = 0.5 * (1.0 - (2.0 * std::f64::consts::PI * u).cos());
        self.peak.map(|x| x * s)
    }
}

/// One drone's wind.
#[derive(Debug, Clone)]
pub struct Wind {
    mean: [f64; 3],
    gusts: Vec<Gust>,
    turbulence: [GaussMarkov; 3],
    length_m: f64,
    rng: SplitMix64,
}

impl Wind {
    /// Drone `k`'s wind under `cfg` (injected gusts included).
    pub fn new(cfg: &SimConfig, k: usize) -> Wind {
        let dir = cfg.wind_dir_deg.to_radians();
        let mean = [cfg.wind_m_s * dir.cos(), cfg.wind_m_s * dir.sin(), 0.0];
        let mut gusts = random_gusts(cfg, dir);
        for (speed, start, length) in cfg.faults.gusts() {
            gusts.push(Gust {
                start,
                length,
                peak: [speed * dir.cos(), speed * dir.sin(), 0.0],
            });
        }
        let mut rng = SplitMix64::new(
            cfg.seed.wrapping_mul(0xA24B_AED4_963E_E407)
                ^ (k as u64 + 1).wrapping_mul(0x9FB2_1C65_1E98_DF25),
        );
        let sigma = cfg.turbulence();
        let tau = cfg.turbulence_length_m / 3.0;
        let turbulence = [
            GaussMarkov::new(sigma, tau, &mut rng),
            GaussMarkov::new(sigma, tau, &mut rng),
            GaussMarkov::new(0.5 * sigma, tau, &mut rng),
        ];
        Wind {
            mean,
            gusts,
            turbulence,
            length_m: cfg.turbulence_length_m,
            rng,
        }
    }

    /// The wind at `t` s after the launch, stepping the turbulence by `h`
    /// s at airspeed `airspeed` m/s. ENU m/s.
    pub fn step(&mut self, t: f64, h: f64, airspeed: f64) -> [f64; 3] {
        let tau = self.length_m / airspeed.max(1.0);
        let mut w = self.mean;
        for (c, g) in self.turbulence.iter_mut().enumerate() {
            w[c] += g.step_with(h, tau, &mut self.rng);
        }
        for g in &self.gusts {
            let v = g.at(t);
            for c in 0..3 {
                w[c] += v[c];
            }
        }
        w
    }

    /// The shared part (mean and gusts) at `t`, without turbulence.
    pub fn shared_at(&self, t: f64) -> [f64; 3] {
        let mut w = self.mean;
        for g in &self.gusts {
            let v = g.at(t);
            for c in 0..3 {
                w[c] += v[c];
            }
        }
        w
    }
}

/// Poisson arrivals (mean spacing `gust_interval_s`), 1–3 s long, peak
/// uniform in [½, 1] × `gust_m_s`, within ±45° of the mean wind's
/// direction. From the seed alone, so every drone sees the same gusts.
fn random_gusts(cfg: &SimConfig, dir: f64) -> Vec<Gust> {
    let mut gusts = Vec::new();
    if cfg.gust_m_s <= 0.0 {
        return gusts;
    }
    let mut rng = SplitMix64::new(cfg.seed.wrapping_mul(0xD1B5_4A32_D192_ED03) ^ 0x6A09_E667);
    let mut t = 0.0;
    loop {
        t += -cfg.gust_interval_s * (1.0 - rng.unit()).ln();
        if t > GUST_HORIZON_S {
            return gusts;
        }
        let length = 1.0 + 2.0 * rng.unit();
        let speed = cfg.gust_m_s * (0.5 + 0.5 * rng.unit());
        let a = dir + std::f64::consts::FRAC_PI_4 * (2.0 * rng.unit() - 1.0);
        gusts.push(Gust {
            start: t,
            length,
            peak: [speed * a.cos(), speed * a.sin(), 0.0],
        });
        t += length;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Fault, Faults};

    #[test]
    fn gusts_are_shared_and_bounded_by_their_peak() {
        let cfg = SimConfig {
            wind_m_s: 3.0,
            gust_m_s: 5.0,
            turbulence_m_s: Some(0.0),
            ..SimConfig::default()
        };
        let (a, b) = (Wind::new(&cfg, 0), Wind::new(&cfg, 3));
        let mut top: f64 = 0.0;
        for i in 0..6000 {
            let t = i as f64 * 0.01;
            assert_eq!(a.shared_at(t), b.shared_at(t));
            let w = a.shared_at(t);
            top = top.max(((w[0] - 3.0).powi(2) + w[1].powi(2)).sqrt());
        }
        assert!(top > 2.5 && top <= 5.0 + 1e-9, "largest gust {top}");
    }

    #[test]
    fn an_injected_gust_peaks_at_its_middle() {
        let cfg = SimConfig {
            faults: Faults(vec![Fault::Gust {
                speed: 6.0,
                t: 4.0,
                duration: 2.0,
            }]),
            ..SimConfig::default()
        };
        let w = Wind::new(&cfg, 0);
        assert_eq!(w.shared_at(3.9), [0.0; 3]);
        assert!((w.shared_at(5.0)[0] - 6.0).abs() < 1e-9);
        assert_eq!(w.shared_at(6.1), [0.0; 3]);
    }
}
