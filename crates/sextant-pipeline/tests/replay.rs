//! `sextant eval`'s replay is the live graph's frame chain run one frame at a time: each
//! solution fed back to the centroider (its smear prediction from the last two solutions), the
//! bag's gyro samples to both halves. Checked on a 1°/s slew (a 5 px smear, above the 4 px from
//! which the centroider predicts it) against a `Chain` driven frame by frame by hand, on 1 and 3
//! threads (blocks of 8 and 24 frames, so the frames centroided ahead with a stale motion must
//! be measured again), with and without a gyro in the bag.

use sextant_bag::{cdr, read_bag, Flow};
use sextant_core::attitude::Attitude;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_msgs::sensor_msgs::{Image, Imu};
use sextant_pipeline::centroider::{Centroider, CentroiderConfig, RateSource};
use sextant_pipeline::chain::Chain;
use sextant_pipeline::convert::frame_from_image;
use sextant_pipeline::environment::EnvironmentConfig;
use sextant_pipeline::estimator::{Estimator, EstimatorConfig};
use sextant_pipeline::replay::{self, Recording};
use sextant_pipeline::sky_simulator::SkySimulatorConfig;
use sextant_pipeline::CatalogConfig;

/// One frame of one algorithm, as compared: the star list's text (NaN fields of flagged
/// detections compare equal there), validity, mode, matched stars and the attitude.
type Answer = (String, bool, u8, Vec<u32>, [f64; 4]);

fn answer(stars: &sextant_msgs::sextant::StarObservations, sol: &sextant_msgs::sextant::AttitudeSolution) -> Answer {
    let q = &sol.inertial_from_sensor;
    (format!("{:?}", stars.stars), sol.valid, sol.mode, sol.matched_catalog_id.clone(), [q.x, q.y, q.z, q.w])
}

#[test]
fn the_replay_answers_as_the_chain_frame_by_frame_on_any_thread_count() {
    let catalog = CatalogConfig::default().load().expect("Hipparcos");
    let start = Attitude::from_ra_dec_roll_deg(83.8, -1.2, 0.0).expect("attitude");
    let rate = [1.0f64.to_radians(), 0.0, 0.0];
    let algorithms = [AlgorithmId::GaussFit, AlgorithmId::Cog];
    let dir = tempfile::tempdir().expect("tempdir");
    for gyro in [false, true] {
        let bag = dir.path().join(format!("slew-{gyro}.mcap"));
        replay::write_simulated_bag(&bag, 30, SkySimulatorConfig::default(), catalog.clone(), &start, rate, gyro)
            .expect("bag");
        let rec = Recording::load(&bag, None, &|| {}).expect("load");
        assert_eq!((rec.frames.len(), rec.imu.len()), (30, if gyro { 30 } else { 0 }));
        let (instrument, _) = rec.instrument().expect("instrument");

        // By hand: each frame through a chain, the gyro samples up to its stamp first.
        let mut images: Vec<Image> = Vec::new();
        let mut imu: Vec<Imu> = Vec::new();
        read_bag(&bag, |m| {
            if m.topic == "/star_tracker/image" {
                images.push(cdr::decode(&m.data).expect("image"));
            } else if m.topic == "/imu" {
                imu.push(cdr::decode(&m.data).expect("imu"));
            }
            Flow::Continue
        })
        .expect("read");
        let mut by_hand: Vec<Vec<Answer>> = vec![Vec::new(); algorithms.len()];
        let mut sources: Vec<Option<RateSource>> = Vec::new();
        for (ai, alg) in algorithms.iter().enumerate() {
            let centroider = Centroider::new(&CentroiderConfig {
                algorithm: alg.name().to_string(),
                model: instrument,
                use_camera_info: false,
                ..Default::default()
            })
            .expect("centroider");
            let estimator = Estimator::new(
                EstimatorConfig { camera: instrument.camera, use_camera_info: false, ..Default::default() },
                catalog.clone(),
            )
            .expect("estimator");
            let mut chain = Chain::new(centroider, estimator);
            let mut next = 0;
            for img in &images {
                while next < imu.len() && imu[next].header.stamp.as_nanos() <= img.header.stamp.as_nanos() {
                    chain.set_gyro(&imu[next]).expect("gyro sample");
                    next += 1;
                }
                if ai == 0 {
                    sources.push(chain.centroider().motion_at(img.header.stamp).map(|(_, s)| s));
                }
                let f = chain.process(&frame_from_image(img).expect("frame"), img.header.stamp).expect("frame");
                by_hand[ai].push(answer(&f.stars, &f.solution));
            }
        }
        // The smear was predicted, from the gyro or else from the chain's own solutions after the
        // first two frames; and the slew was tracked.
        let expected = if gyro { RateSource::Gyro } else { RateSource::Solutions };
        let predicted = sources.iter().filter(|s| **s == Some(expected)).count();
        assert!(predicted >= 27, "{predicted} of 30 frames had the {expected:?} rate: {sources:?}");
        assert!(by_hand.iter().flatten().filter(|a| a.1).count() >= 58, "solved by hand: {by_hand:?}");

        for threads in [1, 3] {
            let mut replayed: Vec<Vec<Answer>> = vec![Vec::new(); algorithms.len()];
            let r = replay::run(
                &rec,
                &algorithms,
                &instrument,
                &catalog,
                &EnvironmentConfig::default(),
                threads,
                &|| {},
                &mut |f| {
                    for (ai, res) in f.results.iter().enumerate() {
                        let res = res.as_ref().expect("every frame centroided");
                        replayed[ai].push(answer(&res.stars, &res.solution));
                    }
                    Ok(())
                },
            )
            .expect("replay");
            assert_eq!((r.frames, r.refused), (30, 0));
            for (ai, alg) in algorithms.iter().enumerate() {
                for (k, (a, b)) in replayed[ai].iter().zip(&by_hand[ai]).enumerate() {
                    assert_eq!(a, b, "gyro {gyro}, {threads} thread(s), {}: frame {k}", alg.name());
                }
                assert_eq!(replayed[ai].len(), 30);
            }
        }
    }
}
