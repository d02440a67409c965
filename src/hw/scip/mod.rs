//! The Hokuyo URG-04LX's SCIP 2.0 protocol: bytes in, bytes out.
//!
//! - [`codec`]: the 2/3/4-character encoding, checksums, 64-byte data
//!   blocks, and [`codec::parse_response`] for one whole reply.
//! - [`scan`]: [`UrgScan`] (what a GD/GS/MD/MS reply carries),
//!   [`scan::decode_scan`], and its conversion to `robot::LaserScan`.
//! - [`emulator`]: [`UrgEmulator`], the sensor's side, driven by its owner
//!   with `feed` (host bytes) and `on_scan` (a fresh 10 Hz scan).
//! - [`driver`]: [`Urg`], the host's side, over a [`Transport`].
//! - [`transport`]: [`Transport`], and [`Loopback`], which wires the
//!   driver straight to an emulator for tests.
//! - [`error`]: [`ScipError`] and the statuses' documented meanings.
//!
//! Reference: Hokuyo, "Communication Protocol Specification for SCIP2.0",
//! C-42-03320B (URG series).

pub mod codec;
pub mod driver;
pub mod emulator;
pub mod error;
pub mod scan;
pub mod transport;

pub use driver::{LinkStats, Urg, UrgError, UrgInfo};
pub use emulator::UrgEmulator;
pub use error::ScipError;
pub use scan::UrgScan;
pub use transport::{Loopback, Transport};
