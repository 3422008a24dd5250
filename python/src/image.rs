//! Images of any camera from Python: `read_image`, `solve_image` and `calibrate`, the same
//! functions (`sextant_pipeline::image_solve`) `sextant solve IMAGE` and `sextant calibrate`
//! run, so Python and the CLI give the same answers.

use crate::{catalog_from, model_from, value_error};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use sextant_core::image::Frame;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_pipeline::image_solve::{self, CameraKnowledge, DatabaseCache};
use sextant_pipeline::imageio::{self, LoadedImage};
use std::path::PathBuf;

/// A numpy image as the readers' [`LoadedImage`], its DN of `bits` depth.
pub(crate) fn loaded(image: &PyReadonlyArray2<'_, u16>, bits: u32) -> PyResult<LoadedImage> {
    if !(1..=16).contains(&bits) {
        return Err(value_error(format!("bits = {bits}: the DN's bit depth, 1 to 16")));
    }
    let shape = image.shape();
    let (h, w) = (shape[0], shape[1]);
    let dn: Vec<u16> = match image.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => image.as_array().iter().copied().collect(),
    };
    Ok(LoadedImage { frame: Frame { width: w, height: h, dn }, bits, notes: Vec::new() })
}

/// Read an image file as `sextant solve`/`detect` do (PNG, JPEG, TIFF, FITS; colour converted to
/// grey; within the pixel limit `SEXTANT_MAX_PIXELS`). Returns `(image, info)`: the DN as
/// uint16 (height × width) and `{"bits": 8 or 16, "notes": [what the reader did]}`; pass `bits`
/// on to `detect`/`solve`.
#[pyfunction]
pub(crate) fn read_image<'py>(
    py: Python<'py>,
    path: PathBuf,
) -> PyResult<(Bound<'py, PyArray2<u16>>, Bound<'py, PyDict>)> {
    let img = py.allow_threads(|| imageio::read_image(&path)).map_err(|e| value_error(format!("{e:#}")))?;
    let info = PyDict::new(py);
    info.set_item("bits", img.bits)?;
    info.set_item("notes", PyList::new(py, &img.notes)?)?;
    let a = Array2::from_shape_vec((img.frame.height, img.frame.width), img.frame.dn).map_err(value_error)?;
    Ok((a.into_pyarray(py), info))
}

/// The cache of `database_dir`, or the default one (`DatabaseCache::default_dir`).
fn cache_for(database_dir: Option<PathBuf>) -> DatabaseCache {
    DatabaseCache::at_or_default(database_dir.as_deref())
}

/// The directory identification databases are kept in by default (`$SEXTANT_DATABASE_DIR`,
/// else `$XDG_CACHE_HOME/sextant/databases`, else `~/.cache/sextant/databases`), or None when the
/// cache is off (`SEXTANT_DATABASE_DIR` set empty).
#[pyfunction]
pub(crate) fn database_dir() -> Option<String> {
    DatabaseCache::default_dir().map(|d| d.display().to_string())
}

/// Solve an image (uint16 array) of an unknown camera, as `sextant solve IMAGE` does: the camera
/// estimated from the frame and its field searched within `fov_deg` ± 10 % (or 5..40° with no
/// hint), or `model_toml`'s camera (the `sextant calibrate` camera file) within ± 2 %. Databases
/// are kept in `database_dir` (default: `database_dir()`). Returns a dict: `valid`,
/// `stars_used`, `detections`, `searched_fov_deg`, `psf_sigma_px`, `solve_s`; with `valid`:
/// `inertial_from_sensor_xyzw`, `ra_dec_roll_deg`, `covariance_rad2`, `horizontal_fov_deg`,
/// `focal_length_px`, `matches` (list of (index into `x_px`/`y_px`, catalog id)), `x_px`,
/// `y_px` (the positions the search used), `residuals_arcsec`, `false_probability`; without:
/// `reason`.
#[pyfunction]
#[pyo3(signature = (image, *, fov_deg = None, model_toml = None, catalog = "hipparcos", algorithm = "gauss_fit", database_dir = None, bits = 16))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve_image<'py>(
    py: Python<'py>,
    image: PyReadonlyArray2<'py, u16>,
    fov_deg: Option<f64>,
    model_toml: Option<&str>,
    catalog: &str,
    algorithm: &str,
    database_dir: Option<PathBuf>,
    bits: u32,
) -> PyResult<Bound<'py, PyDict>> {
    let model = model_toml.map(|t| model_from(Some(t))).transpose()?;
    if model.is_some() && fov_deg.is_some() {
        return Err(value_error("give fov_deg (an unknown camera) or model_toml (a known one), not both"));
    }
    let knowledge = match &model {
        Some(m) => CameraKnowledge::Known(m),
        None => CameraKnowledge::Unknown(fov_deg),
    };
    let alg: AlgorithmId = algorithm.parse().map_err(value_error)?;
    let img = loaded(&image, bits)?;
    let cat = catalog_from(catalog)?;
    let cache = cache_for(database_dir);
    let solved = py
        .allow_threads(|| image_solve::solve_field(&img, "image", &cat, knowledge, alg, &cache, &mut |_| {}))
        .map_err(|e| value_error(format!("{e:#}")))?;
    let out = PyDict::new(py);
    out.set_item("valid", solved.solution.is_some())?;
    out.set_item("stars_used", solved.measured_px.len())?;
    out.set_item("detections", solved.detections.len())?;
    out.set_item("searched_fov_deg", solved.searched_fov_deg.to_vec())?;
    out.set_item("psf_sigma_px", solved.model.psf.sigma_px)?;
    out.set_item("solve_s", solved.solve_s)?;
    out.set_item("x_px", PyArray1::from_iter(py, solved.measured_px.iter().map(|p| p[0])))?;
    out.set_item("y_px", PyArray1::from_iter(py, solved.measured_px.iter().map(|p| p[1])))?;
    match &solved.solution {
        Some(s) => {
            let id = &s.identification;
            let a = id.solution.attitude;
            out.set_item("inertial_from_sensor_xyzw", a.to_xyzw().to_vec())?;
            out.set_item("ra_dec_roll_deg", a.to_ra_dec_roll_deg().to_vec())?;
            let c = id.solution.covariance_rad2;
            out.set_item("covariance_rad2", Array2::from_shape_fn((3, 3), |(r, k)| c[(r, k)]).into_pyarray(py))?;
            out.set_item("horizontal_fov_deg", s.horizontal_fov_deg)?;
            out.set_item("focal_length_px", s.focal_length_px)?;
            out.set_item("matches", id.matches.clone())?;
            out.set_item("residuals_arcsec", PyArray1::from_vec(py, id.residuals_arcsec.clone()))?;
            out.set_item("false_probability", id.false_probability)?;
        }
        None => out.set_item("reason", solved.failure().unwrap_or_default())?,
    }
    Ok(out)
}

/// Fit the camera of one or more images of one camera (paths, or uint16 arrays) to their
/// identified stars, as `sextant calibrate` does; `fov_deg` is a hint (± 10 %). Returns a dict:
/// `camera_toml` (the camera file, byte for byte what `sextant calibrate --out` writes: `render`,
/// `detect`, `solve` and the nodes read it), `model` (the distortion model kept), `rms_px`,
/// `pinhole_rms_px`, `fitted` (list of (term, value, sigma)), `frames` (images solved and used),
/// `images` (per image: None, or (stars matched, field °, pinhole residual RMS px)).
#[pyfunction]
#[pyo3(signature = (images, *, fov_deg = None, catalog = "hipparcos", algorithm = "gauss_fit", database_dir = None, bits = 16))]
pub(crate) fn calibrate<'py>(
    py: Python<'py>,
    images: &Bound<'py, PyList>,
    fov_deg: Option<f64>,
    catalog: &str,
    algorithm: &str,
    database_dir: Option<PathBuf>,
    bits: u32,
) -> PyResult<Bound<'py, PyDict>> {
    let alg: AlgorithmId = algorithm.parse().map_err(value_error)?;
    let mut loaded_images = Vec::new();
    for (k, item) in images.iter().enumerate() {
        if let Ok(a) = item.extract::<PyReadonlyArray2<'py, u16>>() {
            loaded_images.push((format!("image {k}"), loaded(&a, bits)?));
        } else {
            let path: PathBuf =
                item.extract().map_err(|_| value_error(format!("images[{k}]: a path or a 2-D uint16 numpy array")))?;
            let img = py.allow_threads(|| imageio::read_image(&path)).map_err(|e| value_error(format!("{e:#}")))?;
            loaded_images.push((path.display().to_string(), img));
        }
    }
    let cat = catalog_from(catalog)?;
    let cache = cache_for(database_dir);
    let cal = py
        .allow_threads(|| image_solve::calibrate(&loaded_images, &cat, fov_deg, alg, &cache, &mut |_| {}))
        .map_err(|e| value_error(format!("{e:#}")))?;
    let best = cal.fits[cal.best].as_ref().ok_or_else(|| value_error("the best fit exists"))?;
    let out = PyDict::new(py);
    out.set_item("camera_toml", &cal.text)?;
    out.set_item("model", image_solve::calibration_model_name(cal.best))?;
    out.set_item("rms_px", best.rms_px)?;
    out.set_item("pinhole_rms_px", cal.fits[0].as_ref().map_or(f64::NAN, |p| p.rms_px))?;
    out.set_item("fitted", best.fitted.iter().map(|f| (f.name.to_string(), f.value, f.sigma)).collect::<Vec<_>>())?;
    out.set_item("frames", cal.frames)?;
    out.set_item("images", cal.images.iter().map(|i| i.solved).collect::<Vec<_>>())?;
    Ok(out)
}
