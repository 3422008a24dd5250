//! A star-tracker system of several optical heads on one spacecraft: each head is a
//! [`crate::chain::Chain`] (its own camera, detection, identification and tracking), mounted in the
//! body by `body_from_sensor`; every tick each head solves alone, then every identified star of
//! every head enters one Wahba problem in the body frame (`sextant_core::measure::wahba`), so the
//! fused attitude is as good about each head's boresight (its weak roll axis) as the other heads'
//! cross-boresight axes make it.
//!
//! # Conventions
//! `body_from_sensor` rotates a head's sensor-frame vectors into the body frame (the TF edge
//! `base_link → star_tracker`, `docs/conventions.md`); the fused attitude is `inertial_from_body`
//! and its covariance is in body axes, rad². A head's stars enter the fusion with the sigma of its
//! centroid covariance (`σ = sqrt((σxx² + σyy²)/2) / f`, as the estimator weighs them) against
//! their catalog directions at the catalog's epoch of use.
//!
//! With an orbit's aberration correction on, a head's stars are fused against their apparent
//! places by the velocity its estimator used (`AttitudeSolution.aberration_velocity_icrf_m_s`).
//!
//! Not yet: heads in the DDS graph and the simulator node (one image topic per head), tracking
//! across heads, `sextant eval` per head.

use crate::chain::{Chain, ChainFrame};
use crate::convert::attitude_from_msg;
use anyhow::{ensure, Result};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use sextant_core::attitude::Attitude;
use sextant_core::catalog::Catalog;
use sextant_core::image::Frame;
use sextant_core::measure::wahba::{solve_svd, VectorPair};
use sextant_core::world::aberration::apparent_from_catalog;
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::sextant::AttitudeSolution;
use std::collections::HashMap;

/// One optical head: its chain and its mounting.
pub struct Head {
    /// A name for reasons and reports (`head_a`, ...).
    pub name: String,
    /// The head's orientation in the body.
    pub body_from_sensor: UnitQuaternion<f64>,
    /// Its centroider and estimator.
    pub chain: Chain,
}

/// What the system made of one tick.
#[derive(Clone, Debug)]
pub struct Fused {
    /// Each head's own result, in head order.
    pub heads: Vec<ChainFrame>,
    /// The body attitude from every identified head's stars together, `inertial_from_body`;
    /// `None` when no head identified its stars.
    pub inertial_from_body: Option<Attitude>,
    /// Its covariance, body axes, rad² (widened by the a posteriori variance factor when the
    /// residuals reject the stars' sigmas, as a head's own).
    pub covariance_body_rad2: Matrix3<f64>,
    /// The heads whose stars were used.
    pub heads_used: Vec<usize>,
    /// Stars in the fused solution.
    pub stars_used: usize,
    /// Why each unused head was not used (`"head_b: the Sun 20.0° from the boresight ..."`).
    pub reasons: Vec<String>,
}

/// Several heads and the catalog their identifications name.
pub struct HeadSystem {
    heads: Vec<Head>,
    directions: HashMap<u32, Vector3<f64>>,
}

impl HeadSystem {
    /// A system of `heads` over `catalog` (the one their estimators identify with). Errors
    /// without a head or with two heads of one name.
    pub fn new(heads: Vec<Head>, catalog: &Catalog) -> Result<HeadSystem> {
        ensure!(!heads.is_empty(), "a head system needs at least one head");
        for (i, h) in heads.iter().enumerate() {
            ensure!(!heads[..i].iter().any(|o| o.name == h.name), "two heads are named '{}'", h.name);
        }
        let (c, e) = (catalog.catalog_epoch_jyear(), catalog.epoch_jyear());
        let directions = catalog.stars().iter().map(|s| (s.hip, s.direction_at(c, e))).collect();
        Ok(HeadSystem { heads, directions })
    }

    /// The heads.
    pub fn heads(&self) -> &[Head] {
        &self.heads
    }

    /// One tick: `frames[h]` is head `h`'s frame, all at `stamp`; every head solves, all of
    /// them are fused.
    pub fn process(&mut self, frames: &[Frame], stamp: Time) -> Result<Fused> {
        let heads = self.solve_each(frames, stamp)?;
        let all: Vec<usize> = (0..heads.len()).collect();
        Ok(self.fuse(heads, &all))
    }

    /// Every head's own result for one tick (`frames[h]` is head `h`'s, all at `stamp`).
    pub fn solve_each(&mut self, frames: &[Frame], stamp: Time) -> Result<Vec<ChainFrame>> {
        ensure!(frames.len() == self.heads.len(), "{} frames for {} heads", frames.len(), self.heads.len());
        self.heads.iter_mut().zip(frames).map(|(head, frame)| head.chain.process(frame, stamp)).collect()
    }

    /// Fuse the heads `which` of one tick's results (`heads[h]` is head `h`'s): the stars of
    /// each of them that solved, in the body frame, against their catalog directions (apparent
    /// ones, by the velocity the head's estimator corrected aberration with, when it did).
    pub fn fuse(&self, heads: Vec<ChainFrame>, which: &[usize]) -> Fused {
        let mut out = Fused {
            heads: Vec::new(),
            inertial_from_body: None,
            covariance_body_rad2: Matrix3::from_element(f64::NAN),
            heads_used: Vec::new(),
            stars_used: 0,
            reasons: Vec::new(),
        };
        let mut pairs = Vec::new();
        for &h in which {
            let (Some(head), Some(r)) = (self.heads.get(h), heads.get(h)) else { continue };
            let sol = &r.solution;
            if !sol.valid {
                out.reasons.push(format!("{}: {}", head.name, sol.invalid_reason));
                continue;
            }
            let f_px = head.chain.estimator().camera().focal_length_px();
            let v = &sol.aberration_velocity_icrf_m_s;
            let velocity =
                (sol.aberration_correction == AttitudeSolution::ABERRATION_ORBIT).then(|| Vector3::new(v.x, v.y, v.z));
            let before = pairs.len();
            for (&oi, hip) in sol.matched_observation_index.iter().zip(&sol.matched_catalog_id) {
                let (Some(s), Some(catalog_dir)) = (r.stars.stars.get(oi as usize), self.directions.get(hip)) else {
                    continue;
                };
                let d = Vector3::new(s.direction_sensor.x, s.direction_sensor.y, s.direction_sensor.z);
                let var = 0.5 * (s.covariance_px2[0] + s.covariance_px2[3]);
                let reference = match velocity {
                    Some(v) => match apparent_from_catalog(*catalog_dir, v) {
                        Ok(a) => a,
                        Err(_) => continue,
                    },
                    None => *catalog_dir,
                };
                if !(d.norm() > 0.5 && var > 0.0 && var.is_finite()) {
                    continue;
                }
                pairs.push(VectorPair {
                    body: head.body_from_sensor * d.normalize(),
                    reference,
                    sigma_rad: var.sqrt() / f_px,
                });
            }
            if pairs.len() > before {
                out.heads_used.push(h);
            }
        }
        if let Ok(sol) = solve_svd(&pairs) {
            out.inertial_from_body = Some(sol.attitude);
            out.covariance_body_rad2 = sol.covariance_rad2 * sol.variance_factor();
            out.stars_used = sol.matched;
        }
        out.heads = heads;
        out
    }

    /// Head `h`'s own attitude as the body's: its `inertial_from_sensor` times its mounting's
    /// inverse, when it solved.
    pub fn body_attitude_of(&self, fused: &Fused, h: usize) -> Option<Attitude> {
        let sol = &fused.heads.get(h)?.solution;
        let a = attitude_from_msg(&sol.inertial_from_sensor).ok().filter(|_| sol.valid)?;
        Some(Attitude::from_unit_quaternion(a.inertial_from_sensor() * self.heads[h].body_from_sensor.inverse()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::EstimatorConfig;
    use crate::score::attitude_nees;
    use sextant_core::measure::detect::DetectionConfig;
    use sextant_core::sim::frame::{FixedPattern, FrameModel};
    use sextant_core::sim::sky::stars_in_view;
    use sextant_core::units::ARCSEC_PER_RAD;
    use std::sync::Arc;

    /// Two heads 90° apart (the second's boresight along the body's +x): the fused attitude's
    /// 1-sigma is within 2x on every body axis where one head's roll is ~10x its cross-boresight,
    /// and its NEES is that of an honest covariance over 300 ticks at random attitudes.
    #[test]
    fn two_heads_at_90_degrees_fix_the_roll_and_stay_honest() {
        let catalog = Arc::new(crate::CatalogConfig::default().load().unwrap());
        let model = FrameModel::default();
        let pattern = FixedPattern::new(&model);
        let instrument = model.instrument();
        let mounts = [UnitQuaternion::identity(), UnitQuaternion::from_scaled_axis(Vector3::y() * 90f64.to_radians())];
        let lost_in_space = EstimatorConfig { max_track_gap_s: 0.0, ..Default::default() };
        let db = Arc::new(sextant_core::measure::identify::Database::build(
            &catalog,
            sextant_core::measure::identify::IdentifyConfig::for_camera(
                model.camera.half_diagonal_fov_rad(),
                model.camera.focal_length_px(),
            ),
        ));
        let heads = ["head_a", "head_b"]
            .iter()
            .zip(mounts)
            .map(|(name, body_from_sensor)| Head {
                name: name.to_string(),
                body_from_sensor,
                chain: Chain::for_instrument(
                    &instrument,
                    &DetectionConfig::default(),
                    lost_in_space.clone(),
                    catalog.clone(),
                    Some(db.clone()),
                )
                .unwrap(),
            })
            .collect();
        let mut system = HeadSystem::new(heads, &catalog).unwrap();
        let mut rng = sextant_core::rng::stream(33, &[]);
        let (mut nees, mut fused_sigma, mut single_ratio) = (Vec::new(), Vec::new(), Vec::new());
        let ticks: u64 = 300;
        for k in 0..ticks {
            let body = Attitude::random(&mut rng);
            let frames: Vec<Frame> = mounts
                .iter()
                .enumerate()
                .map(|(h, m)| {
                    let sensor = Attitude::from_unit_quaternion(body.inertial_from_sensor() * m);
                    let stars = stars_in_view(&catalog, &model, &sensor, [0.0; 3], 7.5, 6.0).unwrap();
                    let px: Vec<_> = stars.iter().map(|t| t.pixel_star()).collect();
                    model.render(&px, &pattern, 33, (k << 1) | h as u64).unwrap()
                })
                .collect();
            let fused = system.process(&frames, Time::default()).unwrap();
            // One head's own covariance: roll against cross-boresight.
            if let Some(sol) = fused.heads.iter().map(|r| &r.solution).find(|s| s.valid) {
                let c = sol.covariance_rad2;
                single_ratio.push((c[8] / (0.5 * (c[0] + c[4]))).sqrt());
            }
            if fused.heads_used.len() < 2 {
                continue;
            }
            let est = fused.inertial_from_body.unwrap();
            let c = fused.covariance_body_rad2;
            let sigmas = [c[(0, 0)].sqrt(), c[(1, 1)].sqrt(), c[(2, 2)].sqrt()];
            fused_sigma
                .push(sigmas.iter().copied().fold(0.0, f64::max) / sigmas.iter().copied().fold(f64::MAX, f64::min));
            nees.push(attitude_nees(&body, &est, &c).unwrap());
            // The fused error is at the heads' cross-boresight level on every axis.
            let e = crate::score::error_axes_rad(&body, &est) * ARCSEC_PER_RAD;
            assert!(e.norm() < 10.0, "tick {k}: fused error {e:?}″");
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let n = nees.len();
        let (mean_nees, ratio, single) = (mean(&nees), mean(&fused_sigma), mean(&single_ratio));
        eprintln!(
            "two heads at 90°: {n} of {ticks} ticks fused; mean NEES {mean_nees:.2}; largest/smallest body-axis \
             1-sigma {ratio:.2} (one head's roll/cross-boresight: {single:.1})"
        );
        assert!(n as u64 >= ticks - 10, "{n} ticks with both heads");
        // NEES: mean 3 for an honest covariance; its standard error over n ticks is sqrt(6/n).
        assert!((2.5..=3.5).contains(&mean_nees), "mean NEES {mean_nees}");
        assert!(ratio < 2.0, "fused 1-sigma ratio {ratio}");
        assert!(single > 5.0, "one head's roll/cross-boresight {single}");
    }

    #[test]
    fn a_system_needs_heads_with_distinct_names() {
        let catalog = sextant_core::catalog::default_synthetic_catalog().unwrap();
        assert!(HeadSystem::new(Vec::new(), &catalog).is_err());
        let head = |name: &str| Head {
            name: name.into(),
            body_from_sensor: UnitQuaternion::identity(),
            chain: Chain::for_instrument(
                &Default::default(),
                &DetectionConfig::default(),
                EstimatorConfig::default(),
                Arc::new(catalog.clone()),
                None,
            )
            .unwrap(),
        };
        let e = HeadSystem::new(vec![head("a"), head("a")], &catalog).err().unwrap().to_string();
        assert!(e.contains("two heads are named 'a'"), "{e}");
    }
}
