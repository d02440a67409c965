//! Pictures of maps, skeletons and paths as PNG files: the map in grey,
//! overlays in colour. Rows are flipped so north is up, as in RViz.

use crate::map::OccupancyGrid;
use std::path::Path;

pub struct Picture {
    pub width: usize,
    pub height: usize,
    /// RGB, row 0 = the grid's row 0 (bottom); flipped on save.
    rgb: Vec<[u8; 3]>,
}

impl Picture {
    pub fn of_grid(grid: &OccupancyGrid) -> Picture {
        let rgb = (0..grid.width * grid.height)
            .map(|i| {
                let (x, y) = (i % grid.width, i / grid.width);
                if grid.is_free(x, y) {
                    [250, 250, 250]
                } else if grid.is_occupied(x, y) {
                    [40, 40, 40]
                } else {
                    [180, 180, 190]
                }
            })
            .collect();
        Picture {
            width: grid.width,
            height: grid.height,
            rgb,
        }
    }

    pub fn set(&mut self, x: usize, y: usize, color: [u8; 3]) {
        if x < self.width && y < self.height {
            self.rgb[y * self.width + x] = color;
        }
    }

    /// Tint cells by `mask` (e.g. where the robot cannot go).
    pub fn tint(&mut self, mask: &[bool], color: [u8; 3]) {
        for (px, &m) in self.rgb.iter_mut().zip(mask) {
            if m {
                for c in 0..3 {
                    px[c] = ((u16::from(px[c]) + u16::from(color[c])) / 2) as u8;
                }
            }
        }
    }

    /// A line between two cells.
    pub fn line(&mut self, a: (usize, usize), b: (usize, usize), color: [u8; 3]) {
        let n = a.0.abs_diff(b.0).max(a.1.abs_diff(b.1)).max(1);
        for k in 0..=n {
            let f = k as f64 / n as f64;
            let x = (a.0 as f64 + f * (b.0 as f64 - a.0 as f64)).round() as usize;
            let y = (a.1 as f64 + f * (b.1 as f64 - a.1 as f64)).round() as usize;
            self.set(x, y, color);
        }
    }

    pub fn dot(&mut self, c: (usize, usize), radius: isize, color: [u8; 3]) {
        for dy in -radius..=radius {
            for dx in -radius..=radius {
                if dx * dx + dy * dy <= radius * radius {
                    let (x, y) = (c.0 as isize + dx, c.1 as isize + dy);
                    if x >= 0 && y >= 0 {
                        self.set(x as usize, y as usize, color);
                    }
                }
            }
        }
    }

    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        let mut bytes = Vec::with_capacity(self.width * self.height * 3);
        for y in (0..self.height).rev() {
            for x in 0..self.width {
                bytes.extend_from_slice(&self.rgb[y * self.width + x]);
            }
        }
        let out = rgb_png(&bytes, self.width as u32, self.height as u32)
            .map_err(std::io::Error::other)?;
        crate::files::write_atomically(path, &out)
    }
}

/// An 8-bit RGB buffer, rows top first, as PNG bytes.
pub fn rgb_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(|e| e.to_string())?;
        w.write_image_data(rgb).map_err(|e| e.to_string())?;
    }
    Ok(out)
}
