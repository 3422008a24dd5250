//! `evaluator`: scores star lists and attitudes against the simulator's truth and publishes a
//! centroid error and an attitude error per frame (`graph::CENTROID_ERROR`,
//! `graph::ATTITUDE_ERROR`); its closing line is `sextant_pipeline::evaluator::Scores`.

use anyhow::Result;
use sextant_msgs::sextant::{AttitudeError, AttitudeSolution, CentroidError, SkyTruth, StarObservations};
use sextant_nodes::graph;
use sextant_nodes::runtime::{init_logging, names_from_args, parse_args, publish_or_log, RosNode};
use sextant_nodes::{config, params};
use sextant_pipeline::evaluator::{Evaluator, EvaluatorConfig, Outputs, Scores};
use std::process::ExitCode;

enum In {
    Truth(SkyTruth),
    Stars(StarObservations),
    Attitude(AttitudeSolution),
    Bad(String),
}

fn run() -> Result<()> {
    let args = parse_args("evaluator", "scores star lists and attitudes against the simulator's truth")?;
    init_logging(args.ros.log_level.as_deref());
    let names = names_from_args(&args.ros, "evaluator")?;
    let loaded: config::Loaded<EvaluatorConfig> = config::load_node(&args, &names.fully_qualified())?;
    if args.print_config {
        print!("{}", loaded.to_toml()?);
        return Ok(());
    }
    let options = params::options(&params::for_node(&loaded, &[])?);
    let mut ev = Evaluator::new(loaded.node.clone());
    let mut ros = RosNode::start_with(names, options, &loaded.dds)?;
    let truth = ros.subscribe_to::<SkyTruth>(&graph::TRUTH)?;
    let stars = ros.subscribe_to::<StarObservations>(&graph::STARS)?;
    let attitude = ros.subscribe_to::<AttitudeSolution>(&graph::ATTITUDE)?;
    let att_err = ros.publisher_on::<AttitudeError>(&graph::ATTITUDE_ERROR)?;
    let cen_err = ros.publisher_on::<CentroidError>(&graph::CENTROID_ERROR)?;
    let mut s = Scores::default();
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
                s.add_centroid(&c);
                publish_or_log(&cen_err, c, "centroid error");
            }
            for a in out.attitude {
                s.add_frame(a.valid);
                s.add_attitude(&a);
                publish_or_log(&att_err, a, "attitude error");
            }
            for (stamp_s, axes) in out.attitude_axes {
                s.add_error_axes(stamp_s, axes);
            }
        }
    });
    log::info!(
        "{} frames scored: {} solved ({} with a wrong id), RMS {:.2}\" cross-boresight, {:.2}\" roll, mean NEES {:.2}; centroid RMS {:.3} px; {} frames evicted incomplete",
        s.frames,
        s.solved,
        s.wrong,
        s.cross_boresight_rms_arcsec(),
        s.roll_rms_arcsec(),
        s.mean_nees(),
        s.centroid_rms_px(),
        ev.evicted
    );
    let t = s.error_terms();
    log::info!(
        "error terms (ECSS-E-ST-60-20C) over {} frames, x / y / roll: bias {:.2} / {:.2} / {:.2}\", low-frequency {:.2} / {:.2} / {:.2}\", temporal noise (NEA) {:.2} / {:.2} / {:.2}\"",
        t.frames,
        t.bias[0],
        t.bias[1],
        t.bias[2],
        t.low_frequency[0],
        t.low_frequency[1],
        t.low_frequency[2],
        t.nea[0],
        t.nea[1],
        t.nea[2]
    );
    Ok(())
}

fn main() -> ExitCode {
    sextant_nodes::runtime::exit_code("evaluator", run())
}
