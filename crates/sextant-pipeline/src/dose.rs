//! The detector's ionising dose over a run, integrated from the particle flux along the orbit
//! (`radiation.integrate_dose`).
//!
//! # Model
//! `D(t) = D₀ + k · ∫₀ᵗ Φ(τ) dτ + Ḋ_s · t`: `D₀` the model's `effects.dose_krad` at stamp 0,
//! `k` the dose of one particle per cm² ([`RadiationConfig::dose_krad_per_particle_cm2`]),
//! `Φ` the flux where the spacecraft is (the SAA box's inside it, the quiet one outside), `Ḋ_s`
//! `shielded_dose_krad_per_year`. The integral is a midpoint sum over fixed steps of
//! [`DOSE_STEP_S`] from stamp 0 (the SAA is crossed in ~10 minutes) plus the part step up to `t`,
//! so the dose is a function of the stamp alone: frames requested in any order get the same dose
//! (and so the same hot pixels), like their noise.
//!
//! The hot pixels follow the dose in steps of one expected hot pixel
//! ([`DoseIntegrator::pattern_dose_krad`]): the detector's fixed pattern is redrawn only then.

use crate::environment::Environment;
use anyhow::{ensure, Result};
use sextant_core::sim::radiation::RadiationConfig;
use sextant_core::world::orbit::sub_satellite_point_deg;
use sextant_msgs::builtin_interfaces::Time;

/// The integration step, s.
pub const DOSE_STEP_S: f64 = 30.0;
/// The longest run whose dose is integrated, s (ten years: 10.5 million steps, 84 MB).
pub const MAX_DOSE_SPAN_S: f64 = 10.0 * SECONDS_PER_YEAR;
/// A Julian year, s.
pub const SECONDS_PER_YEAR: f64 = 365.25 * 86_400.0;

/// The dose at any stamp of a run; keeps the cumulative dose at every step up to the latest
/// stamp asked for.
#[derive(Clone, Debug)]
pub struct DoseIntegrator {
    cfg: RadiationConfig,
    start_krad: f64,
    /// The particle part of the dose at `k · DOSE_STEP_S`, krad.
    cumulative_krad: Vec<f64>,
}

impl DoseIntegrator {
    /// The dose of `cfg`'s particles (and its shielded rate) on top of `start_krad` at stamp 0.
    pub fn new(cfg: &RadiationConfig, start_krad: f64) -> DoseIntegrator {
        DoseIntegrator { cfg: *cfg, start_krad, cumulative_krad: vec![0.0] }
    }

    /// The flux where the spacecraft is `t_s` after stamp 0, per cm² per s.
    fn flux_at(&self, env: &Environment, t_s: f64) -> Result<f64> {
        let stamp = Time::from_secs_f64(t_s).ok_or_else(|| anyhow::anyhow!("stamp {t_s} s is out of range"))?;
        let epoch = env.epoch_at(stamp);
        let state = env.orbit().state(epoch)?;
        let (lat, lon) = sub_satellite_point_deg(&state.position_m, epoch);
        Ok(self.cfg.flux_at(lat, lon).0)
    }

    /// The dose at `stamp`, krad(Si). Errors for a stamp before 0 or after [`MAX_DOSE_SPAN_S`],
    /// or an orbit without a state there (an external one: refused by the configuration).
    pub fn dose_at(&mut self, env: &Environment, stamp: Time) -> Result<f64> {
        let t_s = stamp.as_secs_f64();
        ensure!(
            (0.0..=MAX_DOSE_SPAN_S).contains(&t_s),
            "radiation.integrate_dose: stamp {t_s} s is outside 0..{MAX_DOSE_SPAN_S} s (ten years from stamp 0)"
        );
        let k = (t_s / DOSE_STEP_S).floor() as usize;
        let per_particle = self.cfg.dose_krad_per_particle_cm2();
        while self.cumulative_krad.len() <= k {
            let j = self.cumulative_krad.len() - 1;
            let flux = self.flux_at(env, (j as f64 + 0.5) * DOSE_STEP_S)?;
            let last = self.cumulative_krad[j];
            self.cumulative_krad.push(last + per_particle * flux * DOSE_STEP_S);
        }
        let rest_s = t_s - k as f64 * DOSE_STEP_S;
        let part = if rest_s > 0.0 {
            per_particle * self.flux_at(env, k as f64 * DOSE_STEP_S + 0.5 * rest_s)? * rest_s
        } else {
            0.0
        };
        Ok(self.start_krad
            + self.cumulative_krad[k]
            + part
            + self.cfg.shielded_dose_krad_per_year * t_s / SECONDS_PER_YEAR)
    }

    /// The dose the fixed pattern is drawn at for a dose of `dose_krad`: `D₀` plus whole steps of
    /// one expected new hot pixel (`1 / (hot_pixel_fraction_per_krad · pixels)` krad), so the
    /// pattern is redrawn as each one appears, not every frame. `D₀` itself without growth.
    pub fn pattern_dose_krad(&self, dose_krad: f64, hot_pixel_fraction_per_krad: f64, pixels: usize) -> f64 {
        let per_pixel_krad = 1.0 / (hot_pixel_fraction_per_krad * pixels as f64);
        if !per_pixel_krad.is_finite() || per_pixel_krad <= 0.0 {
            return self.start_krad;
        }
        self.start_krad + ((dose_krad - self.start_krad) / per_pixel_krad).floor().max(0.0) * per_pixel_krad
    }
}
