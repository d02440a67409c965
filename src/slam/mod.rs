//! Mapping: log readers, scan preprocessing, ICP, occupancy grids, the pose
//! graph and loop closure. Data in, data out: no I/O outside `log` readers'
//! parse functions (which take text, not paths), no missions.
//!
//! The pipeline reads off the file names:
//! - [`log`]: CARMEN and BreezySLAM logs → [`log::LogScan`]s (sweep + odometry);
//! - [`preprocess`]: a sweep → robot-frame line features with normals and weights;
//! - [`kdtree`]: nearest neighbours for [`icp`] (point-to-point and point-to-line);
//! - [`occupancy`]: log-odds ray casting into an [`crate::map::OccupancyGrid`];
//! - [`loop_closure`]: revisit candidates, correlative search + ICP, acceptance test;
//! - [`consistency`]: closures accepted only when they agree with each other;
//! - [`pose_graph`] (with [`se2`], [`g2o`], [`relations`]): the graph and its optimiser;
//! - [`mapper`]: the orchestrator, [`mapper::Mapper::add_scan`] per scan.

pub mod consistency;
pub mod g2o;
pub mod icp;
pub mod kdtree;
pub mod log;
pub mod loop_closure;
pub mod mapper;
pub mod occupancy;
pub mod pose_graph;
pub mod preprocess;
pub mod relations;
pub mod se2;
