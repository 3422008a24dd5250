//! Fits of one or two Gaussian stars to a blob the window centroiders cannot take: a merged pair
//! (two peaks in one blob) and a saturated star (its clipped core left out, the wings fitted).
//!
//! # Model
//! Pixel `(u, v)` holds `b(u, v) + Σ_k A_k · I(u − x_k) · I(v − y_k)`, with `b` the detector's
//! background map, `I` the pixel-integrated Gaussian of the instrument's σ
//! (`½[erf((u + ½ − x)/(√2σ)) − erf((u − ½ − x)/(√2σ))]`) and `(x_k, y_k, A_k)` free. Weighted
//! least squares (weights: the sensor's pixel variance at the model's star signal) by
//! Levenberg–Marquardt with the analytic Jacobian, over the blob's bounding box grown by
//! `MARGIN_PX`; pixels at or above the saturation level are left out. The position covariance
//! is the inverse of the weighted normal matrix (the Cramér–Rao bound of this model, including
//! the pair's correlation).

use nalgebra::{DMatrix, DVector};

/// Pixels added around the blob's bounding box.
pub const MARGIN_PX: usize = 2;

/// A fitted star.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FittedStar {
    /// Centroid, frame pixels.
    pub x_px: f64,
    /// Centroid, frame pixels.
    pub y_px: f64,
    /// Total signal, DN.
    pub flux_dn: f64,
    /// Position covariance, px².
    pub cov_px2: [[f64; 2]; 2],
}

/// The pixels a fit uses: a rectangle of the frame with its background and per-pixel usability.
pub struct Region<'a> {
    /// Frame width, pixels.
    pub width: usize,
    /// Frame pixels, DN.
    pub dn: &'a [u16],
    /// Columns `[u0, u1)` and rows `[v0, v1)`.
    pub cols: [usize; 2],
    /// Rows.
    pub rows: [usize; 2],
    /// Background at a pixel, DN.
    pub background: &'a dyn Fn(usize, usize) -> f64,
    /// Pixel variance for a star signal (DN), DN².
    pub variance: &'a dyn Fn(f64) -> f64,
    /// Pixels at or above this value are left out (saturated).
    pub saturation_dn: f64,
}

fn integrated(u: f64, x: f64, s2: f64) -> (f64, f64) {
    // Value and derivative with respect to x.
    let a = (u - 0.5 - x) / s2;
    let b = (u + 0.5 - x) / s2;
    let value = 0.5 * (libm::erf(b) - libm::erf(a));
    let d = -(1.0 / (s2 * std::f64::consts::PI.sqrt())) * ((-b * b).exp() - (-a * a).exp());
    (value, d)
}

/// Fit `start.len()` (1 or 2) stars of PSF `sigma_px` to `region`, starting from
/// `(x, y, flux)` guesses. `None` when the fit does not converge, leaves the region, gives a
/// non-positive flux or has a singular normal matrix.
pub fn fit_stars(region: &Region, sigma_px: f64, start: &[(f64, f64, f64)]) -> Option<Vec<FittedStar>> {
    let n = start.len();
    if !(1..=2).contains(&n) || !(sigma_px > 0.0) {
        return None;
    }
    let s2 = sigma_px * std::f64::consts::SQRT_2;
    let mut pixels: Vec<(usize, usize, f64, f64)> = Vec::new();
    for v in region.rows[0]..region.rows[1] {
        for u in region.cols[0]..region.cols[1] {
            let d = f64::from(region.dn[v * region.width + u]);
            if d < region.saturation_dn {
                pixels.push((u, v, d, (region.background)(u, v)));
            }
        }
    }
    let m = 3 * n;
    if pixels.len() < m + 2 {
        return None;
    }
    let mut p: Vec<f64> = start.iter().flat_map(|&(x, y, a)| [x, y, a.max(1.0)]).collect();
    // Weighted residuals and Jacobian at p.
    let eval = |p: &[f64], want_jac: bool| -> (DVector<f64>, Option<DMatrix<f64>>, f64) {
        let mut r = DVector::zeros(pixels.len());
        let mut j = want_jac.then(|| DMatrix::zeros(pixels.len(), m));
        let mut cost = 0.0;
        for (i, &(u, v, d, b)) in pixels.iter().enumerate() {
            let mut model = 0.0;
            let mut parts = [(0.0, 0.0, 0.0, 0.0); 2];
            for k in 0..n {
                let (ix, dix) = integrated(u as f64, p[3 * k], s2);
                let (iy, diy) = integrated(v as f64, p[3 * k + 1], s2);
                model += p[3 * k + 2] * ix * iy;
                parts[k] = (ix, dix, iy, diy);
            }
            let w = 1.0 / (region.variance)(model).max(1e-12);
            let sw = w.sqrt();
            r[i] = (b + model - d) * sw;
            cost += r[i] * r[i];
            if let Some(j) = j.as_mut() {
                for (k, &(ix, dix, iy, diy)) in parts.iter().enumerate().take(n) {
                    let a = p[3 * k + 2];
                    j[(i, 3 * k)] = a * dix * iy * sw;
                    j[(i, 3 * k + 1)] = a * ix * diy * sw;
                    j[(i, 3 * k + 2)] = ix * iy * sw;
                }
            }
        }
        (r, j, cost)
    };
    let (mut r, mut jac, mut cost) = eval(&p, true);
    let mut lambda = 1e-3;
    for _ in 0..50 {
        let j = jac.as_ref()?;
        let jtj = j.transpose() * j;
        let g = j.transpose() * &r;
        let mut stepped = false;
        for _ in 0..10 {
            let mut a = jtj.clone();
            for k in 0..m {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let delta = a.lu().solve(&(-&g))?;
            let trial: Vec<f64> = p.iter().zip(delta.iter()).map(|(x, d)| x + d).collect();
            let (rt, jt, ct) = eval(&trial, true);
            if ct < cost {
                let done = (cost - ct) < 1e-10 * cost.max(1e-300) || delta.norm() < 1e-7;
                p = trial;
                r = rt;
                jac = jt;
                cost = ct;
                lambda = (lambda * 0.3).max(1e-12);
                stepped = true;
                if done {
                    return finish(&p, jac.as_ref()?, region, n);
                }
                break;
            }
            lambda *= 10.0;
        }
        if !stepped {
            break;
        }
    }
    finish(&p, jac.as_ref()?, region, n)
}

fn finish(p: &[f64], jac: &DMatrix<f64>, region: &Region, n: usize) -> Option<Vec<FittedStar>> {
    let cov = (jac.transpose() * jac).try_inverse()?;
    let inside = |x: f64, lo: usize, hi: usize| x >= lo as f64 - 0.5 && x <= hi as f64 - 0.5;
    (0..n)
        .map(|k| {
            let (x, y, a) = (p[3 * k], p[3 * k + 1], p[3 * k + 2]);
            let c = [
                [cov[(3 * k, 3 * k)], cov[(3 * k, 3 * k + 1)]],
                [cov[(3 * k + 1, 3 * k)], cov[(3 * k + 1, 3 * k + 1)]],
            ];
            let ok = a > 0.0
                && inside(x, region.cols[0], region.cols[1])
                && inside(y, region.rows[0], region.rows[1])
                && c[0][0] > 0.0
                && c[1][1] > 0.0
                && c.iter().flatten().all(|v| v.is_finite());
            ok.then_some(FittedStar { x_px: x, y_px: y, flux_dn: a, cov_px2: c })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two noiseless stars 3 px apart on a flat background are found where they are.
    #[test]
    fn a_pair_three_pixels_apart_is_split_exactly() {
        let (w, h) = (24usize, 20usize);
        let sigma = 0.8;
        let s2 = sigma * std::f64::consts::SQRT_2;
        let stars = [(10.3, 9.6, 900.0), (12.9, 11.2, 400.0)];
        let mut dn = vec![0u16; w * h];
        for v in 0..h {
            for u in 0..w {
                let mut val = 50.0;
                for &(x, y, a) in &stars {
                    val += a * integrated(u as f64, x, s2).0 * integrated(v as f64, y, s2).0;
                }
                dn[v * w + u] = (val * 16.0).round() as u16; // fine steps: quantisation far below the signal
            }
        }
        let bg = |_: usize, _: usize| 50.0 * 16.0;
        let var = |_: f64| 1.0;
        let region = Region {
            width: w,
            dn: &dn,
            cols: [5, 19],
            rows: [5, 16],
            background: &bg,
            variance: &var,
            saturation_dn: 65535.0,
        };
        let fit = fit_stars(&region, sigma, &[(10.0, 10.0, 10000.0), (13.0, 11.0, 5000.0)]).expect("fit");
        for (f, &(x, y, a)) in fit.iter().zip(&stars) {
            assert!((f.x_px - x).abs() < 0.01 && (f.y_px - y).abs() < 0.01, "{f:?}");
            assert!((f.flux_dn / 16.0 - a).abs() < 0.01 * a, "{f:?}");
        }
    }

    /// A saturated star: its clipped core left out, the wings give the centre.
    #[test]
    fn a_saturated_star_is_centred_from_its_wings() {
        let (w, h) = (21usize, 21usize);
        let sigma = 1.0;
        let s2 = sigma * std::f64::consts::SQRT_2;
        let (x0, y0) = (10.37, 9.81);
        let dn: Vec<u16> = (0..w * h)
            .map(|i| {
                let (u, v) = ((i % w) as f64, (i / w) as f64);
                let val = 20.0 + 40_000.0 * integrated(u, x0, s2).0 * integrated(v, y0, s2).0;
                val.min(1023.0).round() as u16
            })
            .collect();
        let bg = |_: usize, _: usize| 20.0;
        let var = |s: f64| 1.0 + s.max(0.0) / 100.0;
        let region = Region {
            width: w,
            dn: &dn,
            cols: [3, 18],
            rows: [3, 18],
            background: &bg,
            variance: &var,
            saturation_dn: 1023.0,
        };
        let fit = fit_stars(&region, sigma, &[(10.0, 10.0, 5000.0)]).expect("fit");
        assert!((fit[0].x_px - x0).abs() < 0.02 && (fit[0].y_px - y0).abs() < 0.02, "{:?}", fit[0]);
        assert!((fit[0].flux_dn / 40_000.0 - 1.0).abs() < 0.02, "{:?}", fit[0]);
    }

    #[test]
    fn a_region_too_small_or_a_bad_start_gives_none() {
        let dn = vec![0u16; 4];
        let bg = |_: usize, _: usize| 0.0;
        let var = |_: f64| 1.0;
        let region = Region {
            width: 2,
            dn: &dn,
            cols: [0, 2],
            rows: [0, 2],
            background: &bg,
            variance: &var,
            saturation_dn: 10.0,
        };
        assert!(fit_stars(&region, 1.0, &[(0.5, 0.5, 1.0)]).is_none());
        assert!(fit_stars(&region, 1.0, &[]).is_none());
    }
}
