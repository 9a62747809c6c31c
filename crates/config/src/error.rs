//! Config errors. Every variant displays as one line that starts with where
//! the problem is (`file:line:col`, a CSV `file:line`, or the override that
//! caused it) and names the key or CSV row.

use std::fmt;

/// Where an error points.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// A position in a config or trace file (1-based line and column).
    File {
        file: String,
        line: Option<u32>,
        column: Option<u32>,
    },
    /// A `key=value` given to [`crate::Experiment::with_overrides`], as
    /// `key=value`.
    Override(String),
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::File { file, line, column } => {
                write!(f, "{file}")?;
                if let Some(line) = line {
                    write!(f, ":{line}")?;
                    if let Some(column) = column {
                        write!(f, ":{column}")?;
                    }
                }
                Ok(())
            }
            Location::Override(kv) => write!(f, "override {kv}"),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: cannot read config: {reason}")]
    Read { path: String, reason: String },
    #[error("{at}: TOML syntax error: {message}")]
    Syntax { at: Location, message: String },
    #[error("{at}: unknown key `{key}` in {table}; expected one of {expected}")]
    UnknownKey {
        at: Location,
        key: String,
        /// `[rates]`-style, or `the top level`.
        table: String,
        expected: String,
    },
    /// A key with a wrong type or an invalid value.
    #[error("{at}: {key}: {reason}")]
    Invalid {
        at: Location,
        key: String,
        reason: String,
    },
    /// A bad row in a trace CSV; `at` is the CSV file and line, `row` the
    /// 1-based data row (the header is not a row).
    #[error("{at}: row {row}: {column}: {reason}")]
    Csv {
        at: Location,
        row: usize,
        column: String,
        reason: String,
    },
    #[error("unknown preset `{0}`; expected one of paper, paper-si, deterministic, soak")]
    UnknownPreset(String),
}

/// Saturating conversion for line and column numbers.
pub(crate) fn to_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// The location of an override.
pub(crate) fn override_at(key: &str, value: &str) -> Location {
    Location::Override(format!("{}={}", one_line(key), one_line(value)))
}

/// Escape control characters (newlines in quoted keys, garbage bytes) so a
/// message stays on one line.
pub(crate) fn one_line(s: &str) -> String {
    if s.chars().any(char::is_control) {
        s.escape_debug().to_string()
    } else {
        s.to_string()
    }
}

/// `io::Error` display without the trailing ` (os error N)`.
pub(crate) fn io_reason(e: &std::io::Error) -> String {
    let s = e.to_string();
    match s.find(" (os error ") {
        Some(i) => s[..i].to_string(),
        None => s,
    }
}
