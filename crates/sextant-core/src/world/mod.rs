//! The spacecraft's world: time scales, the Earth, the orbit, the ephemerides of the Sun, Moon,
//! Earth and planets, and stellar aberration. Both sides use it: the simulator renders the sky it gives, the
//! estimator corrects its measurements for it.
//!
//! Imports point one way, from the top of this list to the bottom (no circle; tested for every
//! crate by `tests/integration/layout.rs`):
//! - [`planets`]: Mercury to Neptune seen from the spacecraft, places and magnitudes;
//! - [`solar_system`]: the bodies seen from the spacecraft (uses everything below);
//! - [`orbit`]: Kepler, SGP4 and presets (uses [`ephemeris`] for the Sun of sun-synchronous orbits);
//! - [`ephemeris`]: analytic Earth and Moon; [`spk`]: JPL files; [`aberration`];
//! - [`earth`]: the Earth's constants and precession; [`time`]: time scales and the clock.

pub mod aberration;
pub mod earth;
pub mod ephemeris;
pub mod orbit;
pub mod planets;
pub mod solar_system;
pub mod spk;
pub mod time;
