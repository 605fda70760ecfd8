//! Surface-normal ground truth (reference section 5.5): PCA normals over the nearest
//! neighbours of each measured pixel, the reference's Open3D `estimate_normals` with a hybrid
//! search (at most `max_neighbours` within `radius`).
//!
//! Two spaces:
//! - `Mixed`, for fidelity: the pseudo cloud (row/100, col/100, depth) the reference builds;
//!   the normal is oriented so that its depth component is <= 0.
//! - `Metric`: pixels back-projected to camera space (metres) with the intrinsics; the normal
//!   is oriented toward the camera (n . p <= 0).
//!
//! Either way the normal is stored as (n_row, n_col, n_depth): image-down, image-right and
//! depth components, the channel order of the model's surface-normal head.

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::kdtree::KdTree;

/// The space in which neighbours are searched and the plane is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum NormalSpace {
    /// (row * pixel_scale, col * pixel_scale, depth_m * depth_scale).
    Mixed { pixel_scale: f64, depth_scale: f64 },
    /// Camera coordinates in metres.
    Metric,
}

/// Normal estimation settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NormalConfig {
    pub space: NormalSpace,
    pub radius: f64,
    pub max_neighbours: usize,
}

impl NormalConfig {
    /// RELLIS reference: (row/100, col/100, metres), radius 5, 50 neighbours.
    pub fn rellis_reference() -> Self {
        NormalConfig {
            space: NormalSpace::Mixed {
                pixel_scale: 0.01,
                depth_scale: 1.0,
            },
            radius: 5.0,
            max_neighbours: 50,
        }
    }

    /// ORFD reference: the depth coordinate is the uint16 value / 4096 = metres / 16.
    pub fn orfd_reference() -> Self {
        NormalConfig {
            space: NormalSpace::Mixed {
                pixel_scale: 0.01,
                depth_scale: 256.0 / 4096.0,
            },
            radius: 5.0,
            max_neighbours: 50,
        }
    }

    /// Metric normals: neighbours within 1 m, at most 30.
    pub fn metric() -> Self {
        NormalConfig {
            space: NormalSpace::Metric,
            radius: 1.0,
            max_neighbours: 30,
        }
    }

    /// A short stable text naming the settings, used to key the disk cache.
    pub fn cache_tag(&self) -> String {
        format!("{self:?}")
    }
}

/// A measured pixel: sub-pixel position and depth in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelDepth {
    pub row: f64,
    pub col: f64,
    pub depth: f64,
}

/// A normal attached to the integer pixel it was measured at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalPoint {
    pub row: u32,
    pub col: u32,
    /// (n_row, n_col, n_depth), unit length.
    pub normal: [f32; 3],
}

/// Estimates one normal per pixel with at least 3 neighbours (others are dropped; Open3D
/// would give them an arbitrary default). `intrinsics` is needed for the metric space.
pub fn estimate_normals(
    pixels: &[PixelDepth],
    intrinsics: &Matrix3<f64>,
    cfg: &NormalConfig,
) -> Vec<NormalPoint> {
    let inverse_k = intrinsics.try_inverse().unwrap_or_else(Matrix3::identity);
    // Coordinates in the search space, each as (down, right, depth) axes.
    let coords: Vec<[f64; 3]> = pixels
        .iter()
        .map(|p| match cfg.space {
            NormalSpace::Mixed {
                pixel_scale,
                depth_scale,
            } => [
                p.row * pixel_scale,
                p.col * pixel_scale,
                p.depth * depth_scale,
            ],
            NormalSpace::Metric => {
                let ray = inverse_k * Vector3::new(p.col, p.row, 1.0);
                let x = ray * (p.depth / ray.z);
                [x.y, x.x, x.z]
            }
        })
        .collect();
    let tree = KdTree::build(coords);
    // Queries in tree order (neighbouring queries share memory), results put back in input
    // order: the splat paints later points over earlier ones, as the reference does.
    let in_tree_order: Vec<(usize, Option<NormalPoint>)> = tree
        .tree_order()
        .par_iter()
        .with_min_len(256)
        .map(|&i| (i, normal_at(&tree, i, &pixels[i], cfg)))
        .collect();
    let mut by_input = vec![None; pixels.len()];
    for (i, normal) in in_tree_order {
        by_input[i] = normal;
    }
    by_input.into_iter().flatten().collect()
}

/// The oriented normal of point `i`, `None` with fewer than 3 neighbours.
fn normal_at(
    tree: &KdTree,
    i: usize,
    pixel: &PixelDepth,
    cfg: &NormalConfig,
) -> Option<NormalPoint> {
    let q = tree.point(i);
    let neighbours = tree.nearest(q, cfg.max_neighbours, cfg.radius);
    if neighbours.len() < 3 {
        return None;
    }
    let mut n = plane_normal(neighbours.iter().map(|&j| tree.point(j)))?;
    let toward_camera = match cfg.space {
        NormalSpace::Mixed { .. } => n[2] < 0.0,
        NormalSpace::Metric => n.dot(&Vector3::from(q)) <= 0.0,
    };
    if !toward_camera {
        n = -n;
    }
    Some(NormalPoint {
        row: pixel.row.max(0.0) as u32,
        col: pixel.col.max(0.0) as u32,
        normal: [n[0] as f32, n[1] as f32, n[2] as f32],
    })
}

/// The unit eigenvector of the smallest eigenvalue of the neighbours' covariance.
fn plane_normal(points: impl Iterator<Item = [f64; 3]> + Clone) -> Option<Vector3<f64>> {
    let count = points.clone().count() as f64;
    let mean = points
        .clone()
        .fold(Vector3::zeros(), |acc, p| acc + Vector3::from(p))
        / count;
    let covariance = points.fold(Matrix3::zeros(), |acc, p| {
        let d = Vector3::from(p) - mean;
        acc + d * d.transpose()
    }) / count;
    let (values, vectors) = symmetric_eigen(covariance);
    let smallest = (0..3).min_by(|&a, &b| values[a].total_cmp(&values[b]))?;
    let n = vectors.column(smallest).into_owned();
    let norm = n.norm();
    (norm.is_finite() && norm > 0.0).then(|| n / norm)
}

/// Eigenvalues and eigenvectors (columns) of a symmetric 3x3 matrix by cyclic Jacobi
/// rotations. Written out because nalgebra 0.33's `SymmetricEigen` pairs eigenvalues with
/// the wrong eigenvectors on nearly diagonal covariances (a perfectly flat patch, e.g.
/// diag(3e-32, 0.18, 0.13) with off-diagonal terms around 1e-17).
pub fn symmetric_eigen(mut a: Matrix3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let mut v = Matrix3::identity();
    for _sweep in 0..64 {
        let off = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
        let diagonal = a[(0, 0)].powi(2) + a[(1, 1)].powi(2) + a[(2, 2)].powi(2);
        if off <= 1e-32 * diagonal || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let apq = a[(p, q)];
            if apq == 0.0 {
                continue;
            }
            // The rotation that zeroes a[p][q] (Numerical Recipes, `jacobi`).
            let theta = (a[(q, q)] - a[(p, p)]) / (2.0 * apq);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            let mut j = Matrix3::identity();
            j[(p, p)] = c;
            j[(q, q)] = c;
            j[(p, q)] = s;
            j[(q, p)] = -s;
            a = j.transpose() * a * j;
            v *= j;
        }
    }
    (a.diagonal(), v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_on_plane(depth: impl Fn(f64, f64) -> f64) -> Vec<PixelDepth> {
        let mut pixels = Vec::new();
        for r in (0..200).step_by(5) {
            for c in (0..300).step_by(5) {
                let (row, col) = (r as f64 + 0.5, c as f64 + 0.5);
                pixels.push(PixelDepth {
                    row,
                    col,
                    depth: depth(row, col),
                });
            }
        }
        pixels
    }

    #[test]
    fn mixed_space_normal_of_a_plane_is_its_normal() {
        // depth = 3 + 0.02*row (metres) -> in (row/100, col/100, depth) space the plane is
        // d = 3 + 2*R, whose normal is (2, 0, -1)/sqrt(5) with depth component <= 0.
        let pixels = grid_on_plane(|row, _| 3.0 + 0.02 * row);
        let k = Matrix3::identity();
        let normals = estimate_normals(&pixels, &k, &NormalConfig::rellis_reference());
        assert_eq!(normals.len(), pixels.len());
        let want = Vector3::new(2.0, 0.0, -1.0) / 5f64.sqrt();
        for n in &normals {
            let got = Vector3::new(n.normal[0] as f64, n.normal[1] as f64, n.normal[2] as f64);
            assert!((got - want).norm() < 1e-4, "{got:?} vs {want:?}");
        }
    }

    #[test]
    fn metric_normal_of_a_ground_plane_points_up_toward_the_camera() {
        // Ground 1.5 m below a camera looking forward: y_cam = 1.5, so depth = 1.5 f / (v - cy).
        let (f, cx, cy) = (200.0, 150.0, 50.0);
        let k = Matrix3::new(f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0);
        let pixels: Vec<PixelDepth> = grid_on_plane(|row, _| 1.5 * f / (row - cy))
            .into_iter()
            .filter(|p| p.row > cy + 20.0)
            .collect();
        let mut cfg = NormalConfig::metric();
        cfg.radius = 2.0;
        let normals = estimate_normals(&pixels, &k, &cfg);
        assert!(normals.len() > pixels.len() * 9 / 10);
        for n in &normals {
            // Up in camera space is -y, i.e. n_row = -1.
            assert!((n.normal[0] + 1.0).abs() < 1e-3, "{:?}", n.normal);
        }
    }

    #[test]
    fn eigen_decomposition_of_a_flat_patch_finds_the_flat_axis() {
        // The covariance on which nalgebra's SymmetricEigen gets the pairing wrong.
        let m = Matrix3::new(
            3.45e-32, -1.36e-32, 3.92e-17, -1.36e-32, 0.179, -1.39e-17, 3.92e-17, -1.39e-17, 0.125,
        );
        let (values, vectors) = symmetric_eigen(m);
        let smallest = (0..3)
            .min_by(|&a, &b| values[a].total_cmp(&values[b]))
            .unwrap();
        assert!(values[smallest].abs() < 1e-15);
        assert!(
            (vectors[(0, smallest)].abs() - 1.0).abs() < 1e-12,
            "{vectors}"
        );
    }

    #[test]
    fn eigen_decomposition_reconstructs_random_symmetric_matrices() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..200 {
            let b = Matrix3::from_fn(|_, _| rng.gen_range(-1.0..1.0));
            let m = b * b.transpose();
            let (values, vectors) = symmetric_eigen(m);
            let rebuilt = vectors * Matrix3::from_diagonal(&values) * vectors.transpose();
            assert!((rebuilt - m).norm() < 1e-12, "{m} vs {rebuilt}");
            assert!((vectors.transpose() * vectors - Matrix3::identity()).norm() < 1e-12);
        }
    }

    #[test]
    fn isolated_points_get_no_normal() {
        let pixels = [
            PixelDepth {
                row: 0.0,
                col: 0.0,
                depth: 1.0,
            },
            PixelDepth {
                row: 500.0,
                col: 500.0,
                depth: 1.0,
            },
        ];
        let normals = estimate_normals(
            &pixels,
            &Matrix3::identity(),
            &NormalConfig::rellis_reference(),
        );
        assert!(normals.is_empty());
    }
}
