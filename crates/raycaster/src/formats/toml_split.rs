//! Splits a TOML scene into its `[[objects]]` tables and the rest, so that
//! a scene of a hundred thousand objects is parsed a batch of objects at a
//! time.
//!
//! The `toml` crate parses a whole document into a tree (every key, value
//! and span) before deserialising it: for a 10 MB file of 100 000 spheres
//! that tree peaked at over 300 MB. Parsed in batches, only one batch's
//! tree is alive at a time. Each `[[objects]]` table runs from its header
//! to the next header that is not one of its own sub-tables
//! (`[objects.texture]`); everything else (top-level keys, materials,
//! lights, definitions) is gathered, in order, into the rest.
//!
//! The scanner only has to find header lines: a line whose first
//! character is `[` while no array, inline table or multi-line string is
//! open. It follows strings (so that a bracket or `#` inside one counts
//! for nothing), comments and bracket depth; it does not check the syntax.
//! The caller parses the pieces with the `toml` crate and, if anything in
//! them is wrong or unusual, parses the whole file instead, so that errors
//! are reported exactly as for an unsplit file (see `native.rs`).

use std::ops::Range;

/// A scene split by [`split`].
#[derive(Debug, PartialEq)]
pub struct Split {
    /// Everything but the object tables, in file order (line breaks kept).
    pub rest: String,
    /// Byte ranges of the source, each a run of whole consecutive
    /// `[[objects]]` tables, in file order.
    pub objects: Vec<Range<usize>>,
    /// How many `[[objects]]` tables the runs hold.
    pub tables: usize,
}

/// Largest run of object tables parsed together: big enough that the
/// per-parse cost vanishes, small enough that its tree (some 50 bytes per
/// byte of text) stays under a megabyte. At 256 KB the tree of one batch
/// was most of the peak memory of 10 000 instances; 100 000 spheres read
/// no slower at 16 KB.
const BATCH_BYTES: usize = 16 << 10;

/// What a header line names.
#[derive(Clone, Copy, PartialEq)]
enum Header {
    /// `[[objects]]`: a new object table.
    Object,
    /// `[objects.…]` or `[[objects.…]]`: part of the current object.
    ObjectPart,
    /// Any other table.
    Other,
}

/// The header named by `line` (which starts with `[`, outside any value).
fn header(line: &str) -> Header {
    let inner = |open: &str, close: &str| {
        let rest = line.strip_prefix(open)?;
        let end = rest.find(close)?;
        Some(rest[..end].trim())
    };
    let part = |name: &str| name.starts_with("objects.") || name.starts_with("objects .");
    match (inner("[[", "]]"), inner("[", "]")) {
        (Some("objects"), _) => Header::Object,
        (Some(name), _) | (None, Some(name)) if part(name) => Header::ObjectPart,
        _ => Header::Other,
    }
}

/// Multi-line string state carried from one line to the next.
#[derive(Clone, Copy, PartialEq)]
enum Open {
    None,
    /// Inside `"""…"""`.
    Basic,
    /// Inside `'''…'''`.
    Literal,
}

/// Scans one line outside headers: updates the bracket depth and the
/// multi-line string state.
fn scan(line: &[u8], depth: &mut i64, open: &mut Open) {
    let mut i = 0;
    let starts = |i: usize, pat: &[u8]| line[i..].starts_with(pat);
    // Closes a multi-line string at `i` (with up to two extra quotes,
    // which belong to the string); returns the index after it.
    let close = |i: usize, q: u8| {
        let mut j = i + 3;
        let mut extra = 0;
        while extra < 2 && j < line.len() && line[j] == q {
            j += 1;
            extra += 1;
        }
        j
    };
    while i < line.len() {
        match *open {
            Open::Basic => {
                if line[i] == b'\\' {
                    i += 2;
                } else if starts(i, b"\"\"\"") {
                    i = close(i, b'"');
                    *open = Open::None;
                } else {
                    i += 1;
                }
            }
            Open::Literal => {
                if starts(i, b"'''") {
                    i = close(i, b'\'');
                    *open = Open::None;
                } else {
                    i += 1;
                }
            }
            Open::None => match line[i] {
                b'#' => return,
                b'"' if starts(i, b"\"\"\"") => {
                    *open = Open::Basic;
                    i += 3;
                }
                b'\'' if starts(i, b"'''") => {
                    *open = Open::Literal;
                    i += 3;
                }
                b'"' => {
                    i += 1;
                    while i < line.len() && line[i] != b'"' {
                        i += if line[i] == b'\\' { 2 } else { 1 };
                    }
                    i += 1;
                }
                b'\'' => {
                    i += 1;
                    while i < line.len() && line[i] != b'\'' {
                        i += 1;
                    }
                    i += 1;
                }
                b'[' | b'{' => {
                    *depth += 1;
                    i += 1;
                }
                b']' | b'}' => {
                    *depth -= 1;
                    i += 1;
                }
                _ => i += 1,
            },
        }
    }
}

/// Splits `source` (see the module docs). `None` where there is nothing to
/// gain (no `[[objects]]` table) or the scanner's view is unsure (a bracket
/// closed that was never opened).
pub fn split(source: &str) -> Option<Split> {
    let mut rest = String::new();
    let mut objects: Vec<Range<usize>> = Vec::new();
    let (mut depth, mut open) = (0i64, Open::None);
    // Whether the lines now being read belong to an object table.
    let mut in_object = false;
    let mut tables = 0;
    let mut start = 0;
    for line in source.split_inclusive('\n') {
        let end = start + line.len();
        let trimmed = line.trim_start();
        if depth == 0 && open == Open::None && trimmed.starts_with('[') {
            match header(trimmed) {
                Header::Object => {
                    in_object = true;
                    tables += 1;
                    match objects.last_mut() {
                        Some(run) if run.end == start && run.len() < BATCH_BYTES => {}
                        _ => objects.push(start..start),
                    }
                }
                Header::ObjectPart if in_object => {}
                _ => in_object = false,
            }
        } else {
            scan(line.as_bytes(), &mut depth, &mut open);
            if depth < 0 {
                return None;
            }
        }
        if in_object {
            objects.last_mut().expect("an object header came first").end = end;
        } else {
            rest.push_str(line);
        }
        start = end;
    }
    (!objects.is_empty()).then_some(Split { rest, objects, tables })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pieces(source: &str) -> (String, Vec<&str>) {
        let s = split(source).expect("has objects");
        (s.rest, s.objects.iter().map(|r| &source[r.clone()]).collect())
    }

    #[test]
    fn object_tables_and_their_sub_tables_go_apart_from_the_rest() {
        let src = "version = 1\n[camera]\neye = [0, 0, 5]\n[[objects]]\ntype = \"sphere\"\n[objects.texture]\nimage = \"a.png\"\n[[lights]]\ntype = \"point\"\n[[objects]]\ntype = \"plane\"\n";
        let (rest, objects) = pieces(src);
        assert_eq!(
            rest,
            "version = 1\n[camera]\neye = [0, 0, 5]\n[[lights]]\ntype = \"point\"\n"
        );
        assert_eq!(
            objects,
            [
                "[[objects]]\ntype = \"sphere\"\n[objects.texture]\nimage = \"a.png\"\n",
                "[[objects]]\ntype = \"plane\"\n"
            ]
        );
    }

    #[test]
    fn consecutive_object_tables_are_parsed_together() {
        let src = "[[objects]]\na = 1\n[[ objects ]] # spaced\na = 2\n";
        let (rest, objects) = pieces(src);
        assert_eq!(rest, "");
        assert_eq!(objects, [src]);
        assert_eq!(split(src).unwrap().tables, 2);
    }

    #[test]
    fn brackets_in_strings_arrays_and_comments_are_not_headers() {
        let src = concat!(
            "[[objects]]\n",
            "points = [\n",
            "[0, 0, 0], # [[objects]]\n",
            "[1, 0, 0],\n",
            "]\n",
            "note = \"\"\"\n",
            "[[objects]]\n",
            "[lights]\n",
            "\"\"\"\n",
            "lit = '''\n",
            "[camera] \"\n",
            "'''\n",
            "s = \"[\\\"]\"\n",
            "t = '[' # ]]]\n",
            "[camera]\n",
        );
        let (rest, objects) = pieces(src);
        assert_eq!(rest, "[camera]\n");
        assert_eq!(objects, [&src[..src.len() - "[camera]\n".len()]]);
        assert_eq!(split(src).unwrap().tables, 1);
    }

    #[test]
    fn files_without_object_tables_or_with_stray_brackets_are_not_split() {
        assert_eq!(
            split("[camera]\neye = [0, 0, 5]\nobjects = [{ type = \"sphere\" }]\n"),
            None
        );
        assert_eq!(split("[[objects]]\na = ]\n"), None);
    }
}
