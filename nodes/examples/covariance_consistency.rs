//! Is the attitude covariance honest? Runs simulator → centroider → estimator → evaluator (the
//! node libraries, no DDS; each solution handed back to the centroider, as the graph does) over
//! a few scenarios and prints the mean NEES (3 for honest covariances), the RMS cross-boresight
//! error and the stars used.
//!
//! ```text
//! cargo run --release -p sextant-nodes --example covariance_consistency -- [FLOOR_PX] [FRAMES]
//! ```
//! `FLOOR_PX` is the estimator's `centroid_floor_px` (default 0), `FRAMES` per scenario (30).

use anyhow::{Context, Result};
use sextant_msgs::builtin_interfaces::Time;
use sextant_pipeline::centroider::{Centroider, CentroiderConfig};
use sextant_pipeline::estimator::{Estimator, EstimatorConfig};
use sextant_pipeline::evaluator::attitude_error;
use sextant_pipeline::scenario::{Scenario, Trajectory};
use sextant_pipeline::sky_simulator::{SkySimulator, SkySimulatorConfig};

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let floor: f64 = args.next().map(|s| s.parse()).transpose().context("FLOOR_PX")?.unwrap_or(0.0);
    let frames: u32 = args.next().map(|s| s.parse()).transpose().context("FRAMES")?.unwrap_or(30);
    let catalog = sextant_pipeline::CatalogConfig::default().load()?;
    let slew = |rate_deg_s| Scenario::Slew { ra_deg: 83.8, dec_deg: -1.2, roll_deg: 0.0, rate_deg_s };
    println!("centroid_floor_px {floor}, {frames} frames per scenario, 10 Hz, Orion");
    println!("{:<34} {:>7} {:>6} {:>10} {:>6}", "scenario", "solved", "NEES", "xb RMS \"", "stars");
    for (label, scenario) in [
        ("hold", Scenario::InertialHold { ra_deg: 83.8, dec_deg: -1.2, roll_deg: 0.0 }),
        ("slew 0.1°/s x, 0.05°/s z (default)", Scenario::default()),
        ("slew 0.5°/s x, 0.1°/s z", slew([0.5, 0.0, 0.1])),
        ("slew 1°/s x", slew([1.0, 0.0, 0.0])),
        ("slew 2°/s x", slew([2.0, 0.0, 0.0])),
    ] {
        let mut sim = SkySimulator::new(SkySimulatorConfig::default(), catalog.clone())?;
        let mut cen = Centroider::new(&CentroiderConfig::default())?;
        let mut est =
            Estimator::new(EstimatorConfig { centroid_floor_px: floor, ..Default::default() }, catalog.clone())?;
        let tr = Trajectory::new(&scenario)?;
        let (mut solved, mut nees, mut xb2, mut stars) = (0u32, 0.0, 0.0, 0.0);
        for k in 0..frames {
            let t = f64::from(k) * 0.1;
            let (att, rate) = tr.at(t);
            let f = sim.render(Time::from_secs_f64(t).context("time")?, &att, rate)?;
            let list = cen.process(&f.image)?;
            let sol = est.process(&list);
            cen.set_solution(&sol)?;
            let e = attitude_error(&f.truth, &list, &sol)?;
            if e.valid {
                solved += 1;
                nees += e.nees;
                xb2 += e.cross_boresight_arcsec.powi(2);
                stars += f64::from(e.stars_matched);
            }
        }
        let n = f64::from(solved.max(1));
        println!("{label:<34} {solved:>7} {:>6.2} {:>10.2} {:>6.1}", nees / n, (xb2 / n).sqrt(), stars / n);
    }
    Ok(())
}
