//! The offline chain over a recorded bag: the frames read back with their truth, camera and the
//! live scores recorded beside them ([`Recording::load`]), then every selected algorithm through
//! the live graph's frame chain ([`crate::chain::Chain`]: detection, centroiding, identification,
//! tracking and attitude, each solution fed back to the centroider, the recorded gyro and orbit
//! states replayed) without DDS ([`run`]), scored against the truth as the live evaluator scores
//! them. `sextant eval` is this plus reporting.
//!
//! The bag is read twice and nothing grows with its length but the small per-sample messages
//! (odometry, imu): the first pass ([`Recording::load`]) keeps the frames' stamps, the truth
//! without its star lists, the camera, odometry, gyro samples and live scores; the second
//! ([`run`]) streams the frames with their full truth in blocks, centroided ahead on the shared
//! work queue and then run through each algorithm's chain in stamp order, so the answer is the
//! one-frame-at-a-time chain's whatever the thread count; each frame goes to a sink and is
//! dropped.

use crate::centroider::{Centroider, CentroiderConfig};
use crate::chain::Chain;
use crate::convert::camera_from_info;
use crate::estimator::{Estimator, EstimatorConfig};
use crate::evaluator::{attitude_error, centroid_error, EvaluatorConfig};
use anyhow::{bail, Context, Result};
use sextant_bag::{cdr, read_bag, BagMessage, Flow, ReadReport};
use sextant_core::catalog::Catalog;
use sextant_core::instrument::InstrumentModel;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::measure::streak::Motion;
use sextant_core::parallel::map_items;
use sextant_msgs::nav_msgs::Odometry;
use sextant_msgs::sensor_msgs::{CameraInfo, Image, Imu};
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
    /// Gyro samples (`imu`, `sensor_msgs/Imu`) by stamp: replayed to both halves of every
    /// algorithm's chain, each sample before the first frame stamped at or after it.
    pub imu: Vec<Imu>,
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
            } else if is_type(&m, &<Imu as RosMessage>::ros_name()) {
                match cdr::decode::<Imu>(&m.data) {
                    Ok(i) => bag.imu.push(i),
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
        bag.imu.sort_by_key(|i| i.header.stamp.as_nanos());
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

/// Frames read and centroided at once, per thread: a block of frames in flight (and in memory).
const FRAMES_IN_FLIGHT_PER_THREAD: usize = 8;

/// One algorithm's chain over the replay: the centroider and estimator of the live graph
/// ([`Chain`]), each solution fed back to the centroider, and how far the bag's odometry and gyro
/// samples have been handed to it.
struct Replayed {
    chain: Chain,
    next_odometry: usize,
    next_imu: usize,
    /// Whether this chain's frames after a block's first are centroided ahead (see [`run`]):
    /// off while most of them had to be measured again.
    ahead: bool,
}

/// A frame centroided (star list, ms), or why the centroider refused it.
type Centroided = Result<(StarObservations, f64)>;

/// What one chain made of one frame of a block: its star list (ms) and solution (ms), or why the
/// centroider refused the frame.
type ChainOutput = Result<(StarObservations, f64, AttitudeSolution, f64)>;

/// Hand `to` the gyro samples of `imu` from `*next` on stamped at or before `stamp_ns`. A
/// sample the live node would refuse is refused here too (a log line there, nothing here).
fn feed_imu(imu: &[Imu], next: &mut usize, stamp_ns: i64, to: &mut dyn FnMut(&Imu)) {
    while *next < imu.len() && imu[*next].header.stamp.as_nanos() <= stamp_ns {
        to(&imu[*next]);
        *next += 1;
    }
}

fn centroid(c: &Centroider, img: &Image, motion: Option<Motion>) -> Centroided {
    let t0 = Instant::now();
    c.process_moving(img, motion).map(|o| (o, t0.elapsed().as_secs_f64() * 1e3))
}

/// Run every algorithm of `algorithms` over the recording's frames on `threads` threads,
/// through the frame chain of the live graph ([`Chain`]: the centroider and the estimator,
/// each solution fed back to the centroider for the next frame's smear prediction, the bag's
/// `imu` samples to both and, with an external orbit, its odometry to the estimator, each
/// before the first frame stamped at or after it), identifying with `catalog` (the estimator
/// given `environment`: aberration correction and exclusion cones, as live) and scoring against
/// the truth as the live evaluator scores.
///
/// The frames are read a second time from the bag by a reader thread (joined with their full
/// truth by stamp) and taken in blocks of `threads × 8`. Centroiding waits on the solutions of
/// the frames before it, so a block is centroided ahead on the shared work queue
/// ([`sextant_core::parallel::map_items`]) with the motion each centroider is expected to be
/// given (its state at the block's start, the block's gyro samples up to each frame); then every
/// algorithm runs through the block in stamp order (the algorithms in parallel), and a frame
/// whose motion turned out otherwise (a rate from the solutions of the same block) is measured
/// again with the right one. The answer is therefore the one-frame-at-a-time chain's, whatever
/// `threads`; a chain whose frames mostly had to be measured again (a slew predicted from its own
/// solutions) centroids the next block in order only. Memory is a block of frames (plus frames
/// the bag holds out of stamp order), whatever the bag's length. Each frame goes to `sink` in
/// stamp order with its image and truth, then `frame_done` is called.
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
    use std::sync::{mpsc, Arc};
    let catalog = Arc::new(catalog.clone());
    let mut db = None;
    let mut chains = Vec::with_capacity(algorithms.len());
    for alg in algorithms {
        let centroider = Centroider::new(&CentroiderConfig {
            algorithm: alg.name().to_string(),
            model: *instrument,
            use_camera_info: false,
            ..Default::default()
        })?;
        let cfg = EstimatorConfig {
            camera: instrument.camera,
            use_camera_info: false,
            environment: environment.clone(),
            ..Default::default()
        };
        // One database for every algorithm: they share the camera and the catalog.
        let estimator = Estimator::sharing(cfg, catalog.clone(), db.clone())?;
        db.get_or_insert_with(|| estimator.database().clone());
        chains.push(std::sync::Mutex::new(Replayed {
            chain: Chain::new(centroider, estimator),
            next_odometry: 0,
            next_imu: 0,
            ahead: true,
        }));
    }
    let external =
        environment.enabled && matches!(environment.orbit, sextant_core::world::orbit::OrbitConfig::External { .. });
    let threads = threads.max(1);
    let block = threads * FRAMES_IN_FLIGHT_PER_THREAD;
    let (frames_tx, frames_rx) = mpsc::sync_channel::<(Image, Option<SkyTruth>)>(block);
    let mut out = Replay::default();
    let ecfg = EvaluatorConfig::default();
    std::thread::scope(|s| -> Result<Replay> {
        let reader = s.spawn(move || stream_frames(rec, &mut |f| frames_tx.send(f).is_ok()));
        let result = (|| -> Result<()> {
            loop {
                let mut frames = Vec::with_capacity(block);
                while frames.len() < block {
                    match frames_rx.recv() {
                        Ok(f) => frames.push(f),
                        Err(_) => break,
                    }
                }
                if frames.is_empty() {
                    return Ok(());
                }
                let outputs = run_block(rec, &chains, &frames, external, threads)?;
                let mut outputs: Vec<_> = outputs.into_iter().map(Vec::into_iter).collect();
                for (image, truth) in frames {
                    let fi = out.frames;
                    let mut results = Vec::with_capacity(algorithms.len());
                    for (ai, per_chain) in outputs.iter_mut().enumerate() {
                        let o = per_chain.next().ok_or_else(|| anyhow::anyhow!("a chain lost frame {fi}"))?;
                        match o {
                            Ok((stars, centroid_ms, solution, solve_ms)) => results.push(Some(FrameResult {
                                centroid: truth.as_ref().map(|t| centroid_error(t, &stars, &ecfg)),
                                attitude: truth.as_ref().and_then(|t| attitude_error(t, &stars, &solution).ok()),
                                stars,
                                centroid_ms,
                                solve_ms,
                                solution,
                            })),
                            Err(e) => {
                                out.refused += 1;
                                if out.first_refusals.len() < REFUSALS_KEPT {
                                    out.first_refusals.push((fi, algorithms[ai], format!("{e:#}")));
                                }
                                results.push(None);
                            }
                        }
                    }
                    out.frames += 1;
                    sink(ReplayedFrame { index: fi, image: Arc::new(image), truth, results })?;
                    frame_done();
                }
            }
        })();
        // Closing the queue ends the reader (whose send then fails).
        drop(frames_rx);
        let read = reader.join().map_err(|_| anyhow::anyhow!("the bag reader thread panicked"))?;
        result?;
        read?;
        Ok(std::mem::take(&mut out))
    })
}

fn lock<T>(m: &std::sync::Mutex<T>) -> Result<std::sync::MutexGuard<'_, T>> {
    m.lock().map_err(|_| anyhow::anyhow!("a chain's thread panicked"))
}

/// One block of frames through every chain (see [`run`]): the per-chain outputs, in frame order.
fn run_block(
    rec: &Recording,
    chains: &[std::sync::Mutex<Replayed>],
    frames: &[(Image, Option<SkyTruth>)],
    external: bool,
    threads: usize,
) -> Result<Vec<Vec<ChainOutput>>> {
    let nf = frames.len();
    // Per chain: a copy of its centroider at the block's start, given the block's gyro samples
    // up to each frame, and the motion it then expects for that frame (item `ai * nf + fi`).
    // The copy centroids ahead: the motion is given, so the samples it took change nothing else.
    let mut copies = Vec::with_capacity(chains.len());
    let mut ahead = Vec::with_capacity(chains.len());
    let mut expected: Vec<Option<Motion>> = Vec::with_capacity(chains.len() * nf);
    for c in chains {
        let c = lock(c)?;
        let mut copy = c.chain.centroider().clone();
        let mut next = c.next_imu;
        for (img, _) in frames {
            let stamp = img.header.stamp;
            feed_imu(&rec.imu, &mut next, stamp.as_nanos(), &mut |i| {
                let _ = copy.set_gyro(i);
            });
            expected.push(copy.motion_at(stamp).map(|(m, _)| m));
        }
        copies.push(copy);
        ahead.push(c.ahead);
    }
    // A block's first frame is always expected right, so it is centroided ahead by every chain.
    let early = map_items(
        chains.len() * nf,
        threads,
        &|i| {
            let (ai, fi) = (i / nf, i % nf);
            (fi == 0 || ahead[ai]).then(|| centroid(&copies[ai], &frames[fi].0, expected[i]))
        },
        &|_| false,
    );
    let mut early = early.into_iter().map(Option::flatten);
    let early: Vec<std::sync::Mutex<Vec<Option<Centroided>>>> =
        chains.iter().map(|_| std::sync::Mutex::new(early.by_ref().take(nf).collect())).collect();
    // Every chain through the block in stamp order, the chains in parallel.
    let per_chain = map_items(
        chains.len(),
        threads,
        &|ai| -> Result<Vec<ChainOutput>> {
            let mut c = lock(&chains[ai])?;
            let mut early = std::mem::take(&mut *lock(&early[ai])?);
            let expected = &expected[ai * nf..(ai + 1) * nf];
            let mut outputs = Vec::with_capacity(nf);
            let mut again = 0usize;
            for (fi, (img, _)) in frames.iter().enumerate() {
                let stamp_ns = img.header.stamp.as_nanos();
                let Replayed { chain, next_odometry, next_imu, .. } = &mut *c;
                feed_imu(&rec.imu, next_imu, stamp_ns, &mut |i| {
                    let _ = chain.set_gyro(i);
                });
                while external
                    && *next_odometry < rec.odometry.len()
                    && rec.odometry[*next_odometry].header.stamp.as_nanos() <= stamp_ns
                {
                    // A state the live estimator refused is refused here too (and says so in
                    // the solution's reason when no state is left near the frame).
                    let _ = chain.set_odometry(&rec.odometry[*next_odometry]);
                    *next_odometry += 1;
                }
                let motion = chain.centroider().motion_at(img.header.stamp).map(|(m, _)| m);
                if fi > 0 && motion != expected[fi] {
                    again += 1;
                }
                let centroided = match early[fi].take() {
                    Some(r) if motion == expected[fi] => r,
                    _ => centroid(chain.centroider(), img, motion),
                };
                outputs.push(match centroided {
                    Ok((stars, centroid_ms)) => {
                        let t0 = Instant::now();
                        let solution = chain.solve(&stars)?;
                        Ok((stars, centroid_ms, solution, t0.elapsed().as_secs_f64() * 1e3))
                    }
                    Err(e) => Err(e),
                });
            }
            // Most of the block's motions expected wrong (whether centroided ahead or not): the
            // next block in order only, until they come right again.
            c.ahead = again * 2 <= nf.saturating_sub(1);
            Ok(outputs)
        },
        &|_| false,
    );
    per_chain.into_iter().map(|r| r.ok_or_else(|| anyhow::anyhow!("a chain's thread panicked"))?).collect()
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
/// and `/star_tracker/truth` as the graph records them, and with `gyro` a perfect gyro's sample
/// ([`crate::chain::perfect_gyro`], sensor frame) on `/imu` at every frame's stamp, as the GNC
/// loop publishes it. What `sextant eval` reads; the examples and the streaming tests make their
/// bags with it.
pub fn write_simulated_bag(
    path: &Path,
    frames: u32,
    cfg: crate::sky_simulator::SkySimulatorConfig,
    catalog: Catalog,
    start: &sextant_core::attitude::Attitude,
    rate_sensor_rad_s: [f64; 3],
    gyro: bool,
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
        if gyro {
            w.write("/imu", qos, ns, &crate::chain::perfect_gyro(stamp, rate_sensor_rad_s))?;
        }
        if k == 0 {
            w.write("/star_tracker/camera_info", qos, ns, &f.camera_info)?;
        }
        w.write("/star_tracker/image", qos, ns + 1, &f.image)?;
    }
    w.finish()?;
    Ok(())
}
