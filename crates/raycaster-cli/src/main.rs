//! `raycaster`: the command-line renderer.
//!
//! Exit status: 0 on success, 2 for bad usage or a scene that cannot be
//! read or built, 1 for other failures (e.g. the output cannot be written).

mod bench;
mod bench_embree;
mod info;
mod render;

/// `println!` that never panics: when stdout is closed (`raycaster info x |
/// head -1`) the program stops quietly, as Unix tools do.
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write;
        if writeln!(std::io::stdout().lock(), $($arg)*).is_err() {
            std::process::exit(0);
        }
    }};
}

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// A classic, exact ray caster and ray tracer.
///
/// With no command it renders the built-in showcase scene to showcase.png.
#[derive(Parser, Debug)]
#[command(
    name = "raycaster",
    version,
    about,
    long_about = None,
    after_help = "Examples:\n  raycaster                                  render the built-in showcase to showcase.png\n  raycaster render scene.toml -o out.png     render a scene\n  raycaster render balls.nff --samples 4 --aov aov.exr\n  raycaster info scene.toml\n\nRun 'raycaster render --help' for the rendering options (--width, --height, --samples, --threads, --aov, --quiet)."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a scene (.toml, .json or .nff) to a PNG or EXR image.
    Render(render::RenderArgs),
    /// Print what a scene holds: objects by type, lights, materials, bounds, image settings.
    Info(info::InfoArgs),
    /// Time BVH build and primary, shadow and secondary rays, on 1 thread and all threads.
    Bench(bench::BenchArgs),
}

/// A failure with the exit status it maps to.
pub enum Failure {
    /// Bad usage or unreadable scene: exit 2.
    Usage(String),
    /// Anything else: exit 1.
    Other(String),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => render::run(render::RenderArgs::default()),
        Some(Command::Render(args)) => render::run(args),
        Some(Command::Info(args)) => info::run(args),
        Some(Command::Bench(args)) => bench::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Usage(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Other(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(1)
        }
    }
}

/// The worker pool for `--threads N` (all cores when `None`). Commands
/// build the scene and render inside it (`pool.install`), so that the BVH
/// build obeys the option as much as the render does.
pub fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool, Failure> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| Failure::Other(format!("cannot start the worker threads: {e}")))
}

/// Reads the scene at `path` (or the showcase when `None`) and applies
/// command-line overrides before building it. The BVH is built in the
/// current rayon pool: call this inside the pool of [`thread_pool`].
pub fn load_scene(
    path: Option<&std::path::Path>,
    edit: impl FnOnce(&mut raycaster::scene::SceneDescription),
) -> Result<raycaster::scene::Scene, Failure> {
    let mut loaded = match path {
        Some(p) => raycaster::formats::read(p).map_err(|e| Failure::Usage(e.to_string()))?,
        None => raycaster::formats::showcase(),
    };
    edit(&mut loaded.description);
    loaded.into_scene().map_err(|e| Failure::Usage(e.to_string()))
}
