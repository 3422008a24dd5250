//! What a star tracker knows about itself: the camera geometry, the PSF (and how it is sampled by
//! the pixels), and the sensor's photometry and noise. The measurement side (detection,
//! centroiding, the Cramér–Rao bound) takes an [`InstrumentModel`]; the simulator's
//! [`crate::sim::frame::FrameModel`] adds what only a renderer needs (exposure, sensor effects,
//! defocus, render size) and hands the instrument part over with
//! [`FrameModel::instrument`](crate::sim::frame::FrameModel::instrument).

use crate::camera::Camera;
use crate::error::Result;
use crate::psf::{validate_psf, GaussianPsf, PixelSampling, Prefix};
use crate::sensor::SensorModel;
use crate::window::WindowModel;
use serde::{Deserialize, Serialize};

/// Camera, PSF, sampling and sensor noise model of a star tracker.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct InstrumentModel {
    /// Camera geometry.
    pub camera: Camera,
    /// PSF (Gaussian, σ 0.663 px by default).
    pub psf: GaussianPsf,
    /// Pixel sampling of the PSF (10x10 sub-grid by default).
    pub sampling: PixelSampling,
    /// Photometry and noise.
    pub sensor: SensorModel,
}

impl InstrumentModel {
    /// Reject invalid models, naming the field (`model.psf.sigma_px`, ...: the key of the
    /// centroider's configuration).
    pub fn validate(&self) -> Result<()> {
        self.validate_as(Prefix { sigma: "model.psf.sigma_px", sub_grid: "model.sampling.sub_grid" })
    }

    /// [`InstrumentModel::validate`] with the owner's field names.
    pub(crate) fn validate_as(&self, prefix: Prefix) -> Result<()> {
        self.camera.validate()?;
        self.sensor.validate()?;
        validate_psf(&self.psf, self.sampling, prefix)
    }

    /// The window model of a `size_px` square region of interest with this PSF and sensor.
    pub fn window_model(&self, size_px: usize) -> WindowModel {
        WindowModel { size_px, psf: self.psf, sampling: self.sampling, sensor: self.sensor }
    }
}
