//! The first root of a function along a ray segment, by interval
//! subdivision, then safeguarded Newton: the root finder of the implicit
//! surfaces and superquadrics.
//!
//! Method: a segment `[a, b]` of the ray is discarded when an enclosure of
//! the function over it (interval arithmetic, [`AlongRay::enclose`])
//! excludes 0; otherwise it is split in two and the near half searched
//! first, on an explicit fixed-size stack, down to [`MAX_DEPTH`] halvings
//! of the starting segment (2⁻²⁴ ≈ 6·10⁻⁸ of the ray's path through the
//! shape's box). A segment on which the shape proves the function monotone
//! ([`Enclosure::monotone`]) is settled at once by its end values. At the
//! bottom, a segment whose ends (or its ends and midpoint) differ in sign
//! is refined by bisection with Newton steps to a bracket of a few ulps.
//!
//! Guarantees: as long as the function is continuous and the enclosures
//! hold (they are outward-rounded), no root is skipped: the first segment
//! reported is the nearest that the enclosures could not rule out, so a
//! feature thinner than any sampling step is still found. A crossing comes
//! back as the far end of a bracket of a few ulps (so that a search from
//! just past it, `t_min = t`, finds the next root, not the same one).
//!
//! Not guaranteed: tangential roots (touching without a sign change) are
//! reported, at the midpoint of a bottom segment with its full width as
//! the error, whenever the enclosure still holds 0 at the bottom width;
//! so is a near miss closer than the enclosure's overestimation at that
//! width. Two roots closer together than the bottom width are seen as one
//! (or none when they cancel exactly). A touch at the very start of the
//! segment, when that start is `t_min` (the root a previous search
//! returned, or the surface a ray leaves), is not reported.
//!
//! Shadow rays need only whether there is a root: [`any_root`] runs the
//! same search and stops at the first sign change it samples.
//!
//! Work cap: at most [`MAX_ENCLOSURES`] enclosures per search, so that a
//! pathological function cannot hang a render; when the cap is hit, the
//! nearest segment still in doubt is reported as a hit at its midpoint
//! with its width as the error ([`RootKind::Unresolved`]): a visible
//! artefact rather than a hole.

use super::Interval;

/// Most halvings of the starting segment.
pub const MAX_DEPTH: usize = 24;

/// Most enclosures evaluated per search.
pub const MAX_ENCLOSURES: u32 = 2048;

/// Most refinement steps on a bracket (bisection alone needs ≤ 64 to close
/// any bracket of doubles).
const MAX_REFINE_STEPS: u32 = 100;

/// What the search learns about the function on a segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Enclosure {
    /// Holds every value of the function on the segment.
    pub value: Interval,
    /// True only when the function is provably monotone on the segment
    /// (for example, an enclosure of its derivative excludes 0).
    pub monotone: bool,
}

/// A scalar function of the ray parameter `t`, as the search needs it.
pub trait AlongRay {
    /// An enclosure of the function over `[ta, tb]`.
    fn enclose(&self, ta: f64, tb: f64) -> Enclosure;
    /// The value at `t`.
    fn value(&self, t: f64) -> f64;
    /// The value at `t` and its derivative with respect to `t`.
    fn value_and_slope(&self, t: f64) -> (f64, f64);
}

/// How a root was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RootKind {
    /// A sign change, refined to a bracket of a few ulps (or an exact zero).
    Crossing,
    /// The enclosure held 0 down to the bottom width with no sign change.
    Touching,
    /// The work cap was hit: the nearest segment still in doubt.
    Unresolved,
}

/// A root: its parameter and the width of the segment known to hold it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Root {
    /// Ray parameter of the root.
    pub t: f64,
    /// Width in `t` of the bracket or segment around `t` that holds the
    /// root (0 for an exact zero of the computed function).
    pub width: f64,
    /// How it was found.
    pub kind: RootKind,
}

impl Root {
    /// An exact zero of the computed function at `t`.
    pub(crate) fn exact(t: f64) -> Self {
        Self {
            t,
            width: 0.0,
            kind: RootKind::Crossing,
        }
    }
}

/// The nearest root of `f` in `(t_min, ∞) ∩ [ta, tb]` (see the module doc
/// for what "root" covers); `ta ≥ t_min`, `ta < tb`, both finite.
pub fn first_root<F: AlongRay>(f: &F, ta: f64, tb: f64, t_min: f64) -> Option<Root> {
    // One pending far half per level at most, plus the two just split.
    let mut stack = [(0.0, 0.0, 0usize); MAX_DEPTH + 1];
    stack[0] = (ta, tb, 0);
    let mut len = 1;
    let mut budget = MAX_ENCLOSURES;
    while len > 0 {
        len -= 1;
        let (a, b, depth) = stack[len];
        if budget == 0 {
            return Some(Root {
                t: a + 0.5 * (b - a),
                width: b - a,
                kind: RootKind::Unresolved,
            });
        }
        budget -= 1;
        let e = f.enclose(a, b);
        if !e.value.contains(0.0) {
            continue;
        }
        let m = a + 0.5 * (b - a);
        let found = if e.monotone {
            resolve_monotone(f, a, b, t_min)
        } else if depth == MAX_DEPTH || m <= a || m >= b {
            resolve_bottom(f, a, b, t_min)
        } else {
            stack[len] = (m, b, depth + 1);
            stack[len + 1] = (a, m, depth + 1);
            len += 2;
            continue;
        };
        if found.is_some() {
            return found;
        }
    }
    None
}

/// Whether [`first_root`] would find a root (for shadow rays, which need
/// no more): the same search in the same order, except that it ends at the
/// first sign change it sees, unrefined, and that it samples the function
/// at both ends of the segment and at each split point, so that a sign
/// change between samples ends it before the enclosures have narrowed the
/// root down. A sign change between two computed values `f(p)`, `f(q)`
/// (`t_min < p < q`) is a root that `first_root` reports too: the
/// enclosures hold every computed value, so no segment between `p` and `q`
/// whose ends' values differ in sign is ruled out, down to one at the
/// bottom or a monotone one, which it resolves as a crossing. Segments
/// without such samples are settled by the rules of `first_root` (a
/// monotone segment by its ends, a bottom one by its ends and midpoint, a
/// touch, the work cap).
pub fn any_root<F: AlongRay>(f: &F, ta: f64, tb: f64, t_min: f64) -> bool {
    // A zero sample is a root unless it is the excluded start `t_min`.
    let zero_at = |t: f64, v: f64| v == 0.0 && t > t_min;
    let (fa, fb) = (f.value(ta), f.value(tb));
    if zero_at(ta, fa) || fb == 0.0 || opposite(fa, fb) {
        return true;
    }
    let mut stack = [(0.0, 0.0, 0.0, 0.0, 0usize); MAX_DEPTH + 1];
    stack[0] = (ta, tb, fa, fb, 0);
    let mut len = 1;
    let mut budget = MAX_ENCLOSURES;
    while len > 0 {
        len -= 1;
        let (a, b, fa, fb, depth) = stack[len];
        if budget == 0 {
            return true;
        }
        budget -= 1;
        let e = f.enclose(a, b);
        if !e.value.contains(0.0) || e.monotone {
            // A monotone segment whose ends (sampled, non-zero, of one
            // sign) agree holds no root.
            continue;
        }
        let m = a + 0.5 * (b - a);
        if depth == MAX_DEPTH || m <= a || m >= b {
            // `resolve_bottom` with the ends known to agree: the midpoint
            // decides between a crossing and a touch, both roots, except
            // at a zero at the excluded start, or a touch there.
            if fa == 0.0 {
                continue;
            }
            let fm = f.value(m);
            if fm == 0.0 || opposite(fa, fm) || a > t_min {
                return true;
            }
            continue;
        }
        let fm = f.value(m);
        if fm == 0.0 || opposite(fa, fm) || opposite(fm, fb) {
            return true;
        }
        stack[len] = (m, b, fm, fb, depth + 1);
        stack[len + 1] = (a, m, fa, fm, depth + 1);
        len += 2;
    }
    false
}

/// True when `a` and `b` are non-zero numbers of opposite signs.
#[inline]
fn opposite(a: f64, b: f64) -> bool {
    (a < 0.0 && b > 0.0) || (a > 0.0 && b < 0.0)
}

/// A bottom segment whose enclosure holds 0: a crossing at its ends or
/// its midpoint, else a touch.
fn resolve_bottom<F: AlongRay>(f: &F, a: f64, b: f64, t_min: f64) -> Option<Root> {
    let (fa, fb) = (f.value(a), f.value(b));
    if fa == 0.0 {
        // A zero at `t_min` is excluded, and so is this short segment.
        return (a > t_min).then(|| Root::exact(a));
    }
    if fb == 0.0 {
        return Some(Root::exact(b));
    }
    if opposite(fa, fb) {
        return Some(refine(f, a, fa, b, fb));
    }
    let m = a + 0.5 * (b - a);
    let fm = f.value(m);
    if fm == 0.0 {
        return Some(Root::exact(m));
    }
    if opposite(fa, fm) {
        return Some(refine(f, a, fa, m, fm));
    }
    (a > t_min).then_some(Root {
        t: m,
        width: b - a,
        kind: RootKind::Touching,
    })
}

/// A segment on which `f` is monotone: a root only where the ends' signs
/// differ (or an end is a zero).
fn resolve_monotone<F: AlongRay>(f: &F, a: f64, b: f64, t_min: f64) -> Option<Root> {
    let (fa, fb) = (f.value(a), f.value(b));
    if fa == 0.0 {
        return (a > t_min).then(|| Root::exact(a));
    }
    if fb == 0.0 {
        return Some(Root::exact(b));
    }
    opposite(fa, fb).then(|| refine(f, a, fa, b, fb))
}

/// Shrinks the bracket `[lo, hi]` (`f(lo)`, `f(hi)` of opposite signs) to
/// a few ulps: Newton steps from the latest point, replaced by bisection
/// whenever they leave the bracket, and made at least a couple of ulps
/// long so that the bracket closes from both sides rather than creeping.
fn refine<F: AlongRay>(f: &F, lo: f64, f_lo: f64, hi: f64, f_hi: f64) -> Root {
    // Start at the secant point: exact for a linear function.
    let secant = lo - f_lo * (hi - lo) / (f_hi - f_lo);
    let start = if secant > lo && secant < hi {
        secant
    } else {
        lo + 0.5 * (hi - lo)
    };
    let bisect = |lo: f64, _: f64, hi: f64, _: f64| lo + 0.5 * (hi - lo);
    refine_bracket(|t| f.value_and_slope(t), lo, f_lo, hi, f_hi, start, bisect)
}

/// The least step of [`refine_bracket`] on the bracket `[lo, hi]`: a
/// couple of ulps of its larger end.
#[inline]
pub(crate) fn bracket_tol(lo: f64, hi: f64) -> f64 {
    2.0 * f64::EPSILON * lo.abs().max(hi.abs()) + f64::MIN_POSITIVE
}

/// Safeguarded Newton on the bracket `[lo, hi]` (`f(lo)`, `f(hi)` of
/// opposite signs; `f` gives value and slope), from `start`: each Newton
/// step is made at least a couple of ulps long (into the bracket), one
/// that crosses the far end by little is replaced by a probe as far inside
/// that end, and any other that leaves the bracket by `fallback(lo, f(lo),
/// hi, f(hi))`, a point inside the current bracket (the midpoint, or a
/// clamped secant point). Stops at a bracket of a few ulps and reports its
/// far end, or an exact zero; also where the next probe would be the point
/// just evaluated (nothing could change after it).
pub(crate) fn refine_bracket(
    f: impl Fn(f64) -> (f64, f64),
    mut lo: f64,
    mut f_lo: f64,
    mut hi: f64,
    mut f_hi: f64,
    start: f64,
    fallback: impl Fn(f64, f64, f64, f64) -> f64,
) -> Root {
    let lo_negative = f_lo < 0.0;
    let mut t = start;
    for _ in 0..MAX_REFINE_STEPS {
        let (v, slope) = f(t);
        if v == 0.0 {
            return Root::exact(t);
        }
        if (v < 0.0) == lo_negative {
            (lo, f_lo) = (t, v);
        } else {
            (hi, f_hi) = (t, v);
        }
        let tol = bracket_tol(lo, hi);
        if hi - lo <= 2.0 * tol {
            break;
        }
        // `t` is now an end of the bracket; a step shorter than `tol` is
        // made `tol` long, into the bracket (a Newton step that rounds to
        // nothing has no sign to go by).
        let newton = t - v / slope;
        let next = if (newton - t).abs() < tol {
            if t == lo {
                t + tol
            } else {
                t - tol
            }
        } else {
            newton
        };
        let probe = if next > lo && next < hi {
            next
        } else if t == lo && next >= hi {
            // Newton across the far end: the root is most likely just
            // inside it, by about the overshoot (Newton's error being of
            // second order): probe there, unless the fallback is nearer.
            (hi - tol - (next - hi)).max(fallback(lo, f_lo, hi, f_hi))
        } else if t == hi && next <= lo {
            (lo + tol + (lo - next)).min(fallback(lo, f_lo, hi, f_hi))
        } else {
            fallback(lo, f_lo, hi, f_hi)
        };
        // The same point again (a fallback rounded onto the end just
        // found) would give the same state and the same probe after it, to
        // the last step: stop with the bracket those steps would end with.
        if probe == t {
            break;
        }
        t = probe;
    }
    Root {
        t: hi,
        width: hi - lo,
        kind: RootKind::Crossing,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A polynomial in t, for checking the search on its own.
    struct Poly(Vec<f64>);

    impl AlongRay for Poly {
        /// Horner's scheme on intervals, with the derivative alongside.
        fn enclose(&self, ta: f64, tb: f64) -> Enclosure {
            let t = Interval::new(ta, tb);
            let zero = Interval::point(0.0);
            let (v, d) = self
                .0
                .iter()
                .fold((zero, zero), |(v, d), &c| (v * t + Interval::point(c), d * t + v));
            Enclosure {
                value: v,
                monotone: d.lo >= 0.0 || d.hi <= 0.0,
            }
        }
        fn value(&self, t: f64) -> f64 {
            self.value_and_slope(t).0
        }
        fn value_and_slope(&self, t: f64) -> (f64, f64) {
            self.0.iter().fold((0.0, 0.0), |(v, d), &c| (v * t + c, d * t + v))
        }
    }

    /// Roots less than an ulp inside an end of a wide bracket, where the
    /// value at that end is below the slope's ulp (so that Newton's step
    /// from there rounds to nothing), with a clamped-secant fallback (the
    /// superquadric's) that rounds onto that end once the bracket is a few
    /// ulps wide: each refinement must close in a few evaluations, on a
    /// bracket of a few ulps around the root. (A step that rounded to
    /// nothing was once taken outwards, and every later probe repeated the
    /// end, to the step limit.)
    #[test]
    fn refine_closes_on_a_root_next_to_an_end_in_a_few_steps() {
        let secant = |lo: f64, f_lo: f64, hi: f64, f_hi: f64| {
            let w = hi - lo;
            (lo - f_lo * w / (f_hi - f_lo)).clamp(lo + w / 16.0, hi - w / 16.0)
        };
        let mut most = 0;
        for k in 0..2000 {
            let end = 20.0 + k as f64 * 0.0137;
            let slope = -(0.3 + (k % 7) as f64 * 0.2);
            let ulp = f64::EPSILON * end;
            // The root `δ` inside `end`, at either end of the bracket.
            let delta = (0.05 + 0.4 * (k % 9) as f64 / 9.0) * ulp;
            for near_hi in [true, false] {
                // Widths spread over a factor 16 (a fallback's shrink).
                let width = 1e-9 * (1.0 + 15.0 * ((k * 7) % 64) as f64 / 64.0);
                let (lo, hi, root) = if near_hi {
                    (end - width, end, end - delta)
                } else {
                    (end, end + width, end + delta)
                };
                let evaluations = std::cell::Cell::new(0);
                let f = |t: f64| {
                    evaluations.set(evaluations.get() + 1);
                    let from_end = if near_hi { (t - end) + delta } else { (t - end) - delta };
                    (slope * from_end, slope)
                };
                let (f_lo, f_hi) = (f(lo).0, f(hi).0);
                evaluations.set(0);
                let r = refine_bracket(f, lo, f_lo, hi, f_hi, secant(lo, f_lo, hi, f_hi), secant);
                assert!(
                    (r.t - root).abs() <= 8.0 * ulp && r.width <= 8.0 * ulp,
                    "root {root}: {r:?}"
                );
                most = most.max(evaluations.get());
            }
        }
        assert!(most <= 8, "{most} evaluations");
    }

    /// (t − 1)(t − 1.5)(t − 4): the nearest root past each start.
    #[test]
    fn finds_roots_in_order() {
        let p = Poly(vec![1.0, -6.5, 11.5, -6.0]);
        let mut t = 0.0;
        let mut found = vec![];
        while let Some(r) = first_root(&p, t, 10.0, t) {
            assert_eq!(r.kind, RootKind::Crossing);
            assert!(r.width <= 1e-14, "{r:?}");
            found.push(r.t);
            t = r.t;
        }
        assert_eq!(found.len(), 3, "{found:?}");
        for (got, want) in found.iter().zip([1.0, 1.5, 4.0]) {
            assert!((got - want).abs() < 1e-14, "{found:?}");
        }
    }

    /// Two roots 1e-6 apart, far inside a long segment: found, not skipped.
    #[test]
    fn close_pair_of_roots_is_found() {
        let (r1, r2) = (3.0, 3.0 + 1e-6);
        let p = Poly(vec![1.0, -(r1 + r2), r1 * r2]);
        let r = first_root(&p, 0.0, 10.0, 0.0).unwrap();
        // The double coefficients move the close roots by ~1e-10 (sensitivity
        // 1/|f'| = 1e6 times rounding of 1e-15).
        assert!((r.t - r1).abs() < 1e-8, "{r:?}");
    }

    /// A double root (touching) is reported with its bottom-segment width;
    /// a near miss above what the enclosure overestimates at the bottom
    /// width (here about 40 · 6e-7) is not.
    #[test]
    fn touching_root_and_near_miss() {
        let touch = Poly(vec![1.0, -4.0, 4.0]); // (t − 2)²
        let r = first_root(&touch, 0.0, 10.0, 0.0).unwrap();
        assert!((r.t - 2.0).abs() <= r.width, "{r:?}");
        assert!(r.width < 1e-5);
        let miss = Poly(vec![1.0, -4.0, 4.0 + 1e-3]);
        assert_eq!(first_root(&miss, 0.0, 10.0, 0.0), None);
    }

    /// A touch at the start, when the start is t_min, is the root already
    /// found there.
    #[test]
    fn touch_at_start_is_skipped() {
        let p = Poly(vec![1.0, -4.0, 4.0]); // (t − 2)²
        assert_eq!(first_root(&p, 2.0, 10.0, 2.0), None);
    }

    /// Enclosures that rule a segment out only once it is shorter than the
    /// bottom width's parent: the whole tree (2²⁵ segments) would be
    /// visited; the cap ends the search with the nearest open segment.
    #[test]
    fn work_cap_ends_a_pathological_search() {
        struct Doubtful;
        impl AlongRay for Doubtful {
            fn enclose(&self, ta: f64, tb: f64) -> Enclosure {
                let value = if tb - ta > 1e-6 {
                    Interval::new(-1.0, 1.0)
                } else {
                    Interval::point(1.0)
                };
                Enclosure { value, monotone: false }
            }
            fn value(&self, _t: f64) -> f64 {
                1.0
            }
            fn value_and_slope(&self, _t: f64) -> (f64, f64) {
                (1.0, 0.0)
            }
        }
        let r = first_root(&Doubtful, 0.0, 10.0, 0.0).unwrap();
        assert_eq!(r.kind, RootKind::Unresolved);
        assert!(r.t > 0.0 && r.t < 10.0 && r.width > 0.0, "{r:?}");
    }
}
