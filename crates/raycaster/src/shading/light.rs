//! Light sources.

use crate::math::{Color, Vec3};

/// A light source, with its colour already multiplied by its intensity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    /// Light from a point, with no fall-off with distance (as in POV-Ray's
    /// default and classic ray casters).
    Point {
        /// Position.
        position: Vec3,
        /// Colour × intensity.
        radiance: Color,
    },
    /// Parallel light.
    Directional {
        /// Unit vector pointing *towards* the light.
        to_light: Vec3,
        /// Colour × intensity.
        radiance: Color,
    },
}

impl Light {
    /// Unit direction from `p` towards the light, and the distance to it
    /// (infinite for a directional light).
    #[inline]
    pub fn direction_from(&self, p: Vec3) -> (Vec3, f64) {
        match *self {
            Light::Point { position, .. } => {
                let d = position - p;
                let dist = d.length();
                (d / dist, dist)
            }
            Light::Directional { to_light, .. } => (to_light, f64::INFINITY),
        }
    }

    /// Colour × intensity.
    #[inline]
    pub fn radiance(&self) -> Color {
        match *self {
            Light::Point { radiance, .. } | Light::Directional { radiance, .. } => radiance,
        }
    }
}
