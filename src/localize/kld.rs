//! KLD-sampling (Fox, "Adapting the sample size in particle filters through
//! KLD-sampling", IJRR 22(12), 2003): draw particles until there are enough
//! that, with probability 1 − δ, the Kullback-Leibler distance between the
//! sample-based and the true posterior stays below ε. The posterior's
//! support is measured by the number `k` of histogram bins the particles
//! drawn so far occupy; the bound is the Wilson-Hilferty approximation of
//! the χ² quantile:
//!
//! n = (k − 1) / (2ε) · (1 − 2/(9(k − 1)) + sqrt(2/(9(k − 1))) · z₁₋δ)³
//!
//! A spread-out posterior occupies many bins and gets many particles; a
//! tracked pose occupies a few and gets the minimum.

use crate::robot::Pose2;
use std::collections::HashSet;

/// Fox's bound on the number of particles for `k` occupied bins.
/// `epsilon` is ε (AMCL `kld_err` 0.01), `z` the upper 1 − δ standard normal
/// quantile (2.326 for δ = 0.01; AMCL's `kld_z` 0.99 names the probability,
/// not the quantile). Zero for `k <= 1`: one bin needs no more than the minimum.
pub fn kld_bound(k: usize, epsilon: f64, z: f64) -> usize {
    if k <= 1 || epsilon.is_nan() || epsilon <= 0.0 || !z.is_finite() {
        return 0;
    }
    let km1 = (k - 1) as f64;
    let b = 2.0 / (9.0 * km1);
    let x = 1.0 - b + b.sqrt() * z;
    let n = km1 / (2.0 * epsilon) * x * x * x;
    if n.is_finite() && n > 0.0 {
        n.ceil().min(usize::MAX as f64) as usize
    } else {
        0
    }
}

/// The histogram over (x, y, θ) whose occupied bins KLD-sampling counts.
#[derive(Debug, Clone)]
pub struct KldBins {
    bin_m: f64,
    bin_rad: f64,
    occupied: HashSet<(i64, i64, i64)>,
}

impl KldBins {
    /// AMCL's kd-tree uses 0.5 m × 0.5 m × 10° bins.
    pub fn new(bin_m: f64, bin_rad: f64) -> KldBins {
        KldBins {
            bin_m: bin_m.max(1e-6),
            bin_rad: bin_rad.max(1e-6),
            occupied: HashSet::new(),
        }
    }

    pub fn key(&self, p: Pose2) -> (i64, i64, i64) {
        (
            (p.x_m / self.bin_m).floor() as i64,
            (p.y_m / self.bin_m).floor() as i64,
            (p.theta_rad / self.bin_rad).floor() as i64,
        )
    }

    /// Count `p`'s bin; true if it was empty before.
    pub fn insert(&mut self, p: Pose2) -> bool {
        let key = self.key(p);
        self.occupied.insert(key)
    }

    pub fn len(&self) -> usize {
        self.occupied.len()
    }

    pub fn is_empty(&self) -> bool {
        self.occupied.is_empty()
    }
}
