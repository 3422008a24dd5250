//! Photometry and detector noise: from a star's magnitude to digital numbers (DN).
//!
//! # Model (defaults from the AST-INPE study; `docs/model.md` gives the reasoning)
//! - Star signal `A = a_ref_dn * 10^(-0.4 m)` DN summed over the star, `gain_e_per_dn` electrons per
//!   DN; the star's electrons in each pixel are Poisson (shot noise).
//! - Background `background_dn` added as a constant offset; optionally with its own shot noise.
//! - Read noise: zero-mean Gaussian of `read_noise_e` electrons rms per pixel.
//! - ADC: `DN = floor(electrons / gain_e_per_dn)`, clamped to `[0, 2^adc_bits - 1]`. The floor
//!   lowers every pixel by 0.5 DN on average (absorbed by any background estimate) and adds
//!   1/12 DN² of quantisation variance.

use crate::error::{check, Result};
use serde::{Deserialize, Serialize};

/// Photometric and noise parameters of the detector.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct SensorModel {
    /// Total signal of a magnitude-0 star for the exposure, DN. Default 10,046.34.
    pub a_ref_dn: f64,
    /// Electrons per DN. Default 100.
    pub gain_e_per_dn: f64,
    /// Background level added to every pixel, DN. Default 56.84.
    pub background_dn: f64,
    /// Draw Poisson noise on the background electrons too. Default false (the paper's model).
    /// Full frames draw it with the read noise as one normal where that is as good
    /// (`sim::frame`, "Model").
    pub background_shot_noise: bool,
    /// Draw Poisson noise on the star electrons. Default true.
    pub star_shot_noise: bool,
    /// Read noise, electrons rms per pixel (0 disables). Default 108.
    pub read_noise_e: f64,
    /// ADC resolution, bits (1..=16). Default 10.
    pub adc_bits: u32,
}

impl Default for SensorModel {
    fn default() -> Self {
        SensorModel {
            a_ref_dn: 10_046.34,
            gain_e_per_dn: 100.0,
            background_dn: 56.84,
            background_shot_noise: false,
            star_shot_noise: true,
            read_noise_e: 108.0,
            adc_bits: 10,
        }
    }
}

impl SensorModel {
    /// Reject non-physical values with the field named.
    pub fn validate(&self) -> Result<()> {
        check(self.a_ref_dn.is_finite() && self.a_ref_dn > 0.0, "sensor.a_ref_dn", self.a_ref_dn, "finite, > 0")?;
        check(
            self.gain_e_per_dn.is_finite() && self.gain_e_per_dn > 0.0,
            "sensor.gain_e_per_dn",
            self.gain_e_per_dn,
            "finite, > 0",
        )?;
        check(
            self.background_dn.is_finite() && self.background_dn >= 0.0,
            "sensor.background_dn",
            self.background_dn,
            "finite, >= 0",
        )?;
        check(
            self.read_noise_e.is_finite() && self.read_noise_e >= 0.0,
            "sensor.read_noise_e",
            self.read_noise_e,
            "finite, >= 0",
        )?;
        check((1..=16).contains(&self.adc_bits), "sensor.adc_bits", self.adc_bits, "1 to 16")?;
        Ok(())
    }

    /// Total star signal for a Johnson V magnitude, DN.
    #[inline]
    pub fn flux_dn(&self, magnitude: f64) -> f64 {
        self.a_ref_dn * 10f64.powf(-0.4 * magnitude)
    }

    /// Magnitude from a total signal in DN; `None` unless `flux_dn > 0`.
    #[inline]
    pub fn magnitude(&self, flux_dn: f64) -> Option<f64> {
        (flux_dn > 0.0 && flux_dn.is_finite()).then(|| -2.5 * (flux_dn / self.a_ref_dn).log10())
    }

    /// Largest ADC output, DN (1023 for 10 bits).
    #[inline]
    pub fn adc_max_dn(&self) -> f64 {
        f64::from((1u32 << self.adc_bits) - 1)
    }

    /// Read noise in DN rms.
    #[inline]
    pub fn read_noise_dn(&self) -> f64 {
        self.read_noise_e / self.gain_e_per_dn
    }

    /// The ADC: electrons to DN (floor, then clamp to the output range).
    ///
    /// For the non-negative values that survive the clamp, floor is truncation, which compiles to
    /// one conversion instruction (`f64::floor` is a library call on baseline x86-64).
    #[inline]
    pub fn digitize(&self, electrons: f64) -> f64 {
        let dn = electrons / self.gain_e_per_dn;
        let max = self.adc_max_dn();
        if dn >= max {
            max
        } else if dn > 0.0 {
            (dn as u32) as f64
        } else {
            0.0 // negative, or NaN
        }
    }

    /// Variance of a pixel's DN value whose mean star signal is `star_dn`, in DN²: star shot
    /// noise, background shot noise, read noise and 1/12 DN² of quantisation. This is the noise
    /// model behind the Cramér–Rao bound and the weights of the fits.
    #[inline]
    pub fn pixel_variance_dn2(&self, star_dn: f64) -> f64 {
        let mut v = self.read_noise_dn().powi(2) + 1.0 / 12.0;
        if self.star_shot_noise {
            v += star_dn.max(0.0) / self.gain_e_per_dn;
        }
        if self.background_shot_noise {
            v += self.background_dn / self.gain_e_per_dn;
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adc_floors_and_clamps() {
        let s = SensorModel::default();
        assert_eq!(s.adc_max_dn(), 1023.0);
        assert_eq!(s.digitize(-250.0), 0.0);
        assert_eq!(s.digitize(0.0), 0.0);
        assert_eq!(s.digitize(99.999), 0.0);
        assert_eq!(s.digitize(100.0), 1.0);
        assert_eq!(s.digitize(5_684.0), 56.0);
        assert_eq!(s.digitize(102_299.0), 1022.0);
        assert_eq!(s.digitize(102_300.0), 1023.0);
        assert_eq!(s.digitize(1.0e9), 1023.0);
        assert_eq!(s.digitize(f64::NAN), 0.0);
        assert_eq!(s.digitize(f64::INFINITY), 1023.0);
        // Truncation equals floor wherever the value is not clamped.
        for e in [0.5, 99.0, 100.0, 150.0, 4_321.7, 102_299.999] {
            assert_eq!(s.digitize(e), (e / 100.0f64).floor(), "{e}");
        }
        let s12 = SensorModel { adc_bits: 12, ..s };
        assert_eq!(s12.digitize(1.0e9), 4095.0);
    }

    #[test]
    fn magnitudes_round_trip() {
        let s = SensorModel::default();
        assert!((s.flux_dn(0.0) - 10_046.34).abs() < 1e-9);
        assert!((s.flux_dn(5.0) - 100.4634).abs() < 1e-9);
        for m in [-1.0, 0.0, 2.5, 7.0] {
            assert!((s.magnitude(s.flux_dn(m)).unwrap() - m).abs() < 1e-12);
        }
        assert_eq!(s.magnitude(0.0), None);
        assert_eq!(s.magnitude(-3.0), None);
        assert_eq!(s.magnitude(f64::NAN), None);
    }

    #[test]
    fn validate_names_the_field() {
        let bad = SensorModel { adc_bits: 0, ..Default::default() };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("sensor.adc_bits") && e.contains("1 to 16"), "{e}");
        let bad = SensorModel { read_noise_e: f64::NAN, ..Default::default() };
        assert!(bad.validate().is_err());
        assert!(SensorModel::default().validate().is_ok());
    }
}
