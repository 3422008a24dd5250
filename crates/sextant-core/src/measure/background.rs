//! Background level and noise from the window's edge ring.
//!
//! The paper estimates the background `b` as the mean, and the noise `σ` as the sample standard
//! deviation (`n - 1`), of the pixels on the window's outer ring (24 pixels for 7x7), and sets the
//! threshold `T = b + k σ` with `k = 3.5`.

use crate::image::Window;

/// Background statistics of a window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeBackground {
    /// Mean of the edge pixels, DN.
    pub mean_dn: f64,
    /// Sample standard deviation (n - 1) of the edge pixels, DN.
    pub sigma_dn: f64,
    /// Number of edge pixels used (4 size - 4).
    pub count: usize,
}

impl EdgeBackground {
    /// Threshold `b + k σ`, DN.
    #[inline]
    pub fn threshold_dn(&self, k_sigma: f64) -> f64 {
        self.mean_dn + k_sigma * self.sigma_dn
    }
}

/// Mean and sample standard deviation of the outer ring of `w` (size >= 2).
///
/// The ring is summed as four independent sides (top and bottom rows, left and right columns
/// without the corners) so the additions overlap instead of forming one 24-long chain.
pub fn edge_background(w: &Window) -> EdgeBackground {
    let n = w.size();
    let last = n - 1;
    let px = w.pixels();
    // Accumulators: [top, bottom, left, right].
    let (mut s, mut s2) = ([0.0f64; 4], [0.0f64; 4]);
    for u in 0..n {
        let (t, b) = (px[u], px[last * n + u]);
        s[0] += t;
        s2[0] += t * t;
        s[1] += b;
        s2[1] += b * b;
    }
    for v in 1..last {
        let (l, r) = (px[v * n], px[v * n + last]);
        s[2] += l;
        s2[2] += l * l;
        s[3] += r;
        s2[3] += r * r;
    }
    let sum = (s[0] + s[1]) + (s[2] + s[3]);
    let sum2 = (s2[0] + s2[1]) + (s2[2] + s2[3]);
    let count = 4 * n - 4;
    let c = count as f64;
    let mean = sum / c;
    // DN values are < 2^16, so the one-pass variance loses nothing that matters in f64 (relative
    // error ~1e-16 · mean² / var).
    let var = ((sum2 - c * mean * mean) / (c - 1.0)).max(0.0);
    EdgeBackground { mean_dn: mean, sigma_dn: var.sqrt(), count }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_of_a_7x7_has_24_pixels_and_ignores_the_inside() {
        // Edge pixels hold 10 + their ring index; the inside holds a huge star.
        let mut w = Window::zeros(7);
        let mut ring = Vec::new();
        for v in 0..7 {
            for u in 0..7 {
                let edge = u == 0 || v == 0 || u == 6 || v == 6;
                let val = if edge { 10.0 + ring.len() as f64 } else { 1.0e6 };
                if edge {
                    ring.push(val);
                }
                w.pixels_mut()[v * 7 + u] = val;
            }
        }
        let b = edge_background(&w);
        assert_eq!(b.count, 24);
        let mean = ring.iter().sum::<f64>() / 24.0;
        let sd = (ring.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 23.0).sqrt();
        assert!((b.mean_dn - mean).abs() < 1e-12);
        assert!((b.sigma_dn - sd).abs() < 1e-12);
        assert!((b.threshold_dn(3.5) - (mean + 3.5 * sd)).abs() < 1e-12);
    }

    #[test]
    fn flat_ring_has_zero_sigma() {
        let w = Window::from_pixels(5, vec![56.0; 25]).unwrap();
        let b = edge_background(&w);
        assert_eq!(b.count, 16);
        assert_eq!(b.mean_dn, 56.0);
        assert_eq!(b.sigma_dn, 0.0);
    }
}
