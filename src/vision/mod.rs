//! Vision: finding the blue BLE sensors in camera frames. Data in, data
//! out: no I/O, no missions.
//!
//! Built so far: stage one of the seed's pipeline ([`hsv`]: HSV
//! segmentation and contours), also the `hsv` detector module. Not built
//! yet (the vision issue): the neural second stage, the free-floor
//! obstacle pipeline, and detections placed on the map.

pub mod classifier;
pub mod crop;
pub mod fusion;
pub mod geometry;
pub mod hsv;

pub use crop::{CROP_PX, crop_rgb, crop_window, to_tensor};
pub use hsv::{Blob, HsvRange, blobs, rgb_to_hsv, segment, segment_rgb};
