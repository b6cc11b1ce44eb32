//! Scene file readers, chosen by extension. Each produces a
//! [`SceneDescription`]; nothing after this step knows the file's format.

pub mod bare_mesh;
pub mod locate;
pub mod mesh_data;
pub mod mesh_file;
pub mod native;
pub mod nff;
pub mod obj;
pub mod patch_file;
pub mod ply;
mod toml_split;

use crate::scene::description::{ObjectDesc, ShapeDesc, TextureDesc};
use crate::scene::{Scene, SceneDescription};
use crate::shading::TextureCache;
use crate::SceneError;
use locate::Syntax;
use std::path::Path;

/// The built-in showcase scene (TOML), rendered when no scene is given.
pub const SHOWCASE: &str = include_str!("../../../../examples/scenes/showcase.toml");
/// The name under which the showcase appears in messages.
pub const SHOWCASE_NAME: &str = "(built-in) showcase.toml";

/// A scene file read into its description, with its text kept so that
/// later errors can still point into it.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// The description.
    pub description: SceneDescription,
    source: String,
    syntax: Option<Syntax>,
    /// For formats without a path locator (NFF): the line of each object.
    object_lines: Vec<usize>,
    file: std::path::PathBuf,
    /// For a bare mesh file: the box its default camera is fitted to, for
    /// whatever image size the description ends up with.
    fit_camera_to: Option<([f32; 3], [f32; 3])>,
    /// Patch files read so far, so that objects naming the same file share
    /// one copy (and, when built, one BVH).
    patch_files: std::collections::HashMap<std::path::PathBuf, std::sync::Arc<Vec<[[f64; 3]; 16]>>>,
}

impl LoadedScene {
    /// Builds the scene; an error points at the offending place in the file
    /// when the format allows.
    pub fn build(&self) -> Result<Scene, SceneError> {
        let result = match self.fit_camera_to {
            Some(fit) => {
                let mut d = self.description.clone();
                refit(&mut d, fit);
                Scene::build(&d)
            }
            None => Scene::build(&self.description),
        };
        result.map_err(|e| located(e, &self.source, self.syntax, &self.object_lines, &self.file))
    }

    /// [`LoadedScene::build`], handing the description over to the build
    /// (see [`Scene::build_owned`]): what a renderer that is done with the
    /// description calls.
    pub fn into_scene(self) -> Result<Scene, SceneError> {
        let mut description = self.description;
        if let Some(fit) = self.fit_camera_to {
            refit(&mut description, fit);
        }
        Scene::build_owned(description)
            .map_err(|e| located(e, &self.source, self.syntax, &self.object_lines, &self.file))
    }
}

/// Fits a bare mesh's camera, and its first light at the eye, to the box
/// `(lo, hi)` for the description's image size.
fn refit(d: &mut SceneDescription, (lo, hi): ([f32; 3], [f32; 3])) {
    d.camera = bare_mesh::fitted_camera(lo, hi, d.image.width.max(1), d.image.height.max(1));
    if let Some(crate::scene::description::LightDesc::Point { position, .. }) = d.lights.first_mut() {
        *position = d.camera.eye;
    }
}

/// A build error with its place in the file, where the format allows.
fn located(
    e: crate::scene::BuildError,
    source: &str,
    syntax: Option<Syntax>,
    object_lines: &[usize],
    file: &Path,
) -> SceneError {
    match syntax {
        Some(s) => {
            let message = format!("{}: {}", e.path, e.message);
            match locate::locate(source, s, &e.path) {
                Some((line, col)) => SceneError::at(file, line, Some(col), message),
                None => SceneError::new(file, message),
            }
        }
        // NFF: the primitive's line, in NFF's own terms.
        None => match object_index(&e.path).and_then(|i| object_lines.get(i)) {
            Some(&line) => SceneError::at(file, line, None, e.message),
            None => SceneError::new(file, e.message),
        },
    }
}

/// Parses scene text whose format is given by `file`'s extension; `scene`
/// objects, `mesh` files and image textures are read in from their files
/// (relative to `file`'s folder), each image file once.
pub fn parse(source: String, file: &Path) -> Result<LoadedScene, SceneError> {
    let mut loaded = parse_without_includes(source, file)?;
    loaded.expand_includes(0, &mut TextureCache::new())?;
    Ok(loaded)
}

fn parse_without_includes(source: String, file: &Path) -> Result<LoadedScene, SceneError> {
    let ext = file.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let mut object_lines = Vec::new();
    let (description, syntax) = match ext.as_deref() {
        Some("toml") => (native::parse_toml(&source, file)?, Some(Syntax::Toml)),
        Some("json") => (native::parse_json(&source, file)?, Some(Syntax::Json)),
        Some("nff") => {
            let (d, lines) = nff::parse_nff_with_lines(&source, file)?;
            object_lines = lines;
            (d, None)
        }
        other => {
            return Err(SceneError::new(
                file,
                format!(
                    "unknown scene format {}: expected a .toml, .json, .nff, .obj or .ply file",
                    other.map_or("(no extension)".to_string(), |e| format!("`.{e}`"))
                ),
            ))
        }
    };
    Ok(LoadedScene {
        description,
        // Only the path locator of TOML and JSON needs the text later; an
        // NFF file's errors name their lines from `object_lines`.
        source: if syntax.is_some() { source } else { String::new() },
        syntax,
        object_lines,
        file: file.to_path_buf(),
        fit_camera_to: None,
        patch_files: Default::default(),
    })
}

/// How deep `scene` objects may include scenes that include scenes.
const MAX_INCLUDE_DEPTH: usize = 8;

impl LoadedScene {
    /// An error at `path` (e.g. `objects[2].file`) of this file.
    fn error_at(&self, path: &str, message: String) -> SceneError {
        match self.syntax.and_then(|s| locate::locate(&self.source, s, path)) {
            Some((line, col)) => SceneError::at(&self.file, line, Some(col), message),
            None => SceneError::new(&self.file, message),
        }
    }

    /// Loads the image of every image texture of this file's materials
    /// (relative to its folder); an image that cannot be read is an error
    /// at the material's `texture`.
    fn load_textures(&mut self, textures: &mut TextureCache) -> Result<(), SceneError> {
        let dir = self.file.parent().map(Path::to_path_buf).unwrap_or_default();
        let names: Vec<String> = self.description.materials.keys().cloned().collect();
        for name in names {
            let Some(TextureDesc::Image(image)) = &self.description.materials[&name].texture else {
                continue;
            };
            if image.data.is_some() {
                continue;
            }
            let path = dir.join(&image.file);
            let loaded = textures.load(&path).map_err(|e| {
                let at = format!("materials.{name}.texture");
                let message = format!("{at}: cannot read the image texture `{}`: {e}", path.display());
                self.error_at(&at, message)
            })?;
            if let Some(m) = self.description.materials.get_mut(&name) {
                if let Some(TextureDesc::Image(image)) = &mut m.texture {
                    image.data = Some(loaded);
                }
            }
        }
        Ok(())
    }

    /// Reads this file's image textures and mesh files in, and replaces
    /// every `scene` object by a group of that file's objects and
    /// lights. The included materials join this scene's, renamed
    /// `FILE:NAME` so that two included files cannot clash; the included
    /// camera and image settings are ignored.
    fn expand_includes(&mut self, depth: usize, textures: &mut TextureCache) -> Result<(), SceneError> {
        self.load_textures(textures)?;
        // Taken out while they are expanded (an include adds materials to
        // the description), put back after.
        let mut objects = std::mem::take(&mut self.description.objects);
        let mut defines = std::mem::take(&mut self.description.defines);
        let mut result = Ok(());
        for (i, o) in objects.iter_mut().enumerate() {
            result = result.and_then(|()| self.expand_object(o, &format!("objects[{i}]"), depth, textures));
        }
        for (name, define) in &mut defines {
            for (k, o) in define.objects.iter_mut().enumerate() {
                let at = format!("define.{name}.objects[{k}]");
                result = result.and_then(|()| self.expand_object(o, &at, depth, textures));
            }
        }
        self.description.objects = objects;
        self.description.defines = defines;
        result
    }

    /// Reads in the files one object names (at `at`, e.g. `objects[2]`).
    fn expand_object(
        &mut self,
        object: &mut ObjectDesc,
        at: &str,
        depth: usize,
        textures: &mut TextureCache,
    ) -> Result<(), SceneError> {
        let dir = self.file.parent().map(Path::to_path_buf).unwrap_or_default();
        match &mut object.shape {
            ShapeDesc::Spheres {
                file,
                data: data @ None,
                ..
            } => {
                let path = dir.join(&*file);
                if !path.extension().is_some_and(|e| e.eq_ignore_ascii_case("ply")) {
                    let message = format!("`{file}`: the spheres of a `spheres` object come from a .ply point cloud");
                    return Err(self.error_at(&format!("{at}.file"), message));
                }
                *data = Some(std::sync::Arc::new(ply::read_ply_points(&path)?));
                Ok(())
            }
            ShapeDesc::Mesh {
                file,
                data: data @ None,
                ..
            } => {
                *data = Some(std::sync::Arc::new(mesh_file::read_mesh_with_textures(
                    &dir.join(&*file),
                    textures,
                )?));
                Ok(())
            }
            ShapeDesc::BezierPatch {
                file: Some(file),
                patches: patches @ None,
            } => {
                let path = dir.join(&*file);
                if let Some(read) = self.patch_files.get(&path) {
                    *patches = Some(read.clone());
                    return Ok(());
                }
                let text = std::fs::read_to_string(&path).map_err(|e| {
                    self.error_at(
                        &format!("{at}.file"),
                        format!("cannot read the patch file `{}`: {e}", path.display()),
                    )
                })?;
                let read =
                    patch_file::parse_patch_file(&text).map_err(|e| SceneError::at(&path, e.line, None, e.message))?;
                let read = std::sync::Arc::new(read.into_iter().map(|p| p.map(|v| v.to_array())).collect());
                self.patch_files.insert(path, std::sync::Arc::clone(&read));
                *patches = Some(read);
                Ok(())
            }
            ShapeDesc::Scene { file } => {
                let file = file.clone();
                object.shape = self.included_scene(&file, object.material.as_deref(), at, depth, textures)?;
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// The group that replaces a `scene` object: the file's objects and
    /// lights, its materials joined to this scene's. The scene object's
    /// material applies to members without one.
    fn included_scene(
        &mut self,
        file: &str,
        outer_material: Option<&str>,
        at: &str,
        depth: usize,
        textures: &mut TextureCache,
    ) -> Result<ShapeDesc, SceneError> {
        let dir = self.file.parent().map(Path::to_path_buf).unwrap_or_default();
        if depth >= MAX_INCLUDE_DEPTH {
            return Err(self.error_at(
                &format!("{at}.file"),
                format!("`{file}` is included {MAX_INCLUDE_DEPTH} levels deep: is a scene including itself?"),
            ));
        }
        let path = dir.join(file);
        let bytes = std::fs::read(&path).map_err(|e| {
            self.error_at(
                &format!("{at}.file"),
                format!("cannot read the scene `{}`: {e}", path.display()),
            )
        })?;
        let text = String::from_utf8(bytes).map_err(|_| {
            self.error_at(
                &format!("{at}.file"),
                format!("`{}` is not a text scene file", path.display()),
            )
        })?;
        let mut inner = parse_without_includes(text, &path)?;
        inner.expand_includes(depth + 1, textures)?;
        // Build it on its own once, so that what is wrong inside it is
        // reported against its own file, line and column.
        inner.build()?;
        let prefix = format!("{file}:");
        let inner = inner.description;
        for (name, m) in inner.materials {
            self.description.materials.insert(format!("{prefix}{name}"), m);
        }
        for (name, mut define) in inner.defines {
            for o in &mut define.objects {
                rename_references(o, &prefix);
            }
            self.description.defines.insert(format!("{prefix}{name}"), define);
        }
        let mut objects = inner.objects;
        for o in &mut objects {
            rename_references(o, &prefix);
            if o.material.is_none() {
                o.material = outer_material.map(str::to_string);
            }
        }
        Ok(ShapeDesc::Group {
            objects,
            lights: inner.lights,
        })
    }
}

/// `N` of a build-error path that starts `objects[N]`.
fn object_index(path: &str) -> Option<usize> {
    path.strip_prefix("objects[")?.split(']').next()?.parse().ok()
}

/// Prefixes the material and definition names `o` uses (and those of a
/// group's members), as an included file's materials and definitions are
/// renamed when they join the including scene.
fn rename_references(o: &mut ObjectDesc, prefix: &str) {
    if let Some(name) = &o.material {
        o.material = (name != "default").then(|| format!("{prefix}{name}"));
    }
    match &mut o.shape {
        ShapeDesc::Group { objects, .. } => {
            for m in objects {
                rename_references(m, prefix);
            }
        }
        ShapeDesc::Instance { of } => *of = format!("{prefix}{of}"),
        _ => {}
    }
}

/// Reads and parses the scene file at `path`.
pub fn read(path: &Path) -> Result<LoadedScene, SceneError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if matches!(ext.as_deref(), Some("obj" | "ply")) {
        let mesh = mesh_file::read_mesh(path)?;
        let bounds = bare_mesh::used_bounds(&mesh);
        return Ok(LoadedScene {
            description: bare_mesh::bare_mesh_scene(mesh, path),
            source: String::new(),
            syntax: None,
            object_lines: vec![1],
            file: path.to_path_buf(),
            fit_camera_to: Some(bounds),
            patch_files: Default::default(),
        });
    }
    let bytes = std::fs::read(path).map_err(|e| SceneError::new(path, format!("cannot read the scene file: {e}")))?;
    let source = String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let text = String::from_utf8_lossy(&e.as_bytes()[..at]).into_owned();
        let (line, col) = locate::line_col(&text, text.len());
        SceneError::at(path, line, Some(col), "this is not a text scene file (invalid UTF-8)")
    })?;
    parse(source, path)
}

/// The built-in showcase scene.
pub fn showcase() -> LoadedScene {
    parse(SHOWCASE.to_string(), Path::new(SHOWCASE_NAME)).expect("the built-in showcase scene is valid")
}
