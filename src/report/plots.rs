//! Plots of a run over robot time (cross-track error, pose error), drawn
//! with plotters like `rover readings plot`.

use plotters::prelude::*;

/// The plot's size in pixels.
pub const PLOT_SIZE_PX: (u32, u32) = (900, 320);

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// One line: its name, colour and (robot time s, value) points.
pub struct Series {
    pub name: &'static str,
    pub color: RGBColor,
    pub points: Vec<(f64, f64)>,
}

/// The series against robot time, as PNG bytes; `None` when there is nothing to draw.
pub fn over_time(title: &str, y_desc: &str, series: &[Series]) -> Result<Option<Vec<u8>>, String> {
    if series.iter().all(|s| s.points.is_empty()) {
        return Ok(None);
    }
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| "the built-in font does not load".to_string())?;
    let (w, h) = PLOT_SIZE_PX;
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    let all = || series.iter().flat_map(|s| s.points.iter().copied());
    let (t0, t1) = all().fold((f64::MAX, f64::MIN), |(a, b), (t, _)| (a.min(t), b.max(t)));
    let v1 = all().fold(0.0_f64, |m, (_, v)| m.max(v));
    let t1 = if t1 - t0 < 1.0 { t0 + 1.0 } else { t1 };
    let v1 = if v1 > 0.0 { v1 * 1.1 } else { 0.01 };
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        let e = |e: &dyn std::fmt::Display| e.to_string();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t1, 0.0..v1)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("robot time (s)")
            .y_desc(y_desc)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(|x| e(&x))?;
        for s in series.iter().filter(|s| !s.points.is_empty()) {
            let color = s.color;
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    color.stroke_width(2),
                ))
                .map_err(|x| e(&x))?
                .label(s.name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    let out = crate::cmd::picture::rgb_png(&rgb, w, h)?;
    Ok(Some(out))
}
