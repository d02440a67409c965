//! From one RGB-D frame to what the camera says about the floor ahead:
//! per image column, how far the floor is free, and whether an obstacle
//! stands where it ends, in the robot frame. The free-floor pipeline
//! ([`super::free_floor`]) finds where the floor ends; the floor
//! homography ([`CameraGeometry::floor_point`]) puts that row on the floor
//! plane. With a depth image, an edge is an obstacle only where something
//! rises above the floor just above it; other edges (tile seams, painted
//! lines, shadows) are floor markings, and the fill goes on past them. The
//! seed had no depth in this step and stopped at every edge.

use super::free_floor::{FreeFloor, FreeFloorParams, free_floor};
use super::geometry::CameraGeometry;

/// Rows above an edge whose depth tells a face from a floor marking: from
/// 3 (past the edge's own blur) to 24 (an 8 cm tray 1 m away spans 26).
const FACE_ROWS: std::ops::RangeInclusive<u32> = 3..=24;
/// Pixels of the band that must rise above the floor: one is noise.
const FACE_MIN_PIXELS: usize = 2;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorSettings {
    pub params: FreeFloorParams,
    /// Obstacles are reported this near only (floor distance from the robot centre).
    pub range_m: f64,
    /// A face this high above the floor is an obstacle.
    pub min_height_m: f64,
    /// Every this many columns.
    pub column_step_px: u32,
}

impl FloorSettings {
    pub fn from_profile(profile: &crate::profile::RobotProfile) -> FloorSettings {
        let c = &profile.camera;
        FloorSettings {
            params: c.free_floor,
            range_m: c.obstacle_range_m,
            min_height_m: c.obstacle_min_height_m,
            // Rover's choice: 160 rays over 90°, 0.56° apart, 2 cm at 2 m.
            column_step_px: 4,
        }
    }
}

/// One image column's view of the floor, in the robot frame (forward, left).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColumnView {
    pub u_px: u32,
    /// The floor is free from the camera's nearest floor up to here.
    pub nearest_m: (f64, f64),
    pub free_to_m: (f64, f64),
    /// Something stands where the free floor ends: here (its face's foot
    /// per the depth; without depth, `free_to_m`).
    pub obstacle_m: Option<(f64, f64)>,
}

#[derive(Debug, Clone)]
pub struct FloorView {
    pub free: FreeFloor,
    pub columns: Vec<ColumnView>,
}

/// Where something rises above the floor at the edge at (`u`, `v`), per
/// the depth image (the ground point of its face, robot frame), if it does: at least [`FACE_MIN_PIXELS`] of the rows [`FACE_ROWS`]
/// above it lie higher than `min_height_m` and stand where the edge meets
/// the floor (a face rising from it). A face farther back (a wall behind a
/// shadow's edge) does not count: the edge is a marking on the floor in
/// front of it. Pixels without a depth (out of the sensor's range) count
/// as a face: the camera cannot tell, and a missed obstacle costs more
/// than a detour.
pub fn rises_above_floor(
    geometry: &CameraGeometry,
    width: u32,
    depth_m: &[f32],
    u: u32,
    v: u32,
    min_height_m: f64,
) -> Option<(f64, f64)> {
    let uc = f64::from(u) + 0.5;
    let edge = geometry.floor_point(uc, f64::from(v) + 0.5)?;
    let edge_m = edge.0.hypot(edge.1);
    // The depth's noise (σ 1.25 % at 1 m, 5 % at 2 m in the simulator, as
    // the D435) and a row's own extent; looser, a shadow's edge 10 cm in
    // front of a box counted as its foot.
    let tolerance_m = 0.04 + 0.04 * edge_m;
    let to_robot = geometry.pixels_to_robot();
    let mut rising = 0;
    let mut at = None;
    for k in FACE_ROWS {
        let Some(row) = v.checked_sub(k) else {
            break;
        };
        let z = f64::from(depth_m[(row * width + u) as usize]);
        let face = if z > 0.0 {
            let (f, l, up) = to_robot.at(uc, f64::from(row) + 0.5, z);
            (up > min_height_m && (f.hypot(l) - edge_m).abs() <= tolerance_m).then_some((f, l))
        } else {
            Some(edge)
        };
        if let Some(p) = face {
            at.get_or_insert(p);
            rising += 1;
            if rising >= FACE_MIN_PIXELS {
                return at;
            }
        }
    }
    None
}

/// Where the free-floor fill runs onto something standing, per the depth
/// (two pixels in a row higher than `min_height_m` over the floor: a face
/// with no edge at its foot, such as a box's side reaching the image's
/// bottom, which the seed's sidefill takes for floor): the fill is cut
/// there. Returns, per column, the cut's ground point in the robot frame.
/// Pixels with no depth (nearer than the sensor's minimum, as the floor at
/// the bottom rows may be) are left as they are.
fn cut_at_faces(
    free: &mut FreeFloor,
    geometry: &CameraGeometry,
    depth_m: &[f32],
    min_height_m: f64,
) -> Vec<Option<(f64, f64)>> {
    let (w, h) = (free.mask.width(), free.mask.height());
    let tops = free.top_rows();
    let mask: &mut [u8] = &mut free.mask;
    let to_robot = geometry.pixels_to_robot();
    (0..w)
        .map(|u| {
            let uc = f64::from(u) + 0.5;
            let rising = |v: u32| {
                let z = f64::from(depth_m[(v * w + u) as usize]);
                (z > 0.0)
                    .then(|| to_robot.at(uc, f64::from(v) + 0.5, z))
                    .filter(|p| p.2 > min_height_m)
            };
            let mut v = h;
            while v > tops[u as usize] {
                v -= 1;
                let Some(p) = rising(v) else {
                    continue;
                };
                if v > 0 && rising(v - 1).is_none() {
                    continue;
                }
                for row in 0..=v {
                    mask[(row * w + u) as usize] = 0;
                }
                return Some((p.0, p.1));
            }
            None
        })
        .collect()
}

/// The camera's view of the floor in one frame; `depth_m`, when given,
/// must hold one value per pixel (else it is ignored).
pub fn floor_view(
    geometry: &CameraGeometry,
    width: u32,
    height: u32,
    rgb: &[u8],
    depth_m: Option<&[f32]>,
    settings: &FloorSettings,
) -> FloorView {
    let depth = depth_m.filter(|d| d.len() == width as usize * height as usize);
    let floor_marking = |u: u32, v: u32| {
        depth.is_some_and(|d| {
            rises_above_floor(geometry, width, d, u, v, settings.min_height_m).is_none()
        })
    };
    let mut free = free_floor(width, height, rgb, &settings.params, floor_marking);
    let faces = match depth {
        Some(d) => cut_at_faces(&mut free, geometry, d, settings.min_height_m),
        None => vec![None; width as usize],
    };
    let tops = free.top_rows();
    let horizon = geometry.horizon_row();
    let step = settings.column_step_px.max(1);
    let mut columns = Vec::new();
    for u in (0..width).step_by(step as usize) {
        let top = tops[u as usize];
        let uc = f64::from(u) + 0.5;
        let Some(nearest) = geometry.floor_point(uc, f64::from(height) - 0.5) else {
            continue;
        };
        // The depth found a face in the fill: it stands there (beyond the
        // range, the floor is free up to the range).
        if let Some(at) = faces[u as usize] {
            let d = at.0.hypot(at.1);
            let near = d <= settings.range_m;
            let start = if top >= height { at } else { nearest };
            let k = if near { 1.0 } else { settings.range_m / d };
            if near || nearest.0.hypot(nearest.1) < settings.range_m {
                columns.push(ColumnView {
                    u_px: u,
                    nearest_m: start,
                    free_to_m: (at.0 * k, at.1 * k),
                    obstacle_m: near.then_some(at),
                });
            }
            continue;
        }
        // The bottom row is not free floor: the camera cannot tell.
        if top >= height {
            continue;
        }
        let far = |p: (f64, f64)| p.0.hypot(p.1) > settings.range_m;
        let clip = |p: (f64, f64)| {
            let d = p.0.hypot(p.1);
            let k = settings.range_m / d;
            (p.0 * k, p.1 * k)
        };
        // The fill's top: the farthest free floor, or the horizon.
        let end = geometry.floor_point(uc, f64::from(top) + 0.5);
        let (free_to, obstacle) = match end {
            Some(p) if !far(p) => {
                let standing = match depth {
                    Some(d) if top > 0 => {
                        rises_above_floor(geometry, width, d, u, top - 1, settings.min_height_m)
                    }
                    Some(_) => None,
                    None => Some(p),
                };
                (p, standing)
            }
            // Free beyond the range: free up to it, along this column's ray.
            Some(p) => (clip(p), None),
            None => {
                let dir = geometry
                    .floor_point(uc, horizon.floor() + 1.5)
                    .unwrap_or(nearest);
                (clip(dir), None)
            }
        };
        if far(nearest) {
            continue;
        }
        columns.push(ColumnView {
            u_px: u,
            nearest_m: nearest,
            free_to_m: free_to,
            obstacle_m: obstacle,
        });
    }
    FloorView { free, columns }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level() -> CameraGeometry {
        CameraGeometry {
            fx_px: 64.0,
            fy_px: 64.0,
            cx_px: 64.0,
            cy_px: 48.0,
            height_m: 0.15,
            forward_m: 0.1,
            pitch_rad: 0.0,
        }
    }

    /// The profile's pipeline and face height, every 16th column, obstacles within `range_m`.
    fn settings(range_m: f64) -> FloorSettings {
        FloorSettings {
            params: FreeFloorParams::default(),
            range_m,
            min_height_m: 0.025,
            column_step_px: 16,
        }
    }

    /// A 128 × 96 frame of grey floor, a 3-row painted line at `marking_row`,
    /// and a dark box standing from `base_row` up; the depth of a floor pixel is where its ray meets the floor, of
    /// the box's face the floor depth at its base.
    fn scene(base_row: u32, marking_row: Option<u32>) -> (Vec<u8>, Vec<f32>) {
        let g = level();
        let (w, h) = (128u32, 96u32);
        let floor_z = |v: u32| (g.fy_px * g.height_m / (f64::from(v) + 0.5 - g.cy_px)) as f32;
        let mut rgb = Vec::new();
        let mut depth = Vec::new();
        for v in 0..h {
            for _u in 0..w {
                let (c, z) = if v >= base_row {
                    let c = if marking_row.is_some_and(|m| v.abs_diff(m) <= 1) {
                        60
                    } else {
                        180
                    };
                    (c, floor_z(v))
                } else {
                    (40, floor_z(base_row))
                };
                rgb.extend([c, c, c]);
                depth.push(z);
            }
        }
        (rgb, depth)
    }

    #[test]
    fn a_box_is_an_obstacle_where_it_meets_the_floor() {
        let g = level();
        let settings = settings(2.0);
        let (rgb, depth) = scene(60, Some(88));
        let view = floor_view(&g, 128, 96, &rgb, Some(&depth), &settings);
        assert_eq!(view.columns.len(), 8);
        // The box's base, row 60, is 0.15 · 64 / 12.5 ≈ 0.77 m ahead of the
        // camera; the painted line nearer is floor.
        for c in &view.columns[1..view.columns.len() - 1] {
            assert!(c.obstacle_m.is_some(), "{c:?}");
            assert!((c.free_to_m.0 - 0.1 - 0.768).abs() < 0.08, "{c:?}");
        }
        // Without depth the painted line stops the fill, as in the seed.
        let blind = floor_view(&g, 128, 96, &rgb, None, &settings);
        let c = blind.columns[2];
        assert!(
            c.obstacle_m.is_some() && c.free_to_m.0 < 0.1 + 0.26,
            "{c:?}"
        );
    }

    #[test]
    fn a_face_with_no_edge_at_its_foot_is_an_obstacle_with_depth() {
        // A box's side fills the image's lower half, no floor in view: the
        // seed's sidefill takes it for floor; the depth says it stands 0.5 m ahead.
        let g = level();
        let (w, h) = (128u32, 96u32);
        let rgb = vec![120u8; (w * h * 3) as usize];
        let depth = vec![0.5f32; (w * h) as usize];
        let settings = settings(2.0);
        let blind = floor_view(&g, w, h, &rgb, None, &settings);
        assert!(blind.columns.iter().all(|c| c.obstacle_m.is_none()));
        let view = floor_view(&g, w, h, &rgb, Some(&depth), &settings);
        assert_eq!(view.columns.len(), 8);
        for c in &view.columns {
            assert!(
                c.obstacle_m.is_some() && (c.free_to_m.0 - 0.6).abs() < 1e-9,
                "{c:?}"
            );
        }
    }

    #[test]
    fn open_floor_is_free_up_to_the_range() {
        let g = level();
        let settings = settings(1.0);
        // The box's base just below the horizon: nothing nearer than 1 m.
        let (rgb, depth) = scene(49, None);
        let view = floor_view(&g, 128, 96, &rgb, Some(&depth), &settings);
        assert_eq!(view.columns.len(), 8);
        for c in &view.columns {
            assert!(c.obstacle_m.is_none(), "{c:?}");
            assert!(
                (c.free_to_m.0.hypot(c.free_to_m.1) - 1.0).abs() < 1e-6,
                "{c:?}"
            );
        }
    }
}
