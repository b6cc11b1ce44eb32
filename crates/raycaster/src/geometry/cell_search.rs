//! Shrinking a box to the part where a surface can be: the box cut into
//! octants, halving down to a given depth, and per axis and side the
//! farthest finest cell that a test cannot rule out. Surfaces given with a
//! box larger than themselves (an implicit torus in a cube, a paraboloid
//! cut by a box it only half fills) then give the BVH their own extent.

use super::Aabb;
use crate::math::Vec3;

/// The box around the finest cells of `b` (`depth` halvings per axis)
/// that `may_hold(min, max, level)` does not rule out: `Some(false)` for
/// a cell that surely holds none of the surface, `Some(true)` for one that
/// may; `None` (the test cannot tell, e.g. a NaN enclosure) gives `b` back,
/// and so does a box with no cell left. Per axis and side a depth-first
/// branch and bound: the children that reach farther are searched first,
/// and a cell that cannot beat the farthest cell found is not tested. The
/// halves share their middle exactly, so the cells tile `b`, and the
/// result lies inside `b`.
pub fn shrink_to_cells(b: Aabb, depth: u32, mut may_hold: impl FnMut(Vec3, Vec3, u32) -> Option<bool>) -> Aabb {
    let mut out = b;
    for axis in 0..3 {
        for upper in [false, true] {
            match farthest(b, depth, axis, upper, &mut may_hold) {
                Some(x) if upper => out.max[axis] = x,
                Some(x) => out.min[axis] = x,
                None => return b,
            }
        }
    }
    out
}

/// The farthest coordinate along `axis` (the largest of the cells' maxima
/// when `upper`, else the least of their minima) of the finest cells not
/// ruled out; `None` when there are none or the test cannot tell.
fn farthest(
    b: Aabb,
    depth: u32,
    axis: usize,
    upper: bool,
    may_hold: &mut impl FnMut(Vec3, Vec3, u32) -> Option<bool>,
) -> Option<f64> {
    // How far a cell reaches on this side, larger is farther.
    let reach = |min: Vec3, max: Vec3| if upper { max[axis] } else { -min[axis] };
    let mut best = f64::NEG_INFINITY;
    let mut stack = vec![(b.min, b.max, 0u32)];
    while let Some((min, max, level)) = stack.pop() {
        if reach(min, max) <= best || !may_hold(min, max, level)? {
            continue;
        }
        if level == depth {
            best = reach(min, max);
            continue;
        }
        // The four children reaching farther pushed last: searched first.
        let mid = 0.5 * (min + max);
        for far_pass in [false, true] {
            for k in 0..8 {
                if ((k & (1 << axis) != 0) == upper) != far_pass {
                    continue;
                }
                let pick = |a: usize| {
                    if k & (1 << a) != 0 {
                        (mid[a], max[a])
                    } else {
                        (min[a], mid[a])
                    }
                };
                let (x, y, z) = (pick(0), pick(1), pick(2));
                stack.push((Vec3::new(x.0, y.0, z.0), Vec3::new(x.1, y.1, z.1), level + 1));
            }
        }
    }
    (best > f64::NEG_INFINITY).then(|| if upper { best } else { -best })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ball of radius 0.3 about (0.5, 0, 0) in [−1, 1]³, tested exactly
    /// (the distance from the cell to the centre): the result holds the
    /// ball, is within a cell of it, and never leaves the box.
    #[test]
    fn shrinks_to_a_ball_within_a_cell() {
        let b = Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0));
        let centre = Vec3::new(0.5, 0.0, 0.0);
        let mut tests = 0;
        let out = shrink_to_cells(b, 5, |min, max, _| {
            tests += 1;
            let nearest = centre.clamp(min, max);
            Some((nearest - centre).length() <= 0.3)
        });
        let cell = 2.0 / 32.0;
        for k in 0..3 {
            assert!(
                out.min[k] <= centre[k] - 0.3 && out.min[k] >= centre[k] - 0.3 - cell,
                "{out:?}"
            );
            assert!(
                out.max[k] >= centre[k] + 0.3 && out.max[k] <= centre[k] + 0.3 + cell,
                "{out:?}"
            );
        }
        // Branch and bound: far fewer tests than the 32³ finest cells.
        assert!(tests < 2000, "{tests}");
        // Nothing held, or an undecidable test: the box as it was.
        assert_eq!(shrink_to_cells(b, 5, |_, _, _| Some(false)), b);
        assert_eq!(shrink_to_cells(b, 5, |_, _, level| (level < 3).then_some(true)), b);
    }
}
