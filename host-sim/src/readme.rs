//! Generated sections of a README: text between two marker lines that a command rewrites from a
//! figures file, and that a test compares with what the file renders, so that prose never
//! carries a figure by hand.

use std::path::Path;

use anyhow::{Context, bail};

/// The two marker lines around one generated section.
#[derive(Debug, Clone, Copy)]
pub struct Section {
    /// The opening line (an HTML comment that names the command which writes the section).
    pub begin: &'static str,
    /// The closing line.
    pub end: &'static str,
}

impl Section {
    /// The section in `text`, markers included, if it has one.
    pub fn find<'t>(&self, text: &'t str) -> Option<&'t str> {
        let a = text.find(self.begin)?;
        let b = text[a..].find(self.end)? + a + self.end.len();
        Some(&text[a..b])
    }

    /// The section with `body` between its markers.
    pub fn render(&self, body: &str) -> String {
        format!(
            "{}\n{}\n{}",
            self.begin,
            body.trim_end_matches('\n'),
            self.end
        )
    }

    /// `text` with its section's body replaced by `body`.
    ///
    /// # Errors
    /// `text` has no section (both marker lines, in order).
    pub fn replace(&self, text: &str, body: &str) -> anyhow::Result<String> {
        let Some(old) = self.find(text) else {
            bail!(
                "no generated section: add the lines\n{}\n{}\nwhere it goes",
                self.begin,
                self.end
            );
        };
        Ok(text.replacen(old, &self.render(body), 1))
    }

    /// Rewrites the section of the file at `path`; returns whether it changed.
    ///
    /// # Errors
    /// The file cannot be read or written, or has no section.
    pub fn update(&self, path: &Path, body: &str) -> anyhow::Result<bool> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let new = self
            .replace(&text, body)
            .with_context(|| path.display().to_string())?;
        if new == text {
            return Ok(false);
        }
        std::fs::write(path, new).with_context(|| format!("cannot write {}", path.display()))?;
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: Section = Section {
        begin: "<!-- b -->",
        end: "<!-- e -->",
    };

    #[test]
    fn replaces_only_the_body_and_keeps_the_rest() {
        let text = "intro\n<!-- b -->\nold\n<!-- e -->\nafter\n";
        let new = S.replace(text, "new\n").unwrap();
        assert_eq!(new, "intro\n<!-- b -->\nnew\n<!-- e -->\nafter\n");
        assert_eq!(S.replace(&new, "new").unwrap(), new);
        assert!(S.replace("no markers", "x").is_err());
        assert!(S.replace("<!-- e --> then <!-- b -->", "x").is_err());
    }
}
