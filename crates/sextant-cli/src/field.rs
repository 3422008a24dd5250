//! `sextant solve IMAGE [--fov-deg F]` for a camera nobody described: the image's PSF and noise
//! are estimated, its detections (saturated and merged stars included, by their centre of
//! gravity) searched with the focal length unknown within the field range, and the focal length
//! solved with the attitude.
//!
//! Field range: `--fov-deg F` searches `[0.9 F, 1.1 F]` with one database built for `F`; no hint
//! searches 5..40° with databases built for fields spaced by a factor 1.25 (each covering
//! ±12 % around its field), narrowest first.

use crate::args::SolveArgs;
use crate::imageio::read_image;
use crate::render::load_catalog;
use anyhow::{bail, Context, Result};
use sextant_core::catalog::Catalog;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::measure::characterise::characterise;
use sextant_core::measure::detect::{detect, flags, DetectionConfig};
use sextant_core::measure::identify::{
    lost_in_space_unknown_focal, Database, FieldSearch, FieldSolution, IdentifyConfig, PixelObservation,
};
use std::path::Path;
use std::time::Instant;

/// The field range `sextant solve` searches without a hint, degrees.
pub const SEARCH_FOV_DEG: [f64; 2] = [5.0, 40.0];
/// The fields a hint may name, degrees (the catalog's pattern-star density carries these).
pub const HINT_FOV_DEG: [f64; 2] = [2.0, 60.0];
/// Relative uncertainty of a `--fov-deg` hint.
pub const HINT_TOLERANCE: f64 = 0.10;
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

/// The detections of a real image the search uses: measured ones that are not hot pixels,
/// faint or at the edge (saturated and merged stars stay, by their centre of gravity).
pub fn pixel_observations(dets: &[sextant_core::measure::detect::Detection]) -> Vec<PixelObservation> {
    dets.iter()
        .filter(|d| d.flags & (flags::HOT_PIXEL | flags::FAINT | flags::EDGE | flags::CENTROID_FAILED) == 0)
        .filter_map(|d| d.measured())
        .map(|m| PixelObservation {
            x_px: m.x_px,
            y_px: m.y_px,
            sigma_px: (0.5 * (m.cov_px2[0][0] + m.cov_px2[1][1])).sqrt().max(SIGMA_FLOOR_PX),
            flux: m.flux_dn,
        })
        .collect()
}

/// Detect the stars of an image from an unknown camera and solve for its attitude and field.
pub fn solve_field(
    path: &Path,
    catalog: &Catalog,
    fov_hint_deg: Option<f64>,
    algorithm: AlgorithmId,
    cache_dir: Option<&Path>,
    verbose: bool,
) -> Result<(Option<FieldSolution>, usize, f64)> {
    let img = read_image(path)?;
    for n in &img.notes {
        eprintln!("{}: {n}", path.display());
    }
    let plan = searches(fov_hint_deg)?;
    let nominal = fov_hint_deg.unwrap_or(15.0);
    let c = characterise(&img.frame, img.bits, nominal, &DetectionConfig { algorithm, ..DetectionConfig::default() });
    let dets = detect(&img.frame, &c.model, &c.detection)?;
    let stars = pixel_observations(&dets);
    if verbose {
        eprintln!(
            "{}: {}x{} {}-bit, background {:.1} DN ± {:.2}, PSF σ {:.2} px ({} stars), {} detections, {} used",
            path.display(),
            img.frame.width,
            img.frame.height,
            img.bits,
            c.background_dn,
            c.noise_dn,
            c.model.psf.sigma_px,
            c.psf_stars,
            dets.len(),
            stars.len()
        );
    }
    let mut solve_s = 0.0;
    for (field, [lo, hi]) in plan {
        let db = database(catalog, field, cache_dir, verbose)?;
        let search = FieldSearch::for_fov_range(img.frame.width as u32, img.frame.height as u32, lo, hi);
        let t1 = Instant::now();
        let found = lost_in_space_unknown_focal(&db, catalog, &stars, &search);
        solve_s += t1.elapsed().as_secs_f64();
        if found.is_some() {
            return Ok((found, stars.len(), solve_s));
        }
    }
    Ok((None, stars.len(), solve_s))
}

/// The database for a field, from `cache_dir` when it holds one for this catalog, else built
/// (and saved there).
fn database(catalog: &Catalog, field_deg: f64, cache_dir: Option<&Path>, verbose: bool) -> Result<Database> {
    let cfg = IdentifyConfig::for_field(field_deg.to_radians());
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

/// `sextant solve IMAGE` without `--camera`.
pub fn solve_image(a: &SolveArgs, path: &Path) -> Result<()> {
    let algorithm: AlgorithmId = a.algorithm.parse()?;
    let catalog = load_catalog(a.catalog.as_deref(), a.synthetic_catalog, a.catalog_epoch, a.epoch)?;
    let (found, n, solve_s) = solve_field(path, &catalog, a.fov_deg, algorithm, a.database.as_deref(), true)?;
    match found {
        Some(s) => {
            crate::solve::report(&s.identification, solve_s);
            println!(
                "field of view {:.4}° (horizontal), focal length {:.2} px",
                s.horizontal_fov_deg, s.focal_length_px
            );
            Ok(())
        }
        None => bail!(
            "no attitude: {n} stars detected, no pattern passed verification for a field in {} (a wrong attitude is worse than none)",
            match a.fov_deg {
                Some(f) => format!("{:.2}..{:.2}°", f * (1.0 - HINT_TOLERANCE), f * (1.0 + HINT_TOLERANCE)),
                None => format!("{}..{}°", SEARCH_FOV_DEG[0], SEARCH_FOV_DEG[1]),
            }
        ),
    }
}
