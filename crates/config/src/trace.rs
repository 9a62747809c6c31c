//! Trace CSVs: the reference trajectory (`t_s,x_rad`) and per-packet delays
//! (`delay_s`). Blank lines and `#` comment lines are skipped; the first
//! other line is the header. Errors name the CSV file, its line and the data
//! row (1-based, header excluded).

use crate::error::{ConfigError, Location, one_line, to_u32};

fn at(file: &str, line: usize) -> Location {
    Location::File {
        file: file.to_string(),
        line: Some(to_u32(line)),
        column: None,
    }
}

/// Data rows of a CSV with the given header: (line number, fields).
fn rows<'t>(
    text: &'t str,
    file: &str,
    header: &[&str],
) -> Result<Vec<(usize, Vec<&'t str>)>, ConfigError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let want = header.join(",");
    let Some((header_line, got)) = lines.next() else {
        return Err(ConfigError::Invalid {
            at: at(file, 1),
            key: "header".into(),
            reason: format!("empty file; expected a `{want}` header and data rows"),
        });
    };
    let got_fields: Vec<&str> = got.split(',').map(str::trim).collect();
    if got_fields != header {
        return Err(ConfigError::Invalid {
            at: at(file, header_line),
            key: "header".into(),
            reason: format!("expected `{want}` (got `{}`)", one_line(got)),
        });
    }
    let mut out = Vec::new();
    for (row, (line, l)) in lines.enumerate() {
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        if fields.len() != header.len() {
            return Err(ConfigError::Csv {
                at: at(file, line),
                row: row + 1,
                column: want.clone(),
                reason: format!("expected {} fields, got {}", header.len(), fields.len()),
            });
        }
        out.push((line, fields));
    }
    if out.is_empty() {
        return Err(ConfigError::Invalid {
            at: at(file, header_line),
            key: "header".into(),
            reason: "no data rows after the header".into(),
        });
    }
    Ok(out)
}

fn number(
    field: &str,
    file: &str,
    line: usize,
    row: usize,
    column: &str,
) -> Result<f64, ConfigError> {
    let err = |reason: String| ConfigError::Csv {
        at: at(file, line),
        row,
        column: column.to_string(),
        reason,
    };
    let v: f64 = field
        .parse()
        .map_err(|_| err(format!("\"{}\" is not a number", one_line(field))))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(err(format!("must be finite (got {v})")))
    }
}

/// Reference samples `(t_s, x_rad)`, finite, `t_s` strictly increasing.
pub(crate) fn parse_reference(text: &str, file: &str) -> Result<Vec<(f64, f64)>, ConfigError> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (i, (line, f)) in rows(text, file, &["t_s", "x_rad"])?.into_iter().enumerate() {
        let row = i + 1;
        let t_s = number(f[0], file, line, row, "t_s")?;
        let x_rad = number(f[1], file, line, row, "x_rad")?;
        if let Some(&(prev_t_s, _)) = out.last()
            && t_s <= prev_t_s
        {
            return Err(ConfigError::Csv {
                at: at(file, line),
                row,
                column: "t_s".into(),
                reason: format!("must increase strictly (got {t_s} after {prev_t_s})"),
            });
        }
        out.push((t_s, x_rad));
    }
    Ok(out)
}

/// Per-packet delays, finite and >= 0.
pub(crate) fn parse_delays(text: &str, file: &str) -> Result<Vec<f64>, ConfigError> {
    let mut out = Vec::new();
    for (i, (line, f)) in rows(text, file, &["delay_s"])?.into_iter().enumerate() {
        let row = i + 1;
        let d = number(f[0], file, line, row, "delay_s")?;
        if d < 0.0 {
            return Err(ConfigError::Csv {
                at: at(file, line),
                row,
                column: "delay_s".into(),
                reason: format!("must be >= 0 (got {d})"),
            });
        }
        out.push(d);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_good_rows() {
        let text = "\u{feff}# swerve\nt_s,x_rad\n0,0\n\n1.5, 0.25\r\n3,-0.25\n";
        let r = parse_reference(text, "ref.csv").unwrap();
        assert_eq!(r, vec![(0.0, 0.0), (1.5, 0.25), (3.0, -0.25)]);
    }

    #[test]
    fn reference_bad_rows_name_line_row_and_column() {
        let mut text = String::from("t_s,x_rad\n");
        for i in 0..15 {
            text.push_str(&format!("{i},0\n"));
        }
        text.push_str("15,abc\n");
        let e = parse_reference(&text, "ref.csv").unwrap_err().to_string();
        assert_eq!(e, "ref.csv:17: row 16: x_rad: \"abc\" is not a number");

        let e = parse_reference("t_s,x_rad\n0,0\n0,1\n", "r.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:3: row 2: t_s: must increase strictly (got 0 after 0)"
        );
        let e = parse_reference("t_s,x_rad\n0,nan\n", "r.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:2: row 1: x_rad: must be finite (got NaN)"
        );
        let e = parse_reference("t_s,x_rad\n0,1,2\n", "r.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:2: row 1: t_s,x_rad: expected 2 fields, got 3"
        );
        let e = parse_reference("time,x\n0,1\n", "r.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:1: header: expected `t_s,x_rad` (got `time,x`)"
        );
        let e = parse_reference("t_s,x_rad\n", "r.csv").unwrap_err();
        assert!(
            e.to_string().starts_with("r.csv:1: header: no data rows"),
            "{e}"
        );
        let e = parse_reference("", "r.csv").unwrap_err();
        assert!(
            e.to_string().starts_with("r.csv:1: header: empty file"),
            "{e}"
        );
    }

    #[test]
    fn delays_good_and_bad() {
        assert_eq!(
            parse_delays("delay_s\n0.1\n0\n0.25\n", "d.csv").unwrap(),
            vec![0.1, 0.0, 0.25]
        );
        let e = parse_delays("delay_s\n0.1\n-0.2\n", "d.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "d.csv:3: row 2: delay_s: must be >= 0 (got -0.2)"
        );
        let e = parse_delays("delay_s\ninf\n", "d.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "d.csv:2: row 1: delay_s: must be finite (got inf)"
        );
        let e = parse_delays("delay_s\n\u{0}\u{1}\n", "d.csv").unwrap_err();
        assert!(!e.to_string().contains('\n'));
        assert!(e.to_string().contains("is not a number"), "{e}");
    }
}
