//! `attitude_estimator`: identifies the stars of every star list and publishes the attitude
//! (`sextant_msgs/AttitudeSolution`, mirrored as `geometry_msgs/PoseStamped`, as
//! `geometry_msgs/PoseWithCovarianceStamped` and on `/tf`, with the sensor mount on `/tf_static`;
//! `sextant_pipeline::tf` has the frames), and its health on `/diagnostics`.

use anyhow::Result;
use sextant_msgs::geometry_msgs::{Pose, PoseStamped, PoseWithCovarianceStamped};
use sextant_msgs::nav_msgs::Odometry;
use sextant_msgs::sensor_msgs::{CameraInfo, Imu};
use sextant_msgs::sextant::{AttitudeSolution, StarObservations};
use sextant_msgs::tf2_msgs::TFMessage;
use sextant_nodes::diagnostics::{self, Health};
use sextant_nodes::graph;
use sextant_nodes::runtime::{
    self, drain_gyro, drain_samples, init_logging, names_from_args, next, parse_args, publish_or_log, RosNode,
};
use sextant_nodes::{config, params};
use sextant_pipeline::estimator::{Estimator, EstimatorConfig};
use sextant_pipeline::tf;
use std::process::ExitCode;
use std::sync::{Arc, Mutex};

fn run() -> Result<()> {
    let args = parse_args("attitude_estimator", "identifies stars (lost in space, tracking) and solves attitude")?;
    init_logging(args.ros.log_level.as_deref());
    let names = names_from_args(&args.ros, "attitude_estimator")?;
    let loaded: config::Loaded<EstimatorConfig> = config::load_node(&args, &names.fully_qualified())?;
    if args.print_config {
        print!("{}", loaded.to_toml()?);
        return Ok(());
    }
    let options = params::options(&params::for_node(&loaded, &[])?);
    let cfg = loaded.node.clone();
    let catalog = cfg.catalog.load()?;
    let t0 = std::time::Instant::now();
    let mut est = Estimator::new(cfg, catalog)?;
    log::info!("identification database ready in {:.2} s", t0.elapsed().as_secs_f64());
    let mut ros = RosNode::start_with(names, options, &loaded.dds)?;
    let stars = ros.subscribe_to::<StarObservations>(&graph::STARS)?;
    let infos = ros.subscribe_to::<CameraInfo>(&graph::CAMERA_INFO)?;
    let imus = ros.subscribe_to::<Imu>(&graph::IMU)?;
    let mut imu_refused = 0u64;
    let odometry = ros.subscribe_to::<Odometry>(&graph::ODOMETRY)?;
    let mut odometry_refused = 0u64;
    let attitude = ros.publisher_on::<AttitudeSolution>(&graph::ATTITUDE)?;
    let pose = ros.publisher_on::<PoseStamped>(&graph::POSE)?;
    let pose_cov = ros.publisher_on::<PoseWithCovarianceStamped>(&graph::POSE_WITH_COVARIANCE)?;
    let tf_cfg = est.config().tf.clone();
    let (tf_pub, tf_static_pub) = if tf_cfg.publish {
        let dynamic = ros.publisher_on::<TFMessage>(&graph::TF)?;
        let fixed = ros.publisher_on::<TFMessage>(&graph::TF_STATIC)?;
        let now = runtime::wall_stamp();
        if let Some(mount) = tf::static_mount(&tf_cfg, now)? {
            // Transient-local: a listener that joins later still gets it.
            publish_or_log(&fixed, mount, "tf_static");
        }
        (Some(dynamic), Some(fixed))
    } else {
        (None, None)
    };
    let health = Arc::new(Mutex::new(Health::new("attitude solutions", std::time::Instant::now())));
    diagnostics::spawn(&mut ros, health.clone())?;
    let mut failures_in_a_row = 0u32;
    let mut frame_mismatch_warned = false;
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
            let frame = &list.header.frame_id;
            if tf_pub.is_some()
                && tf_cfg.has_mount()
                && !frame.is_empty()
                && *frame != tf_cfg.sensor_frame_id
                && !frame_mismatch_warned
            {
                frame_mismatch_warned = true;
                log::warn!(
                    "star lists come in frame '{frame}' but tf.sensor_frame_id is '{}': the mount on /tf_static \
                     (tf.base_frame_id -> '{}') is not that sensor's (set tf.sensor_frame_id)",
                    tf_cfg.sensor_frame_id,
                    tf_cfg.sensor_frame_id
                );
            }
            drain_gyro(&imus, &mut imu_refused, |imu| est.set_gyro(imu));
            drain_samples(&odometry, "orbit/odometry state", &mut odometry_refused, |o| est.set_odometry(o));
            let sol = est.process(&list);
            if let Ok(mut h) = health.lock() {
                h.frame(sol.solve_time_ms, std::time::Instant::now());
                failures_in_a_row = if sol.valid { 0 } else { failures_in_a_row + 1 };
                h.warn((failures_in_a_row >= Health::WARN_AFTER_FAILURES).then(|| {
                    format!(
                        "lost in space failed on {failures_in_a_row} frames in a row ({} stars in the last)",
                        sol.stars_observed
                    )
                }));
                h.set("solved", solved + u64::from(sol.valid));
                h.set("unsolved", unsolved + u64::from(!sol.valid));
                h.set(
                    "mode",
                    match sol.mode {
                        AttitudeSolution::MODE_TRACKING => "tracking",
                        AttitudeSolution::MODE_LOST_IN_SPACE => "lost in space",
                        _ => "none",
                    },
                );
                h.set("stars identified", sol.matched_catalog_id.len());
                h.set("tracking propagated by the gyro", est.gyro_propagations());
                h.set("imu samples refused", imu_refused);
                h.set("odometry states refused", odometry_refused);
            }
            if sol.valid {
                solved += 1;
                if let Some(p) = tf::pose_with_covariance(&sol) {
                    publish_or_log(&pose_cov, p, "pose_with_covariance");
                }
                if let (Some(p), Some(t)) = (&tf_pub, tf::estimate_transform(&tf_cfg, &sol, &list.header.frame_id)) {
                    publish_or_log(p, t, "tf");
                }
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
    drop(tf_static_pub);
    log::info!(
        "{solved} frames solved, {unsolved} without a solution, {unreadable} unreadable; {} tracked by the gyro",
        est.gyro_propagations()
    );
    Ok(())
}

fn main() -> ExitCode {
    sextant_nodes::runtime::exit_code("attitude_estimator", run())
}
