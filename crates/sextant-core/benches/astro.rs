//! The per-frame astronomy: the Earth's ephemeris for a date and the aberration of the stars in
//! view (issue 15's budget: ephemeris and orbit ≤ 0.1 ms a frame).
//!
//! `cargo bench -p sextant-core --bench astro`.

#![allow(missing_docs)] // criterion_group! generates an undocumented function

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use sextant_core::aberration::apparent_from_catalog;
use sextant_core::ephemeris::earth_heliocentric;
use std::hint::black_box;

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

criterion_group!(benches, astro);
criterion_main!(benches);
