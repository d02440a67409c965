//! From a lidar scan to the points a localizer weighs: the lidar mount
//! transform (DESIGN.md §3.3: 0.15 m ahead of the robot's centre), the
//! readings that say nothing (below 20 mm, 0 and NaN are error codes; past
//! the URG's 4.095 m there is no return), and beam subsampling (AMCL's
//! `laser_max_beams`: evenly spaced beams, since neighbours say nearly the
//! same and the likelihood model treats them as independent).

use super::beam_check::Ray;
use crate::profile::RobotProfile;
use crate::robot::LaserScan;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamSelector {
    /// The lidar sits this far ahead of the robot's centre (DESIGN.md §2: 0.15 m).
    pub mount_forward_m: f64,
    /// URG-04LX minimum range, 20 mm.
    pub min_range_m: f64,
    /// Readings past this are "no return". The seed dropped them past 3.5 m
    /// (DESIGN.md §2: beyond that they come back too short); rover keeps
    /// them to the URG's 4.095 m and the filter weighs those past 3.5 m
    /// with a wider σ (`ParticleFilterParams::far_sigma_hit_m`): in the
    /// middle of the seed room only far walls are in view.
    pub max_range_m: f64,
}

impl BeamSelector {
    pub fn from_profile(profile: &RobotProfile) -> BeamSelector {
        BeamSelector {
            mount_forward_m: profile.lidar.mount_forward_m,
            min_range_m: profile.lidar.min_range_m,
            max_range_m: profile.lidar.max_range_m,
        }
    }

    /// Every usable reading as a point in the robot frame, metres.
    /// NaN, infinite, zero and out-of-range readings are skipped.
    pub fn points(&self, scan: &LaserScan) -> Vec<(f64, f64)> {
        self.classified(scan).filter_map(|ray| ray.end()).collect()
    }

    /// Every beam with what it says, for [`super::beam_check`]: a usable
    /// reading, or `None` for a 0 (no echo) or a reading past the reliable
    /// range (a wall farther than that). Other error codes and NaN say
    /// nothing and are skipped.
    pub fn rays(&self, scan: &LaserScan) -> Vec<Ray> {
        self.classified(scan).collect()
    }

    /// The beams of `scan` that say something, for [`Self::points`] and
    /// [`Self::rays`]: nothing at all when the scan's angles are not finite.
    fn classified<'a>(&'a self, scan: &'a LaserScan) -> impl Iterator<Item = Ray> + 'a {
        let angles_ok = scan.angle_min_rad.is_finite() && scan.angle_step_rad.is_finite();
        scan.ranges_m
            .iter()
            .enumerate()
            .filter(move |_| angles_ok)
            .filter_map(move |(i, &r)| {
                let r = f64::from(r);
                let range_m = if r >= self.min_range_m && r <= self.max_range_m {
                    Some(r)
                } else if r == 0.0 || r > self.max_range_m {
                    None
                } else {
                    return None;
                };
                Some(Ray {
                    origin: (self.mount_forward_m, 0.0),
                    angle_rad: scan.angle_min_rad + i as f64 * scan.angle_step_rad,
                    range_m,
                })
            })
    }

    /// The smallest reading (any range up to the sensor's maximum) within
    /// `half_angle_rad` of straight ahead, measured from the robot's
    /// centre; `None` when that cone holds no return.
    pub fn front_clearance_m(&self, scan: &LaserScan, half_angle_rad: f64) -> Option<f64> {
        if !(scan.angle_min_rad.is_finite() && scan.angle_step_rad.is_finite()) {
            return None;
        }
        scan.ranges_m
            .iter()
            .enumerate()
            .filter_map(|(i, &r)| {
                let r = f64::from(r);
                let a = scan.angle_min_rad + i as f64 * scan.angle_step_rad;
                (r >= self.min_range_m && r.is_finite() && a.abs() <= half_angle_rad)
                    .then(|| (self.mount_forward_m + r * a.cos()).hypot(r * a.sin()))
            })
            .min_by(f64::total_cmp)
    }
}

/// At most `max` points, evenly spaced through `points` (all of them when
/// there are fewer).
pub fn subsample<T: Copy>(points: &[T], max: usize) -> Vec<T> {
    if points.len() <= max {
        return points.to_vec();
    }
    if max == 0 {
        return Vec::new();
    }
    let step = points.len() as f64 / max as f64;
    (0..max)
        .map(|i| points[((i as f64 + 0.5) * step) as usize % points.len()])
        .collect()
}
