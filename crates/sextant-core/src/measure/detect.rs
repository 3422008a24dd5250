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

/// Per-tile background level and noise.
#[derive(Clone, Debug, PartialEq)]
pub struct BackgroundMap {
    /// Tile side, pixels.
    pub tile_px: usize,
    /// Tiles across.
    pub tiles_x: usize,
    /// Tiles down.
    pub tiles_y: usize,
    /// Level per tile, DN, row-major.
    pub level_dn: Vec<f64>,
    /// Noise per tile, DN.
    pub sigma_dn: Vec<f64>,
}

/// Background samples: every `SUBSAMPLE`-th pixel of every `SUBSAMPLE`-th row of a tile.
const SUBSAMPLE: usize = 8;

/// Estimate the background of `frame` in tiles of `tile_px` (see the module docs).
pub fn estimate_background(frame: &Frame, tile_px: usize) -> BackgroundMap {
    let tiles_x = frame.width.div_ceil(tile_px);
    let tiles_y = frame.height.div_ceil(tile_px);
    let mut level = Vec::with_capacity(tiles_x * tiles_y);
    let mut sigma = Vec::with_capacity(tiles_x * tiles_y);
    let mut samples: Vec<u16> = Vec::with_capacity((tile_px / 4 + 1) * (tile_px / 4 + 1));
    let mut dev: Vec<u16> = Vec::with_capacity(samples.capacity());
    for ty in 0..tiles_y {
        for tx in 0..tiles_x {
            samples.clear();
            let (u_end, v_end) = (((tx + 1) * tile_px).min(frame.width), ((ty + 1) * tile_px).min(frame.height));
            for v in (ty * tile_px..v_end).step_by(SUBSAMPLE) {
                let row = &frame.dn[v * frame.width..v * frame.width + u_end];
                samples.extend(row[tx * tile_px..].iter().step_by(SUBSAMPLE));
            }
            let n = samples.len();
            let mid = n / 2;
            let median = f64::from(*samples.select_nth_unstable(mid).1);
            dev.clear();
            dev.extend(samples.iter().map(|&s| (f64::from(s) - median).abs() as u16));
            let mad = f64::from(*dev.select_nth_unstable(mid).1);
            let half_width = (5.0 * 1.4826 * mad).max(3.0);
            let (mut s1, mut s2, mut k) = (0.0, 0.0, 0.0);
            for &s in &samples {
                let x = f64::from(s);
                if (x - median).abs() <= half_width {
                    s1 += x;
                    s2 += x * x;
                    k += 1.0;
                }
            }
            let mean = s1 / k;
            let var = if k > 1.0 { ((s2 - k * mean * mean) / (k - 1.0)).max(0.0) } else { 0.0 };
            level.push(mean);
            sigma.push(var.sqrt());
        }
    }
    BackgroundMap { tile_px, tiles_x, tiles_y, level_dn: level, sigma_dn: sigma }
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

/// Streaks of at least this length everywhere on the frame are found on the line-filtered frame
/// ([`detect_filtered`]), pixels.
pub const FILTER_MIN_SMEAR_PX: f64 = 4.0;

/// Detection with a smear expected: on the line-filtered frame when the smear is at least
/// [`FILTER_MIN_SMEAR_PX`] at the centre and the four corners, by blobs and their shapes
/// otherwise.
fn detect_smeared(
    frame: &Frame,
    model: &InstrumentModel,
    cfg: &DetectionConfig,
    smear_at: SmearAt,
) -> Result<(Vec<Detection>, BackgroundMap)> {
    let (w, h) = (frame.width as f64 - 1.0, frame.height as f64 - 1.0);
    let long_everywhere = [(0.5, 0.5), (0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
        .iter()
        .all(|&(a, b)| smear_at(a * w, b * h).is_some_and(|s| s[0].hypot(s[1]) >= FILTER_MIN_SMEAR_PX));
    if long_everywhere {
        detect_filtered(frame, model, cfg, smear_at)
    } else {
        match detect_inner(frame, model, cfg, smear_at, &|_| None)? {
            Inner::Measured(dets, bg) => Ok((dets, bg)),
            // `smear_of` never finds one here.
            Inner::Streaked(_) => Ok((Vec::new(), estimate_background(frame, cfg.tile_px))),
        }
    }
}

/// A streak's region runs this many times the expected smear along it, plus 2 px at each end
/// ([`detect_filtered`]): a smear estimated from the frame can be 25 % short (at 5°/s, 19.1 px
/// against 25.4 px), and a region that cuts a streak's ends off has no position along it.
const STREAK_REGION_STRETCH: f64 = 1.3;

/// At most this many recentrings of a streak's region on its centre of gravity
/// ([`detect_filtered`]), stopping when it moves less than 0.01 px.
const STREAK_RECENTRINGS: usize = 8;

/// Streak detection on the frame averaged along the expected smear
/// ([`crate::measure::streak::line_filter`], the smear taken at each tile's centre): seeds above
/// `detect_k_sigma` of the filtered frame's own noise, blobs grown above `grow_k_sigma`. Each blob
/// is measured on the raw frame: the centre of gravity over the pixels within 2 px of the streak
/// segment ([`STREAK_REGION_STRETCH`] times the smear) through the blob's filtered centre, recentred until it stays (at most
/// [`STREAK_RECENTRINGS`] times), then fitted by the smeared PSF
/// ([`crate::measure::streak::streak_region`], [`crate::measure::streak::streak_centroid`],
/// [`crate::measure::streak::streak_fit`]).
/// Flags: `EDGE` when the segment's region leaves the frame, `SATURATED` for a pixel at the ADC
/// maximum, `MERGED` for a filtered blob more than 1.5 times as long as a streak's (`√2·L`: the
/// streak convolved with the filter's line) plus 3 px, or wider than a star plus 1.5 px; `FAINT`
/// for a blob of fewer than `min_blob_px` pixels.
pub fn detect_filtered(
    frame: &Frame,
    model: &InstrumentModel,
    cfg: &DetectionConfig,
    smear_at: SmearAt,
) -> Result<(Vec<Detection>, BackgroundMap)> {
    use crate::measure::streak::{line_filter, streak_centroid, streak_region, BlobShape, StreakCentroid};
    check_inputs(frame, model, cfg)?;
    let (w, h) = (frame.width, frame.height);
    let bg = estimate_background(frame, cfg.tile_px);
    let tile = cfg.tile_px;
    let tile_smear = |tx: usize, ty: usize| {
        let (x, y) = (((tx * tile + tile / 2).min(w - 1)) as f64, ((ty * tile + tile / 2).min(h - 1)) as f64);
        smear_at(x, y).unwrap_or([0.0, 0.0])
    };
    let g = line_filter(frame, tile, &tile_smear);
    let gbg = estimate_background(&g, tile);
    let tile_of = |u: usize, v: usize| (v / tile) * bg.tiles_x + u / tile;
    let seed_t: Vec<f64> =
        gbg.level_dn.iter().zip(&gbg.sigma_dn).map(|(l, s)| l + cfg.detect_k_sigma * s.max(1.0)).collect();
    let grow_t: Vec<f64> =
        gbg.level_dn.iter().zip(&gbg.sigma_dn).map(|(l, s)| l + cfg.grow_k_sigma * s.max(1.0)).collect();
    let sat = model.sensor.adc_max_dn();
    let variance = |signal: f64| model.sensor.pixel_variance_dn2(signal);
    let psf_var = model.psf.sigma_px.powi(2) + 1.0 / 12.0;
    let mut visited = vec![false; w * h];
    let (mut stack, mut blob) = (Vec::new(), Vec::new());
    let mut out = Vec::new();
    for start in 0..w * h {
        if visited[start] || f64::from(g.dn[start]) <= seed_t[tile_of(start % w, start / w)] {
            continue;
        }
        let above = |q: usize| f64::from(g.dn[q]) > grow_t[tile_of(q % w, q / w)];
        flood_fill(start, w, h, &above, &mut visited, &mut stack, &mut blob);
        let Some(shape) = BlobShape::of(blob.iter().map(|&p| {
            let (u, v) = (p % w, p / w);
            (u, v, f64::from(g.dn[p]) - gbg.level_dn[tile_of(u, v)])
        })) else {
            continue;
        };
        let mut det = unmeasured(frame, &blob);
        let Some(smear) = smear_at(shape.x_px, shape.y_px) else { continue };
        let len = smear[0].hypot(smear[1]);
        let (blob_len, _) = shape.length_and_angle();
        let (_, minor) = shape.principal_moments_px2();
        if blob.len() < cfg.min_blob_px {
            det.flags |= flags::FAINT;
        } else if blob_len > 1.5 * std::f64::consts::SQRT_2 * len + 3.0 || minor > (psf_var.sqrt() + 1.5).powi(2) {
            det.flags |= flags::MERGED;
        }
        // The centre of gravity over the region about `centre`, whether it holds a saturated
        // pixel, and its pixels.
        type Measured = (StreakCentroid, bool, Vec<(usize, usize, f64)>);
        let measure = |centre: [f64; 2]| -> Option<Measured> {
            let long = [smear[0] * STREAK_REGION_STRETCH, smear[1] * STREAK_REGION_STRETCH];
            let region = streak_region(centre, long, 2.0, w, h)?;
            let saturated = region.iter().any(|&(u, v)| f64::from(frame.dn[v * w + u]) >= sat);
            let px: Vec<(usize, usize, f64)> = region
                .iter()
                .map(|&(u, v)| (u, v, f64::from(frame.dn[v * w + u]) - bg.level_dn[tile_of(u, v)]))
                .collect();
            streak_centroid(&px, &variance).map(|c| (c, saturated, px))
        };
        // Recentred until it stays: a region that covers only part of a streak has its centre
        // of gravity halfway to the streak's, so one recentring leaves a quarter of the offset
        // (3 px for a faint 25-px streak found by one end).
        let mut found = measure([shape.x_px, shape.y_px]);
        for _ in 0..STREAK_RECENTRINGS {
            let Some((c, _, _)) = &found else { break };
            let (x, y) = (c.0, c.1);
            found = measure([x, y]);
            if found.as_ref().is_none_or(|(n, _, _)| (n.0 - x).hypot(n.1 - y) < 0.01) {
                break;
            }
        }
        let fitted = found.map(|(c, saturated, px)| (fit_streak_or(c, &px, frame, sat, smear, model), saturated));
        match fitted {
            None => det.flags |= flags::EDGE,
            Some(((x, y, flux, cov), saturated)) => {
                if saturated {
                    det.flags |= flags::SATURATED;
                }
                if flux > 0.0 {
                    det.star = star_measurement(x, y, flux, cov, model);
                }
                if det.star.is_none() {
                    det.flags |= flags::CENTROID_FAILED;
                }
            }
        }
        out.push(det);
    }
    out.sort_by(|a, b| b.peak_dn.cmp(&a.peak_dn).then(a.peak_px.cmp(&b.peak_px)));
    Ok((out, bg))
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

/// The 8-connected blob of pixels (indices of a `w x h` frame) around `start` for which `above`
/// holds, into `blob`; marks them `visited`.
fn flood_fill(
    start: usize,
    w: usize,
    h: usize,
    above: &dyn Fn(usize) -> bool,
    visited: &mut [bool],
    stack: &mut Vec<usize>,
    blob: &mut Vec<usize>,
) {
    blob.clear();
    stack.clear();
    stack.push(start);
    visited[start] = true;
    while let Some(p) = stack.pop() {
        blob.push(p);
        let (pu, pv) = (p % w, p / w);
        for nv in pv.saturating_sub(1)..(pv + 2).min(h) {
            for nu in pu.saturating_sub(1)..(pu + 2).min(w) {
                let q = nv * w + nu;
                if !visited[q] && above(q) {
                    visited[q] = true;
                    stack.push(q);
                }
            }
        }
    }
}

/// The expected smear (start to end, px) of a star at a position, if any.
type SmearAt<'a> = &'a dyn Fn(f64, f64) -> Option<[f64; 2]>;

/// What [`detect_inner`] found: the measured detections and the background, or the smear a
/// streaked frame's blob shapes revealed (its blobs left unmeasured).
enum Inner {
    Measured(Vec<Detection>, BackgroundMap),
    Streaked(crate::measure::streak::SmearField),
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
            for (i, &d) in run.iter().enumerate() {
                if i64::from(d) <= thr {
                    continue;
                }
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

/// A blob where a streak of `smear` px is expected: measured by its centre of gravity over the
/// blob dilated by one pixel ([`crate::measure::streak::streak_centroid`]) when its shape matches
/// the smear; flagged [`flags::FAINT`] when shorter (a faint streak's fragment) and
/// [`flags::MERGED`] otherwise; [`flags::EDGE`] when the dilated blob touches the border.
#[allow(clippy::too_many_arguments)]
fn measure_streak(
    out: &mut Vec<Detection>,
    frame: &Frame,
    blob: &[usize],
    shape: &crate::measure::streak::BlobShape,
    smear: [f64; 2],
    bg: &BackgroundMap,
    tile_of: &dyn Fn(usize, usize) -> usize,
    sat: f64,
    model: &InstrumentModel,
) {
    let (w, h) = (frame.width, frame.height);
    let mut det = unmeasured(frame, blob);
    if blob.iter().any(|&p| f64::from(frame.dn[p]) >= sat) {
        det.flags |= flags::SATURATED;
    }
    if !shape.matches(smear) {
        let (len, _) = shape.length_and_angle();
        det.flags |= if len < smear[0].hypot(smear[1]) { flags::FAINT } else { flags::MERGED };
        out.push(det);
        return;
    }
    let (mut u0, mut u1, mut v0, mut v1) = (w, 0, h, 0);
    for &p in blob {
        let (u, v) = (p % w, p / w);
        (u0, u1, v0, v1) = (u0.min(u), u1.max(u), v0.min(v), v1.max(v));
    }
    if u0 == 0 || v0 == 0 || u1 + 1 >= w || v1 + 1 >= h {
        det.flags |= flags::EDGE;
        out.push(det);
        return;
    }
    // The blob dilated by one pixel, inside its bounding box grown by one.
    let (bw, bh) = (u1 - u0 + 3, v1 - v0 + 3);
    let mut region = vec![false; bw * bh];
    for &p in blob {
        let (u, v) = (p % w - u0 + 1, p / w - v0 + 1);
        for dv in 0..3 {
            for du in 0..3 {
                region[(v + dv - 1) * bw + u + du - 1] = true;
            }
        }
    }
    let pixels: Vec<(usize, usize, f64)> = (0..bh)
        .flat_map(|j| (0..bw).map(move |i| (i, j)))
        .filter(|&(i, j)| region[j * bw + i])
        .map(|(i, j)| {
            let (u, v) = (u0 + i - 1, v0 + j - 1);
            (u, v, f64::from(frame.dn[v * w + u]) - bg.level_dn[tile_of(u, v)])
        })
        .collect();
    let variance = |signal: f64| model.sensor.pixel_variance_dn2(signal);
    if let Some(cog) = crate::measure::streak::streak_centroid(&pixels, &variance) {
        let (x, y, flux, cov) = fit_streak_or(cog, &pixels, frame, sat, smear, model);
        det.star = star_measurement(x, y, flux, cov, model);
    }
    if det.star.is_none() {
        det.flags |= flags::CENTROID_FAILED;
    }
    out.push(det);
}

/// The streak over `pixels` (`(u, v, signal DN)`) fitted by the smeared PSF
/// ([`crate::measure::streak::streak_fit`]) from its centre of gravity `cog`, on the pixels
/// below the ADC maximum (a saturated streak's ends still place it); `cog` itself, its
/// covariance with [`crate::measure::streak::STREAK_FLOOR_PX`], when the fit is refused.
fn fit_streak_or(
    cog: crate::measure::streak::StreakCentroid,
    pixels: &[(usize, usize, f64)],
    frame: &Frame,
    sat: f64,
    smear: [f64; 2],
    model: &InstrumentModel,
) -> crate::measure::streak::StreakCentroid {
    let unsaturated: Vec<(usize, usize, f64)> =
        pixels.iter().copied().filter(|&(u, v, _)| f64::from(frame.dn[v * frame.width + u]) < sat).collect();
    let variance = |signal: f64| model.sensor.pixel_variance_dn2(signal);
    crate::measure::streak::streak_fit(&unsaturated, smear, model.psf.sigma_px, &variance, [cog.0, cog.1]).unwrap_or((
        cog.0,
        cog.1,
        cog.2,
        crate::measure::streak::with_streak_floor(cog.3),
    ))
}

/// What a star's pixels can look like about its peak ([`measure_blob`]'s hot-pixel and
/// particle tests).
#[derive(Clone, Copy, Debug)]
struct ShapeLimits {
    /// [`min_neighbour_ratio`].
    neighbour_ratio: f64,
    /// Blobs confidently narrower than this (minor second moment of the 3x3 about the peak,
    /// px²) are particles; `None`: no particle test.
    particle_minor_px2: Option<f64>,
    /// ... and so are blobs whose peak holds confidently more than this share of the 3x3.
    particle_peak_share: f64,
}

/// A blob is a particle when its minor second moment is below this fraction of the narrowest a
/// star makes ([`min_star_minor_px2`]), or its peak's share of the 3x3 above the largest a star
/// makes ([`max_star_peak_share`]) divided by it, by 4σ of their noise. For the default PSF
/// (σ 0.663 px) a star's moment is at least 0.377 px², a track's (diffusion σ 0.3 px) at most
/// 0.251 px²: the threshold, 0.283 px², sits between them; a star's peak holds at most 31.6 % of
/// its 3x3, a particle's dot 80 %: the threshold is 42 %. The moment finds long tracks, the share
/// short ones and dots.
pub const PARTICLE_WIDTH_FRACTION: f64 = 0.75;

/// How many σ of their noise the particle test's statistics must clear ([`sharper_than_a_star`]).
pub const PARTICLE_K_SIGMA: f64 = 3.0;

/// The largest share of the 3x3 about a star's peak the peak pixel holds (a star centred on it).
fn max_star_peak_share(model: &InstrumentModel) -> f64 {
    let mut p = crate::psf::AxisProfile::default();
    model.psf.axis_profile(model.sampling, 1.0, 3, crate::psf::Outputs::Values, &mut p);
    (p.value[1] / p.value.iter().sum::<f64>()).powi(2)
}

/// The smallest variance along one axis of a star's signal over the 3 pixels about its peak
/// pixel (about their own mean), over the star's sub-pixel offsets: a separable PSF's minor
/// second moment over the 3x3 about its peak is never below it.
fn min_star_minor_px2(model: &InstrumentModel) -> f64 {
    let mut p = crate::psf::AxisProfile::default();
    (0..=10)
        .map(|k| {
            model.psf.axis_profile(model.sampling, 1.0 + 0.05 * f64::from(k), 3, crate::psf::Outputs::Values, &mut p);
            let total: f64 = p.value.iter().sum();
            let mean = (p.value[2] - p.value[0]) / total;
            p.value.iter().enumerate().map(|(i, v)| (i as f64 - 1.0 - mean).powi(2) * v).sum::<f64>() / total
        })
        .fold(f64::INFINITY, f64::min)
}

/// Whether the 3x3 about the peak (`pu`, `pv`) is sharper than a star by 4σ: its minor second
/// moment (background-subtracted signal, negatives as 0) plus four times that moment's noise
/// (first order, from the pixels' variances) is below `limit_px2`, or its peak's share of the
/// 3x3 minus four times that share's noise is above `limit_share`.
fn sharper_than_a_star(
    frame: &Frame,
    (pu, pv): (usize, usize),
    level: f64,
    model: &InstrumentModel,
    (limit_px2, limit_share): (f64, f64),
) -> bool {
    let (w, h) = (frame.width, frame.height);
    if pu == 0 || pv == 0 || pu + 1 >= w || pv + 1 >= h {
        return false;
    }
    let mut px = [(0.0, 0.0, 0.0); 9];
    let (mut total, mut mx, mut my) = (0.0, 0.0, 0.0);
    for (k, p) in px.iter_mut().enumerate() {
        let (dx, dy) = ((k % 3) as f64 - 1.0, (k / 3) as f64 - 1.0);
        let s = (f64::from(frame.dn[(pv + k / 3 - 1) * w + pu + k % 3 - 1]) - level).max(0.0);
        *p = (dx, dy, s);
        total += s;
        mx += dx * s;
        my += dy * s;
    }
    if total <= 0.0 {
        return false;
    }
    // The peak's share: d(share)/d(s_peak) = (1 − share)/total, d(share)/d(s_other) = −share/total.
    let share = px[4].2 / total;
    let share_var: f64 = px
        .iter()
        .enumerate()
        .map(|(k, &(_, _, s))| {
            let d = if k == 4 { 1.0 - share } else { -share };
            d * d * model.sensor.pixel_variance_dn2(s)
        })
        .sum::<f64>()
        / (total * total);
    if share - PARTICLE_K_SIGMA * share_var.sqrt() > limit_share {
        return true;
    }
    let (mx, my) = (mx / total, my / total);
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    for &(dx, dy, s) in &px {
        let (x, y) = (dx - mx, dy - my);
        cxx += x * x * s;
        cxy += x * y * s;
        cyy += y * y * s;
    }
    let (cxx, cxy, cyy) = (cxx / total, cxy / total, cyy / total);
    let half_trace = 0.5 * (cxx + cyy);
    let minor = half_trace - (0.25 * (cxx - cyy).powi(2) + cxy * cxy).sqrt();
    // The minor axis, and the moment's noise: d(minor)/d(s_i) = (q_i − minor) / total with q_i
    // the squared offset of pixel i along the minor axis.
    let angle = 0.5 * (2.0 * cxy).atan2(cxx - cyy) + std::f64::consts::FRAC_PI_2;
    let (c, sn) = (angle.cos(), angle.sin());
    let var: f64 = px
        .iter()
        .map(|&(dx, dy, s)| {
            let q = ((dx - mx) * c + (dy - my) * sn).powi(2);
            (q - minor).powi(2) * model.sensor.pixel_variance_dn2(s)
        })
        .sum::<f64>()
        / (total * total);
    minor + PARTICLE_K_SIGMA * var.sqrt() < limit_px2
}

/// The smallest ratio of the brightest 8-neighbour's signal to the peak pixel's the PSF can
/// produce: for a star centred on a pixel, the 4-neighbours' share over the centre's.
fn min_neighbour_ratio(model: &InstrumentModel) -> f64 {
    let mut p = crate::psf::AxisProfile::default();
    model.psf.axis_profile(model.sampling, 1.0, 3, crate::psf::Outputs::Values, &mut p);
    p.value[0] / p.value[1]
}

#[allow(clippy::too_many_arguments)]
fn measure_blob(
    out: &mut Vec<Detection>,
    frame: &Frame,
    blob: &[usize],
    bg: &BackgroundMap,
    limits: ShapeLimits,
    seed_t: &[f64],
    tile_of: &dyn Fn(usize, usize) -> usize,
    sat: f64,
    cfg: &DetectionConfig,
    model: &InstrumentModel,
    wm: &WindowModel,
    ccfg: &CentroidConfig,
    half: usize,
    roi: &mut Window,
) {
    let (w, h) = (frame.width, frame.height);
    let mut peak = blob[0];
    let mut flags_set = 0;
    let mut maxima = 0;
    // The two brightest local maxima (value, pixel): the starting points of a pair fit.
    let mut top: [(u16, usize); 2] = [(0, usize::MAX); 2];
    for &p in blob {
        let d = frame.dn[p];
        if d > frame.dn[peak] || (d == frame.dn[peak] && p < peak) {
            peak = p;
        }
        if f64::from(d) >= sat {
            flags_set |= flags::SATURATED;
        }
        // A local maximum: not below any of its 8 neighbours, and strictly above the first
        // (row-major) neighbour of equal value, so a flat top counts once.
        let (pu, pv) = (p % w, p / w);
        if f64::from(d) > seed_t[tile_of(pu, pv)] {
            let mut is_max = true;
            for dv in -1i64..=1 {
                for du in -1i64..=1 {
                    if du == 0 && dv == 0 {
                        continue;
                    }
                    let (nu, nv) = (pu as i64 + du, pv as i64 + dv);
                    if nu < 0 || nv < 0 || nu >= w as i64 || nv >= h as i64 {
                        continue;
                    }
                    let e = frame.dn[nv as usize * w + nu as usize];
                    let earlier = (dv, du) < (0, 0);
                    if e > d || (e == d && earlier) {
                        is_max = false;
                    }
                }
            }
            if is_max {
                maxima += 1;
                if d > top[0].0 {
                    top = [(d, p), top[0]];
                } else if d > top[1].0 {
                    top[1] = (d, p);
                }
            }
        }
    }
    if blob.len() < cfg.min_blob_px {
        let (pu, pv) = (peak % w, peak / w);
        let t = tile_of(pu, pv);
        let (level, sigma) = (bg.level_dn[t], bg.sigma_dn[t]);
        let mut brightest = f64::NEG_INFINITY;
        for nv in pv.saturating_sub(1)..(pv + 2).min(h) {
            for nu in pu.saturating_sub(1)..(pu + 2).min(w) {
                if (nu, nv) != (pu, pv) {
                    brightest = brightest.max(f64::from(frame.dn[nv * w + nu]));
                }
            }
        }
        let peak_sig = f64::from(frame.dn[peak]) - level;
        flags_set |= if brightest - level < limits.neighbour_ratio * peak_sig - 5.0 * sigma {
            flags::HOT_PIXEL
        } else {
            flags::FAINT
        };
    } else if let (Some(limit), 0) = (limits.particle_minor_px2, flags_set & flags::SATURATED) {
        // (A saturated blob's peak is the first pixel of its flat top, not its centre.)
        let (pu, pv) = (peak % w, peak / w);
        let limits = (limit, limits.particle_peak_share);
        if sharper_than_a_star(frame, (pu, pv), bg.level_dn[tile_of(pu, pv)], model, limits) {
            flags_set |= flags::PARTICLE;
        }
    }
    if maxima > 1 || blob.len() > cfg.max_blob_px {
        flags_set |= flags::MERGED;
    }
    let (pu, pv) = (peak % w, peak / w);
    if pu < half || pv < half || pu + half >= w || pv + half >= h {
        flags_set |= flags::EDGE;
    }
    let mut det = Detection {
        peak_px: [pu, pv],
        peak_dn: frame.dn[peak],
        pixel_count: blob.len(),
        flags: flags_set,
        star: None,
        failure: None,
    };
    if flags_set & (flags::SATURATED | flags::MERGED) != 0
        && flags_set & (flags::HOT_PIXEL | flags::FAINT | flags::PARTICLE) == 0
    {
        let pair = (flags_set & flags::SATURATED == 0 && maxima >= 2).then_some(top);
        let Some(moments) = blob_moments(frame, blob, bg, tile_of) else {
            out.push(det);
            return;
        };
        match fit_blob(frame, &moments, bg, tile_of, model, sat, pair) {
            Some(fitted) => {
                for f in fitted {
                    let (fu, fv) =
                        ((f.x_px.round().max(0.0) as usize).min(w - 1), (f.y_px.round().max(0.0) as usize).min(h - 1));
                    out.push(Detection {
                        peak_px: [fu, fv],
                        peak_dn: frame.dn[fv * w + fu],
                        star: star_measurement(f.x_px, f.y_px, f.flux_dn, f.cov_px2, model),
                        ..det
                    });
                }
            }
            None => {
                det.star = blob_measurement(&moments, model, wm, flags_set);
                out.push(det);
            }
        }
        return;
    }
    if flags_set != 0 {
        out.push(det);
        return;
    }
    let (u0, v0) = (pu - half, pv - half);
    for (j, row) in roi.pixels_mut().chunks_exact_mut(cfg.roi_px).enumerate() {
        let src = &frame.dn[(v0 + j) * w + u0..(v0 + j) * w + u0 + cfg.roi_px];
        for (o, &s) in row.iter_mut().zip(src) {
            *o = f64::from(s);
        }
    }
    match centroid(cfg.algorithm, roi, ccfg) {
        Err(f) => {
            det.flags |= flags::CENTROID_FAILED;
            det.failure = Some(f);
        }
        Ok(c) => {
            let info = fisher_information(wm, c.x_px, c.y_px, c.flux_dn.max(1e-6));
            let cov =
                info.try_inverse().filter(|m| m.iter().all(|x| x.is_finite()) && m[(0, 0)] > 0.0 && m[(1, 1)] > 0.0);
            let (x, y) = (u0 as f64 + c.x_px, v0 as f64 + c.y_px);
            let snr = crate::measure::error_model::snr(c.flux_dn, &model.sensor, model.psf.sigma_px);
            let k = match cfg.covariance {
                CovarianceModel::Calibrated => ErrorModel::shipped().inflation(cfg.algorithm, snr),
                CovarianceModel::CramerRao => 1.0,
            };
            match (cov, model.camera.unproject([x, y]), model.sensor.magnitude(c.flux_dn)) {
                (Some(cov), Ok(dir), Some(mag)) => {
                    det.star = Some(StarMeasurement {
                        x_px: x,
                        y_px: y,
                        cov_px2: [[k * cov[(0, 0)], k * cov[(0, 1)]], [k * cov[(1, 0)], k * cov[(1, 1)]]],
                        direction_sensor: [dir.x, dir.y, dir.z],
                        flux_dn: c.flux_dn,
                        magnitude: mag,
                        snr,
                    });
                }
                _ => det.flags |= flags::CENTROID_FAILED,
            }
        }
    }
    out.push(det);
}

/// A saturated star fitted from its unclipped wings, or a merged pair (`pair`: its two
/// brightest maxima) fitted as two stars ([`crate::measure::deblend`]). `None` when the fit
/// fails or the pair's stars land within half a pixel of each other (then the blob's centre of
/// gravity stands).
fn fit_blob(
    frame: &Frame,
    moments: &BlobMoments,
    bg: &BackgroundMap,
    tile_of: &dyn Fn(usize, usize) -> usize,
    model: &InstrumentModel,
    sat: f64,
    pair: Option<[(u16, usize); 2]>,
) -> Option<Vec<crate::measure::deblend::FittedStar>> {
    use crate::measure::deblend::{fit_stars, Region, MARGIN_PX};
    let (w, h) = (frame.width, frame.height);
    let ([u0, u1], [v0, v1], s) = (moments.cols, moments.rows, moments.signal_dn);
    if (u1 - u0) * (v1 - v0) > 4096 {
        return None;
    }
    let background = |u: usize, v: usize| bg.level_dn[tile_of(u, v)];
    let variance = |signal: f64| model.sensor.pixel_variance_dn2(signal);
    let region = Region {
        width: w,
        dn: &frame.dn,
        cols: [u0.saturating_sub(MARGIN_PX), (u1 + MARGIN_PX).min(w)],
        rows: [v0.saturating_sub(MARGIN_PX), (v1 + MARGIN_PX).min(h)],
        background: &background,
        variance: &variance,
        saturation_dn: sat,
    };
    let sigma = model.psf.sigma_px;
    let start: Vec<(f64, f64, f64)> = match pair {
        Some(top) => {
            let share = f64::from(top[0].0) / (f64::from(top[0].0) + f64::from(top[1].0));
            top.iter().zip([share, 1.0 - share]).map(|(&(_, p), f)| ((p % w) as f64, (p / w) as f64, s * f)).collect()
        }
        None => vec![(moments.x_px, moments.y_px, s)],
    };
    let fitted = fit_stars(&region, sigma, &start)?;
    if fitted.len() == 2 && (fitted[0].x_px - fitted[1].x_px).hypot(fitted[0].y_px - fitted[1].y_px) < 0.5 {
        return None;
    }
    Some(fitted)
}

/// A measurement at `(x, y)` with `flux` and `cov`: direction, magnitude and SNR from the model.
fn star_measurement(x: f64, y: f64, flux: f64, cov: [[f64; 2]; 2], model: &InstrumentModel) -> Option<StarMeasurement> {
    let dir = model.camera.unproject([x, y]).ok()?;
    Some(StarMeasurement {
        x_px: x,
        y_px: y,
        cov_px2: cov,
        direction_sensor: [dir.x, dir.y, dir.z],
        flux_dn: flux,
        magnitude: model.sensor.magnitude(flux)?,
        snr: crate::measure::error_model::snr(flux, &model.sensor, model.psf.sigma_px),
    })
}

/// The background-subtracted centre of gravity, signal and bounding box of a blob: what the
/// fits start from and the fallback measurement.
struct BlobMoments {
    x_px: f64,
    y_px: f64,
    signal_dn: f64,
    /// Columns `[u0, u1)` and rows `[v0, v1)` of the blob's pixels.
    cols: [usize; 2],
    rows: [usize; 2],
}

/// [`BlobMoments`] of `blob`; `None` when no pixel is above the background.
fn blob_moments(
    frame: &Frame,
    blob: &[usize],
    bg: &BackgroundMap,
    tile_of: &dyn Fn(usize, usize) -> usize,
) -> Option<BlobMoments> {
    let w = frame.width;
    let (mut u0, mut u1, mut v0, mut v1) = (w, 0, frame.height, 0);
    let (mut s, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for &p in blob {
        let (u, v) = (p % w, p / w);
        (u0, u1, v0, v1) = (u0.min(u), u1.max(u + 1), v0.min(v), v1.max(v + 1));
        let signal = f64::from(frame.dn[p]) - bg.level_dn[tile_of(u, v)];
        if signal > 0.0 {
            s += signal;
            sx += signal * u as f64;
            sy += signal * v as f64;
        }
    }
    (s > 0.0).then(|| BlobMoments { x_px: sx / s, y_px: sy / s, signal_dn: s, cols: [u0, u1], rows: [v0, v1] })
}

/// The fallback measurement of a saturated or merged blob whose fit failed, kept beside its flag
/// (real trackers use the bright stars; users can still reject them by the flag): the
/// background-subtracted centre of gravity of the blob's pixels. A clipped top is symmetric about the centre, so the estimate
/// stays unbiased for a saturated star; for a blend it is the flux-weighted mean of the pair.
/// Covariance: the Cramér–Rao bound at the blob's flux plus (0.25 px)² per axis, the error of a
/// CoG on a clipped or blended profile (an allowance, not a bound); flux: the blob's sum, which
/// underestimates a clipped star.
fn blob_measurement(
    moments: &BlobMoments,
    model: &InstrumentModel,
    wm: &WindowModel,
    flags_set: u32,
) -> Option<StarMeasurement> {
    let (x, y, s) = (moments.x_px, moments.y_px, moments.signal_dn);
    let info = fisher_information(wm, 0.5 * (wm.size_px as f64 - 1.0), 0.5 * (wm.size_px as f64 - 1.0), s);
    let crlb = info.try_inverse().filter(|m| m.iter().all(|c| c.is_finite()));
    let allowance = if flags_set != 0 { 0.25f64.powi(2) } else { 0.0 };
    let (cxx, cxy, cyy) = match crlb {
        Some(c) => (c[(0, 0)] + allowance, c[(0, 1)], c[(1, 1)] + allowance),
        None => (allowance, 0.0, allowance),
    };
    star_measurement(x, y, s, [[cxx, cxy], [cxy, cyy]], model)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::frame::{FixedPattern, FrameModel, PixelStar, SensorEffects};
    use rand::Rng;

    fn random_stars(model: &FrameModel, n: usize, seed: u64) -> Vec<(PixelStar, f64)> {
        let mut rng = crate::rng::stream(seed, &[]);
        (0..n)
            .map(|_| {
                let m = 2.0 + 4.5 * rng.random::<f64>();
                (
                    PixelStar {
                        x_px: 10.0 + rng.random::<f64>() * 1003.0,
                        y_px: 10.0 + rng.random::<f64>() * 1003.0,
                        flux_dn: model.sensor.flux_dn(m),
                        smear_px: [0.0, 0.0],
                    },
                    m,
                )
            })
            .collect()
    }

    #[test]
    fn background_is_estimated_without_bias() {
        let model = FrameModel::default();
        let f = model.render(&[], &FixedPattern::new(&model), 4, 0).unwrap();
        let bg = estimate_background(&f, 64);
        // Truth: 56.84 DN + read noise, floored: mean 56.34, sigma sqrt(1.08² + 1/12) = 1.118.
        let n = bg.level_dn.len() as f64;
        let mean_level = bg.level_dn.iter().sum::<f64>() / n;
        let mean_sigma = bg.sigma_dn.iter().sum::<f64>() / n;
        assert!((mean_level - 56.34).abs() < 0.02, "{mean_level}");
        assert!((mean_sigma - 1.118).abs() < 0.03, "{mean_sigma}");
    }

    #[test]
    fn finds_isolated_stars_with_errors_the_bound_predicts() {
        let model = FrameModel::default();
        let pattern = FixedPattern::new(&model);
        let cfg = DetectionConfig::default();
        let (mut found, mut total, mut spurious) = (0, 0, 0);
        let mut chi2 = Vec::new();
        for frame_index in 0..20 {
            let truth = random_stars(&model, 40, 100 + frame_index);
            // Keep stars at least 12 px from each other and 8 px from the edges.
            let isolated: Vec<_> = truth
                .iter()
                .filter(|(s, _)| {
                    s.x_px > 8.0
                        && s.y_px > 8.0
                        && s.x_px < 1015.0
                        && s.y_px < 1015.0
                        && truth.iter().all(|(o, _)| o == s || (o.x_px - s.x_px).hypot(o.y_px - s.y_px) > 12.0)
                })
                .copied()
                .collect();
            let stars: Vec<PixelStar> = isolated.iter().map(|(s, _)| *s).collect();
            let frame = model.render(&stars, &pattern, 7, frame_index).unwrap();
            let dets = detect(&frame, &model.instrument(), &cfg).unwrap();
            let usable: Vec<&StarMeasurement> = dets.iter().filter_map(|d| d.usable()).collect();
            for (s, m) in &isolated {
                if *m > 5.5 {
                    continue;
                }
                total += 1;
                if let Some(d) = usable.iter().find(|d| (d.x_px - s.x_px).hypot(d.y_px - s.y_px) < 1.0) {
                    found += 1;
                    let (dx, dy) = (d.x_px - s.x_px, d.y_px - s.y_px);
                    let [[a, b], [_, c]] = d.cov_px2;
                    let det = a * c - b * b;
                    chi2.push((c * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / det);
                }
            }
            spurious += usable
                .iter()
                .filter(|d| !isolated.iter().any(|(s, _)| (d.x_px - s.x_px).hypot(d.y_px - s.y_px) < 1.0))
                .count();
        }
        assert!(total > 300, "{total}");
        let completeness = f64::from(found) / f64::from(total);
        assert!(completeness >= 0.99, "completeness {completeness} ({found}/{total})");
        assert!(f64::from(spurious as u32) < 0.01 * f64::from(total), "{spurious} spurious");
        // Normalised squared errors average 2 (two axes) if the covariance is honest; the
        // statistic of n values has sd 2/sqrt(n) for Gaussian errors (heavier tails allowed).
        let mean_chi2 = chi2.iter().sum::<f64>() / chi2.len() as f64;
        // docs/frames.md quotes this line (`-- --nocapture`).
        eprintln!(
            "isolated stars to V 5.5: {found} of {total} found, {spurious} spurious, mean normalised squared error {mean_chi2:.2} over {}",
            chi2.len()
        );
        assert!((mean_chi2 - 2.0).abs() < 0.3, "mean chi2 {mean_chi2} over {}", chi2.len());
    }

    #[test]
    fn hot_pixels_edges_and_saturation_are_flagged_not_dropped() {
        let model = FrameModel {
            effects: SensorEffects { hot_pixel_fraction: 1e-4, ..Default::default() },
            ..Default::default()
        };
        let pattern = FixedPattern::new(&model);
        let hot = pattern.hot_pixels(&model);
        let stars = [
            PixelStar { x_px: 1.2, y_px: 500.0, flux_dn: 2000.0, smear_px: [0.0, 0.0] },
            PixelStar { x_px: 600.0, y_px: 600.0, flux_dn: model.sensor.flux_dn(0.0), smear_px: [0.0, 0.0] },
            PixelStar { x_px: 300.3, y_px: 300.7, flux_dn: 800.0, smear_px: [0.0, 0.0] },
            PixelStar { x_px: 303.1, y_px: 300.9, flux_dn: 800.0, smear_px: [0.0, 0.0] },
        ];
        let frame = model.render(&stars, &pattern, 1, 0).unwrap();
        let dets = detect(&frame, &model.instrument(), &DetectionConfig::default()).unwrap();
        let flagged = |f: u32| dets.iter().filter(|d| d.flags & f != 0).count();
        assert!(flagged(flags::HOT_PIXEL) >= hot.len() * 9 / 10, "{} of {}", flagged(flags::HOT_PIXEL), hot.len());
        assert!(dets.iter().all(|d| d.flags & flags::HOT_PIXEL == 0 || d.usable().is_none()));
        // Every hot-pixel flag sits on a hot pixel of the pattern.
        for d in dets.iter().filter(|d| d.flags & flags::HOT_PIXEL != 0) {
            assert!(hot.contains(&(d.peak_px[0], d.peak_px[1])), "{d:?}");
        }
        let near = |d: &Detection, x: f64, y: f64| (d.peak_px[0] as f64 - x).hypot(d.peak_px[1] as f64 - y) < 3.0;
        assert!(dets.iter().any(|d| near(d, 1.2, 500.0) && d.flags & flags::EDGE != 0));
        assert!(dets.iter().any(|d| near(d, 600.0, 600.0) && d.flags & flags::SATURATED != 0));
        assert!(dets.iter().any(|d| near(d, 301.7, 300.8) && d.flags & flags::MERGED != 0), "{dets:?}");
    }

    /// A pair 2.8 px apart and a saturated star: each keeps its flag and gets a measured position
    /// (two-star fit; fit of the unclipped wings) within 0.05 px of the truth, 20 seeds each.
    #[test]
    fn merged_pairs_are_split_and_saturated_stars_centred_keeping_their_flags() {
        let model = FrameModel::default();
        let pattern = FixedPattern::new(&model);
        let mut worst: f64 = 0.0;
        for seed in 0..20u64 {
            let dx = 0.1 * seed as f64 / 20.0;
            let stars = [
                PixelStar { x_px: 300.3 + dx, y_px: 300.7, flux_dn: 800.0, smear_px: [0.0, 0.0] },
                PixelStar { x_px: 303.1 + dx, y_px: 300.9, flux_dn: 500.0, smear_px: [0.0, 0.0] },
                PixelStar { x_px: 600.37 - dx, y_px: 599.81, flux_dn: model.sensor.flux_dn(0.0), smear_px: [0.0, 0.0] },
            ];
            let frame = model.render(&stars, &pattern, seed, 0).unwrap();
            let dets = detect(&frame, &model.instrument(), &DetectionConfig::default()).unwrap();
            for (k, s) in stars.iter().enumerate() {
                let d = dets
                    .iter()
                    .filter_map(|d| d.measured().map(|m| (d, (m.x_px - s.x_px).hypot(m.y_px - s.y_px))))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or_else(|| panic!("star {k}: {dets:?}"));
                let want = if k < 2 { flags::MERGED } else { flags::SATURATED };
                assert!(d.0.flags & want != 0 && d.0.usable().is_none(), "star {k}: {:?}", d.0);
                worst = worst.max(d.1);
            }
        }
        assert!(worst < 0.05, "worst position error {worst} px");
    }

    #[test]
    fn empty_flat_and_saturated_frames_give_no_stars() {
        let model = FrameModel::default();
        let cfg = DetectionConfig::default();
        for value in [0u16, 56, 1023] {
            let f = Frame { width: 1024, height: 1024, dn: vec![value; 1024 * 1024] };
            assert!(detect(&f, &model.instrument(), &cfg).unwrap().is_empty(), "flat {value}");
        }
        let starless = model.render(&[], &FixedPattern::new(&model), 2, 0).unwrap();
        let dets = detect(&starless, &model.instrument(), &cfg).unwrap();
        assert!(dets.iter().all(|d| d.usable().is_none()), "{dets:?}");
        let wrong = Frame { width: 10, height: 10, dn: vec![0; 100] };
        let e = detect(&wrong, &model.instrument(), &cfg).unwrap_err().to_string();
        assert!(e.contains("10x10"), "{e}");
        let bad = DetectionConfig { roi_px: 6, ..Default::default() };
        assert!(detect(&starless, &model.instrument(), &bad).is_err());
    }
}
