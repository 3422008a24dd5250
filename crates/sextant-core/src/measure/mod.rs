//! The measurement side: what a star tracker's flight software runs on a frame it reads out.
//! Nothing here imports [`crate::sim`]; it knows the instrument only through
//! [`crate::instrument::InstrumentModel`] (camera, PSF, sensor noise), never the renderer's
//! settings (`measure_code_never_imports_the_simulator` in `tests/integration/layout.rs` checks it).
//!
//! | step | module |
//! |---|---|
//! | background of a window's outer ring | [`background`] |
//! | detection on a frame: background map, thresholds, blobs, flags, regions of interest | [`detect`] |
//! | an instrument model estimated from a frame of an unknown camera | [`characterise`] |
//! | centroiding algorithms (one file per family) | [`centroid`] |
//! | Cramér–Rao bound of a window (the base of every measurement's covariance) | [`crlb`] |
//! | each algorithm's centroid error against the bound, calibrated by Monte Carlo (the detector's covariance) | [`error_model`] |
//! | fits of merged pairs and saturated stars | [`deblend`] |
//! | stars smeared by the body rate: expected smear, streak shapes, the frame's common smear, streak centroids | [`streak`] |
//! | star identification: pattern database, lost in space (known or unknown focal length), tracking, verification | [`identify`] |
//! | camera calibration from identified stars | [`calibrate`] |
//! | attitude from vector pairs (Wahba: SVD, QUEST) with covariance | [`wahba`] |
//! | rolling-shutter compensation: directions brought to the frame's stamp by the rate | [`rolling_shutter`] |
//! | tracking state: the last solution, the rate of the last two, the prior of the next frame | [`tracker`] |
//!
//! [`observe`] chains detection into identification's input.

pub mod background;
pub mod calibrate;
pub mod centroid;
pub mod characterise;
pub mod crlb;
pub mod deblend;
pub mod detect;
pub mod error_model;
pub mod identify;
pub mod rolling_shutter;
pub mod streak;
pub mod tracker;
pub mod wahba;

use crate::image::Frame;
use crate::instrument::InstrumentModel;
use detect::DetectionConfig;
use identify::Observed;

/// Detect and centroid `frame` and return its clean measurements as observations for the
/// identifier (flagged detections are left out).
pub fn observe(frame: &Frame, model: &InstrumentModel, cfg: &DetectionConfig) -> crate::Result<Vec<Observed>> {
    observe_moving(frame, model, cfg, None)
}

/// [`observe`] with the sensor's motion during the exposure when it is known (a gyro, the rate
/// of the previous solutions: [`detect::detect_with_motion`]); without it the detector estimates
/// the smear from the frame's streaks.
pub fn observe_moving(
    frame: &Frame,
    model: &InstrumentModel,
    cfg: &DetectionConfig,
    motion: Option<&streak::Motion>,
) -> crate::Result<Vec<Observed>> {
    let f = model.camera.focal_length_px();
    let (dets, _) = match motion {
        Some(m) => detect::detect_with_motion(frame, model, cfg, m)?,
        None => detect::detect_with_background(frame, model, cfg)?,
    };
    Ok(dets.iter().filter_map(|d| d.usable()).map(|m| Observed::from_measurement(m, f)).collect())
}
