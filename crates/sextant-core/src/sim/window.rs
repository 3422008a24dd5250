//! Synthetic star windows (the AST-INPE study's Monte Carlo input): one star near the centre of
//! a [`WindowModel`]'s square, rendered with its PSF and sensor model.

use crate::image::Window;
use crate::psf::AxisProfile;
use crate::sim::poisson::sample_poisson;
use crate::window::WindowModel;
use rand::Rng;
use rand_distr::StandardNormal;

/// Ground truth of a rendered star.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StarTruth {
    /// True centroid, window pixel coordinates.
    pub x_px: f64,
    /// True centroid, window pixel coordinates.
    pub y_px: f64,
    /// Total star signal, DN (before noise, over the infinite plane).
    pub flux_dn: f64,
}

/// Rendering of the window model: the simulator side of [`WindowModel`] (the paper's synthetic
/// star windows). Bring it into scope with `use sextant_core::sim::window::RenderWindow`.
pub trait RenderWindow {
    /// Noise-free expected star signal of every pixel, DN (no background, no ADC).
    fn expected_star_dn(&self, truth: &StarTruth, out: &mut Window);
    /// Render one noisy, digitised window into `out` (resized if needed).
    ///
    /// Per pixel: star electrons (Poisson unless disabled), background electrons (constant, or
    /// Poisson when enabled), Gaussian read noise, then the ADC.
    fn render<R: Rng + ?Sized>(&self, rng: &mut R, truth: &StarTruth, out: &mut Window);
    /// Draw a true centroid uniformly over the central pixel, as in the paper.
    fn random_truth<R: Rng + ?Sized>(&self, rng: &mut R, magnitude: f64) -> StarTruth;
}

impl RenderWindow for WindowModel {
    fn expected_star_dn(&self, truth: &StarTruth, out: &mut Window) {
        let mut px = AxisProfile::default();
        let mut py = AxisProfile::default();
        self.profiles(truth.x_px, truth.y_px, &mut px, &mut py);
        if out.size() != self.size_px {
            *out = Window::zeros(self.size_px);
        }
        let n = self.size_px;
        let dn = out.pixels_mut();
        for v in 0..n {
            for u in 0..n {
                dn[v * n + u] = truth.flux_dn * px.value[u] * py.value[v];
            }
        }
    }

    fn render<R: Rng + ?Sized>(&self, rng: &mut R, truth: &StarTruth, out: &mut Window) {
        let mut px = AxisProfile::default();
        let mut py = AxisProfile::default();
        self.profiles(truth.x_px, truth.y_px, &mut px, &mut py);
        if out.size() != self.size_px {
            *out = Window::zeros(self.size_px);
        }
        let s = &self.sensor;
        let n = self.size_px;
        let star_e = truth.flux_dn * s.gain_e_per_dn;
        let bkg_e = s.background_dn * s.gain_e_per_dn;
        let dn = out.pixels_mut();
        for v in 0..n {
            let row_e = star_e * py.value[v];
            for u in 0..n {
                let mean_e = row_e * px.value[u];
                let mut e = if s.star_shot_noise { sample_poisson(rng, mean_e) } else { mean_e };
                e += if s.background_shot_noise { sample_poisson(rng, bkg_e) } else { bkg_e };
                if s.read_noise_e > 0.0 {
                    let z: f64 = rng.sample(StandardNormal);
                    e += s.read_noise_e * z;
                }
                dn[v * n + u] = s.digitize(e);
            }
        }
    }

    fn random_truth<R: Rng + ?Sized>(&self, rng: &mut R, magnitude: f64) -> StarTruth {
        let c = self.center_px();
        StarTruth {
            x_px: c - 0.5 + rng.random::<f64>(),
            y_px: c - 0.5 + rng.random::<f64>(),
            flux_dn: self.sensor.flux_dn(magnitude),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_pcg::Pcg64Mcg;

    #[test]
    fn noise_free_render_is_expected_signal_floored() {
        let mut m = WindowModel::default();
        m.sensor.star_shot_noise = false;
        m.sensor.read_noise_e = 0.0;
        let truth = StarTruth { x_px: 3.2, y_px: 2.9, flux_dn: 5000.0 };
        let mut w = Window::zeros(7);
        let mut rng = Pcg64Mcg::new(1);
        m.render(&mut rng, &truth, &mut w);
        let mut e = Window::zeros(7);
        m.expected_star_dn(&truth, &mut e);
        for (got, exp) in w.pixels().iter().zip(e.pixels()) {
            assert_eq!(*got, (exp + 56.84).floor().min(1023.0));
        }
    }

    #[test]
    fn bright_star_saturates_at_adc_max() {
        let m = WindowModel::default();
        let truth = m.random_truth(&mut Pcg64Mcg::new(3), -1.0);
        let mut w = Window::zeros(7);
        m.render(&mut Pcg64Mcg::new(4), &truth, &mut w);
        assert_eq!(w.at(3, 3), 1023.0);
        assert!(w.pixels().iter().all(|&d| (0.0..=1023.0).contains(&d)));
    }

    #[test]
    fn mean_window_matches_model() {
        // Average of many renders vs expected + background - 0.5 (floor), per pixel, within
        // 5 standard errors of the pixel's own noise.
        let m = WindowModel::default();
        let truth = StarTruth { x_px: 3.1, y_px: 3.3, flux_dn: m.sensor.flux_dn(3.0) };
        let mut e = Window::zeros(7);
        m.expected_star_dn(&truth, &mut e);
        let n = 20_000;
        let mut acc = [0.0f64; 49];
        let mut w = Window::zeros(7);
        let mut rng = Pcg64Mcg::new(9);
        for _ in 0..n {
            m.render(&mut rng, &truth, &mut w);
            for (a, d) in acc.iter_mut().zip(w.pixels()) {
                *a += d;
            }
        }
        for (i, (a, star)) in acc.iter().zip(e.pixels()).enumerate() {
            let mean = a / n as f64;
            let expect = star + 56.84 - 0.5;
            let se = (m.sensor.pixel_variance_dn2(*star) / n as f64).sqrt();
            assert!((mean - expect).abs() < 5.0 * se + 0.01, "pixel {i}: {mean} vs {expect}");
        }
    }
}
