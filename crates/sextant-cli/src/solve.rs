//! `sextant solve`: identify stars and solve the attitude of a frame or star list, or benchmark
//! the whole chain over seeded attitudes.

use crate::args::SolveArgs;
use crate::render::{load_catalog, load_model};
use anyhow::{bail, Context, Result};
use sextant_core::attitude::Attitude;
use sextant_core::catalog::Catalog;
use sextant_core::image::Frame;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::measure::detect::DetectionConfig;
use sextant_core::measure::identify::{lost_in_space, Database, Identification, IdentifyConfig, Observed};
use sextant_core::measure::observe;
use sextant_core::measure::wahba::attitude_error_arcsec;
use sextant_core::rng::stream;
use sextant_core::sim::frame::{FixedPattern, FrameModel};
use sextant_core::sim::sky::stars_in_view;
use std::time::Instant;

use sextant_core::units::ARCSEC_PER_RAD;

fn database(a: &SolveArgs, catalog: &Catalog, model: &FrameModel) -> Result<Database> {
    let cam = &model.camera;
    let cfg = IdentifyConfig::for_camera(cam.half_diagonal_fov_rad(), cam.focal_length_px());
    if let Some(path) = &a.database {
        if path.exists() {
            let t0 = Instant::now();
            let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
            let db = Database::from_bytes(&bytes).with_context(|| format!("loading {}", path.display()))?;
            eprintln!(
                "database {}: {} patterns, loaded in {:.1} ms",
                path.display(),
                db.patterns(),
                t0.elapsed().as_secs_f64() * 1e3
            );
            return Ok(db);
        }
    }
    let t0 = Instant::now();
    let db = Database::build(catalog, cfg);
    eprintln!(
        "database: {} pattern stars, {} patterns, built in {:.2} s",
        db.pattern_stars(),
        db.patterns(),
        t0.elapsed().as_secs_f64()
    );
    if let Some(path) = &a.database {
        let bytes = db.to_bytes();
        std::fs::write(path, &bytes).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("saved {} ({:.1} MB)", path.display(), bytes.len() as f64 / 1e6);
    }
    Ok(db)
}

fn observations(frame: &Frame, model: &FrameModel, algorithm: AlgorithmId) -> Result<Vec<Observed>> {
    Ok(observe(frame, &model.instrument(), &DetectionConfig { algorithm, ..DetectionConfig::default() })?)
}

fn read_stars(path: &std::path::Path, model: &FrameModel, sigma_px: f64) -> Result<Vec<Observed>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header = lines.next().context("empty star list")?;
    if !header.trim().starts_with("x_px,y_px") {
        bail!("{}: header '{header}', expected 'x_px,y_px[,flux]'", path.display());
    }
    let f = model.camera.focal_length_px();
    let mut out = Vec::new();
    for (i, l) in lines.enumerate() {
        let v: Vec<f64> = l
            .split(',')
            .map(|x| {
                x.trim()
                    .parse::<f64>()
                    .with_context(|| format!("{} line {}: '{x}' is not a number", path.display(), i + 2))
            })
            .collect::<Result<_>>()?;
        if v.len() < 2 {
            bail!("{} line {}: need x_px,y_px", path.display(), i + 2);
        }
        let d = model.camera.unproject([v[0], v[1]])?;
        out.push(Observed {
            direction_sensor: d.into_inner(),
            sigma_rad: sigma_px / f,
            flux: v.get(2).copied().unwrap_or(-(i as f64)),
        });
    }
    Ok(out)
}

pub(crate) fn report(id: &Identification, seconds: f64) {
    let att = &id.solution.attitude;
    let q = att.to_xyzw();
    let [ra, dec, roll] = att.to_ra_dec_roll_deg();
    let c = &id.solution.covariance_rad2;
    println!("attitude inertial_from_sensor (x, y, z, w) = ({:.8}, {:.8}, {:.8}, {:.8})", q[0], q[1], q[2], q[3]);
    println!("boresight RA {ra:.5}°, Dec {dec:.5}°, roll {roll:.5}°");
    println!(
        "1-sigma: cross-boresight {:.2}″ (x {:.2}″, y {:.2}″), roll {:.2}″",
        (c[(0, 0)] + c[(1, 1)]).sqrt() * ARCSEC_PER_RAD,
        c[(0, 0)].sqrt() * ARCSEC_PER_RAD,
        c[(1, 1)].sqrt() * ARCSEC_PER_RAD,
        c[(2, 2)].sqrt() * ARCSEC_PER_RAD
    );
    let pf = if id.false_probability > 0.0 { format!("{:.1e}", id.false_probability) } else { "< 1e-300".into() };
    println!("{} stars matched, chance-match probability {pf}, solved in {:.3} ms", id.matches.len(), seconds * 1e3);
    let r = &id.residuals_arcsec;
    let rms = (r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64).sqrt();
    println!("residuals: RMS {rms:.2}″, largest {:.2}″", r.iter().copied().fold(0.0, f64::max));
    println!(
        "identified (observation -> HIP, residual): {}",
        id.matches.iter().zip(r).map(|((i, h), e)| format!("{i}->{h} {e:.1}″")).collect::<Vec<_>>().join(", ")
    );
}

fn benchmark(
    a: &SolveArgs,
    n: u32,
    catalog: &Catalog,
    model: &FrameModel,
    db: &Database,
    algorithm: AlgorithmId,
) -> Result<()> {
    let pattern = FixedPattern::new(model);
    let mut rng = stream(a.seed, &[0x501e]);
    let (mut solved, mut wrong, mut none, mut too_few) = (0u32, 0u32, 0u32, 0u32);
    let (mut t_render, mut t_detect, mut t_id) = (0.0, 0.0, 0.0);
    let (mut cb2, mut roll2, mut nees) = (Vec::new(), Vec::new(), Vec::new());
    use rand::Rng;
    let bar = indicatif::ProgressBar::new(u64::from(n));
    for k in 0..n {
        let truth = Attitude::random(&mut rng);
        let stars: Vec<_> =
            stars_in_view(catalog, model, &truth, [0.0; 3], 7.5, 6.0)?.iter().map(|t| t.pixel_star()).collect();
        let t0 = Instant::now();
        let frame = model.render(&stars, &pattern, a.seed, u64::from(k))?;
        let t1 = Instant::now();
        let mut obs = observations(&frame, model, algorithm)?;
        let t2 = Instant::now();
        for _ in 0..a.false_stars {
            let uv = [
                rng.random::<f64>() * f64::from(model.camera.width_px - 1),
                rng.random::<f64>() * f64::from(model.camera.height_px - 1),
            ];
            let d = model.camera.unproject(uv)?;
            // As bright as the brightest real star, so it enters every pattern query.
            let flux = obs.iter().map(|o| o.flux).fold(1.0, f64::max);
            obs.push(Observed {
                direction_sensor: d.into_inner(),
                sigma_rad: 0.05 / model.camera.focal_length_px(),
                flux,
            });
        }
        let id = lost_in_space(db, catalog, &obs);
        let t3 = Instant::now();
        t_render += (t1 - t0).as_secs_f64();
        t_detect += (t2 - t1).as_secs_f64();
        t_id += (t3 - t2).as_secs_f64();
        match id {
            Some(id) => {
                let (cb, roll) = attitude_error_arcsec(&id.solution.attitude, &truth);
                if cb.hypot(roll) < 60.0 {
                    solved += 1;
                    cb2.push(cb * cb);
                    roll2.push(roll * roll);
                    let phi =
                        (truth.sensor_from_inertial() * id.solution.attitude.inertial_from_sensor()).scaled_axis();
                    if let Some(p_inv) = id.solution.covariance_rad2.try_inverse() {
                        nees.push((phi.transpose() * p_inv * phi)[0]);
                    }
                } else {
                    wrong += 1;
                }
            }
            None if obs.len() < 4 => too_few += 1,
            None => none += 1,
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let nf = f64::from(n);
    let rms = |v: &[f64]| if v.is_empty() { f64::NAN } else { (v.iter().sum::<f64>() / v.len() as f64).sqrt() };
    println!(
        "{n} seeded attitudes (seed {}), {} catalog, default detection with {algorithm}",
        a.seed,
        if a.synthetic_catalog { "synthetic" } else { "file" }
    );
    println!(
        "solved {solved} ({:.2} %), wrong {wrong}, no solution {none}, fewer than 4 stars {too_few}",
        100.0 * f64::from(solved) / nf
    );
    println!("attitude error RMS: cross-boresight {:.2}″, roll {:.2}″", rms(&cb2), rms(&roll2));
    let mean_nees = nees.iter().sum::<f64>() / nees.len().max(1) as f64;
    println!("normalised squared attitude error (3 for an honest covariance): mean {mean_nees:.2} over {}", nees.len());
    println!(
        "mean time per frame: render {:.2} ms, detect+centroid {:.2} ms, identify+attitude {:.3} ms",
        t_render / nf * 1e3,
        t_detect / nf * 1e3,
        t_id / nf * 1e3
    );
    Ok(())
}

/// Entry point of `sextant solve`.
pub fn run(a: &SolveArgs) -> Result<()> {
    if let Some(image) = &a.frame {
        return crate::field::solve_image(a, image);
    }
    let model = load_model(a.camera.as_deref())?;
    let algorithm: AlgorithmId = a.algorithm.parse()?;
    if !(a.sigma_px.is_finite() && a.sigma_px > 0.0) {
        bail!("--sigma-px {} must be finite and > 0", a.sigma_px);
    }
    let catalog = load_catalog(a.catalog.as_deref(), a.synthetic_catalog, a.catalog_epoch, a.epoch)?;
    let db = database(a, &catalog, &model)?;
    if let Some(n) = a.benchmark {
        return benchmark(a, n, &catalog, &model, &db, algorithm);
    }
    let obs = match (&a.frame, &a.stars) {
        (None, Some(s)) => read_stars(s, &model, a.sigma_px)?,
        _ => bail!("give an IMAGE, --stars STARS.csv or --benchmark N"),
    };
    let t0 = Instant::now();
    let id = lost_in_space(&db, &catalog, &obs);
    let dt = t0.elapsed().as_secs_f64();
    match id {
        Some(id) => report(&id, dt),
        None => bail!(
            "no attitude: {} stars observed, no pattern passed verification (a wrong attitude is worse than none)",
            obs.len()
        ),
    }
    Ok(())
}
