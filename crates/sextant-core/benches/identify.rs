//! Star identification: lost-in-space and tracking on the detections of rendered frames.
//!
//! `cargo bench -p sextant-core --bench identify`. Synthetic sky (Hipparcos counts to V 7.5),
//! default camera and noise; 16 seeded attitudes, cycled. The database build is timed once and
//! printed.

#![allow(missing_docs)] // criterion_group! generates an undocumented function

use criterion::{criterion_group, criterion_main, Criterion};
use sextant_core::attitude::Attitude;
use sextant_core::catalog::default_synthetic_catalog;
use sextant_core::measure::detect::DetectionConfig;
use sextant_core::measure::identify::{lost_in_space, track, Database, IdentifyConfig, Observed};
use sextant_core::measure::observe;
use sextant_core::sim::frame::{FixedPattern, FrameModel};
use sextant_core::sim::sky::stars_in_view;
use std::hint::black_box;

fn identification(c: &mut Criterion) {
    let catalog = default_synthetic_catalog().expect("catalog");
    let model = FrameModel::default();
    let cam = model.camera;
    let cfg = IdentifyConfig::for_camera(cam.half_diagonal_fov_rad(), cam.focal_length_px());
    let t0 = std::time::Instant::now();
    let db = Database::build(&catalog, cfg);
    eprintln!(
        "database: {} pattern stars, {} patterns, built in {:.2} s",
        db.pattern_stars(),
        db.patterns(),
        t0.elapsed().as_secs_f64()
    );
    let pattern = FixedPattern::new(&model);
    let mut rng = sextant_core::rng::stream(5, &[]);
    let scenes: Vec<(Vec<Observed>, Attitude)> = (0..16u64)
        .map(|k| {
            let truth = Attitude::random(&mut rng);
            let stars: Vec<_> = stars_in_view(&catalog, &model, &truth, [0.0; 3], 7.5, 6.0)
                .expect("view")
                .iter()
                .map(|t| t.pixel_star())
                .collect();
            let frame = model.render(&stars, &pattern, 1, k).expect("render");
            let obs = observe(&frame, &model.instrument(), &DetectionConfig::default()).expect("detect");
            (obs, truth)
        })
        .collect();
    let mut i = 0;
    c.bench_function("lost_in_space_default_camera", |b| {
        b.iter(|| {
            i = (i + 1) % scenes.len();
            black_box(lost_in_space(&db, &catalog, black_box(&scenes[i].0)))
        })
    });
    let mut i = 0;
    c.bench_function("tracking_default_camera", |b| {
        b.iter(|| {
            i = (i + 1) % scenes.len();
            black_box(track(&db, &catalog, black_box(&scenes[i].0), &scenes[i].1))
        })
    });
}

criterion_group!(benches, identification);
criterion_main!(benches);
