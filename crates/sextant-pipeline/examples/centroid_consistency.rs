//! Are the star covariances honest, star by star? Renders 30 frames of a slew (10 Hz) with the
//! simulator, centroids them with the default centroider (`gauss_fit`; streaks from 4 px of
//! smear), matches every clean star to the nearest true star within 1.5 px, and prints per bin
//! of SNR the RMS error per axis, the claimed sigma, the mean of `e²/σ²` per axis (1 when
//! honest) and the quantiles of `|e| / σ` per axis (median 0.83, 90 % 1.52, 99 % 2.15 for an
//! honest 2-D Gaussian).
//!
//! ```text
//! cargo run --release -p sextant-pipeline --example centroid_consistency -- [RATE_DEG_S] [RA_DEG]
//! ```
//! The rate is about sensor x (default 1°/s); the pointing is RA `RA_DEG` (default 83.8, Orion),
//! Dec −1.2°.

use anyhow::{Context, Result};
use sextant_msgs::builtin_interfaces::Time;
use sextant_pipeline::centroider::{Centroider, CentroiderConfig};
use sextant_pipeline::scenario::{Scenario, Trajectory};
use sextant_pipeline::sky_simulator::{SkySimulator, SkySimulatorConfig};

/// Bins of log10 SNR, half a decade each, from 10^0.
const BINS: usize = 8;

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let rate: f64 = args.next().map(|s| s.parse()).transpose().context("RATE_DEG_S")?.unwrap_or(1.0);
    let ra: f64 = args.next().map(|s| s.parse()).transpose().context("RA_DEG")?.unwrap_or(83.8);
    let catalog = sextant_pipeline::CatalogConfig::default().load()?;
    let scenario = Scenario::Slew { ra_deg: ra, dec_deg: -1.2, roll_deg: 0.0, rate_deg_s: [rate, 0.0, 0.0] };
    let mut sim = SkySimulator::new(SkySimulatorConfig::default(), catalog)?;
    let cen = Centroider::new(&CentroiderConfig::default())?;
    let tr = Trajectory::new(&scenario)?;
    // Per bin: (squared error per axis, claimed variance, normalised |e|/σ per axis).
    let mut bins: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new(); BINS];
    for k in 0..30u32 {
        let t = f64::from(k) * 0.1;
        let (att, w) = tr.at(t);
        let f = sim.render(Time::from_secs_f64(t).context("time")?, &att, w)?;
        let list = cen.process(&f.image)?;
        for s in list.stars.iter().filter(|s| s.flags == 0) {
            let dist = |u: f64, v: f64| (u - s.u_px).hypot(v - s.v_px);
            let Some(truth) = f.truth.stars.iter().min_by(|a, b| dist(a.u_px, a.v_px).total_cmp(&dist(b.u_px, b.v_px)))
            else {
                continue;
            };
            let (du, dv) = (s.u_px - truth.u_px, s.v_px - truth.v_px);
            let var = 0.5 * (s.covariance_px2[0] + s.covariance_px2[3]);
            if du.hypot(dv) > 1.5 || !(var > 0.0) {
                continue;
            }
            let bin = (s.snr.max(1.0).log10() * 2.0).floor().clamp(0.0, (BINS - 1) as f64) as usize;
            let e2 = 0.5 * (du * du + dv * dv);
            bins[bin].push((e2, var, (e2 / var).sqrt()));
        }
    }
    println!(
        "slew {rate}°/s about sensor x at RA {ra}°, Dec -1.2°: 30 frames, clean stars within 1.5 px of a true one"
    );
    println!("| SNR | stars | RMS error per axis, px | claimed sigma, px | mean e²/σ² | |e|/σ median / 90 % / 99 % |");
    println!("|---|---|---|---|---|---|");
    for (i, b) in bins.iter().enumerate().filter(|(_, b)| !b.is_empty()) {
        let n = b.len() as f64;
        let mut norm: Vec<f64> = b.iter().map(|x| x.2).collect();
        norm.sort_by(f64::total_cmp);
        let q = |p: f64| norm[((norm.len() - 1) as f64 * p).round() as usize];
        println!(
            "| {:.0}–{:.0} | {} | {:.4} | {:.4} | {:.2} | {:.2} / {:.2} / {:.2} |",
            10f64.powf(i as f64 / 2.0),
            10f64.powf((i + 1) as f64 / 2.0),
            b.len(),
            (b.iter().map(|x| x.0).sum::<f64>() / n).sqrt(),
            (b.iter().map(|x| x.1).sum::<f64>() / n).sqrt(),
            b.iter().map(|x| x.0 / x.1).sum::<f64>() / n,
            q(0.5),
            q(0.9),
            q(0.99)
        );
    }
    Ok(())
}
