//! The spacecraft's orbit: position and velocity over time.
//!
//! Conventions (documented once here; `docs/conventions.md`, "Orbit"):
//! - An [`OrbitState`] is **geocentric, GCRF axes** (the ICRF's axes, centred on the Earth;
//!   the 0.02″ frame bias between GCRF and the mean J2000 frame is neglected), SI units:
//!   `position_m`, `velocity_m_s`.
//! - Times are hifitime [`Epoch`]s (`crate::world::time`).
//!
//! Three sources:
//! - [`KeplerOrbit`]: two-body Keplerian elements at an epoch, with the J2 secular drift of the
//!   node, the perigee and the mean anomaly if asked (no short-period J2 terms: those are
//!   ~10 km in LEO, irrelevant to aberration, which needs the velocity to ~100 m/s, and to the
//!   Earth's limb, a fraction of a degree from a 550 km orbit).
//! - [`Sgp4Orbit`]: a two-line element set through SGP4/SDP4 (the `sgp4` crate, Vallado's 2006
//!   revision, WGS-72 as TLEs require). SGP4 works in TEME (true equator, mean equinox of date);
//!   the state is rotated to GCRF by the IAU 1976 precession. Nutation and the equation of the
//!   equinoxes (≤ ~20″ together) are neglected: ≤ 0.7 km of position in LEO, ≤ 1 m/s of velocity.
//!   `tests/integration/orbit.rs` measures the result against skyfield's TEME → GCRS.
//! - An external state (a GNC simulator's, on an odometry topic) enters the nodes as an
//!   [`OrbitState`] directly.
//!
//! [`OrbitConfig`] is the scenario's choice among them, with the presets of issue 15: a
//! sun-synchronous LEO and a geostationary orbit.

use crate::error::{check, Error, Result};
use crate::world::time::{gmst_rad, Epoch};
use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

pub use crate::world::earth::{gcrf_from_mean_of_date, EARTH_EQUATORIAL_RADIUS_M, EARTH_J2, EARTH_MU_M3_S2};
/// The Earth's rotation rate, rad/s (IERS).
pub const EARTH_ROTATION_RAD_S: f64 = 7.292_115_0e-5;
/// The mean Sun's motion in right ascension, rad/s (360° per tropical year of 365.2421897 days):
/// the node rate of a sun-synchronous orbit.
pub const SUN_SYNCHRONOUS_NODE_RATE_RAD_S: f64 = TAU / (365.242_189_7 * 86_400.0);

/// Position and velocity of the spacecraft: geocentric, GCRF axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitState {
    /// Position from the Earth's centre, m.
    pub position_m: Vector3<f64>,
    /// Velocity relative to the Earth's centre, m/s (non-rotating axes).
    pub velocity_m_s: Vector3<f64>,
}

impl OrbitState {
    /// Reject states that are not finite or inside the Earth (a clear error for an external state).
    pub fn validate(&self) -> Result<()> {
        let finite = self.position_m.iter().chain(self.velocity_m_s.iter()).all(|v| v.is_finite());
        if !finite {
            return Err(Error::Orbit { reason: format!("state is not finite: {self:?}") });
        }
        let r = self.position_m.norm();
        if r < 0.99 * EARTH_EQUATORIAL_RADIUS_M {
            return Err(Error::Orbit {
                reason: format!(
                    "position {:.0} km from the Earth's centre is inside the Earth (expected metres, GCRF)",
                    r / 1e3
                ),
            });
        }
        Ok(())
    }
}

/// Classical orbital elements, SI units and radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeplerElements {
    /// Semi-major axis, m.
    pub semi_major_axis_m: f64,
    /// Eccentricity, in [0, 1).
    pub eccentricity: f64,
    /// Inclination to the GCRF equator, rad.
    pub inclination_rad: f64,
    /// Right ascension of the ascending node, rad.
    pub raan_rad: f64,
    /// Argument of perigee, rad.
    pub arg_perigee_rad: f64,
    /// Mean anomaly at the epoch, rad.
    pub mean_anomaly_rad: f64,
}

/// Two-body mean motion at semi-major axis `a_m`, rad/s.
fn mean_motion_rad_s(a_m: f64) -> f64 {
    (EARTH_MU_M3_S2 / (a_m * a_m * a_m)).sqrt()
}

/// `k = 1.5 J2 (R / p)² n`, the scale of J2's secular rates for semi-major axis `a_m` and
/// eccentricity `e` (p the semi-latus rectum), rad/s: the node turns at `-k cos i`.
fn j2_rate_rad_s(a_m: f64, e: f64) -> f64 {
    let p = a_m * (1.0 - e * e);
    1.5 * EARTH_J2 * (EARTH_EQUATORIAL_RADIUS_M / p).powi(2) * mean_motion_rad_s(a_m)
}

/// A Keplerian orbit with optional J2 secular drift (module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeplerOrbit {
    elements: KeplerElements,
    epoch: Epoch,
    /// Node rate, rad/s.
    raan_rate_rad_s: f64,
    /// Perigee rate, rad/s.
    arg_perigee_rate_rad_s: f64,
    /// Mean anomaly rate (the mean motion, with J2's correction if on), rad/s.
    mean_motion_rad_s: f64,
}

impl KeplerOrbit {
    /// An orbit with `elements` at `epoch`; `j2` adds the secular drift of Ω, ω and M.
    pub fn new(elements: KeplerElements, epoch: Epoch, j2: bool) -> Result<Self> {
        let KeplerElements { semi_major_axis_m: a, eccentricity: e, inclination_rad: i, .. } = elements;
        let all_finite = [a, e, i, elements.raan_rad, elements.arg_perigee_rad, elements.mean_anomaly_rad]
            .iter()
            .all(|v| v.is_finite());
        check(all_finite, "orbit.elements", format!("{elements:?}"), "finite elements")?;
        check((0.0..1.0).contains(&e), "orbit.eccentricity", e, "0 <= e < 1 (closed orbits)")?;
        check((0.0..=std::f64::consts::PI).contains(&i), "orbit.inclination_deg", i.to_degrees(), "0..=180")?;
        check(
            a * (1.0 - e) > EARTH_EQUATORIAL_RADIUS_M,
            "orbit.semi_major_axis_km",
            a / 1e3,
            "a perigee a(1 - e) above the Earth's equatorial radius, 6378.137 km",
        )?;
        let n = mean_motion_rad_s(a);
        let (raan_rate, argp_rate, m_rate) = if j2 {
            let k = j2_rate_rad_s(a, e);
            let s2 = i.sin().powi(2);
            (-k * i.cos(), k * (2.0 - 2.5 * s2), n + k * (1.0 - e * e).sqrt() * (1.0 - 1.5 * s2))
        } else {
            (0.0, 0.0, n)
        };
        Ok(Self {
            elements,
            epoch,
            raan_rate_rad_s: raan_rate,
            arg_perigee_rate_rad_s: argp_rate,
            mean_motion_rad_s: m_rate,
        })
    }

    /// The elements at the epoch.
    pub fn elements(&self) -> &KeplerElements {
        &self.elements
    }

    /// The node's drift, rad/s (0 without J2).
    pub fn raan_rate_rad_s(&self) -> f64 {
        self.raan_rate_rad_s
    }

    /// The anomalistic period, s.
    pub fn period_s(&self) -> f64 {
        TAU / self.mean_motion_rad_s
    }

    /// The state at `at` (any instant; the model has no range limit).
    pub fn state(&self, at: Epoch) -> OrbitState {
        let dt_s = crate::world::time::seconds_between(self.epoch, at);
        let el = &self.elements;
        let raan = el.raan_rad + self.raan_rate_rad_s * dt_s;
        let argp = el.arg_perigee_rad + self.arg_perigee_rate_rad_s * dt_s;
        let m = (el.mean_anomaly_rad + self.mean_motion_rad_s * dt_s).rem_euclid(TAU);
        let e = el.eccentricity;
        let a = el.semi_major_axis_m;
        let big_e = crate::world::ephemeris::solve_kepler(m, e);
        let (sin_e, cos_e) = big_e.sin_cos();
        let root = (1.0 - e * e).sqrt();
        let e_dot = self.mean_motion_rad_s / (1.0 - e * cos_e);
        let r_plane = Vector3::new(a * (cos_e - e), a * root * sin_e, 0.0);
        let v_plane = Vector3::new(-a * sin_e * e_dot, a * root * cos_e * e_dot, 0.0);
        let to_gcrf = Rotation3::from_axis_angle(&Vector3::z_axis(), raan)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), el.inclination_rad)
            * Rotation3::from_axis_angle(&Vector3::z_axis(), argp);
        let position_m = to_gcrf * r_plane;
        // d/dt of the rotating ellipse: the in-plane motion plus the node's and perigee's drifts.
        let normal = to_gcrf * Vector3::z();
        let velocity_m_s = to_gcrf * v_plane
            + self.raan_rate_rad_s * Vector3::z().cross(&position_m)
            + self.arg_perigee_rate_rad_s * normal.cross(&position_m);
        OrbitState { position_m, velocity_m_s }
    }
}

/// A TLE orbit through SGP4 (module documentation).
#[derive(Clone, Debug)]
pub struct Sgp4Orbit {
    constants: sgp4::Constants,
    /// The TLE's epoch.
    tle_epoch: Epoch,
}

impl Sgp4Orbit {
    /// Parse a two-line element set (checksums verified).
    pub fn from_tle(line1: &str, line2: &str) -> Result<Self> {
        let elements = sgp4::Elements::from_tle(None, line1.trim().as_bytes(), line2.trim().as_bytes())
            .map_err(|e| Error::Orbit { reason: format!("malformed TLE: {e}") })?;
        let constants = sgp4::Constants::from_elements(&elements)
            .map_err(|e| Error::Orbit { reason: format!("TLE elements cannot be propagated: {e}") })?;
        let utc = elements.datetime.and_utc();
        let tle_epoch =
            Epoch::from_unix_seconds(utc.timestamp() as f64 + f64::from(utc.timestamp_subsec_nanos()) * 1e-9);
        Ok(Self { constants, tle_epoch })
    }

    /// The TLE's epoch.
    pub fn tle_epoch(&self) -> Epoch {
        self.tle_epoch
    }

    /// The state at `at`, GCRF axes; an error if SGP4 diverges (a decayed orbit).
    pub fn state(&self, at: Epoch) -> Result<OrbitState> {
        let minutes = crate::world::time::seconds_between(self.tle_epoch, at) / 60.0;
        let p = self
            .constants
            .propagate(sgp4::MinutesSinceEpoch(minutes))
            .map_err(|e| Error::Orbit { reason: format!("SGP4 at {at}: {e}") })?;
        let gcrf_from_teme = gcrf_from_mean_of_date(at.to_jde_tt_days());
        Ok(OrbitState {
            position_m: gcrf_from_teme * (Vector3::from(p.position) * 1e3),
            velocity_m_s: gcrf_from_teme * (Vector3::from(p.velocity) * 1e3),
        })
    }
}

/// The sub-satellite point of a GCRF position at `at`: (geocentric latitude, longitude east of
/// Greenwich), degrees, longitude in [−180, 180). The Earth turns by the GMST about the GCRF's z
/// axis (precession, nutation and polar motion neglected: ≤ 0.4° in the 2020s, for boxes such as
/// the South Atlantic Anomaly's, not for geodesy).
pub fn sub_satellite_point_deg(position_gcrf_m: &Vector3<f64>, at: Epoch) -> (f64, f64) {
    let theta = gmst_rad(at);
    let (x, y, z) = (position_gcrf_m.x, position_gcrf_m.y, position_gcrf_m.z);
    let lon = (y.atan2(x) - theta).to_degrees();
    let lon = (lon + 180.0).rem_euclid(360.0) - 180.0;
    (z.atan2(x.hypot(y)).to_degrees(), lon)
}

/// A spacecraft orbit of any source but the external one.
#[derive(Clone, Debug)]
pub enum Orbit {
    /// Keplerian elements (optionally with J2 drift).
    Kepler(KeplerOrbit),
    /// A TLE through SGP4.
    Sgp4(Box<Sgp4Orbit>),
    /// States given from outside (a GNC simulator's odometry).
    External(ExternalOrbit),
}

impl Orbit {
    /// The state at `at`.
    pub fn state(&self, at: Epoch) -> Result<OrbitState> {
        match self {
            Orbit::Kepler(k) => Ok(k.state(at)),
            Orbit::Sgp4(s) => s.state(at),
            Orbit::External(e) => e.state(at),
        }
    }
}

/// The orbit as an outside source gives it: the latest state with its instant, carried to a
/// nearby instant under the Earth's point-mass gravity (`r + v·dt + a·dt²/2`, `v + a·dt`), never
/// beyond `max_age_s`. Over 1 s in LEO this is within 1.1 cm and 2.2 cm/s of the J2-drifting
/// preset (J2's ~0.01 m/s² and the jerk are left out); aberration needs the velocity to ~100 m/s.
#[derive(Clone, Debug, PartialEq)]
pub struct ExternalOrbit {
    max_age_s: f64,
    latest: Option<(Epoch, OrbitState)>,
}

impl ExternalOrbit {
    /// An external orbit that answers within `max_age_s` of its latest state (none yet).
    pub fn new(max_age_s: f64) -> Result<Self> {
        check(max_age_s.is_finite() && max_age_s > 0.0, "orbit.max_age_s", max_age_s, "finite, > 0")?;
        Ok(ExternalOrbit { max_age_s, latest: None })
    }

    /// Take the state at `at` (it replaces the previous one). Errors for a non-finite state or
    /// one inside the Earth.
    pub fn set(&mut self, at: Epoch, state: OrbitState) -> Result<()> {
        let finite = state.position_m.iter().chain(state.velocity_m_s.iter()).all(|c| c.is_finite());
        if !finite || state.position_m.norm() < 0.9 * EARTH_EQUATORIAL_RADIUS_M {
            return Err(Error::Orbit {
                reason: format!(
                    "external state {:?} m, {:?} m/s is not finite or is inside the Earth",
                    state.position_m.as_slice(),
                    state.velocity_m_s.as_slice()
                ),
            });
        }
        self.latest = Some((at, state));
        Ok(())
    }

    /// The latest state and its instant.
    pub fn latest(&self) -> Option<(Epoch, OrbitState)> {
        self.latest
    }

    /// The state at `at`, from the latest one. Errors when there is none or it is more than
    /// `max_age_s` away.
    pub fn state(&self, at: Epoch) -> Result<OrbitState> {
        let Some((t0, s)) = self.latest else {
            return Err(Error::Orbit { reason: "no external orbit state yet (orbit/odometry)".into() });
        };
        let dt = crate::world::time::seconds_between(t0, at);
        if dt.abs() > self.max_age_s {
            return Err(Error::Orbit {
                reason: format!(
                    "the latest external orbit state is {dt:.3} s from the frame (orbit.max_age_s = {})",
                    self.max_age_s
                ),
            });
        }
        let r = s.position_m.norm();
        let accel = -s.position_m * (EARTH_MU_M3_S2 / (r * r * r));
        Ok(OrbitState {
            position_m: s.position_m + s.velocity_m_s * dt + accel * (0.5 * dt * dt),
            velocity_m_s: s.velocity_m_s + accel * dt,
        })
    }
}

/// The scenario's orbit (TOML/YAML: a table with `kind = "..."`).
///
/// ```toml
/// [orbit]
/// kind = "sun_synchronous"   # the LEO preset
/// altitude_km = 550.0
/// ltan_hours = 10.5          # local time of the ascending node
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum OrbitConfig {
    /// Preset: a circular sun-synchronous LEO (J2 drift on, inclination from the J2 condition,
    /// node from the local time of the ascending node at the scenario epoch, the spacecraft at
    /// the ascending node at the epoch).
    SunSynchronous {
        /// Altitude above the equatorial radius, km.
        #[serde(default = "default_sso_altitude_km")]
        altitude_km: f64,
        /// Local (mean solar) time of the ascending node, hours.
        #[serde(default = "default_ltan_hours")]
        ltan_hours: f64,
    },
    /// Preset: geostationary (circular, equatorial, 42,164 km, no drift), over `longitude_deg`
    /// east at the scenario epoch.
    Geostationary {
        /// Sub-satellite longitude east at the epoch, degrees.
        #[serde(default)]
        longitude_deg: f64,
    },
    /// Keplerian elements at the scenario epoch.
    Kepler {
        /// Semi-major axis, km.
        semi_major_axis_km: f64,
        /// Eccentricity.
        #[serde(default)]
        eccentricity: f64,
        /// Inclination, degrees.
        inclination_deg: f64,
        /// Right ascension of the ascending node, degrees.
        #[serde(default)]
        raan_deg: f64,
        /// Argument of perigee, degrees.
        #[serde(default)]
        arg_perigee_deg: f64,
        /// Mean anomaly at the epoch, degrees.
        #[serde(default)]
        mean_anomaly_deg: f64,
        /// J2 secular drift of node, perigee and mean anomaly.
        #[serde(default)]
        j2: bool,
    },
    /// A two-line element set, propagated by SGP4 from its own epoch.
    Tle {
        /// Line 1 (starts with "1 ").
        line1: String,
        /// Line 2 (starts with "2 ").
        line2: String,
    },
    /// States from outside: the nodes read `nav_msgs/Odometry` on `orbit/odometry`
    /// (`sextant_pipeline::odometry`); a frame more than `max_age_s` from the latest state has
    /// no environment (the simulator skips it, the estimator answers `valid = false`).
    External {
        /// How far a state is carried, s. Default 1.
        #[serde(default = "default_external_max_age_s")]
        max_age_s: f64,
    },
}

fn default_external_max_age_s() -> f64 {
    1.0
}

fn default_sso_altitude_km() -> f64 {
    550.0
}

fn default_ltan_hours() -> f64 {
    10.5
}

impl OrbitConfig {
    /// The orbit, with `epoch` the scenario epoch (the presets' and the elements' epoch).
    pub fn build(&self, epoch: Epoch) -> Result<Orbit> {
        match self {
            OrbitConfig::SunSynchronous { altitude_km, ltan_hours } => {
                Ok(Orbit::Kepler(sun_synchronous(epoch, *altitude_km, *ltan_hours)?))
            }
            OrbitConfig::Geostationary { longitude_deg } => Ok(Orbit::Kepler(geostationary(epoch, *longitude_deg)?)),
            OrbitConfig::Kepler {
                semi_major_axis_km,
                eccentricity,
                inclination_deg,
                raan_deg,
                arg_perigee_deg,
                mean_anomaly_deg,
                j2,
            } => {
                let elements = KeplerElements {
                    semi_major_axis_m: semi_major_axis_km * 1e3,
                    eccentricity: *eccentricity,
                    inclination_rad: inclination_deg.to_radians(),
                    raan_rad: raan_deg.to_radians(),
                    arg_perigee_rad: arg_perigee_deg.to_radians(),
                    mean_anomaly_rad: mean_anomaly_deg.to_radians(),
                };
                Ok(Orbit::Kepler(KeplerOrbit::new(elements, epoch, *j2)?))
            }
            OrbitConfig::Tle { line1, line2 } => Ok(Orbit::Sgp4(Box::new(Sgp4Orbit::from_tle(line1, line2)?))),
            OrbitConfig::External { max_age_s } => Ok(Orbit::External(ExternalOrbit::new(*max_age_s)?)),
        }
    }
}

/// The sun-synchronous LEO preset: circular at `altitude_km`, the J2 inclination that turns the
/// node with the mean Sun, the node at local time `ltan_hours`, the spacecraft at the ascending
/// node at `epoch`.
pub fn sun_synchronous(epoch: Epoch, altitude_km: f64, ltan_hours: f64) -> Result<KeplerOrbit> {
    check(
        altitude_km.is_finite() && (150.0..=6_000.0).contains(&altitude_km),
        "orbit.altitude_km",
        altitude_km,
        "150..=6000 (sun-synchronous orbits exist below ~6000 km)",
    )?;
    check(ltan_hours.is_finite() && (0.0..24.0).contains(&ltan_hours), "orbit.ltan_hours", ltan_hours, "0 <= h < 24")?;
    let a = EARTH_EQUATORIAL_RADIUS_M + altitude_km * 1e3;
    // The node turns at -k cos i ([`KeplerOrbit::new`]): the inclination that makes it the Sun's rate.
    let inclination_rad = (-SUN_SYNCHRONOUS_NODE_RATE_RAD_S / j2_rate_rad_s(a, 0.0)).acos();
    // The mean Sun's right ascension at the epoch: the Sun's direction from the analytic ephemeris.
    let sun = crate::world::ephemeris::earth_heliocentric(crate::world::time::tdb_jd(epoch))?.sun_direction();
    let sun_ra = sun.y.atan2(sun.x);
    let raan_rad = (sun_ra + (ltan_hours - 12.0) / 24.0 * TAU).rem_euclid(TAU);
    let elements = KeplerElements {
        semi_major_axis_m: a,
        eccentricity: 0.0,
        inclination_rad,
        raan_rad,
        arg_perigee_rad: 0.0,
        mean_anomaly_rad: 0.0,
    };
    KeplerOrbit::new(elements, epoch, true)
}

/// The geostationary preset: circular, equatorial, at the radius of one sidereal day's period,
/// over `longitude_deg` east at `epoch` (UT1 = UTC, `crate::world::time`).
pub fn geostationary(epoch: Epoch, longitude_deg: f64) -> Result<KeplerOrbit> {
    check(longitude_deg.is_finite(), "orbit.longitude_deg", longitude_deg, "a finite longitude")?;
    let a = (EARTH_MU_M3_S2 / (EARTH_ROTATION_RAD_S * EARTH_ROTATION_RAD_S)).cbrt();
    let mean_anomaly_rad = (gmst_rad(epoch) + longitude_deg.to_radians()).rem_euclid(TAU);
    let elements = KeplerElements {
        semi_major_axis_m: a,
        eccentricity: 0.0,
        inclination_rad: 0.0,
        raan_rad: 0.0,
        arg_perigee_rad: 0.0,
        mean_anomaly_rad,
    };
    KeplerOrbit::new(elements, epoch, false)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::time::parse_utc;

    fn epoch() -> Epoch {
        parse_utc("2026-03-20T12:00:00").expect("date")
    }

    #[test]
    fn a_two_body_orbit_keeps_its_energy_and_angular_momentum() {
        let el = KeplerElements {
            semi_major_axis_m: 8.0e6,
            eccentricity: 0.1,
            inclination_rad: 0.9,
            raan_rad: 1.0,
            arg_perigee_rad: 2.0,
            mean_anomaly_rad: 0.3,
        };
        let orbit = KeplerOrbit::new(el, epoch(), false).expect("valid");
        let energy = |s: &OrbitState| s.velocity_m_s.norm_squared() / 2.0 - EARTH_MU_M3_S2 / s.position_m.norm();
        let s0 = orbit.state(epoch());
        let h0 = s0.position_m.cross(&s0.velocity_m_s);
        for k in 1..20 {
            let s = orbit.state(crate::world::time::ScenarioClock::new(epoch()).at(f64::from(k) * 517.0));
            assert!((energy(&s) / energy(&s0) - 1.0).abs() < 1e-12);
            assert!((s.position_m.cross(&s.velocity_m_s) - h0).norm() / h0.norm() < 1e-12);
        }
        // Vis-viva fixes the energy: -mu / 2a.
        assert!((energy(&s0) + EARTH_MU_M3_S2 / (2.0 * 8.0e6)).abs() / energy(&s0).abs() < 1e-12);
        // One period later it is back where it started.
        let back = orbit.state(crate::world::time::ScenarioClock::new(epoch()).at(orbit.period_s()));
        assert!((back.position_m - s0.position_m).norm() < 1e-3, "{}", (back.position_m - s0.position_m).norm());
    }

    #[test]
    fn the_velocity_is_the_derivative_of_the_position_with_j2_drift() {
        let orbit = sun_synchronous(epoch(), 550.0, 10.5).expect("preset");
        let clock = crate::world::time::ScenarioClock::new(epoch());
        let h = 0.01;
        for t in [0.0, 1000.0, 40_000.0] {
            let (a, b) = (orbit.state(clock.at(t - h)), orbit.state(clock.at(t + h)));
            let numeric = (b.position_m - a.position_m) / (2.0 * h);
            let v = orbit.state(clock.at(t)).velocity_m_s;
            assert!((numeric - v).norm() < 1e-3, "t {t}: {}", (numeric - v).norm());
        }
    }

    #[test]
    fn the_sun_synchronous_preset_turns_its_node_with_the_sun() {
        let orbit = sun_synchronous(epoch(), 550.0, 10.5).expect("preset");
        let i_deg = orbit.elements().inclination_rad.to_degrees();
        // Published value for 550 km: 97.6°.
        assert!((i_deg - 97.6).abs() < 0.05, "{i_deg}");
        let per_day_deg = orbit.raan_rate_rad_s().to_degrees() * 86_400.0;
        assert!((per_day_deg - 0.985_6).abs() < 1e-3, "{per_day_deg}");
        // LTAN 10:30 at the March equinox (the Sun near RA 0): the node at RA -22.5° = 337.5°.
        assert!(
            (orbit.elements().raan_rad.to_degrees() - 337.5).abs() < 0.5,
            "{}",
            orbit.elements().raan_rad.to_degrees()
        );
        // Period ~95.6 min.
        assert!((orbit.period_s() / 60.0 - 95.6).abs() < 0.2, "{}", orbit.period_s() / 60.0);
    }

    #[test]
    fn the_geostationary_preset_keeps_its_longitude() {
        let e = epoch();
        let orbit = geostationary(e, -75.0).expect("preset");
        let clock = crate::world::time::ScenarioClock::new(e);
        for t in [0.0, 21_600.0, 86_164.0] {
            let s = orbit.state(clock.at(t));
            let (lat, lon) = sub_satellite_point_deg(&s.position_m, clock.at(t));
            assert!((lon + 75.0).abs() < 0.01 && lat.abs() < 1e-6, "t {t}: {lat} {lon}");
            assert!((s.position_m.norm() / 1e3 - 42_164.2).abs() < 0.1);
        }
    }

    #[test]
    fn precession_moves_the_pole_of_date_towards_ra_0h_at_50_arcsec_a_year() {
        // 26 years after J2000: the pole has moved by theta ~ 2004.3"/century x 0.26.
        let tt_jd = crate::world::ephemeris::J2000_JD + 26.0 * 365.25;
        let pole = gcrf_from_mean_of_date(tt_jd) * Vector3::z();
        let theta_arcsec = 2004.3109 * 0.26;
        assert!((pole.x.asin().to_degrees() * 3600.0 - theta_arcsec).abs() < 1.0, "{pole}");
        // The equinox of date slides west: -(zeta + z) ~ -4612"/century in J2000 right ascension.
        let equinox = gcrf_from_mean_of_date(tt_jd) * Vector3::x();
        let ra_arcsec = equinox.y.atan2(equinox.x).to_degrees() * 3600.0;
        assert!((ra_arcsec + 4612.4 * 0.26).abs() < 2.0, "{ra_arcsec}");
    }

    /// An external state carried a second along agrees with the J2-drifting preset it came from
    /// to ~1 cm and ~2 cm/s (J2 is not carried); too old, absent or unphysical states are errors.
    #[test]
    fn an_external_state_is_carried_under_gravity_within_its_age() {
        let e = epoch();
        let kepler = sun_synchronous(e, 550.0, 10.5).expect("preset");
        let clock = crate::world::time::ScenarioClock::new(e);
        let mut ext = ExternalOrbit::new(1.0).unwrap();
        assert!(ext.state(e).unwrap_err().to_string().contains("no external orbit state"));
        ext.set(clock.at(100.0), kepler.state(clock.at(100.0))).unwrap();
        for dt in [-1.0, -0.3, 0.0, 0.5, 1.0] {
            let (got, want) = (ext.state(clock.at(100.0 + dt)).unwrap(), kepler.state(clock.at(100.0 + dt)));
            let dp = (got.position_m - want.position_m).norm();
            let dv = (got.velocity_m_s - want.velocity_m_s).norm();
            assert!(dp < 0.02 && dv < 0.04, "dt {dt}: {dp} m, {dv} m/s");
        }
        assert!(ext.state(clock.at(101.5)).unwrap_err().to_string().contains("max_age_s"));
        let bad = OrbitState { position_m: Vector3::new(1.0, 0.0, 0.0), velocity_m_s: Vector3::zeros() };
        assert!(ext.set(e, bad).is_err());
        let nan = OrbitState { position_m: Vector3::new(f64::NAN, 7e6, 0.0), velocity_m_s: Vector3::zeros() };
        assert!(ext.set(e, nan).is_err());
        assert!(ExternalOrbit::new(0.0).is_err());
        let cfg: OrbitConfig = toml_like(r#"{"kind": "external"}"#);
        assert_eq!(cfg, OrbitConfig::External { max_age_s: 1.0 });
    }

    #[test]
    fn bad_orbits_are_refused_with_the_field() {
        let e = epoch();
        let low = OrbitConfig::Kepler {
            semi_major_axis_km: 6000.0,
            eccentricity: 0.0,
            inclination_deg: 10.0,
            raan_deg: 0.0,
            arg_perigee_deg: 0.0,
            mean_anomaly_deg: 0.0,
            j2: false,
        };
        assert!(low.build(e).expect_err("inside the Earth").to_string().contains("semi_major_axis_km"));
        let nan = OrbitConfig::SunSynchronous { altitude_km: f64::NAN, ltan_hours: 10.0 };
        assert!(nan.build(e).expect_err("NaN").to_string().contains("altitude_km"));
        let tle = OrbitConfig::Tle { line1: "1 garbage".into(), line2: "2 garbage".into() };
        assert!(tle.build(e).expect_err("garbage").to_string().contains("malformed TLE"));
        let inside = OrbitState { position_m: Vector3::new(1e3, 0.0, 0.0), velocity_m_s: Vector3::zeros() };
        assert!(inside.validate().expect_err("km not m").to_string().contains("inside the Earth"));
    }

    #[test]
    fn orbit_configs_read_from_toml_with_defaults() {
        let c: OrbitConfig = toml_like(r#"{"kind": "sun_synchronous"}"#);
        assert_eq!(c, OrbitConfig::SunSynchronous { altitude_km: 550.0, ltan_hours: 10.5 });
        let g: OrbitConfig = toml_like(r#"{"kind": "geostationary", "longitude_deg": 10.0}"#);
        assert_eq!(g, OrbitConfig::Geostationary { longitude_deg: 10.0 });
    }

    fn toml_like(json: &str) -> OrbitConfig {
        serde_json::from_str(json).expect("config")
    }
}
