//! `SceneDescription`: the plain data every format reader produces and
//! [`crate::scene::build`] consumes. The serde attributes make it the native
//! TOML/JSON schema of `docs/scene-format.md`; the NFF and OBJ readers fill
//! it in code. Field validation that needs no context (finite numbers,
//! vector lengths, positive radii) happens while deserialising, so that the
//! parser's error carries the line and column.

use serde::de::{self, Deserializer, IgnoredAny, SeqAccess, Visitor};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;

/// A whole scene.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SceneDescription {
    /// Format version; only 1 exists.
    #[serde(default = "one")]
    pub version: u32,
    /// The pinhole camera.
    pub camera: CameraDesc,
    /// Image size, sampling and background.
    #[serde(default)]
    pub image: ImageDesc,
    /// Global rendering settings.
    #[serde(default)]
    pub render: RenderDesc,
    /// Named materials.
    #[serde(default)]
    pub materials: BTreeMap<String, MaterialDesc>,
    /// Light sources.
    #[serde(default)]
    pub lights: Vec<LightDesc>,
    /// The objects, in order; an object's index is its `id` in AOVs.
    #[serde(default)]
    pub objects: Vec<ObjectDesc>,
    /// Reusable geometry for `instance` objects, by name.
    #[serde(default, rename = "define")]
    pub defines: BTreeMap<String, DefineDesc>,
}

/// A named piece of geometry that `instance` objects place (`[define.NAME]`).
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DefineDesc {
    /// Its objects, in their own space; an object's index is its number
    /// within the definition.
    #[serde(default)]
    pub objects: Vec<ObjectDesc>,
}

fn one() -> u32 {
    1
}

/// Three finite numbers: a point, direction or colour.
pub type V3 = [f64; 3];

/// Camera: `eye` looking at `look_at`, `fov` the vertical field of view in
/// degrees measured between the top and bottom image edges.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraDesc {
    /// Eye position.
    #[serde(deserialize_with = "vec3")]
    pub eye: V3,
    /// Point at the image centre.
    #[serde(deserialize_with = "vec3")]
    pub look_at: V3,
    /// Up direction (need not be perpendicular to the view).
    #[serde(default = "y_up", deserialize_with = "vec3")]
    pub up: V3,
    /// Vertical field of view, degrees, in (0, 180).
    #[serde(default = "default_fov", deserialize_with = "finite")]
    pub fov: f64,
}

fn y_up() -> V3 {
    [0.0, 1.0, 0.0]
}
fn default_fov() -> f64 {
    45.0
}

/// Image settings.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ImageDesc {
    /// Width in pixels.
    #[serde(default = "default_width")]
    pub width: u32,
    /// Height in pixels.
    #[serde(default = "default_height")]
    pub height: u32,
    /// Rays per pixel (a scrambled Sobol' pattern when > 1).
    #[serde(default = "one")]
    pub samples: u32,
    /// Colour of rays that hit nothing.
    #[serde(default, deserialize_with = "colour")]
    pub background: V3,
}

fn default_width() -> u32 {
    640
}
fn default_height() -> u32 {
    480
}

impl Default for ImageDesc {
    fn default() -> Self {
        Self {
            width: default_width(),
            height: default_height(),
            samples: 1,
            background: [0.0; 3],
        }
    }
}

/// Global rendering settings.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RenderDesc {
    /// Global ambient light.
    #[serde(default = "default_ambient", deserialize_with = "colour")]
    pub ambient: V3,
    /// Whether lights cast shadows.
    #[serde(default = "yes")]
    pub shadows: bool,
    /// Ray depth: 1 = ray casting, more = reflection/refraction bounces.
    #[serde(default = "one")]
    pub max_depth: u32,
}

fn default_ambient() -> V3 {
    [0.1; 3]
}
fn yes() -> bool {
    true
}

impl Default for RenderDesc {
    fn default() -> Self {
        Self {
            ambient: default_ambient(),
            shadows: true,
            max_depth: 1,
        }
    }
}

/// A Phong material.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaterialDesc {
    /// Diffuse colour.
    #[serde(default = "default_color", deserialize_with = "colour")]
    pub color: V3,
    /// Ambient coefficient ka.
    #[serde(default = "default_ka", deserialize_with = "non_negative")]
    pub ambient: f64,
    /// Diffuse coefficient kd.
    #[serde(default = "default_kd", deserialize_with = "non_negative")]
    pub diffuse: f64,
    /// Specular coefficient ks.
    #[serde(default, deserialize_with = "non_negative")]
    pub specular: f64,
    /// Phong exponent.
    #[serde(default = "default_shininess", deserialize_with = "non_negative")]
    pub shininess: f64,
    /// Colour of highlights.
    #[serde(default = "white", deserialize_with = "colour")]
    pub specular_color: V3,
    /// Mirror reflectance (used when max_depth > 1).
    #[serde(default, deserialize_with = "non_negative")]
    pub reflect: f64,
    /// Transmittance (used when max_depth > 1).
    #[serde(default, deserialize_with = "non_negative")]
    pub transmit: f64,
    /// Index of refraction.
    #[serde(default = "default_ior", deserialize_with = "positive")]
    pub ior: f64,
    /// Optional texture replacing `color`.
    #[serde(default)]
    pub texture: Option<TextureDesc>,
}

fn default_color() -> V3 {
    [0.8; 3]
}
fn default_ka() -> f64 {
    0.1
}
fn default_kd() -> f64 {
    0.8
}
fn default_shininess() -> f64 {
    32.0
}
fn white() -> V3 {
    [1.0; 3]
}
fn default_ior() -> f64 {
    1.0
}

impl Default for MaterialDesc {
    fn default() -> Self {
        Self {
            color: default_color(),
            ambient: default_ka(),
            diffuse: default_kd(),
            specular: 0.0,
            shininess: default_shininess(),
            specular_color: white(),
            reflect: 0.0,
            transmit: 0.0,
            ior: 1.0,
            texture: None,
        }
    }
}

/// A texture: replaces the material's colour by a function of (u, v).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum TextureDesc {
    /// Squares of `even` and `odd`, `scale` squares per unit of u and v.
    Checker {
        /// Colour where floor(u·scale) + floor(v·scale) is even.
        #[serde(deserialize_with = "colour")]
        even: V3,
        /// Colour where it is odd.
        #[serde(deserialize_with = "colour")]
        odd: V3,
        /// Squares per unit of (u, v).
        #[serde(default = "default_checker_scale", deserialize_with = "positive")]
        scale: f64,
    },
    /// An image file (PNG or JPEG) sampled at (u, v), written
    /// `{ image = "wood.png" }`.
    Image(ImageRef),
}

/// The file of an image texture, as written (relative to the scene file's
/// folder), and the decoded image once the scene reader has loaded it
/// ([`crate::formats::parse`] does, so that building a scene reads no file).
#[derive(Clone, Debug, PartialEq)]
pub struct ImageRef {
    /// The path as written in the scene file.
    pub file: String,
    /// The image, filled by the reader; `None` straight from the parser.
    pub data: Option<std::sync::Arc<crate::shading::ImageTexture>>,
}

impl ImageRef {
    /// A reference to `file`, not loaded yet.
    pub fn new(file: impl Into<String>) -> Self {
        Self {
            file: file.into(),
            data: None,
        }
    }
}

impl<'de> Deserialize<'de> for ImageRef {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let file = String::deserialize(d)?;
        if file.is_empty() {
            return Err(de::Error::custom("the image file name is empty"));
        }
        Ok(Self::new(file))
    }
}

fn default_checker_scale() -> f64 {
    1.0
}

/// A light source. Read key by key like objects (see [`ObjectDesc`]'s
/// reader), so that errors point at the bad value.
#[derive(Clone, Debug, PartialEq)]
pub enum LightDesc {
    /// Light from a point, with no fall-off (as in classic ray tracers).
    Point {
        /// Position.
        position: V3,
        /// Colour.
        color: V3,
        /// Multiplier of `color`.
        intensity: f64,
    },
    /// Parallel light travelling along `direction`.
    Directional {
        /// Direction the light travels.
        direction: V3,
        /// Colour.
        color: V3,
        /// Multiplier of `color`.
        intensity: f64,
    },
}

impl<'de> Deserialize<'de> for LightDesc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_map(LightVisitor)
    }
}

/// Light keys and how each is read.
const LIGHT_KEYS: &[(&str, Kind)] = &[
    ("position", Kind::Vec3),
    ("direction", Kind::NonZeroVec3),
    ("color", Kind::Colour),
    ("intensity", Kind::NonNegative),
];

struct LightVisitor;

impl<'de> Visitor<'de> for LightVisitor {
    type Value = LightDesc;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a light table with a `type`")
    }

    fn visit_map<A: de::MapAccess<'de>>(self, mut map: A) -> Result<LightDesc, A::Error> {
        let (mut ty, mut position, mut direction, mut color, mut intensity) = (None, None, None, None, None);
        while let Some(key) = map.next_key::<String>()? {
            if key == "type" {
                ty = Some(map.next_value_seed(LightTypeSeed)?);
                continue;
            }
            let Some(&(name, kind)) = LIGHT_KEYS.iter().find(|(k, _)| *k == key) else {
                return Err(reject(
                    &mut map,
                    format!("unknown key `{key}`: expected one of type, position, direction, color, intensity"),
                ));
            };
            let v = map.next_value_seed(ValueSeed { key: name, kind })?;
            match (name, v) {
                ("position", Value::V3(v)) => position = Some(v),
                ("direction", Value::V3(v)) => direction = Some(v),
                ("color", Value::V3(v)) => color = Some(v),
                (_, Value::Number(x)) => intensity = Some(x),
                _ => unreachable!("LIGHT_KEYS kinds match these arms"),
            }
        }
        let color = color.unwrap_or([1.0; 3]);
        let intensity = intensity.unwrap_or(1.0);
        match ty.as_deref() {
            None => Err(de::Error::missing_field("type")),
            Some("point") => match (position, direction) {
                (Some(position), None) => Ok(LightDesc::Point {
                    position,
                    color,
                    intensity,
                }),
                (None, _) => Err(de::Error::custom("a point light needs `position`")),
                (Some(_), Some(_)) => Err(de::Error::custom("a point light has no `direction`")),
            },
            _ => match (direction, position) {
                (Some(direction), None) => Ok(LightDesc::Directional {
                    direction,
                    color,
                    intensity,
                }),
                (None, _) => Err(de::Error::custom("a directional light needs `direction`")),
                (Some(_), Some(_)) => Err(de::Error::custom("a directional light has no `position`")),
            },
        }
    }
}

/// Checks a light's `type` string as it is read.
struct LightTypeSeed;

impl<'de> de::DeserializeSeed<'de> for LightTypeSeed {
    type Value = String;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<String, D::Error> {
        let t = String::deserialize(d)?;
        if t == "point" || t == "directional" {
            Ok(t)
        } else {
            Err(de::Error::custom(format!(
                "unknown light type `{t}`: expected point or directional"
            )))
        }
    }
}

/// One step of an object's transform.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum TransformStep {
    /// Scale by one number or per axis.
    Scale(#[serde(deserialize_with = "scale")] V3),
    /// Rotate about an axis through the origin.
    Rotate {
        /// Axis.
        #[serde(deserialize_with = "vec3")]
        axis: V3,
        /// Angle, degrees, counter-clockwise looking down the axis.
        #[serde(deserialize_with = "finite")]
        degrees: f64,
    },
    /// Translate.
    Translate(#[serde(deserialize_with = "vec3")] V3),
    /// A 4×4 matrix, row-major, last row 0 0 0 1 (boxed: the other steps
    /// are small, and ten thousand instances carry two steps each).
    Matrix(#[serde(deserialize_with = "matrix")] Box<[f64; 16]>),
}

/// An object: its shape plus the material and transform every shape takes.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectDesc {
    /// The shape and its parameters.
    pub shape: ShapeDesc,
    /// Material name; `None` or `"default"` is the default material.
    pub material: Option<String>,
    /// Transform steps, first step applied first.
    pub transform: Vec<TransformStep>,
}

impl ObjectDesc {
    /// An object with no material or transform.
    pub fn new(shape: ShapeDesc) -> Self {
        Self {
            shape,
            material: None,
            transform: Vec::new(),
        }
    }

    /// The same object with a material.
    pub fn with_material(mut self, name: impl Into<String>) -> Self {
        self.material = Some(name.into());
        self
    }
}

/// Per-vertex data lists of a triangle or polygon.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VertexData {
    /// Shading normals.
    pub normals: Option<Vec<V3>>,
    /// Colours.
    pub colors: Option<Vec<V3>>,
    /// Texture coordinates.
    pub uvs: Option<Vec<[f64; 2]>>,
}

/// The shape of an object.
#[derive(Clone, Debug, PartialEq)]
pub enum ShapeDesc {
    /// Sphere.
    Sphere {
        /// Centre.
        center: V3,
        /// Radius > 0.
        radius: f64,
    },
    /// Infinite plane.
    Plane {
        /// A point on it.
        point: V3,
        /// Its normal (non-zero).
        normal: V3,
    },
    /// Triangle.
    Triangle {
        /// Three vertices.
        vertices: [V3; 3],
        /// Per-vertex data (three each).
        data: VertexData,
    },
    /// Planar polygon, n ≥ 3, convex or concave.
    Polygon {
        /// Vertices.
        vertices: Vec<V3>,
        /// Per-vertex data (n each).
        data: VertexData,
    },
    /// Axis-aligned box before its transform.
    Box {
        /// Smallest corner.
        min: V3,
        /// Largest corner.
        max: V3,
    },
    /// Finite cylinder.
    Cylinder {
        /// Centre of the base.
        base: V3,
        /// Centre of the top.
        apex: V3,
        /// Radius > 0.
        radius: f64,
        /// Closed with discs.
        capped: bool,
    },
    /// Truncated cone.
    Cone {
        /// Centre of the base.
        base: V3,
        /// Base radius ≥ 0.
        base_radius: f64,
        /// Centre of the top.
        apex: V3,
        /// Top radius ≥ 0.
        apex_radius: f64,
        /// Closed with discs.
        capped: bool,
    },
    /// Ellipsoid: a unit sphere scaled by `radii` and moved to `center`.
    Ellipsoid {
        /// Centre.
        center: V3,
        /// Semi-axes along x, y, z (> 0).
        radii: V3,
    },
    /// Another scene file, as written; the reader replaces it by a
    /// [`ShapeDesc::Group`] of that scene's objects and lights.
    Scene {
        /// Path, relative to the including file's folder.
        file: String,
    },
    /// A triangle mesh from an OBJ or PLY file. The reader fills in `data`
    /// (shared, so that a scene's description and its copies do not
    /// duplicate the arrays).
    Mesh {
        /// Path, relative to the scene file's folder.
        file: String,
        /// Interpolate the file's vertex normals (else flat shading).
        smooth: bool,
        /// The file's contents, once read.
        data: Option<std::sync::Arc<crate::formats::mesh_data::MeshData>>,
    },
    /// Spheres at the vertices of a PLY point cloud, with the file's
    /// per-vertex `radius` and colours. The reader fills in `data`.
    Spheres {
        /// Path, relative to the scene file's folder.
        file: String,
        /// One radius for every sphere (overrides the file's `radius`).
        radius: Option<f64>,
        /// The file's points, once read.
        data: Option<std::sync::Arc<crate::formats::ply::PlyPoints>>,
    },
    /// Spheres read in bulk (the `s` lines of an NFF file between two other
    /// primitives, with one material): sphere `k` stands for what a
    /// `sphere` object would be in its place, so it numbers object (in a
    /// scene) or primitive (in an included scene's group) `k` after the
    /// list's own. Readers make it; scene files have no such type.
    SphereList {
        /// The spheres, in file order.
        spheres: std::sync::Arc<crate::shapes::SphereStore>,
    },
    /// General quadric Ax²+By²+Cz²+Dxy+Exz+Fyz+Gx+Hy+Iz+J = 0 clipped to a box.
    Quadric {
        /// [A, B, C, D, E, F, G, H, I, J].
        coefficients: [f64; 10],
        /// The clip box's smallest corner (object space).
        min: V3,
        /// The clip box's largest corner.
        max: V3,
    },
    /// Torus about +Y, centred at the origin.
    Torus {
        /// Radius of the ring (> 0).
        major_radius: f64,
        /// Radius of the tube (> 0).
        minor_radius: f64,
    },
    /// Barr's superellipsoid with +Y as its polar axis.
    Superquadric {
        /// Semi-axes a, b, c (> 0).
        radii: V3,
        /// [e1, e2] (> 0).
        exponents: [f64; 2],
    },
    /// Bicubic Bézier patches: 16 control points given inline, or a patch
    /// file that the reader fills into `patches`.
    BezierPatch {
        /// The patch file, if the patches come from one.
        file: Option<String>,
        /// The patches, 16 control points each, row-major (read from `file`,
        /// or the object's `points`).
        patches: Option<std::sync::Arc<Vec<[V3; 16]>>>,
    },
    /// The surface f(x, y, z) = 0 inside a box.
    Implicit {
        /// The expression f.
        function: String,
        /// The box's smallest corner (object space).
        min: V3,
        /// The box's largest corner.
        max: V3,
    },
    /// The geometry of `[define.NAME]`, placed by this object's transform.
    Instance {
        /// The definition's name.
        of: String,
    },
    /// Objects and lights of an included scene, placed together by the
    /// including object's transform; member `i` is primitive `i` of the object.
    Group {
        /// The included objects (their materials renamed into the including scene).
        objects: Vec<ObjectDesc>,
        /// The included lights.
        lights: Vec<LightDesc>,
    },
}

impl ShapeDesc {
    /// How many objects (or group members) this shape stands for: one,
    /// except for a [`ShapeDesc::SphereList`], one per sphere.
    pub fn object_count(&self) -> usize {
        match self {
            ShapeDesc::SphereList { spheres } => spheres.len(),
            _ => 1,
        }
    }

    /// The type name used in scene files.
    pub fn type_name(&self) -> &'static str {
        match self {
            ShapeDesc::Sphere { .. } | ShapeDesc::SphereList { .. } => "sphere",
            ShapeDesc::Plane { .. } => "plane",
            ShapeDesc::Triangle { .. } => "triangle",
            ShapeDesc::Polygon { .. } => "polygon",
            ShapeDesc::Box { .. } => "box",
            ShapeDesc::Cylinder { .. } => "cylinder",
            ShapeDesc::Cone { .. } => "cone",
            ShapeDesc::Ellipsoid { .. } => "ellipsoid",
            ShapeDesc::Scene { .. } | ShapeDesc::Group { .. } => "scene",
            ShapeDesc::Mesh { .. } => "mesh",
            ShapeDesc::Spheres { .. } => "spheres",
            ShapeDesc::Quadric { .. } => "quadric",
            ShapeDesc::Torus { .. } => "torus",
            ShapeDesc::Superquadric { .. } => "superquadric",
            ShapeDesc::BezierPatch { .. } => "bezier_patch",
            ShapeDesc::Implicit { .. } => "implicit",
            ShapeDesc::Instance { .. } => "instance",
        }
    }
}

// ---- Native (TOML/JSON) object schema -------------------------------------
//
// An `[[objects]]` table is read key by key rather than through a serde
// tagged enum: a tagged enum buffers the whole table first, which loses the
// position of each value, so an error would point at the table's header
// instead of the bad value. Every key has one meaning whatever the object
// type, so each value is checked as it is read, inside its own
// deserialiser, and the parser's error carries the value's line and column.

/// How the value of one object key is read and checked.
#[derive(Clone, Copy)]
enum Kind {
    Colour,
    Vec3,
    NonZeroVec3,
    PositiveVec3,
    Positive,
    NonNegative,
    Bool,
    Points,
    Colours,
    Uvs,
    Text,
    Transform,
    Coefficients,
    Exponents,
    Bounds,
}

/// The value of one object key.
enum Value {
    V3(V3),
    Number(f64),
    Bool(bool),
    Points(Vec<V3>),
    Uvs(Vec<[f64; 2]>),
    Text(String),
    Transform(Vec<TransformStep>),
    Numbers(Vec<f64>),
    Bounds(V3, V3),
}

/// Object keys and how each is read.
const OBJECT_KEYS: &[(&str, Kind)] = &[
    ("center", Kind::Vec3),
    ("radius", Kind::Positive),
    ("point", Kind::Vec3),
    ("normal", Kind::NonZeroVec3),
    ("vertices", Kind::Points),
    ("normals", Kind::Points),
    ("colors", Kind::Colours),
    ("uvs", Kind::Uvs),
    ("min", Kind::Vec3),
    ("max", Kind::Vec3),
    ("base", Kind::Vec3),
    ("apex", Kind::Vec3),
    ("capped", Kind::Bool),
    ("smooth", Kind::Bool),
    ("base_radius", Kind::NonNegative),
    ("apex_radius", Kind::NonNegative),
    ("radii", Kind::PositiveVec3),
    ("material", Kind::Text),
    ("transform", Kind::Transform),
    ("file", Kind::Text),
    ("coefficients", Kind::Coefficients),
    ("bounds", Kind::Bounds),
    ("major_radius", Kind::Positive),
    ("minor_radius", Kind::Positive),
    ("exponents", Kind::Exponents),
    ("points", Kind::Points),
    ("function", Kind::Text),
    ("of", Kind::Text),
];

/// Object types built by this version: (name, required keys, optional keys).
const OBJECT_TYPES: &[(&str, &[&str], &[&str])] = &[
    ("sphere", &["center", "radius"], &[]),
    ("plane", &["point", "normal"], &[]),
    ("triangle", &["vertices"], &["normals", "colors", "uvs"]),
    ("polygon", &["vertices"], &["normals", "colors", "uvs"]),
    ("box", &["min", "max"], &[]),
    ("cylinder", &["base", "apex", "radius"], &["capped"]),
    ("cone", &["base", "base_radius", "apex", "apex_radius"], &["capped"]),
    ("ellipsoid", &["center", "radii"], &[]),
    ("scene", &["file"], &[]),
    ("mesh", &["file"], &["smooth"]),
    ("spheres", &["file"], &["radius"]),
    ("quadric", &["coefficients", "bounds"], &[]),
    ("torus", &["major_radius", "minor_radius"], &[]),
    ("superquadric", &["radii", "exponents"], &[]),
    ("bezier_patch", &[], &["points", "file"]),
    ("implicit", &["function", "bounds"], &[]),
    ("instance", &["of"], &[]),
];

/// Keys every object type accepts.
const COMMON_KEYS: &[&str] = &["type", "material", "transform"];

/// Reads one key's value, prefixing any error with the key's name.
struct ValueSeed {
    key: &'static str,
    kind: Kind,
}

impl<'de> de::DeserializeSeed<'de> for ValueSeed {
    type Value = Value;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        let r = match self.kind {
            Kind::Colour => colour(d).map(Value::V3),
            Kind::Vec3 => vec3(d).map(Value::V3),
            Kind::NonZeroVec3 => nonzero_vec3(d).map(Value::V3),
            Kind::PositiveVec3 => positive_vec3(d).map(Value::V3),
            Kind::Positive => positive(d).map(Value::Number),
            Kind::NonNegative => non_negative(d).map(Value::Number),
            Kind::Bool => bool::deserialize(d).map(Value::Bool),
            Kind::Points => vec3_list(d).map(Value::Points),
            Kind::Colours => colour_list(d).map(Value::Points),
            Kind::Uvs => uv_list(d).map(Value::Uvs),
            Kind::Text => String::deserialize(d).map(Value::Text),
            Kind::Transform => Vec::<TransformStep>::deserialize(d).map(Value::Transform),
            Kind::Coefficients => d
                .deserialize_seq(FixedNumbers::<10>("the coefficients [A, B, C, D, E, F, G, H, I, J]"))
                .map(|c| Value::Numbers(c.to_vec())),
            Kind::Exponents => exponents(d).map(|e| Value::Numbers(e.to_vec())),
            Kind::Bounds => BoundsDesc::deserialize(d)
                .and_then(BoundsDesc::checked)
                .map(|b| Value::Bounds(b.min, b.max)),
        };
        r.map_err(|e| de::Error::custom(format!("`{}`: {e}", self.key)))
    }
}

/// Reads a value only to fail on it with `message`, so that the error
/// points at that value.
struct Reject(String);

impl<'de> de::DeserializeSeed<'de> for Reject {
    type Value = ();

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        IgnoredAny::deserialize(d)?;
        Err(de::Error::custom(self.0))
    }
}

/// Checks the `type` string as it is read.
struct TypeSeed;

impl<'de> de::DeserializeSeed<'de> for TypeSeed {
    type Value = usize;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<usize, D::Error> {
        let name = String::deserialize(d)?;
        if let Some(i) = OBJECT_TYPES.iter().position(|(n, _, _)| *n == name) {
            return Ok(i);
        }
        let known: Vec<&str> = OBJECT_TYPES.iter().map(|(n, _, _)| *n).collect();
        Err(de::Error::custom(format!(
            "unknown object type `{name}`: expected one of {}",
            known.join(", ")
        )))
    }
}

struct ObjectVisitor;

impl<'de> Visitor<'de> for ObjectVisitor {
    type Value = ObjectDesc;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object table with a `type`")
    }

    fn visit_map<A: de::MapAccess<'de>>(self, mut map: A) -> Result<ObjectDesc, A::Error> {
        let mut ty: Option<usize> = None;
        let mut values: Vec<(&'static str, Value)> = Vec::new();
        let mut unknown: Option<String> = None;
        while let Some(key) = map.next_key::<String>()? {
            if key == "type" {
                ty = Some(map.next_value_seed(TypeSeed)?);
                continue;
            }
            let Some(&(name, kind)) = OBJECT_KEYS.iter().find(|(k, _)| *k == key) else {
                match ty {
                    Some(t) => {
                        let expected = allowed_keys(t).join(", ");
                        return Err(reject(
                            &mut map,
                            format!("unknown key `{key}`: expected one of {expected}"),
                        ));
                    }
                    None => {
                        // Judged once the type is known (it may be a type
                        // that is not built yet, which deserves that message).
                        unknown.get_or_insert(key);
                        map.next_value::<IgnoredAny>()?;
                        continue;
                    }
                }
            };
            if let Some(t) = ty {
                if !allowed_keys(t).contains(&name) {
                    let type_name = OBJECT_TYPES[t].0;
                    let message = format!(
                        "a {type_name} has no key `{name}`: expected one of {}",
                        allowed_keys(t).join(", ")
                    );
                    return Err(reject(&mut map, message));
                }
            }
            values.push((name, map.next_value_seed(ValueSeed { key: name, kind })?));
        }
        let t = ty.ok_or_else(|| de::Error::missing_field("type"))?;
        if let Some(key) = unknown {
            let expected = allowed_keys(t).join(", ");
            return Err(de::Error::custom(format!(
                "unknown key `{key}`: expected one of {expected}"
            )));
        }
        build_object(t, values)
    }
}

/// An error located at the map's next value.
fn reject<'de, A: de::MapAccess<'de>>(map: &mut A, message: String) -> A::Error {
    match map.next_value_seed(Reject(message.clone())) {
        Err(e) => e,
        Ok(()) => de::Error::custom(message),
    }
}

fn allowed_keys(t: usize) -> Vec<&'static str> {
    let (_, required, optional) = OBJECT_TYPES[t];
    required.iter().chain(optional).chain(COMMON_KEYS).copied().collect()
}

/// Assembles a shape from its checked key values.
fn build_object<E: de::Error>(t: usize, values: Vec<(&'static str, Value)>) -> Result<ObjectDesc, E> {
    let (type_name, required, _) = OBJECT_TYPES[t];
    for key in values.iter().map(|(k, _)| *k) {
        if !allowed_keys(t).contains(&key) {
            return Err(E::custom(format!(
                "a {type_name} has no key `{key}`: expected one of {}",
                allowed_keys(t).join(", ")
            )));
        }
    }
    if let Some(missing) = required.iter().find(|r| !values.iter().any(|(k, _)| k == *r)) {
        return Err(E::custom(format!("a {type_name} needs `{missing}`")));
    }
    let mut material = None;
    let mut file = None;
    let mut transform = Vec::new();
    let mut v3s: BTreeMap<&str, V3> = BTreeMap::new();
    let mut numbers: BTreeMap<&str, f64> = BTreeMap::new();
    let mut lists: BTreeMap<&str, Vec<V3>> = BTreeMap::new();
    let mut uvs = None;
    let mut numbers_list = None;
    let mut bounds = None;
    let mut texts: BTreeMap<&str, String> = BTreeMap::new();
    let mut capped = true;
    let mut smooth = true;
    for (key, value) in values {
        match value {
            Value::V3(v) => {
                v3s.insert(key, v);
            }
            Value::Number(x) => {
                numbers.insert(key, x);
            }
            Value::Bool(b) if key == "smooth" => smooth = b,
            Value::Bool(b) => capped = b,
            Value::Points(p) => {
                lists.insert(key, p);
            }
            Value::Uvs(u) => uvs = Some(u),
            Value::Text(s) if key == "file" => file = Some(s),
            Value::Text(s) if key == "material" => material = Some(s),
            Value::Text(s) => {
                texts.insert(key, s);
            }
            Value::Transform(steps) => transform = steps,
            Value::Numbers(x) => numbers_list = Some(x),
            Value::Bounds(lo, hi) => bounds = Some((lo, hi)),
        }
    }
    let v = |k: &str| v3s[k];
    let n = |k: &str| numbers[k];
    let shape = match type_name {
        "sphere" => ShapeDesc::Sphere {
            center: v("center"),
            radius: n("radius"),
        },
        "plane" => ShapeDesc::Plane {
            point: v("point"),
            normal: v("normal"),
        },
        "triangle" | "polygon" => {
            let vertices = lists.remove("vertices").unwrap_or_default();
            let data = VertexData {
                normals: lists.remove("normals"),
                colors: lists.remove("colors"),
                uvs,
            };
            let count = vertices.len();
            for (what, len) in [
                ("normals", data.normals.as_ref().map(Vec::len)),
                ("colors", data.colors.as_ref().map(Vec::len)),
                ("uvs", data.uvs.as_ref().map(Vec::len)),
            ] {
                if let Some(len) = len.filter(|&l| l != count) {
                    return Err(E::custom(format!(
                        "`{what}` has {len} entries but there are {count} vertices"
                    )));
                }
            }
            if type_name == "triangle" {
                let vertices: [V3; 3] = vertices
                    .try_into()
                    .map_err(|v: Vec<V3>| E::custom(format!("a triangle needs exactly 3 vertices, got {}", v.len())))?;
                ShapeDesc::Triangle { vertices, data }
            } else {
                if count < 3 {
                    return Err(E::custom(format!("a polygon needs at least 3 vertices, got {count}")));
                }
                ShapeDesc::Polygon { vertices, data }
            }
        }
        "box" => {
            let (min, max) = (v("min"), v("max"));
            if (0..3).any(|i| min[i] >= max[i]) {
                return Err(E::custom(format!(
                    "a box needs min < max on every axis, got min {min:?} and max {max:?}"
                )));
            }
            ShapeDesc::Box { min, max }
        }
        "cylinder" => {
            if v("base") == v("apex") {
                return Err(E::custom("a cylinder's base and apex must differ"));
            }
            ShapeDesc::Cylinder {
                base: v("base"),
                apex: v("apex"),
                radius: n("radius"),
                capped,
            }
        }
        "cone" => {
            if v("base") == v("apex") {
                return Err(E::custom("a cone's base and apex must differ"));
            }
            if n("base_radius") == 0.0 && n("apex_radius") == 0.0 {
                return Err(E::custom("a cone needs a positive base_radius or apex_radius"));
            }
            ShapeDesc::Cone {
                base: v("base"),
                base_radius: n("base_radius"),
                apex: v("apex"),
                apex_radius: n("apex_radius"),
                capped,
            }
        }
        "ellipsoid" => ShapeDesc::Ellipsoid {
            center: v("center"),
            radii: v("radii"),
        },
        "scene" => ShapeDesc::Scene {
            file: file.unwrap_or_default(),
        },
        "mesh" => ShapeDesc::Mesh {
            file: file.unwrap_or_default(),
            smooth,
            data: None,
        },
        "spheres" => ShapeDesc::Spheres {
            file: file.unwrap_or_default(),
            radius: numbers.get("radius").copied(),
            data: None,
        },
        "quadric" => {
            let (min, max) = bounds.unwrap_or_default();
            let c = numbers_list.unwrap_or_default();
            ShapeDesc::Quadric {
                coefficients: c.try_into().map_err(|_| E::custom("a quadric needs 10 coefficients"))?,
                min,
                max,
            }
        }
        "torus" => ShapeDesc::Torus {
            major_radius: n("major_radius"),
            minor_radius: n("minor_radius"),
        },
        "superquadric" => {
            let e = numbers_list.unwrap_or_default();
            ShapeDesc::Superquadric {
                radii: v("radii"),
                exponents: e
                    .try_into()
                    .map_err(|_| E::custom("a superquadric needs 2 exponents"))?,
            }
        }
        "bezier_patch" => {
            let points = lists.remove("points");
            match (points, file) {
                (Some(_), Some(_)) => {
                    return Err(E::custom("a bezier_patch takes `points` or `file`, not both"));
                }
                (None, None) => return Err(E::custom("a bezier_patch needs `points` (16 control points) or `file`")),
                (Some(points), None) => {
                    let count = points.len();
                    let points: [V3; 16] = points.try_into().map_err(|_| {
                        E::custom(format!(
                            "`points`: a bezier_patch needs 16 control points (4 × 4, row by row), got {count}"
                        ))
                    })?;
                    ShapeDesc::BezierPatch {
                        file: None,
                        patches: Some(std::sync::Arc::new(vec![points])),
                    }
                }
                (None, Some(file)) => ShapeDesc::BezierPatch {
                    file: Some(file),
                    patches: None,
                },
            }
        }
        "implicit" => {
            let (min, max) = bounds.unwrap_or_default();
            ShapeDesc::Implicit {
                function: texts.remove("function").unwrap_or_default(),
                min,
                max,
            }
        }
        "instance" => ShapeDesc::Instance {
            of: texts.remove("of").unwrap_or_default(),
        },
        other => unreachable!("OBJECT_TYPES lists `{other}` but build_object does not build it"),
    };
    Ok(ObjectDesc {
        shape,
        material,
        transform,
    })
}

impl<'de> Deserialize<'de> for ObjectDesc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_map(ObjectVisitor)
    }
}

// ---- Validating field deserialisers ---------------------------------------

fn check_finite<E: de::Error>(x: f64) -> Result<f64, E> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(E::custom(format!("expected a finite number, got {x}")))
    }
}

fn finite<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    check_finite(f64::deserialize(d)?)
}

fn positive<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let x = finite(d)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(de::Error::custom(format!("expected a positive number, got {x}")))
    }
}

fn non_negative<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let x = finite(d)?;
    if x >= 0.0 {
        Ok(x)
    } else {
        Err(de::Error::custom(format!("expected a number ≥ 0, got {x}")))
    }
}

/// A list of exactly `N` finite numbers, with a message that says so.
struct FixedNumbers<const N: usize>(&'static str);

impl<'de, const N: usize> Visitor<'de> for FixedNumbers<N> {
    type Value = [f64; N];

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "{} (a list of {N} numbers)", self.0)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = [0.0; N];
        let mut n = 0;
        while let Some(x) = seq.next_element::<f64>()? {
            if n < N {
                out[n] = check_finite(x)?;
            }
            n += 1;
        }
        if n != N {
            return Err(de::Error::custom(format!(
                "expected {} (a list of {N} numbers), got {n} number{}",
                self.0,
                if n == 1 { "" } else { "s" }
            )));
        }
        Ok(out)
    }
}

fn vec3<'de, D: Deserializer<'de>>(d: D) -> Result<V3, D::Error> {
    d.deserialize_seq(FixedNumbers::<3>("a vector [x, y, z]"))
}

fn nonzero_vec3<'de, D: Deserializer<'de>>(d: D) -> Result<V3, D::Error> {
    let v = vec3(d)?;
    if v == [0.0; 3] {
        return Err(de::Error::custom("expected a non-zero vector, got [0, 0, 0]"));
    }
    Ok(v)
}

fn positive_vec3<'de, D: Deserializer<'de>>(d: D) -> Result<V3, D::Error> {
    let v = vec3(d)?;
    if v.iter().any(|&x| x <= 0.0) {
        return Err(de::Error::custom(format!("expected three positive numbers, got {v:?}")));
    }
    Ok(v)
}

/// `exponents = [e1, e2]`, both positive.
fn exponents<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    let e = d.deserialize_seq(FixedNumbers::<2>("the exponents [e1, e2]"))?;
    if e.iter().any(|&x| x <= 0.0) {
        return Err(de::Error::custom(format!(
            "superquadric exponents must be positive, got {e:?}"
        )));
    }
    Ok(e)
}

/// `bounds = { min = [..], max = [..] }`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BoundsDesc {
    #[serde(deserialize_with = "vec3")]
    min: V3,
    #[serde(deserialize_with = "vec3")]
    max: V3,
}

impl BoundsDesc {
    fn checked<E: de::Error>(self) -> Result<Self, E> {
        if (0..3).any(|i| self.min[i] >= self.max[i]) {
            return Err(E::custom(format!(
                "bounds need min < max on every axis, got min {:?} and max {:?}",
                self.min, self.max
            )));
        }
        Ok(self)
    }
}

fn colour<'de, D: Deserializer<'de>>(d: D) -> Result<V3, D::Error> {
    let c = d.deserialize_seq(FixedNumbers::<3>("a colour [r, g, b]"))?;
    if c.iter().any(|&x| x < 0.0) {
        return Err(de::Error::custom(format!("colour components must be ≥ 0, got {c:?}")));
    }
    Ok(c)
}

fn matrix<'de, D: Deserializer<'de>>(d: D) -> Result<Box<[f64; 16]>, D::Error> {
    d.deserialize_seq(FixedNumbers::<16>("a 4×4 matrix, row-major"))
        .map(Box::new)
}

/// A list of vectors, each checked like [`vec3`].
fn list_of<'de, D: Deserializer<'de>, const N: usize>(d: D, what: &'static str) -> Result<Vec<[f64; N]>, D::Error> {
    struct Item<const N: usize>([f64; N]);
    struct ItemSeed<const N: usize>(&'static str);
    impl<'de, const N: usize> de::DeserializeSeed<'de> for ItemSeed<N> {
        type Value = Item<N>;
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Item<N>, D::Error> {
            d.deserialize_seq(FixedNumbers::<N>(self.0)).map(Item)
        }
    }
    struct ListVisitor<const N: usize>(&'static str);
    impl<'de, const N: usize> Visitor<'de> for ListVisitor<N> {
        type Value = Vec<[f64; N]>;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            write!(f, "a list of {}", self.0)
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            while let Some(Item(v)) = seq.next_element_seed(ItemSeed::<N>(self.0))? {
                out.push(v);
            }
            Ok(out)
        }
    }
    d.deserialize_seq(ListVisitor::<N>(what))
}

fn vec3_list<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<V3>, D::Error> {
    list_of::<D, 3>(d, "points [x, y, z]")
}

fn colour_list<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<V3>, D::Error> {
    let list = list_of::<D, 3>(d, "colours [r, g, b]")?;
    if list.iter().flatten().any(|&x| x < 0.0) {
        return Err(de::Error::custom("colour components must be ≥ 0"));
    }
    Ok(list)
}

fn uv_list<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<[f64; 2]>, D::Error> {
    list_of::<D, 2>(d, "texture coordinates [u, v]")
}

/// `scale = 2.0` or `scale = [sx, sy, sz]`.
fn scale<'de, D: Deserializer<'de>>(d: D) -> Result<V3, D::Error> {
    struct ScaleVisitor;
    impl<'de> Visitor<'de> for ScaleVisitor {
        type Value = V3;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a number or a list of 3 numbers")
        }
        fn visit_f64<E: de::Error>(self, x: f64) -> Result<V3, E> {
            Ok([check_finite(x)?; 3])
        }
        fn visit_i64<E: de::Error>(self, x: i64) -> Result<V3, E> {
            self.visit_f64(x as f64)
        }
        fn visit_u64<E: de::Error>(self, x: u64) -> Result<V3, E> {
            self.visit_f64(x as f64)
        }
        fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<V3, A::Error> {
            FixedNumbers::<3>("a scale [sx, sy, sz]").visit_seq(seq)
        }
    }
    let s = d.deserialize_any(ScaleVisitor)?;
    if s.contains(&0.0) {
        return Err(de::Error::custom("a scale factor of 0 flattens the object"));
    }
    Ok(s)
}
