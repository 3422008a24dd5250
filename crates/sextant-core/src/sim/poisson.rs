//! Exact Poisson sampling, fast for every mean.
//!
//! Star pixels of a 7x7 window have means from ~1e-6 e⁻ (window corners) to ~10⁵ e⁻ (a saturating
//! star), and a window needs 49 draws, so the sampler is on the Monte Carlo's hottest path.
//! - `mean < 10`: inversion by sequential search (one uniform, about `mean + 1` multiplications).
//! - `mean >= 10`: PTRS, the transformed rejection method with squeeze of W. Hörmann, "The
//!   transformed rejection method for generating Poisson random variables", Insurance:
//!   Mathematics and Economics 12 (1993) 39–45. About 1.1 uniform pairs per draw; the exact
//!   acceptance test uses `ln k!` from a table (k < 32) or Stirling's series.
//!
//! Both are exact samplers (no normal approximation). `tests` check mean, variance and the
//! probability mass function with chi-square tests at fixed seeds.

use rand::Rng;

/// `k!` for k < 32, built at compile time (`ln` is not a const fn, so the log is taken at the
/// rare call site). f64 holds these to within one rounding per factor.
const FACTORIALS: [f64; 32] = {
    let mut t = [1.0f64; 32];
    let mut k = 2;
    while k < 32 {
        t[k] = t[k - 1] * k as f64;
        k += 1;
    }
    t
};

fn ln_factorial(k: f64) -> f64 {
    if k < 32.0 {
        let i = k as usize;
        if i < 2 {
            0.0
        } else {
            FACTORIALS[i].ln()
        }
    } else {
        // Stirling's series; error below 1e-15 relative for k >= 32.
        let inv = 1.0 / k;
        let inv2 = inv * inv;
        (k + 0.5) * k.ln() - k
            + 0.5 * (2.0 * std::f64::consts::PI).ln()
            + inv * (1.0 / 12.0 - inv2 * (1.0 / 360.0 - inv2 / 1260.0))
    }
}

/// Draw one Poisson variate of mean `mean` (returned as f64; a non-positive or non-finite mean
/// gives 0).
#[inline]
pub fn sample_poisson<R: Rng + ?Sized>(rng: &mut R, mean: f64) -> f64 {
    if mean < 10.0 {
        if !(mean > 0.0) {
            return 0.0;
        }
        // exp(-mean) by its series for the tiny means of a window's outer pixels (error below
        // mean⁴/24 < 5e-14 there), by exp otherwise.
        let mut p = if mean < 1e-3 { 1.0 - mean * (1.0 - mean * (0.5 - mean / 6.0)) } else { (-mean).exp() };
        let mut cdf = p;
        let u: f64 = rng.random();
        let mut k = 0.0;
        // The loop ends: cdf -> 1 and u < 1; the cap guards the last ulp of rounding.
        while u > cdf && k < 1000.0 {
            k += 1.0;
            p *= mean / k;
            cdf += p;
        }
        k
    } else if mean.is_finite() {
        ptrs(rng, mean)
    } else {
        0.0
    }
}

fn ptrs<R: Rng + ?Sized>(rng: &mut R, mean: f64) -> f64 {
    let smu = mean.sqrt();
    let b = 0.931 + 2.53 * smu;
    let a = -0.059 + 0.02483 * b;
    let inv_alpha = 1.1239 + 1.1328 / (b - 3.4);
    let v_r = 0.9277 - 3.6224 / (b - 2.0);
    let ln_mean = mean.ln();
    loop {
        let u: f64 = rng.random::<f64>() - 0.5;
        let v: f64 = rng.random();
        let us = 0.5 - u.abs();
        let k = ((2.0 * a / us + b) * u + mean + 0.43).floor();
        if us >= 0.07 && v <= v_r {
            return k;
        }
        if k < 0.0 || (us < 0.013 && v > us) {
            continue;
        }
        if (v * inv_alpha / (a / (us * us) + b)).ln() <= -mean + k * ln_mean - ln_factorial(k) {
            return k;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_pcg::Pcg64Mcg;

    #[test]
    fn ln_factorial_is_continuous_across_the_table_edge() {
        // Stirling at 32 vs the exact product.
        let exact: f64 = (2..=40).map(|k| (k as f64).ln()).sum();
        assert!((ln_factorial(40.0) - exact).abs() < 1e-12);
        let exact31: f64 = (2..=31).map(|k| (k as f64).ln()).sum();
        assert!((ln_factorial(31.0) - exact31).abs() < 1e-12);
        assert_eq!(ln_factorial(0.0), 0.0);
        assert_eq!(ln_factorial(1.0), 0.0);
    }

    /// Mean and variance of N draws: each within 5 standard errors (false-alarm rate ~6e-7).
    #[test]
    fn moments_match_for_small_and_large_means() {
        let mut rng = Pcg64Mcg::new(0x5eed_0001);
        for &mean in &[0.0, 1e-4, 0.3, 2.5, 9.9, 10.0, 33.0, 1234.5, 1.0e5] {
            let n = 200_000;
            let xs: Vec<f64> = (0..n).map(|_| sample_poisson(&mut rng, mean)).collect();
            let m = xs.iter().sum::<f64>() / n as f64;
            let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n as f64 - 1.0);
            let se_mean = (mean / n as f64).sqrt();
            // Var of the sample variance for Poisson: (mu + 2 mu^2)/n approximately.
            let se_var = ((mean + 2.0 * mean * mean) / n as f64).sqrt();
            assert!((m - mean).abs() <= 5.0 * se_mean + 1e-12, "mean {mean}: got {m}");
            assert!((var - mean).abs() <= 5.0 * se_var + 1e-12, "var {mean}: got {var}");
        }
    }

    /// Chi-square goodness of fit against the exact pmf, both branches. Bins with an expected
    /// count of at least 20 are kept; the statistic is compared with the 99.99 % point of chi-square, so a
    /// correct sampler fails with probability 1e-4 per mean (and the seed is fixed).
    #[test]
    fn pmf_matches_chi_square() {
        let mut rng = Pcg64Mcg::new(0x5eed_0002);
        for &mean in &[4.2, 15.0, 60.0] {
            let n = 400_000usize;
            let mut counts = vec![0u64; 400];
            for _ in 0..n {
                let k = sample_poisson(&mut rng, mean) as usize;
                counts[k.min(399)] += 1;
            }
            let mut chi2 = 0.0;
            let mut dof = 0usize;
            for (k, &c) in counts.iter().enumerate().take(399) {
                let p = (-mean + k as f64 * f64::ln(mean) - ln_factorial(k as f64)).exp();
                let e = p * n as f64;
                if e >= 20.0 {
                    chi2 += (c as f64 - e).powi(2) / e;
                    dof += 1;
                }
            }
            // Wilson–Hilferty approximation of the 99.99 % quantile of chi-square(dof).
            let d = dof as f64;
            let z = 3.719;
            let q = d * (1.0 - 2.0 / (9.0 * d) + z * (2.0 / (9.0 * d)).sqrt()).powi(3);
            assert!(chi2 < q, "mean {mean}: chi2 {chi2:.1} > {q:.1} (dof {dof})");
        }
    }
}
