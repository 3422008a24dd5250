//! The body rate the nodes know from outside a frame: a gyro (`sensor_msgs/Imu` on `imu`,
//! [`Gyro`]) for the centroider (smear prediction: the detector's matched line filter and streak
//! centroids, docs/streaks.md) and the estimator (tracking: the previous solution propagated by
//! the rate); and, without a gyro, the rate between the estimator's last two solutions
//! ([`SolutionRate`], `star_tracker/attitude`: a `sextant_core::measure::tracker::Tracker`) for
//! the centroider.
//!
//! # Conventions
//! `angular_velocity` is the rate of the frame named by the message's `header.frame_id`
//! relative to inertial space, expressed in that frame, rad/s. Two frames are understood: the
//! body frame (`body_frame_id`, default `base_link`), converted to the sensor frame by the
//! mount `base_from_sensor` (`ω_sensor = base_from_sensor⁻¹ · ω_body`), and the sensor frame
//! itself (`sensor_frame_id`, default `star_tracker`). Any other frame is refused: a rate in an
//! unknown frame would rotate the predicted streaks wrongly. A sample is used for a frame whose
//! stamp is within `max_age_s` of the sample's (stamps, not arrival time, so a bag replays as it
//! ran); without one the nodes fall back to what they estimate themselves.

use crate::convert::attitude_from_msg;
use anyhow::{ensure, Result};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use sextant_core::measure::tracker::Tracker;
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::sensor_msgs::Imu;
use sextant_msgs::sextant::AttitudeSolution;
use std::collections::VecDeque;

/// How a node takes a gyro's rate from `imu` (the same fields for the centroider and the
/// estimator).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct GyroConfig {
    /// Use `imu` samples when they arrive (default true; with no publisher nothing changes).
    pub use_imu: bool,
    /// A sample serves a frame whose stamp is at most this far from the sample's, s. Default 0.15.
    pub max_age_s: f64,
    /// The spacecraft body frame an `Imu` may be expressed in. Default `base_link`.
    pub body_frame_id: String,
    /// The sensor frame an `Imu` may be expressed in. Default `star_tracker`.
    pub sensor_frame_id: String,
    /// The sensor's orientation in the body, `base_from_sensor`, `(x, y, z, w)`; the estimator
    /// requires it equal to `tf.base_from_sensor_xyzw` when both name the same body frame.
    /// Default the identity.
    pub base_from_sensor_xyzw: [f64; 4],
}

impl Default for GyroConfig {
    fn default() -> Self {
        GyroConfig {
            use_imu: true,
            max_age_s: 0.15,
            body_frame_id: "base_link".into(),
            sensor_frame_id: "star_tracker".into(),
            base_from_sensor_xyzw: [0.0, 0.0, 0.0, 1.0],
        }
    }
}

/// Samples kept (the nearest in stamp to a frame is used).
const KEPT: usize = 64;

/// Rates above this are refused as implausible for a spacecraft, rad/s (about 57°/s).
const MAX_RATE_RAD_S: f64 = 1.0;

/// The gyro samples a node has received, in the sensor frame.
#[derive(Clone, Debug)]
pub struct Gyro {
    cfg: GyroConfig,
    base_from_sensor: UnitQuaternion<f64>,
    samples: VecDeque<(Time, [f64; 3])>,
}

impl GyroConfig {
    /// The mount, checked: a finite quaternion of norm 1 ± 1e-6 (normalised).
    pub fn base_from_sensor(&self) -> Result<UnitQuaternion<f64>> {
        crate::tf::checked_mount("gyro.base_from_sensor_xyzw", self.base_from_sensor_xyzw)
    }
}

impl Gyro {
    /// A gyro input for `cfg`; errors on a bad mount or age.
    pub fn new(cfg: &GyroConfig) -> Result<Gyro> {
        ensure!(cfg.max_age_s.is_finite() && cfg.max_age_s >= 0.0, "gyro.max_age_s must be finite and >= 0");
        Ok(Gyro { base_from_sensor: cfg.base_from_sensor()?, cfg: cfg.clone(), samples: VecDeque::new() })
    }

    /// Take one `Imu`. `Ok(false)`: not used (`use_imu` off); errors say why a sample is refused
    /// (rate marked absent, not finite, implausible, or in an unknown frame) and keep nothing.
    pub fn accept(&mut self, imu: &Imu) -> Result<bool> {
        if !self.cfg.use_imu {
            return Ok(false);
        }
        ensure!(
            imu.angular_velocity_covariance[0] != -1.0,
            "the Imu's angular velocity is marked absent (angular_velocity_covariance[0] = -1)"
        );
        let w = Vector3::new(imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z);
        ensure!(w.iter().all(|c| c.is_finite()), "the Imu's angular velocity is not finite: {w:?}");
        ensure!(
            w.norm() <= MAX_RATE_RAD_S,
            "the Imu's angular velocity {:.3} rad/s is above {MAX_RATE_RAD_S} rad/s (is it in deg/s?)",
            w.norm()
        );
        let frame = imu.header.frame_id.as_str();
        let sensor = if frame == self.cfg.sensor_frame_id {
            w
        } else if frame == self.cfg.body_frame_id {
            self.base_from_sensor.inverse() * w
        } else {
            anyhow::bail!(
                "the Imu's frame_id '{frame}' is neither the body frame '{}' nor the sensor frame '{}' (gyro.body_frame_id, gyro.sensor_frame_id)",
                self.cfg.body_frame_id,
                self.cfg.sensor_frame_id
            );
        };
        if self.samples.len() == KEPT {
            self.samples.pop_front();
        }
        self.samples.push_back((imu.header.stamp, sensor.into()));
        Ok(true)
    }

    /// The sensor-frame rate of the sample nearest in stamp to `stamp`, rad/s, if one is within
    /// `max_age_s`.
    pub fn rate_sensor_rad_s(&self, stamp: Time) -> Option<[f64; 3]> {
        let age = |t: &Time| (t.as_nanos() - stamp.as_nanos()).unsigned_abs() as f64 * 1e-9;
        self.samples
            .iter()
            .filter(|(t, _)| age(t) <= self.cfg.max_age_s)
            .min_by(|a, b| age(&a.0).total_cmp(&age(&b.0)))
            .map(|(_, w)| *w)
    }
}

/// The rate between the last two valid solutions of `star_tracker/attitude` (the rate the
/// estimator tracks by), sensor frame: a [`Tracker`] fed by the solutions the estimator
/// publishes. Solutions more than `max_gap_s` apart give no rate; a solution not newer than the
/// last is ignored (a replay restarting, a duplicate).
#[derive(Clone, Debug)]
pub struct SolutionRate {
    tracker: Tracker,
    answered: Option<Time>,
}

impl SolutionRate {
    /// Rates from solutions at most `max_gap_s` apart, serving frames at most `max_gap_s` after
    /// the newer of the two.
    pub fn new(max_gap_s: f64) -> Result<SolutionRate> {
        ensure!(max_gap_s.is_finite() && max_gap_s > 0.0, "max_solution_gap_s must be finite and > 0");
        Ok(SolutionRate { tracker: Tracker::new(max_gap_s), answered: None })
    }

    /// Take one solution (valid or not: an invalid one still says the frame was answered).
    pub fn accept(&mut self, sol: &AttitudeSolution) -> Result<()> {
        let stamp = sol.header.stamp;
        if self.answered.is_none_or(|t| stamp.as_nanos() > t.as_nanos()) {
            self.answered = Some(stamp);
        }
        if !sol.valid {
            return Ok(());
        }
        let att = attitude_from_msg(&sol.inertial_from_sensor)?;
        if self.tracker.last().is_none_or(|f| stamp.as_nanos() > f.stamp_ns) {
            self.tracker.accept(stamp.as_nanos(), att);
        }
        Ok(())
    }

    /// The rate for a frame stamped `stamp`: the last two solutions', when the newer is before
    /// `stamp` by at most `max_gap_s`.
    pub fn rate_at(&self, stamp: Time) -> Option<[f64; 3]> {
        self.tracker.rate_at(stamp.as_nanos())
    }

    /// The newest stamp answered (valid or not), if any.
    pub fn answered(&self) -> Option<Time> {
        self.answered
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sextant_core::attitude::Attitude;
    use sextant_msgs::geometry_msgs::Vector3 as V3;
    use sextant_msgs::std_msgs::Header;

    fn imu(t: f64, frame: &str, w: [f64; 3]) -> Imu {
        Imu {
            header: Header { stamp: Time::from_secs_f64(t).unwrap(), frame_id: frame.into() },
            angular_velocity: V3 { x: w[0], y: w[1], z: w[2] },
            ..Default::default()
        }
    }

    #[test]
    fn body_rates_are_turned_into_the_sensor_frame_by_the_mount() {
        // Sensor boresight (+z) along body +x: base_from_sensor is +90° about body y.
        let q = UnitQuaternion::from_scaled_axis(Vector3::y() * std::f64::consts::FRAC_PI_2);
        let cfg = GyroConfig { base_from_sensor_xyzw: [q.i, q.j, q.k, q.w], ..Default::default() };
        let mut g = Gyro::new(&cfg).unwrap();
        // A roll about the body x axis is a roll about the boresight.
        assert!(g.accept(&imu(1.0, "base_link", [0.02, 0.0, 0.0])).unwrap());
        let w = g.rate_sensor_rad_s(Time::from_secs_f64(1.05).unwrap()).unwrap();
        assert!((w[2] - 0.02).abs() < 1e-15 && w[0].abs() < 1e-15 && w[1].abs() < 1e-15, "{w:?}");
        // In the sensor frame: as given.
        assert!(g.accept(&imu(2.0, "star_tracker", [0.0, 0.01, 0.0])).unwrap());
        assert_eq!(g.rate_sensor_rad_s(Time::from_secs_f64(2.0).unwrap()), Some([0.0, 0.01, 0.0]));
        assert_eq!(g.samples.len(), 2);
    }

    #[test]
    fn the_nearest_sample_in_stamp_serves_and_old_ones_do_not() {
        let mut g = Gyro::new(&GyroConfig::default()).unwrap();
        for k in 0..10 {
            g.accept(&imu(f64::from(k) * 0.1, "star_tracker", [f64::from(k) * 1e-3, 0.0, 0.0])).unwrap();
        }
        // Which sample (k) serves a frame at `t`.
        let at = |t: f64| g.rate_sensor_rad_s(Time::from_secs_f64(t).unwrap()).map(|w| (w[0] * 1e3).round() as i32);
        assert_eq!(at(0.52), Some(5));
        assert_eq!(at(0.56), Some(6));
        assert_eq!(at(1.04), Some(9), "0.14 s after the last sample");
        assert_eq!(at(1.2), None, "0.3 s after the last sample");
    }

    #[test]
    fn bad_samples_are_refused_with_their_reason_and_keep_nothing() {
        let mut g = Gyro::new(&GyroConfig::default()).unwrap();
        let mut absent = imu(0.0, "base_link", [0.0; 3]);
        absent.angular_velocity_covariance[0] = -1.0;
        let cases = [
            (absent, "marked absent"),
            (imu(0.0, "base_link", [f64::NAN, 0.0, 0.0]), "not finite"),
            (imu(0.0, "base_link", [0.0, 90.0, 0.0]), "deg/s"),
            (imu(0.0, "imu_link", [0.0; 3]), "neither the body frame"),
        ];
        for (m, why) in cases {
            let e = g.accept(&m).unwrap_err().to_string();
            assert!(e.contains(why), "{e}");
        }
        assert_eq!(g.rate_sensor_rad_s(Time::from_secs_f64(0.0).unwrap()), None);
        let off = GyroConfig { use_imu: false, ..Default::default() };
        let mut g = Gyro::new(&off).unwrap();
        assert!(!g.accept(&imu(0.0, "base_link", [0.0; 3])).unwrap());
        assert!(Gyro::new(&GyroConfig { base_from_sensor_xyzw: [0.0, 0.0, 0.0, 2.0], ..Default::default() }).is_err());
        assert!(Gyro::new(&GyroConfig { max_age_s: f64::NAN, ..Default::default() }).is_err());
    }

    #[test]
    fn the_rate_of_two_solutions_serves_the_next_frames() {
        use crate::convert::msg_from_attitude;
        use sextant_core::measure::identify::propagate;
        let a0 = Attitude::from_ra_dec_roll_deg(10.0, 20.0, 30.0).unwrap();
        let w = [0.01, -0.02, 0.005];
        let sol = |t: f64, valid: bool| AttitudeSolution {
            header: Header { stamp: Time::from_secs_f64(t).unwrap(), frame_id: "icrf".into() },
            valid,
            inertial_from_sensor: msg_from_attitude(&propagate(&a0, w, t)),
            ..Default::default()
        };
        let at = |r: &SolutionRate, t: f64| r.rate_at(Time::from_secs_f64(t).unwrap());
        let mut r = SolutionRate::new(1.0).unwrap();
        r.accept(&sol(0.0, true)).unwrap();
        assert_eq!(at(&r, 0.1), None, "one solution gives no rate");
        r.accept(&sol(0.1, false)).unwrap();
        assert_eq!(r.answered(), Some(Time::from_secs_f64(0.1).unwrap()));
        r.accept(&sol(0.2, true)).unwrap();
        let got = at(&r, 0.3).unwrap();
        assert!(got.iter().zip(w).all(|(a, b)| (a - b).abs() < 1e-9), "{got:?}");
        assert_eq!(at(&r, 0.2), None, "not for the solution's own frame");
        assert_eq!(at(&r, 1.3), None, "too old");
        // An older solution (a replay restarting) changes nothing; a long gap drops the rate.
        r.accept(&sol(0.05, true)).unwrap();
        assert!(at(&r, 0.3).is_some());
        r.accept(&sol(2.0, true)).unwrap();
        assert_eq!(at(&r, 2.1), None);
        assert!(SolutionRate::new(0.0).is_err());
    }
}
