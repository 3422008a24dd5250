//! The `sextant_msgs` interface package (`msgs/msg/*.msg`).

use crate::geometry_msgs::{Quaternion, Vector3};
use crate::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// `sextant_msgs/msg/TrueStar`: one catalog star put on the frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrueStar {
    /// Catalog number (Hipparcos).
    pub catalog_id: u32,
    /// True mid-exposure centroid, column.
    pub u_px: f64,
    /// True mid-exposure centroid, row.
    pub v_px: f64,
    /// Catalog Johnson V.
    pub magnitude: f64,
    /// Expected total signal, DN.
    pub flux_dn: f64,
    /// Unit vector, sensor frame (the apparent direction, where the star was drawn).
    pub direction_sensor: Vector3,
    /// The catalog (unaberrated) direction by the true attitude, sensor frame.
    pub direction_catalog_sensor: Vector3,
}

/// `sextant_msgs/msg/TruePlanet`: one planet put on the frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TruePlanet {
    /// `mercury` … `neptune`.
    pub name: String,
    /// True mid-exposure centroid, column.
    pub u_px: f64,
    /// True mid-exposure centroid, row.
    pub v_px: f64,
    /// Johnson V (Mallama & Hilton 2018).
    pub magnitude: f64,
    /// Expected total signal, DN.
    pub flux_dn: f64,
    /// Unit vector, sensor frame (the apparent place).
    pub direction_sensor: Vector3,
    /// The angle Sun–planet–spacecraft, degrees.
    pub phase_angle_deg: f64,
    /// Spacecraft to planet, AU.
    pub distance_au: f64,
}

/// `sextant_msgs/msg/SkyTruth`: ground truth of one frame, with the image's stamp.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SkyTruth {
    /// The image's header.
    pub header: Header,
    /// 0, 1, 2, ... in publication order.
    pub frame_index: u64,
    /// The true attitude.
    pub inertial_from_sensor: Quaternion,
    /// The true body rate, sensor frame, rad/s.
    pub angular_rate_sensor_rad_s: Vector3,
    /// Exposure time, s.
    pub exposure_s: f64,
    /// Stars on the image.
    pub stars: Vec<TrueStar>,
    /// Whether the simulator has an environment (orbit, epoch); the fields below are zero without.
    pub environment: bool,
    /// The frame's instant, ISO 8601 UTC.
    pub epoch_utc: String,
    /// Spacecraft position, geocentric GCRF, m.
    pub position_gcrf_m: Vector3,
    /// Spacecraft velocity relative to the Earth, GCRF, m/s.
    pub velocity_gcrf_m_s: Vector3,
    /// The observer velocity the stars were aberrated by (barycentric, ICRF), m/s; zero: none.
    pub aberration_velocity_icrf_m_s: Vector3,
    /// Boresight to the Sun's centre, degrees.
    pub sun_angle_deg: f64,
    /// Boresight to the Moon's centre, degrees.
    pub moon_angle_deg: f64,
    /// Boresight to the Earth's limb with the atmosphere margin, degrees (negative: inside it).
    pub earth_limb_angle_deg: f64,
    /// The spacecraft is in the Earth's shadow.
    pub sun_eclipsed: bool,
    /// Stars in the field hidden by the Earth.
    pub stars_occulted: u32,
    /// `sun`, `earth` or `moon` when the boresight is inside that exclusion cone; empty otherwise.
    pub excluded_by: String,
    /// The particle flux the frame was exposed to, per cm² per s (0: no radiation).
    pub particle_flux_per_cm2_s: f64,
    /// The sub-satellite point is inside the South Atlantic Anomaly box.
    pub in_saa: bool,
    /// Particle tracks drawn on the frame.
    pub particle_hits: u32,
    /// Rolling-shutter row time, s (0: global shutter).
    pub row_time_s: f64,
    /// The detector's ionising dose, krad(Si).
    pub dose_krad: f64,
    /// Pixels of the fixed pattern hot at that dose.
    pub hot_pixels: u32,
    /// Planets on the image (not in `stars`).
    pub planets: Vec<TruePlanet>,
}

/// `sextant_msgs/msg/StarObservation`: one detected, centroided star.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StarObservation {
    /// Centroid column.
    pub u_px: f64,
    /// Centroid row.
    pub v_px: f64,
    /// Row-major 2x2 covariance of `(u, v)`, px².
    pub covariance_px2: [f64; 4],
    /// Unit vector, sensor frame.
    pub direction_sensor: Vector3,
    /// Background-subtracted signal, DN.
    pub flux_dn: f64,
    /// Instrumental magnitude (V scale); NaN when the flux is not positive.
    pub magnitude: f64,
    /// Signal to noise ratio.
    pub snr: f64,
    /// Pixels in the blob.
    pub pixel_count: u32,
    /// `FLAG_*` bits; 0 is a clean star.
    pub flags: u32,
}

impl StarObservation {
    /// A hot pixel, not a star.
    pub const FLAG_HOT_PIXEL: u32 = 1;
    /// The peak reached the ADC's full scale.
    pub const FLAG_SATURATED: u32 = 2;
    /// Two stars merged in one blob.
    pub const FLAG_MERGED: u32 = 4;
    /// Too close to the image edge for a full window.
    pub const FLAG_EDGE: u32 = 8;
    /// The algorithm gave no centroid.
    pub const FLAG_CENTROID_FAILED: u32 = 16;
    /// Below the reliable-detection threshold.
    pub const FLAG_FAINT: u32 = 32;
    /// Narrower than any star: a particle track (cosmic ray, proton).
    pub const FLAG_PARTICLE: u32 = 64;
    /// Every flag with its `.msg` constant name, in bit order (tied to the detector's own
    /// `sextant_core::measure::detect::flags::ALL` by a test in sextant-pipeline).
    pub const FLAGS: [(&'static str, u32); 7] = [
        ("FLAG_HOT_PIXEL", Self::FLAG_HOT_PIXEL),
        ("FLAG_SATURATED", Self::FLAG_SATURATED),
        ("FLAG_MERGED", Self::FLAG_MERGED),
        ("FLAG_EDGE", Self::FLAG_EDGE),
        ("FLAG_CENTROID_FAILED", Self::FLAG_CENTROID_FAILED),
        ("FLAG_FAINT", Self::FLAG_FAINT),
        ("FLAG_PARTICLE", Self::FLAG_PARTICLE),
    ];
}

/// `sextant_msgs/msg/StarObservations`: the centroider's output for one frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StarObservations {
    /// The image's header.
    pub header: Header,
    /// Centroiding algorithm name.
    pub algorithm: String,
    /// Median background, DN.
    pub background_dn: f64,
    /// Median background noise, DN.
    pub noise_dn: f64,
    /// Frames skipped or never received since start (overload).
    pub frames_dropped: u64,
    /// Wall time spent on the frame, ms (diagnostic).
    pub processing_time_ms: f64,
    /// The stars.
    pub stars: Vec<StarObservation>,
}

/// `sextant_msgs/msg/AttitudeSolution`: the estimator's answer for one frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AttitudeSolution {
    /// The frame's stamp; `frame_id` `icrf`.
    pub header: Header,
    /// Whether there is a solution.
    pub valid: bool,
    /// `MODE_*`.
    pub mode: u8,
    /// The centroiding algorithm of the star list.
    pub algorithm: String,
    /// The attitude.
    pub inertial_from_sensor: Quaternion,
    /// Row-major 3x3 covariance of the rotation error (sensor frame), rad².
    pub covariance_rad2: [f64; 9],
    /// Clean stars offered to the identifier.
    pub stars_observed: u32,
    /// Index into the star list of each matched star.
    pub matched_observation_index: Vec<u32>,
    /// Catalog id of each matched star.
    pub matched_catalog_id: Vec<u32>,
    /// Residual of each matched star, arcsec.
    pub residuals_arcsec: Vec<f64>,
    /// Chance-match probability (lost in space).
    pub false_probability: f64,
    /// Wall time of identification and solve, ms (diagnostic).
    pub solve_time_ms: f64,
    /// `ABERRATION_*`: the stellar-aberration correction applied.
    pub aberration_correction: u8,
    /// The observer velocity the correction used (barycentric, ICRF), m/s.
    pub aberration_velocity_icrf_m_s: Vector3,
    /// Why `valid` is false; empty when valid.
    pub invalid_reason: String,
    /// Index into `StarObservations.stars` of every detection at a planet's place (never matched
    /// to a catalog star).
    pub planet_observation_index: Vec<u32>,
    /// The planet of each, same order (`mercury` … `neptune`).
    pub planet_names: Vec<String>,
}

impl AttitudeSolution {
    /// No solution.
    pub const MODE_NONE: u8 = 0;
    /// Pattern match without a prior.
    pub const MODE_LOST_IN_SPACE: u8 = 1;
    /// From the previous solution.
    pub const MODE_TRACKING: u8 = 2;
    /// Solved against catalog places.
    pub const ABERRATION_NONE: u8 = 0;
    /// Corrected with the configured orbit's velocity plus the Earth's.
    pub const ABERRATION_ORBIT: u8 = 1;
}

/// `sextant_msgs/msg/AttitudeError`: estimate against truth.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AttitudeError {
    /// The frame's stamp.
    pub header: Header,
    /// Centroiding algorithm of the chain.
    pub algorithm: String,
    /// False when the estimator had no solution.
    pub valid: bool,
    /// Error about sensor x and y combined, arcsec.
    pub cross_boresight_arcsec: f64,
    /// Error about the boresight, arcsec (signed).
    pub roll_arcsec: f64,
    /// Angle of the error rotation, arcsec.
    pub total_arcsec: f64,
    /// Normalised estimation error squared (3 degrees of freedom).
    pub nees: f64,
    /// Stars in the solution.
    pub stars_matched: u32,
    /// A matched catalog id differs from the true star at that position.
    pub wrong_identification: bool,
}

/// `sextant_msgs/msg/CentroidError`: star list against truth.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CentroidError {
    /// The frame's stamp.
    pub header: Header,
    /// Centroiding algorithm.
    pub algorithm: String,
    /// True stars brighter than the evaluation limit.
    pub stars_true: u32,
    /// Clean detections.
    pub stars_detected: u32,
    /// True stars matched.
    pub stars_matched: u32,
    /// Clean detections with no true star near.
    pub spurious: u32,
    /// RMS centroid error, px.
    pub rms_error_px: f64,
    /// Mean error along u, px.
    pub mean_error_u_px: f64,
    /// Mean error along v, px.
    pub mean_error_v_px: f64,
    /// RMS magnitude error.
    pub rms_magnitude_error: f64,
}

crate::ros_message!(TrueStar, "sextant_msgs", "TrueStar", "../msg/TrueStar.msg", [Vector3]);
crate::ros_message!(TruePlanet, "sextant_msgs", "TruePlanet", "../msg/TruePlanet.msg", [Vector3]);
crate::ros_message!(
    SkyTruth,
    "sextant_msgs",
    "SkyTruth",
    "../msg/SkyTruth.msg",
    [Header, Quaternion, Vector3, TrueStar, TruePlanet]
);
crate::ros_message!(StarObservation, "sextant_msgs", "StarObservation", "../msg/StarObservation.msg", [Vector3]);
crate::ros_message!(
    StarObservations,
    "sextant_msgs",
    "StarObservations",
    "../msg/StarObservations.msg",
    [Header, StarObservation]
);
crate::ros_message!(
    AttitudeSolution,
    "sextant_msgs",
    "AttitudeSolution",
    "../msg/AttitudeSolution.msg",
    [Header, Quaternion, Vector3]
);
crate::ros_message!(AttitudeError, "sextant_msgs", "AttitudeError", "../msg/AttitudeError.msg", [Header]);
crate::ros_message!(CentroidError, "sextant_msgs", "CentroidError", "../msg/CentroidError.msg", [Header]);
