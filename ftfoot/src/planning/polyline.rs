//! Polylines in the ground plane, metres: length, and the distances between driven
//! trajectories and paths taken on the polylines themselves (point-to-segment), not on their
//! vertices. Planners and trials share them.

use std::ops::Range;

/// Step at which [`hausdorff`] densifies the polylines, metres. The sampled directed distance
/// is at most half a step below the exact one on the polyline (the distance to a polyline is
/// 1-Lipschitz along the other).
pub const HAUSDORFF_STEP_M: f64 = 0.02;

/// Euclidean distance between two points.
pub fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Length of a polyline, metres (0 for fewer than two points).
pub fn path_length(path: &[[f64; 2]]) -> f64 {
    path.windows(2).map(|w| distance(w[0], w[1])).sum()
}

/// Distance from `p` to the segment `a`-`b` (to `a` if the segment is a point).
pub fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    distance(p, [a[0] + t * dx, a[1] + t * dy])
}

/// Distance from `p` to the polyline `path` (its only point if it has one; infinite if empty).
pub fn distance_to_polyline(p: [f64; 2], path: &[[f64; 2]]) -> f64 {
    match path {
        [] => f64::INFINITY,
        [a] => distance(p, *a),
        _ => path
            .windows(2)
            .map(|w| point_segment_distance(p, w[0], w[1]))
            .fold(f64::INFINITY, f64::min),
    }
}

/// Mean over the trajectory's points of their distance to the path polyline, metres (NaN for
/// an empty trajectory).
pub fn cross_track_error(trajectory: &[[f64; 2]], path: &[[f64; 2]]) -> f64 {
    if trajectory.is_empty() {
        return f64::NAN;
    }
    let total: f64 = trajectory
        .iter()
        .map(|&p| distance_to_polyline(p, path))
        .sum();
    total / trajectory.len() as f64
}

/// Largest distance from a trajectory point to the path polyline, metres (0 if empty).
pub fn max_cross_track_error(trajectory: &[[f64; 2]], path: &[[f64; 2]]) -> f64 {
    trajectory
        .iter()
        .map(|&p| distance_to_polyline(p, path))
        .fold(0.0, f64::max)
}

/// Every vertex of `path` plus points at most `step` apart along each segment.
pub fn densify(path: &[[f64; 2]], step: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(path.len());
    if let Some(&first) = path.first() {
        out.push(first);
    }
    for w in path.windows(2) {
        let (a, b) = (w[0], w[1]);
        let n = ((distance(a, b) / step).ceil() as usize).max(1);
        for k in 1..=n {
            let t = k as f64 / n as f64;
            out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
        }
    }
    out
}

/// The smallest axis-aligned rectangle holding `points`, as (lowest, highest) corner;
/// `None` for no points.
pub fn bounding_box(points: &[[f64; 2]]) -> Option<([f64; 2], [f64; 2])> {
    let first = *points.first()?;
    let (mut lo, mut hi) = (first, first);
    for p in points {
        for a in 0..2 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    Some((lo, hi))
}

/// The longest stretch of `path` (by length) that never reverses: no segment turns more than
/// 90 degrees from the one before it (segments of no length are passed over). A drive that
/// backs out of a dead end, or pivots on the spot to go back the way it came, reverses there;
/// a vehicle with a turning radius cannot follow that point. Indices into `path`.
pub fn longest_forward_run(path: &[[f64; 2]]) -> Range<usize> {
    let mut best = 0..path.len().min(1);
    let (mut best_len, mut start, mut len) = (0.0, 0, 0.0);
    let mut heading: Option<[f64; 2]> = None;
    for k in 1..path.len() {
        let d = [path[k][0] - path[k - 1][0], path[k][1] - path[k - 1][1]];
        let step = distance(path[k - 1], path[k]);
        if step > 1e-9 {
            if heading.is_some_and(|h| h[0] * d[0] + h[1] * d[1] < 0.0) {
                // Reverses at k - 1: the next stretch starts there.
                (start, len) = (k - 1, 0.0);
            }
            heading = Some(d);
        }
        len += step;
        if len > best_len {
            (best, best_len) = (start..k + 1, len);
        }
    }
    best
}

/// Directed Hausdorff distance from polyline `a` to polyline `b`: how far the point of `a`
/// farthest from `b` lies from it, metres (`a` densified at [`HAUSDORFF_STEP_M`], exact
/// point-to-segment distances to `b`). 0 if `a` is empty, infinite if only `b` is.
pub fn directed_hausdorff(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    densify(a, HAUSDORFF_STEP_M)
        .into_iter()
        .map(|p| distance_to_polyline(p, b))
        .fold(0.0, f64::max)
}

/// Symmetric Hausdorff distance between two polylines, metres: the larger of the two
/// directed distances.
pub fn hausdorff(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    directed_hausdorff(a, b).max(directed_hausdorff(b, a))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bounding_box_holds_every_point() {
        let points = [[1.0, -2.0], [-3.0, 4.0], [0.5, 0.5]];
        assert_eq!(bounding_box(&points), Some(([-3.0, -2.0], [1.0, 4.0])));
        assert_eq!(bounding_box(&[]), None);
    }

    #[test]
    fn the_longest_forward_run_stops_where_the_path_reverses() {
        // Out 3 m east, back 5 m west (a reversal at x = 3), then north 1 m.
        let path = [
            [0.0, 0.0],
            [1.0, 0.0],
            [3.0, 0.0],
            [3.0, 0.0],
            [1.0, 0.0],
            [-2.0, 0.0],
            [-2.0, 1.0],
        ];
        assert_eq!(longest_forward_run(&path), 3..7);
        // A right-angle turn is not a reversal.
        let corner = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.5, 2.5]];
        assert_eq!(longest_forward_run(&corner), 0..4);
        assert_eq!(longest_forward_run(&[[1.0, 1.0]]), 0..1);
        assert_eq!(longest_forward_run(&[]), 0..0);
    }
    use proptest::prelude::*;

    fn polyline() -> impl Strategy<Value = Vec<[f64; 2]>> {
        prop::collection::vec(prop::array::uniform2(-10.0f64..10.0), 2..7)
    }

    #[test]
    fn lengths_and_point_to_segment_distances() {
        assert_eq!(path_length(&[[0.0, 0.0], [3.0, 4.0], [3.0, 6.0]]), 7.0);
        assert_eq!(path_length(&[[1.0, 1.0]]), 0.0);
        let (a, b) = ([0.0, 0.0], [10.0, 0.0]);
        assert_eq!(point_segment_distance([5.0, 2.0], a, b), 2.0);
        assert_eq!(
            point_segment_distance([-3.0, 4.0], a, b),
            5.0,
            "beyond an end"
        );
        assert_eq!(
            point_segment_distance([13.0, -4.0], a, b),
            5.0,
            "beyond the other"
        );
        assert_eq!(point_segment_distance([1.0, 1.0], a, a), 2f64.sqrt());
        // Between the vertices, not at them: a vertex-only distance would say 5.
        assert_eq!(distance_to_polyline([5.0, 0.5], &[a, b]), 0.5);
    }

    #[test]
    fn cross_track_error_is_the_mean_offset() {
        let path = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]];
        let traj: Vec<[f64; 2]> = (0..=10).map(|k| [k as f64 * 0.9, 0.3]).collect();
        assert!((cross_track_error(&traj, &path) - 0.3).abs() < 1e-12);
        let mixed = [[2.0, 0.0], [4.0, -1.0], [11.0, 5.0]];
        assert!((cross_track_error(&mixed, &path) - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(max_cross_track_error(&mixed, &path), 1.0);
        assert!(cross_track_error(&[], &path).is_nan());
    }

    #[test]
    fn hausdorff_of_identical_paths_is_zero() {
        let p = [[0.0, 0.0], [3.0, 1.0], [5.0, -2.0], [9.0, 0.0]];
        // Zero up to rounding: densified points sit on their segment to within an ulp.
        assert!(hausdorff(&p, &p) < 1e-12);
        // The same polyline with extra vertices on it is the same set.
        let dense = densify(&p, 0.37);
        assert!(hausdorff(&p, &dense) < 1e-12);
    }

    #[test]
    fn hausdorff_of_a_shifted_path_is_the_shift() {
        let p: Vec<[f64; 2]> = (0..20)
            .map(|k| [k as f64, (k as f64 * 0.3).sin()])
            .collect();
        for d in [0.05, 0.5, 3.0] {
            let q: Vec<[f64; 2]> = p.iter().map(|a| [a[0], a[1] + d]).collect();
            let h = hausdorff(&p, &q);
            // Perpendicular offsets make it at most d; the ends offset by d vertically from
            // a path whose end tangent is not horizontal keep it within a few percent of d.
            assert!(h <= d + 1e-9 && h > 0.8 * d, "shift {d}: {h}");
        }
        let line = [[0.0, 0.0], [10.0, 0.0]];
        for d in [0.1, 1.0, 2.5] {
            let shifted = [[0.0, d], [10.0, d]];
            assert!((hausdorff(&line, &shifted) - d).abs() < 1e-12, "shift {d}");
        }
    }

    #[test]
    fn hausdorff_of_a_detour_is_its_height_and_one_sided() {
        let straight = [[0.0, 0.0], [10.0, 0.0]];
        let detour = [[0.0, 0.0], [4.0, 0.0], [5.0, 2.0], [6.0, 0.0], [10.0, 0.0]];
        // From the detour, its apex is 2 m from the straight path.
        assert!((directed_hausdorff(&detour, &straight) - 2.0).abs() < 1e-12);
        // From the straight path, the farthest point is (5, 0), 2/sqrt(5) from the detour's
        // flanks: far less than the height.
        let back = directed_hausdorff(&straight, &detour);
        let exact = 2.0 / 5f64.sqrt();
        assert!(
            back <= exact + 1e-12 && back > exact - HAUSDORFF_STEP_M,
            "{back}"
        );
        assert!((hausdorff(&straight, &detour) - 2.0).abs() < 1e-12);
        assert!((hausdorff(&detour, &straight) - 2.0).abs() < 1e-12);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn hausdorff_is_symmetric_and_bounds_both_directions(a in polyline(), b in polyline()) {
            let (ab, ba) = (directed_hausdorff(&a, &b), directed_hausdorff(&b, &a));
            let h = hausdorff(&a, &b);
            prop_assert_eq!(h, hausdorff(&b, &a));
            prop_assert!(h >= ab && h >= ba);
            prop_assert!(h == ab || h == ba);
            // Every vertex of each lies within h (+ the sampling slack) of the other.
            for p in &a {
                prop_assert!(distance_to_polyline(*p, &b) <= h + 1e-9);
            }
            for p in &b {
                prop_assert!(distance_to_polyline(*p, &a) <= h + 1e-9);
            }
            prop_assert!(hausdorff(&a, &a) < 1e-12);
        }

        #[test]
        fn hausdorff_of_a_translation_is_at_most_its_length(
            a in polyline(),
            v in prop::array::uniform2(-3.0f64..3.0),
        ) {
            let b: Vec<[f64; 2]> = a.iter().map(|p| [p[0] + v[0], p[1] + v[1]]).collect();
            let h = hausdorff(&a, &b);
            prop_assert!(h <= v[0].hypot(v[1]) + 1e-9);
        }
    }
}
