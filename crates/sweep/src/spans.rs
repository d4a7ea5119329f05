//! Where each key of a TOML document sits in its text, for error messages.

use std::collections::BTreeMap;
use std::ops::Range;

/// Byte ranges of every key path (`"system.phi"`, `"sweep.omega"`) and of its value.
#[derive(Debug, Clone, Default)]
pub struct SpanMap {
    keys: BTreeMap<String, (Range<usize>, Range<usize>)>,
}

impl SpanMap {
    /// Indexes `text`; a document that does not parse gives an empty map (the parse error
    /// carries its own span).
    pub fn new(text: &str) -> Self {
        let mut map = Self::default();
        if let Ok(doc) = toml::de::DeTable::parse(text) {
            map.walk("", doc.get_ref());
        }
        map
    }

    fn walk(&mut self, prefix: &str, table: &toml::de::DeTable<'_>) {
        for (key, value) in table {
            let path = if prefix.is_empty() {
                key.get_ref().to_string()
            } else {
                format!("{prefix}.{}", key.get_ref())
            };
            self.keys.insert(path.clone(), (key.span(), value.span()));
            if let toml::de::DeValue::Table(t) = value.get_ref() {
                self.walk(&path, t);
            }
        }
    }

    /// The value's span of `path`, else the span of its closest existing parent, else the
    /// document start.
    pub fn value(&self, path: &str) -> Range<usize> {
        self.lookup(path).map(|(_, v)| v).unwrap_or(0..0)
    }

    /// The key's span of `path`, with the same fallback as [`value`](Self::value).
    pub fn key(&self, path: &str) -> Range<usize> {
        self.lookup(path).map(|(k, _)| k).unwrap_or(0..0)
    }

    fn lookup(&self, path: &str) -> Option<(Range<usize>, Range<usize>)> {
        let mut p = path;
        loop {
            if let Some((k, v)) = self.keys.get(p) {
                return Some((k.clone(), v.clone()));
            }
            p = &p[..p.rfind('.')?];
        }
    }

    /// The deepest key path whose key or value covers byte `offset`.
    pub fn path_at(&self, offset: usize) -> Option<String> {
        self.keys
            .iter()
            .filter(|(_, (k, v))| k.contains(&offset) || v.contains(&offset) || k.start == offset)
            .max_by_key(|(p, _)| p.matches('.').count())
            .map(|(p, _)| p.clone())
    }

    /// Whether the document spells out `path`.
    pub fn contains(&self, path: &str) -> bool {
        self.keys.contains_key(path)
    }
}

/// 1-based line and column of byte `offset` in `text` (columns count characters).
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
    (line, before[line_start..].chars().count() + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_nested_keys_and_falls_back_to_parents() {
        let text = "version = 1\n[system]\nphi = 0.88\n";
        let m = SpanMap::new(text);
        let v = m.value("system.phi");
        assert_eq!(&text[v.clone()], "0.88");
        assert_eq!(line_column(text, v.start), (3, 7));
        assert_eq!(&text[m.key("system.phi")], "phi");
        assert_eq!(&text[m.key("system.missing")], "system");
        assert_eq!(m.value("nothing"), 0..0);
    }
}
