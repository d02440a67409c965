//! Procedural surface detail for the camera: tiles, panels, wear, and the
//! look of sensors and blue distractors. Everything is a pure function of
//! world coordinates (metres along a surface, height above the floor), so a
//! stain stays where it is as the robot moves; nothing here draws from an
//! RNG. The renderer multiplies a span's lit colour by what these return.
//!
//! Noise is value noise on an integer lattice, hashed (a 32-bit avalanche
//! of the cell and a salt) and smoothly interpolated; cheap enough to call
//! per pixel.

/// Floor tiles, side.
pub const TILE_M: f64 = 0.6;
/// Tile seams, wide.
pub const SEAM_M: f64 = 0.008;
/// Wall panels, wide.
pub const PANEL_M: f64 = 1.2;
/// The darker kick band at the foot of walls, tall.
pub const KICK_M: f64 = 0.12;
/// Floor near a box's foot is in its shadow up to this far.
pub const SHADOW_REACH_M: f64 = 0.35;
/// How dark the floor gets right at a box's foot.
pub const SHADOW_DEPTH: f64 = 0.45;

/// A sensor housing's details, in metres on its front face: `u` across
/// (0 at the centre, right positive seen from the front), `v` up from its
/// bottom edge.
pub const SENSOR_CORNER_M: f64 = 0.012;
pub const LABEL_HALF_W_M: f64 = 0.025;
pub const LABEL_V_M: (f64, f64) = (0.022, 0.047);
/// Print lines on the label: pitch, and the dark part of each.
pub const PRINT_PITCH_M: f64 = 0.005;
pub const CABLE_HALF_W_M: f64 = 0.004;
pub const CABLE_LENGTH_M: f64 = 0.22;
pub const STUD_HALF_W_M: f64 = 0.006;
pub const STUD_LENGTH_M: f64 = 0.02;

#[inline]
fn hash(x: i32, y: i32, salt: u32) -> u32 {
    let mut h = (x as u32).wrapping_mul(0x8DA6_B343)
        ^ (y as u32).wrapping_mul(0xD816_3841)
        ^ salt.wrapping_mul(0xCB1A_B31F);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2C1B_3C6D);
    h ^= h >> 12;
    h = h.wrapping_mul(0x297A_2D39);
    h ^ (h >> 15)
}

/// Uniform in 0..1 for a lattice cell.
#[inline]
pub fn cell_random(x: i32, y: i32, salt: u32) -> f32 {
    (hash(x, y, salt) >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// `x.floor()` as an integer, without the libm call `f64::floor` is on
/// x86-64's baseline (no SSE4.1) nor the saturating checks of `as`:
/// adding 1.5·2^52 rounds x to an integer held in the low mantissa bits.
/// Exact for |x| < 2^31 (garbage, but no panic, for NaN).
#[inline]
fn floor_i32(x: f64) -> i32 {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let t = x + MAGIC;
    let nearest = t.to_bits() as i32;
    nearest - i32::from(t - MAGIC > x)
}

/// The smoothstep weight of a lattice coordinate's fraction.
#[inline]
fn smooth(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

/// The noise of a lattice cell's four corners: (ix, iy), (ix + 1, iy),
/// (ix, iy + 1), (ix + 1, iy + 1).
#[inline]
fn corners(ix: i32, iy: i32, salt: u32) -> [f32; 4] {
    [
        cell_random(ix, iy, salt),
        cell_random(ix + 1, iy, salt),
        cell_random(ix, iy + 1, salt),
        cell_random(ix + 1, iy + 1, salt),
    ]
}

/// Smooth value noise in 0..1 at (x, y) lattice units.
#[inline]
pub fn value_noise(x: f64, y: f64, salt: u32) -> f32 {
    Noise::new(salt).at(x, y)
}

/// [`value_noise`] for many nearby points in turn (the pixels of a
/// column): the lattice cell's four corners are hashed again only when a
/// point leaves the cell the previous one was in. Same values exactly.
#[derive(Debug, Clone, Copy)]
pub struct Noise {
    salt: u32,
    cell: (i32, i32),
    corners: [f32; 4],
}

impl Noise {
    pub fn new(salt: u32) -> Noise {
        Noise {
            salt,
            // No point's cell: the first call fills the corners.
            cell: (i32::MIN, i32::MIN),
            corners: [0.0; 4],
        }
    }

    #[inline]
    pub fn at(&mut self, x: f64, y: f64) -> f32 {
        let (ix, iy) = (floor_i32(x), floor_i32(y));
        if (ix, iy) != self.cell {
            self.cell = (ix, iy);
            self.corners = corners(ix, iy, self.salt);
        }
        let (sx, sy) = (
            smooth((x - f64::from(ix)) as f32),
            smooth((y - f64::from(iy)) as f32),
        );
        let [a, b, c, d] = self.corners;
        let top = a + (b - a) * sx;
        let bottom = c + (d - c) * sx;
        top + (bottom - top) * sy
    }
}

/// [`value_noise`] along a line of fixed `x` (a column of a vertical
/// face): the x part is worked out once, and a cell's corners hashed once.
#[derive(Debug, Clone, Copy)]
pub struct NoiseLine {
    salt: u32,
    ix: i32,
    sx: f32,
    iy: i32,
    /// The noise at the cell's bottom and top edge (y = iy, iy + 1).
    edges: (f32, f32),
}

impl NoiseLine {
    pub fn new(x: f64, salt: u32) -> NoiseLine {
        let ix = floor_i32(x);
        NoiseLine {
            salt,
            ix,
            sx: smooth((x - f64::from(ix)) as f32),
            iy: i32::MIN,
            edges: (0.0, 0.0),
        }
    }

    #[inline]
    pub fn at(&mut self, y: f64) -> f32 {
        let iy = floor_i32(y);
        if iy != self.iy {
            self.iy = iy;
            let (ix, sx, salt) = (self.ix, self.sx, self.salt);
            let [a, b, c, d] = corners(ix, iy, salt);
            self.edges = (a + (b - a) * sx, c + (d - c) * sx);
        }
        let sy = smooth((y - f64::from(iy)) as f32);
        let (top, bottom) = self.edges;
        top + (bottom - top) * sy
    }
}

/// How far `x` is from the nearest multiple of `pitch`, in the same units,
/// given the multiple below it, `n` (= floor(x / pitch)).
#[inline]
fn off_grid_of(x: f64, n: i32, pitch: f64) -> f64 {
    let r = x - f64::from(n) * pitch;
    r.min(pitch - r)
}

/// How far `x` is from the nearest multiple of `pitch`, in the same units.
#[inline]
fn off_grid(x: f64, pitch: f64) -> f64 {
    off_grid_of(x, floor_i32(x * (1.0 / pitch)), pitch)
}

/// A seam line `width` wide, `off` away from the pixel; faded out when a
/// pixel covers much more than the seam (`pixel_m`), so far seams do not
/// alias.
#[inline]
fn seam_at(off: f64, width: f64, pixel_m: f64) -> f32 {
    let w = width.max(pixel_m * 0.5);
    if off < w / 2.0 {
        (width / w).min(1.0) as f32
    } else {
        0.0
    }
}

/// A seam line `width` wide every `pitch` (see [`seam_at`]).
#[inline]
fn seam(x: f64, pitch: f64, width: f64, pixel_m: f64) -> f32 {
    seam_at(off_grid(x, pitch), width, pixel_m)
}

/// The floor's texture for many nearby points in turn (the pixels of a
/// column), reusing the tile's and the noise cells' hashes.
#[derive(Debug, Clone, Copy)]
pub struct Floor {
    salt: u32,
    tile: (i32, i32),
    tint: f32,
    stain: Noise,
    grain: Noise,
}

impl Floor {
    pub fn new(salt: u32) -> Floor {
        Floor {
            salt,
            tile: (i32::MIN, i32::MIN),
            tint: 0.0,
            stain: Noise::new(salt ^ 0x51),
            grain: Noise::new(salt ^ 0x77),
        }
    }

    /// The floor at (x, y): tiles with seams, a tint per tile, stains,
    /// grain. `pixel_m` is how much floor a pixel covers there.
    #[inline]
    pub fn at(&mut self, x: f64, y: f64, pixel_m: f64) -> f32 {
        let tile = (floor_i32(x * (1.0 / TILE_M)), floor_i32(y * (1.0 / TILE_M)));
        if tile != self.tile {
            self.tile = tile;
            self.tint = cell_random(tile.0, tile.1, self.salt);
        }
        let seams = seam_at(off_grid_of(x, tile.0, TILE_M), SEAM_M, pixel_m).max(seam_at(
            off_grid_of(y, tile.1, TILE_M),
            SEAM_M,
            pixel_m,
        ));
        let stain = self.stain.at(x * (1.0 / 1.7), y * (1.0 / 1.7));
        let stain = (stain - 0.62).max(0.0) * 0.9;
        let grain = self.grain.at(x * 9.0, y * 9.0) - 0.5;
        (1.0 + 0.06 * (self.tint - 0.5) - 0.35 * seams - stain + 0.06 * grain).max(0.2)
    }
}

/// One column of a wall, `s` metres along it: what depends on `s` alone
/// (the panel, its seams, the noise's lattice column) worked out once.
#[derive(Debug, Clone, Copy)]
pub struct Wall {
    panel: f64,
    seams: f32,
    scuff: NoiseLine,
    streak: NoiseLine,
}

impl Wall {
    pub fn new(s: f64, pixel_m: f64, salt: u32) -> Wall {
        Wall {
            panel: f64::from(cell_random(floor_i32(s / PANEL_M), 7, salt)),
            seams: seam(s, PANEL_M, 0.01, pixel_m),
            scuff: NoiseLine::new(s * 6.0, salt ^ 0x33),
            streak: NoiseLine::new(s * 4.0, salt ^ 0x99),
        }
    }

    /// The wall `h` above the floor.
    #[inline]
    pub fn at(&mut self, h: f64) -> f32 {
        let kick = if h < KICK_M { 0.78 } else { 1.0 };
        let scuff = if h < 0.5 {
            let n = self.scuff.at(h * 10.0);
            ((n - 0.7).max(0.0) * 1.2) as f64 * (1.0 - h / 0.5)
        } else {
            0.0
        };
        // Streaks: noise stretched along the height.
        let streak = self.streak.at(h * 0.6) - 0.5;
        (kick * (1.0 + 0.05 * (self.panel - 0.5) - scuff) as f32 - 0.3 * self.seams + 0.07 * streak)
            .max(0.2)
    }
}

/// One column of a machine's face, `u` across it (see [`machine`]).
#[derive(Debug, Clone, Copy)]
pub struct Machine {
    edge: f32,
    /// The vertical seam's part.
    seam_u: f32,
    bottom_m: f64,
    pixel_m: f64,
    blotch: NoiseLine,
}

impl Machine {
    pub fn new(u: f64, half_m: f64, bottom_m: f64, pixel_m: f64, salt: u32) -> Machine {
        Machine {
            edge: if half_m - u.abs() < 0.015_f64.max(pixel_m) {
                0.75
            } else {
                1.0
            },
            seam_u: seam(u, 0.5, 0.006, pixel_m),
            bottom_m,
            pixel_m,
            blotch: NoiseLine::new(u * 5.0, salt ^ 0x1234),
        }
    }

    /// The face `h` above the floor.
    #[inline]
    pub fn at(&mut self, h: f64) -> f32 {
        let low = h - self.bottom_m;
        let seams = seam(low, 0.45, 0.006, self.pixel_m).max(self.seam_u);
        let grime = if low < 0.25 {
            0.15 * (1.0 - low / 0.25)
        } else {
            0.0
        };
        let blotch = self.blotch.at(h * 5.0) - 0.5;
        (self.edge * (1.0 - grime) as f32 - 0.3 * seams + 0.1 * blotch).max(0.2)
    }
}

/// The half height a rounded-corner rectangle loses at `u` (across, of
/// half width `half_m`), for corner radius `r_m`.
#[inline]
pub fn corner_inset(u: f64, half_m: f64, r_m: f64) -> f64 {
    let into = u.abs() - (half_m - r_m);
    if into <= 0.0 {
        0.0
    } else if into >= r_m {
        r_m
    } else {
        r_m - (r_m * r_m - into * into).sqrt()
    }
}

/// What a pixel of a sensor's front face shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensorPixel {
    /// The blue housing, times this.
    Housing(f32),
    /// The label: paper white or a print line, times this.
    Label(f32),
}

/// A sensor's front face at (`u`, `v`) (see [`LABEL_V_M`]); `facing` is
/// the cosine between the view ray and the face normal (1 head on).
#[inline]
pub fn sensor_face(
    u: f64,
    v: f64,
    half_m: f64,
    height_m: f64,
    facing: f64,
    salt: u32,
) -> SensorPixel {
    if u.abs() < LABEL_HALF_W_M && v > LABEL_V_M.0 && v < LABEL_V_M.1 {
        // Print lines: each line's length is per line, from the salt.
        let line = ((v - LABEL_V_M.0) / PRINT_PITCH_M).floor() as i32;
        let in_line = (v - LABEL_V_M.0).rem_euclid(PRINT_PITCH_M) > 0.45 * PRINT_PITCH_M;
        let ends = -LABEL_HALF_W_M + 0.004 + f64::from(cell_random(line, 3, salt)) * 0.04;
        let margin = u > -LABEL_HALF_W_M + 0.004 && u < ends;
        let dark = in_line && margin && (0..4).contains(&line);
        return SensorPixel::Label(if dark { 0.25 } else { 0.95 });
    }
    // Shading: darker when seen at an angle, a bevel at the edges, and a
    // highlight (the ceiling light in the rounded top edge) seen head on.
    let bevel = if half_m - u.abs() < 0.006 || v < 0.005 || height_m - v < 0.006 {
        0.8
    } else {
        1.0
    };
    let diffuse = 0.6 + 0.4 * facing.clamp(0.0, 1.0);
    let top = (v - (height_m - 0.012)) / 0.006;
    let spec = facing.clamp(0.0, 1.0).powi(6) * (-top * top).exp();
    SensorPixel::Housing((bevel * diffuse + 0.45 * spec) as f32)
}

/// Where the cable hangs: its centre across the face at `drop_m` below
/// the housing's bottom (a lazy S, different for each sensor).
#[inline]
pub fn cable_u(drop_m: f64, salt: u32) -> f64 {
    let phase = f64::from(cell_random(1, 2, salt)) * 6.0;
    let sway = 0.01 + 0.015 * f64::from(cell_random(2, 2, salt));
    0.015 + sway * (drop_m * 14.0 + phase).sin() * (drop_m / CABLE_LENGTH_M)
}

/// A hose reel's face at (`u`, `v` from its centre), radius `r_m`:
/// `None` outside the drum, else the brightness of coils and hub.
#[inline]
pub fn hose_reel(u: f64, v: f64, r_m: f64) -> Option<f32> {
    let d = u.hypot(v);
    if d > r_m {
        return None;
    }
    if d < 0.2 * r_m {
        return Some(0.55);
    }
    if d > 0.92 * r_m {
        return Some(0.7);
    }
    // Coils of hose: rings of shading.
    let ring = (d * 220.0).sin() * 0.5 + 0.5;
    Some((0.75 + 0.3 * ring) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    // The textures as they were first written: one pure call per pixel
    // (libm floor, exact `rem_euclid`). The per-column forms must match,
    // but for points within rounding of a seam's edge.
    fn noise_ref(x: f64, y: f64, salt: u32) -> f32 {
        let (fx, fy) = (x.floor(), y.floor());
        let (ix, iy) = (fx as i32, fy as i32);
        let (tx, ty) = ((x - fx) as f32, (y - fy) as f32);
        let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
        let a = cell_random(ix, iy, salt);
        let b = cell_random(ix + 1, iy, salt);
        let c = cell_random(ix, iy + 1, salt);
        let d = cell_random(ix + 1, iy + 1, salt);
        let top = a + (b - a) * sx;
        let bottom = c + (d - c) * sx;
        top + (bottom - top) * sy
    }

    fn seam_ref(x: f64, pitch: f64, width: f64, pixel_m: f64) -> f32 {
        let r = x.rem_euclid(pitch);
        let w = width.max(pixel_m * 0.5);
        if r.min(pitch - r) < w / 2.0 {
            (width / w).min(1.0) as f32
        } else {
            0.0
        }
    }

    fn floor_ref(x: f64, y: f64, pixel_m: f64, salt: u32) -> f32 {
        let tile = cell_random(
            (x / TILE_M).floor() as i32,
            (y / TILE_M).floor() as i32,
            salt,
        );
        let seams = seam_ref(x, TILE_M, SEAM_M, pixel_m).max(seam_ref(y, TILE_M, SEAM_M, pixel_m));
        let stain = noise_ref(x / 1.7, y / 1.7, salt ^ 0x51);
        let stain = (stain - 0.62).max(0.0) * 0.9;
        let grain = noise_ref(x * 9.0, y * 9.0, salt ^ 0x77) - 0.5;
        (1.0 + 0.06 * (tile - 0.5) - 0.35 * seams - stain + 0.06 * grain).max(0.2)
    }

    fn wall_ref(s: f64, h: f64, pixel_m: f64, salt: u32) -> f32 {
        let panel = cell_random((s / PANEL_M).floor() as i32, 7, salt);
        let seams = seam_ref(s, PANEL_M, 0.01, pixel_m);
        let kick = if h < KICK_M { 0.78 } else { 1.0 };
        let scuff = if h < 0.5 {
            let n = noise_ref(s * 6.0, h * 10.0, salt ^ 0x33);
            ((n - 0.7).max(0.0) * 1.2) as f64 * (1.0 - h / 0.5)
        } else {
            0.0
        };
        let streak = noise_ref(s * 4.0, h * 0.6, salt ^ 0x99) - 0.5;
        (kick * (1.0 + 0.05 * (panel as f64 - 0.5) - scuff) as f32 - 0.3 * seams + 0.07 * streak)
            .max(0.2)
    }

    fn machine_ref(u: f64, half_m: f64, h: f64, bottom_m: f64, pixel_m: f64, salt: u32) -> f32 {
        let edge = if half_m - u.abs() < 0.015_f64.max(pixel_m) {
            0.75
        } else {
            1.0
        };
        let seams =
            seam_ref(h - bottom_m, 0.45, 0.006, pixel_m).max(seam_ref(u, 0.5, 0.006, pixel_m));
        let low = h - bottom_m;
        let grime = if low < 0.25 {
            0.15 * (1.0 - low / 0.25)
        } else {
            0.0
        };
        let blotch = noise_ref(u * 5.0, h * 5.0, salt ^ 0x1234) - 0.5;
        (edge * (1.0 - grime) as f32 - 0.3 * seams + 0.1 * blotch).max(0.2)
    }

    /// Points along a line through the plan, as a column's pixels are.
    fn points() -> impl Iterator<Item = (f64, f64)> {
        (0..20_000).map(|k| {
            let t = f64::from(k) * 0.000_731;
            (-3.1 + t * 0.83, 12.7 - t * 0.41)
        })
    }

    #[test]
    fn the_cached_textures_match_the_pure_ones() {
        let salt = 0xA5A5_1234;
        assert_eq!(floor_i32(-0.5), -1);
        assert_eq!(floor_i32(-2.0), -2);
        assert_eq!(floor_i32(2.999), 2);
        let mut floor = Floor::new(salt);
        let mut noise = Noise::new(salt);
        for (x, y) in points() {
            assert_eq!(value_noise(x, y, salt), noise_ref(x, y, salt));
            assert_eq!(noise.at(x, y), noise_ref(x, y, salt));
            let pixel_m = 0.001 + (x * 0.01).abs();
            assert_eq!(
                floor.at(x, y, pixel_m),
                floor_ref(x, y, pixel_m, salt),
                "{x} {y}"
            );
        }
        for s in [-7.31, -0.6, 0.0, 0.004, 1.2, 3.77, 15.02] {
            for (half, pixel_m) in [(0.4, 0.002), (1.1, 0.01)] {
                let mut wall = Wall::new(s, pixel_m, salt);
                let mut machine = Machine::new(s / 20.0, half, 0.05, pixel_m, salt);
                let mut line = NoiseLine::new(s, salt);
                // (An irrational-looking step: a decimal one lands pixels
                // exactly on a seam's edge, where x - n·pitch and the exact
                // rem_euclid may round to either side.)
                for k in 0..3000 {
                    let h = 3.000_17 - f64::from(k) * 0.000_987_3;
                    assert_eq!(line.at(h), noise_ref(s, h, salt));
                    assert_eq!(wall.at(h), wall_ref(s, h, pixel_m, salt), "{s} {h}");
                    assert_eq!(
                        machine.at(h),
                        machine_ref(s / 20.0, half, h, 0.05, pixel_m, salt),
                        "{s} {h}"
                    );
                }
            }
        }
    }
}
