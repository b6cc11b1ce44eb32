//! Source positions for paths into a scene file.
//!
//! Some errors are only found after a scene file has been deserialised: an
//! object naming a material that is not defined, a camera whose `up` is
//! parallel to its view direction, a light with a negative intensity. By then
//! the serde types no longer know where anything came from; what the checker
//! does know is the *path* of the offending value (`"objects[3].material"`).
//! This module turns such a path back into a 1-based line and column in the
//! original text, so the message can point at the file like a parse error
//! does.
//!
//! TOML is re-read with `toml`'s spanned document parser
//! ([`toml::de::DeTable`]), which keeps a byte span for every key and value.
//! JSON is first checked with `serde_json` and then walked by a small scanner
//! here that only descends along the requested path and skips everything
//! else, so no tree is built for either syntax beyond what the parser needs.
//!
//! Nothing here panics: malformed text or a malformed path gives `None`.

use std::ops::Range;

use toml::de::{DeTable, DeValue};

/// Which syntax a source text is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Syntax {
    /// TOML (`.toml` scene files).
    Toml,
    /// JSON (`.json` scene files).
    Json,
}

/// 1-based `(line, column)` of the value at `path` in `source`.
///
/// `path` is a sequence of segments separated by `.`, with array indices
/// written `[N]`: `"objects[3].material"`, `"camera"`, `"image.width"`,
/// `"lights[0]"`, `"define.tree"`, `"objects[0].transform[1].scale"`. A JSON
/// document whose root is an array may start with an index (`"[2].name"`).
///
/// The position is that of the value itself, not its key: the opening quote
/// of a string, the first digit of a number, the `[` of an array, the `{` of
/// an inline table or JSON object. A TOML table defined by a header points
/// at the header (`[camera]`); an array of tables (`[[objects]]`) points at
/// its first header, and each entry (`objects[1]`) at its own header line. A
/// table that exists only implicitly (`materials` in `[materials.red]`, or
/// `image` in `image.width = 640`) points at the first key that created it.
///
/// When the full path does not exist — a key that was left out and defaulted,
/// an index past the end, or a segment that descends into a scalar — the
/// position of the deepest prefix that does exist is returned instead
/// (`"camera.up"` missing → the camera table). `None` only when even the
/// first segment is absent, the path is not well formed, or the source does
/// not parse. With duplicate JSON keys the first occurrence is used.
///
/// Columns count Unicode scalar values (`char`s), not bytes; see [`line_col`].
pub fn locate(source: &str, syntax: Syntax, path: &str) -> Option<(usize, usize)> {
    let segments = parse_path(path)?;
    let offset = match syntax {
        Syntax::Toml => locate_toml(source, &segments)?,
        Syntax::Json => locate_json(source, &segments)?,
    };
    Some(line_col(source, offset))
}

/// 1-based `(line, column)` of byte offset `offset` in `source`.
///
/// Lines are separated by `\n` (a `\r` before it is part of the previous
/// line and so never affects the column of anything after it). The column
/// counts `char`s from the start of the line, so a tab or a multi-byte
/// character each count as one. An offset past the end is clamped to the
/// end; an offset inside a multi-byte character is moved back to the start
/// of that character.
pub fn line_col(source: &str, offset: usize) -> (usize, usize) {
    let mut end = offset.min(source.len());
    while !source.is_char_boundary(end) {
        end -= 1;
    }
    let before = &source[..end];
    let line = before.bytes().filter(|&b| b == b'\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    (line, column)
}

/// One step of a path: a table/object key or an array index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Segment<'p> {
    Key(&'p str),
    Index(usize),
}

/// Splits `"objects[3].material"` into `[Key("objects"), Index(3),
/// Key("material")]`. `None` for an empty path, an empty key (`"a..b"`,
/// `"a."`), an unclosed or non-numeric index, or anything after `]` other
/// than `.` or another `[`.
fn parse_path(path: &str) -> Option<Vec<Segment<'_>>> {
    let mut segments = Vec::new();
    let mut rest = path;
    // True at the start and right after a '.', where a key (or, at the very
    // start only, an index) must follow.
    let mut expect_key = true;
    while !rest.is_empty() {
        if let Some(after) = rest.strip_prefix('[') {
            if expect_key && !segments.is_empty() {
                return None; // "a.[0]"
            }
            let close = after.find(']')?;
            let digits = &after[..close];
            if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
                return None;
            }
            segments.push(Segment::Index(digits.parse().ok()?));
            rest = &after[close + 1..];
            expect_key = false;
        } else if let Some(after) = rest.strip_prefix('.') {
            if expect_key {
                return None; // ".a" or "a..b"
            }
            rest = after;
            expect_key = true;
            if rest.is_empty() {
                return None; // "a."
            }
        } else {
            if !expect_key {
                return None; // "a[0]b"
            }
            let end = rest.find(['.', '[', ']']).unwrap_or(rest.len());
            if end == 0 {
                return None; // a stray ']'
            }
            segments.push(Segment::Key(&rest[..end]));
            rest = &rest[end..];
            expect_key = false;
        }
    }
    if segments.is_empty() {
        None
    } else {
        Some(segments)
    }
}

// ---------------------------------------------------------------------------
// TOML
// ---------------------------------------------------------------------------

/// Byte offset of the deepest existing prefix of `segments` in a TOML text.
fn locate_toml(source: &str, segments: &[Segment<'_>]) -> Option<usize> {
    let root = DeTable::parse(source).ok()?;
    let (first, rest) = segments.split_first()?;
    let Segment::Key(key) = *first else {
        return None; // a TOML document is always a table
    };
    let mut current = root.get_ref().get(key)?;
    for segment in rest {
        let next = match (*segment, current.get_ref()) {
            (Segment::Key(key), DeValue::Table(table)) => table.get(key),
            (Segment::Index(index), DeValue::Array(array)) => array.get(index),
            _ => None,
        };
        match next {
            Some(value) => current = value,
            None => break,
        }
    }
    Some(span_start(current.span(), source))
}

/// The start of a span, kept inside `source` (spans from the parser always
/// are; this only guards against an empty default span on a valid text).
fn span_start(span: Range<usize>, source: &str) -> usize {
    span.start.min(source.len())
}

// ---------------------------------------------------------------------------
// JSON
// ---------------------------------------------------------------------------

/// Byte offset of the deepest existing prefix of `segments` in a JSON text.
///
/// The text is validated with `serde_json` first (which also bounds nesting
/// depth), so the scanner below may assume well-formed JSON; it still checks
/// every step and gives up with `None` rather than index out of bounds.
fn locate_json(source: &str, segments: &[Segment<'_>]) -> Option<usize> {
    serde_json::from_str::<serde::de::IgnoredAny>(source).ok()?;
    let mut scanner = Scanner::new(source);
    scanner.skip_whitespace();
    let mut found = None;
    for segment in segments {
        let hit = match *segment {
            Segment::Key(key) => scanner.enter_member(key),
            Segment::Index(index) => scanner.enter_element(index),
        };
        if hit.is_none() {
            break;
        }
        // The scanner now sits on the first byte of the value.
        found = Some(scanner.pos);
    }
    found
}

/// A cursor over JSON text that can step into one member or element and
/// skip whole values without building them.
struct Scanner<'a> {
    text: &'a str,
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Scanner<'a> {
    fn new(text: &'a str) -> Self {
        Self {
            text,
            bytes: text.as_bytes(),
            pos: 0,
        }
    }

    fn peek(&self) -> Option<u8> {
        self.bytes.get(self.pos).copied()
    }

    /// Consumes `byte` if it is next (after no whitespace).
    fn eat(&mut self, byte: u8) -> Option<()> {
        if self.peek()? == byte {
            self.pos += 1;
            Some(())
        } else {
            None
        }
    }

    fn skip_whitespace(&mut self) {
        while matches!(self.peek(), Some(b' ' | b'\t' | b'\n' | b'\r')) {
            self.pos += 1;
        }
    }

    /// With the cursor on an object's `{`, moves it to the value of the first
    /// member named `key`. `None` if this is not an object or has no such
    /// member (the cursor is then somewhere inside it).
    fn enter_member(&mut self, key: &str) -> Option<()> {
        self.eat(b'{')?;
        self.skip_whitespace();
        if self.peek()? == b'}' {
            return None;
        }
        loop {
            self.skip_whitespace();
            let name = self.read_string()?;
            self.skip_whitespace();
            self.eat(b':')?;
            self.skip_whitespace();
            if name == key {
                return Some(());
            }
            self.skip_value()?;
            self.skip_whitespace();
            self.eat(b',')?; // a '}' here ends the object: not found
        }
    }

    /// With the cursor on an array's `[`, moves it to element `index`.
    /// `None` if this is not an array or the index is past its end.
    fn enter_element(&mut self, index: usize) -> Option<()> {
        self.eat(b'[')?;
        self.skip_whitespace();
        if self.peek()? == b']' {
            return None;
        }
        let mut current = 0;
        loop {
            self.skip_whitespace();
            if current == index {
                return Some(());
            }
            self.skip_value()?;
            self.skip_whitespace();
            self.eat(b',')?; // a ']' here ends the array: not found
            current += 1;
        }
    }

    /// Moves past the string starting at the cursor (`"`), returning its
    /// decoded contents so that keys written with escapes (`"\u0041"`)
    /// still match. Invalid `\u` escapes decode to U+FFFD.
    fn read_string(&mut self) -> Option<String> {
        self.eat(b'"')?;
        let mut out = String::new();
        loop {
            // Copy the run up to the next quote or backslash in one go; both
            // are ASCII, so the run ends on a char boundary.
            let start = self.pos;
            while !matches!(self.peek()?, b'"' | b'\\') {
                self.pos += 1;
            }
            out.push_str(self.text.get(start..self.pos)?);
            if self.peek()? == b'"' {
                self.pos += 1;
                return Some(out);
            }
            self.pos += 1; // the backslash
            let escaped = self.peek()?;
            self.pos += 1;
            match escaped {
                b'"' => out.push('"'),
                b'\\' => out.push('\\'),
                b'/' => out.push('/'),
                b'b' => out.push('\u{8}'),
                b'f' => out.push('\u{c}'),
                b'n' => out.push('\n'),
                b'r' => out.push('\r'),
                b't' => out.push('\t'),
                b'u' => out.push(self.read_unicode_escape()?),
                _ => return None,
            }
        }
    }

    /// Decodes the `XXXX` after `\u`, combining a UTF-16 surrogate pair
    /// written as two escapes.
    fn read_unicode_escape(&mut self) -> Option<char> {
        let high = self.read_hex4()?;
        if (0xD800..0xDC00).contains(&high) && self.bytes.get(self.pos..self.pos + 2) == Some(b"\\u") {
            let save = self.pos;
            self.pos += 2;
            let low = self.read_hex4()?;
            if (0xDC00..0xE000).contains(&low) {
                let code = 0x10000 + ((high - 0xD800) << 10) + (low - 0xDC00);
                return Some(char::from_u32(code).unwrap_or('\u{FFFD}'));
            }
            self.pos = save; // not a pair: decode the second escape on its own
        }
        Some(char::from_u32(high).unwrap_or('\u{FFFD}'))
    }

    fn read_hex4(&mut self) -> Option<u32> {
        let digits = self.text.get(self.pos..self.pos + 4)?;
        let value = u32::from_str_radix(digits, 16).ok()?;
        self.pos += 4;
        Some(value)
    }

    /// Moves past the string starting at the cursor without decoding it.
    fn skip_string(&mut self) -> Option<()> {
        self.eat(b'"')?;
        loop {
            match self.peek()? {
                b'"' => {
                    self.pos += 1;
                    return Some(());
                }
                b'\\' => self.pos += 2, // the escaped byte cannot end the string
                _ => self.pos += 1,
            }
        }
    }

    /// Moves past one whole value starting at the cursor. Iterative, with a
    /// depth count instead of recursion, so nesting cannot exhaust the stack.
    fn skip_value(&mut self) -> Option<()> {
        let mut depth = 0usize;
        loop {
            self.skip_whitespace();
            match self.peek()? {
                b'"' => self.skip_string()?,
                b'{' | b'[' => {
                    depth += 1;
                    self.pos += 1;
                    continue;
                }
                b'}' | b']' => {
                    depth = depth.checked_sub(1)?;
                    self.pos += 1;
                }
                b',' | b':' => {
                    if depth == 0 {
                        return None;
                    }
                    self.pos += 1;
                    continue;
                }
                _ => {
                    // A number, `true`, `false` or `null`: runs to the next
                    // delimiter.
                    let start = self.pos;
                    while let Some(b) = self.peek() {
                        if matches!(
                            b,
                            b' ' | b'\t' | b'\n' | b'\r' | b',' | b':' | b'[' | b']' | b'{' | b'}' | b'"'
                        ) {
                            break;
                        }
                        self.pos += 1;
                    }
                    if self.pos == start {
                        return None;
                    }
                }
            }
            if depth == 0 {
                return Some(());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1-based line of the first line of `source` containing `needle`.
    fn line_of(source: &str, needle: &str) -> usize {
        source
            .lines()
            .position(|l| l.contains(needle))
            .map(|i| i + 1)
            .expect("needle not in source")
    }

    const SCENE_TOML: &str = r#"# A small scene.
[image]
width = 640
height = 480

[camera]
eye = [0, 1, -5]
look_at = [0, 1, 0]

[materials.red]
diffuse = [0.8, 0.1, 0.1]

[materials.glass]
ior = 1.5

[[objects]]
type = "sphere"
material = "red"

[[objects]]
type = "plane"
  material = "x"
name = "floor [[not a header]] { } \" ]"

[[objects]]
type = "mesh"
transform = [{ scale = 2 }, { translate = [1, 2, 3] }]
"#;

    #[test]
    fn toml_tables_and_keys() {
        let s = SCENE_TOML;
        assert_eq!(locate(s, Syntax::Toml, "image"), Some((2, 1)));
        assert_eq!(locate(s, Syntax::Toml, "image.width"), Some((3, 9)));
        assert_eq!(locate(s, Syntax::Toml, "camera"), Some((6, 1)));
        assert_eq!(locate(s, Syntax::Toml, "camera.eye"), Some((7, 7)));
        assert_eq!(locate(s, Syntax::Toml, "camera.eye[2]"), Some((7, 14)));
    }

    #[test]
    fn toml_array_of_tables_entries_point_at_their_headers() {
        let s = SCENE_TOML;
        assert_eq!(locate(s, Syntax::Toml, "objects"), Some((16, 1)));
        assert_eq!(locate(s, Syntax::Toml, "objects[0]"), Some((16, 1)));
        assert_eq!(locate(s, Syntax::Toml, "objects[1]"), Some((20, 1)));
        assert_eq!(locate(s, Syntax::Toml, "objects[2]"), Some((25, 1)));
        assert_eq!(line_of(s, "[[objects]]"), 16);
    }

    #[test]
    fn toml_value_inside_second_object() {
        let s = SCENE_TOML;
        let n = line_of(s, "material = \"x\"");
        assert_eq!(n, 22);
        // Indented by two spaces: `  material = "x"` puts the quote at 14.
        assert_eq!(locate(s, Syntax::Toml, "objects[1].material"), Some((n, 14)));
        assert_eq!(locate(s, Syntax::Toml, "objects[0].material"), Some((18, 12)));
        assert_eq!(locate(s, Syntax::Toml, "objects[1].name"), Some((23, 8)));
    }

    #[test]
    fn toml_inline_tables_in_arrays() {
        let s = SCENE_TOML;
        let n = line_of(s, "transform =");
        assert_eq!(locate(s, Syntax::Toml, "objects[2].transform"), Some((n, 13)));
        assert_eq!(locate(s, Syntax::Toml, "objects[2].transform[0]"), Some((n, 14)));
        assert_eq!(locate(s, Syntax::Toml, "objects[2].transform[1]"), Some((n, 29)));
        assert_eq!(
            locate(s, Syntax::Toml, "objects[2].transform[1].translate"),
            Some((n, 43))
        );
        assert_eq!(
            locate(s, Syntax::Toml, "objects[2].transform[1].translate[2]"),
            Some((n, 50))
        );
        assert_eq!(locate(s, Syntax::Toml, "objects[2].transform[0].scale"), Some((n, 24)));

        let short = "[[objects]]\ntransform = [{ scale = 2 }, { translate = [1,2,3] }]\n";
        assert_eq!(locate(short, Syntax::Toml, "objects[0].transform[1]"), Some((2, 29)));
    }

    #[test]
    fn toml_nested_tables() {
        let s = SCENE_TOML;
        assert_eq!(locate(s, Syntax::Toml, "materials.red"), Some((10, 1)));
        assert_eq!(locate(s, Syntax::Toml, "materials.red.diffuse"), Some((11, 11)));
        assert_eq!(locate(s, Syntax::Toml, "materials.glass.ior"), Some((14, 7)));
        // `materials` itself is only implied by `[materials.red]`: its key there.
        assert_eq!(locate(s, Syntax::Toml, "materials"), Some((10, 2)));
    }

    #[test]
    fn toml_dotted_keys_and_inline_root_tables() {
        let s = "image.width = 640\nimage.height = 480\ncamera = { eye = [0, 0, 1] }\n";
        assert_eq!(locate(s, Syntax::Toml, "image"), Some((1, 1)));
        assert_eq!(locate(s, Syntax::Toml, "image.height"), Some((2, 16)));
        assert_eq!(locate(s, Syntax::Toml, "camera"), Some((3, 10)));
        assert_eq!(locate(s, Syntax::Toml, "camera.eye"), Some((3, 18)));
        assert_eq!(locate(s, Syntax::Toml, "camera.up"), Some((3, 10)));
    }

    #[test]
    fn toml_missing_falls_back_to_deepest_prefix() {
        let s = SCENE_TOML;
        assert_eq!(locate(s, Syntax::Toml, "camera.up"), Some((6, 1)));
        assert_eq!(locate(s, Syntax::Toml, "camera.up[1]"), Some((6, 1)));
        assert_eq!(locate(s, Syntax::Toml, "objects[7]"), Some((16, 1)));
        assert_eq!(locate(s, Syntax::Toml, "objects[7].material"), Some((16, 1)));
        assert_eq!(locate(s, Syntax::Toml, "objects[1].radius"), Some((20, 1)));
        assert_eq!(locate(s, Syntax::Toml, "materials.blue.ior"), Some((10, 2)));
        // Descending into a scalar or indexing a table stops at that value.
        assert_eq!(locate(s, Syntax::Toml, "objects[1].material.name"), Some((22, 14)));
        assert_eq!(locate(s, Syntax::Toml, "camera[0]"), Some((6, 1)));
        assert_eq!(locate(s, Syntax::Toml, "image.width[0]"), Some((3, 9)));
        // Nothing at all: None.
        assert_eq!(locate(s, Syntax::Toml, "lights"), None);
        assert_eq!(locate(s, Syntax::Toml, "lights[0].color"), None);
        assert_eq!(locate(s, Syntax::Toml, "[0]"), None);
    }

    #[test]
    fn toml_strings_with_brackets_and_multiline_strings() {
        let s = "title = \"[[objects]] }{ \\\" [x]\"\nnote = '''\n[[objects]]\n[camera]\n'''\n[camera]\nfov = 40\n";
        assert_eq!(locate(s, Syntax::Toml, "camera"), Some((6, 1)));
        assert_eq!(locate(s, Syntax::Toml, "camera.fov"), Some((7, 7)));
        assert_eq!(locate(s, Syntax::Toml, "note"), Some((2, 8)));
        assert_eq!(locate(s, Syntax::Toml, "objects"), None);
    }

    const SCENE_JSON: &str = r#"{
  "image": { "width": 640, "height": 480 },
  "camera": {
    "eye": [0, 1, -5],
    "look_at": [0, 1, 0]
  },
  "materials": {
    "red": { "diffuse": [0.8, 0.1, 0.1] },
    "glass": { "ior": 1.5 }
  },
  "objects": [
    {
      "type": "sphere",
      "name": "a \"}]\" [{ b \\",
      "material": "red"
    },
    {
      "type": "plane",
      "material": "x"
    },
    {
      "type": "mesh",
      "transform": [{ "scale": 2 }, { "translate": [1, 2, 3] }]
    }
  ]
}"#;

    #[test]
    fn json_objects_and_arrays() {
        let s = SCENE_JSON;
        assert_eq!(locate(s, Syntax::Json, "image"), Some((2, 12)));
        assert_eq!(locate(s, Syntax::Json, "image.height"), Some((2, 38)));
        assert_eq!(locate(s, Syntax::Json, "camera"), Some((3, 13)));
        assert_eq!(locate(s, Syntax::Json, "camera.eye[2]"), Some((4, 19)));
        assert_eq!(locate(s, Syntax::Json, "materials.red"), Some((8, 12)));
        assert_eq!(locate(s, Syntax::Json, "materials.glass.ior"), Some((9, 23)));
        assert_eq!(locate(s, Syntax::Json, "objects"), Some((11, 14)));
        assert_eq!(locate(s, Syntax::Json, "objects[0]"), Some((12, 5)));
        assert_eq!(locate(s, Syntax::Json, "objects[1]"), Some((17, 5)));
        assert_eq!(locate(s, Syntax::Json, "objects[2]"), Some((21, 5)));
    }

    #[test]
    fn json_value_inside_second_object() {
        let s = SCENE_JSON;
        let n = line_of(s, "\"material\": \"x\"");
        assert_eq!(n, 19);
        assert_eq!(locate(s, Syntax::Json, "objects[1].material"), Some((n, 19)));
        // Past a string full of brackets, braces and escaped quotes.
        assert_eq!(locate(s, Syntax::Json, "objects[0].material"), Some((15, 19)));
        assert_eq!(locate(s, Syntax::Json, "objects[0].name"), Some((14, 15)));
    }

    #[test]
    fn json_inline_objects_in_arrays() {
        let s = SCENE_JSON;
        let n = line_of(s, "\"transform\"");
        assert_eq!(locate(s, Syntax::Json, "objects[2].transform"), Some((n, 20)));
        assert_eq!(locate(s, Syntax::Json, "objects[2].transform[0]"), Some((n, 21)));
        assert_eq!(locate(s, Syntax::Json, "objects[2].transform[1]"), Some((n, 37)));
        assert_eq!(
            locate(s, Syntax::Json, "objects[2].transform[1].translate[2]"),
            Some((n, 59))
        );
    }

    #[test]
    fn json_missing_falls_back_to_deepest_prefix() {
        let s = SCENE_JSON;
        assert_eq!(locate(s, Syntax::Json, "camera.up"), Some((3, 13)));
        assert_eq!(locate(s, Syntax::Json, "objects[9].material"), Some((11, 14)));
        assert_eq!(locate(s, Syntax::Json, "objects[1].radius"), Some((17, 5)));
        assert_eq!(locate(s, Syntax::Json, "objects[1].material.x"), Some((19, 19)));
        assert_eq!(locate(s, Syntax::Json, "camera[0]"), Some((3, 13)));
        assert_eq!(locate(s, Syntax::Json, "lights"), None);
        assert_eq!(locate(s, Syntax::Json, "[0]"), None);
        assert_eq!(locate("{}", Syntax::Json, "a"), None);
        assert_eq!(locate("{\"a\": []}", Syntax::Json, "a[0]"), Some((1, 7)));
    }

    #[test]
    fn json_escaped_keys_root_arrays_and_duplicates() {
        let s = "{\"we\\\"ird\": 1, \"\\u0041\": 2, \"\\ud83d\\ude00\": 3, \"k\": 4, \"k\": 5}";
        assert_eq!(locate(s, Syntax::Json, "we\"ird"), Some((1, 13)));
        assert_eq!(locate(s, Syntax::Json, "A"), Some((1, 26)));
        assert_eq!(locate(s, Syntax::Json, "\u{1F600}"), Some((1, 45)));
        assert_eq!(locate(s, Syntax::Json, "k"), Some((1, 53)));
        let arr = "[1, {\"a\": [true, null]}]";
        assert_eq!(locate(arr, Syntax::Json, "[1].a[1]"), Some((1, 18)));
        assert_eq!(locate(arr, Syntax::Json, "[5]"), None);
        assert_eq!(locate(arr, Syntax::Json, "a"), None);
    }

    #[test]
    fn malformed_sources_give_none() {
        let tomls = [
            "[camera",
            "a = ",
            "a = [1, 2",
            "a = { b = 1",
            "a = \"unterminated",
            "[a]\nx = 1\n[a]\ny = 2\n",
            "a = 1\na = 2\n",
            "[[a]]\n[a]\n",
            "= 3",
            "\u{0}\u{1}[[[",
        ];
        for s in tomls {
            assert_eq!(locate(s, Syntax::Toml, "a"), None, "{s:?}");
            assert_eq!(locate(s, Syntax::Toml, "camera"), None, "{s:?}");
        }
        let jsons = [
            "",
            "{",
            "{\"a\": [1, 2}",
            "{\"a\": 1,}",
            "{\"a\" 1}",
            "{\"a\": \"x}",
            "{a: 1}",
            "{\"a\": 1} trailing",
            "[1, 2",
            "{\"a\": tru}",
        ];
        for s in jsons {
            assert_eq!(locate(s, Syntax::Json, "a"), None, "{s:?}");
            assert_eq!(locate(s, Syntax::Json, "[0]"), None, "{s:?}");
        }
        // Deep nesting is refused by the parsers' depth limits, not the stack.
        let deep = "[".repeat(100_000);
        assert_eq!(locate(&deep, Syntax::Json, "[0]"), None);
        assert_eq!(locate(&format!("a = {deep}"), Syntax::Toml, "a"), None);
        // Deep but well-formed JSON is fine: the scanner skips iteratively.
        let deep_closed = format!("{{\"a\": {}{}, \"b\": 1}}", "[".repeat(1000), "]".repeat(1000));
        assert_eq!(locate(&deep_closed, Syntax::Json, "a"), Some((1, 7)));
        assert_eq!(locate(&deep_closed, Syntax::Json, "b"), Some((1, 2014)));
    }

    #[test]
    fn malformed_paths_give_none() {
        for path in [
            "", ".", "a..b", "a.", ".a", "a[", "a[]", "a[x]", "a[-1]", "a]", "a[0]b", "a.[0]",
        ] {
            assert_eq!(locate(SCENE_TOML, Syntax::Toml, path), None, "{path:?}");
            assert_eq!(locate(SCENE_JSON, Syntax::Json, path), None, "{path:?}");
        }
        assert_eq!(
            parse_path("objects[3].material"),
            Some(vec![
                Segment::Key("objects"),
                Segment::Index(3),
                Segment::Key("material")
            ])
        );
        assert_eq!(
            parse_path("a[1][2]"),
            Some(vec![Segment::Key("a"), Segment::Index(1), Segment::Index(2)])
        );
        assert_eq!(parse_path("a[99999999999999999999999]"), None);
    }

    #[test]
    fn every_truncation_is_handled_without_panicking() {
        let paths = [
            "objects[1].material",
            "camera.up",
            "objects[2].transform[1]",
            "[0]",
            "materials",
        ];
        for (source, syntax) in [(SCENE_TOML, Syntax::Toml), (SCENE_JSON, Syntax::Json)] {
            for end in (0..=source.len()).filter(|&e| source.is_char_boundary(e)) {
                for path in paths {
                    if let Some((line, col)) = locate(&source[..end], syntax, path) {
                        assert!(line >= 1 && col >= 1);
                    }
                }
            }
        }
    }

    #[test]
    fn line_col_counts_chars_and_clamps() {
        let s = "ab\nçé x\r\nz";
        assert_eq!(line_col(s, 0), (1, 1));
        assert_eq!(line_col(s, 2), (1, 3)); // the '\n' itself ends line 1
        assert_eq!(line_col(s, 3), (2, 1));
        let x = s.find('x').unwrap();
        assert_eq!(line_col(s, x), (2, 4)); // 'ç' and 'é' are two bytes each
        assert_eq!(line_col(s, 4), (2, 1)); // inside 'ç': back to its start
        let z = s.find('z').unwrap();
        assert_eq!(line_col(s, z), (3, 1));
        assert_eq!(line_col(s, 1_000), (3, 2));
        assert_eq!(line_col("", 5), (1, 1));
    }
}
