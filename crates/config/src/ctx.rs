//! Error locations: the span of every key in the original text (from a
//! span-keeping parse), and the overrides applied on top of it.

use std::collections::BTreeMap;
use std::ops::Range;

use toml::de::{DeTable, DeValue};

use crate::error::{ConfigError, Location, one_line, override_at, to_u32};

/// Deepest key path in the schema (`link.forward.delay_s`); spans below it
/// are never needed, and stopping there bounds the walk on hostile input.
const MAX_DEPTH: usize = 3;

#[derive(Debug, Clone, Copy)]
struct Entry {
    key_start: usize,
    value_start: usize,
    value_end: usize,
}

/// Everything needed to say where a key is.
#[derive(Debug)]
pub(crate) struct Ctx<'a> {
    pub origin: &'a str,
    text: &'a str,
    spans: BTreeMap<String, Entry>,
    overrides: &'a [(String, String)],
}

impl<'a> Ctx<'a> {
    /// Parse `text` keeping spans; a syntax error is reported here.
    pub fn new(
        origin: &'a str,
        text: &'a str,
        overrides: &'a [(String, String)],
    ) -> Result<Self, ConfigError> {
        let mut ctx = Ctx {
            origin,
            text,
            spans: BTreeMap::new(),
            overrides,
        };
        match DeTable::parse(text) {
            Ok(doc) => {
                ctx.collect(doc.get_ref(), "", 1);
                Ok(ctx)
            }
            Err(e) => Err(ConfigError::Syntax {
                at: ctx.at_offset(e.span().map_or(0, |s| s.start)),
                message: one_line(e.message()),
            }),
        }
    }

    fn collect(&mut self, table: &DeTable<'_>, prefix: &str, depth: usize) {
        for (k, v) in table.iter() {
            let path = if prefix.is_empty() {
                k.get_ref().to_string()
            } else {
                format!("{prefix}.{}", k.get_ref())
            };
            let entry = Entry {
                key_start: k.span().start,
                value_start: v.span().start,
                value_end: v.span().end,
            };
            if let (DeValue::Table(t), true) = (v.get_ref(), depth < MAX_DEPTH) {
                self.collect(t, &path, depth + 1);
            }
            self.spans.insert(path, entry);
        }
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub fn at_offset(&self, offset: usize) -> Location {
        let bytes = self.text.as_bytes();
        let before = &bytes[..offset.min(bytes.len())];
        let line_start = before
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |i| i + 1);
        let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
        // Count characters, not bytes: skip UTF-8 continuation bytes.
        let column = before[line_start..]
            .iter()
            .filter(|&&b| b & 0xC0 != 0x80)
            .count()
            + 1;
        Location::File {
            file: self.origin.to_string(),
            line: Some(to_u32(line)),
            column: Some(to_u32(column)),
        }
    }

    fn file_only(&self) -> Location {
        Location::File {
            file: self.origin.to_string(),
            line: None,
            column: None,
        }
    }

    fn last_override(&self, path: &str) -> Option<Location> {
        self.overrides
            .iter()
            .rev()
            .find(|(k, _)| k == path)
            .map(|(k, v)| override_at(k, v))
    }

    /// Where the value of one of `paths` is: an override of any of them
    /// first (it is what changed), else the first one written in the file,
    /// else the nearest enclosing table of the first, else just the file.
    pub fn locate(&self, paths: &[&str]) -> Location {
        if let Some(loc) = paths.iter().find_map(|p| self.last_override(p)) {
            return loc;
        }
        if let Some(e) = paths.iter().find_map(|p| self.spans.get(*p)) {
            return self.at_offset(e.value_start);
        }
        let mut prefix = paths.first().copied().unwrap_or("");
        while let Some(i) = prefix.rfind('.') {
            prefix = &prefix[..i];
            if let Some(e) = self.spans.get(prefix) {
                return self.at_offset(e.value_start);
            }
        }
        self.file_only()
    }

    /// Where a key itself is written (for unknown keys).
    pub fn locate_key(&self, path: &str) -> Location {
        if let Some(loc) = self.last_override(path) {
            return loc;
        }
        match self.spans.get(path) {
            Some(e) => self.at_offset(e.key_start),
            None => self.locate(&[path]),
        }
    }

    /// File position of a key, for ordering errors as they appear in the file.
    pub fn key_offset(&self, path: &str) -> usize {
        self.spans.get(path).map_or(usize::MAX, |e| e.key_start)
    }

    /// The innermost key whose value contains a byte span (for errors from
    /// the value parser, which carry a span but no key).
    pub fn key_at(&self, span: &Range<usize>) -> Option<&str> {
        self.spans
            .iter()
            .filter(|(_, e)| e.value_start <= span.start && span.end <= e.value_end)
            .max_by_key(|(_, e)| e.value_start)
            .map(|(k, _)| k.as_str())
    }

    /// An invalid-value error at `key`.
    pub fn invalid(&self, key: &str, reason: impl Into<String>) -> ConfigError {
        self.invalid_at(&[key], reason)
    }

    /// An invalid-value error naming `keys[0]`, located at the first of
    /// `keys` that can be located (for checks relating several keys).
    pub fn invalid_at(&self, keys: &[&str], reason: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            at: self.locate(keys),
            key: keys.first().copied().unwrap_or("").to_string(),
            reason: one_line(&reason.into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_columns_point_at_values() {
        let text = "[rates]\nmaster_hz = 5\n\n[ptdpc.master]\n  b = -3\n";
        let ctx = Ctx::new("x.toml", text, &[]).unwrap();
        assert_eq!(ctx.locate(&["ptdpc.master.b"]).to_string(), "x.toml:5:7");
        assert_eq!(ctx.locate_key("ptdpc.master.b").to_string(), "x.toml:5:3");
        assert_eq!(ctx.locate(&["rates.master_hz"]).to_string(), "x.toml:2:13");
        // Absent key: falls back to its table header.
        assert_eq!(ctx.locate(&["rates.slave_hz"]).to_string(), "x.toml:1:1");
        // Absent table: the file alone.
        assert_eq!(ctx.locate(&["wheel.inertia_kg_m2"]).to_string(), "x.toml");
        assert_eq!(ctx.key_at(&(44..46)), Some("ptdpc.master.b"));
    }

    #[test]
    fn overrides_take_precedence() {
        let ov = vec![("rates.master_hz".to_string(), "7".to_string())];
        let ctx = Ctx::new("x.toml", "[rates]\nmaster_hz = 5\n", &ov).unwrap();
        assert_eq!(
            ctx.locate(&["rates.slave_hz", "rates.master_hz"])
                .to_string(),
            "override rates.master_hz=7"
        );
    }

    #[test]
    fn columns_count_characters() {
        let ctx = Ctx::new("x.toml", "name = \"é\" \nx = 1", &[]).unwrap();
        assert_eq!(ctx.locate(&["x"]).to_string(), "x.toml:2:5");
        assert_eq!(ctx.at_offset(11).to_string(), "x.toml:1:11");
    }
}
