//! Vision stage one against OpenCV: the sensor-blue mask equals
//! `cv2.inRange` on `COLOR_RGB2HSV` pixel for pixel, and the outer contours
//! equal `cv2.findContours(RETR_EXTERNAL, CHAIN_APPROX_NONE)` within one
//! pixel, on simulator frames and on real photographs. The references are
//! made by `scripts/vision_reference.py`; the images' sources are in
//! `tests/fixtures/vision/SOURCES.md`.
//!
//! The free-floor pipeline (`rover::vision::free_floor`) against OpenCV
//! too: the grey equals `cvtColor(COLOR_RGB2GRAY)`, the edges
//! `Canny(medianBlur(grey, 5), 50, 150)`, and the mask the same pipeline in
//! OpenCV and numpy, references from `scripts/free_floor_reference.py`.

mod common;
use common::*;
use rover::vision::free_floor::{FreeFloorParams, canny, free_floor, median_blur, to_grey};
use rover::vision::{blobs, segment};

const IMAGES: [&str; 4] = ["plant-pump-1", "plant-blue-bin", "astronaut", "coffee"];

fn fixture(name: &str) -> std::path::PathBuf {
    root().join("tests/fixtures/vision").join(name)
}

fn rgb(name: &str) -> image::RgbImage {
    image::open(fixture(&format!("{name}.png")))
        .expect("fixture image")
        .to_rgb8()
}

#[test]
fn mask_equals_opencv_in_range() {
    let range = rover::profile::RobotProfile::default().camera.sensor_hsv;
    for name in IMAGES {
        let mask = segment(&rgb(name), &range);
        let reference = image::open(fixture(&format!("{name}.mask-opencv.png")))
            .unwrap()
            .to_luma8();
        assert_eq!(mask.dimensions(), reference.dimensions(), "{name}");
        let differ = mask
            .pixels()
            .zip(reference.pixels())
            .filter(|(a, b)| a != b)
            .count();
        let on = mask.pixels().filter(|p| p.0[0] > 0).count();
        println!("{name}: {on} mask pixels, {differ} differ from OpenCV");
        assert_eq!(differ, 0, "{name}");
    }
}

#[derive(serde::Deserialize)]
struct CvContour {
    box_px: [u32; 4],
    area_px: f64,
    points: Vec<(u32, u32)>,
}

/// Every point of `a` lies within one pixel (either axis) of a point of `b`.
fn within_one_px(a: &[(u32, u32)], b: &[(u32, u32)]) -> bool {
    a.iter().all(|p| {
        b.iter()
            .any(|q| p.0.abs_diff(q.0) <= 1 && p.1.abs_diff(q.1) <= 1)
    })
}

#[test]
fn contours_equal_opencv_find_contours_within_one_pixel() {
    let range = rover::profile::RobotProfile::default().camera.sensor_hsv;
    for name in IMAGES {
        let mask = segment(&rgb(name), &range);
        let mut ours = blobs(&mask, 0.0);
        let text =
            std::fs::read_to_string(fixture(&format!("{name}.contours-opencv.json"))).unwrap();
        let mut theirs: Vec<CvContour> = serde_json::from_str(&text).unwrap();
        assert_eq!(ours.len(), theirs.len(), "{name}: number of outer contours");
        let key = |b: &[u32; 4]| (b[1], b[0], b[2], b[3]);
        ours.sort_by_key(|b| key(&b.box_px));
        theirs.sort_by_key(|c| key(&c.box_px));
        let mut worst_area = 0.0f64;
        for (o, t) in ours.iter().zip(&theirs) {
            for k in 0..4 {
                assert!(
                    o.box_px[k].abs_diff(t.box_px[k]) <= 1,
                    "{name}: box {:?} vs OpenCV {:?}",
                    o.box_px,
                    t.box_px
                );
            }
            assert!(
                within_one_px(&o.contour, &t.points) && within_one_px(&t.points, &o.contour),
                "{name}: contour at {:?} differs by more than a pixel",
                o.box_px
            );
            worst_area = worst_area.max((o.area_px - t.area_px).abs());
        }
        println!(
            "{name}: {} outer contours agree within 1 px; largest area difference {worst_area} px²",
            ours.len()
        );
    }
}

#[test]
fn detect_finds_the_sensor_and_the_bin_alike_and_nothing_in_the_coffee() {
    let r = rover(&[
        "vision",
        "detect",
        "--json",
        "--detector",
        "hsv",
        fixture("plant-pump-1.png").to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    let boxes: Vec<_> = v["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["box_px"].clone())
        .collect();
    // pump-1 straight ahead, and the blue bin at the left edge: stage one
    // cannot tell them apart (stage two, `mobilenet`, can).
    assert_eq!(boxes.len(), 2, "{boxes:?}");
    assert!(
        boxes.contains(&serde_json::json!([310, 144, 20, 23])),
        "{boxes:?}"
    );
    let r = rover(&["vision", "detect", fixture("coffee.png").to_str().unwrap()]);
    assert_eq!(r.code, 0);
    assert!(r.stdout.contains("among 0 blue regions"), "{}", r.stdout);
}

#[test]
fn frame_renders_what_the_camera_sees_and_segment_writes_the_mask() {
    let dir = temp_dir("vision-frame");
    let frame = dir.join("f.png");
    let r = rover(&[
        "vision",
        "frame",
        "maps/plant.world.yaml",
        "--pose",
        "6.5,1.42,0",
        "--png",
        frame.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    // Deterministic: the same frame as the fixture. (`plant-pump-1.png`,
    // which the OpenCV references were made from, is the flat renderer's.)
    assert_eq!(
        image::open(&frame).unwrap().to_rgb8(),
        rgb("plant-pump-1-textured"),
        "the renderer changed: write the fixture again with `rover vision frame`"
    );
    let mask = dir.join("m.png");
    let r = rover(&[
        "vision",
        "segment",
        frame.to_str().unwrap(),
        "--png",
        mask.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("4822 of 307200 pixels"), "{}", r.stdout);
}

#[test]
fn bad_images_are_clear_errors() {
    let dir = temp_dir("vision-bad");
    let empty = dir.join("empty.png");
    std::fs::write(&empty, b"").unwrap();
    let truncated = dir.join("truncated.png");
    let bytes = std::fs::read(fixture("plant-pump-1.png")).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 3]).unwrap();
    let text = dir.join("text.png");
    std::fs::write(&text, b"not an image at all").unwrap();
    for (file, code) in [
        (dir.join("missing.png"), 2),
        (empty, 1),
        (truncated, 1),
        (text, 1),
    ] {
        let r = rover(&["vision", "detect", file.to_str().unwrap()]);
        assert_eq!(r.code, code, "{}: {}", file.display(), r.stderr);
        assert!(
            r.stderr
                .contains(file.file_name().unwrap().to_str().unwrap()),
            "{}",
            r.stderr
        );
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    }
    let r = rover(&[
        "vision",
        "frame",
        "maps/plant.world.yaml",
        "--pose",
        "1,2",
        "--png",
        "x.png",
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
}

/// A folder where `rover vision detect --detector mobilenet` finds this
/// model (and card) as `models/sensor-detector.onnx`.
fn model_workspace(name: &str, model: Option<&str>, card: bool) -> std::path::PathBuf {
    let dir = temp_dir(name);
    std::fs::create_dir_all(dir.join("models")).unwrap();
    if let Some(m) = model {
        let from = fixture(&format!("models/{m}.onnx"));
        std::fs::copy(&from, dir.join("models/sensor-detector.onnx")).unwrap();
        if card {
            std::fs::copy(
                from.with_extension("json"),
                dir.join("models/sensor-detector.json"),
            )
            .unwrap();
        }
    }
    dir
}

#[test]
fn bad_models_and_a_missing_runtime_are_clear_errors() {
    let image = fixture("plant-pump-1.png");
    let args = [
        "vision",
        "detect",
        image.to_str().unwrap(),
        "--detector",
        "mobilenet",
    ];
    for (name, model, card, expect) in [
        (
            "corrupt",
            Some("corrupt"),
            true,
            "is not a usable ONNX model",
        ),
        (
            "wrong-input",
            Some("wrong-input"),
            true,
            "rover feeds float32 [N, 3, 64, 64] crops",
        ),
        (
            "no-card",
            Some("wrong-input"),
            false,
            "cannot read the model card",
        ),
    ] {
        let dir = model_workspace(&format!("vision-model-{name}"), model, card);
        let r = rover_in(&dir, &args);
        assert_eq!(r.code, 1, "{name}: {}", r.stderr);
        assert!(r.stderr.contains(expect), "{name}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{name}: {}", r.stderr);
    }
    // The runtime library: a wrong ORT_DYLIB_PATH says what to install.
    let dir = model_workspace("vision-model-no-ort", Some("wrong-input"), true);
    let r = rover_env(
        &dir,
        &args,
        &[("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so")],
    );
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.stderr
            .contains("pip install --no-deps --target .ort onnxruntime==1.31.1"),
        "{}",
        r.stderr
    );
    // A module that cannot start stops `rover exec` before the robot moves (tests/modules.rs).
}

#[test]
fn depth_must_match_the_colour_image() {
    let dir = temp_dir("vision-depth");
    let (png, depth) = (dir.join("f.png"), dir.join("d.png"));
    let r = rover(&[
        "vision",
        "frame",
        "maps/plant.world.yaml",
        "--pose",
        "7.0,1.4,0",
        "--png",
        png.to_str().unwrap(),
        "--depth",
        depth.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    // With depth, each candidate has a position: pump-1 is 0.97 m ahead of
    // the lens at (7.0, 1.4), 0.5 m up.
    let r = rover(&[
        "vision",
        "detect",
        "--json",
        "--detector",
        "hsv",
        png.to_str().unwrap(),
        "--depth",
        depth.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    let ahead = v["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|c| c["position_robot"]["forward_m"].as_f64())
        .map(|f| (f - 0.97).abs())
        .fold(f64::INFINITY, f64::min);
    assert!(ahead < 0.05, "{v}");
    // A depth image of another size, or with colour channels, is refused.
    for (bad, expect) in [
        (fixture("coffee.png"), "must be aligned and the same size"),
        (png.clone(), "a depth image has one channel"),
    ] {
        let r = rover(&[
            "vision",
            "detect",
            png.to_str().unwrap(),
            "--depth",
            bad.to_str().unwrap(),
        ]);
        assert_eq!(r.code, 1, "{}", r.stderr);
        assert!(r.stderr.contains(expect), "{}", r.stderr);
    }
}

#[test]
fn the_built_in_model_keeps_the_sensor_and_rejects_the_bin() {
    // No workspace model here: rover's own, built in.
    let dir = model_workspace("vision-built-in", None, false);
    for (image, sensors) in [("plant-pump-1-textured.png", 1), ("coffee.png", 0)] {
        let r = rover_in(
            &dir,
            &[
                "vision",
                "detect",
                "--json",
                fixture(image).to_str().unwrap(),
            ],
        );
        assert_eq!(r.code, 0, "{}", r.stderr);
        let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
        assert_eq!(v["detector"], "mobilenet");
        assert_eq!(v["sensors"], sensors, "{image}: {v}");
    }
    // A blue bin filling the view is a candidate, and rejected.
    let (png, _) = (dir.join("bin.png"), ());
    let r = rover(&[
        "vision",
        "frame",
        "maps/plant.world.yaml",
        "--pose",
        "8.6,4.0,0",
        "--png",
        png.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let r = rover_in(&dir, &["vision", "detect", "--json", png.to_str().unwrap()]);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert!(!v["candidates"].as_array().unwrap().is_empty(), "{v}");
    assert_eq!(v["sensors"], 0, "{v}");
}

/// Every colour fixture, the simulator's and the photographs.
const FREE_FLOOR_IMAGES: [&str; 7] = [
    "plant-pump-1",
    "plant-pump-1-textured",
    "plant-blue-bin",
    "plant-cable-tray",
    "plant-pallet",
    "astronaut",
    "coffee",
];

fn opencv_reference(name: &str, what: &str) -> image::GrayImage {
    image::open(fixture(&format!("{name}.{what}-opencv.png")))
        .unwrap_or_else(|e| {
            panic!("{name}.{what}-opencv.png: {e} (scripts/free_floor_reference.py)")
        })
        .to_luma8()
}

fn differing(a: &image::GrayImage, b: &image::GrayImage) -> usize {
    assert_eq!(a.dimensions(), b.dimensions());
    a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count()
}

#[test]
fn grey_equals_opencv_rgb2gray() {
    for name in FREE_FLOOR_IMAGES {
        let img = rgb(name);
        let grey = to_grey(img.width(), img.height(), img.as_raw());
        let differ = differing(&grey, &opencv_reference(name, "grey"));
        println!("{name}: {differ} grey pixels differ from OpenCV");
        assert_eq!(differ, 0, "{name}");
    }
}

#[test]
fn the_median_network_is_imageprocs_median() {
    // The fixtures, and small odd sizes where the replicated border is most of the image.
    let mut images: Vec<image::GrayImage> = FREE_FLOOR_IMAGES
        .iter()
        .map(|name| opencv_reference(name, "grey"))
        .collect();
    for (w, h) in [(1, 1), (2, 3), (5, 5), (33, 7), (70, 40)] {
        images.push(image::GrayImage::from_fn(w, h, |x, y| {
            let hash =
                (x.wrapping_mul(2654435761) ^ y.wrapping_mul(40503)).wrapping_mul(2246822519);
            image::Luma([(hash >> 24) as u8])
        }));
    }
    for g in images {
        let reference = imageproc::filter::median_filter(&g, 2, 2);
        assert_eq!(median_blur(&g, 5), reference, "{:?}", g.dimensions());
    }
}

#[test]
fn canny_edges_equal_opencv() {
    let p = FreeFloorParams::default();
    for name in FREE_FLOOR_IMAGES {
        let img = rgb(name);
        let grey = to_grey(img.width(), img.height(), img.as_raw());
        let edges = canny(&median_blur(&grey, p.median_px), p.canny_low, p.canny_high);
        let reference = opencv_reference(name, "edges");
        let differ = differing(&edges, &reference);
        let on = reference.pixels().filter(|q| q.0[0] != 0).count();
        println!("{name}: {on} OpenCV edge pixels, {differ} pixels differ");
        assert_eq!(differ, 0, "{name}");
    }
}

#[test]
fn free_floor_mask_matches_opencv() {
    let p = FreeFloorParams::default();
    for name in FREE_FLOOR_IMAGES {
        let img = rgb(name);
        let ours = free_floor(img.width(), img.height(), img.as_raw(), &p, |_, _| false).mask;
        let theirs = opencv_reference(name, "free-floor");
        assert_eq!(ours.dimensions(), theirs.dimensions(), "{name}");
        let (mut both, mut either) = (0usize, 0usize);
        for (a, b) in ours.pixels().zip(theirs.pixels()) {
            let (a, b) = (a.0[0] != 0, b.0[0] != 0);
            both += usize::from(a && b);
            either += usize::from(a || b);
        }
        let iou = if either == 0 {
            1.0
        } else {
            both as f64 / either as f64
        };
        println!(
            "{name}: free-floor IoU with OpenCV {iou:.6} ({} pixels differ)",
            differing(&ours, &theirs)
        );
        assert!(iou >= 0.99, "{name}: IoU {iou}");
    }
}

#[test]
fn free_space_writes_the_librarys_mask_and_refuses_bad_images() {
    let dir = temp_dir("vision-free-space");
    let image = fixture("plant-cable-tray.png");
    let (png, mask) = (dir.join("out.png"), dir.join("mask.png"));
    let r = rover(&[
        "vision",
        "free-space",
        image.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
        "--mask",
        mask.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let img = rgb("plant-cable-tray");
    let expected = free_floor(
        img.width(),
        img.height(),
        img.as_raw(),
        &FreeFloorParams::default(),
        |_, _| false,
    )
    .mask;
    let written = image::open(&mask).unwrap();
    assert!(
        matches!(written, image::DynamicImage::ImageLuma8(_)),
        "one 8-bit channel"
    );
    assert_eq!(written.to_luma8(), expected, "--mask is the library's mask");
    assert!(png.exists());

    let empty = dir.join("zero-bytes.png");
    std::fs::write(&empty, b"").unwrap();
    let truncated = dir.join("truncated.png");
    let bytes = std::fs::read(&image).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    for (file, code, says) in [
        (dir.join("missing.png"), 2, ""),
        (empty, 1, "not a readable PNG or JPEG image"),
        (truncated, 1, "not a readable PNG or JPEG image"),
    ] {
        let r = rover(&[
            "vision",
            "free-space",
            file.to_str().unwrap(),
            "--png",
            dir.join("never.png").to_str().unwrap(),
        ]);
        assert_eq!(r.code, code, "{}: {}", file.display(), r.stderr);
        assert!(
            r.stderr.contains(file.to_str().unwrap()) && r.stderr.contains(says),
            "{}: {}",
            file.display(),
            r.stderr
        );
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    }
    assert!(
        !dir.join("never.png").exists(),
        "nothing written on an error"
    );
}
