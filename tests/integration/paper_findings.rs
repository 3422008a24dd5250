//! The AST-INPE paper's findings, reproduced by Sextant's Monte Carlo at the paper's settings
//! (10,000 runs per magnitude, the default model), and the bounds Sextant adds.
//!
//! Statistical tolerances: every comparison of two RMS errors requires the difference to exceed
//! `Z` combined standard errors of the RMS (delta method, reported per cell by the Monte Carlo;
//! the two cells share their windows, so treating them as independent is conservative). With
//! `Z = 4` a correct implementation fails a single comparison with probability < 1e-4; the seed
//! is fixed, so the outcome is reproducible.

use sextant_core::measure::centroid::AlgorithmId::{self, *};
use sextant_core::montecarlo::{magnitude_range, run, CellStats, MonteCarloConfig, MonteCarloResults};
use std::sync::OnceLock;

const Z: f64 = 4.0;
const PAPER: [AlgorithmId; 6] = [CogThreshold, Cog, Iwcog, Iwc, IwcThreshold, GaussFit];

/// The paper's experiment, run once for all tests of this module.
pub(crate) fn results() -> &'static MonteCarloResults {
    static R: OnceLock<MonteCarloResults> = OnceLock::new();
    R.get_or_init(|| {
        let cfg = MonteCarloConfig { seed: 2024, ..MonteCarloConfig::default() };
        assert_eq!(cfg.runs, 10_000);
        assert_eq!(cfg.magnitudes.len(), 36);
        let threads = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
        run(&cfg, threads, &|_| {}).expect("the default Monte Carlo runs")
    })
}

fn cell(a: AlgorithmId, m: f64) -> &'static CellStats {
    results().cell(a, m).unwrap_or_else(|| panic!("no cell for {a} at m = {m}"))
}

fn rms(c: &CellStats) -> f64 {
    c.centroid_err_rms_px.expect("valid runs")
}

fn se(c: &CellStats) -> f64 {
    c.centroid_err_rms_se_px.expect("valid runs")
}

/// `worse` has a larger RMS error than `better`, by more than Z combined standard errors.
fn assert_worse(worse: &CellStats, better: &CellStats, what: &str) {
    let d = rms(worse) - rms(better);
    let tol = Z * se(worse).hypot(se(better));
    assert!(
        d > tol,
        "{what}: {} at m = {} has RMS {:.5} px, {} has {:.5} px; difference {:.5} <= {:.5} (Z = {Z})",
        worse.algorithm,
        worse.magnitude,
        rms(worse),
        better.algorithm,
        rms(better),
        d,
        tol
    );
}

fn mags(start: f64, stop: f64) -> Vec<f64> {
    magnitude_range(start, stop, 0.2).expect("valid range")
}

/// Paper §5: "a large increase in centroiding and magnitude estimation errors for stars brighter
/// than magnitude 1.2", from saturation of the 10-bit ADC, for the light-weight algorithms.
/// (Sextant's ALG-6 leaves saturated pixels out of the fit, so it keeps near the bound there;
/// see docs/algorithms.md.)
#[test]
fn errors_rise_below_magnitude_1_2_from_saturation() {
    for a in [CogThreshold, Cog, Iwc, IwcThreshold] {
        for m in [0.2, 0.4, 0.6] {
            assert_worse(cell(a, m), cell(a, 1.2), "saturation");
        }
        // and the magnitude estimate is biased faint by the clipped core
        let bias = cell(a, 0.4).mag_err_mean.expect("valid");
        assert!(bias > 0.1, "{a}: magnitude bias at m = 0.4 is {bias}");
    }
    assert_worse(cell(Iwcog, 0.4), cell(Iwcog, 1.0), "saturation");
}

/// Paper §5: "For intermediate magnitudes (1.4 to 4.0) ALG-3 ... performs poorly"; the issue
/// fixes the testable form: ALG-3 is worse than ALG-2 for 1.4 <= m <= 3.
#[test]
fn iwcog_is_worse_than_cog_at_intermediate_magnitudes() {
    for m in mags(1.4, 3.0) {
        assert_worse(cell(Iwcog, m), cell(Cog, m), "ALG-3 vs ALG-2");
    }
}

/// Paper §5: "For dim stars (mag > 4) ... ALG-2 performs the worst". At the faint end the
/// RMS of ALG-2 is dominated by a few wild windows (its standard error is a quarter of its
/// value at m = 6), so the significance test uses the mean error, and the RMS ordering is
/// checked as an ordering.
#[test]
fn cog_is_the_worst_for_dim_stars() {
    for m in mags(5.0, 7.0) {
        for a in PAPER.into_iter().filter(|&a| a != Cog) {
            let (worst, other) = (cell(Cog, m), cell(a, m));
            assert!(rms(worst) > rms(other), "{a} is worse than ALG-2 at m = {m}");
            let mean = |c: &CellStats| c.centroid_err_mean_px.expect("valid");
            let mse = |c: &CellStats| c.centroid_err_mean_se_px.expect("valid");
            let d = mean(worst) - mean(other);
            let tol = Z * mse(worst).hypot(mse(other));
            assert!(
                d > tol,
                "ALG-2 vs {a} at m = {m}: mean errors {:.4} vs {:.4}, diff {d:.4} <= {tol:.4}",
                mean(worst),
                mean(other)
            );
        }
    }
}

/// Paper §5: the thresholding of ALG-1 makes it underestimate the brightness of dim stars; the
/// issue fixes the testable form: its magnitude error exceeds 0.1 at m = 5.
#[test]
fn thresholded_cog_magnitude_error_exceeds_0_1_at_m5() {
    let c = cell(CogThreshold, 5.0);
    let mean = c.mag_err_mean.expect("valid");
    let sd = c.mag_err_std.expect("valid");
    let se_mean = sd / f64::from(c.valid).sqrt();
    assert!(mean - Z * se_mean > 0.1, "ALG-1 magnitude error at m = 5: {mean:.4} ± {se_mean:.4}");
    // ALG-6's is an order of magnitude smaller.
    assert!(cell(GaussFit, 5.0).mag_err_mean.expect("valid").abs() < 0.02);
}

/// Paper §5: "ALG-6, a shape fitting algorithm, is the most accurate".
#[test]
fn gauss_fit_is_the_most_accurate_for_2_to_6() {
    for m in mags(2.0, 6.0) {
        for a in PAPER.into_iter().filter(|&a| a != GaussFit) {
            // At the faint end ALG-5 comes within noise of ALG-6 on some magnitudes in the
            // paper's figure too; require a strict ordering of the RMS and a significant gap
            // where the gap is large, as the paper shows.
            let (fit, other) = (cell(GaussFit, m), cell(a, m));
            assert!(rms(fit) < rms(other), "{a} beats ALG-6 at m = {m}: {} vs {}", rms(other), rms(fit));
            if m <= 5.0 {
                assert_worse(other, fit, "ALG-6 best");
            }
        }
    }
}

/// No estimator beats the Cramér–Rao bound beyond its statistical error. Valid where the
/// estimators are unbiased enough for the bound to apply: everywhere they give valid runs at
/// all magnitudes >= 1.2 (below, saturation clips the data and the bound treats clipped pixels as
/// missing, which is not a bound on estimators that use them).
#[test]
fn no_algorithm_beats_the_bound() {
    for c in &results().cells {
        if c.magnitude < 1.2 || c.valid < c.runs {
            continue;
        }
        let bound = c.crlb.centroid_rms_px;
        assert!(
            rms(c) > bound - Z * se(c),
            "{} at m = {}: RMS {:.5} below the bound {:.5} by more than {Z} SE ({:.5})",
            c.algorithm,
            c.magnitude,
            rms(c),
            bound,
            se(c)
        );
    }
}

/// Beyond the paper: Sextant's ALG-6 is within 5 % of the bound for 2 <= m <= 6 (an independent
/// least-squares fit of this model reaches ~3 %).
#[test]
fn gauss_fit_is_within_5_percent_of_the_bound() {
    for m in mags(2.0, 6.0) {
        let c = cell(GaussFit, m);
        let ratio = rms(c) / c.crlb.centroid_rms_px;
        // The measured ratio must sit below 1.05 by Z standard errors of the estimate.
        assert!(ratio + Z * se(c) / c.crlb.centroid_rms_px < 1.05, "m = {m}: ALG-6 / CRLB = {ratio:.4}");
    }
}

/// Beyond the paper: `fast_gauss` keeps within 10 % of ALG-6's RMS error for 2 <= m <= 6 (its
/// cost, a tenth of ALG-6's, is measured by the benchmarks, not here: no timed assertions).
#[test]
fn fast_gauss_is_within_10_percent_of_gauss_fit() {
    for m in mags(2.0, 6.0) {
        let (fast, fit) = (cell(FastGauss, m), cell(GaussFit, m));
        let ratio = rms(fast) / rms(fit);
        let ratio_se = ratio * (se(fast) / rms(fast)).hypot(se(fit) / rms(fit));
        assert!(ratio + Z * ratio_se < 1.10, "m = {m}: fast_gauss / ALG-6 = {ratio:.4} ± {ratio_se:.4}");
        assert_eq!(fast.valid, fast.runs, "fast_gauss failed on some windows at m = {m}");
    }
}

/// Every failure is counted: valid + failures = runs in every cell.
#[test]
fn failures_are_accounted_for() {
    for c in &results().cells {
        assert_eq!(c.valid + c.failures.iter().sum::<u32>(), c.runs, "{} at {}", c.algorithm, c.magnitude);
    }
}
