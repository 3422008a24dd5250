//! Tracking state: the last solved attitude and the body rate between the last two, the one
//! place a star tracker keeps what it knows between frames. The estimator node
//! (`sextant_pipeline::estimator`), the centroider's rate for streak prediction
//! (`sextant_pipeline::gyro::SolutionRate`) and `sextant solve --benchmark --rate-deg-s` all
//! keep a [`Tracker`].
//!
//! # Conventions
//! Stamps are integer nanoseconds on any one clock (the frames' stamps; a bag replays as it
//! ran): intervals are `(later − earlier) as f64 · 1e-9` s. Rates are the sensor frame's rate
//! relative to inertial space, expressed in the sensor frame, rad/s
//! ([`super::identify::rate_between`]); attitudes are `inertial_from_sensor`.

use super::identify::{propagate, rate_between};
use crate::attitude::Attitude;

/// One solution the tracker keeps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fix {
    /// The frame's stamp, ns.
    pub stamp_ns: i64,
    /// The attitude solved, `inertial_from_sensor`.
    pub attitude: Attitude,
    /// The rate between the solution before it and this one, sensor frame, rad/s: `None` after a
    /// first solution or one more than the gap after the previous.
    pub rate_sensor_rad_s: Option<[f64; 3]>,
}

/// The last solution and the rate of the last two.
#[derive(Clone, Debug, Default)]
pub struct Tracker {
    max_gap_s: f64,
    last: Option<Fix>,
}

impl Tracker {
    /// A tracker that tracks from a solution at most `max_gap_s` old (stamps) and takes a rate
    /// from two solutions at most that far apart; 0 (or a non-finite or negative value, read as
    /// 0) never tracks, every frame is lost in space.
    pub fn new(max_gap_s: f64) -> Tracker {
        Tracker { max_gap_s: if max_gap_s.is_finite() { max_gap_s.max(0.0) } else { 0.0 }, last: None }
    }

    /// The gap, s.
    pub fn max_gap_s(&self) -> f64 {
        self.max_gap_s
    }

    /// The last solution, if any.
    pub fn last(&self) -> Option<&Fix> {
        self.last.as_ref()
    }

    /// The rate of the last two solutions, if known.
    pub fn rate(&self) -> Option<[f64; 3]> {
        self.last.and_then(|f| f.rate_sensor_rad_s)
    }

    /// Seconds from the last solution to `stamp_ns` (negative when `stamp_ns` is earlier).
    pub fn age_s(&self, stamp_ns: i64) -> Option<f64> {
        self.last.map(|f| (stamp_ns - f.stamp_ns) as f64 * 1e-9)
    }

    /// The last attitude propagated to `stamp_ns` by `rate` when given (a gyro's), else by the
    /// last two solutions' rate (zero without one), if it is at most `max_age_s` old in either
    /// direction: `(age_s, attitude)`.
    pub fn propagated(&self, stamp_ns: i64, rate: Option<[f64; 3]>, max_age_s: f64) -> Option<(f64, Attitude)> {
        let f = self.last?;
        let dt = (stamp_ns - f.stamp_ns) as f64 * 1e-9;
        (dt.abs() <= max_age_s)
            .then(|| (dt, propagate(&f.attitude, rate.or(f.rate_sensor_rad_s).unwrap_or([0.0; 3]), dt)))
    }

    /// The tracking prior of a frame stamped `stamp_ns`: [`Self::propagated`] within the gap;
    /// none with a gap of 0.
    pub fn prior(&self, stamp_ns: i64, rate: Option<[f64; 3]>) -> Option<Attitude> {
        if self.max_gap_s > 0.0 {
            self.propagated(stamp_ns, rate, self.max_gap_s).map(|(_, a)| a)
        } else {
            None
        }
    }

    /// The rate for a frame stamped `stamp_ns` from the last two solutions, when the newer is
    /// before it by at most the gap (never for the solution's own frame).
    pub fn rate_at(&self, stamp_ns: i64) -> Option<[f64; 3]> {
        let f = self.last?;
        let dt = (stamp_ns - f.stamp_ns) as f64 * 1e-9;
        (dt > 0.0 && dt <= self.max_gap_s).then_some(f.rate_sensor_rad_s).flatten()
    }

    /// Take a solution of the frame stamped `stamp_ns`; the rate from the last one when that is
    /// before it by at most the gap. Returns the fix kept.
    pub fn accept(&mut self, stamp_ns: i64, attitude: Attitude) -> Fix {
        let rate_sensor_rad_s = self.last.and_then(|f| {
            let dt = (stamp_ns - f.stamp_ns) as f64 * 1e-9;
            (dt <= self.max_gap_s).then(|| rate_between(&f.attitude, &attitude, dt)).flatten()
        });
        let fix = Fix { stamp_ns, attitude, rate_sensor_rad_s };
        self.last = Some(fix);
        fix
    }

    /// Forget every solution (the next frame is lost in space).
    pub fn reset(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    #[test]
    fn two_solutions_give_the_rate_and_the_prior_follows_it() {
        let a0 = Attitude::from_ra_dec_roll_deg(10.0, 20.0, 30.0).unwrap();
        let w = [0.01, -0.02, 0.005];
        let mut t = Tracker::new(1.0);
        assert!(t.prior(0, None).is_none() && t.rate().is_none());
        t.accept(0, a0);
        assert_eq!(t.rate(), None, "one solution gives no rate");
        // With no rate, the prior is the last attitude itself.
        assert!(t.prior(S / 10, None).unwrap().angle_to(&a0) < 1e-15);
        t.accept(S / 10, propagate(&a0, w, 0.1));
        let r = t.rate().unwrap();
        assert!(r.iter().zip(w).all(|(a, b)| (a - b).abs() < 1e-12), "{r:?}");
        let truth = propagate(&a0, w, 0.2);
        assert!(t.prior(S / 5, None).unwrap().angle_to(&truth) < 1e-12);
        // A gyro's rate wins over the solutions'.
        let spun = t.prior(S / 5, Some([0.0; 3])).unwrap();
        assert!(spun.angle_to(&t.last().unwrap().attitude) < 1e-15);
        assert_eq!(t.rate_at(S / 5).map(|_| ()), Some(()));
        assert_eq!(t.rate_at(S / 10), None, "not for the solution's own frame");
    }

    #[test]
    fn the_gap_bounds_the_prior_and_the_rate() {
        let a0 = Attitude::from_ra_dec_roll_deg(10.0, 20.0, 30.0).unwrap();
        let mut t = Tracker::new(1.0);
        t.accept(0, a0);
        assert!(t.prior(S, None).is_some() && t.prior(-S, None).is_some(), "1 s either way");
        assert!(t.prior(S + 1, None).is_none() && t.prior(-S - 1, None).is_none());
        // A solution more than the gap after the last one has no rate.
        t.accept(3 * S, a0);
        assert_eq!(t.rate(), None);
        assert_eq!(t.rate_at(3 * S + S / 2), None);
        // A cone hint looks further back than the gap.
        assert_eq!(t.propagated(10 * S, None, 120.0).map(|(dt, _)| dt), Some(7.0));
        t.reset();
        assert!(t.last().is_none());
        // A gap of 0 never tracks; a bad gap reads as 0.
        for gap in [0.0, f64::NAN, -1.0] {
            let mut t = Tracker::new(gap);
            t.accept(0, a0);
            assert!(t.prior(0, None).is_none(), "{gap}");
        }
    }
}
