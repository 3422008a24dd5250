//! ALG-6's dedicated Levenberg–Marquardt solver against the `levenberg-marquardt` crate on the
//! same model, start and windows: the benchmark behind the choice of a dedicated solver
//! (issue 2: "a small dedicated solver if a benchmark shows it is much faster").
//!
//! `cargo bench -p sextant-core --bench lm_crate`. Model: `b + F·Px(x)·Py(y)` on a 4x4
//! sub-grid over the 7x7 window, parameters `(x, y, F, b)`. The crate's problem uses static
//! sizes (49 residuals, 4 parameters: no heap) and inverse-variance weights from the starting
//! model; Sextant's solver re-weights every iteration (slightly more work). Before timing, the
//! bench prints how far the two fits' centroids are apart.

#![allow(missing_docs)] // criterion_group! generates an undocumented function

use criterion::{criterion_group, criterion_main, Criterion};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{Owned, SMatrix, SVector, Vector4, U4, U49};
use sextant_core::image::Window;
use sextant_core::measure::background::edge_background;
use sextant_core::measure::centroid::{centroid, AlgorithmId, CentroidConfig};
use sextant_core::montecarlo::simulate_window;
use sextant_core::psf::{AxisProfile, GaussianPsf, Outputs, PixelSampling};
use sextant_core::sensor::SensorModel;
use sextant_core::window::WindowModel;
use std::hint::black_box;

#[derive(Clone, Copy)]
struct Problem {
    pixels: [f64; 49],
    sqrt_w: [f64; 49],
    params: Vector4<f64>,
    psf: GaussianPsf,
}

impl Problem {
    fn new(w: &Window, sensor: &SensorModel, psf: GaussianPsf) -> Option<Self> {
        let bg = edge_background(w);
        let cfg = CentroidConfig::default();
        let start = centroid(AlgorithmId::CogThreshold, w, &cfg).ok()?;
        let flux = centroid(AlgorithmId::Cog, w, &cfg).map(|c| c.flux_dn).unwrap_or(1.0).max(1.0);
        let mut p = Problem {
            pixels: [0.0; 49],
            sqrt_w: [0.0; 49],
            params: Vector4::new(start.x_px, start.y_px, flux, bg.mean_dn),
            psf,
        };
        p.pixels.copy_from_slice(w.pixels());
        let (px, py) = p.profiles(false);
        for v in 0..7 {
            for u in 0..7 {
                let i = v * 7 + u;
                let star = flux * px.value[u] * py.value[v];
                let sat = p.pixels[i] >= sensor.adc_max_dn();
                p.sqrt_w[i] = if sat { 0.0 } else { 1.0 / sensor.pixel_variance_dn2(star).sqrt() };
            }
        }
        Some(p)
    }

    fn profiles(&self, derivatives: bool) -> (AxisProfile, AxisProfile) {
        let (mut px, mut py) = (AxisProfile::default(), AxisProfile::default());
        let o = if derivatives { Outputs::Center } else { Outputs::Values };
        self.psf.axis_profile(PixelSampling::SubGrid(4), self.params[0], 7, o, &mut px);
        self.psf.axis_profile(PixelSampling::SubGrid(4), self.params[1], 7, o, &mut py);
        (px, py)
    }
}

impl LeastSquaresProblem<f64, U49, U4> for Problem {
    type ResidualStorage = Owned<f64, U49>;
    type JacobianStorage = Owned<f64, U49, U4>;
    type ParameterStorage = Owned<f64, U4>;

    fn set_params(&mut self, x: &Vector4<f64>) {
        self.params = *x;
    }

    fn params(&self) -> Vector4<f64> {
        self.params
    }

    fn residuals(&self) -> Option<SVector<f64, 49>> {
        let (px, py) = self.profiles(false);
        let (f, b) = (self.params[2], self.params[3]);
        Some(SVector::<f64, 49>::from_fn(|i, _| {
            let (u, v) = (i % 7, i / 7);
            self.sqrt_w[i] * (b + f * px.value[u] * py.value[v] - self.pixels[i])
        }))
    }

    fn jacobian(&self) -> Option<SMatrix<f64, 49, 4>> {
        let (px, py) = self.profiles(true);
        let f = self.params[2];
        Some(SMatrix::<f64, 49, 4>::from_fn(|i, k| {
            let (u, v) = (i % 7, i / 7);
            self.sqrt_w[i]
                * match k {
                    0 => f * px.d_center[u] * py.value[v],
                    1 => f * px.value[u] * py.d_center[v],
                    2 => px.value[u] * py.value[v],
                    _ => 1.0,
                }
        }))
    }
}

fn solvers(c: &mut Criterion) {
    let model = WindowModel::default();
    let cfg = CentroidConfig::for_model(&model);
    let windows: Vec<Window> = (0..256)
        .map(|i| {
            let mut w = Window::zeros(7);
            simulate_window(&model, 7, 5.0, i, &mut w);
            w
        })
        .collect();
    let problems: Vec<Problem> =
        windows.iter().map(|w| Problem::new(w, &model.sensor, model.psf).expect("a start point")).collect();
    let lm = LevenbergMarquardt::new();
    // Agreement of the two fits on these windows.
    let mut max_diff: f64 = 0.0;
    for (w, p) in windows.iter().zip(&problems) {
        let ours = centroid(AlgorithmId::GaussFit, w, &cfg).expect("fit");
        let (theirs, _) = lm.minimize(Problem { params: p.params, ..*p });
        max_diff = max_diff.max((ours.x_px - theirs.params[0]).hypot(ours.y_px - theirs.params[1]));
    }
    eprintln!("largest centroid difference between the two fits over 256 m = 5 windows: {max_diff:.2e} px");
    let mut g = c.benchmark_group("alg6_solver_m5");
    let mut i = 0usize;
    g.bench_function("sextant_gauss_fit", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            black_box(centroid(AlgorithmId::GaussFit, black_box(&windows[i]), &cfg)).ok()
        })
    });
    let mut i = 0usize;
    g.bench_function("levenberg_marquardt_crate", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            // Setting the problem up (background, start, weights) is part of the fit.
            let p = Problem::new(black_box(&windows[i]), &model.sensor, model.psf).expect("start");
            black_box(lm.minimize(p).0.params)
        })
    });
    g.finish();
}

criterion_group!(benches, solvers);
criterion_main!(benches);
