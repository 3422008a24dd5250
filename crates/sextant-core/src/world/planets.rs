//! The planets Mercury to Neptune as a star tracker sees them: where (astrometric places from the
//! spacecraft) and how bright (V magnitudes by the phase laws of Mallama & Hilton 2018).
//!
//! Conventions (documented once here; `docs/frames.md`, "Planets"):
//! - [`PlanetPlace::direction_icrf`] points **from the spacecraft** to the planet, ICRF axes, unit:
//!   the astrometric place (light time iterated, as the Sun and the Moon in
//!   [`crate::world::solar_system`]); stellar aberration is applied to it as to every star, by
//!   the renderer and the estimator ([`crate::world::aberration`]). No gravitational deflection.
//! - With a JPL file (DE421) the places are those of Mercury (199), Venus (299) and Mars (499)
//!   themselves and of the barycentres of Jupiter to Neptune (5–8; a barycentre is within
//!   ~0.3″ of the planet's centre seen from the Earth: Jupiter's offset from its system's
//!   barycentre is under 1,000 km at 4–6 AU). The phase angle uses the Sun's own position.
//! - With the analytic ephemeris the planets are on the mean Keplerian orbits of E. M. Standish,
//!   "Keplerian Elements for Approximate Positions of the Major Planets" (JPL SSD, Table 1,
//!   1800–2050 AD; stated heliocentric errors 15–600″, Jupiter and Saturn the worst), seen from
//!   the Earth–Moon barycentre's orbit ([`crate::world::ephemeris`]) plus the spacecraft; the
//!   Sun is at the origin. `tests/integration/planets.rs` measures both against skyfield.
//! - [`v_magnitude`]: A. Mallama and J. L. Hilton, "Computing apparent planetary magnitudes for
//!   The Astronomical Almanac", Astronomy and Computing 25 (2018) 10–24, the geocentric
//!   equations (valid for phase angles seen from near the Earth): Mercury eq. 2, Venus 3–4,
//!   Mars 6–7 (without the rotational and seasonal corrections, ±0.06 mag), Jupiter 8–9,
//!   Saturn 10 (globe and rings, the rings' tilt from the IAU pole), Uranus 14 (with the
//!   sub-latitude term), Neptune 16–17 (the magnitude's drift before 2000). A phase angle past
//!   an equation's validity (Saturn over 6.5°, unreachable from the Earth) uses the last valid
//!   equation unchanged.
//!
//! Units: distances in AU where the paper's formulae take them, angles in degrees where the
//! paper's polynomials do (named in every identifier).

use crate::error::Result;
use crate::world::aberration::SPEED_OF_LIGHT_M_S;
use crate::world::ephemeris::{earth_heliocentric, julian_centuries, kepler_icrf, AU_M, SECONDS_PER_CENTURY};
use crate::world::orbit::OrbitState;
use crate::world::solar_system::Ephemeris;
use crate::world::spk::{Spk, EARTH, SSB, SUN};
use crate::world::time::{tdb_jd, tdb_seconds_j2000, Epoch, J2000_JD};
use nalgebra::Vector3;

/// A planet of the Solar System (the Earth is the observer's).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Planet {
    /// Mercury.
    Mercury,
    /// Venus.
    Venus,
    /// Mars.
    Mars,
    /// Jupiter.
    Jupiter,
    /// Saturn.
    Saturn,
    /// Uranus.
    Uranus,
    /// Neptune.
    Neptune,
}

impl Planet {
    /// Every planet, from the Sun out.
    pub const ALL: [Planet; 7] = [
        Planet::Mercury,
        Planet::Venus,
        Planet::Mars,
        Planet::Jupiter,
        Planet::Saturn,
        Planet::Uranus,
        Planet::Neptune,
    ];

    /// Lower-case name: `mercury` … `neptune` (the truth's and the estimator's label).
    pub fn name(self) -> &'static str {
        match self {
            Planet::Mercury => "mercury",
            Planet::Venus => "venus",
            Planet::Mars => "mars",
            Planet::Jupiter => "jupiter",
            Planet::Saturn => "saturn",
            Planet::Uranus => "uranus",
            Planet::Neptune => "neptune",
        }
    }

    /// The planet named `name` ([`Planet::name`]).
    pub fn from_name(name: &str) -> Option<Planet> {
        Planet::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The NAIF id the JPL file is read at: the planet itself for Mercury, Venus and Mars, its
    /// system's barycentre for Jupiter to Neptune (module documentation).
    pub fn naif_id(self) -> i32 {
        match self {
            Planet::Mercury => 199,
            Planet::Venus => 299,
            Planet::Mars => 499,
            Planet::Jupiter => 5,
            Planet::Saturn => 6,
            Planet::Uranus => 7,
            Planet::Neptune => 8,
        }
    }

    /// Standish's Table 1 (J2000 ecliptic and equinox, 1800–2050 AD): for each of a (AU), e,
    /// I, L, ϖ, Ω (degrees) the value at J2000 and the rate per Julian century.
    fn elements(self) -> [[f64; 2]; 6] {
        match self {
            Planet::Mercury => [
                [0.387_099_27, 0.000_000_37],
                [0.205_635_93, 0.000_019_06],
                [7.004_979_02, -0.005_947_49],
                [252.250_323_50, 149_472.674_111_75],
                [77.457_796_28, 0.160_476_89],
                [48.330_765_93, -0.125_340_81],
            ],
            Planet::Venus => [
                [0.723_335_66, 0.000_003_90],
                [0.006_776_72, -0.000_041_07],
                [3.394_676_05, -0.000_788_90],
                [181.979_099_50, 58_517.815_387_29],
                [131.602_467_18, 0.002_683_29],
                [76.679_842_55, -0.277_694_18],
            ],
            Planet::Mars => [
                [1.523_710_34, 0.000_018_47],
                [0.093_394_10, 0.000_078_82],
                [1.849_691_42, -0.008_131_31],
                [-4.553_432_05, 19_140.302_684_99],
                [-23.943_629_59, 0.444_410_88],
                [49.559_538_91, -0.292_573_43],
            ],
            Planet::Jupiter => [
                [5.202_887_00, -0.000_116_07],
                [0.048_386_24, -0.000_132_53],
                [1.304_396_95, -0.001_837_14],
                [34.396_440_51, 3_034.746_127_75],
                [14.728_479_83, 0.212_526_68],
                [100.473_909_09, 0.204_691_06],
            ],
            Planet::Saturn => [
                [9.536_675_94, -0.001_250_60],
                [0.053_861_79, -0.000_509_91],
                [2.485_991_87, 0.001_936_09],
                [49.954_244_23, 1_222.493_622_01],
                [92.598_878_31, -0.418_972_16],
                [113.662_424_48, -0.288_677_94],
            ],
            Planet::Uranus => [
                [19.189_164_64, -0.001_961_76],
                [0.047_257_44, -0.000_043_97],
                [0.772_637_83, -0.002_429_39],
                [313.238_104_51, 428.482_027_85],
                [170.954_276_30, 0.408_052_81],
                [74.016_925_03, 0.042_405_89],
            ],
            Planet::Neptune => [
                [30.069_922_76, 0.000_262_91],
                [0.008_590_48, 0.000_051_05],
                [1.770_043_47, 0.000_353_72],
                [-55.120_029_69, 218.459_453_25],
                [44.964_762_27, -0.322_414_64],
                [131.784_225_74, -0.005_086_64],
            ],
        }
    }

    /// The planet's heliocentric position, m, ICRF axes, on Standish's mean orbit at `tdb_jd`.
    pub fn heliocentric_analytic_m(self, tdb_jd: f64) -> Result<Vector3<f64>> {
        let t = julian_centuries(tdb_jd)?;
        let deg = std::f64::consts::PI / 180.0;
        let el = self.elements();
        let at = |k: usize| el[k][0] + el[k][1] * t;
        let (position_m, _) = kepler_icrf(
            at(0),
            at(1),
            at(2) * deg,
            at(3) * deg,
            at(4) * deg,
            at(5) * deg,
            el[3][1] * deg / SECONDS_PER_CENTURY,
        );
        Ok(position_m)
    }
}

/// A planet seen from the spacecraft at one instant (module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanetPlace {
    /// Which planet.
    pub planet: Planet,
    /// Unit direction from the spacecraft, ICRF axes: the astrometric place (no aberration).
    pub direction_icrf: Vector3<f64>,
    /// From the spacecraft to the planet (when the light left it), AU.
    pub distance_au: f64,
    /// From the Sun to the planet (when the light left it), AU.
    pub sun_distance_au: f64,
    /// The angle Sun–planet–spacecraft, degrees.
    pub phase_angle_deg: f64,
    /// Johnson V magnitude ([`v_magnitude`]).
    pub v_mag: f64,
}

/// The north poles (IAU WGCCRE 2015, at J2000; their precession is far below what the ring tilt
/// needs): right ascension and declination, degrees.
const SATURN_POLE_RA_DEC_DEG: (f64, f64) = (40.589, 83.537);
const URANUS_POLE_RA_DEC_DEG: (f64, f64) = (257.311, -15.175);

fn unit_from_ra_dec_deg((ra, dec): (f64, f64)) -> Vector3<f64> {
    let (ra, dec) = (ra.to_radians(), dec.to_radians());
    Vector3::new(dec.cos() * ra.cos(), dec.cos() * ra.sin(), dec.sin())
}

/// The planetocentric latitude, degrees, of the point under `from` (a direction from the planet),
/// for a planet whose pole is `pole`.
fn sub_latitude_deg(pole: &Vector3<f64>, from_planet: &Vector3<f64>) -> f64 {
    90.0 - pole.angle(from_planet).to_degrees()
}

/// The V magnitude of `planet` at `sun_to_planet_au` and `observer_to_planet_au` (vectors, AU,
/// ICRF) on `tdb_jd` (for Neptune's secular drift): Mallama & Hilton (2018), module
/// documentation.
pub fn v_magnitude(
    planet: Planet,
    sun_to_planet_au: &Vector3<f64>,
    observer_to_planet_au: &Vector3<f64>,
    tdb_jd: f64,
) -> f64 {
    let r = sun_to_planet_au.norm();
    let delta = observer_to_planet_au.norm();
    let a = sun_to_planet_au.angle(observer_to_planet_au).to_degrees();
    let distance = 5.0 * (r * delta).log10();
    let poly = |c: &[f64]| c.iter().rev().fold(0.0, |acc, k| acc * a + k);
    let unit_distance = match planet {
        // Eq. 2.
        Planet::Mercury => poly(&[-0.613, 6.3280e-02, -1.6336e-03, 3.3644e-05, -3.4265e-07, 1.6893e-09, -3.0334e-12]),
        // Eqs. 3 and 4 (the second for the thin crescent).
        Planet::Venus if a <= 163.7 => poly(&[-4.384, -1.044e-03, 3.687e-04, -2.814e-06, 8.938e-09]),
        Planet::Venus => poly(&[236.05828, -2.81914, 8.39034e-03]),
        // Eqs. 6 and 7.
        Planet::Mars if a <= 50.0 => poly(&[-1.601, 2.267e-02, -1.302e-04]),
        Planet::Mars => poly(&[-0.367, -0.02573, 3.445e-04]),
        // Eqs. 8 and 9.
        Planet::Jupiter if a <= 12.0 => poly(&[-9.395, -3.7e-04, 6.16e-04]),
        Planet::Jupiter => {
            let x = a / 180.0;
            -9.428
                - 2.5
                    * (1.0 - 1.507 * x - 0.363 * x * x - 0.062 * x.powi(3) + 2.809 * x.powi(4) - 1.876 * x.powi(5))
                        .log10()
        }
        // Eq. 10: the rings' tilt is the geometric mean of the Sun's and the observer's
        // saturnicentric latitudes (zero when they are on opposite sides of the ring plane).
        Planet::Saturn => {
            let pole = unit_from_ra_dec_deg(SATURN_POLE_RA_DEC_DEG);
            let sun_lat = sub_latitude_deg(&pole, &-sun_to_planet_au);
            let observer_lat = sub_latitude_deg(&pole, &-observer_to_planet_au);
            let product = sun_lat * observer_lat;
            let tilt = if product > 0.0 { product.sqrt().to_radians() } else { 0.0 };
            -8.914 - 1.825 * tilt.sin() + 0.026 * a - 0.378 * tilt.sin() * (-2.25 * a).exp()
        }
        // Eq. 14 (the phase term only past 3.1°, where it was measured).
        Planet::Uranus => {
            let pole = unit_from_ra_dec_deg(URANUS_POLE_RA_DEC_DEG);
            let lat = (sub_latitude_deg(&pole, &-sun_to_planet_au).abs()
                + sub_latitude_deg(&pole, &-observer_to_planet_au).abs())
                / 2.0;
            let phase = if a > 3.1 { 6.587e-3 * a + 1.045e-4 * a * a } else { 0.0 };
            -7.110 - 8.4e-4 * lat + phase
        }
        // Eqs. 16 and 17: -6.89 until 1980, brightening 0.0054 a year to -7.00 from 2000.
        Planet::Neptune => {
            let year = 2000.0 + (tdb_jd - J2000_JD) / 365.25;
            let at_unit = (-6.89 - 0.0054 * (year - 1980.0)).clamp(-7.00, -6.89);
            let phase = if a > 1.9 { 7.944e-3 * a + 9.617e-5 * a * a } else { 0.0 };
            at_unit + phase
        }
    };
    distance + unit_distance
}

impl Ephemeris {
    /// Every planet seen from a spacecraft in `spacecraft` state (geocentric, GCRF) at `at`
    /// (module documentation), in [`Planet::ALL`] order.
    pub fn planets(&self, at: Epoch, spacecraft: &OrbitState) -> Result<[PlanetPlace; 7]> {
        spacecraft.validate()?;
        self.planets_from(at, spacecraft)
    }

    /// The planets from the Earth's centre (the places almanacs tabulate).
    pub fn planets_geocentric(&self, at: Epoch) -> Result<[PlanetPlace; 7]> {
        self.planets_from(at, &OrbitState { position_m: Vector3::zeros(), velocity_m_s: Vector3::zeros() })
    }

    fn planets_from(&self, at: Epoch, spacecraft: &OrbitState) -> Result<[PlanetPlace; 7]> {
        let jd = tdb_jd(at);
        let places: Vec<PlanetPlace> = match self {
            Ephemeris::Analytic => {
                let observer = earth_heliocentric(jd)?.position_m + spacecraft.position_m;
                Planet::ALL
                    .iter()
                    .map(|&planet| {
                        let sun = Vector3::zeros();
                        place(planet, jd, &observer, |light_time_s| {
                            Ok((planet.heliocentric_analytic_m(jd - light_time_s / 86_400.0)?, sun))
                        })
                    })
                    .collect::<Result<_>>()?
            }
            Ephemeris::Jpl(spk) => {
                let et = tdb_seconds_j2000(at);
                let observer = spk.state(EARTH, SSB, et)?.0 + spacecraft.position_m;
                Planet::ALL
                    .iter()
                    .map(|&planet| place(planet, jd, &observer, |light_time_s| jpl_at(spk, planet, et - light_time_s)))
                    .collect::<Result<_>>()?
            }
        };
        Ok(places.try_into().expect("one place per planet"))
    }
}

/// The planet's and the Sun's barycentric positions, m, at `et_s`.
fn jpl_at(spk: &Spk, planet: Planet, et_s: f64) -> Result<(Vector3<f64>, Vector3<f64>)> {
    Ok((spk.state(planet.naif_id(), SSB, et_s)?.0, spk.state(SUN, SSB, et_s)?.0))
}

/// The place of `planet` from `observer_m`, with `positions(light_time_s)` giving the planet's
/// and the Sun's positions (m, one origin) that long before `jd`.
fn place(
    planet: Planet,
    jd: f64,
    observer_m: &Vector3<f64>,
    positions: impl Fn(f64) -> Result<(Vector3<f64>, Vector3<f64>)>,
) -> Result<PlanetPlace> {
    let (mut planet_m, mut sun_m) = positions(0.0)?;
    // Three iterations: Neptune's 4-hour light time is then good to well under a millisecond.
    for _ in 0..3 {
        let light_time_s = (planet_m - observer_m).norm() / SPEED_OF_LIGHT_M_S;
        (planet_m, sun_m) = positions(light_time_s)?;
    }
    let relative_au = (planet_m - observer_m) / AU_M;
    let sun_to_planet_au = (planet_m - sun_m) / AU_M;
    Ok(PlanetPlace {
        planet,
        direction_icrf: relative_au.normalize(),
        distance_au: relative_au.norm(),
        sun_distance_au: sun_to_planet_au.norm(),
        phase_angle_deg: sun_to_planet_au.angle(&relative_au).to_degrees(),
        v_mag: v_magnitude(planet, &sun_to_planet_au, &relative_au, jd),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_planet_has_its_name_back() {
        for p in Planet::ALL {
            assert_eq!(Planet::from_name(p.name()), Some(p));
        }
        assert_eq!(Planet::from_name("pluto"), None);
    }

    #[test]
    fn magnitudes_at_opposition_are_the_almanac_s() {
        // At opposition (phase 0) the magnitude is the unit-distance constant plus 5 log(r Δ):
        // Jupiter at 5.0 AU from the Sun and 4.0 from the Earth: -9.395 + 5 log10(20) = -2.89.
        let sun_to = Vector3::new(5.0, 0.0, 0.0);
        let obs_to = Vector3::new(4.0, 0.0, 0.0);
        let v = v_magnitude(Planet::Jupiter, &sun_to, &obs_to, J2000_JD);
        assert!((v - (-9.395 + 5.0 * 20f64.log10())).abs() < 1e-12, "{v}");
        // Mars at 1.5 / 0.5 AU: -1.601 + 5 log10(0.75) = -2.226.
        let v = v_magnitude(Planet::Mars, &Vector3::new(1.5, 0.0, 0.0), &Vector3::new(0.5, 0.0, 0.0), J2000_JD);
        assert!((v - (-1.601 + 5.0 * 0.75f64.log10())).abs() < 1e-12, "{v}");
        // Neptune: -6.89 before 1980, -7.00 after 2000.
        let n =
            |jd: f64| v_magnitude(Planet::Neptune, &Vector3::new(30.0, 0.0, 0.0), &Vector3::new(29.0, 0.0, 0.0), jd);
        let d = 5.0 * (30.0f64 * 29.0).log10();
        assert!((n(J2000_JD - 30.0 * 365.25) - d + 6.89).abs() < 1e-9 && (n(J2000_JD + 3650.0) - d + 7.0).abs() < 1e-9);
    }

    #[test]
    fn a_crescent_is_fainter_than_a_full_disc() {
        // Venus at 0.72 AU from the Sun seen at 0.3 AU: full (phase 0) vs at quadrature-like phase.
        let full = v_magnitude(Planet::Venus, &Vector3::new(0.72, 0.0, 0.0), &Vector3::new(0.3, 0.0, 0.0), J2000_JD);
        let crescent =
            v_magnitude(Planet::Venus, &Vector3::new(0.72, 0.0, 0.0), &Vector3::new(0.0, 0.3, 0.0), J2000_JD);
        assert!(crescent > full + 0.5, "{full} {crescent}");
    }

    #[test]
    fn the_analytic_orbits_have_their_semi_major_axes() {
        for p in Planet::ALL {
            let a_au = p.elements()[0][0];
            let e = p.elements()[1][0];
            for jd in [J2000_JD, J2000_JD + 9000.0] {
                let r_au = p.heliocentric_analytic_m(jd).unwrap().norm() / AU_M;
                assert!(r_au > a_au * (1.0 - e) * 0.999 && r_au < a_au * (1.0 + e) * 1.001, "{p:?} {r_au}");
            }
        }
    }
}
