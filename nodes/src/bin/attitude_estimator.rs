//! `attitude_estimator`: identifies the stars of every star list and publishes the attitude
//! (`sextant_msgs/AttitudeSolution`, mirrored as `geometry_msgs/PoseStamped`).

use anyhow::Result;
use ros2_client::NodeOptions;
use sextant_msgs::geometry_msgs::{Pose, PoseStamped};
use sextant_msgs::sensor_msgs::CameraInfo;
use sextant_msgs::sextant::{AttitudeSolution, StarObservations};
use sextant_nodes::config;
use sextant_nodes::graph;
use sextant_nodes::runtime::{init_logging, names_from_args, next, parse_args, publish_or_log, RosNode};
use sextant_pipeline::estimator::{Estimator, EstimatorConfig};
use std::process::ExitCode;

fn run() -> Result<()> {
    let args = parse_args("attitude_estimator", "identifies stars (lost in space, tracking) and solves attitude")?;
    init_logging(args.ros.log_level.as_deref());
    let names = names_from_args(&args.ros, "attitude_estimator")?;
    let cfg: EstimatorConfig = config::load(&args, &names.fully_qualified())?;
    if args.print_config {
        print!("{}", toml::to_string_pretty(&cfg)?);
        return Ok(());
    }
    let catalog = cfg.catalog.load()?;
    let t0 = std::time::Instant::now();
    let mut est = Estimator::new(cfg, catalog)?;
    log::info!("identification database ready in {:.2} s", t0.elapsed().as_secs_f64());
    let mut ros = RosNode::start(names, NodeOptions::new())?;
    let stars = ros.subscribe_to::<StarObservations>(&graph::STARS)?;
    let infos = ros.subscribe_to::<CameraInfo>(&graph::CAMERA_INFO)?;
    let attitude = ros.publisher_on::<AttitudeSolution>(&graph::ATTITUDE)?;
    let pose = ros.publisher_on::<PoseStamped>(&graph::POSE)?;
    let (mut solved, mut unsolved, mut unreadable) = (0u64, 0u64, 0u64);
    smol::block_on(async {
        loop {
            let Some(first) = next(&stars, &ros.shutdown).await else { break };
            // Every star list is answered, in order: they are small and a solve takes ~0.2 ms.
            let list = match first {
                Ok((m, _)) => m,
                Err(e) => {
                    log::warn!("skipping an unreadable star list: {e:?}");
                    unreadable += 1;
                    continue;
                }
            };
            while let Ok(Some((info, _))) = infos.take() {
                match est.set_camera_info(&info) {
                    Ok(true) => log::info!("camera changed (camera_info): database rebuilt"),
                    Ok(false) => {}
                    Err(e) => log::warn!("ignoring camera_info: {e:#}"),
                }
            }
            let sol = est.process(&list);
            if sol.valid {
                solved += 1;
                let p = PoseStamped {
                    header: sol.header.clone(),
                    pose: Pose { orientation: sol.inertial_from_sensor, ..Default::default() },
                };
                publish_or_log(&pose, p, "pose");
            } else {
                unsolved += 1;
                log::debug!("{:.3} s: no solution ({} stars)", list.header.stamp.as_secs_f64(), sol.stars_observed);
            }
            publish_or_log(&attitude, sol, "attitude");
        }
    });
    log::info!("{solved} frames solved, {unsolved} without a solution, {unreadable} unreadable");
    Ok(())
}

fn main() -> ExitCode {
    sextant_nodes::runtime::exit_code("attitude_estimator", run())
}
