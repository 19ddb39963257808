//! The simulated world beyond the ideal point mass: a PX4-like multicopter
//! ([`multicopter`]), the wind it flies in ([`wind`]), the noisy state
//! estimate it reports ([`estimate`]) and injected faults ([`faults`]).
//! The multicopter and the ideal [`point_mass`] are one [`vehicle::Vehicle`]
//! to the autopilot that flies them (`sitl/src/autopilot.rs`).
//!
//! [`SimConfig`] is the scenario's `[sim]` table and the `sitl run` /
//! `sitl sweep` flags, validated with the field named in every error.
//! `model = "ideal"` (the default) flies the point mass of
//! [`point_mass`]; `model = "px4"` flies
//! [`multicopter::Multicopter`]. Every random draw comes from `seed`, so a
//! run repeats exactly; `docs/metrics.md` documents the defaults.

pub mod args;
pub mod estimate;
pub mod faults;
pub mod limits;
pub mod multicopter;
pub mod point_mass;
pub mod vehicle;
pub mod wind;

pub use faults::{Fault, Faults};
pub use limits::MAX_WIND_M_S;

use ground::rng::SplitMix64;

/// Which vehicle model the simulated autopilot flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    /// The point mass under a PD law ([`point_mass`]).
    Ideal,
    /// The PX4-like multicopter ([`multicopter`]).
    Px4,
}

impl Model {
    /// Every model.
    pub const ALL: [Model; 2] = [Model::Ideal, Model::Px4];

    /// The model's name, as `--model` and `[sim] model` spell it.
    pub fn name(self) -> &'static str {
        match self {
            Model::Ideal => "ideal",
            Model::Px4 => "px4",
        }
    }

    /// The model a `--model` or `[sim] model` value names.
    pub fn from_name(name: &str) -> Option<Model> {
        Model::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The tracking budget a scenario without `[robust] tracking_m` is
    /// planned with for this model, m: the largest tracking error of its
    /// calm flights (docs/robustness.md: the px4 model's per-run maximum
    /// is 0.137 m at the median and 0.172 m at most on the paper corridor;
    /// the point mass tracks to 3 mm). Wind and noise need more: choose
    /// it from `sitl sweep`'s tracking figures (README).
    pub fn tracking_budget_m(self) -> f64 {
        match self {
            Model::Ideal => 0.0,
            Model::Px4 => 0.15,
        }
    }
}

/// Every parameter of the simulated world (see `docs/metrics.md`).
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// The vehicle model.
    pub model: Model,
    /// Seed of wind, gusts and estimate noise.
    pub seed: u64,
    /// Vehicle mass, kg.
    pub mass_kg: f64,
    /// Linear drag coefficient, N per m/s of airspeed.
    pub drag_n_per_m_s: f64,
    /// Largest tilt of the thrust vector from vertical, degrees.
    pub max_tilt_deg: f64,
    /// Largest thrust over weight.
    pub thrust_to_weight: f64,
    /// Time constant of the attitude/thrust response, s.
    pub attitude_tau_s: f64,
    /// Position loop gain (horizontal), 1/s.
    pub pos_p: f64,
    /// Position loop gain (vertical), 1/s.
    pub pos_p_z: f64,
    /// Velocity loop P gain (horizontal), 1/s.
    pub vel_p: f64,
    /// Velocity loop I gain (horizontal), 1/s².
    pub vel_i: f64,
    /// Velocity loop D gain (horizontal), dimensionless.
    pub vel_d: f64,
    /// Velocity loop P gain (vertical), 1/s.
    pub vel_p_z: f64,
    /// Velocity loop I gain (vertical), 1/s².
    pub vel_i_z: f64,
    /// Largest horizontal velocity setpoint of the position loop, m/s.
    pub vel_max_xy: f64,
    /// Latency of the setpoint link (companion → autopilot), ms.
    pub latency_ms: f64,
    /// Mean wind speed, m/s.
    pub wind_m_s: f64,
    /// Direction the mean wind blows towards, degrees counter-clockwise from +x (east).
    pub wind_dir_deg: f64,
    /// Peak speed of the random discrete 1-cosine gusts on top of the mean, m/s.
    pub gust_m_s: f64,
    /// Mean time between two random gusts, s.
    pub gust_interval_s: f64,
    /// Standard deviation of the Dryden-like turbulence per axis, m/s
    /// (`None`: 15 % of the mean wind).
    pub turbulence_m_s: Option<f64>,
    /// Turbulence length scale L (its time constant is L / airspeed), m.
    pub turbulence_length_m: f64,
    /// Position estimate noise, 1 σ per axis, m.
    pub noise_m: f64,
    /// Correlation time of the position noise, s.
    pub noise_tau_s: f64,
    /// Velocity estimate noise, 1 σ per axis, m/s.
    pub velocity_noise_m_s: f64,
    /// Random-walk rate of the position estimate's bias, m/√s.
    pub bias_m_per_sqrt_s: f64,
    /// Injected faults.
    pub faults: Faults,
}

impl Default for SimConfig {
    fn default() -> Self {
        // A small (≈ 1 kg, 250–450 mm) quadrotor on PX4's default
        // multicopter position-control gains (MPC_XY_P, MPC_XY_VEL_*_ACC,
        // MPC_Z_*), GNSS-grade estimate noise and a calm day.
        SimConfig {
            model: Model::Ideal,
            seed: 1,
            mass_kg: 1.0,
            drag_n_per_m_s: 0.25,
            max_tilt_deg: 35.0,
            thrust_to_weight: 2.0,
            attitude_tau_s: 0.1,
            pos_p: 0.95,
            pos_p_z: 1.0,
            vel_p: 1.8,
            vel_i: 0.4,
            vel_d: 0.2,
            vel_p_z: 4.0,
            vel_i_z: 2.0,
            vel_max_xy: 12.0,
            latency_ms: 20.0,
            wind_m_s: 0.0,
            wind_dir_deg: 0.0,
            gust_m_s: 0.0,
            gust_interval_s: 5.0,
            turbulence_m_s: None,
            turbulence_length_m: 20.0,
            noise_m: 0.02,
            noise_tau_s: 0.2,
            velocity_noise_m_s: 0.05,
            bias_m_per_sqrt_s: 0.005,
            faults: Faults::default(),
        }
    }
}

impl SimConfig {
    /// The turbulence σ in use, m/s.
    pub fn turbulence(&self) -> f64 {
        self.turbulence_m_s.unwrap_or(0.15 * self.wind_m_s)
    }

    /// The world's main settings, for `sweep.json` and `flight.json`.
    pub fn summary(&self) -> std::collections::BTreeMap<String, serde_json::Value> {
        let c = self;
        let mut m = std::collections::BTreeMap::new();
        let mut put = |k: &str, v: serde_json::Value| {
            m.insert(k.to_string(), v);
        };
        put("model", c.model.name().into());
        put("wind_m_s", c.wind_m_s.into());
        put("wind_dir_deg", c.wind_dir_deg.into());
        put("gust_m_s", c.gust_m_s.into());
        put("turbulence_m_s", c.turbulence().into());
        put("noise_m", c.noise_m.into());
        put("bias_m_per_sqrt_s", c.bias_m_per_sqrt_s.into());
        put("latency_ms", c.latency_ms.into());
        put("mass_kg", c.mass_kg.into());
        put("drag_n_per_m_s", c.drag_n_per_m_s.into());
        put("attitude_tau_s", c.attitude_tau_s.into());
        put("faults", format!("{:?}", c.faults.0).into());
        m
    }

    /// Whether anything differs from the ideal world.
    pub fn is_ideal(&self) -> bool {
        self.model == Model::Ideal && self.faults.is_empty()
    }

    /// Checks every field against its physical range; the error names the
    /// field as it is spelled in the `[sim]` table.
    pub fn validate(&self, drones: usize) -> Result<(), String> {
        let check = |name: &str, v: f64, lo: f64, hi: f64, what: &str| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(format!("sim.{name} = {v}: {what}"))
            }
        };
        let positive = |name: &str, v: f64, hi: f64| {
            if v.is_finite() && v > 0.0 && v <= hi {
                Ok(())
            } else {
                Err(format!("sim.{name} = {v}: must be > 0 and ≤ {hi}"))
            }
        };
        positive("mass_kg", self.mass_kg, 100.0)?;
        check(
            "drag_n_per_m_s",
            self.drag_n_per_m_s,
            0.0,
            100.0,
            "must be in [0, 100]",
        )?;
        check(
            "max_tilt_deg",
            self.max_tilt_deg,
            1.0,
            80.0,
            "must be in [1, 80]",
        )?;
        check(
            "thrust_to_weight",
            self.thrust_to_weight,
            1.05,
            10.0,
            "must be in [1.05, 10] (the vehicle must lift itself)",
        )?;
        check(
            "attitude_tau_s",
            self.attitude_tau_s,
            0.0,
            2.0,
            "must be in [0, 2]",
        )?;
        for (name, v) in [
            ("pos_p", self.pos_p),
            ("pos_p_z", self.pos_p_z),
            ("vel_p", self.vel_p),
            ("vel_p_z", self.vel_p_z),
        ] {
            positive(name, v, 50.0)?;
        }
        for (name, v) in [
            ("vel_i", self.vel_i),
            ("vel_d", self.vel_d),
            ("vel_i_z", self.vel_i_z),
        ] {
            check(name, v, 0.0, 50.0, "must be in [0, 50]")?;
        }
        positive("vel_max_xy", self.vel_max_xy, 50.0)?;
        check(
            "latency_ms",
            self.latency_ms,
            0.0,
            1000.0,
            "must be in [0, 1000]",
        )?;
        let wind_range = format!("must be in [0, {MAX_WIND_M_S}] m/s");
        check("wind_m_s", self.wind_m_s, 0.0, MAX_WIND_M_S, &wind_range)?;
        check("gust_m_s", self.gust_m_s, 0.0, MAX_WIND_M_S, &wind_range)?;
        check(
            "wind_dir_deg",
            self.wind_dir_deg,
            -360.0,
            360.0,
            "must be in [-360, 360]",
        )?;
        positive("gust_interval_s", self.gust_interval_s, 1e4)?;
        if let Some(t) = self.turbulence_m_s {
            check("turbulence_m_s", t, 0.0, MAX_WIND_M_S, &wind_range)?;
        }
        positive("turbulence_length_m", self.turbulence_length_m, 1e4)?;
        check("noise_m", self.noise_m, 0.0, 10.0, "must be in [0, 10] m")?;
        positive("noise_tau_s", self.noise_tau_s, 100.0)?;
        check(
            "velocity_noise_m_s",
            self.velocity_noise_m_s,
            0.0,
            10.0,
            "must be in [0, 10] m/s",
        )?;
        check(
            "bias_m_per_sqrt_s",
            self.bias_m_per_sqrt_s,
            0.0,
            1.0,
            "must be in [0, 1]",
        )?;
        self.faults.validate(drones)
    }

    /// The defaults with the scenario's `[sim]` table (if any) over them.
    pub fn from_table(table: Option<&toml::Table>) -> Result<SimConfig, String> {
        match table {
            Some(t) => SimConfig::default().apply_table(t),
            None => Ok(SimConfig::default()),
        }
    }

    /// Applies the scenario's `[sim]` table over `self`.
    pub fn apply_table(mut self, table: &toml::Table) -> Result<SimConfig, String> {
        for (key, value) in table {
            let num = || -> Result<f64, String> {
                value
                    .as_float()
                    .or_else(|| value.as_integer().map(|i| i as f64))
                    .ok_or_else(|| format!("sim.{key} = {value}: expected a number"))
            };
            match key.as_str() {
                "model" => {
                    self.model = value.as_str().and_then(Model::from_name).ok_or_else(|| {
                        format!("sim.model = {value}: expected \"ideal\" or \"px4\"")
                    })?
                }
                "seed" => {
                    self.seed = value.as_integer().filter(|&i| i >= 0).ok_or_else(|| {
                        format!("sim.seed = {value}: expected a non-negative integer")
                    })? as u64
                }
                "turbulence_m_s" => self.turbulence_m_s = Some(num()?),
                name => {
                    let Some(field) = self.number_mut(name) else {
                        return Err(format!(
                            "sim.{name}: unknown field (known: model, seed, turbulence_m_s, {})",
                            NUMBER_FIELDS.join(", ")
                        ));
                    };
                    *field = num()?;
                }
            }
        }
        Ok(self)
    }

    fn number_mut(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "mass_kg" => &mut self.mass_kg,
            "drag_n_per_m_s" => &mut self.drag_n_per_m_s,
            "max_tilt_deg" => &mut self.max_tilt_deg,
            "thrust_to_weight" => &mut self.thrust_to_weight,
            "attitude_tau_s" => &mut self.attitude_tau_s,
            "pos_p" => &mut self.pos_p,
            "pos_p_z" => &mut self.pos_p_z,
            "vel_p" => &mut self.vel_p,
            "vel_i" => &mut self.vel_i,
            "vel_d" => &mut self.vel_d,
            "vel_p_z" => &mut self.vel_p_z,
            "vel_i_z" => &mut self.vel_i_z,
            "vel_max_xy" => &mut self.vel_max_xy,
            "latency_ms" => &mut self.latency_ms,
            "wind_m_s" => &mut self.wind_m_s,
            "wind_dir_deg" => &mut self.wind_dir_deg,
            "gust_m_s" => &mut self.gust_m_s,
            "gust_interval_s" => &mut self.gust_interval_s,
            "turbulence_length_m" => &mut self.turbulence_length_m,
            "noise_m" => &mut self.noise_m,
            "noise_tau_s" => &mut self.noise_tau_s,
            "velocity_noise_m_s" => &mut self.velocity_noise_m_s,
            "bias_m_per_sqrt_s" => &mut self.bias_m_per_sqrt_s,
            _ => return None,
        })
    }
}

const NUMBER_FIELDS: [&str; 23] = [
    "mass_kg",
    "drag_n_per_m_s",
    "max_tilt_deg",
    "thrust_to_weight",
    "attitude_tau_s",
    "pos_p",
    "pos_p_z",
    "vel_p",
    "vel_i",
    "vel_d",
    "vel_p_z",
    "vel_i_z",
    "vel_max_xy",
    "latency_ms",
    "wind_m_s",
    "wind_dir_deg",
    "gust_m_s",
    "gust_interval_s",
    "turbulence_length_m",
    "noise_m",
    "noise_tau_s",
    "velocity_noise_m_s",
    "bias_m_per_sqrt_s",
];

/// A first-order Gauss–Markov process with stationary σ and correlation
/// time τ, stepped exactly (the discrete AR(1) of the continuous process).
#[derive(Debug, Clone)]
pub struct GaussMarkov {
    sigma: f64,
    tau: f64,
    /// The current value.
    pub x: f64,
}

impl GaussMarkov {
    /// A process started in its stationary distribution.
    pub fn new(sigma: f64, tau: f64, rng: &mut SplitMix64) -> GaussMarkov {
        GaussMarkov {
            sigma,
            tau,
            x: sigma * rng.gaussian(),
        }
    }

    /// Advances by `h` s with time constant `tau` (s, > 0).
    pub fn step_with(&mut self, h: f64, tau: f64, rng: &mut SplitMix64) -> f64 {
        let phi = (-h / tau).exp();
        self.x = phi * self.x + self.sigma * (1.0 - phi * phi).sqrt() * rng.gaussian();
        self.x
    }

    /// Advances by `h` s.
    pub fn step(&mut self, h: f64, rng: &mut SplitMix64) -> f64 {
        self.step_with(h, self.tau, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_fields_are_read_and_bad_values_name_the_field() {
        let t: toml::Table = "model = \"px4\"\nmass_kg = 1.5\nwind_m_s = 3\nseed = 9"
            .parse()
            .unwrap();
        let c = SimConfig::default().apply_table(&t).unwrap();
        assert_eq!(
            (c.model, c.mass_kg, c.wind_m_s, c.seed),
            (Model::Px4, 1.5, 3.0, 9)
        );
        c.validate(4).unwrap();
        for (text, field) in [
            ("mass_kg = -1", "sim.mass_kg"),
            ("drag_n_per_m_s = -0.1", "sim.drag_n_per_m_s"),
            ("gust_m_s = 31", "sim.gust_m_s"),
            ("noise_m = -0.01", "sim.noise_m"),
            ("wind_m_s = nan", "sim.wind_m_s"),
        ] {
            let t: toml::Table = text.parse().unwrap();
            let e = SimConfig::default()
                .apply_table(&t)
                .and_then(|c| c.validate(4).map(|_| c))
                .unwrap_err();
            assert!(e.contains(field), "{text}: {e}");
        }
        let t: toml::Table = "masss = 1".parse().unwrap();
        assert!(SimConfig::default()
            .apply_table(&t)
            .unwrap_err()
            .contains("sim.masss"));
        let t: toml::Table = "model = \"jsbsim\"".parse().unwrap();
        assert!(SimConfig::default()
            .apply_table(&t)
            .unwrap_err()
            .contains("sim.model"));
    }

    #[test]
    fn gauss_markov_keeps_its_stationary_sigma() {
        let mut rng = SplitMix64::new(7);
        let mut g = GaussMarkov::new(0.5, 0.2, &mut rng);
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let x = g.step(0.005, &mut rng);
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let sd = (s2 / n as f64 - mean * mean).sqrt();
        assert!((sd - 0.5).abs() < 0.05, "σ {sd}");
        assert!(mean.abs() < 0.05, "mean {mean}");
    }
}
