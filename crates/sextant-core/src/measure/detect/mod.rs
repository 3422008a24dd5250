//! Star detection and centroiding on a full frame.
//!
//! # Steps
//! 1. **Background**: the frame is cut into square tiles (`tile_px`, default 64); in each tile an
//!    8x8-subsampled set of pixels gives a median and a MAD, then the mean and standard deviation
//!    of the samples within `median ± 5·1.4826·MAD` (a sigma-clipped estimate that stays unbiased
//!    with 10-bit quantisation, where the MAD alone is a whole number of DN).
//! 2. **Threshold**: a pixel above `level + detect_k_sigma·σ` of its tile seeds a blob; the blob
//!    grows over 8-connected pixels above `level + grow_k_sigma·σ`.
//! 3. **Blob flags** (never silently dropped): a blob of fewer than `min_blob_px` pixels is a
//!    [`flags::HOT_PIXEL`]; one with a pixel at the ADC maximum is [`flags::SATURATED`]; more
//!    than one local maximum above the seed threshold, or more than `max_blob_px` pixels, is
//!    [`flags::MERGED`]; a region of interest that does not fit on the frame is
//!    [`flags::EDGE`].
//! 4. **Centroid**: the `roi_px`-square region of interest around the peak (default 7: the
//!    paper's 5x5 centroid window inside a ring for the background) goes through the configured
//!    algorithm of [`crate::measure::centroid`]. Position covariance: the Cramér–Rao bound of the window
//!    model at the measured position and flux ([`crate::measure::crlb::fisher_information`]),
//!    scaled by the algorithm's calibrated inflation ([`crate::measure::error_model`]). Direction:
//!    the camera's back-projection. SNR ([`crate::measure::error_model::snr`]): `F / sqrt(F/g + A·v₀)` with `A = 4π(σ² + 1/12)` the
//!    noise-equivalent area of the PSF and `v₀` the per-pixel floor variance.
//!
//! 5. **Saturated and merged blobs** keep their flag and are measured all the same (real trackers
//!    need their bright and close stars): a saturated star by a fit of its unclipped wings, a
//!    blob with two peaks by a two-star fit that splits it into two detections
//!    ([`crate::measure::deblend`]); where the fit fails, by the blob's centre of gravity.
//!
//! [`Detection::usable`] gives the clean measurements (no flag); [`Detection::measured`] every
//! measurement, flagged or not.

use crate::error::{check, Error, Result};
use crate::image::Frame;
use crate::image::Window;
use crate::instrument::InstrumentModel;
use crate::measure::centroid::{centroid, AlgorithmId, CentroidConfig};
use crate::measure::crlb::fisher_information;
use crate::measure::error_model::{CovarianceModel, ErrorModel};
use crate::window::WindowModel;
use serde::{Deserialize, Serialize};

// The steps live in their own files; their functions are `#[inline]`: codegen units follow
// modules, and without it `measure_blob` was no longer inlined into `detect_inner` when the
// steps left this file (12.9 % more instructions for a frame's detection, measured with callgrind).
mod background_map;
mod blob;
mod label;
mod streaks;
#[cfg(test)]
mod tests;

pub use self::background_map::*;
pub use self::blob::*;
use self::label::*;
pub use self::streaks::*;

/// The expected smear (start to end, px) of a star at a position, if any.
pub(super) type SmearAt<'a> = &'a dyn Fn(f64, f64) -> Option<[f64; 2]>;

/// What [`detect_inner`] found: the measured detections and the background, or the smear a
/// streaked frame's blob shapes revealed (its blobs left unmeasured).
pub(super) enum Inner {
    Measured(Vec<Detection>, BackgroundMap),
    Streaked(crate::measure::streak::SmearField),
}

/// Detection flags (bit set).
pub mod flags {
    /// A single-pixel (or smaller than `min_blob_px`) blob: a hot pixel or a cosmic ray.
    pub const HOT_PIXEL: u32 = 1 << 0;
    /// A pixel of the blob is at the ADC maximum.
    pub const SATURATED: u32 = 1 << 1;
    /// Two or more peaks, or a blob too large for one star.
    pub const MERGED: u32 = 1 << 2;
    /// The region of interest does not fit on the frame.
    pub const EDGE: u32 = 1 << 3;
    /// The centroiding algorithm failed (the failure kind is in `Detection::failure`).
    pub const CENTROID_FAILED: u32 = 1 << 4;
    /// Fewer than `min_blob_px` pixels above the growth threshold, with neighbours consistent
    /// with a faint star: too little signal to measure.
    pub const FAINT: u32 = 1 << 5;
    /// Narrower across its peak than any star the PSF can make, beyond the noise: a particle
    /// track (cosmic ray, proton), [`super::DetectionConfig::reject_particles`].
    pub const PARTICLE: u32 = 1 << 6;
    /// Every flag with its name, in bit order: the one table the wire format's constants
    /// (`sextant_msgs::sextant::StarObservation::FLAGS`) are checked against.
    pub const ALL: [(&str, u32); 7] = [
        ("HOT_PIXEL", HOT_PIXEL),
        ("SATURATED", SATURATED),
        ("MERGED", MERGED),
        ("EDGE", EDGE),
        ("CENTROID_FAILED", CENTROID_FAILED),
        ("FAINT", FAINT),
        ("PARTICLE", PARTICLE),
    ];
}

/// Settings of the detector.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct DetectionConfig {
    /// Background tile side, pixels. Default 64.
    pub tile_px: usize,
    /// Seed threshold, background sigmas above the tile level. Default 5.
    pub detect_k_sigma: f64,
    /// Growth threshold, background sigmas. Default 3.
    pub grow_k_sigma: f64,
    /// Side of the region of interest handed to the centroiding algorithm (odd). Default 7.
    pub roi_px: usize,
    /// Centroiding algorithm. Default `gauss_fit` (ALG-6).
    pub algorithm: AlgorithmId,
    /// Blobs with fewer pixels are hot pixels. Default 2.
    pub min_blob_px: usize,
    /// Blobs with more pixels are merged. Default 150.
    pub max_blob_px: usize,
    /// Position covariance of a clean star: `calibrated` (default: the Cramér–Rao bound scaled by
    /// the algorithm's Monte Carlo error model, [`crate::measure::error_model`]) or
    /// `cramer_rao` (the bound alone).
    pub covariance: CovarianceModel,
    /// Flag [`flags::PARTICLE`] the blobs narrower across their peak than a star (particle
    /// tracks: the minor second moment of the 3x3 pixels about the peak, 4σ of its noise
    /// below [`PARTICLE_WIDTH_FRACTION`] of the narrowest the PSF makes). Default true; turn it
    /// off for a PSF narrower than the instrument model's.
    pub reject_particles: bool,
}

impl Default for DetectionConfig {
    fn default() -> Self {
        DetectionConfig {
            tile_px: 64,
            detect_k_sigma: 5.0,
            grow_k_sigma: 3.0,
            roi_px: 7,
            algorithm: AlgorithmId::GaussFit,
            min_blob_px: 2,
            max_blob_px: 150,
            covariance: CovarianceModel::Calibrated,
            reject_particles: true,
        }
    }
}

impl DetectionConfig {
    /// Reject unusable settings, naming the field.
    pub fn validate(&self) -> Result<()> {
        check((8..=1024).contains(&self.tile_px), "detect.tile_px", self.tile_px, "8 to 1024")?;
        check(
            self.detect_k_sigma.is_finite() && self.detect_k_sigma > 0.0,
            "detect.detect_k_sigma",
            self.detect_k_sigma,
            "finite, > 0",
        )?;
        check(
            self.grow_k_sigma.is_finite() && self.grow_k_sigma > 0.0 && self.grow_k_sigma <= self.detect_k_sigma,
            "detect.grow_k_sigma",
            self.grow_k_sigma,
            "finite, > 0, <= detect_k_sigma",
        )?;
        check(self.roi_px % 2 == 1 && (5..=31).contains(&self.roi_px), "detect.roi_px", self.roi_px, "odd, 5 to 31")?;
        check(self.min_blob_px >= 1, "detect.min_blob_px", self.min_blob_px, ">= 1")?;
        check(self.max_blob_px >= self.min_blob_px, "detect.max_blob_px", self.max_blob_px, ">= min_blob_px")?;
        Ok(())
    }
}

/// A star's measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StarMeasurement {
    /// Centroid, frame pixels.
    pub x_px: f64,
    /// Centroid, frame pixels.
    pub y_px: f64,
    /// Position covariance `[[σxx, σxy], [σxy, σyy]]`, px²: the Cramér–Rao bound at the estimate,
    /// scaled by the algorithm's error model ([`DetectionConfig::covariance`]); for saturated and
    /// merged blobs, the fit's own covariance.
    pub cov_px2: [[f64; 2]; 2],
    /// Unit direction in the sensor frame.
    pub direction_sensor: [f64; 3],
    /// Brightness `A` of the algorithm, DN.
    pub flux_dn: f64,
    /// Johnson V estimate.
    pub magnitude: f64,
    /// Signal-to-noise ratio of the flux.
    pub snr: f64,
}

/// One blob found on the frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Detection {
    /// Brightest pixel `(u, v)`.
    pub peak_px: [usize; 2],
    /// Its value, DN.
    pub peak_dn: u16,
    /// Pixels above the growth threshold.
    pub pixel_count: usize,
    /// [`flags`] bits.
    pub flags: u32,
    /// The measurement: for blobs without flags whose centroid succeeded, and for saturated or
    /// merged blobs (a centre of gravity, see [`Detection::measured`]).
    pub star: Option<StarMeasurement>,
    /// Why the centroid failed, when it did.
    pub failure: Option<crate::measure::centroid::CentroidFailure>,
}

impl Detection {
    /// The measurement whatever the flags: clean stars, and saturated or merged blobs measured by
    /// their centre of gravity (their flag says so). Hot pixels, faint and edge blobs have none.
    pub fn measured(&self) -> Option<&StarMeasurement> {
        self.star.as_ref()
    }

    /// A clean star measurement.
    pub fn usable(&self) -> Option<&StarMeasurement> {
        if self.flags == 0 {
            self.star.as_ref()
        } else {
            None
        }
    }
}

/// Detect and centroid every star of `frame`. Errors when the frame does not match the camera
/// or the settings are invalid; an empty, flat or saturated frame gives an empty list.
pub fn detect(frame: &Frame, model: &InstrumentModel, cfg: &DetectionConfig) -> Result<Vec<Detection>> {
    detect_with_background(frame, model, cfg).map(|(d, _)| d)
}

/// [`detect`], also returning the background map it estimated (for the frame's background level
/// and noise). Streaks are found without a rate: when the shapes of the frame's blobs reveal a
/// smear ([`crate::measure::streak::estimate_smear`]), the frame is
/// detected again with the smear that rotation gives at every position expected.
pub fn detect_with_background(
    frame: &Frame,
    model: &InstrumentModel,
    cfg: &DetectionConfig,
) -> Result<(Vec<Detection>, BackgroundMap)> {
    let estimate = |shapes: &[crate::measure::streak::BlobShape]| {
        crate::measure::streak::estimate_smear(shapes, &model.camera, model.psf.sigma_px)
    };
    match detect_inner(frame, model, cfg, &|_, _| None, &estimate)? {
        Inner::Measured(dets, bg) => Ok((dets, bg)),
        Inner::Streaked(field) => {
            let smear = |x: f64, y: f64| field.at(&model.camera, [x, y]);
            detect_smeared(frame, model, cfg, &smear)
        }
    }
}

/// [`detect_with_background`] for a sensor moving as `motion` during the exposure (a gyro's
/// rate, or the rate of the previous solutions): every blob is expected to be smeared as
/// [`crate::measure::streak::predicted_smear_px`] says where it lies.
pub fn detect_with_motion(
    frame: &Frame,
    model: &InstrumentModel,
    cfg: &DetectionConfig,
    motion: &crate::measure::streak::Motion,
) -> Result<(Vec<Detection>, BackgroundMap)> {
    let smear = |x: f64, y: f64| crate::measure::streak::predicted_smear_px(&model.camera, [x, y], motion);
    detect_smeared(frame, model, cfg, &smear)
}

/// A detection of the non-empty `blob` at its brightest pixel (the first in index order among
/// equals), without flags or a measurement yet.
fn unmeasured(frame: &Frame, blob: &[usize]) -> Detection {
    let w = frame.width;
    let peak = blob.iter().copied().max_by_key(|&p| (frame.dn[p], std::cmp::Reverse(p))).unwrap_or(blob[0]);
    Detection {
        peak_px: [peak % w, peak / w],
        peak_dn: frame.dn[peak],
        pixel_count: blob.len(),
        flags: 0,
        star: None,
        failure: None,
    }
}

/// Valid settings and a frame of the camera's size.
fn check_inputs(frame: &Frame, model: &InstrumentModel, cfg: &DetectionConfig) -> Result<()> {
    cfg.validate()?;
    model.validate()?;
    let (w, h) = (frame.width, frame.height);
    if w != model.camera.width_px as usize || h != model.camera.height_px as usize || frame.dn.len() != w * h {
        return Err(Error::InvalidConfig {
            field: "frame",
            value: format!("{}x{} with {} pixels", w, h, frame.dn.len()),
            expected: "the camera's width x height, with width·height pixels",
        });
    }
    Ok(())
}

/// The first index at or after `from` of `run` whose value is above the integer threshold
/// `thr` (`d > thr`), if any. Blocks of 16 pixels with none above it are skipped with one
/// branch each (the comparison of a block vectorises): the seed scan touches every pixel of the
/// frame, almost all of them background.
#[inline]
fn next_above(run: &[u16], mut from: usize, thr: i64) -> Option<usize> {
    if thr < 0 {
        return (from < run.len()).then_some(from);
    }
    if thr >= i64::from(u16::MAX) {
        return None;
    }
    let t = thr as u16;
    while from + 16 <= run.len() && !run[from..from + 16].iter().fold(false, |any, &d| any | (d > t)) {
        from += 16;
    }
    run.get(from..)?.iter().position(|&d| d > t).map(|p| from + p)
}

/// Detection with the smear `smear_at` expected. The frame is scanned for blobs first; then
/// `smear_of` sees the shape of every blob of at least `min_blob_px` pixels, and when it finds a
/// smear the blobs are left unmeasured and the smear is returned (a frame that turns out to be streaked
/// is detected again with its smear, and measuring its blobs as round stars first would cost
/// more than the whole streak detection: the deblender fits each long blob as several stars).
fn detect_inner(
    frame: &Frame,
    model: &InstrumentModel,
    cfg: &DetectionConfig,
    smear_at: SmearAt,
    smear_of: &dyn Fn(&[crate::measure::streak::BlobShape]) -> Option<crate::measure::streak::SmearField>,
) -> Result<Inner> {
    check_inputs(frame, model, cfg)?;
    let (w, h) = (frame.width, frame.height);
    let bg = estimate_background(frame, cfg.tile_px);
    let sat = model.sensor.adc_max_dn();
    // Per-tile thresholds, as integers compared with the raw DN (d > t  <=>  d >= floor(t) + 1).
    let seed_t: Vec<f64> = bg.level_dn.iter().zip(&bg.sigma_dn).map(|(l, s)| l + cfg.detect_k_sigma * s).collect();
    let grow_t: Vec<f64> = bg.level_dn.iter().zip(&bg.sigma_dn).map(|(l, s)| l + cfg.grow_k_sigma * s).collect();
    let tile_of = |u: usize, v: usize| (v / cfg.tile_px) * bg.tiles_x + u / cfg.tile_px;
    // `d > t` for an integer d is `d > floor(t)`: the scan compares integers, one threshold per
    // tile-wide run of the row (the scan touches every pixel; everything else touches few).
    let seed_i: Vec<i64> = seed_t.iter().map(|t| t.floor() as i64).collect();
    let mut visited = vec![false; w * h];
    let mut stack: Vec<usize> = Vec::new();
    let mut blob: Vec<usize> = Vec::new();
    let wm = model.window_model(cfg.roi_px);
    let ccfg = CentroidConfig::for_model(&wm);
    let half = cfg.roi_px / 2;
    let limits = ShapeLimits {
        neighbour_ratio: min_neighbour_ratio(model),
        particle_minor_px2: cfg.reject_particles.then(|| PARTICLE_WIDTH_FRACTION * min_star_minor_px2(model)),
        particle_peak_share: max_star_peak_share(model) / PARTICLE_WIDTH_FRACTION,
    };
    let mut out = Vec::new();
    let mut shapes = Vec::new();
    // Every blob's pixels (a range of `blob_pixels`, one buffer for the frame), its shape, and
    // the smear expected there.
    type Found = (std::ops::Range<usize>, Option<crate::measure::streak::BlobShape>, Option<[f64; 2]>);
    let mut blobs: Vec<Found> = Vec::new();
    let mut blob_pixels: Vec<usize> = Vec::new();
    let mut roi = Window::zeros(cfg.roi_px);
    for v in 0..h {
        let row = &frame.dn[v * w..(v + 1) * w];
        let tile_row = (v / cfg.tile_px) * bg.tiles_x;
        for (tx, run) in row.chunks(cfg.tile_px).enumerate() {
            let thr = seed_i[tile_row + tx];
            let mut next = 0;
            while let Some(i) = next_above(run, next, thr) {
                next = i + 1;
                let u = tx * cfg.tile_px + i;
                if visited[v * w + u] {
                    continue;
                }
                // Flood fill over 8-connected pixels above the growth threshold.
                let above = |q: usize| f64::from(frame.dn[q]) > grow_t[tile_of(q % w, q / w)];
                flood_fill(v * w + u, w, h, &above, &mut visited, &mut stack, &mut blob);
                let shape = (blob.len() >= cfg.min_blob_px)
                    .then(|| {
                        crate::measure::streak::BlobShape::of(blob.iter().map(|&p| {
                            let (u, v) = (p % w, p / w);
                            (u, v, f64::from(frame.dn[p]) - bg.level_dn[tile_of(u, v)])
                        }))
                    })
                    .flatten();
                let smear = shape
                    .and_then(|s| smear_at(s.x_px, s.y_px))
                    .filter(|m| m[0].hypot(m[1]) >= crate::measure::streak::STREAK_MIN_PX);
                if let Some(sh) = shape {
                    shapes.push(sh);
                }
                let start = blob_pixels.len();
                blob_pixels.extend_from_slice(&blob);
                blobs.push((start..blob_pixels.len(), shape, smear));
            }
        }
    }
    if let Some(field) = smear_of(&shapes) {
        return Ok(Inner::Streaked(field));
    }
    for (range, shape, smear) in &blobs {
        let blob = &blob_pixels[range.clone()];
        if let (Some(sh), Some(smear)) = (shape, smear) {
            measure_streak(&mut out, frame, blob, sh, *smear, &bg, &tile_of, sat, model);
            continue;
        }
        measure_blob(
            &mut out, frame, blob, &bg, limits, &seed_t, &tile_of, sat, cfg, model, &wm, &ccfg, half, &mut roi,
        );
    }
    out.sort_by(|a, b| b.peak_dn.cmp(&a.peak_dn).then(a.peak_px.cmp(&b.peak_px)));
    Ok(Inner::Measured(out, bg))
}
