//! Dead reckoning from the seed's single-channel wheel encoders.
//!
//! The encoders count edges but cannot tell the direction (DESIGN.md §2:
//! "single-channel: the direction is not sensed"), so each wheel's travel
//! takes the sign of the speed last commanded to it. The pose update is the
//! seed's unicycle model (DESIGN.md §3.1) with the heading taken at the
//! middle of the step, which is exact for arcs of constant curvature.

use crate::robot::{EncoderTicks, Pose2};

#[derive(Debug, Clone)]
pub struct WheelOdometry {
    pub metres_per_tick: f64,
    pub wheel_base_m: f64,
    /// The direction each wheel last turned: a wheel commanded to stop
    /// coasts on the way it was going.
    direction: (f64, f64),
    pose: Pose2,
    last: Option<EncoderTicks>,
    distance_m: f64,
}

impl WheelOdometry {
    /// `ticks_per_wheel_rev` 1536 and `wheel_diameter_m` 0.145 give 0.297 mm a tick (DESIGN.md §2).
    pub fn new(
        start: Pose2,
        wheel_diameter_m: f64,
        ticks_per_wheel_rev: u32,
        wheel_base_m: f64,
    ) -> WheelOdometry {
        WheelOdometry {
            metres_per_tick: std::f64::consts::PI * wheel_diameter_m
                / f64::from(ticks_per_wheel_rev.max(1)),
            wheel_base_m,
            direction: (1.0, 1.0),
            pose: start,
            last: None,
            distance_m: 0.0,
        }
    }

    /// Fold in new cumulative counts; `left_mps`/`right_mps` are the wheel
    /// speeds commanded since the last update (only their signs are used).
    pub fn update(&mut self, ticks: EncoderTicks, left_mps: f64, right_mps: f64) -> Pose2 {
        if left_mps != 0.0 {
            self.direction.0 = left_mps.signum();
        }
        if right_mps != 0.0 {
            self.direction.1 = right_mps.signum();
        }
        let Some(last) = self.last.replace(ticks) else {
            return self.pose;
        };
        let per_tick = self.metres_per_tick;
        let dl = ticks.left.saturating_sub(last.left) as f64 * per_tick * self.direction.0;
        let dr = ticks.right.saturating_sub(last.right) as f64 * per_tick * self.direction.1;
        let ds = (dl + dr) / 2.0;
        let dtheta = (dr - dl) / self.wheel_base_m;
        let mid = self.pose.theta_rad + dtheta / 2.0;
        self.pose.x_m += ds * mid.cos();
        self.pose.y_m += ds * mid.sin();
        self.pose.theta_rad = wrap_angle(self.pose.theta_rad + dtheta);
        self.distance_m += ds.abs();
        self.pose
    }

    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Distance travelled along the path, metres.
    pub fn distance_m(&self) -> f64 {
        self.distance_m
    }

    /// Replace the estimate (e.g. when a localizer corrects it).
    pub fn reset_to(&mut self, pose: Pose2) {
        self.pose = pose;
    }
}

/// The reversal interlock the direction-blind encoders need. The Arduino's
/// speed loop and [`WheelOdometry`] take the commanded sign as a wheel's
/// direction, so reversing a wheel that still turns the old way makes its
/// PID push the wrong way and the odometry count the wrong way (a spin
/// followed by a creep cost tens of degrees of heading). A wheel is held
/// at zero until its encoder stops, and only then driven the other way.
/// "Stopped" is two readings in a row without a count, and no count for
/// the robot's encoder lag ([`crate::robot::Robot::encoder_lag_s`]): on
/// hardware a reading can be a repeat of the last (a board reply lost or
/// late), and a wheel judged stopped on repeats would be reversed still
/// turning.
#[derive(Debug, Clone)]
pub struct ReversalInterlock {
    direction: (f64, f64),
    moving: (bool, bool),
    still_readings: (u8, u8),
    /// When each wheel last counted, seconds.
    counted_at_s: (f64, f64),
    last: Option<EncoderTicks>,
}

impl Default for ReversalInterlock {
    fn default() -> Self {
        ReversalInterlock {
            direction: (1.0, 1.0),
            moving: (false, false),
            still_readings: (2, 2),
            counted_at_s: (f64::NEG_INFINITY, f64::NEG_INFINITY),
            last: None,
        }
    }
}

impl ReversalInterlock {
    /// Note which wheels counted since the last reading, taken at `now_s`
    /// with counts up to `lag_s` old.
    pub fn observe(&mut self, ticks: EncoderTicks, now_s: f64, lag_s: f64) {
        if let Some(last) = self.last.replace(ticks) {
            let still = |n: u8, same: bool| if same { n.saturating_add(1) } else { 0 };
            self.still_readings = (
                still(self.still_readings.0, ticks.left == last.left),
                still(self.still_readings.1, ticks.right == last.right),
            );
            if ticks.left != last.left {
                self.counted_at_s.0 = now_s;
            }
            if ticks.right != last.right {
                self.counted_at_s.1 = now_s;
            }
            let moving = |n: u8, at_s: f64| n < 2 || now_s - at_s < lag_s;
            self.moving = (
                moving(self.still_readings.0, self.counted_at_s.0),
                moving(self.still_readings.1, self.counted_at_s.1),
            );
        }
    }

    /// The wheel speeds to command for the wanted ones: both held at zero
    /// while either would reverse still turning. Holding both, not just the
    /// reversing one, stops the robot where it is, so it then turns about
    /// its centre instead of pivoting on one wheel off the path.
    pub fn command(&mut self, left_mps: f64, right_mps: f64) -> (f64, f64) {
        let reverses = |cmd: f64, dir: f64, moving: bool| moving && cmd * dir < 0.0;
        let (left, right) = if reverses(left_mps, self.direction.0, self.moving.0)
            || reverses(right_mps, self.direction.1, self.moving.1)
        {
            (0.0, 0.0)
        } else {
            (left_mps, right_mps)
        };
        if left != 0.0 {
            self.direction.0 = left.signum();
        }
        if right != 0.0 {
            self.direction.1 = right.signum();
        }
        (left, right)
    }
}

/// An angle in (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let w = a - t * (a / t).round();
    if w <= -std::f64::consts::PI { w + t } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_and_turn_in_place() {
        let mut o = WheelOdometry::new(Pose2::default(), 0.145, 1536, 0.29);
        o.update(EncoderTicks { left: 0, right: 0 }, 1.0, 1.0);
        // One wheel revolution each: π·0.145 m straight ahead.
        let p = o.update(
            EncoderTicks {
                left: 1536,
                right: 1536,
            },
            1.0,
            1.0,
        );
        assert!((p.x_m - std::f64::consts::PI * 0.145).abs() < 1e-12 && p.y_m.abs() < 1e-12);
        // Counts only go up; the commanded signs make it a turn on the spot.
        let quarter = 0.29 * std::f64::consts::FRAC_PI_4 / o.metres_per_tick;
        let n = quarter.round() as u64;
        let p = o.update(
            EncoderTicks {
                left: 1536 + n,
                right: 1536 + n,
            },
            -1.0,
            1.0,
        );
        assert!(
            (p.theta_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-3,
            "{}",
            p.theta_rad
        );
        assert!((p.x_m - std::f64::consts::PI * 0.145).abs() < 1e-9);
    }

    #[test]
    fn the_interlock_holds_a_wheel_that_would_reverse_until_it_stops() {
        let ticks = |l, r| EncoderTicks { left: l, right: r };
        let mut lock = ReversalInterlock::default();
        lock.observe(ticks(0, 0), 0.0, 0.0);
        assert_eq!(lock.command(-0.1, 0.1), (-0.1, 0.1), "at rest: any way");
        lock.observe(ticks(5, 5), 0.02, 0.0);
        // Spinning, then asked to creep: the left wheel would reverse while
        // still turning, so both wait.
        assert_eq!(lock.command(0.5, 0.5), (0.0, 0.0));
        lock.observe(ticks(7, 9), 0.04, 0.0);
        assert_eq!(lock.command(0.5, 0.5), (0.0, 0.0), "still coasting");
        lock.observe(ticks(7, 9), 0.06, 0.0);
        // One reading without a count may be a repeat (a late board reply).
        assert_eq!(lock.command(0.5, 0.5), (0.0, 0.0), "one still reading");
        lock.observe(ticks(7, 9), 0.08, 0.0);
        assert_eq!(lock.command(0.5, 0.5), (0.5, 0.5), "stopped: go");
        lock.observe(ticks(9, 11), 0.10, 0.0);
        // The same way round, faster or slower, needs no stop.
        assert_eq!(lock.command(0.2, 0.3), (0.2, 0.3));
        assert_eq!(lock.command(0.0, 0.0), (0.0, 0.0));
    }

    #[test]
    fn over_a_lagging_link_the_interlock_waits_out_the_lag() {
        let ticks = |l, r| EncoderTicks { left: l, right: r };
        let mut lock = ReversalInterlock::default();
        lock.observe(ticks(0, 0), 0.0, 0.15);
        lock.observe(ticks(5, 5), 0.02, 0.15);
        assert_eq!(lock.command(-0.5, 0.5), (0.0, 0.0));
        // Two repeats, as two late board replies give: not yet stopped.
        lock.observe(ticks(5, 5), 0.04, 0.15);
        lock.observe(ticks(5, 5), 0.06, 0.15);
        assert_eq!(lock.command(-0.5, 0.5), (0.0, 0.0), "within the lag");
        lock.observe(ticks(5, 5), 0.18, 0.15);
        assert_eq!(lock.command(-0.5, 0.5), (-0.5, 0.5), "stopped: go");
    }

    #[test]
    fn wrap_angle_stays_in_range() {
        for a in [
            -10.0,
            -3.2,
            0.0,
            3.2,
            10.0,
            std::f64::consts::PI,
            -std::f64::consts::PI,
        ] {
            let w = wrap_angle(a);
            assert!(w > -std::f64::consts::PI - 1e-12 && w <= std::f64::consts::PI + 1e-12);
            assert!(
                ((w - a) / std::f64::consts::TAU).fract().abs() < 1e-9
                    || ((w - a) / std::f64::consts::TAU).fract().abs() > 1.0 - 1e-9
            );
        }
    }
}
