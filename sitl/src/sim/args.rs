//! The simulated world's flags of `sitl run`, and how a scenario's `[sim]`
//! table and the flags make one [`SimConfig`].

use clap::Args;

use super::{Fault, Faults, Model, SimConfig};

/// `sitl run`'s world flags (over the scenario's `[sim]` table).
#[derive(Args, Clone, Default, Debug)]
pub struct SimArgs {
    /// Vehicle model: ideal (point mass, the default) | px4 (PX4-like multicopter).
    #[arg(long)]
    pub model: Option<String>,
    /// Seed of wind, gusts and estimate noise (default 1, or [sim] seed).
    #[arg(long)]
    pub sim_seed: Option<u64>,
    /// Mean wind, m/s (px4 model).
    #[arg(long)]
    pub wind: Option<f64>,
    /// Position estimate noise, 1 σ, m (px4 model).
    #[arg(long)]
    pub noise: Option<f64>,
    /// DRONE:T:DURATION — the drone's autopilot stops following setpoints
    /// for DURATION s from T s after the launch (px4 model; repeatable).
    #[arg(long, value_name = "DRONE:T:DURATION")]
    pub stall: Vec<String>,
    /// DRONE:T — the drone's radio goes silent T s after the launch (repeatable).
    #[arg(long, value_name = "DRONE:T")]
    pub radio_loss: Vec<String>,
    /// DRONE:T — the drone's companion computer dies T s after the launch:
    /// radio and setpoints stop, its autopilot holds, then lands (repeatable).
    #[arg(long, value_name = "DRONE:T")]
    pub crash: Vec<String>,
    /// SPEED:T:DURATION — a 1-cosine gust of peak SPEED m/s from T s after
    /// the launch (px4 model; repeatable).
    #[arg(long, value_name = "SPEED:T:DURATION")]
    pub gust: Vec<String>,
}

/// Parses a `--model` value.
pub fn parse_model(s: &str) -> Result<Model, String> {
    Model::from_name(s).ok_or_else(|| format!("--model {s}: expected ideal or px4"))
}

impl SimArgs {
    /// The scenario's `[sim]` table (`table`), then these flags, validated
    /// for a formation of `drones`.
    pub fn config(&self, table: Option<&toml::Table>, drones: usize) -> Result<SimConfig, String> {
        let mut c = SimConfig::from_table(table)?;
        if let Some(m) = &self.model {
            c.model = parse_model(m)?;
        }
        if let Some(s) = self.sim_seed {
            c.seed = s;
        }
        if let Some(w) = self.wind {
            c.wind_m_s = w;
        }
        if let Some(n) = self.noise {
            c.noise_m = n;
        }
        for s in &self.stall {
            c.faults.0.push(Fault::parse_stall(s)?);
        }
        for s in &self.radio_loss {
            c.faults.0.push(Fault::parse_radio_loss(s)?);
        }
        for s in &self.crash {
            c.faults.0.push(Fault::parse_crash(s)?);
        }
        for s in &self.gust {
            c.faults.0.push(Fault::parse_gust(s)?);
        }
        finish(c, drones)
    }
}

/// Validates `c` for a formation of `drones`; the faults of the vehicle
/// model need the px4 model.
pub fn finish(c: SimConfig, drones: usize) -> Result<SimConfig, String> {
    c.validate(drones)?;
    let needs_px4 = c
        .faults
        .0
        .iter()
        .any(|f| matches!(f, Fault::Stall { .. } | Fault::Gust { .. }));
    if needs_px4 && c.model == Model::Ideal {
        return Err(
            "--stall and --gust act on the vehicle: they need --model px4 (or [sim] model = \"px4\")"
                .into(),
        );
    }
    Ok(c)
}

impl Faults {
    /// Whether these faults can run with `--processes` (the radio loss is
    /// simulated in the thread harness's network only).
    pub fn processes_ok(&self) -> Result<(), String> {
        if self.has_radio_loss() {
            Err("--radio-loss is simulated in thread mode only (not with --processes)".into())
        } else {
            Ok(())
        }
    }
}
