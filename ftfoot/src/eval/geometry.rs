//! The geometry-only baseline: a pixel is traversable where the ground under it is no steeper
//! than the platform's slope limit. Slopes come from metric normals estimated from the frame's
//! LiDAR depth, measured against the up direction of the frame's pose; each normal is painted
//! into a square of pixels as the reference paints its normal ground truth, and pixels no
//! normal reaches count as not traversable (a geometry rule knows nothing there).

use nalgebra::Vector3;

use crate::data::preprocess::normals::NormalPoint;

/// Half-size of the painted square, pixels (the reference's ORFD normal splat).
const PAINT_HALF: usize = 3;

/// Per pixel of a `height x width` image, whether a normal within `PAINT_HALF` pixels (the
/// last painted wins) is within `max_slope_deg` of `up`; `None` where no normal reaches (the
/// freespace score counts those as not traversable, a cost map as unseen). Normals are
/// (n_row, n_col, n_depth) in camera coordinates, `up` is (x right, y down, z forward).
pub fn slope_plane(
    normals: &[NormalPoint],
    up: &Vector3<f64>,
    max_slope_deg: f64,
    height: usize,
    width: usize,
) -> Vec<Option<bool>> {
    let min_cos = max_slope_deg.to_radians().cos();
    let mut plane = vec![None; height * width];
    for p in normals {
        let n = p.normal;
        let cos = (n[0] as f64 * up.y + n[1] as f64 * up.x + n[2] as f64 * up.z).abs();
        let flat = cos >= min_cos;
        let (r, c) = (p.row as usize, p.col as usize);
        for row in r.saturating_sub(PAINT_HALF)..(r + PAINT_HALF + 1).min(height) {
            for col in c.saturating_sub(PAINT_HALF)..(c + PAINT_HALF + 1).min(width) {
                plane[row * width + col] = Some(flat);
            }
        }
    }
    plane
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(row: u32, col: u32, normal: [f32; 3]) -> NormalPoint {
        NormalPoint { row, col, normal }
    }

    #[test]
    fn the_slope_limit_separates_flat_from_steep_ground() {
        // Camera up is -y. A level patch's normal is (n_row -1, 0, 0); one tilted by 30 deg
        // towards the camera is (-cos 30, 0, -sin 30).
        let up = Vector3::new(0.0, -1.0, 0.0);
        let t = 30f32.to_radians();
        let normals = [
            point(2, 2, [-1.0, 0.0, 0.0]),
            point(2, 12, [-t.cos(), 0.0, -t.sin()]),
        ];
        let at = |plane: &[Option<bool>], r: usize, c: usize| plane[r * 16 + c] == Some(true);
        let strict = slope_plane(&normals, &up, 25.0, 6, 16);
        assert!(at(&strict, 2, 2) && at(&strict, 5, 5) && !at(&strict, 2, 12));
        assert_eq!(strict[2 * 16 + 7], None, "no normal reaches column 7");
        assert_eq!(strict[2 * 16 + 12], Some(false));
        let loose = slope_plane(&normals, &up, 35.0, 6, 16);
        assert!(at(&loose, 2, 12) && at(&loose, 0, 15));
    }
}
