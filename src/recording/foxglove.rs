//! The topics of rover's recordings, their schemas and their messages.
//!
//! Foxglove's well-known schemas (`foxglove.LaserScan`, …) are recognised
//! by name; the JSON schemas here are rover's own, written with the field
//! names Foxglove's schemas define (https://docs.foxglove.dev/docs/visualization/message-schemas),
//! and cover the fields rover fills. Byte fields (`Grid.data`,
//! `CompressedImage.data`) are base64 with `contentEncoding: base64`, as
//! Foxglove reads bytes in JSON. rover's own messages (`rover.NodeStatus`,
//! `rover.StepOutcome`) are plain objects.

use crate::map::OccupancyGrid;
use crate::robot::{LaserScan, Pose2};
use serde_json::{Value, json};

pub struct Schema {
    pub name: &'static str,
    pub json: fn() -> Value,
}

pub struct Topic {
    pub name: &'static str,
    pub schema: &'static Schema,
}

pub const LASER_SCAN: Schema = Schema {
    name: "foxglove.LaserScan",
    json: laser_scan_schema,
};
pub const POSE_IN_FRAME: Schema = Schema {
    name: "foxglove.PoseInFrame",
    json: pose_in_frame_schema,
};
pub const GRID: Schema = Schema {
    name: "foxglove.Grid",
    json: grid_schema,
};
pub const COMPRESSED_IMAGE: Schema = Schema {
    name: "foxglove.CompressedImage",
    json: compressed_image_schema,
};
pub const FRAME_TRANSFORM: Schema = Schema {
    name: "foxglove.FrameTransform",
    json: frame_transform_schema,
};
pub const SCENE_UPDATE: Schema = Schema {
    name: "foxglove.SceneUpdate",
    json: scene_update_schema,
};
pub const NODE_STATUS: Schema = Schema {
    name: "rover.NodeStatus",
    json: node_status_schema,
};
pub const STEP_OUTCOME: Schema = Schema {
    name: "rover.StepOutcome",
    json: step_outcome_schema,
};

pub const SCAN: Topic = Topic {
    name: "/scan",
    schema: &LASER_SCAN,
};
pub const POSE_TRUE: Topic = Topic {
    name: "/pose/true",
    schema: &POSE_IN_FRAME,
};
pub const POSE_ESTIMATE: Topic = Topic {
    name: "/pose/estimate",
    schema: &POSE_IN_FRAME,
};
pub const MAP: Topic = Topic {
    name: "/map",
    schema: &GRID,
};
pub const OBSTACLES: Topic = Topic {
    name: "/obstacles",
    schema: &GRID,
};
pub const CAMERA: Topic = Topic {
    name: "/camera/image",
    schema: &COMPRESSED_IMAGE,
};
pub const TF: Topic = Topic {
    name: "/tf",
    schema: &FRAME_TRANSFORM,
};
pub const SCENE: Topic = Topic {
    name: "/scene",
    schema: &SCENE_UPDATE,
};
pub const BT_STATUS: Topic = Topic {
    name: "/bt/status",
    schema: &NODE_STATUS,
};
pub const STEPS: Topic = Topic {
    name: "/steps",
    schema: &STEP_OUTCOME,
};

/// The frames: `map` → `odom` → `base_link` → `laser`, `camera`.
pub const MAP_FRAME: &str = "map";
pub const ODOM_FRAME: &str = "odom";
pub const BASE_FRAME: &str = "base_link";
pub const LASER_FRAME: &str = "laser";
pub const CAMERA_FRAME: &str = "camera";

// ---- messages ----

pub fn stamp(ns: u64) -> Value {
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

/// A planar pose at height `z_m`, yaw as a quaternion about z.
pub fn pose(x_m: f64, y_m: f64, z_m: f64, yaw_rad: f64) -> Value {
    json!({
        "position": { "x": finite(x_m), "y": finite(y_m), "z": finite(z_m) },
        "orientation": quaternion(yaw_rad),
    })
}

fn quaternion(yaw_rad: f64) -> Value {
    let (s, c) = (finite(yaw_rad) / 2.0).sin_cos();
    json!({ "x": 0.0, "y": 0.0, "z": s, "w": c })
}

/// JSON has no NaN or infinity (serde_json writes `null`, which no
/// number field accepts).
fn finite(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

pub fn pose_in_frame(ns: u64, frame_id: &str, p: Pose2) -> Value {
    json!({
        "timestamp": stamp(ns),
        "frame_id": frame_id,
        "pose": pose(p.x_m, p.y_m, 0.0, p.theta_rad),
    })
}

/// Ranges rounded to the millimetre (the URG's resolution) to keep the
/// JSON small; no return (0, NaN, ∞) is written as 0.
pub fn laser_scan(ns: u64, frame_id: &str, scan: &LaserScan) -> Value {
    let ranges: Vec<f64> = scan
        .ranges_m
        .iter()
        .map(|&r| {
            let r = f64::from(r);
            if r.is_finite() {
                (r * 1000.0).round() / 1000.0
            } else {
                0.0
            }
        })
        .collect();
    let end = scan.angle_min_rad + scan.angle_step_rad * (ranges.len().max(1) - 1) as f64;
    json!({
        "timestamp": stamp(ns),
        "frame_id": frame_id,
        "pose": pose(0.0, 0.0, 0.0, 0.0),
        "start_angle": finite(scan.angle_min_rad),
        "end_angle": finite(end),
        "ranges": ranges,
        "intensities": [],
    })
}

/// An occupancy grid as a `foxglove.Grid` of one INT8 field, `occupancy`
/// (−1 unknown, 0–100 as in `nav_msgs/OccupancyGrid`), row 0 at the bottom.
pub fn grid(ns: u64, frame_id: &str, g: &OccupancyGrid) -> Value {
    let bytes: Vec<u8> = g.data.iter().map(|&v| v as u8).collect();
    grid_of(ns, frame_id, g, &bytes)
}

/// A grid of `g`'s geometry with other cell values (the obstacle layer).
pub fn grid_of(ns: u64, frame_id: &str, g: &OccupancyGrid, cells: &[u8]) -> Value {
    json!({
        "timestamp": stamp(ns),
        "frame_id": frame_id,
        "pose": pose(g.origin_x_m, g.origin_y_m, 0.0, g.origin_yaw_rad),
        "column_count": g.width,
        "cell_size": { "x": g.resolution_m, "y": g.resolution_m },
        "row_stride": g.width,
        "cell_stride": 1,
        "fields": [{ "name": "occupancy", "offset": 0, "type": 2 }],
        "data": base64(cells),
    })
}

pub fn frame_transform(ns: u64, parent: &str, child: &str, at: Pose2, z_m: f64) -> Value {
    json!({
        "timestamp": stamp(ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": { "x": finite(at.x_m), "y": finite(at.y_m), "z": finite(z_m) },
        "rotation": quaternion(at.theta_rad),
    })
}

/// `format` is `jpeg` or `png`.
pub fn compressed_image(ns: u64, frame_id: &str, format: &str, data: &[u8]) -> Value {
    json!({
        "timestamp": stamp(ns),
        "frame_id": frame_id,
        "data": base64(data),
        "format": format,
    })
}

/// An RGBA colour, each 0–1.
pub type Rgba = [f64; 4];

fn color(c: Rgba) -> Value {
    json!({ "r": c[0], "g": c[1], "b": c[2], "a": c[3] })
}

/// What one scene entity shows; every point in the map frame.
#[derive(Default)]
pub struct Entity<'a> {
    pub id: &'a str,
    /// Seconds until Foxglove removes it; 0 keeps it until replaced.
    pub lifetime_s: f64,
    /// Spheres: centre (x, y, z) and diameter, in metres.
    pub spheres: Vec<([f64; 3], f64, Rgba)>,
    /// One line strip through these points, with its width in metres.
    pub line: Option<(Vec<[f64; 3]>, f64, Rgba)>,
    /// A label at a point.
    pub text: Option<([f64; 3], String)>,
}

pub fn scene_entity(ns: u64, e: &Entity) -> Value {
    let lifetime_ns = (e.lifetime_s.max(0.0) * 1e9) as u64;
    let spheres: Vec<Value> = e
        .spheres
        .iter()
        .map(|&(c, d, col)| {
            json!({
                "pose": pose(c[0], c[1], c[2], 0.0),
                "size": { "x": d, "y": d, "z": d },
                "color": color(col),
            })
        })
        .collect();
    let lines: Vec<Value> = e
        .line
        .iter()
        .map(|(pts, width, col)| {
            json!({
                "type": 0,
                "pose": pose(0.0, 0.0, 0.0, 0.0),
                "thickness": width,
                "scale_invariant": false,
                "points": pts.iter().map(|p| json!({ "x": p[0], "y": p[1], "z": p[2] })).collect::<Vec<_>>(),
                "color": color(*col),
                "colors": [],
                "indices": [],
            })
        })
        .collect();
    let texts: Vec<Value> = e
        .text
        .iter()
        .map(|(at, text)| {
            json!({
                "pose": pose(at[0], at[1], at[2], 0.0),
                "billboard": true,
                "font_size": 14.0,
                "scale_invariant": true,
                "color": color([1.0, 1.0, 1.0, 1.0]),
                "text": text,
            })
        })
        .collect();
    json!({
        "timestamp": stamp(ns),
        "frame_id": MAP_FRAME,
        "id": e.id,
        "lifetime": { "sec": lifetime_ns / 1_000_000_000, "nsec": lifetime_ns % 1_000_000_000 },
        "frame_locked": false,
        "metadata": [],
        "arrows": [], "cubes": [], "spheres": spheres, "cylinders": [],
        "lines": lines, "triangles": [], "texts": texts, "models": [],
    })
}

pub fn scene_update(entities: Vec<Value>) -> Value {
    json!({ "deletions": [], "entities": entities })
}

// ---- schemas ----

fn object(properties: Value) -> Value {
    json!({ "type": "object", "properties": properties })
}

fn time_schema() -> Value {
    object(json!({
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 },
    }))
}

fn xyz_schema() -> Value {
    let n = json!({ "type": "number" });
    object(json!({ "x": n, "y": n, "z": n }))
}

fn quaternion_schema() -> Value {
    let n = json!({ "type": "number" });
    object(json!({ "x": n, "y": n, "z": n, "w": n }))
}

fn pose_schema() -> Value {
    object(json!({ "position": xyz_schema(), "orientation": quaternion_schema() }))
}

fn color_schema() -> Value {
    let n = json!({ "type": "number" });
    object(json!({ "r": n, "g": n, "b": n, "a": n }))
}

fn bytes_schema() -> Value {
    json!({ "type": "string", "contentEncoding": "base64" })
}

fn array(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}

fn titled(name: &str, mut schema: Value) -> Value {
    schema["title"] = json!(name);
    schema
}

fn laser_scan_schema() -> Value {
    titled(
        "foxglove.LaserScan",
        object(json!({
            "timestamp": time_schema(),
            "frame_id": { "type": "string" },
            "pose": pose_schema(),
            "start_angle": { "type": "number" },
            "end_angle": { "type": "number" },
            "ranges": array(json!({ "type": "number" })),
            "intensities": array(json!({ "type": "number" })),
        })),
    )
}

fn pose_in_frame_schema() -> Value {
    titled(
        "foxglove.PoseInFrame",
        object(json!({
            "timestamp": time_schema(),
            "frame_id": { "type": "string" },
            "pose": pose_schema(),
        })),
    )
}

fn grid_schema() -> Value {
    let n = json!({ "type": "number" });
    titled(
        "foxglove.Grid",
        object(json!({
            "timestamp": time_schema(),
            "frame_id": { "type": "string" },
            "pose": pose_schema(),
            "column_count": { "type": "integer", "minimum": 0 },
            "cell_size": object(json!({ "x": n, "y": n })),
            "row_stride": { "type": "integer", "minimum": 0 },
            "cell_stride": { "type": "integer", "minimum": 0 },
            "fields": array(object(json!({
                "name": { "type": "string" },
                "offset": { "type": "integer", "minimum": 0 },
                "type": { "type": "integer", "description": "foxglove.NumericType: 1 UINT8, 2 INT8, … 8 FLOAT64" },
            }))),
            "data": bytes_schema(),
        })),
    )
}

fn compressed_image_schema() -> Value {
    titled(
        "foxglove.CompressedImage",
        object(json!({
            "timestamp": time_schema(),
            "frame_id": { "type": "string" },
            "data": bytes_schema(),
            "format": { "type": "string" },
        })),
    )
}

fn frame_transform_schema() -> Value {
    titled(
        "foxglove.FrameTransform",
        object(json!({
            "timestamp": time_schema(),
            "parent_frame_id": { "type": "string" },
            "child_frame_id": { "type": "string" },
            "translation": xyz_schema(),
            "rotation": quaternion_schema(),
        })),
    )
}

fn scene_update_schema() -> Value {
    let primitive_list = |extra: Value| {
        let mut props = json!({ "pose": pose_schema(), "color": color_schema() });
        if let (Some(p), Some(e)) = (props.as_object_mut(), extra.as_object()) {
            p.extend(e.clone());
        }
        array(object(props))
    };
    let entity = object(json!({
        "timestamp": time_schema(),
        "frame_id": { "type": "string" },
        "id": { "type": "string" },
        "lifetime": time_schema(),
        "frame_locked": { "type": "boolean" },
        "metadata": array(object(json!({ "key": { "type": "string" }, "value": { "type": "string" } }))),
        "arrows": primitive_list(json!({})),
        "cubes": primitive_list(json!({ "size": xyz_schema() })),
        "spheres": primitive_list(json!({ "size": xyz_schema() })),
        "cylinders": primitive_list(json!({ "size": xyz_schema() })),
        "lines": primitive_list(json!({
            "type": { "type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST" },
            "thickness": { "type": "number" },
            "scale_invariant": { "type": "boolean" },
            "points": array(xyz_schema()),
            "colors": array(color_schema()),
            "indices": array(json!({ "type": "integer" })),
        })),
        "triangles": primitive_list(json!({})),
        "texts": primitive_list(json!({
            "billboard": { "type": "boolean" },
            "font_size": { "type": "number" },
            "scale_invariant": { "type": "boolean" },
            "text": { "type": "string" },
        })),
        "models": primitive_list(json!({})),
    }));
    titled(
        "foxglove.SceneUpdate",
        object(json!({
            "deletions": array(object(json!({
                "timestamp": time_schema(),
                "type": { "type": "integer" },
                "id": { "type": "string" },
            }))),
            "entities": array(entity),
        })),
    )
}

fn node_status_schema() -> Value {
    titled(
        "rover.NodeStatus",
        object(json!({
            "timestamp": time_schema(),
            "node": { "type": "integer", "description": "the node's index in the tree" },
            "name": { "type": "string" },
            "from": { "type": ["string", "null"], "enum": ["running", "success", "failure", null] },
            "to": { "type": "string", "enum": ["running", "success", "failure"] },
            "reason": { "type": ["string", "null"] },
        })),
    )
}

fn step_outcome_schema() -> Value {
    titled(
        "rover.StepOutcome",
        object(json!({
            "timestamp": time_schema(),
            "robot_time_s": { "type": "number", "description": "robot time since the run started" },
            "id": { "type": "string", "description": "3, or 3.1 for the first step inside step 3" },
            "line": { "type": "integer" },
            "text": { "type": "string" },
            "status": { "type": "string", "enum": ["done", "skipped", "failed"] },
            "reason": { "type": ["string", "null"] },
            "runs": { "type": "integer" },
        })),
    )
}

/// Standard base64 with padding (RFC 4648 §4): Foxglove's bytes fields and
/// the run report's `data:` URIs.
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(ALPHABET[((n >> (18 - 6 * i)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(raw.as_bytes()), enc);
        }
    }

    #[test]
    fn yaw_becomes_a_unit_quaternion_about_z() {
        let q = quaternion(std::f64::consts::FRAC_PI_2);
        let (z, w) = (q["z"].as_f64().unwrap(), q["w"].as_f64().unwrap());
        assert!((z - 0.5f64.sqrt()).abs() < 1e-12 && (w - 0.5f64.sqrt()).abs() < 1e-12);
    }
}
