//! The optimizer a run trains with: AdamW over the reference's two parameter groups (weight
//! decay for the weights, none for 1-D parameters), with the parameters the model config holds
//! fixed (`ModelConfig::is_frozen`: the random walk when it is off) left out of both.

use layers::optim::{Optimizer, Rule};

use crate::error::Result;
use crate::model::FtFoot;
use crate::train::config::TrainConfig;

pub fn run_optimizer(model: &FtFoot<f32>, cfg: &TrainConfig) -> Result<Optimizer<f32>> {
    Ok(Optimizer::no_decay_for_1d_except(
        Rule::adamw(),
        model,
        cfg.optim.lr,
        cfg.optim.weight_decay,
        |name| cfg.model.is_frozen(name),
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use autograd::{Tape, Tensor};
    use layers::Module;

    /// One step on a loss that reaches `gamma` directly (as a walk that is on would), so
    /// that only the optimizer can keep it at 0.
    fn gamma_after_a_step(random_walk: bool) -> (f32, usize) {
        let mut cfg = TrainConfig::default();
        cfg.model.random_walk = random_walk;
        cfg.optim.weight_decay = 0.5;
        let model = FtFoot::<f32>::new(cfg.model).unwrap();
        let mut optimizer = run_optimizer(&model, &cfg).unwrap();
        let params = model.named_parameters();
        let gamma = params
            .iter()
            .find(|(n, _)| n == "random_walk.gamma")
            .map(|(_, p)| *p)
            .unwrap();
        let query = params
            .iter()
            .find(|(n, _)| n == "random_walk.query_conv.weight")
            .map(|(_, p)| *p)
            .unwrap();
        let before = query.value().data().to_vec();
        let tape = Tape::<f32>::new();
        let rgbd = Tensor::<f32>::ones(&[1, 4, 33, 33]);
        let out = model.forward(&tape, &rgbd).unwrap();
        let loss = out
            .trav
            .mean()
            .unwrap()
            .add(&gamma.on(&tape).mul_scalar(3.0).unwrap().sum().unwrap())
            .unwrap();
        let grads = tape.backward(&loss).unwrap();
        assert!(grads.param(gamma.id()).is_some(), "gamma has a gradient");
        optimizer.step(&model, &grads).unwrap();
        let moved = query
            .value()
            .data()
            .iter()
            .zip(&before)
            .filter(|(a, b)| a != b)
            .count();
        (gamma.value().data()[0], moved)
    }

    #[test]
    fn with_the_walk_off_gamma_and_the_projections_stay_as_initialised() {
        let (gamma, moved) = gamma_after_a_step(false);
        assert_eq!(gamma, 0.0);
        assert_eq!(moved, 0, "weight decay reached the frozen query projection");
        let (gamma, moved) = gamma_after_a_step(true);
        assert!(gamma != 0.0, "with the walk on, the step moves gamma");
        assert!(moved > 0);
    }
}
