//! The map as a picture with what happened on it: places, zones, keepout,
//! known and detected sensors, the planned route, the driven path (true and
//! estimated) and the obstacles seen, with a legend. The grid is painted
//! cell by cell, scaled up; plotters draws the overlays and the text.

use crate::map::OccupancyGrid;
use crate::places::Places;
use plotters::prelude::*;

/// The map's longer side is scaled to about this many pixels.
const MAP_SIDE_PX: usize = 880;
/// The legend's column to the right of the map.
const LEGEND_WIDTH_PX: u32 = 250;
const TITLE_HEIGHT_PX: u32 = 36;

/// Shipped in the repository, so pictures need no system fonts.
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

const ROUTE: RGBColor = RGBColor(30, 90, 220);
const RUN_ROUTE: RGBColor = RGBColor(140, 175, 240);
const TRUE_PATH: RGBColor = RGBColor(20, 150, 60);
const ESTIMATED_PATH: RGBColor = RGBColor(200, 60, 200);
const OBSTACLE: RGBColor = RGBColor(230, 40, 30);
const SENSOR: RGBColor = RGBColor(250, 150, 0);
const DETECTED: RGBColor = RGBColor(0, 170, 200);
const PLACE: RGBColor = RGBColor(20, 40, 120);
const ZONE: RGBColor = RGBColor(60, 170, 90);
const KEEPOUT: RGBColor = RGBColor(220, 30, 30);

/// Everything that can be drawn on the map; empty parts are left out, and
/// out of the legend.
#[derive(Default)]
pub struct Overlay<'a> {
    pub title: String,
    pub places: Option<&'a Places>,
    /// Planned legs, from the mission as `rover check` plans it.
    pub route_m: Vec<Vec<(f64, f64)>>,
    /// Routes the run planned as it drove.
    pub run_routes_m: Vec<Vec<(f64, f64)>>,
    pub true_path_m: Vec<(f64, f64)>,
    pub estimated_path_m: Vec<(f64, f64)>,
    pub obstacles_m: Vec<(f64, f64)>,
    pub bumps_m: Vec<(f64, f64)>,
    /// Sensors the camera found: id and position.
    pub detected_m: Vec<(String, f64, f64)>,
}

/// World metres to picture pixels.
struct Frame {
    scale_px: f64,
    origin_x_m: f64,
    origin_y_m: f64,
    resolution_m: f64,
    map_height_px: f64,
}

impl Frame {
    fn px(&self, (x, y): (f64, f64)) -> (i32, i32) {
        let u = (x - self.origin_x_m) / self.resolution_m * self.scale_px;
        let v = (y - self.origin_y_m) / self.resolution_m * self.scale_px;
        (
            u.round() as i32,
            (TITLE_HEIGHT_PX as f64 + self.map_height_px - v).round() as i32,
        )
    }
}

/// The picture as PNG bytes.
pub fn draw(grid: &OccupancyGrid, overlay: &Overlay) -> Result<Vec<u8>, String> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| "the built-in font does not load".to_string())?;
    let scale = (MAP_SIDE_PX / grid.width.max(grid.height).max(1)).max(1);
    let (map_w, map_h) = (grid.width * scale, grid.height * scale);
    let w = map_w as u32 + LEGEND_WIDTH_PX;
    let h = (map_h as u32 + TITLE_HEIGHT_PX).max(420);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    // The grid, north up: free light, occupied dark, unknown grey-blue.
    for cy in 0..grid.height {
        for cx in 0..grid.width {
            let c = if grid.is_free(cx, cy) {
                [250, 250, 250]
            } else if grid.is_occupied(cx, cy) {
                [40, 40, 40]
            } else {
                [190, 190, 200]
            };
            let row0 = TITLE_HEIGHT_PX as usize + (grid.height - 1 - cy) * scale;
            for r in row0..row0 + scale {
                for col in cx * scale..(cx + 1) * scale {
                    let i = (r * w as usize + col) * 3;
                    rgb[i..i + 3].copy_from_slice(&c);
                }
            }
        }
    }
    let frame = Frame {
        scale_px: scale as f64,
        origin_x_m: grid.origin_x_m,
        origin_y_m: grid.origin_y_m,
        resolution_m: grid.resolution_m,
        map_height_px: map_h as f64,
    };
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        overlays(&root, &frame, overlay, map_w as i32).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    let out = crate::cmd::picture::rgb_png(&rgb, w, h)?;
    Ok(out)
}

type Area<'b> = DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>;
type DrawResult =
    Result<(), DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>>;

fn overlays(root: &Area, f: &Frame, o: &Overlay, map_w: i32) -> DrawResult {
    let label = ("sans-serif", 13).into_font().color(&BLACK);
    let mut legend: Vec<(&str, RGBColor, Mark)> = Vec::new();
    root.draw(&Text::new(
        o.title.clone(),
        (8, 8),
        ("sans-serif", 20).into_font().color(&BLACK),
    ))?;
    if let Some(p) = o.places {
        for (name, z) in &p.zones {
            polygon(root, f, &z.polygon_m, ZONE)?;
            if let Some(&[x, y]) = z.polygon_m.first() {
                root.draw(&Text::new(name.clone(), f.px((x, y)), label.clone()))?;
            }
        }
        if !p.zones.is_empty() {
            legend.push(("zone", ZONE, Mark::Area));
        }
        for z in p.keepout.values() {
            polygon(root, f, &z.polygon_m, KEEPOUT)?;
        }
        if !p.keepout.is_empty() {
            legend.push(("keepout", KEEPOUT, Mark::Area));
        }
    }
    for leg in &o.run_routes_m {
        path(root, f, leg, RUN_ROUTE, 2)?;
    }
    if !o.run_routes_m.is_empty() {
        legend.push(("route planned in the run", RUN_ROUTE, Mark::Line));
    }
    for leg in &o.route_m {
        path(root, f, leg, ROUTE, 2)?;
    }
    if !o.route_m.is_empty() {
        legend.push(("planned route", ROUTE, Mark::Line));
    }
    if !o.true_path_m.is_empty() {
        path(root, f, &o.true_path_m, TRUE_PATH, 2)?;
        legend.push(("driven path (true)", TRUE_PATH, Mark::Line));
    }
    if !o.estimated_path_m.is_empty() {
        path(root, f, &o.estimated_path_m, ESTIMATED_PATH, 1)?;
        legend.push(("driven path (estimated)", ESTIMATED_PATH, Mark::Line));
    }
    for &p in &o.obstacles_m {
        let (x, y) = f.px(p);
        let r = (f.scale_px as i32 * 2 / 3).max(2);
        root.draw(&Rectangle::new(
            [(x - r, y - r), (x + r, y + r)],
            OBSTACLE.filled(),
        ))?;
    }
    if !o.obstacles_m.is_empty() {
        legend.push(("obstacle seen (camera)", OBSTACLE, Mark::Square));
    }
    for &p in &o.bumps_m {
        cross(root, f.px(p), BLACK)?;
    }
    if !o.bumps_m.is_empty() {
        legend.push(("bump", BLACK, Mark::Cross));
    }
    if let Some(p) = o.places {
        for (name, pose) in &p.places {
            let c = f.px((pose.x_m, pose.y_m));
            root.draw(&Circle::new(c, 4, PLACE.filled()))?;
            root.draw(&Text::new(name.clone(), (c.0 + 6, c.1 - 6), label.clone()))?;
        }
        if !p.places.is_empty() {
            legend.push(("place", PLACE, Mark::Dot));
        }
        for s in &p.sensors {
            let c = f.px((s.x_m, s.y_m));
            triangle(root, c, SENSOR)?;
            root.draw(&Text::new(s.id.clone(), (c.0 + 8, c.1 + 2), label.clone()))?;
        }
        if !p.sensors.is_empty() {
            legend.push(("known sensor", SENSOR, Mark::Triangle));
        }
    }
    for (id, x, y) in &o.detected_m {
        let c = f.px((*x, *y));
        root.draw(&Circle::new(c, 6, DETECTED.stroke_width(3)))?;
        root.draw(&Text::new(id.clone(), (c.0 + 8, c.1 + 8), label.clone()))?;
    }
    if !o.detected_m.is_empty() {
        legend.push(("sensor detected (camera)", DETECTED, Mark::Ring));
    }
    legend_box(root, map_w, &legend)
}

#[derive(Clone, Copy)]
enum Mark {
    Line,
    Area,
    Square,
    Dot,
    Triangle,
    Ring,
    Cross,
}

fn legend_box(root: &Area, map_w: i32, items: &[(&str, RGBColor, Mark)]) -> DrawResult {
    let x0 = map_w + 14;
    let mut y = TITLE_HEIGHT_PX as i32 + 10;
    let font = ("sans-serif", 15).into_font().color(&BLACK);
    root.draw(&Text::new("legend", (x0, y), font.clone()))?;
    y += 26;
    for &(text, color, mark) in items {
        let c = (x0 + 10, y + 8);
        match mark {
            Mark::Line => root.draw(&PathElement::new(
                vec![(x0, c.1), (x0 + 22, c.1)],
                color.stroke_width(3),
            ))?,
            Mark::Area => root.draw(&Rectangle::new(
                [(x0, y), (x0 + 22, y + 16)],
                color.mix(0.35).filled(),
            ))?,
            Mark::Square => root.draw(&Rectangle::new(
                [(c.0 - 4, c.1 - 4), (c.0 + 4, c.1 + 4)],
                color.filled(),
            ))?,
            Mark::Dot => root.draw(&Circle::new(c, 4, color.filled()))?,
            Mark::Triangle => triangle(root, c, color)?,
            Mark::Ring => root.draw(&Circle::new(c, 6, color.stroke_width(3)))?,
            Mark::Cross => cross(root, c, color)?,
        }
        root.draw(&Text::new(text, (x0 + 30, y), font.clone()))?;
        y += 24;
    }
    Ok(())
}

fn path(root: &Area, f: &Frame, points: &[(f64, f64)], color: RGBColor, width: u32) -> DrawResult {
    let px: Vec<(i32, i32)> = points.iter().map(|&p| f.px(p)).collect();
    root.draw(&PathElement::new(px, color.stroke_width(width)))
}

fn polygon(root: &Area, f: &Frame, points: &[[f64; 2]], color: RGBColor) -> DrawResult {
    let mut px: Vec<(i32, i32)> = points.iter().map(|&[x, y]| f.px((x, y))).collect();
    root.draw(&Polygon::new(px.clone(), color.mix(0.25).filled()))?;
    if let Some(&first) = px.first() {
        px.push(first);
    }
    root.draw(&PathElement::new(px, color.stroke_width(2)))
}

fn triangle(root: &Area, (x, y): (i32, i32), color: RGBColor) -> DrawResult {
    let pts = vec![(x, y - 7), (x - 6, y + 5), (x + 6, y + 5)];
    root.draw(&Polygon::new(pts.clone(), color.filled()))?;
    let mut outline = pts;
    outline.push((x, y - 7));
    root.draw(&PathElement::new(outline, BLACK.stroke_width(1)))
}

fn cross(root: &Area, (x, y): (i32, i32), color: RGBColor) -> DrawResult {
    root.draw(&PathElement::new(
        vec![(x - 5, y - 5), (x + 5, y + 5)],
        color.stroke_width(2),
    ))?;
    root.draw(&PathElement::new(
        vec![(x - 5, y + 5), (x + 5, y - 5)],
        color.stroke_width(2),
    ))
}
