//! Looking at plans and runs: [`map_picture::draw`] paints a map with its
//! places, a planned route and what a run did on it; [`run_folder::RunFolder`]
//! reads a run folder back; [`html::page`] is the self-contained run report
//! with [`plots::over_time`] for the tracking plots. `rover render`,
//! `rover check --png` and `rover report` (in `cmd/`) put them together.

pub mod html;
pub mod map_picture;
pub mod plots;
pub mod run_folder;
