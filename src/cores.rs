//! How many threads a frame, a median or a submap fusion is shared out
//! over: the cores this process may use, at most [`MAX_THREADS`]. Asked
//! of the system once (it reads the cgroup's quota), then kept.

use std::sync::OnceLock;

/// Beyond 4, a 640 × 480 frame's parts get too small to pay for a thread.
pub const MAX_THREADS: usize = 4;

pub fn threads() -> usize {
    static THREADS: OnceLock<usize> = OnceLock::new();
    *THREADS.get_or_init(|| {
        std::thread::available_parallelism().map_or(1, |n| n.get().clamp(1, MAX_THREADS))
    })
}
