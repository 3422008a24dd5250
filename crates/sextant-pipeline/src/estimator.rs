//! The attitude estimator: identifies the clean stars of a star list (tracking from the previous
//! solution when there is one, lost in space otherwise) and solves the attitude.

use crate::convert::{camera_from_info, msg_from_attitude};
use crate::environment::{Environment, EnvironmentConfig};
use crate::gyro::{Gyro, GyroConfig};
use crate::CatalogConfig;
use anyhow::{ensure, Context, Result};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use sextant_core::attitude::Attitude;
use sextant_core::camera::Camera;
use sextant_core::catalog::Catalog;
use sextant_core::measure::identify::{
    correct_aberration, identify, nearest_within, track, Database, IdentifyConfig, Mode, Observed,
    LOST_IN_SPACE_MIN_STARS,
};
use sextant_core::measure::tracker::Tracker;
use sextant_core::world::planets::Planet;
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::sensor_msgs::{CameraInfo, Imu};
use sextant_msgs::sextant::{AttitudeSolution, StarObservations};
use sextant_msgs::std_msgs::Header;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// Configuration of the `attitude_estimator` node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// The star catalog (the same as the simulator's, or ids will not agree).
    pub catalog: CatalogConfig,
    /// The camera the identification database is built for; replaced by `camera_info` when that
    /// arrives and differs (the database is rebuilt, ~0.05 s).
    pub camera: Camera,
    /// A camera file (`sextant render`'s or `sextant calibrate`'s `camera.toml`) whose camera
    /// replaces `camera`. Empty (default): `camera` as given.
    pub camera_file: Option<PathBuf>,
    /// Follow `star_tracker/camera_info` (default true).
    pub use_camera_info: bool,
    /// Load the identification database from this file (`sextant solve --database` writes one)
    /// instead of building it. Empty: build.
    pub database: Option<PathBuf>,
    /// Track from the previous solution when it is at most this old (frame stamps), s. 0 turns
    /// tracking off (every frame lost in space).
    pub max_track_gap_s: f64,
    /// `frame_id` of the published attitude. Default `icrf`.
    pub frame_id: String,
    /// Added in quadrature to every centroid's standard deviation, px: the errors a centroid
    /// covariance cannot know about (smear under rate, PSF mismatch). Default 0 (docs/nodes.md
    /// has what it buys and costs).
    pub centroid_floor_px: f64,
    /// TF output (`/tf`, `/tf_static`) and the body frame the sensor is mounted in.
    pub tf: crate::tf::TfConfig,
    /// A gyro's rate on `imu`: with a sample near a frame's stamp, tracking propagates the
    /// previous solution by it instead of by the rate of the last two solutions.
    pub gyro: GyroConfig,
    /// The spacecraft's orbit and epoch (the simulator's `[environment]` table): with
    /// `enabled` and `aberration`, every solution is corrected for stellar aberration by the
    /// orbit's velocity plus the Earth's, and says so (`aberration_correction`); with `enabled`,
    /// a boresight inside an exclusion cone gives `valid = false` with the reason.
    pub environment: EnvironmentConfig,
    /// The camera's rolling-shutter row time, s (the simulator's `model.row_time_s`): with a
    /// rate (the gyro's at the stamp, else the last two solutions'), every star's direction is
    /// brought to the frame's stamp before identification
    /// (`sextant_core::measure::rolling_shutter`). Default 0: a global shutter, no correction.
    pub row_time_s: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            catalog: CatalogConfig::default(),
            camera: Camera::default(),
            camera_file: None,
            use_camera_info: true,
            database: None,
            max_track_gap_s: 1.0,
            frame_id: "icrf".into(),
            centroid_floor_px: 0.0,
            tf: crate::tf::TfConfig::default(),
            gyro: GyroConfig::default(),
            environment: EnvironmentConfig::default(),
            row_time_s: 0.0,
        }
    }
}

impl Estimator {
    /// The configuration in use (after the camera file).
    pub fn config(&self) -> &EstimatorConfig {
        &self.cfg
    }
}

/// The estimator.
pub struct Estimator {
    cfg: EstimatorConfig,
    catalog: Arc<Catalog>,
    camera: Camera,
    db: Arc<Database>,
    /// The last solution and the rate of the last two.
    tracker: Tracker,
    gyro: Gyro,
    /// Frames whose tracking prior was propagated by the gyro.
    gyro_propagations: u64,
    /// The orbit the aberration correction takes its velocity from, and the exclusion cones.
    environment: Option<Environment>,
    /// The median background of the last solved frame, DN: what a glared frame is compared with.
    solved_background_dn: Option<f64>,
}

/// A detection within this many pixels of a planet's apparent place (by the tracking prior or
/// the solution) is that planet, with a JPL ephemeris; at least [`PLANET_MIN_RADIUS_ARCSEC`].
pub const PLANET_RADIUS_PX: f64 = 3.0;

/// The least radius a planet's detection is looked for in, arcseconds: the attitude an
/// identification first solves is on catalog places (up to 26″ of aberration off).
pub const PLANET_MIN_RADIUS_ARCSEC: f64 = 60.0;

/// The radius with the analytic ephemeris, degrees: Standish's mean orbits put the planets
/// within ~0.2° of DE421 seen from the Earth (`tests/integration/solar_system.rs`).
pub const PLANET_RADIUS_ANALYTIC_DEG: f64 = 0.25;

/// A refused frame's reason names a cone by the last attitude propagated at most this long, s.
pub const CONE_HINT_MAX_AGE_S: f64 = 120.0;

/// A frame's median background this far (or 5 noise sigmas, if more) above the last solved
/// frame's is called stray light in a refusal's reason, DN.
pub const STRAY_LIGHT_MIN_DN: f64 = 20.0;

fn database_for(camera: &Camera, catalog: &Catalog) -> Database {
    Database::build(catalog, IdentifyConfig::for_camera(camera.half_diagonal_fov_rad(), camera.focal_length_px()))
}

impl Estimator {
    /// An estimator over `catalog`.
    pub fn new(cfg: EstimatorConfig, catalog: Catalog) -> Result<Estimator> {
        Estimator::sharing(cfg, Arc::new(catalog), None)
    }

    /// An estimator over a catalog (and, when given, the database built for `cfg.camera` from
    /// it) shared with others: what [`crate::chain`]'s doors build per run or per thread.
    /// Without `db`, the database is `cfg.database`'s file, else built.
    pub fn sharing(mut cfg: EstimatorConfig, catalog: Arc<Catalog>, db: Option<Arc<Database>>) -> Result<Estimator> {
        if let Some(path) = cfg.camera_file.as_ref().filter(|p| !p.as_os_str().is_empty()) {
            cfg.camera = crate::load_instrument_file(path)?.camera;
        }
        cfg.camera.validate()?;
        ensure!(
            cfg.centroid_floor_px.is_finite() && cfg.centroid_floor_px >= 0.0,
            "centroid_floor_px must be finite and >= 0"
        );
        ensure!(
            cfg.max_track_gap_s.is_finite() && cfg.max_track_gap_s >= 0.0,
            "max_track_gap_s must be finite and >= 0"
        );
        let mount = cfg.tf.base_from_sensor()?;
        if cfg.tf.has_mount() && cfg.tf.base_frame_id == cfg.gyro.body_frame_id {
            let gyro_mount = cfg.gyro.base_from_sensor()?;
            ensure!(
                mount.angle_to(&gyro_mount) < 1e-9,
                "gyro.base_from_sensor_xyzw {:?} differs from tf.base_from_sensor_xyzw {:?}, both for '{}'",
                cfg.gyro.base_from_sensor_xyzw,
                cfg.tf.base_from_sensor_xyzw,
                cfg.tf.base_frame_id
            );
        }
        let gyro = Gyro::new(&cfg.gyro)?;
        let db = match (db, &cfg.database) {
            (Some(db), _) => db,
            (None, Some(path)) if !path.as_os_str().is_empty() => {
                let bytes = std::fs::read(path).with_context(|| format!("reading the database {}", path.display()))?;
                Arc::new(
                    Database::from_bytes(&bytes).with_context(|| format!("loading the database {}", path.display()))?,
                )
            }
            _ => Arc::new(database_for(&cfg.camera, &catalog)),
        };
        let environment = cfg.environment.build()?;
        Ok(Estimator {
            camera: cfg.camera,
            tracker: Tracker::new(cfg.max_track_gap_s),
            cfg,
            catalog,
            db,
            gyro,
            gyro_propagations: 0,
            environment,
            solved_background_dn: None,
        })
    }

    /// The database the estimator identifies with (built for [`Self::camera`]).
    pub fn database(&self) -> &Arc<Database> {
        &self.db
    }

    /// The camera the estimator assumes.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The tracking state: the last solution and the rate of the last two.
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// Take the spacecraft's orbit state (`orbit/odometry`, with `environment.orbit.kind =
    /// "external"`: [`crate::odometry`]); errors say why it was refused.
    pub fn set_odometry(&mut self, odometry: &sextant_msgs::nav_msgs::Odometry) -> Result<()> {
        crate::environment::set_odometry(&mut self.environment, odometry)
    }

    /// Take a gyro sample (`imu`); errors say why it was refused (docs: [`crate::gyro`]).
    pub fn set_gyro(&mut self, imu: &Imu) -> Result<bool> {
        self.gyro.accept(imu)
    }

    /// Frames whose tracking prior came from the gyro's rate.
    pub fn gyro_propagations(&self) -> u64 {
        self.gyro_propagations
    }

    /// Adopt the camera of `info`; rebuilds the database when it changed. Returns whether it did.
    pub fn set_camera_info(&mut self, info: &CameraInfo) -> Result<bool> {
        if !self.cfg.use_camera_info {
            return Ok(false);
        }
        let cam = camera_from_info(info, &self.camera)?;
        let differs = (cam.focal_length_px() - self.camera.focal_length_px()).abs() > 1e-6 * cam.focal_length_px()
            || cam.width_px != self.camera.width_px
            || cam.height_px != self.camera.height_px;
        self.camera = cam;
        if differs {
            self.db = Arc::new(database_for(&self.camera, &self.catalog));
        }
        Ok(differs)
    }

    /// Forget the previous solution (next frame is lost in space).
    pub fn reset(&mut self) {
        self.tracker.reset();
    }

    /// The planets' apparent places at `stamp` (aberrated when the environment's aberration is
    /// on), ICRF; none without an environment, with `planets` off, or when the environment
    /// cannot be evaluated (the frame then fails in [`Self::environment_check`] with the reason).
    fn planets_at(&self, stamp: Time) -> Vec<(Planet, Vector3<f64>)> {
        let Some(env) = &self.environment else { return Vec::new() };
        let Ok(moment) = env.at(stamp) else { return Vec::new() };
        let velocity = env.aberration().then_some(moment.bodies.observer_velocity_m_s);
        env.planets(&moment)
            .iter()
            .filter_map(|p| {
                let d = match velocity {
                    Some(v) => sextant_core::world::aberration::apparent_from_catalog(p.direction_icrf, v).ok()?,
                    None => p.direction_icrf,
                };
                Some((p.planet, d))
            })
            .collect()
    }

    /// How far from a planet's place its detection is looked for, rad ([`PLANET_RADIUS_PX`],
    /// [`PLANET_MIN_RADIUS_ARCSEC`], [`PLANET_RADIUS_ANALYTIC_DEG`]).
    fn planet_radius_rad(&self) -> f64 {
        let analytic = self.environment.as_ref().is_some_and(|e| e.ephemeris().name() == "analytic");
        if analytic {
            PLANET_RADIUS_ANALYTIC_DEG.to_radians()
        } else {
            (PLANET_RADIUS_PX / self.camera.focal_length_px())
                .max(PLANET_MIN_RADIUS_ARCSEC / sextant_core::units::ARCSEC_PER_RAD)
        }
    }

    /// The environment's part of a frame: the aberration correction of `found` (when on) with
    /// the velocity used, and the exclusion cone the boresight is in (the solved one, else the
    /// tracking prior's), if any.
    #[allow(clippy::type_complexity)]
    fn environment_check(
        &self,
        env: &Environment,
        stamp: Time,
        obs: &[Observed],
        found: Option<&sextant_core::measure::identify::Identification>,
        prior: Option<&Attitude>,
    ) -> Result<(
        Option<sextant_core::measure::identify::Identification>,
        Option<Vector3<f64>>,
        Option<sextant_core::world::solar_system::Exclusion>,
    )> {
        let moment = env.at(stamp)?;
        let (corrected, velocity) = match found {
            Some(id) if env.aberration() => {
                // Identified on catalog places; the attitude re-solved on apparent ones.
                let v = moment.bodies.observer_velocity_m_s;
                (Some(correct_aberration(id, obs, v)?), Some(v))
            }
            _ => (None, None),
        };
        let pointing = corrected.as_ref().or(found).map(|id| id.solution.attitude).or(prior.copied());
        let exclusion = pointing.and_then(|a| env.excluded_by(&moment, &a.boresight_icrf().into_inner()));
        Ok((corrected, velocity, exclusion))
    }

    /// The reason of a frame that found no attitude, with what kept its stars away when the
    /// estimator can tell: a body inside its exclusion cone by the last attitude propagated to
    /// this stamp (by the gyro's rate, else the last solutions'; at most [`CONE_HINT_MAX_AGE_S`]
    /// old; a tracking prior is checked before this), and stray light when the frame's median
    /// background is more than [`STRAY_LIGHT_MIN_DN`] (or 5 noise sigmas) above the last solved
    /// frame's.
    fn glare_reason(
        &self,
        stars: &StarObservations,
        stamp: Time,
        gyro_rate: Option<[f64; 3]>,
        reason: String,
    ) -> String {
        let mut reason = reason;
        if let Some(nominal) = self.solved_background_dn {
            let raised = stars.background_dn - nominal;
            if raised > STRAY_LIGHT_MIN_DN.max(5.0 * stars.noise_dn) {
                reason = format!(
                    "stray light: background {:.0} DN, {raised:.0} above the last solved frame's {nominal:.0}; {reason}",
                    stars.background_dn
                );
            }
        }
        let last = self.tracker.propagated(stamp.as_nanos(), gyro_rate, CONE_HINT_MAX_AGE_S);
        if let (Some(env), Some((dt, pointing))) = (&self.environment, last.filter(|(dt, _)| *dt >= 0.0)) {
            if let Some(e) =
                env.at(stamp).ok().and_then(|m| env.excluded_by(&m, &pointing.boresight_icrf().into_inner()))
            {
                reason = format!("{e} (by the last attitude, {dt:.1} s before, propagated); {reason}");
            }
        }
        reason
    }

    /// Identify and solve one star list. Always answers: `valid = false` when no attitude was
    /// found (too few stars, no match, a frame with no stars).
    pub fn process(&mut self, stars: &StarObservations) -> AttitudeSolution {
        let t0 = Instant::now();
        let f = self.camera.focal_length_px();
        let mut index = Vec::new();
        let mut obs = Vec::new();
        for (i, s) in stars.stars.iter().enumerate() {
            let d = Vector3::new(s.direction_sensor.x, s.direction_sensor.y, s.direction_sensor.z);
            let var = 0.5 * (s.covariance_px2[0] + s.covariance_px2[3]) + self.cfg.centroid_floor_px.powi(2);
            if s.flags != 0 || !(d.norm() > 0.5) || !d.iter().all(|c| c.is_finite()) || !(var > 0.0) || !var.is_finite()
            {
                continue;
            }
            index.push(i as u32);
            obs.push(Observed { direction_sensor: d.normalize(), sigma_rad: var.sqrt() / f, flux: s.flux_dn });
        }
        let stamp = stars.header.stamp;
        // The rate to propagate by: the gyro's at this stamp, else the last two solutions'.
        let gyro_rate = self.gyro.rate_sensor_rad_s(stamp);
        if self.cfg.row_time_s > 0.0 {
            if let Some(rate) = gyro_rate.or(self.tracker.rate()) {
                sextant_core::measure::rolling_shutter::deskew(&mut obs, &self.camera, self.cfg.row_time_s, rate);
            }
        }
        let prior = self.tracker.prior(stamp.as_nanos(), gyro_rate);
        self.gyro_propagations += u64::from(prior.is_some() && gyro_rate.is_some());
        // The planets at this stamp: their detections are set aside, by the tracking prior
        // before identification and by the solution after it (and re-tracked without them).
        let planets = self.planets_at(stamp);
        let radius = self.planet_radius_rad();
        let set_aside = |attitude: &Attitude, obs: &[Observed]| -> Vec<usize> {
            let dirs: Vec<_> = obs.iter().map(|o| o.direction_sensor).collect();
            let places: Vec<_> = planets.iter().map(|(_, d)| *d).collect();
            nearest_within(&dirs, attitude, &places, radius).into_iter().map(|(i, _)| i).collect()
        };
        if let Some(p) = prior.as_ref().filter(|_| !planets.is_empty()) {
            let aside = set_aside(p, &obs);
            drop_observations(&mut obs, &mut index, &aside);
        }
        let mut found = identify(&self.db, &self.catalog, &obs, prior.as_ref());
        if let Some(id) = found.as_ref().filter(|_| !planets.is_empty()) {
            let aside = set_aside(&id.solution.attitude, &obs);
            if id.matches.iter().any(|(i, _)| aside.contains(i)) {
                // A planet was taken for a catalog star: again without it, from that attitude.
                let (attitude, mode, false_probability) = (id.solution.attitude, id.mode, id.false_probability);
                drop_observations(&mut obs, &mut index, &aside);
                found = track(&self.db, &self.catalog, &obs, &attitude).map(|mut again| {
                    again.mode = mode;
                    again.false_probability = false_probability;
                    again
                });
            }
        }
        let mut invalid_reason = match &found {
            Some(_) => String::new(),
            None if obs.len() < LOST_IN_SPACE_MIN_STARS => {
                format!("{} clean stars: too few to identify ({LOST_IN_SPACE_MIN_STARS} needed)", obs.len())
            }
            None => format!("no identification among {} clean stars", obs.len()),
        };
        let mut aberration_velocity = None;
        let mut excluded = false;
        if let Some(env) = &self.environment {
            match self.environment_check(env, stamp, &obs, found.as_ref(), prior.as_ref()) {
                Ok((corrected, v, exclusion)) => {
                    if let Some(c) = corrected {
                        found = Some(c);
                    }
                    aberration_velocity = v;
                    if let Some(e) = exclusion {
                        // Never an attitude from a glared frame, however well it seemed to solve.
                        found = None;
                        invalid_reason = e.to_string();
                        excluded = true;
                    }
                }
                Err(e) => {
                    found = None;
                    invalid_reason = format!("environment at {:.3} s: {e:#}", stamp.as_secs_f64());
                    log::warn!("{invalid_reason}");
                    excluded = true;
                }
            }
        }
        if found.is_none() && !excluded {
            invalid_reason = self.glare_reason(stars, stamp, gyro_rate, invalid_reason);
        }
        let mut out = AttitudeSolution {
            header: Header { stamp, frame_id: self.cfg.frame_id.clone() },
            algorithm: stars.algorithm.clone(),
            stars_observed: obs.len() as u32,
            ..Default::default()
        };
        // Every detection (clean or flagged: a bright planet saturates) at a planet's place, by
        // the attitude solved, else the prior.
        if let Some(attitude) = found.as_ref().map(|id| id.solution.attitude).or(prior).filter(|_| !planets.is_empty())
        {
            let dirs: Vec<_> =
                stars
                    .stars
                    .iter()
                    .map(|s| Vector3::new(s.direction_sensor.x, s.direction_sensor.y, s.direction_sensor.z))
                    .map(|d| {
                        if d.iter().all(|c| c.is_finite()) && d.norm() > 0.5 {
                            d.normalize()
                        } else {
                            Vector3::zeros()
                        }
                    })
                    .collect();
            let places: Vec<_> = planets.iter().map(|(_, d)| *d).collect();
            for (i, k) in nearest_within(&dirs, &attitude, &places, radius) {
                out.planet_observation_index.push(i as u32);
                out.planet_names.push(planets[k].0.name().into());
            }
        }
        match found {
            Some(id) => {
                let att = id.solution.attitude;
                self.tracker.accept(stamp.as_nanos(), att);
                if stars.background_dn.is_finite() {
                    self.solved_background_dn = Some(stars.background_dn);
                }
                // A posteriori variance factor: when the residuals reject the centroid
                // covariances (smear under rate, unresolved doubles), scale by what they show.
                let c = id.solution.covariance_rad2 * id.solution.variance_factor();
                out.valid = true;
                out.mode = match id.mode {
                    Mode::LostInSpace => AttitudeSolution::MODE_LOST_IN_SPACE,
                    Mode::Tracking => AttitudeSolution::MODE_TRACKING,
                };
                out.inertial_from_sensor = msg_from_attitude(&att);
                out.covariance_rad2 =
                    [c[(0, 0)], c[(0, 1)], c[(0, 2)], c[(1, 0)], c[(1, 1)], c[(1, 2)], c[(2, 0)], c[(2, 1)], c[(2, 2)]];
                out.matched_observation_index = id.matches.iter().map(|(i, _)| index[*i]).collect();
                out.matched_catalog_id = id.matches.iter().map(|(_, c)| *c).collect();
                out.residuals_arcsec = id.residuals_arcsec.clone();
                out.false_probability = id.false_probability;
                if let Some(v) = aberration_velocity {
                    out.aberration_correction = AttitudeSolution::ABERRATION_ORBIT;
                    out.aberration_velocity_icrf_m_s = <[f64; 3]>::from(v).into();
                }
            }
            None => {
                out.mode = AttitudeSolution::MODE_NONE;
                out.covariance_rad2 = [f64::NAN; 9];
                out.inertial_from_sensor = Default::default();
                out.invalid_reason = invalid_reason;
            }
        }
        out.solve_time_ms = t0.elapsed().as_secs_f64() * 1e3;
        out
    }
}

/// Remove the observations at `aside` (indices into `obs`) from `obs` and its `index`.
fn drop_observations(obs: &mut Vec<Observed>, index: &mut Vec<u32>, aside: &[usize]) {
    if aside.is_empty() {
        return;
    }
    let mut k = 0;
    obs.retain(|_| {
        k += 1;
        !aside.contains(&(k - 1))
    });
    let mut k = 0;
    index.retain(|_| {
        k += 1;
        !aside.contains(&(k - 1))
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::centroider::{Centroider, CentroiderConfig};
    use crate::convert::attitude_from_msg;
    use crate::scenario::{Scenario, Trajectory};
    use crate::sky_simulator::{SkySimulator, SkySimulatorConfig};
    use sextant_core::catalog::default_synthetic_catalog;
    use sextant_core::measure::wahba::attitude_error_arcsec;

    #[test]
    fn solves_lost_in_space_then_tracks_a_slew() {
        let cat = default_synthetic_catalog().unwrap();
        let mut sim = SkySimulator::new(SkySimulatorConfig::default(), cat.clone()).unwrap();
        let cen = Centroider::new(&CentroiderConfig::default()).unwrap();
        let mut est = Estimator::new(EstimatorConfig::default(), cat).unwrap();
        let tr = Trajectory::new(&Scenario::default()).unwrap();
        let mut modes = Vec::new();
        for k in 0..4 {
            let t = k as f64 * 0.1;
            let (att, rate) = tr.at(t);
            let f = sim.render(Time::from_secs_f64(t).unwrap(), &att, rate).unwrap();
            let sol = est.process(&cen.process(&f.image).unwrap());
            assert!(sol.valid, "frame {k}");
            let (xb, roll) = attitude_error_arcsec(&attitude_from_msg(&sol.inertial_from_sensor).unwrap(), &att);
            assert!(xb < 5.0 && roll.abs() < 30.0, "frame {k}: {xb}\" {roll}\"");
            assert_eq!(sol.matched_catalog_id.len(), sol.matched_observation_index.len());
            modes.push(sol.mode);
        }
        assert_eq!(modes[0], AttitudeSolution::MODE_LOST_IN_SPACE);
        assert!(modes[1..].iter().all(|&m| m == AttitudeSolution::MODE_TRACKING), "{modes:?}");
        // An empty star list is an answer, not a failure.
        let none = est.process(&StarObservations::default());
        assert!(!none.valid && none.mode == AttitudeSolution::MODE_NONE);
    }

    /// A 3°/s cross-boresight slew (15 px of smear per 0.1 s frame) with a gyro on `imu`: the
    /// centroider predicts the streaks from its rate, the estimator tracks by it.
    #[test]
    fn a_gyro_drives_streak_detection_and_tracking() {
        use nalgebra::UnitQuaternion;
        use sextant_msgs::geometry_msgs::Vector3 as V3;
        let cat = default_synthetic_catalog().unwrap();
        let mut sim = SkySimulator::new(SkySimulatorConfig::default(), cat.clone()).unwrap();
        let mut cen = Centroider::new(&CentroiderConfig::default()).unwrap();
        let mut est = Estimator::new(EstimatorConfig::default(), cat).unwrap();
        let start = Attitude::from_ra_dec_roll_deg(40.0, 20.0, 0.0).unwrap();
        let w = Vector3::new(0.0, 3f64.to_radians(), 0.0);
        for k in 0..5 {
            let t = 1.0 + k as f64 * 0.1;
            let stamp = Time::from_secs_f64(t).unwrap();
            let att = Attitude::from_unit_quaternion(
                start.inertial_from_sensor() * UnitQuaternion::from_scaled_axis(w * (t - 1.0)),
            );
            let imu = Imu {
                header: Header { stamp, frame_id: "star_tracker".into() },
                angular_velocity: V3 { x: w.x, y: w.y, z: w.z },
                ..Default::default()
            };
            assert!(cen.set_gyro(&imu).unwrap() && est.set_gyro(&imu).unwrap());
            assert_eq!(cen.motion_at(stamp).map(|m| m.1), Some(crate::centroider::RateSource::Gyro));
            let f = sim.render(stamp, &att, w.into()).unwrap();
            let sol = est.process(&cen.process(&f.image).unwrap());
            assert!(sol.valid, "frame {k}");
            let (xb, _) = attitude_error_arcsec(&attitude_from_msg(&sol.inertial_from_sensor).unwrap(), &att);
            assert!(xb < 15.0, "frame {k}: {xb}\"");
        }
        assert_eq!(est.gyro_propagations(), 4, "every frame after the first tracked by the gyro");
        // Long after the last sample the gyro no longer speaks.
        assert!(cen.motion_at(Time::from_secs_f64(5.0).unwrap()).is_none());
    }

    /// A rolling shutter (30 µs per row) at 2°/s about the sensor's y axis: uncorrected, the shear
    /// turns the solutions by ~1.5 mrad of roll; with `row_time_s` and the gyro's rate they are
    /// as good as a global shutter's.
    #[test]
    fn a_rolling_shutter_is_deskewed_by_the_gyro_rate() {
        use nalgebra::UnitQuaternion;
        use sextant_msgs::geometry_msgs::Vector3 as V3;
        let cat = default_synthetic_catalog().unwrap();
        let mut sim_cfg = SkySimulatorConfig::default();
        sim_cfg.model.row_time_s = 30e-6;
        let mut sim = SkySimulator::new(sim_cfg, cat.clone()).unwrap();
        let start = Attitude::from_ra_dec_roll_deg(40.0, 20.0, 0.0).unwrap();
        let w = Vector3::new(0.0, 2f64.to_radians(), 0.0);
        let mut worst = [0.0f64; 2];
        for (slot, row_time_s) in [(0, 0.0), (1, 30e-6)] {
            let mut cen = Centroider::new(&CentroiderConfig::default()).unwrap();
            let mut est =
                Estimator::new(EstimatorConfig { row_time_s, max_track_gap_s: 0.0, ..Default::default() }, cat.clone())
                    .unwrap();
            for k in 0..3 {
                let t = 1.0 + k as f64 * 0.1;
                let stamp = Time::from_secs_f64(t).unwrap();
                let att = Attitude::from_unit_quaternion(
                    start.inertial_from_sensor() * UnitQuaternion::from_scaled_axis(w * (t - 1.0)),
                );
                let imu = Imu {
                    header: Header { stamp, frame_id: "star_tracker".into() },
                    angular_velocity: V3 { x: w.x, y: w.y, z: w.z },
                    ..Default::default()
                };
                assert!(cen.set_gyro(&imu).unwrap() && est.set_gyro(&imu).unwrap());
                let f = sim.render(stamp, &att, w.into()).unwrap();
                assert_eq!(f.truth.row_time_s, 30e-6);
                let sol = est.process(&cen.process(&f.image).unwrap());
                assert!(sol.valid, "row time {row_time_s}, frame {k}");
                let (xb, roll) = attitude_error_arcsec(&attitude_from_msg(&sol.inertial_from_sensor).unwrap(), &att);
                worst[slot] = worst[slot].max(xb.hypot(roll));
            }
        }
        // The shear f·ω·t_row is 0.003 px per row: a roll of half of it, ~310".
        assert!(worst[0] > 150.0, "uncorrected: {}\"", worst[0]);
        assert!(worst[1] < 30.0, "deskewed: {}\"", worst[1]);
    }

    /// Without a gyro, the centroider takes the rate of the estimator's last two solutions for
    /// the detector from the third frame of a 3°/s slew on, and leaves a slow one to the frame.
    #[test]
    fn the_rate_of_the_last_two_solutions_reaches_the_detector() {
        use crate::centroider::RateSource;
        use nalgebra::UnitQuaternion;
        let cat = default_synthetic_catalog().unwrap();
        let mut sim = SkySimulator::new(SkySimulatorConfig::default(), cat.clone()).unwrap();
        let start = Attitude::from_ra_dec_roll_deg(40.0, 20.0, 0.0).unwrap();
        for (rate_deg_s, expected) in [(3.0f64, Some(RateSource::Solutions)), (0.1, None)] {
            let mut cen = Centroider::new(&CentroiderConfig::default()).unwrap();
            let mut est = Estimator::new(EstimatorConfig::default(), cat.clone()).unwrap();
            let w = Vector3::new(rate_deg_s.to_radians(), 0.0, 0.0);
            let mut sources = Vec::new();
            for k in 0..5 {
                let t = 1.0 + k as f64 * 0.1;
                let stamp = Time::from_secs_f64(t).unwrap();
                let att = Attitude::from_unit_quaternion(
                    start.inertial_from_sensor() * UnitQuaternion::from_scaled_axis(w * (t - 1.0)),
                );
                let f = sim.render(stamp, &att, w.into()).unwrap();
                sources.push(cen.motion_at(stamp).map(|m| m.1));
                let sol = est.process(&cen.process(&f.image).unwrap());
                assert!(sol.valid, "{rate_deg_s}°/s, frame {k}");
                let (xb, _) = attitude_error_arcsec(&attitude_from_msg(&sol.inertial_from_sensor).unwrap(), &att);
                assert!(xb < 15.0, "{rate_deg_s}°/s, frame {k}: {xb}\"");
                cen.set_solution(&sol).unwrap();
                assert_eq!(cen.answered(), Some(stamp));
            }
            assert_eq!(sources[..2], [None, None], "{rate_deg_s}°/s: no rate before two solutions");
            assert!(sources[2..].iter().all(|s| *s == expected), "{rate_deg_s}°/s: {sources:?}");
        }
    }

    /// The sun-synchronous LEO preset through the chain: the simulator draws the stars at their
    /// apparent places (the Earth's ~30 km/s plus the orbit's 7.6 km/s) and hides those behind
    /// the Earth; an estimator that knows the orbit corrects the attitude to the noise level, one
    /// that does not is biased by asin(v/c) sin(theta).
    #[test]
    fn an_estimator_that_knows_the_orbit_removes_the_aberration_bias() {
        use crate::environment::EnvironmentConfig;
        use sextant_core::units::ARCSEC_PER_RAD;
        use sextant_core::world::aberration::SPEED_OF_LIGHT_M_S;
        let cat = default_synthetic_catalog().unwrap();
        let environment = EnvironmentConfig { enabled: true, ..Default::default() };
        let sim_cfg = SkySimulatorConfig { environment: environment.clone(), ..Default::default() };
        let mut sim = SkySimulator::new(sim_cfg, cat.clone()).unwrap();
        let cen = Centroider::new(&CentroiderConfig::default()).unwrap();
        let lis = EstimatorConfig { max_track_gap_s: 0.0, ..Default::default() };
        let mut raw = Estimator::new(lis.clone(), cat.clone()).unwrap();
        let mut fixed = Estimator::new(EstimatorConfig { environment, ..lis }, cat).unwrap();
        let mut rng = sextant_core::rng::stream(77, &[]);
        let (mut n, mut raw_miss, mut fixed_sq, mut raw_sum, mut hidden) = (0u32, 0.0f64, 0.0, 0.0, 0u32);
        let mut refused_by_cone = 0u32;
        // One frame a minute over one ~95.6-minute orbit.
        for k in 0..96 {
            let t = f64::from(k) * 60.0;
            let att = Attitude::random(&mut rng);
            let f = sim.render(Time::from_secs_f64(t).unwrap(), &att, [0.0; 3]).unwrap();
            assert!(f.truth.environment && f.truth.epoch_utc.ends_with("UTC"), "{}", f.truth.epoch_utc);
            let stars = cen.process(&f.image).unwrap();
            let (a, b) = (raw.process(&stars), fixed.process(&stars));
            if f.truth.earth_limb_angle_deg < -15.0 {
                // Looking into the Earth: nothing drawn, nothing solved.
                assert!(f.truth.stars.is_empty() && f.truth.stars_occulted > 0 && !a.valid && !b.valid, "frame {k}");
                hidden += 1;
                continue;
            }
            if !f.truth.excluded_by.is_empty() {
                // The estimator that knows the orbit knows the cones too: never an attitude, and
                // the cone named whenever the stars gave it a pointing to test.
                assert!(!b.valid, "frame {k}: excluded by the {} but solved", f.truth.excluded_by);
                refused_by_cone += u32::from(b.invalid_reason.contains("exclusion cone"));
                continue;
            }
            if !(a.valid && b.valid) {
                continue;
            }
            assert_eq!(a.aberration_correction, AttitudeSolution::ABERRATION_NONE);
            assert_eq!(b.aberration_correction, AttitudeSolution::ABERRATION_ORBIT);
            let v = Vector3::new(
                b.aberration_velocity_icrf_m_s.x,
                b.aberration_velocity_icrf_m_s.y,
                b.aberration_velocity_icrf_m_s.z,
            );
            let truth_v = &f.truth.aberration_velocity_icrf_m_s;
            assert!(
                (v - Vector3::new(truth_v.x, truth_v.y, truth_v.z)).norm() < 1e-6,
                "the velocity the frame was drawn with"
            );
            let expected =
                (v.norm() / SPEED_OF_LIGHT_M_S * att.boresight_icrf().angle(&v).sin()).asin() * ARCSEC_PER_RAD;
            let (xb_raw, _) = attitude_error_arcsec(&attitude_from_msg(&a.inertial_from_sensor).unwrap(), &att);
            let (xb_fixed, _) = attitude_error_arcsec(&attitude_from_msg(&b.inertial_from_sensor).unwrap(), &att);
            raw_miss = raw_miss.max((xb_raw - expected).abs());
            raw_sum += xb_raw;
            fixed_sq += xb_fixed * xb_fixed;
            n += 1;
        }
        let fixed_rms = (fixed_sq / f64::from(n)).sqrt();
        eprintln!(
            "LEO preset, {n} frames solved over one orbit ({hidden} into the Earth): uncorrected cross-boresight mean \
             {:.1}\" (within {raw_miss:.2}\" of asin(beta) sin theta), corrected RMS {fixed_rms:.2}\"",
            raw_sum / f64::from(n)
        );
        assert!(n >= 30 && hidden >= 6, "{n} solved, {hidden} into the Earth");
        assert!(refused_by_cone >= 3, "{refused_by_cone} frames refused for their exclusion cone");
        assert!(raw_miss < 3.0, "uncorrected bias {raw_miss}\" from the expected");
        assert!(raw_sum / f64::from(n) > 8.0, "the bias must show: mean {}\"", raw_sum / f64::from(n));
        assert!(fixed_rms < 2.0, "corrected RMS {fixed_rms}\"");
    }

    /// Attitudes whose boresight is `off_deg` from the Sun at `t`, turned away from it towards
    /// the zenith (so the Earth stays out of the way), at roll 0.
    fn off_the_sun(environment: &crate::environment::EnvironmentConfig, t: Time) -> impl Fn(f64) -> Attitude {
        use nalgebra::{Unit, UnitQuaternion};
        let m = environment.build().unwrap().unwrap().at(t).unwrap();
        let sun = m.bodies.sun_m.normalize();
        let axis = Unit::new_normalize(sun.cross(&(-m.bodies.earth_m.normalize())));
        move |off_deg: f64| {
            let b = UnitQuaternion::from_axis_angle(&axis, off_deg.to_radians()) * sun;
            Attitude::from_ra_dec_roll_deg(b.y.atan2(b.x).to_degrees(), b.z.asin().to_degrees(), 0.0).unwrap()
        }
    }

    /// A boresight 20° from the Sun (inside the 30° cone) is never answered with an attitude:
    /// under faint stray light the stars still identify and the cone refuses them, by name;
    /// under the default glare (~370 DN more at the centre) the stars are lost too. 60° away the
    /// frame is solved. The truth names the cone.
    #[test]
    fn a_boresight_in_the_sun_exclusion_cone_is_glared_and_never_solved() {
        use crate::environment::EnvironmentConfig;
        use sextant_core::sim::glare::GlareConfig;
        let cat = default_synthetic_catalog().unwrap();
        let environment = EnvironmentConfig { enabled: true, ..Default::default() };
        let cen = Centroider::new(&CentroiderConfig::default()).unwrap();
        let t = Time::from_secs_f64(100.0).unwrap();
        let pointing = off_the_sun(&environment, t);
        let mut centres = Vec::new();
        for sun_edge_dn in [2.0, GlareConfig::default().sun_edge_dn] {
            let glare = GlareConfig { enabled: true, sun_edge_dn, ..Default::default() };
            let mut sim = SkySimulator::new(
                SkySimulatorConfig { environment: environment.clone(), glare, ..Default::default() },
                cat.clone(),
            )
            .unwrap();
            let mut est = Estimator::new(
                EstimatorConfig { environment: environment.clone(), max_track_gap_s: 0.0, ..Default::default() },
                cat.clone(),
            )
            .unwrap();
            for (off_deg, excluded) in [(60.0f64, false), (20.0, true)] {
                let att = pointing(off_deg);
                let f = sim.render(t, &att, [0.0; 3]).unwrap();
                assert!((f.truth.sun_angle_deg - off_deg).abs() < 1e-6, "{}", f.truth.sun_angle_deg);
                assert_eq!(f.truth.excluded_by, if excluded { "sun" } else { "" });
                let frame = crate::convert::frame_from_image(&f.image).unwrap();
                centres.push(f64::from(frame.at(512, 512)));
                let sol = est.process(&cen.process(&f.image).unwrap());
                if !excluded {
                    assert!(sol.valid && sol.invalid_reason.is_empty(), "{}", sol.invalid_reason);
                    let (xb, _) = attitude_error_arcsec(&attitude_from_msg(&sol.inertial_from_sensor).unwrap(), &att);
                    assert!(xb < 5.0, "{xb}\"");
                    continue;
                }
                assert!(!sol.valid && sol.mode == AttitudeSolution::MODE_NONE, "{sol:?}");
                if sun_edge_dn < 10.0 {
                    assert!(
                        sol.invalid_reason.starts_with("the Sun 20.0° from the boresight"),
                        "{}",
                        sol.invalid_reason
                    );
                } else {
                    // Its stars lost to the glare, and no attitude to place the Sun by: the
                    // reason says the background rose against the frame solved before it.
                    eprintln!("glared, 20° from the Sun: {}", sol.invalid_reason);
                    assert!(sol.invalid_reason.starts_with("stray light: background "), "{}", sol.invalid_reason);
                }
            }
        }
        // The default stray light: 100 DN at the cone's edge, (30/20)^3 cos 20° / cos 30° = 3.66x
        // that at 20° from the Sun, 0.07x at 60°.
        assert!(centres[3] > centres[2] + 300.0, "{centres:?}");
    }

    /// A boresight turning towards the Sun at 1°/s: solved at 34° and 33° (faint stray light),
    /// then a frame 13 s later at 20° under the default glare, out of the tracking gap and with its
    /// stars lost: the last attitude propagated by the solutions' rate names the Sun's cone.
    #[test]
    fn a_glared_frame_names_the_cone_by_the_propagated_last_attitude() {
        use crate::environment::EnvironmentConfig;
        use sextant_core::sim::glare::GlareConfig;
        let cat = default_synthetic_catalog().unwrap();
        let environment = EnvironmentConfig { enabled: true, ..Default::default() };
        let cen = Centroider::new(&CentroiderConfig::default()).unwrap();
        let t0 = 100.0;
        let pointing = off_the_sun(&environment, Time::from_secs_f64(t0).unwrap());
        let sim_with = |sun_edge_dn: f64| {
            let glare = GlareConfig { enabled: true, sun_edge_dn, ..Default::default() };
            SkySimulator::new(
                SkySimulatorConfig { environment: environment.clone(), glare, ..Default::default() },
                cat.clone(),
            )
            .unwrap()
        };
        let (mut faint, mut glared) = (sim_with(2.0), sim_with(GlareConfig::default().sun_edge_dn));
        let mut est = Estimator::new(
            EstimatorConfig { environment: environment.clone(), max_track_gap_s: 1.5, ..Default::default() },
            cat.clone(),
        )
        .unwrap();
        for (dt, off_deg) in [(0.0, 34.0), (1.0, 33.0)] {
            let f = faint.render(Time::from_secs_f64(t0 + dt).unwrap(), &pointing(off_deg), [0.0; 3]).unwrap();
            let sol = est.process(&cen.process(&f.image).unwrap());
            assert!(sol.valid, "{off_deg}°: {}", sol.invalid_reason);
        }
        let f = glared.render(Time::from_secs_f64(t0 + 14.0).unwrap(), &pointing(20.0), [0.0; 3]).unwrap();
        assert_eq!(f.truth.excluded_by, "sun");
        let sol = est.process(&cen.process(&f.image).unwrap());
        assert!(!sol.valid, "{sol:?}");
        eprintln!("glared, turning towards the Sun: {}", sol.invalid_reason);
        assert!(sol.invalid_reason.starts_with("the Sun 20."), "{}", sol.invalid_reason);
        assert!(
            sol.invalid_reason.contains("exclusion cone (by the last attitude, 13.0 s before"),
            "{}",
            sol.invalid_reason
        );
    }

    #[test]
    fn a_gyro_mount_that_contradicts_the_tf_mount_is_refused() {
        let cat = default_synthetic_catalog().unwrap();
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let cfg = EstimatorConfig {
            gyro: GyroConfig { base_from_sensor_xyzw: [0.0, s, 0.0, s], ..Default::default() },
            ..Default::default()
        };
        let e = Estimator::new(cfg, cat).err().unwrap().to_string();
        assert!(e.contains("differs from tf.base_from_sensor_xyzw"), "{e}");
    }
}
