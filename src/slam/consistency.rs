//! Loop-closure verification by agreement: a closure the scan matcher
//! accepted is still only a hypothesis (a look-alike bay matches as well as
//! the right one). Closures that are right agree with each other through
//! the odometry chain; wrong ones, coming from different look-alikes, do not.
//!
//! The test is pairwise consistency (Mangelson, Dominic, Eustice &
//! Vasudevan, "Pairwise consistent measurement set maximization for robust
//! multi-robot map merging", ICRA 2018) inside clusters of closures close in
//! time, as RRR clusters them (Latif, Cadena & Neira, "Robust loop closing
//! over time for pose graph SLAM", IJRR 2013): two closures `a` (old `oa` →
//! new `na`) and `b` agree when going round `oa → na` (closure a),
//! `na → nb` (chain), `nb → ob` (closure b reversed), `ob → oa` (chain)
//! comes back to where it started within the closures' noise and the
//! chain's drift over its path. A cluster counts once its largest set of
//! mutually agreeing closures is big enough.

use super::loop_closure::LoopClosureOptions;
use super::se2::{compose, inverse, relative};
use crate::robot::Pose2;

/// A closure hypothesis: `measurement` is keyframe `new`'s pose in keyframe
/// `old`'s frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hypothesis {
    pub old: usize,
    pub new: usize,
    pub measurement: Pose2,
}

/// The χ² (3 degrees of freedom) of the loop through closures `a` and `b`
/// and the chains between their ends, at the keyframe poses `poses`;
/// `path_m(i, j)` is the path between keyframes `i` and `j` that drift
/// accumulates over (the mapper gives the path no admitted closure
/// shortcuts: chains the graph has already tied down do not drift).
/// Infinity for keyframes out of range.
pub fn pair_chi2(
    a: &Hypothesis,
    b: &Hypothesis,
    poses: &[Pose2],
    path_m: &dyn Fn(usize, usize) -> f64,
    opts: &LoopClosureOptions,
) -> f64 {
    let n = poses.len();
    if [a.old, a.new, b.old, b.new].iter().any(|&i| i >= n) {
        return f64::INFINITY;
    }
    let new_chain = relative(poses[a.new], poses[b.new]);
    let old_chain = relative(poses[b.old], poses[a.old]);
    let round = compose(
        compose(compose(a.measurement, new_chain), inverse(b.measurement)),
        old_chain,
    );
    let path_m = path_m(a.new, b.new) + path_m(b.old, a.old);
    if !path_m.is_finite() {
        return f64::INFINITY;
    }
    // Two closures' noise plus the drift of the two chains, in quadrature.
    let var_m =
        2.0 * opts.consistency_sigma_m.powi(2) + (opts.drift_sigma_m_per_m * path_m).powi(2);
    let var_rad =
        2.0 * opts.consistency_sigma_rad.powi(2) + (opts.drift_sigma_rad_per_m * path_m).powi(2);
    let chi2 = (round.x_m.powi(2) + round.y_m.powi(2)) / var_m + round.theta_rad.powi(2) / var_rad;
    if chi2.is_nan() { f64::INFINITY } else { chi2 }
}

/// The χ² (2 degrees of freedom) of where closure `h` puts its new
/// keyframe, seen from where the keyframe poses `poses` (a graph already
/// optimised with the closures `h` is to agree with) have it: its shift,
/// within two closures' noise and the drift over `path_m`, the path between
/// `h`'s ends that no admitted closure shortcuts. Individual compatibility
/// (Neira & Tardós, "Data association in stochastic mapping using the joint
/// compatibility test", IEEE T-RA 2001), in the new keyframe's frame, where
/// a scan match's error sits. [`pair_chi2`] closes its loop at the old end
/// with the same variance in every frame, so a wrong closure's shift and
/// turn can cancel over the lever to the other closure's keyframes (in the
/// plant one 0.61 m and 6° off came round to 0.13 m: χ² 7.7 against each
/// of 13 admitted closures). The turn is the same in every frame, so the
/// pair test has judged it already.
pub fn shift_chi2(h: &Hypothesis, poses: &[Pose2], path_m: f64, opts: &LoopClosureOptions) -> f64 {
    let (Some(&old), Some(&new)) = (poses.get(h.old), poses.get(h.new)) else {
        return f64::INFINITY;
    };
    let d = relative(new, compose(old, h.measurement));
    let var_m =
        2.0 * opts.consistency_sigma_m.powi(2) + (opts.drift_sigma_m_per_m * path_m).powi(2);
    let chi2 = (d.x_m.powi(2) + d.y_m.powi(2)) / var_m;
    if chi2.is_nan() { f64::INFINITY } else { chi2 }
}

/// Whether `a` and `b` agree ([`pair_chi2`] under `consistency_chi2`).
pub fn agree(
    a: &Hypothesis,
    b: &Hypothesis,
    poses: &[Pose2],
    path_m: &dyn Fn(usize, usize) -> f64,
    opts: &LoopClosureOptions,
) -> bool {
    pair_chi2(a, b, poses, path_m, opts) <= opts.consistency_chi2
}

/// Indices into `set` of its largest subset of pairwise agreeing closures
/// (the maximum clique of the agreement graph, as PCM takes it), in order.
/// Exhaustive up to 16 closures, greedy (most agreeing first) beyond.
pub fn largest_consistent_set(
    set: &[Hypothesis],
    poses: &[Pose2],
    path_m: &dyn Fn(usize, usize) -> f64,
    opts: &LoopClosureOptions,
) -> Vec<usize> {
    let n = set.len();
    let mut adjacent = vec![vec![false; n]; n];
    for i in 0..n {
        adjacent[i][i] = true;
        for j in (i + 1)..n {
            let a = agree(&set[i], &set[j], poses, path_m, opts);
            adjacent[i][j] = a;
            adjacent[j][i] = a;
        }
    }
    if n <= 16 {
        let bits = |i: usize| -> u32 {
            (0..n)
                .filter(|&j| adjacent[i][j])
                .fold(0, |m, j| m | (1 << j))
        };
        let rows: Vec<u32> = (0..n).map(bits).collect();
        let mut best = 0u32;
        for mask in 1u32..(1 << n) {
            if mask.count_ones() > best.count_ones()
                && (0..n)
                    .filter(|&i| mask & (1 << i) != 0)
                    .all(|i| rows[i] & mask == mask)
            {
                best = mask;
            }
        }
        return (0..n).filter(|&i| best & (1 << i) != 0).collect();
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(adjacent[i].iter().filter(|&&a| a).count()));
    let mut kept: Vec<usize> = Vec::new();
    for i in order {
        if kept.iter().all(|&k| adjacent[i][k]) {
            kept.push(i);
        }
    }
    kept.sort_unstable();
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closures_of_one_place_agree_and_a_look_alike_does_not() {
        // Keyframes along x, 0.5 m apart; the robot comes back along the
        // same line: keyframe 20 + i is truly at keyframe i's place, but
        // the chain has drifted 0.6 m in y by then.
        let mut poses: Vec<Pose2> = (0..20)
            .map(|i| Pose2::new(0.5 * f64::from(i), 0.0, 0.0))
            .collect();
        poses.extend((0..20).map(|i| Pose2::new(0.5 * f64::from(i), 0.6, 0.0)));
        let travelled: Vec<f64> = (0..40).map(|i| 0.5 * f64::from(i)).collect();
        let travelled = |i: usize, j: usize| (travelled[i] - travelled[j]).abs();
        let opts = LoopClosureOptions::default();
        let truth = |old: usize, new: usize| Hypothesis {
            old,
            new,
            measurement: Pose2::new(0.5 * (new as f64 - 20.0 - old as f64), 0.0, 0.0),
        };
        let a = truth(3, 23);
        let b = truth(5, 26);
        // A look-alike 1.5 m further along: its own relative pose is
        // plausible, but it puts keyframe 28 where the others deny.
        let wrong = Hypothesis {
            old: 11,
            new: 28,
            measurement: Pose2::new(0.0, 0.0, 0.0),
        };
        assert!(agree(&a, &b, &poses, &travelled, &opts));
        assert!(!agree(&a, &wrong, &poses, &travelled, &opts));
        assert!(!agree(&b, &wrong, &poses, &travelled, &opts));
        let c = truth(8, 29);
        assert_eq!(
            largest_consistent_set(&[a, wrong, b, c], &poses, &travelled, &opts),
            vec![0, 2, 3]
        );
        // Out-of-range keyframes never agree.
        let bad = truth(3, 99);
        assert!(pair_chi2(&a, &bad, &poses, &travelled, &opts).is_infinite());
        assert!(shift_chi2(&bad, &poses, 1.0, &opts).is_infinite());
    }

    #[test]
    fn a_closure_off_where_the_graph_has_its_new_keyframe_does_not_fit() {
        let opts = LoopClosureOptions::default();
        let poses = vec![Pose2::new(0.0, 0.0, 0.0), Pose2::new(4.0, 3.0, 0.5)];
        let right = Hypothesis {
            old: 0,
            new: 1,
            measurement: relative(poses[0], poses[1]),
        };
        assert!(shift_chi2(&right, &poses, 10.0, &opts) < 1e-12);
        // 0.3 m off at the new keyframe, 10 m of drift: σ 0.07 m.
        let off = Hypothesis {
            measurement: compose(right.measurement, Pose2::new(0.3, 0.0, 0.1)),
            ..right
        };
        let chi2 = shift_chi2(&off, &poses, 10.0, &opts);
        assert!((chi2 - 0.09 / (2.0 * 0.03f64.powi(2) + 0.05f64.powi(2))).abs() < 1e-9);
        assert!(chi2 > opts.shift_chi2);
        assert!(shift_chi2(&off, &poses, f64::INFINITY, &opts) < 1e-12);
    }
}
