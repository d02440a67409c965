//! Template matching by the normalised correlation coefficient, OpenCV's
//! `TM_CCOEFF_NORMED`: for the template `T` (w × h) placed with its corner
//! at image pixel (u, v),
//!
//! R(u, v) = Σ T'(a, b) · I'(u + a, v + b) / sqrt(Σ T'² · Σ I'²)
//!
//! where T' = T − mean(T) and I' = I − mean of the image window under the
//! template. R lies in [−1, 1]; 1 is a perfect match up to brightness and
//! contrast. Where either side is constant (a zero denominator) R is 0
//! here (OpenCV gives 1 or 0 depending on the numerator; no peak is better).
//!
//! [`match_template_ccoeff_normed`] is the direct formula, the reference.
//! [`BinaryTemplateMatcher`] gives the same numbers for a 0/1 template, as
//! the seed's scan images are, in O(ones) per position instead of O(w·h):
//! with m ones among N pixels, Σ T'·I' = Σ_ones I − (m/N)·Σ_window I and
//! Σ T'² = m − m²/N, and the window sums come from integral images.

/// A grey image, row-major; row 0 is whatever the caller's first row is.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl Image {
    pub fn new(width: usize, height: usize) -> Image {
        Image {
            width,
            height,
            data: vec![0.0; width.saturating_mul(height)],
        }
    }

    /// An image from rows; ragged rows are cut to the shortest.
    pub fn from_rows(rows: &[&[f32]]) -> Image {
        let width = rows.iter().map(|r| r.len()).min().unwrap_or(0);
        let data = rows
            .iter()
            .flat_map(|r| r[..width].iter().copied())
            .collect();
        Image {
            width,
            height: rows.len(),
            data,
        }
    }

    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    pub fn set(&mut self, x: usize, y: usize, v: f32) {
        self.data[y * self.width + x] = v;
    }
}

/// The correlation map, (W − w + 1) × (H − h + 1); empty where the template
/// is larger than the image.
pub fn match_template_ccoeff_normed(image: &Image, template: &Image) -> Image {
    let (w, h) = (template.width, template.height);
    if w == 0 || h == 0 || w > image.width || h > image.height {
        return Image::new(0, 0);
    }
    let n = (w * h) as f64;
    let t_mean = template.data.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    let t_sq: f64 = template
        .data
        .iter()
        .map(|&v| (f64::from(v) - t_mean).powi(2))
        .sum();
    let mut out = Image::new(image.width - w + 1, image.height - h + 1);
    for v in 0..out.height {
        for u in 0..out.width {
            let mut i_sum = 0.0;
            for b in 0..h {
                for a in 0..w {
                    i_sum += f64::from(image.get(u + a, v + b));
                }
            }
            let i_mean = i_sum / n;
            let (mut num, mut i_sq) = (0.0, 0.0);
            for b in 0..h {
                for a in 0..w {
                    let ip = f64::from(image.get(u + a, v + b)) - i_mean;
                    num += (f64::from(template.get(a, b)) - t_mean) * ip;
                    i_sq += ip * ip;
                }
            }
            out.set(u, v, normalised(num, t_sq * i_sq));
        }
    }
    out
}

fn normalised(num: f64, den_sq: f64) -> f32 {
    // Relative to the template's own energy: a window of constant pixels
    // leaves rounding noise, not a match.
    if den_sq > 1e-12 && den_sq.is_finite() {
        (num / den_sq.sqrt()).clamp(-1.0, 1.0) as f32
    } else {
        0.0
    }
}

/// A 0/1 template as the pixels that are 1, in a `width` × `height` box.
#[derive(Debug, Clone, PartialEq)]
pub struct BinaryTemplate {
    pub width: usize,
    pub height: usize,
    /// Distinct (x, y) pixels that are 1.
    pub ones: Vec<(usize, usize)>,
}

/// An image prepared for fast matching of binary templates.
#[derive(Debug, Clone)]
pub struct BinaryTemplateMatcher {
    image: Image,
    /// (W + 1) × (H + 1) integral images of I and I², f64 against cancellation.
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
}

impl BinaryTemplateMatcher {
    pub fn new(image: Image) -> BinaryTemplateMatcher {
        let (w, h) = (image.width, image.height);
        let stride = w + 1;
        let mut sum = vec![0.0; stride * (h + 1)];
        let mut sum_sq = vec![0.0; stride * (h + 1)];
        for y in 0..h {
            let (mut row, mut row_sq) = (0.0, 0.0);
            for x in 0..w {
                let v = f64::from(image.get(x, y));
                row += v;
                row_sq += v * v;
                sum[(y + 1) * stride + x + 1] = sum[y * stride + x + 1] + row;
                sum_sq[(y + 1) * stride + x + 1] = sum_sq[y * stride + x + 1] + row_sq;
            }
        }
        BinaryTemplateMatcher { image, sum, sum_sq }
    }

    pub fn image(&self) -> &Image {
        &self.image
    }

    fn window(&self, table: &[f64], u: usize, v: usize, w: usize, h: usize) -> f64 {
        let s = self.image.width + 1;
        table[(v + h) * s + u + w] - table[v * s + u + w] - table[(v + h) * s + u]
            + table[v * s + u]
    }

    /// R at (u, v); 0 where the template does not fit there.
    pub fn score(&self, t: &BinaryTemplate, u: usize, v: usize) -> f32 {
        let (w, h) = (t.width, t.height);
        if w == 0 || h == 0 || u + w > self.image.width || v + h > self.image.height {
            return 0.0;
        }
        let n = (w * h) as f64;
        let m = t.ones.len() as f64;
        let t_sq = m - m * m / n;
        let i_sum = self.window(&self.sum, u, v, w, h);
        let i_sq = self.window(&self.sum_sq, u, v, w, h) - i_sum * i_sum / n;
        let on: f64 = t
            .ones
            .iter()
            .map(|&(a, b)| f64::from(self.image.get(u + a, v + b)))
            .sum();
        normalised(on - m / n * i_sum, t_sq * i_sq.max(0.0))
    }

    /// The whole correlation map, as [`match_template_ccoeff_normed`] gives it.
    pub fn match_all(&self, t: &BinaryTemplate) -> Image {
        if t.width == 0
            || t.height == 0
            || t.width > self.image.width
            || t.height > self.image.height
        {
            return Image::new(0, 0);
        }
        let mut out = Image::new(
            self.image.width - t.width + 1,
            self.image.height - t.height + 1,
        );
        for v in 0..out.height {
            for u in 0..out.width {
                out.set(u, v, self.score(t, u, v));
            }
        }
        out
    }
}
