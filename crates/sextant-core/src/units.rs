//! Unit conversions used across Sextant, defined once.

/// Arcseconds per radian.
pub const ARCSEC_PER_RAD: f64 = 180.0 / std::f64::consts::PI * 3600.0;

/// Radians per milliarcsecond (catalog proper motions are in mas/yr).
pub const RAD_PER_MAS: f64 = std::f64::consts::PI / (180.0 * 3600.0 * 1000.0);
