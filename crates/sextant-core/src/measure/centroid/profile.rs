//! Sampled Gaussian profiles shared by `iwcog` and `fast_gauss` (one `exp` per axis).

/// Samples `exp(-(k - x)² a)` at the centred pixel coordinates `k = -M/2 ..= M/2`, up to the
/// factor `exp(-x² a)` common to all of them.
///
/// `exp(-(k - x)² a) = exp(-x² a) · exp(-k² a) · exp(2 a x)^k`: the `exp(-k² a)` are constants
/// (`ck`), so an axis costs one `exp` and either a second, independent `exp` or a division
/// (`LATENCY_BOUND` picks). Falls back to direct evaluation (with the
/// common factor divided out) where the powers would overflow.
#[inline(always)]
pub(super) fn centred_gaussian<const M: usize, const LATENCY_BOUND: bool>(x: f64, a: f64, ck: &[f64; M]) -> [f64; M] {
    let half = (M / 2) as f64;
    let mut out = [0.0; M];
    if 2.0 * a * x.abs() * half > 600.0 {
        for (k, o) in out.iter_mut().enumerate() {
            let t = k as f64 - half;
            *o = (-(t * t - 2.0 * t * x) * a).exp();
        }
        return out;
    }
    let e = (2.0 * a * x).exp();
    // ALG-3 is one long dependency chain, where a second, overlapping exp is cheaper than a
    // division after the first; `fast_gauss` has independent work to hide the division behind.
    let em = if LATENCY_BOUND { (-2.0 * a * x).exp() } else { 1.0 / e };
    let mid = M / 2;
    out[mid] = ck[mid];
    let (mut up, mut down) = (1.0, 1.0);
    for j in 1..=mid {
        up *= e;
        down *= em;
        out[mid + j] = ck[mid + j] * up;
        out[mid - j] = ck[mid - j] * down;
    }
    out
}

/// `exp(-k² a)` for `k = -M/2 ..= M/2`, from one `exp`: successive ratios are
/// `exp(-(2k + 1) a)`, each the previous times `exp(-2a)`.
#[inline(always)]
pub(super) fn centred_constants<const M: usize>(a: f64) -> [f64; M] {
    let mid = M / 2;
    let e1 = (-a).exp();
    let e2 = e1 * e1;
    let mut ck = [0.0; M];
    ck[mid] = 1.0;
    let (mut c, mut ratio) = (1.0, e1);
    for j in 1..=mid {
        c *= ratio;
        ratio *= e2;
        ck[mid + j] = c;
        ck[mid - j] = c;
    }
    ck
}
