//! Pure pursuit (Coulter, "Implementation of the Pure Pursuit Path Tracking
//! Algorithm", CMU-RI-TR-92-01, 1992): steer along the circular arc that
//! joins the robot to the point a fixed distance ahead of it on the path.
//! Not the seed's follower (that is the LQR, `follower.rs`); the second
//! implementation of the follower slot. Plain data in, wheel speeds out.
//!
//! - The robot's place on the path is its projection onto the polyline,
//!   searched forward from the last one (a path that doubles back is not
//!   skipped).
//! - The goal point lies `lookahead_m` further along the path (the last
//!   point near the end); κ = 2·sin α / d, α its bearing, d its distance.
//! - Facing more than `turn_in_place_rad` away from it, the robot turns on
//!   the spot first (a forward-only robot would otherwise swing wide).
//! - Speeds: the faster wheel at most `max_wheel_speed_mps`, the turn rate
//!   at most `max_turn_rate_rad_s`, slowing into sharp corners and the end
//!   as the LQR follower does, but never below `min_approach_mps` while
//!   driving, so the last centimetres are driven, not crept.
//! - Done within `waypoint_threshold_m` of the last point, or within twice
//!   that once the last point is behind the robot.

use super::follower::{FollowerCommand, FollowerParams, cross_track_error_m};
use super::kinematics::wrap_angle_rad;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PurePursuitParams {
    /// Distance to the goal point along the path. Not in the seed: about
    /// a third of a second at the 3 km/h cap, five footprint-widths short
    /// of the 1.5 m lane spacing; shorter oscillates at the wheel PIDs'
    /// lag, longer cuts the spline's corners.
    pub lookahead_m: f64,
    /// Bearing to the goal point beyond which the robot turns in place.
    pub turn_in_place_rad: f64,
    /// The slowest the robot drives forward (0.5 km/h: below it the seed's
    /// wheel PIDs struggle, thesis §9).
    pub min_approach_mps: f64,
    /// How fast the speed limit falls toward a corner or the end, per
    /// metre left (1/s).
    pub slowdown_per_s: f64,
    /// The rest as the LQR follower has them (threshold, caps, base, corners).
    pub common: FollowerParams,
}

impl PurePursuitParams {
    pub fn new(common: FollowerParams) -> PurePursuitParams {
        PurePursuitParams {
            lookahead_m: 0.25,
            turn_in_place_rad: 25f64.to_radians(),
            min_approach_mps: 0.5 / 3.6,
            slowdown_per_s: 1.5,
            common,
        }
    }
}

#[derive(Debug, Clone)]
pub struct PurePursuit {
    path: Vec<(f64, f64)>,
    /// Arc length from the start to each path point.
    s_m: Vec<f64>,
    /// Arc length from each point to the next sharp corner (∞ when none).
    to_corner_m: Vec<f64>,
    params: PurePursuitParams,
    /// The segment the robot was last projected onto.
    segment: usize,
    done: bool,
}

impl PurePursuit {
    /// Fails on a non-finite path point or a non-positive parameter.
    pub fn new(path: Vec<(f64, f64)>, params: PurePursuitParams) -> Result<PurePursuit, String> {
        params.common.check().map_err(|e| e.to_string())?;
        let positive = [
            ("lookahead_m", params.lookahead_m),
            ("turn_in_place_rad", params.turn_in_place_rad),
            ("min_approach_mps", params.min_approach_mps),
            ("slowdown_per_s", params.slowdown_per_s),
        ];
        if let Some((name, _)) = positive.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
            return Err(format!("pure pursuit: `{name}` must be above zero"));
        }
        if let Some(i) = path
            .iter()
            .position(|(x, y)| !(x.is_finite() && y.is_finite()))
        {
            return Err(format!("path point {i} is not a finite coordinate"));
        }
        let mut s_m = vec![0.0; path.len()];
        for i in 1..path.len() {
            s_m[i] = s_m[i - 1] + distance(path[i - 1], path[i]);
        }
        let sharp = params.common.corner_angle_deg.to_radians();
        let mut to_corner_m = vec![f64::INFINITY; path.len()];
        for i in (0..path.len().saturating_sub(1)).rev() {
            let corner = i > 0 && {
                let (a, b, c) = (path[i - 1], path[i], path[i + 1]);
                let turn = (c.1 - b.1).atan2(c.0 - b.0) - (b.1 - a.1).atan2(b.0 - a.0);
                distance(a, b) > 1e-9 && distance(b, c) > 1e-9 && wrap_angle_rad(turn).abs() > sharp
            };
            to_corner_m[i] = if corner {
                0.0
            } else {
                to_corner_m[i + 1] + distance(path[i], path[i + 1])
            };
        }
        Ok(PurePursuit {
            done: path.len() < 2,
            path,
            s_m,
            to_corner_m,
            params,
            segment: 0,
        })
    }

    pub fn path(&self) -> &[(f64, f64)] {
        &self.path
    }

    /// The index of the path point the robot is heading for.
    pub fn target_index(&self) -> usize {
        (self.segment + 1).min(self.path.len().saturating_sub(1))
    }

    /// One control period: the wheel speeds for the robot at this pose.
    pub fn update(&mut self, x_m: f64, y_m: f64, theta_rad: f64, dt_s: f64) -> FollowerCommand {
        if !(x_m.is_finite() && y_m.is_finite() && theta_rad.is_finite() && dt_s.is_finite()) {
            return self.command(0.0, 0.0, f64::NAN);
        }
        let xte = cross_track_error_m(&self.path, x_m, y_m);
        let Some(&end) = self.path.last() else {
            self.done = true;
            return self.command(0.0, 0.0, 0.0);
        };
        let p = self.params;
        let to_end = distance((x_m, y_m), end);
        let (sin, cos) = theta_rad.sin_cos();
        let local = |q: (f64, f64)| {
            let (dx, dy) = (q.0 - x_m, q.1 - y_m);
            (cos * dx + sin * dy, -sin * dx + cos * dy)
        };
        let end_behind = local(end).0 <= 0.0;
        let threshold = p.common.waypoint_threshold_m;
        if self.done
            || to_end <= threshold
            || (end_behind && to_end <= 2.0 * threshold && self.segment + 2 >= self.path.len())
        {
            self.done = true;
            return self.command(0.0, 0.0, xte);
        }
        let s_here = self.project(x_m, y_m);
        let goal = self.point_at(s_here + p.lookahead_m);
        let (gx, gy) = local(goal);
        let alpha = gy.atan2(gx);
        let half_base = p.common.wheel_base_m / 2.0;
        if alpha.abs() > p.turn_in_place_rad {
            let omega = p
                .common
                .max_turn_rate_rad_s
                .min(p.common.max_wheel_speed_mps / half_base);
            return self.command(0.0, omega * alpha.signum(), xte);
        }
        let d = gx.hypot(gy).max(1e-6);
        let kappa = 2.0 * alpha.sin() / d;
        let remaining = self.s_m[self.s_m.len() - 1] - s_here;
        let to_corner = self.to_corner_m[self.segment + 1] + (self.s_m[self.segment + 1] - s_here);
        let limit = p
            .common
            .max_wheel_speed_mps
            .min(p.slowdown_per_s * remaining.max(to_end))
            .min(p.common.corner_speed_mps + p.slowdown_per_s * to_corner)
            .max(p.min_approach_mps);
        let mut v = limit / (1.0 + kappa.abs() * half_base);
        if (v * kappa).abs() > p.common.max_turn_rate_rad_s {
            v = p.common.max_turn_rate_rad_s / kappa.abs();
        }
        self.command(v, v * kappa, xte)
    }

    /// Arc length of the robot's projection onto the path, searching
    /// forward from the last segment (a few metres at most).
    fn project(&mut self, x: f64, y: f64) -> f64 {
        let mut best = (f64::INFINITY, self.segment, self.s_m[self.segment]);
        let last = self.path.len() - 1;
        let mut i = self.segment;
        while i < last && self.s_m[i] - self.s_m[self.segment] < 2.0 {
            let (a, b) = (self.path[i], self.path[i + 1]);
            let (abx, aby) = (b.0 - a.0, b.1 - a.1);
            let len2 = abx * abx + aby * aby;
            let t = if len2 > 0.0 {
                (((x - a.0) * abx + (y - a.1) * aby) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = distance((x, y), (a.0 + t * abx, a.1 + t * aby));
            if d < best.0 {
                best = (d, i, self.s_m[i] + t * len2.sqrt());
            }
            i += 1;
        }
        self.segment = best.1;
        best.2
    }

    /// The path point at arc length `s` (clamped to the path).
    fn point_at(&self, s: f64) -> (f64, f64) {
        let last = self.path.len() - 1;
        let mut i = self.segment;
        while i < last && self.s_m[i + 1] < s {
            i += 1;
        }
        if i >= last {
            return self.path[last];
        }
        let (a, b) = (self.path[i], self.path[i + 1]);
        let len = self.s_m[i + 1] - self.s_m[i];
        let t = if len > 0.0 {
            ((s - self.s_m[i]) / len).clamp(0.0, 1.0)
        } else {
            1.0
        };
        (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
    }

    fn command(&self, v_mps: f64, omega_rad_s: f64, xte: f64) -> FollowerCommand {
        FollowerCommand::new(
            (v_mps, omega_rad_s),
            self.params.common.wheel_base_m,
            self.target_index(),
            self.done,
            xte,
        )
    }
}

fn distance(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0).hypot(a.1 - b.1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::kinematics::unicycle_step;

    /// Drive an ideal unicycle with the follower until done.
    fn drive(path: Vec<(f64, f64)>, start: (f64, f64, f64)) -> (f64, (f64, f64, f64), usize) {
        let mut f = PurePursuit::new(path, PurePursuitParams::new(FollowerParams::default()))
            .expect("valid");
        let (mut pose, mut worst) = (start, 0.0f64);
        for step in 0..20_000 {
            let c = f.update(pose.0, pose.1, pose.2, 0.02);
            if c.done {
                return (worst, pose, step);
            }
            worst = worst.max(c.cross_track_error_m);
            let fastest = c.left_mps.abs().max(c.right_mps.abs());
            assert!(fastest <= 3.0 / 3.6 + 1e-9, "wheel cap: {fastest}");
            pose = unicycle_step(pose, c.v_mps, c.omega_rad_s, 0.02);
        }
        panic!("never arrived; at {pose:?}");
    }

    #[test]
    fn follows_a_straight_line_and_stops_at_its_end() {
        let path: Vec<_> = (0..=30).map(|i| (0.1 * f64::from(i), 0.0)).collect();
        let (worst, end, _) = drive(path, (0.0, 0.1, 0.0));
        assert!(worst < 0.11, "cross-track {worst}");
        assert!((end.0 - 3.0).hypot(end.1) <= 0.1, "stopped at {end:?}");
    }

    #[test]
    fn turns_in_place_when_the_path_is_behind() {
        let path = vec![(0.0, 0.0), (-1.0, 0.0)];
        let mut f =
            PurePursuit::new(path, PurePursuitParams::new(FollowerParams::default())).unwrap();
        let c = f.update(0.0, 0.0, 0.0, 0.02);
        assert_eq!(c.v_mps, 0.0);
        assert!(c.omega_rad_s.abs() > 0.5);
    }

    #[test]
    fn takes_a_right_angle_within_a_lookahead() {
        let mut path: Vec<_> = (0..=20).map(|i| (0.1 * f64::from(i), 0.0)).collect();
        path.extend((1..=20).map(|i| (2.0, 0.1 * f64::from(i))));
        let (worst, end, _) = drive(path, (0.0, 0.0, 0.0));
        assert!(worst < 0.25, "cross-track {worst}");
        assert!(
            (end.0 - 2.0).hypot(end.1 - 2.0) <= 0.1,
            "stopped at {end:?}"
        );
    }

    #[test]
    fn bad_input_is_refused_not_followed() {
        let p = PurePursuitParams::new(FollowerParams::default());
        assert!(PurePursuit::new(vec![(0.0, f64::NAN)], p).is_err());
        let mut f = PurePursuit::new(vec![(0.0, 0.0), (1.0, 0.0)], p).unwrap();
        let c = f.update(f64::NAN, 0.0, 0.0, 0.02);
        assert_eq!((c.left_mps, c.right_mps), (0.0, 0.0));
    }
}
