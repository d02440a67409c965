//! Mapping: log readers, scan preprocessing, ICP, occupancy grids, the pose
//! graph and loop closure. Data in, data out: no I/O outside `log` readers'
//! parse functions (which take text, not paths), no missions.

pub mod g2o;
pub mod pose_graph;
pub mod relations;
pub mod se2;
