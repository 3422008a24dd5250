//! Particle hits: cosmic rays and trapped protons crossing the detector during an exposure.
//!
//! # Model (one frame)
//! - **Count**: Poisson with mean `flux_per_cm2_s · A · exposure_s`, `A` the detector's area
//!   (`width_px · height_px · pixel_pitch_um²`; 0.317 cm² for the default 1024x1024 at 5.5 µm).
//! - **Direction**: isotropic over the half-space in front of the sensitive layer. The flux through
//!   a plane is cosine-weighted, so `cos θ = √U` (U uniform on [0, 1)); the azimuth is uniform.
//! - **Track**: a straight chord through the sensitive layer of `depth_um`; its image on the
//!   detector runs `depth_um · tan θ / pixel_pitch_um` pixels (capped at `max_track_px`), centred on a
//!   point uniform over the frame.
//! - **Charge**: `deposit_e_per_um` along the 3-D path (`depth_um / cos θ`), times a log-normal
//!   factor `exp(deposit_log_sigma · z)` for the straggling and the spectrum's spread. A
//!   minimum-ionising particle leaves ~80 e⁻/µm in silicon; protons of tens of MeV (the South
//!   Atlantic Anomaly's) several times that. The charge is spread over the pixels by diffusion, a
//!   Gaussian of `diffusion_sigma_px` about every quarter-pixel step of the track.
//!
//! The charge is added to the pixels before read noise and the ADC, without shot noise of its own
//! (its spread is the log-normal's). The parameters are a model to set from a detector's
//! irradiation data; the defaults make tracks of 1–20 px and 10–100 DN, as star-tracker CMOS
//! sensors show in LEO.
//!
//! # Determinism
//! Frame `frame_index` draws its hits from `rng::stream(seed, [frame_index, HIT_STREAM_KEY])`: a key
//! no pixel row uses, so hits never change the frame's other noise.

use crate::camera::Camera;
use crate::error::{check, Result};
use crate::rng::stream;
use crate::sim::poisson::sample_poisson;
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// The particle environment of the detector. Off by default.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct RadiationConfig {
    /// Draw particle hits. Default false.
    pub enabled: bool,
    /// Particles per cm² per second outside the South Atlantic Anomaly (galactic cosmic rays
    /// and the trapped belts' fringe in LEO: ~1–10). Default 5.
    pub flux_per_cm2_s: f64,
    /// Sensitive (depletion) depth, µm. Default 10.
    pub depth_um: f64,
    /// Median charge per µm of path, electrons. Default 200.
    pub deposit_e_per_um: f64,
    /// Standard deviation of the deposit's log-normal factor (natural log). Default 0.8.
    pub deposit_log_sigma: f64,
    /// Charge diffusion, Gaussian σ in pixels. Default 0.3.
    pub diffusion_sigma_px: f64,
    /// The longest track drawn (grazing incidence), pixels. Default 50.
    pub max_track_px: f64,
    /// The South Atlantic Anomaly: where the orbit's sub-satellite point is inside it, the flux is
    /// its `flux_per_cm2_s` instead.
    pub saa: SaaBox,
    /// Integrate the detector's ionising dose over the run from the particle flux along the
    /// orbit (the SAA's inside its box), plus `shielded_dose_krad_per_year`, on top of
    /// `frame.effects.dose_krad` at stamp 0; the hot pixels grow with it
    /// ([`RadiationConfig::dose_krad_per_particle_cm2`]; the simulator's `DoseIntegrator`). Needs a
    /// propagated orbit. Default false: the dose stays `dose_krad`.
    pub integrate_dose: bool,
    /// Dose the hits do not bring, krad(Si) per year: electrons and low-energy protons stopped in
    /// the shielding but ionising behind it (LEO behind ~3 mm of aluminium: 1–5). Counted only
    /// with `integrate_dose`. Default 0.
    pub shielded_dose_krad_per_year: f64,
}

impl Default for RadiationConfig {
    fn default() -> Self {
        RadiationConfig {
            enabled: false,
            flux_per_cm2_s: 5.0,
            depth_um: 10.0,
            deposit_e_per_um: 200.0,
            deposit_log_sigma: 0.8,
            diffusion_sigma_px: 0.3,
            max_track_px: 50.0,
            saa: SaaBox::default(),
            integrate_dose: false,
            shielded_dose_krad_per_year: 0.0,
        }
    }
}

/// A latitude-longitude box of higher flux (the South Atlantic Anomaly at 400–800 km by default),
/// geocentric latitude and longitude east of Greenwich, degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct SaaBox {
    /// Southern edge, degrees. Default −50.
    pub lat_min_deg: f64,
    /// Northern edge, degrees. Default 0.
    pub lat_max_deg: f64,
    /// Western edge, degrees east (−180..180). Default −90.
    pub lon_min_deg: f64,
    /// Eastern edge, degrees east. Default 40.
    pub lon_max_deg: f64,
    /// Particles per cm² per second inside (trapped protons above ~10 MeV: 10²–10³). Default 300.
    pub flux_per_cm2_s: f64,
}

impl Default for SaaBox {
    fn default() -> Self {
        SaaBox { lat_min_deg: -50.0, lat_max_deg: 0.0, lon_min_deg: -90.0, lon_max_deg: 40.0, flux_per_cm2_s: 300.0 }
    }
}

impl SaaBox {
    /// Whether the point (geocentric latitude, longitude east, degrees) is inside.
    pub fn contains(&self, lat_deg: f64, lon_deg: f64) -> bool {
        (self.lat_min_deg..=self.lat_max_deg).contains(&lat_deg)
            && (self.lon_min_deg..=self.lon_max_deg).contains(&lon_deg)
    }
}

impl RadiationConfig {
    /// Reject unusable settings, naming the field.
    pub fn validate(&self) -> Result<()> {
        for (ok, field, value) in [
            (self.flux_per_cm2_s >= 0.0, "radiation.flux_per_cm2_s", self.flux_per_cm2_s),
            (self.depth_um > 0.0, "radiation.depth_um", self.depth_um),
            (self.deposit_e_per_um >= 0.0, "radiation.deposit_e_per_um", self.deposit_e_per_um),
            ((0.0..=3.0).contains(&self.deposit_log_sigma), "radiation.deposit_log_sigma", self.deposit_log_sigma),
            ((0.0..=3.0).contains(&self.diffusion_sigma_px), "radiation.diffusion_sigma_px", self.diffusion_sigma_px),
            ((0.0..=2000.0).contains(&self.max_track_px), "radiation.max_track_px", self.max_track_px),
            (self.saa.flux_per_cm2_s >= 0.0, "radiation.saa.flux_per_cm2_s", self.saa.flux_per_cm2_s),
            (self.saa.lat_min_deg <= self.saa.lat_max_deg, "radiation.saa.lat_min_deg", self.saa.lat_min_deg),
            (self.saa.lon_min_deg <= self.saa.lon_max_deg, "radiation.saa.lon_min_deg", self.saa.lon_min_deg),
            (
                self.shielded_dose_krad_per_year >= 0.0,
                "radiation.shielded_dose_krad_per_year",
                self.shielded_dose_krad_per_year,
            ),
        ] {
            check(ok && value.is_finite(), field, value, "finite and in range (see RadiationConfig)")?;
        }
        Ok(())
    }
}

/// Energy that makes one electron-hole pair in silicon, eV.
pub const SILICON_PAIR_ENERGY_EV: f64 = 3.6;
/// Density of silicon, g/cm³.
pub const SILICON_DENSITY_G_CM3: f64 = 2.33;
/// Joules per electronvolt.
const J_PER_EV: f64 = 1.602_176_634e-19;

impl RadiationConfig {
    /// The flux where the spacecraft's sub-satellite point is (geocentric latitude, longitude
    /// east, degrees), per cm² per s, and whether that is inside the SAA box: its flux inside,
    /// `flux_per_cm2_s` outside (whether hits are drawn at all is `enabled`'s).
    pub fn flux_at(&self, lat_deg: f64, lon_deg: f64) -> (f64, bool) {
        let in_saa = self.saa.contains(lat_deg, lon_deg);
        (if in_saa { self.saa.flux_per_cm2_s } else { self.flux_per_cm2_s }, in_saa)
    }

    /// The mean charge of one hit, electrons: `deposit_e_per_um · depth_um` times the mean of
    /// `1 / cos θ` over the cosine-weighted directions (`cos θ = √U`: 2) times the log-normal
    /// factor's mean, `exp(deposit_log_sigma² / 2)`. [`draw_hits`] draws with this mean.
    pub fn mean_hit_charge_e(&self) -> f64 {
        self.deposit_e_per_um * self.depth_um * 2.0 * (0.5 * self.deposit_log_sigma * self.deposit_log_sigma).exp()
    }

    /// The ionising dose one particle per cm² leaves in the sensitive layer, krad(Si): the mean
    /// hit's energy ([`SILICON_PAIR_ENERGY_EV`] a pair) over the layer's mass per cm²
    /// (`SILICON_DENSITY_G_CM3 · depth_um`). The defaults give 1.36e-10 krad: 0.021 krad a year
    /// at the quiet 5 /cm²/s, 1.3 krad a year inside the SAA's 300.
    pub fn dose_krad_per_particle_cm2(&self) -> f64 {
        let energy_j = self.mean_hit_charge_e() * SILICON_PAIR_ENERGY_EV * J_PER_EV;
        let mass_kg_per_cm2 = SILICON_DENSITY_G_CM3 * self.depth_um * 1e-4 * 1e-3;
        // 1 Gy = 1 J/kg = 100 rad = 0.1 krad.
        energy_j / mass_kg_per_cm2 * 0.1
    }
}

/// One particle's track on the detector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleHit {
    /// Centre of the track, pixels.
    pub x_px: f64,
    /// Centre of the track, pixels.
    pub y_px: f64,
    /// Length of the track's image, pixels (0 at normal incidence).
    pub length_px: f64,
    /// Direction of the track in the image, radians from +u towards +v.
    pub angle_rad: f64,
    /// Charge left in the sensitive layer, electrons.
    pub charge_e: f64,
}

/// The key of the hits' random stream (rows use `[frame_index, v]` with `v` < the height).
pub const HIT_STREAM_KEY: u64 = u64::MAX - 0x4a17;

/// The expected number of hits in one exposure at `flux_per_cm2_s`.
pub fn mean_hits(camera: &Camera, exposure_s: f64, flux_per_cm2_s: f64) -> f64 {
    let pitch_cm = camera.pixel_pitch_um * 1e-4;
    flux_per_cm2_s * f64::from(camera.width_px) * f64::from(camera.height_px) * pitch_cm * pitch_cm * exposure_s
}

/// The hits of frame `frame_index` at `flux_per_cm2_s` (the flux where the spacecraft is).
pub fn draw_hits(
    cfg: &RadiationConfig,
    camera: &Camera,
    exposure_s: f64,
    flux_per_cm2_s: f64,
    seed: u64,
    frame_index: u64,
) -> Result<Vec<ParticleHit>> {
    cfg.validate()?;
    check(flux_per_cm2_s.is_finite() && flux_per_cm2_s >= 0.0, "particle flux", flux_per_cm2_s, "finite, >= 0")?;
    let mut rng = stream(seed, &[frame_index, HIT_STREAM_KEY]);
    let n = sample_poisson(&mut rng, mean_hits(camera, exposure_s, flux_per_cm2_s)) as usize;
    let (w, h) = (f64::from(camera.width_px), f64::from(camera.height_px));
    Ok((0..n)
        .map(|_| {
            let cos_t = rng.random::<f64>().sqrt().max(1e-6);
            let tan_t = (1.0 - cos_t * cos_t).sqrt() / cos_t;
            let angle_rad = rng.random::<f64>() * std::f64::consts::TAU;
            let length_px = (cfg.depth_um * tan_t / camera.pixel_pitch_um).min(cfg.max_track_px);
            let z: f64 = rng.sample(StandardNormal);
            let charge_e = cfg.deposit_e_per_um * cfg.depth_um / cos_t * (cfg.deposit_log_sigma * z).exp();
            let x_px = rng.random::<f64>() * w - 0.5;
            let y_px = rng.random::<f64>() * h - 0.5;
            ParticleHit { x_px, y_px, length_px, angle_rad, charge_e }
        })
        .collect())
}

/// The hits' charge per pixel (row-major, the camera's size), electrons; `None` for no hits.
/// A track's charge is laid in equal parts every quarter pixel along it, each part spread by the
/// diffusion Gaussian over the 5x5 pixels around it (exactly, by the Gaussian's pixel integrals);
/// charge falling off the frame is lost.
pub fn charge_map(hits: &[ParticleHit], camera: &Camera, diffusion_sigma_px: f64) -> Option<Vec<f32>> {
    if hits.is_empty() {
        return None;
    }
    // A fresh map: its untouched pages stay the system's zero page until written. A renderer
    // making one a frame keeps a [`ChargeMap`] instead.
    let mut map = vec![0.0f32; camera.width_px as usize * camera.height_px as usize];
    lay_hits(hits, camera, diffusion_sigma_px, &mut map, None);
    Some(map)
}

/// A [`charge_map`] kept from frame to frame: [`ChargeMap::lay`] clears the pixels the last
/// frame's hits wrote and lays the new ones, the same values as a fresh map. With a fresh 4 MiB
/// map a frame, `render_1024x1024_60_stars_radiation` took 8.8–10.1 ms (its untouched pages
/// fault in as they are read), with a kept one 4.0–4.7 ms (`docs/benchmarks.md`).
#[derive(Clone, Debug, Default)]
pub struct ChargeMap {
    map: Vec<f32>,
    /// The pixels written since the map was last all zero.
    touched: Vec<usize>,
    /// Per row: whether any of its pixels was written (the others are all zero).
    rows: Vec<bool>,
}

impl ChargeMap {
    /// The charge of `hits` ([`charge_map`]'s values) and which rows hold any (a row flagged
    /// `false` is all zero: `Extras::charge_rows`), or `None` without hits.
    pub fn lay(&mut self, hits: &[ParticleHit], camera: &Camera, diffusion_sigma_px: f64) -> Option<(&[f32], &[bool])> {
        let (w, h) = (camera.width_px as usize, camera.height_px as usize);
        if self.map.len() == w * h && self.rows.len() == h {
            for &p in &self.touched {
                self.map[p] = 0.0;
            }
            self.rows.fill(false);
        } else {
            self.map = vec![0.0; w * h];
            self.rows = vec![false; h];
        }
        self.touched.clear();
        if hits.is_empty() {
            return None;
        }
        lay_hits(hits, camera, diffusion_sigma_px, &mut self.map, Some(&mut self.touched));
        for &p in &self.touched {
            self.rows[p / w] = true;
        }
        Some((&self.map, &self.rows))
    }
}

/// Add the charge of `hits` to the frame-sized `map`, recording the pixels written in `touched`.
fn lay_hits(
    hits: &[ParticleHit],
    camera: &Camera,
    diffusion_sigma_px: f64,
    map: &mut [f32],
    mut touched: Option<&mut Vec<usize>>,
) {
    let (w, h) = (camera.width_px as i64, camera.height_px as i64);
    // Weights of the pixels at offsets -2..=2 from the one holding a point at `frac` from its
    // centre (frac in [-0.5, 0.5]).
    let weights = |frac: f64| -> [f64; 5] {
        let mut out = [0.0; 5];
        if diffusion_sigma_px <= 0.0 {
            out[2] = 1.0;
            return out;
        }
        let cdf = |x: f64| 0.5 * libm::erfc(-x / (diffusion_sigma_px * std::f64::consts::SQRT_2));
        for (k, o) in out.iter_mut().enumerate() {
            let edge = k as f64 - 2.0 - frac;
            *o = cdf(edge + 0.5) - cdf(edge - 0.5);
        }
        out
    };
    for hit in hits {
        let steps = ((hit.length_px / 0.25).ceil() as usize).max(1);
        let q = hit.charge_e / steps as f64;
        let (dx, dy) = (hit.angle_rad.cos() * hit.length_px, hit.angle_rad.sin() * hit.length_px);
        for k in 0..steps {
            let t = if steps == 1 { 0.0 } else { k as f64 / (steps - 1) as f64 - 0.5 };
            let (x, y) = (hit.x_px + t * dx, hit.y_px + t * dy);
            let (u, v) = (x.round(), y.round());
            let (wx, wy) = (weights(x - u), weights(y - v));
            for (j, wyj) in wy.iter().enumerate() {
                let vv = v as i64 + j as i64 - 2;
                if vv < 0 || vv >= h {
                    continue;
                }
                for (i, wxi) in wx.iter().enumerate() {
                    let uu = u as i64 + i as i64 - 2;
                    if uu < 0 || uu >= w {
                        continue;
                    }
                    let p = (vv * w + uu) as usize;
                    map[p] += (q * wyj * wxi) as f32;
                    if let Some(t) = touched.as_deref_mut() {
                        t.push(p);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dose per particle by hand (200 e/µm × 10 µm × 2 × e^0.32 = 5508 e, × 3.6 eV, over
    /// 2.33 mg/cm² of silicon: 1.364e-9 Gy), and the mean hit charge the formula assumes against
    /// 200,000 drawn hits. 1/cos θ = 1/√U has no finite variance (cut only at cos θ = 1e-6), so no
    /// standard error bounds the sample mean: the same draw in numpy scattered within 0.6 % over
    /// eight seeds of 200,000, and the tolerance is 5 %.
    #[test]
    fn the_dose_per_particle_is_the_mean_hit_energy_over_the_layer_mass() {
        let cfg = RadiationConfig::default();
        assert!(
            (cfg.dose_krad_per_particle_cm2() / 1.3636e-10 - 1.0).abs() < 1e-4,
            "{}",
            cfg.dose_krad_per_particle_cm2()
        );
        let camera = Camera::default();
        let (mut sum, mut n) = (0.0, 0usize);
        for frame in 0..2000 {
            for hit in draw_hits(&cfg, &camera, 1.0, 315.0, 7, frame).unwrap() {
                sum += hit.charge_e;
                n += 1;
            }
        }
        assert!(n > 180_000, "{n} hits");
        let mean = sum / n as f64;
        assert!((mean / cfg.mean_hit_charge_e() - 1.0).abs() < 0.05, "{mean} vs {}", cfg.mean_hit_charge_e());
    }

    /// The count is Poisson with the area's mean; directions are cosine-weighted (the mean of
    /// cos θ is 2/3); the same seed gives the same hits.
    #[test]
    fn hits_follow_the_flux_the_area_and_the_cosine_law() {
        let cam = Camera::default();
        let cfg = RadiationConfig { enabled: true, deposit_log_sigma: 0.0, ..Default::default() };
        let flux = 1000.0;
        let mean = mean_hits(&cam, 0.1, flux);
        assert!((mean - 31.71).abs() < 0.01, "{mean}");
        let frames = 200;
        let mut n = 0usize;
        for k in 0..frames {
            let hits = draw_hits(&cfg, &cam, 0.1, flux, 9, k).unwrap();
            n += hits.len();
            assert!(hits.iter().all(|h| h.length_px <= cfg.max_track_px && h.x_px >= -0.5 && h.x_px < 1023.5));
        }
        // Poisson: the total over 200 frames has sigma sqrt(6342) = 80.
        let expected = mean * frames as f64;
        assert!((n as f64 - expected).abs() < 5.0 * expected.sqrt(), "{n} hits, expected {expected}");
        // The path factor 1/cos θ has an infinite variance (grazing tracks): check cos θ itself,
        // recovered from the charge (no straggling here), whose mean is 2/3.
        let cos: Vec<f64> = (0..frames)
            .flat_map(|k| draw_hits(&cfg, &cam, 0.1, flux, 9, k).unwrap())
            .map(|h| cfg.deposit_e_per_um * cfg.depth_um / h.charge_e)
            .collect();
        let mean_cos = cos.iter().sum::<f64>() / cos.len() as f64;
        // σ of cos θ is √(1/2 − 4/9) = 0.236; over ~6300 hits the mean's σ is 0.003.
        assert!((mean_cos - 2.0 / 3.0).abs() < 5.0 * 0.236 / (cos.len() as f64).sqrt(), "{mean_cos}");
        assert_eq!(draw_hits(&cfg, &cam, 0.1, flux, 9, 3).unwrap(), draw_hits(&cfg, &cam, 0.1, flux, 9, 3).unwrap());
        assert_ne!(draw_hits(&cfg, &cam, 0.1, flux, 9, 3).unwrap(), draw_hits(&cfg, &cam, 0.1, flux, 9, 4).unwrap());
        assert!(draw_hits(&cfg, &cam, 0.1, 0.0, 9, 3).unwrap().is_empty());
        assert!(draw_hits(&cfg, &cam, 0.1, f64::NAN, 9, 3).is_err());
        let bad = RadiationConfig { depth_um: -1.0, ..cfg };
        assert!(draw_hits(&bad, &cam, 0.1, flux, 9, 3).unwrap_err().to_string().contains("radiation.depth_um"));
    }

    /// A track inside the frame keeps its charge (to the diffusion's 2.5σ tail), lies along its
    /// angle, and spreads no wider than the diffusion across it.
    #[test]
    fn a_track_keeps_its_charge_along_its_line() {
        let cam = Camera::default();
        let hit = ParticleHit { x_px: 500.3, y_px: 400.6, length_px: 12.0, angle_rad: 0.5, charge_e: 10_000.0 };
        let map = charge_map(&[hit], &cam, 0.3).unwrap();
        let total: f64 = map.iter().map(|&e| f64::from(e)).sum();
        assert!((total - 10_000.0).abs() < 1.0, "{total}");
        let (mut mx, mut my, mut perp2) = (0.0, 0.0, 0.0);
        let (c, s) = (hit.angle_rad.cos(), hit.angle_rad.sin());
        for (i, &e) in map.iter().enumerate() {
            let (u, v, e) = ((i % 1024) as f64, (i / 1024) as f64, f64::from(e));
            mx += u * e;
            my += v * e;
            let d = -(u - hit.x_px) * s + (v - hit.y_px) * c;
            perp2 += d * d * e;
        }
        assert!((mx / total - hit.x_px).abs() < 0.01 && (my / total - hit.y_px).abs() < 0.01, "{mx} {my}");
        // Across the track: the diffusion's σ² plus a pixel's 1/12, at most.
        assert!(perp2 / total < 0.3f64.powi(2) + 1.0 / 12.0 + 0.01, "{}", perp2 / total);
        assert!(charge_map(&[], &cam, 0.3).is_none());
        // Without diffusion a normal-incidence hit is one pixel.
        let dot = ParticleHit { length_px: 0.0, ..hit };
        let one = charge_map(&[dot], &cam, 0.0).unwrap();
        assert_eq!(one.iter().filter(|&&e| e > 0.0).count(), 1);
        assert_eq!(one[401 * 1024 + 500], 10_000.0);
    }

    /// A kept map gives each frame a fresh map's values: frames with other hits (edge tracks
    /// among them), none, and the first again.
    #[test]
    fn a_kept_charge_map_is_a_fresh_one_every_frame() {
        let cam = Camera::default();
        let cfg = RadiationConfig { enabled: true, ..Default::default() };
        let mut kept = ChargeMap::default();
        let edge = ParticleHit { x_px: 0.2, y_px: 1023.1, length_px: 9.0, angle_rad: 2.0, charge_e: 8000.0 };
        let frames: Vec<Vec<ParticleHit>> = vec![
            draw_hits(&cfg, &cam, 0.1, 3000.0, 4, 0).unwrap(),
            draw_hits(&cfg, &cam, 0.1, 3000.0, 4, 1).unwrap().into_iter().chain([edge]).collect(),
            Vec::new(),
            draw_hits(&cfg, &cam, 0.1, 3000.0, 4, 0).unwrap(),
        ];
        assert!(frames[0].len() > 20 && frames[1].len() > 20);
        for (k, hits) in frames.iter().enumerate() {
            let fresh = charge_map(hits, &cam, 0.3);
            let laid = kept.lay(hits, &cam, 0.3);
            assert_eq!(laid.map(|(m, _)| m.to_vec()), fresh, "frame {k}");
            // A row with charge is flagged (a flagged row may round to zero).
            if let (Some((_, rows)), Some(fresh)) = (laid, &fresh) {
                for (v, row) in fresh.chunks(1024).enumerate() {
                    assert!(rows[v] || row.iter().all(|&e| e == 0.0), "frame {k} row {v}");
                }
                assert!(rows.iter().filter(|&&r| r).count() < 1024 / 2, "frame {k}: most rows are empty");
            }
        }
    }

    #[test]
    fn the_saa_box_contains_its_inside() {
        let saa = SaaBox::default();
        assert!(saa.contains(-25.0, -45.0));
        assert!(!saa.contains(25.0, -45.0) && !saa.contains(-25.0, 100.0));
    }
}
