//! The odometry motion model (Thrun, Burgard, Fox, *Probabilistic Robotics*,
//! 2005, table 5.6 `sample_motion_model_odometry`): the motion between two
//! odometry poses is split into a turn, a straight move and a second turn;
//! each is perturbed with noise that grows with the rotation and the
//! translation, and the perturbed motion is applied to a particle.
//!
//! The noise is a standard deviation, as ROS AMCL's `diff` model takes it
//! (σ = sqrt(α·δ² + …)), not the book's variance form, so the α's carry
//! AMCL's meaning and defaults.

use super::odometry::wrap_angle;
use crate::robot::Pose2;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryMotionModel {
    /// Rotation noise from rotation. AMCL `odom_alpha1` default 0.2.
    pub alpha1: f64,
    /// Rotation noise from translation. AMCL `odom_alpha2` default 0.2.
    pub alpha2: f64,
    /// Translation noise from translation. AMCL `odom_alpha3` default 0.2.
    pub alpha3: f64,
    /// Translation noise from rotation. AMCL `odom_alpha4` default 0.2.
    pub alpha4: f64,
    /// Below this translation the first turn is taken as zero: atan2 of a
    /// tiny move is noise, and a turn on the spot has no heading of motion.
    /// AMCL uses 0.01 m.
    pub min_translation_m: f64,
}

impl Default for OdometryMotionModel {
    fn default() -> Self {
        OdometryMotionModel {
            alpha1: 0.2,
            alpha2: 0.2,
            alpha3: 0.2,
            alpha4: 0.2,
            min_translation_m: 0.01,
        }
    }
}

/// The motion between two odometry poses as turn, move, turn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryDelta {
    pub rot1_rad: f64,
    pub trans_m: f64,
    pub rot2_rad: f64,
}

impl OdometryMotionModel {
    /// Decompose the odometry motion `from → to`.
    pub fn delta(&self, from: Pose2, to: Pose2) -> OdometryDelta {
        let (dx, dy) = (to.x_m - from.x_m, to.y_m - from.y_m);
        let trans_m = dx.hypot(dy);
        let mut rot1_rad = if trans_m < self.min_translation_m {
            0.0
        } else {
            wrap_angle(dy.atan2(dx) - from.theta_rad)
        };
        let mut trans = trans_m;
        // Driving backwards: a turn of ~π plus a forward move is the same
        // motion as a small turn and a negative move; the small turn keeps
        // the rotation noise honest (AMCL does the same).
        if rot1_rad.abs() > std::f64::consts::FRAC_PI_2 {
            rot1_rad = wrap_angle(rot1_rad + std::f64::consts::PI);
            trans = -trans;
        }
        let rot2_rad = wrap_angle(to.theta_rad - from.theta_rad - rot1_rad);
        OdometryDelta {
            rot1_rad,
            trans_m: trans,
            rot2_rad,
        }
    }

    /// Move `pose` by `delta` with sampled noise.
    pub fn sample<R: Rng + ?Sized>(
        &self,
        pose: Pose2,
        delta: &OdometryDelta,
        rng: &mut R,
    ) -> Pose2 {
        let (r1, t, r2) = (delta.rot1_rad, delta.trans_m, delta.rot2_rad);
        let (r1sq, tsq, r2sq) = (r1 * r1, t * t, r2 * r2);
        let mut normal = |sd: f64| -> f64 {
            let z: f64 = StandardNormal.sample(rng);
            z * sd
        };
        let r1_hat = r1 - normal((self.alpha1 * r1sq + self.alpha2 * tsq).sqrt());
        let t_hat = t - normal((self.alpha3 * tsq + self.alpha4 * (r1sq + r2sq)).sqrt());
        let r2_hat = r2 - normal((self.alpha1 * r2sq + self.alpha2 * tsq).sqrt());
        let heading = pose.theta_rad + r1_hat;
        Pose2 {
            x_m: pose.x_m + t_hat * heading.cos(),
            y_m: pose.y_m + t_hat * heading.sin(),
            theta_rad: wrap_angle(heading + r2_hat),
        }
    }

    /// Move `pose` by `delta` without noise (the model's mean, to first order).
    pub fn apply(pose: Pose2, delta: &OdometryDelta) -> Pose2 {
        let heading = pose.theta_rad + delta.rot1_rad;
        Pose2 {
            x_m: pose.x_m + delta.trans_m * heading.cos(),
            y_m: pose.y_m + delta.trans_m * heading.sin(),
            theta_rad: wrap_angle(heading + delta.rot2_rad),
        }
    }
}
