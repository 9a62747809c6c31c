//! The paper's figures redrawn from telemetry, as PNG and SVG.
//!
//! Text needs a TrueType font, and plotters (built without system font
//! lookup) only knows fonts registered at run time. We try a few usual
//! system paths once; where none exists the figures are still drawn, with
//! lines and axes but no text, rather than failing the run.

mod heatmap;
mod lines;
mod scenarios;
mod series;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;
use teleop::{MasterRow, SlaveRow};

pub use heatmap::{plot_heatmap, plot_heatmap_with_marks};
use lines::{Line, LineFigure, PALETTE, Panel};
pub use scenarios::{RunRows, ScenarioPlots};
use series::{MAX_POINTS, decimate, running_integral};

use crate::ReportError;

/// The family all our text uses; the found font is registered under it.
pub(crate) const FAMILY: &str = "sans-serif";

/// Overrides the search below; a path to any TrueType/OpenType font.
pub const FONT_ENV: &str = "TELEPASS_PLOT_FONT";

const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
    "/usr/share/fonts/truetype/noto/NotoSans-Regular.ttf",
    "/usr/share/fonts/noto/NotoSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "/Library/Fonts/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Whether a font was found and registered (looked up once per process).
pub fn fonts_available() -> bool {
    static FOUND: OnceLock<bool> = OnceLock::new();
    *FOUND.get_or_init(|| {
        let env = std::env::var_os(FONT_ENV).map(PathBuf::from);
        env.into_iter()
            .chain(FONT_PATHS.iter().map(PathBuf::from))
            .any(|p| register(&p))
    })
}

fn register(path: &Path) -> bool {
    let Ok(bytes) = std::fs::read(path) else {
        return false;
    };
    // plotters keeps a `&'static` to the font: leak it, once per process.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font(FAMILY, FontStyle::Normal, bytes).is_ok()
}

/// plotters' error types are generic over the backend; keep them as text.
pub(crate) trait PlotResult<T> {
    fn pe(self) -> Result<T, String>;
}

impl<T, E: std::fmt::Display> PlotResult<T> for Result<T, E> {
    fn pe(self) -> Result<T, String> {
        self.map_err(|e| e.to_string())
    }
}

fn plot_err(path: &Path, message: String) -> ReportError {
    ReportError::Plot {
        path: path.to_path_buf(),
        message,
    }
}

/// Draw `fig` to `<dir>/<stem>.png` and `<dir>/<stem>.svg`.
fn save_both(dir: &Path, stem: &str, fig: &LineFigure) -> Result<[PathBuf; 2], ReportError> {
    let text = fonts_available();
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    {
        let root = BitMapBackend::new(&png, fig.size_px).into_drawing_area();
        fig.draw(&root, text).map_err(|m| plot_err(&png, m))?;
    }
    {
        let root = SVGBackend::new(&svg, fig.size_px).into_drawing_area();
        fig.draw(&root, text).map_err(|m| plot_err(&svg, m))?;
    }
    Ok([png, svg])
}

/// A file-name-safe form of a run label.
fn stem_part(pc: &str) -> String {
    pc.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn line<T>(label: &str, color: usize, rows: &[T], f: impl Fn(&T) -> (f64, f64)) -> Line {
    Line {
        label: label.to_owned(),
        color: PALETTE[color % PALETTE.len()],
        points: decimate(rows, MAX_POINTS, f),
    }
}

/// A line from already computed points (e.g. a running integral).
fn line_of(label: &str, color: usize, points: &[(f64, f64)]) -> Line {
    line(label, color, points, |&p| p)
}

fn integral(slave: &[SlaveRow], f: impl Fn(&SlaveRow) -> f64) -> Vec<(f64, f64)> {
    running_integral(slave.iter().map(|r| (r.t_s, f(r))))
}

fn err_cmd(r: &SlaveRow) -> f64 {
    (r.x_sc_rad - r.x_d_rad).abs()
}

fn err_cmd_without_pc(r: &SlaveRow) -> f64 {
    (r.x_sc_without_pc_rad - r.x_d_rad).abs()
}

fn err_actual(r: &SlaveRow) -> f64 {
    (r.x_a_rad - r.x_d_rad).abs()
}

fn master_figure(pc: &str, master: &[MasterRow]) -> LineFigure {
    LineFigure {
        caption: format!("Master steering input and ideal steering path (PC {pc})"),
        grid: (1, 1),
        size_px: (1200, 600),
        panels: vec![Panel {
            title: "master".into(),
            y_label: "angle (rad)".into(),
            lines: vec![
                line("x_m (master input)", 0, master, |r| (r.t_s, r.x_m_rad)),
                line("x_hd (ideal)", 2, master, |r| (r.t_s, r.x_hd_rad)),
            ],
        }],
    }
}

fn slave_figure(pc: &str, slave: &[SlaveRow]) -> LineFigure {
    LineFigure {
        caption: format!("Slave commanded, actual and ideal steering (PC {pc})"),
        grid: (1, 1),
        size_px: (1200, 600),
        panels: vec![Panel {
            title: "slave".into(),
            y_label: "angle (rad)".into(),
            lines: vec![
                line("x_sc (commanded)", 0, slave, |r| (r.t_s, r.x_sc_rad)),
                line("x_a (actual)", 1, slave, |r| (r.t_s, r.x_a_rad)),
                line("x_d (ideal)", 2, slave, |r| (r.t_s, r.x_d_rad)),
            ],
        }],
    }
}

fn error_figure(pc: &str, slave: &[SlaveRow]) -> LineFigure {
    // The without-PC command only differs from x_sc when a PC acted.
    let show_without = slave.iter().any(|r| r.x_sc_without_pc_rad != r.x_sc_rad);
    let mut abs = vec![
        line("|x_sc - x_d|", 0, slave, |r| (r.t_s, err_cmd(r))),
        line("|x_a - x_d|", 1, slave, |r| (r.t_s, err_actual(r))),
    ];
    let mut int = vec![
        line_of("int |x_sc - x_d| dt", 0, &integral(slave, err_cmd)),
        line_of("int |x_a - x_d| dt", 1, &integral(slave, err_actual)),
    ];
    if show_without {
        abs.push(line("|x_sc without PC - x_d|", 4, slave, |r| {
            (r.t_s, err_cmd_without_pc(r))
        }));
        int.push(line_of(
            "int |x_sc without PC - x_d| dt",
            4,
            &integral(slave, err_cmd_without_pc),
        ));
    }
    LineFigure {
        caption: format!("Absolute and integrated absolute error (PC {pc})"),
        grid: (2, 1),
        size_px: (1200, 900),
        panels: vec![
            Panel {
                title: "absolute error".into(),
                y_label: "error (rad)".into(),
                lines: abs,
            },
            Panel {
                title: "integrated absolute error".into(),
                y_label: "integral (rad s)".into(),
                lines: int,
            },
        ],
    }
}

fn passivity_figure(pc: &str, master: &[MasterRow], slave: &[SlaveRow]) -> LineFigure {
    let panel = |title: &str, y: &str, l: Line| Panel {
        title: title.into(),
        y_label: y.into(),
        lines: vec![l],
    };
    LineFigure {
        caption: format!("Master and slave passivity observers and controllers (PC {pc})"),
        grid: (2, 2),
        size_px: (1400, 900),
        panels: vec![
            panel(
                "master PO",
                "po_m",
                line("po_m", 0, master, |r| (r.t_s, r.po_m)),
            ),
            panel(
                "master PC",
                "f_pc",
                line("f_pc", 1, master, |r| (r.t_s, r.f_pc)),
            ),
            panel(
                "slave PO",
                "po_s",
                line("po_s", 0, slave, |r| (r.t_s, r.po_s)),
            ),
            panel(
                "slave PC",
                "v_pc",
                line("v_pc", 1, slave, |r| (r.t_s, r.v_pc)),
            ),
        ],
    }
}

/// Draw one run's figures into `dir` (created if missing):
/// `master_<pc>`, `slave_<pc>`, `error_<pc>` and `passivity_<pc>`, each as
/// `.png` and `.svg` (the paper's Fig. 8-12). Returns the files written.
pub fn plot_run(
    dir: impl AsRef<Path>,
    pc: &str,
    master: &[MasterRow],
    slave: &[SlaveRow],
) -> Result<Vec<PathBuf>, ReportError> {
    let dir = dir.as_ref();
    std::fs::create_dir_all(dir).map_err(|e| ReportError::io(dir, e))?;
    let s = stem_part(pc);
    let figures = [
        (format!("master_{s}"), master_figure(pc, master)),
        (format!("slave_{s}"), slave_figure(pc, slave)),
        (format!("error_{s}"), error_figure(pc, slave)),
        (
            format!("passivity_{s}"),
            passivity_figure(pc, master, slave),
        ),
    ];
    let mut out = Vec::with_capacity(2 * figures.len());
    for (stem, fig) in &figures {
        out.extend(save_both(dir, stem, fig)?);
    }
    Ok(out)
}

fn comparison_figure(runs: &[(&str, &[SlaveRow])]) -> LineFigure {
    let lines = runs
        .iter()
        .enumerate()
        .map(|(i, (pc, slave))| line_of(&format!("PC {pc}"), i, &integral(slave, err_cmd)))
        .collect();
    LineFigure {
        caption: "Integrated absolute command error |x_sc - x_d| per run".into(),
        grid: (1, 1),
        size_px: (1200, 600),
        panels: vec![Panel {
            title: "integrated |x_sc - x_d|".into(),
            y_label: "integral (rad s)".into(),
            lines,
        }],
    }
}

/// The integrated command error of every run on one axis (the paper's
/// Fig. 12 comparison): `compare_error.png` and `.svg` in `dir`.
pub fn plot_comparison(
    dir: impl AsRef<Path>,
    runs: &[(&str, &[SlaveRow])],
) -> Result<Vec<PathBuf>, ReportError> {
    let dir = dir.as_ref();
    std::fs::create_dir_all(dir).map_err(|e| ReportError::io(dir, e))?;
    Ok(save_both(dir, "compare_error", &comparison_figure(runs))?.to_vec())
}

#[cfg(test)]
pub(crate) mod text_probe;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::TempDir;

    pub(crate) fn synthetic(n_master: usize, pc_acts: bool) -> (Vec<MasterRow>, Vec<SlaveRow>) {
        let saw = |t: f64| 0.25 * (2.0 * ((t / 10.0).fract()) - 1.0);
        let master = (0..n_master)
            .map(|i| {
                let t = i as f64 * 1e-3;
                MasterRow {
                    t_s: t,
                    x_hd_rad: saw(t),
                    x_m_rad: saw(t) + 0.01 * (t * 3.0).sin(),
                    po_m: (t * 0.5).cos(),
                    f_pc: if pc_acts {
                        (t * 2.0).sin().max(0.0)
                    } else {
                        0.0
                    },
                    ..MasterRow::default()
                }
            })
            .collect();
        let n_slave = n_master / 200;
        let slave = (0..n_slave)
            .map(|i| {
                let t = i as f64 * 0.2;
                let x_sc = saw(t - 0.4);
                SlaveRow {
                    t_s: t,
                    x_d_rad: saw(t),
                    x_sc_rad: x_sc,
                    x_sc_without_pc_rad: if pc_acts { x_sc + 0.005 } else { x_sc },
                    x_a_rad: saw(t - 0.8),
                    po_s: t.sin(),
                    v_pc: if pc_acts { 0.1 } else { 0.0 },
                    ..SlaveRow::default()
                }
            })
            .collect();
        (master, slave)
    }

    fn assert_png(path: &Path) {
        let bytes = std::fs::read(path).unwrap();
        assert!(bytes.len() > 1000, "{} too small", path.display());
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    }

    fn assert_svg(path: &Path) {
        let text = std::fs::read_to_string(path).unwrap();
        assert!(text.starts_with("<svg"), "{}", path.display());
        assert!(text.contains("<polyline") || text.contains("<path"));
        assert!(text.trim_end().ends_with("</svg>"));
    }

    #[test]
    fn run_plots_are_written_as_png_and_svg() {
        let tmp = TempDir::new("plots");
        let dir = tmp.path().join("figs");
        let (master, slave) = synthetic(30_000, true);
        let files = plot_run(&dir, "ptdpc", &master, &slave).unwrap();
        let names: Vec<String> = files
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        for stem in ["master", "slave", "error", "passivity"] {
            assert!(names.contains(&format!("{stem}_ptdpc.png")), "{names:?}");
            assert!(names.contains(&format!("{stem}_ptdpc.svg")), "{names:?}");
        }
        for f in &files {
            if f.extension().unwrap() == "png" {
                assert_png(f);
            } else {
                assert_svg(f);
            }
        }
        if fonts_available() {
            let svg = std::fs::read_to_string(dir.join("error_ptdpc.svg")).unwrap();
            assert!(svg.contains("without PC"), "legend missing");
        }

        let (_, off) = synthetic(30_000, false);
        let cmp = plot_comparison(&dir, &[("off", &off), ("ptdpc", &slave)]).unwrap();
        assert_eq!(cmp.len(), 2);
        assert_png(&cmp[0]);
        assert_svg(&cmp[1]);
    }

    #[test]
    fn empty_runs_still_plot() {
        let tmp = TempDir::new("plots-empty");
        let files = plot_run(tmp.path(), "off/x", &[], &[]).unwrap();
        assert_eq!(files.len(), 8);
        assert!(tmp.path().join("master_off_x.png").exists());
    }

    #[test]
    fn figures_draw_no_text_when_told_there_is_no_font() {
        let (master, slave) = synthetic(5_000, true);
        let figs = [
            master_figure("ptdpc", &master),
            slave_figure("ptdpc", &slave),
            error_figure("ptdpc", &slave),
            passivity_figure("ptdpc", &master, &slave),
            comparison_figure(&[("ptdpc", &slave)]),
        ];
        for fig in &figs {
            let probe = text_probe::draw_counting(|root| fig.draw(root, false));
            assert_eq!(probe.text_calls, 0, "{}", fig.caption);
            assert!(probe.pixels > 1000, "nothing drawn for {}", fig.caption);
            let with_text = text_probe::draw_counting(|root| fig.draw(root, true));
            assert!(with_text.text_calls > 0, "probe blind for {}", fig.caption);
        }
    }

    #[test]
    fn long_runs_are_decimated() {
        let (master, _) = synthetic(400_000, false);
        let fig = master_figure("off", &master);
        assert!(
            fig.panels[0]
                .lines
                .iter()
                .all(|l| l.points.len() <= MAX_POINTS)
        );
    }
}
