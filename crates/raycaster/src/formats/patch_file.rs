//! Reader for Bézier patch files, the layout in which the Utah teapot's 32
//! bicubic patches are usually distributed (`shared/spec/scene-format.md`,
//! "Patch file").
//!
//! Layout, one record per line:
//!
//! ```text
//! 32                                  number of patches (≥ 1)
//! 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16      one line per patch: 16 vertex
//! ...                                         indices, 1-based, row-major
//! 290                                 number of vertices (≥ 1)
//! 1.4 0.0 2.4                         one `x y z` line per vertex
//! ...
//! ```
//!
//! Fields are separated by spaces, tabs and/or commas (the teapot file
//! itself uses spaces; other copies use `1, 2, 3`); one trailing comma on a
//! line is accepted, an empty field between two commas is not. Blank lines
//! are skipped anywhere, and CRLF line endings are accepted. Every error
//! names the line it is on: a missing or malformed count, a patch line
//! without exactly 16 indices, an index that is 0, negative, not an integer
//! or beyond the vertex count (reported on its patch line), a vertex line
//! without exactly three numbers, a coordinate that is not a number or not
//! finite, a file that ends early (reported one past its last line), zero
//! patches or vertices, and anything but blank lines after the last vertex.

use crate::math::Vec3;

/// Why a patch file cannot be read: the line (1-based) and what was wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct PatchFileError {
    /// Line number, counted from 1.
    pub line: usize,
    /// What was expected there.
    pub message: String,
}

/// Control points per bicubic patch.
const POINTS_PER_PATCH: usize = 16;

/// The patches, each 16 control points row-major (point [i*4 + j] = row i, column j).
pub fn parse_patch_file(text: &str) -> Result<Vec<[Vec3; 16]>, PatchFileError> {
    let mut lines = Lines::new(text);
    let patch_count = lines.count("the number of patches")?;
    let mut indexed = Vec::with_capacity(patch_count.min(text.len() / 32 + 1));
    for k in 0..patch_count {
        let what = format!("patch {} of {patch_count} (16 vertex indices)", k + 1);
        let (line, fields) = lines.expect(&what)?;
        indexed.push((line, patch_indices(line, &fields)?));
    }
    let vertex_count = lines.count("the number of vertices")?;
    let mut vertices = Vec::with_capacity(vertex_count.min(text.len() / 6 + 1));
    for k in 0..vertex_count {
        let what = format!("vertex {} of {vertex_count} (x y z)", k + 1);
        let (line, fields) = lines.expect(&what)?;
        vertices.push(vertex(line, &fields)?);
    }
    if let Some((line, _)) = lines.next_record()? {
        return Err(error(
            line,
            format!("unexpected content after the last of the {vertex_count} vertices"),
        ));
    }
    indexed
        .into_iter()
        .map(|(line, indices)| resolve(line, &indices, &vertices))
        .collect()
}

fn error(line: usize, message: impl Into<String>) -> PatchFileError {
    PatchFileError {
        line,
        message: message.into(),
    }
}

/// The non-blank lines of the text, split into fields.
struct Lines<'a> {
    inner: std::iter::Enumerate<std::str::Lines<'a>>,
    /// Number of the last line read (0 before the first).
    last: usize,
}

impl<'a> Lines<'a> {
    fn new(text: &'a str) -> Self {
        Self {
            inner: text.lines().enumerate(),
            last: 0,
        }
    }

    /// The next non-blank line: its number and its fields.
    fn next_record(&mut self) -> Result<Option<(usize, Vec<&'a str>)>, PatchFileError> {
        for (i, text) in self.inner.by_ref() {
            self.last = i + 1;
            if !text.trim().is_empty() {
                return fields(text).map(|f| Some((i + 1, f))).map_err(|m| error(i + 1, m));
            }
        }
        Ok(None)
    }

    /// The next non-blank line, which must be there: `what` says what it holds.
    fn expect(&mut self, what: &str) -> Result<(usize, Vec<&'a str>), PatchFileError> {
        match self.next_record()? {
            Some(record) => Ok(record),
            None => Err(error(self.last + 1, format!("the file ends early: expected {what}"))),
        }
    }

    /// A line holding one count ≥ 1.
    fn count(&mut self, what: &str) -> Result<usize, PatchFileError> {
        let (line, fields) = self.expect(what)?;
        let [field] = fields[..] else {
            return Err(error(
                line,
                format!("expected {what} alone on its line, found {} fields", fields.len()),
            ));
        };
        match field.parse::<usize>() {
            Ok(0) => Err(error(line, format!("{what} is 0: expected at least 1"))),
            Ok(n) => Ok(n),
            Err(_) => Err(error(
                line,
                format!("expected {what} (a positive integer), found `{field}`"),
            )),
        }
    }
}

/// The fields of a line: separated by whitespace and/or commas, with one
/// trailing comma allowed.
fn fields(line: &str) -> Result<Vec<&str>, String> {
    let line = line.trim();
    let line = line.strip_suffix(',').unwrap_or(line);
    let mut out = Vec::new();
    for piece in line.split(',') {
        let before = out.len();
        out.extend(piece.split_whitespace());
        if out.len() == before {
            return Err("an empty field between two commas".to_string());
        }
    }
    Ok(out)
}

/// The 16 indices of a patch line, each ≥ 1 (not yet checked against the
/// vertex count, which comes later in the file).
fn patch_indices(line: usize, fields: &[&str]) -> Result<[usize; POINTS_PER_PATCH], PatchFileError> {
    if fields.len() != POINTS_PER_PATCH {
        return Err(error(
            line,
            format!("a patch needs 16 vertex indices, found {}", fields.len()),
        ));
    }
    let mut indices = [0; POINTS_PER_PATCH];
    for (slot, field) in indices.iter_mut().zip(fields) {
        *slot = match field.parse::<usize>() {
            Ok(0) => return Err(error(line, "vertex index 0: indices start at 1")),
            Ok(i) => i,
            Err(_) => {
                return Err(error(
                    line,
                    format!("expected a vertex index (a positive integer), found `{field}`"),
                ))
            }
        };
    }
    Ok(indices)
}

/// A vertex line: three finite numbers.
fn vertex(line: usize, fields: &[&str]) -> Result<Vec3, PatchFileError> {
    let [x, y, z] = fields[..] else {
        return Err(error(
            line,
            format!("a vertex needs three coordinates x y z, found {} fields", fields.len()),
        ));
    };
    let coordinate = |field: &str| match field.parse::<f64>() {
        Ok(c) if c.is_finite() => Ok(c),
        Ok(_) => Err(error(line, format!("the coordinate `{field}` is not finite"))),
        Err(_) => Err(error(line, format!("expected a number, found `{field}`"))),
    };
    Ok(Vec3::new(coordinate(x)?, coordinate(y)?, coordinate(z)?))
}

/// A patch's control points from its 1-based indices.
fn resolve(line: usize, indices: &[usize; POINTS_PER_PATCH], vertices: &[Vec3]) -> Result<[Vec3; 16], PatchFileError> {
    let mut points = [Vec3::ZERO; POINTS_PER_PATCH];
    for (p, &i) in points.iter_mut().zip(indices) {
        *p = *vertices.get(i - 1).ok_or_else(|| {
            error(
                line,
                format!("vertex index {i} is beyond the {} vertices of the file", vertices.len()),
            )
        })?;
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEAPOT: &str = include_str!("../../tests/data/meshes/teapot.bpt");

    /// A one-patch file: the flat grid (i/3, j/3, 0), vertex k = i*4 + j + 1.
    fn grid(separator: &str) -> String {
        let indices: Vec<String> = (1..=16).map(|i| i.to_string()).collect();
        let mut text = format!("1\n{}\n16\n", indices.join(separator));
        for i in 0..4 {
            for j in 0..4 {
                text += &format!("{}{separator}{}{separator}0\n", i as f64 / 3.0, j as f64 / 3.0);
            }
        }
        text
    }

    fn err(text: &str) -> PatchFileError {
        parse_patch_file(text).unwrap_err()
    }

    #[test]
    fn reads_the_teapot() {
        let patches = parse_patch_file(TEAPOT).unwrap();
        assert_eq!(patches.len(), 32);
        // Patch 1 starts with vertices 1 and 2; patch 21 (the lid's top) has
        // its whole first row at vertex 204; the last patch ends at vertex 93.
        assert_eq!(patches[0][0], Vec3::new(1.4, 0.0, 2.4));
        assert_eq!(patches[0][1], Vec3::new(1.4, -0.784, 2.4));
        assert!(patches[20][..4].iter().all(|&p| p == Vec3::new(0.0, 0.0, 3.15)));
        assert_eq!(patches[31][15], patches[8][12]);
    }

    #[test]
    fn spaces_commas_tabs_blank_lines_and_crlf_are_accepted() {
        let spaces = parse_patch_file(&grid(" ")).unwrap();
        assert_eq!(spaces[0][7], Vec3::new(1.0 / 3.0, 1.0, 0.0));
        assert_eq!(parse_patch_file(&grid(",")).unwrap(), spaces);
        assert_eq!(parse_patch_file(&grid(", ")).unwrap(), spaces);
        assert_eq!(parse_patch_file(&grid("\t,")).unwrap(), spaces);
        let crlf = grid(" ").replace('\n', ",\r\n\r\n");
        assert_eq!(parse_patch_file(&format!("\n{crlf}\n  \n")).unwrap(), spaces);
    }

    #[test]
    fn bad_counts_are_refused_on_their_line() {
        assert_eq!(err("").line, 1);
        assert!(err("").message.contains("ends early"));
        assert_eq!(err("0\n").line, 1);
        assert!(err("0\n").message.contains("is 0"));
        assert_eq!(err("two\n").line, 1);
        assert_eq!(err("1 2\n").line, 1);
        assert_eq!(err("-1\n").line, 1);
        let no_vertices = grid(" ").replacen("\n16\n", "\n0\n", 1);
        assert_eq!(err(&no_vertices).line, 3);
        let text_count = grid(" ").replacen("\n16\n", "\nmany\n", 1);
        assert_eq!(err(&text_count).line, 3);
    }

    #[test]
    fn patch_lines_need_sixteen_positive_indices() {
        let short = grid(" ").replacen(" 16\n", "\n", 1);
        assert_eq!(err(&short).line, 2);
        assert!(err(&short).message.contains("found 15"));
        let long = grid(" ").replacen(" 16\n", " 16 1\n", 1);
        assert!(err(&long).message.contains("found 17"));
        let zero = grid(" ").replacen("1 2 ", "0 2 ", 1);
        assert_eq!(err(&zero), error(2, "vertex index 0: indices start at 1"));
        for bad in ["-2 ", "2.5 ", "x "] {
            let text = grid(" ").replacen("2 ", bad, 1);
            assert_eq!(err(&text).line, 2, "{bad}");
        }
        let beyond = grid(" ").replacen(" 16\n", " 17\n", 1);
        assert_eq!(err(&beyond).line, 2);
        assert!(err(&beyond).message.contains("17"));
        let empty_field = grid(",").replacen("1,2,", "1,,2,", 1);
        assert_eq!(err(&empty_field).line, 2);
    }

    #[test]
    fn vertex_lines_need_three_finite_numbers() {
        let text = grid(" ");
        // The first vertex is on line 4.
        for (bad, what) in [
            ("0 0 0 0\n", "fields"),
            ("0 0\n", "fields"),
            ("0 zero 0\n", "number"),
            ("0 1e400 0\n", "finite"),
            ("0 nan 0\n", "finite"),
            ("inf 0 0\n", "finite"),
        ] {
            let e = err(&text.replacen("0 0 0\n", bad, 1));
            assert_eq!(e.line, 4, "{bad}");
            assert!(e.message.contains(what), "{bad}: {e}");
        }
    }

    #[test]
    fn a_truncated_file_is_refused_past_its_last_line() {
        let text = grid(" ");
        let lines: Vec<&str> = text.lines().collect();
        for keep in 1..lines.len() {
            let cut = lines[..keep].join("\n");
            let e = err(&cut);
            assert_eq!(e.line, keep + 1, "{keep} lines: {e}");
            assert!(e.message.contains("ends early"), "{e}");
        }
    }

    #[test]
    fn trailing_content_is_refused() {
        let e = err(&format!("{}\n\n1 2 3\n", grid(" ")));
        assert_eq!(e.line, 22);
        assert!(e.message.contains("after the last"));
        assert!(parse_patch_file(&format!("{}\n\n \t\n", grid(" "))).is_ok());
    }

    #[test]
    fn errors_print_their_line() {
        assert_eq!(
            err("0").to_string(),
            "line 1: the number of patches is 0: expected at least 1"
        );
    }
}
