//! A figure of one or more panels of line series over time, drawn the same
//! way on any plotters backend (PNG and SVG).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{FAMILY, PlotResult};

pub(crate) const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
];

#[derive(Debug)]
pub(crate) struct Line {
    pub label: String,
    pub color: RGBColor,
    pub points: Vec<(f64, f64)>,
}

#[derive(Debug)]
pub(crate) struct Panel {
    pub title: String,
    pub y_label: String,
    pub lines: Vec<Line>,
}

#[derive(Debug)]
pub(crate) struct LineFigure {
    pub caption: String,
    /// Panel grid (rows, columns), filled row by row.
    pub grid: (usize, usize),
    pub panels: Vec<Panel>,
    pub size_px: (u32, u32),
}

/// A range that plotters can map: finite, non-empty, with a little air.
fn span(values: impl Iterator<Item = f64>, pad: f64) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() || !hi.is_finite() {
        return 0.0..1.0;
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
        let d = (lo.abs() * 0.1).max(0.5);
        return (lo - d)..(hi + d);
    }
    let d = (hi - lo) * pad;
    (lo - d)..(hi + d)
}

impl LineFigure {
    pub(crate) fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        text: bool,
    ) -> Result<(), String> {
        root.fill(&WHITE).pe()?;
        let body = if text {
            root.titled(&self.caption, (FAMILY, 24)).pe()?
        } else {
            root.clone()
        };
        let areas = body.split_evenly(self.grid);
        for (panel, area) in self.panels.iter().zip(areas.iter()) {
            draw_panel(area, panel, text)?;
        }
        root.present().pe()
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    text: bool,
) -> Result<(), String> {
    let points = || panel.lines.iter().flat_map(|l| l.points.iter());
    let x = span(points().map(|p| p.0), 0.0);
    let y = span(points().map(|p| p.1), 0.05);

    let mut builder = ChartBuilder::on(area);
    builder.margin(12);
    if text {
        builder
            .caption(&panel.title, (FAMILY, 18))
            .x_label_area_size(40)
            .y_label_area_size(78);
    }
    let mut chart = builder.build_cartesian_2d(x, y).pe()?;

    let mut mesh = chart.configure_mesh();
    mesh.light_line_style(RGBColor(235, 235, 235));
    if text {
        mesh.x_desc("time (s)")
            .y_desc(panel.y_label.as_str())
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 15));
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().pe()?;

    for line in &panel.lines {
        let style = line.color.stroke_width(2);
        let series = chart
            .draw_series(LineSeries::new(line.points.iter().copied(), style))
            .pe()?;
        if text {
            let color = line.color;
            series.label(line.label.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        }
    }
    if text && !panel.lines.is_empty() {
        chart
            .configure_series_labels()
            .label_font((FAMILY, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .pe()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_are_always_drawable() {
        assert_eq!(span([].into_iter(), 0.05), 0.0..1.0);
        let r = span([2.0, 2.0].into_iter(), 0.05);
        assert!(r.start < 2.0 && r.end > 2.0);
        let r = span([0.0, 10.0].into_iter(), 0.1);
        assert_eq!(r, -1.0..11.0);
    }
}
