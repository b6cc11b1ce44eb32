//! Reader for PLY (Stanford polygon file format) 1.0 meshes and point
//! clouds: ASCII, binary little-endian and binary big-endian.
//!
//! [`read_ply`] reads a triangle mesh into [`MeshData`]; [`read_ply_points`]
//! reads only the vertices, as centres (and radii, colours) of a point
//! cloud.
//!
//! **Why hand-written.** `ply-rs` has been unmaintained since 2020. Its
//! maintained fork `ply-rs-bw` (4.x) can read element by element, but
//! hands every value to a `PropertyAccess` implementation by property
//! *name* (a string match per value), reads ASCII through a PEG grammar,
//! and reports errors in its own words with a line number, not the
//! element's index nor what was expected; it would add `peg`, `byteorder`
//! and `indexmap`. PLY's binary layout is simple (fixed-size scalars and
//! counted lists), so this reader decodes straight from the buffered file
//! into the output arrays: no intermediate per element, no allocation per
//! face, and errors such as
//! `cloud.ply: vertex 1203 of 5000: the file ends early (binary
//! little-endian, 24 bytes per vertex)`.
//!
//! What is read:
//!
//! - The header: `ply`, `format ascii|binary_little_endian|binary_big_endian
//!   1.0`, `comment`, `obj_info`, `element NAME COUNT`, `property TYPE
//!   NAME`, `property list COUNT_TYPE ITEM_TYPE NAME`, `end_header`. The
//!   types are `char uchar short ushort int uint float double` and their
//!   aliases `int8 uint8 int16 uint16 int32 uint32 float32 float64`.
//! - `element vertex`: `x y z` (any scalar type; required), and optionally
//!   `nx ny nz`, texture coordinates `u v` (or `s t`, `texture_u
//!   texture_v`, `texture_s texture_t`) and colours `red green blue` (or
//!   `diffuse_red diffuse_green diffuse_blue`). An 8-bit colour is divided
//!   by 255, a 16-bit one by 65535, a 32-bit integer one by 255; float
//!   colours are taken as they are; all are clamped to [0, 1] and not
//!   sRGB-decoded. An attribute group is read only when complete.
//!   [`read_ply_points`] also reads `radius`.
//! - `element face`: the integer list `vertex_indices` (or
//!   `vertex_index`), any count and index types. A face of n vertices is
//!   fanned into (v0 v1 v2), (v0 v2 v3), …, numbered from 0 in file order,
//!   as OBJ faces are.
//! - Every other element and property (and lists) is skipped, in ASCII by
//!   token and in binary by its types' sizes. ASCII values are read as a
//!   stream of tokens, so an element need not be on one line.
//!
//! **Errors** name the element and its index (`vertex 12 of 100`, `face 3
//! of 8`), and for ASCII also the line: a bad header (with its line), a
//! vertex element without `x`, `y` or `z`, a value that does not parse,
//! NaN or infinity in any vertex value read, an index out of range, a face
//! with fewer than 3 vertices, a file that ends early (binary: with the
//! encoding and, for fixed-size elements, the bytes per element), no
//! faces ([`read_ply`]), a negative radius ([`read_ply_points`]). Bytes
//! after the last element are ignored. Incomplete attribute groups (an
//! `nx` without `ny`, say) are skipped with a warning on standard error.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use super::mesh_data::MeshData;
use crate::SceneError;

/// A point cloud read from a PLY file's vertices (see [`read_ply_points`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlyPoints {
    /// Point positions (`x y z`).
    pub centers: Vec<[f32; 3]>,
    /// Per-point `radius`, or empty when the file has none.
    pub radii: Vec<f32>,
    /// Per-point colour (`red green blue`) in [0, 1], or empty.
    pub colors: Vec<[f32; 3]>,
}

/// Reads the PLY mesh at `path`.
///
/// # Errors
///
/// A [`SceneError`] when the file cannot be read, or for what the
/// [module documentation](self) lists.
pub fn read_ply(path: &Path) -> Result<MeshData, SceneError> {
    let (reader, size) = open(path)?;
    let (mesh, warnings) = parse_mesh(reader, path, size)?;
    print_warnings(&warnings);
    Ok(mesh)
}

/// Reads the vertices of the PLY file at `path` as a point cloud: `x y z`,
/// and `radius` and `red green blue` when present. Faces and other
/// elements are skipped.
///
/// # Errors
///
/// As [`read_ply`] (but no faces are needed), and a negative or
/// non-finite radius, naming the vertex.
pub fn read_ply_points(path: &Path) -> Result<PlyPoints, SceneError> {
    let (reader, size) = open(path)?;
    let (points, warnings) = parse_points(reader, path, size)?;
    print_warnings(&warnings);
    Ok(points)
}

fn open(path: &Path) -> Result<(BufReader<File>, Option<u64>), SceneError> {
    let file = File::open(path).map_err(|e| SceneError::new(path, format!("cannot read the PLY file: {e}")))?;
    let size = file.metadata().ok().map(|m| m.len());
    Ok((BufReader::with_capacity(1 << 16, file), size))
}

fn print_warnings(warnings: &[SceneError]) {
    for w in warnings {
        eprintln!("warning: {w}");
    }
}

// ---------------------------------------------------------------------------
// Header

/// A PLY scalar type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Self::F32 | Self::F64)
    }

    fn name(self) -> &'static str {
        match self {
            Self::I8 => "char",
            Self::U8 => "uchar",
            Self::I16 => "short",
            Self::U16 => "ushort",
            Self::I32 => "int",
            Self::U32 => "uint",
            Self::F32 => "float",
            Self::F64 => "double",
        }
    }

    /// What a colour of this type is divided by to get [0, 1].
    fn color_scale(self) -> f64 {
        match self {
            Self::I8 | Self::U8 | Self::I32 | Self::U32 => 255.0,
            Self::I16 | Self::U16 => 65535.0,
            Self::F32 | Self::F64 => 1.0,
        }
    }
}

const TYPE_NAMES: &str = "char, uchar, short, ushort, int, uint, float or double \
                          (or int8, uint8, int16, uint16, int32, uint32, float32, float64)";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Ascii,
    Binary { big_endian: bool },
}

impl Format {
    fn describe(self) -> &'static str {
        match self {
            Format::Ascii => "ascii",
            Format::Binary { big_endian: false } => "binary little-endian",
            Format::Binary { big_endian: true } => "binary big-endian",
        }
    }
}

#[derive(Clone, Copy, Debug)]
enum PropertyType {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Clone, Debug)]
struct Property {
    name: String,
    ty: PropertyType,
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
    /// The header line of `element`.
    line: usize,
}

impl Element {
    /// Bytes per element in a binary file, when it has no list.
    fn fixed_size(&self) -> Option<usize> {
        self.properties
            .iter()
            .map(|p| match p.ty {
                PropertyType::Scalar(s) => Some(s.size()),
                PropertyType::List { .. } => None,
            })
            .sum()
    }

    fn property(&self, name: &str) -> Option<usize> {
        self.properties.iter().position(|p| p.name == name)
    }
}

struct Header {
    format: Format,
    elements: Vec<Element>,
    /// Number of header lines (the payload of an ASCII file starts after).
    lines: usize,
}

/// The longest header accepted, against reading a binary file as one.
const MAX_HEADER_BYTES: usize = 1 << 20;

fn read_header<R: BufRead>(reader: &mut R, path: &Path) -> Result<Header, SceneError> {
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut raw = Vec::new();
    let mut total = 0;
    let mut number = 0;
    loop {
        raw.clear();
        let limit = (MAX_HEADER_BYTES + 1 - total) as u64;
        let read = reader
            .by_ref()
            .take(limit)
            .read_until(b'\n', &mut raw)
            .map_err(|e| SceneError::new(path, format!("cannot read the PLY file: {e}")))?;
        number += 1;
        total += read;
        let at = |message: String| SceneError::at(path, number, None, message);
        if read == 0 {
            return Err(if number == 1 {
                SceneError::new(path, "the file is empty: expected a PLY header starting with `ply`")
            } else {
                at("the header ends without `end_header`".to_string())
            });
        }
        if total > MAX_HEADER_BYTES {
            return Err(at(format!(
                "no `end_header` in the first {MAX_HEADER_BYTES} bytes: this is not a PLY header"
            )));
        }
        let text = String::from_utf8_lossy(&raw);
        let text = if number == 1 {
            text.trim_start_matches('\u{feff}')
        } else {
            &text
        };
        let mut words = text.split_ascii_whitespace();
        let keyword = words.next().unwrap_or("");
        if number == 1 {
            if keyword != "ply" || words.next().is_some() {
                return Err(at("this is not a PLY file: its first line must be `ply`".to_string()));
            }
            continue;
        }
        match keyword {
            "" | "comment" | "obj_info" => {}
            "format" => {
                if format.is_some() {
                    return Err(at("a second `format` line".to_string()));
                }
                let f = match words.next() {
                    Some("ascii") => Format::Ascii,
                    Some("binary_little_endian") => Format::Binary { big_endian: false },
                    Some("binary_big_endian") => Format::Binary { big_endian: true },
                    other => {
                        return Err(at(format!(
                            "unknown PLY format {}: expected ascii, binary_little_endian or binary_big_endian",
                            other.map_or("(none)".to_string(), |o| format!("`{o}`"))
                        )))
                    }
                };
                match words.next() {
                    Some("1.0" | "1") => {}
                    other => {
                        return Err(at(format!(
                            "PLY version {}: only 1.0 is read",
                            other.map_or("(none)".to_string(), |o| format!("`{o}`"))
                        )))
                    }
                }
                format = Some(f);
            }
            "element" => {
                let (Some(name), Some(count), None) = (words.next(), words.next(), words.next()) else {
                    return Err(at("expected `element NAME COUNT`".to_string()));
                };
                let count = count.parse::<usize>().map_err(|_| {
                    at(format!(
                        "element `{name}`: `{count}` is not a count (a whole number ≥ 0)"
                    ))
                })?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                    line: number,
                });
            }
            "property" => {
                let Some(element) = elements.last_mut() else {
                    return Err(at("a `property` before any `element`".to_string()));
                };
                let scalar = |name: &str| {
                    Scalar::parse(name)
                        .ok_or_else(|| at(format!("unknown property type `{name}`: expected {TYPE_NAMES}")))
                };
                let words: Vec<&str> = words.collect();
                let (ty, name) = match words.as_slice() {
                    ["list", count, item, name] => {
                        let count = scalar(count)?;
                        if !count.is_integer() {
                            return Err(at(format!(
                                "list `{name}`: its count type must be an integer type, not {}",
                                count.name()
                            )));
                        }
                        (
                            PropertyType::List {
                                count,
                                item: scalar(item)?,
                            },
                            *name,
                        )
                    }
                    ["list", ..] => return Err(at("expected `property list COUNT_TYPE ITEM_TYPE NAME`".to_string())),
                    [ty, name] => (PropertyType::Scalar(scalar(ty)?), *name),
                    _ => {
                        return Err(at(
                            "expected `property TYPE NAME` or `property list COUNT_TYPE ITEM_TYPE NAME`".to_string(),
                        ))
                    }
                };
                element.properties.push(Property {
                    name: name.to_string(),
                    ty,
                });
            }
            "end_header" => {
                let Some(format) = format else {
                    return Err(at("the header has no `format` line".to_string()));
                };
                return Ok(Header {
                    format,
                    elements,
                    lines: number,
                });
            }
            other => {
                return Err(at(format!(
                    "unknown header line `{other}`: expected format, element, property, comment, obj_info or end_header"
                )))
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Payload sources

/// Why a value could not be read.
enum Fail {
    /// The file ends early.
    Eof,
    Io(std::io::Error),
    /// An ASCII token that is not a number of the type: token, line, column.
    Token(String, usize, usize),
}

fn io(e: std::io::Error) -> Fail {
    if e.kind() == std::io::ErrorKind::UnexpectedEof {
        Fail::Eof
    } else {
        Fail::Io(e)
    }
}

/// Values in file order, whatever the encoding.
trait Source {
    /// The next value, of type `ty`.
    fn value(&mut self, ty: Scalar) -> Result<f64, Fail>;
    /// Skips `n` values of type `ty`.
    fn skip(&mut self, ty: Scalar, n: usize) -> Result<(), Fail>;
    /// The line being read (ASCII).
    fn line(&self) -> Option<usize>;
}

struct Binary<R> {
    reader: R,
    big_endian: bool,
}

impl<R: BufRead> Binary<R> {
    #[inline]
    fn take<const N: usize>(&mut self) -> Result<[u8; N], Fail> {
        let buf = self.reader.fill_buf().map_err(io)?;
        if let Some(bytes) = buf.get(..N) {
            let mut out = [0; N];
            out.copy_from_slice(bytes);
            self.reader.consume(N);
            return Ok(out);
        }
        let mut out = [0; N];
        self.reader.read_exact(&mut out).map_err(io)?;
        Ok(out)
    }
}

impl<R: BufRead> Source for Binary<R> {
    #[inline]
    fn value(&mut self, ty: Scalar) -> Result<f64, Fail> {
        macro_rules! decode {
            ($t:ty, $n:literal) => {{
                let b = self.take::<$n>()?;
                f64::from(if self.big_endian {
                    <$t>::from_be_bytes(b)
                } else {
                    <$t>::from_le_bytes(b)
                })
            }};
        }
        Ok(match ty {
            Scalar::I8 => decode!(i8, 1),
            Scalar::U8 => decode!(u8, 1),
            Scalar::I16 => decode!(i16, 2),
            Scalar::U16 => decode!(u16, 2),
            Scalar::I32 => decode!(i32, 4),
            Scalar::U32 => decode!(u32, 4),
            Scalar::F32 => decode!(f32, 4),
            Scalar::F64 => decode!(f64, 8),
        })
    }

    fn skip(&mut self, ty: Scalar, n: usize) -> Result<(), Fail> {
        let mut left = ty.size() * n;
        while left > 0 {
            let buf = self.reader.fill_buf().map_err(io)?;
            if buf.is_empty() {
                return Err(Fail::Eof);
            }
            let k = buf.len().min(left);
            self.reader.consume(k);
            left -= k;
        }
        Ok(())
    }

    fn line(&self) -> Option<usize> {
        None
    }
}

struct Ascii<R> {
    reader: R,
    text: Vec<u8>,
    pos: usize,
    line: usize,
}

impl<R: BufRead> Ascii<R> {
    /// The next token's byte range in `text`.
    fn token(&mut self) -> Result<(usize, usize), Fail> {
        loop {
            let rest = &self.text[self.pos..];
            if let Some(start) = rest.iter().position(|b| !b.is_ascii_whitespace()) {
                let start = self.pos + start;
                let len = self.text[start..]
                    .iter()
                    .position(|b| b.is_ascii_whitespace())
                    .unwrap_or(self.text.len() - start);
                self.pos = start + len;
                return Ok((start, start + len));
            }
            self.text.clear();
            self.pos = 0;
            if self.reader.read_until(b'\n', &mut self.text).map_err(io)? == 0 {
                return Err(Fail::Eof);
            }
            self.line += 1;
        }
    }
}

impl<R: BufRead> Source for Ascii<R> {
    fn value(&mut self, ty: Scalar) -> Result<f64, Fail> {
        let (start, end) = self.token()?;
        let token = &self.text[start..end];
        let text = std::str::from_utf8(token).ok();
        let value = if ty.is_integer() {
            text.and_then(|t| {
                t.parse::<i64>().ok().map(|i| i as f64).or_else(|| {
                    // "3.0" for an int, as some writers do.
                    t.parse::<f64>().ok().filter(|x| x.fract() == 0.0)
                })
            })
        } else {
            text.and_then(|t| t.parse::<f64>().ok())
        };
        value.ok_or_else(|| Fail::Token(String::from_utf8_lossy(token).into_owned(), self.line, start + 1))
    }

    fn skip(&mut self, _: Scalar, n: usize) -> Result<(), Fail> {
        for _ in 0..n {
            self.token()?;
        }
        Ok(())
    }

    fn line(&self) -> Option<usize> {
        Some(self.line)
    }
}

// ---------------------------------------------------------------------------
// Reading the elements

/// Where an element is, for messages.
struct At<'a> {
    path: &'a Path,
    format: Format,
    element: &'a Element,
    index: usize,
}

impl At<'_> {
    fn prefix(&self) -> String {
        format!("{} {} of {}", self.element.name, self.index, self.element.count)
    }

    fn error(&self, line: Option<usize>, message: impl std::fmt::Display) -> SceneError {
        let message = format!("{}: {message}", self.prefix());
        match line {
            Some(line) => SceneError::at(self.path, line, None, message),
            None => SceneError::new(self.path, message),
        }
    }

    /// `fail` while reading `property`.
    fn fail(&self, fail: Fail, property: &Property, line: Option<usize>) -> SceneError {
        match fail {
            Fail::Eof => {
                let how = match (self.format, self.element.fixed_size()) {
                    (Format::Binary { .. }, Some(size)) => {
                        format!("{}, {size} bytes per {}", self.format.describe(), self.element.name)
                    }
                    _ => self.format.describe().to_string(),
                };
                self.error(
                    line,
                    format!("the file ends early, in property `{}` ({how})", property.name),
                )
            }
            Fail::Io(e) => self.error(line, format!("cannot read the file: {e}")),
            Fail::Token(token, line, column) => SceneError::at(
                self.path,
                line,
                Some(column),
                format!(
                    "{}: property `{}`: `{token}` is not a number of type {}",
                    self.prefix(),
                    property.name,
                    match property.ty {
                        PropertyType::Scalar(s) | PropertyType::List { item: s, .. } => s.name(),
                    }
                ),
            ),
        }
    }
}

/// What a vertex property is read into.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Slot {
    X,
    Y,
    Z,
    Nx,
    Ny,
    Nz,
    U,
    V,
    Red,
    Green,
    Blue,
    Radius,
}

const SLOTS: usize = 12;

const SLOT_NAMES: [&str; SLOTS] = [
    "x", "y", "z", "nx", "ny", "nz", "u", "v", "red", "green", "blue", "radius",
];

/// Which vertex properties fill which slot, and what groups are complete.
struct VertexLayout {
    /// Per property: its slot, if read.
    slots: Vec<Option<Slot>>,
    /// Per slot: the property's type (for colour scaling).
    types: [Option<Scalar>; SLOTS],
    normals: bool,
    uvs: bool,
    colors: bool,
    radius: bool,
}

impl VertexLayout {
    fn new(element: &Element, path: &Path, points: bool, warnings: &mut Vec<SceneError>) -> Result<Self, SceneError> {
        let mut slots = vec![None; element.properties.len()];
        let mut types = [None; SLOTS];
        let mut assign = |names: &[&str], slot: Slot| {
            for name in names {
                if let Some(i) = element.property(name) {
                    if let PropertyType::Scalar(s) = element.properties[i].ty {
                        if types[slot as usize].is_none() {
                            slots[i] = Some(slot);
                            types[slot as usize] = Some(s);
                        }
                    }
                }
            }
        };
        for (slot, name) in [(Slot::X, "x"), (Slot::Y, "y"), (Slot::Z, "z")] {
            assign(&[name], slot);
        }
        let missing: Vec<&str> = ["x", "y", "z"]
            .into_iter()
            .enumerate()
            .filter(|&(i, _)| types[i].is_none())
            .map(|(_, n)| n)
            .collect();
        if !missing.is_empty() {
            return Err(SceneError::at(
                path,
                element.line,
                None,
                format!(
                    "element `vertex` has no scalar property {}: x, y and z are needed",
                    missing.iter().map(|m| format!("`{m}`")).collect::<Vec<_>>().join(", ")
                ),
            ));
        }
        // Attribute groups: the first complete naming wins.
        let mut group = |namings: &[&[&str]], group_slots: &[Slot], what: &str| -> bool {
            for naming in namings {
                let found: Vec<Option<usize>> = naming.iter().map(|n| element.property(n)).collect();
                let scalar =
                    |i: &Option<usize>| i.is_some_and(|i| matches!(element.properties[i].ty, PropertyType::Scalar(_)));
                if found.iter().all(scalar) {
                    for (i, &slot) in found.iter().zip(group_slots) {
                        let i = i.unwrap_or_default();
                        if let PropertyType::Scalar(s) = element.properties[i].ty {
                            slots[i] = Some(slot);
                            types[slot as usize] = Some(s);
                        }
                    }
                    return true;
                }
                if found.iter().any(scalar) {
                    warnings.push(SceneError::at(
                        path,
                        element.line,
                        None,
                        format!(
                            "element `vertex` has only some of {}: its {what} are not read",
                            naming.join(" ")
                        ),
                    ));
                    return false;
                }
            }
            false
        };
        let (normals, uvs) = if points {
            (false, false)
        } else {
            (
                group(&[&["nx", "ny", "nz"]], &[Slot::Nx, Slot::Ny, Slot::Nz], "normals"),
                group(
                    &[
                        &["u", "v"],
                        &["s", "t"],
                        &["texture_u", "texture_v"],
                        &["texture_s", "texture_t"],
                    ],
                    &[Slot::U, Slot::V],
                    "texture coordinates",
                ),
            )
        };
        let colors = group(
            &[
                &["red", "green", "blue"],
                &["diffuse_red", "diffuse_green", "diffuse_blue"],
            ],
            &[Slot::Red, Slot::Green, Slot::Blue],
            "colours",
        );
        let radius = points && group(&[&["radius"]], &[Slot::Radius], "radii");
        Ok(Self {
            slots,
            types,
            normals,
            uvs,
            colors,
            radius,
        })
    }

    /// Reads one vertex's values into slots; skips the rest.
    #[inline]
    fn read<S: Source>(&self, source: &mut S, at: &At<'_>, values: &mut [f64; SLOTS]) -> Result<(), SceneError> {
        for (property, slot) in at.element.properties.iter().zip(&self.slots) {
            let result = match (property.ty, slot) {
                (PropertyType::Scalar(ty), Some(slot)) => source.value(ty).map(|v| values[*slot as usize] = v),
                (PropertyType::Scalar(ty), None) => source.skip(ty, 1),
                (PropertyType::List { count, item }, _) => skip_list(source, count, item),
            };
            result.map_err(|f| at.fail(f, property, source.line()))?;
        }
        Ok(())
    }

    /// Slots `group` as f32, refusing non-finite values.
    #[inline]
    fn get<const N: usize>(
        &self,
        values: &[f64; SLOTS],
        group: [Slot; N],
        at: &At<'_>,
        line: Option<usize>,
    ) -> Result<[f32; N], SceneError> {
        let mut out = [0.0; N];
        for (o, slot) in out.iter_mut().zip(group) {
            let v = values[slot as usize];
            if !v.is_finite() {
                return Err(at.error(
                    line,
                    format!("{} is {v}: expected a finite number", SLOT_NAMES[slot as usize]),
                ));
            }
            *o = v as f32;
        }
        Ok(out)
    }

    fn color(&self, values: &[f64; SLOTS], at: &At<'_>, line: Option<usize>) -> Result<[f32; 3], SceneError> {
        let mut c = self.get(values, [Slot::Red, Slot::Green, Slot::Blue], at, line)?;
        for (c, slot) in c.iter_mut().zip([Slot::Red, Slot::Green, Slot::Blue]) {
            let scale = self.types[slot as usize].map_or(1.0, Scalar::color_scale);
            *c = ((f64::from(*c) / scale) as f32).clamp(0.0, 1.0);
        }
        Ok(c)
    }
}

fn skip_list<S: Source>(source: &mut S, count: Scalar, item: Scalar) -> Result<(), Fail> {
    let n = source.value(count)?;
    // A negative count reads as none; the next values then fail to fit.
    source.skip(item, if n > 0.0 { n as usize } else { 0 })
}

/// Reads the payload of every element in order, giving vertices and faces
/// to `on_vertex` and `on_face` (the index list: count then indices).
struct Reader<'a, S> {
    source: S,
    path: &'a Path,
    format: Format,
}

impl<S: Source> Reader<'_, S> {
    fn skip_element(&mut self, element: &Element) -> Result<(), SceneError> {
        for index in 0..element.count {
            let at = At {
                path: self.path,
                format: self.format,
                element,
                index,
            };
            for property in &element.properties {
                let result = match property.ty {
                    PropertyType::Scalar(ty) => self.source.skip(ty, 1),
                    PropertyType::List { count, item } => skip_list(&mut self.source, count, item),
                };
                result.map_err(|f| at.fail(f, property, self.source.line()))?;
            }
        }
        Ok(())
    }

    fn vertices(
        &mut self,
        element: &Element,
        layout: &VertexLayout,
        mut on_vertex: impl FnMut(&[f64; SLOTS], &At<'_>, Option<usize>) -> Result<(), SceneError>,
    ) -> Result<(), SceneError> {
        let mut values = [0.0; SLOTS];
        for index in 0..element.count {
            let at = At {
                path: self.path,
                format: self.format,
                element,
                index,
            };
            layout.read(&mut self.source, &at, &mut values)?;
            on_vertex(&values, &at, self.source.line())?;
        }
        Ok(())
    }

    /// Reads the faces, fanning each into `triangles`; `vertices` is the
    /// number of vertices.
    fn faces(
        &mut self,
        element: &Element,
        list: usize,
        vertices: usize,
        triangles: &mut Vec<[u32; 3]>,
    ) -> Result<(), SceneError> {
        for index in 0..element.count {
            let at = At {
                path: self.path,
                format: self.format,
                element,
                index,
            };
            for (p, property) in element.properties.iter().enumerate() {
                let fail = |f: Fail, source: &S| at.fail(f, property, source.line());
                match property.ty {
                    PropertyType::Scalar(ty) => self.source.skip(ty, 1).map_err(|f| fail(f, &self.source))?,
                    PropertyType::List { count, item } if p != list => {
                        skip_list(&mut self.source, count, item).map_err(|f| fail(f, &self.source))?;
                    }
                    PropertyType::List { count, item } => {
                        let n = self.source.value(count).map_err(|f| fail(f, &self.source))?;
                        if n < 3.0 {
                            return Err(at.error(
                                self.source.line(),
                                format!("a face needs at least 3 vertices, this one has {n}"),
                            ));
                        }
                        let (mut first, mut previous) = (0u32, 0u32);
                        for k in 0..n as usize {
                            let raw = self.source.value(item).map_err(|f| fail(f, &self.source))?;
                            if !(raw >= 0.0 && raw < vertices as f64) {
                                return Err(at.error(
                                    self.source.line(),
                                    format!(
                                        "vertex index {raw} is out of range: the file has {vertices} vertices, \
                                         indices 0 to {}",
                                        vertices as i64 - 1
                                    ),
                                ));
                            }
                            let v = raw as u32;
                            match k {
                                0 => first = v,
                                1 => {}
                                _ => triangles.push([first, previous, v]),
                            }
                            previous = v;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// Capacity to reserve for `count` elements of at least `min_bytes` each in
/// a file of `size` bytes.
fn capacity(count: usize, min_bytes: usize, size: Option<u64>) -> usize {
    let most = size.map_or(1 << 16, |s| (s / min_bytes.max(1) as u64).saturating_add(1));
    count.min(usize::try_from(most).unwrap_or(usize::MAX))
}

/// A reader of `header`'s payload in the file's encoding, given to `f`.
macro_rules! with_source {
    ($reader:expr, $header:expr, $path:expr, |$r:ident| $body:expr) => {
        match $header.format {
            Format::Ascii => {
                let mut $r = Reader {
                    source: Ascii {
                        reader: $reader,
                        text: Vec::new(),
                        pos: 0,
                        line: $header.lines,
                    },
                    path: $path,
                    format: $header.format,
                };
                $body
            }
            Format::Binary { big_endian } => {
                let mut $r = Reader {
                    source: Binary {
                        reader: $reader,
                        big_endian,
                    },
                    path: $path,
                    format: $header.format,
                };
                $body
            }
        }
    };
}

/// The vertex element and its index in the header.
fn vertex_element<'h>(header: &'h Header, path: &Path) -> Result<(usize, &'h Element), SceneError> {
    let mut found = header.elements.iter().enumerate().filter(|(_, e)| e.name == "vertex");
    let Some(first) = found.next() else {
        return Err(SceneError::new(path, "the header declares no `element vertex`"));
    };
    if let Some((_, second)) = found.next() {
        return Err(SceneError::at(
            path,
            second.line,
            None,
            format!("a second `element vertex` (the first is on line {})", first.1.line),
        ));
    }
    Ok(first)
}

/// Parses a PLY mesh from `reader` (`size`: the file's size, if known).
fn parse_mesh<R: BufRead>(
    mut reader: R,
    path: &Path,
    size: Option<u64>,
) -> Result<(MeshData, Vec<SceneError>), SceneError> {
    let header = read_header(&mut reader, path)?;
    let mut warnings = Vec::new();
    let (vertex_index, vertex) = vertex_element(&header, path)?;
    let layout = VertexLayout::new(vertex, path, false, &mut warnings)?;
    let mut faces: Option<(&Element, usize)> = None;
    for e in &header.elements {
        if e.name != "face" {
            continue;
        }
        if let Some((first, _)) = faces {
            return Err(SceneError::at(
                path,
                e.line,
                None,
                format!("a second `element face` (the first is on line {})", first.line),
            ));
        }
        let list = ["vertex_indices", "vertex_index"]
            .iter()
            .find_map(|n| e.property(n))
            .ok_or_else(|| {
                SceneError::at(
                    path,
                    e.line,
                    None,
                    "element `face` has no list `vertex_indices` (or `vertex_index`)",
                )
            })?;
        match e.properties[list].ty {
            PropertyType::List { item, .. } if item.is_integer() => {}
            PropertyType::List { item, .. } => {
                return Err(SceneError::at(
                    path,
                    e.line,
                    None,
                    format!(
                        "property `{}` of element `face` must be a list of integers, not of {}",
                        e.properties[list].name,
                        item.name()
                    ),
                ))
            }
            PropertyType::Scalar(_) => {
                return Err(SceneError::at(
                    path,
                    e.line,
                    None,
                    format!(
                        "property `{}` of element `face` must be a list",
                        e.properties[list].name
                    ),
                ))
            }
        }
        faces = Some((e, list));
    }
    let Some((face, list)) = faces.filter(|(e, _)| e.count > 0) else {
        return Err(SceneError::new(
            path,
            format!(
                "no faces: the file has {} vertices but {}; read it as a point cloud instead",
                vertex.count,
                if faces.is_some() {
                    "`element face 0`"
                } else {
                    "no `element face`"
                }
            ),
        ));
    };

    let n = capacity(vertex.count, 3, size);
    let mut mesh = MeshData {
        positions: Vec::with_capacity(n),
        normals: Vec::with_capacity(if layout.normals { n } else { 0 }),
        uvs: Vec::with_capacity(if layout.uvs { n } else { 0 }),
        colors: Vec::with_capacity(if layout.colors { n } else { 0 }),
        triangles: Vec::with_capacity(capacity(face.count, 4, size)),
        ..MeshData::default()
    };
    with_source!(reader, header, path, |r| {
        for (i, element) in header.elements.iter().enumerate() {
            if i == vertex_index {
                r.vertices(element, &layout, |values, at, line| {
                    mesh.positions
                        .push(layout.get(values, [Slot::X, Slot::Y, Slot::Z], at, line)?);
                    if layout.normals {
                        mesh.normals
                            .push(layout.get(values, [Slot::Nx, Slot::Ny, Slot::Nz], at, line)?);
                    }
                    if layout.uvs {
                        mesh.uvs.push(layout.get(values, [Slot::U, Slot::V], at, line)?);
                    }
                    if layout.colors {
                        mesh.colors.push(layout.color(values, at, line)?);
                    }
                    Ok(())
                })?;
            } else if std::ptr::eq(element, face) {
                r.faces(element, list, vertex.count, &mut mesh.triangles)?;
            } else {
                r.skip_element(element)?;
            }
        }
    });
    Ok((mesh, warnings))
}

/// Parses the vertices of a PLY file from `reader` as points.
fn parse_points<R: BufRead>(
    mut reader: R,
    path: &Path,
    size: Option<u64>,
) -> Result<(PlyPoints, Vec<SceneError>), SceneError> {
    let header = read_header(&mut reader, path)?;
    let mut warnings = Vec::new();
    let (vertex_index, vertex) = vertex_element(&header, path)?;
    if vertex.count == 0 {
        return Err(SceneError::at(
            path,
            vertex.line,
            None,
            "`element vertex 0`: the file has no points",
        ));
    }
    let layout = VertexLayout::new(vertex, path, true, &mut warnings)?;
    let n = capacity(vertex.count, 3, size);
    let mut points = PlyPoints {
        centers: Vec::with_capacity(n),
        radii: Vec::with_capacity(if layout.radius { n } else { 0 }),
        colors: Vec::with_capacity(if layout.colors { n } else { 0 }),
    };
    with_source!(reader, header, path, |r| {
        // Only the elements up to the vertices need reading.
        for element in &header.elements[..vertex_index] {
            r.skip_element(element)?;
        }
        r.vertices(vertex, &layout, |values, at, line| {
            points
                .centers
                .push(layout.get(values, [Slot::X, Slot::Y, Slot::Z], at, line)?);
            if layout.radius {
                let [radius] = layout.get(values, [Slot::Radius], at, line)?;
                if radius < 0.0 {
                    return Err(at.error(line, format!("radius {radius} is negative: expected a radius ≥ 0")));
                }
                points.radii.push(radius);
            }
            if layout.colors {
                points.colors.push(layout.color(values, at, line)?);
            }
            Ok(())
        })?;
    });
    Ok((points, warnings))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A value to write in a test file.
    #[derive(Clone, Copy)]
    enum V {
        I8(i8),
        U8(u8),
        I16(i16),
        U16(u16),
        I32(i32),
        U32(u32),
        F32(f32),
        F64(f64),
    }

    impl V {
        fn text(self) -> String {
            match self {
                V::I8(x) => x.to_string(),
                V::U8(x) => x.to_string(),
                V::I16(x) => x.to_string(),
                V::U16(x) => x.to_string(),
                V::I32(x) => x.to_string(),
                V::U32(x) => x.to_string(),
                V::F32(x) => x.to_string(),
                V::F64(x) => x.to_string(),
            }
        }

        fn bytes(self, big: bool) -> Vec<u8> {
            macro_rules! b {
                ($x:expr) => {
                    if big {
                        $x.to_be_bytes().to_vec()
                    } else {
                        $x.to_le_bytes().to_vec()
                    }
                };
            }
            match self {
                V::I8(x) => b!(x),
                V::U8(x) => b!(x),
                V::I16(x) => b!(x),
                V::U16(x) => b!(x),
                V::I32(x) => b!(x),
                V::U32(x) => b!(x),
                V::F32(x) => b!(x),
                V::F64(x) => b!(x),
            }
        }
    }

    const FORMATS: [&str; 3] = ["ascii", "binary_little_endian", "binary_big_endian"];

    /// A PLY file: `header` between the format line and `end_header`,
    /// then `rows` (one element each) in `format`.
    fn encode(format: &str, header: &str, rows: &[Vec<V>]) -> Vec<u8> {
        let mut out = format!("ply\nformat {format} 1.0\n{header}end_header\n").into_bytes();
        for row in rows {
            for (i, v) in row.iter().enumerate() {
                match format {
                    "ascii" => {
                        if i > 0 {
                            out.push(b' ');
                        }
                        out.extend(v.text().as_bytes());
                    }
                    "binary_little_endian" => out.extend(v.bytes(false)),
                    _ => out.extend(v.bytes(true)),
                }
            }
            if format == "ascii" {
                out.push(b'\n');
            }
        }
        out
    }

    fn mesh(bytes: &[u8]) -> Result<MeshData, SceneError> {
        parse_mesh(bytes, Path::new("t.ply"), None).map(|(m, _)| m)
    }

    fn points(bytes: &[u8]) -> Result<PlyPoints, SceneError> {
        parse_points(bytes, Path::new("t.ply"), None).map(|(p, _)| p)
    }

    const TETRA_HEADER: &str = "comment a tetrahedron with everything\n\
        obj_info made by hand\n\
        element vertex 4\n\
        property float x\nproperty float32 y\nproperty double z\n\
        property short junk\n\
        property uchar red\nproperty uint8 green\nproperty uchar blue\n\
        property float nx\nproperty float ny\nproperty float nz\n\
        property float s\nproperty float t\n\
        element edge 2\n\
        property int vertex1\nproperty int vertex2\nproperty list uchar float weights\n\
        element face 4\n\
        property uchar flags\n\
        property list uchar uint vertex_indices\n\
        property list int float texcoord\n\
        element material 1\n\
        property list ushort uchar name\n";

    fn tetra_rows() -> Vec<Vec<V>> {
        use V::*;
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let mut rows = Vec::new();
        for (i, p) in p.iter().enumerate() {
            let k = i as f32;
            rows.push(vec![
                F32(p[0] as f32),
                F32(p[1] as f32),
                F64(p[2]),
                I16(-7 * i as i16),
                U8(255),
                U8(51 * i as u8),
                U8(0),
                F32(0.5 * k),
                F32(-0.25),
                F32(1.0),
                F32(0.125 * k),
                F32(1.0 - 0.125 * k),
            ]);
        }
        rows.push(vec![I32(0), I32(1), U8(2), F32(0.5), F32(0.25)]);
        rows.push(vec![I32(2), I32(3), U8(0)]);
        for (f, tri) in [[0u32, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]].iter().enumerate() {
            let mut row = vec![U8(f as u8), U8(3), U32(tri[0]), U32(tri[1]), U32(tri[2])];
            if f == 1 {
                row.extend([I32(6), F32(0.0), F32(0.0), F32(1.0), F32(0.0), F32(0.0), F32(1.0)]);
            } else {
                row.push(I32(0));
            }
            rows.push(row);
        }
        rows.push(vec![U16(3), U8(b'a'), U8(b'b'), U8(b'c')]);
        rows
    }

    #[test]
    fn ascii_and_binary_tetrahedra_are_identical() {
        let rows = tetra_rows();
        let meshes: Vec<MeshData> = FORMATS
            .iter()
            .map(|f| mesh(&encode(f, TETRA_HEADER, &rows)).unwrap_or_else(|e| panic!("{f}: {e}")))
            .collect();
        let m = &meshes[0];
        assert_eq!(
            m.positions,
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        );
        assert_eq!(m.triangles, vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]);
        assert_eq!(m.normals[2], [1.0, -0.25, 1.0]);
        assert_eq!(m.uvs[3], [0.375, 0.625]);
        assert_eq!(m.colors[1], [1.0, 0.2, 0.0]);
        assert!(m.materials.is_empty() && m.triangle_materials.is_empty());
        assert_eq!(meshes[0], meshes[1]);
        assert_eq!(meshes[0], meshes[2]);
    }

    #[test]
    fn faces_are_fanned_like_obj() {
        let header = "element vertex 5\nproperty float x\nproperty float y\nproperty float z\n\
                      element face 3\nproperty list uchar int vertex_index\n";
        let mut rows: Vec<Vec<V>> = (0..5)
            .map(|i| vec![V::F32(i as f32), V::F32(0.0), V::F32(0.0)])
            .collect();
        rows.push(vec![V::U8(3), V::I32(0), V::I32(1), V::I32(2)]);
        rows.push(vec![V::U8(4), V::I32(0), V::I32(1), V::I32(2), V::I32(3)]);
        rows.push(vec![V::U8(5), V::I32(4), V::I32(3), V::I32(2), V::I32(1), V::I32(0)]);
        for f in FORMATS {
            let m = mesh(&encode(f, header, &rows)).unwrap();
            assert_eq!(
                m.triangles,
                vec![[0, 1, 2], [0, 1, 2], [0, 2, 3], [4, 3, 2], [4, 2, 1], [4, 1, 0]],
                "{f}"
            );
            assert!(m.normals.is_empty() && m.uvs.is_empty() && m.colors.is_empty());
        }
    }

    #[test]
    fn truncated_binary_names_the_element() {
        let rows = tetra_rows();
        let whole = encode("binary_little_endian", TETRA_HEADER, &rows);
        let header_len = whole.len() - rows.iter().flatten().map(|v| v.bytes(false).len()).sum::<usize>();
        // Vertices are 41 bytes: cut in vertex 2's z.
        let e = mesh(&whole[..header_len + 2 * 41 + 10]).unwrap_err();
        assert_eq!(e.line, None);
        assert_eq!(
            e.message,
            "vertex 2 of 4: the file ends early, in property `z` (binary little-endian, 41 bytes per vertex)"
        );
        // Cut in the last face.
        let e = mesh(&whole[..whole.len() - 12]).unwrap_err();
        assert!(e.message.starts_with("face 3 of 4: the file ends early"), "{e}");
        assert!(e.message.contains("(binary little-endian)"), "{e}");
        // Cut in the material after the faces: still an error.
        let e = mesh(&whole[..whole.len() - 1]).unwrap_err();
        assert!(e.message.starts_with("material 0 of 1: the file ends early"), "{e}");
        let big = encode("binary_big_endian", TETRA_HEADER, &rows);
        let e = mesh(&big[..header_len + 5]).unwrap_err();
        assert!(
            e.message.contains("vertex 0 of 4") && e.message.contains("binary big-endian"),
            "{e}"
        );
        // ASCII: the last line read.
        let ascii = encode("ascii", TETRA_HEADER, &rows);
        let text = String::from_utf8(ascii).unwrap();
        let cut = text.rfind("3 1 2 3").unwrap();
        let e = mesh(&text.as_bytes()[..cut + 4]).unwrap_err();
        assert_eq!(e.line, Some(38));
        assert!(e.message.starts_with("face 3 of 4: the file ends early"), "{e}");
    }

    const XYZ: &str = "property float x\nproperty float y\nproperty float z\n";

    fn tri(extra_header: &str, faces: &str) -> Vec<u8> {
        format!("ply\nformat ascii 1.0\nelement vertex 3\n{XYZ}{extra_header}end_header\n0 0 0\n1 0 0\n0 1 0\n{faces}")
            .into_bytes()
    }

    const FACE: &str = "element face 1\nproperty list uchar int vertex_indices\n";

    #[test]
    fn errors_in_the_data() {
        let e = mesh(&tri(FACE, "3 0 1 3\n")).unwrap_err();
        assert_eq!(e.line, Some(13));
        assert_eq!(
            e.message,
            "face 0 of 1: vertex index 3 is out of range: the file has 3 vertices, indices 0 to 2"
        );
        let e = mesh(&tri(FACE, "3 0 -1 2\n")).unwrap_err();
        assert!(e.message.contains("vertex index -1 is out of range"), "{e}");
        let e = mesh(&tri(FACE, "2 0 1\n")).unwrap_err();
        assert_eq!(
            e.message,
            "face 0 of 1: a face needs at least 3 vertices, this one has 2"
        );
        let e = mesh(&tri(FACE, "3 0 1 x\n")).unwrap_err();
        assert_eq!((e.line, e.column), (Some(13), Some(7)));
        assert_eq!(
            e.message,
            "face 0 of 1: property `vertex_indices`: `x` is not a number of type int"
        );

        let bytes =
            format!("ply\nformat ascii 1.0\nelement vertex 2\n{XYZ}{FACE}end_header\n0 0 0\n1 nan 0\n3 0 1 1\n");
        let e = mesh(bytes.as_bytes()).unwrap_err();
        assert_eq!(e.line, Some(11));
        assert_eq!(e.message, "vertex 1 of 2: y is NaN: expected a finite number");
        let bytes = format!("ply\nformat ascii 1.0\nelement vertex 2\n{XYZ}{FACE}end_header\n0 0 0\n1 0.5.0 0\n");
        let e = mesh(bytes.as_bytes()).unwrap_err();
        assert_eq!((e.line, e.column), (Some(11), Some(3)));
        assert!(e.message.contains("`0.5.0` is not a number of type float"), "{e}");

        let e = mesh(&tri("element face 0\nproperty list uchar int vertex_indices\n", "")).unwrap_err();
        assert!(
            e.message
                .starts_with("no faces: the file has 3 vertices but `element face 0`"),
            "{e}"
        );
        let e = mesh(&tri("", "")).unwrap_err();
        assert!(e.message.contains("no `element face`"), "{e}");
    }

    #[test]
    fn errors_in_the_header() {
        let cases: &[(&str, Option<usize>, &str)] = &[
            ("", None, "the file is empty"),
            ("plx\n", Some(1), "this is not a PLY file"),
            (
                "ply\nformat ascii 1.0\nelement vertex 1\n",
                Some(4),
                "without `end_header`",
            ),
            (
                "ply\nformat text 1.0\nend_header\n",
                Some(2),
                "unknown PLY format `text`",
            ),
            ("ply\nformat ascii 2.0\nend_header\n", Some(2), "PLY version `2.0`"),
            ("ply\nelement vertex 1\nend_header\n", Some(3), "no `format` line"),
            (
                "ply\nformat ascii 1.0\nproperty float x\n",
                Some(3),
                "a `property` before any `element`",
            ),
            (
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty flot x\n",
                Some(4),
                "unknown property type `flot`",
            ),
            (
                "ply\nformat ascii 1.0\nelement vertex -1\n",
                Some(3),
                "`-1` is not a count",
            ),
            (
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty list float int x\n",
                Some(4),
                "count type must be an integer",
            ),
            (
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty float\n",
                Some(4),
                "expected `property TYPE NAME`",
            ),
            (
                "ply\nformat ascii 1.0\nvertex 1\n",
                Some(3),
                "unknown header line `vertex`",
            ),
            (
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n",
                Some(3),
                "element `vertex` has no scalar property `z`: x, y and z are needed",
            ),
            (
                "ply\nformat ascii 1.0\nelement face 1\nend_header\n",
                None,
                "no `element vertex`",
            ),
            (
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
                 element face 1\nproperty list uchar float vertex_indices\nend_header\n",
                Some(7),
                "must be a list of integers, not of float",
            ),
            (
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
                 element face 1\nproperty int flags\nend_header\n",
                Some(7),
                "element `face` has no list `vertex_indices`",
            ),
        ];
        for &(text, line, message) in cases {
            let e = mesh(text.as_bytes()).unwrap_err();
            assert_eq!(e.line, line, "{text:?}: {e}");
            assert!(e.message.contains(message), "{text:?}: {e}");
        }
        // A binary file that is not PLY is not read as one long header.
        let mut junk = b"ply\n".to_vec();
        junk.resize(3 << 20, b'x');
        let e = mesh(&junk).unwrap_err();
        assert_eq!(e.line, Some(2));
        assert!(e.message.contains("no `end_header` in the first 1048576 bytes"), "{e}");
    }

    #[test]
    fn crlf_header_and_binary_payload() {
        let header = format!(
            "element vertex 3\r\n{}{}",
            XYZ.replace('\n', "\r\n"),
            FACE.replace('\n', "\r\n")
        );
        let mut rows: Vec<Vec<V>> = (0..3)
            .map(|i| vec![V::F32(i as f32), V::F32(1.0), V::F32(2.0)])
            .collect();
        rows.push(vec![V::U8(3), V::I32(0), V::I32(1), V::I32(2)]);
        // 13 = '\r' as the first payload byte must stay data.
        rows[0][0] = V::F32(f32::from_le_bytes([13, 10, 0, 0]));
        let mut bytes = encode("binary_little_endian", &header, &rows);
        let at = bytes.windows(11).position(|w| w == b"end_header\n").unwrap();
        bytes.insert(at + 10, b'\r');
        let m = mesh(&bytes).unwrap();
        assert_eq!(m.positions[0][0], f32::from_le_bytes([13, 10, 0, 0]));
        assert_eq!(m.positions[2], [2.0, 1.0, 2.0]);
    }

    #[test]
    fn unusual_types_and_partial_attributes() {
        let header = "element vertex 3\nproperty int8 x\nproperty uint16 y\nproperty uint z\nproperty float nx\n\
                      property ushort red\nproperty ushort green\nproperty ushort blue\n\
                      element face 1\nproperty list int short vertex_indices\n";
        let mut rows: Vec<Vec<V>> = (0..3)
            .map(|i| {
                vec![
                    V::I8(-(i as i8)),
                    V::U16(i as u16),
                    V::U32(7),
                    V::F32(1.0),
                    V::U16(65535),
                    V::U16(0),
                    V::U16(13107),
                ]
            })
            .collect();
        rows.push(vec![V::I32(3), V::I16(2), V::I16(1), V::I16(0)]);
        for f in FORMATS {
            let (m, w) = parse_mesh(encode(f, header, &rows).as_slice(), Path::new("t.ply"), None).unwrap();
            assert_eq!(m.positions[2], [-2.0, 2.0, 7.0]);
            assert_eq!(m.colors[0], [1.0, 0.0, 0.2]);
            assert!(m.normals.is_empty());
            assert_eq!(w.len(), 1);
            assert!(w[0].message.contains("only some of nx ny nz"), "{}", w[0]);
            assert_eq!(m.triangles, vec![[2, 1, 0]]);
        }
    }

    #[test]
    fn points_with_radius_and_colour() {
        let header = "element camera 1\nproperty float focal\nproperty list uchar int junk\n\
                      element vertex 2\nproperty double x\nproperty double y\nproperty double z\n\
                      property float radius\nproperty float red\nproperty float green\nproperty float blue\n\
                      element face 1\nproperty list uchar int vertex_indices\n";
        let mut rows = vec![vec![V::F32(35.0), V::U8(2), V::I32(1), V::I32(2)]];
        rows.push(vec![
            V::F64(1.0),
            V::F64(2.0),
            V::F64(3.0),
            V::F32(0.5),
            V::F32(0.25),
            V::F32(2.0),
            V::F32(0.0),
        ]);
        rows.push(vec![
            V::F64(-1.0),
            V::F64(0.0),
            V::F64(0.0),
            V::F32(0.0),
            V::F32(1.0),
            V::F32(1.0),
            V::F32(1.0),
        ]);
        rows.push(vec![V::U8(2), V::I32(0), V::I32(1)]);
        for f in FORMATS {
            let p = points(&encode(f, header, &rows)).unwrap_or_else(|e| panic!("{f}: {e}"));
            assert_eq!(p.centers, vec![[1.0, 2.0, 3.0], [-1.0, 0.0, 0.0]]);
            assert_eq!(p.radii, vec![0.5, 0.0]);
            assert_eq!(p.colors, vec![[0.25, 1.0, 0.0], [1.0; 3]]);
        }
        let mut bad = rows.clone();
        bad[2][3] = V::F32(-0.5);
        for f in FORMATS {
            let e = points(&encode(f, header, &bad)).unwrap_err();
            assert!(
                e.message.starts_with("vertex 1 of 2: radius -0.5 is negative"),
                "{f}: {e}"
            );
            assert_eq!(e.line, (f == "ascii").then_some(19));
        }
        // Without radius or colour: empty lists; faces are not needed.
        let p = points(&tri("", "")).unwrap();
        assert_eq!(p.centers.len(), 3);
        assert!(p.radii.is_empty() && p.colors.is_empty());
        let e = points(b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nend_header\n").unwrap_err();
        assert!(e.message.contains("no points"), "{e}");
    }

    #[test]
    fn shipped_tetrahedra_are_identical() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/meshes");
        let meshes: Vec<MeshData> = ["tetra_ascii.ply", "tetra_le.ply", "tetra_be.ply"]
            .iter()
            .map(|n| read_ply(&dir.join(n)).unwrap_or_else(|e| panic!("{e}")))
            .collect();
        assert_eq!(meshes[0].positions.len(), 4);
        assert_eq!(meshes[0].triangles.len(), 4);
        assert_eq!(meshes[0].colors.len(), 4);
        assert_eq!(meshes[0], meshes[1]);
        assert_eq!(meshes[0], meshes[2]);
        let p = read_ply_points(&dir.join("tetra_le.ply")).unwrap();
        assert_eq!(p.centers, meshes[0].positions);
    }

    /// Loads generated 1M-triangle PLY files and prints the times; run with
    /// `cargo test -p raycaster --lib formats::ply -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn big_ply_load_time() {
        let n = 708u32;
        let header = format!(
            "element vertex {}\n{XYZ}element face {}\nproperty list uchar int vertex_indices\n",
            n * n,
            2 * (n - 1) * (n - 1)
        );
        let mut rows = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let (x, y) = (i as f32 / n as f32, j as f32 / n as f32);
                rows.push(vec![V::F32(x), V::F32(y), V::F32((x * 7.0).sin() * (y * 5.0).cos())]);
            }
        }
        for j in 0..n - 1 {
            for i in 0..n - 1 {
                let a = (j * n + i) as i32;
                let n = n as i32;
                rows.push(vec![V::U8(3), V::I32(a), V::I32(a + 1), V::I32(a + n + 1)]);
                rows.push(vec![V::U8(3), V::I32(a), V::I32(a + n + 1), V::I32(a + n)]);
            }
        }
        let dir = tempfile::tempdir().unwrap();
        for f in FORMATS {
            let path = dir.path().join(format!("{f}.ply"));
            std::fs::write(&path, encode(f, &header, &rows)).unwrap();
            let bytes = std::fs::metadata(&path).unwrap().len() as f64;
            let mut best = f64::INFINITY;
            let mut m = MeshData::default();
            for _ in 0..3 {
                let start = std::time::Instant::now();
                m = read_ply(&path).unwrap();
                best = best.min(start.elapsed().as_secs_f64());
            }
            eprintln!(
                "{f}: {} vertices, {} triangles, {:.1} MB: {:.1} ms, {:.0} MB/s",
                m.positions.len(),
                m.triangles.len(),
                bytes / 1e6,
                best * 1e3,
                bytes / 1e6 / best
            );
        }
    }

    #[test]
    fn read_ply_reports_a_missing_file() {
        let e = read_ply(Path::new("/nonexistent/x.ply")).unwrap_err();
        assert!(e.message.starts_with("cannot read the PLY file"), "{e}");
    }
}
