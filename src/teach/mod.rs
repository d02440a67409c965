//! Teach and repeat: a person drives the robot once (`rover teach`), marks
//! waypoints, named places, sensor reads and waits on the way, and the
//! session becomes a mission that repeats the route.
//!
//! Pure parts only; `cmd::teach` owns the terminal, the robot and the files:
//! - [`session`]: what a teach session holds (marks, the taught path), as
//!   the recovery file stores it;
//! - [`teleop`]: keys to body and wheel speeds;
//! - [`writer`]: the session as mission text;
//! - [`places_edit`]: a new place added to a places file's text, keeping
//!   its comments and layout.

pub mod places_edit;
pub mod session;
pub mod teleop;
pub mod writer;

pub use session::{Mark, MarkKind, PathPoint, ReadTarget, Session};
pub use teleop::Teleop;
