//! The `detector` slot: a camera frame → the sensors seen in it.
//!
//! - `none` (the default until the vision issue lands): finds nothing, and
//!   says so by its name; `detect` still fails with "not available yet".
//! - `mobilenet`: the seed's MobileNetV2 stage (DESIGN.md §3.9) on ONNX
//!   Runtime. Not built yet: starting it fails with the reason (its model
//!   file is missing, or the runtime link is not built), before the robot
//!   moves.

use super::DetectorKind;
use crate::robot::CameraFrame;
use std::path::{Path, PathBuf};

/// Where the `mobilenet` detector's model lives, from the workspace root.
pub const MOBILENET_MODEL: &str = "models/sensor-detector.onnx";

/// A sensor seen in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Pixel box: left, top, width, height.
    pub box_px: [u32; 4],
    /// Bearing from the camera axis, counter-clockwise.
    pub bearing_rad: f64,
    /// From the depth image, where it has a value.
    pub range_m: Option<f64>,
    pub score: f32,
}

pub trait Detector {
    fn detect(&mut self, frame: &CameraFrame) -> Vec<Detection>;
}

/// Start a detector; `workspace` is the folder model paths are relative to.
pub fn new_detector(kind: DetectorKind, workspace: &Path) -> Result<Box<dyn Detector>, String> {
    match kind {
        DetectorKind::None => Ok(Box::new(NoDetector)),
        DetectorKind::Mobilenet => {
            let model: PathBuf = workspace.join(MOBILENET_MODEL);
            if !model.is_file() {
                return Err(format!(
                    "the `mobilenet` detector's model {} is missing",
                    model.display()
                ));
            }
            Err(format!(
                "the `mobilenet` detector is not available yet: rover cannot run {} until the vision issue lands",
                model.display()
            ))
        }
    }
}

/// The `none` detector.
pub struct NoDetector;

impl Detector for NoDetector {
    fn detect(&mut self, _frame: &CameraFrame) -> Vec<Detection> {
        Vec::new()
    }
}
