//! ALG-1, ALG-2, ALG-4 and ALG-5: centre-of-gravity family (one weighted pass over the centroid window).

use super::*;

/// ALG-1, 2, 4 and 5: one pass over the centroid window.
///
/// `threshold`: keep pixels with `I > T` (ALG-1/5), applied as a 0/1 mask rather than a branch:
/// for dim stars whether a pixel passes is a coin flip the branch predictor cannot learn.
/// `weight` maps `I'` to the pixel's weight (identity for CoG, `|I'|^q` for IWC). With a
/// threshold the brightness is the thresholded sum of `I'`, without it the sum of all `I'`.
#[inline(always)]
pub(super) fn weighted_cog_with<const M: usize, const THRESHOLD: bool>(
    w: &Window,
    bg: &EdgeBackground,
    t: f64,
    weight: impl Fn(f64) -> f64,
) -> CentroidResult {
    let n = w.size();
    let b = bg.mean_dn;
    let (mut a, mut sw, mut sx, mut sy, mut kept) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (v, full_row) in w.pixels().chunks_exact(n).enumerate().skip(1).take(M) {
        let row: &[f64; M] = match full_row[1..].first_chunk::<M>() {
            Some(r) => r,
            None => return Err(CentroidFailure::InvalidWindow),
        };
        let (mut ra, mut rw, mut rx, mut rk) = (0.0, 0.0, 0.0, 0.0);
        for (i, &d) in row.iter().enumerate() {
            let ip = d - b;
            let (keep, wt) = if THRESHOLD {
                let keep = if d > t { 1.0 } else { 0.0 };
                (keep, keep * weight(ip))
            } else {
                (1.0, weight(ip))
            };
            ra += ip * keep;
            rw += wt;
            rx += wt * (i + 1) as f64;
            rk += keep;
        }
        a += ra;
        sw += rw;
        sx += rx;
        sy += rw * v as f64;
        kept += rk;
    }
    if kept == 0.0 {
        return Err(CentroidFailure::NoPixelAboveThreshold { threshold_dn: t });
    }
    if !(a > 0.0) {
        return Err(CentroidFailure::NonPositiveFlux { flux_dn: a });
    }
    if !(sw > 0.0) {
        return Err(CentroidFailure::NonPositiveFlux { flux_dn: sw });
    }
    Ok(Centroid { x_px: sx / sw, y_px: sy / sw, flux_dn: a, iterations: 1 })
}

/// ALG-1/2 (`q = 1`) and ALG-4/5 (`q != 1`), with the weight chosen outside the pixel loop.
pub(super) fn weighted_cog<const M: usize>(
    w: &Window,
    bg: &EdgeBackground,
    threshold: Option<f64>,
    q: f64,
    clamp: bool,
) -> CentroidResult {
    match (threshold, q == 1.0, q == 2.0, clamp) {
        (Some(t), true, _, _) => weighted_cog_with::<M, true>(w, bg, t, |ip| ip),
        (None, true, _, _) => weighted_cog_with::<M, false>(w, bg, f64::NEG_INFINITY, |ip| ip),
        // Above the threshold I' > 0, so |I'| and max(I', 0) are I' itself.
        (Some(t), _, true, _) => weighted_cog_with::<M, true>(w, bg, t, |ip| ip * ip),
        (Some(t), _, false, _) => weighted_cog_with::<M, true>(w, bg, t, |ip| ip.abs().powf(q)),
        (None, _, true, false) => weighted_cog_with::<M, false>(w, bg, f64::NEG_INFINITY, |ip| ip * ip),
        (None, _, true, true) => {
            weighted_cog_with::<M, false>(w, bg, f64::NEG_INFINITY, |ip| ip.max(0.0) * ip.max(0.0))
        }
        (None, _, false, false) => weighted_cog_with::<M, false>(w, bg, f64::NEG_INFINITY, |ip| ip.abs().powf(q)),
        (None, _, false, true) => weighted_cog_with::<M, false>(w, bg, f64::NEG_INFINITY, |ip| ip.max(0.0).powf(q)),
    }
}
