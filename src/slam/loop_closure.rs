//! Loop closure: notice that the robot is back somewhere it has been, prove
//! it by scan matching, and hand the pose graph a constraint.
//!
//! Steps for each new keyframe:
//! 1. **Candidates** ([`candidates`]): old keyframes near the current pose
//!    estimate (`search_radius_m`), at least `min_travel_m` of path ago, the
//!    nearest few first;
//! 2. **Coarse search** ([`verify`]): a correlative scan matcher (Olson, "Real-time
//!    correlative scan matching", ICRA 2009) finds the best pose of a window
//!    (±`window_m`, ±`window_rad`) around the estimate against a
//!    distance field of the old keyframes' points, so a drift of metres
//!    that ICP's basin would not reach is still found. Branch and bound
//!    over blocks of `BLOCK`² offsets, each bounded by a max-pooled field,
//!    gives the exhaustive search's answer at a fraction of its cost;
//! 3. **Refinement**: point-to-line ICP from the best window pose;
//! 4. **Acceptance test**: enough of the new points land on old walls
//!    (`min_inlier_fraction`), the residual is small, and the points pin all
//!    directions (`min_constraint`: a corridor would slide along itself).
//!
//! A verified closure becomes an edge `old → new`; the mapper optimises the
//! graph and rebuilds its submaps.

use super::icp::{self, IcpMetric, IcpOptions, IcpResult, Target};
use super::preprocess::ScanPoint;
use super::se2;
use crate::robot::Pose2;

/// Tuning of loop closure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopClosureOptions {
    /// Old keyframes closer than this to the current estimate are candidates.
    pub search_radius_m: f64,
    /// ...if at least this much path lies between them.
    pub min_travel_m: f64,
    /// Candidates verified per keyframe, nearest first.
    pub max_candidates: usize,
    /// Keyframes each side of the old one that make its submap.
    pub submap_half_width: usize,
    /// Correlative search window and steps: the window grows from
    /// ±`window_m` / ±`window_rad` by `window_growth_m_per_m` /
    /// `window_growth_rad_per_m` for every metre of path between the two
    /// keyframes that no closure shortcuts ([`uncorrected_path_m`]), up to
    /// ±`window_max_m` / ±`window_max_rad`.
    pub window_m: f64,
    pub window_step_m: f64,
    pub window_rad: f64,
    pub window_step_rad: f64,
    pub window_growth_m_per_m: f64,
    pub window_growth_rad_per_m: f64,
    pub window_max_m: f64,
    pub window_max_rad: f64,
    /// A scan the front end could not match (kept at its prediction, so
    /// odometry alone carried it) counts as this much path: in MIT-CSAIL
    /// such a scan left the pose 21° off within four keyframes.
    pub failed_match_path_m: f64,
    /// Distance-field cell size and the score's fall-off.
    pub field_resolution_m: f64,
    pub score_sigma_m: f64,
    /// Acceptance test.
    pub min_inlier_fraction: f64,
    pub max_rms_m: f64,
    pub min_constraint: f64,
    /// Keyframes to wait after an accepted closure before trying again.
    pub cooldown_keyframes: usize,
    /// Try closures on every n-th keyframe only.
    pub every_keyframes: usize,
    /// Points scored in the correlative search (the rest only in ICP).
    pub max_search_points: usize,
    /// The pre-check: a candidate whose best window pose scores under this
    /// (the mean of `exp(−d²/2σ²)` over the scored points, 1 = every point
    /// on an old wall) is rejected before ICP, which would refine a pose
    /// that cannot pass `min_inlier_fraction` anyway.
    pub min_search_score: f64,
    /// Closure verification (see [`super::consistency`]): a closure enters
    /// the graph only once another one of its cluster (new keyframes at
    /// most `cluster_keyframes` apart) agrees with it through the odometry
    /// chain; 1 takes every closure as it comes.
    pub min_cluster_size: usize,
    pub cluster_keyframes: usize,
    /// Standard deviation of a closure's relative pose in the agreement test...
    pub consistency_sigma_m: f64,
    pub consistency_sigma_rad: f64,
    /// ...plus the chain's drift per metre of path between the two
    /// closures' ends (both old and new).
    pub drift_sigma_m_per_m: f64,
    pub drift_sigma_rad_per_m: f64,
    /// The χ² (3 degrees of freedom) two closures must stay under to agree:
    /// 11.34 is the 99 % quantile.
    pub consistency_chi2: f64,
    /// The χ² (2 degrees of freedom) a closure's shift at its new keyframe
    /// must stay under, against the graph its confirmed cluster bent
    /// ([`super::consistency::shift_chi2`]): 13.82 is the 99.9 % quantile.
    /// At 99 % (9.21) the simulated plant lost the right closure after a
    /// front-end slip (max error 0.10 m to 0.46 m); every injected wrong
    /// closure the pair test let through (tests/closures.rs) scored over 15.
    pub shift_chi2: f64,
}

impl Default for LoopClosureOptions {
    fn default() -> Self {
        LoopClosureOptions {
            search_radius_m: 5.0,
            min_travel_m: 10.0,
            max_candidates: 2,
            submap_half_width: 5,
            window_m: 1.0,
            window_step_m: 0.1,
            window_rad: 12f64.to_radians(),
            window_step_rad: 1.5f64.to_radians(),
            // A fixed window: 3.5 m scans of a plant's repeating bays
            // match look-alikes in a wide one (`map room` in the simulated
            // plant with `long_range`'s: max pose error 3.4 m against 1.0 m,
            // 76 % of cells right against 85 %).
            window_growth_m_per_m: 0.0,
            window_growth_rad_per_m: 0.0,
            window_max_m: 1.0,
            window_max_rad: 12f64.to_radians(),
            failed_match_path_m: 0.0,
            field_resolution_m: 0.05,
            score_sigma_m: 0.1,
            min_inlier_fraction: 0.6,
            max_rms_m: 0.08,
            min_constraint: 0.08,
            cooldown_keyframes: 3,
            every_keyframes: 1,
            max_search_points: 100,
            // On MIT-CSAIL, before its odometry went into the match, every
            // closure that passed ICP's test scored >= 0.35 here, and 306
            // of 865 attempts scored < 0.3 (the logs now use 0.5, see
            // `long_range`).
            min_search_score: 0.3,
            min_cluster_size: 3,
            cluster_keyframes: 20,
            consistency_sigma_m: 0.03,
            consistency_sigma_rad: 1f64.to_radians(),
            drift_sigma_m_per_m: 0.005,
            drift_sigma_rad_per_m: 0.25f64.to_radians(),
            consistency_chi2: 11.34,
            shift_chi2: 13.82,
        }
    }
}

impl LoopClosureOptions {
    /// For long-range scanners (the CARMEN logs' SICK LMS at 20 m), whose
    /// scans are distinctive enough for a window that grows with drift:
    /// MIT-CSAIL's central loop comes back 2 m and 20° off after about 45 m
    /// without a closure, which 4 % and 0.4°/m cover. With the fixed window
    /// it stayed open and one corridor appeared twice.
    pub fn long_range() -> LoopClosureOptions {
        LoopClosureOptions {
            window_growth_m_per_m: 0.04,
            window_growth_rad_per_m: 0.4f64.to_radians(),
            window_max_m: 2.5,
            window_max_rad: 30f64.to_radians(),
            failed_match_path_m: 50.0,
            // Closure verification: the 20 m scans of a building are
            // distinctive enough for two agreeing closures to confirm a
            // cluster (three, as in the plant's repeating bays, left
            // MIT-CSAIL's central loop open: its return passes the old
            // corridor for only two or three tries of keyframes). Their
            // chains drift faster than the simulator's: 3 cm per metre
            // (chosen on MIT-CSAIL and Intel: 2.5 cm left Intel at 0.1179 m,
            // 3.5 cm left MIT-CSAIL's central loop open).
            min_cluster_size: 2,
            drift_sigma_m_per_m: 0.03,
            // With the logs' odometry in the match, every closure that
            // passed ICP's test scored >= 0.62 here on MIT-CSAIL and >=
            // 0.59 in the Intel lab, while 4 in 5 of those that failed on
            // too few inliers scored under 0.5: the pre-check drops them
            // before ICP (and the search, starting from a higher floor,
            // prunes sooner), with the same closures accepted.
            min_search_score: 0.5,
            // The shift test stays on (the default 13.82). It had rejected
            // right closures in the Intel lab (0.1141 m to 0.1228 m) while
            // the logs' odometry stayed out of the match; with it in, both
            // logs come out the same with and without the test.
            ..LoopClosureOptions::default()
        }
    }

    /// These options with the search window for keyframes `path_m` of
    /// uncorrected path apart.
    pub fn widened(&self, path_m: f64) -> LoopClosureOptions {
        let path_m = path_m.max(0.0);
        LoopClosureOptions {
            window_m: (self.window_m + self.window_growth_m_per_m * path_m)
                .min(self.window_max_m.max(self.window_m)),
            window_rad: (self.window_rad + self.window_growth_rad_per_m * path_m)
                .min(self.window_max_rad.max(self.window_rad)),
            ..*self
        }
    }
}

/// For every keyframe, the path from `from` that no loop closure
/// shortcuts: the shortest way through the graph where an edge between
/// consecutive keyframes costs the difference of their `travelled_m` and a
/// closure (any other edge) costs nothing. Drift grows with it, so the
/// closure search window does. Keyframes not connected to `from` get infinity.
pub fn uncorrected_path_m(edges: &[(usize, usize)], travelled_m: &[f64], from: usize) -> Vec<f64> {
    UncorrectedPaths::new(edges, travelled_m).from(from)
}

/// The graph [`uncorrected_path_m`] searches, built once for the many
/// searches of one graph (a keyframe's closure checks search from both ends
/// of every closure of the cluster).
#[derive(Debug, Clone)]
pub struct UncorrectedPaths {
    /// Node `i`'s neighbours are `next[start[i]..start[i + 1]]`, in the
    /// order of `edges`.
    start: Vec<usize>,
    next: Vec<(usize, f64)>,
}

impl UncorrectedPaths {
    pub fn new(edges: &[(usize, usize)], travelled_m: &[f64]) -> UncorrectedPaths {
        let n = travelled_m.len();
        let on = |&&(a, b): &&(usize, usize)| a < n && b < n;
        let mut start = vec![0usize; n + 1];
        for &(a, b) in edges.iter().filter(on) {
            start[a + 1] += 1;
            start[b + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut next = vec![(0usize, 0.0f64); start[n]];
        for &(a, b) in edges.iter().filter(on) {
            let cost = if a.abs_diff(b) == 1 {
                (travelled_m[a] - travelled_m[b]).abs()
            } else {
                0.0
            };
            next[fill[a]] = (b, cost);
            fill[a] += 1;
            next[fill[b]] = (a, cost);
            fill[b] += 1;
        }
        UncorrectedPaths { start, next }
    }

    /// Every keyframe's uncorrected path from `from` ([`uncorrected_path_m`]).
    pub fn from(&self, from: usize) -> Vec<f64> {
        let n = self.start.len() - 1;
        let mut dist = vec![f64::INFINITY; n];
        if from >= n {
            return dist;
        }
        // Dijkstra.
        let mut done = vec![false; n];
        let mut queue = std::collections::BinaryHeap::new();
        dist[from] = 0.0;
        queue.push(Nearest(0.0, from));
        while let Some(Nearest(d, i)) = queue.pop() {
            if std::mem::replace(&mut done[i], true) {
                continue;
            }
            for &(j, c) in &self.next[self.start[i]..self.start[i + 1]] {
                if d + c < dist[j] {
                    dist[j] = d + c;
                    queue.push(Nearest(d + c, j));
                }
            }
        }
        dist
    }
}

/// A Dijkstra queue entry, ordered so that the smallest distance pops first.
#[derive(PartialEq)]
struct Nearest(f64, usize);

impl Eq for Nearest {}

impl PartialOrd for Nearest {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Nearest {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

/// Old keyframes worth verifying against keyframe `new`, nearest first.
/// `poses` and `travelled_m` (path length up to each keyframe) are per keyframe.
pub fn candidates(
    poses: &[Pose2],
    travelled_m: &[f64],
    new: usize,
    opts: &LoopClosureOptions,
) -> Vec<usize> {
    let (Some(p), Some(&t)) = (poses.get(new), travelled_m.get(new)) else {
        return Vec::new();
    };
    let mut near: Vec<(usize, f64)> = (0..new)
        .filter(|&j| t - travelled_m[j] >= opts.min_travel_m)
        .map(|j| (j, (poses[j].x_m - p.x_m).hypot(poses[j].y_m - p.y_m)))
        .filter(|&(_, d)| d <= opts.search_radius_m)
        .collect();
    near.sort_by(|a, b| a.1.total_cmp(&b.1));
    // Candidates next to each other would test the same place twice.
    let mut out: Vec<usize> = Vec::new();
    for (j, _) in near {
        if out.iter().all(|&k| k.abs_diff(j) > opts.submap_half_width) {
            out.push(j);
        }
        if out.len() >= opts.max_candidates {
            break;
        }
    }
    out
}

/// Why a candidate was not accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Rejection {
    TooFewPoints,
    /// The correlative search's best score is under `min_search_score`.
    LowScore,
    IcpFailed,
    FewInliers,
    LargeResidual,
    Degenerate,
}

impl Rejection {
    /// The reason as `map room`'s report names it.
    pub fn as_str(self) -> &'static str {
        match self {
            Rejection::TooFewPoints => "too_few_points",
            Rejection::LowScore => "low_score",
            Rejection::IcpFailed => "icp_failed",
            Rejection::FewInliers => "few_inliers",
            Rejection::LargeResidual => "large_residual",
            Rejection::Degenerate => "degenerate",
        }
    }
}

/// A verified loop closure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verified {
    /// The new keyframe's pose in the map frame, aligned to the old submap.
    pub pose: Pose2,
    /// How far it is from the estimate the search started from.
    pub correction_m: f64,
    /// The correlative search's best score (see `min_search_score`).
    pub search_score: f64,
    pub icp: IcpResult,
}

/// An old keyframe's neighbourhood, ready to verify closures against: the
/// points, their k-d tree, and the correlative search's score field. The
/// mapper builds it in a frame at the old keyframe (turned as the map is),
/// so an optimisation that only shifts the neighbourhood leaves it valid;
/// Cartographer keeps its submaps for the same reason (Hess, Kohler, Rapp
/// & Andor, "Real-time loop closure in 2D LIDAR SLAM", ICRA 2016).
pub struct OldSubmap {
    points: Vec<ScanPoint>,
    /// Built at the first candidate that passes the search's pre-check:
    /// on MIT-CSAIL a quarter of the tries stop there.
    target: std::cell::OnceCell<Target>,
    field: Option<ScoreField>,
}

impl OldSubmap {
    pub fn new(points: Vec<ScanPoint>, opts: &LoopClosureOptions) -> OldSubmap {
        OldSubmap::reusing(points, opts, &mut FieldBuffers::default())
    }

    /// [`OldSubmap::new`], its field in `buffers`' arrays where they fit.
    pub fn reusing(
        points: Vec<ScanPoint>,
        opts: &LoopClosureOptions,
        buffers: &mut FieldBuffers,
    ) -> OldSubmap {
        OldSubmap {
            field: ScoreField::new(&points, opts, buffers),
            points,
            target: std::cell::OnceCell::new(),
        }
    }

    /// Gives the field's arrays to `buffers` for the next submap.
    pub fn recycle(self, buffers: &mut FieldBuffers) {
        if let Some(f) = self.field {
            buffers.give_u8(f.score);
            for level in f.levels {
                buffers.give_u8(level);
            }
        }
    }

    fn target(&self) -> &Target {
        self.target.get_or_init(|| Target::new(self.points.clone()))
    }

    /// Approximate heap size, bytes (the mapper bounds its cache by it),
    /// the score counted at 4 bytes a cell as when it was f32: which
    /// submaps the cache keeps decides which are rebuilt from bent poses,
    /// and so which closures are found.
    pub fn bytes(&self) -> usize {
        let field = self.field.as_ref().map_or(0, |f| {
            4 * f.score.len() + f.levels.iter().map(Vec::len).sum::<usize>()
        });
        field + self.points.len() * std::mem::size_of::<ScanPoint>() * 3
    }
}

/// Score-field arrays of dropped submaps, for the next ones to reuse: on
/// MIT-CSAIL half of building a submap was the kernel faulting in fresh
/// pages for its arrays, which zeroing an old array avoids.
#[derive(Debug, Default)]
pub struct FieldBuffers {
    bytes: Vec<Vec<u8>>,
    /// Heap held, bytes.
    held: usize,
}

/// What [`FieldBuffers`] holds at most, bytes: a few of MIT-CSAIL's
/// submaps (a build needs one submap's worth, which an eviction gives back).
const POOL_BYTES: usize = 32 << 20;

impl FieldBuffers {
    /// An empty array with room for `n`: the smallest pooled one that
    /// fits, else a new one (growing a pooled one would copy it).
    fn empty<T>(pool: &mut Vec<Vec<T>>, held: &mut usize, n: usize) -> Vec<T> {
        let fit = (0..pool.len())
            .filter(|&i| pool[i].capacity() >= n)
            .min_by_key(|&i| pool[i].capacity());
        match fit {
            Some(i) => {
                let mut v = pool.swap_remove(i);
                *held -= v.capacity() * std::mem::size_of::<T>();
                v.clear();
                v
            }
            None => Vec::with_capacity(n),
        }
    }

    fn zeroed<T: Copy>(pool: &mut Vec<Vec<T>>, held: &mut usize, n: usize, zero: T) -> Vec<T> {
        let mut v = Self::empty(pool, held, n);
        v.resize(n, zero);
        v
    }

    fn give<T>(pool: &mut Vec<Vec<T>>, held: &mut usize, v: Vec<T>) {
        let bytes = v.capacity() * std::mem::size_of::<T>();
        if *held + bytes <= POOL_BYTES {
            *held += bytes;
            pool.push(v);
        }
    }

    fn zeroed_u8(&mut self, n: usize) -> Vec<u8> {
        Self::zeroed(&mut self.bytes, &mut self.held, n, 0)
    }

    fn empty_u8(&mut self, n: usize) -> Vec<u8> {
        Self::empty(&mut self.bytes, &mut self.held, n)
    }

    fn give_u8(&mut self, v: Vec<u8>) {
        Self::give(&mut self.bytes, &mut self.held, v);
    }
}

/// The score field reaches this far past the old points: 5σ, beyond
/// which a point would score under 4e-6 (off the field it scores 0).
const FIELD_MARGIN_M: f64 = 0.5;

/// Levels of the branch and bound above single offsets: the coarsest
/// blocks are 2^LEVELS = 16 offsets a side (1.6 m at 0.1 m steps).
const LEVELS: usize = 4;

/// A distance field of target points, as scores: `exp(−d²/2σ²)`.
struct ScoreField {
    origin: [f64; 2],
    resolution_m: f64,
    width: usize,
    height: usize,
    /// `width` × `height` scores as codes into `values`, stored padded by
    /// `pad` cells below and left as the levels are. A cell's score is that
    /// of its nearest hit cell's distance, one of the few the disc holds:
    /// a byte a cell, not an f32, makes the array to zero and stamp a
    /// quarter the size, and the scores are the same f32s.
    score: Vec<u8>,
    /// Code → score, increasing (code 0 scores 0).
    values: [f32; 256],
    /// One offset of the window (`window_step_m`), in cells.
    step_cells: i64,
    /// `levels[h - 1][c]` is the best score at `c + (i, j)·step_cells` over
    /// `i, j < 2^h`, in 255ths rounded up: a bound on any offset of a block
    /// of 2^h × 2^h offsets starting at c. Each spans `pad` cells below and
    /// left of the field, where a block may still reach in. A byte, not an
    /// f32: building the four levels (and faulting in their pages) was most
    /// of a submap's cost, and the bound only has to stay above the score.
    levels: Vec<Vec<u8>>,
    pad: i64,
}

impl ScoreField {
    fn new(
        points: &[ScanPoint],
        opts: &LoopClosureOptions,
        buffers: &mut FieldBuffers,
    ) -> Option<ScoreField> {
        let margin_m = FIELD_MARGIN_M;
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            lo = [lo[0].min(p.x_m), lo[1].min(p.y_m)];
            hi = [hi[0].max(p.x_m), hi[1].max(p.y_m)];
        }
        if !(lo[0].is_finite() && hi[0].is_finite() && lo[1].is_finite() && hi[1].is_finite()) {
            return None;
        }
        let res = opts.field_resolution_m;
        let origin = [lo[0] - margin_m, lo[1] - margin_m];
        let width = (((hi[0] - lo[0]) + 2.0 * margin_m) / res).ceil() as usize + 1;
        let height = (((hi[1] - lo[1]) + 2.0 * margin_m) / res).ceil() as usize + 1;
        if width.saturating_mul(height) > 16_000_000 {
            return None;
        }
        let mut cells: Vec<(i64, i64)> = points
            .iter()
            .map(|p| {
                (
                    ((p.x_m - origin[0]) / res) as i64,
                    ((p.y_m - origin[1]) / res) as i64,
                )
            })
            .filter(|&(cx, cy)| (cx as usize) < width && (cy as usize) < height)
            .collect();
        cells.sort_unstable_by_key(|&(cx, cy)| (cy, cx));
        cells.dedup();
        // exp(−d²/2σ²) of the distance (in cells) to the nearest hit cell,
        // out to the margin: each hit cell stamps its disc with max. The
        // field used to be a full Euclidean distance transform plus an exp
        // per cell, most of loop closure's time on MIT-CSAIL (perf); the
        // values within the margin are the same, past it they were < 4e-6.
        let k = res * res / (2.0 * opts.score_sigma_m * opts.score_sigma_m);
        let r = (margin_m / res).ceil() as i64;
        // The disc's squared distances (in cells), each a code: the nearest
        // the highest, so that the max of codes is the code of the max
        // score. Past 255 of them (a field under 2 cm) the farthest go.
        let mut d2: Vec<i64> = (-r..=r)
            .flat_map(|dy| {
                let half = ((r * r - dy * dy) as f64).sqrt().floor() as i64;
                (-half..=half).map(move |dx| dx * dx + dy * dy)
            })
            .collect();
        d2.sort_unstable();
        d2.dedup();
        d2.truncate(255);
        let code_of = |d: i64| d2.binary_search(&d).map_or(0, |i| (d2.len() - i) as u8);
        let mut values = [0.0f32; 256];
        for (i, &d) in d2.iter().enumerate() {
            values[d2.len() - i] = (-(d as f64) * k).exp() as f32;
        }
        // The disc as one run of codes per row (dy, first dx, codes), so
        // each stamp is a few slice maxima the compiler vectorises; the
        // same for the scores in 255ths (see `quantise_up`, which keeps
        // the order, so the max of those is that of the max score).
        let disc: Vec<(i64, i64, Vec<u8>)> = (-r..=r)
            .map(|dy| {
                let half = ((r * r - dy * dy) as f64).sqrt().floor() as i64;
                let codes = (-half..=half)
                    .map(|dx| code_of(dx * dx + dy * dy))
                    .collect();
                (dy, -half, codes)
            })
            .collect();
        let disc_255: Vec<(i64, i64, Vec<u8>)> = disc
            .iter()
            .map(|(dy, dx0, codes)| {
                let scores: Vec<f32> = codes.iter().map(|&c| values[usize::from(c)]).collect();
                let mut bytes = Vec::with_capacity(scores.len());
                quantise_up(&scores, &mut bytes);
                (*dy, *dx0, bytes)
            })
            .collect();
        // The score is kept padded as its levels are (see `max_pool_levels`).
        let step_cells = (opts.window_step_m / res).round().max(1.0) as i64;
        let pad = ((1 << LEVELS) - 1) * step_cells;
        let (w, h) = (width as i64, height as i64);
        let pw = w + pad;
        let mut score = buffers.zeroed_u8((pw * (h + pad)) as usize);
        let mut bytes = buffers.zeroed_u8(score.len());
        stamp_both(
            [&mut score, &mut bytes],
            &cells,
            [&disc, &disc_255],
            w,
            h,
            pad,
        );
        let levels = max_pool_levels(&bytes, pw as usize, (h + pad) as usize, step_cells, buffers);
        buffers.give_u8(bytes);
        Some(ScoreField {
            origin,
            resolution_m: res,
            width,
            height,
            score,
            values,
            step_cells,
            levels,
            pad,
        })
    }

    /// The sum of the scores of `codes` at `cells` shifted by (ox, oy);
    /// cells off the map score 0.
    // Not inlined: inside the search its accumulator was kept on the stack.
    #[inline(never)]
    fn total(
        codes: &[u8],
        values: &[f32; 256],
        width: i64,
        height: i64,
        cells: &[(i64, i64)],
        ox: i64,
        oy: i64,
    ) -> f32 {
        let mut total = 0.0f32;
        for &(cx, cy) in cells {
            let (x, y) = (cx + ox, cy + oy);
            // One unsigned test per axis covers both ends.
            if (x as u64) < (width as u64) && (y as u64) < (height as u64) {
                total += values[usize::from(codes[(y * width + x) as usize])];
            }
        }
        total
    }

    /// [`Self::total`] of a level (255ths), exact in integers.
    #[inline(never)]
    fn total_u8(
        map: &[u8],
        width: i64,
        height: i64,
        cells: &[(i64, i64)],
        ox: i64,
        oy: i64,
    ) -> u32 {
        let mut total = 0u32;
        for &(cx, cy) in cells {
            let (x, y) = (cx + ox, cy + oy);
            if (x as u64) < (width as u64) && (y as u64) < (height as u64) {
                total += u32::from(map[(y * width + x) as usize]);
            }
        }
        total
    }

    /// The cells `points` (robot frame) fall in from `origin`'s position
    /// turned to `theta_rad`.
    fn cells_of<'a>(
        &self,
        points: impl Iterator<Item = &'a ScanPoint>,
        origin: Pose2,
        theta_rad: f64,
    ) -> Vec<(i64, i64)> {
        let (s, c) = theta_rad.sin_cos();
        let res = self.resolution_m;
        points
            .map(|p| {
                let x = origin.x_m + c * p.x_m - s * p.y_m;
                let y = origin.y_m + s * p.x_m + c * p.y_m;
                (
                    floor_i64((x - self.origin[0]) / res),
                    floor_i64((y - self.origin[1]) / res),
                )
            })
            .collect()
    }

    /// The score of the window pose `[kx, ky, kt]` steps from `guess`
    /// (`cells` being the points at its rotation), less a hair per step so
    /// that ties go to the smaller correction; and that pose.
    fn offset_score(
        &self,
        cells: &[(i64, i64)],
        guess: Pose2,
        opts: &LoopClosureOptions,
        [kx, ky, kt]: [i64; 3],
    ) -> (f64, Pose2) {
        let (ox, oy) = (kx * self.step_cells, ky * self.step_cells);
        let total =
            f64::from(self.score_at(cells, ox, oy)) - 1e-6 * ((kx * kx + ky * ky + kt * kt) as f64);
        let pose = Pose2 {
            x_m: guess.x_m + ox as f64 * self.resolution_m,
            y_m: guess.y_m + oy as f64 * self.resolution_m,
            theta_rad: se2::wrap(guess.theta_rad + kt as f64 * opts.window_step_rad),
        };
        (total, pose)
    }

    fn score_at(&self, cells: &[(i64, i64)], ox: i64, oy: i64) -> f32 {
        let (w, h) = (self.width as i64 + self.pad, self.height as i64 + self.pad);
        Self::total(
            &self.score,
            &self.values,
            w,
            h,
            cells,
            ox + self.pad,
            oy + self.pad,
        )
    }

    /// `cells` split for the bounds of offsets up to `reach` cells along
    /// each axis (see [`Placed`]).
    fn place(&self, cells: Vec<(i64, i64)>, reach: i64) -> Placed {
        let (w, h) = (self.width as i64 + self.pad, self.height as i64 + self.pad);
        let mut inside = Vec::with_capacity(cells.len());
        let mut edge = Vec::new();
        for &(cx, cy) in &cells {
            let (x, y) = (cx + self.pad, cy + self.pad);
            if x - reach >= 0 && x + reach < w && y - reach >= 0 && y + reach < h {
                inside.push((y * w + x) as usize);
            } else if x + reach >= 0 && x - reach < w && y + reach >= 0 && y - reach < h {
                edge.push((cx, cy));
            }
        }
        Placed {
            cells,
            inside,
            edge,
        }
    }

    /// At least [`Self::score_at`] for every offset of the level-`level`
    /// block from (ox, oy) (2^level offsets a side; level ≥ 1), (ox, oy)
    /// within the reach `placed` was placed for.
    fn bound_at(&self, level: usize, placed: &Placed, ox: i64, oy: i64) -> f32 {
        let (w, h) = (self.width as i64 + self.pad, self.height as i64 + self.pad);
        let map = &self.levels[level - 1];
        // Wrapping: the shift may be negative, the index it reaches is not.
        let shift = (oy * w + ox) as usize;
        let inside: u32 = placed
            .inside
            .iter()
            .map(|&i| u32::from(map[i.wrapping_add(shift)]))
            .sum();
        let sum = inside + Self::total_u8(map, w, h, &placed.edge, ox + self.pad, oy + self.pad);
        // Each byte is at least 255 × its cell's score; the margin covers
        // the rounding of `score_at`'s f32 sum.
        (f64::from(sum) / 255.0 + BOUND_MARGIN) as f32
    }
}

/// A rotation's cells (from [`ScoreField::cells_of`]) ready for the
/// bounds, whose sums are of integers and so may be taken in any order:
/// those inside the padded field at every offset of the window as indices
/// at offset 0, summed without tests (on MIT-CSAIL the tests were most of
/// the search's time), the few that leave it at some offsets as cells,
/// and none of those off it at every offset.
struct Placed {
    /// All of them, in order, for [`ScoreField::score_at`]'s f32 sum.
    cells: Vec<(i64, i64)>,
    inside: Vec<usize>,
    edge: Vec<(i64, i64)>,
}

/// A level's bound is raised by this over its 255ths' sum, far more than
/// the f32 rounding of a sum of a few hundred scores.
const BOUND_MARGIN: f64 = 1e-3;

/// `disc`'s runs (dy, first dx, values) stamped with max on `grid` (`w`
/// × `h` cells padded by `pad` below and left) at each of `cells`,
/// clipped to the unpadded cells.
fn stamp(
    grid: &mut [u8],
    cells: &[(i64, i64)],
    disc: &[(i64, i64, Vec<u8>)],
    w: i64,
    h: i64,
    pad: i64,
) {
    let pw = w + pad;
    for &(cx, cy) in cells {
        for (dy, dx0, values) in disc {
            let y = cy + dy;
            if y < 0 || y >= h {
                continue;
            }
            let x0 = cx + dx0;
            let (lo, hi) = (x0.max(0), (x0 + values.len() as i64).min(w));
            if lo >= hi {
                continue;
            }
            let row = ((y + pad) * pw + pad) as usize;
            let run = &mut grid[row + lo as usize..row + hi as usize];
            let values = &values[(lo - x0) as usize..(hi - x0) as usize];
            for (c, &v) in run.iter_mut().zip(values) {
                *c = (*c).max(v);
            }
        }
    }
}

/// `v.floor() as i64` without the call: x86-64's baseline has no SSE4.1
/// rounding, so `floor` is a libm call, one per point and rotation of the
/// search. A truncation, one lower where it went up (negative non-integer
/// values); the same for NaN, infinities and values past i64's range.
fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) > v {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// Cells a side of [`stamp_both`]'s fixed runs.
const RUN: usize = 32;

/// [`stamp`] of `discs[i]` on `grids[i]` (same cells and layout), each row
/// of a disc that fits a run of [`RUN`] cells (radius under `RUN`/2) as
/// one, from dx = −`RUN`/2, where the disc lies inside the field: a
/// fixed-length max the compiler vectorises, where the clipped runs of a
/// few cells were a slice's bookkeeping each. The run's cells past the
/// disc are zeros, which leave a grid as it was (those past the row's end
/// are the next row's padding).
fn stamp_both(
    grids: [&mut [u8]; 2],
    cells: &[(i64, i64)],
    discs: [&[(i64, i64, Vec<u8>)]; 2],
    w: i64,
    h: i64,
    pad: i64,
) {
    let [a, b] = grids;
    let half = (RUN / 2) as i64;
    let r = discs[0]
        .iter()
        .map(|(dy, _, _)| dy.abs())
        .max()
        .unwrap_or(0);
    let wide: Vec<(i64, [u8; RUN], [u8; RUN])> = if r < half {
        discs[0]
            .iter()
            .zip(discs[1])
            .map(|((dy, dx0, va), (_, _, vb))| {
                let at = (dx0 + half) as usize;
                let (mut ra, mut rb) = ([0u8; RUN], [0u8; RUN]);
                ra[at..at + va.len()].copy_from_slice(va);
                rb[at..at + vb.len()].copy_from_slice(vb);
                (*dy, ra, rb)
            })
            .collect()
    } else {
        Vec::new()
    };
    let pw = w + pad;
    let len = a.len().min(b.len()) as i64;
    for &(cx, cy) in cells {
        let fits = !wide.is_empty()
            && cx >= r
            && cx + r < w
            && cy >= r
            && cy + r < h
            && pad + cx >= half
            && (cy + r + pad) * pw + pad + cx - half + RUN as i64 <= len;
        if !fits {
            stamp(a, &[(cx, cy)], discs[0], w, h, pad);
            stamp(b, &[(cx, cy)], discs[1], w, h, pad);
            continue;
        }
        for (dy, ra, rb) in &wide {
            let start = ((cy + dy + pad) * pw + pad + cx - half) as usize;
            let ga = <&mut [u8; RUN]>::try_from(&mut a[start..start + RUN]).expect("a run");
            let gb = <&mut [u8; RUN]>::try_from(&mut b[start..start + RUN]).expect("a run");
            for i in 0..RUN {
                ga[i] = ga[i].max(ra[i]);
                gb[i] = gb[i].max(rb[i]);
            }
        }
    }
}

/// Scores in 255ths, rounded up (0 stays 0), appended to `out`.
fn quantise_up(score: &[f32], out: &mut Vec<u8>) {
    // 255·v + ½ rounded to the nearest integer is at least 255·v, less the
    // f32 rounding of the two sums (~3e-5, which `BOUND_MARGIN` covers),
    // and 0 for v = 0. Adding 2^23 does that rounding and leaves the
    // integer in the mantissa's low bits (once a vectorised pass over the
    // whole f32 field; now only the disc's values, the same bytes).
    out.extend(score.iter().map(|&v| {
        let x = v * 255.0 + 0.5 + 8_388_608.0;
        (x.to_bits() & 0x7f_ffff).min(255) as u8
    }));
}

/// `score` (`pw` × `ph` cells, padded by `pad` = (2^LEVELS − 1)·step
/// cells below and left, where a block may still reach in) max-pooled for
/// every level of [`LEVELS`] (see [`ScoreField::levels`]). Level h is the
/// max of four level-(h − 1) values, its sub-blocks 2^(h−1)·step cells
/// apart: a max along rows, then one along columns.
fn max_pool_levels(
    score: &[u8],
    pw: usize,
    ph: usize,
    step: i64,
    buffers: &mut FieldBuffers,
) -> Vec<Vec<u8>> {
    // Whole-slice maxima (past the edge the max is of the one value
    // inside, the scores being ≥ 0), so the loops vectorise: a four-read
    // loop with a bounds test per read was most of a submap's cost. Each
    // array is appended to, row by row, so none needs zeroing first.
    let max_onto = |out: &mut Vec<u8>, a: &[u8], b: &[u8]| {
        out.extend(a.iter().zip(b).map(|(&a, &b)| a.max(b)));
    };
    // The rows' maxima are kept for the s + 1 rows the column maxima read
    // (a ring, row r at r mod (s + 1)): a whole array of them was written
    // and read back once per level, a third of the pooling's traffic.
    let mut ring: Vec<u8> = Vec::new();
    let mut levels: Vec<Vec<u8>> = Vec::with_capacity(LEVELS);
    for level in 1..=LEVELS {
        let below = levels.last().map_or(score, Vec::as_slice);
        let s = ((1usize << (level - 1)) * step as usize).min(pw);
        let slots = s + 1;
        ring.clear();
        ring.resize(slots * pw, 0);
        let across = |ring: &mut Vec<u8>, r: usize| {
            let row = &below[r * pw..(r + 1) * pw];
            let out = &mut ring[(r % slots) * pw..(r % slots + 1) * pw];
            for (o, (&a, &b)) in out.iter_mut().zip(row.iter().zip(&row[s..])) {
                *o = a.max(b);
            }
            out[pw - s..].copy_from_slice(&row[pw - s..]);
        };
        for r in 0..s.min(ph) {
            across(&mut ring, r);
        }
        let mut next = buffers.empty_u8(pw * ph);
        for y in 0..ph {
            let here = (y % slots) * pw;
            if y + s < ph {
                across(&mut ring, y + s);
                let there = ((y + s) % slots) * pw;
                max_onto(&mut next, &ring[here..here + pw], &ring[there..there + pw]);
            } else {
                next.extend_from_slice(&ring[here..here + pw]);
            }
        }
        levels.push(next);
    }
    levels
}

/// Coarse-to-fine check that the new keyframe's points (robot frame) fit
/// the old submap (map frame, current estimates) near `guess`.
pub fn verify(
    new_points: &[ScanPoint],
    guess: Pose2,
    old: &OldSubmap,
    opts: &LoopClosureOptions,
) -> Result<Verified, Rejection> {
    if new_points.len() < 20 || old.points.len() < 20 {
        return Err(Rejection::TooFewPoints);
    }
    // Step 2: correlative search over the window.
    let field = old.field.as_ref().ok_or(Rejection::TooFewPoints)?;
    let (start, search_score) =
        correlative_search(field, new_points, guess, opts).ok_or(Rejection::LowScore)?;
    if search_score < opts.min_search_score {
        return Err(Rejection::LowScore);
    }

    // Step 3: refine with point-to-line ICP, wide then tight.
    let target = old.target();
    let coarse = IcpOptions {
        metric: IcpMetric::PointToLine,
        max_correspondence_m: 2.0 * opts.window_step_m,
        ..IcpOptions::default()
    };
    let r = icp::align(new_points, target, start, &coarse).ok_or(Rejection::IcpFailed)?;
    let fine = IcpOptions {
        max_correspondence_m: 0.15,
        ..coarse
    };
    let r = icp::align(new_points, target, r.pose, &fine).ok_or(Rejection::IcpFailed)?;

    // Step 4: the acceptance test.
    if r.inlier_fraction < opts.min_inlier_fraction {
        return Err(Rejection::FewInliers);
    }
    if r.rms_m > opts.max_rms_m {
        return Err(Rejection::LargeResidual);
    }
    if r.min_constraint < opts.min_constraint {
        return Err(Rejection::Degenerate);
    }
    Ok(Verified {
        pose: r.pose,
        correction_m: (r.pose.x_m - guess.x_m).hypot(r.pose.y_m - guess.y_m),
        search_score,
        icp: r,
    })
}

/// The best pose of the window around `guess` for `new_points` (robot
/// frame) on `field`, on at most `max_search_points` of them, by
/// multi-level branch and bound (Hess, Kohler, Rapp & Andor, ICRA 2016):
/// the window is cut into blocks of 2^[`LEVELS`] offsets a side (each
/// rotation), each bounded by its pooled level; a block is split into its
/// four sub-blocks, best bound first, depth first, and any block whose
/// bound does not beat the best score so far is dropped. The answer is the
/// exhaustive search's; ties go to the smaller correction. With it comes
/// its score per scored point. The search starts from a best score just
/// under `min_search_score`, so a block that could not pass the pre-check
/// is dropped at once; `None` when no pose comes near it.
fn correlative_search(
    field: &ScoreField,
    new_points: &[ScanPoint],
    guess: Pose2,
    opts: &LoopClosureOptions,
) -> Option<(Pose2, f64)> {
    let stride = new_points.len().div_ceil(opts.max_search_points.max(1));
    let cells_step = field.step_cells;
    let reach = (opts.window_m / opts.window_step_m).round() as i64;
    let turns = (opts.window_rad / opts.window_step_rad).round() as i64;
    let rotated: Vec<Placed> = (-turns..=turns)
        .map(|kt| {
            let theta = guess.theta_rad + kt as f64 * opts.window_step_rad;
            let cells = field.cells_of(new_points.iter().step_by(stride), guess, theta);
            field.place(cells, reach * cells_step)
        })
        .collect();
    // (bound, level, kt, kx, ky): a block of 2^level offsets a side from (kx, ky).
    let top = 1i64 << LEVELS;
    let mut blocks: Vec<(f32, usize, i64, i64, i64)> = Vec::new();
    for (t, cells) in rotated.iter().enumerate() {
        for ky in (-reach..=reach).step_by(top as usize) {
            for kx in (-reach..=reach).step_by(top as usize) {
                let bound = field.bound_at(LEVELS, cells, kx * cells_step, ky * cells_step);
                blocks.push((bound, LEVELS, t as i64 - turns, kx, ky));
            }
        }
    }
    // Best bound last: the stack pops it first.
    blocks.sort_by(|a, b| a.0.total_cmp(&b.0));
    let scored = rotated.first().map_or(0, |p| p.cells.len()).max(1);
    // Under the pre-check by more than the tie-break penalty and rounding
    // could take off, so every pose that passes it is still found.
    let floor = opts.min_search_score * scored as f64 - 0.01;
    let mut best = (floor, guess);
    let mut found = false;
    let mut children = Vec::with_capacity(4);
    while let Some((bound, level, kt, kx0, ky0)) = blocks.pop() {
        if f64::from(bound) <= best.0 {
            continue;
        }
        let placed = &rotated[(kt + turns) as usize];
        if level == 0 {
            let scored = field.offset_score(&placed.cells, guess, opts, [kx0, ky0, kt]);
            if scored.0 > best.0 {
                best = scored;
                found = true;
            }
            continue;
        }
        let half = 1i64 << (level - 1);
        children.clear();
        for (dx, dy) in [(0, 0), (half, 0), (0, half), (half, half)] {
            let (kx, ky) = (kx0 + dx, ky0 + dy);
            if kx > reach || ky > reach {
                continue;
            }
            let (ox, oy) = (kx * cells_step, ky * cells_step);
            let b = if level == 1 {
                field.score_at(&placed.cells, ox, oy)
            } else {
                field.bound_at(level - 1, placed, ox, oy)
            };
            if f64::from(b) > best.0 {
                children.push((b, level - 1, kt, kx, ky));
            }
        }
        children.sort_by(|a, b| a.0.total_cmp(&b.0));
        blocks.extend_from_slice(&children);
    }
    found.then(|| (best.1, best.0.max(0.0) / scored as f64))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    fn point(x_m: f64, y_m: f64) -> ScanPoint {
        ScanPoint {
            x_m,
            y_m,
            nx: 0.0,
            ny: 0.0,
            weight: 1.0,
        }
    }

    /// Every pose of the window, scored as the branch and bound scores it.
    fn exhaustive_search(
        field: &ScoreField,
        points: &[ScanPoint],
        guess: Pose2,
        opts: &LoopClosureOptions,
    ) -> Pose2 {
        let reach = (opts.window_m / opts.window_step_m).round() as i64;
        let turns = (opts.window_rad / opts.window_step_rad).round() as i64;
        let stride = points.len().div_ceil(opts.max_search_points.max(1));
        let mut best = (f64::NEG_INFINITY, guess);
        for kt in -turns..=turns {
            let theta = guess.theta_rad + kt as f64 * opts.window_step_rad;
            let cells = field.cells_of(points.iter().step_by(stride), guess, theta);
            for ky in -reach..=reach {
                for kx in -reach..=reach {
                    let scored = field.offset_score(&cells, guess, opts, [kx, ky, kt]);
                    if scored.0 > best.0 {
                        best = scored;
                    }
                }
            }
        }
        best.1
    }

    #[test]
    fn floor_i64_is_floor() {
        for v in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            -1.0,
            -1.0 - 1e-15,
            3.0,
            3.0 - 1e-15,
            -1e-300,
            1e19,
            -1e19,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ] {
            assert_eq!(floor_i64(v), v.floor() as i64, "{v}");
        }
    }

    #[test]
    fn branch_and_bound_finds_the_exhaustive_searchs_pose() {
        let mut rng = StdRng::seed_from_u64(7);
        // Walls of a 6 m × 4 m room with a box in it, as old points.
        let mut old = Vec::new();
        for i in 0..=120 {
            let t = f64::from(i) * 0.05;
            old.push(point(t, 0.0));
            old.push(point(t, 4.0));
        }
        for i in 0..=80 {
            let t = f64::from(i) * 0.05;
            old.push(point(0.0, t));
            old.push(point(6.0, t));
        }
        for i in 0..=10 {
            old.push(point(2.0 + f64::from(i) * 0.05, 1.5));
        }
        let opts = LoopClosureOptions::long_range().widened(40.0);
        let field = ScoreField::new(&old, &opts, &mut FieldBuffers::default()).expect("a field");
        for trial in 0..20 {
            let truth = Pose2 {
                x_m: rng.random_range(1.5..4.5),
                y_m: rng.random_range(1.0..3.0),
                theta_rad: rng.random_range(-3.0..3.0),
            };
            // The old points seen from `truth`, with noise, a few outliers:
            // half of them, so the search sees a partial view.
            let inv = se2::inverse(truth);
            let mut new: Vec<ScanPoint> = Vec::new();
            for p in &old {
                if !rng.random_bool(0.5) {
                    continue;
                }
                let q = se2::compose(
                    inv,
                    Pose2 {
                        x_m: p.x_m,
                        y_m: p.y_m,
                        theta_rad: 0.0,
                    },
                );
                new.push(point(
                    q.x_m + rng.random_range(-0.02..0.02),
                    q.y_m + rng.random_range(-0.02..0.02),
                ));
            }
            new.extend(
                (0..10).map(|_| point(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0))),
            );
            let guess = Pose2 {
                x_m: truth.x_m + rng.random_range(-2.0..2.0),
                y_m: truth.y_m + rng.random_range(-2.0..2.0),
                theta_rad: truth.theta_rad + rng.random_range(-0.4..0.4),
            };
            let (fast, score) =
                correlative_search(&field, &new, guess, &opts).expect("a pose over the pre-check");
            let slow = exhaustive_search(&field, &new, guess, &opts);
            assert_eq!(fast, slow, "trial {trial}");
            // Most points are on walls once found: the pre-check passes it.
            assert!(score > opts.min_search_score, "trial {trial}: {score}");
        }
    }

    #[test]
    fn a_closure_shortcuts_the_uncorrected_path_and_the_window_grows_with_it() {
        // Six keyframes 1 m apart; a closure ties 0 to 4.
        let travelled = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let edges = [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (0, 4)];
        let d = uncorrected_path_m(&edges, &travelled, 5);
        assert_eq!(d, vec![1.0, 2.0, 3.0, 2.0, 1.0, 0.0]);
        // Without the closure, the plain path; unconnected keyframes are infinitely far.
        let d = uncorrected_path_m(&edges[..3], &travelled, 0);
        assert_eq!(&d[..4], &[0.0, 1.0, 2.0, 3.0]);
        assert!(d[4].is_infinite() && d[5].is_infinite());

        let lr = LoopClosureOptions::long_range();
        let w = lr.widened(10.0);
        assert!((w.window_m - (lr.window_m + 0.4)).abs() < 1e-12);
        assert!((w.window_rad - (lr.window_rad + 4f64.to_radians())).abs() < 1e-12);
        let w = lr.widened(1e9);
        assert_eq!(
            (w.window_m, w.window_rad),
            (lr.window_max_m, lr.window_max_rad)
        );
        // The default window is fixed.
        let fixed = LoopClosureOptions::default();
        assert_eq!(fixed.widened(1e9), fixed);
    }

    #[test]
    fn candidates_skip_recent_and_far_keyframes() {
        // A square loop of 4 m sides, one keyframe a metre: back at the start.
        let mut poses = Vec::new();
        for k in 0..=16 {
            let t = k as f64;
            let (x, y) = match k {
                0..=4 => (t, 0.0),
                5..=8 => (4.0, t - 4.0),
                9..=12 => (12.0 - t, 4.0),
                _ => (0.0, 16.0 - t),
            };
            poses.push(Pose2 {
                x_m: x,
                y_m: y,
                theta_rad: 0.0,
            });
        }
        let travelled: Vec<f64> = (0..=16).map(f64::from).collect();
        let opts = LoopClosureOptions {
            search_radius_m: 1.5,
            ..LoopClosureOptions::default()
        };
        assert_eq!(candidates(&poses, &travelled, 16, &opts), vec![0]);
        assert!(candidates(&poses, &travelled, 5, &opts).is_empty());
    }
}
