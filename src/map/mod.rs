//! ROS map_server map bundles: a YAML file plus the PGM image it names.
//!
//! Entry points:
//! - [`Map::load`] reads a bundle (YAML, then image) into a [`Map`] holding the
//!   [`MapMeta`], the [`Pgm`] as read, and the [`OccupancyGrid`] Nav2 would publish;
//! - [`Map::save`] writes a bundle back, each file replaced atomically;
//! - [`Map::from_grid`] turns a grid rover built into a bundle, as map_saver would;
//! - [`info`] summarises a map as a serialisable [`MapInfo`];
//! - [`MapMeta::image_path`] tells where a YAML's image is, before loading it.
//!
//! The pipeline reads off the file names: `pgm` (bytes <-> [`Pgm`]) and `meta`
//! (YAML text <-> [`MapMeta`]) know only their own format; `convert` alone
//! knows both the image and the grid ([`grid_from_image`], [`image_from_grid`]);
//! `grid` is the ROS `nav_msgs/OccupancyGrid` layout planners query; `bundle`
//! does the file I/O; `error` renders every failure as
//! `path[:line:column]: message` plus a help line.
//!
//! **Architecture Invariant:** no input makes this module panic. Malformed bytes
//! or YAML give a [`MapError`] naming the file and, when known, the YAML
//! line/column or the PGM byte offset.
//!
//! **Architecture Invariant:** loading then saving an unchanged map_saver bundle
//! reproduces the PGM byte-for-byte; the YAML is rewritten in map_saver's layout,
//! so it is byte-for-byte only for YAML that rover (or `scripts/make_plant_map.py`)
//! wrote.

mod bundle;
pub mod compare;
mod convert;
mod error;
mod grid;
mod info;
mod meta;
mod pgm;

pub use bundle::Map;
pub use convert::{
    FREE_PIXEL, OCCUPIED_PIXEL, UNKNOWN_PIXEL, grid_from_image, image_from_grid,
    occupancy_from_pixel, pixel_from_occupancy,
};
pub use error::MapError;
pub use grid::{CellFractions, FREE, OCCUPIED, OCCUPIED_MIN, OccupancyGrid, UNKNOWN};
pub use info::{MapInfo, info};
pub use meta::{
    MapMeta, MapMode, MetaError, NAV2_FREE_THRESH, NAV2_OCCUPIED_THRESH, SAVE_FREE_THRESH,
};
pub use pgm::{MAX_SIDE_PX, Pgm, PgmError, PgmFormat};
