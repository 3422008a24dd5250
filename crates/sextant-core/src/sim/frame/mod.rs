//! Full star-tracker frames: stars at sub-pixel positions rendered with the window model's PSF,
//! sampling and noise, plus the sensor effects of a whole detector.
//!
//! # Model (per pixel, in this order; each effect switchable)
//! 1. Star electrons: every star's mean signal over a square region of interest around it, from
//!    the same separable pixel profiles as [`crate::window`] (same sampling), optionally smeared
//!    along its motion during the exposure (copies at the midpoints of equal steps, one more
//!    than its length over half a pixel or the PSF's σ if less); the pixel's total is multiplied
//!    by its PRNU gain and drawn Poisson (star shot noise).
//! 2. Background electrons (`background_dn · gain`), constant or Poisson.
//! 3. Dark current `dark_current_e_per_s · exposure_s`, constant or Poisson (with the background
//!    shot-noise switch), plus the pixel's DSNU offset. The rate doubles every `dark_doubling_c`
//!    of sensor temperature above `dark_reference_c` ([`SensorEffects::dark_current_now_e_per_s`]).
//! 4. Hot pixels: a fixed random set of pixels gets `hot_pixel_e` extra electrons; the set grows
//!    with the radiation dose, keeping the pixels already hot
//!    ([`SensorEffects::hot_pixel_fraction_now`]).
//! 5. Particle charge, when given ([`Extras::charge_e`], from [`crate::sim::radiation`]).
//! 6. Gaussian read noise, then the ADC (floor, clamp to `2^bits − 1`).
//!
//! Light with shot noise besides the stars' (the background when `background_shot_noise`, stray
//! light always) and the read noise are one normal draw of their summed variance where that
//! stands for Poisson plus normal within a skewness of 1/√1000: at every mean when the read
//! noise is 12.2 e⁻ or more (the default sensor's 108 e⁻), else from 1000 e⁻
//! ([`one_draw_for_any_mean`]). Star pixels keep the exact Poisson draw.
//!
//! The normal draws are [`crate::sim::normal`]'s (single precision, two from each 64-bit word);
//! with them, where one normal stands for a pixel's light and read noise, its electrons and the
//! ADC are computed in single precision (a 10⁵ e⁻ pixel to 0.008 e⁻, far below the ADC's steps),
//! in loops the compiler vectorises. Star pixels' Poisson draws stay in double precision.
//!
//! With every frame-only effect off, a star's pixels are the window model's to within one count
//! on a DN boundary (`tests::matches_the_window_model`).
//!
//! # Determinism
//! Row `v` of frame `frame_index` draws from `rng::stream(seed, [frame_index, v])`; the fixed
//! pattern (PRNU, DSNU, hot pixels) from `rng::stream(fixed_pattern_seed, [v])`. The same seed
//! gives the same bytes, on any number of threads: [`FrameModel::render_on`] renders a frame's
//! rows in bands over threads, each row from its own stream.

use crate::camera::Camera;
use crate::error::{check, Result};
use crate::image::Frame;
use crate::instrument::InstrumentModel;
use crate::psf::{AxisProfile, GaussianPsf, PixelSampling, Prefix, MAX_WINDOW_PX};
use crate::rng::stream;
use crate::sensor::SensorModel;
use crate::sim::glare::GlareField;
use crate::sim::poisson::sample_poisson;
use crate::sim::rows::{for_each_band, render_threads};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Detector effects beyond the window model. All off by default (the paper's model).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct SensorEffects {
    /// Dark current, electrons per second per pixel. Default 0.
    pub dark_current_e_per_s: f64,
    /// Photo-response non-uniformity: standard deviation of the per-pixel gain (fraction, e.g.
    /// 0.01). Default 0.
    pub prnu_sigma: f64,
    /// Dark-signal non-uniformity: standard deviation of a fixed per-pixel offset, electrons.
    /// Default 0.
    pub dsnu_sigma_e: f64,
    /// Fraction of hot pixels. Default 0.
    pub hot_pixel_fraction: f64,
    /// Extra signal of a hot pixel, electrons. Default 20,000 (200 DN).
    pub hot_pixel_e: f64,
    /// Seed of the fixed pattern (PRNU, DSNU, hot pixels): the same detector in every frame.
    pub fixed_pattern_seed: u64,
    /// The sensor's temperature, °C: dark current is `dark_current_e_per_s` at
    /// `dark_reference_c` and doubles every `dark_doubling_c` above it (halves below). Default
    /// 20, the reference: no change.
    pub sensor_temperature_c: f64,
    /// The temperature `dark_current_e_per_s` is given at, °C. Default 20.
    pub dark_reference_c: f64,
    /// Dark current doubles every this many °C (silicon: 5–9). Default 6.
    pub dark_doubling_c: f64,
    /// Total ionising dose the detector has taken, krad(Si). Hot pixels grow with it: the
    /// fraction is `hot_pixel_fraction + dose_krad · hot_pixel_fraction_per_krad`, and a pixel
    /// hot at a lower dose stays hot at a higher one. Default 0.
    pub dose_krad: f64,
    /// New hot pixels per krad, fraction of the pixels (a model parameter to set from a
    /// detector's irradiation data). Default 2e-5 (21 pixels of 1024x1024 per krad).
    pub hot_pixel_fraction_per_krad: f64,
}

impl SensorEffects {
    /// Dark current at the sensor's temperature, e⁻/s per pixel.
    pub fn dark_current_now_e_per_s(&self) -> f64 {
        self.dark_current_e_per_s * ((self.sensor_temperature_c - self.dark_reference_c) / self.dark_doubling_c).exp2()
    }

    /// The fraction of hot pixels at the detector's dose.
    pub fn hot_pixel_fraction_now(&self) -> f64 {
        (self.hot_pixel_fraction + self.dose_krad * self.hot_pixel_fraction_per_krad).min(1.0)
    }
}

impl Default for SensorEffects {
    fn default() -> Self {
        SensorEffects {
            dark_current_e_per_s: 0.0,
            prnu_sigma: 0.0,
            dsnu_sigma_e: 0.0,
            hot_pixel_fraction: 0.0,
            hot_pixel_e: 20_000.0,
            fixed_pattern_seed: 0x5e17_a400,
            sensor_temperature_c: 20.0,
            dark_reference_c: 20.0,
            dark_doubling_c: 6.0,
            dose_krad: 0.0,
            hot_pixel_fraction_per_krad: 2e-5,
        }
    }
}

/// Everything that turns a star list into a frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct FrameModel {
    /// Camera geometry.
    pub camera: Camera,
    /// PSF (Gaussian, σ 0.663 px by default).
    pub psf: GaussianPsf,
    /// Pixel sampling of the PSF (10x10 sub-grid by default).
    pub sampling: PixelSampling,
    /// Photometry and noise (the window model's).
    pub sensor: SensorModel,
    /// Frame-level detector effects.
    pub effects: SensorEffects,
    /// Exposure time, seconds (dark current and smear). Default 0.1.
    pub exposure_s: f64,
    /// Half-size of the square a star is rendered into, pixels (the star's pixel ± this).
    /// Default 5 (11x11, 7.5σ of the default PSF).
    pub render_half_px: usize,
    /// Defocus: the PSF becomes a uniform disk of this radius (pixels) convolved with the
    /// Gaussian, the paper's "more realistic PSF". 0 (default) is in focus. The disk is filled
    /// with Gaussians at a sunflower (Vogel) spiral of equal-area points, about four per px²,
    /// mirrored through the centre.
    pub defocus_radius_px: f64,
    /// Rolling shutter: row `v` is exposed `row_time_s` later than row `v − 1`, so row `v`'s
    /// mid-exposure is the frame's stamp plus `(v − (height − 1)/2) · row_time_s` and a turning
    /// scene skews ([`crate::sim::sky`] draws every star where the sensor points when its row is
    /// exposed). 0 (default): a global shutter. Typical CMOS: 10–30 µs per row.
    pub row_time_s: f64,
}

impl Default for FrameModel {
    fn default() -> Self {
        FrameModel {
            camera: Camera::default(),
            psf: GaussianPsf::default(),
            sampling: PixelSampling::default(),
            sensor: SensorModel::default(),
            effects: SensorEffects::default(),
            exposure_s: 0.1,
            render_half_px: 5,
            defocus_radius_px: 0.0,
            row_time_s: 0.0,
        }
    }
}

/// A star to render: where it is during the exposure and how bright.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelStar {
    /// Position at mid-exposure, pixels.
    pub x_px: f64,
    /// Position at mid-exposure, pixels.
    pub y_px: f64,
    /// Total signal, DN.
    pub flux_dn: f64,
    /// Image motion over the exposure, pixels (start to end; zero for no smear).
    pub smear_px: [f64; 2],
}

/// Buffers [`FrameModel::render_into`] reuses from frame to frame: the pixels and the stars'
/// electrons. A renderer that allocated them (and a stray-light map) afresh spent a fifth of a
/// frame in page faults, the allocator giving them back to the system between frames.
#[derive(Clone, Debug, Default)]
pub struct RenderScratch {
    dn: Vec<u16>,
    /// Zero outside a render: each frame clears the squares its stars lit.
    star_e: Vec<f32>,
}

impl RenderScratch {
    /// Give a rendered frame's pixel buffer back for the next frame.
    pub fn recycle(&mut self, frame: Frame) {
        self.dn = frame.dn;
    }
}

/// What a frame gets besides its stars ([`FrameModel::render_with`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Extras<'a> {
    /// Extra light per pixel, mean DN, row-major (stray light): shot noise always.
    pub light_dn: Option<&'a [f32]>,
    /// The same light made row by row as it is drawn (the simulator's stray light:
    /// [`crate::sim::glare::glare_field`]), in place of a `light_dn` map: the same frame.
    pub light_field: Option<&'a GlareField>,
    /// Charge per pixel, electrons, row-major (particle hits): no shot noise.
    pub charge_e: Option<&'a [f32]>,
    /// Which rows of `charge_e` hold charge, a flag a row (`None`: any row may). A row flagged
    /// `false` must be all zero and is not read: the map is mostly empty, and reading it whole
    /// streams 4 MiB a frame ([`crate::sim::radiation::ChargeMap::lay`] gives both).
    pub charge_rows: Option<&'a [bool]>,
}

/// The detector's fixed pattern, made once per model (PRNU gain, DSNU offset with hot pixels).
#[derive(Clone, Debug, PartialEq)]
pub struct FixedPattern {
    gain: Option<Vec<f32>>,
    offset_e: Option<Vec<f32>>,
}

impl FixedPattern {
    /// Draw the pattern of `model` (empty when PRNU, DSNU and hot pixels are all off).
    pub fn new(model: &FrameModel) -> Self {
        let (w, h) = (model.camera.width_px as usize, model.camera.height_px as usize);
        let fx = &model.effects;
        let gain = (fx.prnu_sigma > 0.0).then(|| {
            let mut g = Vec::with_capacity(w * h);
            for v in 0..h {
                let mut rng = stream(fx.fixed_pattern_seed, &[0, v as u64]);
                for _ in 0..w {
                    let z: f64 = rng.sample(StandardNormal);
                    g.push((1.0 + fx.prnu_sigma * z).max(0.0) as f32);
                }
            }
            g
        });
        let hot_fraction = fx.hot_pixel_fraction_now();
        let offset_e = (fx.dsnu_sigma_e > 0.0 || hot_fraction > 0.0).then(|| {
            let mut o = Vec::with_capacity(w * h);
            for v in 0..h {
                let mut rng = stream(fx.fixed_pattern_seed, &[1, v as u64]);
                for _ in 0..w {
                    let z: f64 = rng.sample(StandardNormal);
                    let hot = rng.random::<f64>() < hot_fraction;
                    o.push((fx.dsnu_sigma_e * z + if hot { fx.hot_pixel_e } else { 0.0 }) as f32);
                }
            }
            o
        });
        FixedPattern { gain, offset_e }
    }

    /// Pixels the pattern made hot (offset above half the hot-pixel signal), as `(u, v)`.
    pub fn hot_pixels(&self, model: &FrameModel) -> Vec<(usize, usize)> {
        let w = model.camera.width_px as usize;
        match &self.offset_e {
            Some(o) if model.effects.hot_pixel_fraction_now() > 0.0 => o
                .iter()
                .enumerate()
                .filter(|(_, &e)| f64::from(e) > 0.5 * model.effects.hot_pixel_e)
                .map(|(i, _)| (i % w, i / w))
                .collect(),
            _ => Vec::new(),
        }
    }
}

impl FrameModel {
    /// The part of the model a measurement knows: camera, PSF, sampling, sensor noise.
    pub fn instrument(&self) -> InstrumentModel {
        InstrumentModel { camera: self.camera, psf: self.psf, sampling: self.sampling, sensor: self.sensor }
    }

    /// Reject invalid models, naming the field.
    pub fn validate(&self) -> Result<()> {
        self.instrument().validate_as(Prefix { sigma: "frame.psf.sigma_px", sub_grid: "frame.sampling.sub_grid" })?;
        check(
            self.exposure_s.is_finite() && self.exposure_s > 0.0,
            "frame.exposure_s",
            self.exposure_s,
            "finite, > 0",
        )?;
        check(
            (1..=MAX_WINDOW_PX / 2).contains(&self.render_half_px),
            "frame.render_half_px",
            self.render_half_px,
            "1 to 15",
        )?;
        check(
            self.defocus_radius_px.is_finite()
                && self.defocus_radius_px >= 0.0
                && self.defocus_radius_px + 4.0 * self.psf.sigma_px <= self.render_half_px as f64 + 0.5,
            "frame.defocus_radius_px",
            self.defocus_radius_px,
            ">= 0, and radius + 4 sigma within render_half_px + 0.5",
        )?;
        check(
            self.row_time_s.is_finite()
                && self.row_time_s >= 0.0
                && self.row_time_s * f64::from(self.camera.height_px) <= 1.0,
            "frame.row_time_s",
            self.row_time_s,
            ">= 0, a readout of at most 1 s",
        )?;
        let fx = &self.effects;
        for (ok, field, value) in [
            (fx.dark_current_e_per_s >= 0.0, "frame.effects.dark_current_e_per_s", fx.dark_current_e_per_s),
            ((0.0..1.0).contains(&fx.prnu_sigma), "frame.effects.prnu_sigma", fx.prnu_sigma),
            (fx.dsnu_sigma_e >= 0.0, "frame.effects.dsnu_sigma_e", fx.dsnu_sigma_e),
            ((0.0..=1.0).contains(&fx.hot_pixel_fraction), "frame.effects.hot_pixel_fraction", fx.hot_pixel_fraction),
            (fx.hot_pixel_e >= 0.0, "frame.effects.hot_pixel_e", fx.hot_pixel_e),
            (
                (-100.0..=150.0).contains(&fx.sensor_temperature_c),
                "frame.effects.sensor_temperature_c",
                fx.sensor_temperature_c,
            ),
            ((-100.0..=150.0).contains(&fx.dark_reference_c), "frame.effects.dark_reference_c", fx.dark_reference_c),
            ((0.5..=50.0).contains(&fx.dark_doubling_c), "frame.effects.dark_doubling_c", fx.dark_doubling_c),
            (fx.dose_krad >= 0.0, "frame.effects.dose_krad", fx.dose_krad),
            (
                (0.0..=1.0).contains(&fx.hot_pixel_fraction_per_krad),
                "frame.effects.hot_pixel_fraction_per_krad",
                fx.hot_pixel_fraction_per_krad,
            ),
        ] {
            check(ok && value.is_finite(), field, value, "finite and in range (see SensorEffects)")?;
        }
        Ok(())
    }

    /// Offsets of the defocus disk's sample points (one point at the centre when in focus).
    fn defocus_points(&self) -> Vec<(f64, f64)> {
        let r = self.defocus_radius_px;
        if r <= 0.0 {
            return vec![(0.0, 0.0)];
        }
        // Half the points on the spiral, half their mirror images through the centre: the set's
        // first moment is exactly zero, so defocus moves no centroid.
        let half = ((2.0 * std::f64::consts::PI * r * r).ceil() as usize).clamp(4, 200);
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        (0..half)
            .flat_map(|i| {
                let rho = r * ((i as f64 + 0.5) / half as f64).sqrt();
                let th = i as f64 * golden;
                let (x, y) = (rho * th.cos(), rho * th.sin());
                [(x, y), (-x, -y)]
            })
            .collect()
    }

    /// Whether `star` is drawn: a finite positive flux, a position within 10⁷ px of the image and
    /// a smear no longer than four times the image's width plus height (a longer one is no star
    /// image; its sub-positions would be billions). Other stars contribute nothing.
    fn drawable(&self, star: &PixelStar) -> bool {
        let reach = 4.0 * f64::from(self.camera.width_px + self.camera.height_px);
        star.flux_dn > 0.0
            && star.flux_dn.is_finite()
            && star.x_px.abs() < 1e7
            && star.y_px.abs() < 1e7
            && star.smear_px[0].hypot(star.smear_px[1]) <= reach
    }

    /// Sub-positions a smear of `smear_len_px` is drawn at: one more than its length over steps
    /// of at most half a pixel and at most the PSF's σ (one when there is none). The one more
    /// keeps a short smear spread: n midpoints have `1 − 1/n²` of the motion's variance, so a
    /// half-pixel smear is two copies, not one.
    fn smear_steps(&self, smear_len_px: f64) -> usize {
        let step_px = self.psf.sigma_px.min(0.5);
        if smear_len_px > 0.0 {
            (smear_len_px / step_px).ceil() as usize + 1
        } else {
            1
        }
    }

    /// Add the mean star electrons of `star` (one that is [`FrameModel::drawable`]) to `acc`:
    /// rows `row0..` of the frame, row-major (the rest of the star falls on other rows). A
    /// smeared star is the sum of copies at the midpoints of `smear_steps` equal steps along its
    /// motion: the midpoint rule for the uniform motion's integral, whose sampling ripple is
    /// below 1e-8 of the signal at a spacing of σ (2·exp(−2π²σ²/d²) for Gaussians at spacing d).
    fn add_star(&self, star: &PixelStar, disk: &[(f64, f64)], acc: &mut [f32], row0: usize) {
        let (w, h) = (self.camera.width_px as i64, self.camera.height_px as i64);
        let (rows_lo, rows_hi) = (row0 as i64, (row0 + acc.len() / w as usize) as i64);
        let half = self.render_half_px as i64;
        let len = 2 * self.render_half_px + 1;
        let steps = self.smear_steps(star.smear_px[0].hypot(star.smear_px[1]));
        let star_e = star.flux_dn * self.sensor.gain_e_per_dn / (steps * disk.len()) as f64;
        let (mut px, mut py) = (AxisProfile::default(), AxisProfile::default());
        for k in 0..steps {
            let t = (k as f64 + 0.5) / steps as f64 - 0.5;
            // The square is centred on the (sub-)position's own pixel before the disk offset, so
            // the disk and the PSF wings fit in it (validated), and it follows a smear.
            let (cx, cy) = (star.x_px + t * star.smear_px[0], star.y_px + t * star.smear_px[1]);
            let (u0, v0) = (cx.round() as i64 - half, cy.round() as i64 - half);
            // The square's rows on the image and in this band, and its columns on the image,
            // once: the inner loop has no test and vectorises.
            let (j_lo, j_hi) = ((rows_lo.max(0) - v0).clamp(0, len as i64), (rows_hi.min(h) - v0).clamp(0, len as i64));
            let (i_lo, i_hi) = ((-u0).clamp(0, len as i64) as usize, (w - u0).clamp(0, len as i64) as usize);
            if j_lo >= j_hi || i_lo >= i_hi {
                continue;
            }
            for &(dx, dy) in disk {
                // Profiles in ROI coordinates: pixel j of the ROI is frame pixel u0 + j.
                self.psf.axis_profile_pair(
                    self.sampling,
                    cx + dx - u0 as f64,
                    cy + dy - v0 as f64,
                    len,
                    &mut px,
                    &mut py,
                );
                for j in j_lo..j_hi {
                    let row_e = star_e * py.value[j as usize];
                    let start = ((v0 + j - rows_lo) * w + u0 + i_lo as i64) as usize;
                    let row = &mut acc[start..start + (i_hi - i_lo)];
                    for (a, &p) in row.iter_mut().zip(&px.value[i_lo..i_hi]) {
                        *a += (row_e * p) as f32;
                    }
                }
            }
        }
    }

    /// Zero every pixel of the frame-sized `acc` that [`FrameModel::add_star`] may have written
    /// for `star`: the squares around its sub-positions' pixels, in the rectangle spanned by its
    /// motion's two ends.
    fn clear_star(&self, star: &PixelStar, acc: &mut [f32]) {
        let (w, h) = (self.camera.width_px as i64, self.camera.height_px as i64);
        let half = self.render_half_px as i64;
        // A drawable star's ends are within 10⁷ px plus its smear of the image: no overflow.
        let span = |c: f64, d: f64| {
            let (a, b) = (c - 0.5 * d.abs(), c + 0.5 * d.abs());
            (a.round() as i64 - half, b.round() as i64 + half)
        };
        let (u_lo, u_hi) = span(star.x_px, star.smear_px[0]);
        let (v_lo, v_hi) = span(star.y_px, star.smear_px[1]);
        let (u_lo, u_hi) = (u_lo.clamp(0, w), (u_hi + 1).clamp(0, w));
        for v in v_lo.max(0)..(v_hi + 1).min(h) {
            if u_lo < u_hi {
                acc[(v * w + u_lo) as usize..(v * w + u_hi) as usize].fill(0.0);
            }
        }
    }

    /// Render frame `frame_index` of the stars, with `pattern` (from [`FixedPattern::new`] of
    /// this model) and the seed. Stars off the image contribute what falls on it.
    pub fn render(&self, stars: &[PixelStar], pattern: &FixedPattern, seed: u64, frame_index: u64) -> Result<Frame> {
        self.render_with_background(stars, pattern, seed, frame_index, None)
    }

    /// [`FrameModel::render`] with extra light on every pixel (row-major, mean DN; stray light
    /// from [`crate::sim::glare`]), added to the background with its shot noise (always: it is
    /// light, whatever `sensor.background_shot_noise` says of the background; the pixels' PRNU
    /// is not applied to it). `None` is `render`, byte for byte. Errors for a map of the wrong
    /// size.
    pub fn render_with_background(
        &self,
        stars: &[PixelStar],
        pattern: &FixedPattern,
        seed: u64,
        frame_index: u64,
        extra_dn: Option<&[f32]>,
    ) -> Result<Frame> {
        self.render_with(stars, pattern, seed, frame_index, Extras { light_dn: extra_dn, ..Default::default() })
    }

    /// [`FrameModel::render`] with [`Extras`]: light as [`FrameModel::render_with_background`]
    /// adds it, and charge (particle hits, [`crate::sim::radiation::charge_map`]) added to the
    /// pixels' electrons before the read noise, without shot noise. `Extras::default()` is
    /// `render`, byte for byte. Errors for a map of the wrong size.
    pub fn render_with(
        &self,
        stars: &[PixelStar],
        pattern: &FixedPattern,
        seed: u64,
        frame_index: u64,
        extras: Extras<'_>,
    ) -> Result<Frame> {
        self.render_on(stars, pattern, seed, frame_index, extras, 1)
    }

    /// [`FrameModel::render_with`] on `threads` threads, rows in bands (0: the machine's cores,
    /// at most 4): the bytes do not depend on it. One thread is the default everywhere, since a
    /// renderer that takes every core starves the processes beside it (a subscriber at 30 Hz
    /// lost frames); the simulator's `render_threads` opts in.
    pub fn render_on(
        &self,
        stars: &[PixelStar],
        pattern: &FixedPattern,
        seed: u64,
        frame_index: u64,
        extras: Extras<'_>,
        threads: usize,
    ) -> Result<Frame> {
        self.render_into(stars, pattern, seed, frame_index, extras, threads, &mut RenderScratch::default())
    }

    /// [`FrameModel::render_on`] with its buffers from `scratch` (give the frame back with
    /// [`RenderScratch::recycle`] once its pixels are copied out): the same bytes.
    #[allow(clippy::too_many_arguments)]
    pub fn render_into(
        &self,
        stars: &[PixelStar],
        pattern: &FixedPattern,
        seed: u64,
        frame_index: u64,
        extras: Extras<'_>,
        threads: usize,
        scratch: &mut RenderScratch,
    ) -> Result<Frame> {
        self.validate()?;
        let (w, h) = (self.camera.width_px as usize, self.camera.height_px as usize);
        let extra_dn = extras.light_dn;
        if let Some(extra) = extra_dn {
            check(extra.len() == w * h, "background map", extra.len(), "one value per pixel")?;
        }
        check(
            !(extra_dn.is_some() && extras.light_field.is_some()),
            "extras",
            "a light map and a light field",
            "one of them",
        )?;
        if let Some(charge) = extras.charge_e {
            check(charge.len() == w * h, "charge map", charge.len(), "one value per pixel")?;
        }
        if let Some(rows) = extras.charge_rows {
            check(rows.len() == h, "charge rows", rows.len(), "one flag per row")?;
        }
        // Reused: zero from the last frame, which cleared the squares its stars lit (below). A
        // fresh zeroed allocation each frame measured 27.7 against 21.8 ms a frame of the
        // simulator with every effect (the stars of a dense field touch most rows, so most of its
        // pages fault in anyway), and zeroing the whole buffer 0.3 ms.
        let mut star_e = std::mem::take(&mut scratch.star_e);
        if star_e.len() != w * h {
            star_e.clear();
            star_e.resize(w * h, 0.0);
        }
        let disk = self.defocus_points();
        let threads = if threads == 0 { render_threads(h) } else { threads };
        // In bands of rows over the threads, each band every star in the same order: the same
        // sums whatever the thread count.
        let add_stars = |v0: usize, band: &mut [f32]| {
            for s in stars.iter().filter(|s| self.drawable(s)) {
                self.add_star(s, &disk, band, v0);
            }
        };
        for_each_band(&mut star_e, w, threads, &add_stars);
        let sensor = &self.sensor;
        let bkg_e = sensor.background_dn * sensor.gain_e_per_dn;
        let dark_e = self.effects.dark_current_now_e_per_s() * self.exposure_s;
        // Every pixel is written by its row below.
        let mut dn = std::mem::take(&mut scratch.dn);
        dn.resize(w * h, 0);
        let pixels = PixelLoop {
            width: w,
            star_e: &star_e,
            gain: pattern.gain.as_deref(),
            offset_e: pattern.offset_e.as_deref(),
            light_dn: extra_dn,
            light_field: extras.light_field,
            charge_e: extras.charge_e,
            charge_rows: extras.charge_rows,
            gain_e_per_dn: sensor.gain_e_per_dn,
            adc_max_dn: sensor.adc_max_dn(),
            floor_e: bkg_e + dark_e,
            shot_floor: sensor.background_shot_noise,
            star_shot: sensor.star_shot_noise,
            read_e: sensor.read_noise_e,
            one_draw_any_mean: one_draw_for_any_mean(sensor.read_noise_e),
        };
        // Each row from its own random stream, so rows can go to any thread in any order; a band
        // keeps one row of the light field.
        let render_band = |v0: usize, band: &mut [u16]| {
            let mut field_row = vec![0.0f32; if extras.light_field.is_some() { w } else { 0 }];
            for (k, out_row) in band.chunks_mut(w).enumerate() {
                let v = v0 + k;
                pixels.row(&mut stream(seed, &[frame_index, v as u64]), v, &mut field_row, out_row);
            }
        };
        for_each_band(&mut dn, w, threads, &render_band);
        for s in stars.iter().filter(|s| self.drawable(s)) {
            self.clear_star(s, &mut star_e);
        }
        scratch.star_e = star_e;
        Ok(Frame { width: w, height: h, dn })
    }
}

/// Shot noise on `mean_e` electrons: Poisson, by its normal limit from [`SHOT_NORMAL_FROM_E`]
/// (a skewness of 1/√1000 = 3 %, invisible under read noise and the ADC; 6x faster per pixel,
/// which a glared frame needs for its million draws).
fn shot<R: Rng>(rng: &mut R, mean_e: f64) -> f64 {
    if mean_e >= SHOT_NORMAL_FROM_E {
        (mean_e + mean_e.sqrt() * normal(rng)).max(0.0)
    } else {
        sample_poisson(rng, mean_e)
    }
}

/// The mean above which [`shot`] draws from the normal limit, electrons.
const SHOT_NORMAL_FROM_E: f64 = 1000.0;

/// The largest skewness a normal draw stands in for: that of Poisson at [`SHOT_NORMAL_FROM_E`].
const SHOT_NORMAL_MAX_SKEW: f64 = 0.031_622_776_601_683_79; // 1/√1000

/// Whether one normal draw of variance `λ + σ²` may stand for Poisson(λ) plus the read noise
/// (σ = `read_e`) at every mean λ. The sum's skewness is `λ / (λ + σ²)^1.5`, largest at
/// `λ = 2σ²`, where it is `2 / (3^1.5 σ)` ≈ `0.385 / σ`: within [`SHOT_NORMAL_MAX_SKEW`] (the
/// bound already accepted for shot noise alone from 1000 e⁻) for σ ≥ 12.2 e⁻. The default
/// sensor's 108 e⁻ gives at most 0.0036, and the sum's discreteness (whole electrons) is lost
/// under the read noise and the ADC's 100 e⁻ steps.
fn one_draw_for_any_mean(read_e: f64) -> bool {
    2.0 / (3f64.powf(1.5) * read_e) <= SHOT_NORMAL_MAX_SKEW
}

/// Pixels a row is processed in at a time (their normals drawn together, then their arithmetic
/// in loops the compiler vectorises).
const BLOCK: usize = 256;

/// The per-frame inputs of the pixel loop of [`FrameModel::render_on`].
struct PixelLoop<'a> {
    width: usize,
    star_e: &'a [f32],
    gain: Option<&'a [f32]>,
    offset_e: Option<&'a [f32]>,
    light_dn: Option<&'a [f32]>,
    light_field: Option<&'a GlareField>,
    charge_e: Option<&'a [f32]>,
    charge_rows: Option<&'a [bool]>,
    gain_e_per_dn: f64,
    adc_max_dn: f64,
    /// Background and dark electrons.
    floor_e: f64,
    shot_floor: bool,
    star_shot: bool,
    read_e: f64,
    one_draw_any_mean: bool,
}

/// `$self.$method::<G, O, L, C>(...)` for the inputs present (`$present`, four flags), one loop
/// per combination (the per-pixel tests of absent inputs cost a fifth of a frame).
macro_rules! dispatch_row {
    ($self:ident, $present:expr, $method:ident, $args:tt) => {
        dispatch_row!(@match $self, $present, $method, $args,
            (false, false, false, false), (false, false, false, true), (false, false, true, false),
            (false, false, true, true), (false, true, false, false), (false, true, false, true),
            (false, true, true, false), (false, true, true, true), (true, false, false, false),
            (true, false, false, true), (true, false, true, false), (true, false, true, true),
            (true, true, false, false), (true, true, false, true), (true, true, true, false),
            (true, true, true, true))
    };
    (@match $self:ident, $present:expr, $method:ident, $args:tt, $(($g:literal, $o:literal, $l:literal, $c:literal)),*) => {
        match $present {
            $(($g, $o, $l, $c) => dispatch_row!(@call $self, $method, $g, $o, $l, $c, $args),)*
        }
    };
    (@call $self:ident, $method:ident, $g:literal, $o:literal, $l:literal, $c:literal, ($($a:expr),*)) => {
        $self.$method::<$g, $o, $l, $c, _>($($a),*)
    };
}

impl PixelLoop<'_> {
    /// Row `v` into `out`, drawing from `rng` (the row's own stream); `field_buf` holds the light
    /// field's row (a row long with a field, else empty).
    fn row<R: Rng>(&self, rng: &mut R, v: usize, field_buf: &mut [f32], out: &mut [u16]) {
        // Every pixel's light (shot noise) and read noise are one normal draw when that is exact
        // enough (the default sensor), or there is no light with shot noise: the blocked loop.
        let light = self.light_dn.is_some() || self.light_field.is_some();
        let one_normal = self.read_e > 0.0 && (self.one_draw_any_mean || (!light && !self.shot_floor));
        // A row without charge skips the map (adding its zeros would change no pixel).
        let charge = self.charge_e.is_some() && self.charge_rows.is_none_or(|rows| rows[v]);
        let present = (self.gain.is_some(), self.offset_e.is_some(), light, charge);
        // The light field's row, made here (the map's row otherwise).
        let field_row = self.light_field.map(|field| {
            field.row(v, field_buf);
            &*field_buf
        });
        if one_normal {
            dispatch_row!(self, present, row_blocks, (rng, v, field_row, out))
        } else {
            dispatch_row!(self, present, row_pixels, (rng, v, field_row, out))
        }
    }

    /// The inputs of row `v`: stars, gain, offset, light (`field_row` when given, else the
    /// map's row), charge (empty when absent).
    #[inline(always)]
    fn inputs<'r, const G: bool, const O: bool, const L: bool, const C: bool>(
        &'r self,
        v: usize,
        field_row: Option<&'r [f32]>,
    ) -> RowInputs<'r> {
        let base = v * self.width;
        let range = base..base + self.width;
        fn pick(on: bool, map: Option<&[f32]>, range: std::ops::Range<usize>) -> &[f32] {
            match map {
                Some(m) if on => &m[range],
                _ => &[],
            }
        }
        RowInputs {
            star: &self.star_e[range.clone()],
            gain: pick(G, self.gain, range.clone()),
            offset: pick(O, self.offset_e, range.clone()),
            light: match field_row {
                Some(row) if L => row,
                _ => pick(L, self.light_dn, range.clone()),
            },
            charge: pick(C, self.charge_e, range),
        }
    }

    /// The row in blocks of [`BLOCK`] pixels, when one normal draw per pixel carries its light's
    /// shot noise and the read noise (`row`'s test). Per block, in this order (the draws too):
    /// 1. a normal for every pixel; every pixel's electrons in single precision: the floor (plus
    ///    the extra light, when `L`), the normal scaled by the root of the read noise's variance
    ///    plus the light's (shot noise on the floor when `shot_floor`, otherwise none), the offset
    ///    (`O`) and the charge (`C`);
    /// 2. the stars' pixels, left to right: the star electrons × gain (`G`, in single
    ///    precision), a Poisson draw when `star_shot`, added;
    /// 3. the ADC.
    #[inline(always)]
    fn row_blocks<const G: bool, const O: bool, const L: bool, const C: bool, R: Rng>(
        &self,
        rng: &mut R,
        v: usize,
        field_row: Option<&[f32]>,
        out: &mut [u16],
    ) {
        let row = self.inputs::<G, O, L, C>(v, field_row);
        let gain_e_per_dn = self.gain_e_per_dn as f32;
        let max = self.adc_max_dn as f32;
        let (shot_floor, plain_floor) =
            if self.shot_floor { (self.floor_e as f32, 0.0) } else { (0.0, self.floor_e as f32) };
        let read_var = (self.read_e * self.read_e) as f32;
        let (mut e, mut star_mean) = ([0.0f32; BLOCK], [0.0f32; BLOCK]);
        for (b, out) in out.chunks_mut(BLOCK).enumerate() {
            let (lo, n) = (b * BLOCK, out.len());
            let (e, star_mean) = (&mut e[..n], &mut star_mean[..n]);
            // The stars' mean electrons × gain, for the whole block: the gain read in order (read
            // at the stars' pixels alone, its cache misses cost 4 % of a frame).
            let star = &row.star[lo..lo + n];
            if G {
                for ((m, &s), &g) in star_mean.iter_mut().zip(star).zip(&row.gain[lo..lo + n]) {
                    *m = s * g;
                }
            } else {
                star_mean.copy_from_slice(star);
            }
            crate::sim::normal::fill_standard_normal(rng, e);
            fn block(x: &[f32], lo: usize, n: usize) -> &[f32] {
                if x.is_empty() {
                    x
                } else {
                    &x[lo..lo + n]
                }
            }
            let (light, offset, charge) = (block(row.light, lo, n), block(row.offset, lo, n), block(row.charge, lo, n));
            for k in 0..n {
                let shot_mean = if L { shot_floor + light[k].max(0.0) * gain_e_per_dn } else { shot_floor };
                let mut x = plain_floor + shot_mean + (shot_mean + read_var).sqrt() * e[k];
                if O {
                    x += offset[k];
                }
                if C {
                    x += charge[k];
                }
                e[k] = x;
            }
            // Eight pixels tested at once (most have no star), then one by one.
            for (eight, e) in star_mean.chunks(8).zip(e.chunks_mut(8)) {
                if !eight.iter().fold(false, |any, &m| any | (m > 0.0)) {
                    continue;
                }
                for (&mean, e) in eight.iter().zip(e) {
                    if mean > 0.0 {
                        let mean = f64::from(mean);
                        let star = if self.star_shot { sample_poisson(rng, mean) } else { mean };
                        *e += star as f32;
                    }
                }
            }
            for (o, &x) in out.iter_mut().zip(e.iter()) {
                *o = adc(x, gain_e_per_dn, max);
            }
        }
    }

    /// The row pixel by pixel, when the light's shot noise needs its own draw (a read noise
    /// under 12.2 e⁻, or none). Per pixel, in this order (the draws too):
    /// 1. star electrons × gain, Poisson when `star_shot` (stars' pixels only);
    /// 2. the light with shot noise: the extra light, plus the floor when `shot_floor`
    ///    (otherwise the floor is added as it is). With a mean λ > 0 it is one normal draw of
    ///    variance λ + σ², read noise included, when λ ≥ 1000 e⁻; else [`shot`] then the read
    ///    noise;
    /// 3. offset, charge, the read noise if not drawn yet, the ADC.
    #[inline(always)]
    fn row_pixels<const G: bool, const O: bool, const L: bool, const C: bool, R: Rng>(
        &self,
        rng: &mut R,
        v: usize,
        field_row: Option<&[f32]>,
        out: &mut [u16],
    ) {
        let row = self.inputs::<G, O, L, C>(v, field_row);
        let (floor_e, read_e, read_var) = (self.floor_e, self.read_e, self.read_e * self.read_e);
        let (gain_e_per_dn, max) = (self.gain_e_per_dn, self.adc_max_dn);
        for (i, o) in out.iter_mut().enumerate() {
            let mut e = 0.0;
            let s = row.star[i];
            if s > 0.0 {
                let mean_star = f64::from(s) * if G { f64::from(row.gain[i]) } else { 1.0 };
                if mean_star > 0.0 {
                    e = if self.star_shot { sample_poisson(rng, mean_star) } else { mean_star };
                }
            }
            let light = if L { f64::from(row.light[i]).max(0.0) * gain_e_per_dn } else { 0.0 };
            let (shot_mean, plain) = if self.shot_floor { (floor_e + light, 0.0) } else { (light, floor_e) };
            let mut read_drawn = false;
            e += plain;
            if shot_mean > 0.0 {
                if shot_mean >= SHOT_NORMAL_FROM_E {
                    read_drawn = true;
                    e += shot_mean + (shot_mean + read_var).sqrt() * normal(rng);
                } else {
                    e += shot(rng, shot_mean);
                }
            }
            if O {
                e += f64::from(row.offset[i]);
            }
            if C {
                e += f64::from(row.charge[i]);
            }
            if read_e > 0.0 && !read_drawn {
                e += read_e * normal(rng);
            }
            // `SensorModel::digitize` in double precision, its constants hoisted ([`adc`] is the
            // blocks' single-precision twin): in [0, max] (max < 65,536) before the cast.
            *o = (e / gain_e_per_dn).max(0.0).min(max) as i32 as u16;
        }
    }
}

/// The ADC of `e` electrons, `SensorModel::digitize` in single precision and without a branch
/// or a conversion instruction, so a loop of it vectorises: at or above `max_dn` gives `max_dn`;
/// zero, negative or NaN gives 0 (the comparisons are false for NaN); the rest its whole part.
/// The whole part is taken by adding and subtracting 2²³ (which rounds to the nearest integer,
/// exactly below 2²³), less one where that rounded up; the integer is then the low bits of
/// `whole + 2²³` (`tests::the_single_precision_adc_floors_and_clamps`).
#[inline(always)]
fn adc(e: f32, gain_e_per_dn: f32, max_dn: f32) -> u16 {
    const TWO_23: f32 = 8_388_608.0;
    let dn = e / gain_e_per_dn;
    let dn = if dn > 0.0 { dn } else { 0.0 };
    let dn = if dn < max_dn { dn } else { max_dn };
    let nearest = (dn + TWO_23) - TWO_23;
    let whole = if nearest > dn { nearest - 1.0 } else { nearest };
    // max_dn < 65,536 (`SensorModel::validate` caps the ADC at 16 bits).
    ((whole + TWO_23).to_bits() & 0xffff) as u16
}

/// One row's per-pixel inputs (empty slices for absent ones).
struct RowInputs<'a> {
    star: &'a [f32],
    gain: &'a [f32],
    offset: &'a [f32],
    light: &'a [f32],
    charge: &'a [f32],
}

/// A standard normal draw ([`crate::sim::normal`]), in double precision.
#[inline(always)]
fn normal<R: Rng>(rng: &mut R) -> f64 {
    f64::from(crate::sim::normal::standard_normal(rng))
}

#[cfg(test)]
mod tests;
