//! Work over the rows of a frame, in bands over threads, with results independent of the
//! thread count: the renderer ([`crate::sim::frame`]) and the stray light
//! ([`crate::sim::glare`]) both draw through it, so neither imports the other for it.

/// `f(v, row)` for every row `v` of the row-major `buf` (rows of `w`), in bands of rows over
/// `threads` threads (one: in order on this thread). `f` must depend on `v` only, not on the
/// order: then the result is the same for any thread count.
pub(crate) fn for_each_row<T: Send>(buf: &mut [T], w: usize, threads: usize, f: &(dyn Fn(usize, &mut [T]) + Sync)) {
    for_each_band(buf, w, threads, &|v0, band| {
        for (k, row) in band.chunks_mut(w).enumerate() {
            f(v0 + k, row);
        }
    });
}

/// `f(v0, band)` for bands of whole rows of the row-major `buf` (rows of `w`), one band per
/// thread of `threads` (one: the whole buffer on this thread); `v0` is the band's first row.
/// `f`'s result for a row must not depend on the band it is in: then it is the same for any
/// thread count.
pub(crate) fn for_each_band<T: Send>(buf: &mut [T], w: usize, threads: usize, f: &(dyn Fn(usize, &mut [T]) + Sync)) {
    if w == 0 {
        return;
    }
    let h = buf.len() / w;
    if threads <= 1 || h < 2 {
        f(0, buf);
        return;
    }
    let band = h.div_ceil(threads);
    std::thread::scope(|s| {
        for (b, rows) in buf.chunks_mut(band * w).enumerate() {
            s.spawn(move || f(b * band, rows));
        }
    });
}

/// Threads a frame of `height` rows is rendered on: the machine's cores, at most
/// [`MAX_RENDER_THREADS`], at least [`MIN_ROWS_PER_THREAD`] rows each.
pub(crate) fn render_threads(height: usize) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    cores.min(MAX_RENDER_THREADS).min(height / MIN_ROWS_PER_THREAD).max(1)
}

/// At most this many threads render one frame.
const MAX_RENDER_THREADS: usize = 4;
/// A thread renders at least this many rows (fewer are not worth a thread).
const MIN_ROWS_PER_THREAD: usize = 128;
