//! `sextant` for Python: the core library's render → detect → solve chain on numpy arrays.
//!
//! Built by maturin (`python/pyproject.toml`) as an abi3 wheel (CPython ≥ 3.9). Every call that
//! takes long (rendering, detection, identification, building a database) releases the GIL.
//! Errors are `ValueError`s carrying the library's own messages (the CLI's words). Conventions
//! (pixels, frames, quaternions, units) are the project's: `docs/conventions.md`; the Python
//! reference is `docs/python.md` and the typed stubs `python/sextant/_sextant.pyi`.

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sextant_core::attitude::Attitude;
use sextant_core::catalog::Catalog;
use sextant_core::image::Window;
use sextant_core::measure::centroid::{centroid as core_centroid, AlgorithmId, CentroidConfig};
use sextant_core::measure::detect::detect_with_background;
use sextant_core::sim::frame::{FixedPattern, FrameModel};
use sextant_core::sim::sky::stars_in_view;
use sextant_msgs::geometry_msgs::Vector3 as MsgVector3;
use sextant_msgs::sextant::{StarObservation, StarObservations};
use sextant_pipeline::convert::attitude_from_msg;
use sextant_pipeline::estimator::{Estimator, EstimatorConfig};
use sextant_pipeline::image_solve;
use sextant_pipeline::CatalogConfig;
use std::path::PathBuf;

mod bag;
mod image;

pub(crate) fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The frame model of `model_toml` (the `sextant render --camera` TOML format), or the default.
pub(crate) fn model_from(model_toml: Option<&str>) -> PyResult<FrameModel> {
    let model: FrameModel = match model_toml {
        Some(text) => toml::from_str(text).map_err(|e| value_error(format!("model_toml: {e}")))?,
        None => FrameModel::default(),
    };
    model.validate().map_err(value_error)?;
    Ok(model)
}

/// `synthetic`, `hipparcos` (the compiled-in Hipparcos catalog to V 7.5, propagated to 2026.0)
/// or a CSV path in the `data/hipparcos.csv` format.
pub(crate) fn catalog_from(name: &str) -> PyResult<Catalog> {
    CatalogConfig::named(name).load().map_err(|e| value_error(format!("{e:#}")))
}

/// The default frame model as TOML (camera, PSF, sampling, sensor, effects, exposure): edit it
/// and pass it back as `model_toml`.
#[pyfunction]
fn default_model_toml() -> PyResult<String> {
    toml::to_string(&FrameModel::default()).map_err(value_error)
}

/// The centroiding algorithms by name (`sextant detect --algorithm`).
#[pyfunction]
fn algorithms() -> Vec<&'static str> {
    AlgorithmId::ALL.iter().map(|a| a.name()).collect()
}

/// Render one frame of `catalog` for the attitude — RA, Dec of the boresight and roll, degrees,
/// or `inertial_from_sensor_xyzw` (a quaternion, `(x, y, z, w)`) instead — turning at
/// `rate_sensor_rad_s`, with noise keyed by `seed` and `frame_index`. Returns the image (uint16,
/// height × width) and its truth (a dict of arrays, one entry per star on the image).
#[pyfunction]
#[pyo3(signature = (ra_deg = None, dec_deg = None, roll_deg = None, *, inertial_from_sensor_xyzw = None, seed = 1, frame_index = 0, catalog = "hipparcos", rate_sensor_rad_s = (0.0, 0.0, 0.0), model_toml = None, mag_limit = 7.5))]
#[allow(clippy::too_many_arguments)]
fn render<'py>(
    py: Python<'py>,
    ra_deg: Option<f64>,
    dec_deg: Option<f64>,
    roll_deg: Option<f64>,
    inertial_from_sensor_xyzw: Option<(f64, f64, f64, f64)>,
    seed: u64,
    frame_index: u64,
    catalog: &str,
    rate_sensor_rad_s: (f64, f64, f64),
    model_toml: Option<&str>,
    mag_limit: f64,
) -> PyResult<(Bound<'py, PyArray2<u16>>, Bound<'py, PyDict>)> {
    let model = model_from(model_toml)?;
    let attitude =
        match (ra_deg, dec_deg, roll_deg, inertial_from_sensor_xyzw) {
            (Some(ra), Some(dec), Some(roll), None) => {
                Attitude::from_ra_dec_roll_deg(ra, dec, roll).map_err(value_error)?
            }
            (None, None, None, Some((x, y, z, w))) => Attitude::from_xyzw(x, y, z, w).map_err(value_error)?,
            _ => return Err(value_error(
                "give the attitude as ra_deg, dec_deg, roll_deg or as inertial_from_sensor_xyzw (not both, not part)",
            )),
        };
    let cat = catalog_from(catalog)?;
    let rate = [rate_sensor_rad_s.0, rate_sensor_rad_s.1, rate_sensor_rad_s.2];
    let (frame, truth) = py
        .allow_threads(|| -> sextant_core::Result<_> {
            let truth = stars_in_view(&cat, &model, &attitude, rate, mag_limit, 6.0)?;
            let stars: Vec<_> = truth.iter().map(|t| t.pixel_star()).collect();
            let frame = model.render(&stars, &FixedPattern::new(&model), seed, frame_index)?;
            Ok((frame, truth))
        })
        .map_err(value_error)?;
    let (w, h) = (frame.width as f64, frame.height as f64);
    let on_image: Vec<_> =
        truth.iter().filter(|t| t.x_px >= -0.5 && t.y_px >= -0.5 && t.x_px < w - 0.5 && t.y_px < h - 0.5).collect();
    let image = Array2::from_shape_vec((frame.height, frame.width), frame.dn).map_err(value_error)?;
    let d = PyDict::new(py);
    d.set_item("catalog_id", on_image.iter().map(|t| t.hip).collect::<Array1<u32>>().into_pyarray(py))?;
    d.set_item("x_px", on_image.iter().map(|t| t.x_px).collect::<Array1<f64>>().into_pyarray(py))?;
    d.set_item("y_px", on_image.iter().map(|t| t.y_px).collect::<Array1<f64>>().into_pyarray(py))?;
    d.set_item("magnitude", on_image.iter().map(|t| t.v_mag).collect::<Array1<f64>>().into_pyarray(py))?;
    d.set_item("flux_dn", on_image.iter().map(|t| t.flux_dn).collect::<Array1<f64>>().into_pyarray(py))?;
    let dirs: Vec<f64> = on_image.iter().flat_map(|t| t.direction_sensor).collect();
    d.set_item(
        "direction_sensor",
        Array2::from_shape_vec((on_image.len(), 3), dirs).map_err(value_error)?.into_pyarray(py),
    )?;
    d.set_item("inertial_from_sensor_xyzw", attitude.to_xyzw().to_vec())?;
    d.set_item("model_toml", toml::to_string(&model).map_err(value_error)?)?;
    Ok((image.into_pyarray(py), d))
}

/// Detect and centroid the stars of `image` (uint16, height × width). The camera is
/// `model_toml`'s (the image must have its size), or, when none is given, estimated from the
/// frame as `sextant detect IMAGE` does (PSF, background and noise; directions for a horizontal
/// field of `fov_deg`, default 15°). Returns a dict of arrays, one entry per detection,
/// brightest first: `x_px`, `y_px`, `flux_dn`, `magnitude`, `snr`, `covariance_px2` (n × 2 × 2),
/// `direction_sensor` (n × 3), `flags` (the `StarObservation.FLAG_*` bits; 0 = clean),
/// `peak_u`, `peak_v`, `peak_dn`, `pixel_count`; and `camera` (`"given"` or `"estimated"`),
/// `psf_sigma_px`, `model_toml` (the camera given, else None). Unmeasured detections have NaN
/// positions.
#[pyfunction]
#[pyo3(signature = (image, *, algorithm = "gauss_fit", model_toml = None, fov_deg = None, bits = 16))]
fn detect<'py>(
    py: Python<'py>,
    image: PyReadonlyArray2<'py, u16>,
    algorithm: &str,
    model_toml: Option<&str>,
    fov_deg: Option<f64>,
    bits: u32,
) -> PyResult<Bound<'py, PyDict>> {
    let given = model_toml.map(|t| model_from(Some(t))).transpose()?;
    let alg: AlgorithmId = algorithm.parse().map_err(value_error)?;
    let img = image::loaded(&image, bits)?;
    if let Some(f) = fov_deg.filter(|f| !(f.is_finite() && *f > 0.0 && *f < 180.0)) {
        return Err(value_error(format!("fov_deg = {f}: a horizontal field of view in degrees, in (0, 180)")));
    }
    let im = image_solve::model_for(&img, "image", given.as_ref().map(|m| (m, "model_toml")), alg, fov_deg)
        .map_err(|e| value_error(format!("{e:#}")))?;
    let (dets, _) =
        py.allow_threads(|| detect_with_background(&img.frame, &im.model, &im.detection)).map_err(value_error)?;
    let out = detections_dict(py, &dets)?;
    out.set_item("algorithm", alg.name())?;
    out.set_item("camera", if given.is_some() { "given" } else { "estimated" })?;
    out.set_item("psf_sigma_px", im.model.psf.sigma_px)?;
    out.set_item("model_toml", model_toml)?;
    Ok(out)
}

/// The per-detection arrays of [`detect`].
fn detections_dict<'py>(
    py: Python<'py>,
    dets: &[sextant_core::measure::detect::Detection],
) -> PyResult<Bound<'py, PyDict>> {
    let n = dets.len();
    let m = |f: &dyn Fn(&sextant_core::measure::detect::StarMeasurement) -> f64| -> Array1<f64> {
        dets.iter().map(|d| d.measured().map_or(f64::NAN, f)).collect()
    };
    let out = PyDict::new(py);
    out.set_item("x_px", m(&|s| s.x_px).into_pyarray(py))?;
    out.set_item("y_px", m(&|s| s.y_px).into_pyarray(py))?;
    out.set_item("flux_dn", m(&|s| s.flux_dn).into_pyarray(py))?;
    out.set_item("magnitude", m(&|s| s.magnitude).into_pyarray(py))?;
    out.set_item("snr", m(&|s| s.snr).into_pyarray(py))?;
    let mut cov = Array3::<f64>::from_elem((n, 2, 2), f64::NAN);
    let mut dir = Array2::<f64>::from_elem((n, 3), f64::NAN);
    for (i, d) in dets.iter().enumerate() {
        if let Some(s) = d.measured() {
            for a in 0..2 {
                for b in 0..2 {
                    cov[[i, a, b]] = s.cov_px2[a][b];
                }
            }
            for a in 0..3 {
                dir[[i, a]] = s.direction_sensor[a];
            }
        }
    }
    out.set_item("covariance_px2", cov.into_pyarray(py))?;
    out.set_item("direction_sensor", dir.into_pyarray(py))?;
    out.set_item("flags", dets.iter().map(|d| d.flags).collect::<Array1<u32>>().into_pyarray(py))?;
    out.set_item("peak_u", dets.iter().map(|d| d.peak_px[0] as u32).collect::<Array1<u32>>().into_pyarray(py))?;
    out.set_item("peak_v", dets.iter().map(|d| d.peak_px[1] as u32).collect::<Array1<u32>>().into_pyarray(py))?;
    out.set_item("peak_dn", dets.iter().map(|d| d.peak_dn).collect::<Array1<u16>>().into_pyarray(py))?;
    out.set_item("pixel_count", dets.iter().map(|d| d.pixel_count as u32).collect::<Array1<u32>>().into_pyarray(py))?;
    Ok(out)
}

/// Centroid one window (a square float array, odd side 5 to 31, DN, the star near its centre)
/// with `algorithm`; returns `(x, y)` in window pixels (pixel centres at integers, (0, 0) the
/// top-left). Raises `ValueError` with the failure's kind when the algorithm gives none.
#[pyfunction]
#[pyo3(signature = (window, *, algorithm = "gauss_fit", model_toml = None))]
fn centroid(window: PyReadonlyArray2<'_, f64>, algorithm: &str, model_toml: Option<&str>) -> PyResult<(f64, f64)> {
    let shape = window.shape();
    if shape[0] != shape[1] {
        return Err(value_error(format!("window is {}x{}: it must be square", shape[0], shape[1])));
    }
    let alg: AlgorithmId = algorithm.parse().map_err(value_error)?;
    let pixels: Vec<f64> = window.as_array().iter().copied().collect();
    let w = Window::from_pixels(shape[0], pixels)
        .ok_or_else(|| value_error(format!("window of side {}: odd, 5 to 31, finite", shape[0])))?;
    let wm = model_from(model_toml)?.instrument().window_model(shape[0]);
    let c = core_centroid(alg, &w, &CentroidConfig::for_model(&wm)).map_err(|f| value_error(format!("{f:?}")))?;
    Ok((c.x_px, c.y_px))
}

/// Lost-in-space identification and attitude over one catalog, with its pattern database built
/// once (~0.25 s for the default camera).
#[pyclass(module = "sextant")]
struct Solver {
    /// The attitude estimator node's logic, lost in space (no tracking gap): the chain's
    /// identification and solution for every door (`sextant_pipeline::chain`).
    estimator: std::sync::Mutex<Estimator>,
}

#[pymethods]
impl Solver {
    /// A solver for `catalog` (see `render`) and the camera of `model_toml`.
    #[new]
    #[pyo3(signature = (*, catalog = "hipparcos", model_toml = None))]
    fn new(py: Python<'_>, catalog: &str, model_toml: Option<&str>) -> PyResult<Self> {
        let camera = model_from(model_toml)?.camera;
        let cat = catalog_from(catalog)?;
        let cfg = EstimatorConfig { camera, max_track_gap_s: 0.0, ..Default::default() };
        let estimator = py.allow_threads(|| Estimator::new(cfg, cat)).map_err(value_error)?;
        Ok(Solver { estimator: std::sync::Mutex::new(estimator) })
    }

    /// Identify and solve `stars` (the dict `detect` returns; its clean detections, flags 0, are
    /// used), as the attitude estimator node does. Returns a dict: `valid`; with `valid`:
    /// `inertial_from_sensor_xyzw`, `ra_dec_roll_deg`, `covariance_rad2` (3 × 3, sensor frame:
    /// x, y cross-boresight, z roll; the node's, widened by the residuals when they reject the
    /// centroid covariances), `matches` (list of (detection index, catalog id)),
    /// `residuals_arcsec`, `false_probability`; without: `reason`.
    fn solve<'py>(&self, py: Python<'py>, stars: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyDict>> {
        let get = |k: &str| -> PyResult<Bound<'py, PyAny>> {
            stars.get_item(k)?.ok_or_else(|| value_error(format!("stars has no '{k}' (pass what detect returns)")))
        };
        if let Some(c) = stars.get_item("camera")? {
            if c.extract::<String>()? == "estimated" {
                return Err(value_error(
                    "these detections come from a camera estimated from the frame (detect without model_toml): \
                     their directions assume a nominal field; solve the image itself with \
                     sextant.solve(image, fov_deg=...) (or no hint), or detect with the camera's model_toml",
                ));
            }
        }
        let dirs: PyReadonlyArray2<'py, f64> = get("direction_sensor")?.extract()?;
        let flags: Vec<u32> = vec_from(&get("flags")?)?;
        let flux: Vec<f64> = vec_from(&get("flux_dn")?)?;
        let cov: numpy::PyReadonlyArray3<'py, f64> = get("covariance_px2")?.extract()?;
        let (dirs, cov) = (dirs.as_array(), cov.as_array());
        if dirs.shape()[0] != flags.len() || flux.len() != flags.len() || cov.shape()[0] != flags.len() {
            return Err(value_error("stars: direction_sensor, flags, flux_dn and covariance_px2 differ in length"));
        }
        if dirs.shape()[1] != 3 || cov.shape()[1..] != [2, 2] {
            return Err(value_error("stars: direction_sensor must be N x 3 and covariance_px2 N x 2 x 2"));
        }
        let list = StarObservations {
            stars: (0..flags.len())
                .map(|i| StarObservation {
                    covariance_px2: [cov[[i, 0, 0]], cov[[i, 0, 1]], cov[[i, 1, 0]], cov[[i, 1, 1]]],
                    direction_sensor: MsgVector3 { x: dirs[[i, 0]], y: dirs[[i, 1]], z: dirs[[i, 2]] },
                    flux_dn: flux[i],
                    flags: flags[i],
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        };
        let estimator = &self.estimator;
        let sol = py.allow_threads(|| estimator.lock().map(|mut e| e.process(&list)).ok());
        let sol = sol.ok_or_else(|| value_error("the solver panicked on an earlier call"))?;
        let out = PyDict::new(py);
        out.set_item("valid", sol.valid)?;
        if !sol.valid {
            out.set_item("reason", sol.invalid_reason)?;
            return Ok(out);
        }
        let a = attitude_from_msg(&sol.inertial_from_sensor).map_err(value_error)?;
        out.set_item("inertial_from_sensor_xyzw", a.to_xyzw().to_vec())?;
        out.set_item("ra_dec_roll_deg", a.to_ra_dec_roll_deg().to_vec())?;
        let c = sol.covariance_rad2;
        let cov = Array2::from_shape_fn((3, 3), |(r, k)| c[3 * r + k]);
        out.set_item("covariance_rad2", cov.into_pyarray(py))?;
        let matches: Vec<(usize, u32)> = sol
            .matched_observation_index
            .iter()
            .map(|&i| i as usize)
            .zip(sol.matched_catalog_id.iter().copied())
            .collect();
        out.set_item("matches", matches)?;
        out.set_item("residuals_arcsec", PyArray1::from_vec(py, sol.residuals_arcsec))?;
        out.set_item("false_probability", sol.false_probability)?;
        Ok(out)
    }
}

/// A 1-D array of `T` (numpy's own dtype: read without a Python object per element) or any
/// sequence of numbers, as a `Vec`.
fn vec_from<'py, T>(obj: &Bound<'py, PyAny>) -> PyResult<Vec<T>>
where
    T: numpy::Element + Copy + for<'a> FromPyObject<'a>,
{
    match obj.extract::<numpy::PyReadonlyArray1<'py, T>>() {
        Ok(a) => Ok(a.as_array().iter().copied().collect()),
        Err(_) => obj.extract(),
    }
}

/// Solve `stars_or_image`. Detections (what `detect` returns for a given camera):
/// `Solver(catalog=..., model_toml=...).solve(stars)` in one call (builds the database each
/// time: keep a `Solver` for many frames). An image (uint16 array): `solve_image` with
/// `fov_deg`, `model_toml`, `algorithm` and `database_dir`.
#[pyfunction]
#[pyo3(signature = (stars_or_image, *, catalog = "hipparcos", model_toml = None, fov_deg = None, algorithm = "gauss_fit", database_dir = None, bits = 16))]
#[allow(clippy::too_many_arguments)]
fn solve<'py>(
    py: Python<'py>,
    stars_or_image: &Bound<'py, PyAny>,
    catalog: &str,
    model_toml: Option<&str>,
    fov_deg: Option<f64>,
    algorithm: &str,
    database_dir: Option<PathBuf>,
    bits: u32,
) -> PyResult<Bound<'py, PyDict>> {
    if let Ok(stars) = stars_or_image.downcast::<PyDict>() {
        if fov_deg.is_some() {
            return Err(value_error(
                "fov_deg is for an image of an unknown camera: pass the image, or detections with their model_toml",
            ));
        }
        return Solver::new(py, catalog, model_toml)?.solve(py, stars);
    }
    let image: PyReadonlyArray2<'py, u16> = stars_or_image
        .extract()
        .map_err(|_| value_error("stars_or_image: the dict detect returns, or an image (a 2-D uint16 numpy array)"))?;
    image::solve_image(py, image, fov_deg, model_toml, catalog, algorithm, database_dir, bits)
}

/// The paper's Monte Carlo (`sextant montecarlo`): `runs` synthetic 7x7 windows per magnitude
/// through every algorithm, on `threads` threads (0: all cores; the results do not depend on
/// it). `config_toml` is the `sextant montecarlo --config` format; the keyword arguments given
/// override it. Returns a dict of arrays, one entry per (algorithm, magnitude) cell:
/// `algorithm`, `magnitude`, `runs`, `valid`, `centroid_err_mean_px`, `centroid_err_rms_px`,
/// `centroid_err_p95_px`, `mag_err_mean`, `mag_err_std`, `crlb_centroid_rms_px`,
/// `crlb_magnitude_std` (NaN where a cell has no valid run).
#[pyfunction]
#[pyo3(signature = (*, runs = None, magnitudes = None, algorithms = None, seed = None, config_toml = None, threads = 0))]
#[allow(clippy::too_many_arguments)]
fn montecarlo<'py>(
    py: Python<'py>,
    runs: Option<u32>,
    magnitudes: Option<Vec<f64>>,
    algorithms: Option<Vec<String>>,
    seed: Option<u64>,
    config_toml: Option<&str>,
    threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    use sextant_core::montecarlo::{run, MonteCarloConfig};
    let mut cfg: MonteCarloConfig = match config_toml {
        Some(t) => toml::from_str(t).map_err(|e| value_error(format!("config_toml: {e}")))?,
        None => MonteCarloConfig::default(),
    };
    if let Some(r) = runs {
        cfg.runs = r;
    }
    if let Some(m) = magnitudes {
        cfg.magnitudes = m;
    }
    if let Some(a) = algorithms {
        cfg.algorithms = a.iter().map(|n| n.parse()).collect::<sextant_core::Result<_>>().map_err(value_error)?;
    }
    if let Some(s) = seed {
        cfg.seed = s;
    }
    let threads = if threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { threads };
    let r = py.allow_threads(|| run(&cfg, threads, &|_| {})).map_err(value_error)?;
    let col = |f: &dyn Fn(&sextant_core::montecarlo::CellStats) -> f64| -> Bound<'py, PyArray1<f64>> {
        r.cells.iter().map(f).collect::<Array1<f64>>().into_pyarray(py)
    };
    let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let out = PyDict::new(py);
    out.set_item("algorithm", r.cells.iter().map(|c| c.algorithm.name()).collect::<Vec<_>>())?;
    out.set_item("magnitude", col(&|c| c.magnitude))?;
    out.set_item("runs", r.cells.iter().map(|c| c.runs).collect::<Array1<u32>>().into_pyarray(py))?;
    out.set_item("valid", r.cells.iter().map(|c| c.valid).collect::<Array1<u32>>().into_pyarray(py))?;
    out.set_item("centroid_err_mean_px", col(&|c| nan(c.centroid_err_mean_px)))?;
    out.set_item("centroid_err_rms_px", col(&|c| nan(c.centroid_err_rms_px)))?;
    out.set_item("centroid_err_p95_px", col(&|c| nan(c.centroid_err_p95_px)))?;
    out.set_item("mag_err_mean", col(&|c| nan(c.mag_err_mean)))?;
    out.set_item("mag_err_std", col(&|c| nan(c.mag_err_std)))?;
    out.set_item("crlb_centroid_rms_px", col(&|c| c.crlb.centroid_rms_px))?;
    out.set_item("crlb_magnitude_std", col(&|c| c.crlb.magnitude_std))?;
    out.set_item("seed", r.seed)?;
    Ok(out)
}

/// The number of runs of the campaign file at `config_path` (checked as `sextant campaign
/// --dry-run` checks it).
#[pyfunction]
fn campaign_runs(config_path: PathBuf) -> PyResult<u64> {
    Ok(campaign_plan(&config_path)?.runs())
}

fn campaign_plan(config_path: &std::path::Path) -> PyResult<sextant_campaign::Plan> {
    sextant_campaign::Plan::from_file(config_path).map_err(|e| value_error(format!("{e:#}")))
}

/// Run shard `shard` of `shards` of the campaign at `config_path` into `out_dir` (what
/// `sextant campaign CONFIG --out DIR --shard I/N` does) on `threads` threads (0: all cores),
/// with the GIL released. Returns `"written"` or `"complete"` (its part was already there and
/// whole: nothing run). Stateless: safe to retry, and to run on any worker.
#[pyfunction]
#[pyo3(signature = (config_path, out_dir, shard, shards, *, threads = 1))]
fn campaign_shard(
    py: Python<'_>,
    config_path: PathBuf,
    out_dir: PathBuf,
    shard: u64,
    shards: u64,
    threads: usize,
) -> PyResult<&'static str> {
    let plan = campaign_plan(&config_path)?;
    let which = sextant_campaign::Shard::new(shard, shards).map_err(value_error)?;
    let threads = if threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { threads };
    let status = py
        .allow_threads(|| -> anyhow::Result<_> {
            let chain = sextant_campaign::chain_for(&plan)?;
            sextant_campaign::run_shard(&plan, &chain, &out_dir, which, threads, &|_| {})
        })
        .map_err(|e| value_error(format!("{e:#}")))?;
    Ok(match status {
        sextant_campaign::ShardStatus::Complete { .. } => "complete",
        sextant_campaign::ShardStatus::Written { .. } => "written",
    })
}

/// Merge the parts in `out_dir` (`sextant campaign merge DIR`): every run present exactly once;
/// writes `campaign.parquet` and `report.md`. Returns `{"rows", "parts", "table", "report"}`.
#[pyfunction]
fn campaign_merge<'py>(py: Python<'py>, out_dir: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let m = py.allow_threads(|| sextant_campaign::merge(&out_dir)).map_err(|e| value_error(format!("{e:#}")))?;
    let d = PyDict::new(py);
    d.set_item("rows", m.rows)?;
    d.set_item("parts", m.parts)?;
    d.set_item("table", m.table.display().to_string())?;
    d.set_item("report", m.report.display().to_string())?;
    Ok(d)
}

#[pymodule]
fn _sextant(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(default_model_toml, m)?)?;
    m.add_function(wrap_pyfunction!(algorithms, m)?)?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(detect, m)?)?;
    m.add_function(wrap_pyfunction!(centroid, m)?)?;
    m.add_function(wrap_pyfunction!(solve, m)?)?;
    m.add_function(wrap_pyfunction!(image::read_image, m)?)?;
    m.add_function(wrap_pyfunction!(image::solve_image, m)?)?;
    m.add_function(wrap_pyfunction!(image::calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(image::database_dir, m)?)?;
    m.add_function(wrap_pyfunction!(montecarlo, m)?)?;
    m.add_function(wrap_pyfunction!(bag::read_bag, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_runs, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_shard, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_merge, m)?)?;
    m.add_class::<Solver>()?;
    m.add_class::<bag::BagMessages>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
