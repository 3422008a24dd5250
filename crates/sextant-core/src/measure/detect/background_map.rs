//! Step 1 of detection: the background level and noise per tile (see the parent module's
//! docs).

use super::*;

/// Per-tile background level and noise.
#[derive(Clone, Debug, PartialEq)]
pub struct BackgroundMap {
    /// Tile side, pixels.
    pub tile_px: usize,
    /// Tiles across.
    pub tiles_x: usize,
    /// Tiles down.
    pub tiles_y: usize,
    /// Level per tile, DN, row-major.
    pub level_dn: Vec<f64>,
    /// Noise per tile, DN.
    pub sigma_dn: Vec<f64>,
}

/// Background samples: every `SUBSAMPLE`-th pixel of every `SUBSAMPLE`-th row of a tile.
pub(super) const SUBSAMPLE: usize = 8;

/// Estimate the background of `frame` in tiles of `tile_px` (see the module docs).
pub fn estimate_background(frame: &Frame, tile_px: usize) -> BackgroundMap {
    let tiles_x = frame.width.div_ceil(tile_px);
    let tiles_y = frame.height.div_ceil(tile_px);
    let mut level = Vec::with_capacity(tiles_x * tiles_y);
    let mut sigma = Vec::with_capacity(tiles_x * tiles_y);
    let mut samples: Vec<u16> = Vec::with_capacity((tile_px / 4 + 1) * (tile_px / 4 + 1));
    let mut dev: Vec<u16> = Vec::with_capacity(samples.capacity());
    for ty in 0..tiles_y {
        for tx in 0..tiles_x {
            samples.clear();
            let (u_end, v_end) = (((tx + 1) * tile_px).min(frame.width), ((ty + 1) * tile_px).min(frame.height));
            for v in (ty * tile_px..v_end).step_by(SUBSAMPLE) {
                let row = &frame.dn[v * frame.width..v * frame.width + u_end];
                samples.extend(row[tx * tile_px..].iter().step_by(SUBSAMPLE));
            }
            let n = samples.len();
            let mid = n / 2;
            let median = f64::from(*samples.select_nth_unstable(mid).1);
            dev.clear();
            dev.extend(samples.iter().map(|&s| (f64::from(s) - median).abs() as u16));
            let mad = f64::from(*dev.select_nth_unstable(mid).1);
            let half_width = (5.0 * 1.4826 * mad).max(3.0);
            let (mut s1, mut s2, mut k) = (0.0, 0.0, 0.0);
            for &s in &samples {
                let x = f64::from(s);
                if (x - median).abs() <= half_width {
                    s1 += x;
                    s2 += x * x;
                    k += 1.0;
                }
            }
            let mean = s1 / k;
            let var = if k > 1.0 { ((s2 - k * mean * mean) / (k - 1.0)).max(0.0) } else { 0.0 };
            level.push(mean);
            sigma.push(var.sqrt());
        }
    }
    BackgroundMap { tile_px, tiles_x, tiles_y, level_dn: level, sigma_dn: sigma }
}
