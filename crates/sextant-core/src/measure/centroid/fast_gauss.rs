//! `fast_gauss`: Gauss–Newton on `(x, y, F)` with a pixel-centre-sampled Gaussian (Sextant's own).

use super::*;

/// `fast_gauss` uses uniform weights when the star's peak shot-noise variance is below this
/// fraction of the read-noise-plus-quantisation floor.
pub(super) const SHOT_WEIGHT_FRACTION: f64 = 0.25;

/// `fast_gauss` takes one more step when the starting flux puts the star's peak below this many
/// read-noise sigmas (m ≳ 6.1 at the default model).
pub(super) const FAINT_PEAK_SNR: f64 = 8.0;

/// The weighted sums of `fast_gauss`'s normal equations: `J = (dP/dx, dP/dy, P)` per pixel with
/// `P = cy[v]·gx[u]`, `dP/dx = cy[v]·bx[u]`, `dP/dy = dy[v]·gx[u]`, residual `I' − F·P`.
/// Returns the six sums of `w·J·Jᵀ` (only when `WITH_H`) and the three of `w·J·r`. Rows are
/// summed first, then the rows: independent rows overlap, so the dependency chains are 2M
/// additions long instead of M².
#[inline(always)]
pub(super) fn fast_gauss_sums<const M: usize, const WITH_H: bool>(
    cy: &[f64; M],
    dy: &[f64; M],
    gx: &[f64; M],
    bx: &[f64; M],
    ip: &[[f64; M]; M],
    wts: &[[f64; M]; M],
    f: f64,
) -> ([f64; 6], [f64; 3]) {
    let mut hs = [0.0f64; 6];
    let mut gs = [0.0f64; 3];
    for v in 0..M {
        let mut rh = [0.0f64; 6];
        let mut rg = [0.0f64; 3];
        for u in 0..M {
            let p = cy[v] * gx[u];
            let px = cy[v] * bx[u];
            let py = dy[v] * gx[u];
            let r = ip[v][u] - f * p;
            let wt = wts[v][u];
            let (wpx, wpy, wp) = (wt * px, wt * py, wt * p);
            if WITH_H {
                rh[0] += wpx * px;
                rh[1] += wpx * py;
                rh[2] += wpx * p;
                rh[3] += wpy * py;
                rh[4] += wpy * p;
                rh[5] += wp * p;
            }
            rg[0] += wpx * r;
            rg[1] += wpy * r;
            rg[2] += wp * r;
        }
        for k in 0..6 {
            hs[k] += rh[k];
        }
        for k in 0..3 {
            gs[k] += rg[k];
        }
    }
    (hs, gs)
}

/// `fast_gauss`: Gauss–Newton on `(x, y, F)` over the centroid window.
///
/// The pixel-integrated Gaussian is replaced by a Gaussian of variance `σ² + 1/12` (the PSF
/// convolved with the pixel box has exactly this variance) sampled at pixel centres: two `exp`
/// per axis per iteration instead of a 4x4 sub-grid. Background is the ring mean, not a free
/// parameter. Weights are the inverse pixel variances of the starting model, as in ALG-6. Both
/// approximations are symmetric about the star, so the fixed point stays unbiased up to the
/// (negligible, `exp(-2π²(σ²+1/12))` ≈ 4e-5) aliasing of the sampled profile.
pub(super) fn fast_gauss<const M: usize>(w: &Window, bg: &EdgeBackground, cfg: &CentroidConfig) -> CentroidResult {
    let n = M + 2;
    let half = (M / 2) as f64;
    let ctr = w.center_px();
    let s2 = cfg.psf_sigma_px * cfg.psf_sigma_px + 1.0 / 12.0;
    let a = 0.5 / s2;
    let ck = centred_constants::<M>(a);
    let inv_s2 = 1.0 / s2;
    // 2-D density normalisation.
    let norm = 1.0 / (2.0 * std::f64::consts::PI * s2);
    // Pixel variance = floor + star_dn * per_dn (see SensorModel::pixel_variance_dn2).
    let var_floor = cfg.sensor.pixel_variance_dn2(0.0);
    let var_per_dn = if cfg.sensor.star_shot_noise { 1.0 / cfg.sensor.gain_e_per_dn } else { 0.0 };
    let sat_ip = cfg.sensor.adc_max_dn() - bg.mean_dn;
    let mut ip = inner::<M>(w);
    for d in ip.iter_mut().flatten() {
        *d -= bg.mean_dn;
    }
    // Centred coordinates. ALG-5's centroid is a better start than ALG-1's on faint stars (its
    // squared weights favour the bright core), which is what lets one step suffice. A clipped
    // core biases it (the flat top gets the squared weights), so saturated windows start from
    // ALG-1's centroid and take two more (chord) steps; near the detection limit, where the
    // start is poor, one more step.
    let t_ip = bg.threshold_dn(cfg.threshold_k_sigma) - bg.mean_dn;
    let saturated = ip.iter().flatten().any(|&d| d >= sat_ip);
    let (mut x, mut y, mut f) =
        if saturated { start_point::<M, false>(&ip, t_ip) } else { start_point::<M, true>(&ip, t_ip) };
    let faint = f * norm < FAINT_PEAK_SNR * var_floor.sqrt();
    let iterations = cfg.fast_gauss_iterations + if saturated { 2 } else { u32::from(faint) };
    let lim = n as f64 * 0.5;
    let mut wts = [[0.0; M]; M];
    let mut h_sums: Option<[f64; 6]> = None;
    for it in 1..=iterations {
        // Model P(u, v) = norm · gx[u] · gy[v]: the common factor exp(-(x² + y²) a) is one exp.
        let gx = centred_gaussian::<M, false>(x, a, &ck);
        let gy = centred_gaussian::<M, false>(y, a, &ck);
        let scale = norm * (-(x * x + y * y) * a).exp();
        // Per-column and per-row factors: P = cy[v]·gx[u], dP/dx = cy[v]·bx[u], dP/dy = dy[v]·gx[u].
        let mut bx = [0.0; M];
        for u in 0..M {
            bx[u] = gx[u] * (u as f64 - half - x) * inv_s2;
        }
        let mut cy = [0.0; M];
        let mut dyv = [0.0; M];
        for v in 0..M {
            cy[v] = scale * gy[v];
            dyv[v] = cy[v] * (v as f64 - half - y) * inv_s2;
        }
        if it == 1 {
            // Weights from the starting model, kept for every iteration: a weight error moves
            // the estimate only at second order, and this saves M² divisions per iteration.
            // Variances first, then one division per pixel in a flat loop the compiler can
            // vectorise; saturated pixels get weight 0.
            //
            // For a dim star the shot noise is small beside the read noise everywhere (its peak
            // variance `F·P_max/g` below a quarter of the floor): the weights then vary by less
            // than 25 % over the window, which moves the estimate by far less than its noise, and
            // uniform weights save the M² divisions. Most stars in a tracker frame are dim.
            let kf = var_per_dn * f;
            if kf * norm < SHOT_WEIGHT_FRACTION * var_floor {
                let w0 = 1.0 / var_floor;
                for (wt, &d) in wts.iter_mut().flatten().zip(ip.iter().flatten()) {
                    *wt = if d >= sat_ip { 0.0 } else { w0 };
                }
            } else {
                for v in 0..M {
                    for u in 0..M {
                        wts[v][u] = var_floor + kf * cy[v] * gx[u];
                    }
                }
                for (wt, &d) in wts.iter_mut().flatten().zip(ip.iter().flatten()) {
                    let inv = 1.0 / *wt;
                    *wt = if d >= sat_ip { 0.0 } else { inv };
                }
            }
        }
        // J = (F dP/dx, F dP/dy, P); the F factors are applied after the sums.
        let first = h_sums.is_none();
        let (hs, gs) = if first {
            fast_gauss_sums::<M, true>(&cy, &dyv, &gx, &bx, &ip, &wts, f)
        } else {
            fast_gauss_sums::<M, false>(&cy, &dyv, &gx, &bx, &ip, &wts, f)
        };
        if first {
            h_sums = Some(hs);
        }
        let [gxr, gyr, gfr] = gs;
        // The normal matrix barely moves over the last, sub-noise steps of the position: its
        // flux-free sums are kept from the first iteration (a chord Newton step) and only the
        // explicit flux factors are refreshed, so a poor starting flux does not stall the steps.
        let Some([hxx, hxy, hxf, hyy, hyf, hff]) = h_sums else {
            return Err(CentroidFailure::FitDiverged { iteration: it });
        };
        let ff = f * f;
        let Some(fac) = Ldl3::new([ff * hxx, ff * hxy, f * hxf, ff * hyy, f * hyf, hff]) else {
            return Err(CentroidFailure::FitDiverged { iteration: it });
        };
        let delta = fac.solve([f * gxr, f * gyr, gfr]);
        x += delta[0];
        y += delta[1];
        f += delta[2];
        if !(x.is_finite() && y.is_finite() && f.is_finite()) || x.abs() >= lim || y.abs() >= lim {
            return Err(CentroidFailure::FitDiverged { iteration: it });
        }
        if !(f > 0.0) {
            return Err(CentroidFailure::NonPositiveFlux { flux_dn: f });
        }
        if delta[0].abs() < 1e-4 && delta[1].abs() < 1e-4 && delta[2].abs() < FLUX_TOLERANCE_REL * f {
            return Ok(Centroid { x_px: ctr + x, y_px: ctr + y, flux_dn: f, iterations: it });
        }
    }
    // The cap is a cost bound, not a failure: from a CoG start the last step is far below the
    // noise (see docs/algorithms.md); report the estimate.
    Ok(Centroid { x_px: ctr + x, y_px: ctr + y, flux_dn: f, iterations })
}
