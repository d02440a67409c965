//! Control, the seed's design (DESIGN.md §3.1–3.2): wheel speed PIDs, a
//! discrete LQR on the unicycle model, and the path follower around it.
//! Data in, data out: no I/O, no missions.

pub mod follower;
pub mod kinematics;
pub mod lqr;
pub mod pid;
pub mod pure_pursuit;

pub use follower::{
    FollowerCommand, FollowerError, FollowerParams, PathFollower, cross_track_error_m,
};
pub use lqr::{Lqr, LqrError, dlqr, finite_horizon};
pub use pid::{Pid, PidGains};
