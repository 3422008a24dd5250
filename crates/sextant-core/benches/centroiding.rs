//! Hot paths of the Monte Carlo: window generation, every centroiding algorithm, the bound.
//!
//! `cargo bench -p sextant-core --bench centroiding`; numbers in docs/benchmarks.md.
//! Algorithms run on a fixed set of 256 magnitude-5 windows (the paper's Table 1 star), cycled,
//! so branch predictors see realistic variety; the two fits also on windows spread over
//! 2 <= m <= 6.

#![allow(missing_docs)] // criterion_group! generates an undocumented function

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use sextant_core::image::Window;
use sextant_core::measure::background::edge_background;
use sextant_core::measure::centroid::{centroid, AlgorithmId, CentroidConfig};
use sextant_core::measure::crlb::crlb;
use sextant_core::montecarlo::simulate_window;
use sextant_core::sim::poisson::sample_poisson;
use sextant_core::window::WindowModel;
use std::hint::black_box;

fn windows(model: &WindowModel, n: u64, mags: &[f64]) -> Vec<Window> {
    (0..n)
        .map(|i| {
            let mut w = Window::zeros(model.size_px);
            simulate_window(model, 7, mags[i as usize % mags.len()], i, &mut w);
            w
        })
        .collect()
}

fn generation(c: &mut Criterion) {
    let model = WindowModel::default();
    let mut g = c.benchmark_group("generate");
    g.throughput(Throughput::Elements(1));
    let mut w = Window::zeros(7);
    let mut run = 0u64;
    g.bench_function("window_7x7_m5", |b| {
        b.iter(|| {
            run += 1;
            black_box(simulate_window(&model, 7, 5.0, run, &mut w));
        })
    });
    let mut rng = sextant_core::rng::stream(3, &[]);
    g.bench_function("poisson_mean_3600", |b| b.iter(|| black_box(sample_poisson(&mut rng, black_box(3600.0)))));
    g.bench_function("poisson_mean_2", |b| b.iter(|| black_box(sample_poisson(&mut rng, black_box(2.0)))));
    g.finish();
}

fn algorithms(c: &mut Criterion) {
    let model = WindowModel::default();
    let cfg = CentroidConfig::for_model(&model);
    // Over the range where fast_gauss is compared with ALG-6 (2 <= m <= 6, 9 magnitudes):
    // iterative algorithms cost more on faint stars, so the range mean is the fair comparison.
    let ws = windows(&model, 252, &[2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0]);
    let mut g = c.benchmark_group("centroid_m2_to_m6");
    g.throughput(Throughput::Elements(1));
    for alg in [AlgorithmId::GaussFit, AlgorithmId::FastGauss] {
        let mut i = 0usize;
        g.bench_function(alg.name(), |b| {
            b.iter(|| {
                i = (i + 1) % 252;
                black_box(centroid(alg, black_box(&ws[i]), &cfg)).ok()
            })
        });
    }
    g.finish();
    let ws = windows(&model, 256, &[5.0]);
    let mut g = c.benchmark_group("centroid_m5");
    g.throughput(Throughput::Elements(1));
    for alg in AlgorithmId::ALL {
        let mut i = 0usize;
        g.bench_function(alg.name(), |b| {
            b.iter(|| {
                i = (i + 1) & 255;
                black_box(centroid(alg, black_box(&ws[i]), &cfg)).ok()
            })
        });
    }
    let mut i = 0usize;
    g.bench_function("edge_background", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            black_box(edge_background(black_box(&ws[i])))
        })
    });
    g.finish();
}

fn bound(c: &mut Criterion) {
    let model = WindowModel::default();
    c.bench_function("crlb_one_magnitude_grid8", |b| {
        b.iter_batched(|| 5.0, |m| black_box(crlb(&model, m, 8)), BatchSize::SmallInput)
    });
}

criterion_group!(benches, generation, algorithms, bound);
criterion_main!(benches);
