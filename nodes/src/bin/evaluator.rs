//! `evaluator`: scores star lists and attitudes against the simulator's truth and publishes
//! `star_tracker/centroid_error` and `star_tracker/attitude_error` per frame.

use anyhow::Result;
use ros2_client::NodeOptions;
use sextant_msgs::sextant::{AttitudeError, AttitudeSolution, CentroidError, SkyTruth, StarObservations};
use sextant_nodes::evaluator::{Evaluator, EvaluatorConfig, Outputs};
use sextant_nodes::runtime::{init_logging, names_from_args, parse_args, publish_or_log, RosNode};
use sextant_nodes::{config, qos};
use std::process::ExitCode;

enum In {
    Truth(SkyTruth),
    Stars(StarObservations),
    Attitude(AttitudeSolution),
    Bad(String),
}

#[derive(Default)]
struct Summary {
    frames: u64,
    solved: u64,
    wrong: u64,
    sum_xb2: f64,
    sum_roll2: f64,
    sum_nees: f64,
    sum_centroid2: f64,
    centroid_frames: u64,
}

fn run() -> Result<()> {
    let args = parse_args("evaluator", "scores star lists and attitudes against the simulator's truth")?;
    init_logging(args.ros.log_level.as_deref());
    let names = names_from_args(&args.ros, "evaluator")?;
    let cfg: EvaluatorConfig = config::load(&args, &names.fully_qualified())?;
    if args.print_config {
        print!("{}", toml::to_string_pretty(&cfg)?);
        return Ok(());
    }
    let mut ev = Evaluator::new(cfg);
    let mut ros = RosNode::start(names, NodeOptions::new())?;
    let truth = ros.subscription::<SkyTruth>("star_tracker/truth", qos::results())?;
    let stars = ros.subscription::<StarObservations>("star_tracker/stars", qos::results())?;
    let attitude = ros.subscription::<AttitudeSolution>("star_tracker/attitude", qos::results())?;
    let att_err = ros.publisher::<AttitudeError>("star_tracker/attitude_error", qos::results())?;
    let cen_err = ros.publisher::<CentroidError>("star_tracker/centroid_error", qos::results())?;
    let mut s = Summary::default();
    smol::block_on(async {
        loop {
            let next = smol::future::or(
                async {
                    truth.async_take().await.map(|(m, _)| In::Truth(m)).unwrap_or_else(|e| In::Bad(format!("{e:?}")))
                },
                smol::future::or(
                    async {
                        stars
                            .async_take()
                            .await
                            .map(|(m, _)| In::Stars(m))
                            .unwrap_or_else(|e| In::Bad(format!("{e:?}")))
                    },
                    async {
                        attitude
                            .async_take()
                            .await
                            .map(|(m, _)| In::Attitude(m))
                            .unwrap_or_else(|e| In::Bad(format!("{e:?}")))
                    },
                ),
            );
            let Some(msg) = ros.shutdown.race(next).await else { break };
            let out: Outputs = match msg {
                In::Truth(m) => ev.on_truth(m),
                In::Stars(m) => ev.on_stars(m),
                In::Attitude(m) => ev.on_attitude(m),
                In::Bad(e) => {
                    log::warn!("skipping an unreadable message: {e}");
                    continue;
                }
            };
            for c in out.centroid {
                if c.rms_error_px.is_finite() {
                    s.sum_centroid2 += c.rms_error_px.powi(2);
                    s.centroid_frames += 1;
                }
                publish_or_log(&cen_err, c, "centroid error");
            }
            for a in out.attitude {
                s.frames += 1;
                if a.valid {
                    s.solved += 1;
                    s.wrong += u64::from(a.wrong_identification);
                    s.sum_xb2 += a.cross_boresight_arcsec.powi(2);
                    s.sum_roll2 += a.roll_arcsec.powi(2);
                    if a.nees.is_finite() {
                        s.sum_nees += a.nees;
                    }
                }
                publish_or_log(&att_err, a, "attitude error");
            }
        }
    });
    let n = s.solved.max(1) as f64;
    log::info!(
        "{} frames scored: {} solved ({} with a wrong id), RMS {:.2}\" cross-boresight, {:.2}\" roll, mean NEES {:.2}; centroid RMS {:.3} px; {} frames evicted incomplete",
        s.frames,
        s.solved,
        s.wrong,
        (s.sum_xb2 / n).sqrt(),
        (s.sum_roll2 / n).sqrt(),
        s.sum_nees / n,
        (s.sum_centroid2 / s.centroid_frames.max(1) as f64).sqrt(),
        ev.evicted
    );
    Ok(())
}

fn main() -> ExitCode {
    sextant_nodes::runtime::exit_code("evaluator", run())
}
