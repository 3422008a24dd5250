//! Standard normal draws in single precision, two from each 64-bit word: the frame renderer's
//! read noise and shot-noise limit, about a million a frame.
//!
//! The method is the ziggurat of G. Marsaglia and W. W. Tsang, "The ziggurat method for
//! generating random variables", Journal of Statistical Software 5(8) (2000), with 256 layers
//! (`R` = 3.6541528853610088, layer area `V` = 4.92867323399e-3), and the tail beyond `R` by
//! Marsaglia's exponential method (1964). Each 32-bit half of a word is one try: its low 8 bits
//! pick the layer and its high 24 bits the signed abscissa, so the layer and the value never share
//! bits (the flaw J. A. Doornik, "An improved ziggurat method to generate normal random samples",
//! 2005, found in the original). A try lands in its layer's rectangle below the curve with
//! probability 0.985; the rest (the wedges and the tail) take more words from the same generator.
//! The draws are exact for the normal distribution to the tables' single precision: abscissae on a
//! grid of 2⁻²³ of a layer's half-width (2.6e-8 σ in the layer at the mode, 4.7e-7 σ in the base
//! layer).
//!
//! rand_distr's `StandardNormal` is the same method in double precision from one 64-bit word a
//! draw, through a function call; a frame spent 30 % of its time in it. The draws here are a
//! function of the generator's words alone.

use rand::RngCore;
use std::sync::LazyLock;

/// The base layer's right edge: the tail starts here.
const R: f64 = 3.654_152_885_361_009;
/// The area of every layer (the base one includes the tail), for the unnormalised density.
const V: f64 = 4.928_673_233_99e-3;
/// Layers.
const N: usize = 256;

/// `x[i]`: layer `i`'s half-width (`x[0] = V / f(R)` for the base, `x[1] = R`, `x[N] = 0`);
/// `f[i] = exp(−x[i]²/2)`.
struct Tables {
    x: [f32; N + 1],
    f: [f32; N + 1],
}

static TABLES: LazyLock<Tables> = LazyLock::new(|| {
    let pdf = |x: f64| (-0.5 * x * x).exp();
    let mut x = [0.0f64; N + 1];
    x[0] = V / pdf(R);
    x[1] = R;
    for i in 1..N - 1 {
        // Layer i spans heights f(x[i]) to f(x[i + 1]) over [0, x[i]], with area V.
        x[i + 1] = (-2.0 * (V / x[i] + pdf(x[i])).ln()).sqrt();
    }
    x[N] = 0.0;
    let (mut xf, mut ff) = ([0.0f32; N + 1], [0.0f32; N + 1]);
    for i in 0..=N {
        xf[i] = x[i] as f32;
        ff[i] = pdf(x[i]) as f32;
    }
    Tables { x: xf, f: ff }
});

/// Fill `out` with standard normal draws from `rng`, two from each of its 64-bit words.
#[inline]
pub fn fill_standard_normal<R: RngCore + ?Sized>(rng: &mut R, out: &mut [f32]) {
    let t = &*TABLES;
    let mut pairs = out.chunks_exact_mut(2);
    for pair in &mut pairs {
        let word = rng.next_u64();
        pair[0] = one(t, word as u32, rng);
        pair[1] = one(t, (word >> 32) as u32, rng);
    }
    if let [last] = pairs.into_remainder() {
        *last = one(t, rng.next_u64() as u32, rng);
    }
}

/// One standard normal draw from `rng` (one 64-bit word, its high half unused).
#[inline]
pub fn standard_normal<R: RngCore + ?Sized>(rng: &mut R) -> f32 {
    let word = rng.next_u64();
    one(&TABLES, word as u32, rng)
}

/// A try from the 32 bits `bits`: its layer (low 8 bits) and signed abscissa in (−1, 1) of the
/// layer's half-width (high 24 bits).
#[inline(always)]
fn try_bits(t: &Tables, bits: u32) -> (usize, f32) {
    let layer = (bits & 0xff) as usize;
    let u = (((bits >> 8) as i32 - (1 << 23)) as f32 + 0.5) * (1.0 / (1u32 << 23) as f32);
    (layer, u * t.x[layer])
}

#[inline(always)]
fn one<R: RngCore + ?Sized>(t: &Tables, bits: u32, rng: &mut R) -> f32 {
    let (layer, x) = try_bits(t, bits);
    if x.abs() < t.x[layer + 1] {
        return x;
    }
    rejected(t, layer, x, rng)
}

/// A uniform in (0, 1), from 24 bits of a word of `rng`.
fn open_unit<R: RngCore + ?Sized>(rng: &mut R) -> f64 {
    ((rng.next_u64() >> 40) as f64 + 0.5) * (1.0 / (1u64 << 24) as f64)
}

/// The rare tries outside their layer's inner rectangle: the base layer's tail, or a wedge's
/// accept test, then new tries from `rng` until one is accepted.
#[cold]
#[inline(never)]
fn rejected<R: RngCore + ?Sized>(t: &Tables, mut layer: usize, mut x: f32, rng: &mut R) -> f32 {
    loop {
        if layer == 0 {
            // Beyond R: x = R + a with a ~ Exp(R) accepted with probability exp(−a²/2).
            loop {
                let a = -open_unit(rng).ln() / R;
                let y = -open_unit(rng).ln();
                if 2.0 * y >= a * a {
                    return ((R + a) as f32).copysign(x);
                }
            }
        }
        // The wedge between the layer's inner rectangle and the curve.
        let y = f64::from(t.f[layer]) + f64::from(t.f[layer + 1] - t.f[layer]) * open_unit(rng);
        let xx = f64::from(x);
        if y < (-0.5 * xx * xx).exp() {
            return x;
        }
        (layer, x) = try_bits(t, rng.next_u64() as u32);
        if x.abs() < t.x[layer + 1] {
            return x;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::stream;

    /// The standard normal CDF, from libm's erfc (an independent implementation).
    fn phi(z: f64) -> f64 {
        0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
    }

    #[test]
    fn the_tables_close_at_the_top_and_every_layer_has_the_same_area() {
        let t = &*TABLES;
        // The top layer ends at the mode: its rectangle reaches f = 1 (the constants' precision).
        let top = V / f64::from(t.x[N - 1]) + f64::from(t.f[N - 1]);
        assert!((top - 1.0).abs() < 1e-6, "top {top}");
        for i in 1..N {
            let area = f64::from(t.x[i]) * f64::from(t.f[i + 1] - t.f[i]);
            assert!((area - V).abs() < 2e-3 * V, "layer {i}: {area}");
            assert!(t.x[i + 1] < t.x[i]);
        }
    }

    /// 2,000,000 draws: moments within 5 standard errors, and the histogram over 40 bins of
    /// [−5, 5] plus two tails against Φ by chi-square (42 degrees of freedom less one; the
    /// 1e-6 quantile of chi-square(41) is about 90).
    #[test]
    fn draws_follow_the_standard_normal() {
        let n = 2_000_000usize;
        let mut z = vec![0.0f32; n];
        let mut rng = stream(2026, &[12, 18]);
        fill_standard_normal(&mut rng, &mut z[..n - 1]);
        z[n - 1] = standard_normal(&mut rng);
        let nf = n as f64;
        let mean = z.iter().map(|&v| f64::from(v)).sum::<f64>() / nf;
        let m2 = z.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / nf;
        let m4 = z.iter().map(|&v| (f64::from(v) - mean).powi(4)).sum::<f64>() / nf;
        // Standard errors: mean 1/√n, variance √(2/n), fourth moment √(96/n).
        assert!(mean.abs() < 5.0 / nf.sqrt(), "mean {mean}");
        assert!((m2 - 1.0).abs() < 5.0 * (2.0 / nf).sqrt(), "variance {m2}");
        assert!((m4 - 3.0).abs() < 5.0 * (96.0 / nf).sqrt(), "fourth moment {m4}");
        let edges: Vec<f64> = (0..=40).map(|k| -5.0 + 0.25 * f64::from(k)).collect();
        let mut counts = vec![0usize; 42];
        for &v in &z {
            let v = f64::from(v);
            let k = if v < -5.0 {
                0
            } else if v >= 5.0 {
                41
            } else {
                (1 + ((v + 5.0) / 0.25) as usize).min(40)
            };
            counts[k] += 1;
        }
        let mut chi2 = 0.0;
        for (k, &c) in counts.iter().enumerate() {
            let p = match k {
                0 => phi(-5.0),
                41 => 1.0 - phi(5.0),
                _ => phi(edges[k]) - phi(edges[k - 1]),
            };
            let want = p * nf;
            chi2 += (c as f64 - want).powi(2) / want;
        }
        assert!(chi2 < 90.0, "chi-square {chi2} over 42 bins: {counts:?}");
        // The tail (beyond R) and the wedges are reached: draws beyond 3.7 σ exist, at the rate
        // 2(1 − Φ(3.7)) = 2.16e-4 (4,310 expected; Poisson σ 66).
        let beyond = z.iter().filter(|v| v.abs() > 3.7).count() as f64;
        let want = 2.0 * (1.0 - phi(3.7)) * nf;
        assert!((beyond - want).abs() < 5.0 * want.sqrt(), "beyond 3.7: {beyond} vs {want}");
    }

    #[test]
    fn a_stream_gives_the_same_draws() {
        let mut a = vec![0.0f32; 1001];
        let mut b = vec![0.0f32; 1001];
        fill_standard_normal(&mut stream(5, &[1]), &mut a);
        fill_standard_normal(&mut stream(5, &[1]), &mut b);
        assert_eq!(a, b);
        fill_standard_normal(&mut stream(5, &[2]), &mut b);
        assert_ne!(a, b);
    }
}
