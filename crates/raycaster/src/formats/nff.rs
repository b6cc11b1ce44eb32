//! Reader for Eric Haines' NFF (Neutral File Format), the format of the
//! Standard Procedural Databases (SPD) benchmark scenes.
//!
//! [`parse_nff`] turns NFF text into a [`SceneDescription`]; nothing after
//! that knows the scene came from NFF. The file is read as one stream of
//! whitespace-separated tokens (the SPD writer puts a whole `c` on one line,
//! the spec spreads it over three), each token remembering its 1-based line
//! for error messages; `#` starts a comment to the end of the line. The
//! directives may come in any order (the SPD programs write `b` before `v`).
//!
//! NFF leaves much to the renderer. The choices made here:
//!
//! - **Camera.** `from`, `at` and `up` become `eye`, `look_at` and `up` as
//!   they are (the SPD's `up` is rarely perpendicular to the view; the camera
//!   builds its own basis). NFF's `angle` spans the *centres* of the top and
//!   bottom pixel rows, our [`CameraDesc::fov`] spans the image *edges*, so
//!   `fov = 2·atan(tan(angle/2) / (1 − 1/height))` (see
//!   `edge_fov_from_nff_angle`); with 512 rows, 45° becomes about 45.07°.
//!   `hither` (the near plane of z-buffer renderers) is read and ignored: a
//!   ray tracer sees everything in front of the eye. `resolution` is the
//!   image size. A file must have exactly one `v`.
//! - **Colours.** NFF colours are display values: the SPD's renderers put
//!   shaded values straight into the frame buffer, and POV-Ray renders the
//!   SPD's POV-Ray files that way. So `b`, `f` and `l` colours are decoded
//!   from sRGB to linear (see [`display_to_linear`]); the PNG output encodes
//!   them back, so the background keeps exactly its NFF value.
//! - **Background.** `b`, black when absent.
//! - **Lights.** Each `l` is a point light, white unless it carries a colour.
//!   NFF deliberately leaves intensity open; the SPD readme suggests giving
//!   each of N lights, and the ambient term, the relative intensity
//!   sqrt(N)/(2N) (see `spd_light_intensity`), so that is every light's
//!   intensity and every channel of `render.ambient`.
//! - **Materials.** Each `f r g b Kd Ks Shine T ior` becomes a new material
//!   named `nff_f1`, `nff_f2`, … (in file order) that applies to every later
//!   primitive; primitives before the first `f` get the default material.
//!   NFF has no ambient coefficient, yet the SPD asks for an ambient term on
//!   every surface, so `ambient = Kd`, like `diffuse`. `Ks` is both the
//!   Phong highlight weight (with a white highlight) and, as in the SPD, the
//!   mirror weight `reflect`. `T` is `transmit`. Many SPD files write
//!   `ior 0` on opaque materials (teapot, gears, tetra, …), so an `ior ≤ 0`
//!   is read as 1 when `T = 0` and refused only when `T > 0`.
//! - **Rendering.** Shadows on, `max_depth = 5` (the SPD's recommended
//!   depth, the eye ray being depth 1), one sample per pixel.
//! - **Objects.** Every primitive is its own object, in file order, so its
//!   index is its id in the AOVs. `s` is a sphere; a negative radius (NFF's
//!   "only the inside is visible", used by no SPD scene) is drawn as an
//!   ordinary sphere of radius |r|. `c` is an open (uncapped) cylinder when
//!   its radii are equal and an open cone otherwise, again with |radius|.
//!   `p` is a triangle (3 vertices) or polygon (more, concave allowed), `pp`
//!   the same with per-vertex shading normals.
//! - **Sphere runs.** Many spheres in a row with one opaque material (a
//!   particle cloud, the SPD's `balls`) are read into one
//!   [`ShapeDesc::SphereList`] instead of an object each: 16 bytes a sphere
//!   when the file's numbers allow that exactly (see [`SphereStore`]), with
//!   no per-sphere description, material name or line. Each of its spheres
//!   still counts as one object, so the AOV ids are the same. Short runs
//!   (under 16) and spheres of a transparent material stay `sphere`
//!   objects (their shadow rays then multiply the transmittances in the
//!   same order as before).
//! - **Sidedness.** NFF polygons are one-sided, yet SPD scenes such as the
//!   teapot need both sides drawn and their `pp` normals disagree with the
//!   winding; facing and double-sided shading are the renderer's job, so
//!   this reader keeps vertices and normals exactly as written.
//!
//! Degenerate geometry that needs arithmetic to detect (collinear polygon
//! vertices, say) is left to the scene builder; this reader refuses only
//! what is wrong token by token: malformed or non-finite numbers (NaN and
//! infinity are refused), wrong counts, zero radii, zero normals, and so on.
//! It reads the 1.3 MB SPD files in one pass over `&str` slices, without an
//! allocation per token.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use crate::error::SceneError;
use crate::math::Vec3;
use crate::scene::description::{
    CameraDesc, ImageDesc, LightDesc, MaterialDesc, ObjectDesc, RenderDesc, SceneDescription, ShapeDesc, VertexData, V3,
};
use crate::shapes::{Sphere, SphereStore};

/// The keywords that may start an NFF entity, for error messages.
const KEYWORDS: &str = "v, b, l, f, c, s, p, pp";

/// Ray depth the SPD benchmark procedure asks for (the eye ray is depth 1).
const SPD_MAX_DEPTH: u32 = 5;

/// Names for the three components of a point and of a colour.
const AXES: [&str; 3] = ["x", "y", "z"];
const CHANNELS: [&str; 3] = ["red", "green", "blue"];

/// Reads an NFF scene from `source`, the text of the file `file` (named in
/// errors only; nothing is read from disk).
///
/// Every primitive becomes one [`ObjectDesc`] in file order, with the
/// material of the `f` before it (`nff_f1`, `nff_f2`, …, or `None` before
/// the first `f`) and no transform, except that a run of spheres becomes
/// one [`ShapeDesc::SphereList`] (each of its spheres one object). See the [module documentation](self)
/// for how NFF's camera, lights and materials are mapped.
///
/// # Errors
///
/// A [`SceneError`] carrying the line of the offending token (for a file
/// that ends too soon, the line of its last token) when a keyword is
/// unknown, a number is malformed or not finite, an entity has too few or
/// too many numbers, a value is out of range (zero radius, zero normal,
/// fewer than 3 vertices, `angle` outside (0°, 180°), a resolution that is
/// not a positive whole number, …), or the file has no `v` view or two.
/// Never panics, whatever the input.
pub fn parse_nff(source: &str, file: &Path) -> Result<SceneDescription, SceneError> {
    parse_nff_with_lines(source, file).map(|(d, _)| d)
}

/// [`parse_nff`], also returning the line on which each object (primitive)
/// starts, so that errors found later, when the scene is built (collinear
/// or non-planar polygons), can still name their line.
pub fn parse_nff_with_lines(source: &str, file: &Path) -> Result<(SceneDescription, Vec<usize>), SceneError> {
    let source = source.strip_prefix('\u{feff}').unwrap_or(source);
    let mut p = Parser {
        tokens: Tokens::new(source),
        file,
    };

    let mut view: Option<(View, usize)> = None;
    let mut background = [0.0; 3];
    let mut lights: Vec<(V3, V3)> = Vec::new();
    let mut materials = BTreeMap::new();
    let mut material: Option<String> = None;
    // Whether the current material is opaque (spheres then go to runs).
    let mut opaque = true;
    let mut run = SphereRun::default();
    let mut objects = Vec::new();
    let mut object_lines = Vec::new();
    let mut previous: Option<Ctx> = None;

    while let Some(tok) = p.tokens.next() {
        let Some(keyword) = keyword(tok.text) else {
            return Err(p.not_a_keyword(tok, previous));
        };
        let mut ctx = Ctx {
            keyword,
            line: tok.line,
            vertices: None,
        };
        let shape = match keyword {
            "v" => {
                if let Some((_, first)) = view {
                    return Err(p.error(
                        tok.line,
                        format!("a second `v` view (the first is on line {first}): an NFF file has one camera"),
                    ));
                }
                view = Some((p.view(ctx)?, tok.line));
                None
            }
            "b" => {
                background = p.colour(ctx, format_args!("the background colour"))?;
                None
            }
            "l" => {
                let position = p.vec3(ctx, format_args!("the light position"))?;
                let colour = match p.tokens.peek() {
                    Some(next) if next.text.parse::<f64>().is_ok() => {
                        p.colour(ctx, format_args!("the light colour"))?
                    }
                    _ => [1.0; 3],
                };
                lights.push((position, colour));
                None
            }
            "f" => {
                run.flush(&mut objects, &mut object_lines, &material);
                let name = format!("nff_f{}", materials.len() + 1);
                let fill = p.fill(ctx)?;
                opaque = fill.transmit == 0.0;
                materials.insert(name.clone(), fill);
                material = Some(name);
                None
            }
            "c" => Some(p.cylinder_or_cone(ctx)?),
            "s" if opaque => {
                match p.tokens.sphere_decimals() {
                    Some(d) => {
                        run.push_decimal(d, ctx.line);
                        // The lines after it, while they are spheres too.
                        while let Some((d, line)) = p.tokens.next_sphere_line() {
                            run.push_decimal(d, line);
                        }
                    }
                    None => {
                        let (center, radius) = p.sphere_values(ctx)?;
                        run.push(center, radius, ctx.line);
                    }
                }
                None
            }
            "s" => Some(p.sphere(ctx)?),
            _ => {
                // "p" or "pp".
                let with_normals = keyword == "pp";
                let n = p.vertex_count(ctx)?;
                ctx.vertices = Some(n);
                Some(p.polygon(ctx, n, with_normals)?)
            }
        };
        if let Some(shape) = shape {
            run.flush(&mut objects, &mut object_lines, &material);
            objects.push(ObjectDesc {
                shape,
                material: material.clone(),
                transform: Vec::new(),
            });
            object_lines.push(ctx.line);
        }
        previous = Some(ctx);
    }

    run.flush(&mut objects, &mut object_lines, &material);
    objects.shrink_to_fit();
    object_lines.shrink_to_fit();

    let Some((view, _)) = view else {
        return Err(SceneError::new(
            file,
            "no `v` view found: an NFF file needs a `v` entry \
             (from x y z, at x y z, up x y z, angle deg, hither d, resolution nx ny)",
        ));
    };

    let intensity = spd_light_intensity(lights.len());
    let description = SceneDescription {
        version: 1,
        camera: CameraDesc {
            eye: view.from,
            look_at: view.at,
            up: view.up,
            fov: view.fov,
        },
        image: ImageDesc {
            width: view.width,
            height: view.height,
            samples: 1,
            background,
        },
        render: RenderDesc {
            ambient: [intensity; 3],
            shadows: true,
            max_depth: SPD_MAX_DEPTH,
        },
        materials,
        lights: lights
            .into_iter()
            .map(|(position, color)| LightDesc::Point {
                position,
                color,
                intensity,
            })
            .collect(),
        objects,
        defines: BTreeMap::new(),
    };
    Ok((description, object_lines))
}

/// Runs shorter than this stay one `sphere` object per sphere.
const MIN_RUN: usize = 16;

/// The spheres read since the last other primitive or material: kept one
/// by one while few, then in a compact [`SphereStore`] (16 bytes a sphere
/// when the file's numbers allow it exactly; no per-sphere object, name or
/// line).
#[derive(Default)]
struct SphereRun {
    /// The first few, with their lines.
    few: Vec<(V3, f64, usize)>,
    /// All of them, once there are `MIN_RUN`.
    many: Option<SphereStore>,
    /// The line of the first.
    line: usize,
}

impl SphereRun {
    fn push(&mut self, center: V3, radius: f64, line: usize) {
        let sphere = Sphere::new(Vec3::from_array(center), radius);
        if let Some(store) = &mut self.many {
            store.push(sphere);
            return;
        }
        if self.few.is_empty() {
            self.line = line;
        }
        self.few.push((center, radius, line));
        if self.few.len() == MIN_RUN {
            let mut store = SphereStore::with_capacity(4 * MIN_RUN);
            for &(c, r, _) in &self.few {
                store.push(Sphere::new(Vec3::from_array(c), r));
            }
            self.few.clear();
            self.many = Some(store);
        }
    }

    /// [`SphereRun::push`] for a sphere read as plain decimals: straight
    /// into the fixed-point store when it fits (no division), else as
    /// parsed. The radius is made non-negative, as the general path does.
    /// Inlined: it runs once a line in the loop over sphere lines.
    #[inline(always)]
    fn push_decimal(&mut self, d: [Decimal; 4], line: usize) {
        if let Some(store) = &mut self.many {
            let signed = |d: Decimal| {
                if d.negative {
                    -(d.mantissa as i64)
                } else {
                    d.mantissa as i64
                }
            };
            let mantissas = [signed(d[0]), signed(d[1]), signed(d[2]), d[3].mantissa as i64];
            if store.push_decimal(mantissas, d.map(|d| d.decimals)) {
                return;
            }
        }
        self.push([d[0].value(), d[1].value(), d[2].value()], d[3].value().abs(), line);
    }

    /// Appends the run to `objects` (with the current `material`) and
    /// starts a new one.
    fn flush(&mut self, objects: &mut Vec<ObjectDesc>, lines: &mut Vec<usize>, material: &Option<String>) {
        if let Some(mut store) = self.many.take() {
            store.shrink_to_fit();
            objects.push(ObjectDesc {
                shape: ShapeDesc::SphereList {
                    spheres: std::sync::Arc::new(store),
                },
                material: material.clone(),
                transform: Vec::new(),
            });
            lines.push(self.line);
        }
        for (center, radius, line) in self.few.drain(..) {
            objects.push(ObjectDesc {
                shape: ShapeDesc::Sphere { center, radius },
                material: material.clone(),
                transform: Vec::new(),
            });
            lines.push(line);
        }
    }
}

/// The relative intensity of each of `light_count` NFF lights, also used for
/// every channel of the ambient light.
///
/// (The colour rule, for reference: NFF colours are display values; see
/// [`display_to_linear`].)
///
/// NFF leaves light intensity unspecified. The SPD readme suggests
/// sqrt(N)/(2N) = 1/(2·sqrt(N)) for each of N lights and for the ambient
/// term, so that the total grows only with sqrt(N) and scenes with many
/// lights do not wash out. A scene without lights gets the one-light value
/// (0.5) as ambient.
/// NFF colours (`b`, `f`, `l`) are display values — the SPD dates from
/// renderers that wrote shaded values straight to the frame buffer, and
/// POV-Ray renders the SPD's own POV-Ray files that way — so they are decoded
/// from sRGB to the linear values our shading uses; the PNG output encodes
/// them back, and an unlit background keeps exactly its NFF value.
pub fn display_to_linear(x: f64) -> f64 {
    if x <= 0.040_45 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

fn spd_light_intensity(light_count: usize) -> f64 {
    let n = light_count.max(1) as f64;
    n.sqrt() / (2.0 * n)
}

/// Our edge-to-edge vertical field of view, in degrees, for NFF's `angle`
/// (degrees, measured between the centres of the top and bottom pixel rows)
/// and an image `height` pixels tall.
///
/// The row centres lie (height − 1)/2 pixels from the image centre, the
/// edges height/2, so the half-angle tangents differ by the factor
/// height/(height − 1) = 1/(1 − 1/height). With a single row the centres
/// coincide and `angle` is taken as the edge-to-edge angle.
fn edge_fov_from_nff_angle(angle: f64, height: u32) -> f64 {
    if height <= 1 {
        return angle;
    }
    let half = (angle / 2.0).to_radians();
    2.0 * (half.tan() / (1.0 - 1.0 / f64::from(height))).atan().to_degrees()
}

/// The keyword `text` names, as a `'static` string, or `None`.
fn keyword(text: &str) -> Option<&'static str> {
    Some(match text {
        "v" => "v",
        "b" => "b",
        "l" => "l",
        "f" => "f",
        "c" => "c",
        "s" => "s",
        "p" => "p",
        "pp" => "pp",
        _ => return None,
    })
}

/// A token as it appears in a message: at most 40 characters, with control
/// characters escaped (the input may be arbitrary bytes).
fn shown(text: &str) -> String {
    let mut out: String = text.chars().take(40).flat_map(char::escape_debug).collect();
    if text.chars().nth(40).is_some() {
        out.push('…');
    }
    out
}

/// One whitespace-separated word of the file and its 1-based line.
#[derive(Clone, Copy, Debug)]
struct Token<'a> {
    text: &'a str,
    line: usize,
}

/// The words of one line: split at ASCII whitespace byte by byte when the
/// line is ASCII (NFF files are), else by `split_whitespace` (Unicode
/// whitespace), which gives the same words on ASCII text.
enum Words<'a> {
    Ascii(&'a str),
    Unicode(std::str::SplitWhitespace<'a>),
}

impl<'a> Iterator for Words<'a> {
    type Item = &'a str;

    #[inline]
    fn next(&mut self) -> Option<&'a str> {
        match self {
            Words::Ascii(rest) => {
                let bytes = rest.as_bytes();
                let start = bytes.iter().position(|&b| !is_space(b))?;
                let len = bytes[start..]
                    .iter()
                    .position(|&b| is_space(b))
                    .unwrap_or(bytes.len() - start);
                // ASCII: every byte boundary is a char boundary.
                let word = &rest[start..start + len];
                *rest = &rest[start + len..];
                Some(word)
            }
            Words::Unicode(words) => words.next(),
        }
    }
}

/// Whether the ASCII byte `b` is whitespace as `char::is_whitespace` sees
/// it (tab, line feed, vertical tab, form feed, carriage return, space).
#[inline(always)]
fn is_space(b: u8) -> bool {
    matches!(b, b'\t' | b'\n' | b'\x0B' | b'\x0C' | b'\r' | b' ')
}

/// `10^k`, exact, for the fast path of [`parse_number`].
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

/// `text` as `str::parse::<f64>` reads it, with a fast path for plain
/// decimals (`-12.345678`): when the digits, as an integer, are exact in
/// `f64` (at most 2^53) and there are at most 22 decimals, the value is
/// that integer divided by a power of ten, both exact, in one correctly
/// rounded division, which is the correctly rounded value of the text
/// (Clinger's fast path); anything else goes to the standard parser.
#[inline]
fn parse_number(text: &str) -> Option<f64> {
    let b = text.as_bytes();
    let (negative, digits) = match b.first() {
        Some(b'-') => (true, &b[1..]),
        Some(b'+') => (false, &b[1..]),
        _ => (false, b),
    };
    let mut mantissa: u64 = 0;
    let mut count = 0usize;
    let mut decimals = None;
    for (i, &c) in digits.iter().enumerate() {
        match c {
            b'0'..=b'9' => {
                count += 1;
                if count > 19 {
                    return text.parse().ok();
                }
                mantissa = mantissa * 10 + (c - b'0') as u64;
            }
            b'.' if decimals.is_none() => decimals = Some(i),
            _ => return text.parse().ok(),
        }
    }
    let decimals = match decimals {
        Some(dot) => digits.len() - dot - 1,
        None => 0,
    };
    if count == 0 || mantissa > 1 << 53 || decimals > 22 {
        return text.parse().ok();
    }
    let x = mantissa as f64 / POW10[decimals];
    Some(if negative { -x } else { x })
}

/// A number written as a plain decimal (optional sign, digits, at most one
/// point), which [`parse_number`] reads by its exact fast path: the value
/// is `mantissa / 10^decimals`, correctly rounded, negated if `negative`.
/// Trailing zeros after the point are dropped (the same number).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Decimal {
    negative: bool,
    mantissa: u64,
    decimals: u8,
}

impl Decimal {
    /// The word `b` when it is a plain decimal that [`parse_number`] would
    /// read by its fast path; `None` for any other word.
    #[inline(always)]
    fn parse(b: &[u8]) -> Option<Self> {
        let mut i = 0;
        let d = Self::scan(b, &mut i)?;
        (i == b.len()).then_some(d)
    }

    /// The plain decimal that starts at `b[*i]`, read up to the first byte
    /// that cannot continue it (not a digit, or a second point), where
    /// `*i` is left: the caller decides whether that byte may end a word.
    /// `None` where the digits read are no plain decimal of the fast path.
    #[inline(always)]
    fn scan(b: &[u8], i: &mut usize) -> Option<Self> {
        let mut j = *i;
        let negative = match b.get(j) {
            Some(b'-') => {
                j += 1;
                true
            }
            Some(b'+') => {
                j += 1;
                false
            }
            _ => false,
        };
        match short_decimal(b, j) {
            Some((mantissa, decimals, end)) => {
                *i = end;
                Some(Self {
                    negative,
                    mantissa,
                    decimals,
                })
            }
            None => Self::scan_long(b, i, j, negative),
        }
    }

    /// [`Decimal::scan`] for any number, its digits from `b[j]` on: apart,
    /// so that the common short form is read inline without it.
    #[inline(never)]
    fn scan_long(b: &[u8], i: &mut usize, mut j: usize, negative: bool) -> Option<Self> {
        let start = j;
        let mut mantissa = 0u64;
        // The digits before the point, then (after one point) those after
        // it, with no test for the point among them.
        read_digits(b, &mut j, &mut mantissa);
        let mut decimals = 0;
        let dot = b.get(j) == Some(&b'.');
        if dot {
            j += 1;
            let first = j;
            read_digits(b, &mut j, &mut mantissa);
            decimals = j - first;
        }
        *i = j;
        let count = j - start - usize::from(dot);
        if count == 0 || count > 19 || mantissa > 1 << 53 || decimals > 22 {
            return None;
        }
        while decimals > 0 && mantissa.is_multiple_of(10) {
            mantissa /= 10;
            decimals -= 1;
        }
        Some(Self {
            negative,
            mantissa,
            decimals: decimals as u8,
        })
    }

    /// The value, bit for bit [`parse_number`]'s.
    #[inline(always)]
    fn value(self) -> f64 {
        let x = self.mantissa as f64 / POW10[self.decimals as usize];
        if self.negative {
            -x
        } else {
            x
        }
    }
}

/// [`Decimal::scan`]'s mantissa, decimals and end for the digits from
/// `b[j]` on when they are short: at most eight, before and after at most
/// one point, all within the sixteen bytes from `j` (which must be there).
/// Such a number passes all of `scan`'s checks, so none is made, and it is
/// read with no loop: where its digits stop comes from masks of the
/// sixteen bytes, not from a chain of loads that each wait for the last.
/// `None` for any other form, which `scan` reads the long way.
#[inline(always)]
fn short_decimal(b: &[u8], j: usize) -> Option<(u64, u8, usize)> {
    let w = u128::from_le_bytes(*b.get(j..)?.first_chunk::<16>()?);
    let (x, y) = (w as u64 ^ ZEROS, (w >> 64) as u64 ^ ZEROS);
    // The first byte that is no digit is the point, or ends an integer.
    let stops = not_digits(x);
    let point = (stops.trailing_zeros() / 8) as usize;
    if point >= 8 {
        return None;
    }
    if (x >> (8 * point)) as u8 != b'.' ^ b'0' {
        return (point > 0).then(|| (eight_digits(x << (64 - 8 * point)), 0, j + point));
    }
    // The next ends the digits after the point. The point carries nothing
    // into the flags above it, so they stay exact up to that one; it is
    // in `x`, or else the first in `y` (16, too many digits, if none).
    let rest = stops & (stops - 1);
    let end = if rest != 0 {
        (rest.trailing_zeros() / 8) as usize
    } else {
        8 + (not_digits(y).trailing_zeros() / 8) as usize
    };
    let n = end - 1;
    if n == 0 || n > 8 {
        return None;
    }
    let decimals = end - point - 1;
    // The digits before the point, then those after it, at the top.
    let after = (x >> 8 >> (8 * point)) | (y << (56 - 8 * point));
    let v = ((x & ((1 << (8 * point)) - 1)) | (after << (8 * point))) << (64 - 8 * n);
    // The last digits are the top bytes: zeros among them after the point
    // are dropped (all eight only where `v` is 0, which the wrapping shift
    // by 64 keeps). Counted as the low bytes of the swapped word: a
    // trailing zero count is fast where `leading_zeros` is a slow `bsr`.
    let zeros = (v.swap_bytes().trailing_zeros() as usize / 8).min(decimals);
    let mantissa = eight_digits(v.wrapping_shl(8 * zeros as u32));
    Some((mantissa, (decimals - zeros) as u8, j + end))
}

/// Reads the ASCII digits from `b[*j]` on into `mantissa` (times ten plus
/// the digit for each, wrapping: the caller discards more than 19 digits)
/// and leaves `*j` after them. Eight bytes at a time while eight remain,
/// then byte by byte.
#[inline(always)]
fn read_digits(b: &[u8], j: &mut usize, mantissa: &mut u64) {
    while let Some(d) = digit_bytes(b, *j) {
        let k = leading_digits(d);
        if k == 0 {
            return;
        }
        // m * 10^k + v is, modulo 2^64, the k steps m * 10 + digit; the
        // k digits moved to the top are an eight-digit number.
        *mantissa = mantissa
            .wrapping_mul(POW10_U64[k])
            .wrapping_add(eight_digits(d << (64 - 8 * k)));
        *j += k;
        if k < 8 {
            return;
        }
    }
    while let Some(d) = b.get(*j).map(|c| c.wrapping_sub(b'0')).filter(|&d| d < 10) {
        *mantissa = mantissa.wrapping_mul(10).wrapping_add(d as u64);
        *j += 1;
    }
}

/// 10^k for the digits [`read_digits`] takes at once.
const POW10_U64: [u64; 9] = [1, 10, 100, 1_000, 10_000, 100_000, 1_000_000, 10_000_000, 100_000_000];

/// `'0'` in each byte: xor with it makes a digit the byte 0 to 9.
const ZEROS: u64 = 0x3030_3030_3030_3030;

/// The eight bytes from `b[j]` on, little-endian (the first is the
/// lowest), xor [`ZEROS`]; `None` where fewer than eight remain.
#[inline(always)]
fn digit_bytes(b: &[u8], j: usize) -> Option<u64> {
    Some(u64::from_le_bytes(*b.get(j..)?.first_chunk::<8>()?) ^ ZEROS)
}

/// The high bit of each byte of `d` (see [`digit_bytes`]) that is no digit,
/// exact up to the first such byte and including it.
///
/// A byte `c` without carry in gets its high bit in `c | c + 0x76` exactly
/// when `c > 9`. A carry out (`c >= 0x8A`) comes only from such a byte and
/// goes only to higher, later bytes, so the flags up to the first
/// non-digit are exact.
#[inline(always)]
fn not_digits(d: u64) -> u64 {
    (d | d.wrapping_add(0x7676_7676_7676_7676)) & 0x8080_8080_8080_8080
}

/// How many of the bytes of `d` (see [`digit_bytes`]) are digits before the
/// first that is not one.
#[inline(always)]
fn leading_digits(d: u64) -> usize {
    (not_digits(d).trailing_zeros() / 8) as usize
}

/// The number that the eight digits `v` write (bytes 0 to 9, the lowest
/// the most significant), by two multiplications after the pairs.
#[inline(always)]
fn eight_digits(v: u64) -> u64 {
    // Byte i becomes 10 d(i) + d(i+1): the even ones are the pairs.
    let v = v.wrapping_mul(10).wrapping_add(v >> 8);
    // The pairs p0..p3 (bytes 0, 2, 4, 6) meet at bit 32 as
    // p0 10^6 + p1 10^4 + p2 100 + p3, below 2^32.
    const PAIRS: u64 = 0x0000_00FF_0000_00FF;
    let even = (v & PAIRS).wrapping_mul(100 + (1_000_000 << 32));
    let odd = ((v >> 16) & PAIRS).wrapping_mul(1 + (10_000 << 32));
    even.wrapping_add(odd) >> 32
}

/// A sphere's four numbers for the fast path (see [`SphereRun::push_decimal`]):
/// exactly four `words`, each a plain decimal, none −0 (which the
/// fixed-point store cannot hold), the radius not zero (an error the
/// general path reports).
#[inline(always)]
fn sphere_numbers<'w>(mut words: impl Iterator<Item = &'w [u8]>) -> Option<[Decimal; 4]> {
    let mut next = || usable(Decimal::parse(words.next()?)?);
    let d = [next()?, next()?, next()?, next()?];
    (words.next().is_none() && d[3].mantissa != 0).then_some(d)
}

/// The line at the start of `b` when it is `s`, a space or tab, and four
/// words of [`sphere_numbers`] separated by ASCII whitespace, and nothing
/// else: the numbers and the line's length with its `\n`. One pass over
/// the bytes, where finding the line's end, splitting it into words and
/// reading each took three (the same words: ASCII whitespace, `\r`
/// included, separates them; any other byte, `#` or non-ASCII, is part
/// of a word, which is then no plain decimal).
#[inline(always)]
fn sphere_line(b: &[u8]) -> Option<([Decimal; 4], usize)> {
    if b.len() < 2 || b[0] != b's' || !matches!(b[1], b' ' | b'\t') {
        return None;
    }
    let mut i = 2;
    let x = spaced_number(b, &mut i)?;
    // Each of the others after a byte of whitespace: that byte may not
    // be `\n` (nor the end), where too few numbers would be left.
    let next = |i: &mut usize| {
        if !b.get(*i).is_some_and(line_space) {
            return None;
        }
        *i += 1;
        spaced_number(b, i)
    };
    let y = next(&mut i)?;
    let z = next(&mut i)?;
    let r = next(&mut i)?;
    if r.mantissa == 0 {
        return None;
    }
    while b.get(i).is_some_and(line_space) {
        i += 1;
    }
    let d = [x, y, z, r];
    match b.get(i) {
        None => Some((d, i)),
        Some(b'\n') => Some((d, i + 1)),
        Some(_) => None,
    }
}

/// ASCII whitespace, as `split_ascii_whitespace` splits at, but `\n`,
/// which ends the line.
#[inline(always)]
fn line_space(c: &u8) -> bool {
    *c != b'\n' && c.is_ascii_whitespace()
}

/// The number of [`sphere_numbers`] after any [`line_space`] from `b[*i]`
/// on, read by [`Decimal::scan`] (which leaves `*i` after it).
#[inline(always)]
fn spaced_number(b: &[u8], i: &mut usize) -> Option<Decimal> {
    while b.get(*i).is_some_and(line_space) {
        *i += 1;
    }
    usable(Decimal::scan(b, i)?)
}

/// `d` unless it is −0, which the fixed-point store cannot hold.
#[inline(always)]
fn usable(d: Decimal) -> Option<Decimal> {
    (!(d.negative && d.mantissa == 0)).then_some(d)
}

/// The token stream: words of each line up to its `#`, with one token of
/// look-ahead.
struct Tokens<'a> {
    /// The source after the current line.
    rest: &'a str,
    /// Lines taken from `rest` so far.
    lines_read: usize,
    words: Words<'a>,
    /// Line of the words in `words`.
    line: usize,
    /// Line of the last token taken from `words` (1 before any).
    last_line: usize,
    peeked: Option<Token<'a>>,
}

impl<'a> Tokens<'a> {
    fn new(source: &'a str) -> Self {
        Self {
            rest: source,
            lines_read: 0,
            words: Words::Ascii(""),
            line: 1,
            last_line: 1,
            peeked: None,
        }
    }

    /// The next line and its number, split as `str::lines` splits (at
    /// `\n` or `\r\n`; a last line needs no ending).
    #[inline]
    fn next_line(&mut self) -> Option<(usize, &'a str)> {
        if self.rest.is_empty() {
            return None;
        }
        let line = match self.rest.find('\n') {
            Some(i) => {
                let line = &self.rest[..i];
                self.rest = &self.rest[i + 1..];
                line.strip_suffix('\r').unwrap_or(line)
            }
            None => std::mem::take(&mut self.rest),
        };
        self.lines_read += 1;
        Some((self.lines_read, line))
    }

    fn next(&mut self) -> Option<Token<'a>> {
        if let Some(tok) = self.peeked.take() {
            return Some(tok);
        }
        loop {
            if let Some(text) = self.words.next() {
                self.last_line = self.line;
                return Some(Token { text, line: self.line });
            }
            let (number, line) = self.next_line()?;
            self.line = number;
            let code = match line.find('#') {
                Some(hash) => &line[..hash],
                None => line,
            };
            self.words = if code.is_ascii() {
                Words::Ascii(code)
            } else {
                Words::Unicode(code.split_whitespace())
            };
        }
    }

    /// The next line as a whole sphere, `s` and four plain decimals and
    /// nothing else (the form a program writes a million times), when the
    /// current line is used up: its numbers and its line number, and the
    /// line is consumed, with no look for `#` and no ASCII check (a word
    /// with either is no plain decimal). `None`, consuming nothing, for
    /// any other line: the general path reads it.
    #[inline]
    fn next_sphere_line(&mut self) -> Option<([Decimal; 4], usize)> {
        if self.peeked.is_some() || !matches!(self.words, Words::Ascii("")) {
            return None;
        }
        let (d, len) = sphere_line(self.rest.as_bytes())?;
        self.rest = &self.rest[len..];
        self.lines_read += 1;
        self.line = self.lines_read;
        self.last_line = self.lines_read;
        Some((d, self.lines_read))
    }

    /// The four numbers of a sphere after its `s`, when they are the rest
    /// of the current line (see [`sphere_numbers`]); they are consumed
    /// then. `None`, consuming nothing, otherwise: the general path reads
    /// them (and reports what is wrong).
    #[inline]
    fn sphere_decimals(&mut self) -> Option<[Decimal; 4]> {
        let Words::Ascii(rest) = &self.words else {
            return None;
        };
        if self.peeked.is_some() {
            return None;
        }
        let d = sphere_numbers(rest.split_ascii_whitespace().map(str::as_bytes))?;
        self.words = Words::Ascii("");
        self.last_line = self.line;
        Some(d)
    }

    fn peek(&mut self) -> Option<Token<'a>> {
        if self.peeked.is_none() {
            self.peeked = self.next();
        }
        self.peeked
    }
}

/// The entity being read, for messages: its keyword, its line and, for `p`
/// and `pp` once known, its vertex count.
#[derive(Clone, Copy, Debug)]
struct Ctx {
    keyword: &'static str,
    line: usize,
    vertices: Option<usize>,
}

impl fmt::Display for Ctx {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let line = self.line;
        match (self.keyword, self.vertices) {
            ("p", Some(n)) => write!(f, "`p {n}` (line {line}) expects {n} vertices of 3 numbers each: x y z"),
            ("pp", Some(n)) => write!(
                f,
                "`pp {n}` (line {line}) expects {n} vertices of 6 numbers each: x y z nx ny nz"
            ),
            (keyword, _) => {
                let expects = match keyword {
                    "v" => "the keywords from x y z, at x y z, up x y z, angle deg, hither d, resolution nx ny",
                    "b" => "3 numbers: r g b",
                    "l" => "3 numbers: x y z, optionally followed by a colour r g b",
                    "f" => "8 numbers: r g b Kd Ks Shine T ior",
                    "c" => "8 numbers: base x y z, base radius, apex x y z, apex radius",
                    "s" => "4 numbers: x y z radius",
                    "p" => "a vertex count n, then n vertices of 3 numbers each: x y z",
                    _ => "a vertex count n, then n vertices of 6 numbers each: x y z nx ny nz",
                };
                write!(f, "`{keyword}` (line {line}) expects {expects}")
            }
        }
    }
}

/// The contents of a `v` entry.
struct View {
    from: V3,
    at: V3,
    up: V3,
    fov: f64,
    width: u32,
    height: u32,
}

struct Parser<'a> {
    tokens: Tokens<'a>,
    file: &'a Path,
}

impl<'a> Parser<'a> {
    fn error(&self, line: usize, message: impl Into<String>) -> SceneError {
        SceneError::at(self.file, line, None, message)
    }

    /// Line of the token read last.
    fn last_line(&self) -> usize {
        self.tokens.last_line
    }

    /// The file ended inside `ctx` while `missing` was expected.
    fn eof(&self, ctx: Ctx, missing: fmt::Arguments<'_>) -> SceneError {
        self.error(
            self.last_line(),
            format!("unexpected end of file: {ctx} (missing: {missing})"),
        )
    }

    /// The error for `tok` where a keyword should start the next entity.
    fn not_a_keyword(&self, tok: Token<'_>, previous: Option<Ctx>) -> SceneError {
        let text = shown(tok.text);
        let message = if tok.text.parse::<f64>().is_ok() {
            let hint = match previous {
                Some(ctx) => format!(" (too many numbers for the entity before? {ctx})"),
                None => String::new(),
            };
            format!("expected an NFF keyword (one of {KEYWORDS}), found the number `{text}`{hint}")
        } else {
            format!("unknown NFF keyword `{text}`: expected one of {KEYWORDS}")
        };
        self.error(tok.line, message)
    }

    /// One finite number, `what` naming it in messages.
    fn number(&mut self, ctx: Ctx, what: fmt::Arguments<'_>) -> Result<f64, SceneError> {
        let Some(tok) = self.tokens.next() else {
            return Err(self.eof(ctx, what));
        };
        match parse_number(tok.text) {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(self.error(
                tok.line,
                format!("expected a number ({what}), found `{}`; {ctx}", shown(tok.text)),
            )),
        }
    }

    /// A number that must be ≥ 0.
    fn non_negative(&mut self, ctx: Ctx, what: fmt::Arguments<'_>) -> Result<f64, SceneError> {
        let x = self.number(ctx, what)?;
        if x < 0.0 {
            return Err(self.error(self.last_line(), format!("{what} must be ≥ 0, found {x}; {ctx}")));
        }
        Ok(x)
    }

    /// Three numbers: x, y and z of `what`.
    fn vec3(&mut self, ctx: Ctx, what: fmt::Arguments<'_>) -> Result<V3, SceneError> {
        let mut v = [0.0; 3];
        for (x, axis) in v.iter_mut().zip(AXES) {
            *x = self.number(ctx, format_args!("{axis} of {what}"))?;
        }
        Ok(v)
    }

    /// Three numbers ≥ 0: red, green and blue of `what`.
    fn colour(&mut self, ctx: Ctx, what: fmt::Arguments<'_>) -> Result<V3, SceneError> {
        let mut c = [0.0; 3];
        for (x, channel) in c.iter_mut().zip(CHANNELS) {
            *x = display_to_linear(self.non_negative(ctx, format_args!("{channel} of {what}"))?);
        }
        Ok(c)
    }

    /// A whole number > 0 (one of the `resolution` numbers).
    fn pixels(&mut self, ctx: Ctx, what: &str) -> Result<u32, SceneError> {
        let Some(tok) = self.tokens.next() else {
            return Err(self.eof(ctx, format_args!("{what}")));
        };
        match tok.text.parse::<u32>() {
            Ok(n) if n > 0 => Ok(n),
            _ => Err(self.error(
                tok.line,
                format!(
                    "expected a positive whole number of pixels ({what}), found `{}`; {ctx}",
                    shown(tok.text)
                ),
            )),
        }
    }

    /// The keyword `expected` inside a `v` entry.
    fn view_keyword(&mut self, ctx: Ctx, expected: &str) -> Result<(), SceneError> {
        match self.tokens.next() {
            None => Err(self.eof(ctx, format_args!("the keyword `{expected}`"))),
            Some(tok) if tok.text == expected => Ok(()),
            Some(tok) => Err(self.error(
                tok.line,
                format!("expected the keyword `{expected}`, found `{}`; {ctx}", shown(tok.text)),
            )),
        }
    }

    /// The body of `v`: from, at, up, angle, hither, resolution, in order.
    fn view(&mut self, ctx: Ctx) -> Result<View, SceneError> {
        self.view_keyword(ctx, "from")?;
        let from = self.vec3(ctx, format_args!("the eye position `from`"))?;
        self.view_keyword(ctx, "at")?;
        let at = self.vec3(ctx, format_args!("the look-at point `at`"))?;
        if at == from {
            return Err(self.error(self.last_line(), format!("`at` is the eye position `from`; {ctx}")));
        }
        self.view_keyword(ctx, "up")?;
        let up = self.vec3(ctx, format_args!("the up vector `up`"))?;
        if up == [0.0; 3] {
            return Err(self.error(self.last_line(), format!("the up vector `up` is zero; {ctx}")));
        }
        self.view_keyword(ctx, "angle")?;
        let angle = self.number(ctx, format_args!("the field of view `angle`, degrees"))?;
        if !(angle > 0.0 && angle < 180.0) {
            return Err(self.error(
                self.last_line(),
                format!("the field of view `angle` must be between 0 and 180 degrees, found {angle}; {ctx}"),
            ));
        }
        self.view_keyword(ctx, "hither")?;
        // The near plane matters to z-buffer renderers only; a ray tracer
        // sees everything in front of the eye.
        let _hither = self.number(ctx, format_args!("the near distance `hither`"))?;
        self.view_keyword(ctx, "resolution")?;
        let width = self.pixels(ctx, "the image width")?;
        let height = self.pixels(ctx, "the image height")?;
        let fov = edge_fov_from_nff_angle(angle, height);
        if !(fov > 0.0 && fov < 180.0) {
            return Err(self.error(
                ctx.line,
                format!("the field of view `angle` {angle} is too wide for {height} pixel rows; {ctx}"),
            ));
        }
        Ok(View {
            from,
            at,
            up,
            fov,
            width,
            height,
        })
    }

    /// The body of `f`: a material.
    fn fill(&mut self, ctx: Ctx) -> Result<MaterialDesc, SceneError> {
        let color = self.colour(ctx, format_args!("the material colour"))?;
        let kd = self.non_negative(ctx, format_args!("the diffuse weight Kd"))?;
        let ks = self.non_negative(ctx, format_args!("the specular weight Ks"))?;
        let shine = self.non_negative(ctx, format_args!("the Phong exponent Shine"))?;
        let t = self.non_negative(ctx, format_args!("the transmittance T"))?;
        let ior = self.number(ctx, format_args!("the index of refraction ior"))?;
        let ior = if ior > 0.0 {
            ior
        } else if t == 0.0 {
            // Opaque: the SPD writes 0 here, and it is never used.
            1.0
        } else {
            return Err(self.error(
                self.last_line(),
                format!(
                    "the index of refraction ior must be > 0 on a transparent material (T = {t}), found {ior}; {ctx}"
                ),
            ));
        };
        Ok(MaterialDesc {
            color,
            ambient: kd,
            diffuse: kd,
            specular: ks,
            shininess: shine,
            specular_color: [1.0; 3],
            reflect: ks,
            transmit: t,
            ior,
            texture: None,
        })
    }

    /// The body of `s`.
    fn sphere(&mut self, ctx: Ctx) -> Result<ShapeDesc, SceneError> {
        let (center, radius) = self.sphere_values(ctx)?;
        Ok(ShapeDesc::Sphere { center, radius })
    }

    /// The centre and (positive) radius of `s`.
    fn sphere_values(&mut self, ctx: Ctx) -> Result<(V3, f64), SceneError> {
        let center = self.vec3(ctx, format_args!("the sphere's centre"))?;
        let radius = self.number(ctx, format_args!("the sphere's radius"))?;
        if radius == 0.0 {
            return Err(self.error(self.last_line(), format!("the sphere's radius is 0; {ctx}")));
        }
        // A negative radius ("only the inside is visible") is drawn as an
        // ordinary sphere.
        Ok((center, radius.abs()))
    }

    /// The body of `c`: an open cylinder (equal radii) or cone.
    fn cylinder_or_cone(&mut self, ctx: Ctx) -> Result<ShapeDesc, SceneError> {
        let base = self.vec3(ctx, format_args!("the base centre"))?;
        let base_radius = self.number(ctx, format_args!("the base radius"))?.abs();
        let apex = self.vec3(ctx, format_args!("the apex centre"))?;
        let apex_radius = self.number(ctx, format_args!("the apex radius"))?.abs();
        if base == apex {
            return Err(self.error(
                self.last_line(),
                format!("the base and apex centres are the same point; {ctx}"),
            ));
        }
        if base_radius == 0.0 && apex_radius == 0.0 {
            return Err(self.error(self.last_line(), format!("both radii are 0; {ctx}")));
        }
        Ok(if base_radius == apex_radius {
            ShapeDesc::Cylinder {
                base,
                apex,
                radius: base_radius,
                capped: false,
            }
        } else {
            ShapeDesc::Cone {
                base,
                base_radius,
                apex,
                apex_radius,
                capped: false,
            }
        })
    }

    /// The vertex count after `p` or `pp`: a whole number ≥ 3.
    fn vertex_count(&mut self, ctx: Ctx) -> Result<usize, SceneError> {
        let Some(tok) = self.tokens.next() else {
            return Err(self.eof(ctx, format_args!("the vertex count")));
        };
        match tok.text.parse::<usize>() {
            Ok(n) if n >= 3 => Ok(n),
            Ok(n) => Err(self.error(
                tok.line,
                format!("`{} {n}`: a polygon needs at least 3 vertices", ctx.keyword),
            )),
            Err(_) => Err(self.error(
                tok.line,
                format!(
                    "expected a vertex count (a whole number ≥ 3), found `{}`; {ctx}",
                    shown(tok.text)
                ),
            )),
        }
    }

    /// The `n` vertices (and normals) of `p` or `pp`.
    fn polygon(&mut self, ctx: Ctx, n: usize, with_normals: bool) -> Result<ShapeDesc, SceneError> {
        // The count comes from the file: do not trust it for allocation.
        let capacity = n.min(1024);
        let mut vertices = Vec::with_capacity(capacity);
        let mut normals = Vec::with_capacity(if with_normals { capacity } else { 0 });
        for i in 1..=n {
            vertices.push(self.vec3(ctx, format_args!("vertex {i}"))?);
            if with_normals {
                let normal = self.vec3(ctx, format_args!("the normal of vertex {i}"))?;
                if normal == [0.0; 3] {
                    return Err(self.error(self.last_line(), format!("the normal of vertex {i} is zero; {ctx}")));
                }
                normals.push(normal);
            }
        }
        let data = VertexData {
            normals: with_normals.then_some(normals),
            ..VertexData::default()
        };
        Ok(if n == 3 {
            ShapeDesc::Triangle {
                vertices: [vertices[0], vertices[1], vertices[2]],
                data,
            }
        } else {
            ShapeDesc::Polygon { vertices, data }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn parse(source: &str) -> Result<SceneDescription, SceneError> {
        parse_nff(source, Path::new("test.nff"))
    }

    /// The error for `source`, which must fail.
    fn fail(source: &str) -> SceneError {
        match parse(source) {
            Ok(_) => panic!("expected an error for {source:?}"),
            Err(e) => {
                assert_eq!(e.file, PathBuf::from("test.nff"));
                e
            }
        }
    }

    /// Asserts that `source` fails at `line` with a message containing `part`.
    fn fails_at(source: &str, line: usize, part: &str) {
        let e = fail(source);
        assert_eq!(e.line, Some(line), "wrong line for {source:?}: {e}");
        assert!(e.message.contains(part), "message {:?} lacks {part:?}", e.message);
    }

    const VIEW: &str = "v\nfrom 0 -10 2\nat 0 0 1\nup 0 0 1\nangle 45\nhither 0.5\nresolution 512 512\n";

    /// Every directive, `b` before `v`, comments, both light forms.
    const FULL: &str = "\
# A test scene
b 0.1 0.2 0.3   # background before the view, as the SPD writes it
v
from 0 -10 2
at 0 0 1
up 0 0 1
angle 45
hither 0.5
resolution 640 512
l 1 2 3
l 4 5 6 0.5 0.25 1
s -1 0 0 0.5        # before any f: default material
f 1 0.5 0 0.7 0.3 20 0 1
s 0 0 1 -2
c 0 0 0 1 0 0 2 1
f 0 1 0 0.6 0.2 5 0.5 1.5
c 0 0 0 2
  0 0 3 0.5
p 3
0 0 0
1 0 0
0 1 0
p 4 0 0 0 1 0 0 1 1 0 0 1 0
pp 3
0 0 0 0 0 1
1 0 0 0 0.6 0.8
0 1 0 -0 0 1
";

    fn expected_fov(angle: f64, rows: f64) -> f64 {
        2.0 * ((angle / 2.0).to_radians().tan() / (1.0 - 1.0 / rows))
            .atan()
            .to_degrees()
    }

    #[test]
    fn parses_every_directive() {
        let d = parse(FULL).unwrap();
        assert_eq!(d.version, 1);
        assert_eq!(d.camera.eye, [0.0, -10.0, 2.0]);
        assert_eq!(d.camera.look_at, [0.0, 0.0, 1.0]);
        assert_eq!(d.camera.up, [0.0, 0.0, 1.0]);
        assert!((d.camera.fov - expected_fov(45.0, 512.0)).abs() < 1e-12);
        assert!(d.camera.fov > 45.0 && d.camera.fov < 45.2, "fov {}", d.camera.fov);
        assert_eq!(d.image.width, 640);
        assert_eq!(d.image.height, 512);
        assert_eq!(d.image.samples, 1);
        let lin = |c: [f64; 3]| c.map(display_to_linear);
        assert_eq!(d.image.background, lin([0.1, 0.2, 0.3]));
        // Display values decode to linear ones: 0.5 is about 0.214.
        assert!((display_to_linear(0.5) - 0.214).abs() < 1e-3);
        assert_eq!((display_to_linear(0.0), display_to_linear(1.0)), (0.0, 1.0));

        let i = 2f64.sqrt() / 4.0;
        assert_eq!(d.render.ambient, [i; 3]);
        assert!(d.render.shadows);
        assert_eq!(d.render.max_depth, 5);
        assert_eq!(
            d.lights,
            vec![
                LightDesc::Point {
                    position: [1.0, 2.0, 3.0],
                    color: [1.0; 3],
                    intensity: i
                },
                LightDesc::Point {
                    position: [4.0, 5.0, 6.0],
                    color: lin([0.5, 0.25, 1.0]),
                    intensity: i
                },
            ]
        );

        assert_eq!(d.materials.len(), 2);
        assert_eq!(
            d.materials["nff_f1"],
            MaterialDesc {
                color: lin([1.0, 0.5, 0.0]),
                ambient: 0.7,
                diffuse: 0.7,
                specular: 0.3,
                shininess: 20.0,
                specular_color: [1.0; 3],
                reflect: 0.3,
                transmit: 0.0,
                ior: 1.0,
                texture: None,
            }
        );
        let glass = &d.materials["nff_f2"];
        assert_eq!(glass.color, [0.0, 1.0, 0.0]);
        assert_eq!((glass.ambient, glass.diffuse), (0.6, 0.6));
        assert_eq!((glass.specular, glass.reflect, glass.shininess), (0.2, 0.2, 5.0));
        assert_eq!((glass.transmit, glass.ior), (0.5, 1.5));
        assert!(d.defines.is_empty());

        let m1 = Some("nff_f1".to_string());
        let m2 = Some("nff_f2".to_string());
        let expected = vec![
            (
                ShapeDesc::Sphere {
                    center: [-1.0, 0.0, 0.0],
                    radius: 0.5,
                },
                None,
            ),
            (
                ShapeDesc::Sphere {
                    center: [0.0, 0.0, 1.0],
                    radius: 2.0,
                },
                m1.clone(),
            ),
            (
                ShapeDesc::Cylinder {
                    base: [0.0; 3],
                    apex: [0.0, 0.0, 2.0],
                    radius: 1.0,
                    capped: false,
                },
                m1,
            ),
            (
                ShapeDesc::Cone {
                    base: [0.0; 3],
                    base_radius: 2.0,
                    apex: [0.0, 0.0, 3.0],
                    apex_radius: 0.5,
                    capped: false,
                },
                m2.clone(),
            ),
            (
                ShapeDesc::Triangle {
                    vertices: [[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                    data: VertexData::default(),
                },
                m2.clone(),
            ),
            (
                ShapeDesc::Polygon {
                    vertices: vec![[0.0; 3], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
                    data: VertexData::default(),
                },
                m2.clone(),
            ),
            (
                ShapeDesc::Triangle {
                    vertices: [[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                    data: VertexData {
                        normals: Some(vec![[0.0, 0.0, 1.0], [0.0, 0.6, 0.8], [0.0, 0.0, 1.0]]),
                        ..VertexData::default()
                    },
                },
                m2,
            ),
        ];
        assert_eq!(d.objects.len(), expected.len());
        for (object, (shape, material)) in d.objects.iter().zip(expected) {
            assert_eq!(object.shape, shape);
            assert_eq!(object.material, material);
            assert!(object.transform.is_empty());
        }
    }

    #[test]
    fn fov_conversion() {
        // 45° between row centres of 512 rows is a little more edge to edge.
        let fov = edge_fov_from_nff_angle(45.0, 512);
        assert!(fov > 45.0 && fov < 45.1, "{fov}");
        assert!((fov - expected_fov(45.0, 512.0)).abs() < 1e-12);
        // Two rows: the centres are half as far from the middle as the edges.
        let fov = edge_fov_from_nff_angle(90.0, 2);
        assert!((fov - 2.0 * 2f64.atan().to_degrees()).abs() < 1e-12);
        assert_eq!(edge_fov_from_nff_angle(30.0, 1), 30.0);
    }

    #[test]
    fn light_intensity_follows_the_spd_readme() {
        assert_eq!(spd_light_intensity(1), 0.5);
        assert!((spd_light_intensity(4) - 0.25).abs() < 1e-15);
        assert_eq!(spd_light_intensity(0), 0.5);
        let d = parse(VIEW).unwrap();
        assert!(d.lights.is_empty());
        assert_eq!(d.render.ambient, [0.5; 3]);
        assert_eq!(d.image.background, [0.0; 3], "no `b` means black");
        assert!(d.objects.is_empty() && d.materials.is_empty());
    }

    #[test]
    fn numbers_in_c_printf_forms() {
        let d = parse(&format!("{VIEW}s 1.11022e-16 -0 -2.55836E-17 .5\ns +1 2. 3 1e0")).unwrap();
        assert_eq!(
            d.objects[0].shape,
            ShapeDesc::Sphere {
                center: [1.11022e-16, 0.0, -2.55836e-17],
                radius: 0.5
            }
        );
        assert_eq!(
            d.objects[1].shape,
            ShapeDesc::Sphere {
                center: [1.0, 2.0, 3.0],
                radius: 1.0
            }
        );
    }

    /// Long sphere runs take the plain-decimal fast path where they can
    /// (and the general one for exponents, −0, comments, a new largest
    /// number of decimals, values past the fixed-point range): every
    /// sphere comes out as `str::parse` reads its text.
    #[test]
    fn sphere_runs_hold_exactly_the_numbers_of_the_text() {
        let mut rng = Rng(0x5eed_0f5f_e7e5);
        let mut text = String::from(VIEW);
        let mut expected = Vec::new();
        for i in 0..400 {
            let mut word = |k: usize| -> String {
                let x = ((rng.next() % 200_000) as f64 - 100_000.0) / 1000.0;
                let j = 4 * i + k;
                match i {
                    _ if j.is_multiple_of(37) => format!("{x:.1}"),
                    _ if j.is_multiple_of(41) => format!("{x:e}"),
                    _ if j.is_multiple_of(47) => format!("+{:.2}", x.abs()),
                    300..350 if j.is_multiple_of(5) => format!("{:.7}", x / 10.0),
                    370 if k == 1 => "-0".to_string(),
                    390 => format!("{:.3}", x * 1e5),
                    _ => format!("{x:.3}"),
                }
            };
            let w: Vec<String> = (0..4).map(&mut word).collect();
            let radius = if w[3].parse::<f64>().unwrap() == 0.0 {
                "0.5".to_string()
            } else {
                w[3].clone()
            };
            let comment = if i % 50 == 7 { " # a comment" } else { "" };
            text += &format!("s {} {} {} {radius}{comment}\n", w[0], w[1], w[2]);
            expected.push([&w[0], &w[1], &w[2], &radius].map(|t| t.parse::<f64>().unwrap()));
        }
        let d = parse(&text).unwrap();
        let [ObjectDesc {
            shape: ShapeDesc::SphereList { spheres },
            ..
        }] = &d.objects[..]
        else {
            panic!("one run expected: {:?}", d.objects.len());
        };
        assert_eq!(spheres.len(), expected.len());
        for (i, e) in expected.iter().enumerate() {
            let s = spheres.get(i);
            let got = [s.center.x, s.center.y, s.center.z, s.radius];
            assert_eq!(
                got.map(f64::to_bits),
                [e[0], e[1], e[2], e[3].abs()].map(f64::to_bits),
                "sphere {i}"
            );
        }
    }

    /// `sphere_line` accepts exactly the lines that the definition it
    /// replaced accepts (the line up to its `\n`, `s` and a space or tab,
    /// then four words of `sphere_numbers` split at ASCII whitespace), with
    /// the same numbers and length, on lines made to break it.
    #[test]
    fn sphere_line_is_the_split_words_definition() {
        let reference = |b: &[u8]| -> Option<([Decimal; 4], usize)> {
            let line = match b.iter().position(|&c| c == b'\n') {
                Some(i) => &b[..=i],
                None => b,
            };
            let text = std::str::from_utf8(line).ok()?;
            let numbers = text.strip_prefix('s').filter(|r| r.starts_with([' ', '\t']))?;
            let d = sphere_numbers(numbers.split_ascii_whitespace().map(str::as_bytes))?;
            Some((d, line.len()))
        };
        let good = [
            "1",
            "-2.5",
            "+3.",
            ".5",
            "12.345678",
            "0.10",
            "-0.25",
            "9007199254740992",
            "0.000",
            "0",
            "0.00617284",
            "16.948675",
            "-123456789.25",
            "12345678",
        ];
        let bad = [
            "-0",
            "-0.0",
            "1e3",
            "1.2.3",
            "--1",
            "-",
            ".",
            "+",
            "7#",
            "#",
            "1,5",
            "é",
            "99999999999999999999",
            "9007199254740993",
            "1.00000000000000000000001",
        ];
        let gaps = [" ", "\t", "  ", " \x0C", "\r ", "\x0B"];
        let ends = ["\n", "\r\n", "", " \n", " # c\n", " 5\n", "\ns 1 2 3 4\n"];
        let mut rng = Rng(0x5151_7e57);
        let (mut accepted, mut tried) = (0, 0);
        for _ in 0..20_000 {
            let mut pick = |n: usize| (rng.next() % n as u64) as usize;
            let count = [3, 4, 4, 4, 4, 4, 5][pick(7)];
            let mut line = String::from(if pick(20) == 0 { "s" } else { "s " });
            for k in 0..count {
                if k > 0 {
                    line += gaps[pick(gaps.len())];
                }
                line += if pick(12) == 0 {
                    bad[pick(bad.len())]
                } else {
                    good[pick(good.len())]
                };
            }
            line += ends[pick(ends.len())];
            let got = sphere_line(line.as_bytes());
            assert_eq!(got, reference(line.as_bytes()), "{line:?}");
            tried += 1;
            accepted += usize::from(got.is_some());
        }
        assert!(accepted > 500 && accepted < tried / 2, "{accepted} of {tried}");
    }

    /// Lines read whole by the sphere fast path keep the line count: an
    /// error after a run of them (with `\r\n` endings and tabs) names its line.
    #[test]
    fn lines_after_a_fast_sphere_run_are_numbered_right() {
        let run = "s 1 2 3 0.5\r\ns\t-1.25 2 3\t0.5 \r\n".repeat(15);
        let text = format!("{VIEW}{run}s 1 2 3 0\n");
        let line = VIEW.lines().count() + 31;
        let e = parse(&text).unwrap_err().to_string();
        assert!(e.contains(&format!(":{line}:")) && e.contains("radius is 0"), "{e}");
        let d = parse(&text.replace("3 0\n", "3 2\n")).unwrap();
        let [ObjectDesc {
            shape: ShapeDesc::SphereList { spheres },
            ..
        }] = &d.objects[..]
        else {
            panic!("one run expected");
        };
        assert_eq!(spheres.len(), 31);
        assert_eq!(spheres.get(1).center.x, -1.25);
    }

    #[test]
    fn comments_and_line_endings() {
        let d = parse("#only a comment\r\nv#glued comment\r\nfrom 0 0 0 # eye\r\nat 0 0 -1\r\nup 0 1 0\r\nangle 60\r\nhither 0\r\nresolution 4 1\r\n\r\n").unwrap();
        assert_eq!(d.image.height, 1);
        assert_eq!(d.camera.fov, 60.0);
        // A comment between the numbers of an entity.
        let d = parse(&format!("{VIEW}s 1 # centre x\n 2 3 # more\n 4")).unwrap();
        assert_eq!(d.objects.len(), 1);
        // A byte-order mark is skipped.
        assert!(parse(&format!("\u{feff}{VIEW}")).is_ok());
    }

    #[test]
    fn light_colour_is_optional_even_at_end_of_file() {
        let d = parse(&format!("{VIEW}l 1 2 3")).unwrap();
        assert_eq!(d.lights.len(), 1);
        let d = parse(&format!("l 1 2 3\nl 0 0 1 1 0 0\n{VIEW}")).unwrap();
        assert_eq!(d.lights.len(), 2);
        assert_eq!(d.render.ambient, [2f64.sqrt() / 4.0; 3]);
        match &d.lights[1] {
            LightDesc::Point { color, .. } => assert_eq!(*color, [1.0, 0.0, 0.0]),
            other => panic!("{other:?}"),
        }
        // A light followed by four numbers: the colour is short of one.
        fails_at(&format!("{VIEW}l 1 2 3 4\ns 0 0 0 1"), 9, "found `s`");
    }

    #[test]
    fn opaque_ior_zero_is_read_as_one() {
        // The SPD writes `ior 0` on every opaque material of teapot, gears, ...
        let d = parse(&format!("{VIEW}f 1 1 1 0.5 0.5 4.8 0 0\ns 0 0 0 1")).unwrap();
        assert_eq!(d.materials["nff_f1"].ior, 1.0);
        fails_at(&format!("{VIEW}f 1 1 1 0.5 0.5 4.8 0.5\n0"), 9, "index of refraction");
        fails_at(&format!("{VIEW}f 1 1 1 0.5 0.5 4.8 0.5 -1.5"), 8, "must be > 0");
    }

    #[test]
    fn degenerate_polygons_are_left_to_the_builder() {
        let d = parse(&format!(
            "{VIEW}p 3 0 0 0 1 1 1 2 2 2\np 3 0 0 0 0 0 0 0 0 0\np 5 0 0 0 1 0 0 2 0 0 3 0 0 4 0 0"
        ))
        .unwrap();
        assert_eq!(d.objects.len(), 3);
    }

    #[test]
    fn errors_name_the_line() {
        fails_at(
            &format!("{VIEW}foo 1 2"),
            8,
            "unknown NFF keyword `foo`: expected one of v, b, l, f, c, s, p, pp",
        );
        fails_at(&format!("{VIEW}S 0 0 0 1"), 8, "unknown NFF keyword `S`");
        // Too many numbers: a number where a keyword is expected.
        fails_at(&format!("{VIEW}s 0 0 0 1\n\n5"), 10, "found the number `5`");
        fails_at(&format!("{VIEW}s 0 0 0 1 5"), 8, "too many numbers");
        fails_at("1 2 3", 1, "expected an NFF keyword");
        // Malformed numbers.
        fails_at(
            &format!("{VIEW}s 0 0 0 abc"),
            8,
            "expected a number (the sphere's radius), found `abc`",
        );
        fails_at(
            &format!("{VIEW}s 0 0\n0\nnan"),
            10,
            "expected a number (the sphere's radius), found `nan`",
        );
        fails_at(
            &format!("{VIEW}s inf 0 0 1"),
            8,
            "expected a number (x of the sphere's centre), found `inf`",
        );
        fails_at(&format!("{VIEW}s 0 -infinity 0 1"), 8, "expected a number");
        fails_at(&format!("{VIEW}s 0 0 1e999 1"), 8, "expected a number");
        fails_at(&format!("{VIEW}b 0 0 0x1"), 8, "blue of the background colour");
        // Too few numbers: the next keyword arrives early.
        fails_at(
            &format!("{VIEW}s 0 0 0\ns 1 1 1 1"),
            9,
            "found `s`; `s` (line 8) expects 4 numbers",
        );
        // Truncation at the end of the file: the line of the last token.
        fails_at(
            &format!("{VIEW}\n\n\n\ns 1 2\n3\n\n"),
            13,
            "unexpected end of file: `s` (line 12) expects 4 numbers: x y z radius",
        );
        fails_at(
            &format!("{VIEW}p 4\n0 0 0\n1 0 0\n1 1 0"),
            11,
            "`p 4` (line 8) expects 4 vertices",
        );
        fails_at(&format!("{VIEW}pp"), 8, "missing: the vertex count");
    }

    /// The fast number path reads what the standard parser reads, bit for
    /// bit, and refuses what it refuses.
    #[test]
    fn numbers_parse_as_the_standard_parser_does() {
        let mut words: Vec<String> = [
            "0",
            "-0",
            "+0",
            "1",
            "-1",
            "1.",
            ".5",
            "-.5",
            "+.5",
            ".",
            "-",
            "+",
            "",
            "1.2.3",
            "1e5",
            "-2.5E-3",
            "inf",
            "-infinity",
            "NaN",
            "0x10",
            "1_0",
            "9007199254740992",
            "9007199254740993",
            "12345678901234567890",
            "0.0000000000000000000001",
            "0.00000000000000000000001",
            "00000000000000000000.5",
            "3.14159265358979",
            "5.14416e-18",
            "0.0555556",
            "1e999",
            "٣",
        ]
        .iter()
        .map(|w| w.to_string())
        .collect();
        let mut rng = Rng(0x1234_5678_9abc_def1);
        for _ in 0..20000 {
            let int = rng.next() % 10u64.pow((rng.next() % 12) as u32 + 1);
            let dec = (rng.next() % 18) as usize;
            let frac = rng.next() % 10u64.pow(dec.min(19) as u32).max(1);
            let sign = if rng.next() & 1 == 0 { "-" } else { "" };
            words.push(format!("{sign}{int}.{frac:0dec$}"));
            words.push(format!("{sign}{int}"));
        }
        for w in &words {
            let (fast, std) = (parse_number(w), w.parse::<f64>().ok());
            assert_eq!(fast.map(f64::to_bits), std.map(f64::to_bits), "{w:?}");
            // A plain decimal's value is the parser's, bit for bit.
            if let Some(d) = Decimal::parse(w.as_bytes()) {
                assert_eq!(Some(d.value().to_bits()), std.map(f64::to_bits), "{w:?}");
            }
        }
        // Words split as `split_whitespace` splits them.
        let line = " a\tb\x0Bc\x0Cd\re  f ";
        assert_eq!(
            Words::Ascii(line).collect::<Vec<_>>(),
            line.split_whitespace().collect::<Vec<_>>()
        );
    }

    #[test]
    fn view_errors() {
        assert!(fail("").message.starts_with("no `v` view found"));
        assert_eq!(fail("").line, None);
        assert_eq!(fail("s 0 0 0 1\n").line, None);
        fails_at(
            "v\nfrom 0 0 0\nat 0 0 1\nangle 45",
            4,
            "expected the keyword `up`, found `angle`",
        );
        fails_at("v\nfrom 0 0 0\nat 0 0 1\nup 0 1 0\n", 4, "missing: the keyword `angle`");
        fails_at("v\n0 0 0", 2, "expected the keyword `from`");
        fails_at("v from 0 0 0 at 0 0 0 up", 1, "`at` is the eye position");
        fails_at("v from 0 0 0 at 0 0 1\nup 0 0 -0", 2, "`up` is zero");
        let view = |angle: &str, res: &str| {
            format!("v\nfrom 0 0 0\nat 0 0 1\nup 0 1 0\nangle {angle}\nhither 0\nresolution {res}\n")
        };
        fails_at(&view("0", "8 8"), 5, "between 0 and 180");
        fails_at(&view("180", "8 8"), 5, "between 0 and 180");
        fails_at(&view("-30", "8 8"), 5, "between 0 and 180");
        fails_at(
            &view("45", "0 8"),
            7,
            "positive whole number of pixels (the image width), found `0`",
        );
        fails_at(&view("45", "8\n-8"), 8, "(the image height), found `-8`");
        fails_at(&view("45", "8 8.5"), 7, "found `8.5`");
        fails_at(&view("45", "8 99999999999"), 7, "found `99999999999`");
        fails_at(&view("45", "8"), 7, "missing: the image height");
        fails_at(&format!("{VIEW}v"), 8, "a second `v` view (the first is on line 1)");
        assert!(parse(&view("179.9", "8 8")).is_ok());
    }

    #[test]
    fn shape_and_material_errors() {
        fails_at(&format!("{VIEW}s 0 0 0\n-0"), 9, "radius is 0");
        fails_at(&format!("{VIEW}c 0 0 0 1 0 0 0 2"), 8, "same point");
        fails_at(&format!("{VIEW}c 0 0 0 0\n0 0 1 -0"), 9, "both radii are 0");
        fails_at(
            &format!("{VIEW}p 2 0 0 0 1 0 0"),
            8,
            "`p 2`: a polygon needs at least 3 vertices",
        );
        fails_at(
            &format!("{VIEW}\npp 0"),
            9,
            "`pp 0`: a polygon needs at least 3 vertices",
        );
        fails_at(
            &format!("{VIEW}p 3.0 0 0 0 1 0 0 0 1 0"),
            8,
            "expected a vertex count (a whole number ≥ 3), found `3.0`",
        );
        fails_at(&format!("{VIEW}p -3"), 8, "found `-3`");
        fails_at(
            &format!("{VIEW}pp 3\n0 0 0 0 0 1\n1 0 0 0 0 0\n0 1 0 0 0 1"),
            10,
            "the normal of vertex 2 is zero",
        );
        fails_at(
            &format!("{VIEW}f 1 -1 1 0.5 0.5 4 0 1"),
            8,
            "green of the material colour must be ≥ 0",
        );
        fails_at(
            &format!("{VIEW}f 1 1 1 -0.5 0.5 4 0 1"),
            8,
            "the diffuse weight Kd must be ≥ 0",
        );
        fails_at(
            &format!("{VIEW}f 1 1 1 0.5 0.5 4 0"),
            8,
            "missing: the index of refraction ior",
        );
        fails_at(&format!("{VIEW}b 0.5 -0.1 0"), 8, "must be ≥ 0");
        fails_at(
            &format!("{VIEW}l 0 0 0 1 1 -1"),
            8,
            "blue of the light colour must be ≥ 0",
        );
        // A huge vertex count does not allocate up front; it just runs out.
        fails_at(
            &format!("{VIEW}p 18446744073709551615 0 0 0"),
            8,
            "unexpected end of file",
        );
        fails_at(&format!("{VIEW}p 18446744073709551616"), 8, "expected a vertex count");
    }

    #[test]
    fn negative_radii_are_drawn_as_ordinary_surfaces() {
        let d = parse(&format!("{VIEW}c 0 0 0 -1 0 0 1 -1\nc 0 0 0 -2 0 0 1 1")).unwrap();
        assert_eq!(
            d.objects[0].shape,
            ShapeDesc::Cylinder {
                base: [0.0; 3],
                apex: [0.0, 0.0, 1.0],
                radius: 1.0,
                capped: false
            }
        );
        assert!(matches!(
            d.objects[1].shape,
            ShapeDesc::Cone {
                base_radius: 2.0,
                apex_radius: 1.0,
                ..
            }
        ));
    }

    /// A small xorshift generator, so the fuzz tests are reproducible.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }

        /// A number below `n`.
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n
        }
    }

    /// [`Decimal::scan`] as it was, one byte at a time: the definition
    /// that its eight-byte reading must match.
    fn scan_bytewise(b: &[u8], i: &mut usize) -> Option<Decimal> {
        let mut j = *i;
        let negative = match b.get(j) {
            Some(b'-') => {
                j += 1;
                true
            }
            Some(b'+') => {
                j += 1;
                false
            }
            _ => false,
        };
        let start = j;
        let mut mantissa = 0u64;
        let mut digits = |j: &mut usize| {
            while let Some(d) = b.get(*j).map(|c| c.wrapping_sub(b'0')).filter(|&d| d < 10) {
                mantissa = mantissa.wrapping_mul(10).wrapping_add(d as u64);
                *j += 1;
            }
        };
        digits(&mut j);
        let mut decimals = 0;
        let dot = b.get(j) == Some(&b'.');
        if dot {
            j += 1;
            let first = j;
            digits(&mut j);
            decimals = j - first;
        }
        *i = j;
        let count = j - start - usize::from(dot);
        if count == 0 || count > 19 || mantissa > 1 << 53 || decimals > 22 {
            return None;
        }
        while decimals > 0 && mantissa.is_multiple_of(10) {
            mantissa /= 10;
            decimals -= 1;
        }
        Some(Decimal {
            negative,
            mantissa,
            decimals: decimals as u8,
        })
    }

    /// The digits of a generated number: random, or all zeros, or all
    /// nines, or random after leading zeros or before trailing ones.
    fn test_digits(rng: &mut Rng, n: usize) -> Vec<u8> {
        let kind = rng.below(5);
        let lead = rng.below(n as u64 + 1) as usize;
        (0..n)
            .map(|k| match kind {
                1 => b'0',
                2 => b'9',
                3 if k < lead => b'0',
                4 if k >= lead => b'0',
                _ => b'0' + rng.below(10) as u8,
            })
            .collect()
    }

    /// A number made to break [`Decimal::scan`]'s eight-byte reading: a
    /// sign or two, 0 to 25 digits, a point, 0 to 25 digits, maybe a second
    /// point; or a mantissa next to 2^53, 10^19 or 2^64 with its point
    /// anywhere.
    fn test_number(rng: &mut Rng) -> Vec<u8> {
        let signs: [&[u8]; 8] = [b"", b"", b"", b"-", b"+", b"-", b"--", b"+-"];
        let mut s = signs[rng.below(8) as usize].to_vec();
        if rng.below(6) == 0 {
            let base: [u128; 4] = [1 << 53, 10_000_000_000_000_000_000, 1 << 64, 1_000_000];
            let m = base[rng.below(4) as usize] + u128::from(rng.below(7)) - 3;
            let mut t = m.to_string().into_bytes();
            if rng.below(3) != 0 {
                let at = rng.below(t.len() as u64 + 1) as usize;
                t.insert(at, b'.');
            }
            s.extend(t);
            return s;
        }
        // Half of them short, as most numbers in files are.
        let most = if rng.below(2) == 0 { 10 } else { 26 };
        let n = rng.below(most) as usize;
        s.extend(test_digits(rng, n));
        if rng.below(4) != 0 {
            s.push(b'.');
            let n = rng.below(most) as usize;
            s.extend(test_digits(rng, n));
            if rng.below(10) == 0 {
                s.push(b'.');
                let n = rng.below(4) as usize;
                s.extend(test_digits(rng, n));
            }
        }
        s
    }

    /// `Decimal::scan` gives what the byte-by-byte definition gives (the
    /// number or `None`, and where `*i` is left) on generated numbers
    /// followed by bytes that may or may not continue them, and on each
    /// shorter buffer, which ends the input anywhere in or after the
    /// bytes read eight at a time.
    #[test]
    fn decimal_scan_is_the_bytewise_definition() {
        let ends: [&[u8]; 16] = [
            b" ", b"\t", b"\n", b"\r\n", b"#", b"e5", b"/", b":", b".", b".5", b"\x80", b"\xff", b"\xba", b"\0", b"-",
            b"",
        ];
        let mut rng = Rng(0x0dec_1a1e);
        let (mut accepted, mut short, mut tried) = (0, 0, 0);
        for _ in 0..40_000 {
            let mut s = [&b""[..], b"s ", b"7 "][rng.below(3) as usize].to_vec();
            let start = s.len();
            s.extend(test_number(&mut rng));
            s.extend(ends[rng.below(16) as usize]);
            let after = rng.below(25);
            for _ in 0..after {
                s.push(match rng.below(3) {
                    0 => b'0' + rng.below(10) as u8,
                    1 => b' ',
                    _ => rng.next() as u8,
                });
            }
            for len in start..=s.len() {
                let b = &s[..len];
                let (mut i, mut r) = (start, start);
                let got = Decimal::scan(b, &mut i);
                assert_eq!(got, scan_bytewise(b, &mut r), "{:?}", String::from_utf8_lossy(b));
                assert_eq!(i, r, "{:?}", String::from_utf8_lossy(b));
                tried += 1;
                accepted += usize::from(got.is_some());
                let sign = usize::from(matches!(b.get(start), Some(b'-' | b'+')));
                short += usize::from(short_decimal(b, start + sign).is_some());
            }
        }
        assert!(
            accepted > tried / 4 && accepted < tried * 3 / 4,
            "{accepted} of {tried}"
        );
        // Both ways of reading are tried.
        assert!(
            short > accepted / 20 && short < accepted / 2,
            "{short} short of {accepted}"
        );
    }

    #[test]
    fn every_prefix_parses_or_fails_cleanly() {
        // Cut after every character, which includes after every token.
        let mut ok = 0;
        for (i, _) in FULL.char_indices().chain([(FULL.len(), ' ')]) {
            let prefix = &FULL[..i];
            match parse(prefix) {
                Ok(_) => ok += 1,
                Err(e) => assert!(!e.message.is_empty()),
            }
        }
        assert!(ok > 0, "the whole file and its complete prefixes parse");
        assert!(parse(FULL).is_ok());
        // Truncating after each token of a file without trailing comments
        // gives an error on the line of that last token, or a valid scene.
        let lines: Vec<&str> = FULL.lines().map(|l| l.split('#').next().unwrap()).collect();
        for (l, line) in lines.iter().enumerate() {
            let words: Vec<&str> = line.split_whitespace().collect();
            for w in 1..=words.len() {
                let mut source: String = lines[..l].iter().map(|x| format!("{x}\n")).collect();
                source.push_str(&words[..w].join(" "));
                if let Err(e) = parse(&source) {
                    if e.message.starts_with("unexpected end of file") {
                        assert_eq!(e.line, Some(l + 1), "{source:?}: {e}");
                    }
                }
            }
        }
    }

    #[test]
    fn random_input_never_panics() {
        assert!(parse("").is_err());
        assert!(parse(" \n\t\r\n  ").is_err());
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for _ in 0..2000 {
            let len = (rng.next() % 200) as usize;
            let bytes: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
            let _ = parse(&String::from_utf8_lossy(&bytes));
        }
        // Token soup: keywords and numbers mixed at random reach deeper.
        let words = [
            "v",
            "b",
            "l",
            "f",
            "c",
            "s",
            "p",
            "pp",
            "from",
            "at",
            "up",
            "angle",
            "hither",
            "resolution",
            "0",
            "1",
            "-1",
            "3",
            "4",
            "0.5",
            "1e-300",
            "512",
            "nan",
            "#",
            "\n",
            "x",
        ];
        for _ in 0..5000 {
            let mut source = String::from(if rng.next() & 1 == 0 { VIEW } else { "" });
            for _ in 0..(rng.next() % 60) {
                source.push_str(words[(rng.next() % words.len() as u64) as usize]);
                source.push(' ');
            }
            let _ = parse(&source);
        }
    }

    /// The SPD scene folder, when this checkout has it (clones do not).
    fn spd_dir() -> Option<PathBuf> {
        let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
        [
            manifest.join("../../shared/scenes/spd"),
            manifest.join("../../../shared/scenes/spd"),
        ]
        .into_iter()
        .find(|dir| dir.join("INDEX.md").is_file())
    }

    /// What the INDEX.md table counts, for one parsed scene.
    #[derive(Debug, Default, PartialEq)]
    struct Counts {
        spheres: usize,
        cylinders: usize,
        cones: usize,
        polygons: usize,
        max_polygon_vertices: usize,
        patches: usize,
        polygon_vertices: usize,
        patch_vertices: usize,
        lights: usize,
        materials: usize,
    }

    fn counts(d: &SceneDescription) -> Counts {
        let mut c = Counts {
            lights: d.lights.len(),
            materials: d.materials.len(),
            ..Counts::default()
        };
        for object in &d.objects {
            let (n, data) = match &object.shape {
                ShapeDesc::Sphere { .. } => {
                    c.spheres += 1;
                    continue;
                }
                ShapeDesc::SphereList { spheres } => {
                    c.spheres += spheres.len();
                    continue;
                }
                ShapeDesc::Cylinder { .. } => {
                    c.cylinders += 1;
                    continue;
                }
                ShapeDesc::Cone { .. } => {
                    c.cones += 1;
                    continue;
                }
                ShapeDesc::Triangle { data, .. } => (3, data),
                ShapeDesc::Polygon { vertices, data } => (vertices.len(), data),
                other => panic!("NFF made a {}", other.type_name()),
            };
            if data.normals.is_some() {
                c.patches += 1;
                c.patch_vertices += n;
            } else {
                c.polygons += 1;
                c.polygon_vertices += n;
                c.max_polygon_vertices = c.max_polygon_vertices.max(n);
            }
        }
        c
    }

    /// One row of the INDEX.md table: file name and counts.
    fn index_row(line: &str) -> Option<(String, Counts)> {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        // | file | program | sf | bytes | spheres | cyl | cones | polys (max) | pp | pv | ppv | lights | f |
        if cells.len() < 15 || !cells[1].ends_with(".nff") {
            return None;
        }
        let n = |s: &str| s.parse::<usize>().ok();
        let (polygons, max) = cells[8].split_once(" (")?;
        Some((
            cells[1].to_string(),
            Counts {
                spheres: n(cells[5])?,
                cylinders: n(cells[6])?,
                cones: n(cells[7])?,
                polygons: n(polygons)?,
                max_polygon_vertices: n(max.trim_end_matches(')'))?,
                patches: n(cells[9])?,
                polygon_vertices: n(cells[10])?,
                patch_vertices: n(cells[11])?,
                lights: n(cells[12])?,
                materials: n(cells[13])?,
            },
        ))
    }

    /// The standard-size SPD folder (up to 1.3 MB each), when present.
    #[test]
    fn spd_standard_scenes_match_their_index() {
        let Some(dir) = spd_dir().map(|d| d.join("../spd-standard")) else {
            return;
        };
        let Ok(index) = std::fs::read_to_string(dir.join("INDEX.md")) else {
            return;
        };
        let mut seen = 0;
        for line in index.lines() {
            // | file | bytes | spheres | cones/cylinders | polygons | patches | lights |
            let cells: Vec<&str> = line.split('|').map(str::trim).collect();
            if cells.len() < 9 || !cells[1].ends_with(".nff") {
                continue;
            }
            let n = |i: usize| cells[i].parse::<usize>().unwrap();
            let path = dir.join(cells[1]);
            let text = std::fs::read_to_string(&path).unwrap();
            let d = parse_nff(&text, &path).unwrap_or_else(|e| panic!("{e}"));
            let c = counts(&d);
            let found = [c.spheres, c.cylinders + c.cones, c.polygons, c.patches, c.lights];
            assert_eq!(found, [n(3), n(4), n(5), n(6), n(7)], "{}", cells[1]);
            seen += 1;
        }
        assert!(seen > 0, "spd-standard/INDEX.md table not understood");
    }

    #[test]
    fn spd_scenes_match_their_index() {
        let Some(dir) = spd_dir() else { return };
        let index = std::fs::read_to_string(dir.join("INDEX.md")).unwrap();
        let rows: Vec<(String, Counts)> = index.lines().filter_map(index_row).collect();
        assert!(rows.len() >= 3, "INDEX.md table not understood");
        let mut seen = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension() != Some("nff".as_ref()) {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            let d = parse_nff(&text, &path).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(d.image.width, if d.image.height == 256 { 256 } else { 512 });
            let name = path.file_name().unwrap().to_str().unwrap();
            if let Some((_, expected)) = rows.iter().find(|(file, _)| file == name) {
                assert_eq!(&counts(&d), expected, "{name}");
                seen += 1;
            }
            match name {
                "balls-1.nff" => {
                    assert_eq!(d.objects.len(), 11);
                    assert!(matches!(d.objects[0].shape, ShapeDesc::Polygon { .. }));
                    assert_eq!(counts(&d).spheres, 10);
                    assert_eq!(d.lights.len(), 3);
                    assert_eq!(d.image.background, [0.078, 0.361, 0.753].map(display_to_linear));
                }
                "gears-1.nff" => {
                    assert_eq!(d.objects.len(), 147);
                    assert_eq!(counts(&d).polygons, 147);
                    assert!(d.materials.values().any(|m| m.transmit > 0.0 && m.ior == 1.1));
                }
                "teapot-1.nff" => {
                    assert_eq!(d.objects.len(), 1 + 56);
                    assert_eq!(counts(&d).patches, 56);
                }
                _ => {}
            }
        }
        assert!(seen >= 3);
    }
}
