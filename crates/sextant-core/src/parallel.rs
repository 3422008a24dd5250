//! The one work queue under every parallel run of Sextant (the Monte Carlo's waves, a campaign's
//! runs): items `0..n` taken in turn by a fixed number of threads, their results put back in item
//! order. Whatever the thread count, each item's result depends on the item alone (every random
//! draw is keyed by the item, `crate::rng`), so the output is the same bytes on 1 or 64 threads.

use std::sync::atomic::{AtomicUsize, Ordering};

/// `work(i)` for every `i` in `0..items` on `threads` threads (0 or 1: on this thread, in
/// order), each thread taking the next item not yet taken; the results in item order. When
/// `stop(&result)` is true no further item is started (the items in flight finish): those never
/// started are `None`, and so are the items of a worker thread that panicked.
pub fn map_items<T: Send>(
    items: usize,
    threads: usize,
    work: &(dyn Fn(usize) -> T + Sync),
    stop: &(dyn Fn(&T) -> bool + Sync),
) -> Vec<Option<T>> {
    let next = AtomicUsize::new(0);
    let worker = || {
        let mut done: Vec<(usize, T)> = Vec::new();
        loop {
            let item = next.fetch_add(1, Ordering::Relaxed);
            if item >= items {
                break;
            }
            let r = work(item);
            if stop(&r) {
                next.store(items, Ordering::Relaxed);
            }
            done.push((item, r));
        }
        done
    };
    let threads = threads.clamp(1, items.max(1));
    let all: Vec<(usize, T)> = if threads == 1 {
        worker()
    } else {
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..threads).map(|_| s.spawn(worker)).collect();
            handles.into_iter().flat_map(|h| h.join().unwrap_or_default()).collect()
        })
    };
    let mut out: Vec<Option<T>> = (0..items).map(|_| None).collect();
    for (i, r) in all {
        out[i] = Some(r);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_item_order_for_any_thread_count() {
        let one = map_items(1000, 1, &|i| i * i, &|_| false);
        for threads in [0, 2, 3, 7, 64] {
            assert_eq!(map_items(1000, threads, &|i| i * i, &|_| false), one, "{threads} threads");
        }
        assert!(one.iter().enumerate().all(|(i, r)| *r == Some(i * i)));
        assert!(map_items(0, 4, &|i| i, &|_| false).is_empty());
    }

    #[test]
    fn a_stop_starts_no_further_item() {
        let r = map_items(100, 1, &|i| i, &|&i| i == 10);
        assert!(r[..=10].iter().all(Option::is_some) && r[11..].iter().all(Option::is_none));
        // On several threads the items in flight finish; nothing far past the stop is started.
        let r = map_items(10_000, 4, &|i| i, &|&i| i == 10);
        assert!(r[10].is_some());
        assert!(r.iter().flatten().count() < 10_000);
    }

    #[test]
    fn a_panicking_item_leaves_its_workers_items_empty_and_the_rest_whole() {
        let r = map_items(50, 2, &|i| if i == 7 { panic!("item 7") } else { i }, &|_| false);
        assert!(r[7].is_none());
        assert!(r.iter().flatten().count() < 50);
    }
}
