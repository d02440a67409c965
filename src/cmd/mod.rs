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
pub mod new;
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

/// A map bundle's map and its places file (none: no places), each error
/// printed: a map that cannot be read is an I/O error, one that is not a
/// map or bad places are invalid input.
pub(crate) fn load_map_and_places(
    map_path: &std::path::Path,
) -> Result<(crate::map::Map, crate::places::Places), crate::exit::Outcome> {
    use crate::exit::{Outcome, eprint_diags};
    let map = crate::map::Map::load(map_path).map_err(|e| {
        eprint_diags(&[crate::mission::check::map_diagnostic(&e)], None);
        if matches!(e, crate::map::MapError::Io { .. }) {
            Outcome::IoError
        } else {
            Outcome::Invalid
        }
    })?;
    let ppath = crate::places::places_path(map_path);
    let places = if ppath.is_file() {
        crate::places::Places::load(&ppath).map_err(|d| {
            eprint_diags(&[d], None);
            Outcome::Invalid
        })?
    } else {
        crate::places::Places::default()
    };
    Ok((map, places))
}
