//! Vision per 640×480 frame, one core: HSV segmentation, the outer
//! contours, and both, on the simulator's frame in front of `pump-1` and on
//! scikit-image's astronaut photograph (512×512, 106 blue regions); then
//! the whole `mobilenet` detector (stage one, crops, one ONNX Runtime call)
//! on the textured `pump-1` frame (2 candidates) and on the astronaut;
//! and the seed's free-floor pipeline stage by stage (grey, median, Canny,
//! sidefill + morphology, all) on the simulator's cable-tray frame.
//! `scripts/bench_vision_opencv.py` times OpenCV on the same images;
//! `scripts/bench_vision.sh` runs both in one go.
//!
//! Run: `cargo bench --bench vision`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rover::vision::free_floor::{
    FreeFloorParams, canny, dilate_h, erode, erode_h, free_floor, median_blur, sidefill, to_grey,
};
use rover::vision::{blobs, segment};
use std::hint::black_box;

const IMAGES: [&str; 2] = ["plant-pump-1", "astronaut"];

fn bench(c: &mut Criterion) {
    let range = rover::profile::RobotProfile::default().camera.sensor_hsv;
    let mut group = c.benchmark_group("vision");
    for name in IMAGES {
        let path = format!(
            "{}/tests/fixtures/vision/{name}.png",
            env!("CARGO_MANIFEST_DIR")
        );
        let img = image::open(&path).expect("fixture image").to_rgb8();
        let mask = segment(&img, &range);
        group.bench_function(BenchmarkId::new("segment", name), |b| {
            b.iter(|| segment(black_box(&img), &range))
        });
        group.bench_function(BenchmarkId::new("contours", name), |b| {
            b.iter(|| blobs(black_box(&mask), 30.0))
        });
        group.bench_function(BenchmarkId::new("segment+contours", name), |b| {
            b.iter(|| blobs(&segment(black_box(&img), &range), 30.0))
        });
    }
    {
        let path = format!(
            "{}/tests/fixtures/vision/plant-cable-tray.png",
            env!("CARGO_MANIFEST_DIR")
        );
        let img = image::open(&path).expect("fixture image").to_rgb8();
        let (w, h) = img.dimensions();
        let p = FreeFloorParams::default();
        let grey = to_grey(w, h, img.as_raw());
        let blurred = median_blur(&grey, p.median_px);
        let edges = canny(&blurred, p.canny_low, p.canny_high);
        group.bench_function("free_floor/grey", |b| {
            b.iter(|| to_grey(w, h, black_box(img.as_raw())))
        });
        group.bench_function("free_floor/median", |b| {
            b.iter(|| median_blur(black_box(&grey), p.median_px))
        });
        group.bench_function("free_floor/canny", |b| {
            b.iter(|| canny(black_box(&blurred), p.canny_low, p.canny_high))
        });
        group.bench_function("free_floor/sidefill+morph", |b| {
            b.iter(|| {
                let opened = dilate_h(
                    &erode_h(&sidefill(black_box(&edges)), p.open_width_px),
                    p.open_width_px,
                );
                erode(&opened, p.erode_px)
            })
        });
        group.bench_function("free_floor/all", |b| {
            b.iter(|| free_floor(w, h, black_box(img.as_raw()), &p, |_, _| false))
        });
    }
    let camera = rover::profile::RobotProfile::default().camera;
    let mut detector = rover::modules::detector::MobilenetDetector::start(
        &camera,
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")),
    )
    .expect("the mobilenet detector starts (scripts/setup installs ONNX Runtime)");
    for name in ["plant-pump-1-textured", "astronaut"] {
        let path = format!(
            "{}/tests/fixtures/vision/{name}.png",
            env!("CARGO_MANIFEST_DIR")
        );
        let img = image::open(&path).expect("fixture image").to_rgb8();
        let frame = rover::robot::CameraFrame {
            stamp_s: 0.0,
            width: img.width() as usize,
            height: img.height() as usize,
            rgb: img.into_raw(),
            depth_m: Vec::new(),
        };
        group.bench_function(BenchmarkId::new("mobilenet-detector", name), |b| {
            b.iter(|| detector.scored(black_box(&frame)).expect("scores"))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
