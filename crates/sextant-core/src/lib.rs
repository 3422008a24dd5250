//! # sextant-core
//!
//! The ROS-free core of Sextant: the models and algorithms of a star tracker, and the
//! simulator that feeds them. No DDS, no files, no clocks: randomness comes in as a
//! caller-seeded RNG, time never enters.
//!
//! | room | modules | what |
//! |---|---|---|
//! | [`world`] (the spacecraft's world) | [`world::time`], [`world::earth`], [`world::orbit`], [`world::ephemeris`], [`world::spk`], [`world::solar_system`], [`world::aberration`] | time scales, the orbit, the Sun, Moon and Earth, aberration: what the simulator renders and the estimator corrects for |
//! | shared models | [`attitude`], [`camera`], [`catalog`], [`psf`], [`sensor`], [`instrument`], [`window`], [`image`], [`units`], [`rng`], [`error`] | conventions (pixels, frames, quaternions, magnitudes), the optics and noise models, pixel containers |
//! | [`measure`] (flight code) | background, detection, centroiding, Cramér–Rao bound, identification, Wahba | what runs on the spacecraft; never imports `sim` |
//! | [`sim`] (simulator) | synthetic windows, full frames, sensor effects, the sky in view | what makes the images |
//! | [`montecarlo`] | the AST-INPE study's experiment | `sim` windows through `measure` algorithms, scored against the bound |
//!
//! Where a new piece goes: `docs/architecture.md`. Conventions (pixels, frames, magnitudes) are
//! documented on the types that carry them and collected in `docs/conventions.md`.
//!
//! ```
//! use sextant_core::{image::Window, measure::centroid::{centroid, AlgorithmId, CentroidConfig}};
//! use sextant_core::{sim::window::RenderWindow, window::WindowModel};
//! let model = WindowModel::default();
//! let mut rng = sextant_core::rng::stream(42, &[0]);
//! let truth = model.random_truth(&mut rng, 4.0);
//! let mut window = Window::zeros(model.size_px);
//! model.render(&mut rng, &truth, &mut window);
//! let c = centroid(AlgorithmId::GaussFit, &window, &CentroidConfig::for_model(&model)).unwrap();
//! assert!((c.x_px - truth.x_px).hypot(c.y_px - truth.y_px) < 0.2);
//! ```

pub mod attitude;
pub mod camera;
pub mod catalog;
pub mod error;
pub mod image;
pub mod instrument;
pub mod measure;
pub mod montecarlo;
pub mod parallel;
pub mod psf;
pub mod rng;
pub mod sensor;
pub mod sim;
pub mod units;
pub mod window;
pub mod world;

pub use error::{Error, Result};
