//! Where the robot is. `odometry` integrates the wheel encoders; `scan_match`
//! corrects that estimate against the saved map with each lidar scan.
//! Data in, data out: no I/O, no missions.
//!
//! Localization in a known map (DESIGN.md §3 row 5), entry points:
//! - [`GlobalLocalization`]: the `localize` action as a state machine
//!   (`step` → [`LocalizeStep`]: drive / done / failed), then `track`;
//! - [`ParticleFilter`]: Monte Carlo localization (augmented MCL with
//!   KLD-adaptive sample size) on a [`LikelihoodField`];
//! - [`TemplateLocator`]: the seed's global initialisation, scan image
//!   template-matched (TM_CCOEFF_NORMED) against the map.
//!
//! The pipeline reads off the file names: `beams` (scan → points),
//! `motion_model` (odometry motion with noise), `kld` (the sample-size
//! bound), `template_match` (the correlation itself), `template_locator`
//! (candidates from it), `particle_filter`, `global_localization`.

pub mod beam_check;
pub mod beams;
pub mod global_localization;
pub mod kld;
pub mod motion_model;
pub mod odometry;
pub mod particle_filter;
pub mod range_fit;
pub mod scan_match;
pub mod template_locator;
pub mod template_match;

pub use global_localization::{GlobalLocalization, LocalizeFailure, LocalizeParams, LocalizeStep};
pub use odometry::{ReversalInterlock, WheelOdometry};
pub use particle_filter::{Estimate, Particle, ParticleFilter, ParticleFilterParams};
pub use scan_match::{LikelihoodField, PriorFit, ScanMatch, ScanMatcher, WeightedPoint};
pub use template_locator::{Candidate, TemplateLocator, TemplateLocatorParams};
