//! Hot paths of frame simulation: the catalog load and cone search, the frame
//! renderer and the detector (synthetic sky, streaks at 4°/s and the dense Orion field of
//! Hipparcos).
//!
//! `cargo bench -p sextant-core --bench frames`. The catalog is synthetic (uniform on the
//! sphere, 23,268 stars: the Hipparcos count to Hp 7.5); the cone is the default camera's
//! half-diagonal field.

#![allow(missing_docs)] // criterion_group! generates an undocumented function

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use rand::Rng;
use sextant_core::camera::Camera;
use sextant_core::catalog::synthetic_catalog;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::measure::detect::{detect, DetectionConfig};
use sextant_core::sim::frame::{FixedPattern, FrameModel, PixelStar};
use std::hint::black_box;

fn cone(c: &mut Criterion) {
    let mut rng = sextant_core::rng::stream(11, &[]);
    let cat = synthetic_catalog(23_268, -1.5, 7.5, 11).expect("catalog");
    let radius = Camera::default().half_diagonal_fov_rad();
    let centers: Vec<Vector3<f64>> = (0..64)
        .map(|_| {
            let z: f64 = rng.random::<f64>() * 2.0 - 1.0;
            let ra = rng.random::<f64>() * std::f64::consts::TAU;
            let r = (1.0 - z * z).sqrt();
            Vector3::new(r * ra.cos(), r * ra.sin(), z)
        })
        .collect();
    let mut hits = Vec::new();
    let mut i = 0;
    c.bench_function("catalog_cone_23k_stars_14deg", |b| {
        b.iter(|| {
            i = (i + 1) & 63;
            cat.cone(black_box(&centers[i]), radius, 7.5, &mut hits);
            black_box(hits.len())
        })
    });
    // The declination band's whole scan, the reference the banded search is checked against.
    c.bench_function("catalog_cone_scan_23k_stars_14deg", |b| {
        b.iter(|| {
            i = (i + 1) & 63;
            cat.cone_scan(black_box(&centers[i]), radius, 7.5, &mut hits);
            black_box(hits.len())
        })
    });
}

/// ~60 stars of magnitude 2 to 7 across the frame (8 px from the edges): a typical 20° field to V 7.
fn sixty_stars(model: &FrameModel, seed: u64) -> Vec<PixelStar> {
    let mut rng = sextant_core::rng::stream(seed, &[]);
    (0..60)
        .map(|_| PixelStar {
            x_px: 8.0 + rng.random::<f64>() * 1007.0,
            y_px: 8.0 + rng.random::<f64>() * 1007.0,
            flux_dn: model.sensor.flux_dn(2.0 + 5.0 * rng.random::<f64>()),
            smear_px: [0.0, 0.0],
        })
        .collect()
}

fn render(c: &mut Criterion) {
    let model = FrameModel::default();
    let pattern = FixedPattern::new(&model);
    let stars = sixty_stars(&model, 12);
    let mut frame_index = 0;
    c.bench_function("render_1024x1024_60_stars", |b| {
        b.iter(|| {
            frame_index += 1;
            black_box(model.render(black_box(&stars), &pattern, 1, frame_index).expect("render"))
        })
    });
    c.bench_function("render_1024x1024_60_stars_all_cores", |b| {
        b.iter(|| {
            frame_index += 1;
            let extras = sextant_core::sim::frame::Extras::default();
            black_box(model.render_on(black_box(&stars), &pattern, 1, frame_index, extras, 0).expect("render"))
        })
    });
}

/// The same frame with the Sun 40° from the boresight, the Earth's limb 20° off and the Moon
/// 25° off: the glare map (stray light from all three) and its render.
fn render_glare(c: &mut Criterion) {
    use sextant_core::sim::glare::{glare_dn, GlareConfig, GlareSources};
    use sextant_core::world::solar_system::ExclusionConfig;
    let model = FrameModel::default();
    let pattern = FixedPattern::new(&model);
    let stars = sixty_stars(&model, 12);
    let off = |az: f64, deg: f64| {
        let (o, a) = (deg.to_radians(), az.to_radians());
        Vector3::new(o.sin() * a.cos(), o.sin() * a.sin(), o.cos())
    };
    let sources = GlareSources {
        sun_sensor: Some(off(0.0, 40.0)),
        moon_sensor: off(120.0, 25.0),
        earth_sensor: (off(240.0, 87.0), 67f64.to_radians()),
    };
    let cfg = GlareConfig { enabled: true, ..Default::default() };
    let cones = ExclusionConfig::default();
    let full = model.sensor.adc_max_dn();
    c.bench_function("glare_map_1024x1024_sun_moon_earth", |b| {
        b.iter(|| black_box(glare_dn(&model.camera, &cfg, &cones, black_box(&sources), full).expect("glare")))
    });
    c.bench_function("glare_map_1024x1024_sun_moon_earth_all_cores", |b| {
        b.iter(|| {
            black_box(
                sextant_core::sim::glare::glare_dn_on(&model.camera, &cfg, &cones, black_box(&sources), full, 0)
                    .expect("glare"),
            )
        })
    });
    let map = glare_dn(&model.camera, &cfg, &cones, &sources, full).expect("glare").expect("some glare");
    let mut frame_index = 0;
    c.bench_function("render_1024x1024_60_stars_glare", |b| {
        b.iter(|| {
            frame_index += 1;
            black_box(
                model.render_with_background(black_box(&stars), &pattern, 1, frame_index, Some(&map)).expect("render"),
            )
        })
    });
    c.bench_function("render_1024x1024_60_stars_glare_all_cores", |b| {
        b.iter(|| {
            frame_index += 1;
            let extras = sextant_core::sim::frame::Extras { light_dn: Some(&map), ..Default::default() };
            black_box(model.render_on(black_box(&stars), &pattern, 1, frame_index, extras, 0).expect("render"))
        })
    });
}

/// Particle hits at the South Atlantic Anomaly's default flux (300 /cm²/s, ~9.5 tracks a
/// frame): drawing them with their charge map (kept from frame to frame, as the simulator keeps
/// it), and the frame rendered with them.
fn render_radiation(c: &mut Criterion) {
    use sextant_core::sim::frame::Extras;
    use sextant_core::sim::radiation::{draw_hits, ChargeMap, RadiationConfig};
    let model = FrameModel::default();
    let pattern = FixedPattern::new(&model);
    let stars = sixty_stars(&model, 14);
    let cfg = RadiationConfig { enabled: true, ..Default::default() };
    let mut frame_index = 0;
    let mut kept = ChargeMap::default();
    c.bench_function("radiation_hits_and_charge_map_300_per_cm2_s", |b| {
        b.iter(|| {
            frame_index += 1;
            let hits = draw_hits(&cfg, &model.camera, model.exposure_s, 300.0, 1, frame_index).expect("hits");
            black_box(kept.lay(&hits, &model.camera, cfg.diffusion_sigma_px).map(|(m, _)| m.len()))
        })
    });
    c.bench_function("render_1024x1024_60_stars_radiation", |b| {
        b.iter(|| {
            frame_index += 1;
            let hits = draw_hits(&cfg, &model.camera, model.exposure_s, 300.0, 1, frame_index).expect("hits");
            let (charge_e, charge_rows) = kept.lay(&hits, &model.camera, cfg.diffusion_sigma_px).unzip();
            let extras = Extras { charge_e, charge_rows, ..Default::default() };
            black_box(model.render_with(black_box(&stars), &pattern, 1, frame_index, extras).expect("render"))
        })
    });
}

fn detection(c: &mut Criterion) {
    let model = FrameModel::default();
    let pattern = FixedPattern::new(&model);
    let stars = sixty_stars(&model, 13);
    let frame = model.render(&stars, &pattern, 2, 0).expect("render");
    let instrument = model.instrument();
    for alg in [AlgorithmId::GaussFit, AlgorithmId::FastGauss, AlgorithmId::CogThreshold] {
        let cfg = DetectionConfig { algorithm: alg, ..DetectionConfig::default() };
        c.bench_function(&format!("detect_1024x1024_60_stars_{}", alg.name()), |b| {
            b.iter(|| black_box(detect(black_box(&frame), &instrument, &cfg).expect("detect")))
        });
    }
}

/// The sixty stars smeared by 4°/s about sensor y over the 0.1 s exposure (20 px along x):
/// detection with the rate known (a gyro; line filter, streak fits) and with the smear
/// estimated from the frame (a first pass, the estimate, then the same).
fn detection_streaks(c: &mut Criterion) {
    use sextant_core::measure::detect::{detect_with_background, detect_with_motion};
    use sextant_core::measure::streak::{predicted_smear_px, Motion};
    let model = FrameModel::default();
    let pattern = FixedPattern::new(&model);
    let motion = Motion { rate_sensor_rad_s: [0.0, 4f64.to_radians(), 0.0], exposure_s: model.exposure_s };
    let stars: Vec<PixelStar> = sixty_stars(&model, 13)
        .into_iter()
        .map(|s| PixelStar {
            smear_px: predicted_smear_px(&model.camera, [s.x_px, s.y_px], &motion).expect("in view"),
            x_px: s.x_px.clamp(20.0, 1003.0),
            ..s
        })
        .collect();
    let frame = model.render(&stars, &pattern, 2, 0).expect("render");
    let instrument = model.instrument();
    let cfg = DetectionConfig::default();
    let n = detect_with_motion(&frame, &instrument, &cfg, &motion)
        .expect("detect")
        .0
        .iter()
        .filter(|d| d.usable().is_some())
        .count();
    c.bench_function(&format!("detect_1024x1024_60_streaks_4deg_s_rate_known_{n}_measured"), |b| {
        b.iter(|| black_box(detect_with_motion(black_box(&frame), &instrument, &cfg, &motion).expect("detect")))
    });
    c.bench_function("detect_1024x1024_60_streaks_4deg_s_smear_estimated", |b| {
        b.iter(|| black_box(detect_with_background(black_box(&frame), &instrument, &cfg).expect("detect")))
    });
}

fn catalog_load(c: &mut Criterion) {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/hipparcos.csv"))
        .expect("data/hipparcos.csv");
    c.bench_function("catalog_parse_hipparcos_v7_5", |b| {
        b.iter(|| {
            black_box(sextant_core::catalog::Catalog::parse_csv(black_box(&text), 1991.25, 2026.0).expect("parse"))
        })
    });
}

/// A dense real field: Orion (RA 83.8°, Dec −5.4°) from `data/hipparcos.csv`, ~400 stars to V 7.5
/// in view, ~190 measured.
fn detection_orion(c: &mut Criterion) {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/hipparcos.csv"))
        .expect("data/hipparcos.csv");
    let cat = sextant_core::catalog::Catalog::parse_csv(&text, 1991.25, 2026.0).expect("parse");
    let model = FrameModel::default();
    let att = sextant_core::attitude::Attitude::from_ra_dec_roll_deg(83.8, -5.4, 0.0).expect("attitude");
    let truth = sextant_core::sim::sky::stars_in_view(&cat, &model, &att, [0.0; 3], 7.5, 6.0).expect("view");
    let stars: Vec<PixelStar> = truth.iter().map(|t| t.pixel_star()).collect();
    let pattern = FixedPattern::new(&model);
    c.bench_function(&format!("render_1024x1024_orion_{}_stars", stars.len()), |b| {
        b.iter(|| black_box(model.render(black_box(&stars), &pattern, 1, 0).expect("render")))
    });
    let frame = model.render(&stars, &pattern, 1, 0).expect("render");
    let instrument = model.instrument();
    for alg in [AlgorithmId::GaussFit, AlgorithmId::FastGauss] {
        let cfg = DetectionConfig { algorithm: alg, ..DetectionConfig::default() };
        let n = detect(&frame, &instrument, &cfg).expect("detect").iter().filter(|d| d.usable().is_some()).count();
        c.bench_function(&format!("detect_1024x1024_orion_{n}_measured_{}", alg.name()), |b| {
            b.iter(|| black_box(detect(black_box(&frame), &instrument, &cfg).expect("detect")))
        });
    }
}

criterion_group!(
    benches,
    cone,
    render,
    render_glare,
    render_radiation,
    detection,
    detection_streaks,
    catalog_load,
    detection_orion
);
criterion_main!(benches);
