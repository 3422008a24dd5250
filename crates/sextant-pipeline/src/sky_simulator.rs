//! The sky simulator: renders a frame for an attitude at a time, with its truth.
//!
//! Noise is keyed by the seed and the frame's stamp (nanoseconds), not by a counter, so the same
//! stamps give the same bytes however the frames were requested (free run, lockstep, a replay).

use crate::convert::{camera_info, header, image_from_frame, msg_from_attitude};
use crate::dose::DoseIntegrator;
use crate::environment::{Environment, EnvironmentConfig};
use crate::scenario::Scenario;
use crate::CatalogConfig;
use anyhow::{ensure, Result};
use serde::{Deserialize, Serialize};
use sextant_core::attitude::Attitude;
use sextant_core::catalog::Catalog;
use sextant_core::sim::frame::{Extras, FixedPattern, FrameModel, RenderScratch};
use sextant_core::sim::glare::{glare_field, GlareConfig, GlareSources};
use sextant_core::sim::radiation::{draw_hits, ChargeMap, RadiationConfig};
use sextant_core::sim::sky::{stars_seen_from, Vantage};
use sextant_core::world::orbit::sub_satellite_point_deg;
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::sensor_msgs::{CameraInfo, Image};
use sextant_msgs::sextant::{SkyTruth, TruePlanet, TrueStar};

/// How frames are triggered.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Frames at `rate_hz` of wall time, attitude from the scenario; once an `/attitude/command`
    /// arrives, the latest command holds instead.
    FreeRun,
    /// One frame per `/attitude/command`, for the command's attitude, stamped with the command's
    /// stamp: a GNC loop that waits for each estimate before the next step runs deterministically.
    Lockstep,
}

/// What the frames' stamps count.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum ClockSource {
    /// `start_time_s + k / rate_hz`: reproducible.
    Simulated,
    /// The wall clock (Unix time) when the frame is published: for latency measurements (noise
    /// stays keyed by the simulated time, so the pixels are those of `simulated`).
    Wall,
}

/// Configuration of the `sky_simulator` node (TOML; every field optional).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct SkySimulatorConfig {
    /// The star catalog.
    pub catalog: CatalogConfig,
    /// Camera, optics, sensor and exposure (`sextant render --camera` format, docs/frames.md).
    pub model: FrameModel,
    /// Stars fainter than this V are not rendered. Default 7.5.
    pub render_mag_limit: f64,
    /// Seed of every random number of the frames.
    pub seed: u64,
    /// Frames per second of wall time (free run). Default 10.
    pub rate_hz: f64,
    /// Free run or lockstep.
    pub mode: Mode,
    /// Simulated (default) or wall-clock stamps.
    pub clock: ClockSource,
    /// Simulation time of the first frame, s.
    pub start_time_s: f64,
    /// Stop after this many frames (0: run until stopped).
    pub frames: u64,
    /// Free run: before the first frame, wait until the image topic has this many subscribers.
    pub wait_for_subscribers: usize,
    /// ... but not longer than this, s.
    pub wait_timeout_s: f64,
    /// Publish `/clock`. Default true.
    pub publish_clock: bool,
    /// `frame_id` of images, camera info and truth. Default `star_tracker`.
    pub frame_id: String,
    /// Also publish every frame as a 16-bit PNG on `star_tracker/image/compressed`
    /// (`sensor_msgs/CompressedImage`, image_transport's `compressed`), for viewers on thin links.
    /// Default false (encoding costs the simulator ~10–20 ms per 1024x1024 frame).
    pub publish_compressed: bool,
    /// The attitude scenario of free run.
    pub scenario: Scenario,
    /// The spacecraft's world: epoch, orbit, ephemeris, aberration, the Earth hiding stars
    /// (`crate::environment`). Off by default.
    pub environment: EnvironmentConfig,
    /// Stray light and blinding from the Sun, the Moon and the Earth
    /// (`sextant_core::sim::glare`; needs `environment`). Off by default.
    pub glare: GlareConfig,
    /// Particle hits (`sextant_core::sim::radiation`): `flux_per_cm2_s` everywhere, the SAA
    /// box's flux where the orbit's sub-satellite point is inside it (with `environment`). Off by
    /// default.
    pub radiation: RadiationConfig,
    /// Threads a frame is rendered on (rows in bands; the bytes do not depend on it). 0: the
    /// machine's cores, at most 4. Default 1: a renderer on every core starves the processes
    /// beside it (a best-effort subscriber at 30 Hz lost 22 of 300 frames on 2 cores).
    pub render_threads: usize,
}

impl Default for SkySimulatorConfig {
    fn default() -> Self {
        SkySimulatorConfig {
            catalog: CatalogConfig::default(),
            model: FrameModel::default(),
            render_mag_limit: 7.5,
            seed: 1,
            rate_hz: 10.0,
            mode: Mode::FreeRun,
            clock: ClockSource::Simulated,
            start_time_s: 0.0,
            frames: 0,
            wait_for_subscribers: 0,
            wait_timeout_s: 10.0,
            publish_clock: true,
            frame_id: "star_tracker".into(),
            publish_compressed: false,
            scenario: Scenario::default(),
            environment: EnvironmentConfig::default(),
            glare: GlareConfig::default(),
            radiation: RadiationConfig::default(),
            render_threads: 1,
        }
    }
}

impl SkySimulatorConfig {
    /// Reject unusable settings.
    pub fn validate(&self) -> Result<()> {
        self.model.validate()?;
        ensure!(
            self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0,
            "rate_hz {} must be in (0, 1000]",
            self.rate_hz
        );
        ensure!(self.render_mag_limit.is_finite(), "render_mag_limit must be finite");
        ensure!(self.start_time_s.is_finite() && self.start_time_s >= 0.0, "start_time_s must be finite and >= 0");
        ensure!(
            self.wait_timeout_s.is_finite() && self.wait_timeout_s >= 0.0,
            "wait_timeout_s must be finite and >= 0"
        );
        self.glare.validate()?;
        self.radiation.validate()?;
        ensure!(
            self.render_threads <= 64,
            "render_threads {} must be at most 64 (0: the machine's cores)",
            self.render_threads
        );
        ensure!(
            !self.glare.enabled || self.environment.enabled,
            "glare.enabled needs environment.enabled (the bodies come from the orbit and the ephemeris)"
        );
        ensure!(
            !self.radiation.integrate_dose || (self.radiation.enabled && self.environment.enabled),
            "radiation.integrate_dose needs radiation.enabled and environment.enabled (the flux comes from the orbit)"
        );
        Ok(())
    }
}

/// One rendered frame.
#[derive(Clone, Debug)]
pub struct SimFrame {
    /// The image (`mono16`).
    pub image: Image,
    /// The camera.
    pub camera_info: CameraInfo,
    /// The truth, same stamp.
    pub truth: SkyTruth,
}

/// The simulator.
pub struct SkySimulator {
    cfg: SkySimulatorConfig,
    environment: Option<Environment>,
    catalog: Catalog,
    pattern: FixedPattern,
    /// The dose the pattern was drawn at, and its hot pixels.
    pattern_dose_krad: f64,
    hot_pixels: u32,
    dose: Option<DoseIntegrator>,
    /// Buffers kept from frame to frame: the pixels and the stars' electrons, the particles'
    /// charge (cleared where the last hits were). The stray light is drawn row by row, no map.
    scratch: RenderScratch,
    charge: ChargeMap,
    frame_index: u64,
}

impl SkySimulator {
    /// A simulator for `cfg` over `catalog`.
    pub fn new(cfg: SkySimulatorConfig, catalog: Catalog) -> Result<SkySimulator> {
        cfg.validate()?;
        let pattern = FixedPattern::new(&cfg.model);
        let hot_pixels = pattern.hot_pixels(&cfg.model).len() as u32;
        let environment = cfg.environment.build()?;
        let dose =
            cfg.radiation.integrate_dose.then(|| DoseIntegrator::new(&cfg.radiation, cfg.model.effects.dose_krad));
        ensure!(
            dose.is_none() || environment.as_ref().is_some_and(|e| !e.is_external()),
            "radiation.integrate_dose needs a propagated orbit (environment.orbit.kind other than external)"
        );
        let pattern_dose_krad = cfg.model.effects.dose_krad;
        Ok(SkySimulator {
            cfg,
            environment,
            catalog,
            pattern,
            pattern_dose_krad,
            hot_pixels,
            dose,
            scratch: RenderScratch::default(),
            charge: ChargeMap::default(),
            frame_index: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SkySimulatorConfig {
        &self.cfg
    }

    /// Take the spacecraft's orbit state (`orbit/odometry`, with `environment.orbit.kind =
    /// "external"`: [`crate::odometry`]); errors say why it was refused.
    pub fn set_odometry(&mut self, odometry: &sextant_msgs::nav_msgs::Odometry) -> Result<()> {
        crate::environment::set_odometry(&mut self.environment, odometry)
    }

    /// Whether the frame at `stamp` can be rendered: false only for an external orbit without a
    /// state near it (the reason given), which the nodes skip rather than stop for.
    pub fn orbit_ready(&self, stamp: Time) -> std::result::Result<(), String> {
        match &self.environment {
            Some(env) if env.is_external() => {
                env.orbit().state(env.epoch_at(stamp)).map(|_| ()).map_err(|e| e.to_string())
            }
            _ => Ok(()),
        }
    }

    /// Frames rendered so far.
    pub fn frames_rendered(&self) -> u64 {
        self.frame_index
    }

    /// Render the frame at `stamp` (mid-exposure) for `attitude` turning at `rate_sensor_rad_s`.
    pub fn render(&mut self, stamp: Time, attitude: &Attitude, rate_sensor_rad_s: [f64; 3]) -> Result<SimFrame> {
        // The dose at this stamp, and the fixed pattern at it (redrawn as a hot pixel appears).
        let dose_krad = match (&mut self.dose, &self.environment) {
            (Some(dose), Some(env)) => {
                let d = dose.dose_at(env, stamp)?;
                let m = &self.cfg.model;
                let pixels = m.camera.width_px as usize * m.camera.height_px as usize;
                let at = dose.pattern_dose_krad(d, m.effects.hot_pixel_fraction_per_krad, pixels);
                if at != self.pattern_dose_krad {
                    let mut dosed = *m;
                    dosed.effects.dose_krad = at;
                    self.pattern = FixedPattern::new(&dosed);
                    self.hot_pixels = self.pattern.hot_pixels(&dosed).len() as u32;
                    self.pattern_dose_krad = at;
                }
                d
            }
            _ => self.cfg.model.effects.dose_krad,
        };
        let model = &self.cfg.model;
        // The environment at this frame: the moment and the bodies' angles from the boresight,
        // once for the vantage, the glare and the truth.
        let scene = match &self.environment {
            Some(env) => {
                let m = env.at(stamp)?;
                let angles = env.angles(&m, &attitude.boresight_icrf().into_inner());
                Some((env, m, angles))
            }
            None => None,
        };
        let vantage = scene.as_ref().map_or_else(Vantage::default, |(env, m, _)| env.vantage(m));
        let view = stars_seen_from(
            &self.catalog,
            model,
            attitude,
            rate_sensor_rad_s,
            self.cfg.render_mag_limit,
            6.0,
            &vantage,
        )?;
        let truth_stars = view.stars;
        let pixel: Vec<_> = truth_stars.iter().map(|t| t.pixel_star()).collect();
        let glare = match &scene {
            Some((env, m, angles)) if self.cfg.glare.enabled => {
                let to_sensor = attitude.sensor_from_inertial();
                let b = &m.bodies;
                let sources = GlareSources {
                    sun_sensor: (!angles.sun_eclipsed).then(|| to_sensor * b.sun_m.normalize()),
                    moon_sensor: to_sensor * b.moon_m.normalize(),
                    earth_sensor: (to_sensor * b.earth_m.normalize(), b.earth_angular_radius_rad(env.atmosphere_m())),
                };
                // Made row by row as the frame is drawn (no map).
                glare_field(&model.camera, &self.cfg.glare, env.exclusion(), &sources, model.sensor.adc_max_dn())?
            }
            _ => None,
        };
        // Particles: the flux where the spacecraft is (the SAA's inside its box).
        let frame_key = stamp.as_nanos() as u64;
        let rad = &self.cfg.radiation;
        let (flux, in_saa) = match (&scene, rad.enabled) {
            (_, false) => (0.0, false),
            (Some((_, m, _)), true) => {
                let (lat, lon) = sub_satellite_point_deg(&m.state.position_m, m.epoch);
                rad.flux_at(lat, lon)
            }
            (None, true) => (rad.flux_per_cm2_s, false),
        };
        let hits = if rad.enabled {
            draw_hits(rad, &model.camera, model.exposure_s, flux, self.cfg.seed, frame_key)?
        } else {
            Vec::new()
        };
        let (charge_e, charge_rows) = self.charge.lay(&hits, &model.camera, rad.diffusion_sigma_px).unzip();
        let extras = Extras { light_dn: None, light_field: glare.as_ref(), charge_e, charge_rows };
        let frame = model.render_into(
            &pixel,
            &self.pattern,
            self.cfg.seed,
            frame_key,
            extras,
            self.cfg.render_threads,
            &mut self.scratch,
        )?;
        let (w, h) = (f64::from(model.camera.width_px), f64::from(model.camera.height_px));
        let on_image = |t: &&sextant_core::sim::sky::TrueStar| {
            t.x_px >= -0.5 && t.y_px >= -0.5 && t.x_px < w - 0.5 && t.y_px < h - 0.5
        };
        let hdr = header(stamp, &self.cfg.frame_id);
        let mut truth = SkyTruth {
            header: hdr.clone(),
            frame_index: self.frame_index,
            inertial_from_sensor: msg_from_attitude(attitude),
            angular_rate_sensor_rad_s: rate_sensor_rad_s.into(),
            exposure_s: model.exposure_s,
            stars: truth_stars
                .iter()
                .filter(|t| t.planet.is_none() && on_image(t))
                .map(|t| TrueStar {
                    catalog_id: t.hip,
                    u_px: t.x_px,
                    v_px: t.y_px,
                    magnitude: t.v_mag,
                    flux_dn: t.flux_dn,
                    direction_sensor: t.direction_sensor.into(),
                    direction_catalog_sensor: t.direction_catalog_sensor.into(),
                })
                .collect(),
            planets: truth_stars
                .iter()
                .filter(|t| on_image(t))
                .filter_map(|t| {
                    let planet = t.planet?;
                    let place = vantage.planets.iter().find(|p| p.planet == planet)?;
                    Some(TruePlanet {
                        name: planet.name().into(),
                        u_px: t.x_px,
                        v_px: t.y_px,
                        magnitude: t.v_mag,
                        flux_dn: t.flux_dn,
                        direction_sensor: t.direction_sensor.into(),
                        phase_angle_deg: place.phase_angle_deg,
                        distance_au: place.distance_au,
                    })
                })
                .collect(),
            particle_flux_per_cm2_s: flux,
            in_saa,
            particle_hits: hits.len() as u32,
            row_time_s: model.row_time_s,
            dose_krad,
            hot_pixels: self.hot_pixels,
            ..Default::default()
        };
        if let Some((env, m, angles)) = &scene {
            truth.environment = true;
            truth.epoch_utc = m.epoch.to_string();
            truth.position_gcrf_m = <[f64; 3]>::from(m.state.position_m).into();
            truth.velocity_gcrf_m_s = <[f64; 3]>::from(m.state.velocity_m_s).into();
            truth.aberration_velocity_icrf_m_s =
                <[f64; 3]>::from(vantage.observer_velocity_m_s.unwrap_or_default()).into();
            truth.sun_angle_deg = angles.sun_deg;
            truth.moon_angle_deg = angles.moon_deg;
            truth.earth_limb_angle_deg = angles.earth_limb_deg;
            truth.sun_eclipsed = angles.sun_eclipsed;
            truth.stars_occulted = view.occulted as u32;
            truth.excluded_by =
                env.exclusion().excluded_by(angles).map(|e| e.body.name().to_string()).unwrap_or_default();
        }
        self.frame_index += 1;
        let image = image_from_frame(&frame, hdr.clone());
        self.scratch.recycle(frame);
        Ok(SimFrame { image, camera_info: camera_info(&model.camera, hdr), truth })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convert::frame_from_image;
    use sextant_core::catalog::{default_synthetic_catalog, synthetic_catalog};

    fn sim() -> SkySimulator {
        SkySimulator::new(SkySimulatorConfig::default(), default_synthetic_catalog().unwrap()).unwrap()
    }

    #[test]
    fn frames_are_keyed_by_stamp_and_carry_their_truth() {
        let att = Attitude::from_ra_dec_roll_deg(83.8, -1.2, 0.0).unwrap();
        let t = Time { sec: 3, nanosec: 500 };
        let (mut a, mut b) = (sim(), sim());
        b.render(Time { sec: 1, nanosec: 0 }, &att, [0.0; 3]).unwrap();
        let fa = a.render(t, &att, [0.0; 3]).unwrap();
        let fb = b.render(t, &att, [0.0; 3]).unwrap();
        assert_eq!(fa.image, fb.image, "same stamp, same bytes, whatever came before");
        assert_eq!(fb.truth.frame_index, 1);
        assert_eq!(fa.truth.header, fa.image.header);
        assert!(!fa.truth.stars.is_empty());
        let frame = frame_from_image(&fa.image).unwrap();
        // The brightest true star is bright on the image.
        let s = fa.truth.stars.iter().min_by(|x, y| x.magnitude.total_cmp(&y.magnitude)).unwrap();
        let px = frame.at(s.u_px.round() as usize, s.v_px.round() as usize);
        assert!(f64::from(px) > 100.0, "{s:?} {px}");
        let other = a.render(Time { sec: 3, nanosec: 501 }, &att, [0.0; 3]).unwrap();
        assert_ne!(other.image.data, fa.image.data, "a different stamp has different noise");
    }

    /// The environment with the analytic ephemeris and with DE421 (`data/de421.bsp`, written by
    /// `python3 data/fetch_de421.py`, which the test command runs): the same stars where
    /// aberration puts them to a few thousandths of a pixel, the bodies' angles as the two
    /// ephemerides' stated accuracies allow; without the environment the stars sit ~20" away.
    #[test]
    fn the_environment_renders_alike_with_either_ephemeris_and_moves_the_stars() {
        let de421 = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/de421.bsp");
        assert!(
            de421.exists(),
            "{} is missing: run python3 data/fetch_de421.py (launch-scripts/test does)",
            de421.display()
        );
        let environment =
            EnvironmentConfig { enabled: true, ephemeris_spk: Some("analytic".into()), ..Default::default() };
        let jpl = EnvironmentConfig { ephemeris_spk: Some(de421), ..environment.clone() };
        let cat = default_synthetic_catalog().unwrap();
        let make = |env: EnvironmentConfig| {
            SkySimulator::new(SkySimulatorConfig { environment: env, ..Default::default() }, cat.clone()).unwrap()
        };
        let (mut analytic, mut spk, mut rest) = (make(environment), make(jpl), sim());
        let att = Attitude::from_ra_dec_roll_deg(120.0, 40.0, 10.0).unwrap();
        let t = Time { sec: 600, nanosec: 0 };
        let (a, b, r) = (
            analytic.render(t, &att, [0.0; 3]).unwrap().truth,
            spk.render(t, &att, [0.0; 3]).unwrap().truth,
            rest.render(t, &att, [0.0; 3]).unwrap().truth,
        );
        assert!(a.environment && b.environment && !r.environment);
        assert_eq!(a.stars.len(), b.stars.len());
        let worst_px =
            a.stars.iter().zip(&b.stars).map(|(x, y)| (x.u_px - y.u_px).hypot(x.v_px - y.v_px)).fold(0.0, f64::max);
        assert!(worst_px < 0.005, "analytic vs DE421 velocity: {worst_px} px");
        assert!((a.sun_angle_deg - b.sun_angle_deg).abs() < 0.01, "{} {}", a.sun_angle_deg, b.sun_angle_deg);
        assert!((a.moon_angle_deg - b.moon_angle_deg).abs() < 0.4, "{} {}", a.moon_angle_deg, b.moon_angle_deg);
        let moved_px =
            a.stars.iter().zip(&r.stars).map(|(x, y)| (x.u_px - y.u_px).hypot(x.v_px - y.v_px)).fold(0.0, f64::max);
        let v = &b.aberration_velocity_icrf_m_s;
        let beta_px = (v.x.hypot(v.y).hypot(v.z) / sextant_core::world::aberration::SPEED_OF_LIGHT_M_S).asin()
            * SkySimulatorConfig::default().model.camera.focal_length_px();
        assert!(
            moved_px > 0.2 * beta_px && moved_px <= beta_px * 1.001,
            "moved {moved_px} px, asin(beta) is {beta_px} px"
        );
    }

    /// Over a day of the sun-synchronous preset the frames taken above the South Atlantic
    /// Anomaly get its flux, the others the quiet one; the truth counts the tracks, which land
    /// on the pixels (a frame with hits differs from the one without in more pixels than noise).
    #[test]
    fn particle_hits_follow_the_orbit_through_the_south_atlantic_anomaly() {
        let cat = synthetic_catalog(200, 1.0, 6.0, 1).unwrap();
        let cfg = SkySimulatorConfig {
            environment: EnvironmentConfig { enabled: true, ..Default::default() },
            radiation: RadiationConfig { enabled: true, ..Default::default() },
            ..Default::default()
        };
        let mut sim = SkySimulator::new(cfg.clone(), cat.clone()).unwrap();
        let att = Attitude::from_ra_dec_roll_deg(120.0, 40.0, 10.0).unwrap();
        let (mut inside, mut outside) = ((0u32, 0u32), (0u32, 0u32));
        for k in 0..144u64 {
            // Every 10 minutes for a day: 15 orbits, their ground tracks shifted by 24° each.
            let t = Time { sec: (k * 600) as i32, nanosec: 0 };
            let truth = sim.render(t, &att, [0.0; 3]).unwrap().truth;
            let slot = if truth.in_saa { &mut inside } else { &mut outside };
            slot.0 += 1;
            slot.1 += truth.particle_hits;
            let expected = if truth.in_saa { cfg.radiation.saa.flux_per_cm2_s } else { cfg.radiation.flux_per_cm2_s };
            assert_eq!(truth.particle_flux_per_cm2_s, expected);
        }
        // The box covers ~5 % of the globe, more of a polar orbit's track at those latitudes.
        assert!(inside.0 >= 3 && outside.0 > 100, "{inside:?} {outside:?}");
        let camera = cfg.model.camera;
        for ((frames, hits), flux) in
            [(inside, cfg.radiation.saa.flux_per_cm2_s), (outside, cfg.radiation.flux_per_cm2_s)]
        {
            let mean = sextant_core::sim::radiation::mean_hits(&camera, cfg.model.exposure_s, flux) * f64::from(frames);
            assert!((f64::from(hits) - mean).abs() < 5.0 * mean.sqrt() + 1.0, "{hits} hits in {frames} frames, {mean}");
        }
        // The tracks are drawn: the same frame without radiation differs where they fall.
        let quiet_cfg = SkySimulatorConfig { radiation: RadiationConfig::default(), ..cfg };
        let mut quiet = SkySimulator::new(quiet_cfg, cat).unwrap();
        let mut loud = SkySimulator::new(
            SkySimulatorConfig {
                radiation: RadiationConfig { enabled: true, flux_per_cm2_s: 300.0, ..Default::default() },
                ..quiet.config().clone()
            },
            synthetic_catalog(200, 1.0, 6.0, 1).unwrap(),
        )
        .unwrap();
        let t = Time { sec: 60, nanosec: 0 };
        let (a, b) = (quiet.render(t, &att, [0.0; 3]).unwrap(), loud.render(t, &att, [0.0; 3]).unwrap());
        assert!(b.truth.particle_hits > 0 && a.truth.particle_hits == 0);
        let changed = a.image.data.chunks(2).zip(b.image.data.chunks(2)).filter(|(x, y)| x != y).count();
        assert!(changed > 0 && changed < 2000, "{changed} pixels changed by {} hits", b.truth.particle_hits);
    }

    /// The dose integrated over a day of the sun-synchronous preset: the quiet flux all day plus
    /// the SAA's where the orbit is inside its box (the time inside counted here independently, by
    /// the truth's `in_saa` every 5 minutes), plus the shielded rate; a function of the stamp
    /// alone; the hot pixels appear with it (one expected per 0.048 krad at 2e-5 per krad).
    #[test]
    fn the_dose_grows_with_the_flux_along_the_orbit_and_hot_pixels_with_it() {
        let cat = synthetic_catalog(100, 1.0, 6.0, 1).unwrap();
        let mut cfg = SkySimulatorConfig {
            environment: EnvironmentConfig { enabled: true, ..Default::default() },
            radiation: RadiationConfig {
                enabled: true,
                integrate_dose: true,
                shielded_dose_krad_per_year: 500.0,
                ..Default::default()
            },
            ..Default::default()
        };
        cfg.model.camera.width_px = 256;
        cfg.model.camera.height_px = 256;
        cfg.model.effects.hot_pixel_fraction_per_krad = 1e-2;
        let att = Attitude::from_ra_dec_roll_deg(120.0, 40.0, 10.0).unwrap();
        let day = Time { sec: 86_400, nanosec: 0 };
        let mut sim = SkySimulator::new(cfg.clone(), cat.clone()).unwrap();
        let end = sim.render(day, &att, [0.0; 3]).unwrap().truth;
        let start = sim.render(Time::default(), &att, [0.0; 3]).unwrap().truth;
        assert_eq!((start.dose_krad, start.hot_pixels), (0.0, 0));
        // Without the shielded part: the flux's integral, against an independent count of the SAA.
        let mut particles_only = cfg.clone();
        particles_only.radiation.shielded_dose_krad_per_year = 0.0;
        let mut p = SkySimulator::new(particles_only, cat.clone()).unwrap();
        let mut inside_s = 0.0;
        for k in 0..288 {
            if p.render(Time { sec: k * 300 + 150, nanosec: 0 }, &att, [0.0; 3]).unwrap().truth.in_saa {
                inside_s += 300.0;
            }
        }
        let r = cfg.radiation;
        let fluence = r.flux_per_cm2_s * (86_400.0 - inside_s) + r.saa.flux_per_cm2_s * inside_s;
        let expected = fluence * r.dose_krad_per_particle_cm2();
        let particles = p.render(day, &att, [0.0; 3]).unwrap().truth.dose_krad;
        assert!(
            inside_s > 0.0 && (particles / expected - 1.0).abs() < 0.05,
            "{particles} vs {expected} krad ({inside_s} s in the SAA)"
        );
        let shielded = 500.0 / 365.25;
        assert!((end.dose_krad - particles - shielded).abs() < 1e-9, "{} = {particles} + {shielded}", end.dose_krad);
        // The same stamp, the same dose, whatever was asked before.
        let mut fresh = SkySimulator::new(cfg.clone(), cat).unwrap();
        let again = fresh.render(day, &att, [0.0; 3]).unwrap().truth;
        assert_eq!(again.dose_krad, end.dose_krad);
        assert_eq!(again.hot_pixels, end.hot_pixels);
        // 1.37 krad x 1e-2 per krad x 65,536 pixels: ~898 hot pixels (binomial sigma 30).
        let want = end.dose_krad * 1e-2 * 65_536.0;
        assert!(
            (f64::from(end.hot_pixels) - want).abs() < 5.0 * want.sqrt(),
            "{} hot pixels, {want} expected",
            end.hot_pixels
        );
        // An external orbit has no states ahead: refused.
        let mut external = cfg;
        external.environment.orbit = toml::from_str("kind = \"external\"").unwrap();
        let err = SkySimulator::new(external, synthetic_catalog(10, 1.0, 6.0, 1).unwrap()).err().unwrap();
        assert!(err.to_string().contains("propagated orbit"), "{err}");
    }

    /// The `[radiation]` example of docs/frames.md ("The dose over a run") parses and runs, with
    /// an environment.
    #[test]
    fn the_documented_dose_example_runs() {
        let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/frames.md")).unwrap();
        let at = doc.find("```toml\n[radiation]\nenabled = true\nintegrate_dose").expect("the example") + 8;
        let block = &doc[at..at + doc[at..].find("```").unwrap()];
        let text = format!("{block}\n[environment]\nenabled = true\n");
        let cfg: SkySimulatorConfig = toml::from_str(&text).unwrap();
        assert!(cfg.radiation.integrate_dose && cfg.radiation.shielded_dose_krad_per_year > 0.0);
        let mut sim = SkySimulator::new(cfg, synthetic_catalog(50, 1.0, 6.0, 1).unwrap()).unwrap();
        let att = Attitude::from_ra_dec_roll_deg(10.0, 20.0, 0.0).unwrap();
        let truth = sim.render(Time { sec: 3600, nanosec: 0 }, &att, [0.0; 3]).unwrap().truth;
        assert!(truth.dose_krad > 0.0, "{}", truth.dose_krad);
    }

    #[test]
    fn bad_settings_are_refused() {
        let cat = synthetic_catalog(100, 1.0, 6.0, 1).unwrap();
        for cfg in [
            SkySimulatorConfig { rate_hz: 0.0, ..Default::default() },
            SkySimulatorConfig { rate_hz: f64::NAN, ..Default::default() },
            SkySimulatorConfig { start_time_s: -1.0, ..Default::default() },
        ] {
            assert!(SkySimulator::new(cfg, cat.clone()).is_err());
        }
        let mut s = sim();
        assert!(s
            .render(Time::default(), &Attitude::from_ra_dec_roll_deg(0.0, 0.0, 0.0).unwrap(), [f64::NAN, 0.0, 0.0])
            .is_err());
    }
}
