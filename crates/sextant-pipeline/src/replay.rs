//! The offline chain over a recorded bag: the frames read back with their truth, camera and the
//! live scores recorded beside them ([`Recording::load`]), then every selected algorithm through
//! detection, centroiding, identification and attitude without DDS ([`run`]), scored against the
//! truth as the live evaluator scores them. `sextant eval` is this plus reporting.
//!
//! The bag is read twice and nothing grows with its length: the first pass ([`Recording::load`])
//! keeps the frames' stamps, the truth without its star lists, the camera, odometry and live
//! scores; the second ([`run`]) streams the frames with their full truth through a window of
//! frames centroided in parallel (results land by frame index, so they do not depend on the
//! thread count); identification then runs frame by frame per algorithm, tracking as the live
//! estimator does, and each frame goes to a sink and is dropped.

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

/// One frame of the bag's image topic, as the first pass saw it (its pixels are read again by
/// [`run`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameIndex {
    /// The image's stamp, ns.
    pub stamp_ns: i64,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

/// A bag scanned for evaluation: everything but the pixels and the truth's star lists, so its
/// size does not grow with the frames' content ([`Recording::load`]); [`run`] streams the frames
/// and their full truth in a second pass.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// The bag.
    pub path: std::path::PathBuf,
    /// The frames of one image topic, by stamp, each stamp once.
    pub frames: Vec<FrameIndex>,
    /// Truth by stamp (ns), **without its star lists** (`stars` empty): attitudes, environment
    /// angles, exclusions. The frames' full truth comes with them in [`run`].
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

fn is_type(m: &BagMessage, name: &str) -> bool {
    m.schema_name == name || m.schema_name == name.replace("/msg/", "/")
}

impl Recording {
    /// Scan `path`: the frames of `image_topic` (default: the first image topic met), truth
    /// without star lists, camera, odometry and live scores. `tick` is called once per message (a
    /// progress spinner). Errors when the file cannot be read at all or holds no image; damage is
    /// reported in `read`.
    pub fn load(path: &Path, image_topic: Option<&str>, tick: &dyn Fn()) -> Result<Recording> {
        let mut bag = Recording { path: path.to_path_buf(), ..Default::default() };
        let read = read_bag(path, |m: BagMessage| {
            tick();
            if is_type(&m, &<Image as RosMessage>::ros_name()) {
                let wanted = match image_topic {
                    Some(t) => m.topic == t,
                    None => bag.image_topic.is_empty() || bag.image_topic == m.topic,
                };
                if !wanted {
                    bag.other_images += 1;
                    return Flow::Continue;
                }
                // The whole message must decode (as the second pass will decode it); only its
                // head is kept.
                match cdr::decode::<Image>(&m.data) {
                    Ok(img) => {
                        bag.image_topic = m.topic.clone();
                        bag.frames.push(FrameIndex {
                            stamp_ns: img.header.stamp.as_nanos(),
                            width: img.width,
                            height: img.height,
                        });
                    }
                    Err(_) => bag.undecodable += 1,
                }
            } else if is_type(&m, &<SkyTruth as RosMessage>::ros_name()) {
                match cdr::decode::<SkyTruth>(&m.data) {
                    Ok(mut t) => {
                        t.stars = Vec::new();
                        bag.truth.insert(t.header.stamp.as_nanos(), t);
                    }
                    Err(_) => bag.undecodable += 1,
                }
            } else if is_type(&m, &<Odometry as RosMessage>::ros_name()) {
                match cdr::decode::<Odometry>(&m.data) {
                    Ok(o) => bag.odometry.push(o),
                    Err(_) => bag.undecodable += 1,
                }
            } else if is_type(&m, &<CameraInfo as RosMessage>::ros_name()) && bag.camera.is_none() {
                bag.camera = cdr::decode::<CameraInfo>(&m.data).ok();
            } else if is_type(&m, &<CentroidError as RosMessage>::ros_name()) {
                if let Ok(c) = cdr::decode::<CentroidError>(&m.data) {
                    bag.live_centroid.insert((c.algorithm.clone(), c.header.stamp.as_nanos()), c);
                }
            } else if is_type(&m, &<AttitudeError as RosMessage>::ros_name()) {
                if let Ok(a) = cdr::decode::<AttitudeError>(&m.data) {
                    bag.live_attitude.insert((a.algorithm.clone(), a.header.stamp.as_nanos()), a);
                }
            }
            Flow::Continue
        })
        .with_context(|| format!("reading {}", path.display()))?;
        bag.read = read;
        if bag.frames.is_empty() {
            // Say why, where the reader knows: a damaged file or undecodable images are not an
            // empty bag.
            let mut why = Vec::new();
            if !bag.read.problems.is_empty() {
                why.push(format!("the file is damaged ({}): {}", bag.read.summary(), bag.read.problems.join("; ")));
            }
            if bag.undecodable > 0 {
                why.push(format!("{} message(s) of a known type could not be decoded", bag.undecodable));
            }
            bail!(
                "{}: no sensor_msgs/msg/Image frames{}{}",
                path.display(),
                image_topic.map(|t| format!(" on {t}")).unwrap_or_default(),
                if why.is_empty() { String::new() } else { format!(": {}", why.join("; ")) }
            );
        }
        bag.frames.sort_by_key(|f| f.stamp_ns);
        bag.frames.dedup_by_key(|f| f.stamp_ns);
        bag.odometry.sort_by_key(|o| o.header.stamp.as_nanos());
        Ok(bag)
    }

    /// Whether the bag has truth to score against.
    pub fn has_truth(&self) -> bool {
        !self.truth.is_empty()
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
                let f = self.frames.first().ok_or_else(|| anyhow::anyhow!("the recording has no frame"))?;
                let note = format!(
                    "no camera_info in the bag: assuming the default camera ({} mm, {} µm pixels) at {}x{}",
                    model.camera.focal_length_mm, model.camera.pixel_pitch_um, f.width, f.height
                );
                model.camera.width_px = f.width;
                model.camera.height_px = f.height;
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

/// One frame replayed: its image and full truth, and every algorithm's result (`None` where the
/// centroider refused the frame). Handed to [`run`]'s sink in stamp order, then dropped.
#[derive(Clone, Debug)]
pub struct ReplayedFrame {
    /// Index in stamp order.
    pub index: usize,
    /// The image.
    pub image: std::sync::Arc<Image>,
    /// Its truth, star list included.
    pub truth: Option<SkyTruth>,
    /// Per algorithm.
    pub results: Vec<Option<FrameResult>>,
}

/// What [`run`] counted beside the frames.
#[derive(Clone, Debug, Default)]
pub struct Replay {
    /// Frames replayed.
    pub frames: usize,
    /// Frame/algorithm pairs refused.
    pub refused: u64,
    /// The first few refusals: `(frame, algorithm, reason)`.
    pub first_refusals: Vec<(usize, AlgorithmId, String)>,
}

/// Refusals whose reasons are kept.
const REFUSALS_KEPT: usize = 5;

/// Frames centroided at once, per thread: the window of frames in flight (and in memory).
const FRAMES_IN_FLIGHT_PER_THREAD: usize = 8;

/// The per-algorithm state of a replay: estimators that track across frames.
struct Chains<'a> {
    rec: &'a Recording,
    algorithms: &'a [AlgorithmId],
    estimators: Vec<Estimator>,
    next_odometry: Vec<usize>,
    external: bool,
    out: Replay,
}

type Centroided = Result<(StarObservations, f64)>;

impl Chains<'_> {
    /// One centroided frame through every algorithm's estimator (each tracks its own frames, in
    /// stamp order), scored; then to `sink`.
    fn finish_frame(
        &mut self,
        image: std::sync::Arc<Image>,
        truth: Option<SkyTruth>,
        raw: Vec<Centroided>,
        sink: &mut dyn FnMut(ReplayedFrame) -> Result<()>,
    ) -> Result<()> {
        let ecfg = EvaluatorConfig::default();
        let fi = self.out.frames;
        let mut results = Vec::with_capacity(self.algorithms.len());
        for (ai, r) in raw.into_iter().enumerate() {
            match r {
                Ok((stars, centroid_ms)) => {
                    let est = &mut self.estimators[ai];
                    let next = &mut self.next_odometry[ai];
                    while self.external
                        && *next < self.rec.odometry.len()
                        && self.rec.odometry[*next].header.stamp.as_nanos() <= stars.header.stamp.as_nanos()
                    {
                        // A state the live estimator refused is refused here too (and says so in
                        // the solution's reason when no state is left near the frame).
                        let _ = est.set_odometry(&self.rec.odometry[*next]);
                        *next += 1;
                    }
                    let t0 = Instant::now();
                    let solution = est.process(&stars);
                    let solve_ms = t0.elapsed().as_secs_f64() * 1e3;
                    results.push(Some(FrameResult {
                        centroid: truth.as_ref().map(|t| centroid_error(t, &stars, &ecfg)),
                        attitude: truth.as_ref().and_then(|t| attitude_error(t, &stars, &solution).ok()),
                        stars,
                        centroid_ms,
                        solve_ms,
                        solution,
                    }));
                }
                Err(e) => {
                    self.out.refused += 1;
                    if self.out.first_refusals.len() < REFUSALS_KEPT {
                        self.out.first_refusals.push((fi, self.algorithms[ai], format!("{e:#}")));
                    }
                    results.push(None);
                }
            }
        }
        self.out.frames += 1;
        sink(ReplayedFrame { index: fi, image, truth, results })
    }
}

/// Run every algorithm of `algorithms` over the recording's frames on `threads` threads,
/// identifying with `catalog` (the estimator given `environment`: its aberration correction and
/// exclusion cones, as live; with an external orbit, the bag's odometry up to each frame's stamp)
/// and scoring against the truth. The frames are read a second time from the bag and streamed
/// through a pipeline: a reader thread decodes them (joined with their full truth by stamp),
/// `threads` workers centroid up to `threads × 8` frames in flight with every algorithm, and
/// this thread runs each frame through every algorithm's estimator in stamp order and hands it
/// to `sink` with its image and truth. Memory is the frames in flight (plus frames the bag holds
/// out of stamp order), whatever the bag's length; the results do not depend on `threads`.
/// `frame_done` is called once per centroided frame (from the worker threads).
#[allow(clippy::too_many_arguments)]
pub fn run(
    rec: &Recording,
    algorithms: &[AlgorithmId],
    instrument: &InstrumentModel,
    catalog: &Catalog,
    environment: &crate::environment::EnvironmentConfig,
    threads: usize,
    frame_done: &(dyn Fn() + Sync),
    sink: &mut dyn FnMut(ReplayedFrame) -> Result<()>,
) -> Result<Replay> {
    use std::sync::{mpsc, Arc, Mutex};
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
    let estimators = algorithms
        .iter()
        .map(|_| {
            Estimator::new(
                EstimatorConfig {
                    camera: instrument.camera,
                    use_camera_info: false,
                    environment: environment.clone(),
                    ..Default::default()
                },
                catalog.clone(),
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let external =
        environment.enabled && matches!(environment.orbit, sextant_core::world::orbit::OrbitConfig::External { .. });
    let mut chains = Chains {
        rec,
        algorithms,
        estimators,
        next_odometry: vec![0; algorithms.len()],
        external,
        out: Replay::default(),
    };
    let threads = threads.max(1);
    let window = threads * FRAMES_IN_FLIGHT_PER_THREAD;
    let (frames_tx, frames_rx) = mpsc::sync_channel::<(Image, Option<SkyTruth>)>(window);
    let (jobs_tx, jobs_rx) = mpsc::channel::<(u64, Arc<Image>)>();
    let jobs_rx = Mutex::new(jobs_rx);
    let (done_tx, done_rx) = mpsc::channel::<(u64, Vec<Centroided>)>();
    std::thread::scope(|s| -> Result<Replay> {
        let reader = s.spawn(move || stream_frames(rec, &mut |f| frames_tx.send(f).is_ok()));
        for _ in 0..threads {
            let done_tx = done_tx.clone();
            let (jobs_rx, centroiders) = (&jobs_rx, &centroiders);
            s.spawn(move || loop {
                let job = match jobs_rx.lock() {
                    Ok(rx) => rx.recv(),
                    Err(_) => break,
                };
                let Ok((seq, img)) = job else { break };
                let mut r = Vec::with_capacity(centroiders.len());
                for c in centroiders {
                    let t0 = Instant::now();
                    r.push(c.process(&img).map(|o| (o, t0.elapsed().as_secs_f64() * 1e3)));
                }
                drop(img);
                frame_done();
                if done_tx.send((seq, r)).is_err() {
                    break;
                }
            });
        }
        drop(done_tx);
        // Frames in flight, oldest first, and the centroided ones not yet taken.
        let mut inflight: std::collections::VecDeque<(u64, Arc<Image>, Option<SkyTruth>)> =
            std::collections::VecDeque::new();
        let mut ready: HashMap<u64, Vec<Centroided>> = HashMap::new();
        let mut seq = 0u64;
        let mut reading = true;
        let result = (|| -> Result<()> {
            loop {
                while reading && inflight.len() < window {
                    match frames_rx.recv() {
                        Ok((img, truth)) => {
                            let img = Arc::new(img);
                            jobs_tx
                                .send((seq, img.clone()))
                                .map_err(|_| anyhow::anyhow!("the centroiding workers stopped"))?;
                            inflight.push_back((seq, img, truth));
                            seq += 1;
                        }
                        Err(_) => reading = false,
                    }
                }
                let Some((oldest, _, _)) = inflight.front() else { return Ok(()) };
                let oldest = *oldest;
                while !ready.contains_key(&oldest) {
                    let (k, r) = done_rx.recv().map_err(|_| anyhow::anyhow!("a centroiding worker panicked"))?;
                    ready.insert(k, r);
                }
                let raw = ready.remove(&oldest).unwrap_or_default();
                if let Some((_, img, truth)) = inflight.pop_front() {
                    chains.finish_frame(img, truth, raw, sink)?;
                }
            }
        })();
        // Closing the queues ends the workers and the reader (whose send then fails).
        drop(jobs_tx);
        drop(frames_rx);
        let read = reader.join().map_err(|_| anyhow::anyhow!("the bag reader thread panicked"))?;
        result?;
        read?;
        Ok(std::mem::take(&mut chains.out))
    })
}

/// The second pass of [`run`]: `rec`'s frames with their full truth, in stamp order, to `take`,
/// until the bag ends or `take` returns false.
fn stream_frames(rec: &Recording, take: &mut dyn FnMut((Image, Option<SkyTruth>)) -> bool) -> Result<()> {
    let wanted: HashMap<i64, usize> = rec.frames.iter().enumerate().map(|(i, f)| (f.stamp_ns, i)).collect();
    let mut images: HashMap<usize, Image> = HashMap::new();
    let mut truths: HashMap<usize, SkyTruth> = HashMap::new();
    let mut next = 0usize;
    let mut gone = false;
    read_bag(&rec.path, |m: BagMessage| {
        if is_type(&m, &<Image as RosMessage>::ros_name()) && m.topic == rec.image_topic {
            if let Ok(img) = cdr::decode::<Image>(&m.data) {
                if let Some(&i) = wanted.get(&img.header.stamp.as_nanos()) {
                    // The first image of a stamp, as the scan kept it.
                    if i >= next {
                        images.entry(i).or_insert(img);
                    }
                }
            }
        } else if is_type(&m, &<SkyTruth as RosMessage>::ros_name()) {
            if let Ok(t) = cdr::decode::<SkyTruth>(&m.data) {
                if let Some(&i) = wanted.get(&t.header.stamp.as_nanos()) {
                    if i >= next {
                        // The last truth of a stamp, as the scan's map kept it.
                        truths.insert(i, t);
                    }
                }
            }
        } else {
            return Flow::Continue;
        }
        // Release every frame whose image and (if the bag has it) truth are in.
        while next < rec.frames.len() && images.contains_key(&next) {
            if rec.truth.contains_key(&rec.frames[next].stamp_ns) && !truths.contains_key(&next) {
                break;
            }
            let Some(img) = images.remove(&next) else { break };
            if !take((img, truths.remove(&next))) {
                gone = true;
                return Flow::Stop;
            }
            next += 1;
        }
        Flow::Continue
    })
    .with_context(|| format!("reading {} again", rec.path.display()))?;
    // What is left: frames whose truth never came (or came before a damaged stretch), in order.
    while !gone && next < rec.frames.len() {
        if let Some(img) = images.remove(&next) {
            if !take((img, truths.remove(&next))) {
                break;
            }
        }
        next += 1;
    }
    Ok(())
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

/// Write a bag of `frames` frames the sky simulator renders (`cfg`, `catalog`) for a slew from
/// `start` at `rate_sensor_rad_s`, 10 Hz: `/star_tracker/image`, `/star_tracker/camera_info`
/// and `/star_tracker/truth` as the graph records them. What `sextant eval` reads; the examples
/// and the streaming tests make their bags with it.
pub fn write_simulated_bag(
    path: &Path,
    frames: u32,
    cfg: crate::sky_simulator::SkySimulatorConfig,
    catalog: Catalog,
    start: &sextant_core::attitude::Attitude,
    rate_sensor_rad_s: [f64; 3],
) -> Result<()> {
    use sextant_bag::{BagWriter, Qos, WriterOptions};
    use sextant_core::measure::identify::propagate;
    use sextant_msgs::builtin_interfaces::Time;
    let mut sim = crate::sky_simulator::SkySimulator::new(cfg, catalog)?;
    let mut w =
        BagWriter::create(path, &WriterOptions::default()).with_context(|| format!("creating {}", path.display()))?;
    let qos = Qos { reliable: true, transient_local: false, depth: 10 };
    for k in 0..frames {
        let t_s = 1.0 + f64::from(k) * 0.1;
        let att = propagate(start, rate_sensor_rad_s, t_s - 1.0);
        let stamp = Time::from_secs_f64(t_s).ok_or_else(|| anyhow::anyhow!("stamp {t_s} s"))?;
        let f = sim.render(stamp, &att, rate_sensor_rad_s)?;
        let ns = (t_s * 1e9).round() as u64;
        w.write("/star_tracker/truth", qos, ns, &f.truth)?;
        if k == 0 {
            w.write("/star_tracker/camera_info", qos, ns, &f.camera_info)?;
        }
        w.write("/star_tracker/image", qos, ns + 1, &f.image)?;
    }
    w.finish()?;
    Ok(())
}
