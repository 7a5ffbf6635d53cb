//! Scenario files (TOML, in `scenarios/`): who is in the team, where they start, which
//! formations they take and what triggers each switch, where they travel, what stands in the
//! way, the radio, the faults, and when to stop.
//!
//! Unknown keys are errors, and every error names the file, line, column and field: a scenario
//! that says something the simulator does not understand must not run silently without it.
//! The file is parsed once into spanned values (`toml::de::DeTable`); serde reads the types of
//! `types` from it, `validate` checks every value and their consistency by one mechanism
//! ([`check`]), and [`source`] turns a refused field's path back into its line.

pub mod check;
pub mod memory;
mod placement;
pub mod source;
mod types;
mod validate;

use std::path::Path;

use anyhow::Context;
use serde::Deserialize;

pub use placement::{Goals, Placed, Placement, Placer, RandomArea};
pub use protocol::Shape;
pub use source::Source;
pub use types::*;
pub use validate::{COORD_MAX_M, MAX_TIME_S};

/// A scenario value that is wrong, by its path in the file (`robots[2].placement`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// Where: the field's path, as in the file.
    pub path: String,
    /// What is wrong with it.
    pub message: String,
}

impl FieldError {
    /// The error `message` about the field at `path`.
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            message: message.into(),
        }
    }
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path, self.message)
    }
}

impl std::error::Error for FieldError {}

impl Scenario {
    /// Reads and checks a scenario file.
    ///
    /// # Errors
    /// The file cannot be read, is not valid TOML, has an unknown, missing or mistyped field, or
    /// fails a check of [`Scenario::validate`]; every error names the file, line and column.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read scenario {}", path.display()))?;
        Self::parse_named(&text, &path.display().to_string())
    }

    /// Parses and checks scenario text (errors name the text `scenario`).
    ///
    /// # Errors
    /// As [`Scenario::load`].
    pub fn parse(text: &str) -> anyhow::Result<Self> {
        Self::parse_named(text, "scenario")
    }

    /// Parses and checks scenario text read from the file called `name`.
    ///
    /// # Errors
    /// As [`Scenario::load`].
    pub fn parse_named(text: &str, name: &str) -> anyhow::Result<Self> {
        let doc = toml::de::DeTable::parse(text)
            .map_err(|e| anyhow::anyhow!(source::toml_error(name, text, &e, None)))?;
        let source = Source::new(name, text, &doc);
        let mut scenario = Scenario::deserialize(toml::de::Deserializer::from(doc))
            .map_err(|e| anyhow::anyhow!(source::toml_error(name, text, &e, Some(&source))))?;
        scenario.source = source;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Every check serde cannot make: ranges of every number, names, counts, consistency.
    ///
    /// # Errors
    /// Every failed check (the first twelve shown), each with its field's line.
    pub fn validate(&self) -> anyhow::Result<()> {
        let errors = validate::check(self);
        if errors.is_empty() {
            return Ok(());
        }
        let shown: Vec<String> = errors
            .iter()
            .take(validate::MAX_REPORTED)
            .map(|e| self.source.render(e))
            .collect();
        let more = errors.len().saturating_sub(validate::MAX_REPORTED);
        let tail = if more > 0 {
            format!("\n(and {more} more)")
        } else {
            String::new()
        };
        anyhow::bail!("{}{tail}", shown.join("\n"))
    }

    /// `error` with its place in the file, if the scenario came from one.
    pub fn error(&self, error: FieldError) -> anyhow::Error {
        self.source.error(error)
    }

    /// The robots' names, in world order: an entry's k-th robot of several is `<name><k>`.
    pub fn robot_names(&self) -> impl Iterator<Item = String> + '_ {
        self.robots.iter().flat_map(|r| {
            (0..r.count).map(move |k| {
                if r.count > 1 {
                    format!("{}{}", r.name, k + 1)
                } else {
                    r.name.clone()
                }
            })
        })
    }
}

#[cfg(test)]
mod tests;
