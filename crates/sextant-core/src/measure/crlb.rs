//! Cramér–Rao lower bound on the centroid error of the window model.
//!
//! # Model
//! Pixel `i` of the window has mean `μ_i = b + F·P_i(x, y)` DN, with `P_i` the pixel fraction of
//! the PSF under the window model's own sampling ([`crate::psf`]), and variance
//! `v_i = F·P_i / g + (r/g)² + 1/12 (+ b/g with background shot noise)` DN² (star shot noise,
//! read noise, quantisation; `g` electrons per DN). The unknowns are `θ = (x, y, F, b)`.
//!
//! The Fisher information is `I(θ) = Σ_i ∇μ_i ∇μ_iᵀ / v_i`: the exact information of a Poisson
//! pixel when read noise vanishes, of a Gaussian pixel of fixed variance when shot noise
//! vanishes, and the standard Poisson–Gaussian approximation in between (the "shifted Poisson"
//! of Snyder et al. 1993, as used by Mortensen et al. 2010 and Huang et al. 2013). Quantisation is
//! treated as an added uniform noise of 1/12 DN², valid because the read noise (1.08 DN) dithers
//! the ADC. Saturated pixels (`μ_i ≥ 2^bits - 1`) carry no information and are left out, so
//! below magnitude ~1.2 the bound is that of the unsaturated wings.
//!
//! The 2-D centroid bound at one position is `sqrt([I⁻¹]_xx + [I⁻¹]_yy)`; the bound reported for
//! a magnitude is the root of the mean of `[I⁻¹]_xx + [I⁻¹]_yy` over true positions on a regular
//! `grid x grid` lattice over the central pixel (the Monte Carlo draws them uniformly there), so
//! it compares directly with an RMS error. The magnitude bound is `2.5/ln 10 · σ_F / F`.

use crate::error::{check, Result};
use crate::psf::{AxisProfile, Outputs};
use crate::window::WindowModel;
use nalgebra::{Matrix4, Vector4};

/// Bounds for one magnitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crlb {
    /// Lower bound on the RMS 2-D centroid error, pixels.
    pub centroid_rms_px: f64,
    /// Lower bound on the standard deviation of the magnitude estimate, mag.
    pub magnitude_std: f64,
}

/// Fisher information of `(x, y, F, b)` for a star of flux `flux_dn` at `(x_px, y_px)`.
pub fn fisher_information(model: &WindowModel, x_px: f64, y_px: f64, flux_dn: f64) -> Matrix4<f64> {
    let n = model.size_px;
    let mut px = AxisProfile::default();
    let mut py = AxisProfile::default();
    model.psf.axis_profile(model.sampling, x_px, n, Outputs::Center, &mut px);
    model.psf.axis_profile(model.sampling, y_px, n, Outputs::Center, &mut py);
    let s = &model.sensor;
    let sat = s.adc_max_dn();
    let mut info = Matrix4::<f64>::zeros();
    for v in 0..n {
        for u in 0..n {
            let shape = px.value[u] * py.value[v];
            let star = flux_dn * shape;
            if star + s.background_dn >= sat {
                continue;
            }
            let var = s.pixel_variance_dn2(star);
            let grad = Vector4::new(
                flux_dn * px.d_center[u] * py.value[v],
                flux_dn * px.value[u] * py.d_center[v],
                shape,
                1.0,
            );
            info.syger(1.0 / var, &grad, &grad, 1.0);
        }
    }
    info.fill_upper_triangle_with_lower_triangle();
    info
}

/// The bounds for a star of `magnitude`, averaged over a `grid x grid` lattice of positions in
/// the central pixel (`grid` >= 1; 8 is plenty: the bound varies smoothly with position).
pub fn crlb(model: &WindowModel, magnitude: f64, grid: usize) -> Result<Crlb> {
    model.validate()?;
    check(magnitude.is_finite(), "crlb.magnitude", magnitude, "finite")?;
    check((1..=256).contains(&grid), "crlb.grid", grid, "1 to 256")?;
    let flux = model.sensor.flux_dn(magnitude);
    let c = model.center_px();
    let (mut sum_xy, mut sum_f, mut count) = (0.0, 0.0, 0.0);
    for j in 0..grid {
        for i in 0..grid {
            let x = c - 0.5 + (i as f64 + 0.5) / grid as f64;
            let y = c - 0.5 + (j as f64 + 0.5) / grid as f64;
            let info = fisher_information(model, x, y, flux);
            match info.try_inverse() {
                Some(cov) if cov[(0, 0)] > 0.0 && cov[(1, 1)] > 0.0 && cov[(2, 2)] > 0.0 => {
                    sum_xy += cov[(0, 0)] + cov[(1, 1)];
                    sum_f += cov[(2, 2)];
                }
                // Not identifiable (everything saturated): no finite bound.
                _ => {
                    sum_xy = f64::INFINITY;
                    sum_f = f64::INFINITY;
                }
            }
            count += 1.0;
        }
    }
    Ok(Crlb {
        centroid_rms_px: (sum_xy / count).sqrt(),
        magnitude_std: 2.5 / std::f64::consts::LN_10 * (sum_f / count).sqrt() / flux,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the closed form of the continuous limit: a Gaussian of width `s` and flux `F`
    /// sampled by unit pixels in white noise of variance `r²`, with known flux and background,
    /// has `var_x >= 8π s⁴ r² / F²` (Winick 1986). A wide PSF makes the sampled sum equal the
    /// integral.
    #[test]
    fn matches_the_white_noise_closed_form_for_a_wide_psf() {
        let mut m = WindowModel {
            size_px: 31,
            psf: crate::psf::GaussianPsf { sigma_px: 3.0 },
            sampling: crate::psf::PixelSampling::Exact,
            ..Default::default()
        };
        m.sensor.star_shot_noise = false;
        m.sensor.adc_bits = 16;
        let flux = 1.0e4;
        let info = fisher_information(&m, 15.0, 15.0, flux);
        // Known flux and background: invert the position block only.
        let var_x = 1.0 / info[(0, 0)];
        let r2 = m.sensor.pixel_variance_dn2(0.0);
        // Pixel integration widens the PSF: sigma_eff^2 = sigma^2 + 1/12.
        let s2 = m.psf.sigma_px.powi(2) + 1.0 / 12.0;
        let closed = 8.0 * std::f64::consts::PI * s2 * s2 * r2 / (flux * flux);
        assert!((var_x / closed - 1.0).abs() < 0.01, "{var_x} vs {closed}");
    }

    #[test]
    fn bound_grows_for_dim_stars_and_under_saturation() {
        let m = WindowModel::default();
        let b = |mag| crlb(&m, mag, 4).unwrap().centroid_rms_px;
        assert!(b(6.0) > b(4.0) && b(4.0) > b(2.0));
        // Saturation removes the core pixels: at m = 0 the bound is well above that of an
        // ADC that does not saturate.
        let mut deep = m;
        deep.sensor.adc_bits = 16;
        let unsaturated = crlb(&deep, 0.0, 4).unwrap().centroid_rms_px;
        assert!(b(0.0) > 1.3 * unsaturated, "{} vs {}", b(0.0), unsaturated);
        assert!((b(4.0) / crlb(&deep, 4.0, 4).unwrap().centroid_rms_px - 1.0).abs() < 1e-12);
        let mag6 = crlb(&m, 6.0, 4).unwrap();
        assert!(mag6.magnitude_std > 0.0 && mag6.magnitude_std.is_finite());
    }

    #[test]
    fn rejects_bad_arguments() {
        let m = WindowModel::default();
        assert!(crlb(&m, f64::NAN, 4).is_err());
        assert!(crlb(&m, 5.0, 0).is_err());
    }
}
