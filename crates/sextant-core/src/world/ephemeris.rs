//! Low-precision ephemerides of the Earth and the Moon: the Earth's heliocentric position and
//! velocity, for the direction of the Sun and the annual aberration ([`crate::world::aberration`]), and
//! the Moon's geocentric position ([`moon_geocentric_low_precision`]). A JPL file read by
//! [`crate::world::spk`] replaces both where accuracy matters ([`crate::world::solar_system`]).
//!
//! The Earth–Moon barycentre (EMB) on the mean Keplerian orbit of E. M. Standish, "Keplerian
//! Elements for Approximate Positions of the Major Planets" (JPL Solar System Dynamics, Table 1,
//! valid 1800–2050 AD), rotated from the ecliptic of J2000 to ICRF axes by the J2000 obliquity
//! (84381.448″; the 0.02″ frame bias between J2000 and ICRF is below this model's accuracy).
//!
//! Error budget, against the Earth itself at the barycentre (what aberration needs):
//! - the Earth circles the EMB every month at 12.6 m/s, 4,670 km out;
//! - the Sun circles the solar-system barycentre at up to ~15 m/s (Jupiter, Saturn);
//! - the mean elements themselves: a few arcseconds of longitude in this interval.
//!
//! So the velocity is good to a few tens of m/s (aberration: ~0.02–0.04″; 145 m/s would be 0.1″),
//! the Sun's direction to tens of arcseconds. `tests/integration/ephemeris.rs` measures both
//! against ERFA's `epv00` (the ephemeris astropy uses by default): figures in
//! `docs/conventions.md`, "Ephemeris".
//!
//! Time: a Julian date in TDB (TT, within 1.7 ms, is as good here). The core never reads a clock:
//! callers pass the date.

use crate::error::{Error, Result};
use nalgebra::{Rotation3, Vector3};

/// The astronomical unit, m (IAU 2012, exact).
pub const AU_M: f64 = 149_597_870_700.0;

pub use crate::world::time::J2000_JD;

/// Obliquity of the ecliptic at J2000, radians (84381.448″, IAU 1976).
pub const OBLIQUITY_J2000_RAD: f64 = 84_381.448 / 3600.0 * std::f64::consts::PI / 180.0;

/// Seconds in a Julian century.
pub(crate) const SECONDS_PER_CENTURY: f64 = 36_525.0 * 86_400.0;

/// Where the model's elements hold (Standish's Table 1): 1800–2050 AD as Julian dates.
const VALID_JD: std::ops::RangeInclusive<f64> = 2_378_496.5..=2_470_172.5;

/// The Earth's heliocentric state, ICRF axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EarthState {
    /// Position of the Earth from the Sun, m.
    pub position_m: Vector3<f64>,
    /// Velocity of the Earth relative to the Sun, m/s (the observer velocity of the annual
    /// aberration, to the accuracy of the module documentation).
    pub velocity_m_s: Vector3<f64>,
}

impl EarthState {
    /// The unit direction from the Earth to the Sun, ICRF axes.
    pub fn sun_direction(&self) -> Vector3<f64> {
        -self.position_m.normalize()
    }
}

/// Julian centuries of TDB from J2000 to `tdb_jd`, which must be within the analytic theories'
/// range (1800–2050 AD).
pub(crate) fn julian_centuries(tdb_jd: f64) -> Result<f64> {
    if !tdb_jd.is_finite() || !VALID_JD.contains(&tdb_jd) {
        return Err(Error::InvalidConfig {
            field: "ephemeris.tdb_jd",
            value: format!("{tdb_jd}"),
            expected: "a Julian date (TDB) between 2378496.5 and 2470172.5 (1800-2050 AD, the elements' range)",
        });
    }
    Ok((tdb_jd - J2000_JD) / 36_525.0)
}

/// The Earth (the Earth–Moon barycentre) at `tdb_jd`, a Julian date in TDB within 1800–2050 AD.
pub fn earth_heliocentric(tdb_jd: f64) -> Result<EarthState> {
    let t = julian_centuries(tdb_jd)?;
    let deg = std::f64::consts::PI / 180.0;
    // Standish Table 1, EM Bary: value at J2000 and rate per Julian century.
    let a_au = 1.000_002_61 + 0.000_005_62 * t;
    let e = 0.016_711_23 - 0.000_043_92 * t;
    let incl = (-0.000_015_31 - 0.012_946_68 * t) * deg;
    let mean_longitude = (100.464_571_66 + 35_999.372_449_81 * t) * deg;
    let longitude_perihelion = (102.937_681_93 + 0.323_273_64 * t) * deg;
    let node = 0.0;
    let mean_motion_rad_s = 35_999.372_449_81 * deg / SECONDS_PER_CENTURY;
    let (position_m, velocity_m_s) =
        kepler_icrf(a_au, e, incl, mean_longitude, longitude_perihelion, node, mean_motion_rad_s);
    Ok(EarthState { position_m, velocity_m_s })
}

/// Position (m) and velocity (m/s) on a Keplerian orbit about the Sun, ICRF axes, from Standish's
/// elements at one date: semi-major axis (AU), eccentricity, and the inclination, mean longitude,
/// longitude of perihelion and longitude of the ascending node on the ecliptic of J2000 (rad),
/// with the mean motion (rad/s) for the velocity. The Earth's and the planets' analytic places.
pub(crate) fn kepler_icrf(
    a_au: f64,
    e: f64,
    incl: f64,
    mean_longitude: f64,
    longitude_perihelion: f64,
    node: f64,
    mean_motion_rad_s: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let mean_anomaly = (mean_longitude - longitude_perihelion).rem_euclid(2.0 * std::f64::consts::PI);
    let ecc_anomaly = solve_kepler(mean_anomaly, e);
    let (sin_e, cos_e) = ecc_anomaly.sin_cos();
    let a_m = a_au * AU_M;
    let root = (1.0 - e * e).sqrt();
    let e_dot = mean_motion_rad_s / (1.0 - e * cos_e);
    // In the orbital plane, x towards the perihelion.
    let r_plane = Vector3::new(a_m * (cos_e - e), a_m * root * sin_e, 0.0);
    let v_plane = Vector3::new(-a_m * sin_e * e_dot, a_m * root * cos_e * e_dot, 0.0);
    // Orbital plane -> ecliptic J2000 (argument of perihelion, inclination, node) -> ICRF.
    let perihelion_argument = longitude_perihelion - node;
    let to_ecliptic = Rotation3::from_axis_angle(&Vector3::z_axis(), node)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), incl)
        * Rotation3::from_axis_angle(&Vector3::z_axis(), perihelion_argument);
    let to_icrf = Rotation3::from_axis_angle(&Vector3::x_axis(), OBLIQUITY_J2000_RAD) * to_ecliptic;
    (to_icrf * r_plane, to_icrf * v_plane)
}

/// The Moon's geocentric position, m, GCRF axes, at `tdb_jd` (1800–2050 AD): the low-precision
/// formulae of the Astronomical Almanac (section D, "Low-precision formulas for the Moon's
/// coordinates": six terms in longitude, four in latitude, five in parallax; stated accuracy
/// 0.3° in longitude, 0.2° in latitude, 0.003° in parallax, i.e. ~0.2 % in distance), in the
/// mean ecliptic and equinox of date, rotated to GCRF by the obliquity of date and the IAU 1976
/// precession (`crate::world::earth::gcrf_from_mean_of_date`).
///
/// Good enough for an exclusion cone of several degrees; a JPL file (`crate::world::spk`, DE421) is
/// the accurate source. `tests/integration/solar_system.rs` measures this model against DE421.
pub fn moon_geocentric_low_precision(tdb_jd: f64) -> Result<Vector3<f64>> {
    let t = julian_centuries(tdb_jd)?;
    let s = |a: f64, b: f64| (a + b * t).to_radians().sin();
    let c = |a: f64, b: f64| (a + b * t).to_radians().cos();
    let lon_deg = 218.32 + 481_267.881 * t + 6.29 * s(135.0, 477_198.87) - 1.27 * s(259.3, -413_335.36)
        + 0.66 * s(235.7, 890_534.22)
        + 0.21 * s(269.9, 954_397.74)
        - 0.19 * s(357.5, 35_999.05)
        - 0.11 * s(186.5, 966_404.03);
    let lat_deg = 5.13 * s(93.3, 483_202.02) + 0.28 * s(228.2, 960_400.89)
        - 0.28 * s(318.3, 6_003.15)
        - 0.17 * s(217.6, -407_332.21);
    let parallax_deg = 0.9508
        + 0.0518 * c(135.0, 477_198.87)
        + 0.0095 * c(259.3, -413_335.36)
        + 0.0078 * c(235.7, 890_534.22)
        + 0.0028 * c(269.9, 954_397.74);
    let distance_m = crate::world::earth::EARTH_EQUATORIAL_RADIUS_M / parallax_deg.to_radians().sin();
    let (lon, lat) = (lon_deg.to_radians(), lat_deg.to_radians());
    let ecliptic = Vector3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin()) * distance_m;
    // Obliquity of date (IAU 1976, linear term), then the precession to GCRF.
    let obliquity = (84_381.448 - 46.815 * t) / 3600.0 * std::f64::consts::PI / 180.0;
    let equator_of_date = Rotation3::from_axis_angle(&Vector3::x_axis(), obliquity) * ecliptic;
    // TDB for TT: 1.7 ms is nothing to the precession.
    Ok(crate::world::earth::gcrf_from_mean_of_date(tdb_jd) * equator_of_date)
}

/// The eccentric anomaly `E` with `E - e sin E = M` (Newton's method from `E = M`; converges in a
/// few steps for the planets' small eccentricities).
pub(crate) fn solve_kepler(mean_anomaly: f64, e: f64) -> f64 {
    let mut ecc = mean_anomaly;
    for _ in 0..20 {
        let step = (ecc - e * ecc.sin() - mean_anomaly) / (1.0 - e * ecc.cos());
        ecc -= step;
        if step.abs() < 1e-15 {
            break;
        }
    }
    ecc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kepler_s_equation_is_solved() {
        for m in [0.0, 0.3, 1.0, 3.0, 6.0] {
            for e in [0.0, 0.0167, 0.2] {
                let big_e = solve_kepler(m, e);
                assert!((big_e - e * big_e.sin() - m).abs() < 1e-13, "M {m} e {e}");
            }
        }
    }

    #[test]
    fn the_earth_is_nearest_the_sun_and_fastest_in_early_january() {
        // 2026: perihelion 2026-01-03, aphelion 2026-07-06 (within a day or two for the EMB).
        let jd_2026_jan_3 = 2_461_043.5;
        let jd_2026_jul_6 = 2_461_227.5;
        let peri = earth_heliocentric(jd_2026_jan_3).unwrap();
        let aph = earth_heliocentric(jd_2026_jul_6).unwrap();
        let au = |s: &EarthState| s.position_m.norm() / AU_M;
        let km_s = |s: &EarthState| s.velocity_m_s.norm() / 1e3;
        assert!((au(&peri) - 0.9833).abs() < 2e-4, "{}", au(&peri));
        assert!((au(&aph) - 1.0167).abs() < 2e-4, "{}", au(&aph));
        assert!(
            (km_s(&peri) - 30.29).abs() < 0.02 && (km_s(&aph) - 29.29).abs() < 0.02,
            "{} {}",
            km_s(&peri),
            km_s(&aph)
        );
        // The velocity is at right angles to the radius at the apsides, and the orbit turns
        // counter-clockwise about the ecliptic pole.
        for s in [peri, aph] {
            assert!(s.position_m.normalize().dot(&s.velocity_m_s.normalize()).abs() < 1e-3);
            let pole_icrf = Vector3::new(0.0, -OBLIQUITY_J2000_RAD.sin(), OBLIQUITY_J2000_RAD.cos());
            assert!(s.position_m.cross(&s.velocity_m_s).normalize().dot(&pole_icrf) > 0.999_999);
        }
    }

    #[test]
    fn the_sun_crosses_the_equinox_of_date_at_the_2026_march_equinox() {
        // 2026 March equinox: March 20, 14:46 UTC (JD 2461120.115 TDB): the apparent Sun at
        // ecliptic longitude 0 of date. In J2000 axes that is minus the precession since J2000
        // (5028.8″ per century: 0.3662°), plus the 20.5″ the apparent Sun lags the geometric one
        // (0.0057°); nutation (up to 0.005°) is within the tolerance.
        let s = earth_heliocentric(2_461_120.115_3).unwrap();
        let sun_ecliptic = Rotation3::from_axis_angle(&Vector3::x_axis(), -OBLIQUITY_J2000_RAD) * s.sun_direction();
        let lon_deg = sun_ecliptic.y.atan2(sun_ecliptic.x).to_degrees();
        let lat_deg = sun_ecliptic.z.asin().to_degrees();
        let t = (2_461_120.115_3 - J2000_JD) / 36_525.0;
        let expected = -5028.796 * t / 3600.0 + 20.5 / 3600.0;
        assert!((lon_deg - expected).abs() < 0.01, "longitude {lon_deg}° vs {expected}°");
        assert!(lat_deg.abs() < 0.002, "latitude {lat_deg}°");
    }

    #[test]
    fn dates_outside_the_elements_range_are_refused() {
        for jd in [f64::NAN, 2_000_000.0, 2_500_000.0] {
            let err = earth_heliocentric(jd).unwrap_err().to_string();
            assert!(err.contains("tdb_jd") && err.contains("1800-2050"), "{err}");
        }
    }
}
