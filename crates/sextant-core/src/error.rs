//! The library's error type.

/// Everything that can go wrong in `sextant-core` outside of a centroiding failure (those are
/// data, see [`crate::measure::centroid::CentroidFailure`]).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Error {
    /// A configuration value is out of its valid range.
    #[error("invalid configuration: {field} = {value} ({expected})")]
    InvalidConfig {
        /// Dotted name of the offending field.
        field: &'static str,
        /// The value given, formatted.
        value: String,
        /// What a valid value looks like.
        expected: &'static str,
    },
    /// An attitude that is not a rotation: non-finite, or a quaternion that is not unit.
    #[error("invalid attitude: {reason}")]
    InvalidAttitude {
        /// What was wrong, with the values.
        reason: String,
    },
    /// A star catalog that cannot be used: empty, malformed, out-of-range entries.
    #[error("invalid star catalog: {reason}")]
    InvalidCatalog {
        /// What was wrong, with the line or entry.
        reason: String,
    },
    /// An identification database file that cannot be used: truncated, damaged, another format.
    #[error("invalid identification database: {reason}")]
    InvalidDatabase {
        /// What was wrong, with the byte offset.
        reason: String,
    },
    /// An ephemeris file (SPK) that cannot be used, or a date outside an ephemeris' span.
    #[error("ephemeris: {reason}")]
    Ephemeris {
        /// What was wrong, with the file offset, body or date.
        reason: String,
    },
    /// An orbit that cannot be propagated: a malformed TLE, a decayed or hyperbolic orbit.
    #[error("orbit: {reason}")]
    Orbit {
        /// What was wrong.
        reason: String,
    },
    /// An algorithm name that is not one of Sextant's.
    #[error("unknown algorithm '{name}'; valid names: {valid}")]
    UnknownAlgorithm {
        /// The name given.
        name: String,
        /// Comma-separated list of valid names.
        valid: String,
    },
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Reject a value unless `ok`; used by every `validate()`.
pub(crate) fn check(
    ok: bool,
    field: &'static str,
    value: impl std::fmt::Display,
    expected: &'static str,
) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::InvalidConfig { field, value: value.to_string(), expected })
    }
}
