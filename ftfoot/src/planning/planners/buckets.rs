//! A uniform bucket grid (spatial hash) of tree nodes, so that the nearest node and the nodes
//! within the rewiring radius are found by looking at a few buckets instead of every node.

/// Node indices binned by position into square buckets of side `size`.
pub(crate) struct Buckets {
    min: [f64; 2],
    size: f64,
    cols: usize,
    rows: usize,
    bins: Vec<Vec<u32>>,
}

/// More buckets than this only costs memory: the bucket side grows instead.
const MAX_BUCKETS: f64 = (1u64 << 20) as f64;

impl Buckets {
    /// Buckets over the rectangle [min, max], about `size` a side (at least as large as the
    /// largest near-query radius, so that a near query reads at most 3 x 3 buckets).
    pub fn new(min: [f64; 2], max: [f64; 2], size: f64) -> Self {
        let (w, h) = ((max[0] - min[0]).max(0.0), (max[1] - min[1]).max(0.0));
        let size = size.max((w * h / MAX_BUCKETS).sqrt()).max(1e-9);
        let cols = (w / size).floor() as usize + 1;
        let rows = (h / size).floor() as usize + 1;
        Buckets {
            min,
            size,
            cols,
            rows,
            bins: vec![Vec::new(); cols * rows],
        }
    }

    /// The bucket of a point, clamped to the grid.
    fn bucket(&self, p: [f64; 2]) -> (usize, usize) {
        let c = |v: f64, o: f64, n: usize| (((v - o) / self.size).max(0.0) as usize).min(n - 1);
        (
            c(p[0], self.min[0], self.cols),
            c(p[1], self.min[1], self.rows),
        )
    }

    pub fn insert(&mut self, p: [f64; 2], node: u32) {
        let (i, j) = self.bucket(p);
        self.bins[j * self.cols + i].push(node);
    }

    /// The node nearest `p` among `points` (indexed by node), `None` if there is none. Reads
    /// square rings of buckets outwards and stops once no farther ring can hold a nearer node.
    pub fn nearest(&self, points: &[[f64; 2]], p: [f64; 2]) -> Option<u32> {
        let (ci, cj) = self.bucket(p);
        let (ci, cj) = (ci as isize, cj as isize);
        let mut best: Option<(f64, u32)> = None;
        let rings = self.cols.max(self.rows) as isize;
        for ring in 0..=rings {
            for (i, j) in ring_cells(ci, cj, ring) {
                if i < 0 || j < 0 || i >= self.cols as isize || j >= self.rows as isize {
                    continue;
                }
                for &n in &self.bins[j as usize * self.cols + i as usize] {
                    let q = points[n as usize];
                    let d2 = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2);
                    // Ties go to the older node, so the result does not depend on bin order.
                    if best.is_none_or(|(b, m)| d2 < b || (d2 == b && n < m)) {
                        best = Some((d2, n));
                    }
                }
            }
            // A node in ring + 1 or beyond is at least ring · size away from p.
            if let Some((b, _)) = best {
                if b.sqrt() <= ring as f64 * self.size {
                    break;
                }
            }
        }
        best.map(|(_, n)| n)
    }

    /// Every node within `radius` of `p`, in increasing node order.
    pub fn near(&self, points: &[[f64; 2]], p: [f64; 2], radius: f64, out: &mut Vec<u32>) {
        out.clear();
        let (i0, j0) = self.bucket([p[0] - radius, p[1] - radius]);
        let (i1, j1) = self.bucket([p[0] + radius, p[1] + radius]);
        let r2 = radius * radius;
        for j in j0..=j1 {
            for i in i0..=i1 {
                for &n in &self.bins[j * self.cols + i] {
                    let q = points[n as usize];
                    if (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) <= r2 {
                        out.push(n);
                    }
                }
            }
        }
        out.sort_unstable();
    }
}

/// The buckets at Chebyshev distance exactly `ring` from (ci, cj).
fn ring_cells(ci: isize, cj: isize, ring: isize) -> impl Iterator<Item = (isize, isize)> {
    (-ring..=ring).flat_map(move |dj| {
        let edge = dj.abs() == ring;
        // On the top and bottom rows every column, otherwise only the two sides.
        let step = if edge || ring == 0 {
            1
        } else {
            2 * ring as usize
        };
        (-ring..=ring)
            .step_by(step.max(1))
            .map(move |di| (ci + di, cj + dj))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn bucket_queries_agree_with_a_linear_scan() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let (min, max) = ([-3.0, 1.0], [40.0, 25.0]);
        let mut b = Buckets::new(min, max, 2.5);
        let mut points = Vec::new();
        for n in 0..400u32 {
            let p = [rng.gen_range(min[0]..max[0]), rng.gen_range(min[1]..max[1])];
            points.push(p);
            b.insert(p, n);
        }
        let d = |q: [f64; 2], p: [f64; 2]| (q[0] - p[0]).hypot(q[1] - p[1]);
        let mut near = Vec::new();
        for _ in 0..300 {
            // Queries also off the rectangle, where the clamped buckets must still work.
            let p = [rng.gen_range(-10.0..50.0), rng.gen_range(-5.0..30.0)];
            let best = b.nearest(&points, p).expect("nodes exist") as usize;
            let scan = (0..points.len())
                .min_by(|&x, &y| d(points[x], p).total_cmp(&d(points[y], p)))
                .expect("nodes exist");
            assert_eq!(d(points[best], p), d(points[scan], p));
            b.near(&points, p, 2.5, &mut near);
            let want: Vec<u32> = (0..points.len() as u32)
                .filter(|&n| d(points[n as usize], p) <= 2.5)
                .collect();
            assert_eq!(near, want);
        }
        assert_eq!(Buckets::new(min, max, 1.0).nearest(&[], [0.0, 0.0]), None);
    }
}
