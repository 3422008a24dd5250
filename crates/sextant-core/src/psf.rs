//! Point spread functions and how they are turned into pixel values.
//!
//! # Conventions
//! Pixels follow the ROS/OpenCV convention (see `docs/conventions.md`): the pixel in column `u`
//! covers `[u - 0.5, u + 0.5)` and its centre is at `u`. A PSF is a probability density over the
//! focal plane in pixel units; a pixel's *fraction* is the share of a unit-flux star that lands
//! in it. For the Gaussian PSF the 2-D fraction factorises into a column profile times a row
//! profile, which is what makes every model evaluation here cheap: a 7x7 window needs two 7-long
//! profiles, not 49 two-dimensional integrals.
//!
//! # Pixel sampling
//! [`PixelSampling::SubGrid`] takes the mean of the density over an `n x n` grid of sub-pixel
//! centres (the paper's model: `n = 10` for synthetic images, `n = 4` inside its shape fit) times
//! the pixel area (1 px²). [`PixelSampling::Exact`] integrates the Gaussian over the pixel with
//! `erf`. Sub-grid samples are equally spaced, so the Gaussian at sample `k + 1` is the one at `k`
//! times a ratio that itself changes by a constant factor; each pixel costs two `exp` calls
//! whatever `n` is.

use serde::{Deserialize, Serialize};

/// Largest window side (pixels) the fixed-size profile buffers hold.
pub const MAX_WINDOW_PX: usize = 31;

/// How the expected signal of a pixel is obtained from the PSF density: in TOML
/// `sampling = { sub_grid = N }` or `sampling = "exact"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum PixelSampling {
    /// Mean of the density over `n x n` uniformly spaced sub-pixel centres, times the pixel area.
    SubGrid(u32),
    /// Exact integral of the density over the pixel (erf).
    Exact,
}

/// Read by hand so a wrong form is named with the right ones (serde's enum error for an empty
/// `[sampling]` table was "wanted exactly 1 element, found 0 elements").
impl<'de> Deserialize<'de> for PixelSampling {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Sampling;
        const FORMS: &str = "sampling = { sub_grid = N } (N sub-pixels a side, e.g. 10) or sampling = \"exact\"";
        impl<'de> serde::de::Visitor<'de> for Sampling {
            type Value = PixelSampling;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(FORMS)
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> std::result::Result<PixelSampling, E> {
                match s {
                    "exact" => Ok(PixelSampling::Exact),
                    other => Err(E::custom(format!("sampling \"{other}\": give {FORMS}"))),
                }
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> std::result::Result<PixelSampling, A::Error> {
                use serde::de::Error as _;
                let mut out = None;
                while let Some(key) = map.next_key::<String>()? {
                    match (key.as_str(), out) {
                        ("sub_grid", None) => out = Some(PixelSampling::SubGrid(map.next_value()?)),
                        ("exact", None) => {
                            map.next_value::<serde::de::IgnoredAny>()?;
                            out = Some(PixelSampling::Exact);
                        }
                        (k, None) => {
                            return Err(A::Error::custom(format!("sampling: unknown key `{k}`; give {FORMS}")))
                        }
                        (k, Some(_)) => {
                            return Err(A::Error::custom(format!("sampling: `{k}` as well: give one of {FORMS}")))
                        }
                    }
                }
                out.ok_or_else(|| A::Error::custom(format!("sampling is an empty table; give {FORMS}")))
            }
        }
        d.deserialize_any(Sampling)
    }
}

impl Default for PixelSampling {
    fn default() -> Self {
        PixelSampling::SubGrid(10)
    }
}

/// A circular Gaussian PSF of standard deviation `sigma_px` (pixels), unit total flux.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct GaussianPsf {
    /// Standard deviation of the Gaussian, pixels. Paper: 0.663 px.
    pub sigma_px: f64,
}

impl Default for GaussianPsf {
    fn default() -> Self {
        GaussianPsf { sigma_px: 0.663 }
    }
}

/// Which parts of an [`AxisProfile`] to compute.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outputs {
    /// Values only (rendering).
    Values,
    /// Values and `d_center` (fits with a fixed width, the Cramér–Rao bound).
    Center,
    /// Values, `d_center` and `d_sigma` (fits that free the width).
    CenterAndSigma,
}

/// One axis of a separable pixel model: for each pixel `u` in `0..len`, the fraction of a unit
/// star centred at `center_px` that falls into the pixel, and its derivatives with respect to
/// the centre and to the PSF width.
#[derive(Clone, Debug)]
pub struct AxisProfile {
    /// Number of valid entries.
    pub len: usize,
    /// Fraction of the (1-D) unit flux in each pixel.
    pub value: [f64; MAX_WINDOW_PX],
    /// d value / d center_px.
    pub d_center: [f64; MAX_WINDOW_PX],
    /// d value / d sigma_px (only filled when asked for).
    pub d_sigma: [f64; MAX_WINDOW_PX],
}

impl Default for AxisProfile {
    fn default() -> Self {
        AxisProfile {
            len: 0,
            value: [0.0; MAX_WINDOW_PX],
            d_center: [0.0; MAX_WINDOW_PX],
            d_sigma: [0.0; MAX_WINDOW_PX],
        }
    }
}

const FRAC_1_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

/// Validate a PSF and its sampling; the field names are prefixed with `prefix` (the owner of
/// the PSF: `window`, `frame`).
pub(crate) fn validate_psf(psf: &GaussianPsf, sampling: PixelSampling, prefix: Prefix) -> crate::Result<()> {
    crate::error::check(
        psf.sigma_px.is_finite() && psf.sigma_px > 0.05 && psf.sigma_px < 10.0,
        prefix.sigma,
        psf.sigma_px,
        "finite, 0.05 to 10",
    )?;
    if let PixelSampling::SubGrid(n) = sampling {
        crate::error::check((1..=100).contains(&n), prefix.sub_grid, n, "1 to 100")?;
    }
    Ok(())
}

/// Field names for [`validate_psf`] errors.
pub(crate) struct Prefix {
    pub(crate) sigma: &'static str,
    pub(crate) sub_grid: &'static str,
}

impl GaussianPsf {
    /// Fill `out` with the profile of `len` pixels (`0..len`) for a star at `center_px`: the
    /// values, and the derivatives that `outputs` asks for (the others are left as they were).
    /// `len` is clamped to [`MAX_WINDOW_PX`].
    pub fn axis_profile(
        &self,
        sampling: PixelSampling,
        center_px: f64,
        len: usize,
        outputs: Outputs,
        out: &mut AxisProfile,
    ) {
        let len = len.min(MAX_WINDOW_PX);
        out.len = len;
        let s = self.sigma_px;
        match sampling {
            PixelSampling::SubGrid(n) => {
                let n = n.max(1);
                let h = 1.0 / f64::from(n);
                let inv_2s2 = 0.5 / (s * s);
                let inv_s2 = 1.0 / (s * s);
                let norm = FRAC_1_SQRT_2PI / s * h; // density normalisation x sample weight
                let ratio_step = (-h * h * inv_s2).exp();
                // The samples of the whole axis are equally spaced, so one recurrence runs through
                // all of them (two exp per axis). Where the first sample would underflow, each
                // pixel restarts the recurrence from its own first sample instead.
                let first = -0.5 + 0.5 * h - center_px;
                let chain = first * first * inv_2s2 < 600.0;
                let mut g = (-first * first * inv_2s2).exp();
                let mut ratio = (-(2.0 * first * h + h * h) * inv_2s2).exp();
                for u in 0..len {
                    let t0 = u as f64 - 0.5 + 0.5 * h - center_px;
                    if !chain {
                        g = (-t0 * t0 * inv_2s2).exp();
                        ratio = (-(2.0 * t0 * h + h * h) * inv_2s2).exp();
                    }
                    match outputs {
                        Outputs::Values => {
                            let mut sum = 0.0;
                            for _ in 0..n {
                                sum += g;
                                g *= ratio;
                                ratio *= ratio_step;
                            }
                            out.value[u] = norm * sum;
                        }
                        Outputs::Center | Outputs::CenterAndSigma => {
                            let mut t = t0;
                            let (mut sum, mut sum_t, mut sum_t2) = (0.0, 0.0, 0.0);
                            for _ in 0..n {
                                sum += g;
                                sum_t += g * t;
                                sum_t2 += g * t * t;
                                g *= ratio;
                                ratio *= ratio_step;
                                t += h;
                            }
                            out.value[u] = norm * sum;
                            // d/dc exp(-(x-c)^2/2s^2) = exp(..) (x-c)/s^2
                            out.d_center[u] = norm * sum_t * inv_s2;
                            if outputs == Outputs::CenterAndSigma {
                                // d/ds [exp(-t^2/2s^2)/s] = exp(..) (t^2/s^3 - 1/s)
                                out.d_sigma[u] = norm * (sum_t2 * inv_s2 - sum) / s;
                            }
                        }
                    }
                }
            }
            PixelSampling::Exact => {
                let k = std::f64::consts::FRAC_1_SQRT_2 / s;
                for u in 0..len {
                    let a = u as f64 - 0.5 - center_px;
                    let b = a + 1.0;
                    out.value[u] = gauss_interval(a * k, b * k);
                    let pa = FRAC_1_SQRT_2PI / s * (-0.5 * a * a / (s * s)).exp();
                    let pb = FRAC_1_SQRT_2PI / s * (-0.5 * b * b / (s * s)).exp();
                    // d/dc of Phi((b)/s) - Phi((a)/s) with a, b = edge - c.
                    out.d_center[u] = pa - pb;
                    if outputs == Outputs::CenterAndSigma {
                        // d/ds Phi(x/s) = -phi_s(x) x / s
                        out.d_sigma[u] = (pa * a - pb * b) / s;
                    }
                }
            }
        }
    }

    /// The values of two profiles of `len` pixels (`Outputs::Values`), for centres `center_x_px`
    /// into `x` and `center_y_px` into `y`: [`GaussianPsf::axis_profile`]'s numbers bit for bit.
    /// With a sub-grid its two recurrences run side by side: each step waits on a
    /// multiplication, and two chains keep the multiplier busy (a smeared star draws one pair
    /// per sub-position).
    pub fn axis_profile_pair(
        &self,
        sampling: PixelSampling,
        center_x_px: f64,
        center_y_px: f64,
        len: usize,
        x: &mut AxisProfile,
        y: &mut AxisProfile,
    ) {
        let n = match sampling {
            PixelSampling::SubGrid(n) => n.max(1),
            PixelSampling::Exact => 0,
        };
        let s = self.sigma_px;
        let h = 1.0 / f64::from(n.max(1));
        let inv_2s2 = 0.5 / (s * s);
        let (first_x, first_y) = (-0.5 + 0.5 * h - center_x_px, -0.5 + 0.5 * h - center_y_px);
        // Where `axis_profile` would restart its recurrence per pixel (or integrate exactly), it
        // is called for each axis.
        if n == 0 || !(first_x * first_x * inv_2s2 < 600.0 && first_y * first_y * inv_2s2 < 600.0) {
            self.axis_profile(sampling, center_x_px, len, Outputs::Values, x);
            self.axis_profile(sampling, center_y_px, len, Outputs::Values, y);
            return;
        }
        let len = len.min(MAX_WINDOW_PX);
        (x.len, y.len) = (len, len);
        let inv_s2 = 1.0 / (s * s);
        let norm = FRAC_1_SQRT_2PI / s * h;
        let ratio_step = (-h * h * inv_s2).exp();
        let mut gx = (-first_x * first_x * inv_2s2).exp();
        let mut rx = (-(2.0 * first_x * h + h * h) * inv_2s2).exp();
        let mut gy = (-first_y * first_y * inv_2s2).exp();
        let mut ry = (-(2.0 * first_y * h + h * h) * inv_2s2).exp();
        for u in 0..len {
            let (mut sum_x, mut sum_y) = (0.0, 0.0);
            for _ in 0..n {
                sum_x += gx;
                gx *= rx;
                rx *= ratio_step;
                sum_y += gy;
                gy *= ry;
                ry *= ratio_step;
            }
            x.value[u] = norm * sum_x;
            y.value[u] = norm * sum_y;
        }
    }
}

/// 0.5 (erf(b) - erf(a)) computed without cancellation in the tails.
pub(crate) fn gauss_interval(a: f64, b: f64) -> f64 {
    if a > 0.0 {
        0.5 * (libm::erfc(a) - libm::erfc(b))
    } else if b < 0.0 {
        0.5 * (libm::erfc(-b) - libm::erfc(-a))
    } else {
        0.5 * (libm::erf(b) - libm::erf(a))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn profile(sampling: PixelSampling, c: f64, len: usize) -> AxisProfile {
        let mut p = AxisProfile::default();
        GaussianPsf::default().axis_profile(sampling, c, len, Outputs::CenterAndSigma, &mut p);
        p
    }

    /// The pair is two single profiles bit for bit: chained, restarted per pixel (far centres)
    /// and exact sampling, with odd sub-grids and lengths.
    #[test]
    fn a_pair_of_profiles_is_two_single_ones() {
        for sigma_px in [0.3, 0.663, 1.7] {
            let psf = GaussianPsf { sigma_px };
            for sampling in [PixelSampling::SubGrid(10), PixelSampling::SubGrid(3), PixelSampling::Exact] {
                for (cx, cy, len) in [(5.37, 4.91, 11), (0.02, 10.5, 11), (27.0, 3.2, 31), (-0.4, 40.0, 7)] {
                    let (mut x, mut y, mut x1, mut y1) = (
                        AxisProfile::default(),
                        AxisProfile::default(),
                        AxisProfile::default(),
                        AxisProfile::default(),
                    );
                    psf.axis_profile_pair(sampling, cx, cy, len, &mut x, &mut y);
                    psf.axis_profile(sampling, cx, len, Outputs::Values, &mut x1);
                    psf.axis_profile(sampling, cy, len, Outputs::Values, &mut y1);
                    assert_eq!((x.len, y.len), (x1.len, y1.len));
                    assert_eq!(x.value[..len].to_vec(), x1.value[..len].to_vec(), "x {sigma_px} {sampling:?} {cx}");
                    assert_eq!(y.value[..len].to_vec(), y1.value[..len].to_vec(), "y {sigma_px} {sampling:?} {cy}");
                }
            }
        }
    }

    #[test]
    fn sub_grid_matches_direct_sum() {
        let psf = GaussianPsf { sigma_px: 0.663 };
        // 3.17: one recurrence over the axis; 27.0: the first sample underflows, so each pixel
        // restarts its own recurrence.
        for (c, len) in [(3.17, 7), (27.0, 31)] {
            for outputs in [Outputs::Values, Outputs::Center] {
                let mut p = AxisProfile::default();
                psf.axis_profile(PixelSampling::SubGrid(10), c, len, outputs, &mut p);
                for u in 0..len {
                    let mut direct = 0.0;
                    for k in 0..10 {
                        let t = u as f64 - 0.5 + (k as f64 + 0.5) / 10.0 - c;
                        direct += (-t * t / (2.0 * psf.sigma_px * psf.sigma_px)).exp();
                    }
                    direct *= FRAC_1_SQRT_2PI / psf.sigma_px / 10.0;
                    assert_relative_eq!(p.value[u], direct, max_relative = 1e-12, epsilon = 1e-300);
                }
            }
        }
    }

    #[test]
    fn fine_sub_grid_converges_to_exact() {
        let a = profile(PixelSampling::SubGrid(400), 2.8, 7);
        let b = profile(PixelSampling::Exact, 2.8, 7);
        for u in 0..7 {
            assert!((a.value[u] - b.value[u]).abs() < 1e-6, "pixel {u}");
            assert!((a.d_center[u] - b.d_center[u]).abs() < 1e-5, "pixel {u}");
            assert!((a.d_sigma[u] - b.d_sigma[u]).abs() < 1e-5, "pixel {u}");
        }
    }

    fn numeric_derivatives(sampling: PixelSampling, c: f64) {
        let h = 1e-6;
        let p = profile(sampling, c, 7);
        let pp = profile(sampling, c + h, 7);
        let pm = profile(sampling, c - h, 7);
        let mut sp = AxisProfile::default();
        let mut sm = AxisProfile::default();
        GaussianPsf { sigma_px: 0.663 + h }.axis_profile(sampling, c, 7, Outputs::Values, &mut sp);
        GaussianPsf { sigma_px: 0.663 - h }.axis_profile(sampling, c, 7, Outputs::Values, &mut sm);
        for u in 0..7 {
            let dc = (pp.value[u] - pm.value[u]) / (2.0 * h);
            let ds = (sp.value[u] - sm.value[u]) / (2.0 * h);
            assert!((dc - p.d_center[u]).abs() < 1e-6, "{sampling:?} d_center u={u}");
            assert!((ds - p.d_sigma[u]).abs() < 1e-6, "{sampling:?} d_sigma u={u}");
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        numeric_derivatives(PixelSampling::SubGrid(4), 3.3);
        numeric_derivatives(PixelSampling::SubGrid(10), 2.6);
        numeric_derivatives(PixelSampling::Exact, 3.05);
    }

    proptest! {
        /// Flux conservation: over a window wide enough to hold the whole PSF, the fractions sum
        /// to 1. The sub-grid rule is a midpoint rule with spacing 1/n; by Poisson summation its
        /// error is at most 2 sum_k exp(-2 pi^2 k^2 (sigma n)^2), which sets the tolerance (the
        /// k >= 2 terms matter at small sigma n: SubGrid(1) at sigma 0.3 errs by 0.34009, the
        /// k = 1 term alone allows 0.33848).
        #[test]
        fn flux_is_conserved(c in 15.0f64..16.0, sigma in 0.3f64..2.0, n in 1u32..12) {
            let psf = GaussianPsf { sigma_px: sigma };
            for sampling in [PixelSampling::SubGrid(n), PixelSampling::Exact] {
                let mut p = AxisProfile::default();
                // 31 px around the star: the tails beyond +-7.5 sigma hold < 1e-13.
                psf.axis_profile(sampling, c, 31, Outputs::Values, &mut p);
                let total: f64 = p.value[..31].iter().sum();
                let sn = sigma * f64::from(n);
                let tol = if sampling == PixelSampling::Exact { 1e-9 } else {
                    (1..=10).map(|k| 2.0 * (-2.0 * std::f64::consts::PI.powi(2) * f64::from(k * k) * sn * sn).exp()).sum::<f64>() + 1e-9
                };
                prop_assert!((total - 1.0).abs() < tol, "{:?} sigma {} total {}", sampling, sigma, total);
            }
        }

        /// The profile is mirror-symmetric about the star position.
        #[test]
        fn profile_is_symmetric(d in -0.5f64..0.5) {
            let a = profile(PixelSampling::SubGrid(10), 3.0 + d, 7);
            let b = profile(PixelSampling::SubGrid(10), 3.0 - d, 7);
            for u in 0..7 {
                prop_assert!((a.value[u] - b.value[6 - u]).abs() < 1e-13);
            }
        }
    }
}
