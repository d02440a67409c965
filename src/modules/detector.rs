//! The `detector` slot: a camera frame → the sensors seen in it.
//!
//! - `hsv` (the default): the seed's first stage alone
//!   ([`crate::vision::hsv`]): every blue region big enough, so a blue bin
//!   passes as well (the seed measured 57.7 % precision for it).
//! - `none`: no camera work; the checker refuses `detect`.
//! - `mobilenet`: the seed's MobileNetV2 stage (DESIGN.md §3.9) on ONNX
//!   Runtime. Not built yet: starting it fails with the reason (its model
//!   file is missing, or the runtime link is not built), before the robot
//!   moves.

use super::DetectorKind;
use crate::profile::CameraProfile;
use crate::robot::CameraFrame;
use crate::vision::{HsvRange, blobs, segment_rgb};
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

/// Start a detector for this camera; `workspace` is the folder model
/// paths are relative to.
pub fn new_detector(
    kind: DetectorKind,
    camera: &CameraProfile,
    workspace: &Path,
) -> Result<Box<dyn Detector>, String> {
    match kind {
        DetectorKind::None => Ok(Box::new(NoDetector)),
        DetectorKind::Hsv => Ok(Box::new(HsvDetector {
            range: camera.sensor_hsv,
            min_area_px: camera.min_blob_area_px,
            field_of_view_rad: camera.field_of_view_deg.to_radians(),
        })),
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

/// The `hsv` detector.
pub struct HsvDetector {
    pub range: HsvRange,
    pub min_area_px: f64,
    /// Horizontal field of view, for the bearing of a pixel column.
    pub field_of_view_rad: f64,
}

impl Detector for HsvDetector {
    fn detect(&mut self, frame: &CameraFrame) -> Vec<Detection> {
        let mask = segment_rgb(
            frame.width as u32,
            frame.height as u32,
            &frame.rgb,
            &self.range,
        );
        let focal_px = (frame.width as f64 / 2.0) / (self.field_of_view_rad / 2.0).tan();
        blobs(&mask, self.min_area_px)
            .into_iter()
            .map(|b| {
                let [x, y, w, h] = b.box_px;
                let centre = f64::from(x) + f64::from(w) / 2.0;
                Detection {
                    box_px: b.box_px,
                    // Columns right of the centre are clockwise, negative.
                    bearing_rad: -((centre - frame.width as f64 / 2.0) / focal_px).atan(),
                    range_m: median_depth(frame, x, y, w, h),
                    score: 1.0,
                }
            })
            .collect()
    }
}

/// The median of the depth image's non-zero values inside a box.
fn median_depth(frame: &CameraFrame, x: u32, y: u32, w: u32, h: u32) -> Option<f64> {
    if frame.depth_m.len() != frame.width * frame.height {
        return None;
    }
    let mut d: Vec<f32> = (y..y + h)
        .flat_map(|r| (x..x + w).map(move |c| (r as usize, c as usize)))
        .filter(|&(r, c)| r < frame.height && c < frame.width)
        .map(|(r, c)| frame.depth_m[r * frame.width + c])
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    if d.is_empty() {
        return None;
    }
    d.sort_by(f32::total_cmp);
    Some(f64::from(d[d.len() / 2]))
}

/// The `none` detector.
pub struct NoDetector;

impl Detector for NoDetector {
    fn detect(&mut self, _frame: &CameraFrame) -> Vec<Detection> {
        Vec::new()
    }
}
