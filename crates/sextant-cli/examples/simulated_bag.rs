//! Write a bag of simulated frames without DDS (what `sextant eval` reads):
//!
//! ```text
//! cargo build --release -p sextant-cli --example simulated_bag
//! target/release/examples/simulated_bag OUT.mcap FRAMES
//! ```
//!
//! A slew of 0.5°/s about the sensor's x axis from Orion's belt, 10 Hz, the default camera and
//! the Hipparcos catalog; image, camera_info and truth topics as the graph records them.

use anyhow::{Context, Result};
use sextant_core::attitude::Attitude;
use sextant_pipeline::sky_simulator::SkySimulatorConfig;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(out), Some(frames)) = (args.get(1), args.get(2)) else {
        anyhow::bail!("usage: simulated_bag OUT.mcap FRAMES");
    };
    let frames: u32 = frames.parse().with_context(|| format!("FRAMES = {frames}: not a whole number"))?;
    let catalog = sextant_pipeline::CatalogConfig::default().load()?;
    let start = Attitude::from_ra_dec_roll_deg(83.8, -1.2, 0.0)?;
    let rate = [0.5f64.to_radians(), 0.0, 0.0];
    sextant_pipeline::replay::write_simulated_bag(
        out.as_ref(),
        frames,
        SkySimulatorConfig::default(),
        catalog,
        &start,
        rate,
        false,
    )?;
    println!("wrote {out}: {frames} frames");
    Ok(())
}
