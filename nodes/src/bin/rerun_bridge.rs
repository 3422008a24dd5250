//! `rerun_bridge`: subscribes to the graph and logs it live to Rerun (the entities of
//! `sextant_rerun`): frames with truth, every chain's detections, identifications, residuals,
//! attitudes on the sky and error series. Namespaced side-by-side chains are found by discovery.
//!
//! ```text
//! rerun_bridge [--save FILE.rrd | --connect URL | --spawn] [--namespaces /alg/a,/alg/b]
//!              [--raw-every N] [--stretched raw|png|jpeg:Q] [--ros-args ...]
//! ```
//! Default `--save sextant.rrd`; the raw frame on every 10th frame and the stretched view on every
//! frame, uncompressed (`sextant_rerun::FrameImages`). SIGINT/SIGTERM flushes and closes.

use anyhow::{bail, Context, Result};
use ros2_client::{NodeOptions, Subscription};
use sextant_msgs::sensor_msgs::Image;
use sextant_msgs::sextant::{AttitudeError, AttitudeSolution, CentroidError, SkyTruth, StarObservations};
use sextant_nodes::args::NodeArgs;
use sextant_nodes::graph::{self, ros_topic_name};
use sextant_nodes::runtime::{exit_code, init_logging, names_from_args, RosNode};
use sextant_rerun::Sink;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// One chain's subscriptions (root or `/alg/NAME`).
struct Chain {
    stars: Subscription<StarObservations>,
    attitude: Subscription<AttitudeSolution>,
    attitude_error: Subscription<AttitudeError>,
    centroid_error: Subscription<CentroidError>,
}

fn chain(ros: &mut RosNode, prefix: &str) -> Result<Chain> {
    Ok(Chain {
        stars: ros.subscribe_under(prefix, &graph::STARS)?,
        attitude: ros.subscribe_under(prefix, &graph::ATTITUDE)?,
        attitude_error: ros.subscribe_under(prefix, &graph::ATTITUDE_ERROR)?,
        centroid_error: ros.subscribe_under(prefix, &graph::CENTROID_ERROR)?,
    })
}

fn run() -> Result<()> {
    let mut raw: Vec<String> = std::env::args().skip(1).collect();
    let mut sink = Sink::Save("sextant.rrd".into());
    let mut preset: Vec<String> = Vec::new();
    let mut images_cfg = sextant_rerun::FrameImages::default();
    let i = 0;
    while i < raw.len() && raw[i] != "--ros-args" {
        match raw[i].as_str() {
            "--save" => sink = Sink::Save(raw.get(i + 1).context("--save FILE.rrd")?.into()),
            "--connect" => sink = Sink::Connect(raw.get(i + 1).context("--connect URL")?.clone()),
            "--spawn" => {
                sink = Sink::Spawn;
                raw.remove(i);
                continue;
            }
            "--namespaces" => {
                // Chains to log from the start (others are found by discovery, a little later).
                for ns in raw.get(i + 1).context("--namespaces /alg/a,/alg/b")?.split(',').filter(|n| !n.is_empty()) {
                    preset.push(ns.trim_end_matches('/').to_string());
                }
            }
            "--raw-every" => {
                let v = raw.get(i + 1).context("--raw-every N")?;
                images_cfg.raw_every =
                    v.parse().with_context(|| format!("--raw-every {v}: not a whole number (1: every frame, 0: none)"))?;
            }
            "--stretched" => {
                images_cfg.stretched = raw.get(i + 1).context("--stretched raw|png|jpeg:Q")?.parse()?;
            }
            "-h" | "--help" => {
                println!("rerun_bridge [--save FILE.rrd | --connect URL | --spawn] [--namespaces /alg/a,/alg/b] [--raw-every N] [--stretched raw|png|jpeg:Q] [--ros-args ...]  (docs/rerun.md)");
                return Ok(());
            }
            other => bail!("unknown argument '{other}' (--save FILE.rrd, --connect URL, --spawn, --namespaces LIST, --raw-every N, --stretched raw|png|jpeg:Q, --ros-args ...)"),
        }
        raw.drain(i..i + 2);
    }
    let args = NodeArgs::parse(raw)?;
    init_logging(args.ros.log_level.as_deref());
    let names = names_from_args(&args.ros, "rerun_bridge")?;
    let rec = sextant_rerun::open("sextant_live", &sink)?;
    let mut ros = RosNode::start(names, NodeOptions::new())?;
    let images = ros.subscribe_under::<Image>("/", &graph::IMAGE)?;
    let truths = ros.subscribe_under::<SkyTruth>("/", &graph::TRUTH)?;
    let mut chains = vec![chain(&mut ros, "")?];
    let mut known: HashSet<String> = HashSet::new();
    for ns in preset {
        chains.push(chain(&mut ros, &ns)?);
        known.insert(ns);
    }
    let mut algorithms: Vec<String> = Vec::new();
    let catalog = sextant_pipeline::CatalogConfig::default().load()?;
    sextant_rerun::log_sky(&rec, &catalog, 5.0)?;
    let half = sextant_rerun::half_fov_rad(&sextant_core::camera::Camera::default());
    let mut frame_of: BTreeMap<i64, i64> = BTreeMap::new();
    let mut truth_at: HashMap<i64, SkyTruth> = HashMap::new();
    let mut stars_at: HashMap<(String, i64), StarObservations> = HashMap::new();
    // Solutions that came in before their star list (two writers, two sockets: DDS does not order
    // the centroider's list before the estimator's solution), logged when the list arrives.
    let mut early_solutions: HashMap<(String, i64), AttitudeSolution> = HashMap::new();
    let mut next_frame = 0i64;
    let mut last_discovery = Instant::now() - Duration::from_secs(10);
    let mut frames = 0u64;
    let time = |frame_of: &mut BTreeMap<i64, i64>, next: &mut i64, stamp: i64| {
        let k = *frame_of.entry(stamp).or_insert_with(|| {
            *next += 1;
            *next - 1
        });
        sextant_rerun::set_time(&rec, k, stamp as f64 * 1e-9);
    };
    while !ros.shutdown.requested() {
        if last_discovery.elapsed() > Duration::from_millis(500) {
            last_discovery = Instant::now();
            for t in ros.context.discovered_topics() {
                let Some(name) = ros_topic_name(&t.name) else { continue };
                if let Some(prefix) = name.strip_suffix(&graph::STARS.under("/")) {
                    if !prefix.is_empty() && known.insert(prefix.to_string()) {
                        log::info!("logging the chain {prefix}");
                        chains.push(chain(&mut ros, prefix)?);
                    }
                }
            }
        }
        let mut any = false;
        while let Ok(Some((t, _))) = truths.take() {
            any = true;
            let stamp = t.header.stamp.as_nanos();
            frame_of.insert(stamp, t.frame_index as i64);
            next_frame = next_frame.max(t.frame_index as i64 + 1);
            time(&mut frame_of, &mut next_frame, stamp);
            sextant_rerun::log_truth(&rec, &t)?;
            let q = &t.inertial_from_sensor;
            sextant_rerun::log_boresight(&rec, "truth", [q.x, q.y, q.z, q.w], half, [255, 255, 255])?;
            truth_at.insert(stamp, t);
        }
        while let Ok(Some((img, _))) = images.take() {
            any = true;
            let stamp = img.header.stamp.as_nanos();
            time(&mut frame_of, &mut next_frame, stamp);
            sextant_rerun::log_frame(&rec, &img, None, frames, images_cfg)?;
            frames += 1;
        }
        for c in &chains {
            while let Ok(Some((s, _))) = c.stars.take() {
                any = true;
                if !algorithms.contains(&s.algorithm) {
                    algorithms.push(s.algorithm.clone());
                    let names: Vec<&str> = algorithms.iter().map(String::as_str).collect();
                    sextant_rerun::send_blueprint(&rec, &names)?;
                }
                let stamp = s.header.stamp.as_nanos();
                time(&mut frame_of, &mut next_frame, stamp);
                sextant_rerun::log_stars(&rec, &s, None, truth_at.get(&stamp))?;
                let key = (s.algorithm.clone(), stamp);
                if let Some(a) = early_solutions.remove(&key) {
                    sextant_rerun::log_stars(&rec, &s, Some(&a), truth_at.get(&stamp))?;
                    sextant_rerun::log_errors(&rec, &s, &a, None, None)?;
                } else {
                    stars_at.insert(key, s);
                }
            }
            while let Ok(Some((a, _))) = c.attitude.take() {
                any = true;
                let stamp = a.header.stamp.as_nanos();
                time(&mut frame_of, &mut next_frame, stamp);
                let key = (a.algorithm.clone(), stamp);
                if let Some(s) = stars_at.remove(&key) {
                    sextant_rerun::log_stars(&rec, &s, Some(&a), truth_at.get(&stamp))?;
                    sextant_rerun::log_errors(&rec, &s, &a, None, None)?;
                } else {
                    early_solutions.insert(key, a.clone());
                }
                if a.valid {
                    let q = &a.inertial_from_sensor;
                    sextant_rerun::log_boresight(
                        &rec,
                        &a.algorithm,
                        [q.x, q.y, q.z, q.w],
                        half,
                        sextant_rerun::colour(&a.algorithm),
                    )?;
                }
            }
            while let Ok(Some((e, _))) = c.attitude_error.take() {
                any = true;
                time(&mut frame_of, &mut next_frame, e.header.stamp.as_nanos());
                sextant_rerun::log_attitude_error(&rec, &e)?;
            }
            while let Ok(Some((e, _))) = c.centroid_error.take() {
                any = true;
                time(&mut frame_of, &mut next_frame, e.header.stamp.as_nanos());
                sextant_rerun::log_centroid_error(&rec, &e)?;
            }
        }
        // Keep the lookup tables bounded (the last 256 frames).
        while frame_of.len() > 256 {
            if let Some((old, _)) = frame_of.pop_first() {
                truth_at.remove(&old);
                stars_at.retain(|(_, t), _| *t != old);
                early_solutions.retain(|(_, t), _| *t != old);
            }
        }
        if !any {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    rec.flush_blocking().map_err(|e| anyhow::anyhow!("flushing the recording: {e}"))?;
    log::info!("{frames} frames logged ({} chain(s): {})", algorithms.len(), algorithms.join(", "));
    Ok(())
}

fn main() -> ExitCode {
    exit_code("rerun_bridge", run())
}
