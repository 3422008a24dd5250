//! `sextant calibrate IMAGES... --out camera.toml`: the camera of one or more frames, fitted to
//! their identified stars by [`sextant_pipeline::image_solve::calibrate`] (which the Python
//! package's `calibrate` calls too), written as a camera file that `render`, `detect` and `solve
//! --camera` read.

use crate::args::CalibrateArgs;
use crate::render::load_catalog;
use anyhow::{Context, Result};
use sextant_core::measure::centroid::AlgorithmId;
use sextant_pipeline::image_solve::{calibrate, calibration_model_name, DatabaseCache};
use sextant_pipeline::imageio::read_image;

/// Entry point of `sextant calibrate`.
pub fn run(a: &CalibrateArgs) -> Result<()> {
    let algorithm: AlgorithmId = a.algorithm.parse()?;
    let catalog = load_catalog(a.catalog.as_deref(), false, a.catalog_epoch, a.epoch)?;
    let mut images = Vec::new();
    for path in &a.images {
        let name = path.display().to_string();
        let img = read_image(path)?;
        for n in &img.notes {
            eprintln!("{name}: {n}");
        }
        images.push((name, img));
    }
    let cache = DatabaseCache::at_or_default(a.database.as_deref());
    let cal = calibrate(&images, &catalog, a.fov_deg, algorithm, &cache, &mut |n| eprintln!("{n}"))?;
    for im in &cal.images {
        if let Some((matched, fov_deg, rms_px)) = im.solved {
            println!(
                "{}: solved, {matched} stars matched, field {fov_deg:.4}°, pinhole residual RMS {rms_px:.3} px",
                im.name
            );
        }
    }
    println!("\nmodel                        RMS (px)   BIC        stars used");
    for (k, f) in cal.fits.iter().enumerate() {
        match f {
            Some(c) => println!(
                "{:<28} {:>8.4}   {:>9.1}  {}/{}{}",
                calibration_model_name(k),
                c.rms_px,
                c.bic,
                c.stars_used,
                c.stars_total,
                if k == cal.best { "   <- kept (smallest BIC)" } else { "" }
            ),
            None => println!("{:<28} (did not converge)", calibration_model_name(k)),
        }
    }
    let c = cal.fits[cal.best].as_ref().context("the best fit exists")?;
    println!(
        "\nresiduals: RMS {:.4} px before (pinhole, centred principal point, focal length fitted) -> {:.4} px after",
        cal.fits[0].as_ref().map_or(f64::NAN, |p| p.rms_px),
        c.rms_px
    );
    for f in &c.fitted {
        println!("  {:<6} = {:>14.8} ± {:.8}", f.name, f.value, f.sigma);
    }
    let edge = c.camera.edge_to_edge_fov_deg().context("the fitted distortion cannot be inverted at the image edge")?;
    println!(
        "field of view {edge:.4}° across the width (through the distortion; pinhole part {:.4}°), focal length {:.3} px",
        c.camera.horizontal_fov_deg(),
        c.camera.focal_length_px()
    );
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(&a.out, &cal.text).with_context(|| format!("writing {}", a.out.display()))?;
    println!("wrote {}", a.out.display());
    Ok(())
}
