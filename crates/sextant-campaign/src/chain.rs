//! One run: a frame rendered for an attitude and body rate, then through the nodes' frame chain
//! (`sextant_pipeline::chain`: detected and centroided, identified lost in space and solved) and
//! scored against its truth by the one scorer (`sextant_pipeline::score`).

use anyhow::{bail, Context, Result};
use rand::Rng;
use serde::{Deserialize, Serialize};
use sextant_core::attitude::Attitude;
use sextant_core::catalog::Catalog;
use sextant_core::image::Frame;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::measure::detect::DetectionConfig;
use sextant_core::measure::identify::{Database, IdentifyConfig};
use sextant_core::rng::stream;
use sextant_core::sim::frame::{FixedPattern, FrameModel};
use sextant_core::sim::sky::stars_in_view;
use sextant_msgs::builtin_interfaces::Time;
use sextant_pipeline::chain::{perfect_gyro, Chain as FrameChain};
use sextant_pipeline::estimator::EstimatorConfig;
use sextant_pipeline::score;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

/// Stream keys of a run's draws (its seed is the first key).
const ATTITUDE_KEY: u64 = 0xa771;
const RATE_AXIS_KEY: u64 = 0x7a7e;

/// A run's attitude: `"random"` (uniform over rotations, drawn from the run's seed) or a table
/// `{ ra_deg, dec_deg, roll_deg }` (boresight RA and Dec and roll, degrees: `docs/conventions.md`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum AttitudeSpec {
    /// `"random"`.
    Named(AttitudeName),
    /// A fixed attitude.
    Fixed {
        /// Boresight right ascension, degrees.
        ra_deg: f64,
        /// Boresight declination, degrees.
        dec_deg: f64,
        /// Roll about the boresight, degrees.
        #[serde(default)]
        roll_deg: f64,
    },
}

/// The named attitudes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AttitudeName {
    /// Uniform over rotations.
    Random,
}

/// Read by hand rather than as an untagged enum, so a wrong value is named with what would be
/// right (serde's untagged error says only that no variant matched).
impl<'de> Deserialize<'de> for AttitudeSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Spec;
        impl<'de> serde::de::Visitor<'de> for Spec {
            type Value = AttitudeSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"random\" or a table { ra_deg, dec_deg, roll_deg } (degrees)")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> std::result::Result<AttitudeSpec, E> {
                match s {
                    "random" => Ok(AttitudeSpec::Named(AttitudeName::Random)),
                    other => Err(E::custom(format!(
                        "attitude \"{other}\" is not an attitude: give \"random\" or a table \
                         {{ ra_deg = .., dec_deg = .., roll_deg = .. }} (degrees)"
                    ))),
                }
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> std::result::Result<AttitudeSpec, A::Error> {
                #[derive(Deserialize)]
                #[serde(deny_unknown_fields)]
                struct Fixed {
                    ra_deg: f64,
                    dec_deg: f64,
                    #[serde(default)]
                    roll_deg: f64,
                }
                let f = Fixed::deserialize(serde::de::value::MapAccessDeserializer::new(map))?;
                Ok(AttitudeSpec::Fixed { ra_deg: f.ra_deg, dec_deg: f.dec_deg, roll_deg: f.roll_deg })
            }
        }
        d.deserialize_any(Spec)
    }
}

impl AttitudeSpec {
    /// The attitude, drawing from `rng` when random.
    pub fn attitude(&self, rng: &mut impl Rng) -> Result<Attitude> {
        match *self {
            AttitudeSpec::Named(AttitudeName::Random) => Ok(Attitude::random(rng)),
            AttitudeSpec::Fixed { ra_deg, dec_deg, roll_deg } => {
                Ok(Attitude::from_ra_dec_roll_deg(ra_deg, dec_deg, roll_deg)?)
            }
        }
    }
}

/// About which axis the body turns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RateAxis {
    /// A cross-boresight axis at a random angle (drawn from the run's seed): stars streak.
    CrossBoresight,
    /// The boresight: stars turn about the image centre.
    Boresight,
}

/// One run's configuration: what a campaign's axes vary. Every field has a default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// The camera, optics, sensor and exposure (`sextant render --camera` format).
    pub model: FrameModel,
    /// The centroiding algorithm (`sextant detect --algorithm` names). Overrides
    /// `detection.algorithm`.
    pub algorithm: AlgorithmId,
    /// Detection and centroiding settings (its `algorithm` is the one above: set that one).
    pub detection: DetectionConfig,
    /// The attitude.
    pub attitude: AttitudeSpec,
    /// Body rate during the exposure, deg/s.
    pub rate_deg_s: f64,
    /// Axis of the body rate.
    pub rate_axis: RateAxis,
    /// The detector is told the true rate (a perfect gyro) instead of estimating the smear.
    pub gyro: bool,
    /// Faintest catalog star rendered, V magnitude.
    pub mag_limit: f64,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            model: FrameModel::default(),
            algorithm: AlgorithmId::GaussFit,
            detection: DetectionConfig::default(),
            attitude: AttitudeSpec::Named(AttitudeName::Random),
            rate_deg_s: 0.0,
            rate_axis: RateAxis::CrossBoresight,
            gyro: false,
            mag_limit: 7.5,
        }
    }
}

impl RunConfig {
    /// Read and check a run configuration from its TOML tree.
    pub fn from_value(v: toml::Value) -> Result<RunConfig> {
        if v.get("detection").and_then(|d| d.get("algorithm")).is_some() {
            bail!("set the algorithm as `algorithm`, not `detection.algorithm`");
        }
        let mut cfg: RunConfig = v.try_into().map_err(sextant_pipeline::toml_error).context("run configuration")?;
        // One algorithm, and the table's `detection.algorithm` column says the same.
        cfg.detection.algorithm = cfg.algorithm;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Check every part.
    pub fn validate(&self) -> Result<()> {
        self.model.validate().context("model")?;
        DetectionConfig { algorithm: self.algorithm, ..self.detection }.validate().context("detection")?;
        if !(self.rate_deg_s.is_finite() && self.rate_deg_s >= 0.0) {
            bail!("rate_deg_s = {}: need finite, >= 0", self.rate_deg_s);
        }
        if !self.mag_limit.is_finite() {
            bail!("mag_limit = {}: need finite", self.mag_limit);
        }
        if let AttitudeSpec::Fixed { ra_deg, dec_deg, roll_deg } = self.attitude {
            Attitude::from_ra_dec_roll_deg(ra_deg, dec_deg, roll_deg).context("attitude")?;
        }
        Ok(())
    }
}

/// How a run ended: the one scorer's outcome ([`sextant_pipeline::score`]).
pub use sextant_pipeline::score::Outcome;

/// What one run measured.
#[derive(Clone, Debug, PartialEq)]
pub struct RunScores {
    /// The true attitude: boresight RA, Dec and roll, degrees.
    pub true_ra_dec_roll_deg: [f64; 3],
    /// The body rate, sensor frame, rad/s.
    pub rate_sensor_rad_s: [f64; 3],
    /// Catalog stars whose centre falls on the image.
    pub stars_on_image: u32,
    /// Detections (any flags).
    pub detections: u32,
    /// Clean detections: those identification uses.
    pub clean_stars: u32,
    /// How it ended.
    pub outcome: Outcome,
    /// Stars in the solution (0 unless identified).
    pub matches: u32,
    /// Attitude error about the cross-boresight axes, arcseconds (solved runs).
    pub cross_boresight_err_arcsec: Option<f64>,
    /// Attitude error about the boresight (signed), arcseconds (solved runs).
    pub roll_err_arcsec: Option<f64>,
    /// Normalised squared attitude error against the solution's covariance (3 on average for an
    /// honest covariance; solved runs).
    pub nees: Option<f64>,
    /// The identification's chance probability (identified runs).
    pub false_probability: Option<f64>,
    /// Clean detections within `sextant_pipeline::score::CENTROID_MATCH_RADIUS_PX` (1.5 px) of a
    /// true star on the image.
    pub centroids_matched: u32,
    /// RMS distance of those to their true star, px.
    pub centroid_err_rms_px: Option<f64>,
}

/// Built things runs share, by a key of what they depend on, built on first use. At most
/// [`SHARED_MAX`] are kept (all dropped when one more is needed): a random sample over a camera
/// or sensor field has a new key every run, and must not keep one of each.
struct Shared<T> {
    map: Mutex<BTreeMap<String, Arc<T>>>,
}

/// Entries a [`Shared`] keeps.
const SHARED_MAX: usize = 8;

impl<T> Shared<T> {
    fn new() -> Self {
        Shared { map: Mutex::new(BTreeMap::new()) }
    }

    fn get(&self, key: String, build: impl FnOnce() -> T) -> Result<Arc<T>> {
        let mut map = self.map.lock().map_err(|_| anyhow::anyhow!("a run thread panicked"))?;
        if let Some(v) = map.get(&key) {
            return Ok(v.clone());
        }
        if map.len() >= SHARED_MAX {
            map.clear();
        }
        let v = Arc::new(build());
        map.insert(key, v.clone());
        Ok(v)
    }
}

/// What runs share: the catalog, an identification database per camera (~0.1 s to build for
/// the default camera) and a fixed pattern per camera and sensor effects (a full-frame draw when
/// PRNU, DSNU or hot pixels are on).
pub struct Chain {
    catalog: Arc<Catalog>,
    databases: Shared<Database>,
    patterns: Shared<FixedPattern>,
}

impl Chain {
    /// A chain over `catalog`.
    pub fn new(catalog: Catalog) -> Chain {
        Chain { catalog: Arc::new(catalog), databases: Shared::new(), patterns: Shared::new() }
    }

    fn database(&self, model: &FrameModel) -> Result<Arc<Database>> {
        let key = toml::to_string(&model.camera).context("camera key")?;
        let cam = &model.camera;
        self.databases.get(key, || {
            Database::build(
                &self.catalog,
                IdentifyConfig::for_camera(cam.half_diagonal_fov_rad(), cam.focal_length_px()),
            )
        })
    }

    fn pattern(&self, model: &FrameModel) -> Result<Arc<FixedPattern>> {
        let key = toml::to_string(&model.camera).context("pattern key")?
            + &toml::to_string(&model.effects).context("pattern key")?;
        self.patterns.get(key, || FixedPattern::new(model))
    }

    /// Run one configuration with `seed`: the same inputs give the same scores on any thread.
    /// The frame goes through the nodes' chain ([`sextant_pipeline::chain`]): the centroider's
    /// detection (told the true rate by a perfect gyro with `gyro`) and the estimator's lost in
    /// space, scored by [`sextant_pipeline::score::score_solution`].
    pub fn run(&self, cfg: &RunConfig, seed: u64) -> Result<RunScores> {
        let model = &cfg.model;
        let truth = cfg.attitude.attitude(&mut stream(seed, &[ATTITUDE_KEY]))?;
        let r = cfg.rate_deg_s.to_radians();
        let rate = match cfg.rate_axis {
            RateAxis::Boresight => [0.0, 0.0, r],
            RateAxis::CrossBoresight => {
                let phi = stream(seed, &[RATE_AXIS_KEY]).random::<f64>() * std::f64::consts::TAU;
                [r * phi.cos(), r * phi.sin(), 0.0]
            }
        };
        let stars = stars_in_view(&self.catalog, model, &truth, rate, cfg.mag_limit, 6.0)?;
        let pixel_stars: Vec<_> = stars.iter().map(|t| t.pixel_star()).collect();
        let frame: Frame = model.render(&pixel_stars, &*self.pattern(model)?, seed, 0)?;
        let (w, h) = (f64::from(model.camera.width_px), f64::from(model.camera.height_px));
        let on_image: Vec<_> =
            stars.iter().filter(|t| t.x_px >= -0.5 && t.y_px >= -0.5 && t.x_px < w - 0.5 && t.y_px < h - 0.5).collect();
        let dcfg = DetectionConfig { algorithm: cfg.algorithm, ..cfg.detection };
        // One frame, lost in space: no tracking gap.
        let lost_in_space = EstimatorConfig { max_track_gap_s: 0.0, ..Default::default() };
        let mut chain = FrameChain::for_instrument(
            &model.instrument(),
            &dcfg,
            lost_in_space,
            self.catalog.clone(),
            Some(self.database(model)?),
        )?;
        let stamp = Time::default();
        if cfg.gyro {
            chain.set_gyro(&perfect_gyro(stamp, rate))?;
        }
        let out = chain.process(&frame, stamp)?;
        let clean: Vec<_> = out.stars.stars.iter().filter(|s| s.flags == 0 && s.flux_dn.is_finite()).collect();
        // Centroids against the nearest true star.
        let mut sq = Vec::new();
        for m in &clean {
            let nearest =
                on_image.iter().map(|t| (t.x_px - m.u_px).hypot(t.y_px - m.v_px)).fold(f64::INFINITY, f64::min);
            if nearest <= score::CENTROID_MATCH_RADIUS_PX {
                sq.push(nearest * nearest);
            }
        }
        let centroid_err_rms_px = (!sq.is_empty()).then(|| (sq.iter().sum::<f64>() / sq.len() as f64).sqrt());
        let judged = score::score_solution(&out.solution, &out.stars, &truth, &stars, model.camera.focal_length_px());
        Ok(RunScores {
            true_ra_dec_roll_deg: truth.to_ra_dec_roll_deg(),
            rate_sensor_rad_s: rate,
            stars_on_image: on_image.len() as u32,
            detections: out.stars.stars.len() as u32,
            clean_stars: out.solution.stars_observed,
            outcome: judged.outcome,
            matches: judged.matches,
            cross_boresight_err_arcsec: judged.cross_boresight_arcsec,
            roll_err_arcsec: judged.roll_arcsec,
            nees: judged.nees,
            false_probability: judged.false_probability,
            centroids_matched: sq.len() as u32,
            centroid_err_rms_px,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain() -> Chain {
        Chain::new(sextant_pipeline::CatalogConfig::default().load().unwrap())
    }

    #[test]
    fn a_default_run_solves_and_is_reproducible() {
        let c = chain();
        let cfg = RunConfig {
            attitude: AttitudeSpec::Fixed { ra_deg: 83.8, dec_deg: -5.4, roll_deg: 0.0 },
            ..Default::default()
        };
        let a = c.run(&cfg, 42).unwrap();
        assert_eq!(a.outcome, Outcome::Solved, "{a:?}");
        assert!(a.cross_boresight_err_arcsec.unwrap() < 5.0, "{a:?}");
        assert!(a.centroid_err_rms_px.unwrap() < 0.3, "{a:?}");
        assert_eq!(a, c.run(&cfg, 42).unwrap());
        assert_ne!(a, c.run(&cfg, 43).unwrap(), "the seed changes the noise");
    }

    #[test]
    fn a_black_frame_has_too_few_stars() {
        let c = chain();
        let cfg = RunConfig { mag_limit: -5.0, ..Default::default() };
        let a = c.run(&cfg, 1).unwrap();
        assert_eq!(a.outcome, Outcome::TooFewStars);
        assert_eq!((a.stars_on_image, a.clean_stars, a.matches), (0, 0, 0));
        assert_eq!(a.centroid_err_rms_px, None);
    }

    #[test]
    fn shared_builds_once_per_key_and_keeps_a_bounded_number() {
        let shared: Shared<u32> = Shared::new();
        let builds = std::cell::Cell::new(0);
        let get = |k: &str| {
            *shared
                .get(k.to_string(), || {
                    builds.set(builds.get() + 1);
                    builds.get()
                })
                .unwrap()
        };
        assert_eq!((get("a"), get("a")), (1, 1));
        for k in 0..SHARED_MAX {
            get(&format!("k{k}"));
        }
        assert!(shared.map.lock().unwrap().len() <= SHARED_MAX);
        assert_eq!(get("a"), SHARED_MAX as u32 + 2, "dropped at the overflow, built again");
    }
}
