//! A value-per-cell map for parameter sweeps (e.g. delay × PC gain),
//! with a colour bar; NaN cells grey, marked cells crossed out.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{FAMILY, PlotResult, fonts_available, plot_err};
use crate::ReportError;

const NAN_GREY: RGBColor = RGBColor(170, 170, 170);
const MARK: RGBColor = RGBColor(230, 20, 20);

/// Viridis, sampled at five points and interpolated linearly.
const VIRIDIS: [(u8, u8, u8); 5] = [
    (68, 1, 84),
    (59, 82, 139),
    (33, 145, 140),
    (94, 201, 98),
    (253, 231, 37),
];

/// Colour of `t` in [0, 1] (clamped).
fn colour(t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let pos = t * (VIRIDIS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(VIRIDIS.len() - 2);
    let f = pos - i as f64;
    let mix = |a: u8, b: u8| (f64::from(a) + (f64::from(b) - f64::from(a)) * f).round() as u8;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn fmt_value(v: f64) -> String {
    let a = v.abs();
    if v.is_nan() {
        "NaN".into()
    } else if a != 0.0 && !(1e-2..1e4).contains(&a) {
        format!("{v:.2e}")
    } else {
        format!("{}", (v * 1000.0).round() / 1000.0)
    }
}

struct Heatmap<'a> {
    title: &'a str,
    x_label: &'a str,
    x_values: &'a [f64],
    y_label: &'a str,
    y_values: &'a [f64],
    cells: &'a [f64],
    legend: &'a str,
    marks: &'a [bool],
}

impl Heatmap<'_> {
    fn value_range(&self) -> (f64, f64) {
        let (lo, hi) = self
            .cells
            .iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        if !lo.is_finite() {
            (0.0, 1.0)
        } else if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
            (lo - 0.5, hi + 0.5)
        } else {
            (lo, hi)
        }
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        text: bool,
    ) -> Result<(), String> {
        root.fill(&WHITE).pe()?;
        let body = if text {
            root.titled(self.title, (FAMILY, 22)).pe()?
        } else {
            root.clone()
        };
        let bar_px = if text { 170 } else { 70 };
        let (w, _) = body.dim_in_pixel();
        let (main, bar) = body.split_horizontally(w.saturating_sub(bar_px));
        let (lo, hi) = self.value_range();
        self.draw_cells(&main, lo, hi, text)?;
        self.draw_bar(&bar, lo, hi, text)?;
        root.present().pe()
    }

    fn draw_cells<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        lo: f64,
        hi: f64,
        text: bool,
    ) -> Result<(), String> {
        let (nx, ny) = (self.x_values.len(), self.y_values.len());
        let mut builder = ChartBuilder::on(area);
        builder.margin(12);
        if text {
            builder.x_label_area_size(50).y_label_area_size(80);
        }
        let mut chart = builder
            .build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64)
            .pe()?;

        // plotters places ticks at "nice" values; cells want one label at
        // each centre, so the mesh draws axes only and labels come below.
        let mut mesh = chart.configure_mesh();
        mesh.disable_mesh().x_labels(0).y_labels(0);
        if text {
            mesh.x_desc(self.x_label)
                .y_desc(self.y_label)
                .axis_desc_style((FAMILY, 15));
        }
        mesh.draw().pe()?;
        if text {
            let base = area.get_base_pixel();
            let at = |x: f64, y: f64| {
                let (px, py) = chart.backend_coord(&(x, y));
                (px - base.0, py - base.1)
            };
            let x_style = TextStyle::from((FAMILY, 13)).pos(Pos::new(HPos::Center, VPos::Top));
            let y_style = TextStyle::from((FAMILY, 13)).pos(Pos::new(HPos::Right, VPos::Center));
            let every = |n: usize| n.div_ceil(20).max(1);
            for (i, &v) in self.x_values.iter().enumerate().step_by(every(nx)) {
                let (px, py) = at(i as f64 + 0.5, 0.0);
                area.draw(&Text::new(fmt_value(v), (px, py + 6), x_style.clone()))
                    .pe()?;
            }
            for (i, &v) in self.y_values.iter().enumerate().step_by(every(ny)) {
                let (px, py) = at(0.0, i as f64 + 0.5);
                area.draw(&Text::new(fmt_value(v), (px - 6, py), y_style.clone()))
                    .pe()?;
            }
        }

        let span = hi - lo;
        let cell = |i: usize| (i % nx, i / nx);
        chart
            .draw_series(self.cells.iter().enumerate().map(|(i, &v)| {
                let (ix, iy) = cell(i);
                let (x, y) = (ix as f64, iy as f64);
                let c = if v.is_finite() {
                    colour((v - lo) / span)
                } else {
                    NAN_GREY
                };
                Rectangle::new([(x, y), (x + 1.0, y + 1.0)], c.filled())
            }))
            .pe()?;

        // Cell values are readable only while cells are big enough.
        if text && nx * ny <= 144 {
            chart
                .draw_series(self.cells.iter().enumerate().map(|(i, &v)| {
                    let (ix, iy) = cell(i);
                    let bright = v.is_finite() && (v - lo) / span > 0.6;
                    let ink: &RGBColor = if bright || !v.is_finite() {
                        &BLACK
                    } else {
                        &WHITE
                    };
                    let style = TextStyle::from((FAMILY, 15))
                        .color(ink)
                        .pos(Pos::new(HPos::Center, VPos::Center));
                    Text::new(fmt_value(v), (ix as f64 + 0.5, iy as f64 + 0.5), style)
                }))
                .pe()?;
        }

        let inset = 0.18;
        for (i, _) in self.marks.iter().enumerate().filter(|(_, m)| **m) {
            let (ix, iy) = cell(i);
            let (x0, y0) = (ix as f64 + inset, iy as f64 + inset);
            let (x1, y1) = (ix as f64 + 1.0 - inset, iy as f64 + 1.0 - inset);
            let style = MARK.mix(0.75).stroke_width(3);
            chart
                .draw_series([
                    PathElement::new(vec![(x0, y0), (x1, y1)], style),
                    PathElement::new(vec![(x0, y1), (x1, y0)], style),
                ])
                .pe()?;
        }
        Ok(())
    }

    fn draw_bar<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        lo: f64,
        hi: f64,
        text: bool,
    ) -> Result<(), String> {
        let mut builder = ChartBuilder::on(area);
        builder
            .margin_top(40)
            .margin_bottom(if text { 62 } else { 12 })
            .margin_right(10);
        if text {
            builder
                .caption(self.legend, (FAMILY, 14))
                .y_label_area_size(70);
        }
        let mut chart = builder.build_cartesian_2d(0.0..1.0, lo..hi).pe()?;
        let mut mesh = chart.configure_mesh();
        mesh.disable_mesh().x_labels(0);
        if text {
            mesh.y_labels(6)
                .y_label_formatter(&|v| fmt_value(*v))
                .label_style((FAMILY, 12));
        } else {
            mesh.y_labels(0);
        }
        mesh.draw().pe()?;
        let steps = 128;
        let h = (hi - lo) / f64::from(steps);
        chart
            .draw_series((0..steps).map(|i| {
                let y = lo + f64::from(i) * h;
                let c = colour((f64::from(i) + 0.5) / f64::from(steps));
                Rectangle::new([(0.0, y), (1.0, y + h)], c.filled())
            }))
            .pe()?;
        if text {
            let mut note = String::from("grey: NaN");
            if self.marks.iter().any(|m| *m) {
                note.push_str(", X: unstable");
            }
            let (_, bar_h) = area.dim_in_pixel();
            let y = i32::try_from(bar_h).unwrap_or(i32::MAX).saturating_sub(40);
            area.draw(&Text::new(note, (8, y), (FAMILY, 12))).pe()?;
        }
        Ok(())
    }
}

/// A heatmap of `cells` (row-major: `cells[iy * x_values.len() + ix]`) as a
/// PNG at `path_png`. Non-finite cells are grey.
#[allow(clippy::too_many_arguments)] // one plain call per sweep figure
pub fn plot_heatmap(
    path_png: impl AsRef<Path>,
    title: &str,
    x_label: &str,
    x_values: &[f64],
    y_label: &str,
    y_values: &[f64],
    cells: &[f64],
    legend: &str,
) -> Result<(), ReportError> {
    plot_heatmap_with_marks(
        path_png,
        title,
        x_label,
        x_values,
        y_label,
        y_values,
        cells,
        legend,
        &[],
    )
}

/// As [`plot_heatmap`], and cells whose `marks` entry is true (e.g. the
/// run went unstable) get an X. `marks` is empty or as long as `cells`.
#[allow(clippy::too_many_arguments)]
pub fn plot_heatmap_with_marks(
    path_png: impl AsRef<Path>,
    title: &str,
    x_label: &str,
    x_values: &[f64],
    y_label: &str,
    y_values: &[f64],
    cells: &[f64],
    legend: &str,
    marks: &[bool],
) -> Result<(), ReportError> {
    let path = path_png.as_ref();
    let (nx, ny) = (x_values.len(), y_values.len());
    if nx == 0 || ny == 0 {
        return Err(ReportError::invalid(
            path,
            "heatmap needs at least one x and one y value",
        ));
    }
    if cells.len() != nx * ny {
        return Err(ReportError::invalid(
            path,
            format!(
                "heatmap has {} cells, {nx} x {ny} = {} expected",
                cells.len(),
                nx * ny
            ),
        ));
    }
    if !marks.is_empty() && marks.len() != cells.len() {
        return Err(ReportError::invalid(
            path,
            format!(
                "heatmap has {} marks for {} cells",
                marks.len(),
                cells.len()
            ),
        ));
    }
    let map = Heatmap {
        title,
        x_label,
        x_values,
        y_label,
        y_values,
        cells,
        legend,
        marks,
    };
    let root = BitMapBackend::new(path, (1100, 800)).into_drawing_area();
    map.draw(&root, fonts_available())
        .map_err(|m| plot_err(path, m))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plots::text_probe;
    use crate::test_util::TempDir;

    fn png_pixels(path: &Path) -> (u32, u32) {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        // IHDR width and height follow the signature and chunk header.
        let be = |o: usize| u32::from_be_bytes(bytes[o..o + 4].try_into().unwrap());
        (be(16), be(20))
    }

    #[test]
    fn heatmap_with_nan_cells_and_marks() {
        let tmp = TempDir::new("heat");
        let path = tmp.path().join("sweep.png");
        let xs = [0.05, 0.1, 0.2, 0.4];
        let ys = [0.0, 0.5, 1.0];
        let mut cells: Vec<f64> = (0..12).map(|i| f64::from(i) * 0.3).collect();
        cells[5] = f64::NAN;
        let marks: Vec<bool> = (0..12).map(|i| i % 5 == 0).collect();
        plot_heatmap_with_marks(
            &path,
            "IAE vs delay",
            "delay (s)",
            &xs,
            "loss",
            &ys,
            &cells,
            "IAE (rad s)",
            &marks,
        )
        .unwrap();
        assert_eq!(png_pixels(&path), (1100, 800));

        let all_nan = tmp.path().join("nan.png");
        plot_heatmap(
            &all_nan,
            "t",
            "x",
            &[1.0],
            "y",
            &[1.0, 2.0],
            &[f64::NAN; 2],
            "v",
        )
        .unwrap();
        assert_eq!(png_pixels(&all_nan), (1100, 800));
    }

    /// `map` drawn without text into a 1100 × 800 RGB buffer, as
    /// [`plot_heatmap_with_marks`] draws it into the PNG.
    fn render(map: &Heatmap) -> Vec<u8> {
        let mut buf = vec![0u8; 1100 * 800 * 3];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (1100, 800)).into_drawing_area();
            map.draw(&root, false).unwrap();
        }
        buf
    }

    fn px(buf: &[u8], x: usize, y: usize) -> RGBColor {
        let i = (y * 1100 + x) * 3;
        RGBColor(buf[i], buf[i + 1], buf[i + 2])
    }

    /// The first run of non-white pixels from `from` along a row or column:
    /// (first, one past the last).
    fn run(
        buf: &[u8],
        from: usize,
        to: usize,
        at: impl Fn(usize) -> (usize, usize),
    ) -> (usize, usize) {
        let white = |i: usize| {
            let (x, y) = at(i);
            px(buf, x, y) == WHITE
        };
        let first = (from..to).find(|&i| !white(i)).unwrap();
        let end = (first..to).find(|&i| white(i)).unwrap_or(to);
        (first, end)
    }

    #[test]
    fn cells_have_their_legend_colour_nan_is_grey_marks_are_crossed() {
        let (xs, ys) = ([0.05, 0.1, 0.2, 0.4], [0.0, 0.5, 1.0]);
        let mut cells: Vec<f64> = (0..12).map(|i| f64::from(i) * 0.3).collect();
        cells[5] = f64::NAN;
        let marks: Vec<bool> = (0..12).map(|i| i % 5 == 0).collect();
        let map = Heatmap {
            title: "t",
            x_label: "x",
            x_values: &xs,
            y_label: "y",
            y_values: &ys,
            cells: &cells,
            legend: "v",
            marks: &marks,
        };
        let buf = render(&map);
        // The grid and the colour bar: the two non-white runs across the
        // middle row; their heights down a column inside each.
        let (gx0, gx1) = run(&buf, 0, 1100, |x| (x, 400));
        let (bx0, bx1) = run(&buf, gx1, 1100, |x| (x, 400));
        let (gy0, gy1) = run(&buf, 0, 800, |y| (gx0 + 3, y));
        let (by0, by1) = run(&buf, 0, 800, |y| ((bx0 + bx1) / 2, y));
        assert!(
            gx1 - gx0 > 900 && gy1 - gy0 > 700,
            "grid {gx0}..{gx1} x {gy0}..{gy1}"
        );
        let (w, h) = ((gx1 - gx0) as f64 / 4.0, (gy1 - gy0) as f64 / 3.0);
        let (lo, hi) = (0.0, 3.3);
        let near = |a: RGBColor, b: RGBColor| {
            [(a.0, b.0), (a.1, b.1), (a.2, b.2)]
                .iter()
                .all(|&(p, q)| p.abs_diff(q) <= 4)
        };
        for (i, &v) in cells.iter().enumerate() {
            let (ix, iy) = (i % 4, i / 4);
            // Row 0 is at the bottom.
            let cx = gx0 + ((ix as f64 + 0.5) * w) as usize;
            let cy = gy1 - ((iy as f64 + 0.5) * h) as usize;
            // Off the centre, away from a mark's diagonals: the fill.
            let fill = px(&buf, cx, cy + (0.3 * h) as usize);
            if v.is_nan() {
                assert_eq!(fill, NAN_GREY, "cell {i}");
            } else {
                let t = (v - lo) / (hi - lo);
                assert_eq!(fill, colour(t), "cell {i} = {v}");
                // The legend at v's height shows the same colour.
                let bar_y = by1 - 1 - (t * (by1 - by0 - 1) as f64) as usize;
                let legend = px(&buf, (bx0 + bx1) / 2, bar_y);
                assert!(
                    near(fill, legend),
                    "cell {i} = {v}: {fill:?}, legend {legend:?}"
                );
            }
            // The centre is where a mark's diagonals cross.
            let centre = px(&buf, cx, cy);
            if marks[i] {
                assert!(
                    centre != fill && centre.0 > centre.1 && centre.0 > centre.2,
                    "cell {i} not crossed out: {centre:?}"
                );
            } else {
                assert_eq!(centre, fill, "cell {i} crossed out");
            }
        }
        // The bar runs from the lowest colour at the bottom to the highest.
        assert!(near(px(&buf, (bx0 + bx1) / 2, by1 - 1), colour(0.0)));
        assert!(near(px(&buf, (bx0 + bx1) / 2, by0), colour(1.0)));
    }

    #[test]
    fn bad_dimensions_are_errors_naming_the_file() {
        let p = Path::new("/nonexistent/h.png");
        let e = plot_heatmap(p, "t", "x", &[1.0, 2.0], "y", &[1.0], &[1.0], "v").unwrap_err();
        assert!(matches!(e, ReportError::Invalid { .. }));
        assert!(e.to_string().contains("h.png"), "{e}");
        let e = plot_heatmap_with_marks(
            p,
            "t",
            "x",
            &[1.0],
            "y",
            &[1.0],
            &[1.0],
            "v",
            &[true, false],
        )
        .unwrap_err();
        assert!(e.to_string().contains("marks"), "{e}");
        assert!(plot_heatmap(p, "t", "x", &[], "y", &[1.0], &[], "v").is_err());
    }

    #[test]
    fn no_text_without_font() {
        let cells = [1.0, f64::NAN, 3.0, 4.0];
        let map = Heatmap {
            title: "t",
            x_label: "x",
            x_values: &[1.0, 2.0],
            y_label: "y",
            y_values: &[1.0, 2.0],
            cells: &cells,
            legend: "v",
            marks: &[true, false, false, true],
        };
        let probe = text_probe::draw_counting(|root| map.draw(root, false));
        assert_eq!(probe.text_calls, 0);
        assert!(probe.pixels > 1000);
        // The probe does see text when there is some.
        let probe = text_probe::draw_counting(|root| map.draw(root, true));
        assert!(probe.text_calls > 0);
    }

    #[test]
    fn colour_map_ends_and_clamps() {
        assert_eq!(colour(0.0), RGBColor(68, 1, 84));
        assert_eq!(colour(1.0), RGBColor(253, 231, 37));
        assert_eq!(colour(7.0), colour(1.0));
        assert_eq!(colour(f64::NAN), colour(0.0));
    }
}
