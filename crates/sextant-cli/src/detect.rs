//! `sextant detect`: detection and centroiding only, on any image, one CSV per image (the model
//! from the camera file, or estimated from each image: `sextant_pipeline::image_solve::model_for`).

use crate::args::DetectArgs;
use crate::render::load_model;
use anyhow::{Context, Result};
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::measure::detect::{detect, Detection};
use sextant_pipeline::image_solve::model_for;
use sextant_pipeline::imageio::read_image;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// `x_px,y_px,flux_dn,magnitude,snr,flags`: every detection; flagged ones without a measurement
/// (hot pixels, faint and edge blobs, failed centroids) at their peak pixel with empty values.
pub fn detections_csv(dets: &[Detection]) -> String {
    let mut s = String::from("x_px,y_px,flux_dn,magnitude,snr,flags\n");
    for d in dets {
        match d.measured() {
            Some(m) => {
                let _ = writeln!(
                    s,
                    "{:.4},{:.4},{:.3},{:.4},{:.2},{}",
                    m.x_px, m.y_px, m.flux_dn, m.magnitude, m.snr, d.flags
                );
            }
            None => {
                let _ = writeln!(s, "{},{},,,,{}", d.peak_px[0], d.peak_px[1], d.flags);
            }
        }
    }
    s
}

/// Entry point of `sextant detect`.
pub fn run(a: &DetectArgs) -> Result<()> {
    let algorithm: AlgorithmId = a.algorithm.parse()?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let camera = a
        .camera
        .as_deref()
        .map(|f| Ok::<_, anyhow::Error>((load_model(Some(f))?, format!("the camera file {}", f.display()))))
        .transpose()?;
    let mut total_s = 0.0;
    for path in &a.images {
        let img = read_image(path)?;
        for n in &img.notes {
            eprintln!("{}: {n}", path.display());
        }
        let name = path.display().to_string();
        let im = model_for(&img, &name, camera.as_ref().map(|(m, s)| (m, s.as_str())), algorithm, None)?;
        let (model, cfg) = (im.model, im.detection);
        let t0 = Instant::now();
        let dets = detect(&img.frame, &model, &cfg)?;
        let dt = t0.elapsed().as_secs_f64();
        total_s += dt;
        let stem = path.file_stem().context("an image path without a file name")?;
        let out = a.out.join(Path::new(stem).with_extension("csv"));
        std::fs::write(&out, detections_csv(&dets)).with_context(|| format!("writing {}", out.display()))?;
        let clean = dets.iter().filter(|d| d.usable().is_some()).count();
        println!(
            "{}: {}x{} {}-bit, PSF σ {:.2} px, {} detections ({clean} clean, {} flagged) in {:.2} ms -> {}",
            path.display(),
            img.frame.width,
            img.frame.height,
            img.bits,
            model.psf.sigma_px,
            dets.len(),
            dets.len() - clean,
            dt * 1e3,
            out.display()
        );
    }
    println!(
        "{} image(s), detection and centroiding {:.2} ms per image (mean, one thread, this machine)",
        a.images.len(),
        total_s * 1e3 / a.images.len() as f64
    );
    Ok(())
}
