//! A beam model for telling look-alike places apart. The likelihood field
//! the filter weighs by only asks whether each point lies near some wall;
//! along a straight wall many places pass that test. Casting each beam
//! through the map from a hypothesis also asks what the field ignores:
//! whether the beam went *through* a mapped wall, and whether a wall the
//! map puts within range gave no return. Those are what separate a corner
//! from its mirror image.

use crate::map::OccupancyGrid;
use crate::robot::Pose2;

/// What a return short of the cast wall earns: the map may lack the thing
/// it hit (a cart, a person), so it says little against the place. 0.75
/// let one look-alike in 300 plant runs be taken for the truth.
const SHORT_CREDIT: f64 = 0.5;

/// One beam in the robot frame: where it starts, its direction, and what
/// it saw: `Some(range)` within the range the check casts to, `None` for
/// nothing within it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: (f64, f64),
    pub angle_rad: f64,
    pub range_m: Option<f64>,
}

impl Ray {
    /// Where the return is (same frame as `origin`), if there was one.
    pub fn end(&self) -> Option<(f64, f64)> {
        let r = self.range_m?;
        let (s, c) = self.angle_rad.sin_cos();
        Some((self.origin.0 + r * c, self.origin.1 + r * s))
    }
}

/// The map as blocked / open cells, for casting.
pub struct BeamCheck {
    width: usize,
    height: usize,
    resolution_m: f64,
    origin: (f64, f64),
    /// Occupied, unknown: a beam stops there.
    blocked: Vec<bool>,
    /// Beams reach this far (localization casts to the URG's 4.095 m).
    max_range_m: f64,
    /// A return within this of the cast range agrees.
    tolerance_m: f64,
}

impl BeamCheck {
    pub fn new(map: &OccupancyGrid, max_range_m: f64, tolerance_m: f64) -> BeamCheck {
        let blocked = (0..map.width * map.height)
            .map(|i| !map.is_free(i % map.width, i / map.width))
            .collect();
        BeamCheck {
            width: map.width,
            height: map.height,
            resolution_m: map.resolution_m,
            // Maps from ROS bundles carry a yaw; rover's are axis-aligned
            // (`map_server` ignores the yaw too).
            origin: (map.origin_x_m, map.origin_y_m),
            blocked,
            max_range_m,
            tolerance_m,
        }
    }

    fn is_blocked(&self, x_m: f64, y_m: f64) -> bool {
        let cx = ((x_m - self.origin.0) / self.resolution_m).floor();
        let cy = ((y_m - self.origin.1) / self.resolution_m).floor();
        if !(cx >= 0.0 && cy >= 0.0 && cx < self.width as f64 && cy < self.height as f64) {
            return true;
        }
        self.blocked[cy as usize * self.width + cx as usize]
    }

    /// The range at which a beam from `(x, y)` along `angle_rad` meets a
    /// blocked cell, stepping half a cell; `None` past `limit_m`.
    pub fn cast(&self, x_m: f64, y_m: f64, angle_rad: f64, limit_m: f64) -> Option<f64> {
        let step = self.resolution_m / 2.0;
        let (s, c) = angle_rad.sin_cos();
        let mut t = 0.0;
        while t <= limit_m {
            if self.is_blocked(x_m + c * t, y_m + s * t) {
                return Some(t);
            }
            t += step;
        }
        None
    }

    /// The share of `rays` (robot frame) that agree with the map seen from
    /// `pose`: a return where the cast meets a wall, or none where the cast
    /// meets nothing within range. A return short of the wall (something
    /// the map lacks) earns `SHORT_CREDIT`.
    pub fn agreement(&self, pose: Pose2, rays: &[Ray]) -> f64 {
        if rays.is_empty() {
            return 0.0;
        }
        let (s, c) = pose.theta_rad.sin_cos();
        let limit = self.max_range_m + self.tolerance_m;
        let mut score = 0.0;
        for r in rays {
            let (ox, oy) = (
                pose.x_m + c * r.origin.0 - s * r.origin.1,
                pose.y_m + s * r.origin.0 + c * r.origin.1,
            );
            if self.is_blocked(ox, oy) {
                continue;
            }
            let cast = self.cast(ox, oy, pose.theta_rad + r.angle_rad, limit);
            score += match (r.range_m, cast) {
                (Some(m), Some(e)) if (m - e).abs() <= self.tolerance_m => 1.0,
                (Some(m), Some(e)) if m < e => SHORT_CREDIT,
                // Farther than the wall: the beam went through it.
                (Some(_), Some(_)) => 0.0,
                (Some(m), None) => {
                    if m >= self.max_range_m - self.tolerance_m {
                        1.0
                    } else {
                        SHORT_CREDIT
                    }
                }
                (None, None) => 1.0,
                (None, Some(e)) if e >= self.max_range_m - self.tolerance_m => 1.0,
                // A wall well within range gave no return.
                (None, Some(_)) => 0.0,
            };
        }
        score / rays.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 m x 2 m room with 0.05 m cells: walls one cell thick all round.
    fn room() -> OccupancyGrid {
        let mut g = OccupancyGrid::filled(82, 42, 0.05, 0);
        for cx in 0..82 {
            g.set(cx, 0, 100);
            g.set(cx, 41, 100);
        }
        for cy in 0..42 {
            g.set(0, cy, 100);
            g.set(81, cy, 100);
        }
        g
    }

    #[test]
    fn casts_stop_at_the_wall_and_not_before() {
        let check = BeamCheck::new(&room(), 3.5, 0.1);
        let e = check.cast(1.0, 1.0, 0.0, 5.0).unwrap();
        // The east wall's cell starts at x = 4.05.
        assert!((e - 3.05).abs() <= 0.03, "{e}");
        assert_eq!(check.cast(1.0, 1.0, 0.0, 2.0), None);
    }

    #[test]
    fn the_true_pose_agrees_and_a_look_alike_does_not() {
        let check = BeamCheck::new(&room(), 3.5, 0.1);
        let truth = Pose2 {
            x_m: 0.5,
            y_m: 1.0,
            theta_rad: 0.0,
        };
        // East: nothing within 3.5 m (the wall is 3.55 m off); west: the
        // wall about 0.45 m off.
        let rays: Vec<Ray> = [0.0, std::f64::consts::PI]
            .iter()
            .map(|&a| Ray {
                origin: (0.0, 0.0),
                angle_rad: a,
                range_m: check.cast(0.5, 1.0, a, 3.5),
            })
            .collect();
        assert_eq!(rays[0].range_m, None);
        assert_eq!(check.agreement(truth, &rays), 1.0);
        // 1.5 m further east the east wall is 2.05 m ahead yet gave no
        // return (0), and the west return falls short of the wall (0.5).
        let shifted = Pose2 { x_m: 2.0, ..truth };
        assert_eq!(check.agreement(shifted, &rays), 0.25);
        // Turned round: the empty beam now meets the west wall at 0.45 m
        // (0), and the 0.45 m return falls short of the east wall (0.5).
        let turned = Pose2 {
            theta_rad: std::f64::consts::PI,
            ..truth
        };
        assert_eq!(check.agreement(turned, &rays), 0.25);
    }
}
