//! The per-frame astronomy: the Earth's ephemeris for a date and the aberration of the stars in
//! view (issue 15's budget: ephemeris and orbit ≤ 0.1 ms a frame).
//!
//! `cargo bench -p sextant-core --bench astro`. The DE421 benchmark reads `data/de421.bsp`
//! (`python3 data/fetch_de421.py`).

#![allow(missing_docs)] // criterion_group! generates an undocumented function

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use sextant_core::world::aberration::apparent_from_catalog;
use sextant_core::world::ephemeris::earth_heliocentric;
use sextant_core::world::orbit::{sun_synchronous, Sgp4Orbit};
use sextant_core::world::solar_system::Ephemeris;
use sextant_core::world::spk::Spk;
use sextant_core::world::time::{parse_utc, ScenarioClock};
use std::hint::black_box;
use std::sync::Arc;

fn astro(c: &mut Criterion) {
    c.bench_function("ephemeris_earth_heliocentric", |b| {
        b.iter(|| black_box(earth_heliocentric(black_box(2_461_120.5)).expect("in range")))
    });
    // ~400 stars: the dense Orion field to V 7.5 (benches/frames.rs).
    let stars: Vec<Vector3<f64>> = (0..400)
        .map(|k| {
            let t = f64::from(k) * 0.001;
            Vector3::new(1.0, t.sin(), t.cos() * 0.1).normalize()
        })
        .collect();
    let v = earth_heliocentric(2_461_120.5).expect("in range").velocity_m_s + Vector3::new(0.0, 7_500.0, 0.0);
    c.bench_function("aberration_apparent_400_stars", |b| {
        b.iter(|| {
            black_box(&stars).iter().map(|u| apparent_from_catalog(*u, v).expect("valid")).fold(0.0, |s, a| s + a.x)
        })
    });
}

/// One frame's environment: the instant, the orbit state, the Sun, Moon and Earth seen from it.
fn environment(c: &mut Criterion) {
    let epoch = parse_utc("2026-03-20T12:00:00").expect("date");
    let clock = ScenarioClock::new(epoch);
    let kepler = sun_synchronous(epoch, 550.0, 10.5).expect("preset");
    c.bench_function("orbit_kepler_j2_state", |b| b.iter(|| black_box(kepler.state(clock.at(black_box(1234.5))))));
    let sgp4 = Sgp4Orbit::from_tle(
        "1 99999U 26001A   26172.50000000  .00000500  00000-0  25000-4 0  9993",
        "2 99999  97.5977 270.0000 0001000  90.0000 270.0000 15.15000000    12",
    )
    .expect("TLE");
    c.bench_function("orbit_sgp4_state_gcrf", |b| {
        b.iter(|| black_box(sgp4.state(clock.at(black_box(1234.5))).expect("SGP4")))
    });
    let state = kepler.state(epoch);
    c.bench_function("bodies_analytic", |b| {
        b.iter(|| black_box(Ephemeris::Analytic.seen_from(clock.at(black_box(60.0)), &state).expect("bodies")))
    });
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/de421.bsp");
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e} (python3 data/fetch_de421.py)"));
    let jpl = Ephemeris::Jpl(Arc::new(Spk::parse(bytes).expect("DE421")));
    c.bench_function("bodies_de421", |b| {
        b.iter(|| black_box(jpl.seen_from(clock.at(black_box(60.0)), &state).expect("bodies")))
    });
}

criterion_group!(benches, astro, environment);
criterion_main!(benches);
