//! `rover camera list` and `rover camera grab`: the robot's V4L2 camera
//! nodes for technicians (which node is a D435's colour, which its depth),
//! and one frame from them, as the executor would see it.

use crate::exit::Outcome;
use crate::hw::camera::FrameSource;
use crate::hw::v4l2;
use std::path::Path;

pub fn list(json: bool) -> Outcome {
    let nodes = v4l2::list();
    if json {
        let rows: Vec<serde_json::Value> = nodes
            .iter()
            .map(|n| match n {
                Ok(i) => serde_json::to_value(i).unwrap_or_default(),
                Err(e) => serde_json::json!({ "error": e }),
            })
            .collect();
        println!("{}", serde_json::Value::Array(rows));
    } else if nodes.is_empty() {
        println!(
            "no V4L2 camera nodes (/dev/video*): no camera is attached, or its driver is not loaded"
        );
    } else {
        for n in &nodes {
            match n {
                Ok(i) if i.capture => {
                    println!("{}: {} ({})", i.path, i.card, i.driver);
                    for (f, sizes) in &i.formats {
                        println!("  {f}: {}", sizes.join(", "));
                    }
                }
                Ok(i) => println!("{}: {} ({}): not a capture node", i.path, i.card, i.driver),
                Err(e) => println!("{e}"),
            }
        }
    }
    if nodes.is_empty() {
        Outcome::IoError
    } else {
        Outcome::Ok
    }
}

pub fn grab(
    node: &str,
    depth_node: Option<&str>,
    png: &Path,
    depth_png: Option<&Path>,
    robot: Option<&Path>,
) -> Outcome {
    let profile = match super::vision::load_profile(robot) {
        Ok(p) => p,
        Err(o) => return o,
    };
    if depth_png.is_some() && depth_node.is_none() {
        eprintln!("error: --depth-png needs --depth NODE");
        return Outcome::IoError;
    }
    let mut camera = match v4l2::V4l2Camera::open(node, depth_node, &profile.camera) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return Outcome::IoError;
        }
    };
    let frame = match camera.grab() {
        Ok(Some((f, _))) => f,
        Ok(None) => {
            eprintln!("error: {}: no frame", camera.name());
            return Outcome::IoError;
        }
        Err(e) => {
            eprintln!("error: {e}");
            return Outcome::IoError;
        }
    };
    let covered = frame.depth_m.iter().filter(|z| **z > 0.0).count();
    let (w, h) = (frame.width, frame.height);
    if let Err(o) = super::vision::write_frame(frame, png, depth_png) {
        return o;
    }
    print!(
        "{}: {w} x {h} frame written to {}",
        camera.name(),
        png.display()
    );
    if depth_node.is_some() {
        print!(
            "; depth at {:.0} % of its pixels",
            100.0 * covered as f64 / (w * h).max(1) as f64
        );
    }
    println!();
    Outcome::Ok
}
