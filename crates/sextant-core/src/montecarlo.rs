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
    // Counted in f64 and checked before the cast: `1e21 as usize + 1` wrapped to an empty range.
    let count = ((stop - start) / step + 1e-3).floor() + 1.0;
    check(count <= 100_000.0, "magnitude range count", count, "at most 100000 values")?;
    let n = count as usize;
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
    /// 95th percentile (nearest rank) of `|(x, y) - truth|`, pixels: exact up to
    /// [`EXACT_QUANTILE_MAX_RUNS`] valid runs, then within [`QUANTILE_RELATIVE_ERROR`] of it.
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

/// Running mean and sum of squared deviations (Welford; two merge by Chan et al.'s formula), so
/// a cell's statistics need no per-run storage. Merged in a fixed order, so the same runs give
/// the same bits on any thread count.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Moments {
    n: u64,
    mean: f64,
    m2: f64,
}

impl Moments {
    fn push(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }

    fn merge(&mut self, o: &Moments) {
        if o.n == 0 {
            return;
        }
        if self.n == 0 {
            *self = *o;
            return;
        }
        let n = self.n + o.n;
        let d = o.mean - self.mean;
        self.mean += d * o.n as f64 / n as f64;
        self.m2 += o.m2 + d * d * (self.n as f64) * (o.n as f64) / n as f64;
        self.n = n;
    }

    /// Sample variance (n − 1).
    fn variance(&self) -> f64 {
        if self.n > 1 {
            (self.m2 / (self.n - 1) as f64).max(0.0)
        } else {
            0.0
        }
    }
}

/// Valid runs per cell up to which the 95th percentile is exact (every error kept, 8 bytes
/// each); beyond it the cell switches to [`LogHistogram`], whose answer is within
/// [`QUANTILE_RELATIVE_ERROR`] of the exact one. The default 10,000 runs stay exact.
pub const EXACT_QUANTILE_MAX_RUNS: usize = 20_000;

/// Relative accuracy α of the streaming 95th percentile: the value returned is within
/// `α × p95` of the exact nearest-rank percentile of the same runs.
pub const QUANTILE_RELATIVE_ERROR: f64 = 1e-3;

/// A log-bucketed histogram (the DDSketch construction): bucket `i` holds the values in
/// `(γ^(i−1), γ^i]` with `γ = (1 + α)/(1 − α)`, and reports `2γ^i/(γ + 1)`, within `α` of any
/// value in it. Counts add, so merging is exact and order-free; memory is one counter per
/// occupied bucket (≈ ln(max/min)/(2α): ~4,600 for errors spanning 10⁻⁴ to 1 px), whatever the
/// number of runs.
#[derive(Clone, Debug, Default, PartialEq)]
struct LogHistogram {
    /// Values ≤ 0 (an exact centroid).
    zeros: u64,
    buckets: std::collections::BTreeMap<i32, u64>,
}

impl LogHistogram {
    fn gamma() -> f64 {
        (1.0 + QUANTILE_RELATIVE_ERROR) / (1.0 - QUANTILE_RELATIVE_ERROR)
    }

    fn push(&mut self, x: f64) {
        if !(x > 0.0) {
            self.zeros += 1;
            return;
        }
        let i = (x.ln() / Self::gamma().ln()).ceil().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32;
        *self.buckets.entry(i).or_insert(0) += 1;
    }

    fn merge(&mut self, o: &LogHistogram) {
        self.zeros += o.zeros;
        for (&i, &c) in &o.buckets {
            *self.buckets.entry(i).or_insert(0) += c;
        }
    }

    /// The value of nearest rank `rank` (1-based).
    fn at_rank(&self, rank: u64) -> f64 {
        if rank <= self.zeros {
            return 0.0;
        }
        let g = Self::gamma();
        let mut seen = self.zeros;
        for (&i, &c) in &self.buckets {
            seen += c;
            if seen >= rank {
                return 2.0 * g.powi(i) / (g + 1.0);
            }
        }
        self.buckets.keys().next_back().map_or(0.0, |&i| 2.0 * g.powi(i) / (g + 1.0))
    }
}

/// The errors a cell keeps for its percentile: all of them, or their histogram.
#[derive(Clone, Debug, PartialEq)]
enum Quantiles {
    Exact(Vec<f64>),
    Sketch(LogHistogram),
}

impl Default for Quantiles {
    fn default() -> Self {
        Quantiles::Exact(Vec::new())
    }
}

impl Quantiles {
    fn push(&mut self, x: f64) {
        match self {
            Quantiles::Exact(v) => v.push(x),
            Quantiles::Sketch(h) => h.push(x),
        }
    }

    fn merge(&mut self, o: Quantiles) {
        match (&mut *self, o) {
            (Quantiles::Exact(a), Quantiles::Exact(b)) => {
                a.extend(b);
                if a.len() > EXACT_QUANTILE_MAX_RUNS {
                    let mut h = LogHistogram::default();
                    a.iter().for_each(|&x| h.push(x));
                    *self = Quantiles::Sketch(h);
                }
            }
            (Quantiles::Sketch(h), Quantiles::Exact(b)) => b.iter().for_each(|&x| h.push(x)),
            (Quantiles::Sketch(h), Quantiles::Sketch(o)) => h.merge(&o),
            (Quantiles::Exact(a), Quantiles::Sketch(mut h)) => {
                a.iter().for_each(|&x| h.push(x));
                *self = Quantiles::Sketch(h);
            }
        }
    }

    /// The nearest-rank quantile `p` of `n` values.
    fn quantile(self, p: f64, n: u64) -> f64 {
        let rank = ((p * n as f64).ceil() as u64).clamp(1, n.max(1));
        match self {
            Quantiles::Exact(mut v) => {
                v.sort_by(f64::total_cmp);
                v[(rank as usize).clamp(1, v.len()) - 1]
            }
            Quantiles::Sketch(h) => h.at_rank(rank),
        }
    }
}

/// One (algorithm, magnitude) cell's running statistics: constant memory per cell beyond
/// [`EXACT_QUANTILE_MAX_RUNS`] valid runs.
#[derive(Clone, Debug, Default, PartialEq)]
struct CellAcc {
    err: Moments,
    err_sq: Moments,
    mag_err: Moments,
    quantiles: Quantiles,
    failures: [u32; 5],
}

impl CellAcc {
    fn push(&mut self, err: f64, mag_err: f64) {
        self.err.push(err);
        self.err_sq.push(err * err);
        self.mag_err.push(mag_err);
        self.quantiles.push(err);
    }

    fn merge(&mut self, o: CellAcc) {
        self.err.merge(&o.err);
        self.err_sq.merge(&o.err_sq);
        self.mag_err.merge(&o.mag_err);
        self.quantiles.merge(o.quantiles);
        for (a, b) in self.failures.iter_mut().zip(o.failures) {
            *a += b;
        }
    }
}

/// Runs `runs` at `magnitude` through every algorithm: one accumulator per algorithm.
fn run_chunk(cfg: &MonteCarloConfig, magnitude: f64, runs: std::ops::Range<u32>) -> Vec<CellAcc> {
    let mut out = vec![CellAcc::default(); cfg.algorithms.len()];
    let mut w = Window::zeros(cfg.model.size_px);
    for run in runs {
        let truth = simulate_window(&cfg.model, cfg.seed, magnitude, u64::from(run), &mut w);
        let checked = check_window(&w);
        let bg = edge_background(&w);
        for (slot, &alg) in out.iter_mut().zip(&cfg.algorithms) {
            let res = checked.and_then(|_| centroid_with_background(alg, &w, &bg, &cfg.centroid));
            match res {
                Ok(c) => {
                    let err = (c.x_px - truth.x_px).hypot(c.y_px - truth.y_px);
                    match cfg.model.sensor.magnitude(c.flux_dn) {
                        Some(m) => slot.push(err, m - magnitude),
                        None => {
                            slot.failures[CentroidFailure::NonPositiveFlux { flux_dn: c.flux_dn }.kind_index()] += 1
                        }
                    }
                }
                Err(f) => slot.failures[f.kind_index()] += 1,
            }
        }
    }
    out
}

/// `work(item)` for every `item` in `0..items` on `threads` threads ([`crate::parallel::map_items`]:
/// results in item order, the same for any thread count).
fn parallel_items<T: Send>(items: usize, threads: usize, work: &(dyn Fn(usize) -> T + Sync)) -> Result<Vec<T>> {
    let all = crate::parallel::map_items(items, threads, work, &|_| false);
    let finished = all.iter().filter(|r| r.is_some()).count();
    // A worker that panicked would leave items missing: never report partial statistics.
    if finished != items {
        return Err(crate::error::Error::InvalidConfig {
            field: "montecarlo",
            value: format!("{finished} of {items} work items finished"),
            expected: "every work item to finish (a worker thread panicked)",
        });
    }
    Ok(all.into_iter().flatten().collect())
}

/// Work items in flight at once per thread: results are merged in item order a wave at a time,
/// so memory is a wave's accumulators, not the experiment's runs.
const WAVE_ITEMS_PER_THREAD: usize = 4;

/// Run the experiment on `threads` threads (0 = 1). `progress` is called with the number of
/// windows finished since its last call, from worker threads. Memory does not grow with the
/// number of runs beyond [`EXACT_QUANTILE_MAX_RUNS`] per cell: every statistic is aggregated as
/// the runs finish (exact mean, RMS, standard deviations and standard errors; the 95th
/// percentile exact up to that many runs, then within [`QUANTILE_RELATIVE_ERROR`]).
pub fn run(cfg: &MonteCarloConfig, threads: usize, progress: &(dyn Fn(u64) + Sync)) -> Result<MonteCarloResults> {
    cfg.validate()?;
    let chunks_per_mag = cfg.runs.div_ceil(CHUNK_RUNS) as usize;
    let items = cfg.magnitudes.len() * chunks_per_mag;
    let k = cfg.algorithms.len();
    let mut acc: Vec<CellAcc> = vec![CellAcc::default(); cfg.magnitudes.len() * k];
    let wave = threads.max(1) * WAVE_ITEMS_PER_THREAD;
    let mut first = 0;
    while first < items {
        let last = (first + wave).min(items);
        let done = parallel_items(last - first, threads, &|j| {
            let item = first + j;
            let (mi, ci) = (item / chunks_per_mag, (item % chunks_per_mag) as u32);
            let start = ci * CHUNK_RUNS;
            let end = (start + CHUNK_RUNS).min(cfg.runs);
            let out = run_chunk(cfg, cfg.magnitudes[mi], start..end);
            progress(u64::from(end - start));
            out
        })?;
        for (j, cells) in done.into_iter().enumerate() {
            let mi = (first + j) / chunks_per_mag;
            for (ai, c) in cells.into_iter().enumerate() {
                acc[mi * k + ai].merge(c);
            }
        }
        first = last;
    }
    let mut cells = Vec::with_capacity(cfg.magnitudes.len() * k);
    let mut acc = acc.into_iter();
    for &mag in &cfg.magnitudes {
        let bound = crlb(&cfg.model, mag, cfg.crlb_grid)?;
        for &alg in &cfg.algorithms {
            let a = acc.next().unwrap_or_default();
            cells.push(summarise(alg, mag, cfg.runs, a, bound));
        }
    }
    Ok(MonteCarloResults { cells, seed: cfg.seed })
}

fn summarise(algorithm: AlgorithmId, magnitude: f64, runs: u32, acc: CellAcc, crlb: Crlb) -> CellStats {
    let n = acc.err.n;
    let nf = n as f64;
    let failures = acc.failures;
    let (mean, rms, p95, mmean, mstd, rms_se, mean_se) = if n == 0 {
        (None, None, None, None, None, None, None)
    } else {
        let mean = acc.err.mean;
        let rms = acc.err_sq.mean.max(0.0).sqrt();
        let rms_se = if rms > 0.0 { acc.err_sq.variance().sqrt() / (2.0 * rms * nf.sqrt()) } else { 0.0 };
        let mean_se = (acc.err.variance() / nf).sqrt();
        let mstd = (n > 1).then(|| acc.mag_err.variance().sqrt());
        let p95 = acc.quantiles.quantile(0.95, n);
        (Some(mean), Some(rms), Some(p95), Some(acc.mag_err.mean), mstd, Some(rms_se), Some(mean_se))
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

/// One (algorithm, magnitude) cell of the centroid error-model calibration
/// ([`crate::measure::error_model`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorCell {
    /// The algorithm.
    pub algorithm: AlgorithmId,
    /// True magnitude of the star.
    pub magnitude: f64,
    /// Windows run.
    pub runs: u32,
    /// Windows that gave a centroid with a finite bound at the estimate (what the detector keeps).
    pub valid: u32,
    /// Geometric mean of the signal-to-noise ratio the algorithm measured
    /// ([`crate::measure::error_model::snr`] of its flux).
    pub snr: f64,
    /// Mean 2-D NEES `eᵀ C⁻¹ e` of the centroid error against the Cramér–Rao bound at the
    /// estimate (2 for an efficient, unbiased estimator).
    pub nees: f64,
    /// Standard error of `nees`.
    pub nees_se: f64,
    /// RMS of `|e|`, pixels.
    pub rms_px: f64,
}

impl ErrorCell {
    /// The inflation `nees / 2` the error model scales the bound by.
    pub fn inflation(&self) -> f64 {
        self.nees / 2.0
    }
}

/// Calibrate the centroid error model: for every (algorithm, magnitude) of `cfg`, the mean
/// normalised squared error of the algorithm's centroids against the Cramér–Rao bound computed
/// where the detector computes it (at the estimated position and flux). Same windows, seeds and
/// determinism as [`run`]; cells ordered by magnitude, then algorithm.
pub fn calibrate_errors(
    cfg: &MonteCarloConfig,
    threads: usize,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<ErrorCell>> {
    use crate::measure::crlb::fisher_information;
    use crate::measure::error_model::snr;
    cfg.validate()?;
    let chunks_per_mag = cfg.runs.div_ceil(CHUNK_RUNS) as usize;
    let k = cfg.algorithms.len();
    // Per item and algorithm: (valid, Σ nees, Σ nees², Σ ln snr, Σ |e|²).
    type Sums = (u32, f64, f64, f64, f64);
    let all = parallel_items(cfg.magnitudes.len() * chunks_per_mag, threads, &|item| {
        let (mi, ci) = (item / chunks_per_mag, (item % chunks_per_mag) as u32);
        let (start, end) = (ci * CHUNK_RUNS, ((ci + 1) * CHUNK_RUNS).min(cfg.runs));
        let mut sums: Vec<Sums> = vec![(0, 0.0, 0.0, 0.0, 0.0); k];
        let mut w = Window::zeros(cfg.model.size_px);
        for r in start..end {
            let truth = simulate_window(&cfg.model, cfg.seed, cfg.magnitudes[mi], u64::from(r), &mut w);
            if check_window(&w).is_err() {
                continue;
            }
            let bg = edge_background(&w);
            for (ai, &alg) in cfg.algorithms.iter().enumerate() {
                let Ok(c) = centroid_with_background(alg, &w, &bg, &cfg.centroid) else { continue };
                let info = fisher_information(&cfg.model, c.x_px, c.y_px, c.flux_dn.max(1e-6));
                let Some(cov) = info.try_inverse().filter(|m| m.iter().all(|x| x.is_finite())) else { continue };
                let c2 = nalgebra::Matrix2::new(cov[(0, 0)], cov[(0, 1)], cov[(1, 0)], cov[(1, 1)]);
                let Some(ci2) = c2.try_inverse().filter(|_| c2[(0, 0)] > 0.0 && c2[(1, 1)] > 0.0) else { continue };
                let e = nalgebra::Vector2::new(c.x_px - truth.x_px, c.y_px - truth.y_px);
                let nees = (e.transpose() * ci2 * e)[(0, 0)];
                let s = snr(c.flux_dn, &cfg.model.sensor, cfg.model.psf.sigma_px);
                let t = &mut sums[ai];
                *t = (t.0 + 1, t.1 + nees, t.2 + nees * nees, t.3 + s.max(1e-300).ln(), t.4 + e.norm_squared());
            }
        }
        progress(u64::from(end - start));
        sums
    })?;
    let mut cells = Vec::with_capacity(cfg.magnitudes.len() * k);
    for (mi, &magnitude) in cfg.magnitudes.iter().enumerate() {
        for (ai, &algorithm) in cfg.algorithms.iter().enumerate() {
            let (n, s1, s2, sl, se) = all[mi * chunks_per_mag..(mi + 1) * chunks_per_mag]
                .iter()
                .map(|sums| sums[ai])
                .fold((0, 0.0, 0.0, 0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2, a.3 + b.3, a.4 + b.4));
            let nf = f64::from(n.max(1));
            let mean = s1 / nf;
            let var = if n > 1 { ((s2 - nf * mean * mean) / (nf - 1.0)).max(0.0) } else { 0.0 };
            cells.push(ErrorCell {
                algorithm,
                magnitude,
                runs: cfg.runs,
                valid: n,
                snr: if n > 0 { (sl / nf).exp() } else { 0.0 },
                nees: if n > 0 { mean } else { f64::NAN },
                nees_se: (var / nf).sqrt(),
                rms_px: if n > 0 { (se / nf).sqrt() } else { f64::NAN },
            });
        }
    }
    Ok(cells)
}

/// The rows of `cells` an error-model table keeps, per algorithm in increasing signal-to-noise
/// ratio: cells where at least 20 % of the windows gave a centroid, scanned from faint to bright,
/// each kept only if its ratio exceeds the last kept one (saturation makes the measured ratio
/// stop growing at the bright end).
pub fn error_model_rows(cells: &[ErrorCell]) -> Vec<ErrorCell> {
    let mut algs: Vec<AlgorithmId> = Vec::new();
    for c in cells {
        if !algs.contains(&c.algorithm) {
            algs.push(c.algorithm);
        }
    }
    let mut rows = Vec::new();
    for a in algs {
        let mut mine: Vec<&ErrorCell> = cells.iter().filter(|c| c.algorithm == a).collect();
        mine.sort_by(|x, y| y.magnitude.total_cmp(&x.magnitude));
        let mut last = 0.0;
        for c in mine {
            if 5 * u64::from(c.valid) >= u64::from(c.runs) && c.nees.is_finite() && c.nees > 0.0 && c.snr > last {
                last = c.snr;
                rows.push(*c);
            }
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> MonteCarloConfig {
        MonteCarloConfig { runs: 1_200, magnitudes: vec![3.0, 6.5], ..Default::default() }
    }

    /// The shipped error model (`measure/error_model.csv`) is what its command writes: the cells
    /// at V 2, 4 and 6 recomputed with the calibration's settings (10,000 windows, seed 1; a
    /// magnitude's windows do not depend on the other magnitudes of the sweep) match the file to
    /// its printed precision. Regenerate the file with
    /// `sextant montecarlo --error-model crates/sextant-core/src/measure/error_model.csv --mags 0:8:0.2 --out out/error_model`
    /// after a change to an algorithm, the window model or the bound.
    #[test]
    fn the_shipped_error_model_is_what_its_command_writes() {
        let cfg = MonteCarloConfig { runs: 10_000, magnitudes: vec![2.0, 4.0, 6.0], seed: 1, ..Default::default() };
        let cells = calibrate_errors(&cfg, 2, &|_| {}).unwrap();
        let csv = crate::measure::error_model::SHIPPED_CSV;
        assert!(csv.contains("10000 windows per magnitude") && csv.contains("seed 1,"), "the file's settings changed");
        let mut checked = 0;
        for c in &cells {
            let row = csv
                .lines()
                .find(|l| l.starts_with(&format!("{},{},", c.algorithm.name(), c.magnitude)))
                .unwrap_or_else(|| panic!("no row for {} at {}", c.algorithm.name(), c.magnitude));
            let f: Vec<f64> = row.split(',').skip(2).map(|x| x.parse().unwrap()).collect();
            assert_eq!(f[0], f64::from(c.valid), "{row}");
            for (got, want) in [(c.snr, f[1]), (c.inflation(), f[2]), (c.nees_se, f[4])] {
                assert!((got - want).abs() <= 1e-6 * want.abs().max(1.0), "{row}: {got} vs {want}");
            }
            checked += 1;
        }
        assert_eq!(checked, 21);
    }

    #[test]
    fn error_model_rows_keep_measured_cells_in_increasing_snr() {
        let cell = |m: f64, valid: u32, snr: f64| ErrorCell {
            algorithm: AlgorithmId::Cog,
            magnitude: m,
            runs: 100,
            valid,
            snr,
            nees: 4.0,
            nees_se: 0.1,
            rms_px: 0.1,
        };
        // Too few valid at V 8; the ratio stops growing at V 1 (saturation).
        let rows =
            error_model_rows(&[cell(1.0, 100, 40.0), cell(2.0, 100, 50.0), cell(5.0, 90, 10.0), cell(8.0, 10, 1.0)]);
        assert_eq!(rows.iter().map(|r| r.magnitude).collect::<Vec<_>>(), vec![5.0, 2.0]);
        assert_eq!(rows[0].inflation(), 2.0);
    }

    #[test]
    fn range_parsing_gives_the_paper_grid() {
        let m = magnitude_range(0.0, 7.0, 0.2).unwrap();
        assert_eq!(m.len(), 36);
        assert_eq!(m[7], 1.4);
        assert_eq!(*m.last().unwrap(), 7.0);
        assert!(magnitude_range(0.0, 7.0, 0.0).is_err());
        assert!(magnitude_range(3.0, 1.0, 0.5).is_err());
        // 10²¹ values: refused by the count, not wrapped to an empty range.
        assert!(magnitude_range(0.0, 1e12, 1e-9).is_err());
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
            total.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(total.load(std::sync::atomic::Ordering::Relaxed), 1_200);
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

    /// Chan's merge gives the sequential mean and variance (to rounding), in any split.
    #[test]
    fn merged_moments_are_the_sequential_ones() {
        use rand::Rng;
        let mut rng = stream(3, &[]);
        let xs: Vec<f64> = (0..10_001).map(|_| rng.random::<f64>() * 3.0 + 1.0).collect();
        let mut all = Moments::default();
        xs.iter().for_each(|&x| all.push(x));
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        assert!((all.mean - mean).abs() < 1e-13 && (all.variance() - var).abs() < 1e-12 * var);
        for split in [1, 500, 5_000, 9_999] {
            let (mut a, mut b) = (Moments::default(), Moments::default());
            xs[..split].iter().for_each(|&x| a.push(x));
            xs[split..].iter().for_each(|&x| b.push(x));
            a.merge(&b);
            assert_eq!(a.n, all.n);
            assert!((a.mean - mean).abs() < 1e-13 && (a.variance() - var).abs() < 1e-12 * var, "split {split}");
        }
    }

    /// The histogram's nearest-rank quantiles are within α of the exact ones, at any rank, for
    /// errors spread over four decades.
    #[test]
    fn the_streaming_percentile_is_within_its_stated_bound() {
        use rand::Rng;
        let mut rng = stream(9, &[]);
        let mut xs: Vec<f64> = (0..60_000).map(|_| 10f64.powf(rng.random::<f64>() * 4.0 - 3.5)).collect();
        let mut h = LogHistogram::default();
        xs.iter().for_each(|&x| h.push(x));
        xs.sort_by(f64::total_cmp);
        for p in [0.01, 0.5, 0.95, 0.999, 1.0] {
            let rank = ((p * xs.len() as f64).ceil() as u64).max(1);
            let exact = xs[rank as usize - 1];
            let got = h.at_rank(rank);
            assert!((got - exact).abs() <= QUANTILE_RELATIVE_ERROR * exact * (1.0 + 1e-12), "p {p}: {got} vs {exact}");
        }
        assert!(h.buckets.len() < 5_000, "{} buckets", h.buckets.len());
    }

    /// Beyond the exact limit a cell's p95 comes from the histogram: still within α of the exact
    /// percentile of the same windows, computed here from the windows themselves; below it the
    /// percentile is exact.
    #[test]
    fn a_long_run_keeps_its_p95_within_the_bound_of_the_exact_one() {
        let runs = (EXACT_QUANTILE_MAX_RUNS + 5_000) as u32;
        let cfg =
            MonteCarloConfig { runs, magnitudes: vec![5.0], algorithms: vec![AlgorithmId::Cog], ..Default::default() };
        let cell = run(&cfg, 2, &|_| {}).unwrap().cells[0].clone();
        let mut w = Window::zeros(cfg.model.size_px);
        let mut errs = Vec::new();
        for r in 0..u64::from(runs) {
            let t = simulate_window(&cfg.model, cfg.seed, 5.0, r, &mut w);
            let bg = edge_background(&w);
            if let Ok(c) =
                check_window(&w).and_then(|_| centroid_with_background(AlgorithmId::Cog, &w, &bg, &cfg.centroid))
            {
                if cfg.model.sensor.magnitude(c.flux_dn).is_some() {
                    errs.push((c.x_px - t.x_px).hypot(c.y_px - t.y_px));
                }
            }
        }
        assert_eq!(cell.valid as usize, errs.len());
        let n = errs.len() as f64;
        let rms = (errs.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
        assert!((cell.centroid_err_rms_px.unwrap() - rms).abs() < 1e-12 * rms);
        errs.sort_by(f64::total_cmp);
        let exact = errs[((0.95 * n).ceil() as usize) - 1];
        let got = cell.centroid_err_p95_px.unwrap();
        assert!(got != exact && (got - exact).abs() <= QUANTILE_RELATIVE_ERROR * exact, "{got} vs {exact}");
        // Below the limit: exact.
        let small = MonteCarloConfig { runs: 3_000, ..cfg };
        let cell = run(&small, 1, &|_| {}).unwrap().cells[0].clone();
        let mut e: Vec<f64> = errs_of(&small);
        e.sort_by(f64::total_cmp);
        assert_eq!(cell.centroid_err_p95_px.unwrap(), e[((0.95 * e.len() as f64).ceil() as usize) - 1]);
    }

    fn errs_of(cfg: &MonteCarloConfig) -> Vec<f64> {
        let mut w = Window::zeros(cfg.model.size_px);
        (0..u64::from(cfg.runs))
            .filter_map(|r| {
                let t = simulate_window(&cfg.model, cfg.seed, cfg.magnitudes[0], r, &mut w);
                let bg = edge_background(&w);
                let c = check_window(&w)
                    .and_then(|_| centroid_with_background(cfg.algorithms[0], &w, &bg, &cfg.centroid))
                    .ok()?;
                cfg.model.sensor.magnitude(c.flux_dn)?;
                Some((c.x_px - t.x_px).hypot(c.y_px - t.y_px))
            })
            .collect()
    }
}
