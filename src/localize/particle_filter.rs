//! Monte Carlo localization in a saved map (Thrun, Burgard, Fox,
//! *Probabilistic Robotics*, 2005, ch. 8), as ROS AMCL does it:
//!
//! 1. **Predict**: every particle moves by the odometry motion, with noise
//!    ([`OdometryMotionModel`], table 5.6).
//! 2. **Weigh**: the likelihood-field model (§6.4): each of a few evenly
//!    spaced beams ends at a point; its likelihood is
//!    z_hit · exp(−d²/2σ_hit²) + z_rand / z_max with `d` the distance from
//!    that point to the nearest mapped obstacle. A particle outside free
//!    space weighs next to nothing.
//!    Beams with no return within range add what the field cannot see
//!    (negative information): a particle from which such a beam would
//!    cross a mapped wall within range weighs `z_miss_blocked` for it.
//!    Without this, a place by a wall explains a view of open floor as
//!    well as the open floor does.
//! 3. **Track the likelihood** (augmented MCL, table 8.3): short- and
//!    long-term averages w_fast, w_slow of the mean beam likelihood.
//! 4. **Resample** when the effective sample size N_eff = 1 / Σ w² falls
//!    below a fraction of N, or when the likelihood has collapsed:
//!    low-variance (systematic) selection, drawn in random order until the
//!    KLD bound for the bins filled so far is met (Fox 2003, [`super::kld`]);
//!    each draw is replaced by a random pose with probability
//!    max(0, 1 − w_fast / w_slow) (recovery from being lost).
//!
//! The filter updates only after the robot has moved a little (AMCL's
//! `update_min_d` / `update_min_a`): weighing the same view twice would make
//! it overconfident.

use super::beam_check::Ray;
use super::beams::subsample;
use super::kld::{KldBins, kld_bound};
use super::motion_model::OdometryMotionModel;
use super::odometry::wrap_angle;
use super::scan_match::LikelihoodField;
use crate::map::OccupancyGrid;
use crate::plan::distance_transform;
use crate::robot::Pose2;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use std::collections::HashMap;

#[derive(Debug, Clone, PartialEq)]
pub struct ParticleFilterParams {
    /// AMCL `min_particles` 100.
    pub min_particles: usize,
    /// AMCL `max_particles` 5000.
    pub max_particles: usize,
    /// KLD ε. AMCL `kld_err` 0.01.
    pub kld_epsilon: f64,
    /// KLD upper 1 − δ normal quantile, δ = 0.01 (Fox 2003).
    pub kld_z: f64,
    /// KLD histogram bins: AMCL's pf kd-tree, 0.5 m and 10°.
    pub kld_bin_m: f64,
    pub kld_bin_rad: f64,
    pub motion: OdometryMotionModel,
    /// Beams weighed per scan. AMCL `laser_max_beams` is 30; rover's 240°
    /// lidar sees more walls per scan, and 60 still weighs 2,000 particles
    /// in a few ms.
    pub max_beams: usize,
    /// AMCL `laser_sigma_hit` is 0.2 m; rover wants < 10 cm errors and the
    /// URG's noise is ±1 %, so 0.1 m.
    pub sigma_hit_m: f64,
    /// AMCL `laser_z_hit` 0.95.
    pub z_hit: f64,
    /// AMCL `laser_z_rand` 0.05.
    pub z_rand: f64,
    /// z_max of the random term: the lidar's range limit (the URG's 4.095 m).
    pub z_max_m: f64,
    /// Returns farther than this from the lidar are less trusted: the
    /// seed's 3.5 m (DESIGN.md §2: past it the URG reads too short)...
    pub reliable_range_m: f64,
    /// ...and weigh with this σ instead of `sigma_hit_m`: twice it, as the
    /// tracker's σ doubles there (modules/localizer.rs). Rover's choice.
    pub far_sigma_hit_m: f64,
    /// A return this far from every mapped wall, reached without crossing
    /// one, hit something the map lacks (a chair, a cart): it weighs
    /// `z_short`, not z_rand, the beam model's "short" reading (Thrun et
    /// al. §6.3). A return past a mapped wall keeps z_rand.
    pub unmapped_min_m: f64,
    pub z_short: f64,
    /// The lidar's distance ahead of the robot's centre, where returns are
    /// traced from (DESIGN.md §2: 0.15 m).
    pub sensor_forward_m: f64,
    /// No-return beams weighed per scan (0 ignores them, as AMCL does).
    pub max_miss_beams: usize,
    /// The likelihood of no return where the map puts a wall within range:
    /// AMCL's beam model gives a max-range reading `laser_z_max` 0.05.
    pub z_miss_blocked: f64,
    /// A wall this close to the range limit may give no return (±1 % range
    /// noise at 3.5 m, a beam grazing a corner): not held against a particle.
    pub miss_margin_m: f64,
    /// Distances are clamped here. AMCL `laser_likelihood_max_dist` 2.0 m.
    pub likelihood_max_dist_m: f64,
    /// Resample when N_eff < this × N (Doucet et al.'s usual 0.5).
    pub resample_neff_fraction: f64,
    /// Augmented MCL averages. AMCL `recovery_alpha_slow` 0.001 and
    /// `recovery_alpha_fast` 0.1 (its suggested values; 0 turns it off).
    pub alpha_slow: f64,
    pub alpha_fast: f64,
    /// Injection probabilities below this are ignored: w_fast's noise
    /// around w_slow is not "lost". Rover's choice.
    pub min_injection_probability: f64,
    /// Update only after this much motion. AMCL uses 0.2 m and π/6; rover
    /// localizes while spinning at ~1 rad/s, so smaller.
    pub update_min_d_m: f64,
    pub update_min_a_rad: f64,
    /// Random particles keep this clearance from obstacles: the robot's
    /// centre cannot be closer (a little under the footprint radius).
    pub min_clearance_m: f64,
    /// The pose estimate's cluster: particles this close to its mode.
    pub cluster_radius_m: f64,
    pub cluster_radius_rad: f64,
    /// `converged()`: the cluster's standard deviations, its share of the
    /// weight, and the share of beams within `fit_inlier_m` of the map.
    pub converged_sigma_xy_m: f64,
    pub converged_sigma_theta_rad: f64,
    pub converged_min_cluster_weight: f64,
    pub converged_min_fit_fraction: f64,
    pub converged_min_beams: usize,
    pub fit_inlier_m: f64,
}

impl Default for ParticleFilterParams {
    fn default() -> Self {
        ParticleFilterParams {
            min_particles: 100,
            max_particles: 5000,
            kld_epsilon: 0.01,
            kld_z: 2.326,
            kld_bin_m: 0.5,
            kld_bin_rad: 10f64.to_radians(),
            motion: OdometryMotionModel::default(),
            max_beams: 60,
            sigma_hit_m: 0.1,
            z_hit: 0.95,
            z_rand: 0.05,
            z_max_m: 4.095,
            reliable_range_m: 3.5,
            far_sigma_hit_m: 0.2,
            unmapped_min_m: 0.3,
            z_short: 0.1,
            sensor_forward_m: 0.15,
            max_miss_beams: 20,
            z_miss_blocked: 0.05,
            miss_margin_m: 0.15,
            likelihood_max_dist_m: 2.0,
            resample_neff_fraction: 0.5,
            alpha_slow: 0.001,
            alpha_fast: 0.1,
            min_injection_probability: 0.05,
            update_min_d_m: 0.05,
            update_min_a_rad: 0.05,
            min_clearance_m: 0.15,
            cluster_radius_m: 0.5,
            cluster_radius_rad: 30f64.to_radians(),
            converged_sigma_xy_m: 0.05,
            converged_sigma_theta_rad: 2f64.to_radians(),
            converged_min_cluster_weight: 0.9,
            converged_min_fit_fraction: 0.6,
            converged_min_beams: 20,
            fit_inlier_m: 0.1,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle {
    pub pose: Pose2,
    /// Normalised: the weights of a filter sum to 1.
    pub weight: f64,
}

/// What the filter believes: the weighted mean of its main cluster.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub pose: Pose2,
    /// Covariance of (x, y, θ) over the cluster, m² and rad².
    pub covariance: [[f64; 3]; 3],
    /// The cluster's share of the total weight.
    pub cluster_weight: f64,
    pub particles: usize,
    /// Share of the weighed beams within `fit_inlier_m` of the map at `pose`.
    pub fit_fraction: f64,
    /// Beams the fit was judged on.
    pub beams: usize,
    /// The probability that a resampled particle is a random one now.
    pub injection_probability: f64,
    /// The cloud is tight, holds most of the weight, and the scan had
    /// enough beams: `converged` but for the newest scan's fit.
    pub settled: bool,
    pub converged: bool,
}

impl Estimate {
    pub fn sigma_xy_m(&self) -> f64 {
        sigma_xy_m(&self.covariance)
    }

    pub fn sigma_theta_rad(&self) -> f64 {
        sigma_theta_rad(&self.covariance)
    }
}

/// The larger of the x and y standard deviations of an (x, y, θ) covariance.
pub fn sigma_xy_m(covariance: &[[f64; 3]; 3]) -> f64 {
    covariance[0][0].max(covariance[1][1]).max(0.0).sqrt()
}

/// The heading's standard deviation of an (x, y, θ) covariance.
pub fn sigma_theta_rad(covariance: &[[f64; 3]; 3]) -> f64 {
    covariance[2][2].max(0.0).sqrt()
}

/// Cells a random particle may land in: free, with clearance.
#[derive(Debug, Clone)]
struct FreeSpace {
    grid: OccupancyGrid,
    cells: Vec<(usize, usize)>,
}

impl FreeSpace {
    fn new(grid: &OccupancyGrid, min_clearance_m: f64) -> FreeSpace {
        let blocked = |x, y| !grid.is_free(x, y);
        let clearance = distance_transform(grid.width, grid.height, blocked);
        let need = min_clearance_m / grid.resolution_m.max(1e-9);
        let mut cells: Vec<_> = (0..grid.width * grid.height)
            .filter(|&i| clearance[i] >= need)
            .map(|i| (i % grid.width, i / grid.width))
            .collect();
        if cells.is_empty() {
            // No room with that clearance: any free cell will do.
            cells = (0..grid.width * grid.height)
                .map(|i| (i % grid.width, i / grid.width))
                .filter(|&(x, y)| grid.is_free(x, y))
                .collect();
        }
        FreeSpace {
            grid: grid.clone(),
            cells,
        }
    }

    fn contains(&self, p: Pose2) -> bool {
        self.grid
            .world_to_cell(p.x_m, p.y_m)
            .is_some_and(|(x, y)| self.grid.is_free(x, y))
    }

    fn random_pose<R: Rng + ?Sized>(&self, rng: &mut R) -> Option<Pose2> {
        if self.cells.is_empty() {
            return None;
        }
        let (cx, cy) = self.cells[rng.random_range(0..self.cells.len())];
        let (x, y) = self.grid.cell_to_world(cx, cy);
        let r = self.grid.resolution_m;
        Some(Pose2 {
            x_m: x + rng.random_range(-0.5..0.5) * r,
            y_m: y + rng.random_range(-0.5..0.5) * r,
            theta_rad: rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        })
    }
}

pub struct ParticleFilter {
    params: ParticleFilterParams,
    field: LikelihoodField,
    free: FreeSpace,
    particles: Vec<Particle>,
    rng: StdRng,
    last_odom: Option<Pose2>,
    /// Augmented MCL's averages; `None` until the first weighing after an init.
    w_slow_fast: Option<(f64, f64)>,
    /// Poses random particles are drawn around, half the time (e.g. the
    /// template-matching candidates of a recent scan).
    proposals: Vec<Pose2>,
    /// Set by an init: weigh the next scan even if the robot has not moved.
    force_update: bool,
    updates: usize,
}

impl ParticleFilter {
    /// A filter on `map` with no particles yet: call an `init_*` next.
    pub fn new(map: &OccupancyGrid, params: ParticleFilterParams, seed: u64) -> ParticleFilter {
        ParticleFilter {
            field: LikelihoodField::new(map, params.likelihood_max_dist_m),
            free: FreeSpace::new(map, params.min_clearance_m),
            params,
            particles: Vec::new(),
            rng: StdRng::seed_from_u64(seed),
            last_odom: None,
            w_slow_fast: None,
            proposals: Vec::new(),
            force_update: true,
            updates: 0,
        }
    }

    pub fn params(&self) -> &ParticleFilterParams {
        &self.params
    }

    pub fn particles(&self) -> &[Particle] {
        &self.particles
    }

    pub fn field(&self) -> &LikelihoodField {
        &self.field
    }

    /// Measurement updates so far.
    pub fn updates(&self) -> usize {
        self.updates
    }

    /// Replace the particle set (weights are normalised; non-finite poses dropped).
    pub fn set_particles(&mut self, particles: Vec<Particle>) {
        self.particles = particles
            .into_iter()
            .filter(|p| {
                p.pose.x_m.is_finite()
                    && p.pose.y_m.is_finite()
                    && p.pose.theta_rad.is_finite()
                    && p.weight.is_finite()
                    && p.weight >= 0.0
            })
            .collect();
        self.normalise();
        self.reset_after_init();
    }

    /// `n` particles uniformly over free space (the "kidnapped" prior).
    pub fn init_uniform(&mut self, n: usize) {
        let n = n.clamp(1, self.params.max_particles.max(1));
        let poses: Vec<Pose2> = (0..n)
            .filter_map(|_| self.free.random_pose(&mut self.rng))
            .collect();
        self.set_poses(poses);
    }

    /// `n` particles around `pose`.
    pub fn init_gaussian(&mut self, pose: Pose2, sigma_xy_m: f64, sigma_theta_rad: f64, n: usize) {
        let n = n.clamp(1, self.params.max_particles.max(1));
        let poses = (0..n)
            .map(|_| jitter(&mut self.rng, pose, sigma_xy_m, sigma_theta_rad))
            .collect();
        self.set_poses(poses);
    }

    /// Global initialisation: `per_candidate` particles around each
    /// candidate pose plus `uniform` over free space.
    pub fn init_candidates(
        &mut self,
        candidates: &[Pose2],
        per_candidate: usize,
        uniform: usize,
        sigma_xy_m: f64,
        sigma_theta_rad: f64,
    ) {
        let mut poses = Vec::new();
        for &c in candidates {
            for _ in 0..per_candidate {
                poses.push(jitter(&mut self.rng, c, sigma_xy_m, sigma_theta_rad));
            }
        }
        for _ in 0..uniform {
            if let Some(p) = self.free.random_pose(&mut self.rng) {
                poses.push(p);
            }
        }
        poses.truncate(self.params.max_particles.max(1));
        self.set_poses(poses);
    }

    /// Where random particles are drawn around (half of them; the rest uniform).
    pub fn set_proposals(&mut self, poses: Vec<Pose2>) {
        self.proposals = poses;
    }

    fn set_poses(&mut self, poses: Vec<Pose2>) {
        let mut poses = poses;
        if poses.is_empty() {
            // A map without free space: keep one particle at the origin so
            // the filter still answers.
            poses.push(Pose2::default());
        }
        let w = 1.0 / poses.len() as f64;
        self.particles = poses
            .into_iter()
            .map(|pose| Particle { pose, weight: w })
            .collect();
        self.reset_after_init();
    }

    fn reset_after_init(&mut self) {
        // The particles stand for the pose now: the next step only weighs.
        self.last_odom = None;
        self.w_slow_fast = None;
        self.force_update = true;
    }

    /// One filter step: predict with the odometry motion since the last
    /// step, weigh `points` (robot frame, metres; see [`super::beams`]),
    /// resample if needed. Returns false when it skipped the step because
    /// the robot has not moved enough (the motion is kept for next time).
    pub fn update(&mut self, odom_pose: Pose2, points: &[(f64, f64)]) -> bool {
        self.update_with_misses(odom_pose, points, &[])
    }

    /// [`Self::update`], also weighing `misses`: beams (robot frame) that
    /// saw nothing within `z_max_m`.
    pub fn update_with_misses(
        &mut self,
        odom_pose: Pose2,
        points: &[(f64, f64)],
        misses: &[Ray],
    ) -> bool {
        if !(odom_pose.x_m.is_finite()
            && odom_pose.y_m.is_finite()
            && odom_pose.theta_rad.is_finite())
        {
            return false;
        }
        let Some(last) = self.last_odom else {
            self.last_odom = Some(odom_pose);
            self.measure_with_misses(points, misses);
            self.resample_if_needed();
            return true;
        };
        let moved = (odom_pose.x_m - last.x_m).hypot(odom_pose.y_m - last.y_m);
        let turned = wrap_angle(odom_pose.theta_rad - last.theta_rad).abs();
        if !self.force_update
            && moved < self.params.update_min_d_m
            && turned < self.params.update_min_a_rad
        {
            return false;
        }
        // 1. Predict.
        self.predict(last, odom_pose);
        self.last_odom = Some(odom_pose);
        // 2–3. Weigh, track the likelihood.
        self.measure_with_misses(points, misses);
        // 4. Resample.
        self.resample_if_needed();
        true
    }

    /// Move every particle by the odometry motion `from → to`, with noise.
    pub fn predict(&mut self, from: Pose2, to: Pose2) {
        let model = self.params.motion;
        let delta = model.delta(from, to);
        for p in &mut self.particles {
            p.pose = model.sample(p.pose, &delta, &mut self.rng);
        }
    }

    /// Log-likelihood of `points` from `pose`, and the number of beams weighed.
    pub fn log_likelihood(&self, pose: Pose2, points: &[(f64, f64)]) -> f64 {
        let pr = &self.params;
        let two_sigma_sq = 2.0 * pr.sigma_hit_m.max(1e-6).powi(2);
        let two_far_sigma_sq = 2.0 * pr.far_sigma_hit_m.max(1e-6).powi(2);
        // Range² from the lidar, which sits `sensor_forward_m` ahead.
        let reliable_sq = pr.reliable_range_m.powi(2);
        let rand = pr.z_rand / pr.z_max_m.max(1e-6);
        let far = pr.likelihood_max_dist_m;
        let (s, c) = pose.theta_rad.sin_cos();
        let sensor = (
            pose.x_m + c * pr.sensor_forward_m,
            pose.y_m + s * pr.sensor_forward_m,
        );
        points
            .iter()
            .map(|&(qx, qy)| {
                let (x, y) = (pose.x_m + c * qx - s * qy, pose.y_m + s * qx + c * qy);
                let sampled = self.field.sample(x, y);
                let d = sampled.map_or(far, |(d, _, _)| d.abs());
                let range_sq = (qx - pr.sensor_forward_m).powi(2) + qy * qy;
                let spread = if range_sq > reliable_sq {
                    two_far_sigma_sq
                } else {
                    two_sigma_sq
                };
                let p = pr.z_hit * (-d * d / spread).exp() + rand;
                let unmapped =
                    d >= pr.unmapped_min_m && sampled.is_some_and(|(d, _, _)| d > 0.0) && {
                        let (dx, dy) = (x - sensor.0, y - sensor.1);
                        !self.crosses_wall(sensor.0, sensor.1, dy.atan2(dx), dx.hypot(dy))
                    };
                if unmapped { p.max(pr.z_short) } else { p }.ln()
            })
            .sum()
    }

    /// Log-likelihood of `misses` (no return within `z_max_m`) from `pose`:
    /// each that would cross a mapped wall short of the range limit costs
    /// ln `z_miss_blocked`; one that would not costs nothing.
    pub fn miss_log_likelihood(&self, pose: Pose2, misses: &[Ray]) -> f64 {
        let pr = &self.params;
        let blocked = pr.z_miss_blocked.clamp(1e-9, 1.0).ln();
        let limit = pr.z_max_m - pr.miss_margin_m;
        let (s, c) = pose.theta_rad.sin_cos();
        misses
            .iter()
            .filter(|r| {
                let (ox, oy) = (
                    pose.x_m + c * r.origin.0 - s * r.origin.1,
                    pose.y_m + s * r.origin.0 + c * r.origin.1,
                );
                self.crosses_wall(ox, oy, pose.theta_rad + r.angle_rad, limit)
            })
            .count() as f64
            * blocked
    }

    /// Whether a beam from `(x, y)` meets a mapped wall within `limit_m`:
    /// sphere tracing on the field (no wall is nearer than its distance,
    /// less the cell's half diagonal since it is read at the cell centre),
    /// at least half a cell a step. Off the map counts as a wall.
    fn crosses_wall(&self, x_m: f64, y_m: f64, angle_rad: f64, limit_m: f64) -> bool {
        let (s, c) = angle_rad.sin_cos();
        let res = self.field.resolution_m();
        let (min_step, slack) = (res / 2.0, res * std::f64::consts::FRAC_1_SQRT_2);
        let mut t = 0.0;
        while t <= limit_m {
            match self.field.distance_at(x_m + c * t, y_m + s * t) {
                Some(d) if d > 0.0 => t += (d - slack).max(min_step),
                _ => return true,
            }
        }
        false
    }

    /// Weigh the particles by `points` and update w_slow, w_fast.
    pub fn measure(&mut self, points: &[(f64, f64)]) {
        self.measure_with_misses(points, &[]);
    }

    /// [`Self::measure`], also weighing `misses` ([`Self::miss_log_likelihood`]).
    pub fn measure_with_misses(&mut self, points: &[(f64, f64)], misses: &[Ray]) {
        let beams = subsample(points, self.params.max_beams);
        let misses = subsample(misses, self.params.max_miss_beams);
        self.force_update = false;
        if (beams.is_empty() && misses.is_empty()) || self.particles.is_empty() {
            return;
        }
        self.updates += 1;
        let n = (beams.len() + misses.len()) as f64;
        // Outside free space: worse than any view could make it.
        let floor = n * (self.params.z_rand / self.params.z_max_m.max(1e-6)).ln() - 50.0;
        let ll: Vec<f64> = self
            .particles
            .iter()
            .map(|p| {
                if self.free.contains(p.pose) {
                    self.log_likelihood(p.pose, &beams) + self.miss_log_likelihood(p.pose, &misses)
                } else {
                    floor
                }
            })
            .collect();
        let best = ll.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut w_avg = 0.0;
        for (p, &l) in self.particles.iter_mut().zip(&ll) {
            // The mean per-beam likelihood, independent of how many beams.
            w_avg += p.weight * (l / n).exp();
            p.weight *= (l - best).exp();
        }
        self.normalise();
        let (a_slow, a_fast) = (self.params.alpha_slow, self.params.alpha_fast);
        self.w_slow_fast = Some(match self.w_slow_fast {
            None => (w_avg, w_avg),
            Some((slow, fast)) => (
                slow + a_slow * (w_avg - slow),
                fast + a_fast * (w_avg - fast),
            ),
        });
    }

    fn normalise(&mut self) {
        let sum: f64 = self.particles.iter().map(|p| p.weight).sum();
        if sum > 0.0 && sum.is_finite() {
            for p in &mut self.particles {
                p.weight /= sum;
            }
        } else {
            let w = 1.0 / self.particles.len().max(1) as f64;
            for p in &mut self.particles {
                p.weight = w;
            }
        }
    }

    /// Effective sample size, 1 / Σ w².
    pub fn n_eff(&self) -> f64 {
        let sq: f64 = self.particles.iter().map(|p| p.weight * p.weight).sum();
        if sq > 0.0 { 1.0 / sq } else { 0.0 }
    }

    /// max(0, 1 − w_fast / w_slow), ignoring small values.
    pub fn injection_probability(&self) -> f64 {
        let Some((slow, fast)) = self.w_slow_fast else {
            return 0.0;
        };
        if slow.is_nan() || slow <= 0.0 {
            return 0.0;
        }
        let p = (1.0 - fast / slow).clamp(0.0, 1.0);
        if p >= self.params.min_injection_probability {
            p
        } else {
            0.0
        }
    }

    /// Resample when N_eff is low or the likelihood has collapsed.
    pub fn resample_if_needed(&mut self) -> bool {
        let n = self.particles.len() as f64;
        if self.n_eff() < self.params.resample_neff_fraction * n
            || self.injection_probability() > 0.0
        {
            self.resample();
            true
        } else {
            false
        }
    }

    /// Low-variance resampling with a KLD-adaptive count and random injection.
    pub fn resample(&mut self) {
        if self.particles.is_empty() {
            return;
        }
        let max = self.params.max_particles.max(1);
        let min = self.params.min_particles.clamp(1, max);
        // A systematic comb of `max` draws: each particle is drawn
        // floor or ceil of max · w times (table 4.4's low-variance sampler).
        let mut comb = Vec::with_capacity(max);
        let step = 1.0 / max as f64;
        let mut u = self.rng.random_range(0.0..step);
        let (mut i, mut c) = (0, self.particles[0].weight);
        for _ in 0..max {
            while u > c && i + 1 < self.particles.len() {
                i += 1;
                c += self.particles[i].weight;
            }
            comb.push(i);
            u += step;
        }
        // Taken in random order, any prefix is a fair sample, so KLD can
        // stop early (Fox draws one at a time).
        comb.shuffle(&mut self.rng);
        let inject = self.injection_probability();
        let mut bins = KldBins::new(self.params.kld_bin_m, self.params.kld_bin_rad);
        let mut poses = Vec::with_capacity(max);
        for idx in comb {
            let pose = if inject > 0.0 && self.rng.random::<f64>() < inject {
                self.random_particle().unwrap_or(self.particles[idx].pose)
            } else {
                self.particles[idx].pose
            };
            bins.insert(pose);
            poses.push(pose);
            let need = kld_bound(bins.len(), self.params.kld_epsilon, self.params.kld_z);
            if poses.len() >= min && poses.len() >= need {
                break;
            }
        }
        let w = 1.0 / poses.len() as f64;
        self.particles = poses
            .into_iter()
            .map(|pose| Particle { pose, weight: w })
            .collect();
    }

    /// A recovery particle: around a proposal half the time (when there
    /// are any), uniform over free space otherwise.
    fn random_particle(&mut self) -> Option<Pose2> {
        if !self.proposals.is_empty() && self.rng.random::<bool>() {
            let c = self.proposals[self.rng.random_range(0..self.proposals.len())];
            return Some(jitter(&mut self.rng, c, 0.15, 4f64.to_radians()));
        }
        self.free.random_pose(&mut self.rng)
    }

    /// The weighted mean of the main cluster (circular mean for θ) with its
    /// covariance, and how well `points` fit the map from there.
    pub fn estimate(&self, points: &[(f64, f64)]) -> Estimate {
        let (pose, covariance, cluster_weight) = self.main_cluster();
        let beams = subsample(points, self.params.max_beams);
        let inliers = beams
            .iter()
            .filter(|&&(qx, qy)| {
                let (s, c) = pose.theta_rad.sin_cos();
                let (x, y) = (pose.x_m + c * qx - s * qy, pose.y_m + s * qx + c * qy);
                self.field
                    .sample(x, y)
                    .is_some_and(|(d, _, _)| d.abs() <= self.params.fit_inlier_m)
            })
            .count();
        let fit_fraction = if beams.is_empty() {
            0.0
        } else {
            inliers as f64 / beams.len() as f64
        };
        let pr = &self.params;
        let mut e = Estimate {
            pose,
            covariance,
            cluster_weight,
            particles: self.particles.len(),
            fit_fraction,
            beams: beams.len(),
            injection_probability: self.injection_probability(),
            settled: false,
            converged: false,
        };
        e.settled = covariance[0][0].sqrt() < pr.converged_sigma_xy_m
            && covariance[1][1].sqrt() < pr.converged_sigma_xy_m
            && e.sigma_theta_rad() < pr.converged_sigma_theta_rad
            && cluster_weight >= pr.converged_min_cluster_weight
            && beams.len() >= pr.converged_min_beams;
        e.converged = e.settled && fit_fraction >= pr.converged_min_fit_fraction;
        e
    }

    /// Mode seeking: start at the heaviest KLD bin, then take the weighted
    /// mean of the particles near the current mean, a few times.
    fn main_cluster(&self) -> (Pose2, [[f64; 3]; 3], f64) {
        let all = vec![true; self.particles.len()];
        self.cluster_among(&all)
    }

    /// The poses the belief is split between, heaviest first, with their
    /// shares of the weight: clusters found one after the other, each
    /// removed before looking for the next, down to `min_weight`. More
    /// than one means the views so far fit several places (a symmetric room).
    pub fn modes(&self, max: usize, min_weight: f64) -> Vec<(Pose2, f64)> {
        let mut left = vec![true; self.particles.len()];
        let mut out = Vec::new();
        while out.len() < max {
            let (pose, _, weight) = self.cluster_among(&left);
            if weight.is_nan() || weight < min_weight {
                break;
            }
            out.push((pose, weight));
            for (keep, p) in left.iter_mut().zip(&self.particles) {
                if self.near(p.pose, pose) {
                    *keep = false;
                }
            }
        }
        out
    }

    fn near(&self, a: Pose2, b: Pose2) -> bool {
        (a.x_m - b.x_m).hypot(a.y_m - b.y_m) <= self.params.cluster_radius_m
            && wrap_angle(a.theta_rad - b.theta_rad).abs() <= self.params.cluster_radius_rad
    }

    fn cluster_among(&self, member: &[bool]) -> (Pose2, [[f64; 3]; 3], f64) {
        let members = || {
            self.particles
                .iter()
                .zip(member)
                .filter(|(_, m)| **m)
                .map(|(p, _)| p)
        };
        let bins = KldBins::new(self.params.kld_bin_m, self.params.kld_bin_rad);
        let mut mass: HashMap<(i64, i64, i64), f64> = HashMap::new();
        for p in members() {
            *mass.entry(bins.key(p.pose)).or_default() += p.weight;
        }
        let Some(heaviest) = mass
            .iter()
            .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(a.0)))
            .map(|(k, _)| *k)
        else {
            return (Pose2::default(), [[0.0; 3]; 3], 0.0);
        };
        let (mut mean, _, _) = weighted_moments(members().filter(|p| bins.key(p.pose) == heaviest));
        let mut result = (mean, [[0.0; 3]; 3], 0.0);
        for _ in 0..3 {
            result = weighted_moments(members().filter(|p| self.near(p.pose, mean)));
            mean = result.0;
        }
        result
    }
}

/// Weighted mean (circular in θ), covariance and total weight.
fn weighted_moments<'a>(
    particles: impl Iterator<Item = &'a Particle> + Clone,
) -> (Pose2, [[f64; 3]; 3], f64) {
    let (mut w, mut x, mut y, mut c, mut s) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for p in particles.clone() {
        w += p.weight;
        x += p.weight * p.pose.x_m;
        y += p.weight * p.pose.y_m;
        c += p.weight * p.pose.theta_rad.cos();
        s += p.weight * p.pose.theta_rad.sin();
    }
    if w.is_nan() || w <= 0.0 {
        return (Pose2::default(), [[0.0; 3]; 3], 0.0);
    }
    let mean = Pose2 {
        x_m: x / w,
        y_m: y / w,
        theta_rad: s.atan2(c),
    };
    let mut cov = [[0.0; 3]; 3];
    for p in particles {
        let d = [
            p.pose.x_m - mean.x_m,
            p.pose.y_m - mean.y_m,
            wrap_angle(p.pose.theta_rad - mean.theta_rad),
        ];
        for (i, row) in cov.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v += p.weight * d[i] * d[j] / w;
            }
        }
    }
    (mean, cov, w)
}

fn jitter<R: Rng + ?Sized>(
    rng: &mut R,
    pose: Pose2,
    sigma_xy_m: f64,
    sigma_theta_rad: f64,
) -> Pose2 {
    let mut n = || -> f64 { StandardNormal.sample(rng) };
    Pose2 {
        x_m: pose.x_m + n() * sigma_xy_m,
        y_m: pose.y_m + n() * sigma_xy_m,
        theta_rad: wrap_angle(pose.theta_rad + n() * sigma_theta_rad),
    }
}
