//! The centroider: detects the stars of an image and centroids them with the selected algorithm.

use crate::convert::{camera_from_info, frame_from_image};
use crate::gyro::{Gyro, GyroConfig, SolutionRate};
use anyhow::{ensure, Context, Result};
use serde::{Deserialize, Serialize};
use sextant_core::instrument::InstrumentModel;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::measure::detect::{detect_with_background, detect_with_motion, DetectionConfig};
use sextant_core::measure::streak::{predicted_smear_max_px, Motion, ESTIMATED_MIN_SMEAR_PX};
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::geometry_msgs::Vector3;
use sextant_msgs::sensor_msgs::{CameraInfo, Image, Imu};
use sextant_msgs::sextant::{AttitudeSolution, StarObservation, StarObservations};
use sextant_msgs::std_msgs::Header;
use std::time::Instant;

/// Configuration of the `centroider` node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct CentroiderConfig {
    /// Centroiding algorithm at start (a ROS 2 parameter of the same name changes it at run time).
    /// One of `cog_threshold`, `cog`, `iwcog`, `iwc`, `iwc_threshold`, `gauss_fit`, `fast_gauss`.
    pub algorithm: String,
    /// Detector settings (docs/frames.md); its `algorithm` field is ignored in favour of the above.
    pub detection: DetectionConfig,
    /// Camera, PSF and sensor the detector assumes (noise model, saturation, photometric zero
    /// point): what a flight detector knows, not the renderer's settings. The camera is replaced
    /// by the one on `star_tracker/camera_info` when that arrives.
    pub model: InstrumentModel,
    /// A camera file (`sextant render`'s or `sextant calibrate`'s `camera.toml`) whose camera,
    /// PSF, sampling and sensor replace `model`. Empty (default): `model` as given.
    pub camera_file: Option<std::path::PathBuf>,
    /// Follow `star_tracker/camera_info` (default true).
    pub use_camera_info: bool,
    /// What to do with frames that queued up while a frame was processed.
    pub when_behind: WhenBehind,
    /// A gyro's rate on `imu`: with a sample near a frame's stamp the detector predicts every
    /// star's streak from it (`detect_with_motion`) instead of estimating the smear from the
    /// frame (docs/streaks.md).
    pub gyro: GyroConfig,
    /// The exposure the detector assumes when a rate is known (smear = rate × exposure), s.
    /// Default 0.1, the simulator's.
    pub exposure_s: f64,
    /// Without a gyro sample, take the rate between the estimator's last two solutions
    /// (`star_tracker/attitude`) for the detector (default true). Used only when it smears a
    /// star by at least 4 px at the centre or a corner (`ESTIMATED_MIN_SMEAR_PX`, the gate of
    /// the frame's own estimate: an estimated rate is trusted from the same smear on); slower
    /// motion is left to the frame, as without it.
    pub motion_from_solutions: bool,
    /// Solutions further apart than this, or older than this before a frame, give no rate, s.
    /// Default 1.0 (the estimator's `max_track_gap_s`).
    pub max_solution_gap_s: f64,
}

/// Where the rate a frame was detected with came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RateSource {
    /// A gyro sample on `imu`.
    Gyro,
    /// The estimator's last two solutions.
    Solutions,
}

impl RateSource {
    /// Its name in logs and diagnostics.
    pub fn name(self) -> &'static str {
        match self {
            RateSource::Gyro => "gyro (imu)",
            RateSource::Solutions => "the last two solutions",
        }
    }
}

/// What the centroider does when frames arrive faster than it processes them. It also picks
/// the reliability of the image reader (docs/nodes.md, "Topics", says why).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum WhenBehind {
    /// Live use (default): process the newest queued frame and count the older ones as skipped
    /// (`frames_dropped` of every later star list), so latency stays bounded. Images are read
    /// best effort: a frame with a lost fragment is dropped (and counted), and a starved node
    /// recovers as soon as it gets the CPU back.
    #[default]
    SkipToNewest,
    /// Re-runs on a bag (`sextant play`) and tests that count frames: every frame in order,
    /// read reliably into a queue of 32 frames (64 MiB at 1024 x 1024 x 16 bit); latency grows
    /// while behind. A reader more than 32 frames behind still loses the oldest, and with
    /// rustdds 0.15.1 a reliable reader starved of CPU for a second or more can stop receiving
    /// images altogether.
    ProcessAll,
}

impl Default for CentroiderConfig {
    fn default() -> Self {
        CentroiderConfig {
            algorithm: AlgorithmId::GaussFit.name().to_string(),
            detection: DetectionConfig::default(),
            model: InstrumentModel::default(),
            camera_file: None,
            use_camera_info: true,
            when_behind: WhenBehind::SkipToNewest,
            gyro: GyroConfig::default(),
            exposure_s: 0.1,
            motion_from_solutions: true,
            max_solution_gap_s: 1.0,
        }
    }
}

/// The centroider.
#[derive(Clone, Debug)]
pub struct Centroider {
    model: InstrumentModel,
    detection: DetectionConfig,
    follow_camera_info: bool,
    frames_dropped: u64,
    gyro: Gyro,
    exposure_s: f64,
    solutions: Option<SolutionRate>,
}

impl Centroider {
    /// A centroider for `cfg`.
    pub fn new(cfg: &CentroiderConfig) -> Result<Centroider> {
        let algorithm: AlgorithmId = cfg.algorithm.parse()?;
        let detection = DetectionConfig { algorithm, ..cfg.detection };
        detection.validate()?;
        let model = match &cfg.camera_file {
            Some(path) if !path.as_os_str().is_empty() => crate::load_instrument_file(path)?,
            _ => cfg.model,
        };
        model.validate()?;
        ensure!(cfg.exposure_s.is_finite() && cfg.exposure_s > 0.0, "exposure_s must be finite and > 0");
        Ok(Centroider {
            model,
            detection,
            follow_camera_info: cfg.use_camera_info,
            frames_dropped: 0,
            gyro: Gyro::new(&cfg.gyro)?,
            exposure_s: cfg.exposure_s,
            solutions: if cfg.motion_from_solutions {
                Some(SolutionRate::new(cfg.max_solution_gap_s)?)
            } else {
                ensure!(cfg.max_solution_gap_s.is_finite(), "max_solution_gap_s must be finite");
                None
            },
        })
    }

    /// Take one of the estimator's solutions (`star_tracker/attitude`), for the rate between
    /// the last two. A malformed attitude is an error and changes nothing.
    pub fn set_solution(&mut self, sol: &AttitudeSolution) -> Result<()> {
        match &mut self.solutions {
            Some(r) => r.accept(sol),
            None => Ok(()),
        }
    }

    /// The newest frame stamp the estimator has answered, when the centroider follows its
    /// solutions (`motion_from_solutions`) and one has arrived.
    pub fn answered(&self) -> Option<Time> {
        self.solutions.as_ref().and_then(|r| r.answered())
    }

    /// Take a gyro sample (`imu`); errors say why it was refused (docs: [`crate::gyro`]).
    pub fn set_gyro(&mut self, imu: &Imu) -> Result<bool> {
        self.gyro.accept(imu)
    }

    /// The motion the detector is given for a frame stamped `stamp`, and where it came from:
    /// the gyro's rate when a sample is near enough; else the rate of the last two solutions
    /// when it smears a star by at least `ESTIMATED_MIN_SMEAR_PX` at the centre or a corner;
    /// else `None` (the smear is estimated from the frame).
    pub fn motion_at(&self, stamp: Time) -> Option<(Motion, RateSource)> {
        let motion = |w| Motion { rate_sensor_rad_s: w, exposure_s: self.exposure_s };
        if let Some(w) = self.gyro.rate_sensor_rad_s(stamp) {
            return Some((motion(w), RateSource::Gyro));
        }
        let m = motion(self.solutions.as_ref()?.rate_at(stamp)?);
        (predicted_smear_max_px(&self.model.camera, &m) >= ESTIMATED_MIN_SMEAR_PX).then_some((m, RateSource::Solutions))
    }

    /// The current algorithm.
    pub fn algorithm(&self) -> AlgorithmId {
        self.detection.algorithm
    }

    /// Switch algorithm (effective from the next frame).
    pub fn set_algorithm(&mut self, a: AlgorithmId) {
        self.detection.algorithm = a;
    }

    /// Frames skipped so far.
    pub fn frames_dropped(&self) -> u64 {
        self.frames_dropped
    }

    /// Count `n` frames skipped or lost before the caller saw them (reported in every later star
    /// list).
    pub fn count_dropped(&mut self, n: u64) {
        self.frames_dropped += n;
    }

    /// Adopt the camera of a `CameraInfo` (if following it). Errors leave the camera unchanged.
    pub fn set_camera_info(&mut self, info: &CameraInfo) -> Result<bool> {
        if !self.follow_camera_info {
            return Ok(false);
        }
        let cam = camera_from_info(info, &self.model.camera)?;
        let changed = cam != self.model.camera;
        self.model.camera = cam;
        Ok(changed)
    }

    /// Detect and centroid `img`. Errors (wrong encoding, size mismatch with the camera, ...) say
    /// what is wrong; a frame with no stars gives an empty list.
    pub fn process(&self, img: &Image) -> Result<StarObservations> {
        self.process_moving(img, self.motion_at(img.header.stamp).map(|(m, _)| m))
    }

    /// [`Centroider::process`] with the motion the detector is given chosen by the caller
    /// instead of by [`Centroider::motion_at`] (`None`: the smear is estimated from the frame).
    /// With `motion_at(img.header.stamp)`'s motion it is `process` exactly: `sextant eval`'s
    /// replay centroids frames ahead of their solutions with the motion it expects, and
    /// measures again the frames whose motion turned out otherwise (`crate::replay`).
    pub fn process_moving(&self, img: &Image, motion: Option<Motion>) -> Result<StarObservations> {
        let t0 = Instant::now();
        let frame = frame_from_image(img)?;
        self.measure_moving(&frame, &img.header, t0, motion)
    }

    /// Detect and centroid a frame already read (the chain's door for frames that never were a
    /// message: `sextant_pipeline::chain`), stamped by `header`; `t0` starts the processing
    /// time reported.
    pub fn measure(
        &self,
        frame: &sextant_core::image::Frame,
        header: &Header,
        t0: Instant,
    ) -> Result<StarObservations> {
        self.measure_moving(frame, header, t0, self.motion_at(header.stamp).map(|(m, _)| m))
    }

    /// [`Centroider::measure`] with the detector's motion given (see
    /// [`Centroider::process_moving`]).
    pub fn measure_moving(
        &self,
        frame: &sextant_core::image::Frame,
        header: &Header,
        t0: Instant,
        motion: Option<Motion>,
    ) -> Result<StarObservations> {
        let cam = &self.model.camera;
        ensure!(
            frame.width == cam.width_px as usize && frame.height == cam.height_px as usize,
            "image is {}x{}, the camera {}x{}",
            frame.width,
            frame.height,
            cam.width_px,
            cam.height_px
        );
        let (dets, bg) = match motion {
            Some(m) => detect_with_motion(frame, &self.model, &self.detection, &m),
            None => detect_with_background(frame, &self.model, &self.detection),
        }
        .context("detection")?;
        let median = |v: &[f64]| {
            let mut s = v.to_vec();
            s.sort_by(f64::total_cmp);
            s.get(s.len() / 2).copied().unwrap_or(f64::NAN)
        };
        let stars = dets
            .iter()
            .map(|d| {
                let (u, v) = (d.peak_px[0] as f64, d.peak_px[1] as f64);
                match &d.star {
                    Some(m) => StarObservation {
                        u_px: m.x_px,
                        v_px: m.y_px,
                        covariance_px2: [m.cov_px2[0][0], m.cov_px2[0][1], m.cov_px2[1][0], m.cov_px2[1][1]],
                        direction_sensor: Vector3::from(m.direction_sensor),
                        flux_dn: m.flux_dn,
                        magnitude: m.magnitude,
                        snr: m.snr,
                        pixel_count: d.pixel_count as u32,
                        flags: d.flags,
                    },
                    None => StarObservation {
                        u_px: u,
                        v_px: v,
                        covariance_px2: [f64::NAN; 4],
                        direction_sensor: cam
                            .unproject([u, v])
                            .map(|d| Vector3::from(<[f64; 3]>::from(d.into_inner())))
                            .unwrap_or_default(),
                        flux_dn: f64::NAN,
                        magnitude: f64::NAN,
                        snr: f64::NAN,
                        pixel_count: d.pixel_count as u32,
                        flags: d.flags,
                    },
                }
            })
            .collect();
        Ok(StarObservations {
            header: header.clone(),
            algorithm: self.detection.algorithm.name().to_string(),
            background_dn: median(&bg.level_dn),
            noise_dn: median(&bg.sigma_dn),
            frames_dropped: self.frames_dropped,
            processing_time_ms: t0.elapsed().as_secs_f64() * 1e3,
            stars,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sky_simulator::{SkySimulator, SkySimulatorConfig};
    use sextant_core::attitude::Attitude;
    use sextant_core::catalog::default_synthetic_catalog;
    use sextant_msgs::builtin_interfaces::Time;

    fn frame() -> crate::sky_simulator::SimFrame {
        let mut sim = SkySimulator::new(SkySimulatorConfig::default(), default_synthetic_catalog().unwrap()).unwrap();
        sim.render(Time { sec: 1, nanosec: 0 }, &Attitude::from_ra_dec_roll_deg(40.0, 20.0, 0.0).unwrap(), [0.0; 3])
            .unwrap()
    }

    #[test]
    fn finds_the_true_stars_and_switches_algorithm() {
        let f = frame();
        let mut c = Centroider::new(&CentroiderConfig::default()).unwrap();
        let obs = c.process(&f.image).unwrap();
        assert_eq!(obs.algorithm, "gauss_fit");
        assert_eq!(obs.header, f.image.header);
        let clean: Vec<_> = obs.stars.iter().filter(|s| s.flags == 0).collect();
        let bright: Vec<_> = f.truth.stars.iter().filter(|t| t.magnitude < 5.0).collect();
        assert!(!bright.is_empty());
        for t in &bright {
            let best = clean.iter().map(|s| (s.u_px - t.u_px).hypot(s.v_px - t.v_px)).fold(f64::INFINITY, f64::min);
            assert!(best < 0.5, "{t:?} nearest detection {best} px");
        }
        c.set_algorithm(AlgorithmId::Iwcog);
        assert_eq!(c.process(&f.image).unwrap().algorithm, "iwcog");
        // One parser for every algorithm name (the core's); its error lists the valid names.
        let e = "nope".parse::<AlgorithmId>().unwrap_err().to_string();
        assert!(e.contains("unknown algorithm 'nope'; valid names: cog_threshold, cog, iwcog"), "{e}");
    }

    #[test]
    fn bad_images_are_errors_and_empty_frames_have_no_stars() {
        let f = frame();
        let c = Centroider::new(&CentroiderConfig::default()).unwrap();
        let mut small = f.image.clone();
        small.width = 512;
        small.step = 1024;
        small.data.truncate(512 * 2 * 1024);
        assert!(c.process(&small).unwrap_err().to_string().contains("the camera 1024x1024"));
        let mut flat = f.image.clone();
        flat.data.iter_mut().for_each(|b| *b = 0);
        assert!(c.process(&flat).unwrap().stars.is_empty());
        let mut sat = f.image.clone();
        sat.data.chunks_exact_mut(2).for_each(|p| p.copy_from_slice(&1023u16.to_le_bytes()));
        assert!(c.process(&sat).unwrap().stars.iter().all(|s| s.flags != 0));
        assert!(Centroider::new(&CentroiderConfig { algorithm: "x".into(), ..Default::default() }).is_err());
    }

    /// A camera file replaces the model; a missing or malformed one is a clear error.
    #[test]
    fn a_camera_file_sets_the_model() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("camera.toml");
        std::fs::write(
            &file,
            "[camera]\nwidth_px = 640\nheight_px = 480\n[psf]\nsigma_px = 1.2\n[sensor]\nadc_bits = 8\n",
        )
        .unwrap();
        let c = Centroider::new(&CentroiderConfig { camera_file: Some(file.clone()), ..Default::default() }).unwrap();
        assert_eq!((c.model.camera.width_px, c.model.psf.sigma_px, c.model.sensor.adc_bits), (640, 1.2, 8));
        let e = Centroider::new(&CentroiderConfig {
            camera_file: Some(dir.path().join("none.toml")),
            ..Default::default()
        })
        .err()
        .unwrap();
        assert!(format!("{e:#}").contains("none.toml"), "{e:#}");
        std::fs::write(&file, "[camera]\nwidth = 640\n").unwrap();
        let e = Centroider::new(&CentroiderConfig { camera_file: Some(file), ..Default::default() }).err().unwrap();
        assert!(format!("{e:#}").contains("unknown field `width`"), "{e:#}");
    }
}
