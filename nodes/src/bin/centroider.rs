//! `centroider`: detects and centroids the stars of every image with the `algorithm` parameter
//! (changeable at run time through the ROS 2 parameter services) and publishes the star list.

use anyhow::Result;
use ros2_client::{NodeOptions, ParameterValue};
use sextant_core::measure::centroid::AlgorithmId;
use sextant_msgs::sensor_msgs::{CameraInfo, Image};
use sextant_msgs::sextant::StarObservations;
use sextant_nodes::config;
use sextant_nodes::graph::{self, QosClass};
use sextant_nodes::runtime::{init_logging, names_from_args, next, parse_args, publish_or_log, RosNode, SequenceGaps};
use sextant_pipeline::centroider::{Centroider, CentroiderConfig, WhenBehind};
use std::process::ExitCode;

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

fn run() -> Result<()> {
    let args = parse_args("centroider", "detects and centroids stars with a run-time selectable algorithm")?;
    init_logging(args.ros.log_level.as_deref());
    let names = names_from_args(&args.ros, "centroider")?;
    let cfg: CentroiderConfig = config::load(&args, &names.fully_qualified())?;
    if args.print_config {
        print!("{}", toml::to_string_pretty(&cfg)?);
        return Ok(());
    }
    let mut cen = Centroider::new(&cfg)?;
    let options = NodeOptions::new()
        .declare_parameter("algorithm", ParameterValue::String(cen.algorithm().name().to_string()))
        .parameter_validator(Box::new(|name, value| match (name, value) {
            ("algorithm", ParameterValue::String(s)) => s.parse::<AlgorithmId>().map(|_| ()).map_err(|e| e.to_string()),
            ("algorithm", other) => Err(format!("algorithm must be a string, got {other:?}")),
            (other, _) => Err(format!("'{other}' is not a parameter of the centroider (only: algorithm)")),
        }))
        .parameter_set_action(Box::new(|name, value| {
            log::info!("parameter {name} set to {value:?} (effective from the next frame)");
            Ok(())
        }));
    let mut ros = RosNode::start(names, options)?;
    // Live: best effort, so a starved reader recovers (docs/nodes.md, "Topics"); replays and
    // lockstep loops read every frame reliably.
    let image_qos = match cfg.when_behind {
        WhenBehind::SkipToNewest => QosClass::Image.best_effort_reader(),
        WhenBehind::ProcessAll => QosClass::Image.profile(),
    };
    let images = ros.subscribe_with::<Image>(&graph::IMAGE, image_qos)?;
    let infos = ros.subscribe_to::<CameraInfo>(&graph::CAMERA_INFO)?;
    let stars = ros.publisher_on::<StarObservations>(&graph::STARS)?;
    log::info!("algorithm {}", cen.algorithm().name());
    let (mut frames, mut failed) = (0u64, 0u64);
    let mut gaps = SequenceGaps::default();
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
            match cen.process(&img) {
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
    log::info!(
        "{frames} frames centroided, {failed} refused, {} missed (skipped or lost in DDS)",
        cen.frames_dropped()
    );
    Ok(())
}

fn main() -> ExitCode {
    sextant_nodes::runtime::exit_code("centroider", run())
}
