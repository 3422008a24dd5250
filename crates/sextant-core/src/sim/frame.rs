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

/// `f(v, row)` for every row `v` of the row-major `buf` (rows of `w`), in bands of rows over
/// `threads` threads (one: in order on this thread). `f` must depend on `v` only, not on the
/// order: then the result is the same for any thread count.
pub(crate) fn for_each_row<T: Send>(buf: &mut [T], w: usize, threads: usize, f: &(dyn Fn(usize, &mut [T]) + Sync)) {
    for_each_band(buf, w, threads, &|v0, band| {
        for (k, row) in band.chunks_mut(w).enumerate() {
            f(v0 + k, row);
        }
    });
}

/// `f(v0, band)` for bands of whole rows of the row-major `buf` (rows of `w`), one band per
/// thread of `threads` (one: the whole buffer on this thread); `v0` is the band's first row.
/// `f`'s result for a row must not depend on the band it is in: then it is the same for any
/// thread count.
pub(crate) fn for_each_band<T: Send>(buf: &mut [T], w: usize, threads: usize, f: &(dyn Fn(usize, &mut [T]) + Sync)) {
    if w == 0 {
        return;
    }
    let h = buf.len() / w;
    if threads <= 1 || h < 2 {
        f(0, buf);
        return;
    }
    let band = h.div_ceil(threads);
    std::thread::scope(|s| {
        for (b, rows) in buf.chunks_mut(band * w).enumerate() {
            s.spawn(move || f(b * band, rows));
        }
    });
}

/// Threads a frame of `height` rows is rendered on: the machine's cores, at most
/// [`MAX_RENDER_THREADS`], at least [`MIN_ROWS_PER_THREAD`] rows each.
pub(crate) fn render_threads(height: usize) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    cores.min(MAX_RENDER_THREADS).min(height / MIN_ROWS_PER_THREAD).max(1)
}

/// At most this many threads render one frame.
const MAX_RENDER_THREADS: usize = 4;
/// A thread renders at least this many rows (fewer are not worth a thread).
const MIN_ROWS_PER_THREAD: usize = 128;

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
mod tests {
    use super::*;
    use crate::image::Window;
    use crate::sim::window::{RenderWindow, StarTruth};
    use crate::window::WindowModel;

    fn quiet(model: &mut FrameModel) {
        model.sensor.star_shot_noise = false;
        model.sensor.read_noise_e = 0.0;
    }

    /// Dark current doubles every `dark_doubling_c`; hot pixels grow with dose and keep the
    /// ones already hot; the defaults change nothing.
    #[test]
    fn dark_current_follows_temperature_and_hot_pixels_grow_with_dose() {
        let fx = SensorEffects { dark_current_e_per_s: 50.0, ..Default::default() };
        assert_eq!(fx.dark_current_now_e_per_s(), 50.0);
        let warm = SensorEffects { sensor_temperature_c: 32.0, ..fx };
        assert!((warm.dark_current_now_e_per_s() - 200.0).abs() < 1e-9);
        let cold = SensorEffects { sensor_temperature_c: 14.0, ..fx };
        assert!((cold.dark_current_now_e_per_s() - 25.0).abs() < 1e-9);
        // A 10 s exposure: 500 e- of dark at 20 °C, 2000 e- at 32 °C: 15 DN more.
        let mut fm = FrameModel { exposure_s: 10.0, effects: fx, ..Default::default() };
        quiet(&mut fm);
        let base = fm.render(&[], &FixedPattern::new(&fm), 1, 0).unwrap().dn[0];
        fm.effects = warm;
        let hot = fm.render(&[], &FixedPattern::new(&fm), 1, 0).unwrap().dn[0];
        assert_eq!(hot - base, 15, "{base} -> {hot}");
        // Dose: 1e-4 + 50 krad x 2e-5 = 1.1e-3 of 1,048,576 pixels, ~1153 (binomial sigma 34).
        let fresh = FrameModel {
            effects: SensorEffects { hot_pixel_fraction: 1e-4, ..Default::default() },
            ..Default::default()
        };
        let dosed = FrameModel { effects: SensorEffects { dose_krad: 50.0, ..fresh.effects }, ..fresh };
        let (a, b) = (FixedPattern::new(&fresh).hot_pixels(&fresh), FixedPattern::new(&dosed).hot_pixels(&dosed));
        let expected = 1.1e-3 * 1_048_576.0;
        assert!((b.len() as f64 - expected).abs() < 5.0 * expected.sqrt(), "{} hot pixels vs {expected}", b.len());
        assert!(a.iter().all(|p| b.contains(p)), "the pixels hot before stay hot");
        let bad =
            FrameModel { effects: SensorEffects { dark_doubling_c: 0.0, ..Default::default() }, ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("dark_doubling_c"));
    }

    /// The bytes of a frame do not depend on the threads rendering it, with every path of the
    /// pixel loop in use (stars, PRNU, DSNU, hot pixels, stray light, particle charge).
    #[test]
    fn the_bytes_do_not_depend_on_the_thread_count() {
        let fm = FrameModel {
            effects: SensorEffects {
                prnu_sigma: 0.01,
                dsnu_sigma_e: 20.0,
                hot_pixel_fraction: 1e-4,
                dark_current_e_per_s: 100.0,
                ..Default::default()
            },
            ..Default::default()
        };
        let pattern = FixedPattern::new(&fm);
        let stars: Vec<PixelStar> = (0..40)
            .map(|k| PixelStar {
                x_px: 20.0 + 24.5 * f64::from(k),
                y_px: 1000.0 - 24.3 * f64::from(k),
                flux_dn: 500.0 + 100.0 * f64::from(k),
                // Every third smeared across rows (the bands' edges cross some), one off the edge.
                smear_px: if k % 3 == 0 { [6.0, 9.0] } else { [0.0, 0.0] },
            })
            .chain([PixelStar { x_px: -2.0, y_px: 341.6, flux_dn: 3000.0, smear_px: [4.0, 3.0] }])
            .collect();
        let light: Vec<f32> = (0..1024 * 1024).map(|p| (p % 1024) as f32 * 0.2).collect();
        let mut charge = vec![0.0f32; 1024 * 1024];
        charge[500 * 1024 + 300] = 5_000.0;
        let extras = Extras { light_dn: Some(&light), charge_e: Some(&charge), ..Default::default() };
        let one = fm.render_on(&stars, &pattern, 3, 9, extras, 1).unwrap();
        for threads in [2, 3, 4] {
            assert_eq!(one, fm.render_on(&stars, &pattern, 3, 9, extras, threads).unwrap(), "{threads} threads");
        }
        assert_eq!(one, fm.render_with(&stars, &pattern, 3, 9, extras).unwrap());
        assert_eq!(one, fm.render_on(&stars, &pattern, 3, 9, extras, 0).unwrap(), "all cores");
        // The charge's empty rows skipped: the same bytes.
        let rows: Vec<bool> = (0..1024).map(|v| v == 500).collect();
        let flagged = Extras { charge_rows: Some(&rows), ..extras };
        assert_eq!(one, fm.render_on(&stars, &pattern, 3, 9, flagged, 2).unwrap(), "charge rows");
        // Buffers reused from another frame (other stars) change nothing.
        let mut scratch = RenderScratch::default();
        let other = fm.render_into(&stars[5..], &pattern, 4, 1, Extras::default(), 2, &mut scratch).unwrap();
        scratch.recycle(other);
        assert_eq!(one, fm.render_into(&stars, &pattern, 3, 9, extras, 3, &mut scratch).unwrap(), "reused buffers");
    }

    /// Faint light (below 1000 e⁻) beside a read noise of 12.2 e⁻ or more is one normal draw of
    /// the summed variance, below it the exact Poisson draw and the read noise: either way the
    /// frame gains the light's mean and its variance. One million pixels: the mean to 5 × 0.11 e⁻,
    /// the variance to 5 × its standard error (√(2/n) of it, 17 e⁻² at 108 e⁻).
    #[test]
    fn faint_light_with_read_noise_keeps_its_mean_and_variance() {
        assert!(one_draw_for_any_mean(108.0) && one_draw_for_any_mean(12.2) && !one_draw_for_any_mean(12.1));
        let n = 1024 * 1024;
        for read_e in [108.0, 5.0] {
            let mut fm = FrameModel::default();
            fm.sensor.gain_e_per_dn = 1.0;
            fm.sensor.adc_bits = 16;
            fm.sensor.background_dn = 1000.0;
            fm.sensor.read_noise_e = read_e;
            let pattern = FixedPattern::new(&fm);
            let stats = |f: &Frame| {
                let m = f.dn.iter().map(|&d| f64::from(d)).sum::<f64>() / n as f64;
                (m, f.dn.iter().map(|&d| (f64::from(d) - m).powi(2)).sum::<f64>() / n as f64)
            };
            let (m0, v0) = stats(&fm.render(&[], &pattern, 5, 1).unwrap());
            let (m1, v1) = stats(&fm.render_with_background(&[], &pattern, 5, 1, Some(&vec![500.0; n])).unwrap());
            let se_var = (v1 + v0) * (2.0 / n as f64).sqrt();
            assert!((m1 - m0 - 500.0).abs() < 5.0 * (v1 / n as f64).sqrt(), "read {read_e}: {m0} -> {m1}");
            assert!((v1 - v0 - 500.0).abs() < 5.0 * se_var, "read {read_e}: {v0} -> {v1} (se {se_var})");
        }
    }

    /// A map of zeros changes no byte; a map adds its level to the background, with its shot
    /// noise; a map of the wrong size is an error.
    #[test]
    fn an_extra_background_adds_its_level_and_its_noise() {
        let fm = FrameModel::default();
        let pattern = FixedPattern::new(&fm);
        let n = 1024 * 1024;
        let plain = fm.render(&[], &pattern, 3, 7).unwrap();
        let zeros = fm.render_with_background(&[], &pattern, 3, 7, Some(&vec![0.0; n])).unwrap();
        assert_eq!(plain.dn, zeros.dn);
        let lifted = fm.render_with_background(&[], &pattern, 3, 7, Some(&vec![200.0; n])).unwrap();
        let stats = |f: &Frame| {
            let m = f.dn.iter().map(|&d| f64::from(d)).sum::<f64>() / n as f64;
            let var = f.dn.iter().map(|&d| (f64::from(d) - m).powi(2)).sum::<f64>() / n as f64;
            (m, var)
        };
        let ((m0, v0), (m1, v1)) = (stats(&plain), stats(&lifted));
        // +200 DN; the variance grows by the shot noise of 200 DN x 100 e/DN: 200 / 100 DN².
        assert!((m1 - m0 - 200.0).abs() < 0.05, "{m0} -> {m1}");
        assert!((v1 - v0 - 2.0).abs() < 0.1, "{v0} -> {v1}");
        assert!(fm.render_with_background(&[], &pattern, 3, 7, Some(&[1.0; 10])).is_err());
    }

    /// The single-precision ADC is `SensorModel::digitize`'s rule: every whole DN of a 16-bit ADC
    /// and the floats either side of it, NaN, infinities, zeros and negatives, and clamping at
    /// 8, 10 and 12 bits.
    #[test]
    fn the_single_precision_adc_floors_and_clamps() {
        let sensor = SensorModel { adc_bits: 16, ..Default::default() };
        let (g, max) = (sensor.gain_e_per_dn as f32, sensor.adc_max_dn() as f32);
        let mut values = vec![f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -0.0, 0.0, -1.0, 1e-30, 1e12];
        for k in 0..=70_000u32 {
            let dn = k as f32;
            // Whole numbers of DN, and the floats just below and above them.
            for x in [dn, f32::from_bits(dn.to_bits().saturating_sub(1)), f32::from_bits(dn.to_bits() + 1), dn + 0.5] {
                values.push(x * g);
            }
        }
        // `SensorModel::digitize`'s branches on the single-precision quotient.
        let digitize = |e: f32, max: f32| {
            let dn = e / g;
            if dn >= max {
                max as u16
            } else if dn > 0.0 {
                dn as u16
            } else {
                0
            }
        };
        for e in values {
            assert_eq!(adc(e, g, max), digitize(e, max), "{e} e-");
        }
        for bits in [8, 10, 12] {
            let s = SensorModel { adc_bits: bits, ..Default::default() };
            let max = s.adc_max_dn() as f32;
            for e in [1e9, 1023.99 * g, 1024.0 * g, 255.5 * g, -5.0, f32::NAN] {
                assert_eq!(adc(e, g, max), digitize(e, max), "{e} e- at {bits} bits");
            }
        }
    }

    /// With the frame-only effects off, a star's pixels are the window model's.
    #[test]
    fn matches_the_window_model() {
        let mut fm = FrameModel::default();
        quiet(&mut fm);
        let star = PixelStar { x_px: 400.27, y_px: 611.81, flux_dn: 3000.0, smear_px: [0.0, 0.0] };
        let frame = fm.render(&[star], &FixedPattern::new(&fm), 1, 0).unwrap();
        let wm = WindowModel { sensor: fm.sensor, ..WindowModel::default() };
        let mut expected = Window::zeros(7);
        // The window's centre pixel is the star's nearest pixel (400, 612).
        wm.expected_star_dn(&StarTruth { x_px: 3.27, y_px: 2.81, flux_dn: 3000.0 }, &mut expected);
        for v in 0..7 {
            for u in 0..7 {
                let want = fm.sensor.digitize((expected.at(u, v) + fm.sensor.background_dn) * fm.sensor.gain_e_per_dn);
                let got = f64::from(frame.at(397 + u, 609 + v));
                // f32 accumulation may move a value sitting on a DN boundary by one count.
                assert!((got - want).abs() <= 1.0, "({u},{v}): {got} vs {want}");
            }
        }
    }

    #[test]
    fn flux_is_conserved_and_smear_spreads_it() {
        let mut fm = FrameModel::default();
        quiet(&mut fm);
        fm.sensor.background_dn = 0.0;
        fm.sensor.adc_bits = 16;
        let pattern = FixedPattern::new(&fm);
        for smear in [[0.0, 0.0], [6.0, 2.0]] {
            let star = PixelStar { x_px: 500.4, y_px: 300.6, flux_dn: 20_000.0, smear_px: smear };
            let f = fm.render(&[star], &pattern, 3, 0).unwrap();
            let total: f64 = f.dn.iter().map(|&d| f64::from(d)).sum();
            // Each pixel floors away < 1 DN: ~121 pixels (more when smeared) lose < 0.5 DN each.
            assert!((total - 20_000.0).abs() < 150.0, "smear {smear:?}: total {total}");
            let peak = *f.dn.iter().max().unwrap();
            if smear[0] > 0.0 {
                assert!(peak < 2500, "smeared peak {peak}");
            } else {
                assert!(peak > 3500, "sharp peak {peak}");
            }
        }
    }

    #[test]
    fn defocus_spreads_the_star_and_keeps_its_centre() {
        let mut fm = FrameModel { defocus_radius_px: 2.0, render_half_px: 7, ..Default::default() };
        quiet(&mut fm);
        fm.sensor.background_dn = 0.0;
        fm.sensor.adc_bits = 16;
        let star = PixelStar { x_px: 200.3, y_px: 700.8, flux_dn: 20_000.0, smear_px: [0.0, 0.0] };
        let f = fm.render(&[star], &FixedPattern::new(&fm), 3, 0).unwrap();
        let (mut total, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for v in 690..712 {
            for u in 190..212 {
                let d = f64::from(f.at(u, v)) + 0.5; // undo the floor's mean loss
                total += d;
                sx += d * u as f64;
                sy += d * v as f64;
            }
        }
        assert!((total / 20_000.0 - 1.0).abs() < 0.02, "{total}");
        // The +0.5 DN per pixel pulls the CoG towards the patch centre (200.5, 700.5) by ~0.003.
        assert!(
            (sx / total - 200.3).abs() < 0.006 && (sy / total - 700.8).abs() < 0.006,
            "{} {}",
            sx / total,
            sy / total
        );
        let peak = *f.dn.iter().max().unwrap();
        assert!(peak < 1600, "a 2 px defocus lowers the 4,500 DN focused peak to ~1,400: {peak}");
        assert!(FrameModel { defocus_radius_px: 5.0, ..Default::default() }.validate().is_err());
    }

    #[test]
    fn same_seed_same_bytes_and_frames_differ() {
        let fm = FrameModel {
            effects: SensorEffects { prnu_sigma: 0.01, hot_pixel_fraction: 1e-4, ..Default::default() },
            ..Default::default()
        };
        let pattern = FixedPattern::new(&fm);
        let stars = [PixelStar { x_px: 100.0, y_px: 100.0, flux_dn: 500.0, smear_px: [0.0, 0.0] }];
        let a = fm.render(&stars, &pattern, 9, 4).unwrap();
        let b = fm.render(&stars, &FixedPattern::new(&fm), 9, 4).unwrap();
        assert_eq!(a, b);
        let c = fm.render(&stars, &pattern, 9, 5).unwrap();
        assert_ne!(a, c);
    }

    #[test]
    fn hot_pixels_are_fixed_and_bright() {
        let fm = FrameModel {
            effects: SensorEffects { hot_pixel_fraction: 2e-4, ..Default::default() },
            ..Default::default()
        };
        let pattern = FixedPattern::new(&fm);
        let hot = pattern.hot_pixels(&fm);
        // 2e-4 of 1,048,576 = 210 expected; Poisson sd 14.5.
        assert!((150..270).contains(&hot.len()), "{}", hot.len());
        let f = fm.render(&[], &pattern, 1, 0).unwrap();
        for &(u, v) in &hot {
            assert!(f.at(u, v) > 200, "hot pixel ({u},{v}) = {}", f.at(u, v));
        }
    }

    #[test]
    fn bad_models_and_stars_are_handled() {
        let fm = FrameModel { exposure_s: 0.0, ..Default::default() };
        assert!(fm.render(&[], &FixedPattern::new(&fm), 1, 0).is_err());
        let fm =
            FrameModel { effects: SensorEffects { prnu_sigma: f64::NAN, ..Default::default() }, ..Default::default() };
        assert!(fm.validate().is_err());
        // NaN stars and stars far outside contribute nothing, and do not panic.
        let fm = FrameModel::default();
        let stars = [
            PixelStar { x_px: f64::NAN, y_px: 3.0, flux_dn: 100.0, smear_px: [0.0, 0.0] },
            PixelStar { x_px: -1e9, y_px: 1e9, flux_dn: 100.0, smear_px: [0.0, 0.0] },
            PixelStar { x_px: 5.0, y_px: 5.0, flux_dn: f64::INFINITY, smear_px: [0.0, 0.0] },
            PixelStar { x_px: -1e300, y_px: 1e300, flux_dn: 100.0, smear_px: [3.0, 1.0] },
            PixelStar { x_px: 500.0, y_px: 500.0, flux_dn: 100.0, smear_px: [f64::NAN, 1.0] },
            PixelStar { x_px: -1e12, y_px: 500.0, flux_dn: 100.0, smear_px: [2e12, 0.0] },
        ];
        let f = fm.render(&stars, &FixedPattern::new(&fm), 1, 0).unwrap();
        let g = fm.render(&[], &FixedPattern::new(&fm), 1, 0).unwrap();
        assert_eq!(f, g);
    }
}
