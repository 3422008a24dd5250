//! The 3x3 LDLᵀ solver of `fast_gauss`'s normal equations.

/// LDLᵀ factorisation of a symmetric positive-definite 3x3 matrix (no square roots: three
/// divisions once, then a solve is a dozen multiply-adds).
pub(super) struct Ldl3 {
    l21: f64,
    l31: f64,
    l32: f64,
    inv_d: [f64; 3],
}

impl Ldl3 {
    /// From the upper triangle `[a11, a12, a13, a22, a23, a33]`; `None` unless positive definite.
    // Called from `fast_gauss` in another module: `#[inline]` keeps it inlined across codegen
    // units, as it was when both lived in one file.
    #[inline]
    pub(super) fn new(a: [f64; 6]) -> Option<Self> {
        let [a11, a12, a13, a22, a23, a33] = a;
        let d1 = a11;
        if !(d1 > 0.0) {
            return None;
        }
        let l21 = a12 / d1;
        let l31 = a13 / d1;
        let d2 = a22 - l21 * l21 * d1;
        if !(d2 > 0.0) {
            return None;
        }
        let l32 = (a23 - l31 * l21 * d1) / d2;
        let d3 = a33 - l31 * l31 * d1 - l32 * l32 * d2;
        if !(d3 > 0.0 && d3.is_finite()) {
            return None;
        }
        Some(Ldl3 { l21, l31, l32, inv_d: [1.0 / d1, 1.0 / d2, 1.0 / d3] })
    }

    #[inline]
    pub(super) fn solve(&self, b: [f64; 3]) -> [f64; 3] {
        let z1 = b[0];
        let z2 = b[1] - self.l21 * z1;
        let z3 = b[2] - self.l31 * z1 - self.l32 * z2;
        let x3 = z3 * self.inv_d[2];
        let x2 = z2 * self.inv_d[1] - self.l32 * x3;
        let x1 = z1 * self.inv_d[0] - self.l21 * x2 - self.l31 * x3;
        [x1, x2, x3]
    }
}
