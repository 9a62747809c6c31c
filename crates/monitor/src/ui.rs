//! The dashboard, laid out for 80×24 (over ssh): a header, the processes,
//! the hops, four probe sparklines (PO_m, F_PC, PO_s, V_PC) and the newest
//! events. Drawing is a pure function of the model, so it is tested on
//! ratatui's in-memory backend and `--once` prints the same screen as text.

use protocol::{Hop, Role, StatsSample, status_flags};
use ratatui::Frame;
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph, Row, Sparkline, Table};

use crate::model::{Deployment, Proc, probes};

/// What the screen says about the monitor itself.
#[derive(Debug, Clone, Copy)]
pub struct View {
    pub attached: bool,
    pub paused: bool,
    pub interval_ms: u64,
}

/// The probes charted, as (process, probe name, label, unit).
const CHARTS: [(Role, &str, &str, &str); 4] = [
    (Role::Master, "po_m", "PO_m", "J"),
    (Role::Master, "f_pc", "F_PC", "Nm"),
    (Role::Slave, "po_s", "PO_s", "J"),
    (Role::Slave, "v_pc", "V_PC", "r/s"),
];

pub fn draw(f: &mut Frame, d: &Deployment, now_ns: u64, v: &View) {
    // Borders and the header around one line per process shown.
    let proc_lines = 3 + d.shown().count() as u16;
    let [head, procs, hops, charts, events] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(proc_lines),
        Constraint::Length(7),
        Constraint::Length(5),
        Constraint::Min(3),
    ])
    .areas(f.area());
    f.render_widget(header(d, v), head);
    if !v.attached {
        let msg = Paragraph::new(format!(
            "waiting for namespace {:?}: no iceoryx2 node yet (start the deployment; \
             the monitor attaches when it appears)",
            d.namespace
        ))
        .wrap(ratatui::widgets::Wrap { trim: true })
        .block(Block::bordered().title(" telepass "));
        f.render_widget(msg, procs.union(hops));
        return;
    }
    f.render_widget(processes(d, now_ns), procs);
    f.render_widget(hop_table(d), hops);
    let cols = Layout::horizontal([Constraint::Ratio(1, 4); 4]).split(charts);
    for (area, chart) in cols.iter().zip(CHARTS) {
        render_chart(f, *area, d, chart);
    }
    f.render_widget(event_list(d, events.height.saturating_sub(2)), events);
}

fn header(d: &Deployment, v: &View) -> Paragraph<'static> {
    let t = d.run_t_s().map_or("-".to_string(), |t| format!("{t:.1} s"));
    let mut spans = vec![
        Span::styled(
            "telepass monitor",
            Style::new().add_modifier(Modifier::BOLD),
        ),
        Span::raw(format!(
            "  ns {}  run t {t}  every {} ms",
            d.namespace, v.interval_ms
        )),
    ];
    if v.paused {
        spans.push(Span::styled("  PAUSED", Style::new().fg(Color::Yellow)));
    }
    spans.push(Span::raw("  [p]ause [q]uit"));
    Paragraph::new(Line::from(spans))
}

fn dash() -> String {
    "-".into()
}

/// A number without a unit; NaN (no data in the interval) as "-".
fn fmt(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        dash()
    }
}

fn state_style(state: &str) -> Style {
    match state {
        "running" => Style::new().fg(Color::Green),
        "safe_state" | "starting" | "ready" | "waiting" => Style::new().fg(Color::Yellow),
        "silent" => Style::new().fg(Color::Red),
        _ => Style::new(),
    }
}

fn process_row(role: Role, p: &Proc, now_ns: u64) -> Row<'static> {
    let state = p.state(now_ns);
    let style = state_style(&state);
    let st = p.status.as_ref();
    let s = p.stats.as_ref();
    let wake = s.map_or_else(dash, |s| {
        format!(
            "{}/{}/{}",
            fmt(s.wake_p50_us, 0),
            fmt(s.wake_p99_us, 0),
            fmt(s.wake_max_us, 0)
        )
    });
    let watchdog = st.map_or_else(dash, |s| {
        if s.flags & status_flags::WATCHDOG_FIRED != 0 {
            "fired".into()
        } else {
            "ok".into()
        }
    });
    Row::new(vec![
        role.name().to_string(),
        state,
        st.map_or_else(dash, |s| s.pid.to_string()),
        p.rate_hz().map_or_else(dash, |r| fmt(r, 1)),
        wake,
        st.map_or_else(dash, |s| s.missed_deadlines.to_string()),
        st.map_or_else(dash, |s| s.rejected.to_string()),
        watchdog,
        p.restarts.to_string(),
    ])
    .style(style)
}

fn processes(d: &Deployment, now_ns: u64) -> Table<'static> {
    let rows: Vec<_> = d
        .shown()
        .filter_map(|r| Some(process_row(r, d.proc(r)?, now_ns)))
        .collect();
    Table::new(
        rows,
        [
            Constraint::Length(6),
            Constraint::Length(10),
            Constraint::Length(7),
            Constraint::Length(7),
            Constraint::Length(15),
            Constraint::Length(7),
            Constraint::Length(8),
            Constraint::Length(5),
            Constraint::Length(3),
        ],
    )
    .header(
        Row::new([
            "role",
            "state",
            "pid",
            "rate Hz",
            "wake p50/99/max",
            "missed",
            "rejected",
            "wdog",
            "rst",
        ])
        .style(Style::new().add_modifier(Modifier::BOLD)),
    )
    .column_spacing(1)
    .block(Block::bordered().title(" processes · wake-up µs over the last interval "))
}

fn count(v: Option<u64>) -> String {
    v.map_or_else(dash, |v| v.to_string())
}

/// Milliseconds with the precision a delay of that size deserves.
fn ms(us: Option<f64>) -> String {
    match us {
        Some(u) if u.is_finite() && u >= 10_000.0 => format!("{:.0}", u / 1e3),
        Some(u) if u.is_finite() => format!("{:.2}", u / 1e3),
        _ => dash(),
    }
}

fn hop_table(d: &Deployment) -> Table<'static> {
    let rows = Hop::ALL.iter().map(|h| {
        let v = d.hop(*h);
        Row::new(vec![
            h.direction().replace(' ', ""),
            count(v.sent),
            count(v.received),
            count(v.rejected),
            count(v.lost_by_link),
            count(v.in_flight),
            format!("{}/{}", ms(v.delay_p50_us), ms(v.delay_p99_us)),
            v.latency_p99_us
                .filter(|x| x.is_finite())
                .map_or_else(dash, |x| format!("{x:.0}")),
        ])
    });
    Table::new(
        rows,
        [
            Constraint::Length(12),
            Constraint::Length(8),
            Constraint::Length(8),
            Constraint::Length(5),
            Constraint::Length(6),
            Constraint::Length(5),
            Constraint::Length(15),
            Constraint::Length(10),
        ],
    )
    .header(
        Row::new([
            "hop",
            "sent",
            "received",
            "rej",
            "lost",
            "held",
            "delay ms p50/99",
            "ipc p99 µs",
        ])
        .style(Style::new().add_modifier(Modifier::BOLD)),
    )
    .column_spacing(1)
    .block(Block::bordered().title(" hops "))
}

/// The value an interval contributes to a chart: its extreme of larger
/// magnitude, so a controller's short pulses are not lost between samples.
fn extreme(s: &StatsSample, name: &str) -> Option<f64> {
    probes(s)
        .into_iter()
        .find(|(n, ..)| n == name)
        .map(|(_, _, lo, hi)| if hi.abs() >= lo.abs() { hi } else { lo })
        .filter(|v| v.is_finite())
}

/// Bar heights 8..=100 over the window's range (8, the window's minimum,
/// still draws a sliver, so a flat line stays visible).
pub fn scale(values: &[f64]) -> (Vec<u64>, f64, f64) {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let span = hi - lo;
    let bars = values
        .iter()
        .map(|v| {
            if span > 0.0 {
                8 + ((v - lo) / span * 92.0).round() as u64
            } else {
                8
            }
        })
        .collect();
    (bars, lo, hi)
}

fn render_chart(f: &mut Frame, area: Rect, d: &Deployment, chart: (Role, &str, &str, &str)) {
    let (role, name, label, unit) = chart;
    let width = usize::from(area.width.saturating_sub(2));
    let values: Vec<f64> = d
        .proc(role)
        .map(|p| p.history.iter().filter_map(|s| extreme(s, name)).collect())
        .unwrap_or_default();
    let tail = &values[values.len().saturating_sub(width)..];
    let (bars, lo, hi) = scale(tail);
    let title = match tail.last() {
        Some(v) => format!(" {label} {v:.3} {unit} "),
        None => format!(" {label} - "),
    };
    let range = if tail.is_empty() {
        String::new()
    } else {
        format!(" {lo:.2}..{hi:.2} ")
    };
    let spark = Sparkline::default()
        .data(bars)
        .max(100)
        .style(Style::new().fg(Color::Cyan))
        .block(
            Block::bordered()
                .title(title)
                .title_bottom(Line::from(range).right_aligned()),
        );
    f.render_widget(spark, area);
}

fn event_list(d: &Deployment, rows: u16) -> Paragraph<'static> {
    let n = usize::from(rows);
    let lines: Vec<Line> = d
        .events
        .iter()
        .skip(d.events.len().saturating_sub(n))
        .map(|e| Line::from(format!("{:>8.2} s  {}", e.t_s, e.text)))
        .collect();
    let body = if lines.is_empty() {
        vec![Line::from("no restarts or safe states so far")]
    } else {
        lines
    };
    Paragraph::new(body).block(Block::bordered().title(" events "))
}

/// The screen as plain text (`--once`, the tests and the README screenshot).
pub fn screen_text(d: &Deployment, now_ns: u64, v: &View, width: u16, height: u16) -> String {
    // The in-memory backend cannot fail (its error type is uninhabited).
    let Ok(mut term) = Terminal::new(TestBackend::new(width, height));
    let Ok(_) = term.draw(|f| draw(f, d, now_ns, v));
    let buf = term.backend().buffer();
    let mut out = String::new();
    for y in 0..buf.area.height {
        let line: String = (0..buf.area.width)
            .filter_map(|x| buf.cell((x, y)).map(|c| c.symbol().to_string()))
            .collect();
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{ProcState, StatusSample, pack_name};

    fn live() -> Deployment {
        let mut d = Deployment::new("demo");
        for (role, pid, hz) in [
            (Role::Master, 100, 1000.0),
            (Role::Slave, 200, 5.0),
            (Role::Shim, 300, 1000.0),
        ] {
            d.on_status(
                &StatusSample {
                    pid,
                    role: role.to_wire(),
                    state: ProcState::Running.to_wire(),
                    ..Default::default()
                },
                10,
            );
            for k in 0..30 {
                d.on_stats(&StatsSample {
                    role: role.to_wire(),
                    pid,
                    rate_hz: hz,
                    run_t_s: f64::from(k) * 0.25,
                    wake_p50_us: 25.0,
                    wake_p99_us: 140.0,
                    wake_max_us: 610.0,
                    probe0_name: pack_name(if role == Role::Master { "po_m" } else { "po_s" }),
                    probe0_min: -0.1,
                    probe0_max: f64::from(k) * 0.01,
                    ..Default::default()
                });
            }
        }
        d
    }

    #[test]
    fn fits_80_by_24_with_every_process_and_hop() {
        let v = View {
            attached: true,
            paused: false,
            interval_ms: 250,
        };
        let text = screen_text(&live(), 20, &v, 80, 24);
        assert_eq!(text.lines().count(), 24);
        for want in [
            "master running",
            "slave  running",
            "shim   running",
            "1000.0",
            "5.0",
            "25/140/610",
            "master→shim",
            "shim→master",
            "PO_m 0.290 J",
            "PO_s 0.290 J",
        ] {
            assert!(text.contains(want), "{want:?} missing from\n{text}");
        }
    }

    #[test]
    fn says_it_waits_for_an_absent_namespace() {
        let v = View {
            attached: false,
            paused: false,
            interval_ms: 250,
        };
        let text = screen_text(&Deployment::new("later"), 0, &v, 80, 24);
        assert!(text.contains("waiting for namespace \"later\""), "{text}");
    }

    #[test]
    fn scale_keeps_flat_and_negative_series_visible() {
        assert_eq!(scale(&[2.0, 2.0]).0, [8, 8]);
        let (bars, lo, hi) = scale(&[-1.0, 0.0, 1.0]);
        assert_eq!((bars, lo, hi), (vec![8, 54, 100], -1.0, 1.0));
    }
}
