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

/// Smooth value noise in 0..1 at (x, y) lattice units.
#[inline]
pub fn value_noise(x: f64, y: f64, salt: u32) -> f32 {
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

/// How far `x` is from the nearest multiple of `pitch`, in the same units.
#[inline]
fn off_grid(x: f64, pitch: f64) -> f64 {
    let r = x.rem_euclid(pitch);
    r.min(pitch - r)
}

/// A seam line `width` wide every `pitch`, faded out when a pixel covers
/// much more than the seam (`pixel_m`), so far seams do not alias.
#[inline]
fn seam(x: f64, pitch: f64, width: f64, pixel_m: f64) -> f32 {
    let w = width.max(pixel_m * 0.5);
    if off_grid(x, pitch) < w / 2.0 {
        (width / w).min(1.0) as f32
    } else {
        0.0
    }
}

/// The floor at (x, y): tiles with seams, a tint per tile, stains, grain.
/// `pixel_m` is how much floor a pixel covers there.
#[inline]
pub fn floor(x: f64, y: f64, pixel_m: f64, salt: u32) -> f32 {
    let tile = cell_random(
        (x / TILE_M).floor() as i32,
        (y / TILE_M).floor() as i32,
        salt,
    );
    let seams = seam(x, TILE_M, SEAM_M, pixel_m).max(seam(y, TILE_M, SEAM_M, pixel_m));
    let stain = value_noise(x / 1.7, y / 1.7, salt ^ 0x51);
    let stain = (stain - 0.62).max(0.0) * 0.9;
    let grain = value_noise(x * 9.0, y * 9.0, salt ^ 0x77) - 0.5;
    (1.0 + 0.06 * (tile - 0.5) - 0.35 * seams - stain + 0.06 * grain).max(0.2)
}

/// A wall at `s` metres along it and `h` above the floor: panels with
/// seams, a darker kick band, scuffs low down, grime streaks.
#[inline]
pub fn wall(s: f64, h: f64, pixel_m: f64, salt: u32) -> f32 {
    let panel = cell_random((s / PANEL_M).floor() as i32, 7, salt);
    let seams = seam(s, PANEL_M, 0.01, pixel_m);
    let kick = if h < KICK_M { 0.78 } else { 1.0 };
    let scuff = if h < 0.5 {
        let n = value_noise(s * 6.0, h * 10.0, salt ^ 0x33);
        ((n - 0.7).max(0.0) * 1.2) as f64 * (1.0 - h / 0.5)
    } else {
        0.0
    };
    // Streaks: noise stretched along the height.
    let streak = value_noise(s * 4.0, h * 0.6, salt ^ 0x99) - 0.5;
    (kick * (1.0 + 0.05 * (panel as f64 - 0.5) - scuff) as f32 - 0.3 * seams + 0.07 * streak)
        .max(0.2)
}

/// A machine's (obstacle's) face: a bevel at its edges, a seam, grime
/// towards the bottom and blotches. `u` across the face of half width
/// `half_m`, `h` above the floor, `height_m` its height from its bottom.
#[inline]
pub fn machine(u: f64, half_m: f64, h: f64, bottom_m: f64, pixel_m: f64, salt: u32) -> f32 {
    let edge = if half_m - u.abs() < 0.015_f64.max(pixel_m) {
        0.75
    } else {
        1.0
    };
    let seams = seam(h - bottom_m, 0.45, 0.006, pixel_m).max(seam(u, 0.5, 0.006, pixel_m));
    let low = h - bottom_m;
    let grime = if low < 0.25 {
        0.15 * (1.0 - low / 0.25)
    } else {
        0.0
    };
    let blotch = value_noise(u * 5.0, h * 5.0, salt ^ 0x1234) - 0.5;
    (edge * (1.0 - grime) as f32 - 0.3 * seams + 0.1 * blotch).max(0.2)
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
