//! The `detector` slot: a camera frame → the sensors seen in it.
//!
//! - `hsv`: the seed's first stage alone
//!   ([`crate::vision::hsv`]): every blue region big enough, so a blue bin
//!   passes as well (the seed measured 57.7 % precision for it).
//! - `none`: no camera work; the checker refuses `detect`.
//! - `mobilenet` (the default): the seed's two stages (DESIGN.md §3 row 9): stage one's
//!   candidates, each crop scored by a MobileNetV2 on ONNX Runtime
//!   ([`crate::vision::classifier`]). Starting it fails, before the robot
//!   moves, when the model, its card or the runtime library is missing or
//!   wrong, with what to do.

use super::DetectorKind;
use crate::profile::CameraProfile;
use crate::robot::CameraFrame;
use crate::vision::classifier::{SensorClassifier, find_onnxruntime};
use crate::vision::{HsvRange, blobs, crop_rgb, segment_rgb};
use std::path::{Path, PathBuf};

/// Where a workspace keeps its own `mobilenet` model (one retrained on its
/// photos), from the workspace root; its card (the threshold) is beside it.
pub const MOBILENET_MODEL: &str = "models/sensor-detector.onnx";
/// The model rover ships (trained by `models/train_detector.py`), built in,
/// so the detector works from any folder.
const BUILT_IN_MODEL: &[u8] = include_bytes!("../../models/sensor-detector.onnx");
const BUILT_IN_CARD: &str = include_str!("../../models/sensor-detector.json");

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
        DetectorKind::Hsv => Ok(Box::new(HsvDetector::new(camera))),
        DetectorKind::Mobilenet => Ok(Box::new(MobilenetDetector::start(camera, workspace)?)),
    }
}

/// The `hsv` detector.
pub struct HsvDetector {
    pub range: HsvRange,
    pub min_area_px: f64,
    /// Horizontal field of view, for the bearing of a pixel column.
    pub field_of_view_rad: f64,
}

impl HsvDetector {
    /// Stage one with this camera's thresholds and field of view.
    pub fn new(camera: &CameraProfile) -> HsvDetector {
        HsvDetector {
            range: camera.sensor_hsv,
            min_area_px: camera.min_blob_area_px,
            field_of_view_rad: camera.field_of_view_deg.to_radians(),
        }
    }

    /// Stage one: every blue region big enough, as a detection of score 1.
    pub fn candidates(&self, frame: &CameraFrame) -> Vec<Detection> {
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

impl Detector for HsvDetector {
    fn detect(&mut self, frame: &CameraFrame) -> Vec<Detection> {
        self.candidates(frame)
    }
}

/// The `mobilenet` detector: stage one's candidates, each crop scored by
/// the network; those at or above the model card's threshold are sensors.
pub struct MobilenetDetector {
    stage_one: HsvDetector,
    classifier: SensorClassifier,
    pub threshold: f32,
    /// Frames whose scoring failed (counted, not fatal: the frame finds nothing).
    pub failures: u64,
}

impl MobilenetDetector {
    pub fn start(camera: &CameraProfile, workspace: &Path) -> Result<MobilenetDetector, String> {
        let own: PathBuf = workspace.join(MOBILENET_MODEL);
        let (model, bytes, threshold) = if own.is_file() {
            let card = own.with_extension("json");
            let text = std::fs::read_to_string(&card).map_err(|e| {
                format!(
                    "cannot read the model card {} (it holds the threshold): {e}",
                    card.display()
                )
            })?;
            let bytes =
                std::fs::read(&own).map_err(|e| format!("cannot read {}: {e}", own.display()))?;
            (own, bytes, model_threshold(&card, &text)?)
        } else {
            let name = PathBuf::from(format!("rover's built-in {MOBILENET_MODEL}"));
            let threshold = model_threshold(&name.with_extension("json"), BUILT_IN_CARD)?;
            (name, BUILT_IN_MODEL.to_vec(), threshold)
        };
        let library = find_onnxruntime(workspace)?;
        Ok(MobilenetDetector {
            stage_one: HsvDetector::new(camera),
            classifier: SensorClassifier::load(&library, &model, &bytes)?,
            threshold,
            failures: 0,
        })
    }

    /// Every candidate with the network's score, kept or not.
    pub fn scored(&mut self, frame: &CameraFrame) -> Result<Vec<Detection>, String> {
        if frame.rgb.len() != frame.width * frame.height * 3 {
            return Err(format!(
                "a {} x {} frame needs {} RGB bytes, it has {}",
                frame.width,
                frame.height,
                frame.width * frame.height * 3,
                frame.rgb.len()
            ));
        }
        let mut found = self.stage_one.candidates(frame);
        let crops: Vec<Vec<u8>> = found
            .iter()
            .map(|d| crop_rgb(frame.width, frame.height, &frame.rgb, d.box_px))
            .collect();
        for (d, s) in found.iter_mut().zip(self.classifier.scores(&crops)?) {
            d.score = s;
        }
        Ok(found)
    }
}

impl Detector for MobilenetDetector {
    fn detect(&mut self, frame: &CameraFrame) -> Vec<Detection> {
        match self.scored(frame) {
            Ok(all) => all
                .into_iter()
                .filter(|d| d.score >= self.threshold)
                .collect(),
            Err(_) => {
                self.failures += 1;
                Vec::new()
            }
        }
    }
}

/// The decision threshold from a model card's text.
fn model_threshold(card: &Path, text: &str) -> Result<f32, String> {
    let v: serde_json::Value =
        serde_json::from_str(text).map_err(|e| format!("{}: not JSON: {e}", card.display()))?;
    match v["threshold"].as_f64() {
        Some(t) if (0.0..=1.0).contains(&t) => Ok(t as f32),
        _ => Err(format!(
            "{}: `threshold` must be a number in 0..1",
            card.display()
        )),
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
