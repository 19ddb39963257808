//! The state estimate an autopilot flies on and reports: the true state plus
//! position noise (Gauss–Markov, σ `noise_m`, correlation `noise_tau_s`:
//! an EKF's output wanders smoothly rather than jumping), a bias that
//! random-walks (`bias_m_per_sqrt_s`, horizontal; GNSS drift) and velocity
//! noise. The controller closes its loops on this estimate, so the bias
//! moves the vehicle itself; LOCAL_POSITION_NED carries it.

use ground::rng::SplitMix64;

use super::{GaussMarkov, SimConfig};

/// One drone's estimator error.
#[derive(Debug, Clone)]
pub struct Estimate {
    position: [GaussMarkov; 3],
    velocity: [GaussMarkov; 3],
    bias: [f64; 3],
    bias_rate: f64,
    rng: SplitMix64,
}

/// Correlation time of the velocity noise, s.
const VELOCITY_NOISE_TAU_S: f64 = 0.05;

impl Estimate {
    /// Drone `k`'s estimator under `cfg`.
    pub fn new(cfg: &SimConfig, k: usize) -> Estimate {
        let mut rng = SplitMix64::new(
            cfg.seed.wrapping_mul(0xE703_7ED1_A0B4_28DB)
                ^ (k as u64 + 1).wrapping_mul(0x8EBC_6AF0_9C88_C6E3),
        );
        let gm = |s: f64, tau: f64, rng: &mut SplitMix64| {
            [
                GaussMarkov::new(s, tau, rng),
                GaussMarkov::new(s, tau, rng),
                GaussMarkov::new(s, tau, rng),
            ]
        };
        Estimate {
            position: gm(cfg.noise_m, cfg.noise_tau_s, &mut rng),
            velocity: gm(cfg.velocity_noise_m_s, VELOCITY_NOISE_TAU_S, &mut rng),
            bias: [0.0; 3],
            bias_rate: cfg.bias_m_per_sqrt_s,
            rng,
        }
    }

    /// Steps the errors by `h` s and returns the estimate of (p, v).
    pub fn step(&mut self, h: f64, p: [f64; 3], v: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        let (mut pe, mut ve) = (p, v);
        for c in 0..3 {
            if c < 2 {
                self.bias[c] += self.bias_rate * h.sqrt() * self.rng.gaussian();
            }
            pe[c] += self.bias[c] + self.position[c].step(h, &mut self.rng);
            ve[c] += self.velocity[c].step(h, &mut self.rng);
        }
        (pe, ve)
    }
}
