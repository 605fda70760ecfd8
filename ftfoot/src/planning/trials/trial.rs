//! One simulated drive of a path, and many of them: the vehicle follows the path with pure
//! pursuit on the ground truth, with noise in what it does and in where it thinks it is,
//! until it reaches the goal, touches ground it cannot cross, tips over, leaves the map or
//! runs out of time.
//!
//! Each step: the controller sees the true pose plus localisation noise, steers, the
//! commanded curvature and speed get actuation noise, the vehicle moves `dt` (clamped to its
//! limits), and the new true pose is checked in this order: every sample of its footprint
//! rectangle (width x length at its pose, sampled at the truth grid's cell) must lie on the
//! map (else [`Failure::LeftMap`]) on a cell costing below 0.5 and known (else
//! [`Failure::Forbidden`]); the pitch and roll of the ground under its four wheels
//! ([`vehicle_pose_on`]) must stay within `max_slope_deg` (else [`Failure::TippedOver`]). It
//! succeeds once its true position is within `goal_tolerance_m` of the path's end while its
//! progress along the path is past `length - goal_tolerance_m - lookahead_m` (so a loop
//! that starts where it ends is not done at once), and times out at
//! `time_limit_factor · length / max_speed + time_slack_s`.

use crate::planning::grid::CostGrid;
use crate::planning::polyline::{cross_track_error, distance};
use crate::planning::trials::pure_pursuit::PurePursuit;
use crate::planning::trials::vehicle::{Vehicle, VehicleState};
use crate::world::driving::drive::{pitch_roll_deg, vehicle_pose_on};
use crate::world::terrain::heightfield::HeightField;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::Normal;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Truth cost at or above which a cell cannot be crossed (the world's passable cells cost
/// below 0.5, blocked ones 1.0).
pub const IMPASSABLE_COST: f32 = 0.5;

/// How a trial is run; every key has a default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrialConfig {
    /// Simulation step, seconds (in (0, 1]).
    pub dt: f64,
    /// Pure pursuit lookahead along the path, metres (> 0).
    pub lookahead_m: f64,
    /// How near the path's end the vehicle must come, metres (> 0).
    pub goal_tolerance_m: f64,
    /// Time limit = `time_limit_factor` · path length / vehicle speed + `time_slack_s` (> 0).
    pub time_limit_factor: f64,
    /// Seconds added to the time limit (>= 0).
    pub time_slack_s: f64,
    /// Standard deviation of the noise added to the commanded curvature each step, 1/m.
    pub curvature_noise_std: f64,
    /// Standard deviation of the noise added to the commanded speed each step, m/s.
    pub speed_noise_std: f64,
    /// Standard deviation of the noise on each coordinate of the position the controller
    /// sees, metres (fresh each step).
    pub position_noise_std_m: f64,
    /// Standard deviation of the noise on the heading the controller sees, radians.
    pub yaw_noise_std_rad: f64,
}

impl Default for TrialConfig {
    fn default() -> Self {
        TrialConfig {
            dt: 0.05,
            lookahead_m: 1.5,
            goal_tolerance_m: 0.5,
            time_limit_factor: 2.0,
            time_slack_s: 10.0,
            curvature_noise_std: 0.05,
            speed_noise_std: 0.1,
            position_noise_std_m: 0.05,
            yaw_noise_std_rad: 0.02,
        }
    }
}

/// A [`TrialConfig`] value that cannot work, with its key.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("trial config: {key} {reason}")]
pub struct TrialConfigError {
    /// The offending key, as spelled in the config.
    pub key: &'static str,
    /// What is wrong with its value.
    pub reason: String,
}

impl TrialConfig {
    /// Refuses, naming the key, a step outside (0, 1] s, a lookahead, goal tolerance or time
    /// factor that is not a positive number, and a slack or noise that is negative or not a
    /// number.
    pub fn validate(&self) -> Result<(), TrialConfigError> {
        let bad = |key: &'static str, reason: String| Err(TrialConfigError { key, reason });
        if !(self.dt > 0.0 && self.dt <= 1.0) {
            return bad("dt", format!("must be in (0, 1] seconds, got {}", self.dt));
        }
        let positive = [
            ("lookahead_m", self.lookahead_m),
            ("goal_tolerance_m", self.goal_tolerance_m),
            ("time_limit_factor", self.time_limit_factor),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(key, format!("must be a positive number, got {v}"));
            }
        }
        let non_negative = [
            ("time_slack_s", self.time_slack_s),
            ("curvature_noise_std", self.curvature_noise_std),
            ("speed_noise_std", self.speed_noise_std),
            ("position_noise_std_m", self.position_noise_std_m),
            ("yaw_noise_std_rad", self.yaw_noise_std_rad),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, format!("must be a number >= 0, got {v}"));
            }
        }
        Ok(())
    }

    /// The time limit of a path `length_m` long driven at `speed` m/s, seconds.
    pub fn time_limit_s(&self, length_m: f64, speed: f64) -> f64 {
        self.time_limit_factor * length_m / speed + self.time_slack_s
    }

    /// The same config without any noise.
    pub fn noiseless(&self) -> TrialConfig {
        TrialConfig {
            curvature_noise_std: 0.0,
            speed_noise_std: 0.0,
            position_noise_std_m: 0.0,
            yaw_noise_std_rad: 0.0,
            ..self.clone()
        }
    }
}

/// Why a trial failed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Failure {
    /// The footprint touched a truth cell costing 0.5 or more, or an unknown one: the centre
    /// of that cell, world metres.
    Forbidden { x: f64, y: f64 },
    /// Pitch or roll beyond the vehicle's `max_slope_deg` (signed: nose up, left side up).
    TippedOver { pitch_deg: f64, roll_deg: f64 },
    /// The goal was not reached within the time limit.
    Timeout,
    /// Part of the footprint left the truth grid or the height field.
    LeftMap,
}

impl Failure {
    /// Short name of the kind, as in the serialised form.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Failure::Forbidden { .. } => "forbidden",
            Failure::TippedOver { .. } => "tipped_over",
            Failure::Timeout => "timeout",
            Failure::LeftMap => "left_map",
        }
    }
}

/// How one trial went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialOutcome {
    /// Whether it reached the goal.
    pub reached: bool,
    /// Why not, if it did not.
    pub failure: Option<Failure>,
    /// True footprint-centre positions, one per step from the start to where it ended.
    pub trajectory: Vec<[f64; 2]>,
    /// Simulated time at the end, seconds.
    pub time_s: f64,
    /// Mean distance of the trajectory to the path ([`cross_track_error`]), metres.
    pub cross_track_error_m: f64,
    /// Share of the path's length driven when the trial ended, in [0, 1]: 1 when it reached
    /// the goal, else the progress the controller last measured over the length (the
    /// distance driven before the first contact, as field trials count the distance driven
    /// between interventions).
    pub completion: f64,
}

/// Failures of a set of trials by kind.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FailureCounts {
    pub forbidden: usize,
    pub tipped_over: usize,
    pub timeout: usize,
    pub left_map: usize,
}

impl FailureCounts {
    /// All failures.
    pub fn total(&self) -> usize {
        self.forbidden + self.tipped_over + self.timeout + self.left_map
    }
}

/// How a set of trials of one path went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialSummary {
    pub trials: usize,
    pub successes: usize,
    /// `successes / trials` (0 for no trials).
    pub success_rate: f64,
    /// Mean over all trials (failed ones too) of their cross-track error, metres (NaN for no
    /// trials).
    pub mean_cte_m: f64,
    /// Mean time of the successful trials, seconds (None if none succeeded).
    pub mean_success_time_s: Option<f64>,
    /// Mean over all trials of the share of the path driven ([`TrialOutcome::completion`];
    /// NaN for no trials).
    pub mean_completion: f64,
    pub failures: FailureCounts,
    /// Centre of the forbidden cell each failed-by-contact trial touched first, in trial
    /// order (world metres): where the map let the platform down.
    pub contacts: Vec<[f64; 2]>,
}

impl TrialSummary {
    /// The summary of `outcomes`, summed in their order.
    pub fn from_outcomes(outcomes: &[TrialOutcome]) -> TrialSummary {
        let trials = outcomes.len();
        let successes = outcomes.iter().filter(|o| o.reached).count();
        let mut failures = FailureCounts::default();
        let mut contacts = Vec::new();
        for f in outcomes.iter().filter_map(|o| o.failure.as_ref()) {
            match *f {
                Failure::Forbidden { x, y } => {
                    failures.forbidden += 1;
                    contacts.push([x, y]);
                }
                Failure::TippedOver { .. } => failures.tipped_over += 1,
                Failure::Timeout => failures.timeout += 1,
                Failure::LeftMap => failures.left_map += 1,
            }
        }
        let cte: f64 = outcomes.iter().map(|o| o.cross_track_error_m).sum();
        let completion: f64 = outcomes.iter().map(|o| o.completion).sum();
        let time: f64 = outcomes
            .iter()
            .filter(|o| o.reached)
            .map(|o| o.time_s)
            .sum();
        TrialSummary {
            trials,
            successes,
            success_rate: if trials == 0 {
                0.0
            } else {
                successes as f64 / trials as f64
            },
            mean_cte_m: cte / trials as f64,
            mean_success_time_s: (successes > 0).then(|| time / successes as f64),
            mean_completion: completion / trials as f64,
            failures,
            contacts,
        }
    }
}

/// Local (forward, left) offsets sampling a vehicle's footprint rectangle at most `cell`
/// apart, front row first.
fn footprint_samples(vehicle: &Vehicle, cell: f64) -> Vec<[f64; 2]> {
    let ticks = |extent: f64| {
        let n = ((extent / cell).ceil() as usize).max(1) + 1;
        (0..n)
            .map(move |k| extent * (k as f64 / (n - 1) as f64 - 0.5))
            .collect::<Vec<f64>>()
    };
    let (along, across) = (ticks(vehicle.length), ticks(vehicle.width));
    along
        .iter()
        .rev()
        .flat_map(|&a| across.iter().map(move |&b| [a, b]))
        .collect()
}

/// Everything a step's checks look at.
struct Checker<'a> {
    truth: &'a CostGrid,
    ground: &'a HeightField,
    vehicle: &'a Vehicle,
    samples: Vec<[f64; 2]>,
}

impl Checker<'_> {
    /// The failure of standing at `s`, if any.
    fn check(&self, s: &VehicleState) -> Option<Failure> {
        let (sin, cos) = s.yaw.sin_cos();
        let mut blocked = None;
        for &[a, b] in &self.samples {
            let (x, y) = (s.x + a * cos - b * sin, s.y + a * sin + b * cos);
            if !self.ground.contains(x as f32, y as f32) {
                return Some(Failure::LeftMap);
            }
            let Some((i, j)) = self.truth.frame.cell_of(x, y) else {
                return Some(Failure::LeftMap);
            };
            let c = self.truth.cost[j * self.truth.frame.cols + i];
            if blocked.is_none() && (c.is_nan() || c >= IMPASSABLE_COST) {
                let [cx, cy] = self.truth.frame.centre(i, j);
                blocked = Some(Failure::Forbidden { x: cx, y: cy });
            }
        }
        if blocked.is_some() {
            return blocked;
        }
        let v = self.vehicle;
        let pose = vehicle_pose_on(
            self.ground,
            v.length as f32,
            v.width as f32,
            0.0,
            s.x as f32,
            s.y as f32,
            s.yaw as f32,
        );
        let (pitch, roll) = pitch_roll_deg(&pose.rotation);
        let (pitch, roll) = (f64::from(pitch), f64::from(roll));
        (pitch.abs() > v.max_slope_deg || roll.abs() > v.max_slope_deg).then_some(
            Failure::TippedOver {
                pitch_deg: pitch,
                roll_deg: roll,
            },
        )
    }
}

/// Heading of the path's first segment of non-zero length (0 if it has none).
fn initial_heading(path: &[[f64; 2]]) -> f64 {
    path.iter()
        .find(|p| distance(**p, path[0]) > 1e-9)
        .map_or(0.0, |p| (p[1] - path[0][1]).atan2(p[0] - path[0][0]))
}

/// Drive `path` (world metres, at least one point) once on the ground truth `truth` and
/// `ground`, starting at its first point facing along its first segment, with noise drawn
/// from a ChaCha8 stream seeded by `seed`.
///
/// # Panics
/// If `path` is empty or `cfg` does not validate.
pub fn run_trial(
    path: &[[f64; 2]],
    truth: &CostGrid,
    ground: &HeightField,
    vehicle: &Vehicle,
    cfg: &TrialConfig,
    seed: u64,
) -> TrialOutcome {
    if let Err(e) = cfg.validate() {
        panic!("run_trial: {e}");
    }
    assert!(!path.is_empty(), "run_trial: empty path");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = |std: f64| Normal::new(0.0, std).expect("validated: finite and >= 0");
    let (n_kappa, n_speed) = (normal(cfg.curvature_noise_std), normal(cfg.speed_noise_std));
    let (n_pos, n_yaw) = (
        normal(cfg.position_noise_std_m),
        normal(cfg.yaw_noise_std_rad),
    );
    let checker = Checker {
        truth,
        ground,
        vehicle,
        samples: footprint_samples(vehicle, truth.frame.cell),
    };
    let mut pursuit = PurePursuit::new(path, cfg.lookahead_m, vehicle.max_curvature());
    let length = pursuit.length_m();
    let goal = pursuit.goal();
    let near_end = length - cfg.goal_tolerance_m - cfg.lookahead_m;
    let steps = (cfg.time_limit_s(length, vehicle.max_speed) / cfg.dt).ceil() as usize;

    let mut state = VehicleState {
        x: path[0][0],
        y: path[0][1],
        yaw: initial_heading(path),
    };
    let mut trajectory = vec![[state.x, state.y]];
    let finish =
        |failure: Option<Failure>, time_s: f64, trajectory: Vec<[f64; 2]>, progress: f64| {
            let cross_track_error_m = cross_track_error(&trajectory, path);
            let completion = match failure {
                None => 1.0,
                Some(_) if length > 0.0 => (progress / length).clamp(0.0, 1.0),
                Some(_) => 0.0,
            };
            TrialOutcome {
                reached: failure.is_none(),
                failure,
                trajectory,
                time_s,
                cross_track_error_m,
                completion,
            }
        };
    let arrived = |s: &VehicleState, progress: f64| {
        progress >= near_end && distance([s.x, s.y], goal) <= cfg.goal_tolerance_m
    };
    if let Some(f) = checker.check(&state) {
        return finish(Some(f), 0.0, trajectory, 0.0);
    }
    if arrived(&state, 0.0) {
        return finish(None, 0.0, trajectory, 0.0);
    }
    for k in 1..=steps {
        let seen = VehicleState {
            x: state.x + rng.sample(n_pos),
            y: state.y + rng.sample(n_pos),
            yaw: state.yaw + rng.sample(n_yaw),
        };
        let command = pursuit.control(&seen);
        let kappa = command.curvature + rng.sample(n_kappa);
        let speed = vehicle.max_speed + rng.sample(n_speed);
        state = vehicle.step(state, kappa, speed, cfg.dt);
        trajectory.push([state.x, state.y]);
        let t = k as f64 * cfg.dt;
        if let Some(f) = checker.check(&state) {
            return finish(Some(f), t, trajectory, pursuit.progress_m());
        }
        if arrived(&state, pursuit.progress_m()) {
            return finish(None, t, trajectory, pursuit.progress_m());
        }
    }
    let (end, progress) = (steps as f64 * cfg.dt, pursuit.progress_m());
    finish(Some(Failure::Timeout), end, trajectory, progress)
}

/// `n` trials of `path`, trial k seeded `seed + k` (wrapping), run in parallel on the
/// current rayon pool; the outcomes in trial order, the same for any thread count.
pub fn run_trial_outcomes(
    path: &[[f64; 2]],
    truth: &CostGrid,
    ground: &HeightField,
    vehicle: &Vehicle,
    cfg: &TrialConfig,
    n: usize,
    seed: u64,
) -> Vec<TrialOutcome> {
    (0..n as u64)
        .into_par_iter()
        .map(|k| run_trial(path, truth, ground, vehicle, cfg, seed.wrapping_add(k)))
        .collect()
}

/// The summary of `n` trials of `path` (see [`run_trial_outcomes`]).
pub fn run_trials(
    path: &[[f64; 2]],
    truth: &CostGrid,
    ground: &HeightField,
    vehicle: &Vehicle,
    cfg: &TrialConfig,
    n: usize,
    seed: u64,
) -> TrialSummary {
    TrialSummary::from_outcomes(&run_trial_outcomes(
        path, truth, ground, vehicle, cfg, n, seed,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::grid::GridFrame;
    use crate::planning::polyline::max_cross_track_error;
    use crate::world::driving::platform::{PlatformKind, ALL_PLATFORMS};

    /// Map side and cell, metres.
    const SIZE: f64 = 30.0;
    const CELL: f64 = 0.1;

    /// A free truth grid over a height field `h(x, y)`, both on the world's vertex grid.
    fn world(h: impl Fn(f32, f32) -> f32) -> (CostGrid, HeightField) {
        let n = (SIZE / CELL).round() as usize + 1;
        let ground = HeightField::from_fn(n, n, CELL as f32, h);
        let frame = GridFrame {
            cols: n,
            rows: n,
            cell: CELL,
            origin: [0.0, 0.0],
        };
        (CostGrid::filled(frame, 0.1), ground)
    }

    fn flat() -> (CostGrid, HeightField) {
        world(|_, _| 0.0)
    }

    fn line(a: [f64; 2], b: [f64; 2]) -> Vec<[f64; 2]> {
        let n = (distance(a, b) / 0.25).ceil() as usize;
        (0..=n)
            .map(|k| {
                let t = k as f64 / n as f64;
                [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
            })
            .collect()
    }

    /// A full counter-clockwise circle starting and ending at its east point.
    fn circle(centre: [f64; 2], r: f64) -> Vec<[f64; 2]> {
        let n = (std::f64::consts::TAU * r / 0.1).ceil() as usize;
        (0..=n)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                [centre[0] + r * a.cos(), centre[1] + r * a.sin()]
            })
            .collect()
    }

    fn warthog() -> Vehicle {
        Vehicle::from_kind(PlatformKind::Warthog)
    }

    #[test]
    fn config_defaults_round_trip_and_bad_keys_are_named() {
        let cfg = TrialConfig::default();
        cfg.validate().unwrap();
        let text = toml::to_string(&cfg).unwrap();
        assert_eq!(toml::from_str::<TrialConfig>(&text).unwrap(), cfg);
        let partial: TrialConfig = toml::from_str("lookahead_m = 2.5").unwrap();
        assert_eq!(partial.lookahead_m, 2.5);
        assert_eq!(partial.dt, cfg.dt);
        assert!(toml::from_str::<TrialConfig>("look_ahead = 2.5").is_err());
        type Spoil = fn(&mut TrialConfig);
        let cases: [(&str, Spoil); 5] = [
            ("dt", |c| c.dt = 0.0),
            ("lookahead_m", |c| c.lookahead_m = -1.0),
            ("time_limit_factor", |c| c.time_limit_factor = f64::NAN),
            ("speed_noise_std", |c| c.speed_noise_std = -0.1),
            ("yaw_noise_std_rad", |c| c.yaw_noise_std_rad = f64::INFINITY),
        ];
        for (key, spoil) in cases {
            let mut bad = cfg.clone();
            spoil(&mut bad);
            let err = bad.validate().unwrap_err();
            assert_eq!(err.key, key);
            assert!(err.to_string().contains(key), "{err}");
        }
    }

    #[test]
    fn follows_a_circle_closely_and_still_reaches_its_end_with_noise() {
        let (truth, ground) = flat();
        let path = circle([15.0, 15.0], 8.0);
        for kind in ALL_PLATFORMS {
            let v = Vehicle::from_kind(kind);
            let quiet = TrialConfig::default().noiseless();
            let out = run_trial(&path, &truth, &ground, &v, &quiet, 1);
            let max = max_cross_track_error(&out.trajectory, &path);
            eprintln!(
                "{kind:?} circle r=8: mean CTE {:.4} m, max {:.4} m, {:.1} s",
                out.cross_track_error_m, max, out.time_s
            );
            // Bounds: mean < 5 mm and max < 2 cm without noise (measured about 0.2 mm and
            // 4.5 mm: the polyline's chords and the discrete steps); mean < 5 cm with the
            // default noise (measured about 1 cm).
            assert!(out.reached, "{kind:?}: {:?}", out.failure);
            assert!(
                out.cross_track_error_m < 0.005,
                "{kind:?}: mean {}",
                out.cross_track_error_m
            );
            assert!(max < 0.02, "{kind:?}: max {max}");
            // It went all the way round: about the circumference at its speed.
            let expected = metrics_len(&path) / v.max_speed;
            assert!(
                (out.time_s - expected).abs() < 0.05 * expected,
                "{kind:?}: {}",
                out.time_s
            );

            let noisy = run_trial(&path, &truth, &ground, &v, &TrialConfig::default(), 2);
            eprintln!(
                "{kind:?} circle r=8 with default noise: mean CTE {:.4} m",
                noisy.cross_track_error_m
            );
            assert!(noisy.reached, "{kind:?}: {:?}", noisy.failure);
            assert!(
                noisy.cross_track_error_m < 0.05,
                "{kind:?}: {}",
                noisy.cross_track_error_m
            );
        }
    }

    #[test]
    fn a_circle_tighter_than_the_turning_radius_cannot_be_tracked() {
        let (truth, ground) = flat();
        // Radius 2 m: within the Warthog's 1 m turning radius, beyond the ATV's 3 m.
        let path = circle([15.0, 15.0], 2.0);
        let quiet = TrialConfig::default().noiseless();
        let tight = run_trial(&path, &truth, &ground, &warthog(), &quiet, 1);
        let atv = Vehicle::from_kind(PlatformKind::Atv);
        let wide = run_trial(&path, &truth, &ground, &atv, &quiet, 1);
        let (max_tight, max_wide) = (
            max_cross_track_error(&tight.trajectory, &path),
            max_cross_track_error(&wide.trajectory, &path),
        );
        eprintln!(
            "r=2 circle: warthog max CTE {max_tight:.3} m ({:?}), atv {max_wide:.3} m ({:?})",
            tight.failure, wide.failure
        );
        assert!(
            tight.reached && max_tight < 0.05,
            "{max_tight} {:?}",
            tight.failure
        );
        // The ATV swings wide: at least the difference of the radii somewhere.
        assert!(max_wide > 0.5, "{max_wide}");
        // And never turns tighter than it can: three consecutive points span an arc of
        // curvature at most 1 / 3 m.
        for w in wide.trajectory.windows(3) {
            let (a, b, c) = (w[0], w[1], w[2]);
            let cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            let k = 2.0 * cross.abs() / (distance(a, b) * distance(b, c) * distance(a, c));
            assert!(k <= atv.max_curvature() + 1e-6, "curvature {k}");
        }
    }

    fn metrics_len(path: &[[f64; 2]]) -> f64 {
        crate::planning::polyline::path_length(path)
    }

    #[test]
    fn a_straight_path_on_flat_free_ground_reaches_its_goal() {
        let (truth, ground) = flat();
        let path = line([5.0, 15.0], [25.0, 15.0]);
        let cfg = TrialConfig::default();
        let out = run_trial(&path, &truth, &ground, &warthog(), &cfg, 3);
        assert!(out.reached && out.failure.is_none(), "{:?}", out.failure);
        assert_eq!(out.completion, 1.0);
        assert!(out.cross_track_error_m < 0.1, "{}", out.cross_track_error_m);
        let end = *out.trajectory.last().unwrap();
        assert!(distance(end, [25.0, 15.0]) <= cfg.goal_tolerance_m);
        let expected = 20.0 / warthog().max_speed;
        assert!(
            (out.time_s - expected).abs() < 0.1 * expected,
            "{}",
            out.time_s
        );
    }

    #[test]
    fn a_blocked_cell_on_the_path_fails_the_trial_there() {
        let path = line([5.0, 15.0], [25.0, 15.0]);
        let v = warthog();
        for (at, on_path) in [([15.0, 15.0], true), ([15.0, 17.0], false)] {
            let (mut truth, ground) = flat();
            let k = truth.frame.index(at[0], at[1]).unwrap();
            truth.cost[k] = 1.0;
            let out = run_trial(&path, &truth, &ground, &v, &TrialConfig::default(), 4);
            if on_path {
                match out.failure {
                    Some(Failure::Forbidden { x, y }) => {
                        assert!(distance([x, y], at) < 1e-9, "({x}, {y})");
                    }
                    ref other => panic!("expected Forbidden, got {other:?}"),
                }
                assert!(!out.reached);
                // It stopped when its front reached the cell, not before or after.
                let end = out.trajectory.last().unwrap();
                let front = end[0] + 0.5 * v.length;
                assert!((front - 15.0).abs() < 0.1 + 0.5 * CELL, "front at {front}");
                // And it had driven the share of the 20 m path up to there.
                let driven = (15.0 - 0.5 * v.length - 5.0) / 20.0;
                assert!(
                    (out.completion - driven).abs() < 0.02,
                    "completion {} for {driven}",
                    out.completion
                );
            } else {
                assert!(out.reached, "a cell 2 m to the side: {:?}", out.failure);
            }
        }
        // Unknown truth counts as forbidden too.
        let (mut truth, ground) = flat();
        let k = truth.frame.index(20.0, 15.2).unwrap();
        truth.cost[k] = f32::NAN;
        let out = run_trial(&path, &truth, &ground, &v, &TrialConfig::default(), 4);
        assert!(
            matches!(out.failure, Some(Failure::Forbidden { x, y }) if distance([x, y], [20.0, 15.2]) < 1e-9),
            "{:?}",
            out.failure
        );
    }

    #[test]
    fn ground_steeper_than_the_limit_tips_the_vehicle_over() {
        let path = line([5.0, 15.0], [25.0, 15.0]);
        let cfg = TrialConfig::default();
        // A ramp up from x = 10: the Warthog's limit is 25 degrees.
        let v = warthog();
        for (deg, tips) in [(35.0f32, true), (15.0, false)] {
            let tan = deg.to_radians().tan();
            let (truth, ground) = world(|x, _| (x - 10.0).max(0.0) * tan);
            let out = run_trial(&path, &truth, &ground, &v, &cfg, 5);
            if tips {
                match out.failure {
                    Some(Failure::TippedOver {
                        pitch_deg,
                        roll_deg,
                    }) => {
                        assert!(pitch_deg > v.max_slope_deg && pitch_deg <= 35.0 + 1e-3);
                        assert!(roll_deg.abs() < 1.0, "{roll_deg}");
                    }
                    ref other => panic!("{deg} deg ramp: expected TippedOver, got {other:?}"),
                }
                let end = out.trajectory.last().unwrap();
                assert!((9.0..11.5).contains(&end[0]), "tipped at x = {}", end[0]);
            } else {
                assert!(out.reached, "{deg} deg ramp: {:?}", out.failure);
            }
        }
        // A side slope rolls it: the small UGV's limit is 20 degrees.
        let small = Vehicle::from_kind(PlatformKind::Small);
        for (deg, tips) in [(28.0f32, true), (12.0, false)] {
            let tan = deg.to_radians().tan();
            let (truth, ground) = world(|_, y| y * tan);
            let out = run_trial(&path, &truth, &ground, &small, &cfg, 6);
            if tips {
                match out.failure {
                    Some(Failure::TippedOver {
                        pitch_deg,
                        roll_deg,
                    }) => {
                        // Heading +x with the ground rising to the left (+y): left side up.
                        assert!((roll_deg - f64::from(deg)).abs() < 0.5, "{roll_deg}");
                        assert!(pitch_deg.abs() < 1.0, "{pitch_deg}");
                    }
                    ref other => panic!("{deg} deg side slope: expected TippedOver, got {other:?}"),
                }
            } else {
                assert!(out.reached, "{deg} deg side slope: {:?}", out.failure);
            }
        }
    }

    #[test]
    fn a_path_too_long_for_the_time_limit_times_out() {
        let (truth, ground) = flat();
        let path = line([5.0, 15.0], [25.0, 15.0]);
        let v = warthog();
        let cfg = TrialConfig {
            time_limit_factor: 0.5,
            time_slack_s: 0.0,
            ..TrialConfig::default()
        };
        let out = run_trial(&path, &truth, &ground, &v, &cfg.noiseless(), 7);
        assert_eq!(out.failure, Some(Failure::Timeout));
        assert!(!out.reached);
        let limit = 0.5 * 20.0 / v.max_speed;
        assert!(
            (out.time_s - limit).abs() <= cfg.dt,
            "{} vs {limit}",
            out.time_s
        );
        // Half way along when time ran out.
        let end = out.trajectory.last().unwrap();
        assert!((end[0] - 15.0).abs() < 0.2, "{end:?}");
        // The default limit is enough.
        let ok = run_trial(&path, &truth, &ground, &v, &TrialConfig::default(), 7);
        assert!(ok.reached, "{:?}", ok.failure);
    }

    #[test]
    fn driving_off_the_map_is_left_map() {
        let (truth, ground) = flat();
        let path = line([15.0, 15.0], [40.0, 15.0]);
        let v = warthog();
        let out = run_trial(&path, &truth, &ground, &v, &TrialConfig::default(), 8);
        assert_eq!(out.failure, Some(Failure::LeftMap));
        let end = out.trajectory.last().unwrap();
        let front = end[0] + 0.5 * v.length;
        assert!(front > SIZE - 0.2 && front < SIZE + 0.2, "front at {front}");
    }

    #[test]
    fn the_same_seed_gives_the_same_outcome() {
        let (truth, ground) = flat();
        let path = circle([15.0, 15.0], 5.0);
        let (v, cfg) = (warthog(), TrialConfig::default());
        let a = run_trial(&path, &truth, &ground, &v, &cfg, 11);
        let b = run_trial(&path, &truth, &ground, &v, &cfg, 11);
        assert_eq!(a, b);
        let c = run_trial(&path, &truth, &ground, &v, &cfg, 12);
        assert_ne!(a.trajectory, c.trajectory, "noise differs between seeds");
    }

    #[test]
    fn run_trials_does_not_depend_on_the_thread_count() {
        // A path brushing past a blocked patch: noise decides some of the trials.
        let (mut truth, ground) = flat();
        for j in 0..truth.frame.rows {
            for i in 0..truth.frame.cols {
                let [x, y] = truth.frame.centre(i, j);
                if (12.0..13.0).contains(&x) && y >= 15.75 {
                    truth.cost[j * truth.frame.cols + i] = 1.0;
                }
            }
        }
        // The footprint's left edge passes 1.5 cm from the patch's (y = 15.75).
        let path = line([5.0, 15.045], [20.0, 15.045]);
        let (v, cfg) = (warthog(), TrialConfig::default());
        let n = 8;
        let run_in = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                (
                    run_trials(&path, &truth, &ground, &v, &cfg, n, 100),
                    run_trial_outcomes(&path, &truth, &ground, &v, &cfg, n, 100),
                )
            })
        };
        let (one, one_outcomes) = run_in(1);
        let (two, two_outcomes) = run_in(2);
        assert_eq!(one, two);
        assert_eq!(one_outcomes, two_outcomes);
        eprintln!("brushing past a patch: {one:?}");
        assert_eq!(one.trials, n);
        assert!(
            one.successes > 0 && one.failures.forbidden > 0,
            "the patch should decide some trials either way"
        );
        assert_eq!(one.successes + one.failures.total(), n);
        assert!((one.success_rate - one.successes as f64 / n as f64).abs() < 1e-12);
        // Trial k is the single trial seeded 100 + k.
        for (k, o) in one_outcomes.iter().enumerate() {
            assert_eq!(
                o,
                &run_trial(&path, &truth, &ground, &v, &cfg, 100 + k as u64)
            );
        }
        let mean: f64 = one_outcomes
            .iter()
            .map(|o| o.cross_track_error_m)
            .sum::<f64>()
            / n as f64;
        assert!((one.mean_cte_m - mean).abs() < 1e-12);
        // Completion: 1 for each success, below 1 for each failure, averaged.
        for o in &one_outcomes {
            assert_eq!(o.completion == 1.0, o.reached, "{o:?}");
        }
        let completion = one_outcomes.iter().map(|o| o.completion).sum::<f64>() / n as f64;
        assert!((one.mean_completion - completion).abs() < 1e-12);
        assert!(one.mean_completion > one.success_rate && one.mean_completion < 1.0);
        // Each contact is where its trial failed.
        let touched: Vec<[f64; 2]> = one_outcomes
            .iter()
            .filter_map(|o| match o.failure {
                Some(Failure::Forbidden { x, y }) => Some([x, y]),
                _ => None,
            })
            .collect();
        assert_eq!(one.contacts, touched);
        assert_eq!(one.contacts.len(), one.failures.forbidden);
    }
}
