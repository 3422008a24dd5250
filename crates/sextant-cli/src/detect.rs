//! `sextant detect`: detection and centroiding only, on any image, one CSV per image.

use crate::args::DetectArgs;
use crate::render::load_model;
use anyhow::{bail, Context, Result};
use sextant_core::camera::Camera;
use sextant_core::instrument::InstrumentModel;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::measure::characterise::characterise;
use sextant_core::measure::detect::{detect, Detection, DetectionConfig};
use sextant_pipeline::imageio::{read_image, LoadedImage};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The instrument model and detection settings for an image: the camera file's when one is
/// given (the image must have its size), else estimated from the image (`characterise`) with
/// a nominal 15° field (pixel results do not depend on it).
pub fn model_for(
    img: &LoadedImage,
    path: &Path,
    camera: Option<&Path>,
    algorithm: AlgorithmId,
    fov_deg: f64,
) -> Result<(InstrumentModel, DetectionConfig)> {
    let base = DetectionConfig { algorithm, ..DetectionConfig::default() };
    match camera {
        Some(file) => {
            let model = load_model(Some(file))?;
            check_image_size(img, path, &model.camera, &format!("the camera file {}", file.display()))?;
            Ok((model.instrument(), base))
        }
        None => {
            let c = characterise(&img.frame, img.bits, fov_deg, &base);
            Ok((c.model, c.detection))
        }
    }
}

/// Refuse an image whose size is not `camera`'s (`source` names where the camera came from).
pub fn check_image_size(img: &LoadedImage, path: &Path, camera: &Camera, source: &str) -> Result<()> {
    if (img.frame.width, img.frame.height) != (camera.width_px as usize, camera.height_px as usize) {
        bail!(
            "{}: {}x{} pixels, {source} says {}x{}",
            path.display(),
            img.frame.width,
            img.frame.height,
            camera.width_px,
            camera.height_px
        );
    }
    Ok(())
}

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
    let mut total_s = 0.0;
    for path in &a.images {
        let img = read_image(path)?;
        for n in &img.notes {
            eprintln!("{}: {n}", path.display());
        }
        let (model, cfg) = model_for(&img, path, a.camera.as_deref(), algorithm, 15.0)?;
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
