//! `Scene::build`: the one place where descriptions become render-ready
//! data — materials resolved to indices, shapes to [`Surface`]s (placed by
//! their transforms), the BVH built.

use super::description::{
    LightDesc, MaterialDesc, ObjectDesc, SceneDescription, ShapeDesc, TextureDesc, TransformStep,
};
use super::mesh_build::mesh_surface;
use super::{Group, Instance, RenderSettings, Scene, SurfaceTag};
use crate::accel::light_buffer::LightBuffer;
use crate::camera::Camera;
use crate::geometry::Aabb;
use crate::math::{Transform, Vec2, Vec3};
use crate::shading::{Light, Material, Texture};
use crate::shapes::polygon::PolygonAttributes;
use crate::shapes::transformed::place;
use crate::shapes::{
    AaBox, BezierPatches, Cone, Cylinder, Implicit, Plane, Polygon, Quadric, Shape, Sphere, SphereSet, SphereStore,
    Superquadric, Surface, Torus, Triangle, VertexAttributes,
};
use glam::DMat4;
use rayon::prelude::*;
use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::Arc;

/// The largest image, in pixels, the renderer agrees to allocate
/// (8192 × 8192 ≈ 67 megapixels). A render holds the film twice (tiles and
/// image, 24 bytes a pixel each), the AOVs (32 bytes a pixel) and the
/// encoder's buffers, about 8 GB at this size with `--aov`.
pub const MAX_PIXELS: u64 = 8192 * 8192;

/// Why a description cannot be built; `path` says where, in the terms of
/// the native format (e.g. `objects[3].material`), so that readers can turn
/// it into a file position.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{path}: {message}")]
pub struct BuildError {
    /// Dotted path to the offending value.
    pub path: String,
    /// What is wrong.
    pub message: String,
}

fn err(path: impl Into<String>, message: impl Into<String>) -> BuildError {
    BuildError {
        path: path.into(),
        message: message.into(),
    }
}

fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::from_array(a)
}

impl Scene {
    /// Builds a scene from its description.
    ///
    /// The BVH build runs in the current rayon pool: to bound its threads,
    /// call this inside `ThreadPool::install` (as the command line does for
    /// `--threads`); [`Scene::build_threads`] says how many it had.
    pub fn build(desc: &SceneDescription) -> Result<Scene, BuildError> {
        let types = object_types(&desc.objects);
        Self::build_objects(desc, desc.objects.iter().map(Cow::Borrowed), types)
    }

    /// [`Scene::build`], consuming the description: each object's
    /// description is dropped once its surface is made, and the list before
    /// the BVH is built, so that ten thousand instances do not hold their
    /// descriptions and their surfaces at once.
    pub fn build_owned(mut desc: SceneDescription) -> Result<Scene, BuildError> {
        let objects = std::mem::take(&mut desc.objects);
        let types = object_types(&objects);
        Self::build_objects(&desc, objects.into_iter().map(Cow::Owned), types)
    }

    /// Builds `desc` with `objects` (of `object_types`) in place of its own.
    fn build_objects<'o>(
        desc: &SceneDescription,
        objects: impl ExactSizeIterator<Item = Cow<'o, ObjectDesc>>,
        object_types: Vec<(&'static str, usize)>,
    ) -> Result<Scene, BuildError> {
        if desc.version != 1 {
            return Err(err(
                "version",
                format!(
                    "unsupported scene format version {} (this raycaster reads version 1)",
                    desc.version
                ),
            ));
        }
        let image = &desc.image;
        if image.width == 0 || image.height == 0 {
            return Err(err(
                "image",
                format!(
                    "width and height must be at least 1, got {} × {}",
                    image.width, image.height
                ),
            ));
        }
        let pixels = image.width as u64 * image.height as u64;
        if pixels > MAX_PIXELS {
            return Err(err(
                "image",
                format!(
                    "{} × {} = {pixels} pixels is more than the limit of {MAX_PIXELS} pixels (8192 × 8192)",
                    image.width, image.height
                ),
            ));
        }
        if image.samples == 0 {
            return Err(err("image.samples", "samples must be at least 1"));
        }
        if image.samples > 65536 {
            return Err(err(
                "image.samples",
                format!("{} samples per pixel is more than the limit of 65536", image.samples),
            ));
        }
        if desc.render.max_depth == 0 || desc.render.max_depth > 64 {
            return Err(err(
                "render.max_depth",
                format!("max_depth must be between 1 and 64, got {}", desc.render.max_depth),
            ));
        }
        let c = &desc.camera;
        let camera = Camera::new(v3(c.eye), v3(c.look_at), v3(c.up), c.fov, image.width, image.height)
            .map_err(|e| err("camera", e.to_string()))?;

        // Material 0 is the default; names map to indices.
        let mut materials = vec![Material::default()];
        let mut by_name: HashMap<&str, u32> = HashMap::new();
        for (name, m) in &desc.materials {
            let built = material(m).map_err(|e| err(format!("materials.{name}.texture"), e))?;
            if name == "default" {
                // Overriding the default material is allowed.
                materials[0] = built;
                continue;
            }
            by_name.insert(name.as_str(), materials.len() as u32);
            materials.push(built);
        }

        let lights = desc
            .lights
            .iter()
            .enumerate()
            .map(|(i, l)| light(l).map_err(|m| err(format!("lights[{i}]"), m)))
            .collect::<Result<Vec<_>, _>>()?;

        let mut builder = Builder {
            desc,
            materials,
            by_name,
            defines: HashMap::new(),
            patches: HashMap::new(),
            quadrics: HashMap::new(),
            building: Vec::new(),
        };
        let mut lights = lights;
        let ((bounded, unbounded), _) = builder.objects(objects, "objects", Some(&mut lights))?;
        let materials = builder.materials;
        let geometry = Group::new(bounded, unbounded);
        let has_transmissive = materials.iter().any(|m| m.transmit > 0.0);
        let (light_buffers, listed_bounds) = light_buffers(&geometry, &lights);
        Ok(Scene {
            camera,
            settings: RenderSettings {
                width: image.width,
                height: image.height,
                samples: image.samples,
                background: v3(image.background),
                ambient: v3(desc.render.ambient),
                shadows: desc.render.shadows,
                max_depth: desc.render.max_depth,
            },
            materials,
            lights,
            geometry,
            light_buffers,
            listed_bounds,
            has_transmissive,
            object_types,
        })
    }
}

/// The type names of `objects` with their counts, runs of one type merged
/// (for `raycaster info`).
fn object_types(objects: &[ObjectDesc]) -> Vec<(&'static str, usize)> {
    let mut types: Vec<(&'static str, usize)> = Vec::new();
    for o in objects {
        let (name, n) = (o.shape.type_name(), o.shape.object_count());
        match types.last_mut() {
            Some((last, count)) if *last == name => *count += n,
            _ => types.push((name, n)),
        }
    }
    types
}

/// Surfaces below which a scene's lights get no light buffer (the walk of
/// a small BVH costs little).
const LIGHT_BUFFER_MIN_SURFACES: usize = 16;

/// The mean [`Surface::test_cost`] below which a scene's lights get no
/// light buffer: against spheres, polygons and cylinders the walk with
/// their cheap tests does as well, and the buffers' build (milliseconds
/// per light for thousands of surfaces) made the SPD's tree, lattice and
/// rings 4–10 % slower; 10 000 instances (3.0 each, a walk of their own)
/// of balls.nff rendered 23 % slower. Tori (5.5 under a transform),
/// placed Bézier patch sets (3.5), superquadrics and implicit surfaces
/// gain.
const LIGHT_BUFFER_MIN_COST: f64 = 3.5;

/// Cells along each edge of a light buffer's faces, finest first: the
/// coarser ones serve a light whose buffer would not fit its budget. At
/// 128 a cell spans under 0.7°; 256 gained little more (the tori scene
/// −5 % against −12 % at 128, its buffers 4 times larger and out of the
/// caches), 64 lost on small objects (the superquadrics −4 % against −7 %).
const LIGHT_BUFFER_RESOLUTIONS: [usize; 3] = [128, 64, 32];

/// A light buffer for each point light (see `accel::light_buffer`), where
/// the group has enough bounded surfaces and dear enough ones, at the
/// finest resolution whose entries fit 16 a surface plus a million, and at
/// most 8 M (64 MB); past that the BVH walk serves the light. Built in parallel, one light per
/// task (each build also spreads its surfaces over the pool).
fn light_buffers(geometry: &Group, lights: &[Light]) -> (Vec<Option<LightBuffer>>, Vec<Aabb>) {
    let (bounds, cost) = geometry.surface_bounds();
    if bounds.len() < LIGHT_BUFFER_MIN_SURFACES || cost < LIGHT_BUFFER_MIN_COST {
        return (vec![None; lights.len()], Vec::new());
    }
    let budget = (16 * bounds.len() + (1 << 20)).min(1 << 23);
    let buffers: Vec<Option<LightBuffer>> = lights
        .par_iter()
        .map(|l| match *l {
            Light::Point { position, .. } => LIGHT_BUFFER_RESOLUTIONS
                .iter()
                .find_map(|&res| LightBuffer::build(position, &bounds, res, budget)),
            Light::Directional { .. } => None,
        })
        .collect();
    if buffers.iter().all(Option::is_none) {
        return (buffers, Vec::new());
    }
    (buffers, bounds)
}

/// Lists of surfaces to put in a [`Group`]: (bounded, unbounded).
type Surfaces = (Vec<(Surface, SurfaceTag)>, Vec<(Surface, SurfaceTag)>);

/// What building objects needs: the materials (which meshes extend) and
/// the definitions, each built once, when an instance first names it.
struct Builder<'a> {
    desc: &'a SceneDescription,
    materials: Vec<Material>,
    by_name: HashMap<&'a str, u32>,
    defines: HashMap<&'a str, Arc<Group>>,
    /// Patch sets built so far, by the address of their control points.
    patches: HashMap<usize, Arc<BezierPatches>>,
    /// Quadrics built so far, by the bits of their coefficients and box:
    /// the tight box of each shape is searched for once, however many
    /// objects repeat it (then scaled and moved with each).
    quadrics: HashMap<[u64; 16], Quadric>,
    /// Definitions being built, outermost first (to refuse recursion).
    building: Vec<&'a str>,
}

impl<'a> Builder<'a> {
    /// The surfaces of `objects`, whose paths start with `prefix`
    /// (`objects`, or `define.NAME.objects`). The lights of included scenes
    /// go to `lights`; a definition (`lights` = `None`) places geometry only.
    ///
    /// In the scene, a surface's tag is its object's number and, for an
    /// included scene, its member's; in a definition, the primitive number
    /// runs on over the whole definition (a mesh counts its triangles), so
    /// that an instance's `prim` names one primitive of its definition. An
    /// object's number is its index, except that a sphere list counts as
    /// one object (or member) per sphere.
    fn objects<'o>(
        &mut self,
        objects: impl ExactSizeIterator<Item = Cow<'o, ObjectDesc>>,
        prefix: &str,
        mut lights: Option<&mut Vec<Light>>,
    ) -> Result<(Surfaces, u32), BuildError> {
        let running = lights.is_none();
        let mut next_primitive = 0u32;
        let mut next_object = 0u32;
        let mut bounded: Vec<(Surface, SurfaceTag)> = Vec::with_capacity(objects.len());
        let mut unbounded = Vec::new();
        for (i, obj) in objects.enumerate() {
            // An included scene is one object whose members are its primitives,
            // copied to append the including object's transform.
            let members: Vec<Cow<ObjectDesc>> = match &obj.shape {
                ShapeDesc::Group {
                    objects,
                    lights: group_lights,
                } => {
                    let t =
                        transform(&obj.transform).map_err(|m| err(format!("{prefix}[{i}]"), format!("scene: {m}")))?;
                    if let Some(lights) = lights.as_deref_mut() {
                        for (k, l) in group_lights.iter().enumerate() {
                            let placed = light(l).map_err(|m| err(format!("{prefix}[{i}].lights[{k}]"), m))?;
                            lights.push(placed_light(placed, &t));
                        }
                    }
                    objects
                        .iter()
                        .map(|o| {
                            let mut o = o.clone();
                            o.transform.extend(obj.transform.iter().cloned());
                            Cow::Owned(o)
                        })
                        .collect()
                }
                ShapeDesc::Scene { file } => {
                    return Err(err(
                        format!("{prefix}[{i}]"),
                        format!("the scene `{file}` was not read in"),
                    ));
                }
                _ => Vec::new(),
            };
            let is_group = matches!(obj.shape, ShapeDesc::Group { .. });
            let count = obj.shape.object_count();
            // Anything but an included scene is its own one member, moved
            // (an owned description is dropped once its surface is made).
            let members = if is_group { members } else { vec![obj] };
            // The error path, built only when there is an error.
            let path = |j: usize| {
                if is_group {
                    format!("{prefix}[{i}] (scene member {j})")
                } else {
                    format!("{prefix}[{i}]")
                }
            };
            let object = next_object;
            next_object = next_object.saturating_add(u32::try_from(count).unwrap_or(u32::MAX));
            let mut next_member = 0u32;
            for (j, member) in members.iter().enumerate() {
                let (surface, material) = self.member(member, &|| path(j))?;
                let list = matches!(member.shape, ShapeDesc::SphereList { .. });
                let tag = SurfaceTag {
                    object,
                    primitive: if running {
                        next_primitive
                    } else if is_group {
                        next_member
                    } else {
                        0
                    },
                    material,
                    // A list of spheres at the top of a scene numbers objects.
                    objects_per_primitive: list && !running && !is_group,
                };
                next_member =
                    next_member.saturating_add(u32::try_from(member.shape.object_count()).unwrap_or(u32::MAX));
                next_primitive = next_primitive.saturating_add(primitive_count(&surface));
                if surface.bounds().is_finite() {
                    bounded.push((surface, tag));
                } else {
                    unbounded.push((surface, tag));
                }
            }
        }
        Ok(((bounded, unbounded), next_primitive))
    }

    /// One object's surface and material index.
    fn member(&mut self, member: &ObjectDesc, path: &dyn Fn() -> String) -> Result<(Surface, u32), BuildError> {
        let material = match member.material.as_deref() {
            None | Some("default") => 0,
            Some(name) => *self.by_name.get(name).ok_or_else(|| {
                let known: Vec<&str> = self.desc.materials.keys().map(String::as_str).collect();
                err(
                    format!("{}.material", path()),
                    format!(
                        "unknown material `{name}` (defined: {})",
                        if known.is_empty() {
                            "none".to_string()
                        } else {
                            known.join(", ")
                        }
                    ),
                )
            })?,
        };
        let placed = |what: &str| -> Result<Option<Transform>, BuildError> {
            if member.transform.is_empty() {
                return Ok(None);
            }
            transform(&member.transform)
                .map(Some)
                .map_err(|m| err(path(), format!("{what}: {m}")))
        };
        Ok(match &member.shape {
            ShapeDesc::Mesh { file, smooth, data } => {
                let data = data
                    .as_ref()
                    .ok_or_else(|| err(path(), format!("the mesh `{file}` was not read in")))?;
                let t = placed("mesh")?;
                let given = member.material.is_some().then_some(material);
                mesh_surface(data, *smooth, t.as_ref(), given, &mut self.materials)
                    .map_err(|m| err(path(), format!("mesh `{file}`: {m}")))?
            }
            ShapeDesc::Spheres { file, radius, data } => {
                let data = data
                    .as_ref()
                    .ok_or_else(|| err(path(), format!("the point cloud `{file}` was not read in")))?;
                let s = sphere_set(data, *radius).map_err(|m| err(path(), format!("spheres `{file}`: {m}")))?;
                (placed_surface(s, placed("spheres")?), material)
            }
            ShapeDesc::SphereList { spheres } => {
                let set = SphereSet::from_store(spheres, &[]).ok_or_else(|| err(path(), "an empty sphere list"))?;
                (
                    placed_surface(Surface::Spheres(Arc::new(set)), placed("sphere")?),
                    material,
                )
            }
            ShapeDesc::Quadric { coefficients, min, max } => {
                let mut key = [0u64; 16];
                for (k, x) in coefficients.iter().chain(min).chain(max).enumerate() {
                    key[k] = x.to_bits();
                }
                let q = match self.quadrics.get(&key) {
                    Some(q) => q.clone(),
                    None => {
                        let bounds = crate::geometry::Aabb::new(v3(*min), v3(*max));
                        let q =
                            Quadric::new(*coefficients, bounds).map_err(|m| err(path(), format!("quadric: {m}")))?;
                        self.quadrics.insert(key, q.clone());
                        q
                    }
                };
                (
                    placed_surface(Surface::Quadric(Box::new(q)), placed("quadric")?),
                    material,
                )
            }
            ShapeDesc::BezierPatch { file, patches } => {
                let patches = patches.as_ref().ok_or_else(|| {
                    let file = file.as_deref().unwrap_or("");
                    err(path(), format!("the patch file `{file}` was not read in"))
                })?;
                // Objects naming one patch file share its patches and BVH.
                let key = Arc::as_ptr(patches) as usize;
                let shared = match self.patches.get(&key) {
                    Some(p) => p.clone(),
                    None => {
                        let built = Arc::new(BezierPatches::new(patches.iter().map(|p| p.map(v3)).collect()));
                        self.patches.insert(key, built.clone());
                        built
                    }
                };
                (
                    placed_surface(Surface::Patches(shared), placed("bezier_patch")?),
                    material,
                )
            }
            ShapeDesc::Instance { of } => {
                let group = self.define(of, &|| format!("{}.of", path()))?;
                let t = placed("instance")?.unwrap_or(Transform::IDENTITY);
                (Surface::Instance(Box::new(Instance::new(group, t))), material)
            }
            _ => {
                let s = surface(member).map_err(|m| err(path(), format!("{}: {m}", member.shape.type_name())))?;
                (s, material)
            }
        })
    }

    /// The group of `[define.NAME]`, built the first time it is named.
    fn define(&mut self, name: &str, path: &dyn Fn() -> String) -> Result<Arc<Group>, BuildError> {
        if let Some(g) = self.defines.get(name) {
            return Ok(g.clone());
        }
        let Some((key, def)) = self.desc.defines.get_key_value(name) else {
            let known: Vec<&str> = self.desc.defines.keys().map(String::as_str).collect();
            return Err(err(
                path(),
                format!(
                    "no definition `{name}` under [define] (defined: {})",
                    if known.is_empty() {
                        "none".to_string()
                    } else {
                        known.join(", ")
                    }
                ),
            ));
        };
        if self.building.contains(&key.as_str()) {
            let chain: Vec<&str> = self.building.iter().copied().chain([key.as_str()]).collect();
            return Err(err(
                path(),
                format!("the definitions are recursive: {}", chain.join(" → ")),
            ));
        }
        if def.objects.is_empty() {
            return Err(err(format!("define.{key}"), "a definition needs at least one object"));
        }
        self.building.push(key);
        let built = self.objects(
            def.objects.iter().map(Cow::Borrowed),
            &format!("define.{key}.objects"),
            None,
        );
        self.building.pop();
        let ((bounded, unbounded), count) = built?;
        let group = Arc::new(Group::new(bounded, unbounded).with_primitive_count(count));
        self.defines.insert(key, group.clone());
        Ok(group)
    }
}

/// How many primitives a surface numbers (a mesh's triangles, a point
/// cloud's spheres; one for a single surface), saturating.
fn primitive_count(s: &Surface) -> u32 {
    let n = match s {
        Surface::Mesh(m) => m.triangle_count(),
        Surface::Spheres(set) => set.len(),
        Surface::Patches(p) => p.patch_count(),
        Surface::Transformed(t) => return primitive_count(&t.inner),
        Surface::Instance(i) => return i.group().primitive_count(),
        _ => 1,
    };
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// `s` under `t`, when there is one.
fn placed_surface(s: Surface, t: Option<Transform>) -> Surface {
    match t {
        Some(t) => place(s, t),
        None => s,
    }
}

/// The render-ready material; an image texture must have been loaded by
/// the reader (building reads no file).
fn material(m: &MaterialDesc) -> Result<Material, String> {
    Ok(Material {
        color: v3(m.color),
        ambient: m.ambient,
        diffuse: m.diffuse,
        specular: m.specular,
        shininess: m.shininess,
        specular_color: v3(m.specular_color),
        reflect: m.reflect,
        transmit: m.transmit,
        ior: m.ior,
        texture: match &m.texture {
            None => Texture::Solid,
            Some(TextureDesc::Checker { even, odd, scale }) => Texture::Checker {
                even: v3(*even),
                odd: v3(*odd),
                scale: *scale,
            },
            Some(TextureDesc::Image(image)) => match &image.data {
                Some(data) => Texture::Image {
                    image: data.clone(),
                    tint: Vec3::ONE,
                },
                None => {
                    return Err(format!(
                        "the image `{}` was not loaded: a description made in code must fill `ImageRef::data` \
                         (the scene readers in `formats` do)",
                        image.file
                    ))
                }
            },
        },
    })
}

/// A light moved by an including object's transform.
fn placed_light(l: Light, t: &Transform) -> Light {
    match l {
        Light::Point { position, radiance } => Light::Point {
            position: t.point_to_world(position),
            radiance,
        },
        Light::Directional { to_light, radiance } => Light::Directional {
            to_light: t.vector_to_world(to_light).normalize(),
            radiance,
        },
    }
}

fn light(l: &LightDesc) -> Result<Light, String> {
    Ok(match l {
        LightDesc::Point {
            position,
            color,
            intensity,
        } => Light::Point {
            position: v3(*position),
            radiance: v3(*color) * *intensity,
        },
        LightDesc::Directional {
            direction,
            color,
            intensity,
        } => {
            let d = v3(*direction);
            if d.length_squared() == 0.0 {
                return Err("a directional light needs a non-zero direction".into());
            }
            Light::Directional {
                to_light: -d.normalize(),
                radiance: v3(*color) * *intensity,
            }
        }
    })
}

/// The object's transform, composed from its steps (first step first).
fn transform(steps: &[TransformStep]) -> Result<Transform, String> {
    let mut m = DMat4::IDENTITY;
    for (k, step) in steps.iter().enumerate() {
        let s = match step {
            TransformStep::Scale(s) => DMat4::from_scale(v3(*s)),
            TransformStep::Translate(t) => DMat4::from_translation(v3(*t)),
            TransformStep::Rotate { axis, degrees } => {
                let a = v3(*axis);
                if a.length_squared() == 0.0 {
                    return Err(format!("transform[{k}]: the rotation axis is zero"));
                }
                DMat4::from_axis_angle(a.normalize(), degrees.to_radians())
            }
            TransformStep::Matrix(r) => {
                if r[12..16] != [0.0, 0.0, 0.0, 1.0] {
                    return Err(format!("transform[{k}]: the matrix's last row must be 0 0 0 1"));
                }
                // Row-major in the file; glam is column-major.
                DMat4::from_cols_array(r).transpose()
            }
        };
        m = s * m;
    }
    Transform::from_matrix(m).ok_or_else(|| "the transform is singular (it flattens the object)".to_string())
}

fn to_vec2(a: &[[f64; 2]]) -> Vec<Vec2> {
    a.iter().map(|&[u, v]| Vec2::new(u, v)).collect()
}

fn to_vec3(a: &[[f64; 3]]) -> Vec<Vec3> {
    a.iter().map(|&p| v3(p)).collect()
}

/// Builds the surface of an object; the error message completes
/// "<type> ...".
fn surface(obj: &ObjectDesc) -> Result<Surface, String> {
    let s = match &obj.shape {
        ShapeDesc::Sphere { center, radius } => Surface::Sphere(Sphere::new(v3(*center), *radius)),
        ShapeDesc::Plane { point, normal } => Surface::Plane(Plane::new(v3(*point), v3(*normal))),
        ShapeDesc::Triangle { vertices, data } => {
            let three = |v: &Vec<[f64; 3]>| -> [Vec3; 3] { [v3(v[0]), v3(v[1]), v3(v[2])] };
            let attributes = VertexAttributes {
                normals: data.normals.as_ref().map(three),
                colors: data.colors.as_ref().map(three),
                uvs: data.uvs.as_ref().map(|t| {
                    let t = to_vec2(t);
                    [t[0], t[1], t[2]]
                }),
            };
            Surface::Triangle(Triangle::with_attributes(vertices.map(v3), Some(attributes)))
        }
        ShapeDesc::Polygon { vertices, data } => {
            let attributes = PolygonAttributes {
                normals: data.normals.as_deref().map(to_vec3),
                colors: data.colors.as_deref().map(to_vec3),
                uvs: data.uvs.as_deref().map(to_vec2),
            };
            let poly = Polygon::with_attributes(to_vec3(vertices), attributes).map_err(|e| e.to_string())?;
            Surface::Polygon(Box::new(poly))
        }
        ShapeDesc::Box { min, max } => Surface::Box(AaBox::new(v3(*min), v3(*max))),
        ShapeDesc::Cylinder {
            base,
            apex,
            radius,
            capped,
        } => Surface::Cylinder(Box::new(Cylinder::new(v3(*base), v3(*apex), *radius, *capped))),
        ShapeDesc::Cone {
            base,
            base_radius,
            apex,
            apex_radius,
            capped,
        } => Surface::Cone(Box::new(Cone::new(
            v3(*base),
            *base_radius,
            v3(*apex),
            *apex_radius,
            *capped,
        ))),
        ShapeDesc::Scene { .. }
        | ShapeDesc::Group { .. }
        | ShapeDesc::Mesh { .. }
        | ShapeDesc::Spheres { .. }
        | ShapeDesc::SphereList { .. }
        | ShapeDesc::Instance { .. }
        | ShapeDesc::BezierPatch { .. }
        | ShapeDesc::Quadric { .. } => {
            // (Quadrics: built once per distinct shape, in `Builder::member`.)
            return Err("cannot be a single surface (it is expanded by the scene builder)".into());
        }
        ShapeDesc::Torus {
            major_radius,
            minor_radius,
        } => Surface::Torus(Torus::new(*major_radius, *minor_radius)),
        ShapeDesc::Superquadric { radii, exponents } => {
            Surface::Superquadric(Box::new(Superquadric::new(v3(*radii), *exponents)))
        }
        ShapeDesc::Implicit { function, min, max } => {
            let bounds = crate::geometry::Aabb::new(v3(*min), v3(*max));
            let f = Implicit::new(function, bounds).map_err(|e| format!("`function`: {e}"))?;
            Surface::Implicit(Arc::new(f))
        }
        ShapeDesc::Ellipsoid { center, radii } => {
            let m = DMat4::from_translation(v3(*center)) * DMat4::from_scale(v3(*radii));
            let t = Transform::from_matrix(m).ok_or("radii must be positive")?;
            place(Surface::Sphere(Sphere::new(Vec3::ZERO, 1.0)), t)
        }
    };
    if obj.transform.is_empty() {
        return Ok(s);
    }
    let t = transform(&obj.transform)?;
    Ok(place(s, t))
}

/// The sphere set of a point cloud: the file's radii, or `radius` for all.
fn sphere_set(points: &crate::formats::ply::PlyPoints, radius: Option<f64>) -> Result<Surface, String> {
    if radius.is_none() && points.radii.is_empty() {
        return Err("the file's vertices have no `radius` property: give the object a `radius`".into());
    }
    // The file's `f32` values, kept in `f32` (exact) unless `radius` needs more.
    let mut spheres = SphereStore::default();
    for (k, c) in points.centers.iter().enumerate() {
        let r = radius.unwrap_or_else(|| points.radii[k] as f64);
        if r.is_nan() || r <= 0.0 {
            return Err(format!("vertex {k} has radius {r}: radii must be positive"));
        }
        spheres.push(Sphere::new(Vec3::new(c[0] as f64, c[1] as f64, c[2] as f64), r));
    }
    let set = SphereSet::from_store(&spheres, &points.colors).ok_or("the file has no vertices")?;
    Ok(Surface::Spheres(std::sync::Arc::new(set)))
}
