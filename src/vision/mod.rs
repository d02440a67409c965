//! Vision: the blue BLE sensors and the free floor in camera frames. Data
//! in, data out: no I/O, no missions.
//!
//! - Sensors: stage one ([`hsv`]: HSV segmentation and contours), stage
//!   two ([`crop`], [`classifier`]: MobileNetV2 through ONNX Runtime),
//!   placed with the depth ([`geometry`]) and fused ([`fusion`]).
//! - Floor: the seed's free-floor pipeline ([`free_floor`]) and, with the
//!   floor homography and the depth, what stands on the floor ([`floor`]).
//! - A real camera's depth, registered into its colour pixels ([`register`]).

pub mod classifier;
pub mod crop;
pub mod depth_walls;
pub mod floor;
pub mod free_floor;
pub mod fusion;
pub mod geometry;
pub mod hsv;
pub mod register;

pub use crop::{CROP_PX, crop_rgb, crop_window, to_tensor};
pub use hsv::{Blob, HsvRange, blobs, rgb_to_hsv, segment, segment_rgb};
