//! The time scales, the orbit, the ephemerides and the apparent places of Sextant's core
//! (`sextant_core::{time, orbit, spk, solar_system, aberration}`) against skyfield, an
//! independent implementation (Brandon Rhodes' Python package, on the DE421 file that PyPI's
//! `skyfield-data` ships): `tests/integration/skyfield_reference.py` computes the reference.
//!
//! Bounds (issue 15): the Sun's and the Moon's directions within 0.01°, the apparent place of
//! stars within 0.1″. Where Sextant and skyfield read the same file the agreement is far tighter,
//! and the tests hold it to what the models' documentation claims; the printed worst cases are
//! the figures in `docs/conventions.md`.

use nalgebra::Vector3;
use serde_json::{json, Value};
use sextant_core::units::ARCSEC_PER_RAD;
use sextant_core::world::aberration::apparent_from_catalog;
use sextant_core::world::ephemeris::AU_M;
use sextant_core::world::orbit::{OrbitState, Sgp4Orbit};
use sextant_core::world::planets::{v_magnitude, Planet};
use sextant_core::world::solar_system::Ephemeris;
use sextant_core::world::spk::Spk;
use sextant_core::world::time::{parse_utc, tdb_jd, tdb_seconds_j2000};
use std::process::Command;
use std::sync::{Arc, OnceLock};

/// A sun-synchronous TLE made for the test (epoch 2026 day 172.5, 97.6°, 15.15 revolutions a day,
/// checksums valid).
const TLE: [&str; 2] = [
    "1 99999U 26001A   26172.50000000  .00000500  00000-0  25000-4 0  9993",
    "2 99999  97.5977 270.0000 0001000  90.0000 270.0000 15.15000000    12",
];

/// Stars spread over the sky (RA, Dec degrees), from the ecliptic poles to the equator.
const STARS: [[f64; 2]; 8] = [
    [0.0, 0.0],
    [90.0, 66.56],
    [270.0, -66.56],
    [45.0, 30.0],
    [135.0, -45.0],
    [200.0, 10.0],
    [300.0, 60.0],
    [10.0, -80.0],
];

fn geocentric_dates() -> Vec<String> {
    // Every 151.7 days from 2000 to 2049 at varied hours: all seasons, all lunar phases.
    let start = parse_utc("2000-01-03T00:00:00").expect("date");
    (0..120)
        .map(|k| {
            let e = sextant_core::world::time::ScenarioClock::new(start)
                .at(f64::from(k) * 151.7 * 86_400.0 + f64::from(k % 7) * 3_333.0);
            iso(e)
        })
        .collect()
}

fn satellite_dates() -> Vec<String> {
    // Two days around the TLE's epoch, every 37 minutes: many orbits, every orbit phase.
    let start = parse_utc("2026-06-20T12:00:00").expect("date");
    (0..80).map(|k| iso(sextant_core::world::time::ScenarioClock::new(start).at(f64::from(k) * 37.0 * 60.0))).collect()
}

fn iso(e: sextant_core::world::time::Epoch) -> String {
    let (y, mo, d, h, mi, s, ns) = e.to_gregorian_utc();
    format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}.{:06}", ns / 1000)
}

/// skyfield's answers, computed once for all tests.
fn reference() -> &'static Value {
    static REF: OnceLock<Value> = OnceLock::new();
    REF.get_or_init(|| {
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/integration/skyfield_reference.py");
        let request = json!({"dates": geocentric_dates(), "tle": TLE, "sat_dates": satellite_dates(), "stars": STARS});
        let out = Command::new("python3").args([script, &request.to_string()]).output().expect("python3");
        assert!(
            out.status.success(),
            "skyfield reference failed (pip install skyfield==1.55 skyfield-data==7.0.0): {}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).expect("skyfield's JSON")
    })
}

fn de421() -> Ephemeris {
    let path = reference()["de421_path"].as_str().expect("path");
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    Ephemeris::Jpl(Arc::new(Spk::parse(bytes).expect("DE421 parses")))
}

fn vec3(v: &Value) -> Vector3<f64> {
    let a: Vec<f64> = serde_json::from_value(v.clone()).expect("3-vector");
    Vector3::new(a[0], a[1], a[2])
}

/// The angle between two directions, arcseconds: atan2 of the cross and dot products (the acos
/// of nalgebra's `angle` cannot resolve below ~0.003").
fn arcsec(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b)) * ARCSEC_PER_RAD
}

#[test]
fn utc_to_tdb_matches_skyfield() {
    let mut worst_s = 0.0f64;
    for (iso, r) in geocentric_dates().iter().zip(reference()["geocentric"].as_array().expect("list")) {
        let ours = tdb_jd(parse_utc(iso).expect("date"));
        worst_s = worst_s.max((ours - r["tdb_jd"].as_f64().expect("jd")).abs() * 86_400.0);
    }
    eprintln!("UTC -> TDB vs skyfield over 120 dates 2000-2049: worst {:.1} us", worst_s * 1e6);
    // hifitime's TDB - TT is a two-term series (~30 us); skyfield's a longer one.
    assert!(worst_s < 1e-4, "{worst_s} s");
}

#[test]
fn de421_read_by_sextant_matches_skyfield_and_the_analytic_ephemeris_keeps_its_stated_accuracy() {
    let jpl = de421();
    let (mut sun_jpl, mut moon_jpl, mut moon_km, mut v_jpl) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut sun_an, mut moon_an, mut v_an) = (0.0f64, 0.0f64, 0.0f64);
    for (iso, r) in geocentric_dates().iter().zip(reference()["geocentric"].as_array().expect("list")) {
        let at = parse_utc(iso).expect("date");
        let (sun, moon, v) = (vec3(&r["sun_m"]), vec3(&r["moon_m"]), vec3(&r["earth_velocity_m_s"]));
        let ours = jpl.geocentric(at).expect("in DE421's span");
        sun_jpl = sun_jpl.max(arcsec(&ours.sun_m, &sun));
        moon_jpl = moon_jpl.max(arcsec(&ours.moon_m, &moon));
        moon_km = moon_km.max((ours.moon_m - moon).norm() / 1e3);
        v_jpl = v_jpl.max((ours.observer_velocity_m_s - v).norm());
        let analytic = Ephemeris::Analytic.geocentric(at).expect("in range");
        sun_an = sun_an.max(arcsec(&analytic.sun_m, &sun));
        moon_an = moon_an.max(arcsec(&analytic.moon_m, &moon));
        // The analytic velocity is heliocentric; the Sun moves ~13 m/s about the barycentre.
        v_an = v_an.max((analytic.observer_velocity_m_s - v).norm());
    }
    eprintln!(
        "DE421 (Sextant's SPK reader) vs skyfield, 120 dates 2000-2049: Sun {:.3} mas, Moon {:.3} mas \
         ({:.1} mm), Earth velocity {:.3} mm/s worst",
        sun_jpl * 1e3,
        moon_jpl * 1e3,
        moon_km * 1e6,
        v_jpl * 1e3
    );
    eprintln!(
        "analytic ephemeris vs skyfield/DE421: Sun {sun_an:.1}\", Moon {:.3} deg, velocity {v_an:.1} m/s worst",
        moon_an / 3600.0
    );
    // Same file, same light time: agreement to the milliarcsecond and the metre.
    assert!(sun_jpl < 0.001 && moon_jpl < 0.001, "Sun {sun_jpl}\" Moon {moon_jpl}\"");
    assert!(moon_km < 0.01 && v_jpl < 0.001, "Moon {moon_km} km, v {v_jpl} m/s");
    // The analytic theories: the Sun within the 0.01 deg, the Moon within the Almanac's
    // stated 0.3 deg (longitude) and 0.2 deg (latitude), combined.
    assert!(sun_an < 36.0, "analytic Sun {sun_an}\"");
    assert!(moon_an < 0.36 * 3600.0, "analytic Moon {} deg", moon_an / 3600.0);
    assert!(v_an < 145.0, "analytic velocity {v_an} m/s (145 m/s is 0.1\" of aberration)");
}

/// The planets (`sextant_core::world::planets`) against skyfield on the same DE421 file: the
/// astrometric places from the Earth's centre, and the magnitudes of Mallama & Hilton (2018)
/// against skyfield's `planetary_magnitude` (an independent implementation of the same paper).
/// skyfield puts the Sun at the barycentre for the phase angle; Sextant uses the Sun's own
/// place, so the formulae are compared on skyfield's geometry and the geometry's own effect is
/// reported beside it. The analytic ephemeris (Standish's mean orbits) is held to its stated
/// heliocentric errors seen from the Earth.
#[test]
fn planets_match_skyfield_in_place_and_magnitude() {
    let jpl = de421();
    let spk =
        Spk::parse(std::fs::read(reference()["de421_path"].as_str().expect("path")).expect("DE421")).expect("DE421");
    let mut place_mas = [0.0f64; 7];
    let mut analytic_arcsec = [0.0f64; 7];
    let (mut formula, mut geometry) = ([0.0f64; 7], [0.0f64; 7]);
    for (iso, r) in geocentric_dates().iter().zip(reference()["geocentric"].as_array().expect("list")) {
        let at = parse_utc(iso).expect("date");
        let ours = jpl.planets_geocentric(at).expect("in DE421's span");
        let analytic = Ephemeris::Analytic.planets_geocentric(at).expect("in range");
        let earth_ssb_au = spk.state(399, 0, tdb_seconds_j2000(at)).expect("earth").0 / AU_M;
        for (k, theirs) in r["planets"].as_array().expect("planets").iter().enumerate() {
            let position = vec3(&theirs["position_m"]);
            let v = theirs["v_mag"].as_f64().expect("magnitude");
            place_mas[k] = place_mas[k].max(arcsec(&ours[k].direction_icrf, &position) * 1e3);
            analytic_arcsec[k] = analytic_arcsec[k].max(arcsec(&analytic[k].direction_icrf, &position));
            // skyfield's geometry: the Sun at the barycentre.
            let observer_to_planet_au = position / AU_M;
            let sun_to_planet_au = earth_ssb_au + observer_to_planet_au;
            let on_theirs = v_magnitude(ours[k].planet, &sun_to_planet_au, &observer_to_planet_au, tdb_jd(at));
            formula[k] = formula[k].max((on_theirs - v).abs());
            geometry[k] = geometry[k].max((ours[k].v_mag - v).abs());
        }
    }
    for (k, p) in Planet::ALL.iter().enumerate() {
        eprintln!(
            "{:8} vs skyfield, 120 dates 2000-2049: DE421 place {:.3} mas, analytic {:.0}\"; magnitude {:.4} \
             (the same geometry), {:.3} with the Sun's own place",
            p.name(),
            place_mas[k],
            analytic_arcsec[k],
            formula[k],
            geometry[k]
        );
    }
    // The same file and light time: the milliarcsecond.
    assert!(place_mas.iter().all(|&m| m < 1.0), "{place_mas:?} mas");
    // The same equations: to rounding, but for the poles of Saturn's and Uranus's latitudes
    // (skyfield's at date, Sextant's IAU J2000 ones).
    assert!(formula.iter().all(|&d| d < 0.01), "{formula:?} mag");
    // The Sun's offset from the barycentre (up to 0.0102 AU) changes r and the phase angle:
    // Mercury, at 0.31-0.47 AU, the most: 5 log10(1 + 0.0102 / 0.307) = 0.07 from r alone, as
    // much again from the phase angle (up to 1.9° at 0.06 mag/°). Measured: 0.134.
    assert!(geometry.iter().all(|&d| d < 0.2), "{geometry:?} mag");
    // Standish's stated heliocentric errors (15-600") seen from the Earth (Δ down to 0.27 AU
    // for Venus, 0.37 for Mars), plus the Earth's own 20": well under a degree.
    assert!(analytic_arcsec.iter().all(|&a| a < 3600.0), "{analytic_arcsec:?} arcsec");
}

#[test]
fn sgp4_in_gcrf_the_bodies_and_apparent_star_places_from_a_satellite_match_skyfield() {
    let jpl = de421();
    let orbit = Sgp4Orbit::from_tle(TLE[0], TLE[1]).expect("TLE");
    let (mut p_worst_m, mut v_worst_m_s, mut sun_worst, mut moon_worst, mut star_worst) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut star_uncorrected = 0.0f64;
    let mut star_checks = 0;
    for (iso, r) in satellite_dates().iter().zip(reference()["satellite"].as_array().expect("list")) {
        let at = parse_utc(iso).expect("date");
        let state = orbit.state(at).expect("SGP4");
        p_worst_m = p_worst_m.max((state.position_m - vec3(&r["position_m"])).norm());
        v_worst_m_s = v_worst_m_s.max((state.velocity_m_s - vec3(&r["velocity_m_s"])).norm());
        let bodies = jpl.seen_from(at, &state).expect("bodies");
        sun_worst = sun_worst.max(arcsec(&bodies.sun_m, &vec3(&r["sun_m"])));
        moon_worst = moon_worst.max(arcsec(&bodies.moon_m, &vec3(&r["moon_m"])));
        // Skyfield's apparent place adds the Sun's light deflection: 0.004" x cot(elongation/2),
        // under 0.025" beyond 20 deg from the Sun, where a star tracker can see.
        for ([ra, dec], apparent) in STARS.iter().zip(r["stars"].as_array().expect("stars")) {
            let (ra, dec) = (ra.to_radians(), dec.to_radians());
            let catalog = Vector3::new(dec.cos() * ra.cos(), dec.cos() * ra.sin(), dec.sin());
            if catalog.angle(&bodies.sun_m).to_degrees() < 20.0 {
                continue;
            }
            let ours = apparent_from_catalog(catalog, bodies.observer_velocity_m_s).expect("aberration");
            star_worst = star_worst.max(arcsec(&ours, &vec3(apparent)));
            star_uncorrected = star_uncorrected.max(arcsec(&catalog, &vec3(apparent)));
            star_checks += 1;
        }
    }
    eprintln!(
        "SGP4 + TEME->GCRF vs skyfield, 80 times over 2 days: position {:.3} km, velocity {v_worst_m_s:.3} m/s worst; \
         from the satellite: Sun {sun_worst:.3}\", Moon {moon_worst:.3}\"; apparent stars ({star_checks} checks) \
         {star_worst:.4}\" worst (aberration itself up to {star_uncorrected:.1}\")",
        p_worst_m / 1e3
    );
    // Nutation and the equation of the equinoxes are neglected (crate::orbit): <= ~20", 0.7 km.
    assert!(p_worst_m < 1_000.0, "position {p_worst_m} m");
    assert!(v_worst_m_s < 1.0, "velocity {v_worst_m_s} m/s");
    assert!(sun_worst < 36.0 && moon_worst < 36.0, "Sun {sun_worst}\" Moon {moon_worst}\" (0.01 deg = 36\")");
    assert!(star_worst < 0.1, "apparent places {star_worst}\"");
    assert!(star_uncorrected > 15.0, "the test needs aberration to be visible: {star_uncorrected}\"");
    assert!(star_checks > 400, "{star_checks}");
}

#[test]
fn an_external_state_in_the_wrong_units_is_refused_before_any_ephemeris_is_read() {
    let at = parse_utc("2026-06-21T00:00:00").expect("date");
    let km = OrbitState { position_m: Vector3::new(7000.0, 0.0, 0.0), velocity_m_s: Vector3::new(0.0, 7.5, 0.0) };
    let err = Ephemeris::Analytic.seen_from(at, &km).expect_err("km");
    assert!(err.to_string().contains("inside the Earth"), "{err}");
}
