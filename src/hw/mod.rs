//! The real robot's devices, and emulators of them for hardware in the loop.
//!
//! - `scip`: the Hokuyo URG-04LX's SCIP 2.0 protocol: codec, host driver,
//!   and a device emulator the simulator feeds.
//! - `board`: rover's motor-board protocol (`docs/board-protocol.md`):
//!   codec, host driver, and a device emulator.
//! - `camera`, `v4l2`: the camera feed, from V4L2 nodes (a RealSense D435,
//!   a webcam) or the simulator's camera over TCP.
//!
//! Protocol code is bytes in, bytes out: no I/O. The drivers reach their
//! devices through `std::io::Read + Write` transports with timeouts.

pub mod board;
pub mod camera;
pub mod port;
pub mod robot;
pub mod scip;
pub mod v4l2;
