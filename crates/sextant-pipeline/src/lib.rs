//! # sextant-pipeline
//!
//! Sextant's node logic without DDS. Each node is a plain struct that takes messages and returns
//! messages, so tests, the `sextant` command and the DDS binaries of `nodes/` all drive the same
//! code:
//!
//! | node | struct | configuration |
//! |---|---|---|
//! | sky simulator | [`sky_simulator::SkySimulator`] (scenarios: [`scenario`]) | [`sky_simulator::SkySimulatorConfig`] |
//! | centroider | [`centroider::Centroider`] | [`centroider::CentroiderConfig`] |
//! | attitude estimator | [`estimator::Estimator`] | [`estimator::EstimatorConfig`] |
//! | evaluator | [`evaluator::Evaluator`], with [`evaluator::Scores`] as the one aggregate of its scores | [`evaluator::EvaluatorConfig`] |
//!
//! [`chain`] runs the centroider's and the estimator's logic in turn on one frame, for every door
//! that runs frames without DDS (benchmarks, the rate sweep, campaigns); [`heads`] runs several
//! heads' chains and fuses their stars into one body attitude. [`convert`] maps core types to messages and back; [`environment`] is the spacecraft's world
//! (epoch, orbit, ephemeris) the simulator renders and the estimator corrects for, with [`odometry`] the orbit a GNC simulator gives on `orbit/odometry`; [`gyro`] takes a gyro's rate (`imu`) for
//! the centroider and the estimator; [`tf`] gives the estimate as TF edges and a
//! pose with covariance; [`replay`] reads a recorded bag back for the
//! offline chain (`sextant eval`); [`imageio`] reads images from other cameras (PNG, JPEG, TIFF,
//! FITS) within a pixel limit and [`image_solve`] detects, solves and calibrates them, for `sextant solve`/`detect`/`calibrate` and the Python package alike. Dependency arrows point one way: `nodes/` and `sextant-cli` →
//! this crate → `sextant-core`; nothing here opens a DDS participant, and the measurement nodes
//! (centroider, estimator) use only the core's measurement side.

pub mod centroider;
pub mod chain;
pub mod convert;
pub mod dose;
pub mod environment;
pub mod estimator;
pub mod evaluator;
pub mod gyro;
pub mod heads;
pub mod image_solve;
pub mod imageio;
pub mod odometry;
pub mod replay;
pub mod scenario;
pub mod score;
pub mod sky_simulator;
pub mod tf;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use sextant_core::catalog::{default_synthetic_catalog, Catalog};
use std::path::PathBuf;

/// Where the star catalog comes from (shared by the simulator and the estimator).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct CatalogConfig {
    /// CSV catalog (`data/hipparcos.csv` format), relative to the working directory. The default
    /// `data/hipparcos.csv` falls back to the compiled-in copy ([`EMBEDDED_HIPPARCOS_CSV`]) where
    /// no such file exists. `synthetic` selects a made-up sky instead.
    pub path: PathBuf,
    /// Epoch of the catalog positions, Julian years (Hipparcos: 1991.25).
    pub catalog_epoch_jyear: f64,
    /// Observation epoch: proper motion is propagated to it, Julian years.
    pub epoch_jyear: f64,
}

impl Default for CatalogConfig {
    fn default() -> Self {
        CatalogConfig { path: PathBuf::from(DEFAULT_CATALOG_PATH), catalog_epoch_jyear: 1991.25, epoch_jyear: 2026.0 }
    }
}

/// The catalog's default path.
pub const DEFAULT_CATALOG_PATH: &str = "data/hipparcos.csv";

/// `data/hipparcos.csv` of the source tree, compiled in: the default catalog wherever the
/// command runs (an installed binary, another directory) when no such file is there.
pub const EMBEDDED_HIPPARCOS_CSV: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/hipparcos.csv"));

impl CatalogConfig {
    /// The catalog of a name: `hipparcos` (the default path, so the compiled-in copy where the
    /// working directory has none), `synthetic`, or a CSV path; default epochs.
    pub fn named(name: &str) -> CatalogConfig {
        let path = match name {
            "hipparcos" => PathBuf::from(DEFAULT_CATALOG_PATH),
            other => PathBuf::from(other),
        };
        CatalogConfig { path, ..Default::default() }
    }

    /// Load the catalog: `synthetic`, a CSV file, or (for the default path when the working
    /// directory has no such file) the compiled-in Hipparcos copy.
    pub fn load(&self) -> Result<Catalog> {
        if self.path.as_os_str() == "synthetic" {
            return Ok(default_synthetic_catalog()?);
        }
        let path = &self.path;
        let file_text;
        let (text, origin): (&str, String) = if path.as_os_str() == DEFAULT_CATALOG_PATH && !path.exists() {
            (EMBEDDED_HIPPARCOS_CSV, "the compiled-in data/hipparcos.csv".to_string())
        } else {
            file_text = std::fs::read_to_string(path)
                .with_context(|| format!("reading the star catalog {} (catalog.path)", path.display()))?;
            (&file_text, path.display().to_string())
        };
        Catalog::parse_csv(text, self.catalog_epoch_jyear, self.epoch_jyear)
            .with_context(|| format!("parsing the star catalog {origin}"))
    }
}

/// A TOML configuration error in a user's words: toml's message for a choice (an enum such as
/// `algorithm` or `rate_axis`) given as a table, "wanted exactly 1 element, found 0 elements",
/// becomes what was expected. Every other error is kept as it is (toml's own text names the line
/// and the field).
pub fn toml_error(e: toml::de::Error) -> anyhow::Error {
    let text = e.to_string();
    match ["wanted exactly 1 element, found 0 elements", "wanted exactly 1 element, more than 1 element"]
        .iter()
        .find(|w| text.contains(*w))
    {
        Some(w) => anyhow::anyhow!(
            "{}",
            text.replace(
                w,
                "a table where a choice was expected: give its name as a string, e.g. algorithm = \"gauss_fit\" \
                 or rate_axis = \"boresight\""
            )
        ),
        None => anyhow::Error::new(e),
    }
}

/// A camera file: the TOML `FrameModel` that `sextant render` writes beside its frames and
/// `sextant calibrate` fits (camera, PSF, sampling, sensor; renderer settings too). Errors name
/// the file and the field.
pub fn load_camera_file(path: &std::path::Path) -> Result<sextant_core::sim::frame::FrameModel> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading camera {}", path.display()))?;
    let model: sextant_core::sim::frame::FrameModel =
        toml::from_str(&text).map_err(toml_error).with_context(|| format!("parsing camera {}", path.display()))?;
    model.validate().with_context(|| format!("camera {}", path.display()))?;
    Ok(model)
}

/// The keys of a camera file that only the renderer reads (`FrameModel`'s beyond the
/// instrument's: exposure, sensor effects, render size, defocus, rolling shutter). The measurement
/// side ([`load_instrument_file`]) accepts and ignores them; `tests::renderer_keys_are_the_frame_models`
/// keeps the list equal to `FrameModel`'s fields.
pub const RENDERER_KEYS: [&str; 5] = ["effects", "exposure_s", "render_half_px", "defocus_radius_px", "row_time_s"];

/// A camera file read by the measurement side (the centroider, the estimator): the instrument it
/// describes (camera, PSF, sampling, sensor) and nothing of the renderer, so measurement code
/// never builds the simulator's `FrameModel`. The renderer's keys ([`RENDERER_KEYS`]) are
/// skipped; any other unknown key is refused, as `load_camera_file` refuses it.
pub fn load_instrument_file(path: &std::path::Path) -> Result<sextant_core::instrument::InstrumentModel> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading camera {}", path.display()))?;
    let mut table: toml::Table =
        toml::from_str(&text).map_err(toml_error).with_context(|| format!("parsing camera {}", path.display()))?;
    for k in RENDERER_KEYS {
        table.remove(k);
    }
    let model: sextant_core::instrument::InstrumentModel = toml::Value::Table(table)
        .try_into()
        .map_err(toml_error)
        .with_context(|| format!("parsing camera {}", path.display()))?;
    model.validate().with_context(|| format!("camera {}", path.display()))?;
    Ok(model)
}

#[cfg(test)]
mod tests {
    use sextant_core::measure::detect::flags;
    use sextant_msgs::sextant::StarObservation;

    /// The measurement side reads the instrument of every camera file the renderer reads, and
    /// the renderer's keys are exactly `FrameModel`'s beyond the instrument's.
    #[test]
    fn renderer_keys_are_the_frame_models_and_the_instrument_is_the_same() {
        use sextant_core::sim::frame::FrameModel;
        let model = FrameModel { exposure_s: 0.2, defocus_radius_px: 0.5, ..FrameModel::default() };
        let text = toml::to_string(&model).unwrap();
        let table: toml::Table = toml::from_str(&text).unwrap();
        let instrument_keys = ["camera", "psf", "sampling", "sensor"];
        let mut renderer: Vec<&str> =
            table.keys().map(String::as_str).filter(|k| !instrument_keys.contains(k)).collect();
        renderer.sort_unstable();
        let mut listed = super::RENDERER_KEYS.to_vec();
        listed.sort_unstable();
        assert_eq!(renderer, listed);
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("camera.toml");
        std::fs::write(&file, &text).unwrap();
        assert_eq!(super::load_instrument_file(&file).unwrap(), model.instrument());
        assert_eq!(super::load_camera_file(&file).unwrap().instrument(), model.instrument());
        // A top-level key of neither side (before the first table header) is refused.
        std::fs::write(&file, format!("sensr = 1\n{text}")).unwrap();
        let e = format!("{:#}", super::load_instrument_file(&file).unwrap_err());
        assert!(e.contains("sensr"), "{e}");
    }

    /// Issue 31's camera files: each one was accepted, or refused with serde's words alone.
    /// Every refusal now names the file, the field, and what would be right.
    #[test]
    fn bad_camera_files_say_what_is_wrong_and_what_would_be_right() {
        let dir = std::env::temp_dir().join(format!("sextant-camera-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cases = [
            ("[sampling]\n", "sampling is an empty table; give sampling = { sub_grid = N }"),
            ("sampling = \"bilinear\"\n", "sampling \"bilinear\": give"),
            ("[psf]\nsigma_px = 0.7\nsigma_y_px = 0.9\n", "unknown field `sigma_y_px`"),
            ("[camera.distortion]\nmodel = \"none\"\nk1 = 0.1\n", "model \"none\" takes no coefficients, but k1 given"),
            ("[camera.distortion]\nmodel = \"brown_conrady\"\nk1 = 0.1\n", "missing k2, k3, p1, p2"),
            ("[camera]\nwidth_px = 100000\nheight_px = 100000\n", "at most 67108864 pixels"),
            ("[camera]\nwidth_px = 4294967295\n", "at most 67108864 pixels"),
            ("[camera]\nfocal_length_mm = 1e9\n", "0.1° to 170° across the width"),
        ];
        for (k, (text, want)) in cases.iter().enumerate() {
            let path = dir.join(format!("camera{k}.toml"));
            std::fs::write(&path, text).unwrap();
            let e = format!("{:#}", super::load_camera_file(&path).unwrap_err());
            assert!(e.contains(&path.display().to_string()) && e.contains(want), "{text}: {e}");
        }
        // The forms that are right still read.
        for text in
            ["sampling = \"exact\"\n", "sampling = { sub_grid = 4 }\n", "[camera.distortion]\nmodel = \"none\"\n"]
        {
            let path = dir.join("good.toml");
            std::fs::write(&path, text).unwrap();
            super::load_camera_file(&path).unwrap_or_else(|e| panic!("{text}: {e:#}"));
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The wire flags of `sextant_msgs/StarObservation` are the detector's, bit for bit: one
    /// table on each side, tied here so neither can drift.
    #[test]
    fn message_flags_are_the_detector_flags() {
        assert_eq!(flags::ALL.len(), StarObservation::FLAGS.len());
        for ((core_name, core_bit), (msg_name, msg_bit)) in flags::ALL.iter().zip(StarObservation::FLAGS) {
            assert_eq!(format!("FLAG_{core_name}"), *msg_name);
            assert_eq!(*core_bit, msg_bit, "{msg_name}");
        }
    }
}
