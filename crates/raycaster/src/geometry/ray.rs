//! A ray with its valid parameter interval.

use crate::math::Vec3;

/// A half-line `origin + t · dir` restricted to `t_min < t < t_max`.
///
/// Camera and secondary rays carry unit-length directions, so `t` is a
/// distance; rays mapped into an instance's object space keep the same `t`
/// with a scaled direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Start point.
    pub origin: Vec3,
    /// Direction (unit length for world-space rays).
    pub dir: Vec3,
    /// Hits at or below this parameter are ignored.
    pub t_min: f64,
    /// Hits at or beyond this parameter are ignored.
    pub t_max: f64,
}

impl Ray {
    /// A ray over (0, ∞).
    #[inline]
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Self {
            origin,
            dir,
            t_min: 0.0,
            t_max: f64::INFINITY,
        }
    }

    /// A ray over (0, t_max).
    #[inline]
    pub fn segment(origin: Vec3, dir: Vec3, t_max: f64) -> Self {
        Self {
            t_max,
            ..Self::new(origin, dir)
        }
    }

    /// The point at parameter `t`.
    #[inline]
    pub fn at(&self, t: f64) -> Vec3 {
        self.origin + t * self.dir
    }

    /// The same ray, its fields read one at a time (8-byte loads). For a
    /// ray just written (a camera ray, a ray mapped into an object's space)
    /// a wider load that spans two of its stores misses store-to-load
    /// forwarding and waits for the stores to retire, which the compiler's
    /// merging of neighbouring field reads would otherwise risk (the
    /// object-space box clip of a rotated torus spent a tenth of the tori
    /// scene's time waiting so).
    #[inline(always)]
    pub fn read_fields(&self) -> Ray {
        // SAFETY: each pointer is a field of `self`, valid and aligned.
        let read = |x: &f64| unsafe { std::ptr::read_volatile(x) };
        let (o, d) = (&self.origin, &self.dir);
        Ray {
            origin: Vec3::new(read(&o.x), read(&o.y), read(&o.z)),
            dir: Vec3::new(read(&d.x), read(&d.y), read(&d.z)),
            t_min: read(&self.t_min),
            t_max: read(&self.t_max),
        }
    }

    /// True when `t` lies strictly inside (t_min, t_max).
    #[inline]
    pub fn accepts(&self, t: f64) -> bool {
        t > self.t_min && t < self.t_max
    }
}
