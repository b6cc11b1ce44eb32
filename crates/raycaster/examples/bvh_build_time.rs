//! Times the BVH build alone, on `N` random sphere boxes in a 20³ cube
//! (leaves costed as four-sphere blocks, as the NFF spheres are), three
//! times, in a pool of `THREADS` threads:
//!
//! `cargo run --release --example bvh_build_time -- [N] [THREADS]`
//!
//! `raycaster bench` reports a scene's whole build; this isolates the tree.

use raycaster::accel::Bvh;
use raycaster::geometry::Aabb;
use raycaster::math::Vec3;
use std::time::Instant;

fn main() {
    let arg = |i: usize, default: usize| std::env::args().nth(i).and_then(|s| s.parse().ok()).unwrap_or(default);
    let (n, threads) = (arg(1, 1_000_000), arg(2, 1));
    // xorshift64: the same boxes on every run.
    let mut s: u64 = 12345;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let boxes: Vec<Aabb> = (0..n)
        .map(|_| {
            let c = Vec3::new(rnd(), rnd(), rnd()) * 20.0;
            let r = 0.01 + 0.04 * rnd();
            Aabb::new(c - Vec3::splat(r), c + Vec3::splat(r))
        })
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    for _ in 0..3 {
        let t = Instant::now();
        let (bvh, order) = pool.install(|| Bvh::build_blocked(n, 4, |i| boxes[i]));
        println!(
            "boxes={n} threads={threads} build_ms={:.1} nodes={} order={}",
            t.elapsed().as_secs_f64() * 1e3,
            bvh.node_count(),
            order.len()
        );
    }
}
