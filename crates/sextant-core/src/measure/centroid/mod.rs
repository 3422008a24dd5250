//! Centroiding algorithms: the six of the AST-INPE study (ALG-1..ALG-6) and Sextant's own.
//!
//! Every algorithm takes a [`Window`] (odd side >= 5, pixel values in DN) whose outer ring holds
//! background only, and returns a [`Centroid`] in window pixel coordinates (ROS convention, see
//! [`crate::window`]) with the brightness `A` used for the magnitude estimate, or a typed
//! [`CentroidFailure`]; never NaN.
//!
//! Common steps (paper §2, §3):
//! 1. `b`, `σ` = mean and sample standard deviation of the outer ring ([`edge_background`]).
//! 2. `I' = I - b` on the *centroid window*: the window without its outer ring (5x5 for 7x7).
//! 3. The algorithm's own weighting of `I'`.
//!
//! | name | paper | weights / method | brightness `A` |
//! |---|---|---|---|
//! | `cog_threshold` | ALG-1 | `I'` where `I > T = b + 3.5σ`, else 0 | thresholded sum |
//! | `cog` | ALG-2 | `I'` | sum of `I'` |
//! | `iwcog` | ALG-3 | `W_i I'`, `W_i = exp(-((u-x_{i-1})² + (v-y_{i-1})²) / 2σ_sh²)`, 10 iterations from the centre | sum of `I'` |
//! | `iwc` | ALG-4 | `|I'|^q` (`q = 2`; optionally `max(I',0)^q`) | sum of `I'` |
//! | `iwc_threshold` | ALG-5 | `(I - b)^q` where `I > T` | thresholded sum |
//! | `gauss_fit` | ALG-6 | noise-weighted Levenberg–Marquardt fit of `b + F·PSF` (4x4 sub-grid) over the whole window | fitted flux |
//! | `fast_gauss` | — | Gauss–Newton on `(x, y, F)` with a Gaussian of effective width `√(σ² + 1/12)` at pixel centres, background from the ring | fitted flux |
//!
//! `docs/algorithms.md` documents each algorithm, its sources and the choices made where the
//! paper is silent.

use crate::error::{Error, Result};
use crate::image::Window;
use crate::measure::background::{edge_background, EdgeBackground};
use crate::psf::{AxisProfile, GaussianPsf, Outputs, PixelSampling, MAX_WINDOW_PX};
use crate::sensor::SensorModel;
use crate::window::WindowModel;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Stable algorithm names (CLI flags, parameters, CSV, messages).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum AlgorithmId {
    /// ALG-1: thresholded centre of gravity.
    CogThreshold,
    /// ALG-2: centre of gravity over the whole centroid window.
    Cog,
    /// ALG-3: iteratively weighted centre of gravity.
    Iwcog,
    /// ALG-4: intensity-weighted centroid, weights `I'^q`.
    Iwc,
    /// ALG-5: ALG-4 with ALG-1's threshold.
    IwcThreshold,
    /// ALG-6: Gaussian least-squares shape fit.
    GaussFit,
    /// Beyond the paper: reduced Gaussian fit at a tenth of ALG-6's cost.
    FastGauss,
}

impl AlgorithmId {
    /// Every algorithm, in the paper's order then Sextant's own (what `all` selects).
    pub const ALL: [AlgorithmId; 7] = [
        AlgorithmId::CogThreshold,
        AlgorithmId::Cog,
        AlgorithmId::Iwcog,
        AlgorithmId::Iwc,
        AlgorithmId::IwcThreshold,
        AlgorithmId::GaussFit,
        AlgorithmId::FastGauss,
    ];

    /// The stable name.
    pub const fn name(self) -> &'static str {
        match self {
            AlgorithmId::CogThreshold => "cog_threshold",
            AlgorithmId::Cog => "cog",
            AlgorithmId::Iwcog => "iwcog",
            AlgorithmId::Iwc => "iwc",
            AlgorithmId::IwcThreshold => "iwc_threshold",
            AlgorithmId::GaussFit => "gauss_fit",
            AlgorithmId::FastGauss => "fast_gauss",
        }
    }

    /// The paper's label (`ALG-1` ... `ALG-6`), `None` for algorithms beyond the paper.
    pub const fn paper_label(self) -> Option<&'static str> {
        match self {
            AlgorithmId::CogThreshold => Some("ALG-1"),
            AlgorithmId::Cog => Some("ALG-2"),
            AlgorithmId::Iwcog => Some("ALG-3"),
            AlgorithmId::Iwc => Some("ALG-4"),
            AlgorithmId::IwcThreshold => Some("ALG-5"),
            AlgorithmId::GaussFit => Some("ALG-6"),
            AlgorithmId::FastGauss => None,
        }
    }

    /// Comma-separated list of valid names.
    pub fn valid_names() -> String {
        Self::ALL.iter().map(|a| a.name()).collect::<Vec<_>>().join(", ")
    }

    /// Parse a list such as `cog,gauss_fit` or `all` (also accepts paper labels `ALG-3`).
    pub fn parse_list(s: &str) -> Result<Vec<AlgorithmId>> {
        let mut out = Vec::new();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            if part.eq_ignore_ascii_case("all") {
                for a in Self::ALL {
                    if !out.contains(&a) {
                        out.push(a);
                    }
                }
            } else {
                let a: AlgorithmId = part.parse()?;
                if !out.contains(&a) {
                    out.push(a);
                }
            }
        }
        if out.is_empty() {
            return Err(Error::UnknownAlgorithm { name: s.to_string(), valid: Self::valid_names() });
        }
        Ok(out)
    }
}

impl fmt::Display for AlgorithmId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for AlgorithmId {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|a| a.name().eq_ignore_ascii_case(s) || a.paper_label().is_some_and(|l| l.eq_ignore_ascii_case(s)))
            .ok_or_else(|| Error::UnknownAlgorithm { name: s.to_string(), valid: Self::valid_names() })
    }
}

/// Which pixels the shape fit uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum FitRegion {
    /// The whole window, edge ring included (the ring pins the background). Default.
    Window,
    /// The centroid window only (window without its outer ring).
    CentroidWindow,
}

/// ALG-6 settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct GaussFitConfig {
    /// Sub-grid of the model per pixel (paper: 4).
    pub sub_grid: u32,
    /// Free the PSF width as a fifth parameter. Default false (fixed at the known PSF).
    pub fit_sigma: bool,
    /// Weight residuals by the inverse pixel variance of the current model. Default true.
    pub weighted: bool,
    /// Pixels used. Default the whole window.
    pub region: FitRegion,
    /// Iteration cap. Default 30.
    pub max_iterations: u32,
    /// Converged when both position steps are below this, pixels. Default 1e-5.
    pub tolerance_px: f64,
}

impl Default for GaussFitConfig {
    fn default() -> Self {
        GaussFitConfig {
            sub_grid: 4,
            fit_sigma: false,
            weighted: true,
            region: FitRegion::Window,
            max_iterations: 30,
            tolerance_px: 1e-5,
        }
    }
}

/// Settings of every algorithm, plus what they may know of the sensor (PSF width, noise,
/// saturation level) — a flight tracker knows its own calibration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct CentroidConfig {
    /// Threshold `T = b + k σ` of ALG-1 and ALG-5; paper 3.5.
    pub threshold_k_sigma: f64,
    /// ALG-3 weight width σ_sh, pixels; paper 0.7.
    pub iwcog_sigma_px: f64,
    /// ALG-3 iterations; paper 10.
    pub iwcog_iterations: u32,
    /// ALG-4/5 exponent q; paper 2.
    pub iwc_q: f64,
    /// ALG-4: use `max(I', 0)^q` instead of `|I'|^q`. Default false (the paper's formula).
    pub iwc_clamp_negative: bool,
    /// ALG-6 settings.
    pub gauss_fit: GaussFitConfig,
    /// `fast_gauss` Gauss–Newton steps (it stops early below 1e-4 px); windows with saturated
    /// pixels take two more, stars near the detection limit one more. Default 1.
    pub fast_gauss_iterations: u32,
    /// Known PSF width, pixels (ALG-6 and `fast_gauss`).
    pub psf_sigma_px: f64,
    /// Known sensor photometry and noise (fit weights, saturation).
    pub sensor: SensorModel,
}

impl Default for CentroidConfig {
    fn default() -> Self {
        Self::for_model(&WindowModel::default())
    }
}

impl CentroidConfig {
    /// Paper settings, with the sensor knowledge taken from `model`.
    pub fn for_model(model: &WindowModel) -> Self {
        CentroidConfig {
            threshold_k_sigma: 3.5,
            iwcog_sigma_px: 0.7,
            iwcog_iterations: 10,
            iwc_q: 2.0,
            iwc_clamp_negative: false,
            gauss_fit: GaussFitConfig::default(),
            fast_gauss_iterations: 1,
            psf_sigma_px: model.psf.sigma_px,
            sensor: model.sensor,
        }
    }

    /// Reject out-of-range settings, naming the field.
    pub fn validate(&self) -> Result<()> {
        use crate::error::check;
        check(self.threshold_k_sigma.is_finite(), "centroid.threshold_k_sigma", self.threshold_k_sigma, "finite")?;
        check(
            self.iwcog_sigma_px.is_finite() && self.iwcog_sigma_px > 0.0,
            "centroid.iwcog_sigma_px",
            self.iwcog_sigma_px,
            "finite, > 0",
        )?;
        check(
            (1..=1000).contains(&self.iwcog_iterations),
            "centroid.iwcog_iterations",
            self.iwcog_iterations,
            "1 to 1000",
        )?;
        check(self.iwc_q.is_finite() && self.iwc_q > 0.0, "centroid.iwc_q", self.iwc_q, "finite, > 0")?;
        check(
            (1..=100).contains(&self.gauss_fit.sub_grid),
            "centroid.gauss_fit.sub_grid",
            self.gauss_fit.sub_grid,
            "1 to 100",
        )?;
        check(
            (1..=1000).contains(&self.gauss_fit.max_iterations),
            "centroid.gauss_fit.max_iterations",
            self.gauss_fit.max_iterations,
            "1 to 1000",
        )?;
        check(
            self.gauss_fit.tolerance_px.is_finite() && self.gauss_fit.tolerance_px > 0.0,
            "centroid.gauss_fit.tolerance_px",
            self.gauss_fit.tolerance_px,
            "finite, > 0",
        )?;
        check(
            (1..=100).contains(&self.fast_gauss_iterations),
            "centroid.fast_gauss_iterations",
            self.fast_gauss_iterations,
            "1 to 100",
        )?;
        check(
            self.psf_sigma_px.is_finite() && self.psf_sigma_px > 0.05,
            "centroid.psf_sigma_px",
            self.psf_sigma_px,
            "finite, > 0.05",
        )?;
        self.sensor.validate()
    }
}

/// A measured centroid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Centroid {
    /// Column coordinate, window pixels.
    pub x_px: f64,
    /// Row coordinate, window pixels.
    pub y_px: f64,
    /// Brightness `A` for the magnitude estimate, DN (see the module table).
    pub flux_dn: f64,
    /// Iterations used (1 for closed-form algorithms).
    pub iterations: u32,
}

/// Why an algorithm gave no centroid. Counted and reported by the Monte Carlo.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CentroidFailure {
    /// The window is unusable: even or smaller than 5 px, or holds a non-finite value.
    InvalidWindow,
    /// No pixel of the centroid window is above the threshold.
    NoPixelAboveThreshold {
        /// The threshold, DN.
        threshold_dn: f64,
    },
    /// The brightness (or the weight sum) is not positive.
    NonPositiveFlux {
        /// The value found, DN.
        flux_dn: f64,
    },
    /// A fit left the window, lost its flux or went non-finite.
    FitDiverged {
        /// Iteration at which it happened.
        iteration: u32,
    },
    /// A fit did not meet its tolerance within its iteration cap.
    FitNotConverged {
        /// Iterations run.
        iterations: u32,
    },
}

impl CentroidFailure {
    /// Short stable name of the failure kind (CSV, logs).
    pub const fn kind(&self) -> &'static str {
        match self {
            CentroidFailure::InvalidWindow => "invalid_window",
            CentroidFailure::NoPixelAboveThreshold { .. } => "no_pixel_above_threshold",
            CentroidFailure::NonPositiveFlux { .. } => "non_positive_flux",
            CentroidFailure::FitDiverged { .. } => "fit_diverged",
            CentroidFailure::FitNotConverged { .. } => "fit_not_converged",
        }
    }

    /// Every kind, in a fixed order.
    pub const KINDS: [&'static str; 5] =
        ["invalid_window", "no_pixel_above_threshold", "non_positive_flux", "fit_diverged", "fit_not_converged"];

    /// Index of this kind in [`Self::KINDS`].
    pub const fn kind_index(&self) -> usize {
        match self {
            CentroidFailure::InvalidWindow => 0,
            CentroidFailure::NoPixelAboveThreshold { .. } => 1,
            CentroidFailure::NonPositiveFlux { .. } => 2,
            CentroidFailure::FitDiverged { .. } => 3,
            CentroidFailure::FitNotConverged { .. } => 4,
        }
    }
}

impl fmt::Display for CentroidFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CentroidFailure::InvalidWindow => {
                write!(f, "invalid window (needs an odd side >= 5 and finite pixel values)")
            }
            CentroidFailure::NoPixelAboveThreshold { threshold_dn } => {
                write!(f, "no pixel above the threshold {threshold_dn:.2} DN")
            }
            CentroidFailure::NonPositiveFlux { flux_dn } => {
                write!(f, "non-positive brightness {flux_dn:.3} DN")
            }
            CentroidFailure::FitDiverged { iteration } => write!(f, "fit diverged at iteration {iteration}"),
            CentroidFailure::FitNotConverged { iterations } => {
                write!(f, "fit did not converge in {iterations} iterations")
            }
        }
    }
}

impl std::error::Error for CentroidFailure {}

/// Outcome of one algorithm on one window.
pub type CentroidResult = std::result::Result<Centroid, CentroidFailure>;

/// Run `algorithm` on `window`.
pub fn centroid(algorithm: AlgorithmId, window: &Window, cfg: &CentroidConfig) -> CentroidResult {
    check_window(window)?;
    let bg = edge_background(window);
    centroid_with_background(algorithm, window, &bg, cfg)
}

/// Reject windows no algorithm can use.
pub fn check_window(window: &Window) -> std::result::Result<(), CentroidFailure> {
    let n = window.size();
    if n < 5 || n % 2 == 0 || n > MAX_WINDOW_PX {
        return Err(CentroidFailure::InvalidWindow);
    }
    // `d * 0.0` is 0 for a finite value and NaN for NaN or ±inf, so the sum is finite exactly when
    // every pixel is; four lanes keep the adds independent (this runs before every algorithm).
    let mut lanes = [0.0f64; 4];
    let chunks = window.pixels().chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            lanes[k] += c[k] * 0.0;
        }
    }
    let tail: f64 = rest.iter().map(|d| d * 0.0).sum();
    if !((lanes[0] + lanes[1]) + (lanes[2] + lanes[3]) + tail).is_finite() {
        return Err(CentroidFailure::InvalidWindow);
    }
    Ok(())
}

/// Run `algorithm` with a background already estimated (and a window already checked with
/// [`check_window`]); lets a caller running several algorithms on one window share the work.
pub fn centroid_with_background(
    algorithm: AlgorithmId,
    window: &Window,
    bg: &EdgeBackground,
    cfg: &CentroidConfig,
) -> CentroidResult {
    let m = window.size().saturating_sub(2);
    let t = bg.threshold_dn(cfg.threshold_k_sigma);
    match algorithm {
        AlgorithmId::CogThreshold => with_m!(m, weighted_cog(window, bg, Some(t), 1.0, false)),
        AlgorithmId::Cog => with_m!(m, weighted_cog(window, bg, None, 1.0, false)),
        AlgorithmId::Iwcog => with_m!(m, iwcog(window, bg, cfg)),
        AlgorithmId::Iwc => with_m!(m, weighted_cog(window, bg, None, cfg.iwc_q, cfg.iwc_clamp_negative)),
        AlgorithmId::IwcThreshold => with_m!(m, weighted_cog(window, bg, Some(t), cfg.iwc_q, false)),
        AlgorithmId::GaussFit => gauss_fit(window, bg, cfg),
        AlgorithmId::FastGauss => with_m!(m, fast_gauss(window, bg, cfg)),
    }
}

/// Call `f::<M>(args)` for the centroid-window side `m` (odd, 3..=29, as [`check_window`]
/// guarantees). Each algorithm is compiled for every size, so its loops have constant bounds:
/// fully unrolled, no bounds checks. That made ALG-3 and `fast_gauss` several times faster than a
/// runtime-sized loop.
macro_rules! with_m {
    ($m:expr, $f:ident ( $($arg:expr),* )) => {
        match $m {
            3 => $f::<3>($($arg),*),
            5 => $f::<5>($($arg),*),
            7 => $f::<7>($($arg),*),
            9 => $f::<9>($($arg),*),
            11 => $f::<11>($($arg),*),
            13 => $f::<13>($($arg),*),
            15 => $f::<15>($($arg),*),
            17 => $f::<17>($($arg),*),
            19 => $f::<19>($($arg),*),
            21 => $f::<21>($($arg),*),
            23 => $f::<23>($($arg),*),
            25 => $f::<25>($($arg),*),
            27 => $f::<27>($($arg),*),
            29 => $f::<29>($($arg),*),
            _ => Err(CentroidFailure::InvalidWindow),
        }
    };
}
use with_m;

/// The centroid window (the window without its outer ring) as a fixed-size array, `[v][u]`,
/// with pixel `[v][u]` at window coordinates `(u + 1, v + 1)`.
#[inline(always)]
pub(super) fn inner<const M: usize>(w: &Window) -> [[f64; M]; M] {
    let n = w.size();
    let px = w.pixels();
    let mut out = [[0.0; M]; M];
    for (v, row) in out.iter_mut().enumerate() {
        let start = (v + 1) * n + 1;
        row.copy_from_slice(&px[start..start + M]);
    }
    out
}

mod fast_gauss;
mod gauss_fit;
mod iwcog;
mod ldl3;
mod moments;
mod profile;
#[cfg(test)]
mod tests;

use fast_gauss::*;
use gauss_fit::*;
use iwcog::*;
use ldl3::*;
use moments::*;
use profile::*;
