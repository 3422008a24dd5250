//! Sextant's Monte Carlo beside an implementation it shares nothing with: `scripts/montecarlo_numpy.py`,
//! ALG-1..5 vectorised in numpy from docs/model.md and docs/algorithms.md alone (its own random
//! streams, its own PSF sampling, ring statistics and algorithms). Both run the paper's experiment
//! (36 magnitudes x 10,000 windows, the default model); every cell must agree within the two
//! samples' errors: the fraction of valid runs (binomial), the RMS centroid error (delta-method
//! standard errors, each side's own) and the mean magnitude error (`sd / √n`).
//!
//! Tolerance: `Z = 4.5` combined standard errors. For ~540 comparisons of two correct
//! implementations, the chance that any one exceeds it is ~0.4 %; the seeds are fixed, so the
//! outcome is reproducible. How sharp that is, measured with the script against itself (seeds 7
//! and 8, 10,000 windows per cell): the same model gives at most 2.8 standard errors over the 180
//! RMS cells; with the read noise 2 % higher on one side, 5.1 in the worst cell and above 4 in five.

use crate::paper_findings::results;
use sextant_core::measure::centroid::AlgorithmId;
use std::process::Command;

const Z: f64 = 4.5;

fn field(row: &[&str], i: usize) -> Option<f64> {
    row.get(i).and_then(|s| s.parse().ok())
}

#[test]
fn sextant_and_an_independent_numpy_monte_carlo_agree_within_their_errors() {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/montecarlo_numpy.py");
    let out = Command::new("python3").args([script, "--runs", "10000", "--seed", "7"]).output().expect("python3");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = String::from_utf8(out.stdout).expect("utf-8");
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("algorithm,magnitude,runs,valid,centroid_err_rms_px,centroid_err_rms_se_px,mag_err_mean,mag_err_std")
    );
    let mut compared = 0;
    let mut worst: (f64, String) = (0.0, String::new());
    let mut failures = Vec::new();
    for line in lines {
        let row: Vec<&str> = line.split(',').collect();
        let alg: AlgorithmId = row[0].parse().expect("algorithm");
        let m: f64 = row[1].parse().expect("magnitude");
        let c = results().cell(alg, m).unwrap_or_else(|| panic!("no Sextant cell for {alg} at m = {m}"));
        let (n_runs, n_valid) = (field(&row, 2).expect("runs"), field(&row, 3).expect("valid"));
        let mut check = |what: &str, ours: f64, theirs: f64, se: f64| {
            let z = if se > 0.0 {
                (ours - theirs).abs() / se
            } else if ours == theirs {
                0.0
            } else {
                f64::INFINITY
            };
            let text = format!("{alg} m = {m}: {what} Sextant {ours:.6} numpy {theirs:.6} ({z:.2} standard errors)");
            if z > worst.0 {
                worst = (z, text.clone());
            }
            if z > Z {
                failures.push(text);
            }
            compared += 1;
        };
        // Valid fractions: binomial, the pooled fraction's variance.
        let (p1, p2) = (f64::from(c.valid) / f64::from(c.runs), n_valid / n_runs);
        let p = (f64::from(c.valid) + n_valid) / (f64::from(c.runs) + n_runs);
        check("valid fraction", p1, p2, (p * (1.0 - p) * (1.0 / f64::from(c.runs) + 1.0 / n_runs)).sqrt());
        if let (Some(r1), Some(s1), Some(r2), Some(s2)) =
            (c.centroid_err_rms_px, c.centroid_err_rms_se_px, field(&row, 4), field(&row, 5))
        {
            check("RMS centroid error, px", r1, r2, s1.hypot(s2));
        }
        if let (Some(m1), Some(d1), Some(m2), Some(d2)) =
            (c.mag_err_mean, c.mag_err_std, field(&row, 6), field(&row, 7))
        {
            check("mean magnitude error", m1, m2, (d1 / f64::from(c.valid).sqrt()).hypot(d2 / n_valid.sqrt()));
        }
    }
    eprintln!("{compared} comparisons; the largest: {}", worst.1);
    assert!(compared >= 36 * 5 * 3 - 10, "{compared} comparisons");
    assert!(
        failures.is_empty(),
        "{} of {compared} beyond {Z} standard errors:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
