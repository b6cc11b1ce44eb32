//! `raycaster render`.

use crate::{load_scene, Failure};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use raycaster::output::{self, ImageFormat};
use raycaster::render::{render, RenderOptions};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args, Debug, Default)]
pub struct RenderArgs {
    /// Scene file (.toml, .json, .nff, or a mesh .obj or .ply); the built-in showcase when omitted.
    pub scene: Option<PathBuf>,
    /// Output image (.png: 8-bit sRGB; .exr: linear float RGB).
    #[arg(short, long, value_name = "OUT")]
    pub output: Option<PathBuf>,
    /// Image width in pixels (overrides the scene).
    #[arg(long, value_name = "W", value_parser = at_least_one::<u32>)]
    pub width: Option<u32>,
    /// Image height in pixels (overrides the scene).
    #[arg(long, value_name = "H", value_parser = at_least_one::<u32>)]
    pub height: Option<u32>,
    /// Rays per pixel, on a scrambled Sobol' pattern (overrides the scene).
    #[arg(long, value_name = "N", value_parser = at_least_one::<u32>)]
    pub samples: Option<u32>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N", value_parser = at_least_one::<usize>)]
    pub threads: Option<usize>,
    /// Also write AOVs of the pixel-centre rays (Z, N.X/Y/Z, id, prim, u, v) to this .exr file.
    #[arg(long, value_name = "FILE.exr")]
    pub aov: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(short, long)]
    pub quiet: bool,
}

pub fn run(args: RenderArgs) -> Result<(), Failure> {
    let output = args
        .output
        .clone()
        .unwrap_or_else(|| default_output(args.scene.as_deref()));
    let format = ImageFormat::from_path(&output).ok_or_else(|| {
        Failure::Usage(format!(
            "cannot write {}: the output must end in .png or .exr",
            output.display()
        ))
    })?;
    if let Some(aov) = &args.aov {
        if ImageFormat::from_path(aov) != Some(ImageFormat::Exr) {
            return Err(Failure::Usage(format!(
                "cannot write AOVs to {}: --aov needs an .exr file",
                aov.display()
            )));
        }
    }
    // Refuse outputs that cannot be written before spending the render on them.
    for path in std::iter::once(&output).chain(args.aov.as_ref()) {
        let dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        if !dir.is_dir() {
            return Err(Failure::Other(format!(
                "cannot write {}: the folder {} does not exist",
                path.display(),
                dir.display()
            )));
        }
    }
    // One pool for the scene's build and its render.
    let pool = crate::thread_pool(args.threads)?;
    pool.install(|| render_in_current_pool(&args, &output, format))
}

/// Builds, renders and writes the scene with the threads of the current
/// rayon pool.
fn render_in_current_pool(args: &RenderArgs, output: &Path, format: ImageFormat) -> Result<(), Failure> {
    let scene = load_scene(args.scene.as_deref(), |d| {
        if let Some(w) = args.width {
            d.image.width = w;
        }
        if let Some(h) = args.height {
            d.image.height = h;
        }
        if let Some(s) = args.samples {
            d.image.samples = s;
        }
    })?;
    let threads_used = rayon::current_num_threads();

    let bar = (!args.quiet && std::io::stderr().is_terminal()).then(|| {
        let bar = ProgressBar::new(0);
        bar.set_style(
            ProgressStyle::with_template("{spinner} rendering [{bar:40}] {percent:>3}% {elapsed_precise} (eta {eta})")
                .expect("valid template")
                .progress_chars("=> "),
        );
        bar
    });
    let start = Instant::now();
    let progress = |done: usize, total: usize| {
        if let Some(b) = &bar {
            b.set_length(total as u64);
            b.set_position(done as u64);
        }
    };
    let out = render(
        &scene,
        RenderOptions {
            // The pool this runs in.
            threads: 0,
            aov: args.aov.is_some(),
        },
        &progress,
    )
    .map_err(|e| Failure::Other(format!("cannot start the worker threads: {e}")))?;
    let elapsed = start.elapsed().as_secs_f64();
    if let Some(b) = bar {
        b.finish_and_clear();
    }

    let write = match format {
        ImageFormat::Png => output::png::write_png(&out.film, output),
        ImageFormat::Exr => output::exr::write_exr(&out.film, output),
    };
    write.map_err(|e| Failure::Other(format!("cannot write {}: {e}", output.display())))?;
    if let (Some(path), Some(aov)) = (&args.aov, &out.aov) {
        output::exr::write_aov_exr(aov, path)
            .map_err(|e| Failure::Other(format!("cannot write {}: {e}", path.display())))?;
    }
    if !args.quiet {
        let s = &scene.settings;
        eprintln!(
            "{}: {}×{}, {} sample{}/pixel, {} thread{}, {:.2} s, {:.2} Mrays/s ({} rays: {} primary, {} shadow, {} secondary)",
            output.display(),
            s.width,
            s.height,
            s.samples,
            if s.samples == 1 { "" } else { "s" },
            threads_used,
            if threads_used == 1 { "" } else { "s" },
            elapsed,
            out.rays.total() as f64 / elapsed / 1e6,
            out.rays.total(),
            out.rays.primary,
            out.rays.shadow,
            out.rays.secondary,
        );
    }
    Ok(())
}

/// `showcase.png` for the showcase, else the scene's name with `.png`, in the
/// current folder.
fn default_output(scene: Option<&Path>) -> PathBuf {
    match scene.and_then(|s| s.file_stem()) {
        Some(stem) => PathBuf::from(stem).with_extension("png"),
        None => PathBuf::from("showcase.png"),
    }
}

/// Parses a count that must be at least 1.
pub fn at_least_one<T: std::str::FromStr + PartialEq + From<u8>>(s: &str) -> Result<T, String> {
    let n: T = s.parse().map_err(|_| format!("`{s}` is not a whole number"))?;
    if n == T::from(0) {
        return Err("must be at least 1".into());
    }
    Ok(n)
}
