//! `centroider`: detects and centroids the stars of every image with the `algorithm` parameter
//! (changeable at run time through the ROS 2 parameter services) and publishes the star list.

use anyhow::Result;
use ros2_client::ParameterValue;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_msgs::sensor_msgs::{CameraInfo, Image, Imu};
use sextant_msgs::sextant::{AttitudeSolution, StarObservations};
use sextant_nodes::diagnostics::{self, Health};
use sextant_nodes::graph::{self, QosClass};
use sextant_nodes::runtime::{
    drain_gyro, init_logging, names_from_args, next, parse_args, publish_or_log, RosNode, SequenceGaps,
};
use sextant_nodes::{config, params};
use sextant_pipeline::centroider::{Centroider, CentroiderConfig, WhenBehind};
use std::process::ExitCode;
use std::sync::{Arc, Mutex};

/// Count the images lost in DDS before `info`'s (the reader fell more than its depth behind);
/// `false` for a repeat of a frame seen already.
fn note_lost(gaps: &mut SequenceGaps<ros2_client::Gid>, cen: &mut Centroider, info: &ros2_client::MessageInfo) -> bool {
    match gaps.observe(info.publisher_gid(), info.sequence_number()) {
        None => false,
        Some(0) => true,
        Some(lost) => {
            cen.count_dropped(lost);
            log::warn!("behind: {lost} frame(s) lost before they were received");
            true
        }
    }
}

/// The centroider's side of the estimator's answers: before a frame, the solution of the frame
/// published before it is awaited (at most `WAIT`), so the rate of the last two solutions is the
/// same whatever the scheduling (a lockstep loop stays byte-identical run to run). Waiting only
/// starts once the estimator has answered at all, and stops after `GIVE_UP` misses in a row
/// until it answers again (a graph without an estimator, or a dead one, costs nothing).
#[derive(Default)]
struct Answers {
    /// Stamp of the last star list published.
    published: Option<sextant_msgs::builtin_interfaces::Time>,
    misses_in_a_row: u32,
}

impl Answers {
    const WAIT: std::time::Duration = std::time::Duration::from_millis(50);
    const GIVE_UP: u32 = 3;

    fn take_all(solutions: &ros2_client::Subscription<AttitudeSolution>, cen: &mut Centroider) {
        loop {
            match solutions.take() {
                Ok(Some((sol, _))) => {
                    if let Err(e) = cen.set_solution(&sol) {
                        log::warn!("ignoring a solution: {e:#}");
                    }
                }
                Ok(None) => break,
                Err(e) => log::warn!("skipping an unreadable solution: {e:?}"),
            }
        }
    }

    fn wait_for_previous(&mut self, solutions: &ros2_client::Subscription<AttitudeSolution>, cen: &mut Centroider) {
        Self::take_all(solutions, cen);
        let (Some(published), Some(_)) = (self.published, cen.answered()) else { return };
        let answered = |cen: &Centroider| cen.answered().is_some_and(|t| t.as_nanos() >= published.as_nanos());
        if answered(cen) {
            self.misses_in_a_row = 0;
            return;
        }
        if self.misses_in_a_row >= Self::GIVE_UP {
            return;
        }
        let t0 = std::time::Instant::now();
        while t0.elapsed() < Self::WAIT {
            std::thread::sleep(std::time::Duration::from_micros(250));
            Self::take_all(solutions, cen);
            if answered(cen) {
                self.misses_in_a_row = 0;
                return;
            }
        }
        self.misses_in_a_row += 1;
        if self.misses_in_a_row == Self::GIVE_UP {
            log::warn!(
                "no solution for the previous frame within {} ms, {} times in a row: not waiting for the estimator until it answers again",
                Self::WAIT.as_millis(),
                Self::GIVE_UP
            );
        }
    }
}

fn run() -> Result<()> {
    let args = parse_args("centroider", "detects and centroids stars with a run-time selectable algorithm")?;
    init_logging(args.ros.log_level.as_deref());
    let names = names_from_args(&args.ros, "centroider")?;
    let loaded: config::Loaded<CentroiderConfig> = config::load_node(&args, &names.fully_qualified())?;
    if args.print_config {
        print!("{}", loaded.to_toml()?);
        return Ok(());
    }
    let cfg = loaded.node.clone();
    let mut cen = Centroider::new(&cfg)?;
    let mut declared = params::for_node(&loaded, &["algorithm"])?;
    for p in declared.iter_mut().filter(|p| p.descriptor.name == "algorithm") {
        // The canonical name of what was configured (an alias resolves to it).
        p.value = ParameterValue::String(cen.algorithm().name().to_string());
        p.descriptor.additional_constraints = format!(
            "one of: {}; changeable at run time (effective from the next frame)",
            AlgorithmId::ALL.iter().map(|a| a.name()).collect::<Vec<_>>().join(", ")
        );
    }
    // Read-only settings and ranges are enforced by their descriptors; this checks the value.
    let options = params::options(&declared)
        .parameter_validator(Box::new(|name, value| match (name, value) {
            ("algorithm", ParameterValue::String(s)) => s.parse::<AlgorithmId>().map(|_| ()).map_err(|e| e.to_string()),
            ("algorithm", other) => Err(format!("algorithm must be a string, got {other:?}")),
            _ => Ok(()),
        }))
        .parameter_set_action(Box::new(|name, value| {
            log::info!("parameter {name} set to {value:?} (effective from the next frame)");
            Ok(())
        }));
    let mut ros = RosNode::start_with(names, options, &loaded.dds)?;
    // Live: best effort, so a starved reader recovers (docs/nodes.md, "Topics"); replays and
    // lockstep loops read every frame reliably.
    let image_qos = match cfg.when_behind {
        WhenBehind::SkipToNewest => QosClass::Image.best_effort_reader(),
        WhenBehind::ProcessAll => QosClass::Image.deep_reader(32),
    };
    let images = ros.subscribe_with::<Image>(&graph::IMAGE, image_qos)?;
    let infos = ros.subscribe_to::<CameraInfo>(&graph::CAMERA_INFO)?;
    let imus = ros.subscribe_to::<Imu>(&graph::IMU)?;
    let mut imu_refused = 0u64;
    // The estimator's answers, for the rate of the last two solutions (motion_from_solutions).
    let solutions = ros.subscribe_to::<AttitudeSolution>(&graph::ATTITUDE)?;
    let mut answers = Answers::default();
    let stars = ros.publisher_on::<StarObservations>(&graph::STARS)?;
    log::info!("algorithm {}", cen.algorithm().name());
    let health = Arc::new(Mutex::new(Health::new("images centroided", std::time::Instant::now())));
    diagnostics::spawn(&mut ros, health.clone())?;
    let mut dropped_reported = 0u64;
    let (mut frames, mut failed) = (0u64, 0u64);
    let mut gaps = SequenceGaps::default();
    let mut sources = std::collections::BTreeMap::new();
    smol::block_on(async {
        loop {
            let Some(first) = next(&images, &ros.shutdown).await else { break };
            let mut img = match first {
                Ok((m, info)) => {
                    if !note_lost(&mut gaps, &mut cen, &info) {
                        continue;
                    }
                    m
                }
                Err(e) => {
                    log::warn!("skipping an unreadable image: {e:?}");
                    continue;
                }
            };
            // Overload: process the newest frame, count the ones skipped (unless asked for all).
            let mut skipped = 0;
            if cfg.when_behind == WhenBehind::SkipToNewest {
                while let Ok(Some((newer, info))) = images.take() {
                    if note_lost(&mut gaps, &mut cen, &info) {
                        img = newer;
                        skipped += 1;
                    }
                }
            }
            if skipped > 0 {
                cen.count_dropped(skipped);
                log::warn!("behind: skipped {skipped} frame(s)");
            }
            while let Ok(Some((info, _))) = infos.take() {
                match cen.set_camera_info(&info) {
                    Ok(true) => {
                        log::info!("camera from camera_info: {}x{}, fx {:.2} px", info.width, info.height, info.k[0])
                    }
                    Ok(false) => {}
                    Err(e) => log::warn!("ignoring camera_info: {e:#}"),
                }
            }
            if let Some(ParameterValue::String(name)) = ros.node.get_parameter("algorithm") {
                if name != cen.algorithm().name() {
                    match name.parse::<AlgorithmId>() {
                        Ok(a) => {
                            log::info!("algorithm {} -> {}", cen.algorithm().name(), a.name());
                            cen.set_algorithm(a);
                        }
                        Err(e) => log::warn!("{e}"),
                    }
                }
            }
            drain_gyro(&imus, &mut imu_refused, |imu| cen.set_gyro(imu));
            if cfg.motion_from_solutions {
                answers.wait_for_previous(&solutions, &mut cen);
            }
            let motion = cen.motion_at(img.header.stamp).map(|m| m.1);
            *sources.entry(motion.map_or("the frame", |s| s.name())).or_insert(0u64) += 1;
            let result = cen.process(&img);
            if result.is_ok() {
                answers.published = Some(img.header.stamp);
            }
            if let Ok(mut h) = health.lock() {
                h.dropped(cen.frames_dropped() - dropped_reported);
                dropped_reported = cen.frames_dropped();
                h.set("algorithm", cen.algorithm().name());
                h.set("smear from", motion.map_or("the frame", |s| s.name()));
                h.set("imu samples refused", imu_refused);
                match &result {
                    Ok(obs) => {
                        h.frame(obs.processing_time_ms, std::time::Instant::now());
                        h.set("stars in the last frame", obs.stars.len());
                        h.error(None);
                    }
                    Err(e) => h.error(Some(format!("image refused: {e:#}"))),
                }
            }
            match result {
                Ok(obs) => {
                    frames += 1;
                    log::debug!(
                        "{:.3} s: {} stars in {:.2} ms",
                        obs.header.stamp.as_secs_f64(),
                        obs.stars.len(),
                        obs.processing_time_ms
                    );
                    publish_or_log(&stars, obs, "stars");
                }
                Err(e) => {
                    failed += 1;
                    log::warn!("skipping the image at {:.3} s: {e:#}", img.header.stamp.as_secs_f64());
                }
            }
        }
    });
    let sources: Vec<String> = sources.iter().map(|(k, v)| format!("{v} from {k}")).collect();
    log::info!(
        "{frames} frames centroided, {failed} refused, {} missed (skipped or lost in DDS); smear: {}",
        cen.frames_dropped(),
        sources.join(", ")
    );
    Ok(())
}

fn main() -> ExitCode {
    sextant_nodes::runtime::exit_code("centroider", run())
}
