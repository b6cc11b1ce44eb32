//! Axis-aligned bounding boxes.

use crate::math::Vec3;

/// An axis-aligned box `[min, max]`; empty when any `min > max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Smallest corner.
    pub min: Vec3,
    /// Largest corner.
    pub max: Vec3,
}

impl Default for Aabb {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb {
    /// The empty box: the identity of `union`.
    pub const EMPTY: Self = Self {
        min: Vec3::splat(f64::INFINITY),
        max: Vec3::splat(f64::NEG_INFINITY),
    };

    /// The box spanned by two corners in any order.
    #[inline]
    pub fn new(a: Vec3, b: Vec3) -> Self {
        Self {
            min: a.min(b),
            max: a.max(b),
        }
    }

    /// The smallest box holding all `points`.
    pub fn from_points(points: impl IntoIterator<Item = Vec3>) -> Self {
        points.into_iter().fold(Self::EMPTY, |b, p| b.include(p))
    }

    /// True when the box holds no point.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.min.cmpgt(self.max).any()
    }

    /// True when every bound is finite.
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.min.is_finite() && self.max.is_finite()
    }

    /// This box grown to hold `p`.
    #[inline]
    pub fn include(self, p: Vec3) -> Self {
        Self {
            min: lesser(self.min, p),
            max: greater(self.max, p),
        }
    }

    /// The smallest box holding both.
    #[inline]
    pub fn union(self, o: Self) -> Self {
        Self {
            min: lesser(self.min, o.min),
            max: greater(self.max, o.max),
        }
    }

    /// Size along each axis.
    #[inline]
    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }

    /// Centre point.
    #[inline]
    pub fn center(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    /// Surface area (0 for an empty box).
    #[inline]
    pub fn surface_area(&self) -> f64 {
        if self.is_empty() {
            return 0.0;
        }
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }
}

/// Component-wise minimum with plain comparisons, spelled out so that the
/// BVH build's hottest loop compiles to one `minpd` per pair of lanes. The
/// boxes built here hold no NaN, so which operand a NaN would pick (glam's
/// `min` takes whichever the comparison order gives) never matters.
#[inline(always)]
fn lesser(a: Vec3, b: Vec3) -> Vec3 {
    Vec3::new(
        if b.x < a.x { b.x } else { a.x },
        if b.y < a.y { b.y } else { a.y },
        if b.z < a.z { b.z } else { a.z },
    )
}

/// Component-wise maximum, as [`lesser`].
#[inline(always)]
fn greater(a: Vec3, b: Vec3) -> Vec3 {
    Vec3::new(
        if b.x > a.x { b.x } else { a.x },
        if b.y > a.y { b.y } else { a.y },
        if b.z > a.z { b.z } else { a.z },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn union_and_area() {
        let a = Aabb::new(Vec3::ZERO, Vec3::ONE);
        assert_eq!(a.surface_area(), 6.0);
        assert_eq!(Aabb::EMPTY.union(a), a);
        assert!(Aabb::EMPTY.is_empty());
        assert_eq!(Aabb::EMPTY.surface_area(), 0.0);
    }
}
