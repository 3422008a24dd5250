//! Sextant's ROS 2 nodes.
//!
//! Each node is a plain struct here ([`sky_simulator::SkySimulator`], [`centroider::Centroider`],
//! [`estimator::Estimator`], [`evaluator::Evaluator`]) that takes messages and returns messages, so
//! tests drive it without DDS; `src/bin/*.rs` wire it to topics, parameters and the spinner with
//! [`runtime`]. Every node has one typed configuration (`*Config`, TOML, documented field by
//! field), loaded by [`config::load`] from defaults, `--config`, `--params-file` and `-p`.
//! Topic names, QoS and the whole graph: `docs/nodes.md`.

pub mod args;
pub mod centroider;
pub mod config;
pub mod convert;
pub mod estimator;
pub mod evaluator;
pub mod names;
pub mod player;
pub mod qos;
pub mod recorder;
pub mod runtime;
pub mod scenario;
pub mod sky_simulator;
pub mod topics;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use sextant_core::catalog::{synthetic_catalog, Catalog};
use std::path::{Path, PathBuf};

/// Where the star catalog comes from (shared by the simulator and the estimator).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CatalogConfig {
    /// CSV catalog (`data/hipparcos.csv` format). A relative path is looked up in the working
    /// directory, then in the source checkout. `synthetic` selects a made-up sky instead.
    pub path: PathBuf,
    /// Epoch of the catalog positions, Julian years (Hipparcos: 1991.25).
    pub catalog_epoch_jyear: f64,
    /// Observation epoch: proper motion is propagated to it, Julian years.
    pub epoch_jyear: f64,
}

impl Default for CatalogConfig {
    fn default() -> Self {
        CatalogConfig { path: PathBuf::from("data/hipparcos.csv"), catalog_epoch_jyear: 1991.25, epoch_jyear: 2026.0 }
    }
}

fn find_data(path: &Path) -> PathBuf {
    if path.is_relative() && !path.exists() {
        let in_checkout = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path);
        if in_checkout.exists() {
            return in_checkout;
        }
    }
    path.to_path_buf()
}

impl CatalogConfig {
    /// Load the catalog.
    pub fn load(&self) -> Result<Catalog> {
        if self.path.as_os_str() == "synthetic" {
            return Ok(synthetic_catalog(23_268, -1.5, 7.5, 2026)?);
        }
        let path = find_data(&self.path);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading the star catalog {} (catalog.path)", path.display()))?;
        Catalog::parse_csv(&text, self.catalog_epoch_jyear, self.epoch_jyear)
            .with_context(|| format!("parsing the star catalog {}", path.display()))
    }
}
