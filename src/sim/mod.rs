//! The built-in simulator: the seed robot (DESIGN.md §2) in a world file's
//! world, behind the [`crate::robot::Robot`] seam, deterministic for a world
//! and a seed and fast enough to run missions far faster than real time.
//!
//! Entry points:
//! - [`Sim::new`] builds one from a [`crate::world::World`], its true layout
//!   [`crate::map::Map`], a [`crate::profile::RobotProfile`] and
//!   [`SimOptions`]; a world it cannot simulate gives a [`SimError`];
//! - the [`crate::robot::Robot`] methods drive it; `advance` steps the
//!   physics; `true_pose` and `collisions` are the ground truth;
//! - [`CameraModel`] is the pinhole the frames are rendered with.
//!
//! One concept per file. The robot: `motor` (PWM duty → rim speed),
//! `encoder` (single-channel edge counting), `wheel` (motor + slack +
//! encoder + slip), `arduino` (the wheel PIDs), `drive` (two wheels and the
//! kinematics). The world: `layout` (solid cells, grid DDA), `solid_box`
//! (rotated boxes), `scene` (both, doors, and the queries the body and
//! sensors make). The sensors: `lidar` (URG-04LX), `camera` (D435, one ray
//! per column), `radio` (BLE), `snapshot` (when a reading falls due).
//! `validate` checks the inputs; `simulator` steps it all.
//!
//! **Invariant:** every random draw comes from the one seeded RNG (split
//! into a stream per part at start); no input panics the simulator.
//!
//! **Invariant:** the robot's footprint never overlaps a solid cell, a
//! blocking box or a closed door: motion that would is not applied.

mod arduino;
mod camera;
mod drive;
mod encoder;
mod error;
mod layout;
mod lidar;
mod motor;
mod options;
mod radio;
mod scene;
mod simulator;
mod snapshot;
mod solid_box;
mod texture;
mod validate;
mod wheel;

pub use camera::{CameraModel, CameraParams, LabelledFrame};
pub use drive::DriveParams;
pub use error::SimError;
pub use lidar::LidarParams;
pub use motor::MotorParams;
pub use options::SimOptions;
pub use radio::RadioParams;
pub use scene::SceneParams;
pub use simulator::Sim;
