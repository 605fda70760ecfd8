//! A static 3-d k-d tree for the k-nearest-neighbour queries of normal estimation
//! (Open3D's hybrid search: at most `k` neighbours within `radius`, the query point included).
//! Points are stored in tree order so that every leaf is one contiguous slice, and the search
//! prunes with the full distance to a node's cell, not only to its splitting plane.

const LEAF_SIZE: usize = 16;

enum Node {
    Leaf {
        start: usize,
        end: usize,
    },
    Split {
        axis: usize,
        value: f64,
        left: usize,
        right: usize,
    },
}

/// A k-d tree over a fixed set of 3-d points.
pub struct KdTree {
    /// The points in tree order.
    sorted: Vec<[f64; 3]>,
    /// Original index of each point in tree order.
    order: Vec<usize>,
    /// The points in their original order.
    points: Vec<[f64; 3]>,
    nodes: Vec<Node>,
}

/// The state of one query: the best candidates so far as (squared distance, tree position),
/// kept sorted (k is small, so an insertion shift beats a heap).
struct Query {
    q: [f64; 3],
    k: usize,
    radius2: f64,
    best: Vec<(f64, usize)>,
}

impl Query {
    /// The squared distance beyond which nothing can enter the result any more.
    fn bound(&self) -> f64 {
        if self.best.len() < self.k {
            self.radius2
        } else {
            self.best.last().map_or(self.radius2, |b| b.0)
        }
    }

    fn offer(&mut self, dist2: f64, position: usize) {
        if dist2 > self.bound() || (self.best.len() == self.k && dist2 == self.bound()) {
            return;
        }
        if self.best.len() == self.k {
            self.best.pop();
        }
        let at = self.best.partition_point(|b| b.0 <= dist2);
        self.best.insert(at, (dist2, position));
    }
}

impl KdTree {
    /// Builds the tree by median splits along the axis of largest extent.
    pub fn build(points: Vec<[f64; 3]>) -> Self {
        let mut tree = KdTree {
            sorted: Vec::new(),
            order: (0..points.len()).collect(),
            points,
            nodes: Vec::new(),
        };
        if !tree.points.is_empty() {
            tree.build_node(0, tree.points.len());
        }
        tree.sorted = tree.order.iter().map(|&i| tree.points[i]).collect();
        tree
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// A point by its original index.
    pub fn point(&self, index: usize) -> [f64; 3] {
        self.points[index]
    }

    /// Original indices in tree order: queries made in this order touch memory in sequence.
    pub fn tree_order(&self) -> &[usize] {
        &self.order
    }

    fn build_node(&mut self, start: usize, end: usize) -> usize {
        let id = self.nodes.len();
        if end - start <= LEAF_SIZE {
            self.nodes.push(Node::Leaf { start, end });
            return id;
        }
        let axis = self.widest_axis(start, end);
        let mid = start + (end - start) / 2;
        let points = &self.points;
        self.order[start..end].select_nth_unstable_by(mid - start, |&a, &b| {
            points[a][axis].total_cmp(&points[b][axis])
        });
        let value = self.points[self.order[mid]][axis];
        // Placeholder, filled in once the children have ids.
        self.nodes.push(Node::Leaf { start, end });
        let left = self.build_node(start, mid);
        let right = self.build_node(mid, end);
        self.nodes[id] = Node::Split {
            axis,
            value,
            left,
            right,
        };
        id
    }

    fn widest_axis(&self, start: usize, end: usize) -> usize {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for &i in &self.order[start..end] {
            for a in 0..3 {
                lo[a] = lo[a].min(self.points[i][a]);
                hi[a] = hi[a].max(self.points[i][a]);
            }
        }
        (0..3)
            .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
            .unwrap_or(0)
    }

    /// Original indices of the at most `k` nearest points within `radius` of `query`,
    /// nearest first.
    pub fn nearest(&self, query: [f64; 3], k: usize, radius: f64) -> Vec<usize> {
        let mut state = Query {
            q: query,
            k,
            radius2: radius * radius,
            best: Vec::with_capacity(k + 1),
        };
        if k > 0 && !self.nodes.is_empty() {
            self.search(0, &mut state, &mut [0.0; 3], 0.0);
        }
        state
            .best
            .into_iter()
            .map(|(_, position)| self.order[position])
            .collect()
    }

    /// `offset[a]` is the query's distance to the node's cell along axis a (0 inside), and
    /// `cell_dist2` their squared sum: a lower bound on the distance to any point below.
    fn search(&self, node: usize, query: &mut Query, offset: &mut [f64; 3], cell_dist2: f64) {
        match self.nodes[node] {
            Node::Leaf { start, end } => {
                let q = query.q;
                for (position, p) in self.sorted[start..end].iter().enumerate() {
                    let dist2 =
                        (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                    query.offer(dist2, start + position);
                }
            }
            Node::Split {
                axis,
                value,
                left,
                right,
            } => {
                let delta = query.q[axis] - value;
                let (near, far) = if delta < 0.0 {
                    (left, right)
                } else {
                    (right, left)
                };
                self.search(near, query, offset, cell_dist2);
                let old = offset[axis];
                let far_dist2 = cell_dist2 - old * old + delta * delta;
                if far_dist2 <= query.bound() {
                    offset[axis] = delta;
                    self.search(far, query, offset, far_dist2);
                    offset[axis] = old;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn matches_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let points: Vec<[f64; 3]> = (0..2000)
            .map(|_| {
                [
                    rng.gen_range(-5.0..5.0),
                    rng.gen_range(-5.0..5.0),
                    rng.gen_range(0.0..2.0),
                ]
            })
            .collect();
        let tree = KdTree::build(points.clone());
        for _ in 0..50 {
            let q = [
                rng.gen_range(-5.0..5.0),
                rng.gen_range(-5.0..5.0),
                rng.gen_range(0.0..2.0),
            ];
            for (k, radius) in [(10, 100.0), (50, 1.0), (5, 0.2)] {
                let got = tree.nearest(q, k, radius);
                let mut brute: Vec<(f64, usize)> = points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| {
                        (
                            (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2),
                            i,
                        )
                    })
                    .filter(|&(d, _)| d <= radius * radius)
                    .collect();
                brute.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                let want: Vec<usize> = brute.iter().take(k).map(|&(_, i)| i).collect();
                assert_eq!(got, want);
            }
        }
    }
}
