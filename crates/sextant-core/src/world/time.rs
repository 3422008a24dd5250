//! Time scales and the scenario clock.
//!
//! Conventions (issue 15, documented once here and in `docs/conventions.md`, "Time"):
//! - **UTC for input and output**: a scenario epoch is written as an ISO 8601 UTC date
//!   (`2026-06-21T12:00:00` or with an explicit ` UTC`/`Z`), leap seconds included (hifitime's
//!   table, the IERS announcements to its release).
//! - **TDB where the physics needs it**: the ephemerides (`crate::world::ephemeris`, `crate::world::spk`) take a
//!   Julian date or seconds past J2000 in TDB ([`tdb_jd`], [`tdb_seconds_j2000`]).
//! - **UT1 ≈ UTC** for the Earth's rotation angle ([`gmst_rad`]): |UT1 − UTC| < 0.9 s is 14″ of
//!   Earth rotation, below what it is used for (geographic boxes such as the South Atlantic
//!   Anomaly, the GEO preset's longitude).
//! - **ROS stamps stay `builtin_interfaces/Time`**: the nodes' clock runs from the scenario epoch,
//!   and a stamp is `epoch + elapsed` ([`ScenarioClock::at`]). The core never reads a clock.
//!
//! [`Epoch`] is hifitime's, re-exported so callers need no direct dependency.

use crate::error::{Error, Result};
pub use hifitime::Epoch;
use hifitime::{TimeScale, Unit};

/// Julian date of J2000.0 (2000 January 1, 12h TDB).
pub const J2000_JD: f64 = 2_451_545.0;

/// Parse a UTC date such as `2026-06-21T12:00:00`, `2026-06-21T12:00:00.5 UTC` or
/// `2026-06-21T12:00:00Z`. A date in another time scale (`... TAI`, `... TDB`) is accepted too,
/// as hifitime reads it.
pub fn parse_utc(text: &str) -> Result<Epoch> {
    let trimmed = text.trim();
    let iso = trimmed.strip_suffix('Z').unwrap_or(trimmed);
    iso.parse::<Epoch>().map_err(|e| Error::InvalidConfig {
        field: "epoch_utc",
        value: format!("'{text}' ({e})"),
        expected: "an ISO 8601 UTC date such as 2026-06-21T12:00:00",
    })
}

/// The Julian date in TDB of `epoch`.
pub fn tdb_jd(epoch: Epoch) -> f64 {
    epoch.to_jde_tdb_days()
}

/// Seconds past J2000 (2000-01-01 12:00 TDB) in TDB: the "ephemeris time" of SPK files.
pub fn tdb_seconds_j2000(epoch: Epoch) -> f64 {
    (epoch.to_jde_tdb_days() - J2000_JD) * 86_400.0
}

/// SI seconds from `from` to `to` (leap seconds counted, whatever scale either is in).
pub fn seconds_between(from: Epoch, to: Epoch) -> f64 {
    // As durations (nanosecond integers), not as f64 seconds since 1900, which would keep only
    // ~0.5 µs: 4 mm of a LEO orbit.
    (to.to_time_scale(TimeScale::TAI) - from.to_time_scale(TimeScale::TAI)).to_seconds()
}

/// Greenwich mean sidereal time, radians in [0, 2π), with UT1 = UTC (module documentation):
/// the IAU 1982 expression's linear part, 280.46061837° + 360.98564736629° per day from J2000.
pub fn gmst_rad(epoch: Epoch) -> f64 {
    let days = epoch.to_jde_utc_days() - J2000_JD;
    (280.460_618_37 + 360.985_647_366_29 * days).rem_euclid(360.0).to_radians()
}

/// The simulation clock: a scenario epoch (UTC) and the seconds elapsed since it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScenarioClock {
    /// The instant of simulation time zero.
    pub epoch: Epoch,
}

impl ScenarioClock {
    /// A clock that starts at `epoch`.
    pub fn new(epoch: Epoch) -> Self {
        Self { epoch }
    }

    /// The instant `elapsed_s` seconds (SI, so across a leap second too) after the epoch, in UTC.
    pub fn at(&self, elapsed_s: f64) -> Epoch {
        // Added in TAI: hifitime adds durations in an epoch's own scale, and a UTC count skips
        // leap seconds.
        (self.epoch.to_time_scale(TimeScale::TAI) + Unit::Second * elapsed_s).to_time_scale(TimeScale::UTC)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates_parse_with_or_without_a_suffix() {
        let a = parse_utc("2026-06-21T12:00:00").expect("plain");
        let b = parse_utc("2026-06-21T12:00:00 UTC").expect("UTC");
        let c = parse_utc("2026-06-21T12:00:00Z").expect("Z");
        assert_eq!(a, b);
        assert_eq!(a, c);
        let err = parse_utc("21/06/2026").expect_err("not ISO");
        assert!(err.to_string().contains("epoch_utc"), "{err}");
    }

    #[test]
    fn tdb_leads_utc_by_the_leap_seconds_plus_32_184_s() {
        // Since 2017-01-01 TAI - UTC = 37 s; TT = TAI + 32.184 s; TDB - TT < 1.7 ms.
        let e = parse_utc("2026-06-21T12:00:00").expect("date");
        let lead_s = (tdb_jd(e) - e.to_jde_utc_days()) * 86_400.0;
        assert!((lead_s - 69.184).abs() < 2e-3, "{lead_s}");
        // J2000 itself: 2000-01-01T11:58:55.816 UTC is 12:00 TT.
        let j2000 = parse_utc("2000-01-01T11:58:55.816").expect("date");
        assert!(tdb_seconds_j2000(j2000).abs() < 2e-3, "{}", tdb_seconds_j2000(j2000));
    }

    #[test]
    fn the_clock_counts_si_seconds_across_a_leap_second() {
        let clock = ScenarioClock::new(parse_utc("2016-12-31T23:59:59").expect("date"));
        // Two SI seconds later it is 00:00:00 UTC: 23:59:60 was the leap second.
        let later = clock.at(2.0);
        assert_eq!(later, parse_utc("2017-01-01T00:00:00").expect("date"));
        assert!((seconds_between(clock.epoch, later) - 2.0).abs() < 1e-9);
    }

    #[test]
    fn sidereal_time_at_j2000_is_the_iau_constant() {
        let e = parse_utc("2000-01-01T12:00:00").expect("date");
        assert!((gmst_rad(e).to_degrees() - 280.460_618_37).abs() < 1e-9);
    }
}
