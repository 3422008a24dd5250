//! `builtin_interfaces`.

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the clock's zero. Sextant stamps
/// frames with simulation time (see the sky simulator); `nanosec` is always below 10⁹.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, `0..1_000_000_000`.
    pub nanosec: u32,
}

impl Time {
    /// From seconds (rounded to the nanosecond); `None` when not finite or out of `i32` seconds.
    pub fn from_secs_f64(t_s: f64) -> Option<Time> {
        if !t_s.is_finite() {
            return None;
        }
        let total_ns = (t_s * 1e9).round();
        if total_ns < f64::from(i32::MIN) * 1e9 || total_ns >= (f64::from(i32::MAX) + 1.0) * 1e9 {
            return None;
        }
        Some(Time::from_nanos(total_ns as i64))
    }

    /// From nanoseconds since zero (saturating at the `i32` seconds range).
    pub fn from_nanos(ns: i64) -> Time {
        let sec = ns.div_euclid(1_000_000_000).clamp(i64::from(i32::MIN), i64::from(i32::MAX));
        let nanosec = ns.rem_euclid(1_000_000_000);
        Time { sec: sec as i32, nanosec: nanosec as u32 }
    }

    /// Nanoseconds since zero.
    pub fn as_nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// Seconds since zero.
    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

crate::ros_message!(Time, "builtin_interfaces", "Time", "../defs/builtin_interfaces/Time.msg", []);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_round_trips_and_rejects_nonsense() {
        let t = Time::from_secs_f64(12.345_678_901).unwrap();
        assert_eq!(t, Time { sec: 12, nanosec: 345_678_901 });
        assert_eq!(Time::from_nanos(t.as_nanos()), t);
        assert_eq!(Time::from_secs_f64(-0.5).unwrap(), Time { sec: -1, nanosec: 500_000_000 });
        assert!(Time::from_secs_f64(f64::NAN).is_none());
        assert!(Time::from_secs_f64(1e12).is_none());
        assert!((t.as_secs_f64() - 12.345_678_901).abs() < 1e-9);
    }
}
