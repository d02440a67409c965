//! The `follower` slot: each control period, (pose, path, dt) → (v, ω) and
//! the wheel speeds that give it. A follower is made for one path (it keeps
//! its place on it between periods), by [`new_follower`].
//!
//! - `lqr` (the seed's, DESIGN.md §3.2): [`crate::control::PathFollower`];
//! - `pure-pursuit`: [`crate::control::pure_pursuit::PurePursuit`].

use super::FollowerKind;
use crate::control::pure_pursuit::{PurePursuit, PurePursuitParams};
use crate::control::{FollowerCommand, FollowerParams, PathFollower};
use crate::robot::Pose2;

pub trait Follower {
    /// The command for the robot at `pose`, `dt_s` after the last one.
    fn update(&mut self, pose: Pose2, dt_s: f64) -> FollowerCommand;
    /// The path as given: cross-track errors and indices refer to it.
    fn path(&self) -> &[(f64, f64)];
    /// The index in [`Follower::path`] of the point steered at: what is
    /// left of the path starts there.
    fn target_index(&self) -> usize;
}

/// A follower of `kind` for `path`; `params` are the seed's follower
/// settings for this robot and mission speed, which every kind honours
/// (caps, wheel base, arrival threshold).
pub fn new_follower(
    kind: FollowerKind,
    path: Vec<(f64, f64)>,
    params: FollowerParams,
) -> Result<Box<dyn Follower>, String> {
    Ok(match kind {
        FollowerKind::Lqr => Box::new(PathFollower::new(path, params).map_err(|e| e.to_string())?),
        FollowerKind::PurePursuit => {
            Box::new(PurePursuit::new(path, PurePursuitParams::new(params))?)
        }
    })
}

impl Follower for PathFollower {
    fn update(&mut self, pose: Pose2, dt_s: f64) -> FollowerCommand {
        PathFollower::update(self, pose.x_m, pose.y_m, pose.theta_rad, dt_s)
    }

    fn path(&self) -> &[(f64, f64)] {
        PathFollower::path(self)
    }

    fn target_index(&self) -> usize {
        PathFollower::target_index(self)
    }
}

impl Follower for PurePursuit {
    fn update(&mut self, pose: Pose2, dt_s: f64) -> FollowerCommand {
        PurePursuit::update(self, pose.x_m, pose.y_m, pose.theta_rad, dt_s)
    }

    fn path(&self) -> &[(f64, f64)] {
        PurePursuit::path(self)
    }

    fn target_index(&self) -> usize {
        PurePursuit::target_index(self)
    }
}
