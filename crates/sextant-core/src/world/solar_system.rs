//! The Sun, the Moon and the Earth as seen from the spacecraft, and the velocity that aberrates
//! its view of the stars.
//!
//! Conventions (documented once here; `docs/conventions.md`, "Bright bodies"):
//! - [`SkyBodies`] vectors point **from the spacecraft** to each body's centre, GCRF/ICRF axes,
//!   metres.
//! - With a JPL file ([`Ephemeris::Jpl`], DE421) the Sun and the Moon are **astrometric**: where
//!   the light that arrives now left them (light time iterated; no aberration, which is applied
//!   to every direction alike by [`crate::world::aberration`], no gravitational deflection). The
//!   aberration velocity is the spacecraft's velocity relative to the solar-system barycentre.
//! - With [`Ephemeris::Analytic`] (no file needed) they are geometric, from the Earth–Moon
//!   barycentre's Keplerian orbit and the Almanac's low-precision Moon
//!   ([`crate::world::ephemeris`]), and the velocity is relative to the Sun. Accuracy, measured against
//!   DE421 in `tests/integration/solar_system.rs`: the Sun to ~30″, the Moon to ~0.3°, the
//!   velocity to ~30 m/s (0.02″ of aberration).
//! - The Earth is a sphere of the equatorial radius (6378.137 km; the polar radius is 21 km
//!   less, at most 0.2° of limb seen from 550 km) plus an atmosphere margin a caller chooses
//!   (stars are lost through the atmosphere well above the solid limb).

use crate::error::{check, Result};
use crate::world::aberration::SPEED_OF_LIGHT_M_S;
use crate::world::orbit::{OrbitState, EARTH_EQUATORIAL_RADIUS_M};
use crate::world::spk::{Spk, EARTH, MOON, SSB, SUN};
use crate::world::time::{tdb_jd, tdb_seconds_j2000, Epoch};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Where the bodies' positions come from.
#[derive(Clone, Debug)]
pub enum Ephemeris {
    /// Analytic theories (module documentation): no file, 1800–2050 AD.
    Analytic,
    /// A JPL development ephemeris (DE421: 1900–2050 AD) read by [`crate::world::spk`].
    Jpl(Arc<Spk>),
}

impl Ephemeris {
    /// A short name for logs and truth records: `analytic` or `jpl`.
    pub fn name(&self) -> &'static str {
        match self {
            Ephemeris::Analytic => "analytic",
            Ephemeris::Jpl(_) => "jpl",
        }
    }

    /// The bodies seen from a spacecraft in `spacecraft` state (geocentric, GCRF) at `at`.
    pub fn seen_from(&self, at: Epoch, spacecraft: &OrbitState) -> Result<SkyBodies> {
        spacecraft.validate()?;
        self.view(at, spacecraft)
    }

    /// The Sun and the Moon from the Earth's centre (the Earth's own velocity for aberration;
    /// `earth_m` is zero): the geocentric places almanacs tabulate.
    pub fn geocentric(&self, at: Epoch) -> Result<SkyBodies> {
        self.view(at, &OrbitState { position_m: Vector3::zeros(), velocity_m_s: Vector3::zeros() })
    }

    fn view(&self, at: Epoch, spacecraft: &OrbitState) -> Result<SkyBodies> {
        let jd = tdb_jd(at);
        match self {
            Ephemeris::Analytic => {
                let earth = crate::world::ephemeris::earth_heliocentric(jd)?;
                let moon = crate::world::ephemeris::moon_geocentric_low_precision(jd)?;
                Ok(SkyBodies {
                    tdb_jd: jd,
                    sun_m: -earth.position_m - spacecraft.position_m,
                    moon_m: moon - spacecraft.position_m,
                    earth_m: -spacecraft.position_m,
                    observer_velocity_m_s: earth.velocity_m_s + spacecraft.velocity_m_s,
                })
            }
            Ephemeris::Jpl(spk) => {
                let et = tdb_seconds_j2000(at);
                let (earth_p, earth_v) = spk.state(EARTH, SSB, et)?;
                let observer = earth_p + spacecraft.position_m;
                let astrometric = |body: i32| -> Result<Vector3<f64>> {
                    let mut light_time_s = 0.0;
                    let mut relative = Vector3::zeros();
                    // Three iterations: the Sun's light time (499 s) is then good to nanoseconds.
                    for _ in 0..3 {
                        let (p, _) = spk.state(body, SSB, et - light_time_s)?;
                        relative = p - observer;
                        light_time_s = relative.norm() / SPEED_OF_LIGHT_M_S;
                    }
                    Ok(relative)
                };
                Ok(SkyBodies {
                    tdb_jd: jd,
                    sun_m: astrometric(SUN)?,
                    moon_m: astrometric(MOON)?,
                    earth_m: -spacecraft.position_m,
                    observer_velocity_m_s: earth_v + spacecraft.velocity_m_s,
                })
            }
        }
    }
}

/// The Sun, the Moon and the Earth from the spacecraft at one instant (module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SkyBodies {
    /// The instant, a Julian date in TDB.
    pub tdb_jd: f64,
    /// From the spacecraft to the Sun, m.
    pub sun_m: Vector3<f64>,
    /// From the spacecraft to the Moon, m.
    pub moon_m: Vector3<f64>,
    /// From the spacecraft to the Earth's centre, m.
    pub earth_m: Vector3<f64>,
    /// The spacecraft's velocity for stellar aberration, m/s (relative to the barycentre with a
    /// JPL file, to the Sun with the analytic ephemeris).
    pub observer_velocity_m_s: Vector3<f64>,
}

/// Angles from one direction (the boresight) to the bright bodies, degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyAngles {
    /// To the Sun's centre.
    pub sun_deg: f64,
    /// To the Moon's centre.
    pub moon_deg: f64,
    /// To the Earth's limb (with the atmosphere margin): negative when the direction meets the Earth.
    pub earth_limb_deg: f64,
    /// The Earth's angular radius (with the margin).
    pub earth_radius_deg: f64,
    /// Whether the Sun's centre is behind the Earth (the spacecraft in the Earth's shadow: no
    /// sunlight to scatter; the penumbra is not modelled).
    pub sun_eclipsed: bool,
}

impl SkyBodies {
    /// The Earth's angular radius, rad, grown by `atmosphere_m` above the equatorial radius.
    pub fn earth_angular_radius_rad(&self, atmosphere_m: f64) -> f64 {
        ((EARTH_EQUATORIAL_RADIUS_M + atmosphere_m) / self.earth_m.norm()).min(1.0).asin()
    }

    /// Whether `direction` (unit, GCRF) passes through the Earth or its `atmosphere_m` margin.
    pub fn occulted(&self, direction: &Vector3<f64>, atmosphere_m: f64) -> bool {
        direction.angle(&self.earth_m) < self.earth_angular_radius_rad(atmosphere_m)
    }

    /// The angles from `boresight` (unit, GCRF) to the bodies.
    pub fn angles(&self, boresight: &Vector3<f64>, atmosphere_m: f64) -> BodyAngles {
        let earth_radius = self.earth_angular_radius_rad(atmosphere_m);
        BodyAngles {
            sun_deg: boresight.angle(&self.sun_m).to_degrees(),
            moon_deg: boresight.angle(&self.moon_m).to_degrees(),
            earth_limb_deg: (boresight.angle(&self.earth_m) - earth_radius).to_degrees(),
            earth_radius_deg: earth_radius.to_degrees(),
            sun_eclipsed: self.occulted(&self.sun_m.normalize(), 0.0),
        }
    }
}

/// A bright body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Body {
    /// The Sun.
    Sun,
    /// The Moon.
    Moon,
    /// The Earth (its limb).
    Earth,
}

impl Body {
    /// Lower-case name: `sun`, `moon`, `earth` (the truth's `excluded_by`).
    pub fn name(self) -> &'static str {
        match self {
            Body::Sun => "sun",
            Body::Moon => "moon",
            Body::Earth => "earth",
        }
    }
}

/// The exclusion cones of a star tracker: half-angles from the boresight inside which a body
/// makes the frame unusable (stray light over the baffle's rejection). The defaults are typical
/// of a small tracker's baffle; a real one's come from its stray-light analysis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct ExclusionConfig {
    /// The Sun's half-angle, degrees (not counted while the spacecraft is in the Earth's
    /// shadow). Default 30.
    pub sun_half_angle_deg: f64,
    /// The Moon's half-angle, degrees. Default 10.
    pub moon_half_angle_deg: f64,
    /// Half-angle from the Earth's limb (with the atmosphere margin), degrees. Default 15.
    pub earth_limb_half_angle_deg: f64,
}

impl Default for ExclusionConfig {
    fn default() -> Self {
        ExclusionConfig { sun_half_angle_deg: 30.0, moon_half_angle_deg: 10.0, earth_limb_half_angle_deg: 15.0 }
    }
}

/// Why a frame is excluded: the body, its angle from the boresight (to the limb for the Earth)
/// and the cone's half-angle, degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exclusion {
    /// The body.
    pub body: Body,
    /// Its angle from the boresight, degrees.
    pub angle_deg: f64,
    /// The cone's half-angle, degrees.
    pub half_angle_deg: f64,
}

impl std::fmt::Display for Exclusion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let what = match self.body {
            Body::Sun => "the Sun",
            Body::Moon => "the Moon",
            Body::Earth => "the Earth's limb",
        };
        write!(
            f,
            "{what} {:.1}° from the boresight, inside its {:.1}° exclusion cone",
            self.angle_deg, self.half_angle_deg
        )
    }
}

impl ExclusionConfig {
    /// Reject half-angles outside 0..=180°.
    pub fn validate(&self) -> Result<()> {
        for (field, v) in [
            ("exclusion.sun_half_angle_deg", self.sun_half_angle_deg),
            ("exclusion.moon_half_angle_deg", self.moon_half_angle_deg),
            ("exclusion.earth_limb_half_angle_deg", self.earth_limb_half_angle_deg),
        ] {
            check(v.is_finite() && (0.0..=180.0).contains(&v), field, v, "0..=180 degrees")?;
        }
        Ok(())
    }

    /// The first body (Sun, Earth, Moon) whose cone contains the boresight, if any.
    pub fn excluded_by(&self, angles: &BodyAngles) -> Option<Exclusion> {
        let sun = (!angles.sun_eclipsed && angles.sun_deg < self.sun_half_angle_deg).then_some(Exclusion {
            body: Body::Sun,
            angle_deg: angles.sun_deg,
            half_angle_deg: self.sun_half_angle_deg,
        });
        let earth = (angles.earth_limb_deg < self.earth_limb_half_angle_deg).then_some(Exclusion {
            body: Body::Earth,
            angle_deg: angles.earth_limb_deg,
            half_angle_deg: self.earth_limb_half_angle_deg,
        });
        let moon = (angles.moon_deg < self.moon_half_angle_deg).then_some(Exclusion {
            body: Body::Moon,
            angle_deg: angles.moon_deg,
            half_angle_deg: self.moon_half_angle_deg,
        });
        sun.or(earth).or(moon)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::orbit::{sun_synchronous, OrbitState};
    use crate::world::time::{parse_utc, ScenarioClock};

    #[test]
    fn the_earth_fills_its_angular_radius_and_hides_what_is_behind_it() {
        let e = parse_utc("2026-06-21T00:00:00").expect("date");
        let state = OrbitState {
            position_m: Vector3::new(6_928_137.0, 0.0, 0.0),
            velocity_m_s: Vector3::new(0.0, 7_585.0, 0.0),
        };
        let b = Ephemeris::Analytic.seen_from(e, &state).expect("bodies");
        // From 550 km the Earth's radius is asin(6378/6928) = 67.0°.
        let r = b.earth_angular_radius_rad(0.0).to_degrees();
        assert!((r - 67.0).abs() < 0.05, "{r}");
        let nadir = -Vector3::x();
        assert!(b.occulted(&nadir, 0.0));
        assert!(!b.occulted(&Vector3::x(), 0.0));
        let a = b.angles(&Vector3::y(), 0.0);
        assert!((a.earth_limb_deg - (90.0 - r)).abs() < 1e-9);
        let margin = b.angles(&Vector3::y(), 100e3);
        assert!(margin.earth_limb_deg < a.earth_limb_deg);
        // The aberration velocity is the Earth's ~30 km/s plus the spacecraft's.
        let v = b.observer_velocity_m_s.norm();
        assert!((22_000.0..38_000.0).contains(&v), "{v}");
    }

    #[test]
    fn a_dawn_dusk_orbit_never_enters_the_shadow_and_a_noon_one_does() {
        // LTAN 06:00 at the June solstice: the orbit plane faces the Sun; 10:30 does not.
        let e = parse_utc("2026-06-21T00:00:00").expect("date");
        let clock = ScenarioClock::new(e);
        let eclipsed_fraction = |ltan: f64| {
            let orbit = sun_synchronous(e, 700.0, ltan).expect("preset");
            let n = 400;
            let eclipsed = (0..n)
                .filter(|k| {
                    let at = clock.at(orbit.period_s() * f64::from(*k) / f64::from(n));
                    let b = Ephemeris::Analytic.seen_from(at, &orbit.state(at)).expect("bodies");
                    b.angles(&Vector3::z(), 0.0).sun_eclipsed
                })
                .count();
            eclipsed as f64 / f64::from(n)
        };
        assert_eq!(eclipsed_fraction(6.0), 0.0);
        // A 700 km orbit with the Sun in its plane is in shadow ~35 % of the time.
        let noon = eclipsed_fraction(12.0);
        assert!((0.30..0.40).contains(&noon), "{noon}");
    }

    #[test]
    fn the_cones_exclude_in_order_and_an_eclipsed_sun_does_not_count() {
        let cones = ExclusionConfig::default();
        let clear = BodyAngles {
            sun_deg: 90.0,
            moon_deg: 60.0,
            earth_limb_deg: 40.0,
            earth_radius_deg: 67.0,
            sun_eclipsed: false,
        };
        assert_eq!(cones.excluded_by(&clear), None);
        let sun = BodyAngles { sun_deg: 12.0, moon_deg: 5.0, ..clear };
        let e = cones.excluded_by(&sun).expect("sun");
        assert_eq!(e.body, Body::Sun);
        assert_eq!(e.to_string(), "the Sun 12.0° from the boresight, inside its 30.0° exclusion cone");
        assert_eq!(cones.excluded_by(&BodyAngles { sun_eclipsed: true, ..sun }).map(|e| e.body), Some(Body::Moon));
        let earth = BodyAngles { earth_limb_deg: -3.0, ..clear };
        assert_eq!(cones.excluded_by(&earth).map(|e| e.body), Some(Body::Earth));
        assert!(ExclusionConfig { sun_half_angle_deg: f64::NAN, ..cones }.validate().is_err());
    }

    #[test]
    fn a_state_in_kilometres_is_refused() {
        let e = parse_utc("2026-06-21T00:00:00").expect("date");
        let km = OrbitState { position_m: Vector3::new(6928.0, 0.0, 0.0), velocity_m_s: Vector3::zeros() };
        assert!(Ephemeris::Analytic.seen_from(e, &km).is_err());
    }
}
