//! Subcommands that are more than a few lines: each reads its inputs, calls
//! the algorithms, and prints. `cli.rs` parses arguments and dispatches here.

pub mod bench;
pub mod ble;
pub mod camera;
pub mod check;
pub mod coverage;
pub mod dataset;
pub mod exec;
pub mod fmt;
pub mod graph;
pub mod lidar;
pub mod map_info;
pub mod modules;
pub mod picture;
pub mod plan;
pub mod publish;
pub mod readings;
pub mod render;
pub mod replay;
pub mod report;
pub mod scen;
pub mod sim_device;
pub mod skeleton;
pub mod slam;
pub mod vision;
