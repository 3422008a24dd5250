//! `latency_probe`: measures image-stamp-to-attitude latency (wall clock) and lost frames, for
//! the latency benchmark (launch-scripts/bench-latency; run the simulator with `-p clock:=wall`).
//!
//! ```text
//! latency_probe --frames N [--label TEXT] [--ros-args -r ...]
//! ```
//! Listens to the graph's truth, star lists and attitudes (`graph::{TRUTH, STARS, ATTITUDE}`); once N truth
//! messages came and 3 s passed without a new attitude (or 10 s without anything, or on SIGINT),
//! prints one JSON line:
//! frames published, attitudes received, frames lost, the centroider's skipped count, and latency
//! p50/p90/p99/max in ms.

use anyhow::{bail, Context, Result};
use ros2_client::NodeOptions;
use sextant_msgs::sextant::{AttitudeSolution, SkyTruth, StarObservations};
use sextant_nodes::args::NodeArgs;
use sextant_nodes::graph;
use sextant_nodes::runtime::{init_logging, names_from_args, RosNode};
use std::collections::HashSet;
use std::process::ExitCode;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn run() -> Result<()> {
    let mut raw: Vec<String> = std::env::args().skip(1).collect();
    let mut take = |flag: &str| -> Option<String> {
        let i = raw.iter().position(|a| a == flag)?;
        let v = raw.get(i + 1).cloned();
        raw.drain(i..(i + 2).min(raw.len()));
        v
    };
    let frames: u64 = take("--frames").context("--frames N is required")?.parse().context("--frames")?;
    let label = take("--label").unwrap_or_default();
    let args = NodeArgs::parse(raw)?;
    if args.config.is_some() || args.print_config {
        bail!("latency_probe has no configuration file");
    }
    init_logging(Some("warn"));
    let names = names_from_args(&args.ros, "latency_probe")?;
    let mut ros = RosNode::start(names, NodeOptions::new())?;
    let truth = ros.subscribe_to::<SkyTruth>(&graph::TRUTH)?;
    let stars = ros.subscribe_to::<StarObservations>(&graph::STARS)?;
    let attitude = ros.subscribe_to::<AttitudeSolution>(&graph::ATTITUDE)?;
    let (mut published, mut latencies, mut seen) = (0u64, Vec::new(), HashSet::new());
    let (mut skipped, mut solved) = (0u64, 0u64);
    let mut truth_stamps = Vec::new();
    let mut order = Vec::new();
    let (mut star_latencies, mut centroid_ms, mut solve_ms) = (Vec::new(), Vec::new(), Vec::new());
    let mut last_activity = Instant::now();
    enum In {
        Truth(i64),
        Stars(StarObservations),
        Attitude(Box<AttitudeSolution>),
        Idle,
    }
    smol::block_on(async {
        loop {
            // Poll every 0.5 ms (no reliance on wake-ups: this process measures the others).
            let poll = || -> In {
                if let Ok(Some((m, _))) = truth.take() {
                    return In::Truth(m.header.stamp.as_nanos());
                }
                if let Ok(Some((m, _))) = stars.take() {
                    return In::Stars(m);
                }
                if let Ok(Some((m, _))) = attitude.take() {
                    return In::Attitude(Box::new(m));
                }
                In::Idle
            };
            let next = async {
                let t = Instant::now();
                loop {
                    match poll() {
                        In::Idle if t.elapsed() < Duration::from_millis(200) => {
                            smol::Timer::after(Duration::from_micros(500)).await;
                        }
                        other => return other,
                    }
                }
            };
            let Some(msg) = ros.shutdown.race(next).await else { break };
            let now = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default().as_nanos() as i64;
            match msg {
                In::Truth(t) => {
                    published += 1;
                    truth_stamps.push(t);
                }
                In::Stars(s) => {
                    star_latencies.push((now - s.header.stamp.as_nanos()) as f64 * 1e-6);
                    centroid_ms.push(s.processing_time_ms);
                    skipped = skipped.max(s.frames_dropped);
                }
                In::Attitude(a) => {
                    if seen.insert(a.header.stamp.as_nanos()) {
                        solve_ms.push(a.solve_time_ms);
                        latencies.push((now - a.header.stamp.as_nanos()) as f64 * 1e-6);
                        order.push(a.header.stamp.as_nanos());
                        solved += u64::from(a.valid);
                    }
                }
                In::Idle => {
                    if published >= frames && last_activity.elapsed() > Duration::from_secs(3) {
                        break;
                    }
                    if published > 0 && last_activity.elapsed() > Duration::from_secs(10) {
                        log::warn!("nothing for 10 s after {published} of {frames} frames: stopping");
                        break;
                    }
                    if published == 0 && last_activity.elapsed() > Duration::from_secs(60) {
                        return Err(anyhow::anyhow!("no frames within 60 s"));
                    }
                    continue;
                }
            }
            last_activity = Instant::now();
        }
        Ok(())
    })?;
    let lost_frames: Vec<String> =
        truth_stamps.iter().enumerate().filter(|(_, t)| !seen.contains(t)).map(|(k, _)| k.to_string()).collect();
    // The frames (publication index) of the five longest latencies.
    let index_of = |stamp: i64| truth_stamps.iter().position(|&t| t == stamp).map_or(-1, |i| i as i64);
    let mut by_latency: Vec<(f64, i64)> = latencies.iter().zip(&order).map(|(l, s)| (*l, index_of(*s))).collect();
    by_latency.sort_by(|a, b| b.0.total_cmp(&a.0));
    let worst: Vec<String> = by_latency.iter().take(5).map(|(l, k)| format!("[{k}, {l:.1}]")).collect();
    for v in [&mut latencies, &mut star_latencies, &mut centroid_ms, &mut solve_ms] {
        v.sort_by(f64::total_cmp);
    }
    println!(
        "{{\"label\": \"{label}\", \"published\": {published}, \"attitudes\": {}, \"solved\": {solved}, \"lost\": {}, \"centroider_skipped\": {skipped}, \"p50_ms\": {:.2}, \"p90_ms\": {:.2}, \"p99_ms\": {:.2}, \"max_ms\": {:.2}, \"stars_p50_ms\": {:.2}, \"stars_p99_ms\": {:.2}, \"centroid_p50_ms\": {:.2}, \"centroid_p99_ms\": {:.2}, \"solve_p50_ms\": {:.3}, \"solve_p99_ms\": {:.3}, \"lost_frames\": [{}], \"worst_frames_ms\": [{}]}}",
        latencies.len(),
        published.saturating_sub(latencies.len() as u64),
        percentile(&latencies, 0.5),
        percentile(&latencies, 0.9),
        percentile(&latencies, 0.99),
        latencies.last().copied().unwrap_or(f64::NAN),
        percentile(&star_latencies, 0.5),
        percentile(&star_latencies, 0.99),
        percentile(&centroid_ms, 0.5),
        percentile(&centroid_ms, 0.99),
        percentile(&solve_ms, 0.5),
        percentile(&solve_ms, 0.99),
        lost_frames.join(", "),
        worst.join(", "),
    );
    Ok(())
}

fn main() -> ExitCode {
    sextant_nodes::runtime::exit_code("latency_probe", run())
}
