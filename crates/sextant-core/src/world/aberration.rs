//! Stellar aberration: where an observer moving through the inertial frame sees a star.
//!
//! A star's catalog direction `u` (unit, from the solar-system barycentre, after proper motion) is
//! seen by an observer moving with velocity `v` (m/s, relative to the frame the catalog is in) at
//! the apparent direction
//!
//! ```text
//! u' = (u / γ + β + (u·β) β / (1 + 1/γ)) / (1 + u·β),   β = v / c,  γ = 1 / sqrt(1 - β²)
//! ```
//!
//! the exact special-relativistic formula for a source at infinity (the Lorentz boost of the
//! light's direction; IAU SOFA/ERFA `ab` without its gravitational term). Each star moves towards
//! the apex of the motion by `asin(β sin θ)` to first order, θ its angle from the apex: up to
//! 20.5″ for the Earth's orbital speed (29.8 km/s) and ~5″ more for a LEO spacecraft's 7.5 km/s.
//! The inverse, from the apparent direction back to the catalog one, is the same boost with `-v`
//! (exact: the inverse of a boost is the boost by the opposite velocity).
//!
//! Frames: `u`, `u'` and `v` in one inertial frame (Sextant's ICRF axes). The velocity that
//! matters is the observer's velocity relative to the solar-system barycentre: the Earth's
//! barycentric velocity plus the spacecraft's geocentric one. Used by both sides: the simulator
//! renders apparent places, flight software corrects them (`docs/conventions.md`, "Aberration").
//!
//! Checked against ERFA (`erfa.ab`, the C library behind astropy) in
//! `tests/integration/aberration.rs`.

use crate::error::{Error, Result};
use nalgebra::Vector3;

/// The speed of light in vacuum, m/s (exact, SI).
pub const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;

/// The apparent direction of a star whose catalog direction is `catalog_dir` (any non-zero
/// length; normalised here), seen by an observer moving at `observer_velocity_m_s` (module
/// documentation). Refused: a non-finite or zero direction, a non-finite velocity or one not
/// below the speed of light.
pub fn apparent_from_catalog(catalog_dir: Vector3<f64>, observer_velocity_m_s: Vector3<f64>) -> Result<Vector3<f64>> {
    boost(catalog_dir, observer_velocity_m_s)
}

/// The catalog direction of a star seen at `apparent_dir` by an observer moving at
/// `observer_velocity_m_s`: the correction flight software applies (the inverse of
/// [`apparent_from_catalog`]).
pub fn catalog_from_apparent(apparent_dir: Vector3<f64>, observer_velocity_m_s: Vector3<f64>) -> Result<Vector3<f64>> {
    boost(apparent_dir, -observer_velocity_m_s)
}

fn boost(dir: Vector3<f64>, velocity_m_s: Vector3<f64>) -> Result<Vector3<f64>> {
    let norm = dir.norm();
    if !norm.is_finite() || norm == 0.0 {
        return Err(Error::InvalidConfig {
            field: "aberration.direction",
            value: format!("{:?}", dir.as_slice()),
            expected: "a finite, non-zero direction",
        });
    }
    let beta = velocity_m_s / SPEED_OF_LIGHT_M_S;
    let beta2 = beta.norm_squared();
    if !beta2.is_finite() || beta2 >= 1.0 {
        return Err(Error::InvalidConfig {
            field: "aberration.observer_velocity_m_s",
            value: format!("{:?}", velocity_m_s.as_slice()),
            expected: "finite and below the speed of light",
        });
    }
    let u = dir / norm;
    let inv_gamma = (1.0 - beta2).sqrt();
    let u_dot_beta = u.dot(&beta);
    let p = u * inv_gamma + beta * (1.0 + u_dot_beta / (1.0 + inv_gamma));
    // |p| = 1 + u·β analytically; normalising absorbs the rounding.
    Ok(p.normalize())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::ARCSEC_PER_RAD;

    fn angle_arcsec(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        a.cross(b).norm().atan2(a.dot(b)) * ARCSEC_PER_RAD
    }

    /// The Earth's mean orbital speed, m/s.
    const EARTH_M_S: f64 = 29_784.7;

    #[test]
    fn a_star_at_right_angles_to_the_motion_moves_by_asin_beta_towards_the_apex() {
        let u = Vector3::new(1.0, 0.0, 0.0);
        let v = Vector3::new(0.0, EARTH_M_S, 0.0);
        let a = apparent_from_catalog(u, v).unwrap();
        let expected = (EARTH_M_S / SPEED_OF_LIGHT_M_S).asin() * ARCSEC_PER_RAD;
        assert!((angle_arcsec(&u, &a) - expected).abs() < 1e-9, "{} vs {expected}", angle_arcsec(&u, &a));
        assert!((expected - 20.49).abs() < 0.01, "the constant of aberration: {expected}");
        assert!(a.y > 0.0, "towards the apex");
        assert!((a.norm() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn stars_along_the_motion_do_not_move_and_no_motion_moves_nothing() {
        let v = Vector3::new(3.0e4, -7.5e3, 1.0e3);
        for u in [v.normalize(), -v.normalize()] {
            assert!(angle_arcsec(&u, &apparent_from_catalog(u, v).unwrap()) < 1e-9);
        }
        let u = Vector3::new(0.3, -0.4, 0.866).normalize();
        assert!(angle_arcsec(&u, &apparent_from_catalog(u, Vector3::zeros()).unwrap()) < 1e-12);
    }

    #[test]
    fn the_displacement_follows_beta_sin_theta_to_first_order() {
        let v = Vector3::new(0.0, 0.0, EARTH_M_S + 7_500.0);
        let beta = v.norm() / SPEED_OF_LIGHT_M_S;
        for theta_deg in [10.0f64, 30.0, 60.0, 90.0, 120.0, 170.0] {
            let t = theta_deg.to_radians();
            let u = Vector3::new(t.sin(), 0.0, t.cos());
            let moved = angle_arcsec(&u, &apparent_from_catalog(u, v).unwrap());
            let first_order = beta * t.sin() * ARCSEC_PER_RAD;
            // The second-order term is β² sin 2θ / 4 rad: ~1e-3″ here.
            assert!((moved - first_order).abs() < 2e-3, "θ {theta_deg}°: {moved} vs {first_order}");
        }
    }

    #[test]
    fn correcting_undoes_the_aberration_exactly() {
        let v = Vector3::new(-12_345.6, 25_000.0, 9_876.5);
        for u in [Vector3::new(1.0, 2.0, 3.0), Vector3::new(-0.2, 0.1, -0.97), Vector3::new(0.0, -1.0, 0.0)] {
            let u = u.normalize();
            let back = catalog_from_apparent(apparent_from_catalog(u, v).unwrap(), v).unwrap();
            assert!(angle_arcsec(&u, &back) < 1e-9, "{u:?} -> {back:?}");
        }
    }

    #[test]
    fn impossible_inputs_are_refused_with_the_value() {
        let u = Vector3::new(1.0, 0.0, 0.0);
        let err = apparent_from_catalog(u, Vector3::new(SPEED_OF_LIGHT_M_S, 0.0, 0.0)).unwrap_err().to_string();
        assert!(err.contains("observer_velocity_m_s") && err.contains("speed of light"), "{err}");
        let err = apparent_from_catalog(u, Vector3::new(f64::NAN, 0.0, 0.0)).unwrap_err().to_string();
        assert!(err.contains("NaN"), "{err}");
        let err = apparent_from_catalog(Vector3::zeros(), Vector3::zeros()).unwrap_err().to_string();
        assert!(err.contains("non-zero direction"), "{err}");
        assert!(catalog_from_apparent(Vector3::new(f64::INFINITY, 0.0, 0.0), Vector3::zeros()).is_err());
    }
}
