//! `rover vision segment|detect IMAGE` and `frame WORLD`: the sensor-blue
//! mask of a photo or a camera frame, the sensors the detector finds in it,
//! and what the simulated camera sees from a pose.

use crate::exit::{Outcome, eprint_diags};
use crate::files::write_atomically;
use crate::profile::RobotProfile;
use crate::vision::segment;
use std::path::{Path, PathBuf};

/// Images bigger than this are not camera frames. Not in the seed.
const MAX_IMAGE_BYTES: u64 = 64 << 20;

pub(crate) fn load_profile(robot: Option<&Path>) -> Result<RobotProfile, Outcome> {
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
    load_any_image(path).map(|i| i.to_rgb8())
}

/// Read an image file as it is (channels and depth kept).
fn load_any_image(path: &Path) -> Result<image::DynamicImage, Outcome> {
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
        Ok(img) if img.width() > 0 && img.height() > 0 => Ok(img),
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

pub struct DetectArgs {
    pub image: PathBuf,
    pub depth: Option<PathBuf>,
    pub png: Option<PathBuf>,
    pub detector: Option<String>,
    pub json: bool,
    pub robot: Option<PathBuf>,
}

/// A 16-bit depth PNG in millimetres, as metres (0 = no return).
fn load_depth(path: &Path, width: u32, height: u32) -> Result<Vec<f32>, Outcome> {
    let img = load_any_image(path)?;
    if img.width() != width || img.height() != height {
        eprintln!(
            "error: {}: the depth image is {} x {}, the colour image {width} x {height}; they must be aligned and the same size",
            path.display(),
            img.width(),
            img.height()
        );
        return Err(Outcome::Invalid);
    }
    if !matches!(img.color(), image::ColorType::L16 | image::ColorType::L8) {
        eprintln!(
            "error: {}: a depth image has one channel (16-bit millimetres); this one is {:?}",
            path.display(),
            img.color()
        );
        return Err(Outcome::Invalid);
    }
    Ok(img
        .to_luma16()
        .pixels()
        .map(|p| f32::from(p.0[0]) / 1000.0)
        .collect())
}

/// `rover vision detect IMAGE`: the profile's detector (or `--detector`)
/// on one image.
pub fn detect_cmd(args: &DetectArgs) -> Outcome {
    use crate::modules::DetectorKind;
    let (profile, img) = match (load_profile(args.robot.as_deref()), load_image(&args.image)) {
        (Ok(p), Ok(i)) => (p, i),
        (Err(o), _) | (_, Err(o)) => return o,
    };
    let kind = match args.detector.as_deref() {
        None => profile.module_set().detector,
        Some(name) => match DetectorKind::from_name(name) {
            Some(DetectorKind::None) | None => {
                eprintln!("error: --detector {name}: choose `hsv` or `mobilenet`");
                return Outcome::IoError;
            }
            Some(k) => k,
        },
    };
    let (width, height) = img.dimensions();
    let depth_m = match &args.depth {
        Some(d) => match load_depth(d, width, height) {
            Ok(v) => v,
            Err(o) => return o,
        },
        None => Vec::new(),
    };
    let frame = crate::robot::CameraFrame {
        stamp_s: 0.0,
        width: width as usize,
        height: height as usize,
        rgb: img.into_raw(),
        depth_m,
    };
    let camera = &profile.camera;
    // Every candidate, with its score and whether it passes.
    let (candidates, threshold) = match kind {
        DetectorKind::Mobilenet => {
            let mut d =
                match crate::modules::detector::MobilenetDetector::start(camera, Path::new(".")) {
                    Ok(d) => d,
                    Err(e) => {
                        eprintln!("error: {e}");
                        return Outcome::Invalid;
                    }
                };
            match d.scored(&frame) {
                Ok(c) => (c, d.threshold),
                Err(e) => {
                    eprintln!("error: {}: {e}", args.image.display());
                    return Outcome::Invalid;
                }
            }
        }
        _ => (
            crate::modules::detector::HsvDetector::new(camera).candidates(&frame),
            0.0,
        ),
    };
    let geometry = crate::vision::geometry::CameraGeometry::from_profile(&profile);
    let rows: Vec<serde_json::Value> = candidates
        .iter()
        .map(|c| {
            let [x, y, w, h] = c.box_px.map(f64::from);
            let at = c.range_m.map(|z| {
                let (f, l, up) = geometry.to_robot(x + w / 2.0, y + h / 2.0, z);
                serde_json::json!({ "forward_m": f, "left_m": l, "up_m": up })
            });
            serde_json::json!({
                "box_px": c.box_px, "score": c.score, "sensor": c.score >= threshold,
                "range_m": c.range_m, "position_robot": at,
            })
        })
        .collect();
    if let Some(out) = &args.png {
        let mut canvas = image::RgbImage::from_raw(width, height, frame.rgb.clone())
            .expect("the frame holds the image's own pixels");
        for c in &candidates {
            let colour = if c.score >= threshold {
                image::Rgb([0, 220, 0])
            } else {
                image::Rgb([230, 0, 0])
            };
            let [x, y, w, h] = c.box_px;
            let rect = imageproc::rect::Rect::at(x as i32 - 2, y as i32 - 2).of_size(w + 4, h + 4);
            imageproc::drawing::draw_hollow_rect_mut(&mut canvas, rect, colour);
        }
        if let Err(o) = write_png(&image::DynamicImage::ImageRgb8(canvas), out) {
            return o;
        }
    }
    let sensors = rows.iter().filter(|r| r["sensor"] == true).count();
    if args.json {
        let out = serde_json::json!({
            "image": args.image.display().to_string(),
            "detector": kind.name(),
            "threshold": threshold,
            "candidates": rows,
            "sensors": sensors,
        });
        println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
        return Outcome::Ok;
    }
    println!(
        "{}: {sensors} sensor{} among {} blue region{} of sensor size (detector {})",
        args.image.display(),
        if sensors == 1 { "" } else { "s" },
        candidates.len(),
        if candidates.len() == 1 { "" } else { "s" },
        kind.name()
    );
    for (c, r) in candidates.iter().zip(&rows) {
        let [x, y, w, h] = c.box_px;
        let at = match &r["position_robot"] {
            serde_json::Value::Null => String::new(),
            p => format!(
                ", {:.2} m ahead, {:.2} m left, {:.2} m up",
                p["forward_m"].as_f64().unwrap_or(f64::NAN),
                p["left_m"].as_f64().unwrap_or(f64::NAN),
                p["up_m"].as_f64().unwrap_or(f64::NAN)
            ),
        };
        println!(
            "  {} box x {x} y {y} w {w} h {h}, score {:.3}{at}",
            if c.score >= threshold {
                "sensor  "
            } else {
                "rejected"
            },
            c.score
        );
    }
    Outcome::Ok
}

pub struct FreeSpaceArgs {
    pub image: PathBuf,
    pub png: PathBuf,
    pub depth: Option<PathBuf>,
    pub mask: Option<PathBuf>,
    pub json: bool,
    pub robot: Option<PathBuf>,
}

/// `rover vision free-space IMAGE --png OUT`: the seed's free-floor
/// pipeline on one image, its fill drawn over the image, and where each
/// column's free floor ends on the floor plane (the profile's camera, its
/// intrinsics scaled to the image's size).
pub fn free_space_cmd(args: &FreeSpaceArgs) -> Outcome {
    use crate::vision::floor::{FloorSettings, floor_view};
    let (mut profile, img) = match (load_profile(args.robot.as_deref()), load_image(&args.image)) {
        (Ok(p), Ok(i)) => (p, i),
        (Err(o), _) | (_, Err(o)) => return o,
    };
    let (width, height) = img.dimensions();
    profile.camera.width_px = width;
    profile.camera.height_px = height;
    let depth_m = match &args.depth {
        Some(d) => match load_depth(d, width, height) {
            Ok(v) => Some(v),
            Err(o) => return o,
        },
        None => None,
    };
    let geometry = crate::vision::geometry::CameraGeometry::from_profile(&profile);
    let settings = FloorSettings::from_profile(&profile);
    let view = floor_view(
        &geometry,
        width,
        height,
        img.as_raw(),
        depth_m.as_deref(),
        &settings,
    );
    if let Some(out) = &args.mask
        && let Err(o) = write_png(
            &image::DynamicImage::ImageLuma8(view.free.mask.clone()),
            out,
        )
    {
        return o;
    }
    // Free floor tinted green, Canny's edges white, and a dot where each
    // sampled column's free floor ends: red on an obstacle, yellow not.
    let mut canvas = img.clone();
    for (p, (m, e)) in canvas
        .pixels_mut()
        .zip(view.free.mask.pixels().zip(view.free.edges.pixels()))
    {
        if e.0[0] != 0 {
            *p = image::Rgb([255, 255, 255]);
        } else if m.0[0] != 0 {
            p.0 = [p.0[0] / 2, p.0[1] / 2 + 100, p.0[2] / 2];
        }
    }
    let tops = view.free.top_rows();
    for c in &view.columns {
        let v = tops[c.u_px as usize].min(height - 1);
        let colour = if c.obstacle_m.is_some() {
            image::Rgb([230, 0, 0])
        } else {
            image::Rgb([240, 200, 0])
        };
        imageproc::drawing::draw_filled_circle_mut(
            &mut canvas,
            (c.u_px as i32, v as i32),
            2,
            colour,
        );
    }
    if let Err(o) = write_png(&image::DynamicImage::ImageRgb8(canvas), &args.png) {
        return o;
    }
    let free_px = view.free.mask.pixels().filter(|p| p.0[0] != 0).count();
    let obstacles = view
        .columns
        .iter()
        .filter(|c| c.obstacle_m.is_some())
        .count();
    if args.json {
        let columns: Vec<serde_json::Value> = view
            .columns
            .iter()
            .map(|c| {
                serde_json::json!({
                    "u_px": c.u_px,
                    "top_row_px": tops[c.u_px as usize],
                    "free_to_robot": { "forward_m": c.free_to_m.0, "left_m": c.free_to_m.1 },
                    "obstacle": c.obstacle_m.is_some(),
                    "obstacle_robot": c.obstacle_m.map(|(f, l)| serde_json::json!({ "forward_m": f, "left_m": l })),
                })
            })
            .collect();
        let out = serde_json::json!({
            "image": args.image.display().to_string(),
            "depth": args.depth.as_ref().map(|d| d.display().to_string()),
            "free_fraction": free_px as f64 / f64::from(width * height),
            "range_m": settings.range_m,
            "columns": columns,
            "obstacle_columns": obstacles,
        });
        println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
        return Outcome::Ok;
    }
    let nearest = view
        .columns
        .iter()
        .filter_map(|c| c.obstacle_m)
        .map(|(f, l)| f.hypot(l))
        .fold(f64::INFINITY, f64::min);
    println!(
        "{}: {:.1} % of the image is free floor; {obstacles} of {} sampled columns end at an obstacle within {} m{}{}; written to {}",
        args.image.display(),
        100.0 * free_px as f64 / f64::from(width * height),
        view.columns.len(),
        settings.range_m,
        if nearest.is_finite() {
            format!(", the nearest {nearest:.2} m from the robot's centre")
        } else {
            String::new()
        },
        if depth_m.is_none() {
            " (no depth: every edge counts, as in the seed)"
        } else {
            ""
        },
        args.png.display()
    );
    Outcome::Ok
}

/// `rover vision frame WORLD --pose X,Y,DEG --png OUT`: what the simulated
/// camera sees from a pose (the seed robot's camera).
pub fn frame_cmd(
    world_file: &Path,
    pose: (f64, f64, f64),
    png: &Path,
    depth: Option<&Path>,
) -> Outcome {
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
    let (width, height) = (frame.width, frame.height);
    if let Err(o) = write_frame(frame, png, depth) {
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

/// A camera frame as a PNG, and its depth as a 16-bit PNG in millimetres
/// (0 = no return, as the RealSense writes it).
pub(crate) fn write_frame(
    frame: crate::robot::CameraFrame,
    png: &Path,
    depth: Option<&Path>,
) -> Result<(), Outcome> {
    if let Some(out) = depth {
        let mm: Vec<u16> = frame
            .depth_m
            .iter()
            .map(|z| (z * 1000.0).round().clamp(0.0, 65535.0) as u16)
            .collect();
        let Some(d) = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(
            frame.width as u32,
            frame.height as u32,
            mm,
        ) else {
            eprintln!("error: the depth image has the wrong size");
            return Err(Outcome::IoError);
        };
        write_png(&image::DynamicImage::ImageLuma16(d), out)?;
    }
    let Some(img) = image::RgbImage::from_raw(frame.width as u32, frame.height as u32, frame.rgb)
    else {
        eprintln!("error: the frame has the wrong size");
        return Err(Outcome::IoError);
    };
    write_png(&image::DynamicImage::ImageRgb8(img), png)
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
