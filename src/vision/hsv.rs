//! Stage one of the seed's sensor detection (DESIGN.md §3 row 9, thesis
//! §3): the frame to HSV, a mask of the sensor blue, its outer contours,
//! and the ones too small to be a sensor dropped.
//!
//! The conversion is OpenCV's `COLOR_RGB2HSV` for 8-bit images, to the bit
//! (its fixed-point tables, H in 0..180), and the mask its `inRange`, so
//! thresholds tuned in OpenCV, as the seed's were, carry over unchanged.
//! Contours are imageproc's (Suzuki–Abe, as `findContours`).

use image::{GrayImage, RgbImage};
use imageproc::contours::{BorderType, find_contours};

/// HSV thresholds, inclusive, in OpenCV's 8-bit ranges (H 0..180, S and V 0..255).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HsvRange {
    pub low: [u8; 3],
    pub high: [u8; 3],
}

/// A blue region that may be a sensor.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Blob {
    /// Left, top, width, height in pixels.
    pub box_px: [u32; 4],
    /// Area inside the outer contour (shoelace, as `cv::contourArea`).
    pub area_px: f64,
    /// The outer contour, every border pixel.
    pub contour: Vec<(u32, u32)>,
}

const HSV_SHIFT: i32 = 12;

/// OpenCV's division tables for 8-bit RGB → HSV (`color_hsv.simd.hpp`).
struct Tables {
    sdiv: [i32; 256],
    hdiv: [i32; 256],
}

fn tables() -> &'static Tables {
    static T: std::sync::OnceLock<Tables> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let mut t = Tables {
            sdiv: [0; 256],
            hdiv: [0; 256],
        };
        for i in 1..256 {
            // saturate_cast<int>(double) rounds half to even, as rint does.
            t.sdiv[i] = (f64::from(255 << HSV_SHIFT) / i as f64).round_ties_even() as i32;
            t.hdiv[i] = (f64::from(180 << HSV_SHIFT) / (6.0 * i as f64)).round_ties_even() as i32;
        }
        t
    })
}

/// One pixel, RGB → HSV, exactly as OpenCV's `RGB2HSV_b`.
pub fn rgb_to_hsv(rgb: [u8; 3]) -> [u8; 3] {
    hsv_with(tables(), rgb)
}

#[inline]
fn hsv_with(t: &Tables, rgb: [u8; 3]) -> [u8; 3] {
    let (v8, min8) = (
        rgb[0].max(rgb[1]).max(rgb[2]),
        rgb[0].min(rgb[1]).min(rgb[2]),
    );
    let s = saturation(t, v8, min8);
    [hue(t, rgb, v8, min8), s, v8]
}

/// S of OpenCV's `RGB2HSV_b`; u8 indices keep the table lookups unchecked.
#[inline]
fn saturation(t: &Tables, v: u8, vmin: u8) -> u8 {
    let diff = i32::from(v - vmin);
    ((diff * t.sdiv[usize::from(v)] + (1 << (HSV_SHIFT - 1))) >> HSV_SHIFT) as u8
}

/// H (0..180) of OpenCV's `RGB2HSV_b`.
#[inline]
fn hue(t: &Tables, rgb: [u8; 3], v8: u8, min8: u8) -> u8 {
    let (r, g, b) = (i32::from(rgb[0]), i32::from(rgb[1]), i32::from(rgb[2]));
    let (v, diff) = (i32::from(v8), i32::from(v8 - min8));
    let vr = if v == r { -1 } else { 0 };
    let vg = if v == g { -1 } else { 0 };
    let mut h = (vr & (g - b)) + (!vr & ((vg & (b - r + 2 * diff)) + (!vg & (r - g + 4 * diff))));
    h = (h * t.hdiv[usize::from(v8 - min8)] + (1 << (HSV_SHIFT - 1))) >> HSV_SHIFT;
    if h < 0 {
        h += 180;
    }
    h as u8
}

/// The mask (255 inside the range, 0 outside) of an RGB image: on the raw
/// buffers, with the tables fetched once, and the hue computed only for
/// pixels whose V and S pass (grey walls and floor fail on S).
pub fn segment(image: &RgbImage, range: &HsvRange) -> GrayImage {
    segment_rgb(image.width(), image.height(), image.as_raw(), range)
}

/// [`segment`] on a row-major RGB buffer of `width` × `height` pixels
/// (a camera frame as it comes, without copying it into an image); a
/// buffer of the wrong size gives an empty mask.
pub fn segment_rgb(width: u32, height: u32, rgb: &[u8], range: &HsvRange) -> GrayImage {
    let t = tables();
    let (lo, hi) = (range.low, range.high);
    let pixels = width as usize * height as usize;
    if rgb.len() != 3 * pixels {
        return GrayImage::default();
    }
    let mut out = vec![0u8; pixels];
    for (m, p) in out.iter_mut().zip(rgb.chunks_exact(3)) {
        let rgb = [p[0], p[1], p[2]];
        let (v, vmin) = (
            rgb[0].max(rgb[1]).max(rgb[2]),
            rgb[0].min(rgb[1]).min(rgb[2]),
        );
        if v < lo[2] || v > hi[2] {
            continue;
        }
        let s = saturation(t, v, vmin);
        if s < lo[1] || s > hi[1] {
            continue;
        }
        let h = hue(t, rgb, v, vmin);
        if lo[0] <= h && h <= hi[0] {
            *m = 255;
        }
    }
    GrayImage::from_raw(width, height, out).unwrap_or_default()
}

/// The outer contours of a mask with at least `min_area_px` inside, largest first.
///
/// The mask is framed by one pixel of background first, as OpenCV's
/// `findContours` treats the border: imageproc's border following starts
/// an outer border only where the pixel to the left is background, so a
/// region touching the left edge (a bin half in view) would be missed.
pub fn blobs(mask: &GrayImage, min_area_px: f64) -> Vec<Blob> {
    let mut framed = GrayImage::new(mask.width() + 2, mask.height() + 2);
    image::imageops::replace(&mut framed, mask, 1, 1);
    let mut out: Vec<Blob> = find_contours::<u32>(&framed)
        .into_iter()
        .filter(|c| c.border_type == BorderType::Outer && c.parent.is_none())
        .filter_map(|c| {
            let points: Vec<(u32, u32)> = c.points.iter().map(|p| (p.x - 1, p.y - 1)).collect();
            let area_px = contour_area(&points);
            (area_px >= min_area_px).then(|| Blob {
                box_px: bounding_box(&points),
                area_px,
                contour: points,
            })
        })
        .collect();
    out.sort_by(|a, b| b.area_px.total_cmp(&a.area_px));
    out
}

/// The polygon area of a closed contour (shoelace).
pub fn contour_area(points: &[(u32, u32)]) -> f64 {
    let n = points.len();
    let twice: f64 = (0..n)
        .map(|i| {
            let (a, b) = (points[i], points[(i + 1) % n]);
            f64::from(a.0) * f64::from(b.1) - f64::from(b.0) * f64::from(a.1)
        })
        .sum();
    twice.abs() / 2.0
}

fn bounding_box(points: &[(u32, u32)]) -> [u32; 4] {
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for &(x, y) in points {
        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
    }
    if points.is_empty() {
        return [0; 4];
    }
    [x0, y0, x1 - x0 + 1, y1 - y0 + 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hsv_matches_opencv_on_known_pixels() {
        // Values from cv2.cvtColor(np.uint8([[rgb]]), cv2.COLOR_RGB2HSV).
        assert_eq!(rgb_to_hsv([30, 80, 220]), [112, 220, 220]);
        assert_eq!(rgb_to_hsv([255, 0, 0]), [0, 255, 255]);
        assert_eq!(rgb_to_hsv([0, 255, 0]), [60, 255, 255]);
        assert_eq!(rgb_to_hsv([0, 0, 0]), [0, 0, 0]);
        assert_eq!(rgb_to_hsv([128, 128, 128]), [0, 0, 128]);
    }

    #[test]
    fn a_square_is_one_blob_and_specks_are_dropped() {
        let mut img = RgbImage::from_pixel(40, 30, image::Rgb([150, 150, 148]));
        for y in 5..15 {
            for x in 10..22 {
                img.put_pixel(x, y, image::Rgb([30, 80, 220]));
            }
        }
        img.put_pixel(35, 25, image::Rgb([30, 80, 220]));
        // A region touching the left edge counts too.
        for y in 20..28 {
            for x in 0..6 {
                img.put_pixel(x, y, image::Rgb([30, 80, 220]));
            }
        }
        let range = HsvRange {
            low: [100, 120, 50],
            high: [130, 255, 255],
        };
        let mask = segment(&img, &range);
        assert_eq!(mask.pixels().filter(|p| p.0[0] == 255).count(), 121 + 48);
        let b = blobs(&mask, 20.0);
        assert_eq!(b.len(), 2);
        assert_eq!(b[1].box_px, [0, 20, 6, 8]);
        assert_eq!(b[0].box_px, [10, 5, 12, 10]);
        // The contour runs through the border pixels' centres: 11 × 9.
        assert_eq!(b[0].area_px, 99.0);
    }
}
