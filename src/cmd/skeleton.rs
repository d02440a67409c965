//! `rover map skeleton IN OUT --method zhang|lee|medial-axis`: the skeleton of
//! a binary image, as scikit-image computes it (see `plan::skeleton`).
//!
//! - Input: a PNG (8-bit or less grey, grey + alpha, RGB, RGBA or palette;
//!   16-bit is reduced to 8) or, when the name ends in `.pgm`, a PGM read by
//!   [`crate::map::Pgm`]. A pixel's value is its grey level, or its RGB
//!   triple (alpha is ignored); any value but black is foreground.
//! - Binary means at most two distinct values. A third is refused (exit 1):
//!   a ROS map, with free, occupied and unknown greys, is the usual case, and
//!   the help line says how to threshold it.
//! - Output: an 8-bit greyscale PNG of the same size, 255 on the skeleton and
//!   0 elsewhere, written to a temporary file beside `OUT` and renamed.
//! - Exit codes: 0 written; 1 the input is not a binary image (undecodable,
//!   empty, too large, or more than two values); 2 a file cannot be read or written.

use crate::diagnostic::Diagnostic;
use crate::exit::{Outcome, eprint_diags};
use crate::map::{MAX_SIDE_PX, Pgm};
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use crate::plan::skeleton::Method;

/// A binary image as read: its size and foreground mask.
struct BinaryImage {
    width: usize,
    height: usize,
    foreground: Vec<bool>,
}

/// Runs `rover map skeleton`; prints errors to stderr, naming the file.
pub fn run(input: &Path, output: &Path, method: Method) -> Outcome {
    let image = match read_binary_image(input) {
        Ok(image) => image,
        Err((outcome, diagnostic)) => {
            eprint_diags(&[diagnostic], None);
            return outcome;
        }
    };
    let began = Instant::now();
    let skeleton =
        crate::plan::skeleton::skeletonize(method, image.width, image.height, &image.foreground);
    let elapsed = began.elapsed();
    if let Err(e) = write_png(output, image.width, image.height, &skeleton) {
        let d = Diagnostic::file_error(output, format!("cannot write the skeleton: {e}"))
            .with_help("check that the folder exists and is writable");
        eprint_diags(&[d], None);
        return Outcome::IoError;
    }
    println!(
        "{}: {} skeleton pixels of {} foreground, {} x {} ({method}, {:.2} ms)",
        output.display(),
        skeleton.iter().filter(|&&s| s).count(),
        image.foreground.iter().filter(|&&f| f).count(),
        image.width,
        image.height,
        elapsed.as_secs_f64() * 1e3,
    );
    Outcome::Ok
}

type ReadError = (Outcome, Diagnostic);

fn invalid(path: &Path, message: impl Into<String>, help: &str) -> ReadError {
    (
        Outcome::Invalid,
        Diagnostic::file_error(path, message).with_help(help),
    )
}

fn read_binary_image(path: &Path) -> Result<BinaryImage, ReadError> {
    let bytes = std::fs::read(path).map_err(|e| {
        (
            Outcome::IoError,
            Diagnostic::file_error(path, format!("cannot read the image: {e}"))
                .with_help("check the path"),
        )
    })?;
    let is_pgm = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("pgm"));
    // Each pixel as one value: grey, or RGB packed into 24 bits.
    let (width, height, values, grey) = if is_pgm {
        let pgm = Pgm::parse(&bytes)
            .map_err(|e| invalid(path, format!("not a PGM image: {e}"), &e.help))?;
        let values = pgm.pixels.iter().map(|&v| u32::from(v)).collect();
        (pgm.width, pgm.height, values, true)
    } else {
        decode_png(path, &bytes)?
    };
    if width == 0 || height == 0 {
        return Err(invalid(
            path,
            "the image has no pixels",
            "give an image at least 1 x 1 pixels",
        ));
    }
    let mut levels: Vec<u32> = Vec::with_capacity(3);
    for &v in &values {
        if !levels.contains(&v) {
            levels.push(v);
            if levels.len() > 2 {
                levels.sort_unstable();
                return Err(invalid(
                    path,
                    format!(
                        "not a binary image: it has more than two values ({}, ...)",
                        levels
                            .iter()
                            .map(|v| describe(*v, grey))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                    "make it black (background) and one other value (foreground); for the \
                     free space of a ROS map (grey 254): `convert map.pgm -threshold 99% free.png`",
                ));
            }
        }
    }
    Ok(BinaryImage {
        width,
        height,
        foreground: values.iter().map(|&v| v != 0).collect(),
    })
}

/// A pixel value as the user would name it.
fn describe(value: u32, grey: bool) -> String {
    if grey {
        value.to_string()
    } else {
        format!("#{value:06x}")
    }
}

/// Width, height, one value a pixel (grey, or `0xRRGGBB`; alpha ignored),
/// and whether the values are grey.
fn decode_png(path: &Path, bytes: &[u8]) -> Result<(usize, usize, Vec<u32>, bool), ReadError> {
    let not_png = |e: png::DecodingError| {
        invalid(
            path,
            format!("not a PNG image: {e}"),
            "give a PNG, or a PGM named `.pgm`",
        )
    };
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let mut reader = decoder.read_info().map_err(not_png)?;
    let (width, height) = {
        let info = reader.info();
        (info.width as usize, info.height as usize)
    };
    if width > MAX_SIDE_PX || height > MAX_SIDE_PX {
        return Err(invalid(
            path,
            format!(
                "the image is {width} x {height} pixels; at most {MAX_SIDE_PX} a side are accepted"
            ),
            "crop or scale the image",
        ));
    }
    let Some(size) = reader.output_buffer_size() else {
        return Err(invalid(
            path,
            "the image is too large",
            "crop or scale the image",
        ));
    };
    let mut buffer = vec![0u8; size];
    let frame = reader.next_frame(&mut buffer).map_err(not_png)?;
    let line = frame.line_size;
    let (channels, grey) = match frame.color_type {
        png::ColorType::Grayscale => (1, true),
        png::ColorType::GrayscaleAlpha => (2, true),
        png::ColorType::Rgb => (3, false),
        png::ColorType::Rgba => (4, false),
        // normalize_to_color8 expands palettes; refuse rather than guess.
        png::ColorType::Indexed => {
            return Err(invalid(
                path,
                "a palette PNG that could not be expanded",
                "save it as greyscale",
            ));
        }
    };
    let mut values = Vec::with_capacity(width * height);
    for row in buffer.chunks(line.max(1)).take(height) {
        for px in row.chunks_exact(channels).take(width) {
            values.push(if grey {
                u32::from(px[0])
            } else {
                u32::from(px[0]) << 16 | u32::from(px[1]) << 8 | u32::from(px[2])
            });
        }
    }
    if values.len() != width * height {
        return Err(invalid(
            path,
            "the PNG raster is shorter than its header says",
            "re-save the image",
        ));
    }
    Ok((width, height, values, grey))
}

/// `mask` as an 8-bit greyscale PNG (255 = true), written beside `path` and renamed over it.
fn write_png(path: &Path, width: usize, height: usize, mask: &[bool]) -> std::io::Result<()> {
    let to_io = |e: png::EncodingError| std::io::Error::other(e.to_string());
    let (w, h) = match (u32::try_from(width), u32::try_from(height)) {
        (Ok(w), Ok(h)) => (w, h),
        _ => return Err(std::io::Error::other("image too large for PNG")),
    };
    let temp = temp_path(path);
    let result = (|| {
        let file = std::fs::File::create(&temp)?;
        let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), w, h);
        encoder.set_color(png::ColorType::Grayscale);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(to_io)?;
        let pixels: Vec<u8> = mask.iter().map(|&s| if s { 255 } else { 0 }).collect();
        writer.write_image_data(&pixels).map_err(to_io)?;
        writer.finish().map_err(to_io)?;
        std::fs::rename(&temp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temp);
    }
    result
}

/// `.NAME.PID.tmp` in the same folder as `path`.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "skeleton.png".to_string());
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}
