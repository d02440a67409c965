//! `rover vision segment|detect IMAGE`: the sensor-blue mask of a photo or
//! a camera frame, and the blue regions the `hsv` stage finds in it. The
//! neural second stage is not built yet; `detect` says so in its output.

use crate::exit::{Outcome, eprint_diags};
use crate::files::write_atomically;
use crate::profile::RobotProfile;
use crate::vision::{blobs, segment};
use std::path::Path;

/// Images bigger than this are not camera frames. Not in the seed.
const MAX_IMAGE_BYTES: u64 = 64 << 20;

fn load_profile(robot: Option<&Path>) -> Result<RobotProfile, Outcome> {
    match robot {
        None => Ok(RobotProfile::default()),
        Some(p) => RobotProfile::load(p).map_err(|d| {
            eprint_diags(&[d], None);
            Outcome::Invalid
        }),
    }
}

/// Read an image file as RGB; a missing file is an I/O error (2), one that
/// does not decode is invalid input (1).
pub(crate) fn load_image(path: &Path) -> Result<image::RgbImage, Outcome> {
    let meta = std::fs::metadata(path).map_err(|e| {
        eprintln!("error: {}: {}", path.display(), crate::yaml::io_reason(&e));
        Outcome::IoError
    })?;
    if meta.len() > MAX_IMAGE_BYTES {
        eprintln!(
            "error: {}: {} bytes; an image may have at most {MAX_IMAGE_BYTES}",
            path.display(),
            meta.len()
        );
        return Err(Outcome::Invalid);
    }
    let reader = image::ImageReader::open(path)
        .and_then(|r| r.with_guessed_format())
        .map_err(|e| {
            eprintln!("error: {}: {}", path.display(), crate::yaml::io_reason(&e));
            Outcome::IoError
        })?;
    match reader.decode() {
        Ok(img) if img.width() > 0 && img.height() > 0 => Ok(img.to_rgb8()),
        Ok(_) => {
            eprintln!("error: {}: the image has no pixels", path.display());
            Err(Outcome::Invalid)
        }
        Err(e) => {
            eprintln!(
                "error: {}: not a readable PNG or JPEG image: {e}",
                path.display()
            );
            Err(Outcome::Invalid)
        }
    }
}

/// Encode as PNG and write atomically; errors are reported here.
pub(crate) fn write_png(img: &image::DynamicImage, path: &Path) -> Result<(), Outcome> {
    let mut bytes = Vec::new();
    if let Err(e) = img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    ) {
        eprintln!("error: cannot encode {}: {e}", path.display());
        return Err(Outcome::IoError);
    }
    write_atomically(path, &bytes).map_err(|e| {
        eprintln!("error: cannot write {}: {e}", path.display());
        Outcome::IoError
    })
}

pub fn segment_cmd(image: &Path, png: &Path, robot: Option<&Path>) -> Outcome {
    let (profile, img) = match (load_profile(robot), load_image(image)) {
        (Ok(p), Ok(i)) => (p, i),
        (Err(o), _) | (_, Err(o)) => return o,
    };
    let mask = segment(&img, &profile.camera.sensor_hsv);
    let (on, all) = (mask.pixels().filter(|p| p.0[0] > 0).count(), mask.len());
    if let Err(o) = write_png(&image::DynamicImage::ImageLuma8(mask), png) {
        return o;
    }
    println!(
        "{}: {on} of {} pixels in the sensor blue (H {}..{}, S {}..{}, V {}..{}); mask written to {}",
        image.display(),
        all,
        profile.camera.sensor_hsv.low[0],
        profile.camera.sensor_hsv.high[0],
        profile.camera.sensor_hsv.low[1],
        profile.camera.sensor_hsv.high[1],
        profile.camera.sensor_hsv.low[2],
        profile.camera.sensor_hsv.high[2],
        png.display()
    );
    Outcome::Ok
}

pub fn detect_cmd(image: &Path, json: bool, robot: Option<&Path>) -> Outcome {
    let (profile, img) = match (load_profile(robot), load_image(image)) {
        (Ok(p), Ok(i)) => (p, i),
        (Err(o), _) | (_, Err(o)) => return o,
    };
    let mask = segment(&img, &profile.camera.sensor_hsv);
    let found = blobs(&mask, profile.camera.min_blob_area_px);
    if json {
        let regions: Vec<_> = found
            .iter()
            .map(|b| serde_json::json!({ "box_px": b.box_px, "area_px": b.area_px }))
            .collect();
        let out = serde_json::json!({
            "image": image.display().to_string(),
            "stage": "hsv",
            "regions": regions,
            "note": "stage one only: every blue region of sensor size; the neural stage that tells sensors from other blue things is not available yet",
        });
        println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
        return Outcome::Ok;
    }
    println!(
        "{}: {} blue region{} of sensor size (stage one, HSV; the neural stage that tells sensors from other blue things is not available yet)",
        image.display(),
        found.len(),
        if found.len() == 1 { "" } else { "s" }
    );
    for b in &found {
        let [x, y, w, h] = b.box_px;
        println!("  box x {x} y {y} w {w} h {h}, {:.0} px²", b.area_px);
    }
    Outcome::Ok
}

/// `rover vision frame WORLD --pose X,Y,DEG --png OUT`: what the simulated
/// camera sees from a pose (the seed robot's camera).
pub fn frame_cmd(world_file: &Path, pose: (f64, f64, f64), png: &Path) -> Outcome {
    use crate::robot::Robot as _;
    let world = match crate::world::World::load(world_file) {
        Ok(w) => w,
        Err(d) => {
            eprint_diags(&[d], None);
            return Outcome::Invalid;
        }
    };
    let layout = match crate::map::Map::load(&world.layout_path(world_file)) {
        Ok(m) => m,
        Err(e) => {
            eprint_diags(&[crate::mission::check::map_diagnostic(&e)], None);
            return Outcome::Invalid;
        }
    };
    let options = crate::sim::SimOptions {
        start_pose: Some(crate::robot::Pose2 {
            x_m: pose.0,
            y_m: pose.1,
            theta_rad: pose.2.to_radians(),
        }),
        camera_enabled: true,
        ..crate::sim::SimOptions::default()
    };
    let mut sim = match crate::sim::Sim::new(&world, &layout, &RobotProfile::default(), options) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {}: {e}", world_file.display());
            return Outcome::Invalid;
        }
    };
    // The first frame falls due at once; a short advance takes it.
    let mut frame = sim.take_frame();
    for _ in 0..10 {
        if frame.is_some() {
            break;
        }
        sim.advance(0.02);
        frame = sim.take_frame();
    }
    let Some(frame) = frame else {
        eprintln!("error: the simulated camera gave no frame");
        return Outcome::IoError;
    };
    let Some(img) = image::RgbImage::from_raw(frame.width as u32, frame.height as u32, frame.rgb)
    else {
        eprintln!("error: the simulated frame has the wrong size");
        return Outcome::IoError;
    };
    let (width, height) = img.dimensions();
    if let Err(o) = write_png(&image::DynamicImage::ImageRgb8(img), png) {
        return o;
    }
    println!(
        "{}: {} x {} frame from ({}, {}, {}°) written to {}",
        world_file.display(),
        width,
        height,
        pose.0,
        pose.1,
        pose.2,
        png.display()
    );
    Outcome::Ok
}

/// `X,Y,DEG`: a point as `rover plan --from` takes it, and a heading in degrees.
pub fn parse_pose(s: &str) -> Result<(f64, f64, f64), String> {
    let bad = || format!("`{s}` is not a pose X,Y,DEG (metres, metres, degrees)");
    let (point, deg) = s.rsplit_once(',').ok_or_else(bad)?;
    let (x, y) = crate::cmd::plan::parse_point(point).map_err(|_| bad())?;
    let deg: f64 = deg
        .trim()
        .parse()
        .ok()
        .filter(|d: &f64| d.is_finite())
        .ok_or_else(bad)?;
    Ok((x, y, deg))
}
