//! The sky simulator's whole frame (issue 15's budget: a frame with every effect on ≤ 10 ms):
//! the environment (orbit, ephemeris, aberration), the stars in view, the stray-light map,
//! the particle hits and the render, as `SkySimulator::render` does them for the node.
//!
//! `cargo bench -p sextant-pipeline --bench simulator`. Every effect: the sun-synchronous
//! preset with the analytic ephemeris and aberration; the Sun 40° from the boresight (glared,
//! outside the 30° cone), the Earth and the Moon outside theirs; particle hits at the South
//! Atlantic Anomaly's 300 /cm²/s; dark current at 30 °C, PRNU, DSNU, hot pixels at a 10 krad
//! dose, the background's shot noise; a rolling shutter of 30 µs a row; a 2°/s turn (smear and
//! skew; `..._still`: the same at rest); Hipparcos (the compiled-in catalog) to V 7.5, ~195
//! stars in this field (the default frame's bench in `sextant-core` has 60).

#![allow(missing_docs)] // criterion_group! generates an undocumented function

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Unit, UnitQuaternion, Vector3};
use sextant_core::attitude::Attitude;
use sextant_core::sim::frame::SensorEffects;
use sextant_core::sim::glare::GlareConfig;
use sextant_core::sim::radiation::RadiationConfig;
use sextant_msgs::builtin_interfaces::Time;
use sextant_pipeline::environment::EnvironmentConfig;
use sextant_pipeline::sky_simulator::{SkySimulator, SkySimulatorConfig};
use sextant_pipeline::CatalogConfig;
use std::hint::black_box;

/// Every effect on, rendered on `render_threads`.
fn every_effect(render_threads: usize) -> SkySimulatorConfig {
    let mut cfg = SkySimulatorConfig {
        environment: EnvironmentConfig { enabled: true, ephemeris_spk: Some("analytic".into()), ..Default::default() },
        glare: GlareConfig { enabled: true, ..Default::default() },
        radiation: RadiationConfig { enabled: true, flux_per_cm2_s: 300.0, ..Default::default() },
        render_threads,
        ..Default::default()
    };
    cfg.model.effects = SensorEffects {
        dark_current_e_per_s: 50.0,
        sensor_temperature_c: 30.0,
        prnu_sigma: 0.01,
        dsnu_sigma_e: 20.0,
        hot_pixel_fraction: 1e-4,
        dose_krad: 10.0,
        ..Default::default()
    };
    cfg.model.sensor.background_shot_noise = true;
    cfg.model.row_time_s = 30e-6;
    cfg
}

/// A boresight with the Sun `sun_deg` away and outside the Earth's and the Moon's cones at
/// `stamp`, as an attitude.
fn glared_attitude(cfg: &SkySimulatorConfig, stamp: Time, sun_deg: f64) -> Attitude {
    let env = cfg.environment.build().expect("environment").expect("enabled");
    let m = env.at(stamp).expect("moment");
    let sun = m.bodies.sun_m.normalize();
    let across = Unit::new_normalize(sun.cross(&Vector3::z()));
    (0..72)
        .map(|k| {
            let about_sun =
                UnitQuaternion::from_axis_angle(&Unit::new_normalize(sun), f64::from(k) * 5f64.to_radians());
            about_sun * UnitQuaternion::from_axis_angle(&across, sun_deg.to_radians()) * sun
        })
        .find(|b| env.exclusion().excluded_by(&env.angles(&m, b)).is_none())
        .map(|b| {
            Attitude::from_ra_dec_roll_deg(b.y.atan2(b.x).to_degrees(), b.z.asin().to_degrees(), 0.0).expect("attitude")
        })
        .expect("a boresight outside every cone")
}

fn frames(c: &mut Criterion) {
    let catalog = CatalogConfig::default().load().expect("catalog");
    let stamp = Time { sec: 1200, nanosec: 0 };
    let rate = [0.0, 2f64.to_radians(), 0.0];
    for (name, threads) in [("one_thread", 1), ("all_cores", 0)] {
        let cfg = every_effect(threads);
        let attitude = glared_attitude(&cfg, stamp, 40.0);
        let mut sim = SkySimulator::new(cfg, catalog.clone()).expect("simulator");
        let probe = sim.render(stamp, &attitude, rate).expect("render");
        assert!(probe.truth.sun_angle_deg > 39.0 && probe.truth.sun_angle_deg < 41.0);
        assert!(probe.truth.excluded_by.is_empty() && probe.truth.particle_hits > 0);
        let mut k = 0;
        c.bench_function(&format!("sky_simulator_frame_every_effect_{name}"), |b| {
            b.iter(|| {
                k += 1;
                black_box(sim.render(Time { sec: 1200, nanosec: k * 1000 }, &attitude, rate).expect("render"))
            })
        });
        c.bench_function(&format!("sky_simulator_frame_every_effect_still_{name}"), |b| {
            b.iter(|| {
                k += 1;
                black_box(sim.render(Time { sec: 1200, nanosec: k * 1000 }, &attitude, [0.0; 3]).expect("render"))
            })
        });
        let mut plain =
            SkySimulator::new(SkySimulatorConfig { render_threads: threads, ..Default::default() }, catalog.clone())
                .expect("simulator");
        c.bench_function(&format!("sky_simulator_frame_default_{name}"), |b| {
            b.iter(|| {
                k += 1;
                black_box(plain.render(Time { sec: 1200, nanosec: k * 1000 }, &attitude, [0.0; 3]).expect("render"))
            })
        });
    }
}

criterion_group!(benches, frames);
criterion_main!(benches);
