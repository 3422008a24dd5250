//! `sextant solve IMAGE [--fov-deg F]` for a camera nobody described: the image's PSF and noise
//! are estimated, its detections (saturated and merged stars included, by their centre of
//! gravity) searched with the focal length unknown within the field range, and the focal length
//! solved with the attitude.
//!
//! Field range: `--fov-deg F` searches `[0.9 F, 1.1 F]` with one database built for `F`; no hint
//! searches 5..40° with databases built for fields spaced by a factor 1.25 (each covering
//! ±12 % around its field), all at once (each pattern of detections in every database before
//! the next pattern); a camera file (`--camera`, e.g. from `sextant
//! calibrate`) gives the detector its PSF and noise, has its distortion and principal point
//! removed from the detections, and its field searched within ±2 %.

use crate::args::SolveArgs;
use crate::render::{load_catalog, load_model};
use anyhow::{bail, Context, Result};
use sextant_core::catalog::Catalog;
use sextant_core::instrument::InstrumentModel;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::measure::characterise::characterise;
use sextant_core::measure::detect::{detect, flags, Detection, DetectionConfig};
use sextant_core::measure::identify::{
    lost_in_space_fields, Database, FieldSearch, FieldSolution, IdentifyConfig, PixelObservation,
};
use sextant_core::sim::frame::FrameModel;
use sextant_pipeline::imageio::read_image;
use std::path::Path;
use std::time::Instant;

/// The field range `sextant solve` searches without a hint, degrees.
pub const SEARCH_FOV_DEG: [f64; 2] = [5.0, 40.0];
/// The fields a hint may name, degrees (the catalog's pattern-star density carries these).
pub const HINT_FOV_DEG: [f64; 2] = [2.0, 60.0];
/// Relative uncertainty of a `--fov-deg` hint.
pub const HINT_TOLERANCE: f64 = 0.10;
/// The factor a camera file's field is searched within (its focal length to ±2 %).
const KNOWN_TOLERANCE: f64 = 1.02;
/// Floor of a detection's position sigma on a real image, pixels: the lens distortion and
/// compression a read-noise bound cannot know about.
const SIGMA_FLOOR_PX: f64 = 0.3;

/// The searches of a solve: `(database field, [fov min, fov max])`, degrees.
pub fn searches(fov_hint_deg: Option<f64>) -> Result<Vec<(f64, [f64; 2])>> {
    match fov_hint_deg {
        Some(f) => {
            if !(f.is_finite() && (HINT_FOV_DEG[0]..=HINT_FOV_DEG[1]).contains(&f)) {
                bail!(
                    "--fov-deg {f}: the catalog supports fields of {}..{}° (a narrower field needs a deeper catalog than Hipparcos)",
                    HINT_FOV_DEG[0],
                    HINT_FOV_DEG[1]
                );
            }
            Ok(vec![(f, [f * (1.0 - HINT_TOLERANCE), f * (1.0 + HINT_TOLERANCE)])])
        }
        None => {
            let mut out = Vec::new();
            let mut f = SEARCH_FOV_DEG[0] * 1.12;
            while f / 1.12 < SEARCH_FOV_DEG[1] {
                out.push((f, [f / 1.12, (f * 1.12).min(SEARCH_FOV_DEG[1])]));
                f *= 1.25;
            }
            Ok(out)
        }
    }
}

/// The detections the search uses: measured ones that are not hot pixels, faint or at the edge
/// (saturated and merged stars stay, by their centre of gravity). Returns their pixel
/// positions, fluxes and position sigmas (floored at [`SIGMA_FLOOR_PX`]).
pub fn pixel_observations(dets: &[Detection]) -> (Vec<[f64; 2]>, Vec<f64>, Vec<f64>) {
    let kept: Vec<_> = dets
        .iter()
        .filter(|d| {
            d.flags & (flags::HOT_PIXEL | flags::FAINT | flags::PARTICLE | flags::EDGE | flags::CENTROID_FAILED) == 0
        })
        .filter_map(|d| d.measured())
        .collect();
    (
        kept.iter().map(|m| [m.x_px, m.y_px]).collect(),
        kept.iter().map(|m| m.flux_dn).collect(),
        kept.iter().map(|m| (0.5 * (m.cov_px2[0][0] + m.cov_px2[1][1])).sqrt().max(SIGMA_FLOOR_PX)).collect(),
    )
}

/// What a field solve found, with what calibration needs.
pub struct Solved {
    /// The solution, when one passed verification.
    pub solution: Option<FieldSolution>,
    /// The measured pixel positions of the detections the search used (the indices of the
    /// solution's matches point here).
    pub measured_px: Vec<[f64; 2]>,
    /// Their fluxes, DN.
    pub flux_dn: Vec<f64>,
    /// Identification time, seconds (database build or load excluded).
    pub solve_s: f64,
    /// The image size.
    pub size_px: [u32; 2],
    /// The instrument model detection used (estimated, or the camera file's).
    pub model: InstrumentModel,
}

/// The camera of a solve: unknown (a field hint or none) or a camera file.
#[derive(Clone, Copy)]
pub enum CameraKnowledge<'a> {
    /// A horizontal field known to ±10 %, or nothing.
    Unknown(Option<f64>),
    /// A camera file: its PSF and noise for detection, its distortion removed before the search,
    /// its focal length searched within ±2 %.
    Known(&'a FrameModel),
}

/// Detect the stars of an image and solve for its attitude and field.
pub fn solve_field(
    path: &Path,
    catalog: &Catalog,
    camera: CameraKnowledge,
    algorithm: AlgorithmId,
    cache_dir: Option<&Path>,
    verbose: bool,
) -> Result<Solved> {
    let img = read_image(path)?;
    for n in &img.notes {
        eprintln!("{}: {n}", path.display());
    }
    let base = DetectionConfig { algorithm, ..DetectionConfig::default() };
    let (model, detection, plan) = match camera {
        CameraKnowledge::Unknown(hint) => {
            let plan = searches(hint)?;
            let c = characterise(&img.frame, img.bits, hint.unwrap_or(15.0), &base);
            if verbose {
                eprintln!(
                    "{}: {}x{} {}-bit, background {:.1} DN ± {:.2}, PSF σ {:.2} px (from {} stars)",
                    path.display(),
                    img.frame.width,
                    img.frame.height,
                    img.bits,
                    c.background_dn,
                    c.noise_dn,
                    c.model.psf.sigma_px,
                    c.psf_stars,
                );
            }
            (c.model, c.detection, plan)
        }
        CameraKnowledge::Known(m) => {
            crate::detect::check_image_size(&img, path, &m.camera, "the camera file")?;
            let f = m.camera.horizontal_fov_deg();
            (m.instrument(), base, vec![(f, [f / KNOWN_TOLERANCE, f * KNOWN_TOLERANCE])])
        }
    };
    let dets = detect(&img.frame, &model, &detection)?;
    let (measured_px, flux_dn, sigma_px) = pixel_observations(&dets);
    // The search's pinhole (principal point at the centre): a known camera's distortion and
    // principal point are removed first.
    let [cx0, cy0] = [(img.frame.width as f64 - 1.0) * 0.5, (img.frame.height as f64 - 1.0) * 0.5];
    let mut stars = Vec::with_capacity(measured_px.len());
    for (k, uv) in measured_px.iter().enumerate() {
        let [x, y] = match camera {
            CameraKnowledge::Unknown(_) => *uv,
            CameraKnowledge::Known(m) => {
                let d = m.camera.unproject(*uv)?;
                let f = m.camera.focal_length_px();
                [f * d.x / d.z + cx0, f * d.y / d.z + cy0]
            }
        };
        stars.push(PixelObservation { x_px: x, y_px: y, sigma_px: sigma_px[k], flux: flux_dn[k] });
    }
    if verbose {
        eprintln!("{}: {} detections, {} used", path.display(), dets.len(), stars.len());
    }
    let size_px = [img.frame.width as u32, img.frame.height as u32];
    let mut dbs = Vec::new();
    for &(field, _) in &plan {
        dbs.push(database(catalog, field, cache_dir, verbose)?);
    }
    let fields: Vec<(&Database, FieldSearch)> = dbs
        .iter()
        .zip(&plan)
        .map(|(db, &(_, [lo, hi]))| (db, FieldSearch::for_fov_range(size_px[0], size_px[1], lo, hi)))
        .collect();
    let t1 = Instant::now();
    let solution = lost_in_space_fields(&fields, catalog, &stars);
    let solve_s = t1.elapsed().as_secs_f64();
    Ok(Solved { solution, measured_px, flux_dn, solve_s, size_px, model })
}

/// The database for a field, from `cache_dir` when it holds one for this catalog, else built
/// (and saved there).
fn database(catalog: &Catalog, field_deg: f64, cache_dir: Option<&Path>, verbose: bool) -> Result<Database> {
    let cfg = IdentifyConfig::for_field(field_deg.to_radians());
    if let Some(d) = cache_dir.filter(|d| d.exists() && !d.is_dir()) {
        bail!("--database {}: for an image this is a directory of databases, and it is a file", d.display());
    }
    let file = cache_dir.map(|d| d.join(format!("field-{field_deg:.3}deg-{}stars.sxdb", catalog.len())));
    if let Some(f) = file.as_ref().filter(|f| f.exists()) {
        let t0 = Instant::now();
        let bytes = std::fs::read(f).with_context(|| format!("reading {}", f.display()))?;
        let db = Database::from_bytes(&bytes).with_context(|| format!("loading {}", f.display()))?;
        if *db.config() != cfg {
            bail!("{}: built with other settings than this build uses; delete it to rebuild", f.display());
        }
        if verbose {
            eprintln!("database {}: loaded in {:.2} s", f.display(), t0.elapsed().as_secs_f64());
        }
        return Ok(db);
    }
    let t0 = Instant::now();
    let db = Database::build(catalog, cfg);
    if verbose {
        eprintln!(
            "database for {field_deg:.1}°: {} pattern stars, {} patterns, built in {:.2} s",
            db.pattern_stars(),
            db.patterns(),
            t0.elapsed().as_secs_f64()
        );
    }
    if let Some(f) = file {
        std::fs::create_dir_all(f.parent().expect("a file in the cache dir"))
            .with_context(|| format!("creating {}", f.parent().expect("dir").display()))?;
        std::fs::write(&f, db.to_bytes()).with_context(|| format!("writing {}", f.display()))?;
    }
    Ok(db)
}

/// `sextant solve IMAGE [--fov-deg F | --camera FILE]`.
pub fn solve_image(a: &SolveArgs, path: &Path) -> Result<()> {
    let algorithm: AlgorithmId = a.algorithm.parse()?;
    let catalog = load_catalog(a.catalog.as_deref(), a.synthetic_catalog, a.catalog_epoch, a.epoch)?;
    let model = a.camera.as_deref().map(|c| load_model(Some(c))).transpose()?;
    let knowledge = match &model {
        Some(m) => CameraKnowledge::Known(m),
        None => CameraKnowledge::Unknown(a.fov_deg),
    };
    let solved = solve_field(path, &catalog, knowledge, algorithm, a.database.as_deref(), true)?;
    match solved.solution {
        Some(s) => {
            crate::solve::report(&s.identification, solved.solve_s);
            println!("field of view {:.4}° (horizontal), focal length {:.2} px", s.horizontal_fov_deg, s.focal_length_px);
            if let Some(m) = &model {
                // The boresight is the optical axis (through the principal point); where the
                // camera file moves it off the centre, also say where the image centre looks.
                let [w, h] = solved.size_px;
                let centre = [(f64::from(w) - 1.0) * 0.5, (f64::from(h) - 1.0) * 0.5];
                let d = s.identification.solution.attitude.inertial_from_sensor() * m.camera.unproject(centre)?.into_inner();
                let ra = d.y.atan2(d.x).to_degrees().rem_euclid(360.0);
                let dec = d.z.clamp(-1.0, 1.0).asin().to_degrees();
                println!("image centre RA {ra:.5}°, Dec {dec:.5}° (the boresight is the optical axis, at the principal point)");
            }
            Ok(())
        }
        None => bail!(
            "no attitude: {} stars detected, no pattern passed verification for a field in {} (a wrong attitude is worse than none)",
            solved.measured_px.len(),
            match (&model, a.fov_deg) {
                (Some(m), _) => format!("{:.2}° ± 2 % (the camera file)", m.camera.horizontal_fov_deg()),
                (None, Some(f)) => format!("{:.2}..{:.2}°", f * (1.0 - HINT_TOLERANCE), f * (1.0 + HINT_TOLERANCE)),
                (None, None) => format!("{}..{}°", SEARCH_FOV_DEG[0], SEARCH_FOV_DEG[1]),
            }
        ),
    }
}
