//! The input of stage two: a square window round each stage-one blob,
//! resampled to `CROP_PX` × `CROP_PX` RGB. The training set is cut by this
//! same code (`rover vision dataset`), so the model sees at run time
//! exactly the pixels it was trained on.
//!
//! - The window is centred on the blob's box, `CROP_CONTEXT` times its
//!   larger side (the classifier needs the surroundings: a sensor hangs
//!   on a machine with its cable and stud, a bin stands on the floor), and
//!   at least `CROP_MIN_SIDE_PX`.
//! - Pixels of the window outside the image are black, as the seed's
//!   letterboxing was.
//! - Each output pixel is the mean of an n × n grid of nearest samples,
//!   n = ⌈side / CROP_PX⌉, so far-away and close-up sensors are both
//!   sampled without aliasing.

/// Side of the classifier's input, pixels.
pub const CROP_PX: usize = 64;
/// The window is this many times the blob box's larger side.
pub const CROP_CONTEXT: f64 = 2.0;
/// The smallest window, pixels (a sensor 4 m away is ~8 px wide).
pub const CROP_MIN_SIDE_PX: f64 = 24.0;

/// The window of a blob's box: left, top (may be negative) and side, pixels.
pub fn crop_window(box_px: [u32; 4]) -> (f64, f64, f64) {
    let [x, y, w, h] = box_px.map(f64::from);
    let side = (w.max(h) * CROP_CONTEXT).max(CROP_MIN_SIDE_PX);
    (x + w / 2.0 - side / 2.0, y + h / 2.0 - side / 2.0, side)
}

/// The crop of `box_px` from a packed RGB image, `CROP_PX`² × 3 bytes, row-major.
/// `rgb` must hold `width * height * 3` bytes.
pub fn crop_rgb(width: usize, height: usize, rgb: &[u8], box_px: [u32; 4]) -> Vec<u8> {
    debug_assert_eq!(rgb.len(), width * height * 3);
    let (left, top, side) = crop_window(box_px);
    let step = side / CROP_PX as f64;
    let n = step.ceil().max(1.0) as usize;
    let sub = step / n as f64;
    let mut out = vec![0u8; CROP_PX * CROP_PX * 3];
    let mut xs = vec![None; CROP_PX * n];
    for (k, x) in xs.iter_mut().enumerate() {
        let c = (left + (k as f64 + 0.5) * sub).floor();
        *x = (c >= 0.0 && c < width as f64).then_some(c as usize);
    }
    for oy in 0..CROP_PX {
        for ox in 0..CROP_PX {
            let mut sum = [0u32; 3];
            for sy in 0..n {
                let r = (top + ((oy * n + sy) as f64 + 0.5) * sub).floor();
                if r < 0.0 || r >= height as f64 {
                    continue;
                }
                let row = r as usize * width;
                for x in xs[ox * n..(ox + 1) * n].iter().flatten() {
                    let p = (row + x) * 3;
                    sum[0] += u32::from(rgb[p]);
                    sum[1] += u32::from(rgb[p + 1]);
                    sum[2] += u32::from(rgb[p + 2]);
                }
            }
            let count = (n * n) as u32;
            let o = (oy * CROP_PX + ox) * 3;
            for c in 0..3 {
                // Round half up; black samples outside the image count as 0.
                out[o + c] = ((sum[c] + count / 2) / count) as u8;
            }
        }
    }
    out
}

/// Crops as the model's input: N × 3 × `CROP_PX` × `CROP_PX`, values in 0..1.
pub fn to_tensor(crops: &[Vec<u8>]) -> Vec<f32> {
    let plane = CROP_PX * CROP_PX;
    let mut t = vec![0f32; crops.len() * 3 * plane];
    for (i, crop) in crops.iter().enumerate() {
        for (p, px) in crop.chunks_exact(3).enumerate() {
            for c in 0..3 {
                t[(i * 3 + c) * plane + p] = f32::from(px[c]) / 255.0;
            }
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_is_centred_and_never_smaller_than_the_minimum() {
        assert_eq!(crop_window([100, 50, 10, 20]), (85.0, 40.0, 40.0));
        assert_eq!(crop_window([0, 0, 4, 4]), (-10.0, -10.0, 24.0));
    }

    #[test]
    fn outside_the_image_is_black_and_inside_is_sampled() {
        // A white 200 × 100 image; a blob at its top-left corner.
        let rgb = vec![255u8; 200 * 100 * 3];
        let c = crop_rgb(200, 100, &rgb, [0, 0, 32, 32]);
        assert_eq!(c.len(), CROP_PX * CROP_PX * 3);
        // The window starts at (-16, -16) and is 64 px: the first quarter is outside.
        assert_eq!(c[0], 0);
        assert_eq!(c[(63 * CROP_PX + 63) * 3], 255);
        let t = to_tensor(&[c]);
        assert_eq!(t.len(), 3 * CROP_PX * CROP_PX);
        assert_eq!(t[3 * CROP_PX * CROP_PX - 1], 1.0);
    }
}
