//! Pixel containers: a full digitised frame ([`Frame`], what a detector reads out) and a small
//! square window of pixel values ([`Window`], what a centroiding algorithm sees). Both the
//! simulator, which fills them, and the measurement side, which reads them, use these types.
//!
//! # Conventions
//! ROS/OpenCV pixels: pixel `(u, v)` (column, row) has its centre at `(u, v)` and covers
//! `[u-0.5, u+0.5) x [v-0.5, v+0.5)`; storage is row-major, index `v * width + u`.

/// A digitised frame, row-major `dn[v * width + u]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Pixel values, DN.
    pub dn: Vec<u16>,
}

impl Frame {
    /// Value at `(u, v)`.
    #[inline]
    pub fn at(&self, u: usize, v: usize) -> u16 {
        self.dn[v * self.width + u]
    }
}

/// A square window of pixel values in DN (after the ADC, so integers stored as f64).
#[derive(Clone, Debug, PartialEq)]
pub struct Window {
    size: usize,
    dn: Vec<f64>,
}

impl Window {
    /// A window of `size x size` zeros.
    pub fn zeros(size: usize) -> Self {
        Window { size, dn: vec![0.0; size * size] }
    }

    /// Wrap row-major pixel values; `None` unless `dn.len() == size²`.
    pub fn from_pixels(size: usize, dn: Vec<f64>) -> Option<Self> {
        (dn.len() == size * size).then_some(Window { size, dn })
    }

    /// Side length, pixels.
    #[inline]
    pub fn size(&self) -> usize {
        self.size
    }

    /// Row-major pixel values, DN.
    #[inline]
    pub fn pixels(&self) -> &[f64] {
        &self.dn
    }

    /// Mutable row-major pixel values, DN.
    #[inline]
    pub fn pixels_mut(&mut self) -> &mut [f64] {
        &mut self.dn
    }

    /// Value of pixel `(u, v)`.
    #[inline]
    pub fn at(&self, u: usize, v: usize) -> f64 {
        self.dn[v * self.size + u]
    }

    /// Coordinate of the window's central pixel centre, `(size - 1) / 2`.
    #[inline]
    pub fn center_px(&self) -> f64 {
        (self.size as f64 - 1.0) * 0.5
    }
}
