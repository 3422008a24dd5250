//! The offline chain over a recorded bag: the frames read back with their truth, camera and the
//! live scores recorded beside them ([`Recording::load`]), then every selected algorithm through
//! detection, centroiding, identification and attitude without DDS ([`run`]), scored against the
//! truth as the live evaluator scores them. `sextant eval` is this plus reporting.
//!
//! Frames are centroided in parallel (batches of frames over the worker threads; results land by
//! frame index, so they do not depend on the thread count); identification then runs frame by
//! frame per algorithm, tracking as the live estimator does.

use crate::centroider::{Centroider, CentroiderConfig};
use crate::convert::camera_from_info;
use crate::estimator::{Estimator, EstimatorConfig};
use crate::evaluator::{attitude_error, centroid_error, EvaluatorConfig};
use anyhow::{bail, Context, Result};
use sextant_bag::{cdr, read_bag, BagMessage, Flow, ReadReport};
use sextant_core::catalog::Catalog;
use sextant_core::instrument::InstrumentModel;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_msgs::nav_msgs::Odometry;
use sextant_msgs::sensor_msgs::{CameraInfo, Image};
use sextant_msgs::sextant::{AttitudeError, AttitudeSolution, CentroidError, SkyTruth, StarObservations};
use sextant_msgs::RosMessage;
use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

/// A bag read back for evaluation.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// The frames of one image topic, by stamp, each stamp once.
    pub images: Vec<Image>,
    /// Truth by stamp (ns).
    pub truth: HashMap<i64, SkyTruth>,
    /// The first camera_info.
    pub camera: Option<CameraInfo>,
    /// Live star-list scores by (algorithm, stamp ns).
    pub live_centroid: HashMap<(String, i64), CentroidError>,
    /// Live attitude scores by (algorithm, stamp ns).
    pub live_attitude: HashMap<(String, i64), AttitudeError>,
    /// The image topic the frames came from.
    pub image_topic: String,
    /// What the bag reader recovered and what was damaged.
    pub read: ReadReport,
    /// Messages of known types that did not decode (skipped).
    pub undecodable: u64,
    /// Images on other topics than `image_topic` (left out).
    pub other_images: u64,
    /// Orbit states (`orbit/odometry`, `nav_msgs/Odometry`) by stamp: replayed to an estimator
    /// whose environment has `orbit.kind = "external"`, as the live one took them.
    pub odometry: Vec<Odometry>,
}

impl Recording {
    /// Read `path`: the images of `image_topic` (default: the first image topic met), truth,
    /// camera and live scores. `tick` is called once per message (a progress spinner). Errors
    /// when the file cannot be read at all or holds no image; damage is reported in `read`.
    pub fn load(path: &Path, image_topic: Option<&str>, tick: &dyn Fn()) -> Result<Recording> {
        let mut bag = Recording::default();
        let read = read_bag(path, |m: BagMessage| {
            tick();
            let is = |t: &str| m.schema_name == t || m.schema_name == t.replace("/msg/", "/");
            if is(&<Image as RosMessage>::ros_name()) {
                let wanted = match image_topic {
                    Some(t) => m.topic == t,
                    None => bag.image_topic.is_empty() || bag.image_topic == m.topic,
                };
                if !wanted {
                    bag.other_images += 1;
                    return Flow::Continue;
                }
                match cdr::decode::<Image>(&m.data) {
                    Ok(img) => {
                        bag.image_topic = m.topic.clone();
                        bag.images.push(img);
                    }
                    Err(_) => bag.undecodable += 1,
                }
            } else if is(&<SkyTruth as RosMessage>::ros_name()) {
                match cdr::decode::<SkyTruth>(&m.data) {
                    Ok(t) => {
                        bag.truth.insert(t.header.stamp.as_nanos(), t);
                    }
                    Err(_) => bag.undecodable += 1,
                }
            } else if is(&<Odometry as RosMessage>::ros_name()) {
                match cdr::decode::<Odometry>(&m.data) {
                    Ok(o) => bag.odometry.push(o),
                    Err(_) => bag.undecodable += 1,
                }
            } else if is(&<CameraInfo as RosMessage>::ros_name()) && bag.camera.is_none() {
                bag.camera = cdr::decode::<CameraInfo>(&m.data).ok();
            } else if is(&<CentroidError as RosMessage>::ros_name()) {
                if let Ok(c) = cdr::decode::<CentroidError>(&m.data) {
                    bag.live_centroid.insert((c.algorithm.clone(), c.header.stamp.as_nanos()), c);
                }
            } else if is(&<AttitudeError as RosMessage>::ros_name()) {
                if let Ok(a) = cdr::decode::<AttitudeError>(&m.data) {
                    bag.live_attitude.insert((a.algorithm.clone(), a.header.stamp.as_nanos()), a);
                }
            }
            Flow::Continue
        })
        .with_context(|| format!("reading {}", path.display()))?;
        bag.read = read;
        if bag.images.is_empty() {
            bail!(
                "{}: no sensor_msgs/msg/Image frames{}",
                path.display(),
                image_topic.map(|t| format!(" on {t}")).unwrap_or_default()
            );
        }
        bag.images.sort_by_key(|i| i.header.stamp.as_nanos());
        bag.images.dedup_by_key(|i| i.header.stamp.as_nanos());
        bag.odometry.sort_by_key(|o| o.header.stamp.as_nanos());
        Ok(bag)
    }

    /// Whether the bag has truth to score against.
    pub fn has_truth(&self) -> bool {
        !self.truth.is_empty()
    }

    /// The truth of a frame.
    pub fn truth_at(&self, stars: &StarObservations) -> Option<&SkyTruth> {
        self.truth.get(&stars.header.stamp.as_nanos())
    }

    /// The instrument the frames were taken with: the default one with the bag's camera_info, or
    /// (with a note to show the user) at the first image's size when the bag has none.
    pub fn instrument(&self) -> Result<(InstrumentModel, Option<String>)> {
        let mut model = InstrumentModel::default();
        match &self.camera {
            Some(info) => {
                model.camera = camera_from_info(info, &model.camera).context("the bag's camera_info")?;
                Ok((model, None))
            }
            None => {
                let img = &self.images[0];
                let note = format!(
                    "no camera_info in the bag: assuming the default camera ({} mm, {} µm pixels) at {}x{}",
                    model.camera.focal_length_mm, model.camera.pixel_pitch_um, img.width, img.height
                );
                model.camera.width_px = img.width;
                model.camera.height_px = img.height;
                model.camera.principal_point_px = None;
                Ok((model, Some(note)))
            }
        }
    }
}

/// One frame of one algorithm.
#[derive(Clone, Debug)]
pub struct FrameResult {
    /// The star list.
    pub stars: StarObservations,
    /// Centroiding time, ms.
    pub centroid_ms: f64,
    /// Identification + solve time, ms.
    pub solve_ms: f64,
    /// Star-list score (with truth).
    pub centroid: Option<CentroidError>,
    /// Attitude score (with truth).
    pub attitude: Option<AttitudeError>,
    /// The solution.
    pub solution: AttitudeSolution,
}

impl FrameResult {
    /// Solved.
    pub fn valid(&self) -> bool {
        self.solution.valid
    }
}

/// What [`run`] produced: `results[algorithm][frame]`, `None` where the centroider refused the
/// frame, with the first refusals' reasons.
#[derive(Clone, Debug, Default)]
pub struct Replay {
    /// Per algorithm, per frame.
    pub results: Vec<Vec<Option<FrameResult>>>,
    /// Frame/algorithm pairs refused.
    pub refused: u64,
    /// The first few refusals: `(frame, algorithm, reason)`.
    pub first_refusals: Vec<(usize, AlgorithmId, String)>,
}

/// Refusals whose reasons are kept.
const REFUSALS_KEPT: usize = 5;

/// Run every algorithm of `algorithms` over the recording's frames on `threads` threads,
/// identifying with `catalog` (the estimator given `environment`: its aberration correction and
/// exclusion cones, as live; with an external orbit, the bag's odometry up to each frame's stamp)
/// and scoring against the truth. `frame_done` is called once per
/// centroided frame (from the worker threads).
pub fn run(
    rec: &Recording,
    algorithms: &[AlgorithmId],
    instrument: &InstrumentModel,
    catalog: &Catalog,
    environment: &crate::environment::EnvironmentConfig,
    threads: usize,
    frame_done: &(dyn Fn() + Sync),
) -> Result<Replay> {
    let centroiders: Vec<Centroider> = algorithms
        .iter()
        .map(|alg| {
            Centroider::new(&CentroiderConfig {
                algorithm: alg.name().to_string(),
                model: *instrument,
                use_camera_info: false,
                ..Default::default()
            })
        })
        .collect::<Result<_>>()?;
    let raw = centroid_frames(&rec.images, &centroiders, threads, frame_done);
    let ecfg = EvaluatorConfig::default();
    let n = rec.images.len();
    let mut out = Replay { results: vec![Vec::with_capacity(n); algorithms.len()], ..Default::default() };
    for (ai, alg) in algorithms.iter().enumerate() {
        let mut est = Estimator::new(
            EstimatorConfig {
                camera: instrument.camera,
                use_camera_info: false,
                environment: environment.clone(),
                ..Default::default()
            },
            catalog.clone(),
        )?;
        let external =
            environment.enabled && matches!(environment.orbit, sextant_core::orbit::OrbitConfig::External { .. });
        let mut next_odometry = 0;
        for (fi, per_alg) in raw.iter().enumerate() {
            match &per_alg[ai] {
                Ok((stars, centroid_ms)) => {
                    while external
                        && next_odometry < rec.odometry.len()
                        && rec.odometry[next_odometry].header.stamp.as_nanos() <= stars.header.stamp.as_nanos()
                    {
                        // A state the live estimator refused is refused here too (and says so in
                        // the solution's reason when no state is left near the frame).
                        let _ = est.set_odometry(&rec.odometry[next_odometry]);
                        next_odometry += 1;
                    }
                    let t0 = Instant::now();
                    let solution = est.process(stars);
                    let solve_ms = t0.elapsed().as_secs_f64() * 1e3;
                    let truth = rec.truth_at(stars);
                    out.results[ai].push(Some(FrameResult {
                        centroid: truth.map(|t| centroid_error(t, stars, &ecfg)),
                        attitude: truth.and_then(|t| attitude_error(t, stars, &solution, &ecfg).ok()),
                        stars: stars.clone(),
                        centroid_ms: *centroid_ms,
                        solve_ms,
                        solution,
                    }));
                }
                Err(e) => {
                    out.refused += 1;
                    if out.first_refusals.len() < REFUSALS_KEPT {
                        out.first_refusals.push((fi, *alg, format!("{e:#}")));
                    }
                    out.results[ai].push(None);
                }
            }
        }
    }
    Ok(out)
}

type Centroided = Result<(StarObservations, f64)>;

/// `out[frame][algorithm]`: each frame through every centroider, frames split over the threads.
fn centroid_frames(
    images: &[Image],
    centroiders: &[Centroider],
    threads: usize,
    frame_done: &(dyn Fn() + Sync),
) -> Vec<Vec<Centroided>> {
    let mut out: Vec<Vec<Centroided>> = (0..images.len()).map(|_| Vec::new()).collect();
    let chunk = images.len().div_ceil(threads.max(1)).max(1);
    std::thread::scope(|s| {
        for (imgs, slots) in images.chunks(chunk).zip(out.chunks_mut(chunk)) {
            s.spawn(move || {
                for (img, slot) in imgs.iter().zip(slots.iter_mut()) {
                    for c in centroiders {
                        let t0 = Instant::now();
                        let r = c.process(img).map(|o| (o, t0.elapsed().as_secs_f64() * 1e3));
                        slot.push(r);
                    }
                    frame_done();
                }
            });
        }
    });
    out
}

/// A run of consecutive frames (in stamp order) whose truth puts the boresight inside an
/// exclusion cone: `SkyTruth.excluded_by`.
#[derive(Clone, Debug, PartialEq)]
pub struct BlindInterval {
    /// First and last frame's stamp, s.
    pub from_s: f64,
    /// Last frame's stamp, s.
    pub to_s: f64,
    /// Frames in it.
    pub frames: usize,
    /// The bodies named, in order of first appearance (`sun`, `earth`, `moon`).
    pub bodies: Vec<String>,
}

impl Recording {
    /// The recording's blind intervals, from the truth of its frames (empty without truth or
    /// without an environment in the simulator).
    pub fn blind_intervals(&self) -> Vec<BlindInterval> {
        let mut stamps: Vec<i64> = self.truth.keys().copied().collect();
        stamps.sort_unstable();
        let mut out: Vec<BlindInterval> = Vec::new();
        let mut open = false;
        for ns in stamps {
            let t = &self.truth[&ns];
            let s = ns as f64 * 1e-9;
            if t.excluded_by.is_empty() {
                open = false;
                continue;
            }
            match out.last_mut() {
                Some(b) if open => {
                    b.to_s = s;
                    b.frames += 1;
                    if !b.bodies.contains(&t.excluded_by) {
                        b.bodies.push(t.excluded_by.clone());
                    }
                }
                _ => out.push(BlindInterval { from_s: s, to_s: s, frames: 1, bodies: vec![t.excluded_by.clone()] }),
            }
            open = true;
        }
        out
    }
}
