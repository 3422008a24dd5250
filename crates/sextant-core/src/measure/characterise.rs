//! An instrument model for a frame from an unknown camera (a photograph, a bench camera without
//! a model): what the detector needs, estimated from the frame itself.
//!
//! - **Noise**: the background map's median sigma (the tiles' sigma-clipped scatter) becomes the
//!   read noise at a gain of 1 e⁻/DN; star shot noise is left out (without a gain it cannot be
//!   known). Covariances are therefore read-noise Cramér–Rao bounds: optimistic for bright stars.
//! - **Saturation**: the ADC range of the file's bit depth (255 for 8-bit, 65535 for 16-bit),
//!   or of a smaller depth when the frame's largest value is a plateau at `2^k − 1`
//!   ([`effective_bits`]: a 10-bit sensor stored in 16-bit PNGs saturates at 1023).
//! - **PSF**: σ from the second moments of the brightest isolated, unsaturated peaks (median of
//!   up to 40, background-subtracted, pixels above 3σ of the noise within a 9x9 box, minus the
//!   1/12 px² of pixel sampling), clamped to 0.4..4 px; 1 px when no peak qualifies.
//! - **Photometry**: `a_ref_dn = 1`, so magnitudes are instrumental, `-2.5 log10(flux_dn)`.
//! - **Geometry**: a pinhole with its principal point at the centre and the focal length of the
//!   given horizontal field of view (1 µm pixels; only `f` in pixels matters).
//!
//! The detection settings follow the PSF: a region of interest of about ±2.5σ (7..15 px) and a
//! merged-blob limit scaled with the PSF's area.

use crate::camera::Camera;
use crate::image::Frame;
use crate::instrument::InstrumentModel;
use crate::measure::detect::{estimate_background, DetectionConfig};
use crate::psf::GaussianPsf;
use crate::sensor::SensorModel;

/// The model and detection settings estimated for a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Characterisation {
    /// Camera (from the field of view), PSF and noise as estimated.
    pub model: InstrumentModel,
    /// Detection settings for that PSF.
    pub detection: DetectionConfig,
    /// The background level (median over tiles), DN.
    pub background_dn: f64,
    /// The background noise (median over tiles), DN.
    pub noise_dn: f64,
    /// Peaks the PSF width was measured on.
    pub psf_stars: usize,
}

/// Estimate the model of `frame`, whose DN have `bits` of depth, for a horizontal field of
/// `horizontal_fov_deg`, with `base` detection settings (its algorithm, thresholds).
pub fn characterise(frame: &Frame, bits: u32, horizontal_fov_deg: f64, base: &DetectionConfig) -> Characterisation {
    let bg = estimate_background(frame, base.tile_px);
    let median = |v: &[f64]| {
        let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        s.sort_by(f64::total_cmp);
        s.get(s.len() / 2).copied().unwrap_or(0.0)
    };
    let level = median(&bg.level_dn);
    let noise = median(&bg.sigma_dn).max(0.5);
    let bits = effective_bits(frame, bits);
    let sat = f64::from((1u32 << bits) - 1);
    let (sigma, n) = psf_sigma_px(frame, &bg, sat);
    let pitch_um = 1.0;
    let f_px = 0.5 * frame.width as f64 / (0.5 * horizontal_fov_deg.to_radians()).tan();
    let camera = Camera {
        width_px: frame.width as u32,
        height_px: frame.height as u32,
        focal_length_mm: f_px * pitch_um / 1000.0,
        pixel_pitch_um: pitch_um,
        principal_point_px: None,
        distortion: Default::default(),
    };
    let sensor = SensorModel {
        a_ref_dn: 1.0,
        gain_e_per_dn: 1.0,
        background_dn: level,
        background_shot_noise: false,
        star_shot_noise: false,
        read_noise_e: noise,
        adc_bits: bits,
    };
    let model = InstrumentModel { camera, psf: GaussianPsf { sigma_px: sigma }, sensor, ..InstrumentModel::default() };
    let roi = ((2.0 * (2.5 * sigma).ceil() + 1.0) as usize).clamp(7, 15) | 1;
    let area = (sigma / 0.663).powi(2);
    let detection = DetectionConfig { roi_px: roi, max_blob_px: ((150.0 * area) as usize).max(150), ..*base };
    Characterisation { model, detection, background_dn: level, noise_dn: noise, psf_stars: n }
}

/// The ADC depth of the frame's data: the container's `bits`, unless the frame's largest value
/// is a plateau at `2^k − 1` for a smaller `k ≥ 8` (at least 3 pixels there: a 10- or 12-bit
/// sensor stored in 16-bit words, saturated), then `k`.
pub fn effective_bits(frame: &Frame, bits: u32) -> u32 {
    let bits = bits.clamp(1, 16);
    let Some(&max) = frame.dn.iter().max() else { return bits };
    let k = (u32::from(max) + 1).trailing_zeros();
    let plateau = frame.dn.iter().filter(|&&d| d == max).count() >= 3;
    if (u32::from(max) + 1).is_power_of_two() && (8..bits).contains(&k) && plateau {
        k
    } else {
        bits
    }
}

/// The PSF σ from the brightest isolated unsaturated peaks, and how many were used.
fn psf_sigma_px(frame: &Frame, bg: &crate::measure::detect::BackgroundMap, sat: f64) -> (f64, usize) {
    let (w, h) = (frame.width, frame.height);
    let half = 4usize;
    if w <= 2 * half + 2 || h <= 2 * half + 2 {
        return (1.0, 0);
    }
    let tile = |u: usize, v: usize| (v / bg.tile_px) * bg.tiles_x + u / bg.tile_px;
    let at = |u: usize, v: usize| f64::from(frame.dn[v * w + u]);
    let mut peaks: Vec<(f64, usize, usize)> = Vec::new();
    for v in half..h - half {
        for u in half..w - half {
            let d = at(u, v);
            let t = tile(u, v);
            if d - bg.level_dn[t] < 20.0 * bg.sigma_dn[t].max(0.5) || d >= sat * 0.9 {
                continue;
            }
            let mut is_max = true;
            'n: for dv in 0..3 {
                for du in 0..3 {
                    if (du, dv) != (1, 1) && at(u + du - 1, v + dv - 1) >= d {
                        is_max = false;
                        break 'n;
                    }
                }
            }
            if is_max {
                peaks.push((d - bg.level_dn[t], u, v));
            }
        }
    }
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut sigmas = Vec::new();
    for &(_, u, v) in &peaks {
        if sigmas.len() >= 40 {
            break;
        }
        let t = tile(u, v);
        let (level, noise) = (bg.level_dn[t], bg.sigma_dn[t].max(0.5));
        let (mut s, mut sx, mut sy, mut sxx, mut syy, mut clipped) = (0.0, 0.0, 0.0, 0.0, 0.0, false);
        for j in v - half..=v + half {
            for i in u - half..=u + half {
                let d = at(i, j);
                clipped |= d >= sat;
                let signal = d - level;
                if signal > 3.0 * noise {
                    let (x, y) = (i as f64 - u as f64, j as f64 - v as f64);
                    s += signal;
                    sx += signal * x;
                    sy += signal * y;
                    sxx += signal * x * x;
                    syy += signal * y * y;
                }
            }
        }
        if clipped || s <= 0.0 {
            continue;
        }
        let (mx, my) = (sx / s, sy / s);
        let var = 0.5 * ((sxx / s - mx * mx) + (syy / s - my * my)) - 1.0 / 12.0;
        if var > 0.0 {
            sigmas.push(var.sqrt());
        }
    }
    if sigmas.is_empty() {
        return (1.0, 0);
    }
    sigmas.sort_by(f64::total_cmp);
    (sigmas[sigmas.len() / 2].clamp(0.4, 4.0), sigmas.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::frame::{FixedPattern, FrameModel, PixelStar};

    /// A frame rendered with a known PSF: the estimate finds its σ (the moments inside 3σ of the
    /// noise see a truncated Gaussian, so the estimate reads a little narrow; 15 % covers it).
    #[test]
    fn the_psf_width_and_noise_of_a_rendered_frame_are_recovered() {
        for sigma in [0.8, 1.5] {
            let mut model = FrameModel::default();
            model.psf.sigma_px = sigma;
            model.render_half_px = 8;
            let mut stars = Vec::new();
            for k in 0..30 {
                let (x, y) = (40.0 + (k % 6) as f64 * 150.0 + 0.37 * k as f64, 60.0 + (k / 6) as f64 * 180.0);
                stars.push(PixelStar { x_px: x, y_px: y, flux_dn: model.sensor.flux_dn(3.0), smear_px: [0.0, 0.0] });
            }
            let frame = model.render(&stars, &FixedPattern::new(&model), 3, 0).unwrap();
            let c = characterise(&frame, 10, 20.0, &DetectionConfig::default());
            assert!(c.psf_stars >= 20, "{c:?}");
            assert!((c.model.psf.sigma_px - sigma).abs() < 0.15 * sigma, "σ {sigma}: {}", c.model.psf.sigma_px);
            let read = model.sensor.read_noise_dn();
            assert!((c.noise_dn - read).abs() < 0.1 * read, "{} vs {read}", c.noise_dn);
            assert!(c.detection.roi_px % 2 == 1 && c.detection.roi_px >= 7);
        }
    }

    /// A 10-bit frame in 16-bit words with a saturated star reads as 10-bit; without a plateau
    /// (nothing saturated) or with a single hot pixel at 1023 it stays at the container's depth.
    #[test]
    fn the_adc_depth_of_a_saturated_frame_is_found() {
        let model = FrameModel::default();
        let star = PixelStar { x_px: 500.3, y_px: 400.6, flux_dn: model.sensor.flux_dn(-0.5), smear_px: [0.0, 0.0] };
        let frame = model.render(&[star], &FixedPattern::new(&model), 1, 0).unwrap();
        assert_eq!(effective_bits(&frame, 16), 10);
        let c = characterise(&frame, 16, 20.0, &DetectionConfig::default());
        assert_eq!(c.model.sensor.adc_bits, 10);
        let faint = model.render(&[], &FixedPattern::new(&model), 1, 0).unwrap();
        assert_eq!(effective_bits(&faint, 16), 16);
        let mut one = faint.clone();
        one.dn[10] = 1023;
        assert_eq!(effective_bits(&one, 16), 16);
        assert_eq!(effective_bits(&Frame { width: 0, height: 0, dn: vec![] }, 8), 8);
    }

    #[test]
    fn a_flat_frame_gives_the_default_width_not_a_panic() {
        let frame = Frame { width: 64, height: 48, dn: vec![100; 64 * 48] };
        let c = characterise(&frame, 8, 10.0, &DetectionConfig::default());
        assert_eq!((c.model.psf.sigma_px, c.psf_stars), (1.0, 0));
        let tiny = Frame { width: 3, height: 3, dn: vec![0; 9] };
        assert_eq!(characterise(&tiny, 8, 10.0, &DetectionConfig::default()).psf_stars, 0);
    }
}
