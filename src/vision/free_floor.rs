//! The seed's free-floor pipeline (DESIGN.md §8, thesis §8.2): grey →
//! median blur → Canny edges → "sidefill" (each column filled from the
//! bottom up to its first edge) → a horizontal erode then dilate, which
//! removes the narrow columns that leak up through gaps in an edge → a
//! last erode, so the fill keeps off the edges. The top of each column's
//! fill is the farthest floor the camera sees there.
//!
//! Each step is OpenCV's, to the pixel where that is cheap to be: the grey
//! is `COLOR_RGB2GRAY`'s fixed point, the median imageproc's (edge
//! replicated, as `medianBlur`), Canny a port of OpenCV's (3×3 Sobel with
//! replicated borders, L1 magnitude, its 22.5°/67.5° sectors in fixed
//! point, 8-connected hysteresis) — imageproc's `canny` blurs with a
//! Gaussian first, which the seed replaced by the median — and the
//! morphology OpenCV's with its default border (the border never erodes).
//! `tests/vision.rs` checks the masks against `scripts/free_floor_reference.py`.
//!
//! Not in the seed: [`sidefill_with`] asks, at each edge, whether it is a
//! floor marking (tile seams, painted lines) to be filled past; with a
//! depth image [`super::floor`] answers from the depth.

use image::GrayImage;

/// The pipeline's settings. The seed names the steps but not their sizes
/// (thesis §8.2); these are rover's, chosen on the simulator's frames.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FreeFloorParams {
    /// Median window side, odd. 5 removes the floor's grain and speckle
    /// noise and keeps a 1 px seam a 3 px one.
    pub median_px: u32,
    /// Canny's hysteresis thresholds on the L1 gradient (OpenCV's units).
    pub canny_low: f64,
    pub canny_high: f64,
    /// Width of the horizontal erode/dilate, odd: leaks narrower than this
    /// through a broken edge are removed.
    pub open_width_px: u32,
    /// Side of the last erode, odd.
    pub erode_px: u32,
}

impl Default for FreeFloorParams {
    fn default() -> Self {
        FreeFloorParams {
            median_px: 5,
            canny_low: 50.0,
            canny_high: 150.0,
            open_width_px: 7,
            erode_px: 3,
        }
    }
}

impl FreeFloorParams {
    /// Why these settings cannot run, if they cannot.
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in [
            ("median_px", self.median_px),
            ("open_width_px", self.open_width_px),
            ("erode_px", self.erode_px),
        ] {
            if v == 0 || v % 2 == 0 || v > 31 {
                return Err(format!("`{name}` must be odd and 1..31, not {v}"));
            }
        }
        if !(self.canny_low >= 0.0 && self.canny_low <= self.canny_high) {
            return Err(format!(
                "`canny_low` ({}) must be at least 0 and at most `canny_high` ({})",
                self.canny_low, self.canny_high
            ));
        }
        Ok(())
    }
}

/// What the pipeline made of one frame.
#[derive(Debug, Clone)]
pub struct FreeFloor {
    /// Canny's edges (255) of the blurred grey.
    pub edges: GrayImage,
    /// Free floor (255) after the morphology.
    pub mask: GrayImage,
}

impl FreeFloor {
    /// Per column, the row of the farthest free floor: the top of the fill
    /// that reaches the bottom row; the image height where the bottom row
    /// itself is not free.
    pub fn top_rows(&self) -> Vec<u32> {
        top_rows(&self.mask)
    }
}

/// The whole pipeline on a row-major RGB buffer; `edge_is_floor(u, v)` may
/// let the fill pass an edge at column `u`, row `v` (see [`sidefill_with`]).
/// A buffer of the wrong size gives empty images.
pub fn free_floor(
    width: u32,
    height: u32,
    rgb: &[u8],
    params: &FreeFloorParams,
    edge_is_floor: impl FnMut(u32, u32) -> bool,
) -> FreeFloor {
    let grey = to_grey(width, height, rgb);
    let blurred = median_blur(&grey, params.median_px);
    let edges = canny(&blurred, params.canny_low, params.canny_high);
    let filled = sidefill_with(&edges, edge_is_floor);
    let opened = dilate_h(
        &erode_h(&filled, params.open_width_px),
        params.open_width_px,
    );
    let mask = erode(&opened, params.erode_px);
    FreeFloor { edges, mask }
}

/// RGB → grey as OpenCV's `COLOR_RGB2GRAY` on 8 bits: Y = 0.299 R +
/// 0.587 G + 0.114 B in 15-bit fixed point (9798, 19235, 3735; OpenCV's
/// `color_rgb` since 4.x), rounded. Checked against OpenCV 5.1 on all
/// 2²⁴ colours; the 14-bit weights of older OpenCV (4899, 9617, 1868)
/// differ on 111 pixels of the astronaut photograph.
pub fn to_grey(width: u32, height: u32, rgb: &[u8]) -> GrayImage {
    if rgb.len() != 3 * width as usize * height as usize {
        return GrayImage::default();
    }
    const R: u32 = 9798;
    const G: u32 = 19235;
    const B: u32 = 3735;
    let out = rgb
        .chunks_exact(3)
        .map(|p| {
            ((u32::from(p[0]) * R + u32::from(p[1]) * G + u32::from(p[2]) * B + (1 << 14)) >> 15)
                as u8
        })
        .collect();
    GrayImage::from_raw(width, height, out).unwrap_or_default()
}

/// Median over a `side` × `side` window, the border replicated.
pub fn median_blur(grey: &GrayImage, side: u32) -> GrayImage {
    let r = side / 2;
    if r == 0 {
        return grey.clone();
    }
    imageproc::filter::median_filter(grey, r, r)
}

const CANNY_SHIFT: i32 = 15;
/// tan(22.5°) in OpenCV's fixed point.
const TG22: i32 = 13573;

/// Canny edges (255) as OpenCV's `Canny(image, low, high)` with aperture
/// 3 and the L1 gradient.
pub fn canny(grey: &GrayImage, low: f64, high: f64) -> GrayImage {
    let (w, h) = (grey.width() as usize, grey.height() as usize);
    if w == 0 || h == 0 {
        return GrayImage::new(grey.width(), grey.height());
    }
    let (low, high) = if low > high { (high, low) } else { (low, high) };
    let (low, high) = (low.floor() as i32, high.floor() as i32);
    let src = grey.as_raw();
    let at = |x: isize, y: isize| -> i32 {
        let x = x.clamp(0, w as isize - 1) as usize;
        let y = y.clamp(0, h as isize - 1) as usize;
        i32::from(src[y * w + x])
    };
    let mut dx = vec![0i32; w * h];
    let mut dy = vec![0i32; w * h];
    let mut mag = vec![0i32; w * h];
    for y in 0..h {
        let yi = y as isize;
        for x in 0..w {
            let xi = x as isize;
            let (a, b, c) = (at(xi - 1, yi - 1), at(xi, yi - 1), at(xi + 1, yi - 1));
            let (d, f) = (at(xi - 1, yi), at(xi + 1, yi));
            let (g, hh, k) = (at(xi - 1, yi + 1), at(xi, yi + 1), at(xi + 1, yi + 1));
            let gx = (c + 2 * f + k) - (a + 2 * d + g);
            let gy = (g + 2 * hh + k) - (a + 2 * b + c);
            let i = y * w + x;
            dx[i] = gx;
            dy[i] = gy;
            mag[i] = gx.abs() + gy.abs();
        }
    }
    // Outside the image the magnitude is 0, as OpenCV's padded buffers.
    let m_at = |x: isize, y: isize| -> i32 {
        if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
            0
        } else {
            mag[y as usize * w + x as usize]
        }
    };
    // 0: not an edge; 1: weak (above low, a local maximum); 2: strong.
    let mut state = vec![0u8; w * h];
    let mut stack = Vec::new();
    for y in 0..h {
        let yi = y as isize;
        for x in 0..w {
            let i = y * w + x;
            let m = mag[i];
            if m <= low {
                continue;
            }
            let xi = x as isize;
            let (xs, ys) = (dx[i], dy[i]);
            let ax = xs.abs();
            let ay = ys.abs() << CANNY_SHIFT;
            let tg22x = ax * TG22;
            let is_max = if ay < tg22x {
                m > m_at(xi - 1, yi) && m >= m_at(xi + 1, yi)
            } else {
                let tg67x = tg22x + (ax << (CANNY_SHIFT + 1));
                if ay > tg67x {
                    m > m_at(xi, yi - 1) && m >= m_at(xi, yi + 1)
                } else {
                    let s: isize = if (xs ^ ys) < 0 { -1 } else { 1 };
                    m > m_at(xi - s, yi - 1) && m > m_at(xi + s, yi + 1)
                }
            };
            if !is_max {
                continue;
            }
            if m > high {
                state[i] = 2;
                stack.push(i);
            } else {
                state[i] = 1;
            }
        }
    }
    while let Some(i) = stack.pop() {
        let (x, y) = ((i % w) as isize, (i / w) as isize);
        for ny in y - 1..=y + 1 {
            for nx in x - 1..=x + 1 {
                if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                    continue;
                }
                let j = ny as usize * w + nx as usize;
                if state[j] == 1 {
                    state[j] = 2;
                    stack.push(j);
                }
            }
        }
    }
    let out = state
        .iter()
        .map(|&s| if s == 2 { 255 } else { 0 })
        .collect();
    GrayImage::from_raw(grey.width(), grey.height(), out).unwrap_or_default()
}

/// The seed's sidefill: each column filled (255) from the bottom row up
/// to, not including, its first edge pixel.
pub fn sidefill(edges: &GrayImage) -> GrayImage {
    sidefill_with(edges, |_, _| false)
}

/// Sidefill where `edge_is_floor(u, v)`, asked at the lowest pixel of each
/// run of edge pixels in column `u`, may let the fill go on past the run.
pub fn sidefill_with(
    edges: &GrayImage,
    mut edge_is_floor: impl FnMut(u32, u32) -> bool,
) -> GrayImage {
    let (w, h) = (edges.width(), edges.height());
    let e = edges.as_raw();
    let mut out = vec![0u8; e.len()];
    for u in 0..w {
        let mut v = h;
        while v > 0 {
            let row = v - 1;
            let i = (row * w + u) as usize;
            if e[i] == 0 {
                out[i] = 255;
                v -= 1;
                continue;
            }
            if !edge_is_floor(u, row) {
                break;
            }
            // A floor marking: fill across its run of edge pixels.
            while v > 0 && e[((v - 1) * w + u) as usize] != 0 {
                out[((v - 1) * w + u) as usize] = 255;
                v -= 1;
            }
        }
    }
    GrayImage::from_raw(w, h, out).unwrap_or_default()
}

/// Per column, the top row of the free run that starts at the bottom row
/// (the image height where the bottom pixel is not free).
pub fn top_rows(mask: &GrayImage) -> Vec<u32> {
    let (w, h) = (mask.width(), mask.height());
    let m = mask.as_raw();
    (0..w)
        .map(|u| {
            let mut v = h;
            while v > 0 && m[((v - 1) * w + u) as usize] != 0 {
                v -= 1;
            }
            v
        })
        .collect()
}

/// Binary erosion along rows, window `width` centred (OpenCV's anchor);
/// outside the image counts as set, so the border never erodes.
pub fn erode_h(mask: &GrayImage, width: u32) -> GrayImage {
    morph_h(mask, width, true)
}

/// Binary dilation along rows; outside the image counts as clear.
pub fn dilate_h(mask: &GrayImage, width: u32) -> GrayImage {
    morph_h(mask, width, false)
}

fn morph_h(mask: &GrayImage, width: u32, erode: bool) -> GrayImage {
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let r = (width / 2) as usize;
    let m = mask.as_raw();
    let mut out = vec![0u8; m.len()];
    for y in 0..h {
        let row = &m[y * w..(y + 1) * w];
        // Prefix counts of set pixels make each window O(1).
        let mut set = vec![0u32; w + 1];
        for x in 0..w {
            set[x + 1] = set[x] + u32::from(row[x] != 0);
        }
        for x in 0..w {
            let (a, b) = (x.saturating_sub(r), (x + r + 1).min(w));
            let n = set[b] - set[a];
            let on = if erode { n as usize == b - a } else { n > 0 };
            out[y * w + x] = if on { 255 } else { 0 };
        }
    }
    GrayImage::from_raw(mask.width(), mask.height(), out).unwrap_or_default()
}

/// Binary erosion with a `side` × `side` square; the border never erodes.
pub fn erode(mask: &GrayImage, side: u32) -> GrayImage {
    if side <= 1 {
        return mask.clone();
    }
    let rows = erode_h(mask, side);
    // The square is separable: rows, then columns (on the transpose).
    let (w, h) = (rows.width(), rows.height());
    let t = GrayImage::from_fn(h, w, |x, y| *rows.get_pixel(y, x));
    let te = erode_h(&t, side);
    GrayImage::from_fn(w, h, |x, y| *te.get_pixel(y, x))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grey(w: u32, h: u32, f: impl Fn(u32, u32) -> u8) -> GrayImage {
        GrayImage::from_fn(w, h, |x, y| image::Luma([f(x, y)]))
    }

    #[test]
    fn grey_is_opencvs_fixed_point() {
        // cv2.cvtColor([[[255,0,0],[0,255,0],[0,0,255],[10,200,30]]], RGB2GRAY)
        let g = to_grey(4, 1, &[255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 200, 30]);
        assert_eq!(g.as_raw(), &vec![76, 150, 29, 124]);
    }

    #[test]
    fn a_step_is_one_line_of_edges_and_a_flat_image_none() {
        let flat = grey(20, 20, |_, _| 90);
        assert!(canny(&flat, 50.0, 150.0).as_raw().iter().all(|&p| p == 0));
        let step = grey(20, 20, |_, y| if y < 10 { 40 } else { 200 });
        let e = canny(&step, 50.0, 150.0);
        for x in 0..20 {
            let rows: Vec<u32> = (0..20).filter(|&y| e.get_pixel(x, y)[0] != 0).collect();
            assert_eq!(rows.len(), 1, "column {x}: {rows:?}");
            assert!(rows[0] == 9 || rows[0] == 10);
        }
    }

    #[test]
    fn sidefill_stops_at_the_first_edge_unless_it_is_floor() {
        let mut e = GrayImage::new(3, 10);
        e.put_pixel(1, 6, image::Luma([255]));
        e.put_pixel(1, 2, image::Luma([255]));
        assert_eq!(top_rows(&sidefill(&e)), vec![0, 7, 0]);
        let passed = sidefill_with(&e, |_, v| v == 6);
        assert_eq!(top_rows(&passed), vec![0, 3, 0]);
    }

    #[test]
    fn the_opening_removes_a_narrow_leak_and_keeps_wide_floor() {
        // Floor in rows 6.., and a 3 px column leaking up to row 0.
        let m = grey(30, 10, |x, y| {
            if y >= 6 || (10..13).contains(&x) {
                255
            } else {
                0
            }
        });
        let opened = dilate_h(&erode_h(&m, 7), 7);
        assert_eq!(top_rows(&opened), vec![6; 30]);
        // The border does not erode: the edge columns stay free.
        assert_eq!(erode(&opened, 3).get_pixel(0, 9)[0], 255);
        assert_eq!(erode(&opened, 3).get_pixel(0, 6)[0], 0);
    }

    #[test]
    fn bad_settings_are_refused() {
        assert!(FreeFloorParams::default().check().is_ok());
        let even = FreeFloorParams {
            median_px: 4,
            ..Default::default()
        };
        assert!(even.check().unwrap_err().contains("median_px"));
        let swapped = FreeFloorParams {
            canny_low: 200.0,
            ..Default::default()
        };
        assert!(swapped.check().is_err());
    }
}
