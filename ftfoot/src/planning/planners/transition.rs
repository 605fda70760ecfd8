//! T-RRT's transition test (Jaillet, Cortés & Siméon, "Sampling-based path planning on
//! configuration-space costmaps", 2010): a new node is kept if it goes downhill in cell cost,
//! or uphill by Δc with probability exp(-Δc / (K · T)). The temperature T adapts: every
//! accepted uphill move cools it (so the tree keeps to valleys), and a run of refusals heats
//! it (so the tree can still climb out of a basin that holds no path).

use rand::Rng;

use super::config::TrrtConfig;

/// The test and its state (temperature, refusals in a row).
#[derive(Clone, Debug)]
pub struct Transition {
    temperature: f64,
    failures: usize,
    rate: f64,
    max_failures: usize,
    cost_range: f64,
}

impl Transition {
    pub fn new(cfg: &TrrtConfig) -> Self {
        Transition {
            temperature: cfg.initial_temperature,
            failures: 0,
            rate: cfg.temperature_rate,
            max_failures: cfg.max_failed_transitions,
            cost_range: cfg.cost_range,
        }
    }

    /// The current temperature.
    pub fn temperature(&self) -> f64 {
        self.temperature
    }

    /// Whether a move from a cell costing `from` to one costing `to` is kept.
    pub fn accept(&mut self, from: f64, to: f64, rng: &mut impl Rng) -> bool {
        let rise = to - from;
        if rise <= 0.0 {
            return true;
        }
        let p = (-rise / (self.cost_range * self.temperature)).exp();
        if rng.gen::<f64>() < p {
            // Cool in proportion to the climb: 2^(Δc / (0.1 · range)), the paper's rule.
            self.temperature /= 2f64.powf(rise / (0.1 * self.cost_range));
            // Never to 0, where every later climb would be refused for good.
            self.temperature = self.temperature.max(f64::MIN_POSITIVE);
            self.failures = 0;
            true
        } else {
            self.failures += 1;
            if self.failures >= self.max_failures {
                self.temperature = (self.temperature * self.rate).min(f64::MAX);
                self.failures = 0;
            }
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn downhill_always_passes_and_refusals_heat_the_temperature() {
        let cfg = TrrtConfig {
            initial_temperature: 1e-4,
            ..TrrtConfig::default()
        };
        let mut t = Transition::new(&cfg);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        assert!((0..100).all(|_| t.accept(0.4, 0.1, &mut rng)));
        assert_eq!(t.temperature(), 1e-4);
        // A climb of 0.3 at T = 1e-4 has p = e^-3000: refused until T has risen.
        let refused = (0..cfg.max_failed_transitions)
            .filter(|_| !t.accept(0.1, 0.4, &mut rng))
            .count();
        assert_eq!(refused, cfg.max_failed_transitions);
        assert_eq!(t.temperature(), 1e-4 * cfg.temperature_rate);
        // Refusals go on heating it until a climb passes, which cools it by 2^(0.3 / 0.1).
        for tries in 0.. {
            assert!(tries < 100_000, "the temperature never rose enough");
            let before = t.temperature();
            if t.accept(0.1, 0.4, &mut rng) {
                assert!((t.temperature() - before / 8.0).abs() < 1e-12 * before);
                break;
            }
        }
    }

    #[test]
    fn acceptance_of_a_climb_follows_the_boltzmann_probability() {
        // With a huge failure budget T stays put while refusing; count the acceptances
        // of fresh testers at one temperature.
        let cfg = TrrtConfig {
            initial_temperature: 0.2,
            max_failed_transitions: usize::MAX,
            ..TrrtConfig::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let n = 20_000;
        let kept = (0..n)
            .filter(|_| Transition::new(&cfg).accept(0.0, 0.2, &mut rng))
            .count();
        let want = (-0.2f64 / 0.2).exp();
        let got = kept as f64 / n as f64;
        assert!((got - want).abs() < 0.02, "{got} vs {want}");
    }
}
