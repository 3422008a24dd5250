//! Where a lost-in-space solve's time goes: the estimator's whole `process` (what the nodes and
//! the Python `Solver.solve` run) beside the core's `lost_in_space` on the same star lists.
//!
//! ```text
//! target/release/examples/profile_lost_in_space [FRAMES] [REPEATS] [truth] [cold] [false=K]
//! ```
//! Renders FRAMES (default 200) seeded random attitudes with the default simulator (Hipparcos,
//! default camera), centroids them with the default centroider (or, with `truth`, takes the
//! truth's stars to V 6 with 0.05 px of noise per axis, and K false stars as bright as the
//! brightest at random pixels), then solves every list REPEATS
//! times (default 5) each way (with `cold`, after writing 32 MiB, as a frame's other work does) and prints the median and p95 per list. Run it under
//! `perf record -g` to see the split.

use anyhow::{Context, Result};
use sextant_core::attitude::Attitude;
use sextant_core::measure::identify::{lost_in_space, Observed};
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::sextant::{StarObservation, StarObservations};
use sextant_pipeline::centroider::{Centroider, CentroiderConfig};
use sextant_pipeline::estimator::{Estimator, EstimatorConfig};
use sextant_pipeline::sky_simulator::{SkySimulator, SkySimulatorConfig};
use std::hash::{Hash, Hasher};
use std::time::Instant;

fn quantile_ms(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize] * 1e3
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let frames: u64 = args.next().map(|s| s.parse()).transpose().context("FRAMES")?.unwrap_or(200);
    let repeats: usize = args.next().map(|s| s.parse()).transpose().context("REPEATS")?.unwrap_or(5);
    let truth_lists = args.next().as_deref() == Some("truth");
    let false_stars: usize = std::env::args()
        .find_map(|a| a.strip_prefix("false=").map(str::to_owned))
        .map(|s| s.parse())
        .transpose()
        .context("false=K")?
        .unwrap_or(0);
    let catalog = sextant_pipeline::CatalogConfig::default().load()?;
    let mut sim = SkySimulator::new(SkySimulatorConfig::default(), catalog.clone())?;
    let cen = Centroider::new(&CentroiderConfig::default())?;
    let cfg = EstimatorConfig { max_track_gap_s: 0.0, ..Default::default() };
    let mut est = Estimator::new(cfg, catalog.clone())?;
    let f_px = est.config().camera.focal_length_px();
    let mut rng = sextant_core::rng::stream(11, &[]);
    let mut lists = Vec::new();
    for k in 0..frames {
        let att = Attitude::random(&mut rng);
        let f = sim.render(Time::from_secs_f64(k as f64 * 0.1).context("time")?, &att, [0.0; 3])?;
        if truth_lists {
            // The issue's lists: the truth's stars to V 6, 0.05 px of noise per axis.
            use rand_distr::{Distribution, Normal};
            let noise = Normal::new(0.0, 0.05 / f_px).context("noise")?;
            let stars = f
                .truth
                .stars
                .iter()
                .filter(|t| t.magnitude <= 6.0)
                .map(|t| {
                    let d = t.direction_sensor;
                    let n = nalgebra::Vector3::new(d.x + noise.sample(&mut rng), d.y + noise.sample(&mut rng), d.z)
                        .normalize();
                    StarObservation {
                        direction_sensor: sextant_msgs::geometry_msgs::Vector3 { x: n.x, y: n.y, z: n.z },
                        covariance_px2: [0.0025, 0.0, 0.0, 0.0025],
                        flux_dn: 10f64.powf(-0.4 * t.magnitude),
                        ..Default::default()
                    }
                })
                .collect();
            let mut stars: Vec<StarObservation> = stars;
            // `false=K`: K false stars as bright as the brightest, at random pixels.
            let top = stars.iter().map(|s| s.flux_dn).fold(0.0, f64::max);
            for _ in 0..false_stars {
                use rand::Rng;
                let (x, y) = (rng.random::<f64>() * 1023.0 - 511.5, rng.random::<f64>() * 1023.0 - 511.5);
                let n = nalgebra::Vector3::new(x, y, f_px).normalize();
                stars.push(StarObservation {
                    direction_sensor: sextant_msgs::geometry_msgs::Vector3 { x: n.x, y: n.y, z: n.z },
                    covariance_px2: [0.0025, 0.0, 0.0, 0.0025],
                    flux_dn: top,
                    ..Default::default()
                });
            }
            lists.push(StarObservations { stars, ..Default::default() });
        } else {
            lists.push(cen.process(&f.image)?);
        }
    }
    let db = est.database().clone();
    let (mut t_est, mut t_lis, mut solved) = (Vec::new(), Vec::new(), 0);
    let mut digest = std::collections::hash_map::DefaultHasher::new();
    // With `cold`, 32 MiB are written between solves: the caches a frame's other work (render,
    // detection, a peer's solve) leaves behind.
    let cold = std::env::args().any(|a| a == "cold");
    let mut flush = vec![0u8; if cold { 32 << 20 } else { 0 }];
    for _ in 0..repeats {
        for l in &lists {
            for (i, b) in flush.iter_mut().enumerate().step_by(64) {
                *b = b.wrapping_add(i as u8);
            }
            let t0 = Instant::now();
            let s = est.process(l);
            t_est.push(t0.elapsed().as_secs_f64());
            solved += usize::from(s.valid);
            let obs: Vec<Observed> = l
                .stars
                .iter()
                .filter(|s| s.flags == 0)
                .map(|s| Observed {
                    direction_sensor: [s.direction_sensor.x, s.direction_sensor.y, s.direction_sensor.z].into(),
                    sigma_rad: (0.5 * (s.covariance_px2[0] + s.covariance_px2[3])).sqrt() / f_px,
                    flux: s.flux_dn,
                })
                .collect();
            for (i, b) in flush.iter_mut().enumerate().step_by(64) {
                *b = b.wrapping_add(i as u8);
            }
            let t0 = Instant::now();
            let id = std::hint::black_box(lost_in_space(&db, &catalog, &obs));
            t_lis.push(t0.elapsed().as_secs_f64());
            // Every answer's bits, to compare two builds: the same digest, the same answers.
            if let Some(id) = id {
                id.solution.attitude.to_xyzw().iter().for_each(|q| q.to_bits().hash(&mut digest));
                id.matches.hash(&mut digest);
                id.residuals_arcsec.iter().for_each(|r| r.to_bits().hash(&mut digest));
            }
            s.inertial_from_sensor.w.to_bits().hash(&mut digest);
            s.covariance_rad2.iter().for_each(|c| c.to_bits().hash(&mut digest));
        }
    }
    let slowest = t_est.iter().copied().fold(0.0, f64::max) * 1e3;
    println!("slowest estimator call {slowest:.3} ms");
    println!("{} lists x {repeats}: estimator solved {solved}, answers' digest {:016x}", lists.len(), digest.finish());
    println!(
        "Estimator::process  median {:.3} ms  p95 {:.3} ms",
        quantile_ms(t_est.clone(), 0.5),
        quantile_ms(t_est, 0.95)
    );
    println!(
        "core lost_in_space  median {:.3} ms  p95 {:.3} ms",
        quantile_ms(t_lis.clone(), 0.5),
        quantile_ms(t_lis, 0.95)
    );
    let mut hits = Vec::new();
    let (mut tc, mut n) = (Vec::new(), 0);
    let mut rng2 = sextant_core::rng::stream(12, &[]);
    for _ in 0..2000 {
        let a = Attitude::random(&mut rng2);
        let c = a.boresight_icrf().into_inner();
        let t0 = Instant::now();
        catalog.cone(&c, 14.1f64.to_radians(), 6.5, &mut hits);
        tc.push(t0.elapsed().as_secs_f64());
        n += hits.len();
    }
    println!(
        "cone 14.1 deg V6.5: median {:.4} ms p95 {:.4}, {} hits avg",
        quantile_ms(tc.clone(), 0.5),
        quantile_ms(tc, 0.95),
        n / 2000
    );
    Ok(())
}
