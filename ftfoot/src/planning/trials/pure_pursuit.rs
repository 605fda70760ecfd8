//! Pure pursuit: steer along the circular arc, tangent to the heading, that passes through
//! the path point a lookahead distance ahead of the vehicle's progress.
//!
//! Progress is the arc length of the vehicle's projection on the path, searched only forward
//! from the last projection and within a window ahead of it, so a path that loops back on or
//! crosses itself is never mistaken for its other pass. Past the path's end the target
//! continues along the last segment, so the vehicle drives straight through the goal instead
//! of circling it.

use crate::planning::polyline::distance;
use crate::planning::trials::vehicle::VehicleState;

/// What the controller asks for at one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Curvature to drive, 1/m (positive turns left), clamped to the vehicle's limit.
    pub curvature: f64,
    /// The lookahead point it steered at.
    pub target: [f64; 2],
    /// Arc length of the vehicle's projection on the path, metres (never decreases).
    pub progress_m: f64,
}

/// A pure pursuit follower of one path.
#[derive(Clone, Debug)]
pub struct PurePursuit {
    /// The path with repeated points removed.
    path: Vec<[f64; 2]>,
    /// Arc length at each point of `path`.
    along: Vec<f64>,
    lookahead_m: f64,
    max_curvature: f64,
    /// How far ahead of the current projection the next one is searched, metres.
    window_m: f64,
    /// Segment of the current projection.
    segment: usize,
    progress_m: f64,
}

impl PurePursuit {
    /// A follower of `path` (at least one point) steering at the point `lookahead_m` ahead of
    /// its progress, curvature clamped to ±`max_curvature`. The projection is searched up to
    /// `2 · lookahead_m + 1` metres ahead of the last one.
    ///
    /// # Panics
    /// If `path` is empty or `lookahead_m` is not positive.
    pub fn new(path: &[[f64; 2]], lookahead_m: f64, max_curvature: f64) -> PurePursuit {
        assert!(!path.is_empty(), "pure pursuit needs a path");
        assert!(lookahead_m > 0.0, "lookahead must be positive");
        let mut pts: Vec<[f64; 2]> = Vec::with_capacity(path.len());
        for &p in path {
            if pts.last().is_none_or(|&q| distance(p, q) > 1e-9) {
                pts.push(p);
            }
        }
        let mut along = Vec::with_capacity(pts.len());
        let mut s = 0.0;
        for (k, &p) in pts.iter().enumerate() {
            if k > 0 {
                s += distance(pts[k - 1], p);
            }
            along.push(s);
        }
        PurePursuit {
            path: pts,
            along,
            lookahead_m,
            max_curvature,
            window_m: 2.0 * lookahead_m + 1.0,
            segment: 0,
            progress_m: 0.0,
        }
    }

    /// Length of the path, metres.
    pub fn length_m(&self) -> f64 {
        *self.along.last().unwrap_or(&0.0)
    }

    /// Progress along the path so far, metres.
    pub fn progress_m(&self) -> f64 {
        self.progress_m
    }

    /// The path's last point.
    pub fn goal(&self) -> [f64; 2] {
        self.path[self.path.len() - 1]
    }

    /// Advance the progress to the projection of (x, y): the nearest point on the segments
    /// from the current one up to the search window ahead of it. Returns the progress.
    pub fn update_progress(&mut self, x: f64, y: f64) -> f64 {
        let p = [x, y];
        let mut best = (f64::INFINITY, self.segment, self.progress_m);
        let limit = self.progress_m + self.window_m;
        let mut k = self.segment;
        while k + 1 < self.path.len() && self.along[k] <= limit {
            let (a, b) = (self.path[k], self.path[k + 1]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = self.along[k + 1] - self.along[k];
            let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (len * len)).clamp(0.0, 1.0);
            let d = distance(p, [a[0] + t * dx, a[1] + t * dy]);
            if d < best.0 {
                best = (d, k, self.along[k] + t * len);
            }
            k += 1;
        }
        if best.0.is_finite() {
            self.segment = best.1;
            self.progress_m = self.progress_m.max(best.2);
        }
        self.progress_m
    }

    /// The path point at arc length `s`, continued along the last segment past the end.
    pub fn point_at(&self, s: f64) -> [f64; 2] {
        let n = self.path.len();
        if n == 1 {
            return self.path[0];
        }
        let k = match self.along.partition_point(|&a| a <= s) {
            0 => 0,
            i => (i - 1).min(n - 2),
        };
        let (a, b) = (self.path[k], self.path[k + 1]);
        let len = self.along[k + 1] - self.along[k];
        let t = (s - self.along[k]) / len;
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    }

    /// Update the progress from the pose the vehicle believes it has and steer at the
    /// lookahead point: curvature 2·lateral / distance² of the target in the vehicle frame.
    pub fn control(&mut self, pose: &VehicleState) -> Command {
        let progress_m = self.update_progress(pose.x, pose.y);
        let target = self.point_at(progress_m + self.lookahead_m);
        let (dx, dy) = (target[0] - pose.x, target[1] - pose.y);
        let (sin, cos) = pose.yaw.sin_cos();
        let lateral = -sin * dx + cos * dy;
        let d2 = dx * dx + dy * dy;
        let curvature = if d2 > 1e-12 {
            (2.0 * lateral / d2).clamp(-self.max_curvature, self.max_curvature)
        } else {
            0.0
        };
        Command {
            curvature,
            target,
            progress_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_follows_the_pass_it_is_on_not_the_nearest_one() {
        // Out along y = 0 and back along y = 0.3: on the way back the vehicle drives nearer
        // the outward leg (y = 0.14), which a global nearest-point search would pick.
        let path = [[0.0, 0.0], [10.0, 0.0], [10.0, 0.3], [0.0, 0.3]];
        let mut pp = PurePursuit::new(&path, 1.0, 1.0);
        assert_eq!(pp.length_m(), 20.3);
        let mut last = 0.0;
        for k in 0..=100 {
            let x = k as f64 * 0.1;
            let s = pp.update_progress(x, -0.1);
            assert!((s - x).abs() < 1e-9, "outward at {x}: {s}");
            assert!(s >= last);
            last = s;
        }
        // Round the corner, then back.
        let s = pp.update_progress(10.1, 0.15);
        assert!((s - 10.15).abs() < 1e-9, "at the corner: {s}");
        last = s;
        for k in 2..=100 {
            let x = 10.0 - k as f64 * 0.1;
            let s = pp.update_progress(x, 0.14);
            assert!(
                (s - (10.3 + k as f64 * 0.1)).abs() < 1e-9,
                "back at {x}: {s}"
            );
            assert!(s >= last);
            last = s;
        }
    }

    #[test]
    fn progress_on_a_closed_loop_starts_at_its_start() {
        // A square loop whose end is its start: standing there is progress 0, not the end.
        let path = [[0.0, 0.0], [5.0, 0.0], [5.0, 5.0], [0.0, 5.0], [0.0, 0.0]];
        let mut pp = PurePursuit::new(&path, 1.0, 1.0);
        assert_eq!(pp.update_progress(0.05, -0.01), 0.05);
        let c = pp.control(&VehicleState {
            x: 0.05,
            y: 0.0,
            yaw: 0.0,
        });
        assert!((c.target[0] - 1.05).abs() < 1e-12 && c.target[1] == 0.0);
        assert_eq!(c.curvature, 0.0);
    }

    #[test]
    fn steering_turns_towards_the_path_and_respects_the_limit() {
        let path = [[0.0, 0.0], [20.0, 0.0]];
        let mut pp = PurePursuit::new(&path, 2.0, 0.5);
        // Left of the path facing along it: turn right (negative), by 2·lateral/d².
        let c = pp.control(&VehicleState {
            x: 3.0,
            y: 0.5,
            yaw: 0.0,
        });
        let expected = 2.0 * -0.5 / (4.0 + 0.25);
        assert!((c.curvature - expected).abs() < 1e-12, "{c:?}");
        // Far off and facing away: clamped.
        let c = pp.control(&VehicleState {
            x: 3.0,
            y: -1.0,
            yaw: -1.5,
        });
        assert_eq!(c.curvature, 0.5);
        // Past the end the target continues straight on.
        let end = pp.point_at(25.0);
        assert!((end[0] - 25.0).abs() < 1e-12 && end[1] == 0.0);
        assert_eq!(pp.point_at(-1.0), [-1.0, 0.0]);
        assert_eq!(pp.goal(), [20.0, 0.0]);
    }
}
