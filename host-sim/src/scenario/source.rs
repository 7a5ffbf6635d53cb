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
        let Some((_, _, span)) = self.locate(&error.path) else {
            return format!("{}: {error}", s.name);
        };
        snippet(&s.name, &s.text, span, &error.to_string())
    }

    /// The path of the innermost value whose span holds `span` (the field a toml or serde
    /// error points into).
    fn field_at(&self, span: &Range<usize>) -> Option<&str> {
        let s = self.0.as_ref()?;
        s.spans
            .iter()
            .filter(|(_, v)| v.start <= span.start && span.end <= v.end)
            .min_by(|a, b| {
                (a.1.end - a.1.start)
                    .cmp(&(b.1.end - b.1.start))
                    .then(b.0.len().cmp(&a.0.len()))
                    .then(a.0.cmp(b.0))
            })
            .map(|(k, _)| k.as_str())
    }

    /// `error` as an `anyhow::Error`, rendered with its place in the file.
    pub fn error(&self, error: FieldError) -> anyhow::Error {
        anyhow::anyhow!(self.render(&error))
    }
}

/// A toml syntax error or a serde type error of the file `name` holding `text`, in the form of
/// every other scenario error: the file, line and column, the field it points into when the
/// file parsed (`source`), the message, and the line with the value marked.
pub fn toml_error(
    name: &str,
    text: &str,
    error: &toml::de::Error,
    source: Option<&Source>,
) -> String {
    let Some(span) = error.span() else {
        return format!("{name}: {}", error.message());
    };
    // serde's messages quote the value: a long one is cut.
    let full = error.message().trim_end();
    let message = match full.char_indices().nth(MESSAGE_MAX) {
        Some((at, _)) => format!("{}…", &full[..at]),
        None => full.to_string(),
    };
    let message = match source.and_then(|s| s.field_at(&span)) {
        Some(path) => format!("{path}: {message}"),
        None => message.to_string(),
    };
    snippet(name, text, span, &message)
}

/// The most characters of a toml or serde message shown.
const MESSAGE_MAX: usize = 400;

/// The most characters of a line shown on either side of the marked value.
const SHOWN: usize = 60;

/// `name: line L, column C: message`, then the line (a long one cut around the value) with
/// the value at `span` marked.
fn snippet(name: &str, text: &str, span: Range<usize>, message: &str) -> String {
    let (line, col) = line_col(text, span.start);
    let start = floor_char(text, span.start.min(text.len()));
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let end = floor_char(text, span.end.clamp(start, line_end));
    let before: Vec<char> = text[line_start..start].chars().collect();
    let marked: Vec<char> = text[start..end].chars().collect();
    let after: Vec<char> = text[end..line_end].trim_end_matches('\r').chars().collect();
    let lead = before.len().saturating_sub(SHOWN);
    let shown_marked = marked.len().min(SHOWN);
    let tail = if shown_marked < marked.len() {
        0
    } else {
        after.len().min(SHOWN)
    };
    let cut_left = if lead > 0 { "…" } else { "" };
    let cut_right = if shown_marked < marked.len() || tail < after.len() {
        "…"
    } else {
        ""
    };
    let content: String = before[lead..]
        .iter()
        .chain(&marked[..shown_marked])
        .chain(&after[..tail])
        .collect();
    // Keep tabs, so that the marks stand under the value.
    let pad: String = cut_left
        .chars()
        .map(|_| ' ')
        .chain(
            before[lead..]
                .iter()
                .map(|&c| if c == '\t' { '\t' } else { ' ' }),
        )
        .collect();
    let gutter = " ".repeat(line.to_string().len());
    format!(
        "{name}: line {line}, column {col}: {message}\n{gutter} |\n{line} | {cut_left}{content}{cut_right}\n{gutter} | {pad}{}",
        "^".repeat(shown_marked.max(1))
    )
}

/// The largest char boundary of `text` at or before `at`.
fn floor_char(text: &str, mut at: usize) -> usize {
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    at
}

/// 1-based line and column (in characters) of byte `at` of `text`.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let at = floor_char(text, at.min(text.len()));
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, text[start..at].chars().count() + 1)
}
