//! The window model of the AST-INPE study: a small square of pixels around one star, with the
//! PSF, its pixel sampling and the sensor's photometry and noise. The model is knowledge shared by
//! both sides: the measurement side ([`crate::measure::centroid`], [`crate::measure::crlb`])
//! uses it as what it knows of the optics and the detector; the simulator side
//! ([`crate::sim::window`]) renders windows from it.
//!
//! # Conventions
//! Window-local pixel coordinates, ROS convention (see [`crate::image`]). For the paper's 7x7
//! window the centre pixel is `(3, 3)` and the true centroid is drawn uniformly from
//! `[2.5, 3.5)²` (the paper's "(3,4)" in its 1-based corner convention; errors are unchanged).

use crate::error::{check, Result};
use crate::psf::{validate_psf, AxisProfile, GaussianPsf, Outputs, PixelSampling, Prefix, MAX_WINDOW_PX};
use crate::sensor::SensorModel;
use serde::{Deserialize, Serialize};

/// Everything needed to render a window: geometry, PSF and sampling, sensor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct WindowModel {
    /// Window side, pixels (odd, 5..=31). Default 7.
    pub size_px: usize,
    /// The PSF. Default Gaussian, sigma 0.663 px.
    pub psf: GaussianPsf,
    /// How the PSF becomes pixel values. Default a 10x10 sub-grid.
    pub sampling: PixelSampling,
    /// Photometry and noise.
    pub sensor: SensorModel,
}

impl Default for WindowModel {
    fn default() -> Self {
        WindowModel {
            size_px: 7,
            psf: GaussianPsf::default(),
            sampling: PixelSampling::default(),
            sensor: SensorModel::default(),
        }
    }
}

impl WindowModel {
    /// Reject invalid models, naming the field.
    pub fn validate(&self) -> Result<()> {
        check(
            self.size_px % 2 == 1 && (5..=MAX_WINDOW_PX).contains(&self.size_px),
            "window.size_px",
            self.size_px,
            "odd, 5 to 31",
        )?;
        validate_psf(
            &self.psf,
            self.sampling,
            Prefix { sigma: "window.psf.sigma_px", sub_grid: "window.sampling.sub_grid" },
        )?;
        self.sensor.validate()
    }

    /// Coordinate of the central pixel's centre.
    #[inline]
    pub fn center_px(&self) -> f64 {
        (self.size_px as f64 - 1.0) * 0.5
    }

    /// Column and row profiles of a unit star at `(x_px, y_px)`.
    pub fn profiles(&self, x_px: f64, y_px: f64, px: &mut AxisProfile, py: &mut AxisProfile) {
        self.psf.axis_profile(self.sampling, x_px, self.size_px, Outputs::Values, px);
        self.psf.axis_profile(self.sampling, y_px, self.size_px, Outputs::Values, py);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validate_rejects_even_and_tiny_windows() {
        for size_px in [4, 6, 3, 33] {
            assert!(WindowModel { size_px, ..Default::default() }.validate().is_err());
        }
        assert!(WindowModel::default().validate().is_ok());
    }
}
