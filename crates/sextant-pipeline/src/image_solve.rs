//! Images of any camera, solved: detection with the camera estimated from the frame or read from
//! a camera file, lost in space with the focal length unknown within a field range, the
//! identification databases kept in a cache, and the camera calibrated from solved frames.
//!
//! One implementation behind every door that takes an image from another camera: `sextant
//! detect`/`solve IMAGE`/`calibrate` and the Python package's `detect`, `solve_image` and
//! `calibrate` all call the functions here, so a change reaches each of them at once.
//!
//! Field range: a hint `F` (degrees, horizontal) searches `[0.9 F, 1.1 F]` with one database
//! built for `F`; no hint searches 5..40° with databases built for fields spaced by a factor 1.25
//! (each covering ±12 % around its field), all at once (each pattern of detections in every
//! database before the next pattern); a camera file (e.g. from `sextant calibrate`) gives the
//! detector its PSF and noise, has its distortion and principal point removed from the
//! detections, and its field searched within ±2 %.
//!
//! Databases: one file per (field, catalog), named by the field and a fingerprint of the
//! catalog, in [`DatabaseCache`]'s directory (by default the user's cache directory,
//! [`DatabaseCache::default_dir`]); a file built with other settings or damaged is rebuilt and
//! replaced, and files are written whole (a temporary file renamed), so processes may share one
//! directory.

use crate::imageio::LoadedImage;
use anyhow::{bail, Context, Result};
use sextant_core::camera::{Camera, Distortion};
use sextant_core::catalog::Catalog;
use sextant_core::instrument::InstrumentModel;
use sextant_core::measure::calibrate::{calibrate_auto, Calibration as CameraFit, CalibrationFrame, MODELS};
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::measure::characterise::characterise;
use sextant_core::measure::detect::{detect, flags, Detection, DetectionConfig};
use sextant_core::measure::identify::{
    lost_in_space_fields, Database, FieldSearch, FieldSolution, IdentifyConfig, PixelObservation,
};
use sextant_core::psf::GaussianPsf;
use sextant_core::sensor::SensorModel;
use sextant_core::sim::frame::FrameModel;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The field range searched without a hint, degrees (horizontal).
pub const SEARCH_FOV_DEG: [f64; 2] = [5.0, 40.0];
/// The fields a hint may name, degrees (the catalog's pattern-star density carries these).
pub const HINT_FOV_DEG: [f64; 2] = [2.0, 60.0];
/// Relative uncertainty of a field hint.
pub const HINT_TOLERANCE: f64 = 0.10;
/// The factor a camera file's field is searched within (its focal length to ±2 %).
const KNOWN_TOLERANCE: f64 = 1.02;
/// Floor of a detection's position sigma on a real image, pixels: the lens distortion and
/// compression a read-noise bound cannot know about.
const SIGMA_FLOOR_PX: f64 = 0.3;
/// The nominal horizontal field an estimated camera is given when no hint is, degrees (pixel
/// results do not depend on it; directions do).
pub const NOMINAL_FOV_DEG: f64 = 15.0;

/// Where notes for the user go (`sextant` prints them on stderr; Python drops them or returns
/// them).
pub type Notes<'a> = &'a mut dyn FnMut(&str);

/// The searches of a solve: `(database field, [fov min, fov max])`, degrees.
pub fn searches(fov_hint_deg: Option<f64>) -> Result<Vec<(f64, [f64; 2])>> {
    match fov_hint_deg {
        Some(f) => {
            if !(f.is_finite() && (HINT_FOV_DEG[0]..=HINT_FOV_DEG[1]).contains(&f)) {
                bail!(
                    "a field of view of {f}°: the catalog supports fields of {}..{}° (a narrower field needs a deeper catalog than Hipparcos)",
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

/// Refuse an image whose size is not `camera`'s (`name` names the image, `source` where the
/// camera came from).
pub fn check_image_size(img: &LoadedImage, name: &str, camera: &Camera, source: &str) -> Result<()> {
    if (img.frame.width, img.frame.height) != (camera.width_px as usize, camera.height_px as usize) {
        bail!(
            "{name}: {}x{} pixels, {source} says {}x{}",
            img.frame.width,
            img.frame.height,
            camera.width_px,
            camera.height_px
        );
    }
    Ok(())
}

/// The instrument model and detection settings of an image, and how they were found.
pub struct ImageModel {
    /// The model detection uses.
    pub model: InstrumentModel,
    /// The detection settings (the estimated PSF's, or the defaults with `algorithm`).
    pub detection: DetectionConfig,
    /// What was estimated from the frame (`None`: a camera was given).
    pub estimated: Option<Estimate>,
}

/// What [`model_for`] estimated from a frame.
#[derive(Clone, Copy, Debug)]
pub struct Estimate {
    /// Background level (median over tiles), DN.
    pub background_dn: f64,
    /// Background noise (median over tiles), DN.
    pub noise_dn: f64,
    /// Peaks the PSF width was measured on.
    pub psf_stars: usize,
}

/// The model of `img`: `camera`'s (`source` says where it came from; the image must have its
/// size), else estimated from the frame (`characterise`) for a horizontal field of
/// `fov_deg` (default [`NOMINAL_FOV_DEG`]).
pub fn model_for(
    img: &LoadedImage,
    name: &str,
    camera: Option<(&FrameModel, &str)>,
    algorithm: AlgorithmId,
    fov_deg: Option<f64>,
) -> Result<ImageModel> {
    let base = DetectionConfig { algorithm, ..DetectionConfig::default() };
    match camera {
        Some((m, source)) => {
            check_image_size(img, name, &m.camera, source)?;
            Ok(ImageModel { model: m.instrument(), detection: base, estimated: None })
        }
        None => {
            let c = characterise(&img.frame, img.bits, fov_deg.unwrap_or(NOMINAL_FOV_DEG), &base);
            Ok(ImageModel {
                model: c.model,
                detection: c.detection,
                estimated: Some(Estimate {
                    background_dn: c.background_dn,
                    noise_dn: c.noise_dn,
                    psf_stars: c.psf_stars,
                }),
            })
        }
    }
}

/// What a field solve found, with what calibration needs.
pub struct Solved {
    /// The solution, when one passed verification.
    pub solution: Option<FieldSolution>,
    /// The detections, brightest first.
    pub detections: Vec<Detection>,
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
    /// The field range searched, degrees (horizontal).
    pub searched_fov_deg: [f64; 2],
}

impl Solved {
    /// Why there is no attitude, in a sentence (`None` when there is one).
    pub fn failure(&self) -> Option<String> {
        self.solution.is_none().then(|| {
            format!(
                "no attitude: {} stars detected, no pattern passed verification for a field in {:.2}..{:.2}° (a wrong attitude is worse than none)",
                self.measured_px.len(),
                self.searched_fov_deg[0],
                self.searched_fov_deg[1]
            )
        })
    }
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

/// Detect the stars of `img` (named `name` in messages) and solve for its attitude and field.
pub fn solve_field(
    img: &LoadedImage,
    name: &str,
    catalog: &Catalog,
    camera: CameraKnowledge,
    algorithm: AlgorithmId,
    cache: &DatabaseCache,
    notes: Notes,
) -> Result<Solved> {
    let (im, plan) = match camera {
        CameraKnowledge::Unknown(hint) => {
            let plan = searches(hint)?;
            let im = model_for(img, name, None, algorithm, hint)?;
            if let Some(e) = im.estimated {
                notes(&format!(
                    "{name}: {}x{} {}-bit, background {:.1} DN ± {:.2}, PSF σ {:.2} px (from {} stars)",
                    img.frame.width,
                    img.frame.height,
                    img.bits,
                    e.background_dn,
                    e.noise_dn,
                    im.model.psf.sigma_px,
                    e.psf_stars,
                ));
            }
            (im, plan)
        }
        CameraKnowledge::Known(m) => {
            let im = model_for(img, name, Some((m, "the camera file")), algorithm, None)?;
            let f = m.camera.horizontal_fov_deg();
            (im, vec![(f, [f / KNOWN_TOLERANCE, f * KNOWN_TOLERANCE])])
        }
    };
    let dets = detect(&img.frame, &im.model, &im.detection)?;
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
    notes(&format!("{name}: {} detections, {} used", dets.len(), stars.len()));
    let size_px = [img.frame.width as u32, img.frame.height as u32];
    let key = CatalogKey::of(catalog);
    let mut dbs = Vec::new();
    for &(field, _) in &plan {
        dbs.push(cache.database(catalog, &key, field, notes)?);
    }
    let fields: Vec<(&Database, FieldSearch)> = dbs
        .iter()
        .zip(&plan)
        .map(|(db, &(_, [lo, hi]))| (db, FieldSearch::for_fov_range(size_px[0], size_px[1], lo, hi)))
        .collect();
    let searched_fov_deg = [
        plan.iter().map(|p| p.1[0]).fold(f64::INFINITY, f64::min),
        plan.iter().map(|p| p.1[1]).fold(f64::NEG_INFINITY, f64::max),
    ];
    let t1 = Instant::now();
    let solution = lost_in_space_fields(&fields, catalog, &stars);
    let solve_s = t1.elapsed().as_secs_f64();
    Ok(Solved { solution, detections: dets, measured_px, flux_dn, solve_s, size_px, model: im.model, searched_fov_deg })
}

/// A fingerprint of a catalog's contents (ids, positions and magnitudes; FNV-1a, 64 bits), so a
/// database names the catalog that built it.
pub fn catalog_fingerprint(catalog: &Catalog) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for s in catalog.stars() {
        eat(&s.hip.to_le_bytes());
        eat(&s.ra_deg.to_bits().to_le_bytes());
        eat(&s.dec_deg.to_bits().to_le_bytes());
        eat(&s.pm_ra_cosdec_mas_yr.to_bits().to_le_bytes());
        eat(&s.pm_dec_mas_yr.to_bits().to_le_bytes());
        eat(&s.v_mag.to_bits().to_le_bytes());
    }
    h
}

/// What names a catalog in a database's file name: its size and [`catalog_fingerprint`]
/// (computed once per solve, not once per field of the ladder: it reads every star).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CatalogKey {
    /// Stars in the catalog.
    pub stars: usize,
    /// [`catalog_fingerprint`].
    pub fingerprint: u64,
}

impl CatalogKey {
    /// The key of `catalog`.
    pub fn of(catalog: &Catalog) -> CatalogKey {
        CatalogKey { stars: catalog.len(), fingerprint: catalog_fingerprint(catalog) }
    }
}

/// Where identification databases are kept between runs.
#[derive(Clone, Debug, PartialEq)]
pub struct DatabaseCache {
    /// The directory (`None`: build in memory every time, keep nothing).
    pub dir: Option<PathBuf>,
}

impl DatabaseCache {
    /// The environment variable that names the default directory (empty: no cache).
    pub const ENV: &'static str = "SEXTANT_DATABASE_DIR";

    /// The user's cache: `$SEXTANT_DATABASE_DIR` when set (empty turns the cache off), else
    /// `$XDG_CACHE_HOME/sextant/databases`, else `$HOME/.cache/sextant/databases` (the XDG base
    /// directory rule); `None` when none of them is set.
    pub fn default_dir() -> Option<PathBuf> {
        Self::default_dir_from(&|k| std::env::var_os(k))
    }

    /// [`DatabaseCache::default_dir`] with the environment read through `var`.
    fn default_dir_from(var: &dyn Fn(&str) -> Option<std::ffi::OsString>) -> Option<PathBuf> {
        match var(Self::ENV) {
            Some(d) if d.is_empty() => None,
            Some(d) => Some(PathBuf::from(d)),
            None => var("XDG_CACHE_HOME")
                .filter(|d| !d.is_empty())
                .map(PathBuf::from)
                .or_else(|| var("HOME").filter(|d| !d.is_empty()).map(|h| PathBuf::from(h).join(".cache")))
                .map(|d| d.join("sextant").join("databases")),
        }
    }

    /// `dir` when given, else [`DatabaseCache::default_dir`].
    pub fn at_or_default(dir: Option<&Path>) -> Self {
        DatabaseCache { dir: dir.map(Path::to_path_buf).or_else(Self::default_dir) }
    }

    /// No cache: every database is built in memory.
    pub fn none() -> Self {
        DatabaseCache { dir: None }
    }

    /// The file the database of `field_deg` over `catalog` is kept in.
    pub fn file_for(&self, key: &CatalogKey, field_deg: f64) -> Option<PathBuf> {
        self.dir
            .as_ref()
            .map(|d| d.join(format!("field-{field_deg:.3}deg-{}stars-{:016x}.sxdb", key.stars, key.fingerprint)))
    }

    /// The database for a field over `catalog` (whose key is `key`), from the cache when it
    /// holds a good one, else built (and saved there).
    pub fn database(&self, catalog: &Catalog, key: &CatalogKey, field_deg: f64, notes: Notes) -> Result<Database> {
        let cfg = IdentifyConfig::for_field(field_deg.to_radians());
        if let Some(d) = self.dir.as_ref().filter(|d| d.exists() && !d.is_dir()) {
            bail!(
                "database directory {}: for an image this is a directory of databases, and it is a file",
                d.display()
            );
        }
        let file = self.file_for(key, field_deg);
        if let Some(f) = file.as_ref().filter(|f| f.exists()) {
            let t0 = Instant::now();
            let loaded = std::fs::read(f)
                .with_context(|| format!("reading {}", f.display()))
                .and_then(|b| Database::from_bytes(&b).with_context(|| format!("loading {}", f.display())));
            match loaded {
                Ok(db) if *db.config() == cfg => {
                    notes(&format!("database {}: loaded in {:.2} s", f.display(), t0.elapsed().as_secs_f64()));
                    return Ok(db);
                }
                Ok(_) => {
                    notes(&format!("database {}: built with other settings than this build uses; rebuilt", f.display()))
                }
                Err(e) => notes(&format!("database {}: {e:#}; rebuilt", f.display())),
            }
        }
        let t0 = Instant::now();
        let db = Database::build(catalog, cfg);
        notes(&format!(
            "database for {field_deg:.1}°: {} pattern stars, {} patterns, built in {:.2} s{}",
            db.pattern_stars(),
            db.patterns(),
            t0.elapsed().as_secs_f64(),
            file.as_ref().map_or(String::new(), |f| format!(", kept in {}", f.display()))
        ));
        if let Some(f) = file {
            write_whole(&f, &db.to_bytes())?;
        }
        Ok(db)
    }
}

/// Write `bytes` to `path` through a temporary file in the same directory, renamed over it, so a
/// reader never sees half a file.
fn write_whole(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().context("a database file has a directory")?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        path.file_name().map_or_else(Default::default, |n| n.to_string_lossy()),
        std::process::id()
    ));
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}

/// The names of [`MODELS`], in their order.
pub fn calibration_model_name(k: usize) -> &'static str {
    ["f", "f, k1", "f, k1, k2", "f, k1, k2, cx, cy", "f, k1, k2, cx, cy, p1, p2"][k]
}

/// One image's part in a calibration.
pub struct CalibratedImage {
    /// The image's name.
    pub name: String,
    /// Its solve, when it had one: `(stars matched, horizontal field °, pinhole residual RMS px)`.
    pub solved: Option<(usize, f64, f64)>,
}

/// A camera fitted to solved frames ([`calibrate`]).
pub struct Calibration {
    /// The camera file: what `render`, `detect` and `solve --camera` read.
    pub model: FrameModel,
    /// The camera file as text, with a header of comments saying how it was fitted.
    pub text: String,
    /// Every model compared (`None`: did not converge), in [`MODELS`] order.
    pub fits: Vec<Option<CameraFit>>,
    /// The index of the one kept (smallest BIC).
    pub best: usize,
    /// Each image's part.
    pub images: Vec<CalibratedImage>,
    /// Frames solved and used.
    pub frames: usize,
}

/// Fit the camera of one or more images of one camera to their identified stars: each image is
/// solved with its field unknown (`fov_deg`, a hint), the distortion model chosen by BIC among
/// [`MODELS`], PSF and noise the images' medians, the photometric zero point from the matched
/// stars' V.
pub fn calibrate(
    images: &[(String, LoadedImage)],
    catalog: &Catalog,
    fov_deg: Option<f64>,
    algorithm: AlgorithmId,
    cache: &DatabaseCache,
    notes: Notes,
) -> Result<Calibration> {
    let v_of: HashMap<u32, f64> = catalog.stars().iter().map(|s| (s.hip, s.v_mag)).collect();
    let mut frames = Vec::new();
    let mut report = Vec::new();
    let mut size: Option<[u32; 2]> = None;
    let (mut focal, mut psf, mut sensor) = (Vec::new(), Vec::new(), None::<SensorModel>);
    let mut zero_points = Vec::new();
    for (name, img) in images {
        let solved = solve_field(img, name, catalog, CameraKnowledge::Unknown(fov_deg), algorithm, cache, &mut |_| {})?;
        match size {
            Some(s) if s != solved.size_px => bail!(
                "{name}: {}x{} pixels, the first image is {}x{}: one camera per calibration",
                solved.size_px[0],
                solved.size_px[1],
                s[0],
                s[1]
            ),
            _ => size = Some(solved.size_px),
        }
        let Some(s) = solved.solution else {
            notes(&format!("{name}: no attitude, left out"));
            report.push(CalibratedImage { name: name.clone(), solved: None });
            continue;
        };
        let id = &s.identification;
        let r = &id.residuals_arcsec;
        let rms_arcsec = (r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64).sqrt();
        let rms_px = rms_arcsec / sextant_core::units::ARCSEC_PER_RAD * s.focal_length_px;
        report.push(CalibratedImage {
            name: name.clone(),
            solved: Some((id.matches.len(), s.horizontal_fov_deg, rms_px)),
        });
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
    let [w, h] = size.context("a size when a frame is solved")?;
    let start = Camera {
        width_px: w,
        height_px: h,
        focal_length_mm: median(&mut focal) / 1000.0,
        pixel_pitch_um: 1.0,
        principal_point_px: None,
        distortion: Distortion::None,
    };
    let (fits, best) = calibrate_auto(&frames, &start).context("calibration")?;
    let c = fits[best].as_ref().context("the best fit exists")?;
    let pinhole_rms = fits[0].as_ref().map_or(f64::NAN, |p| p.rms_px);
    let mut sensor = sensor.context("a sensor when a frame is solved")?;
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
        calibration_model_name(best),
        MODELS.len()
    );
    let _ = writeln!(text, "# residual RMS {:.4} px (pinhole: {pinhole_rms:.4} px)", c.rms_px);
    let _ = writeln!(text, "# 1 µm pixels: focal_length_mm is the focal length in pixels / 1000; sensor noise and PSF as estimated from the images, a_ref_dn from the matched stars' V");
    text.push_str(&toml::to_string(&model).context("the camera as TOML")?);
    Ok(Calibration { model, text, fits, best, images: report, frames: frames.len() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hint_searches_ten_percent_around_it_and_none_searches_5_to_40_degrees() {
        let one = searches(Some(10.0)).unwrap();
        assert_eq!(one.len(), 1);
        assert!((one[0].1[0] - 9.0).abs() < 1e-12 && (one[0].1[1] - 11.0).abs() < 1e-12);
        let all = searches(None).unwrap();
        assert!((all[0].1[0] - SEARCH_FOV_DEG[0]).abs() < 1e-9);
        assert_eq!(all.last().unwrap().1[1], SEARCH_FOV_DEG[1]);
        // Consecutive ranges overlap: no field between 5 and 40° is left out.
        for p in all.windows(2) {
            assert!(p[1].1[0] <= p[0].1[1], "{p:?}");
        }
        let e = searches(Some(1.0)).unwrap_err().to_string();
        assert!(e.contains("2..60°") && e.contains("deeper catalog"), "{e}");
    }

    #[test]
    fn the_default_cache_follows_the_xdg_rule() {
        // Read through a map, not the process's environment (which the other tests share).
        let dir = |vars: &[(&str, &str)]| {
            let vars: Vec<(String, String)> = vars.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
            DatabaseCache::default_dir_from(&move |k| {
                vars.iter().find(|(n, _)| n == k).map(|(_, v)| std::ffi::OsString::from(v))
            })
        };
        let xdg_home = [("XDG_CACHE_HOME", "/x/cache"), ("HOME", "/home/u")];
        assert_eq!(dir(&xdg_home), Some(PathBuf::from("/x/cache/sextant/databases")));
        assert_eq!(dir(&[("HOME", "/home/u")]), Some(PathBuf::from("/home/u/.cache/sextant/databases")));
        assert_eq!(dir(&[("SEXTANT_DATABASE_DIR", "/d"), xdg_home[0], xdg_home[1]]), Some(PathBuf::from("/d")));
        assert_eq!(dir(&[("SEXTANT_DATABASE_DIR", ""), xdg_home[0], xdg_home[1]]), None);
        assert_eq!(dir(&[]), None);
    }

    #[test]
    fn a_cached_database_is_the_built_one_and_a_damaged_file_is_rebuilt() {
        let dir = tempfile::tempdir().unwrap();
        let cache = DatabaseCache { dir: Some(dir.path().join("db")) };
        let cat = sextant_core::catalog::default_synthetic_catalog().unwrap();
        let mut said = Vec::new();
        let key = CatalogKey::of(&cat);
        let built = cache.database(&cat, &key, 20.0, &mut |n| said.push(n.to_string())).unwrap();
        let file = cache.file_for(&key, 20.0).unwrap();
        assert!(file.exists() && said[0].contains("built"), "{said:?}");
        let loaded = cache.database(&cat, &key, 20.0, &mut |n| said.push(n.to_string())).unwrap();
        assert!(said[1].contains("loaded"), "{said:?}");
        assert_eq!(loaded.to_bytes(), built.to_bytes());
        std::fs::write(&file, b"not a database").unwrap();
        let rebuilt = cache.database(&cat, &key, 20.0, &mut |n| said.push(n.to_string())).unwrap();
        assert!(said[2].contains("rebuilt"), "{said:?}");
        assert_eq!(rebuilt.to_bytes(), built.to_bytes());
        assert_eq!(std::fs::read(&file).unwrap(), built.to_bytes(), "the damaged file is replaced");
        // No temporary file is left beside it.
        assert_eq!(std::fs::read_dir(file.parent().unwrap()).unwrap().count(), 1);
    }

    #[test]
    fn another_catalog_gets_another_file() {
        let cache = DatabaseCache { dir: Some(PathBuf::from("/c")) };
        let a = sextant_core::catalog::default_synthetic_catalog().unwrap();
        let b = crate::CatalogConfig::default().load().unwrap();
        assert_ne!(cache.file_for(&CatalogKey::of(&a), 20.0), cache.file_for(&CatalogKey::of(&b), 20.0));
        assert_eq!(catalog_fingerprint(&a), catalog_fingerprint(&a));
    }
}
