//! ALG-3: iteratively weighted centre of gravity.

use super::*;

/// ALG-3: iteratively weighted CoG (Baker & Moallem 2007 form, as in the paper with the squares
/// restored). Brightness: the sum of `I'` (as ALG-2). Computed in coordinates centred on the
/// window, where the weights factor into constants times powers of `exp(2 a x)`; the factor
/// common to every pixel cancels in the ratios.
pub(super) fn iwcog<const M: usize>(w: &Window, bg: &EdgeBackground, cfg: &CentroidConfig) -> CentroidResult {
    let half = (M / 2) as f64;
    let ctr = w.center_px();
    let b = bg.mean_dn;
    let mut ip = inner::<M>(w);
    let mut ipk = [[0.0; M]; M];
    let mut a = 0.0;
    for v in 0..M {
        let mut ra = 0.0;
        for u in 0..M {
            ip[v][u] -= b;
            ipk[v][u] = ip[v][u] * (u as f64 - half);
            ra += ip[v][u];
        }
        a += ra;
    }
    if !(a > 0.0) {
        return Err(CentroidFailure::NonPositiveFlux { flux_dn: a });
    }
    let inv_2s2 = 0.5 / (cfg.iwcog_sigma_px * cfg.iwcog_sigma_px);
    let ck = centred_constants::<M>(inv_2s2);
    let (mut xc, mut yc) = (0.0f64, 0.0f64); // centred: start at the window centre
    for it in 0..cfg.iwcog_iterations {
        let wx = centred_gaussian::<M, true>(xc, inv_2s2, &ck);
        let wy = centred_gaussian::<M, true>(yc, inv_2s2, &ck);
        let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for v in 0..M {
            let (mut rw, mut rx) = (0.0, 0.0);
            for u in 0..M {
                rw += wx[u] * ip[v][u];
                rx += wx[u] * ipk[v][u];
            }
            sw += wy[v] * rw;
            sx += wy[v] * rx;
            sy += wy[v] * rw * (v as f64 - half);
        }
        if !(sw > 0.0) {
            return Err(CentroidFailure::NonPositiveFlux { flux_dn: sw });
        }
        let inv = 1.0 / sw;
        xc = sx * inv;
        yc = sy * inv;
        if !(xc.is_finite() && yc.is_finite()) {
            return Err(CentroidFailure::FitDiverged { iteration: it + 1 });
        }
    }
    Ok(Centroid { x_px: ctr + xc, y_px: ctr + yc, flux_dn: a, iterations: cfg.iwcog_iterations })
}
