//! The native scene format: TOML or JSON with one schema (the serde types
//! of [`crate::scene::description`]). Syntax and type errors come with the
//! parser's line and column.

use super::locate::line_col;
use crate::scene::SceneDescription;
use crate::SceneError;
use std::path::Path;

/// Parses a TOML scene.
pub fn parse_toml(source: &str, file: &Path) -> Result<SceneDescription, SceneError> {
    toml::from_str(source).map_err(|e| {
        let message = e.message().trim_end().to_string();
        match e.span() {
            Some(span) => {
                let (line, col) = line_col(source, span.start);
                SceneError::at(file, line, Some(col), message)
            }
            None => SceneError::new(file, message),
        }
    })
}

/// Parses a JSON scene.
pub fn parse_json(source: &str, file: &Path) -> Result<SceneDescription, SceneError> {
    serde_json::from_str(source).map_err(|e| {
        let full = e.to_string();
        // serde_json appends " at line L column C"; we report those fields ourselves.
        let message = match full.rfind(" at line ") {
            Some(i) => full[..i].to_string(),
            None => full,
        };
        if e.line() == 0 {
            SceneError::new(file, message)
        } else {
            SceneError::at(file, e.line(), Some(e.column()), message)
        }
    })
}
