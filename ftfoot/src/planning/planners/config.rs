//! What a planner is told: which planner, how cost weighs against length, and the knobs of
//! the sampling planners. Every key has a default, so a TOML section may set only a few.

use serde::{Deserialize, Serialize};

use super::PlanError;

/// Which planner [`super::plan`] runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlannerKind {
    /// 8-connected A* over the grid cells: optimal on the grid graph, deterministic.
    Astar,
    /// RRT* (Karaman & Frazzoli 2011): asymptotically optimal, any-angle paths.
    #[default]
    RrtStar,
    /// T-RRT* (Devaurs, Siméon & Cortés): RRT* whose extensions pass T-RRT's transition
    /// test, so the tree grows along cheap terrain first.
    TrrtStar,
}

/// Settings of every planner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    pub kind: PlannerKind,
    /// w in edge cost = length + w · ∫ cost along the edge (metres, cost in [0, 1]): how many
    /// metres of detour one metre over a cost-1 cell is worth. 0 plans the shortest path.
    pub cost_weight: f64,
    /// A cell costing more than this (or unknown, or outside the grid) is a collision.
    pub collision_cost: f32,
    /// RRT* and T-RRT*.
    pub rrt: RrtConfig,
    /// T-RRT* only.
    pub trrt: TrrtConfig,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            kind: PlannerKind::default(),
            cost_weight: 10.0,
            collision_cost: 0.5,
            rrt: RrtConfig::default(),
            trrt: TrrtConfig::default(),
        }
    }
}

/// The tree of RRT* and T-RRT*.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RrtConfig {
    /// Samples drawn at most (each either adds a node or is refused).
    pub max_iterations: usize,
    /// Wall-time budget, seconds; 0 = none. With a budget the result depends on the
    /// machine's speed, so the default has none and a seed reproduces its plan exactly.
    pub time_limit_s: f64,
    /// Probability that a sample is the goal itself, in [0, 1].
    pub goal_bias: f64,
    /// Longest edge an extension adds, metres.
    pub steer_m: f64,
    /// Upper bound of the rewiring radius, metres. The radius used shrinks as the tree grows,
    /// γ · (ln n / n)^(1/2) with Karaman & Frazzoli's γ for the grid's free area.
    pub neighbour_radius_m: f64,
    /// A node this near the goal, with a free edge to it, completes a path.
    pub goal_tolerance_m: f64,
    /// How edges are checked and costed: 0 = exactly, over every cell the edge crosses;
    /// a positive value = by samples that far apart, metres (which can miss a cell the edge
    /// crosses for less than a step, e.g. the corner of a wall).
    pub edge_step_m: f64,
    /// Stop at the first path found instead of improving it until the budget is spent.
    pub stop_at_first_solution: bool,
    /// Afterwards, replace stretches of the best path by straight edges where that is free
    /// and no more costly (the tree's paths zig-zag at the scale of its node spacing).
    pub shortcut: bool,
}

impl Default for RrtConfig {
    fn default() -> Self {
        RrtConfig {
            max_iterations: 20_000,
            time_limit_s: 0.0,
            goal_bias: 0.05,
            steer_m: 4.0,
            neighbour_radius_m: 8.0,
            goal_tolerance_m: 1.0,
            edge_step_m: 0.0,
            stop_at_first_solution: false,
            shortcut: true,
        }
    }
}

/// T-RRT's transition test (Jaillet, Cortés & Siméon 2010) on the cell cost of a new node
/// against its nearest node: downhill always passes, uphill by Δc with probability
/// exp(-Δc / (K · T)), K = `cost_range`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrrtConfig {
    /// Starting temperature T: low makes the first extensions keep to cheap terrain.
    pub initial_temperature: f64,
    /// Factor (> 1) T is multiplied by after `max_failed_transitions` refusals in a row, so
    /// the tree is not stuck in a cheap basin; an accepted uphill move divides T by
    /// 2^(Δc / (0.1 · cost_range)), as in the paper.
    pub temperature_rate: f64,
    /// Consecutive refused uphill moves before T is raised.
    pub max_failed_transitions: usize,
    /// Spread of the cell costs (K): costs are in [0, 1], so 1.
    pub cost_range: f64,
}

impl Default for TrrtConfig {
    fn default() -> Self {
        TrrtConfig {
            initial_temperature: 0.1,
            temperature_rate: 2.0,
            max_failed_transitions: 10,
            cost_range: 1.0,
        }
    }
}

impl PlannerConfig {
    /// Refuses, naming the key, every value a planner cannot work with.
    pub fn validate(&self) -> Result<(), PlanError> {
        let bad = |key: &'static str, reason: String| Err(PlanError::Config { key, reason });
        let r = &self.rrt;
        let t = &self.trrt;
        let non_negative = [
            ("cost_weight", self.cost_weight),
            ("rrt.time_limit_s", r.time_limit_s),
            ("rrt.goal_tolerance_m", r.goal_tolerance_m),
            ("rrt.edge_step_m", r.edge_step_m),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, format!("must be a number >= 0, got {v}"));
            }
        }
        let positive = [
            ("rrt.steer_m", r.steer_m),
            ("rrt.neighbour_radius_m", r.neighbour_radius_m),
            ("trrt.initial_temperature", t.initial_temperature),
            ("trrt.cost_range", t.cost_range),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(key, format!("must be a positive number, got {v}"));
            }
        }
        if !(self.collision_cost.is_finite() && self.collision_cost >= 0.0) {
            return bad(
                "collision_cost",
                format!("must be a number >= 0, got {}", self.collision_cost),
            );
        }
        if !(0.0..=1.0).contains(&r.goal_bias) {
            return bad(
                "rrt.goal_bias",
                format!("must be in [0, 1], got {}", r.goal_bias),
            );
        }
        if r.max_iterations == 0 {
            return bad("rrt.max_iterations", "must be at least 1".into());
        }
        if !(t.temperature_rate.is_finite() && t.temperature_rate > 1.0) {
            return bad(
                "trrt.temperature_rate",
                format!("must be a number > 1, got {}", t.temperature_rate),
            );
        }
        if t.max_failed_transitions == 0 {
            return bad("trrt.max_failed_transitions", "must be at least 1".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key_of(cfg: &PlannerConfig) -> Option<&'static str> {
        match cfg.validate() {
            Err(PlanError::Config { key, .. }) => Some(key),
            _ => None,
        }
    }

    #[test]
    fn defaults_are_valid_and_bad_values_name_their_key() {
        assert_eq!(key_of(&PlannerConfig::default()), None);
        let mut c = PlannerConfig {
            cost_weight: -1.0,
            ..PlannerConfig::default()
        };
        assert_eq!(key_of(&c), Some("cost_weight"));
        c = PlannerConfig::default();
        c.rrt.steer_m = f64::NAN;
        assert_eq!(key_of(&c), Some("rrt.steer_m"));
        c = PlannerConfig::default();
        c.rrt.max_iterations = 0;
        assert_eq!(key_of(&c), Some("rrt.max_iterations"));
        c = PlannerConfig::default();
        c.rrt.goal_bias = 1.5;
        assert_eq!(key_of(&c), Some("rrt.goal_bias"));
        c = PlannerConfig::default();
        c.collision_cost = f32::NAN;
        assert_eq!(key_of(&c), Some("collision_cost"));
        c = PlannerConfig::default();
        c.trrt.temperature_rate = 0.5;
        assert_eq!(key_of(&c), Some("trrt.temperature_rate"));
    }

    #[test]
    fn config_reads_partial_toml_and_refuses_unknown_keys() {
        let c: PlannerConfig =
            toml::from_str("kind = \"trrt_star\"\n[rrt]\nsteer_m = 2.5\n").expect("parses");
        assert_eq!(c.kind, PlannerKind::TrrtStar);
        assert_eq!(c.rrt.steer_m, 2.5);
        assert_eq!(c.rrt.goal_bias, RrtConfig::default().goal_bias);
        assert!(toml::from_str::<PlannerConfig>("[rrt]\nstear_m = 2.5\n").is_err());
        assert!(toml::from_str::<PlannerConfig>("kind = \"a_star\"\n").is_err());
        let back: PlannerConfig =
            toml::from_str(&toml::to_string(&c).expect("serialises")).expect("round trip");
        assert_eq!(back, c);
    }
}
