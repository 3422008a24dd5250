//! The frame chain: one frame — rendered or read — through the measurement nodes' own logic,
//! the centroider's detection and star list ([`Centroider::measure`]) and the estimator's
//! identification, tracking ([`sextant_core::measure::tracker::Tracker`]) and attitude
//! ([`Estimator::process`]), each solution fed back to the centroider for the next frame's smear
//! prediction, as `star_tracker/attitude` does between the DDS nodes.
//!
//! The DDS nodes run the two halves in two processes; every other door that runs frames runs
//! them here: `sextant solve --benchmark` and its rate sweep, campaigns
//! (`sextant_campaign::Chain`), and the scores come from [`crate::score`]. A capability added to
//! either node (planets set aside, aberration, deskewing, a new detector step) reaches them all.
//! Images of unknown cameras (`sextant solve IMAGE`, Python's `solve_image`) go through
//! [`crate::image_solve`], which estimates the camera first and then identifies with the same
//! core functions.

use crate::centroider::{Centroider, CentroiderConfig};
use crate::estimator::{Estimator, EstimatorConfig};
use anyhow::Result;
use sextant_core::catalog::Catalog;
use sextant_core::image::Frame;
use sextant_core::instrument::InstrumentModel;
use sextant_core::measure::detect::DetectionConfig;
use sextant_core::measure::identify::Database;
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::geometry_msgs::Vector3;
use sextant_msgs::sensor_msgs::Imu;
use sextant_msgs::sextant::{AttitudeSolution, StarObservations};
use sextant_msgs::std_msgs::Header;
use std::sync::Arc;
use std::time::Instant;

/// The centroider and the estimator of one star tracker head, run in turn.
pub struct Chain {
    centroider: Centroider,
    estimator: Estimator,
}

/// What the chain made of one frame.
#[derive(Clone, Debug)]
pub struct ChainFrame {
    /// The star list (every detection, flagged or not), as `star_tracker/stars` carries it.
    pub stars: StarObservations,
    /// The estimator's answer, as `star_tracker/attitude` carries it.
    pub solution: AttitudeSolution,
    /// Seconds spent detecting and centroiding.
    pub measure_s: f64,
    /// Seconds spent identifying and solving.
    pub solve_s: f64,
}

impl Chain {
    /// A chain of the two nodes as configured.
    pub fn new(centroider: Centroider, estimator: Estimator) -> Chain {
        Chain { centroider, estimator }
    }

    /// A chain for a camera the instrument model describes: the centroider with `detection`
    /// (its algorithm included) and the other settings at their defaults, the estimator with
    /// `estimator`'s settings for that camera over `catalog` (and `db`, built for the camera,
    /// when given; else built).
    pub fn for_instrument(
        instrument: &InstrumentModel,
        detection: &DetectionConfig,
        estimator: EstimatorConfig,
        catalog: Arc<Catalog>,
        db: Option<Arc<Database>>,
    ) -> Result<Chain> {
        let centroider = Centroider::new(&CentroiderConfig {
            algorithm: detection.algorithm.name().to_string(),
            detection: *detection,
            model: *instrument,
            ..Default::default()
        })?;
        let estimator = Estimator::sharing(EstimatorConfig { camera: instrument.camera, ..estimator }, catalog, db)?;
        Ok(Chain { centroider, estimator })
    }

    /// The centroider.
    pub fn centroider(&self) -> &Centroider {
        &self.centroider
    }

    /// The estimator.
    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    /// Give both halves a gyro sample (`imu`).
    pub fn set_gyro(&mut self, imu: &Imu) -> Result<()> {
        self.centroider.set_gyro(imu)?;
        self.estimator.set_gyro(imu)?;
        Ok(())
    }

    /// Give the estimator an orbit state (`orbit/odometry`, for `environment.orbit.kind =
    /// "external"`); errors say why it was refused.
    pub fn set_odometry(&mut self, odometry: &sextant_msgs::nav_msgs::Odometry) -> Result<()> {
        self.estimator.set_odometry(odometry)
    }

    /// Detect and centroid `frame`, stamped `stamp` (the rate the centroider knows applied).
    pub fn measure(&self, frame: &Frame, stamp: Time) -> Result<StarObservations> {
        self.centroider.measure(frame, &Header { stamp, frame_id: "star_tracker".into() }, Instant::now())
    }

    /// Identify and solve a star list, and tell the centroider the answer.
    pub fn solve(&mut self, stars: &StarObservations) -> Result<AttitudeSolution> {
        let solution = self.estimator.process(stars);
        self.centroider.set_solution(&solution)?;
        Ok(solution)
    }

    /// One frame through both halves.
    pub fn process(&mut self, frame: &Frame, stamp: Time) -> Result<ChainFrame> {
        let t0 = Instant::now();
        let stars = self.measure(frame, stamp)?;
        let t1 = Instant::now();
        let solution = self.solve(&stars)?;
        Ok(ChainFrame { stars, solution, measure_s: (t1 - t0).as_secs_f64(), solve_s: t1.elapsed().as_secs_f64() })
    }
}

/// A gyro sample of `rate_sensor_rad_s` (sensor frame, rad/s) at `stamp`, in the default
/// sensor frame (`star_tracker`): the perfect gyro of `--gyro` and campaigns' `gyro = true`.
pub fn perfect_gyro(stamp: Time, rate_sensor_rad_s: [f64; 3]) -> Imu {
    let [x, y, z] = rate_sensor_rad_s;
    Imu {
        header: Header { stamp, frame_id: crate::gyro::GyroConfig::default().sensor_frame_id },
        angular_velocity: Vector3 { x, y, z },
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convert::{header, image_from_frame};
    use crate::score::{score_solution, Outcome};
    use sextant_core::attitude::Attitude;
    use sextant_core::catalog::default_synthetic_catalog;
    use sextant_core::measure::identify::propagate;
    use sextant_core::sim::frame::{FixedPattern, FrameModel};
    use sextant_core::sim::sky::stars_in_view;

    /// The chain gives the nodes' answer: the same star list and attitude as the centroider and
    /// the estimator driven by messages, lost in space first and tracking after.
    #[test]
    fn the_chain_answers_as_the_two_nodes_do() {
        let cat = default_synthetic_catalog().unwrap();
        let model = FrameModel::default();
        let pattern = FixedPattern::new(&model);
        let instrument = model.instrument();
        let mut centroider = Centroider::new(&CentroiderConfig::default()).unwrap();
        let mut estimator = Estimator::new(Default::default(), cat.clone()).unwrap();
        let mut chain = Chain::for_instrument(
            &instrument,
            &DetectionConfig::default(),
            Default::default(),
            Arc::new(cat.clone()),
            None,
        )
        .unwrap();
        let start = Attitude::from_ra_dec_roll_deg(40.0, 20.0, 0.0).unwrap();
        let w = [0.0, 0.002, 0.0];
        let mut modes = Vec::new();
        for k in 0..3 {
            let stamp = Time::from_nanos(k * 100_000_000);
            let att = propagate(&start, w, k as f64 * 0.1);
            let truth = stars_in_view(&cat, &model, &att, w, 7.5, 6.0).unwrap();
            let pixel_stars: Vec<_> = truth.iter().map(|t| t.pixel_star()).collect();
            let frame = model.render(&pixel_stars, &pattern, 5, k as u64).unwrap();
            let stars = centroider.process(&image_from_frame(&frame, header(stamp, "star_tracker"))).unwrap();
            let sol = estimator.process(&stars);
            centroider.set_solution(&sol).unwrap();
            let got = chain.process(&frame, stamp).unwrap();
            // (Debug text: the flagged detections' NaN fields are equal there.)
            assert_eq!(format!("{:?}", got.stars.stars), format!("{:?}", stars.stars), "frame {k}");
            assert_eq!(
                (got.solution.valid, got.solution.mode, &got.solution.matched_catalog_id),
                (sol.valid, sol.mode, &sol.matched_catalog_id)
            );
            assert_eq!(got.solution.inertial_from_sensor, sol.inertial_from_sensor);
            let s = score_solution(&got.solution, &got.stars, &att, &truth, instrument.camera.focal_length_px());
            assert_eq!(s.outcome, Outcome::Solved, "frame {k}: {s:?}");
            assert!(s.cross_boresight_arcsec.unwrap() < 5.0, "{s:?}");
            modes.push(got.solution.mode);
        }
        assert_eq!(modes[0], AttitudeSolution::MODE_LOST_IN_SPACE);
        assert_eq!(modes[1..], [AttitudeSolution::MODE_TRACKING; 2]);
        assert!(chain.estimator().tracker().rate().is_some(), "two solutions give a rate");
    }
}
