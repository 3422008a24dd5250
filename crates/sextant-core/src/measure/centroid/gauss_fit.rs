//! ALG-6: Gaussian least-squares shape fit (Levenberg–Marquardt, noise-weighted), and the starting point shared with `fast_gauss`.

use super::*;

/// Starting point of the fits from the background-subtracted centroid window `ip` (`I'`): the
/// thresholded centroid of pixels with `I' > t_ip`, weighted by `I'` (ALG-1, `SQUARED = false`)
/// or `I'²` (ALG-5, `SQUARED = true`); else ALG-2's centroid; else the window centre. Flux from
/// the sum of `I'` (at least 1 DN). One pass. Coordinates centred on the window.
#[inline(always)]
pub(super) fn start_point<const M: usize, const SQUARED: bool>(ip: &[[f64; M]; M], t_ip: f64) -> (f64, f64, f64) {
    let half = (M / 2) as f64;
    let (mut sum, mut sx, mut sy, mut tw, mut tx, mut ty) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (v, row) in ip.iter().enumerate() {
        let (mut rs, mut rx, mut rw, mut rtx) = (0.0, 0.0, 0.0, 0.0);
        for (u, &d) in row.iter().enumerate() {
            let k = u as f64 - half;
            let wt = if d > t_ip {
                if SQUARED {
                    d * d
                } else {
                    d
                }
            } else {
                0.0
            };
            rs += d;
            rx += d * k;
            rw += wt;
            rtx += wt * k;
        }
        let k = v as f64 - half;
        sum += rs;
        sx += rx;
        sy += rs * k;
        tw += rw;
        tx += rtx;
        ty += rw * k;
    }
    let (x, y) = if tw > 0.0 {
        (tx / tw, ty / tw)
    } else if sum > 0.0 {
        (sx / sum, sy / sum)
    } else {
        (0.0, 0.0)
    };
    let (x, y) = if x.abs() <= half && y.abs() <= half { (x, y) } else { (0.0, 0.0) };
    (x, y, sum.max(1.0))
}

/// [`start_point`] for a window: `(x, y, flux)` in window coordinates.
pub(super) fn initial_guess<const M: usize>(
    w: &Window,
    bg: &EdgeBackground,
    cfg: &CentroidConfig,
) -> std::result::Result<(f64, f64, f64), CentroidFailure> {
    let mut ip = inner::<M>(w);
    for d in ip.iter_mut().flatten() {
        *d -= bg.mean_dn;
    }
    let (x, y, f) = start_point::<M, false>(&ip, bg.threshold_dn(cfg.threshold_k_sigma) - bg.mean_dn);
    Ok((w.center_px() + x, w.center_px() + y, f))
}

/// ALG-6: weighted Levenberg–Marquardt fit of `μ = b + F·Px(x)·Py(y)` (a 4x4 sub-grid PSF).
pub(super) fn gauss_fit(w: &Window, bg: &EdgeBackground, cfg: &CentroidConfig) -> CentroidResult {
    if cfg.gauss_fit.fit_sigma {
        lm_fit::<5>(w, bg, cfg)
    } else {
        lm_fit::<4>(w, bg, cfg)
    }
}

/// A fit whose flux would fall below this (DN) has lost its star: the steps that would take it
/// there are rejected, and a fit left with no other step is `FitDiverged`.
pub(super) const MIN_FIT_FLUX_DN: f64 = 1e-3;

/// A converged fit pinned at the zero-flux boundary found no star: its least-squares flux is
/// not positive.
#[inline]
pub(super) fn fit_result(x_px: f64, y_px: f64, flux_dn: f64, iterations: u32) -> CentroidResult {
    if flux_dn < 2.0 * MIN_FIT_FLUX_DN {
        return Err(CentroidFailure::NonPositiveFlux { flux_dn });
    }
    Ok(Centroid { x_px, y_px, flux_dn, iterations })
}

/// A fit that reaches this close to the window's outer edge (px) has left the window.
pub(super) const EDGE_MARGIN_PX: f64 = 0.05;

/// Relative flux step below which the fits count the flux as converged (1e-4 mag).
pub(super) const FLUX_TOLERANCE_REL: f64 = 1e-4;

/// Parameter vector of the fit: `[x, y, flux, background, (sigma)]`.
pub(super) fn lm_fit<const P: usize>(w: &Window, bg: &EdgeBackground, cfg: &CentroidConfig) -> CentroidResult {
    let fc = &cfg.gauss_fit;
    let n = w.size();
    let sampling = PixelSampling::SubGrid(fc.sub_grid);
    let (lo, hi) = match fc.region {
        FitRegion::Window => (0, n),
        FitRegion::CentroidWindow => (1, n - 1),
    };
    let sat = cfg.sensor.adc_max_dn();
    let pix = w.pixels();
    let (x0, y0, f0) = with_m!(n.saturating_sub(2), initial_guess(w, bg, cfg))?;
    let mut theta = SVector::<f64, P>::zeros();
    theta[0] = x0;
    theta[1] = y0;
    theta[2] = f0;
    theta[3] = bg.mean_dn;
    if P == 5 {
        theta[4] = cfg.psf_sigma_px;
    }
    let limit_lo = -0.5;
    let limit_hi = n as f64 - 0.5;
    let profiles = |th: &SVector<f64, P>, px: &mut AxisProfile, py: &mut AxisProfile| {
        let psf = GaussianPsf { sigma_px: if P == 5 { th[4] } else { cfg.psf_sigma_px } };
        let outputs = if P == 5 { Outputs::CenterAndSigma } else { Outputs::Center };
        psf.axis_profile(sampling, th[0], n, outputs, px);
        psf.axis_profile(sampling, th[1], n, outputs, py);
    };
    let (mut px, mut py) = (AxisProfile::default(), AxisProfile::default());
    let (mut tx, mut ty) = (AxisProfile::default(), AxisProfile::default());
    profiles(&theta, &mut px, &mut py);
    let mut weights = vec![0.0f64; n * n];
    let mut lambda = 1e-3;
    for it in 1..=fc.max_iterations {
        // Normal equations at theta, with weights from the current model (IRLS).
        let mut h = SMatrix::<f64, P, P>::zeros();
        let mut g = SVector::<f64, P>::zeros();
        let mut cost = 0.0;
        let (f, b) = (theta[2], theta[3]);
        for v in lo..hi {
            for u in lo..hi {
                let idx = v * n + u;
                let d = pix[idx];
                if d >= sat {
                    weights[idx] = 0.0;
                    continue;
                }
                let shape = px.value[u] * py.value[v];
                let star = f * shape;
                let wt = if fc.weighted { 1.0 / cfg.sensor.pixel_variance_dn2(star) } else { 1.0 };
                weights[idx] = wt;
                let r = d - b - star;
                let mut j = SVector::<f64, P>::zeros();
                j[0] = f * px.d_center[u] * py.value[v];
                j[1] = f * px.value[u] * py.d_center[v];
                j[2] = shape;
                j[3] = 1.0;
                if P == 5 {
                    j[4] = f * (px.d_sigma[u] * py.value[v] + px.value[u] * py.d_sigma[v]);
                }
                h.syger(wt, &j, &j, 1.0);
                g.axpy(wt * r, &j, 1.0);
                cost += wt * r * r;
            }
        }
        // Damped steps until one lowers the cost.
        let mut accepted = None;
        let mut out_of_bounds = 0;
        for _ in 0..12 {
            let mut a = h;
            for k in 0..P {
                a[(k, k)] += lambda * h[(k, k)].max(1e-12);
            }
            a.fill_upper_triangle_with_lower_triangle();
            let Some(chol) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let delta = chol.solve(&g);
            let trial = theta + delta;
            let sane = trial.iter().all(|t| t.is_finite())
                && trial[0] > limit_lo
                && trial[0] < limit_hi
                && trial[1] > limit_lo
                && trial[1] < limit_hi
                && trial[2] > MIN_FIT_FLUX_DN
                && (P < 5 || (trial[4] > 0.05 && trial[4] < n as f64));
            if !sane {
                out_of_bounds += 1;
                lambda *= 10.0;
                continue;
            }
            profiles(&trial, &mut tx, &mut ty);
            let mut trial_cost = 0.0;
            for v in lo..hi {
                for u in lo..hi {
                    let idx = v * n + u;
                    let r = pix[idx] - trial[3] - trial[2] * tx.value[u] * ty.value[v];
                    trial_cost += weights[idx] * r * r;
                }
            }
            if trial_cost <= cost {
                accepted = Some((trial, delta));
                lambda = (lambda * 0.1).max(1e-9);
                break;
            }
            lambda *= 10.0;
        }
        let Some((trial, delta)) = accepted else {
            // No damped step lowers the cost. If none left the valid region we sit at the
            // minimum to machine precision; if the steps kept leaving it (negative flux, star
            // outside the window) the minimum is not a star.
            if out_of_bounds == 0 && g.iter().all(|x| x.is_finite()) {
                return fit_result(theta[0], theta[1], theta[2], it);
            }
            return Err(CentroidFailure::FitDiverged { iteration: it });
        };
        theta = trial;
        std::mem::swap(&mut px, &mut tx);
        std::mem::swap(&mut py, &mut ty);
        // The flux pinned at its floor: the least-squares flux is not positive, no star here.
        if theta[2] < 2.0 * MIN_FIT_FLUX_DN {
            return Err(CentroidFailure::NonPositiveFlux { flux_dn: theta[2] });
        }
        // Pressed against the window edge: the star is not in this window.
        let edge = EDGE_MARGIN_PX;
        if theta[0] < limit_lo + edge
            || theta[0] > limit_hi - edge
            || theta[1] < limit_lo + edge
            || theta[1] > limit_hi - edge
        {
            return Err(CentroidFailure::FitDiverged { iteration: it });
        }
        if delta[0].abs() < fc.tolerance_px
            && delta[1].abs() < fc.tolerance_px
            && delta[2].abs() < FLUX_TOLERANCE_REL * theta[2]
        {
            return fit_result(theta[0], theta[1], theta[2], it);
        }
    }
    Err(CentroidFailure::FitNotConverged { iterations: fc.max_iterations })
}
