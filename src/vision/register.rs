//! Depth registered into the colour camera's pixels. A D435 streams depth
//! from its left imager and colour from a camera beside it, each with its
//! own lens; the vision pipelines want one depth per colour pixel, as the
//! simulator renders it. This is what librealsense's `rs2::align` does:
//! each depth pixel is back-projected at its depth, moved into the colour
//! camera's frame, and its footprint (the projections of its two opposite
//! corners) is filled in the colour image, the nearest depth winning.
//!
//! Both cameras are pinholes with square pixels, looking the same way
//! (rotation between them neglected: it is under 0.1° on a D435's
//! factory calibration); camera frame x right, y down, z forward.

/// A pinhole camera's intrinsics, in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    pub width_px: usize,
    pub height_px: usize,
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
}

impl Pinhole {
    /// Square pixels, the principal point at the image centre, the focal
    /// length from the horizontal field of view.
    pub fn from_fov(width_px: usize, height_px: usize, hfov_deg: f64) -> Pinhole {
        let f = width_px as f64 / 2.0 / (hfov_deg.to_radians() / 2.0).tan();
        Pinhole {
            width_px,
            height_px,
            fx_px: f,
            fy_px: f,
            cx_px: width_px as f64 / 2.0,
            cy_px: height_px as f64 / 2.0,
        }
    }
}

/// Depth pixels (`raw`, in units of `unit_m`, 0 = no return), seen by
/// `depth`, as Z-depths in metres at `colour`'s pixels, where a point
/// moves between the cameras' frames as p_colour = p_depth +
/// `colour_from_depth_m`. Depths outside `min_m..=max_m` count as no
/// return. Colour pixels no depth pixel covers are 0.
pub fn register_depth(
    raw: &[u16],
    depth: &Pinhole,
    unit_m: f64,
    colour_from_depth_m: [f64; 3],
    colour: &Pinhole,
    min_m: f64,
    max_m: f64,
) -> Vec<f32> {
    let (cw, ch) = (colour.width_px, colour.height_px);
    let mut out = vec![0f32; cw * ch];
    if raw.len() != depth.width_px * depth.height_px {
        return out;
    }
    let [tx, ty, tz] = colour_from_depth_m;
    // One corner of a depth pixel, in the colour image (continuous pixels).
    let project = |u: f64, v: f64, z: f64| -> Option<(f64, f64)> {
        let x = (u - depth.cx_px) / depth.fx_px * z + tx;
        let y = (v - depth.cy_px) / depth.fy_px * z + ty;
        let zc = z + tz;
        if zc <= 1e-6 {
            return None;
        }
        Some((
            x / zc * colour.fx_px + colour.cx_px,
            y / zc * colour.fy_px + colour.cy_px,
        ))
    };
    for v in 0..depth.height_px {
        for u in 0..depth.width_px {
            let d = raw[v * depth.width_px + u];
            if d == 0 {
                continue;
            }
            let z = f64::from(d) * unit_m;
            if !(min_m..=max_m).contains(&z) {
                continue;
            }
            let (uf, vf) = (u as f64, v as f64);
            let (Some((u0, v0)), Some((u1, v1))) =
                (project(uf, vf, z), project(uf + 1.0, vf + 1.0, z))
            else {
                continue;
            };
            // The colour pixels whose centres lie inside the footprint;
            // at least the one under its centre.
            let (mut c0, mut c1) = ((u0 - 0.5).ceil(), (u1 - 0.5).floor());
            let (mut r0, mut r1) = ((v0 - 0.5).ceil(), (v1 - 0.5).floor());
            if c1 < c0 {
                c0 = ((u0 + u1) / 2.0).floor();
                c1 = c0;
            }
            if r1 < r0 {
                r0 = ((v0 + v1) / 2.0).floor();
                r1 = r0;
            }
            if c1 < 0.0 || r1 < 0.0 || c0 >= cw as f64 || r0 >= ch as f64 {
                continue;
            }
            let zc = (z + tz) as f32;
            let (c0, c1) = (c0.max(0.0) as usize, (c1 as usize).min(cw - 1));
            let (r0, r1) = (r0.max(0.0) as usize, (r1 as usize).min(ch - 1));
            for r in r0..=r1 {
                for cell in &mut out[r * cw + c0..=r * cw + c1] {
                    if *cell == 0.0 || zc < *cell {
                        *cell = zc;
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wall `wall_m` ahead, with a box of depth `box_m` in front of it over
    /// x in box_x (camera frame, metres), seen by `cam` from `origin`.
    fn scene(
        cam: &Pinhole,
        origin: [f64; 3],
        wall_m: f64,
        box_m: f64,
        box_x: (f64, f64),
    ) -> Vec<f64> {
        let mut z = vec![0.0; cam.width_px * cam.height_px];
        for v in 0..cam.height_px {
            for u in 0..cam.width_px {
                let rx = (u as f64 + 0.5 - cam.cx_px) / cam.fx_px;
                // The box: the plane z = box_m, where its x lies inside.
                let zb = box_m - origin[2];
                let xb = rx * zb + origin[0];
                z[v * cam.width_px + u] = if xb >= box_x.0 && xb <= box_x.1 {
                    zb
                } else {
                    wall_m - origin[2]
                };
            }
        }
        z
    }

    #[test]
    fn a_wall_and_a_box_land_where_the_colour_camera_sees_them() {
        // A D435-like pair: depth 87° at 424×240, colour 69° at 640×480,
        // the colour camera 15 mm to the depth origin's left.
        let depth = Pinhole::from_fov(424, 240, 87.0);
        let colour = Pinhole::from_fov(640, 480, 69.0);
        let t = [0.015, 0.0, 0.0];
        // The depth camera's origin, in the colour camera's frame, is t.
        let truth_d = scene(&depth, t, 3.0, 1.2, (-0.2, 0.1));
        let raw: Vec<u16> = truth_d
            .iter()
            .map(|z| (z * 1000.0).round() as u16)
            .collect();
        let got = register_depth(&raw, &depth, 0.001, t, &colour, 0.1, 10.0);
        let truth_c = scene(&colour, [0.0, 0.0, 0.0], 3.0, 1.2, (-0.2, 0.1));
        let (mut agree, mut covered) = (0, 0);
        for (g, want) in got.iter().zip(&truth_c) {
            if *g > 0.0 {
                covered += 1;
                if (f64::from(*g) - want).abs() < 0.01 {
                    agree += 1;
                }
            }
        }
        let n = got.len();
        // The depth camera's wider view covers all of the colour image but
        // the box's shadow (seen by colour, hidden from depth).
        assert!(covered as f64 > 0.97 * n as f64, "covered {covered} of {n}");
        assert!(
            agree as f64 > 0.995 * covered as f64,
            "{agree} of {covered} agree"
        );
    }

    #[test]
    fn no_return_and_out_of_range_stay_empty() {
        let depth = Pinhole::from_fov(8, 6, 87.0);
        let colour = Pinhole::from_fov(8, 6, 87.0);
        let mut raw = vec![0u16; 48];
        raw[0] = 50; // 5 cm: nearer than the minimum
        raw[1] = 20000; // 20 m: past the maximum
        let got = register_depth(&raw, &depth, 0.001, [0.0; 3], &colour, 0.2, 10.0);
        assert!(got.iter().all(|z| *z == 0.0));
        // Identical cameras map pixel to pixel.
        raw[9] = 2000;
        let got = register_depth(&raw, &depth, 0.001, [0.0; 3], &colour, 0.2, 10.0);
        assert_eq!(got[9], 2.0);
        assert_eq!(got.iter().filter(|z| **z > 0.0).count(), 1);
    }

    #[test]
    fn a_short_buffer_gives_no_depth() {
        let depth = Pinhole::from_fov(8, 6, 87.0);
        let got = register_depth(&[1000; 10], &depth, 0.001, [0.0; 3], &depth, 0.2, 10.0);
        assert_eq!(got, vec![0.0; 48]);
    }
}
