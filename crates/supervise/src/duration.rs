//! `--duration` values: plain seconds or a number with a unit.

use crate::SuperviseError;

/// Parses `40`, `40s`, `2.5s`, `500ms`, `10m`, `1h` into seconds (> 0, finite).
pub fn parse_duration_s(text: &str) -> Result<f64, SuperviseError> {
    let err = |reason| SuperviseError::Duration {
        text: text.to_string(),
        reason,
    };
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    if num.is_empty() {
        return Err(err("expected a number, e.g. 40, 40s, 500ms, 10m or 1h"));
    }
    let value: f64 = num
        .parse()
        .map_err(|_| err("expected a number, e.g. 40, 40s, 500ms, 10m or 1h"))?;
    let scale = match unit.trim() {
        "" | "s" => 1.0,
        "ms" => 1e-3,
        "m" | "min" => 60.0,
        "h" => 3600.0,
        _ => return Err(err("unknown unit (use ms, s, m or h)")),
    };
    let s = value * scale;
    if !(s.is_finite() && s > 0.0) {
        return Err(err("must be greater than zero"));
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units() {
        assert_eq!(parse_duration_s("40").unwrap(), 40.0);
        assert_eq!(parse_duration_s("40s").unwrap(), 40.0);
        assert_eq!(parse_duration_s("2.5s").unwrap(), 2.5);
        assert_eq!(parse_duration_s("500ms").unwrap(), 0.5);
        assert_eq!(parse_duration_s("10m").unwrap(), 600.0);
        assert_eq!(parse_duration_s("1h").unwrap(), 3600.0);
        for bad in ["", "s", "-3", "0", "3x", "1.2.3s", "ms5"] {
            let e = parse_duration_s(bad).unwrap_err().to_string();
            assert!(e.contains(&format!("{bad:?}")), "{bad}: {e}");
        }
    }
}
