//! The paper's Monte Carlo: per magnitude, `runs` synthetic windows with a star at a uniformly
//! random position in the central pixel; every window goes through every selected algorithm
//! (paired comparison); errors against the truth are summarised per (algorithm, magnitude).
//!
//! # Determinism
//! Run `r` at magnitude `m` draws from its own stream `rng::stream(seed, [key(m), r])`, with
//! `key(m)` the magnitude in micro-magnitudes, so a run's window does not depend on the thread
//! count, on the order of work, or on which other magnitudes are in the list (`--mags 5` gives the
//! same numbers as the `m = 5` row of the default sweep). Threads process fixed chunks of runs and
//! the per-run results are reduced in run order: same seed, same bytes.

use crate::error::{check, Result};
use crate::image::Window;
use crate::measure::background::edge_background;
use crate::measure::centroid::{centroid_with_background, check_window, AlgorithmId, CentroidConfig, CentroidFailure};
use crate::measure::crlb::{crlb, Crlb};
use crate::rng::stream;
use crate::sim::window::{RenderWindow, StarTruth};
use crate::window::WindowModel;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Runs per work item handed to a thread.
const CHUNK_RUNS: u32 = 500;

/// A Monte Carlo experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct MonteCarloConfig {
    /// Windows per magnitude. Paper: 10,000.
    pub runs: u32,
    /// Johnson V magnitudes. Paper: 0 to 7.
    pub magnitudes: Vec<f64>,
    /// Algorithms run on every window.
    pub algorithms: Vec<AlgorithmId>,
    /// Seed of every random stream.
    pub seed: u64,
    /// The window model (geometry, PSF, sensor).
    pub model: WindowModel,
    /// Algorithm settings.
    pub centroid: CentroidConfig,
    /// Side of the lattice of positions the bound is averaged over.
    pub crlb_grid: usize,
}

impl Default for MonteCarloConfig {
    fn default() -> Self {
        let model = WindowModel::default();
        MonteCarloConfig {
            runs: 10_000,
            magnitudes: magnitude_range(0.0, 7.0, 0.2).unwrap_or_default(),
            algorithms: AlgorithmId::ALL.to_vec(),
            seed: 1,
            model,
            centroid: CentroidConfig::for_model(&model),
            crlb_grid: 8,
        }
    }
}

impl MonteCarloConfig {
    /// Reject unusable experiments, naming the field.
    pub fn validate(&self) -> Result<()> {
        check(self.runs >= 1, "montecarlo.runs", self.runs, ">= 1")?;
        check(!self.magnitudes.is_empty(), "montecarlo.magnitudes", "[]", "at least one magnitude")?;
        for &m in &self.magnitudes {
            check(m.is_finite() && (-10.0..=30.0).contains(&m), "montecarlo.magnitudes", m, "finite, -10 to 30")?;
        }
        check(!self.algorithms.is_empty(), "montecarlo.algorithms", "[]", "at least one algorithm")?;
        check((1..=256).contains(&self.crlb_grid), "montecarlo.crlb_grid", self.crlb_grid, "1 to 256")?;
        self.model.validate()?;
        self.centroid.validate()
    }
}

/// `start, start + step, ...` up to `stop` inclusive (within step/1000), rounded to 1e-9 so the
/// values print as written (`0:7:0.2` gives 36 magnitudes, 1.4 not 1.4000000000000001).
pub fn magnitude_range(start: f64, stop: f64, step: f64) -> Result<Vec<f64>> {
    check(step.is_finite() && step > 0.0, "magnitude range step", step, "finite, > 0")?;
    check(
        start.is_finite() && stop.is_finite() && stop >= start,
        "magnitude range",
        format!("{start}:{stop}"),
        "finite, stop >= start",
    )?;
    let n = ((stop - start) / step + 1e-3).floor() as usize + 1;
    check(n <= 100_000, "magnitude range count", n, "at most 100000 values")?;
    Ok((0..n).map(|k| ((start + k as f64 * step) * 1e9).round() / 1e9).collect())
}

/// Stream key of a magnitude: micro-magnitudes.
#[inline]
pub fn magnitude_key(magnitude: f64) -> u64 {
    (magnitude * 1e6).round() as i64 as u64
}

/// The truth and window of run `run` at `magnitude` (what every algorithm of that run sees).
pub fn simulate_window(model: &WindowModel, seed: u64, magnitude: f64, run: u64, out: &mut Window) -> StarTruth {
    let mut rng = stream(seed, &[magnitude_key(magnitude), run]);
    let truth = model.random_truth(&mut rng, magnitude);
    model.render(&mut rng, &truth, out);
    truth
}

/// Summary of one (algorithm, magnitude) cell. Error statistics are over valid runs; `None` when
/// there are none.
#[derive(Clone, Debug, PartialEq)]
pub struct CellStats {
    /// The algorithm.
    pub algorithm: AlgorithmId,
    /// True magnitude of the star.
    pub magnitude: f64,
    /// Windows run.
    pub runs: u32,
    /// Windows that gave a centroid.
    pub valid: u32,
    /// Mean of `|(x, y) - truth|`, pixels.
    pub centroid_err_mean_px: Option<f64>,
    /// RMS of `|(x, y) - truth|`, pixels.
    pub centroid_err_rms_px: Option<f64>,
    /// 95th percentile (nearest rank) of `|(x, y) - truth|`, pixels.
    pub centroid_err_p95_px: Option<f64>,
    /// Standard error of `centroid_err_mean_px` (`sd(e) / √n`), pixels.
    pub centroid_err_mean_se_px: Option<f64>,
    /// Standard error of `centroid_err_rms_px` (delta method: `sd(e²) / (2 rms √n)`), pixels.
    /// What statistical comparisons of RMS errors should use.
    pub centroid_err_rms_se_px: Option<f64>,
    /// Mean of `mag_est - mag_true`.
    pub mag_err_mean: Option<f64>,
    /// Sample standard deviation of `mag_est - mag_true`.
    pub mag_err_std: Option<f64>,
    /// Failures by kind, indexed like [`CentroidFailure::KINDS`].
    pub failures: [u32; 5],
    /// The Cramér–Rao bounds at this magnitude.
    pub crlb: Crlb,
}

/// All cells of an experiment, ordered by magnitude, then by algorithm in the config's order.
#[derive(Clone, Debug, PartialEq)]
pub struct MonteCarloResults {
    /// The cells.
    pub cells: Vec<CellStats>,
    /// The seed that produced them.
    pub seed: u64,
}

impl MonteCarloResults {
    /// The cell of `algorithm` at `magnitude` (compared to within 1e-9).
    pub fn cell(&self, algorithm: AlgorithmId, magnitude: f64) -> Option<&CellStats> {
        self.cells.iter().find(|c| c.algorithm == algorithm && (c.magnitude - magnitude).abs() < 1e-9)
    }
}

/// Per-run outcome of one algorithm: `(centroid error px, magnitude error)` or the failure kind.
type Outcome = std::result::Result<(f64, f64), usize>;

fn run_chunk(cfg: &MonteCarloConfig, magnitude: f64, runs: std::ops::Range<u32>, out: &mut Vec<Outcome>) {
    let k = cfg.algorithms.len();
    let mut w = Window::zeros(cfg.model.size_px);
    for run in runs {
        let truth = simulate_window(&cfg.model, cfg.seed, magnitude, u64::from(run), &mut w);
        let checked = check_window(&w);
        let bg = edge_background(&w);
        for &alg in &cfg.algorithms {
            let res = checked.and_then(|_| centroid_with_background(alg, &w, &bg, &cfg.centroid));
            out.push(match res {
                Ok(c) => {
                    let err = (c.x_px - truth.x_px).hypot(c.y_px - truth.y_px);
                    match cfg.model.sensor.magnitude(c.flux_dn) {
                        Some(m) => Ok((err, m - magnitude)),
                        None => Err(CentroidFailure::NonPositiveFlux { flux_dn: c.flux_dn }.kind_index()),
                    }
                }
                Err(f) => Err(f.kind_index()),
            });
        }
        debug_assert_eq!(out.len() % k, 0);
    }
}

/// Run the experiment on `threads` threads (0 = 1). `progress` is called with the number of
/// windows finished since its last call, from worker threads.
pub fn run(cfg: &MonteCarloConfig, threads: usize, progress: &(dyn Fn(u64) + Sync)) -> Result<MonteCarloResults> {
    cfg.validate()?;
    let chunks_per_mag = cfg.runs.div_ceil(CHUNK_RUNS) as usize;
    let items = cfg.magnitudes.len() * chunks_per_mag;
    let next = AtomicUsize::new(0);
    let threads = threads.clamp(1, items.max(1));
    let work = |_: usize| {
        let mut done: Vec<(usize, Vec<Outcome>)> = Vec::new();
        loop {
            let item = next.fetch_add(1, Ordering::Relaxed);
            if item >= items {
                break;
            }
            let (mi, ci) = (item / chunks_per_mag, (item % chunks_per_mag) as u32);
            let start = ci * CHUNK_RUNS;
            let end = (start + CHUNK_RUNS).min(cfg.runs);
            let mut out = Vec::with_capacity(((end - start) as usize) * cfg.algorithms.len());
            run_chunk(cfg, cfg.magnitudes[mi], start..end, &mut out);
            progress(u64::from(end - start));
            done.push((item, out));
        }
        done
    };
    let mut all: Vec<(usize, Vec<Outcome>)> = if threads == 1 {
        work(0)
    } else {
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..threads).map(|t| s.spawn(move || work(t))).collect();
            handles.into_iter().flat_map(|h| h.join().unwrap_or_default()).collect()
        })
    };
    all.sort_by_key(|(item, _)| *item);
    // A worker that panicked would leave items missing: never report partial statistics.
    if all.len() != items {
        return Err(crate::error::Error::InvalidConfig {
            field: "montecarlo",
            value: format!("{} of {} work items finished", all.len(), items),
            expected: "every work item to finish (a worker thread panicked)",
        });
    }
    let k = cfg.algorithms.len();
    let mut cells = Vec::with_capacity(cfg.magnitudes.len() * k);
    for (mi, &mag) in cfg.magnitudes.iter().enumerate() {
        let bound = crlb(&cfg.model, mag, cfg.crlb_grid)?;
        let outcomes = all[mi * chunks_per_mag..(mi + 1) * chunks_per_mag].iter().flat_map(|(_, o)| o.iter());
        let mut per_alg: Vec<(Vec<f64>, Vec<f64>, [u32; 5])> =
            (0..k).map(|_| (Vec::new(), Vec::new(), [0; 5])).collect();
        for (i, o) in outcomes.enumerate() {
            let slot = &mut per_alg[i % k];
            match o {
                Ok((e, me)) => {
                    slot.0.push(*e);
                    slot.1.push(*me);
                }
                Err(kind) => slot.2[*kind] += 1,
            }
        }
        for (ai, (errs, mag_errs, failures)) in per_alg.into_iter().enumerate() {
            cells.push(summarise(cfg.algorithms[ai], mag, cfg.runs, errs, &mag_errs, failures, bound));
        }
    }
    Ok(MonteCarloResults { cells, seed: cfg.seed })
}

fn summarise(
    algorithm: AlgorithmId,
    magnitude: f64,
    runs: u32,
    mut errs: Vec<f64>,
    mag_errs: &[f64],
    failures: [u32; 5],
    crlb: Crlb,
) -> CellStats {
    let n = errs.len();
    let nf = n as f64;
    let (mean, rms, p95, mmean, mstd, rms_se, mean_se) = if n == 0 {
        (None, None, None, None, None, None, None)
    } else {
        let mean = errs.iter().sum::<f64>() / nf;
        let ms = errs.iter().map(|e| e * e).sum::<f64>() / nf;
        let rms = ms.sqrt();
        let var_e2 = if n > 1 { errs.iter().map(|e| (e * e - ms).powi(2)).sum::<f64>() / (nf - 1.0) } else { 0.0 };
        let rms_se = if rms > 0.0 { var_e2.sqrt() / (2.0 * rms * nf.sqrt()) } else { 0.0 };
        let var_e = if n > 1 { (ms - mean * mean).max(0.0) * nf / (nf - 1.0) } else { 0.0 };
        let mean_se = (var_e / nf).sqrt();
        errs.sort_by(f64::total_cmp);
        let rank = ((0.95 * nf).ceil() as usize).clamp(1, n) - 1;
        let mmean = mag_errs.iter().sum::<f64>() / nf;
        let mstd = (n > 1).then(|| (mag_errs.iter().map(|e| (e - mmean).powi(2)).sum::<f64>() / (nf - 1.0)).sqrt());
        (Some(mean), Some(rms), Some(errs[rank]), Some(mmean), mstd, Some(rms_se), Some(mean_se))
    };
    CellStats {
        algorithm,
        magnitude,
        runs,
        valid: n as u32,
        centroid_err_mean_px: mean,
        centroid_err_rms_px: rms,
        centroid_err_p95_px: p95,
        centroid_err_mean_se_px: mean_se,
        centroid_err_rms_se_px: rms_se,
        mag_err_mean: mmean,
        mag_err_std: mstd,
        failures,
        crlb,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> MonteCarloConfig {
        MonteCarloConfig { runs: 1_200, magnitudes: vec![3.0, 6.5], ..Default::default() }
    }

    #[test]
    fn range_parsing_gives_the_paper_grid() {
        let m = magnitude_range(0.0, 7.0, 0.2).unwrap();
        assert_eq!(m.len(), 36);
        assert_eq!(m[7], 1.4);
        assert_eq!(*m.last().unwrap(), 7.0);
        assert!(magnitude_range(0.0, 7.0, 0.0).is_err());
        assert!(magnitude_range(3.0, 1.0, 0.5).is_err());
    }

    #[test]
    fn same_seed_same_numbers_whatever_the_thread_count() {
        let cfg = small();
        let a = run(&cfg, 1, &|_| {}).unwrap();
        let b = run(&cfg, 3, &|_| {}).unwrap();
        assert_eq!(a, b);
        let other = run(&MonteCarloConfig { seed: 2, ..small() }, 2, &|_| {}).unwrap();
        assert_ne!(a.cells[0].centroid_err_rms_px, other.cells[0].centroid_err_rms_px);
    }

    #[test]
    fn a_magnitude_gives_the_same_numbers_alone_or_in_a_sweep() {
        let sweep = run(&small(), 2, &|_| {}).unwrap();
        let alone = run(&MonteCarloConfig { magnitudes: vec![6.5], ..small() }, 1, &|_| {}).unwrap();
        for c in &alone.cells {
            assert_eq!(Some(c), sweep.cell(c.algorithm, 6.5));
        }
    }

    #[test]
    fn progress_counts_every_window_and_failures_add_up() {
        let total = std::sync::atomic::AtomicU64::new(0);
        let cfg = MonteCarloConfig { magnitudes: vec![7.0], ..small() };
        let r = run(&cfg, 2, &|n| {
            total.fetch_add(n, Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(total.load(Ordering::Relaxed), 1_200);
        for c in &r.cells {
            assert_eq!(c.valid + c.failures.iter().sum::<u32>(), c.runs, "{:?}", c.algorithm);
        }
        // At m = 7 ALG-1 loses some windows with no pixel above T: counted, not hidden.
        let alg1 = r.cell(AlgorithmId::CogThreshold, 7.0).unwrap();
        assert!(alg1.failures[1] > 0, "{alg1:?}");
    }

    #[test]
    fn invalid_configs_are_rejected() {
        assert!(run(&MonteCarloConfig { runs: 0, ..small() }, 1, &|_| {}).is_err());
        assert!(run(&MonteCarloConfig { magnitudes: vec![f64::NAN], ..small() }, 1, &|_| {}).is_err());
        assert!(run(&MonteCarloConfig { algorithms: vec![], ..small() }, 1, &|_| {}).is_err());
    }
}
