//! The pinhole camera: intrinsics, the ray through a pixel and the projection of a point to the
//! pixel it marks (no distortion, truncation to the pixel, as the reference's helper).
//!
//! Generic over the float type: the world projects and casts rays in `f32` per pixel, the
//! loaders project in `f64` through the calibration files' full 4x4 matrix. The two entry
//! points compute the same rule in the order each side's files are pinned to:
//! [`Pinhole::project`] divides by the depth first (`u = fx x / z + cx`), the reference's
//! [`project_homogeneous`] multiplies by the fused `K4 * T` and divides last (`u = x' / w`).

use nalgebra::{Matrix3, Matrix4, Point3, RealField, Vector3, Vector4};

/// Pinhole intrinsics of an undistorted `width x height` camera, pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole<T> {
    pub fx: T,
    pub fy: T,
    pub cx: T,
    pub cy: T,
    pub width: u32,
    pub height: u32,
}

/// Where a point lands in the image: the pixel it marks and its camera depth in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projected<T> {
    pub row: usize,
    pub col: usize,
    /// Sub-pixel coordinates before truncation.
    pub v: T,
    pub u: T,
    /// Depth along the optical axis, metres.
    pub depth: T,
}

/// Points nearer the camera plane than this are not projected (the division would blow up).
const MIN_DEPTH: f64 = 1e-6;

fn real<T: RealField + Copy>(v: f64) -> T {
    nalgebra::convert(v)
}

/// Truncation toward zero of a non-negative value, as `int()` in the reference.
fn truncate<T: RealField + Copy>(v: T) -> usize {
    let v: f64 = v.to_subset_unchecked();
    v as usize
}

impl<T: RealField + Copy> Pinhole<T> {
    /// The 3x3 intrinsic matrix K.
    pub fn matrix(&self) -> Matrix3<T> {
        let (zero, one) = (T::zero(), T::one());
        Matrix3::new(
            self.fx, zero, self.cx, zero, self.fy, self.cy, zero, zero, one,
        )
    }

    /// Ray direction in the camera frame (x right, y down, z forward) through the centre of
    /// pixel (col, row), scaled so that its z is 1 (the ray parameter then equals the depth).
    #[inline]
    pub fn ray(&self, col: u32, row: u32) -> Vector3<T> {
        let half = real::<T>(0.5);
        Vector3::new(
            (real::<T>(col as f64) + half - self.cx) / self.fx,
            (real::<T>(row as f64) + half - self.cy) / self.fy,
            T::one(),
        )
    }

    /// The pixel and depth of a camera-frame point, or `None` behind or outside the image.
    #[inline]
    pub fn project(&self, p: &Point3<T>) -> Option<Projected<T>> {
        if p.z <= real(MIN_DEPTH) {
            return None;
        }
        let u = self.fx * p.x / p.z + self.cx;
        let v = self.fy * p.y / p.z + self.cy;
        let inside = u >= T::zero()
            && v >= T::zero()
            && u < real(self.width as f64)
            && v < real(self.height as f64);
        inside.then(|| Projected {
            row: truncate(v),
            col: truncate(u),
            v,
            u,
            depth: p.z,
        })
    }
}

/// The reference's projection of a point through a fused `K4 * T` matrix into a
/// `height x width` image: kept when the depth w > 0 and 0 <= x < w*W, 0 <= y < w*H; the pixel
/// is (int(y/w), int(x/w)). Precompute the matrix once for loops over many points.
pub fn project_homogeneous<T: RealField + Copy>(
    projection: &Matrix4<T>,
    point: &Vector3<T>,
    height: usize,
    width: usize,
) -> Option<Projected<T>> {
    let p: Vector4<T> = projection * point.push(T::one());
    let (x, y, w) = (p[0], p[1], p[2]);
    let zero = T::zero();
    let inside = w > zero
        && x >= zero
        && x < w * real(width as f64)
        && y >= zero
        && y < w * real(height as f64);
    if !inside {
        return None;
    }
    let (u, v) = (x / w, y / w);
    Some(Projected {
        // Both are below the image size here, but rounding of x/w can reach it exactly.
        row: truncate(v).min(height - 1),
        col: truncate(u).min(width - 1),
        v,
        u,
        depth: w,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Pinhole<f64> {
        Pinhole {
            fx: 100.0,
            fy: 100.0,
            cx: 50.0,
            cy: 40.0,
            width: 100,
            height: 80,
        }
    }

    fn fused(k: &Matrix3<f64>) -> Matrix4<f64> {
        let mut k4 = Matrix4::identity();
        k4.fixed_view_mut::<3, 3>(0, 0).copy_from(k);
        k4
    }

    #[test]
    fn known_point_lands_on_known_pixel() {
        // (1, -0.5, 4) m: u = 100*1/4 + 50 = 75, v = 100*(-0.5)/4 + 40 = 27.5.
        let p = Vector3::new(1.0, -0.5, 4.0);
        let direct = camera().project(&Point3::from(p)).unwrap();
        let reference = project_homogeneous(&fused(&camera().matrix()), &p, 80, 100).unwrap();
        for hit in [direct, reference] {
            assert_eq!((hit.row, hit.col), (27, 75));
            assert_eq!((hit.u, hit.v, hit.depth), (75.0, 27.5, 4.0));
        }
    }

    #[test]
    fn points_behind_or_outside_are_dropped_by_both_rules() {
        let projection = fused(&camera().matrix());
        // Behind; right of the image (u = 350); on the exclusive last column (u = 100).
        for p in [[0.0, 0.0, -1.0], [3.0, 0.0, 1.0], [0.5, 0.0, 1.0]] {
            let p = Vector3::from(p);
            assert!(camera().project(&Point3::from(p)).is_none(), "{p}");
            assert!(
                project_homogeneous(&projection, &p, 80, 100).is_none(),
                "{p}"
            );
        }
    }

    #[test]
    fn ray_and_projection_are_inverse_in_f32() {
        let cam = Pinhole::<f32> {
            fx: 281.4,
            fy: 280.8,
            cx: 161.6,
            cy: 104.0,
            width: 320,
            height: 200,
        };
        for &(c, r) in &[(0, 0), (17, 123), (319, 199)] {
            let hit = cam.project(&Point3::from(cam.ray(c, r) * 7.5)).unwrap();
            assert_eq!((hit.col, hit.row), (c as usize, r as usize));
            assert!((hit.depth - 7.5).abs() < 1e-5);
        }
    }
}
