//! The light buffer of Haines and Greenberg (1986): for a point light, a
//! cube of directions around it, each cell listing the surfaces that a
//! segment leaving the light in one of the cell's directions may meet,
//! nearest first. A shadow ray then tests the few surfaces of its cell
//! that lie nearer the light than its origin, with no BVH walk.
//!
//! A surface is listed by the bounding sphere of its box: from the light
//! the sphere is a cap of directions (angular radius `α`, `sin α = ρ/d`),
//! and on each face of the cube the cells it may cover are a rectangle.
//! The face `±a` (axis `a`, tangent axes `b`, `c`) maps a direction `v` to
//! `(v_b/|v_a|, v_c/|v_a|)` in `[−1, 1]²`; its first coordinate is the
//! tangent of the angle `β = atan2(v_b, ±v_a)` about axis `c`, and over a
//! cap around `n` that angle spans `β_n ± δ`, `sin δ = sin α / |n_ab|`
//! (the extent in longitude of a spherical cap, with `c` as the pole), or
//! everything when the cap holds the pole (`|n_ab| ≤ sin α`); the same for
//! the second coordinate about axis `b`. The ends are `tan(β_n ± δ)`, by
//! the tangent of a sum from `tan β_n = n_b/±n_a` and `tan δ` (no
//! trigonometric calls: the build stays a few milliseconds for thousands
//! of surfaces). The rectangle of the two ranges holds the cap's image,
//! so listing every cell it touches is conservative; `sin α` and the
//! ranges are widened by 1e-6, far above the rounding of the build and
//! of a lookup. A surface whose sphere holds the light is kept apart, on
//! a list every ray tests.
//!
//! Each entry keeps the distance from the light to its sphere, rounded
//! down: a segment whose points all lie nearer the light than that cannot
//! meet the surface, so the scan stops at the first entry past the
//! shadow ray's origin.

use crate::geometry::Aabb;
use crate::math::Vec3;
use rayon::prelude::*;

/// A surface listed in a cell: its index, and the distance from the light
/// to its bounding sphere (rounded down to `f32`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Listed {
    pub surface: u32,
    pub near: f32,
}

/// The light buffer of one point light (see the module doc).
#[derive(Clone, Debug)]
pub struct LightBuffer {
    position: Vec3,
    /// The least distance from the light of a listed sphere (see
    /// [`LightBuffer::serves`]).
    nearest: f64,
    /// Cells along each edge of a face.
    resolution: usize,
    /// Where each cell's entries start in `entries` (one more offset than
    /// cells: the last is the total).
    starts: Vec<u32>,
    entries: Vec<Listed>,
    /// One bit per cell: set where more than [`MAX_LISTED`] surfaces were
    /// to be listed (the cell keeps none, and [`LightBuffer::cell`] sends
    /// its rays to the walk).
    crowded: Vec<u64>,
    /// Surfaces whose sphere holds the light: they may be met in every
    /// direction, at any distance (tested before any cell's).
    always: Vec<u32>,
}

/// The most surfaces a cell lists; a cell that would list more is left to
/// the BVH walk, which culls a crowd by its boxes a subtree at a time
/// where the list would test each one (the SPD tree's canopy, all listed,
/// ran 3.9 times slower). At 24 the superquadrics scene lost most of its
/// gain (−2 % against −11 % at 64).
const MAX_LISTED: usize = 64;

/// Widening of the caps and of the cells' coordinate ranges (about that
/// many radians).
const SLACK: f64 = 1e-6;

impl LightBuffer {
    /// The buffer of a light at `position` over surfaces with boxes
    /// `bounds` (finite), `resolution` cells along each face edge; `None`
    /// when it would hold more than `budget` entries (surfaces near the
    /// light, each covering many cells), where a walk does better.
    pub fn build(position: Vec3, bounds: &[Aabb], resolution: usize, budget: usize) -> Option<LightBuffer> {
        let resolution = resolution.max(1);
        let cells = 6 * resolution * resolution;
        // The rectangles each surface covers, face by face.
        let covers: Vec<(u32, Option<Cover>)> = bounds
            .par_iter()
            .enumerate()
            .map(|(i, b)| (i as u32, covered_cells(position, b, resolution)))
            .collect();
        let always: Vec<u32> = covers.iter().filter(|(_, c)| c.is_none()).map(|(i, _)| *i).collect();
        let covers: Vec<(u32, Cover)> = covers.into_iter().filter_map(|(i, c)| Some((i, c?))).collect();
        // Filled nearest first, so that each cell comes out sorted (ties
        // by surface index).
        let mut order: Vec<u32> = (0..covers.len() as u32).collect();
        order.sort_unstable_by(|&a, &b| {
            let (ca, cb) = (&covers[a as usize], &covers[b as usize]);
            ca.1.near.total_cmp(&cb.1.near).then(ca.0.cmp(&cb.0))
        });
        let total: usize = covers
            .iter()
            .flat_map(|(_, c)| c.rects())
            .map(|(_, [i0, i1, j0, j1])| (i1 - i0 + 1) * (j1 - j0 + 1))
            .sum();
        if total > budget || total > u32::MAX as usize {
            return None;
        }
        let cell = |face: usize, i: usize, j: usize| (face * resolution + i) * resolution + j;
        let mut counts = vec![0u32; cells + 1];
        for (_, c) in &covers {
            for &(face, [i0, i1, j0, j1]) in c.rects() {
                for i in i0..=i1 {
                    for j in j0..=j1 {
                        counts[cell(face, i, j) + 1] += 1;
                    }
                }
            }
        }
        // Crowded cells keep no list: their rays walk the BVH, which
        // culls a crowd by its boxes where the list would test each one.
        let mut crowded = vec![0u64; cells.div_ceil(64)];
        for k in 0..cells {
            if counts[k + 1] as usize > MAX_LISTED {
                crowded[k / 64] |= 1 << (k % 64);
                counts[k + 1] = 0;
            }
        }
        let total = counts.iter().map(|&c| c as usize).sum();
        for k in 1..=cells {
            counts[k] += counts[k - 1];
        }
        let starts = counts.clone();
        let mut fill = counts;
        let mut entries = vec![Listed { surface: 0, near: 0.0 }; total];
        for &k in &order {
            let (surface, c) = &covers[k as usize];
            let (surface, near) = (*surface, c.near);
            for &(face, [i0, i1, j0, j1]) in c.rects() {
                for i in i0..=i1 {
                    for j in j0..=j1 {
                        let k = cell(face, i, j);
                        if crowded[k / 64] >> (k % 64) & 1 == 0 {
                            entries[fill[k] as usize] = Listed { surface, near };
                            fill[k] += 1;
                        }
                    }
                }
            }
        }
        let nearest = covers
            .iter()
            .map(|(_, c)| f64::from(c.near))
            .fold(f64::INFINITY, f64::min);
        Some(LightBuffer {
            position,
            nearest,
            resolution,
            starts,
            entries,
            crowded,
            always,
        })
    }

    /// Whether a segment along `dir` (unit) whose line passes `origin`
    /// may be served by the cell of `-dir`: the line passes the light
    /// close enough that every point of it where a listed surface may lie
    /// is seen from the light within half of `SLACK` (radians) of `-dir`.
    /// A shadow ray starts a little off the point its direction was aimed
    /// from, so its line misses the light by that offset `e`, and a point
    /// at distance `r` from the light is seen at an angle of at most
    /// `e / r` from `-dir`; `r` is at least the distance of the nearest
    /// listed sphere. (Otherwise, e.g. next to a surface that nearly
    /// touches the light, the walk serves the ray.)
    #[inline]
    pub fn serves(&self, origin: Vec3, dir: Vec3) -> bool {
        let miss = (self.position - origin).cross(dir).length_squared();
        let bound = 0.5 * SLACK * self.nearest;
        miss <= bound * bound
    }

    /// Entries in all cells.
    pub fn entry_count(&self) -> usize {
        self.entries.len()
    }

    /// Bytes the buffer holds.
    pub fn memory_bytes(&self) -> usize {
        use std::mem::size_of;
        self.starts.len() * size_of::<u32>()
            + self.entries.len() * size_of::<Listed>()
            + self.crowded.len() * size_of::<u64>()
            + self.always.len() * size_of::<u32>()
    }

    /// The surfaces every ray must test (their spheres hold the light).
    #[inline]
    pub fn always(&self) -> &[u32] {
        &self.always
    }

    /// The surfaces listed for direction `v` (from the light, any length,
    /// not zero), nearest first; `None` for a crowded cell.
    #[inline]
    pub fn cell(&self, v: Vec3) -> Option<&[Listed]> {
        let a = v.abs();
        let (axis, major) = if a.x >= a.y && a.x >= a.z {
            (0, v.x)
        } else if a.y >= a.z {
            (1, v.y)
        } else {
            (2, v.z)
        };
        let face = 2 * axis + usize::from(major < 0.0);
        let inv = 1.0 / major.abs();
        let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
        let res = self.resolution;
        let index = |t: f64| (((t * inv + 1.0) * 0.5 * res as f64) as usize).min(res - 1);
        let k = (face * res + index(v[b])) * res + index(v[c]);
        // SAFETY (all three): `k < 6·res²`, `crowded` has a bit per cell,
        // and `starts` has `6·res² + 1` offsets into `entries`, ascending,
        // the last its length.
        if unsafe { *self.crowded.get_unchecked(k / 64) } >> (k % 64) & 1 != 0 {
            return None;
        }
        let (s, e) = unsafe { (*self.starts.get_unchecked(k), *self.starts.get_unchecked(k + 1)) };
        Some(unsafe { self.entries.get_unchecked(s as usize..e as usize) })
    }
}

/// The cells a surface's cap may cover.
struct Cover {
    /// The distance from the light to the sphere, rounded down.
    near: f32,
    /// Per face met, the face and its cell rectangle `[i0, i1, j0, j1]`
    /// (inclusive); the first `faces` are used.
    rects: [(usize, [usize; 4]); 6],
    faces: usize,
}

impl Cover {
    fn rects(&self) -> &[(usize, [usize; 4])] {
        &self.rects[..self.faces]
    }
}

/// The cells that the bounding sphere of `b` may cover, seen from
/// `light`; `None` when the sphere holds the light (or `b` is not finite).
fn covered_cells(light: Vec3, b: &Aabb, res: usize) -> Option<Cover> {
    let center = 0.5 * (b.min + b.max);
    let radius = 0.5 * (b.max - b.min).length() * (1.0 + 1e-9) + 1e-300;
    let to_center = center - light;
    let distance = to_center.length();
    let outside = distance > radius * (1.0 + 1e-9) && distance.is_finite();
    if !outside {
        return None;
    }
    let near = f32_down(distance - radius - 1e-9 * distance);
    let n = to_center / distance;
    // sin α, widened (by at least SLACK radians' worth).
    let sin_cap = ((radius / distance) * (1.0 + SLACK) + SLACK).min(1.0);
    let cos_cap = ((1.0 - sin_cap) * (1.0 + sin_cap)).sqrt();
    // A face's directions make at most acos(1/√3) with its axis, so a cap
    // whose axis makes more than that plus α with it misses the face:
    // `±n_a` below cos(acos(1/√3) + α) (widened).
    let reach = (1.0 / 3.0f64).sqrt() * cos_cap - (2.0 / 3.0f64).sqrt() * sin_cap - SLACK;
    let mut cover = Cover {
        near,
        rects: [(0, [0; 4]); 6],
        faces: 0,
    };
    for face in 0..6 {
        let (axis, sign) = (face / 2, if face % 2 == 0 { 1.0 } else { -1.0 });
        let along = sign * n[axis];
        if along < reach {
            continue;
        }
        let (b_axis, c_axis) = ((axis + 1) % 3, (axis + 2) % 3);
        let (Some((u0, u1)), Some((w0, w1))) = (
            tangent_range(along, n[b_axis], sin_cap),
            tangent_range(along, n[c_axis], sin_cap),
        ) else {
            continue;
        };
        let cell = |t: f64| (((t + 1.0) * 0.5 * res as f64).floor().max(0.0) as usize).min(res - 1);
        cover.rects[cover.faces] = (face, [cell(u0), cell(u1), cell(w0), cell(w1)]);
        cover.faces += 1;
    }
    Some(cover)
}

/// The range, clipped to [−1, 1], of `tan β` over a cap of directions
/// (`sin_cap` the sine of its angular radius) whose axis has components
/// `along` (the face's axis) and `off` (a tangent axis), β the angle
/// about the third axis from the face's axis: `tan(β_n ± δ)` with
/// `tan β_n = off/along` and `sin δ = sin α / √(along² + off²)`, by the
/// tangent of a sum (no trigonometry); everything where the cap holds
/// that third axis, or the ends pass a quarter turn; `None` when the
/// range misses [−1, 1]. Widened by SLACK.
fn tangent_range(along: f64, off: f64, sin_cap: f64) -> Option<(f64, f64)> {
    let plane = (along * along + off * off).sqrt();
    let sin_half = sin_cap / plane;
    // (Also a cap holding the third axis, or an axis at or behind the
    // face's plane, where the sum formula does not apply.)
    let narrow = sin_half < 1.0 - SLACK;
    if !narrow || along <= 0.0 {
        return Some((-1.0, 1.0));
    }
    let tan_half = sin_half / ((1.0 - sin_half) * (1.0 + sin_half)).sqrt();
    let tan_middle = off / along;
    // β_n − δ and β_n + δ: past −90° or +90° when the denominator of the
    // sum formula is not positive.
    let lo_den = 1.0 + tan_middle * tan_half;
    let hi_den = 1.0 - tan_middle * tan_half;
    let lo = if lo_den > 0.0 {
        (tan_middle - tan_half) / lo_den - SLACK
    } else {
        -1.0
    };
    let hi = if hi_den > 0.0 {
        (tan_middle + tan_half) / hi_den + SLACK
    } else {
        1.0
    };
    (lo <= 1.0 && hi >= -1.0).then(|| (lo.max(-1.0), hi.min(1.0)))
}

/// The largest `f32` not above `x`.
fn f32_down(x: f64) -> f32 {
    let y = x as f32;
    if (y as f64) > x {
        y.next_down()
    } else {
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::sampling::PixelRng;

    /// Random boxes around a light: near it, far from it, tiny, huge,
    /// along the cube's edges and corners, and some holding the light.
    fn boxes(rng: &mut PixelRng, light: Vec3, n: usize) -> Vec<Aabb> {
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.next_f64();
        (0..n)
            .map(|i| {
                let dir = match i % 4 {
                    // Towards a cube corner or edge: cells of several faces.
                    0 => Vec3::new(1.0, -1.0, 1.0) + 0.01 * Vec3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)),
                    1 => Vec3::new(u(-1.0, 1.0), 1.0, 1.0),
                    _ => Vec3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)),
                };
                let distance = 10f64.powf(u(-2.0, 3.0));
                let half = Vec3::new(u(0.0, 1.0), u(0.0, 1.0), u(0.0, 1.0)) * distance * 10f64.powf(u(-4.0, 0.3));
                let center = light + dir.normalize_or(Vec3::X) * distance;
                Aabb::new(center - half, center + half)
            })
            .collect()
    }

    /// Every point of every box, seen from the light, lies in a cell that
    /// lists the box at a distance no greater than the point's (or the box
    /// is on the list every ray tests): the buffer never hides a surface
    /// from a shadow ray. Points on the boxes' corners, faces and inside.
    #[test]
    fn every_point_of_every_box_is_listed_in_its_cell() {
        let mut rng = PixelRng::from_state(5);
        let (mut listed, mut always, mut crowded) = (0, 0, 0);
        for trial in 0..6 {
            let light = Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 100.0 - 50.0;
            let bounds = boxes(&mut rng, light, 300);
            let res = [1, 7, 64, 128, 256, 128][trial];
            let lb = LightBuffer::build(light, &bounds, res, usize::MAX).unwrap();
            always += lb.always().len();
            for (i, b) in bounds.iter().enumerate() {
                for k in 0..200 {
                    let pick = |lo: f64, hi: f64, x: f64| lo + (hi - lo) * x;
                    let mut t = [rng.next_f64(), rng.next_f64(), rng.next_f64()];
                    if k < 8 {
                        t = [(k & 1) as f64, (k >> 1 & 1) as f64, (k >> 2 & 1) as f64];
                    } else if k < 64 {
                        t[k % 3] = (k & 1) as f64;
                    }
                    let p = Vec3::new(
                        pick(b.min.x, b.max.x, t[0]),
                        pick(b.min.y, b.max.y, t[1]),
                        pick(b.min.z, b.max.z, t[2]),
                    );
                    let v = p - light;
                    if v == Vec3::ZERO || lb.always().contains(&(i as u32)) {
                        continue;
                    }
                    // A crowded cell sends its rays to the walk.
                    let Some(cell) = lb.cell(v) else {
                        crowded += 1;
                        continue;
                    };
                    let entry = cell.iter().find(|e| e.surface == i as u32);
                    assert!(
                        entry.is_some_and(|e| f64::from(e.near) <= v.length()),
                        "box {i} {b:?}, point {p}, light {light}, res {res}: {entry:?}"
                    );
                    listed += 1;
                }
            }
        }
        assert!(
            listed > 200_000 && always > 0 && crowded > 0,
            "{listed} {always} {crowded}"
        );
    }

    /// Each cell's surfaces come nearest first (the scan stops at the
    /// first one past the ray's origin), none lists more than
    /// `MAX_LISTED`, and a budget too small refuses.
    #[test]
    fn cells_are_nearest_first_and_the_budget_holds() {
        let mut rng = PixelRng::from_state(9);
        let light = Vec3::new(3.0, 40.0, -2.0);
        let bounds = boxes(&mut rng, light, 500);
        let lb = LightBuffer::build(light, &bounds, 64, usize::MAX).unwrap();
        assert!(lb.entry_count() > 500);
        for k in 0..6 * 64 * 64 {
            let run = &lb.entries[lb.starts[k] as usize..lb.starts[k + 1] as usize];
            assert!(run.windows(2).all(|w| w[0].near <= w[1].near), "cell {k}");
            assert!(run.len() <= MAX_LISTED);
        }
        assert!(LightBuffer::build(light, &bounds, 64, 100).is_none());
    }

    /// A ray aimed at the light from just off a point is served; a line
    /// that misses the light by more than the slack allows is not.
    #[test]
    fn serves_rays_aimed_at_the_light_only() {
        let light = Vec3::new(1.0, 20.0, -3.0);
        let bounds = vec![Aabb::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 2.0, 1.0)); 3];
        let lb = LightBuffer::build(light, &bounds, 128, usize::MAX).unwrap();
        let p = Vec3::new(0.3, 1.0, 0.2);
        let dir = (light - p).normalize();
        assert!(lb.serves(p + Vec3::splat(1e-12), dir));
        assert!(!lb.serves(p + Vec3::new(1e-3, 0.0, 0.0), dir));
        assert!(!lb.serves(p, Vec3::X));
        assert!(!lb.serves(p, Vec3::splat(f64::NAN)));
    }
}
