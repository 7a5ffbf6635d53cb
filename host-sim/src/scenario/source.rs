//! Where each value of a scenario file stands: the file's name and text, and the byte span of
//! every key path (`robots[1].start.x`), taken from the spans of the one parse
//! (`toml::de::DeTable`, each value a `toml::Spanned`), so that a check made after
//! deserializing can still name the line and column of what it refuses.

use std::collections::HashMap;
use std::ops::Range;
use std::sync::Arc;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::FieldError;

/// The file a scenario was read from, for errors that point into it. A scenario built in code
/// has none, and its errors name the field only.
#[derive(Debug, Clone, Default)]
pub struct Source(Option<Arc<Inner>>);

#[derive(Debug)]
struct Inner {
    name: String,
    text: String,
    spans: HashMap<String, Range<usize>>,
}

fn index(
    path: String,
    key: Range<usize>,
    value: &Spanned<DeValue<'_>>,
    out: &mut HashMap<String, Range<usize>>,
) {
    match value.get_ref() {
        DeValue::Table(t) => index_table(&path, t, out),
        DeValue::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                index(format!("{path}[{i}]"), v.span(), v, out);
            }
        }
        _ => {}
    }
    // A table's own span can be empty (the implicit `[a]` of `[a.b]`): point at its key.
    let span = value.span();
    out.insert(path, if span.is_empty() { key } else { span });
}

fn index_table(prefix: &str, table: &DeTable<'_>, out: &mut HashMap<String, Range<usize>>) {
    for (k, v) in table.iter() {
        let path = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        index(path, k.span(), v, out);
    }
}

impl Source {
    /// The spans of `doc`, parsed from `text`, read from the file called `name`.
    pub fn new(name: &str, text: &str, doc: &Spanned<DeTable<'_>>) -> Self {
        let mut spans = HashMap::new();
        index_table("", doc.get_ref(), &mut spans);
        Self(Some(Arc::new(Inner {
            name: name.to_string(),
            text: text.to_string(),
            spans,
        })))
    }

    /// The file's name, if the scenario came from one.
    pub fn name(&self) -> Option<&str> {
        self.0.as_ref().map(|s| s.name.as_str())
    }

    /// The 1-based line and column of the value at `path`, or of its nearest written ancestor
    /// (a default value stands nowhere: its table does), with that ancestor's path.
    pub fn locate(&self, path: &str) -> Option<(usize, usize, Range<usize>)> {
        let s = self.0.as_ref()?;
        let mut p = path;
        loop {
            if let Some(span) = s.spans.get(p) {
                let (line, col) = line_col(&s.text, span.start);
                return Some((line, col, span.clone()));
            }
            // Strip the last `.key` or `[i]`.
            let cut = p.rfind(['.', '['])?;
            p = &p[..cut];
        }
    }

    /// `error`, with the file, line and column of its field and the line itself.
    pub fn render(&self, error: &FieldError) -> String {
        let Some(s) = self.0.as_ref() else {
            return error.to_string();
        };
        let Some((line, col, span)) = self.locate(&error.path) else {
            return format!("{}: {error}", s.name);
        };
        let start = span.start.min(s.text.len());
        let line_start = s.text[..start].rfind('\n').map_or(0, |i| i + 1);
        let line_end = s.text[start..]
            .find('\n')
            .map_or(s.text.len(), |i| start + i);
        let content = s.text[line_start..line_end].trim_end_matches('\r');
        // Keep tabs, so that the marks stand under the value.
        let pad: String = s.text[line_start..start]
            .chars()
            .map(|c| if c == '\t' { '\t' } else { ' ' })
            .collect();
        let marked = s.text[start..span.end.clamp(start, line_end)]
            .chars()
            .count();
        let gutter = " ".repeat(line.to_string().len());
        format!(
            "{}: line {line}, column {col}: {error}\n{gutter} |\n{line} | {content}\n{gutter} | {pad}{}",
            s.name,
            "^".repeat(marked.max(1))
        )
    }

    /// `error` as an `anyhow::Error`, rendered with its place in the file.
    pub fn error(&self, error: FieldError) -> anyhow::Error {
        anyhow::anyhow!(self.render(&error))
    }
}

/// 1-based line and column (in characters) of byte `at` of `text`.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, text[start..at].chars().count() + 1)
}
