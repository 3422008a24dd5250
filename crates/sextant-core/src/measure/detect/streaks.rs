//! Detection where a smear is expected (a body rate): the line-filtered frame for long streaks,
//! streak measurement of the blobs for short ones ([`crate::measure::streak`]).

use super::*;

/// Streaks of at least this length everywhere on the frame are found on the line-filtered frame
/// ([`detect_filtered`]), pixels.
pub const FILTER_MIN_SMEAR_PX: f64 = 4.0;

/// Detection with a smear expected: on the line-filtered frame when the smear is at least
/// [`FILTER_MIN_SMEAR_PX`] at the centre and the four corners, by blobs and their shapes
/// otherwise.
#[inline]
pub(super) fn detect_smeared(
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
pub(super) const STREAK_REGION_STRETCH: f64 = 1.3;

/// At most this many recentrings of a streak's region on its centre of gravity
/// ([`detect_filtered`]), stopping when it moves less than 0.01 px.
pub(super) const STREAK_RECENTRINGS: usize = 8;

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

/// A blob where a streak of `smear` px is expected: measured by its centre of gravity over the
/// blob dilated by one pixel ([`crate::measure::streak::streak_centroid`]) when its shape matches
/// the smear; flagged [`flags::FAINT`] when shorter (a faint streak's fragment) and
/// [`flags::MERGED`] otherwise; [`flags::EDGE`] when the dilated blob touches the border.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(super) fn measure_streak(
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
#[inline]
pub(super) fn fit_streak_or(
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
