//! Reader for Wavefront OBJ meshes and their MTL material libraries.
//!
//! [`read_obj`] and [`parse_obj`] turn an OBJ file into one [`MeshData`]:
//! every group and object of the file goes into the one mesh. The parser is
//! written by hand, one pass over the bytes without an allocation per line
//! or per face, because we need what a crate such as `tobj` does not give:
//! the line (and column) of every error, and exactly embree-bench's
//! triangle numbering (`shared/tools/embree-bench/README.md`, "Mesh
//! loading"; `shared/spec/scene-format.md`, ".obj given directly").
//!
//! What is read:
//!
//! - `v x y z` (numbers after z are ignored, except that exactly six
//!   numbers `x y z r g b` are a vertex colour, as MeshLab, ZBrush and
//!   many scanners write them), `vt u [v [w]]` (v defaults to 0, w is
//!   ignored), `vn x y z`.
//! - `f` with vertices written `i`, `i/t`, `i//n` or `i/t/n`. Indices start
//!   at 1; a negative index counts back from the last element of its kind
//!   read so far (-1 is the last). A face of n vertices is fanned into the
//!   n − 2 triangles (v0 v1 v2), (v0 v2 v3), …, (v0 vn−2 vn−1); triangles
//!   are numbered from 0 in file order over the whole file.
//! - `mtllib` (one or more MTL files, resolved against the OBJ's folder)
//!   and `usemtl`. In an MTL file: `newmtl`, `Kd`, `Ks`, `Ka` (three
//!   numbers, or one for grey), `Ns`, `d`, `Tr` (read as 1 − d; `d` wins
//!   when both are given), and `map_Kd` (resolved against the MTL's folder;
//!   options such as `-s 1 1 1` before the file name are skipped with a
//!   warning). Everything else in an MTL file is ignored.
//! - The `map_Kd` images of the materials that faces use are read (through
//!   a [`TextureCache`], so each file once) into
//!   [`MeshMaterial::diffuse_texture`]. A missing or undecodable image is
//!   a warning at the `map_Kd` line, and the material keeps its `Kd` colour.
//! - Ignored: `o`, `g`, `s`, `l`, `p`, `vp`, free-form geometry, unknown
//!   statements, and comments (`#` to the end of the line, also after a
//!   statement). CRLF line endings, tabs, a UTF-8 byte-order mark and
//!   lines continued with a trailing `\` are accepted. Text need not be
//!   UTF-8 outside numbers (names are read lossily).
//!
//! **Vertices.** OBJ indexes positions, texture coordinates and normals
//! separately; [`MeshData`] has one index per corner. When no face uses a
//! `vt` or `vn` (a `/` in an `f` line), output vertex i is input vertex i,
//! unused ones included, and nothing is hashed. Otherwise the output has
//! one vertex per distinct (v, vt, vn) triple, in the order faces first
//! use them (unused input vertices are dropped): a cube written with
//! per-face normals has 24 vertices. When only some faces give normals
//! (texture coordinates), the corners of the others get a zero normal
//! ((0, 0) uv). The renderer reads a zero shading normal as "use the
//! geometric normal" (see [`crate::shapes::mesh`]). `uvs` (`normals`) is
//! empty when no face uses a `vt` (`vn`). Vertex colours follow their
//! position; when only some `v` lines carry a colour, the others are white,
//! and components outside [0, 1] are clamped (with a warning). Colours are
//! taken as written, without sRGB decoding.
//!
//! **Materials.** [`MeshData::materials`] lists the materials in the order
//! faces first use them; faces before any `usemtl` use a default material
//! named `""`. When the faces use one material only,
//! `triangle_materials` is empty; a file without `usemtl` has no material
//! at all. A missing MTL file and a `usemtl` name that no MTL defines are
//! not errors (real files often lack their MTL): a warning is printed to
//! standard error (`warning: file:line: …`) and the material gets
//! [`MeshMaterial::default`]'s values under its name. When several MTL
//! files define a name, the first definition wins (with a warning).
//!
//! **Errors** name the file, line and column and what was expected: a
//! number or index that does not parse, a `v`, `vt` or `vn` with too few
//! numbers, a face index 0 or beyond the elements defined so far, a face
//! with fewer than 3 vertices, a face that uses a vertex (or texture
//! coordinate, or normal) with NaN or infinite components, an MTL number
//! that does not parse or is not finite, and a file with no face at all.
//! An *unused* non-finite `v`/`vt`/`vn` is common in real files, so it is
//! only a warning; it is kept as zeros so that later indices stay right
//! (embree-bench, too, counts it as a vertex and sets it to (0, 0, 0)).
//! A number such as MSVC's `1.#IND` or `-1.#QNAN` counts as not finite.

use std::borrow::Cow;
use std::collections::hash_map::Entry;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::path::{Path, PathBuf};

use super::mesh_data::{MeshData, MeshMaterial};
use crate::shading::TextureCache;
use crate::SceneError;

/// Reads the OBJ file at `path` (and the MTL files it names) into a mesh.
/// Warnings (missing MTL, unknown material, unused non-finite vertices)
/// are printed to standard error.
///
/// # Errors
///
/// A [`SceneError`] when the file cannot be read, or for what the
/// [module documentation](self) lists, with the line and column.
pub fn read_obj(path: &Path) -> Result<MeshData, SceneError> {
    read_obj_with_textures(path, &mut TextureCache::new())
}

/// As [`read_obj`], the `map_Kd` images read through `textures`.
///
/// # Errors
///
/// As [`read_obj`].
pub fn read_obj_with_textures(path: &Path, textures: &mut TextureCache) -> Result<MeshData, SceneError> {
    let bytes = std::fs::read(path).map_err(|e| SceneError::new(path, format!("cannot read the OBJ file: {e}")))?;
    print_warnings(parse_with_textures(&bytes, path, textures))
}

/// Parses OBJ text; `path` names the file in messages and locates the MTL
/// files that `mtllib` names (they are read from disk).
///
/// # Errors
///
/// As [`read_obj`].
pub fn parse_obj(text: &str, path: &Path) -> Result<MeshData, SceneError> {
    print_warnings(parse_with_warnings(text.as_bytes(), path))
}

fn print_warnings(parsed: Result<(MeshData, Vec<SceneError>), SceneError>) -> Result<MeshData, SceneError> {
    let (mesh, warnings) = parsed?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    Ok(mesh)
}

/// Parses OBJ bytes, returning the warnings instead of printing them.
pub(crate) fn parse_with_warnings(bytes: &[u8], path: &Path) -> Result<(MeshData, Vec<SceneError>), SceneError> {
    parse_with_textures(bytes, path, &mut TextureCache::new())
}

/// As [`parse_with_warnings`], the `map_Kd` images read through `textures`.
pub(crate) fn parse_with_textures(
    bytes: &[u8],
    path: &Path,
    textures: &mut TextureCache,
) -> Result<(MeshData, Vec<SceneError>), SceneError> {
    let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
    let mut parser = Parser::new(path, textures);
    for line in Lines::new(bytes) {
        parser.statement(&line)?;
    }
    parser.finish()
}

// ---------------------------------------------------------------------------
// Lines and tokens

/// White space inside a line.
#[inline]
fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\r' | 0x0b | 0x0c)
}

/// One logical line: continued lines (trailing `\`) are joined.
struct Line<'a> {
    text: Cow<'a, [u8]>,
    /// 1-based number of its (first) physical line.
    number: usize,
}

impl Line<'_> {
    /// The 1-based column of `token`, a slice of this line; `None` for a
    /// joined line, whose columns do not match the file's.
    fn column(&self, token: &[u8]) -> Option<usize> {
        match &self.text {
            Cow::Borrowed(text) => Some(token.as_ptr() as usize - text.as_ptr() as usize + 1),
            Cow::Owned(_) => None,
        }
    }
}

/// The file's lines, CR LF or LF terminated.
struct Lines<'a> {
    bytes: &'a [u8],
    pos: usize,
    number: usize,
}

impl<'a> Lines<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        Self {
            bytes,
            pos: 0,
            number: 0,
        }
    }

    fn physical(&mut self) -> Option<&'a [u8]> {
        if self.pos >= self.bytes.len() {
            return None;
        }
        let rest = &self.bytes[self.pos..];
        let len = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        self.pos += len + 1;
        self.number += 1;
        Some(&rest[..len])
    }
}

/// `line` without trailing white space ends in `\`: the line goes on
/// (not in a comment, where a Windows path may end in `\`).
fn continued(line: &[u8]) -> Option<&[u8]> {
    let end = line.iter().rposition(|&b| !is_space(b))?;
    (line[end] == b'\\' && !line.contains(&b'#')).then(|| &line[..end])
}

impl<'a> Iterator for Lines<'a> {
    type Item = Line<'a>;

    fn next(&mut self) -> Option<Line<'a>> {
        let first = self.physical()?;
        let number = self.number;
        let Some(head) = continued(first) else {
            return Some(Line {
                text: Cow::Borrowed(first),
                number,
            });
        };
        let mut joined = head.to_vec();
        while let Some(next) = self.physical() {
            joined.push(b' ');
            match continued(next) {
                Some(head) => joined.extend_from_slice(head),
                None => {
                    joined.extend_from_slice(next);
                    break;
                }
            }
        }
        Some(Line {
            text: Cow::Owned(joined),
            number,
        })
    }
}

/// Whitespace-separated tokens of a line, up to a `#` comment.
#[derive(Clone)]
struct Tokens<'a>(&'a [u8]);

impl<'a> Tokens<'a> {
    /// What is left of the line, without surrounding white space or a
    /// trailing comment (a `#` that starts a word), for names that may
    /// contain spaces.
    fn rest(&self) -> &'a [u8] {
        let s = self.0;
        let Some(start) = s.iter().position(|&b| !is_space(b)) else {
            return &[];
        };
        let s = &s[start..];
        let comment = (0..s.len()).find(|&i| s[i] == b'#' && (i == 0 || is_space(s[i - 1])));
        let s = &s[..comment.unwrap_or(s.len())];
        let end = s.iter().rposition(|&b| !is_space(b)).map_or(0, |e| e + 1);
        &s[..end]
    }
}

impl<'a> Iterator for Tokens<'a> {
    type Item = &'a [u8];

    #[inline]
    fn next(&mut self) -> Option<&'a [u8]> {
        let s = self.0;
        let Some(start) = s.iter().position(|&b| !is_space(b)) else {
            self.0 = &[];
            return None;
        };
        if s[start] == b'#' {
            self.0 = &[];
            return None;
        }
        let len = s[start..].iter().position(|&b| is_space(b)).unwrap_or(s.len() - start);
        self.0 = &s[start + len..];
        Some(&s[start..start + len])
    }
}

/// A token as text for messages.
fn show(token: &[u8]) -> Cow<'_, str> {
    String::from_utf8_lossy(token)
}

/// A number token: `Some(NaN)` for MSVC's `1.#IND`, `1.#QNAN`, `1.#INF`.
#[inline]
fn parse_f32(token: &[u8]) -> Option<f32> {
    let s = std::str::from_utf8(token).ok()?;
    match s.parse::<f32>() {
        Ok(x) => Some(x),
        Err(_) => {
            let upper = s.to_ascii_uppercase();
            ["#IND", "#QNAN", "#SNAN", "#INF"]
                .iter()
                .any(|m| upper.contains(m))
                .then_some(f32::NAN)
        }
    }
}

/// A signed decimal integer; saturates instead of overflowing (the index
/// is then out of range).
#[inline]
fn parse_int(token: &[u8]) -> Option<i64> {
    let (negative, digits) = match token.first()? {
        b'-' => (true, &token[1..]),
        b'+' => (false, &token[1..]),
        _ => (false, token),
    };
    if digits.is_empty() {
        return None;
    }
    let mut value: i64 = 0;
    for &d in digits {
        if !d.is_ascii_digit() {
            return None;
        }
        value = value.saturating_mul(10).saturating_add(i64::from(d - b'0'));
    }
    Some(if negative { -value } else { value })
}

/// One face corner: `v`, `v/t`, `v//n` or `v/t/n` (raw, 1-based or
/// negative). An empty `t` or `n` is absent.
#[inline]
fn parse_corner(token: &[u8]) -> Option<(i64, Option<i64>, Option<i64>)> {
    let mut parts = token.split(|&b| b == b'/');
    let v = parse_int(parts.next()?)?;
    let optional = |parts: &mut std::slice::Split<'_, u8, _>| match parts.next() {
        None => Some(None),
        Some([]) => Some(None),
        Some(p) => parse_int(p).map(Some),
    };
    let t = optional(&mut parts)?;
    let n = optional(&mut parts)?;
    if parts.next().is_some() {
        return None;
    }
    Some((v, t, n))
}

// ---------------------------------------------------------------------------
// Indices

/// What a face index points at.
#[derive(Clone, Copy)]
enum Kind {
    Vertex,
    TexCoord,
    Normal,
}

impl Kind {
    /// How a face's index of this kind is named.
    fn index_name(self) -> &'static str {
        match self {
            Kind::Vertex => "face index",
            Kind::TexCoord => "face texture index",
            Kind::Normal => "face normal index",
        }
    }

    /// The elements, plural.
    fn elements(self) -> &'static str {
        match self {
            Kind::Vertex => "vertices (v)",
            Kind::TexCoord => "texture coordinates (vt)",
            Kind::Normal => "normals (vn)",
        }
    }

    /// One element.
    fn element(self) -> &'static str {
        match self {
            Kind::Vertex => "vertex",
            Kind::TexCoord => "texture coordinate",
            Kind::Normal => "normal",
        }
    }
}

/// The 0-based element of a raw OBJ index, given `count` elements so far.
#[inline]
fn resolve(raw: i64, count: usize, kind: Kind) -> Result<u32, String> {
    let count = count as u64;
    if raw > 0 && (raw as u64) <= count {
        return Ok((raw - 1) as u32);
    }
    if raw < 0 && raw.unsigned_abs() <= count {
        return Ok((count - raw.unsigned_abs()) as u32);
    }
    let name = kind.index_name();
    let elements = kind.elements();
    Err(if raw == 0 {
        format!("{name} 0: OBJ indices start at 1")
    } else if raw > 0 {
        format!("{name} {raw}: only {count} {elements} are defined so far")
    } else {
        format!("{name} {raw} counts back past the first of the {count} {elements} defined so far")
    })
}

/// A fast hash for (v, vt, vn) triples (FxHash's mixing step).
#[derive(Default)]
struct TripleHasher(u64);

impl Hasher for TripleHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }

    #[inline]
    fn write_u32(&mut self, i: u32) {
        self.write_u64(u64::from(i));
    }

    #[inline]
    fn write_u64(&mut self, i: u64) {
        self.0 = (self.0.rotate_left(5) ^ i).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

/// No texture coordinate or normal in a triple.
const NONE: u32 = u32::MAX;

/// Builds one output vertex per distinct (v, vt, vn) triple.
#[derive(Default)]
struct Unifier {
    /// Output vertex of (v, none, none), by v; `NONE` while unused.
    plain: Vec<u32>,
    /// Output vertex of a triple with a vt or a vn.
    triples: HashMap<(u32, u32, u32), u32, BuildHasherDefault<TripleHasher>>,
    /// The input position of each output vertex.
    source: Vec<u32>,
    uvs: Vec<[f32; 2]>,
    normals: Vec<[f32; 3]>,
    any_uv: bool,
    any_normal: bool,
}

impl Unifier {
    fn new_vertex(&mut self, v: u32, uv: [f32; 2], normal: [f32; 3]) -> u32 {
        let index = self.source.len() as u32;
        self.source.push(v);
        self.uvs.push(uv);
        self.normals.push(normal);
        index
    }

    #[inline]
    fn plain(&mut self, v: u32) -> u32 {
        let slot = v as usize;
        if slot >= self.plain.len() {
            self.plain.resize(slot + 1, NONE);
        }
        if self.plain[slot] == NONE {
            self.plain[slot] = self.new_vertex(v, [0.0; 2], [0.0; 3]);
        }
        self.plain[slot]
    }

    #[inline]
    fn vertex(&mut self, v: u32, t: u32, n: u32, texcoords: &[[f32; 2]], normals: &[[f32; 3]]) -> u32 {
        if t == NONE && n == NONE {
            return self.plain(v);
        }
        self.any_uv |= t != NONE;
        self.any_normal |= n != NONE;
        let next = self.source.len() as u32;
        match self.triples.entry((v, t, n)) {
            Entry::Occupied(e) => *e.get(),
            Entry::Vacant(e) => {
                e.insert(next);
                self.source.push(v);
                self.uvs.push(texcoords.get(t as usize).copied().unwrap_or([0.0; 2]));
                self.normals.push(normals.get(n as usize).copied().unwrap_or([0.0; 3]));
                next
            }
        }
    }
}

// ---------------------------------------------------------------------------
// The parser

/// An input element (v, vt, vn) whose numbers are not finite: index, line.
type Bad = Vec<(u32, usize)>;

/// Colour of a vertex that has none while others have one.
const WHITE: [f32; 3] = [1.0; 3];

struct Parser<'a> {
    path: &'a Path,
    positions: Vec<[f32; 3]>,
    /// Empty, or one per position once a `v` has had a colour.
    colors: Vec<[f32; 3]>,
    colors_clamped: Option<usize>,
    texcoords: Vec<[f32; 2]>,
    normals: Vec<[f32; 3]>,
    bad: [Bad; 3],
    any_bad: bool,
    triangles: Vec<[u32; 3]>,
    /// Set once a face uses a vt or vn.
    unifier: Option<Unifier>,
    /// The material names in order of first use by a face.
    used: Vec<String>,
    used_index: HashMap<String, u32>,
    /// Line of each used name's first `usemtl` (0 for `""`).
    used_line: Vec<usize>,
    /// The name of the last `usemtl` (`""` before any).
    pending: String,
    pending_line: usize,
    /// Index into `used` of the current material, once a face uses it.
    current: Option<u32>,
    /// Material of the first triangle.
    first_material: u32,
    /// Per triangle; filled once a second material is used.
    triangle_materials: Vec<u32>,
    several_materials: bool,
    library: HashMap<String, LibraryMaterial>,
    library_failed: bool,
    warnings: Vec<SceneError>,
    /// Where the `map_Kd` images of used materials are read.
    textures: &'a mut TextureCache,
}

/// A material of an MTL file, with the place of its `map_Kd` (an empty
/// message) for the warning when the image cannot be read.
struct LibraryMaterial {
    material: MeshMaterial,
    map_at: Option<SceneError>,
}

impl<'a> Parser<'a> {
    fn new(path: &'a Path, textures: &'a mut TextureCache) -> Self {
        Self {
            path,
            positions: Vec::new(),
            colors: Vec::new(),
            colors_clamped: None,
            texcoords: Vec::new(),
            normals: Vec::new(),
            bad: Default::default(),
            any_bad: false,
            triangles: Vec::new(),
            unifier: None,
            used: Vec::new(),
            used_index: HashMap::new(),
            used_line: Vec::new(),
            pending: String::new(),
            pending_line: 0,
            current: None,
            first_material: 0,
            triangle_materials: Vec::new(),
            several_materials: false,
            library: HashMap::new(),
            library_failed: false,
            warnings: Vec::new(),
            textures,
        }
    }

    fn error(&self, line: &Line<'_>, token: &[u8], message: impl Into<String>) -> SceneError {
        SceneError::at(self.path, line.number, line.column(token), message)
    }

    fn statement(&mut self, line: &Line<'_>) -> Result<(), SceneError> {
        let mut tokens = Tokens(&line.text);
        let Some(keyword) = tokens.next() else {
            return Ok(());
        };
        match keyword {
            b"v" => self.vertex(line, keyword, tokens),
            b"vt" => self.texcoord(line, keyword, tokens),
            b"vn" => self.normal(line, keyword, tokens),
            b"f" => self.face(line, keyword, tokens),
            b"usemtl" => {
                self.pending = String::from_utf8_lossy(tokens.rest()).into_owned();
                self.pending_line = line.number;
                self.current = None;
                Ok(())
            }
            b"mtllib" => self.mtllib(line, keyword, tokens),
            _ => Ok(()),
        }
    }

    /// `N` numbers after `keyword`, the first `required` of them required.
    fn numbers<const N: usize>(
        &self,
        line: &Line<'_>,
        keyword: &[u8],
        tokens: &mut Tokens<'_>,
        required: usize,
        names: &str,
    ) -> Result<[f32; N], SceneError> {
        let mut out = [0.0; N];
        for (i, slot) in out.iter_mut().enumerate() {
            let Some(token) = tokens.next() else {
                if i < required {
                    let found = if i == 0 { "none".to_string() } else { i.to_string() };
                    let plural = if required == 1 { "" } else { "s" };
                    return Err(self.error(
                        line,
                        keyword,
                        format!(
                            "`{}` needs {required} number{plural} ({names}), found {found}",
                            show(keyword)
                        ),
                    ));
                }
                break;
            };
            *slot = parse_f32(token).ok_or_else(|| {
                self.error(
                    line,
                    token,
                    format!(
                        "`{}` is not a number: expected {names} after `{}`",
                        show(token),
                        show(keyword)
                    ),
                )
            })?;
        }
        Ok(out)
    }

    fn mark_bad(&mut self, kind: Kind, index: usize, line: usize) {
        self.bad[kind as usize].push((index as u32, line));
        self.any_bad = true;
    }

    fn vertex(&mut self, line: &Line<'_>, keyword: &[u8], mut tokens: Tokens<'_>) -> Result<(), SceneError> {
        let mut p: [f32; 3] = self.numbers(line, keyword, &mut tokens, 3, "x y z")?;
        // Up to four more tokens: exactly three are a colour.
        let mut extra: [&[u8]; 4] = [&[]; 4];
        let mut count = 0;
        for token in tokens.by_ref().take(4) {
            extra[count] = token;
            count += 1;
        }
        let index = self.positions.len();
        if index >= NONE as usize {
            return Err(self.error(line, keyword, "more vertices than a mesh can index (2^32 − 1)"));
        }
        if !p.iter().all(|c| c.is_finite()) {
            self.mark_bad(Kind::Vertex, index, line.number);
            p = [0.0; 3];
        }
        self.positions.push(p);
        if count == 3 {
            let mut c = [0.0f32; 3];
            for (slot, token) in c.iter_mut().zip(extra) {
                let value = parse_f32(token).filter(|x| x.is_finite()).ok_or_else(|| {
                    self.error(
                        line,
                        token,
                        format!(
                            "`{}` is not a finite number: expected the vertex colour r g b",
                            show(token)
                        ),
                    )
                })?;
                if !(0.0..=1.0).contains(&value) {
                    self.colors_clamped.get_or_insert(line.number);
                }
                *slot = value.clamp(0.0, 1.0);
            }
            if self.colors.is_empty() {
                self.colors.resize(index, WHITE);
            }
            self.colors.push(c);
        } else if !self.colors.is_empty() {
            self.colors.push(WHITE);
        }
        Ok(())
    }

    fn texcoord(&mut self, line: &Line<'_>, keyword: &[u8], mut tokens: Tokens<'_>) -> Result<(), SceneError> {
        let mut t: [f32; 2] = self.numbers(line, keyword, &mut tokens, 1, "u [v]")?;
        let index = self.texcoords.len();
        if !t.iter().all(|c| c.is_finite()) {
            self.mark_bad(Kind::TexCoord, index, line.number);
            t = [0.0; 2];
        }
        self.texcoords.push(t);
        Ok(())
    }

    fn normal(&mut self, line: &Line<'_>, keyword: &[u8], mut tokens: Tokens<'_>) -> Result<(), SceneError> {
        let mut n: [f32; 3] = self.numbers(line, keyword, &mut tokens, 3, "x y z")?;
        let index = self.normals.len();
        if !n.iter().all(|c| c.is_finite()) {
            self.mark_bad(Kind::Normal, index, line.number);
            n = [0.0; 3];
        }
        self.normals.push(n);
        Ok(())
    }

    /// Switches to one output vertex per (v, vt, vn) triple; the triangles
    /// so far used plain positions.
    fn start_unifying(&mut self) {
        let mut unifier = Unifier {
            plain: vec![NONE; self.positions.len()],
            ..Unifier::default()
        };
        for triangle in &mut self.triangles {
            for v in triangle.iter_mut() {
                *v = unifier.plain(*v);
            }
        }
        self.unifier = Some(unifier);
    }

    /// Refuses a corner that uses a non-finite element.
    #[cold]
    fn check_bad(&self, line: &Line<'_>, token: &[u8], corner: [u32; 3]) -> Result<(), SceneError> {
        for (kind, index) in [Kind::Vertex, Kind::TexCoord, Kind::Normal].into_iter().zip(corner) {
            let bad = &self.bad[kind as usize];
            if let Ok(k) = bad.binary_search_by_key(&index, |b| b.0) {
                let element = kind.element();
                return Err(self.error(
                    line,
                    token,
                    format!(
                        "`{}` uses the {element} of line {}, whose numbers are not finite (NaN or infinity)",
                        show(token),
                        bad[k].1
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The index in `used` of the current material.
    fn material(&mut self) -> u32 {
        if let Some(m) = self.current {
            return m;
        }
        let m = match self.used_index.get(&self.pending) {
            Some(&m) => m,
            None => {
                let m = self.used.len() as u32;
                self.used.push(self.pending.clone());
                self.used_line.push(self.pending_line);
                self.used_index.insert(self.pending.clone(), m);
                m
            }
        };
        self.current = Some(m);
        m
    }

    fn face(&mut self, line: &Line<'_>, keyword: &[u8], tokens: Tokens<'_>) -> Result<(), SceneError> {
        if self.unifier.is_none() && tokens.0.contains(&b'/') {
            self.start_unifying();
        }
        let material = self.material();
        let store_material = self.several_materials || (material != self.first_material && !self.triangles.is_empty());
        if store_material && !self.several_materials {
            self.triangle_materials = vec![self.first_material; self.triangles.len()];
            self.several_materials = true;
        }
        if self.triangles.is_empty() {
            self.first_material = material;
        }
        let (mut first, mut previous, mut corners) = (0u32, 0u32, 0usize);
        for token in tokens {
            let corner = parse_corner(token).ok_or_else(|| {
                self.error(
                    line,
                    token,
                    format!(
                        "`{}` is not a face vertex: expected an index such as 3, 3/1, 3//2 or 3/1/2",
                        show(token)
                    ),
                )
            })?;
            let at = |e: String| self.error(line, token, e);
            let v = resolve(corner.0, self.positions.len(), Kind::Vertex).map_err(at)?;
            let vertex = if self.unifier.is_none() {
                if self.any_bad {
                    self.check_bad(line, token, [v, NONE, NONE])?;
                }
                v
            } else {
                let t = match corner.1 {
                    Some(raw) => resolve(raw, self.texcoords.len(), Kind::TexCoord).map_err(at)?,
                    None => NONE,
                };
                let n = match corner.2 {
                    Some(raw) => resolve(raw, self.normals.len(), Kind::Normal).map_err(at)?,
                    None => NONE,
                };
                if self.any_bad {
                    self.check_bad(line, token, [v, t, n])?;
                }
                match self.unifier.as_mut() {
                    Some(unifier) => unifier.vertex(v, t, n, &self.texcoords, &self.normals),
                    None => v,
                }
            };
            if corners >= 2 {
                self.triangles.push([first, previous, vertex]);
                if store_material {
                    self.triangle_materials.push(material);
                }
            } else if corners == 0 {
                first = vertex;
            }
            previous = vertex;
            corners += 1;
        }
        if corners < 3 {
            return Err(self.error(
                line,
                keyword,
                format!("a face needs at least 3 vertices, this one has {corners}"),
            ));
        }
        Ok(())
    }

    fn mtllib(&mut self, line: &Line<'_>, keyword: &[u8], tokens: Tokens<'_>) -> Result<(), SceneError> {
        let dir = self.path.parent().unwrap_or(Path::new(""));
        let whole = tokens.rest();
        if whole.is_empty() {
            self.warnings
                .push(self.error(line, keyword, "`mtllib` names no file: ignored"));
            return Ok(());
        }
        // A name with spaces, if such a file exists; else several names.
        let whole_path = dir.join(file_name(whole));
        let names: Vec<&[u8]> = if whole.iter().any(|&b| is_space(b)) && !whole_path.is_file() {
            tokens.collect()
        } else {
            vec![whole]
        };
        for name in names {
            let mtl = dir.join(file_name(name));
            match std::fs::read(&mtl) {
                Ok(bytes) => {
                    parse_mtl(&bytes, &mtl, &mut self.library, &mut self.warnings)?;
                }
                Err(e) => {
                    self.library_failed = true;
                    self.warnings.push(self.error(
                        line,
                        name,
                        format!(
                            "cannot read the material library `{}` ({e}): its materials get default values",
                            mtl.display()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    fn finish(mut self) -> Result<(MeshData, Vec<SceneError>), SceneError> {
        if self.triangles.is_empty() {
            return Err(SceneError::new(
                self.path,
                format!(
                    "no faces: the file has {} vertices (v) but no `f` statement, and it is read as a triangle \
                     mesh (lines `l` and points `p` are not drawn)",
                    self.positions.len()
                ),
            ));
        }
        let names = ["vertices (v)", "texture coordinates (vt)", "normals (vn)"];
        for (bad, name) in self.bad.iter().zip(names) {
            if let Some(&(_, first)) = bad.first() {
                self.warnings.push(SceneError::at(
                    self.path,
                    first,
                    None,
                    format!(
                        "{} {name} with NaN or infinite numbers (the first on this line) are used by no face; \
                         they are set to 0",
                        bad.len()
                    ),
                ));
            }
        }
        if let Some(line) = self.colors_clamped {
            self.warnings.push(SceneError::at(
                self.path,
                line,
                None,
                "vertex colours outside [0, 1] (the first on this line) are clamped to [0, 1]",
            ));
        }
        let materials = self.materials();
        let triangle_materials = if self.several_materials {
            self.triangle_materials
        } else {
            Vec::new()
        };
        let mesh = match self.unifier {
            None => MeshData {
                positions: self.positions,
                normals: Vec::new(),
                uvs: Vec::new(),
                colors: self.colors,
                triangles: self.triangles,
                materials,
                triangle_materials,
            },
            Some(u) => {
                let pick = |list: &[[f32; 3]]| -> Vec<[f32; 3]> {
                    if list.is_empty() {
                        Vec::new()
                    } else {
                        u.source.iter().map(|&i| list[i as usize]).collect()
                    }
                };
                MeshData {
                    positions: pick(&self.positions),
                    colors: pick(&self.colors),
                    normals: if u.any_normal { u.normals } else { Vec::new() },
                    uvs: if u.any_uv { u.uvs } else { Vec::new() },
                    triangles: self.triangles,
                    materials,
                    triangle_materials,
                }
            }
        };
        Ok((mesh, self.warnings))
    }

    /// The used materials, from the libraries (default values when absent).
    fn materials(&mut self) -> Vec<MeshMaterial> {
        if self.used.len() == 1 && self.used[0].is_empty() {
            // No `usemtl` before any face, and none after: no material.
            return Vec::new();
        }
        let mut out = Vec::with_capacity(self.used.len());
        for (name, &line) in self.used.iter().zip(&self.used_line) {
            match self.library.get(name) {
                Some(LibraryMaterial { material, map_at }) => {
                    let mut m = material.clone();
                    if let Some(file) = &m.diffuse_map {
                        match self.textures.load(file) {
                            Ok(image) => m.diffuse_texture = Some(image),
                            Err(e) => {
                                let at = map_at.clone().unwrap_or_else(|| SceneError::new(self.path, ""));
                                self.warnings.push(SceneError {
                                    message: format!(
                                        "cannot read the texture `{}` of material `{name}` ({e}): the material \
                                         gets its plain `Kd` colour",
                                        file.display()
                                    ),
                                    ..at
                                });
                            }
                        }
                    }
                    out.push(m);
                }
                None => {
                    if !name.is_empty() && !self.library_failed {
                        self.warnings.push(SceneError::at(
                            self.path,
                            line,
                            None,
                            format!("`usemtl {name}`: no material library (mtllib) defines `{name}`; it gets default values"),
                        ));
                    }
                    out.push(MeshMaterial {
                        name: name.clone(),
                        ..MeshMaterial::default()
                    });
                }
            }
        }
        out
    }
}

/// A file name as written in an OBJ or MTL file: backslashes (Windows
/// exporters) are folder separators.
fn file_name(name: &[u8]) -> PathBuf {
    let s = String::from_utf8_lossy(name);
    if cfg!(windows) {
        PathBuf::from(s.as_ref())
    } else {
        PathBuf::from(s.replace('\\', "/"))
    }
}

// ---------------------------------------------------------------------------
// MTL

/// Options of `map_*` statements and how many values each takes (the
/// counts of `-o`, `-s`, `-t` and `-mm` are "up to").
const MAP_OPTIONS: &[(&str, usize)] = &[
    ("-blendu", 1),
    ("-blendv", 1),
    ("-bm", 1),
    ("-boost", 1),
    ("-cc", 1),
    ("-clamp", 1),
    ("-imfchan", 1),
    ("-mm", 2),
    ("-o", 3),
    ("-s", 3),
    ("-t", 3),
    ("-texres", 1),
    ("-type", 1),
];

/// Reads the MTL file `bytes` (at `path`) into `library`; the first
/// definition of a name wins.
fn parse_mtl(
    bytes: &[u8],
    path: &Path,
    library: &mut HashMap<String, LibraryMaterial>,
    warnings: &mut Vec<SceneError>,
) -> Result<(), SceneError> {
    let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
    let dir = path.parent().unwrap_or(Path::new(""));
    let error =
        |line: &Line<'_>, token: &[u8], message: String| SceneError::at(path, line.number, line.column(token), message);
    // The material being read, its line, whether it had a `d`, and where
    // its `map_Kd` is.
    type Current = Option<(MeshMaterial, usize, bool, Option<SceneError>)>;
    let mut current: Current = None;
    let mut first_line: HashMap<String, usize> = HashMap::new();
    let mut store = |m: Current, warnings: &mut Vec<SceneError>| {
        if let Some((m, line, _, map_at)) = m {
            if let Some(&first) = first_line.get(&m.name) {
                warnings.push(SceneError::at(
                    path,
                    line,
                    None,
                    format!(
                        "material `{}` is defined again (first on line {first}): the first one is used",
                        m.name
                    ),
                ));
            } else if library.contains_key(&m.name) {
                warnings.push(SceneError::at(
                    path,
                    line,
                    None,
                    format!(
                        "material `{}` is already defined by an earlier material library: that one is used",
                        m.name
                    ),
                ));
                first_line.insert(m.name.clone(), line);
            } else {
                first_line.insert(m.name.clone(), line);
                library.insert(m.name.clone(), LibraryMaterial { material: m, map_at });
            }
        }
    };
    for line in Lines::new(bytes) {
        let mut tokens = Tokens(&line.text);
        let Some(keyword) = tokens.next() else {
            continue;
        };
        if keyword == b"newmtl" {
            store(current.take(), warnings);
            let name = String::from_utf8_lossy(tokens.rest()).into_owned();
            current = Some((
                MeshMaterial {
                    name,
                    ..MeshMaterial::default()
                },
                line.number,
                false,
                None,
            ));
            continue;
        }
        let Some((material, _, had_d, map_at)) = current.as_mut() else {
            continue;
        };
        let number = |token: Option<&[u8]>, what: &str| -> Result<f32, SceneError> {
            let Some(token) = token else {
                return Err(error(
                    &line,
                    keyword,
                    format!("`{}` needs {what}, found nothing", show(keyword)),
                ));
            };
            parse_f32(token).filter(|x| x.is_finite()).ok_or_else(|| {
                error(
                    &line,
                    token,
                    format!(
                        "`{}` is not a finite number: expected {what} after `{}`",
                        show(token),
                        show(keyword)
                    ),
                )
            })
        };
        match keyword {
            b"Kd" | b"Ks" | b"Ka" => {
                let first = tokens.clone().next();
                if matches!(first, Some(b"spectral") | Some(b"xyz")) {
                    warnings.push(error(
                        &line,
                        keyword,
                        format!(
                            "`{} {}` colours are not supported: ignored",
                            show(keyword),
                            show(first.unwrap_or(b""))
                        ),
                    ));
                    continue;
                }
                let r = number(tokens.next(), "a colour r g b (or one grey value)")?;
                let rest: Vec<&[u8]> = tokens.clone().take(2).collect();
                let color = if rest.is_empty() {
                    [r; 3]
                } else {
                    let g = number(rest.first().copied(), "a colour r g b")?;
                    let b = number(rest.get(1).copied(), "a colour r g b")?;
                    [r, g, b]
                };
                match keyword {
                    b"Kd" => material.diffuse = color,
                    b"Ks" => material.specular = color,
                    _ => material.ambient = color,
                }
            }
            b"Ns" => material.shininess = number(tokens.next(), "the shininess exponent")?,
            b"d" => {
                let mut value = tokens.next();
                if value == Some(b"-halo") {
                    value = tokens.next();
                }
                material.dissolve = number(value, "the dissolve (opacity) 0..1")?.clamp(0.0, 1.0);
                *had_d = true;
            }
            b"Tr" => {
                let tr = number(tokens.next(), "the transparency 0..1")?;
                if !*had_d {
                    material.dissolve = (1.0 - tr).clamp(0.0, 1.0);
                }
            }
            b"map_Kd" => {
                let mut rest = tokens.clone();
                loop {
                    let mut peek = rest.clone();
                    let Some(option) = peek.next() else { break };
                    if option.first() != Some(&b'-') {
                        break;
                    }
                    let name = show(option);
                    let count = MAP_OPTIONS.iter().find(|(o, _)| *o == name).map(|&(_, n)| n);
                    warnings.push(error(
                        &line,
                        option,
                        match count {
                            Some(_) => format!("map_Kd option `{name}` is not supported: ignored"),
                            None => format!("unknown map_Kd option `{name}`: ignored"),
                        },
                    ));
                    match (name.as_ref(), count) {
                        // Up to N numbers.
                        ("-o" | "-s" | "-t" | "-mm", Some(n)) => {
                            for _ in 0..n {
                                let mut ahead = peek.clone();
                                match ahead.next() {
                                    Some(v) if parse_f32(v).is_some() => peek = ahead,
                                    _ => break,
                                }
                            }
                        }
                        (_, Some(n)) => {
                            for _ in 0..n {
                                peek.next();
                            }
                        }
                        (_, None) => {}
                    }
                    rest = peek;
                }
                let name = rest.rest();
                if name.is_empty() {
                    warnings.push(error(&line, keyword, "`map_Kd` names no file: ignored".to_string()));
                } else {
                    material.diffuse_map = Some(dir.join(file_name(name)));
                    *map_at = Some(error(&line, name, String::new()));
                }
            }
            _ => {}
        }
    }
    store(current.take(), warnings);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fmt::Write as _;

    fn parse(text: &str) -> Result<(MeshData, Vec<SceneError>), SceneError> {
        parse_with_warnings(text.as_bytes(), Path::new("test.obj"))
    }

    fn mesh(text: &str) -> MeshData {
        parse(text).unwrap_or_else(|e| panic!("{e}")).0
    }

    fn error(text: &str) -> SceneError {
        match parse(text) {
            Ok(_) => panic!("expected an error for:\n{text}"),
            Err(e) => e,
        }
    }

    const SQUARE: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 1.5 0\n";

    #[test]
    fn quads_and_pentagons_are_fanned_in_file_order() {
        let m = mesh(&format!("{SQUARE}f 1 2 3\nf 1 2 3 4\nf 1 2 3 4 5\n"));
        assert_eq!(
            m.triangles,
            vec![[0, 1, 2], [0, 1, 2], [0, 2, 3], [0, 1, 2], [0, 2, 3], [0, 3, 4]]
        );
        assert_eq!(m.positions.len(), 5);
        assert!(m.normals.is_empty() && m.uvs.is_empty() && m.colors.is_empty());
        assert!(m.materials.is_empty() && m.triangle_materials.is_empty());
    }

    #[test]
    fn groups_objects_and_other_statements_are_one_mesh() {
        let text = format!(
            "# comment\r\nmtllib\r\no a\r\ng g1\r\n{}s 1\r\nf 1 2 3 # trailing\r\nl 1 2\r\np 1\r\ng g2\r\n\
             vp 0.5\r\ncurv 0 1 1 2\r\nf\t3\t4\t5\r\n",
            SQUARE.replace('\n', "\r\n")
        );
        let (m, _) = parse(&text).unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [2, 3, 4]]);
    }

    #[test]
    fn negative_indices_count_back_from_the_last_element() {
        let m = mesh("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 0 0 1\nf -4 -1 -2\n");
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 3, 2]]);
        let m = mesh("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvn 0 0 1\nf -3/-2/-1 -2/-1/-1 -1/-1/-1\n");
        assert_eq!(m.uvs, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]]);
        assert_eq!(m.normals, vec![[0.0, 0.0, 1.0]; 3]);
    }

    /// A unit cube, 8 positions, 6 normals, 4 uvs, one normal per face.
    fn cube() -> String {
        let mut s = String::from("mtllib none.mtl\n");
        for i in 0..8 {
            let _ = writeln!(s, "v {} {} {}", i & 1, (i >> 1) & 1, (i >> 2) & 1);
        }
        s += "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n";
        s += "vn -1 0 0\nvn 1 0 0\nvn 0 -1 0\nvn 0 1 0\nvn 0 0 -1\nvn 0 0 1\n";
        let faces = [
            [1, 5, 7, 3],
            [2, 4, 8, 6],
            [1, 2, 6, 5],
            [3, 7, 8, 4],
            [1, 3, 4, 2],
            [5, 6, 8, 7],
        ];
        for (n, f) in faces.iter().enumerate() {
            s += "f";
            for (t, v) in f.iter().enumerate() {
                let _ = write!(s, " {v}/{}/{}", t + 1, n + 1);
            }
            s += "\n";
        }
        s
    }

    /// Every corner of a unit cube's triangle has its face's normal and a
    /// position on that face.
    fn assert_faces_match_normals(m: &MeshData) {
        for (k, t) in m.triangles.iter().enumerate() {
            let n = m.normals[t[0] as usize];
            for &i in t {
                assert_eq!(m.normals[i as usize], n, "triangle {k}");
                let p = m.positions[i as usize];
                let axis = n.iter().position(|&c| c != 0.0).unwrap();
                assert_eq!(p[axis], if n[axis] > 0.0 { 1.0 } else { 0.0 }, "triangle {k}");
            }
        }
    }

    #[test]
    fn cube_with_per_face_normals_has_24_vertices() {
        let (m, _) = parse(&cube()).unwrap();
        assert_eq!(m.positions.len(), 24);
        assert_eq!(m.normals.len(), 24);
        assert_eq!(m.uvs.len(), 24);
        assert_eq!(m.triangles.len(), 12);
        assert_faces_match_normals(&m);
        // First use order: face 1 (`f 1 5 7 3`) gives vertices 0..3.
        assert_eq!(&m.triangles[..2], &[[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.positions[1], [0.0, 0.0, 1.0]);
        assert_eq!(m.uvs[..4], [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
    }

    #[test]
    fn same_triple_is_one_vertex_and_plain_corners_mix_with_triples() {
        // Face 1 plain; face 2 with normals: the switch remaps face 1.
        let m = mesh("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 9 9 9\nvn 0 0 1\nf 1 2 3\nf 1//1 2//1 3//1\nf 3 2 1\n");
        assert_eq!(
            m.positions,
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0]
            ]
        );
        assert_eq!(m.triangles, vec![[0, 1, 2], [3, 4, 5], [2, 1, 0]]);
        // The faces without normals get zero normals; no uvs at all.
        assert_eq!(m.normals[0], [0.0; 3]);
        assert_eq!(m.normals[3], [0.0, 0.0, 1.0]);
        assert!(m.uvs.is_empty());
        let m = mesh("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.5 0.5\nf 1/1 2/1 3/1\nf 1/1 3/1 2\n");
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.uvs[3], [0.0, 0.0]);
        assert!(m.normals.is_empty());
    }

    #[test]
    fn vertex_colours() {
        let m = mesh("v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nv 0 0 1\nf 1 2 3 4\n");
        assert_eq!(m.colors, vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], WHITE]);
        // A w is ignored; colours start late, also when unifying.
        let m = mesh("v 0 0 0 1\nv 1 0 0 0.5 0.5 0.5\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n");
        assert_eq!(m.colors, vec![WHITE, [0.5; 3], WHITE]);
        // No colours: empty.
        assert!(mesh(&format!("{SQUARE}f 1 2 3\n")).colors.is_empty());
        let (m, w) = parse("v 0 0 0 2 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        assert_eq!(m.colors[0], [1.0, 0.0, 0.0]);
        assert!(w.iter().any(|w| w.to_string().contains("clamped")));
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 0 2\n");
        assert_eq!((e.line, e.column), (Some(4), Some(5)));
        assert_eq!(e.message, "face index 0: OBJ indices start at 1");
        assert_eq!(e.to_string(), "test.obj:4:5: face index 0: OBJ indices start at 1");

        let e = error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
        assert_eq!(e.line, Some(4));
        assert!(
            e.message
                .contains("face index 4: only 3 vertices (v) are defined so far"),
            "{e}"
        );

        let e = error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n");
        assert!(
            e.message.contains("-4 counts back past the first of the 3 vertices"),
            "{e}"
        );

        let e = error("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n");
        assert_eq!(e.line, Some(5));
        assert!(
            e.message
                .contains("face texture index 2: only 1 texture coordinates (vt)"),
            "{e}"
        );

        let e = error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//1 2//1 3//1\n");
        assert!(e.message.contains("face normal index 1: only 0 normals (vn)"), "{e}");

        let e = error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/0 2 3\n");
        assert_eq!(e.message, "face texture index 0: OBJ indices start at 1");

        let e = error("v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2\n");
        assert_eq!((e.line, e.column), (Some(5), Some(1)));
        assert!(e.message.contains("at least 3 vertices, this one has 2"), "{e}");

        let e = error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n");
        assert_eq!((e.line, e.column), (Some(4), Some(7)));
        assert!(e.message.contains("`x` is not a face vertex"), "{e}");

        let e = error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3/4/5/6\n");
        assert!(e.message.contains("is not a face vertex"), "{e}");

        let e = error("v 0 0 0\nv 1 0.0.0 0\n");
        assert_eq!((e.line, e.column), (Some(2), Some(5)));
        assert!(
            e.message.contains("`0.0.0` is not a number: expected x y z after `v`"),
            "{e}"
        );

        let e = error("v 0 0\n");
        assert_eq!(e.line, Some(1));
        assert!(e.message.contains("`v` needs 3 numbers (x y z), found 2"), "{e}");

        let e = error("vn 0 0 z\n");
        assert!(e.message.contains("`z` is not a number"), "{e}");

        let e = error("vt\n");
        assert!(e.message.contains("`vt` needs 1 number (u [v]), found none"), "{e}");

        let e = error("v 0 0 0 1 x 1\n");
        assert!(e.message.contains("vertex colour"), "{e}");

        let e = error("# nothing\nv 0 0 0\nv 1 0 0\nl 1 2\n");
        assert_eq!(e.line, None);
        assert!(e.message.contains("no faces: the file has 2 vertices"), "{e}");
        assert!(error("").message.contains("no faces"));
    }

    #[test]
    fn non_finite_vertices_are_errors_only_when_used() {
        let e = error("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
        assert_eq!((e.line, e.column), (Some(4), Some(5)));
        assert!(
            e.message
                .contains("uses the vertex of line 2, whose numbers are not finite"),
            "{e}"
        );

        let e = error("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1.#IND\nf 1//1 2//1 3//1\n");
        assert!(e.message.contains("uses the normal of line 4"), "{e}");

        let e = error("v 0 0 0\nv 1 0 0\nv inf 1 0\nvt 0 0\nf 1/1 2/1 3/1\n");
        assert_eq!((e.line, e.column), (Some(5), Some(11)));
        assert!(e.message.contains("uses the vertex of line 3"), "{e}");

        let (m, w) = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nv -inf 0 0\nv 1 1 NaN\nf 1 2 3\n").unwrap();
        assert_eq!(m.positions.len(), 5);
        assert_eq!(m.positions[3], [0.0; 3]);
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].line, Some(4));
        assert!(
            w[0].message.contains("2 vertices (v) with NaN or infinite numbers"),
            "{}",
            w[0]
        );
    }

    #[test]
    fn continuation_lines_and_bom() {
        let m = mesh("\u{feff}v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 \\\n 3 4\nf 1 2 3\n");
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 1, 2]]);
        let e = error("v 0 0 0\nf 1 \\\n 2\nv 1 1 1\n");
        assert_eq!((e.line, e.column), (Some(2), None));
        // A comment ending in a backslash does not swallow the next line.
        let m = mesh("# from C:\\models\\\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 # \\\nf 3 2 1\n");
        assert_eq!(m.triangles, vec![[0, 1, 2], [2, 1, 0]]);
    }

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    const TRIS: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n";

    #[test]
    fn materials_from_mtl_in_order_of_first_use() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("tex")).unwrap();
        write(
            dir.path(),
            "a.mtl",
            "# lib a\r\nnewmtl red\r\nKd 1 0 0\r\nKs 0.5 0.5 0.5\r\nKa 0.1\r\nNs 10\r\nTr 0.25\r\nillum 2\r\n\
             map_Kd -s 1 1 1 -o 0 0 -bm 1 tex\\red wood.png\r\nnewmtl blue\r\nKd 0 0 1\r\nd 0.5\r\nTr 0.9\r\n",
        );
        write(dir.path(), "b.mtl", "newmtl green\nKd 0 1 0\nnewmtl red\nKd 9 9 9\n");
        let obj = write(
            dir.path(),
            "m.obj",
            &format!("mtllib a.mtl b.mtl # two\n{TRIS}usemtl blue\nusemtl green\nf 1 2 3\nusemtl red # comment\nf 1 2 4\nf 1 3 4 2\nusemtl green\nf 2 3 4\n"),
        );
        let (m, w) = parse_with_warnings(&std::fs::read(&obj).unwrap(), &obj).unwrap();
        let names: Vec<&str> = m.materials.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["green", "red"]);
        assert_eq!(m.triangle_materials, vec![0, 1, 1, 1, 0]);
        let red = &m.materials[1];
        assert_eq!(red.diffuse, [1.0, 0.0, 0.0]);
        assert_eq!(red.specular, [0.5; 3]);
        assert_eq!(red.ambient, [0.1; 3]);
        assert_eq!(red.shininess, 10.0);
        assert_eq!(red.dissolve, 0.75);
        assert_eq!(red.diffuse_map, Some(dir.path().join("tex/red wood.png")));
        // Options skipped with warnings; b.mtl's second `red` loses.
        let text: Vec<String> = w.iter().map(|w| w.to_string()).collect();
        assert!(text.iter().any(|w| w.contains("map_Kd option `-s`")), "{text:?}");
        assert!(text.iter().any(|w| w.contains("map_Kd option `-bm`")), "{text:?}");
        assert!(
            text.iter()
                .any(|w| w.contains("b.mtl:3") && w.contains("already defined")),
            "{text:?}"
        );

        // `d` wins over `Tr`; one material used: no per-triangle list.
        let obj = write(
            dir.path(),
            "one.obj",
            &format!("mtllib a.mtl\n{TRIS}usemtl blue\nf 1 2 3\nf 1 2 4\n"),
        );
        let (m, w) = parse_with_warnings(&std::fs::read(&obj).unwrap(), &obj).unwrap();
        assert!(w.iter().all(|w| w.file.ends_with("a.mtl")), "{w:?}");
        assert_eq!(m.materials.len(), 1);
        assert_eq!(m.materials[0].dissolve, 0.5);
        assert!(m.triangle_materials.is_empty());

        // Faces before any usemtl get the default material "".
        let obj = write(
            dir.path(),
            "pre.obj",
            &format!("mtllib a.mtl\n{TRIS}f 1 2 3\nusemtl red\nf 1 2 4\n"),
        );
        let (m, _) = parse_with_warnings(&std::fs::read(&obj).unwrap(), &obj).unwrap();
        assert_eq!(
            m.materials[0],
            MeshMaterial {
                name: String::new(),
                ..MeshMaterial::default()
            }
        );
        assert_eq!(m.triangle_materials, vec![0, 1]);
    }

    #[test]
    fn map_kd_images_of_used_materials_are_loaded_once_and_a_missing_one_is_a_warning() {
        let dir = tempfile::tempdir().unwrap();
        image::RgbImage::from_pixel(2, 1, image::Rgb([188, 0, 255]))
            .save(dir.path().join("wood.png"))
            .unwrap();
        write(
            dir.path(),
            "m.mtl",
            "newmtl a\nKd 1 1 1\nmap_Kd wood.png\nnewmtl b\nmap_Kd -bm 1 ./wood.png\n\
             newmtl c\nKd 0.5 0.5 0.5\nmap_Kd  missing.png\nnewmtl unused\nmap_Kd unused.png\n",
        );
        let obj = write(
            dir.path(),
            "m.obj",
            &format!("mtllib m.mtl\n{TRIS}usemtl a\nf 1 2 3\nusemtl b\nf 1 2 4\nusemtl c\nf 1 3 4\n"),
        );
        let mut cache = TextureCache::new();
        let (m, w) = parse_with_textures(&std::fs::read(&obj).unwrap(), &obj, &mut cache).unwrap();
        let (a, b, c) = (&m.materials[0], &m.materials[1], &m.materials[2]);
        let image = a.diffuse_texture.as_ref().expect("wood.png is loaded");
        assert_eq!((image.width(), image.height()), (2, 1));
        assert!((image.texel(0, 0).x - 0.502886).abs() < 1e-5, "sRGB-decoded");
        assert!(
            std::sync::Arc::ptr_eq(image, b.diffuse_texture.as_ref().unwrap()),
            "one file, one image"
        );
        assert_eq!(c.diffuse_map, Some(dir.path().join("missing.png")));
        assert_eq!(c.diffuse_texture, None);
        // wood.png and missing.png were tried; unused.png was not.
        assert_eq!(cache.len(), 1, "a missing file is not cached (canonicalize fails)");
        let text: Vec<String> = w.iter().map(|w| w.to_string()).collect();
        let missing: Vec<&String> = text.iter().filter(|w| w.contains("missing.png")).collect();
        assert_eq!(missing.len(), 1, "{text:?}");
        assert!(
            missing[0].starts_with(&format!("{}:8:9: ", dir.path().join("m.mtl").display())),
            "{missing:?}"
        );
        assert!(
            missing[0].contains("material `c`") && missing[0].contains("Kd"),
            "{missing:?}"
        );
        assert!(!text.iter().any(|w| w.contains("unused.png")), "{text:?}");
    }

    #[test]
    fn missing_mtl_and_unknown_material_are_warnings() {
        let dir = tempfile::tempdir().unwrap();
        let obj = write(
            dir.path(),
            "m.obj",
            &format!("mtllib gone.mtl\n{TRIS}usemtl wood\nf 1 2 3\n"),
        );
        let (m, w) = parse_with_warnings(&std::fs::read(&obj).unwrap(), &obj).unwrap();
        assert_eq!(
            m.materials,
            vec![MeshMaterial {
                name: "wood".into(),
                ..MeshMaterial::default()
            }]
        );
        assert_eq!(w.len(), 1, "{w:?}");
        assert_eq!((w[0].line, w[0].column), (Some(1), Some(8)));
        assert!(w[0].message.contains("cannot read the material library"), "{}", w[0]);

        write(dir.path(), "lib.mtl", "newmtl stone\nKd 0.5 0.5 0.5\n");
        let obj = write(
            dir.path(),
            "u.obj",
            &format!("mtllib lib.mtl\n{TRIS}usemtl stone\nf 1 2 3\nusemtl wood\nf 1 2 4\n"),
        );
        let (m, w) = parse_with_warnings(&std::fs::read(&obj).unwrap(), &obj).unwrap();
        assert_eq!(m.materials[1].name, "wood");
        assert_eq!(m.triangle_materials, vec![0, 1]);
        assert_eq!(w.len(), 1, "{w:?}");
        assert_eq!(w[0].line, Some(8));
        assert!(
            w[0].message.contains("no material library (mtllib) defines `wood`"),
            "{}",
            w[0]
        );
        // read_obj prints them and succeeds.
        assert!(read_obj(&obj).is_ok());
    }

    #[test]
    fn mtl_errors_name_the_mtl_line() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "bad.mtl", "newmtl a\nKd 1 0 0\nNs lots\n");
        let obj = write(dir.path(), "m.obj", &format!("mtllib bad.mtl\n{TRIS}f 1 2 3\n"));
        let e = read_obj(&obj).unwrap_err();
        assert_eq!(e.file, dir.path().join("bad.mtl"));
        assert_eq!((e.line, e.column), (Some(3), Some(4)));
        assert!(
            e.message
                .contains("`lots` is not a finite number: expected the shininess"),
            "{e}"
        );
        write(dir.path(), "bad.mtl", "newmtl a\nKd 1 inf 0\n");
        let e = read_obj(&obj).unwrap_err();
        assert_eq!(e.line, Some(2));
    }

    #[test]
    fn read_obj_reports_a_missing_file() {
        let e = read_obj(Path::new("/nonexistent/x.obj")).unwrap_err();
        assert!(e.message.starts_with("cannot read the OBJ file"), "{e}");
    }

    #[test]
    fn shared_meshes_load() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/scenes/meshes");
        for (name, vertices, triangles) in [("bunny.obj", 1839, 3674), ("teapot.obj", 792, 992)] {
            let path = dir.join(name);
            if !path.exists() {
                eprintln!("skipped: {} is not here", path.display());
                continue;
            }
            let start = std::time::Instant::now();
            let m = read_obj(&path).unwrap();
            eprintln!(
                "{name}: {} vertices, {} triangles in {:?}",
                m.positions.len(),
                m.triangles.len(),
                start.elapsed()
            );
            assert_eq!((m.positions.len(), m.triangles.len()), (vertices, triangles));
        }
    }

    #[test]
    fn test_data_cube_loads() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/meshes/cube.obj");
        let (m, w) = parse_with_warnings(&std::fs::read(&path).unwrap(), &path).unwrap();
        assert!(w.is_empty(), "{w:?}");
        assert_eq!((m.positions.len(), m.triangles.len()), (24, 12));
        let names: Vec<&str> = m.materials.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["red", "glass"]);
        assert_eq!(m.materials[1].dissolve, 0.25);
        assert_eq!(m.triangle_materials, [0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1]);
        assert_faces_match_normals(&m);
    }

    /// Loads a generated 1M-triangle OBJ and prints the time; run with
    /// `cargo test --release -p raycaster --lib formats::obj -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn big_obj_load_time() {
        let n = 708; // 708² ≈ 500k vertices, 2·707² ≈ 1M triangles.
        let mut s = String::with_capacity(40 << 20);
        for j in 0..n {
            for i in 0..n {
                let (x, y) = (i as f32 / n as f32, j as f32 / n as f32);
                let _ = writeln!(s, "v {x:.6} {y:.6} {:.6}", (x * 7.0).sin() * (y * 5.0).cos());
            }
        }
        for j in 0..n - 1 {
            for i in 0..n - 1 {
                let a = j * n + i + 1;
                let _ = writeln!(s, "f {} {} {}\nf {} {} {}", a, a + 1, a + n + 1, a, a + n + 1, a + n);
            }
        }
        let mut times = Vec::new();
        let mut m = MeshData::default();
        for _ in 0..3 {
            let start = std::time::Instant::now();
            m = parse_obj(&s, Path::new("big.obj")).unwrap();
            times.push(start.elapsed().as_secs_f64());
        }
        let best = times.iter().cloned().fold(f64::INFINITY, f64::min);
        eprintln!(
            "plain: {} vertices, {} triangles, {:.1} MB: {:.1} ms, {:.0} MB/s",
            m.positions.len(),
            m.triangles.len(),
            s.len() as f64 / 1e6,
            best * 1e3,
            s.len() as f64 / 1e6 / best
        );
        // The same with v//n corners (the unifying path).
        let mut t = String::with_capacity(60 << 20);
        for line in s.lines() {
            if let Some(f) = line.strip_prefix("f ") {
                t += "f";
                for c in f.split(' ') {
                    let _ = write!(t, " {c}//{c}");
                }
                t += "\n";
            } else {
                t += line;
                t += "\n";
                if let Some(v) = line.strip_prefix("v ") {
                    let _ = writeln!(t, "vn {v}");
                }
            }
        }
        let start = std::time::Instant::now();
        let m = parse_obj(&t, Path::new("big.obj")).unwrap();
        let secs = start.elapsed().as_secs_f64();
        eprintln!(
            "v//n: {} vertices, {} triangles, {:.1} MB: {:.1} ms, {:.0} MB/s",
            m.positions.len(),
            m.triangles.len(),
            t.len() as f64 / 1e6,
            secs * 1e3,
            t.len() as f64 / 1e6 / secs
        );
    }
}
