//! rover: a declarative mission-plan interpreter for indoor inspection robots.
//!
//! The pipeline reads off the module names: `mission` parses and checks mission
//! text into a `Plan`; `map`, `places`, `world` and `robot` load the files a
//! mission is checked against; `bundle` readies a map and its places for a
//! robot; `plan` holds the path-search algorithms.

pub mod ble;
pub mod bt;
pub mod bundle;
pub mod cli;
pub mod cmd;
pub mod control;
pub mod cores;
pub mod diagnostic;
pub mod exec;
pub mod exit;
pub mod files;
pub mod hw;
pub mod localize;
pub mod lsp;
pub mod map;
pub mod mission;
pub mod modules;
pub mod mqtt;
pub mod places;
pub mod plan;
pub mod profile;
pub mod recording;
pub mod report;
pub mod robot;
pub mod sim;
pub mod slam;
pub mod source;
pub mod store;
pub mod teach;
pub mod units;
pub mod vision;
pub mod world;
pub mod yaml;
