//! Instances cost little more memory than one: the peak heap of reading,
//! building and rendering a scene of many instances of an included scene
//! grows by at most 1 KB per extra instance, the scene text included
//! (issue 7). A counting allocator measures the whole test binary, so
//! this file holds one test only.

use raycaster::render::{render, RenderOptions};
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The system allocator, keeping the bytes in use and their peak.
struct Counting;

static IN_USE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(n: usize) {
    let now = IN_USE.fetch_add(n, Ordering::Relaxed) + n;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        unsafe { System.dealloc(p, layout) };
        IN_USE.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, p: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, layout, new_size) };
        if !q.is_null() {
            if new_size >= layout.size() {
                grew(new_size - layout.size());
            } else {
                IN_USE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        q
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// A scene placing `n` instances of the SPD's balls (an included NFF file)
/// on a grid, each turned and moved, as TOML.
fn scene(n: usize) -> String {
    let balls = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/spd/balls-1.nff");
    let mut s = format!(
        "[camera]\neye = [0, 60, 120]\nlook_at = [0, 0, 0]\nfov = 45\n\
         [image]\nwidth = 24\nheight = 24\n\
         [[lights]]\ntype = \"point\"\nposition = [30, 80, 40]\n\
         [define.balls]\nobjects = [{{ type = \"scene\", file = {:?} }}]\n",
        balls.to_str().expect("a UTF-8 path")
    );
    for i in 0..n {
        let (x, z) = ((i % 100) as f64 - 50.0, (i / 100) as f64 - 50.0);
        s.push_str(&format!(
            "[[objects]]\ntype = \"instance\"\nof = \"balls\"\n\
             transform = [{{ rotate = {{ axis = [0, 1, 0], degrees = {} }} }}, {{ translate = [{x}, 0, {z}] }}]\n",
            i % 360
        ));
    }
    s
}

/// Peak heap over reading, building and rendering the scene, its text
/// included (made beforehand and held at its length, as a file read is).
fn peak_of(n: usize) -> usize {
    let mut text = scene(n);
    text.shrink_to_fit();
    let text_bytes = text.len();
    let before = IN_USE.load(Ordering::Relaxed) - text_bytes;
    PEAK.store(before + text_bytes, Ordering::Relaxed);
    {
        let scene = raycaster::formats::parse(text, Path::new("instances.toml"))
            .and_then(|l| l.into_scene())
            .expect("the scene builds");
        let out = render(&scene, RenderOptions { threads: 2, aov: false }, &|_, _| {}).expect("it renders");
        assert_eq!(out.film.pixels.len(), 24 * 24);
    }
    PEAK.load(Ordering::Relaxed) - before
}

#[test]
fn each_extra_instance_costs_under_a_kilobyte_at_the_peak() {
    let n = 4000;
    // Warm up once (thread pools, lazily made tables), then measure.
    peak_of(1);
    let one = peak_of(1);
    let many = peak_of(n);
    let per_instance = (many.saturating_sub(one)) as f64 / (n - 1) as f64;
    let text = (scene(n).len() - scene(1).len()) as f64 / (n - 1) as f64;
    eprintln!(
        "peak heap: {one} B for one instance, {many} B for {n}: {per_instance:.0} B per extra instance \
         ({text:.0} B of it scene text)"
    );
    assert!(
        per_instance <= 1024.0,
        "{per_instance:.0} B per extra instance ({one} B for one, {many} B for {n})"
    );
}
