//! The seed's free-floor pipeline (DESIGN.md §8, thesis §8.2): grey →
//! median blur → Canny edges → "sidefill" (each column filled from the
//! bottom up to its first edge) → a horizontal erode then dilate, which
//! removes the narrow columns that leak up through gaps in an edge → a
//! last erode, so the fill keeps off the edges. The top of each column's
//! fill is the farthest floor the camera sees there.
//!
//! Each step is OpenCV's, to the pixel where that is cheap to be: the grey
//! is `COLOR_RGB2GRAY`'s fixed point, the 5 × 5 median `medianBlur`'s
//! selection network (edge replicated), Canny a port of OpenCV's (3×3 Sobel with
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
    let y = |p: &[u8]| {
        ((u32::from(p[0]) * R + u32::from(p[1]) * G + u32::from(p[2]) * B + (1 << 14)) >> 15) as u8
    };
    let mut out = vec![0u8; rgb.len() / 3];
    // Whole blocks of 16 pixels, which the compiler vectorises, then the rest.
    let (blocks, rest) = rgb.split_at(rgb.len() / 48 * 48);
    let (out_blocks, out_rest) = out.split_at_mut(blocks.len() / 3);
    for (o, p) in out_blocks.chunks_exact_mut(16).zip(blocks.chunks_exact(48)) {
        for k in 0..16 {
            o[k] = y(&p[3 * k..3 * k + 3]);
        }
    }
    for (o, p) in out_rest.iter_mut().zip(rest.chunks_exact(3)) {
        *o = y(p);
    }
    GrayImage::from_raw(width, height, out).unwrap_or_default()
}

/// Median over a `side` × `side` window, the border replicated. The 5 × 5
/// (the seed's) is OpenCV's own method for it: a selection network run
/// along whole rows; other sides are imageproc's (the same medians).
pub fn median_blur(grey: &GrayImage, side: u32) -> GrayImage {
    let r = side / 2;
    if r == 0 || grey.width() == 0 || grey.height() == 0 {
        return grey.clone();
    }
    if side == 5 {
        return median5(grey);
    }
    imageproc::filter::median_filter(grey, r, r)
}

/// Compare-exchanges `(a, b)`, `a < b`, that leave the median of 25 values
/// in position 12 (OpenCV's `medianBlur_SortNet` for 5 × 5; checked on all
/// 2²⁵ inputs of zeros and ones, which suffices for a comparator network).
const MEDIAN25: [(usize, usize); 113] = [
    (1, 2),
    (0, 1),
    (1, 2),
    (4, 5),
    (3, 4),
    (4, 5),
    (0, 3),
    (2, 5),
    (2, 3),
    (1, 4),
    (1, 2),
    (3, 4),
    (7, 8),
    (6, 7),
    (7, 8),
    (10, 11),
    (9, 10),
    (10, 11),
    (6, 9),
    (8, 11),
    (8, 9),
    (7, 10),
    (7, 8),
    (9, 10),
    (0, 6),
    (4, 10),
    (4, 6),
    (2, 8),
    (2, 4),
    (6, 8),
    (1, 7),
    (5, 11),
    (5, 7),
    (3, 9),
    (3, 5),
    (7, 9),
    (1, 2),
    (3, 4),
    (5, 6),
    (7, 8),
    (9, 10),
    (13, 14),
    (12, 13),
    (13, 14),
    (16, 17),
    (15, 16),
    (16, 17),
    (12, 15),
    (14, 17),
    (14, 15),
    (13, 16),
    (13, 14),
    (15, 16),
    (19, 20),
    (18, 19),
    (19, 20),
    (21, 22),
    (23, 24),
    (21, 23),
    (22, 24),
    (22, 23),
    (18, 21),
    (20, 23),
    (20, 21),
    (19, 22),
    (22, 24),
    (19, 20),
    (21, 22),
    (23, 24),
    (12, 18),
    (16, 22),
    (16, 18),
    (14, 20),
    (20, 24),
    (14, 16),
    (18, 20),
    (22, 24),
    (13, 19),
    (17, 23),
    (17, 19),
    (15, 21),
    (15, 17),
    (19, 21),
    (13, 14),
    (15, 16),
    (17, 18),
    (19, 20),
    (21, 22),
    (23, 24),
    (0, 12),
    (8, 20),
    (8, 12),
    (4, 16),
    (16, 24),
    (12, 16),
    (2, 14),
    (10, 22),
    (10, 14),
    (6, 18),
    (6, 10),
    (10, 12),
    (1, 13),
    (9, 21),
    (9, 13),
    (5, 17),
    (13, 17),
    (3, 15),
    (11, 23),
    (11, 15),
    (7, 19),
    (7, 11),
    (11, 13),
    (11, 12),
];

fn median5(grey: &GrayImage) -> GrayImage {
    let (w, h) = (grey.width() as usize, grey.height() as usize);
    let src = grey.as_raw();
    // Each row with two replicated pixels each side.
    let pw = w + 4;
    let mut pad = vec![0u8; pw * h];
    for (dst, row) in pad.chunks_exact_mut(pw).zip(src.chunks_exact(w)) {
        dst[..2].fill(row[0]);
        dst[2..2 + w].copy_from_slice(row);
        dst[2 + w..].fill(row[w - 1]);
    }
    let mut out = vec![0u8; w * h];
    // Bands of rows on as many threads as there are cores (each row's
    // medians are its own, so the image is the same however it is split).
    let threads = crate::cores::threads();
    let band_rows = h.div_ceil(threads);
    let pad = &pad;
    let band = move |first_row: usize, out: &mut [u8]| {
        // Row `5 dy + dx` of `p`: the window's pixel (dx, dy) for every pixel
        // of the output row, so each compare-exchange is one loop along a
        // row, which the compiler vectorises.
        let mut p = vec![0u8; 25 * w];
        for (i, out_row) in out.chunks_exact_mut(w).enumerate() {
            let y = first_row + i;
            for dy in 0..5 {
                let sy = (y + dy).saturating_sub(2).min(h - 1);
                let row = &pad[sy * pw..(sy + 1) * pw];
                for dx in 0..5 {
                    p[(5 * dy + dx) * w..][..w].copy_from_slice(&row[dx..dx + w]);
                }
            }
            for &(a, b) in &MEDIAN25 {
                let (lo, hi) = p.split_at_mut(b * w);
                for (u, v) in lo[a * w..(a + 1) * w].iter_mut().zip(&mut hi[..w]) {
                    let (x, y) = (*u, *v);
                    *u = x.min(y);
                    *v = x.max(y);
                }
            }
            out_row.copy_from_slice(&p[12 * w..13 * w]);
        }
    };
    crate::cores::each_on_a_thread(out.chunks_mut(band_rows * w).enumerate(), |(i, chunk)| {
        band(i * band_rows, chunk)
    });
    GrayImage::from_raw(grey.width(), grey.height(), out).unwrap_or_default()
}

const CANNY_SHIFT: i32 = 15;
/// tan(22.5°) in OpenCV's fixed point.
const TG22: i32 = 13573;

/// Canny edges (255) as OpenCV's `Canny(image, low, high)` with aperture
/// 3 and the L1 gradient. As OpenCV's, the magnitude and the edge map have
/// a one-pixel frame (magnitude 0, never an edge), so the non-maximum
/// suppression and the hysteresis need no tests at the image's border.
pub fn canny(grey: &GrayImage, low: f64, high: f64) -> GrayImage {
    let (w, h) = (grey.width() as usize, grey.height() as usize);
    if w == 0 || h == 0 {
        return GrayImage::new(grey.width(), grey.height());
    }
    let (low, high) = if low > high { (high, low) } else { (low, high) };
    let (low, high) = (low.floor() as i32, high.floor() as i32);
    let src = grey.as_raw();
    // Sobel, separable, rows and columns replicated: `s` the column sums
    // (1, 2, 1) and `d` the column differences, one pixel of replication
    // each side.
    let mw = w + 2;
    let mut dx = vec![0i16; w * h];
    let mut dy = vec![0i16; w * h];
    let mut mag = vec![0i16; mw * (h + 2)];
    let mut s = vec![0i16; w + 2];
    let mut d = vec![0i16; w + 2];
    for y in 0..h {
        let up = &src[y.saturating_sub(1) * w..][..w];
        let mid = &src[y * w..][..w];
        let dn = &src[(y + 1).min(h - 1) * w..][..w];
        for (((s, d), (&u, &m)), &n) in s[1..=w]
            .iter_mut()
            .zip(&mut d[1..=w])
            .zip(up.iter().zip(mid))
            .zip(dn)
        {
            *s = i16::from(u) + 2 * i16::from(m) + i16::from(n);
            *d = i16::from(n) - i16::from(u);
        }
        (s[0], s[w + 1], d[0], d[w + 1]) = (s[1], s[w], d[1], d[w]);
        let (dx_row, dy_row) = (&mut dx[y * w..][..w], &mut dy[y * w..][..w]);
        let mag_row = &mut mag[(y + 1) * mw + 1..][..w];
        for x in 0..w {
            let gx = s[x + 2] - s[x];
            let gy = d[x] + 2 * d[x + 1] + d[x + 2];
            dx_row[x] = gx;
            dy_row[x] = gy;
            mag_row[x] = gx.abs() + gy.abs();
        }
    }
    // 0: weak (above low, a local maximum); 1: not an edge; 2: strong.
    let mut map = vec![1u8; mw * (h + 2)];
    let mut stack = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let i = (y + 1) * mw + x + 1;
            let m = i32::from(mag[i]);
            if m <= low {
                continue;
            }
            let (xs, ys) = (i32::from(dx[y * w + x]), i32::from(dy[y * w + x]));
            let ax = xs.abs();
            let ay = ys.abs() << CANNY_SHIFT;
            let tg22x = ax * TG22;
            let at = |j: usize| i32::from(mag[j]);
            let is_max = if ay < tg22x {
                m > at(i - 1) && m >= at(i + 1)
            } else {
                let tg67x = tg22x + (ax << (CANNY_SHIFT + 1));
                if ay > tg67x {
                    m > at(i - mw) && m >= at(i + mw)
                } else if (xs ^ ys) < 0 {
                    m > at(i - mw + 1) && m > at(i + mw - 1)
                } else {
                    m > at(i - mw - 1) && m > at(i + mw + 1)
                }
            };
            if !is_max {
                continue;
            }
            if m > high {
                map[i] = 2;
                stack.push(i);
            } else {
                map[i] = 0;
            }
        }
    }
    // Hysteresis, 8-connected; the frame (1) stops it at the border.
    while let Some(i) = stack.pop() {
        for j in [
            i - mw - 1,
            i - mw,
            i - mw + 1,
            i - 1,
            i + 1,
            i + mw - 1,
            i + mw,
            i + mw + 1,
        ] {
            if map[j] == 0 {
                map[j] = 2;
                stack.push(j);
            }
        }
    }
    let mut out = vec![0u8; w * h];
    for (o, m) in out.chunks_exact_mut(w).zip(map.chunks_exact(mw).skip(1)) {
        for (o, &m) in o.iter_mut().zip(&m[1..=w]) {
            *o = if m == 2 { 255 } else { 0 };
        }
    }
    GrayImage::from_raw(grey.width(), grey.height(), out).unwrap_or_default()
}

/// The seed's sidefill: each column filled (255) from the bottom row up
/// to, not including, its first edge pixel.
pub fn sidefill(edges: &GrayImage) -> GrayImage {
    sidefill_with(edges, |_, _| false)
}

/// Sidefill where `edge_is_floor(u, v)`, asked at the lowest pixel of each
/// run of edge pixels in column `u`, may let the fill go on past the run.
/// Rows are walked from the bottom up, every column at once.
pub fn sidefill_with(
    edges: &GrayImage,
    mut edge_is_floor: impl FnMut(u32, u32) -> bool,
) -> GrayImage {
    const FILLING: u8 = 0;
    const CROSSING: u8 = 1; // a floor marking's run of edge pixels
    const STOPPED: u8 = 2;
    let (w, h) = (edges.width() as usize, edges.height() as usize);
    let e = edges.as_raw();
    let mut out = vec![0u8; e.len()];
    let mut state = vec![FILLING; w];
    for v in (0..h).rev() {
        let (e_row, out_row) = (&e[v * w..(v + 1) * w], &mut out[v * w..(v + 1) * w]);
        for (u, ((s, &e), o)) in state.iter_mut().zip(e_row).zip(out_row).enumerate() {
            if *s == STOPPED {
                continue;
            }
            if e == 0 {
                *s = FILLING;
            } else if *s == FILLING {
                if !edge_is_floor(u as u32, v as u32) {
                    *s = STOPPED;
                    continue;
                }
                *s = CROSSING;
            }
            *o = 255;
        }
    }
    GrayImage::from_raw(edges.width(), edges.height(), out).unwrap_or_default()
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
    let (w, r) = (mask.width() as usize, (width / 2) as usize);
    let outside = if erode { 255 } else { 0 };
    let mut out = vec![0u8; mask.as_raw().len()];
    if w == 0 {
        return mask.clone();
    }
    let mut padded = vec![outside; w + 2 * r];
    for (o, row) in out.chunks_exact_mut(w).zip(mask.as_raw().chunks_exact(w)) {
        for (p, &m) in padded[r..r + w].iter_mut().zip(row) {
            *p = if m != 0 { 255 } else { 0 };
        }
        o.copy_from_slice(&padded[..w]);
        for k in 1..=2 * r {
            for (o, &p) in o.iter_mut().zip(&padded[k..k + w]) {
                *o = if erode { (*o).min(p) } else { (*o).max(p) };
            }
        }
    }
    GrayImage::from_raw(mask.width(), mask.height(), out).unwrap_or_default()
}

/// Binary erosion with a `side` × `side` square; the border never erodes.
pub fn erode(mask: &GrayImage, side: u32) -> GrayImage {
    if side <= 1 {
        return mask.clone();
    }
    // The square is separable: rows, then columns.
    let rows = erode_h(mask, side);
    let (w, h, r) = (
        rows.width() as usize,
        rows.height() as usize,
        (side / 2) as usize,
    );
    let src = rows.as_raw();
    let mut out = src.clone();
    for y in 0..h {
        let o = &mut out[y * w..(y + 1) * w];
        for n in y.saturating_sub(r)..(y + r + 1).min(h) {
            for (o, &p) in o.iter_mut().zip(&src[n * w..(n + 1) * w]) {
                *o = (*o).min(p);
            }
        }
    }
    GrayImage::from_raw(rows.width(), rows.height(), out).unwrap_or_default()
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
