//! The simulator side: what makes the images a star tracker would see. Flight code
//! ([`crate::measure`]) never imports this module.
//!
//! | what | module |
//! |---|---|
//! | synthetic star windows of the AST-INPE study (Monte Carlo input) | [`window`] |
//! | full frames: stars through PSF, sampling, noise and detector effects (dark, PRNU, DSNU, hot pixels, smear, defocus) | [`frame`] |
//! | which catalog stars are in view of an attitude, where on the detector, how bright | [`sky`] |
//! | Poisson sampling (shot noise) | [`poisson`] |
//! | normal draws in single precision, two a 64-bit word (read noise, the light's shot noise) | [`normal`] |
//! | stray light and blinding from the Sun, the Moon and the Earth | [`glare`] |
//! | particle hits (cosmic rays, the South Atlantic Anomaly's protons) | [`radiation`] |

pub mod frame;
pub mod glare;
pub mod normal;
pub mod poisson;
pub mod radiation;
pub mod rows;
pub mod sky;
pub mod window;
