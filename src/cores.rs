//! How many threads a frame, a median or a submap fusion is shared out
//! over: the cores this process may use, at most [`MAX_THREADS`]. Asked
//! of the system once (it reads the cgroup's quota), then kept.

use std::sync::OnceLock;

/// Beyond 4, a 640 × 480 frame's parts get too small to pay for a thread.
pub const MAX_THREADS: usize = 4;

/// Runs `job` on every part, the first on this thread and each other on a
/// thread of its own, and returns when all are done.
pub fn each_on_a_thread<T: Send>(parts: impl IntoIterator<Item = T>, job: impl Fn(T) + Sync) {
    let job = &job;
    std::thread::scope(|s| {
        let mut parts = parts.into_iter();
        let first = parts.next();
        for part in parts {
            s.spawn(move || job(part));
        }
        if let Some(part) = first {
            job(part);
        }
    });
}

pub fn threads() -> usize {
    static THREADS: OnceLock<usize> = OnceLock::new();
    *THREADS.get_or_init(|| {
        std::thread::available_parallelism().map_or(1, |n| n.get().clamp(1, MAX_THREADS))
    })
}
