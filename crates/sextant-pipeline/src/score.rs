//! Scoring against the truth: one set of rules for every door that scores (the live evaluator and
//! `sextant eval` through [`crate::evaluator`], campaigns, `sextant solve --benchmark` and its rate
//! sweep), so a "solved", a "wrong id" or a NEES means the same thing in each of their reports.
//!
//! - A detection **is** a true star when it lies within [`CENTROID_MATCH_RADIUS_PX`] of it
//!   (nearest pairs first, each used once: [`crate::evaluator::pair_nearest`]).
//! - An identification is **right** when every match names the true star of that catalog id
//!   within [`RIGHT_ID_RADIUS_PX`] of the matched observation; one match that is not makes the
//!   frame a wrong identification, whatever the attitude error.
//! - The attitude error is the rotation from the truth to the estimate in sensor axes (x, y
//!   cross-boresight, z roll: `docs/conventions.md`); its NEES under the solution's covariance is
//!   χ² with 3 degrees of freedom for an honest covariance (mean 3, 99.9 % below
//!   [`NEES_999_3DOF`]).
//!
//! Before these were shared, campaigns matched centroids within 2 px (the evaluator 1.5 px) and
//! `solve --benchmark` called a solution wrong when it was 60″ off rather than by its matches;
//! the evaluator's rules were kept (its figures are the graph's, `sextant eval`'s and the docs').

use nalgebra::{Matrix3, Vector3};
use sextant_core::attitude::Attitude;
use sextant_core::measure::identify::{Observed, LOST_IN_SPACE_MIN_STARS};
use sextant_core::sim::sky::TrueStar;
use sextant_msgs::sextant::{AttitudeSolution, StarObservations};

/// A detection within this of a true star is that star, px.
pub const CENTROID_MATCH_RADIUS_PX: f64 = 1.5;
/// A match names the right star when the true star of its catalog id is within this of the
/// matched observation, px.
pub const RIGHT_ID_RADIUS_PX: f64 = 3.0;
/// The 99.9 % point of χ² with 3 degrees of freedom: a NEES above it is an inconsistent
/// covariance at that confidence.
pub const NEES_999_3DOF: f64 = 16.27;

/// The rotation from `truth` to `estimate` in sensor axes (x, y cross-boresight, z roll), rad.
pub fn error_axes_rad(truth: &Attitude, estimate: &Attitude) -> Vector3<f64> {
    (truth.sensor_from_inertial() * estimate.inertial_from_sensor()).scaled_axis()
}

/// The normalised squared error of `estimate` against `truth` under `covariance_rad2` (sensor
/// axes); `None` when the covariance is singular.
pub fn attitude_nees(truth: &Attitude, estimate: &Attitude, covariance_rad2: &Matrix3<f64>) -> Option<f64> {
    nees(&error_axes_rad(truth, estimate), covariance_rad2)
}

/// The normalised squared error of the error rotation `phi_rad` (sensor axes, [`error_axes_rad`])
/// under `covariance_rad2`; `None` when the covariance is singular.
pub fn nees(phi_rad: &Vector3<f64>, covariance_rad2: &Matrix3<f64>) -> Option<f64> {
    covariance_rad2.try_inverse().map(|p_inv| (phi_rad.transpose() * p_inv * phi_rad)[0])
}

/// Whether every match `(observation index, catalog id)` names the true star of that id within
/// [`RIGHT_ID_RADIUS_PX`] of the observation, by angle times the focal length `f_px` (the
/// simulator's truth: campaigns, `solve --benchmark`, its rate sweep).
pub fn matches_are_right(matches: &[(usize, u32)], obs: &[Observed], stars: &[TrueStar], f_px: f64) -> bool {
    matches.iter().all(|&(oi, hip)| is_the_true_star(&obs[oi].direction_sensor, hip, stars, f_px))
}

/// Whether the true star of catalog id `hip` is within [`RIGHT_ID_RADIUS_PX`] of an observation
/// in direction `direction_sensor` (by angle times `f_px`).
fn is_the_true_star(direction_sensor: &Vector3<f64>, hip: u32, stars: &[TrueStar], f_px: f64) -> bool {
    stars.iter().any(|t| {
        t.hip == hip && names_the_right_star(direction_sensor.angle(&Vector3::from(t.direction_sensor)) * f_px)
    })
}

/// Whether a match of an observation `distance_px` (by position, or by angle times the focal
/// length in pixels) from the true star of its catalog id names the right star.
pub fn names_the_right_star(distance_px: f64) -> bool {
    distance_px <= RIGHT_ID_RADIUS_PX
}

/// How a frame with a truth ended (campaigns' `outcome` column, `solve --benchmark`'s counts).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Identified with every match the true star, the attitude solved.
    Solved,
    /// An identification with at least one match that is not the true star there.
    WrongId,
    /// Fewer clean stars than lost in space needs.
    TooFewStars,
    /// Enough stars, no identification (or a frame refused for an exclusion cone).
    NoIdentification,
}

impl Outcome {
    /// The name in results tables.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Solved => "solved",
            Outcome::WrongId => "wrong_id",
            Outcome::TooFewStars => "too_few_stars",
            Outcome::NoIdentification => "no_identification",
        }
    }
}

/// One solution scored against its truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameScore {
    /// How it ended.
    pub outcome: Outcome,
    /// Stars in the solution (0 unless identified).
    pub matches: u32,
    /// Attitude error about the cross-boresight axes, arcseconds (solved frames).
    pub cross_boresight_arcsec: Option<f64>,
    /// Attitude error about the boresight (signed), arcseconds (solved frames).
    pub roll_arcsec: Option<f64>,
    /// NEES of the error under the published covariance (solved frames with a regular one).
    pub nees: Option<f64>,
    /// The identification's chance probability (identified frames).
    pub false_probability: Option<f64>,
}

/// Score the estimator's `solution` of the star list `stars` against the true attitude and the
/// true stars of the frame ([`matches_are_right`] on the matched stars' directions; the error
/// and NEES of the published attitude and covariance): the one judgement of campaigns,
/// `solve --benchmark` and its rate sweep ([`crate::chain`]).
pub fn score_solution(
    solution: &AttitudeSolution,
    stars: &StarObservations,
    truth: &Attitude,
    true_stars: &[TrueStar],
    f_px: f64,
) -> FrameScore {
    let mut score = FrameScore {
        outcome: if (solution.stars_observed as usize) < LOST_IN_SPACE_MIN_STARS {
            Outcome::TooFewStars
        } else {
            Outcome::NoIdentification
        },
        matches: 0,
        cross_boresight_arcsec: None,
        roll_arcsec: None,
        nees: None,
        false_probability: None,
    };
    let attitude = match crate::convert::attitude_from_msg(&solution.inertial_from_sensor) {
        Ok(a) if solution.valid => a,
        _ => return score,
    };
    score.matches = solution.matched_catalog_id.len() as u32;
    score.false_probability = Some(solution.false_probability);
    let right = solution.matched_observation_index.iter().zip(&solution.matched_catalog_id).all(|(&oi, &hip)| {
        stars.stars.get(oi as usize).is_some_and(|s| {
            let d = Vector3::new(s.direction_sensor.x, s.direction_sensor.y, s.direction_sensor.z);
            is_the_true_star(&d, hip, true_stars, f_px)
        })
    });
    if !right {
        score.outcome = Outcome::WrongId;
        return score;
    }
    score.outcome = Outcome::Solved;
    let (cb, roll) = sextant_core::measure::wahba::attitude_error_arcsec(&attitude, truth);
    score.cross_boresight_arcsec = Some(cb);
    score.roll_arcsec = Some(roll);
    score.nees = attitude_nees(truth, &attitude, &Matrix3::from_row_slice(&solution.covariance_rad2));
    score
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ten_arcsecond_error_under_a_ten_arcsecond_sigma_has_nees_one() {
        let truth = Attitude::from_ra_dec_roll_deg(10.0, 20.0, 30.0).unwrap();
        let e = 10.0 / sextant_core::units::ARCSEC_PER_RAD;
        let est = Attitude::from_unit_quaternion(
            truth.inertial_from_sensor() * nalgebra::UnitQuaternion::from_scaled_axis(Vector3::new(e, 0.0, 0.0)),
        );
        let axes = error_axes_rad(&truth, &est);
        assert!((axes.x - e).abs() < 1e-12 && axes.y.abs() < 1e-12 && axes.z.abs() < 1e-12, "{axes}");
        let nees = attitude_nees(&truth, &est, &Matrix3::from_diagonal_element(e * e)).unwrap();
        assert!((nees - 1.0).abs() < 1e-9, "{nees}");
        assert_eq!(attitude_nees(&truth, &est, &Matrix3::zeros()), None);
        assert!(names_the_right_star(3.0) && !names_the_right_star(3.01));
    }
}
