//! Where the centroider node's time per frame goes: the default simulator's Orion slew (the
//! latency benchmark's scene) through the frame chain, the centroider timed from the image
//! message on (`Centroider::process`, what the node runs), with the solutions fed back as the
//! node graph does.
//!
//! ```text
//! target/release/examples/profile_centroider [FRAMES] [still]
//! ```
//! FRAMES (default 100) at 10 Hz; `still` holds the attitude. Prints the median and p95 of the
//! centroider's time, with and without the motion the solutions give it, and the estimator's.
//! Run it under `perf record` to see the split.

use anyhow::{Context, Result};
use sextant_msgs::builtin_interfaces::Time;
use sextant_pipeline::centroider::{Centroider, CentroiderConfig};
use sextant_pipeline::estimator::{Estimator, EstimatorConfig};
use sextant_pipeline::scenario::{Scenario, Trajectory};
use sextant_pipeline::sky_simulator::{SkySimulator, SkySimulatorConfig};
use std::time::Instant;

fn quantiles_ms(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let q = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize] * 1e3;
    (q(0.5), q(0.95))
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let frames: u32 = args.next().map(|s| s.parse()).transpose().context("FRAMES")?.unwrap_or(100);
    let still = args.next().as_deref() == Some("still");
    let catalog = sextant_pipeline::CatalogConfig::default().load()?;
    let mut sim = SkySimulator::new(SkySimulatorConfig::default(), catalog.clone())?;
    let mut cen = Centroider::new(&CentroiderConfig::default())?;
    let mut est = Estimator::new(EstimatorConfig::default(), catalog)?;
    let tr = Trajectory::new(&Scenario::default())?;
    let (mut moving, mut blind, mut solve) = (Vec::new(), Vec::new(), Vec::new());
    let (mut with_motion, mut solved) = (0, 0);
    for k in 0..frames {
        let t = f64::from(k) * 0.1;
        let (att, rate) = if still { (tr.at(0.0).0, [0.0; 3]) } else { tr.at(t) };
        let f = sim.render(Time::from_secs_f64(t).context("time")?, &att, rate)?;
        with_motion += usize::from(cen.motion_at(f.image.header.stamp).is_some());
        let t0 = Instant::now();
        let stars = cen.process(&f.image)?;
        moving.push(t0.elapsed().as_secs_f64());
        let t0 = Instant::now();
        std::hint::black_box(cen.process_moving(&f.image, None)?);
        blind.push(t0.elapsed().as_secs_f64());
        let t0 = Instant::now();
        let sol = est.process(&stars);
        solve.push(t0.elapsed().as_secs_f64());
        solved += usize::from(sol.valid);
        cen.set_solution(&sol)?;
    }
    let ((m50, m95), (b50, b95), (s50, s95)) = (quantiles_ms(moving), quantiles_ms(blind), quantiles_ms(solve));
    println!(
        "{frames} frames ({}), {with_motion} with a motion from the solutions, {solved} solved",
        if still { "still" } else { "the default slew" }
    );
    println!("centroider as the node runs it  median {m50:.3} ms  p95 {m95:.3} ms");
    println!("centroider, smear from the frame median {b50:.3} ms  p95 {b95:.3} ms");
    println!("estimator                       median {s50:.3} ms  p95 {s95:.3} ms");
    Ok(())
}
