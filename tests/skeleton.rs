//! Skeletons equal scikit-image's pixel for pixel.
//!
//! The fixtures in `tests/fixtures/skeleton/` come from
//! `scripts/skeleton_reference.py` (scikit-image 0.26.0): for every
//! `NAME.input.png`, the three methods' outputs and, for the small images,
//! the squared distance medial_axis returns. Regenerate them with that script.

use rover::exit::Outcome;
use rover::plan::skeleton::{
    DEFAULT_TIEBREAK_SEED, Method, lee, medial_axis, medial_axis_with_distance, numpy_permutation,
    skeletonize, squared_distance_to_background, zhang,
};
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/skeleton")
}

/// A binary mask from an 8-bit greyscale PNG (non-zero = true).
struct Mask {
    width: usize,
    height: usize,
    pixels: Vec<bool>,
}

fn read_mask(path: &Path) -> Mask {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let decoder = png::Decoder::new(std::io::BufReader::new(file));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buffer = vec![0; reader.output_buffer_size().expect("a size")];
    let info = reader.next_frame(&mut buffer).expect("a frame");
    assert_eq!(
        info.color_type,
        png::ColorType::Grayscale,
        "{}",
        path.display()
    );
    assert_eq!(info.bit_depth, png::BitDepth::Eight, "{}", path.display());
    let (width, height) = (info.width as usize, info.height as usize);
    let mut pixels = Vec::with_capacity(width * height);
    for row in buffer.chunks(info.line_size).take(height) {
        pixels.extend(row[..width].iter().map(|&v| v != 0));
    }
    Mask {
        width,
        height,
        pixels,
    }
}

/// The fixture names (`NAME` of each `NAME.input.png`), sorted.
fn fixture_names() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(fixtures())
        .expect("the fixture folder")
        .filter_map(|e| {
            let name = e.ok()?.file_name().into_string().ok()?;
            Some(name.strip_suffix(".input.png")?.to_string())
        })
        .collect();
    names.sort();
    names
}

/// "" when equal; otherwise the count of differing pixels and the first few.
fn differences(width: usize, got: &[bool], want: &[bool]) -> String {
    if got.len() != want.len() {
        return format!("{} pixels, expected {}", got.len(), want.len());
    }
    let diffs: Vec<usize> = (0..got.len()).filter(|&i| got[i] != want[i]).collect();
    if diffs.is_empty() {
        return String::new();
    }
    let first: Vec<String> = diffs
        .iter()
        .take(8)
        .map(|&i| {
            let (row, col) = (i / width, i % width);
            format!(
                "(row {row}, col {col}): rover {} skimage {}",
                u8::from(got[i]),
                u8::from(want[i])
            )
        })
        .collect();
    format!("{} pixels differ; first: {}", diffs.len(), first.join("; "))
}

fn check_method(method: Method, suffix: &str) {
    let names = fixture_names();
    assert!(names.len() >= 15, "fixtures missing: {names:?}");
    let mut failures = Vec::new();
    for name in &names {
        let input = read_mask(&fixtures().join(format!("{name}.input.png")));
        let want = read_mask(&fixtures().join(format!("{name}.{suffix}.png")));
        assert_eq!(
            (want.width, want.height),
            (input.width, input.height),
            "{name}"
        );
        let got = skeletonize(method, input.width, input.height, &input.pixels);
        let diff = differences(input.width, &got, &want.pixels);
        if !diff.is_empty() {
            failures.push(format!(
                "{name} ({} x {}): {diff}",
                input.width, input.height
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{method} differs from scikit-image:\n{}",
        failures.join("\n")
    );
}

#[test]
fn zhang_equals_skimage_skeletonize() {
    check_method(Method::Zhang, "zhang");
}

#[test]
fn lee_equals_skimage_skeletonize_lee() {
    check_method(Method::Lee, "lee");
}

#[test]
fn medial_axis_equals_skimage_medial_axis_seed_0() {
    assert_eq!(DEFAULT_TIEBREAK_SEED, 0, "the fixtures use rng=0");
    check_method(Method::MedialAxis, "medial_axis");
}

#[test]
fn medial_axis_distance_equals_scipy_edt() {
    let mut checked = 0;
    for name in fixture_names() {
        let path = fixtures().join(format!("{name}.medial_d2.txt"));
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        let want: Vec<u64> = text
            .split_whitespace()
            .map(|v| v.parse().expect("an integer"))
            .collect();
        let input = read_mask(&fixtures().join(format!("{name}.input.png")));
        let d2 = squared_distance_to_background(input.width, input.height, &input.pixels);
        assert_eq!(d2, want, "{name}: squared distance");
        let both = medial_axis_with_distance(input.width, input.height, &input.pixels, 0);
        let sqrt: Vec<f64> = want.iter().map(|&v| (v as f64).sqrt()).collect();
        assert_eq!(both.distance, sqrt, "{name}: distance");
        assert_eq!(
            both.skeleton,
            medial_axis(input.width, input.height, &input.pixels, 0),
            "{name}"
        );
        checked += 1;
    }
    assert!(checked >= 10, "only {checked} distance fixtures");
}

#[test]
fn tiebreak_permutation_equals_numpy_default_rng() {
    let text = std::fs::read_to_string(fixtures().join("numpy_rng.txt")).expect("numpy_rng.txt");
    let mut lines = 0;
    for line in text.lines() {
        let (head, values) = line.split_once(':').expect("`seed n: values`");
        let mut head = head
            .split_whitespace()
            .map(|v| v.parse::<u64>().expect("a number"));
        let (seed, n) = (head.next().expect("seed"), head.next().expect("n"));
        let want: Vec<usize> = values
            .split_whitespace()
            .map(|v| v.parse().expect("a number"))
            .collect();
        assert_eq!(
            numpy_permutation(seed, n as usize),
            want,
            "seed {seed}, n {n}"
        );
        lines += 1;
    }
    assert!(lines >= 5);
}

/// Every method on an image; each skeleton must be a subset of the foreground.
fn all_methods(width: usize, height: usize, image: &[bool]) -> [Vec<bool>; 3] {
    let out = [
        zhang(width, height, image),
        lee(width, height, image),
        medial_axis(width, height, image, 7),
    ];
    for (skeleton, name) in out.iter().zip(["zhang", "lee", "medial axis"]) {
        assert_eq!(skeleton.len(), image.len(), "{name} {width} x {height}");
        for (i, (&s, &f)) in skeleton.iter().zip(image).enumerate() {
            assert!(
                !s || f,
                "{name} {width} x {height}: pixel {i} is skeleton but background"
            );
        }
    }
    out
}

#[test]
fn empty_image_has_empty_skeleton() {
    for (w, h) in [(16, 16), (1, 1), (1, 9), (9, 1), (3, 3)] {
        for skeleton in all_methods(w, h, &vec![false; w * h]) {
            assert!(skeleton.iter().all(|&s| !s), "{w} x {h}");
        }
    }
}

#[test]
fn degenerate_sizes_do_not_panic() {
    for (w, h) in [
        (0, 0),
        (0, 5),
        (5, 0),
        (1, 1),
        (1, 7),
        (7, 1),
        (2, 1),
        (1, 2),
        (2, 2),
    ] {
        all_methods(w, h, &vec![true; w * h]);
    }
    // A single pixel is its own skeleton by every method.
    for skeleton in all_methods(1, 1, &[true]) {
        assert_eq!(skeleton, [true]);
    }
    // A 1-pixel-wide line is its own skeleton by every method.
    for skeleton in all_methods(1, 6, &[true; 6]) {
        assert_eq!(skeleton, [true; 6]);
    }
    assert!(squared_distance_to_background(0, 0, &[]).is_empty());
}

#[test]
fn image_of_the_wrong_length_gives_background_not_a_panic() {
    let image = [true; 5];
    for method in Method::ALL {
        assert_eq!(skeletonize(method, 2, 2, &image), [false; 5], "{method}");
        assert_eq!(
            skeletonize(method, usize::MAX, 2, &image),
            [false; 5],
            "{method}"
        );
    }
    assert!(squared_distance_to_background(2, 2, &image).is_empty());
}

#[test]
fn random_images_give_subsets_of_the_foreground() {
    // A small LCG, so the test needs no RNG crate and is the same everywhere.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as u32
    };
    for round in 0..40 {
        let (w, h) = (1 + (next() % 24) as usize, 1 + (next() % 24) as usize);
        let density = next() % 100;
        let image: Vec<bool> = (0..w * h).map(|_| next() % 100 < density).collect();
        let [z, l, m] = all_methods(w, h, &image);
        // Thinning never empties a non-empty component.
        let any = image.iter().any(|&v| v);
        assert_eq!(z.iter().any(|&v| v), any, "zhang round {round}");
        assert_eq!(l.iter().any(|&v| v), any, "lee round {round}");
        assert_eq!(m.iter().any(|&v| v), any, "medial axis round {round}");
    }
}

#[test]
fn method_names_parse() {
    for method in Method::ALL {
        assert_eq!(method.name().parse::<Method>(), Ok(method));
    }
    assert_eq!("medial-axis".parse::<Method>(), Ok(Method::MedialAxis));
    let err = "medial_axis".parse::<Method>().unwrap_err();
    assert_eq!(err.0, "medial_axis");
    assert!(err.to_string().contains("zhang, lee, medial-axis"));
}

// ---- `rover map skeleton` (the command body; cli.rs only dispatches) ----

/// The exit code an outcome maps to (`Outcome` is neither `Debug` nor `PartialEq`).
fn exit(outcome: Outcome) -> u8 {
    match outcome {
        Outcome::Ok => 0,
        Outcome::Invalid => 1,
        Outcome::IoError => 2,
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rover-skeleton-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a scratch folder");
    dir
}

fn write_grey_png(path: &Path, width: u32, height: u32, pixels: &[u8]) {
    let file = std::fs::File::create(path).expect("create");
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().expect("header");
    writer.write_image_data(pixels).expect("data");
    writer.finish().expect("finish");
}

#[test]
fn command_writes_the_skimage_skeleton() {
    let dir = scratch("ok");
    let input = fixtures().join("l_shape.input.png");
    for (method, suffix) in [
        (Method::Zhang, "zhang"),
        (Method::Lee, "lee"),
        (Method::MedialAxis, "medial_axis"),
    ] {
        let out = dir.join(format!("{suffix}.png"));
        assert_eq!(exit(rover::cmd::skeleton::run(&input, &out, method)), 0);
        let got = read_mask(&out);
        let want = read_mask(&fixtures().join(format!("l_shape.{suffix}.png")));
        assert_eq!(
            differences(got.width, &got.pixels, &want.pixels),
            "",
            "{method}"
        );
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn command_reads_pgm_with_two_levels() {
    let dir = scratch("pgm");
    let input = dir.join("bar.pgm");
    // A 5 x 3 bar of grey 254 on black: Zhang leaves the middle row.
    let mut bytes = b"P5\n7 5\n255\n".to_vec();
    for row in 0..5 {
        for col in 0..7 {
            bytes.push(if (1..4).contains(&row) && (1..6).contains(&col) {
                254
            } else {
                0
            });
        }
    }
    std::fs::write(&input, bytes).expect("write");
    let out = dir.join("bar.png");
    assert_eq!(
        exit(rover::cmd::skeleton::run(&input, &out, Method::Zhang)),
        0
    );
    let got = read_mask(&out);
    let mut image = vec![false; 35];
    for row in 1..4 {
        for col in 1..6 {
            image[row * 7 + col] = true;
        }
    }
    assert_eq!(got.pixels, zhang(7, 5, &image));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn command_refuses_a_non_binary_image() {
    let dir = scratch("grey");
    let input = dir.join("map.png");
    write_grey_png(&input, 3, 1, &[0, 205, 254]);
    let out = dir.join("out.png");
    assert_eq!(
        exit(rover::cmd::skeleton::run(&input, &out, Method::Lee)),
        1
    );
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn command_refuses_bytes_that_are_not_an_image() {
    let dir = scratch("junk");
    let out = dir.join("out.png");
    for (name, bytes) in [
        ("junk.png", b"not a png".as_slice()),
        ("junk.pgm", b"P5\n2 2\n255\n\x00".as_slice()),
        ("empty.png", b"".as_slice()),
    ] {
        let input = dir.join(name);
        std::fs::write(&input, bytes).expect("write");
        assert_eq!(
            exit(rover::cmd::skeleton::run(&input, &out, Method::Zhang)),
            1,
            "{name}"
        );
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn command_missing_input_or_unwritable_output_is_an_io_error() {
    let dir = scratch("io");
    let missing = dir.join("missing.png");
    let out = dir.join("out.png");
    assert_eq!(
        exit(rover::cmd::skeleton::run(&missing, &out, Method::Zhang)),
        2
    );
    let input = fixtures().join("ring.input.png");
    let nowhere = dir.join("no/such/folder/out.png");
    assert_eq!(
        exit(rover::cmd::skeleton::run(&input, &nowhere, Method::Zhang)),
        2
    );
    let _ = std::fs::remove_dir_all(dir);
}
