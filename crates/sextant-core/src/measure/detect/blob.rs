//! Steps 3-5 of detection: a blob's flags (hot pixels and particles by their shape, saturation,
//! merged stars) and its measurement (centroid window, deblending, saturated-star fits, centre of
//! gravity), with the position covariance.

use super::*;

/// What a star's pixels can look like about its peak ([`measure_blob`]'s hot-pixel and
/// particle tests).
#[derive(Clone, Copy, Debug)]
pub(super) struct ShapeLimits {
    /// [`min_neighbour_ratio`].
    pub(super) neighbour_ratio: f64,
    /// Blobs confidently narrower than this (minor second moment of the 3x3 about the peak,
    /// px²) are particles; `None`: no particle test.
    pub(super) particle_minor_px2: Option<f64>,
    /// ... and so are blobs whose peak holds confidently more than this share of the 3x3.
    pub(super) particle_peak_share: f64,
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
#[inline]
pub(super) fn max_star_peak_share(model: &InstrumentModel) -> f64 {
    let mut p = crate::psf::AxisProfile::default();
    model.psf.axis_profile(model.sampling, 1.0, 3, crate::psf::Outputs::Values, &mut p);
    (p.value[1] / p.value.iter().sum::<f64>()).powi(2)
}

/// The smallest variance along one axis of a star's signal over the 3 pixels about its peak
/// pixel (about their own mean), over the star's sub-pixel offsets: a separable PSF's minor
/// second moment over the 3x3 about its peak is never below it.
#[inline]
pub(super) fn min_star_minor_px2(model: &InstrumentModel) -> f64 {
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
#[inline]
pub(super) fn sharper_than_a_star(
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
#[inline]
pub(super) fn min_neighbour_ratio(model: &InstrumentModel) -> f64 {
    let mut p = crate::psf::AxisProfile::default();
    model.psf.axis_profile(model.sampling, 1.0, 3, crate::psf::Outputs::Values, &mut p);
    p.value[0] / p.value[1]
}

#[allow(clippy::too_many_arguments)]
#[inline]
pub(super) fn measure_blob(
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
#[inline]
pub(super) fn fit_blob(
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
#[inline]
pub(super) fn star_measurement(
    x: f64,
    y: f64,
    flux: f64,
    cov: [[f64; 2]; 2],
    model: &InstrumentModel,
) -> Option<StarMeasurement> {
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
pub(super) struct BlobMoments {
    pub(super) x_px: f64,
    pub(super) y_px: f64,
    pub(super) signal_dn: f64,
    /// Columns `[u0, u1)` and rows `[v0, v1)` of the blob's pixels.
    pub(super) cols: [usize; 2],
    pub(super) rows: [usize; 2],
}

/// [`BlobMoments`] of `blob`; `None` when no pixel is above the background.
#[inline]
pub(super) fn blob_moments(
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
#[inline]
pub(super) fn blob_measurement(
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
