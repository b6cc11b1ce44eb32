//! The pinhole camera of the scene-format contract.

use crate::geometry::Ray;
use crate::math::Vec3;

/// A pinhole camera with the pixel convention of `docs/scene-format.md`
/// (shared with embree-bench): pixel (x, y), y down from the top-left, has
/// its centre at view-plane coordinates
/// `u = (2 (x + 0.5) / width − 1) · a · h`, `v = (1 − 2 (y + 0.5) / height) · h`
/// with `a = width / height`, `h = tan(fov / 2)`, and its ray direction is
/// `normalize(forward + u · right + v · true_up)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: Vec3,
    /// Unit view direction.
    pub forward: Vec3,
    /// Unit right vector, `normalize(forward × up)`.
    pub right: Vec3,
    /// Unit true up, `right × forward`.
    pub up: Vec3,
    half_width: f64,
    half_height: f64,
    /// `2 / width` and `2 / height`: a pixel's ray multiplies by them
    /// rather than divide (divisions are a primary ray's scarcest unit).
    x_scale: f64,
    y_scale: f64,
}

/// Why a camera cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// `eye == look_at`.
    #[error("the camera's eye and look_at are the same point, so there is no view direction")]
    NoViewDirection,
    /// `up` parallel to the view direction.
    #[error("the camera's up vector is parallel to the view direction (or zero), so the image has no up")]
    UpParallel,
    /// fov outside (0, 180).
    #[error("the field of view must lie strictly between 0 and 180 degrees, got {0}")]
    BadFov(f64),
}

impl Camera {
    /// A camera at `eye` looking at `look_at`, `fov` the vertical field of
    /// view in degrees, for an image of `width` × `height` pixels.
    pub fn new(eye: Vec3, look_at: Vec3, up: Vec3, fov: f64, width: u32, height: u32) -> Result<Self, CameraError> {
        if !(fov > 0.0 && fov < 180.0) {
            return Err(CameraError::BadFov(fov));
        }
        let view = look_at - eye;
        if view.length_squared() == 0.0 || !view.is_finite() {
            return Err(CameraError::NoViewDirection);
        }
        let forward = view.normalize();
        let side = forward.cross(up);
        // Relative test: |f × up| / |up| is the sine of the angle between them.
        if up.length_squared() == 0.0 || side.length() <= 1e-9 * up.length() {
            return Err(CameraError::UpParallel);
        }
        let right = side.normalize();
        let true_up = right.cross(forward);
        let h = (fov.to_radians() * 0.5).tan();
        let aspect = width as f64 / height as f64;
        Ok(Self {
            eye,
            forward,
            right,
            up: true_up,
            half_width: aspect * h,
            half_height: h,
            x_scale: 2.0 / width as f64,
            y_scale: 2.0 / height as f64,
        })
    }

    /// The ray through image position (`px`, `py`) in pixel units, where
    /// (x + 0.5, y + 0.5) is the centre of pixel (x, y).
    #[inline]
    pub fn ray(&self, px: f64, py: f64) -> Ray {
        let u = (px * self.x_scale - 1.0) * self.half_width;
        let v = (1.0 - py * self.y_scale) * self.half_height;
        let dir = (self.forward + u * self.right + v * self.up).normalize();
        Ray::new(self.eye, dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_looks_at_target_and_corners_span_fov() {
        let c = Camera::new(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y, 90.0, 2, 2).unwrap();
        // With 2×2 pixels the image centre is a pixel corner.
        let r = c.ray(1.0, 1.0);
        assert!((r.dir - -Vec3::Z).length() < 1e-15);
        // Top edge at 45° above the axis for fov 90.
        let top = c.ray(1.0, 0.0);
        assert!((top.dir.angle_between(-Vec3::Z).to_degrees() - 45.0).abs() < 1e-12);
        assert!(top.dir.y > 0.0);
        let right = c.ray(2.0, 1.0);
        assert!(right.dir.x > 0.0);
    }

    #[test]
    fn pixel_centre_convention_matches_embree_bench() {
        let c = Camera::new(Vec3::ZERO, -Vec3::Z, Vec3::Y, 45.0, 4, 2).unwrap();
        let (x, y) = (0.0, 0.0);
        let h = (22.5f64).to_radians().tan();
        let u = (2.0 * (x + 0.5) / 4.0 - 1.0) * 2.0 * h;
        let v = (1.0 - 2.0 * (y + 0.5) / 2.0) * h;
        let expect = Vec3::new(u, v, -1.0).normalize();
        assert!((c.ray(0.5, 0.5).dir - expect).length() < 1e-15);
    }

    #[test]
    fn degenerate_cameras_are_refused() {
        assert_eq!(
            Camera::new(Vec3::ONE, Vec3::ONE, Vec3::Y, 45.0, 8, 8),
            Err(CameraError::NoViewDirection)
        );
        assert_eq!(
            Camera::new(Vec3::ZERO, Vec3::Y, Vec3::Y, 45.0, 8, 8),
            Err(CameraError::UpParallel)
        );
        assert_eq!(
            Camera::new(Vec3::ZERO, Vec3::Y * 3.0, -Vec3::Y, 45.0, 8, 8),
            Err(CameraError::UpParallel)
        );
        assert_eq!(
            Camera::new(Vec3::ZERO, Vec3::Z, Vec3::Y, 180.0, 8, 8),
            Err(CameraError::BadFov(180.0))
        );
        // Up need not be perpendicular.
        assert!(Camera::new(Vec3::ZERO, Vec3::new(1.0, 1.0, 0.0), Vec3::Y, 45.0, 8, 8).is_ok());
    }
}
