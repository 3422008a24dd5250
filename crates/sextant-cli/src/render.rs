//! `sextant render`: one frame for an attitude, with its detections.

use crate::args::RenderArgs;
use anyhow::{bail, Context, Result};
use image::{ImageBuffer, Luma, Rgb};
use sextant_core::attitude::Attitude;
use sextant_core::catalog::Catalog;
use sextant_core::image::Frame;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::measure::detect::{detect, Detection, DetectionConfig};
use sextant_core::sim::frame::{FixedPattern, FrameModel};
use sextant_core::sim::sky::{stars_in_view, TrueStar};
use std::fmt::Write as _;
use std::path::Path;

fn parse_rate(s: &str) -> Result<[f64; 3]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().with_context(|| format!("rate component '{p}' is not a number")))
        .collect::<Result<_>>()?;
    match v.as_slice() {
        [x, y, z] => Ok([*x, *y, *z]),
        _ => bail!("--rate takes three components X,Y,Z (rad/s, sensor frame), got '{s}'"),
    }
}

/// The catalog of `--catalog FILE` (default `data/hipparcos.csv`, compiled in) or the synthetic
/// sky, propagated from `catalog_epoch` to `epoch`.
pub fn load_catalog(catalog: Option<&Path>, synthetic: bool, catalog_epoch: f64, epoch: f64) -> Result<Catalog> {
    let path = match (synthetic, catalog) {
        (true, _) => "synthetic".into(),
        (false, Some(p)) => p.to_path_buf(),
        (false, None) => sextant_pipeline::DEFAULT_CATALOG_PATH.into(),
    };
    sextant_pipeline::CatalogConfig { path, catalog_epoch_jyear: catalog_epoch, epoch_jyear: epoch }
        .load()
        .context("the star catalog (give one with --catalog FILE, or --synthetic-catalog for a made-up sky)")
}

/// The `FrameModel` of `--camera FILE` or the default camera, validated.
pub fn load_model(camera: Option<&Path>) -> Result<FrameModel> {
    match camera {
        Some(p) => sextant_pipeline::load_camera_file(p),
        None => Ok(FrameModel::default()),
    }
}

/// 16-bit grey PNG of the raw DN.
fn write_frame_png(frame: &Frame, path: &Path) -> Result<()> {
    let img: ImageBuffer<Luma<u16>, Vec<u16>> =
        ImageBuffer::from_raw(frame.width as u32, frame.height as u32, frame.dn.clone())
            .context("frame buffer size")?;
    img.save(path).with_context(|| format!("writing {}", path.display()))
}

/// 8-bit preview: asinh stretch from the median to the 99.95th percentile; detections circled
/// (green: measured, red: flagged).
fn write_preview(frame: &Frame, dets: &[Detection], path: &Path) -> Result<()> {
    let mut sorted = frame.dn.clone();
    sorted.sort_unstable();
    let lo = f64::from(sorted[sorted.len() / 2]);
    let hi = f64::from(sorted[(sorted.len() as f64 * 0.9995) as usize]).max(lo + 20.0);
    let scale = (hi - lo) / 10.0;
    let norm = (10.0f64).asinh();
    let mut img: ImageBuffer<Rgb<u8>, Vec<u8>> = ImageBuffer::new(frame.width as u32, frame.height as u32);
    for (i, p) in img.pixels_mut().enumerate() {
        let x = ((f64::from(frame.dn[i]) - lo).max(0.0) / scale).asinh() / norm;
        let g = (x.clamp(0.0, 1.0) * 255.0) as u8;
        *p = Rgb([g, g, g]);
    }
    for d in dets {
        let colour = if d.usable().is_some() { Rgb([40, 220, 60]) } else { Rgb([230, 40, 40]) };
        let (cx, cy) = match d.usable() {
            Some(s) => (s.x_px, s.y_px),
            None => (d.peak_px[0] as f64, d.peak_px[1] as f64),
        };
        for k in 0..64 {
            let t = k as f64 / 64.0 * std::f64::consts::TAU;
            let (u, v) = ((cx + 7.0 * t.cos()).round(), (cy + 7.0 * t.sin()).round());
            if u >= 0.0 && v >= 0.0 && (u as usize) < frame.width && (v as usize) < frame.height {
                img.put_pixel(u as u32, v as u32, colour);
            }
        }
    }
    img.save(path).with_context(|| format!("writing {}", path.display()))
}

fn truth_csv(truth: &[TrueStar]) -> String {
    let mut s = String::from("hip,x_px,y_px,v_mag,flux_dn,dir_x,dir_y,dir_z,smear_x_px,smear_y_px\n");
    for t in truth {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{}",
            t.hip,
            t.x_px,
            t.y_px,
            t.v_mag,
            t.flux_dn,
            t.direction_sensor[0],
            t.direction_sensor[1],
            t.direction_sensor[2],
            t.smear_px[0],
            t.smear_px[1]
        );
    }
    s
}

fn detections_csv(dets: &[Detection]) -> String {
    let mut s = String::from(
        "peak_u,peak_v,peak_dn,pixels,flags,x_px,y_px,cov_xx_px2,cov_xy_px2,cov_yy_px2,dir_x,dir_y,dir_z,flux_dn,magnitude,snr\n",
    );
    for d in dets {
        let _ = write!(s, "{},{},{},{},{}", d.peak_px[0], d.peak_px[1], d.peak_dn, d.pixel_count, d.flags);
        match &d.star {
            Some(m) => {
                let _ = writeln!(
                    s,
                    ",{},{},{},{},{},{},{},{},{},{},{}",
                    m.x_px,
                    m.y_px,
                    m.cov_px2[0][0],
                    m.cov_px2[0][1],
                    m.cov_px2[1][1],
                    m.direction_sensor[0],
                    m.direction_sensor[1],
                    m.direction_sensor[2],
                    m.flux_dn,
                    m.magnitude,
                    m.snr
                );
            }
            None => s.push_str(",,,,,,,,,,,\n"),
        }
    }
    s
}

/// Entry point of `sextant render`.
pub fn run(a: &RenderArgs) -> Result<()> {
    let model = load_model(a.camera.as_deref())?;
    let attitude = Attitude::from_ra_dec_roll_deg(a.ra, a.dec, a.roll)?;
    let rate = parse_rate(&a.rate)?;
    let algorithm: AlgorithmId = a.algorithm.parse()?;
    let catalog = load_catalog(a.catalog.as_deref(), a.synthetic_catalog, a.catalog_epoch, a.epoch)?;
    let truth = stars_in_view(&catalog, &model, &attitude, rate, a.mag_limit, 6.0)?;
    let stars: Vec<_> = truth.iter().map(TrueStar::pixel_star).collect();
    let pattern = FixedPattern::new(&model);
    let t0 = std::time::Instant::now();
    let frame = model.render(&stars, &pattern, a.seed, 0)?;
    let render_ms = t0.elapsed().as_secs_f64() * 1e3;
    let cfg = DetectionConfig { algorithm, ..DetectionConfig::default() };
    let t1 = std::time::Instant::now();
    let dets = detect(&frame, &model.instrument(), &cfg)?;
    let detect_ms = t1.elapsed().as_secs_f64() * 1e3;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    write_frame_png(&frame, &a.out.join("frame.png"))?;
    // The same pixels as raw little-endian u16, row-major (numpy.fromfile(..., "<u2")).
    let raw: Vec<u8> = frame.dn.iter().flat_map(|d| d.to_le_bytes()).collect();
    std::fs::write(a.out.join("frame.u16"), raw).context("writing frame.u16")?;
    write_preview(&frame, &dets, &a.out.join("preview.png"))?;
    std::fs::write(a.out.join("truth.csv"), truth_csv(&truth)).context("writing truth.csv")?;
    std::fs::write(a.out.join("detections.csv"), detections_csv(&dets)).context("writing detections.csv")?;
    // The camera model the frame was made with, for `solve`/`detect --camera`.
    let camera_toml = toml::to_string(&model).context("the camera model as TOML")?;
    std::fs::write(a.out.join("camera.toml"), camera_toml).context("writing camera.toml")?;
    let usable = dets.iter().filter(|d| d.usable().is_some()).count();
    let q = attitude.to_xyzw();
    println!(
        "attitude (x, y, z, w) = ({:.6}, {:.6}, {:.6}, {:.6}); {} catalog stars in view (V <= {}), {} detections ({} measured, {} flagged); wrote {}",
        q[0],
        q[1],
        q[2],
        q[3],
        truth.len(),
        a.mag_limit,
        dets.len(),
        usable,
        dets.len() - usable,
        a.out.display()
    );
    println!(
        "render {render_ms:.2} ms, detect {detect_ms:.2} ms (one run, this machine; benchmarks: docs/benchmarks.md)"
    );
    if a.synthetic_catalog {
        println!("note: synthetic sky (--synthetic-catalog): no star in it is real");
    }
    Ok(())
}
