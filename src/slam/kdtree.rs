//! A static 2-D k-d tree: nearest-neighbour queries for ICP correspondences.
//!
//! Built once per target (a submap changes only at keyframes), queried many
//! times. The tree is implicit: the points are reordered so that the median
//! of each range `[lo, hi)` sits at `lo + (hi - lo) / 2`, split on x at even
//! depths and y at odd ones; no node allocations.

/// A point set and its tree order.
#[derive(Debug, Clone, Default)]
pub struct KdTree {
    points: Vec<[f64; 2]>,
    /// `ids[k]`: the caller's index of `points[k]`.
    ids: Vec<u32>,
}

impl KdTree {
    /// A tree over `points`; non-finite points are left out.
    pub fn new(points: &[[f64; 2]]) -> KdTree {
        let mut items: Vec<([f64; 2], u32)> = points
            .iter()
            .enumerate()
            .filter(|(_, p)| p[0].is_finite() && p[1].is_finite())
            .map(|(i, p)| (*p, i as u32))
            .collect();
        build(&mut items, 0);
        KdTree {
            points: items.iter().map(|(p, _)| *p).collect(),
            ids: items.iter().map(|(_, i)| *i).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The caller's index of the point nearest `q` and the squared distance,
    /// if one lies within `max_dist_m`.
    pub fn nearest(&self, q: [f64; 2], max_dist_m: f64) -> Option<(usize, f64)> {
        let mut best = (usize::MAX, max_dist_m * max_dist_m);
        self.search(0, self.points.len(), 0, q, &mut best);
        (best.0 != usize::MAX).then(|| (self.ids[best.0] as usize, best.1))
    }

    fn search(&self, lo: usize, hi: usize, depth: usize, q: [f64; 2], best: &mut (usize, f64)) {
        if lo >= hi {
            return;
        }
        let mid = lo + (hi - lo) / 2;
        let p = self.points[mid];
        let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
        if d2 < best.1 {
            *best = (mid, d2);
        }
        let diff = q[depth & 1] - p[depth & 1];
        let (near, far) = if diff < 0.0 {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.search(near.0, near.1, depth + 1, q, best);
        if diff * diff < best.1 {
            self.search(far.0, far.1, depth + 1, q, best);
        }
    }
}

fn build(items: &mut [([f64; 2], u32)], depth: usize) {
    if items.len() <= 1 {
        return;
    }
    let mid = items.len() / 2;
    let axis = depth & 1;
    items.select_nth_unstable_by(mid, |a, b| a.0[axis].total_cmp(&b.0[axis]));
    let (left, right) = items.split_at_mut(mid);
    build(left, depth + 1);
    build(&mut right[1..], depth + 1);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::StdRng};

    #[test]
    fn matches_brute_force() {
        let mut rng = StdRng::seed_from_u64(7);
        let pts: Vec<[f64; 2]> = (0..500)
            .map(|_| [rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)])
            .collect();
        let tree = KdTree::new(&pts);
        for _ in 0..200 {
            let q = [rng.random_range(-6.0..6.0), rng.random_range(-6.0..6.0)];
            let brute = pts
                .iter()
                .enumerate()
                .map(|(i, p)| (i, (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            let got = tree.nearest(q, 100.0).unwrap();
            assert_eq!(got.0, brute.0);
            let limited = tree.nearest(q, 0.3);
            assert_eq!(limited.is_some(), brute.1 < 0.09);
        }
    }
}
