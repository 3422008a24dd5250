//! The Earth's figure, gravity and orientation: the constants orbits and ephemerides share, and
//! the precession from the mean equator of date to GCRF. The base of [`crate::world`] beside
//! [`crate::world::time`]: it imports neither the orbit nor the ephemerides, which both use it.

use nalgebra::{Rotation3, Vector3};

/// The Earth's gravitational parameter GM, m³/s² (WGS-84 / IERS 2010).
pub const EARTH_MU_M3_S2: f64 = 3.986_004_418e14;
/// The Earth's equatorial radius, m (WGS-84).
pub const EARTH_EQUATORIAL_RADIUS_M: f64 = 6_378_137.0;
/// The Earth's second zonal harmonic J2 (EGM-96, unnormalised).
pub const EARTH_J2: f64 = 1.082_626_68e-3;

/// The rotation from the mean equator and equinox of date to GCRF (the IAU 1976 precession,
/// Lieske et al. 1977; frame bias neglected), `tt_jd` a Julian date in TT.
pub fn gcrf_from_mean_of_date(tt_jd: f64) -> Rotation3<f64> {
    let t = (tt_jd - crate::world::time::J2000_JD) / 36_525.0;
    let arcsec = (1.0f64 / 3600.0).to_radians();
    let zeta = (2306.2181 * t + 0.301_88 * t * t + 0.017_998 * t * t * t) * arcsec;
    let z = (2306.2181 * t + 1.094_68 * t * t + 0.018_203 * t * t * t) * arcsec;
    let theta = (2004.3109 * t - 0.426_65 * t * t - 0.041_833 * t * t * t) * arcsec;
    // mean-of-date from J2000 = R3(-z) R2(theta) R3(-zeta) in passive rotations, i.e. the
    // active rotations below; GCRF from mean-of-date is its transpose.
    // (passive R3(a) is the active rotation by -a about z). The mean pole of date so leans towards
    // RA 0h in J2000 axes, as precession raises the declination of stars there.
    let date_from_j2000 = Rotation3::from_axis_angle(&Vector3::z_axis(), z)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), -theta)
        * Rotation3::from_axis_angle(&Vector3::z_axis(), zeta);
    date_from_j2000.inverse()
}
