//! The native scene format: TOML or JSON with one schema (the serde types
//! of [`crate::scene::description`]). Syntax and type errors come with the
//! parser's line and column.

use super::locate::line_col;
use super::toml_split;
use crate::scene::description::ObjectDesc;
use crate::scene::SceneDescription;
use crate::SceneError;
use std::path::Path;

/// Parses a TOML scene: its object tables a batch at a time where it has
/// any (see `toml_split`), else, or if anything in the pieces is wrong,
/// the whole file at once (so that errors read the same either way).
pub fn parse_toml(source: &str, file: &Path) -> Result<SceneDescription, SceneError> {
    match parse_toml_split(source) {
        Some(description) => Ok(description),
        None => parse_toml_whole(source, file),
    }
}

/// The object tables of one batch.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Objects {
    objects: Vec<ObjectDesc>,
}

fn parse_toml_split(source: &str) -> Option<SceneDescription> {
    let split = toml_split::split(source)?;
    let mut description: SceneDescription = toml::from_str(&split.rest).ok()?;
    // Objects in the rest too (an inline `objects = [...]`, an oddly
    // quoted header): the whole file decides, order and errors included.
    if !description.objects.is_empty() {
        return None;
    }
    // Exactly as many slots as tables: ten thousand instances' descriptions
    // stay alive through the build, and doubling leaves up to half unused.
    description.objects.reserve_exact(split.tables);
    for run in split.objects {
        let batch: Objects = toml::from_str(&source[run]).ok()?;
        description.objects.extend(batch.objects);
    }
    Some(description)
}

fn parse_toml_whole(source: &str, file: &Path) -> Result<SceneDescription, SceneError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    const SCENE: &str = r#"
version = 1 # [[objects]]
[camera]
eye = [0, 0, 5]
look_at = [0, 0, 0]
[materials.red]
diffuse = 0.7
color = [1, 0, 0]
[[objects]]
type = "sphere"
center = [0, 0, 0]
radius = 1
material = "red"
[[lights]]
type = "point"
position = [5, 5, 5]
[[objects]]
type = "polygon"
vertices = [
  [0, 0, 0], # [[objects]]
  [1, 0, 0],
  [0, 1, 0],
]
[[objects]]
type = "box"
min = [0, 0, 0]
max = [1, 1, 1]
transform = [{ translate = [1, 2, 3] }]
[materials.blue]
color = [0, 0, 1]
"#;

    #[test]
    fn split_parsing_reads_what_whole_parsing_reads() {
        let whole = parse_toml_whole(SCENE, Path::new("s.toml")).unwrap();
        assert_eq!(whole.objects.len(), 3);
        assert_eq!(whole.materials.len(), 2);
        assert_eq!(parse_toml_split(SCENE), Some(whole.clone()));
        assert_eq!(parse_toml(SCENE, Path::new("s.toml")).unwrap(), whole);
    }

    #[test]
    fn errors_in_object_tables_are_reported_as_for_the_whole_file() {
        let bad = SCENE.replace("radius = 1", "radius = -1");
        let split = parse_toml(&bad, Path::new("s.toml")).unwrap_err();
        let whole = parse_toml_whole(&bad, Path::new("s.toml")).unwrap_err();
        assert_eq!(split.to_string(), whole.to_string());
        assert!(split.to_string().contains("s.toml:12:10:"), "{split}");
    }

    #[test]
    fn mixed_inline_and_table_objects_fall_back_to_the_whole_file() {
        let mixed = format!("objects = [{{ type = \"sphere\", center = [0, 0, 0], radius = 1 }}]\n{SCENE}");
        assert_eq!(parse_toml_split(&mixed), None);
        assert!(parse_toml(&mixed, Path::new("s.toml")).is_err());
    }
}
