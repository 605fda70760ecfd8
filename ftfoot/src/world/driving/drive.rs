//! The platform drives: A* routes on its own ground truth between seeded waypoints, smoothed
//! and followed at cruise speed, sampled at 10 Hz into LiDAR poses.
//!
//! Routes keep a margin from every cell the platform cannot cross (half its width plus a
//! buffer), so the driven path and the footprints ahead of it stay on passable ground.

use crate::world::driving::platform::Platform;
use crate::world::driving::traversability::Traversability;
use crate::world::terrain::classes::Class;
use crate::world::terrain::heightfield::HeightField;
use crate::world::terrain::noise::hash2;
use crate::world::terrain::scene::World;
use crate::world::WorldError;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Frame period, seconds (10 Hz).
pub const FRAME_DT: f32 = 0.1;

/// A recorded drive.
#[derive(Clone, Debug)]
pub struct Drive {
    /// LiDAR pose per frame (LiDAR frame to world).
    pub poses: Vec<Isometry3<f32>>,
    /// Ground position (x, y) per frame.
    pub path: Vec<[f32; 2]>,
    /// The waypoints visited, in order.
    pub waypoints: Vec<[f32; 2]>,
}

impl Drive {
    /// Every `k`-th frame of the drive (k >= 1), waypoints unchanged.
    pub fn every(self, k: usize) -> Drive {
        let k = k.max(1);
        Drive {
            poses: self.poses.into_iter().step_by(k).collect(),
            path: self.path.into_iter().step_by(k).collect(),
            waypoints: self.waypoints,
        }
    }
}

/// Straight-line distance between two ground positions, metres.
fn distance(a: [f32; 2], b: [f32; 2]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// How far routes stay from blocked cells, metres.
pub fn route_margin(platform: &Platform) -> f32 {
    (0.5 * platform.width + 0.3).max(0.6)
}

/// Plan and drive `frames` frames for `trav`'s platform, LiDAR `lidar_height` above ground.
pub fn drive(
    world: &World,
    trav: &Traversability,
    lidar_height: f32,
    frames: usize,
    seed: u64,
) -> Result<Drive, WorldError> {
    let platform = &trav.platform;
    let planner = Planner::new(world, trav);
    let mut rng = ChaCha8Rng::seed_from_u64(hash2(seed, 0xD21E, platform.kind as i64));
    let step = platform.speed * FRAME_DT;
    let needed = frames as f32 * step + 2.0;
    let no_route = |reason: String| WorldError::NoRoute {
        platform: platform.kind.name(),
        reason,
    };

    let start = planner
        .pick_start(&mut rng)
        .ok_or_else(|| no_route("no open start area in the map centre".into()))?;
    // Goals only where the start can reach: obstacles and banks wall maps into compartments.
    let reachable = planner.reachable_from(start);
    let mut route = vec![planner.position(start)];
    let mut waypoints = vec![planner.position(start)];
    let mut here = start;
    let mut length = 0.0;
    let mut failures = 0;
    while length < needed {
        let goal = planner.pick_goal(here, &reachable, failures >= 200, &mut rng);
        match goal.and_then(|g| planner.astar(here, g).map(|p| (g, p))) {
            Some((goal, leg)) => {
                for &node in &leg[1..] {
                    let p = planner.position(node);
                    let last = route[route.len() - 1];
                    length += distance(p, last);
                    route.push(p);
                }
                waypoints.push(planner.position(goal));
                here = goal;
            }
            None => {
                failures += 1;
                if failures > 400 {
                    return Err(no_route(format!(
                        "found only {length:.0} m of the {needed:.0} m needed"
                    )));
                }
            }
        }
    }
    let smooth = smooth_route(&route, trav, &planner.clearance, planner.margin);
    let path = resample(&smooth, step, frames);
    let headings = headings(&path);
    let poses = path
        .iter()
        .zip(&headings)
        .map(|(p, &yaw)| vehicle_pose(world, platform, lidar_height, p[0], p[1], yaw))
        .collect();
    Ok(Drive {
        poses,
        path,
        waypoints,
    })
}

/// A* on a coarse lattice of vertices with enough clearance.
struct Planner<'a> {
    world: &'a World,
    trav: &'a Traversability,
    clearance: Vec<f32>,
    margin: f32,
    stride: usize,
    nx: usize,
    ny: usize,
    free: Vec<bool>,
}

#[derive(PartialEq)]
struct Open(f32, usize);
impl Eq for Open {}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on f, ties broken by node index for determinism.
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

impl<'a> Planner<'a> {
    fn new(world: &'a World, trav: &'a Traversability) -> Self {
        let clearance = trav.clearance();
        let margin = route_margin(&trav.platform);
        let stride = ((0.2 / trav.cell).round() as usize).max(1);
        let (nx, ny) = ((trav.nx - 1) / stride + 1, (trav.ny - 1) / stride + 1);
        // A lattice edge passes within half an edge of its nodes: require that much extra.
        let need = margin + 0.75 * stride as f32 * trav.cell;
        let free = (0..nx * ny)
            .map(|n| clearance[Self::fine(trav, stride, nx, n)] >= need)
            .collect();
        Planner {
            world,
            trav,
            clearance,
            margin,
            stride,
            nx,
            ny,
            free,
        }
    }

    fn fine(trav: &Traversability, stride: usize, nx: usize, n: usize) -> usize {
        (n / nx) * stride * trav.nx + (n % nx) * stride
    }

    fn position(&self, n: usize) -> [f32; 2] {
        let s = self.stride as f32 * self.trav.cell;
        [(n % self.nx) as f32 * s, (n / self.nx) as f32 * s]
    }

    fn size(&self) -> f32 {
        (self.nx - 1) as f32 * self.stride as f32 * self.trav.cell
    }

    fn random_node(&self, rng: &mut ChaCha8Rng, lo: f32, hi: f32) -> usize {
        let s = self.stride as f32 * self.trav.cell;
        let x = (rng.gen_range(lo..hi) * self.size() / s) as usize;
        let y = (rng.gen_range(lo..hi) * self.size() / s) as usize;
        y.min(self.ny - 1) * self.nx + x.min(self.nx - 1)
    }

    /// Whether node `n` lies on a trail.
    fn on_trail(&self, n: usize) -> bool {
        let k = Self::fine(self.trav, self.stride, self.nx, n);
        self.world.classes[k] == Class::Dirt as u8
    }

    /// A free node near the map centre with room around it, on a trail if one is found.
    fn pick_start(&self, rng: &mut ChaCha8Rng) -> Option<usize> {
        let candidates: Vec<usize> = (0..4000)
            .map(|_| self.random_node(rng, 0.3, 0.7))
            .filter(|&n| self.free[n])
            .collect();
        let roomy = |n: &&usize| self.open_area(**n) > 2000;
        let on_trail = candidates.iter().filter(|n| self.on_trail(**n)).find(roomy);
        on_trail.or_else(|| candidates.iter().find(roomy)).copied()
    }

    /// Every free node connected to `n` through free nodes.
    fn reachable_from(&self, n: usize) -> Vec<bool> {
        let mut seen = vec![false; self.free.len()];
        let mut stack = vec![n];
        while let Some(m) = stack.pop() {
            if !self.free[m] || seen[m] {
                continue;
            }
            seen[m] = true;
            stack.extend(self.neighbours(m).map(|(k, _)| k));
        }
        seen
    }

    /// How many free nodes a bounded flood fill reaches from `n` (0 if blocked).
    fn open_area(&self, n: usize) -> usize {
        let mut seen = std::collections::HashSet::new();
        let mut stack = vec![n];
        while let Some(m) = stack.pop() {
            if seen.len() > 2000 || !self.free[m] || !seen.insert(m) {
                continue;
            }
            stack.extend(self.neighbours(m).map(|(k, _)| k));
        }
        seen.len()
    }

    /// A free node 20-60 m away, on a trail when one is found: routes mostly follow the
    /// trails (and the obstacles lining them) and cross open ground between them.
    /// With `near_ok` (a small map or a walled compartment, after many failures) any
    /// reachable node 5 m or more away will do.
    fn pick_goal(
        &self,
        from: usize,
        reachable: &[bool],
        near_ok: bool,
        rng: &mut ChaCha8Rng,
    ) -> Option<usize> {
        let p = self.position(from);
        let candidates: Vec<usize> = (0..400)
            .map(|_| self.random_node(rng, 0.15, 0.85))
            .filter(|&n| reachable[n] && (20.0..60.0).contains(&distance(p, self.position(n))))
            .collect();
        let found = candidates.iter().find(|n| self.on_trail(**n));
        if let Some(&goal) = found.or(candidates.first()) {
            return Some(goal);
        }
        if !near_ok {
            return None;
        }
        (0..400)
            .map(|_| self.random_node(rng, 0.0, 1.0))
            .find(|&n| reachable[n] && distance(p, self.position(n)) >= 5.0)
    }

    fn neighbours(&self, n: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        let (x, y) = ((n % self.nx) as i64, (n / self.nx) as i64);
        const STEPS: [(i64, i64, f32); 8] = [
            (1, 0, 1.0),
            (-1, 0, 1.0),
            (0, 1, 1.0),
            (0, -1, 1.0),
            (1, 1, std::f32::consts::SQRT_2),
            (1, -1, std::f32::consts::SQRT_2),
            (-1, 1, std::f32::consts::SQRT_2),
            (-1, -1, std::f32::consts::SQRT_2),
        ];
        STEPS.iter().filter_map(move |&(dx, dy, len)| {
            let (a, b) = (x + dx, y + dy);
            let inside = a >= 0 && b >= 0 && a < self.nx as i64 && b < self.ny as i64;
            inside.then(|| (b as usize * self.nx + a as usize, len))
        })
    }

    /// Cost per metre of driving over node `n`: trails are preferred, open space too.
    fn unit_cost(&self, n: usize) -> f32 {
        let k = Self::fine(self.trav, self.stride, self.nx, n);
        let class = Class::from_id(self.world.classes[k]);
        let surface = match class {
            Some(Class::Dirt) => 1.0,
            Some(Class::Grass) => 3.0,
            // Passable but avoided: ground the platform (almost) never drives on.
            Some(Class::Gravel) => 4.0,
            _ => 2.0,
        };
        surface + 2.0 * self.trav.cost[k] + 1.0 / (0.5 + self.clearance[k] - self.margin)
    }

    fn astar(&self, from: usize, to: usize) -> Option<Vec<usize>> {
        let step = self.stride as f32 * self.trav.cell;
        let goal = self.position(to);
        let h = |n: usize| {
            let p = self.position(n);
            distance(p, goal)
        };
        // Dense arrays: the lattice has ~1M nodes, cheaper than hashing every visit.
        let mut g = vec![f32::INFINITY; self.nx * self.ny];
        let mut parent = vec![u32::MAX; self.nx * self.ny];
        let mut open = BinaryHeap::new();
        g[from] = 0.0;
        open.push(Open(h(from), from));
        while let Some(Open(f, n)) = open.pop() {
            if n == to {
                let mut path = vec![n];
                let mut at = n;
                while parent[at] != u32::MAX {
                    at = parent[at] as usize;
                    path.push(at);
                }
                path.reverse();
                return Some(path);
            }
            let gn = g[n];
            if f > gn + h(n) + 1e-3 {
                continue; // a stale queue entry
            }
            for (m, len) in self.neighbours(n) {
                if !self.free[m] {
                    continue;
                }
                let cost = gn + len * step * 0.5 * (self.unit_cost(n) + self.unit_cost(m));
                if cost < g[m] {
                    g[m] = cost;
                    parent[m] = n as u32;
                    open.push(Open(cost + h(m), m));
                }
            }
        }
        None
    }
}

/// Laplacian smoothing that never moves a point closer than `margin` to a blocked cell.
fn smooth_route(
    route: &[[f32; 2]],
    trav: &Traversability,
    clearance: &[f32],
    margin: f32,
) -> Vec<[f32; 2]> {
    let mut pts = route.to_vec();
    for _ in 0..30 {
        let prev = pts.clone();
        for k in 1..pts.len().saturating_sub(1) {
            let c = [
                0.5 * prev[k][0] + 0.25 * (prev[k - 1][0] + prev[k + 1][0]),
                0.5 * prev[k][1] + 0.25 * (prev[k - 1][1] + prev[k + 1][1]),
            ];
            if trav
                .index(c[0], c[1])
                .is_some_and(|v| clearance[v] >= margin)
            {
                pts[k] = c;
            }
        }
    }
    pts
}

/// Points every `step` metres of arc length along `route`, exactly `count` of them.
fn resample(route: &[[f32; 2]], step: f32, count: usize) -> Vec<[f32; 2]> {
    let mut out = Vec::with_capacity(count);
    let mut seg = 0;
    let mut along = 0.0; // distance already used on route[seg]..route[seg + 1]
    out.push(route[0]);
    while out.len() < count && seg + 1 < route.len() {
        let (a, b) = (route[seg], route[seg + 1]);
        let len = distance(a, b);
        if along + step <= len {
            along += step;
            let f = along / len;
            out.push([a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f]);
        } else {
            along -= len;
            seg += 1;
        }
    }
    while out.len() < count {
        out.push(*out.last().unwrap_or(&route[0]));
    }
    out
}

/// Heading of travel at each sample, smoothed over about a metre.
fn headings(path: &[[f32; 2]]) -> Vec<f32> {
    let n = path.len();
    let span = 4;
    (0..n)
        .map(|k| {
            let (a, b) = (path[k.saturating_sub(span)], path[(k + span).min(n - 1)]);
            if (b[0] - a[0]).abs() + (b[1] - a[1]).abs() < 1e-6 {
                0.0
            } else {
                (b[1] - a[1]).atan2(b[0] - a[0])
            }
        })
        .collect()
}

/// LiDAR pose of the platform standing at (x, y) facing `yaw`: pitch and roll follow the
/// ground under its wheels, the LiDAR sits `lidar_height` above the ground along the
/// vehicle's up axis (see [`vehicle_pose_on`]).
pub fn vehicle_pose(
    world: &World,
    platform: &Platform,
    lidar_height: f32,
    x: f32,
    y: f32,
    yaw: f32,
) -> Isometry3<f32> {
    vehicle_pose_on(
        &world.ground,
        platform.length,
        platform.width,
        lidar_height,
        x,
        y,
        yaw,
    )
}

/// Pose of a `length` x `width` vehicle centred at (x, y) facing `yaw` on `ground`, from the
/// ground heights under its four wheels (the footprint's corners): its forward axis climbs
/// with the mean front-minus-rear height difference, its left axis with the mean
/// left-minus-right one, and the returned origin sits `above` metres above the mean wheel
/// height along the vehicle's up axis (0 for the ground contact point). Rotation columns are
/// (forward, left, up). The one home of pitch and roll from the ground: the world's drives and
/// the planning trials both use it.
pub fn vehicle_pose_on(
    ground: &HeightField,
    length: f32,
    width: f32,
    above: f32,
    x: f32,
    y: f32,
    yaw: f32,
) -> Isometry3<f32> {
    let (hl, hw) = (0.5 * length, 0.5 * width);
    let f = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let l = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
    let h = |a: f32, b: f32| {
        let p = f * a + l * b;
        ground.height(x + p.x, y + p.y)
    };
    let (fl, fr, rl, rr) = (h(hl, hw), h(hl, -hw), h(-hl, hw), h(-hl, -hw));
    let forward = Vector3::new(f.x, f.y, 0.5 * (fl + fr - rl - rr) / (2.0 * hl)).normalize();
    let left0 = Vector3::new(l.x, l.y, 0.5 * (fl + rl - fr - rr) / (2.0 * hw));
    let up = forward.cross(&left0).normalize();
    let left = up.cross(&forward);
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[forward, left, up]));
    let centre = Vector3::new(x, y, 0.25 * (fl + fr + rl + rr)) + up * above;
    Isometry3::from_parts(
        Translation3::from(centre),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// Pitch and roll of a vehicle orientation (rotation columns forward, left, up as built by
/// [`vehicle_pose_on`]), degrees: pitch is the forward axis's angle above the horizontal
/// (positive nose up), roll the left axis's tilt about the forward axis (positive left side
/// up).
pub fn pitch_roll_deg(rotation: &UnitQuaternion<f32>) -> (f32, f32) {
    let m = rotation.to_rotation_matrix();
    // Row 2 holds the world-up components of the forward, left and up axes.
    let (forward_z, left_z, up_z) = (m[(2, 0)], m[(2, 1)], m[(2, 2)]);
    let pitch = forward_z.clamp(-1.0, 1.0).asin();
    let roll = left_z.atan2(up_z);
    (pitch.to_degrees(), roll.to_degrees())
}
