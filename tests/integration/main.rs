//! Cross-crate integration tests, one binary with modules (nyx style).
//!
//! Run with the README's test command (release mode: the statistical tests run the paper's full
//! Monte Carlo, 36 magnitudes x 10,000 windows, which takes seconds optimised and minutes not).

mod aberration;
mod ephemeris;
mod frames;
mod identification;
mod layout;
mod numpy_reference;
mod paper_findings;
mod radiation;
mod regress_montecarlo;
mod rolling_shutter;
mod solar_system;
