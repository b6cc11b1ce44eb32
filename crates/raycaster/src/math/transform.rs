//! Affine transforms with their inverse and the normal matrix kept together.

use super::Vec3;
use glam::{DAffine3, DMat4};

/// An affine transform with its inverse, so that rays can go into object
/// space and normals come back through the inverse transpose without
/// inverting per ray.
///
/// Each map is kept as 3×4 (a linear part and a translation): the last row
/// of an affine 4×4 is always 0 0 0 1, and an instance carries two maps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Object space to world space.
    pub world_from_object: DAffine3,
    /// World space to object space (the inverse of `world_from_object`).
    pub object_from_world: DAffine3,
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    /// The identity.
    pub const IDENTITY: Self = Self {
        world_from_object: DAffine3::IDENTITY,
        object_from_world: DAffine3::IDENTITY,
    };

    /// Wraps an affine matrix (its last row is taken as 0 0 0 1); `None`
    /// when it is singular or not finite.
    pub fn from_matrix(m: DMat4) -> Option<Self> {
        let det = m.determinant();
        if !det.is_finite() || det.abs() < 1e-300 {
            return None;
        }
        let inv = m.inverse();
        if !inv.is_finite() {
            return None;
        }
        Some(Self {
            world_from_object: DAffine3::from_mat4(m),
            object_from_world: DAffine3::from_mat4(inv),
        })
    }

    /// `(scale, translation)` when the transform is exactly a positive
    /// per-axis scale followed by a translation (no rotation, shear or
    /// mirror): what a shape can absorb into its own parameters.
    pub fn as_scale_and_translation(&self) -> Option<(Vec3, Vec3)> {
        let m = &self.world_from_object.matrix3;
        let (x, y, z) = (m.x_axis, m.y_axis, m.z_axis);
        let diagonal = x.y == 0.0 && x.z == 0.0 && y.x == 0.0 && y.z == 0.0 && z.x == 0.0 && z.y == 0.0;
        let scale = Vec3::new(x.x, y.y, z.z);
        (diagonal && scale.min_element() > 0.0 && scale.is_finite())
            .then_some((scale, self.world_from_object.translation))
    }

    /// Maps a point from object to world space.
    #[inline]
    pub fn point_to_world(&self, p: Vec3) -> Vec3 {
        self.world_from_object.transform_point3(p)
    }

    /// Maps a direction from object to world space.
    #[inline]
    pub fn vector_to_world(&self, v: Vec3) -> Vec3 {
        self.world_from_object.transform_vector3(v)
    }

    /// Maps a point from world to object space.
    #[inline]
    pub fn point_to_object(&self, p: Vec3) -> Vec3 {
        self.object_from_world.transform_point3(p)
    }

    /// Maps a direction from world to object space.
    #[inline]
    pub fn vector_to_object(&self, v: Vec3) -> Vec3 {
        self.object_from_world.transform_vector3(v)
    }

    /// Maps an object-space normal to world space through the inverse
    /// transpose; the result is not normalized.
    #[inline]
    pub fn normal_to_world(&self, n: Vec3) -> Vec3 {
        self.object_from_world.matrix3.transpose() * n
    }

    /// Largest absolute row sum of the linear part of `world_from_object`:
    /// the factor by which it can grow a component-wise error bound.
    pub fn error_gain(&self) -> f64 {
        let m = self.world_from_object.matrix3.transpose();
        (0..3).map(|r| m.col(r).abs().element_sum()).fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_stay_perpendicular_under_non_uniform_scale() {
        let t =
            Transform::from_matrix(DMat4::from_scale(Vec3::new(4.0, 1.0, 1.0)) * DMat4::from_rotation_z(0.3)).unwrap();
        // A tangent and normal of the unit circle at 45°.
        let tangent = Vec3::new(-1.0, 1.0, 0.0);
        let normal = Vec3::new(1.0, 1.0, 0.0);
        let tw = t.vector_to_world(tangent);
        let nw = t.normal_to_world(normal);
        assert!(tw.dot(nw).abs() < 1e-12);
    }

    #[test]
    fn singular_matrix_is_refused() {
        assert!(Transform::from_matrix(DMat4::from_scale(Vec3::new(1.0, 0.0, 1.0))).is_none());
    }

    #[test]
    fn round_trip() {
        let t = Transform::from_matrix(DMat4::from_translation(Vec3::new(1.0, 2.0, 3.0))).unwrap();
        let p = Vec3::new(0.5, -1.0, 2.0);
        assert!((t.point_to_object(t.point_to_world(p)) - p).length() < 1e-12);
    }
}
