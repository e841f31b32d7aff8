//! Independent work spread over a few threads, its results kept in the order of the input.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};

/// The threads worth using here: the cores this process may use (at most `cap`), asked of
/// the system once (on Linux the answer reads the cgroup's quota files: tens of µs a call).
pub fn cores(cap: usize) -> usize {
    static CORES: OnceLock<usize> = OnceLock::new();
    let cores = *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    cores.min(cap).max(1)
}

/// `f` of every item, on up to `threads` threads (the caller's one of them), each taking the
/// next item not yet taken, so items of unequal cost share the threads evenly. The results
/// are in the order of `items`. A panic in `f` is raised again on the caller's thread.
pub fn map<T: Sync, R: Send>(items: &[T], threads: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let threads = threads.clamp(1, items.len().max(1));
    if threads == 1 {
        return items.iter().map(f).collect();
    }
    let next = AtomicUsize::new(0);
    let done = Mutex::new(Vec::with_capacity(items.len()));
    let work = || {
        let mut mine = Vec::new();
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(item) = items.get(i) else { break };
            mine.push((i, f(item)));
        }
        done.lock().unwrap_or_else(|e| e.into_inner()).extend(mine);
    };
    std::thread::scope(|scope| {
        let helpers: Vec<_> = (1..threads).map(|_| scope.spawn(work)).collect();
        work();
        for h in helpers {
            if let Err(p) = h.join() {
                std::panic::resume_unwind(p);
            }
        }
    });
    let mut done = done.into_inner().unwrap_or_else(|e| e.into_inner());
    done.sort_unstable_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}

/// [`map`] of items handed over by value: each is moved into `f` on the thread that takes it.
pub fn map_owned<T: Send, R: Send>(
    items: Vec<T>,
    threads: usize,
    f: impl Fn(T) -> R + Sync,
) -> Vec<R> {
    let cells: Vec<Mutex<Option<T>>> = items.into_iter().map(|t| Mutex::new(Some(t))).collect();
    map(&cells, threads, |cell| {
        let item = cell.lock().unwrap_or_else(|e| e.into_inner()).take();
        // `map` hands each index to one thread once, so every cell is still full here.
        f(item.expect("each item is taken once"))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_keep_the_input_order_whatever_the_threads() {
        let items: Vec<u64> = (0..257).collect();
        // Unequal costs, so the threads finish out of order.
        let slow_square = |&x: &u64| {
            let mut s = 0u64;
            for k in 0..(x % 7) * 10_000 {
                s = s.wrapping_add(k);
            }
            std::hint::black_box(s);
            x * x
        };
        let expected: Vec<u64> = items.iter().map(|x| x * x).collect();
        for threads in [0, 1, 2, 3, 8, 1000] {
            assert_eq!(
                map(&items, threads, slow_square),
                expected,
                "{threads} threads"
            );
        }
        assert!(map(&[] as &[u64], 4, slow_square).is_empty());
    }

    #[test]
    fn owned_items_are_each_moved_once_in_order() {
        let items: Vec<String> = (0..100).map(|k| format!("item {k}")).collect();
        for threads in [1, 2, 5] {
            let lengths = map_owned(items.clone(), threads, |s: String| (s.len(), s));
            assert_eq!(
                lengths.into_iter().map(|(_, s)| s).collect::<Vec<_>>(),
                items,
                "{threads} threads"
            );
        }
    }

    #[test]
    fn a_panic_reaches_the_caller() {
        let items: Vec<u32> = (0..64).collect();
        let caught = std::panic::catch_unwind(|| {
            map(&items, 2, |&x| {
                assert!(x != 40, "item 40");
                x
            })
        });
        assert!(caught.is_err());
    }
}
