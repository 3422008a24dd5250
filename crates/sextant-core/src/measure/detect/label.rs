//! Step 2 of detection: pixels above the threshold grown into 8-connected blobs.

/// The 8-connected blob of pixels (indices of a `w x h` frame) around `start` for which `above`
/// holds, into `blob`; marks them `visited`.
#[inline]
pub(super) fn flood_fill(
    start: usize,
    w: usize,
    h: usize,
    above: &dyn Fn(usize) -> bool,
    visited: &mut [bool],
    stack: &mut Vec<usize>,
    blob: &mut Vec<usize>,
) {
    blob.clear();
    stack.clear();
    stack.push(start);
    visited[start] = true;
    while let Some(p) = stack.pop() {
        blob.push(p);
        let (pu, pv) = (p % w, p / w);
        for nv in pv.saturating_sub(1)..(pv + 2).min(h) {
            for nu in pu.saturating_sub(1)..(pu + 2).min(w) {
                let q = nv * w + nu;
                if !visited[q] && above(q) {
                    visited[q] = true;
                    stack.push(q);
                }
            }
        }
    }
}
