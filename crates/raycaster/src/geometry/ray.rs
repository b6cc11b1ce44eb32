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

    /// True when `t` lies strictly inside (t_min, t_max).
    #[inline]
    pub fn accepts(&self, t: f64) -> bool {
        t > self.t_min && t < self.t_max
    }
}
