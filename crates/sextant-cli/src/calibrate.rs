//! `sextant calibrate IMAGES... --out camera.toml`: the camera of one or more frames, fitted to
//! their identified stars (`sextant_core::measure::calibrate`), written as a camera file that
//! `render`, `detect` and `solve --camera` read.

use crate::args::CalibrateArgs;
use crate::field::{solve_field, CameraKnowledge};
use crate::render::load_catalog;
use anyhow::{bail, Context, Result};
use sextant_core::camera::{Camera, Distortion};
use sextant_core::measure::calibrate::{calibrate_auto, CalibrationFrame, MODELS};
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::psf::GaussianPsf;
use sextant_core::sensor::SensorModel;
use sextant_core::sim::frame::FrameModel;
use std::collections::HashMap;
use std::fmt::Write as _;

fn model_name(k: usize) -> &'static str {
    ["f", "f, k1", "f, k1, k2", "f, k1, k2, cx, cy", "f, k1, k2, cx, cy, p1, p2"][k]
}

/// Entry point of `sextant calibrate`.
pub fn run(a: &CalibrateArgs) -> Result<()> {
    let algorithm: AlgorithmId = a.algorithm.parse()?;
    let catalog = load_catalog(a.catalog.as_deref(), false, a.catalog_epoch, a.epoch)?;
    let v_of: HashMap<u32, f64> = catalog.stars().iter().map(|s| (s.hip, s.v_mag)).collect();
    let mut frames = Vec::new();
    let mut size: Option<[u32; 2]> = None;
    let (mut focal, mut psf, mut sensor) = (Vec::new(), Vec::new(), None::<SensorModel>);
    let mut zero_points = Vec::new();
    for path in &a.images {
        let solved =
            solve_field(path, &catalog, CameraKnowledge::Unknown(a.fov_deg), algorithm, a.database.as_deref(), false)?;
        match size {
            Some(s) if s != solved.size_px => bail!(
                "{}: {}x{} pixels, the first image is {}x{}: one camera per calibration",
                path.display(),
                solved.size_px[0],
                solved.size_px[1],
                s[0],
                s[1]
            ),
            _ => size = Some(solved.size_px),
        }
        let Some(s) = solved.solution else {
            eprintln!("{}: no attitude, left out", path.display());
            continue;
        };
        let id = &s.identification;
        println!(
            "{}: solved, {} stars matched, field {:.4}°, pinhole residual RMS {:.3} px",
            path.display(),
            id.matches.len(),
            s.horizontal_fov_deg,
            {
                let r = &id.residuals_arcsec;
                let rms = (r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64).sqrt();
                rms / sextant_core::units::ARCSEC_PER_RAD * s.focal_length_px
            }
        );
        let stars =
            id.matches.iter().zip(&id.references_icrf).map(|(&(i, _), r)| (solved.measured_px[i], *r)).collect();
        for &(i, hip) in &id.matches {
            if let Some(v) = v_of.get(&hip) {
                zero_points.push(solved.flux_dn[i] / 10f64.powf(-0.4 * v));
            }
        }
        frames.push(CalibrationFrame { stars, attitude: id.solution.attitude });
        focal.push(s.focal_length_px);
        psf.push(solved.model.psf.sigma_px);
        sensor.get_or_insert(solved.model.sensor);
    }
    if frames.is_empty() {
        bail!("no image was solved: nothing to calibrate on");
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let [w, h] = size.expect("a size when a frame is solved");
    let start = Camera {
        width_px: w,
        height_px: h,
        focal_length_mm: median(&mut focal) / 1000.0,
        pixel_pitch_um: 1.0,
        principal_point_px: None,
        distortion: Distortion::None,
    };
    let (fits, best) = calibrate_auto(&frames, &start).context("calibration")?;
    println!("\nmodel                        RMS (px)   BIC        stars used");
    for (k, f) in fits.iter().enumerate() {
        match f {
            Some(c) => println!(
                "{:<28} {:>8.4}   {:>9.1}  {}/{}{}",
                model_name(k),
                c.rms_px,
                c.bic,
                c.stars_used,
                c.stars_total,
                if k == best { "   <- kept (smallest BIC)" } else { "" }
            ),
            None => println!("{:<28} (did not converge)", model_name(k)),
        }
    }
    let c = fits[best].as_ref().expect("the best fit exists");
    let pinhole = fits[0].as_ref();
    println!(
        "\nresiduals: RMS {:.4} px before (pinhole, centred principal point, focal length fitted) -> {:.4} px after",
        pinhole.map_or(f64::NAN, |p| p.rms_px),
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
    let mut sensor = sensor.expect("a sensor when a frame is solved");
    if !zero_points.is_empty() {
        sensor.a_ref_dn = median(&mut zero_points);
    }
    let sigma_px = median(&mut psf);
    let model = FrameModel {
        camera: c.camera,
        psf: GaussianPsf { sigma_px },
        sensor,
        // The renderer draws each star over ±(4σ + 1) pixels.
        render_half_px: ((4.0 * sigma_px).ceil() as usize + 1).clamp(5, 15),
        ..FrameModel::default()
    };
    model.validate().context("the fitted camera")?;
    let mut text = String::new();
    let _ = writeln!(
        text,
        "# sextant calibrate: {} frame(s), {} stars, model '{}' (of {} compared by BIC)",
        frames.len(),
        c.stars_used,
        model_name(best),
        MODELS.len()
    );
    let _ =
        writeln!(text, "# residual RMS {:.4} px (pinhole: {:.4} px)", c.rms_px, pinhole.map_or(f64::NAN, |p| p.rms_px));
    let _ = writeln!(text, "# 1 µm pixels: focal_length_mm is the focal length in pixels / 1000; sensor noise and PSF as estimated from the images, a_ref_dn from the matched stars' V");
    text.push_str(&toml::to_string(&model).context("the camera as TOML")?);
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(&a.out, text).with_context(|| format!("writing {}", a.out.display()))?;
    println!("wrote {}", a.out.display());
    Ok(())
}
