//! The centroid error model of every algorithm: how much larger than the Cramér–Rao bound its
//! errors really are.
//!
//! # Why
//! The detector's position covariance starts from the Cramér–Rao bound of the window model at
//! the measured position and flux ([`crate::measure::crlb::fisher_information`]). Only a
//! near-efficient estimator (the Gaussian fits) reaches it; the centres of gravity are noisier
//! (they weight pixels by signal, not by information) and biased (the pixel-phase S-curve of a
//! truncated window, the flux lost below a threshold), so a filter fed the bound would trust them
//! up to 20 times too much.
//!
//! # Model
//! For algorithm `a` and a star measured at signal-to-noise ratio `s` ([`snr`]), the covariance
//! is `k_a(s) · C_CRLB`: the bound at the estimate scaled by the algorithm's **inflation**
//! `k_a(s) = E[eᵀ C_CRLB⁻¹ e] / 2`, the mean normalised squared error of its 2-D centroid error
//! `e` over the window model's Monte Carlo (uniform sub-pixel phase, shot and read noise, 10-bit
//! ADC), halved. Scaled so, the mean 2-D NEES of the algorithm's stars is 2 by construction: the
//! bias (S-curve, threshold) is carried in the covariance as the mean square it adds over the
//! sub-pixel phase, which is random from star to star. `k` is interpolated linearly in
//! `(ln s, ln k)` between the calibrated signal-to-noise ratios and held constant beyond them.
//!
//! The table is [`SHIPPED_CSV`] (`error_model.csv` beside this file), written by
//! `sextant montecarlo --error-model crates/sextant-core/src/measure/error_model.csv --mags 0:8:0.2`
//! (10,000 windows per magnitude, seed 1, the default window model: docs/error-model.md; a test
//! in [`crate::montecarlo`] recomputes three magnitudes and compares). It holds one row per (algorithm, magnitude)
//! with the geometric mean signal-to-noise ratio the algorithm measured there; magnitudes where
//! fewer than 20 % of the windows gave a centroid, or where saturation made the measured ratio
//! stop growing, are left out.
//!
//! The inflation is a property of the algorithm on the default PSF (σ = 0.663 px) and sampling;
//! for a camera with another PSF width it is an approximation (the S-curve's amplitude depends on
//! the width). Frames whose PSF differs should be re-calibrated (`sextant montecarlo --error-model FILE --psf-sigma S`; the detector reads the
//! shipped table only).

use crate::error::{Error, Result};
use crate::measure::centroid::AlgorithmId;
use crate::sensor::SensorModel;
use std::sync::OnceLock;

/// The calibrated table compiled into the library.
pub const SHIPPED_CSV: &str = include_str!("error_model.csv");

/// How the detector's position covariance is made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum CovarianceModel {
    /// The Cramér–Rao bound scaled by the algorithm's calibrated inflation (this module).
    #[default]
    Calibrated,
    /// The Cramér–Rao bound alone (honest only for the Gaussian fits).
    CramerRao,
}

/// One calibrated point of an algorithm's inflation curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InflationPoint {
    /// Signal-to-noise ratio ([`snr`]) the algorithm measured, geometric mean over the windows.
    pub snr: f64,
    /// Mean 2-D NEES against the bound, halved (>= 0).
    pub inflation: f64,
}

/// Inflation curves per algorithm.
#[derive(Clone, Debug, PartialEq)]
pub struct ErrorModel {
    curves: Vec<(AlgorithmId, Vec<InflationPoint>)>,
}

/// The signal-to-noise ratio of a star of `flux_dn` measured with the detector's formula
/// `F / sqrt(F/g + A·v₀)`: `A = 4π(σ² + 1/12)` the PSF's noise-equivalent area, `v₀` the pixel
/// variance without star signal. Non-positive flux gives 0.
pub fn snr(flux_dn: f64, sensor: &SensorModel, psf_sigma_px: f64) -> f64 {
    if flux_dn.is_nan() || flux_dn <= 0.0 {
        return 0.0;
    }
    let nea = 4.0 * std::f64::consts::PI * (psf_sigma_px.powi(2) + 1.0 / 12.0);
    flux_dn / (flux_dn / sensor.gain_e_per_dn + nea * sensor.pixel_variance_dn2(0.0)).sqrt()
}

impl ErrorModel {
    /// The table compiled into the library (parsed once).
    pub fn shipped() -> &'static ErrorModel {
        static MODEL: OnceLock<ErrorModel> = OnceLock::new();
        MODEL.get_or_init(|| {
            // A unit test parses the shipped file; a broken one cannot reach a release.
            ErrorModel::parse(SHIPPED_CSV).unwrap_or(ErrorModel { curves: Vec::new() })
        })
    }

    /// Parse the CSV written by `sextant error-model`: `#` comment lines, a header naming at
    /// least `algorithm`, `snr` and `inflation`, then rows in increasing `snr` per algorithm.
    pub fn parse(csv: &str) -> Result<ErrorModel> {
        let bad = |line: usize, what: String| Error::InvalidConfig {
            field: "error model",
            value: format!("line {line}: {what}"),
            expected: "the CSV of `sextant error-model` (algorithm, snr, inflation; snr increasing per algorithm)",
        };
        let mut lines = csv.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
        let (hl, header) = lines.next().ok_or_else(|| bad(0, "no header".into()))?;
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        let col =
            |name: &str| cols.iter().position(|c| *c == name).ok_or_else(|| bad(hl + 1, format!("no `{name}` column")));
        let (ia, is, ik) = (col("algorithm")?, col("snr")?, col("inflation")?);
        let mut curves: Vec<(AlgorithmId, Vec<InflationPoint>)> = Vec::new();
        for (i, line) in lines {
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            let get = |k: usize| f.get(k).copied().ok_or_else(|| bad(i + 1, format!("{} fields", f.len())));
            let name = get(ia)?;
            let alg = AlgorithmId::ALL
                .into_iter()
                .find(|a| a.name() == name)
                .ok_or_else(|| bad(i + 1, format!("unknown algorithm `{name}`")))?;
            let num = |k: usize| -> Result<f64> {
                let s = get(k)?;
                s.parse::<f64>().map_err(|_| bad(i + 1, format!("`{s}` is not a number")))
            };
            let (s, k) = (num(is)?, num(ik)?);
            if !(s.is_finite() && s > 0.0 && k.is_finite() && k > 0.0) {
                return Err(bad(i + 1, format!("snr {s}, inflation {k}: both must be finite and > 0")));
            }
            let pos = match curves.iter().position(|(a, _)| *a == alg) {
                Some(p) => p,
                None => {
                    curves.push((alg, Vec::new()));
                    curves.len() - 1
                }
            };
            let curve = &mut curves[pos].1;
            if curve.last().is_some_and(|p| p.snr >= s) {
                return Err(bad(i + 1, format!("snr {s} of {name} does not increase")));
            }
            curve.push(InflationPoint { snr: s, inflation: k });
        }
        Ok(ErrorModel { curves })
    }

    /// The calibrated points of `algorithm` (empty when the table has none).
    pub fn curve(&self, algorithm: AlgorithmId) -> &[InflationPoint] {
        self.curves.iter().find(|(a, _)| *a == algorithm).map(|(_, c)| c.as_slice()).unwrap_or(&[])
    }

    /// The inflation of `algorithm` at signal-to-noise ratio `snr`: 1 when the table has no
    /// curve for it or `snr` is not a positive number.
    pub fn inflation(&self, algorithm: AlgorithmId, snr: f64) -> f64 {
        let c = self.curve(algorithm);
        if c.is_empty() || snr.is_nan() || snr <= 0.0 {
            return 1.0;
        }
        let (first, last) = (c[0], c[c.len() - 1]);
        if snr <= first.snr {
            return first.inflation;
        }
        if snr >= last.snr {
            return last.inflation;
        }
        let j = c.partition_point(|p| p.snr <= snr);
        let (a, b) = (c[j - 1], c[j]);
        let t = (snr.ln() - a.snr.ln()) / (b.snr.ln() - a.snr.ln());
        (a.inflation.ln() + t * (b.inflation.ln() - a.inflation.ln())).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_table_parses_and_covers_every_algorithm() {
        let m = ErrorModel::parse(SHIPPED_CSV).expect("the shipped table parses");
        for a in AlgorithmId::ALL {
            let c = m.curve(a);
            assert!(c.len() >= 20, "{}: {} points", a.name(), c.len());
            // Below 1 only where the bound itself is pessimistic: at faint stars, computed at a
            // thresholded algorithm's low flux estimate.
            assert!(c.iter().all(|p| p.inflation > 0.3), "{}: {c:?}", a.name());
        }
        // The Gaussian fit is efficient wherever the star is well measured (SNR 10 to 500).
        for p in m.curve(AlgorithmId::GaussFit).iter().filter(|p| (10.0..500.0).contains(&p.snr)) {
            assert!((0.9..1.15).contains(&p.inflation), "{p:?}");
        }
        // The centres of gravity are not: their S-curve bias makes bright stars far worse than the bound.
        assert!(m.inflation(AlgorithmId::Iwcog, 300.0) > 30.0);
        assert_eq!(ErrorModel::shipped(), &m);
    }

    #[test]
    fn inflation_interpolates_in_logs_and_holds_beyond_the_ends() {
        let m = ErrorModel::parse("# test\nalgorithm,snr,inflation\ncog,10,2\ncog,1000,8\n").unwrap();
        assert_eq!(m.inflation(AlgorithmId::Cog, 1.0), 2.0);
        assert_eq!(m.inflation(AlgorithmId::Cog, 1e6), 8.0);
        assert!((m.inflation(AlgorithmId::Cog, 100.0) - 4.0).abs() < 1e-12);
        assert_eq!(m.inflation(AlgorithmId::GaussFit, 100.0), 1.0, "no curve: the bound alone");
        assert_eq!(m.inflation(AlgorithmId::Cog, f64::NAN), 1.0);
    }

    #[test]
    fn malformed_tables_are_refused_with_the_line() {
        for (csv, needle) in [
            ("", "no header"),
            ("algorithm,snr\n", "no `inflation` column"),
            ("algorithm,snr,inflation\nnope,1,1\n", "line 2: unknown algorithm `nope`"),
            ("algorithm,snr,inflation\ncog,x,1\n", "`x` is not a number"),
            ("algorithm,snr,inflation\ncog,5,1\ncog,4,1\n", "does not increase"),
            ("algorithm,snr,inflation\ncog,5,-1\n", "must be finite and > 0"),
            ("algorithm,snr,inflation\ncog,5\n", "2 fields"),
        ] {
            let e = ErrorModel::parse(csv).unwrap_err().to_string();
            assert!(e.contains(needle), "{csv:?}: {e}");
        }
    }

    #[test]
    fn snr_is_the_detector_formula() {
        let s = SensorModel::default();
        assert_eq!(snr(0.0, &s, 0.663), 0.0);
        assert_eq!(snr(f64::NAN, &s, 0.663), 0.0);
        let f = 1.0e4;
        let nea = 4.0 * std::f64::consts::PI * (0.663f64.powi(2) + 1.0 / 12.0);
        let want = f / (f / s.gain_e_per_dn + nea * s.pixel_variance_dn2(0.0)).sqrt();
        assert_eq!(snr(f, &s, 0.663), want);
    }
}
