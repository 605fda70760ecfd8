//! One optimizer type whose `Rule` is SGD or Adam(W), over parameter groups with their own
//! learning rate and weight decay. The arithmetic follows PyTorch's single-tensor
//! implementations (`torch.optim.sgd._single_tensor_sgd`, `adam._single_tensor_adam`) and is
//! done in f64 whatever the element type, then stored back.
//!
//! Gradients come from the tape (`Gradients::param`), so there is no zero_grad: a parameter
//! without a gradient in this step is skipped, as PyTorch skips `grad is None`.

use std::collections::HashMap;

use autograd::{Float, Gradients, ParamId, Tensor};
use serde::{Deserialize, Serialize};

use crate::module::{Module, Param};
use crate::{Error, Result};

/// The factor `clip_grad_norm_` scales gradients of total norm `norm` by so that their norm
/// is at most `max_norm`: `max_norm / (norm + 1e-6)`, capped at 1 (no gradient is scaled up).
pub fn clip_factor(norm: f64, max_norm: f64) -> f64 {
    (max_norm / (norm + 1e-6)).min(1.0)
}

/// The update rule and its hyperparameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Rule {
    /// `torch.optim.SGD`: weight decay as L2 added to the gradient; the momentum buffer starts
    /// as the first gradient; Nesterov uses `g + momentum * buf`.
    Sgd {
        momentum: f64,
        dampening: f64,
        nesterov: bool,
    },
    /// `torch.optim.Adam` (weight decay added to the gradient) or, with `decoupled`,
    /// `torch.optim.AdamW` (parameters shrunk by `lr * weight_decay` before the step).
    Adam {
        beta1: f64,
        beta2: f64,
        eps: f64,
        decoupled: bool,
    },
}

impl Rule {
    /// PyTorch's defaults: betas (0.9, 0.999), eps 1e-8.
    pub fn adam() -> Self {
        Rule::Adam {
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            decoupled: false,
        }
    }

    pub fn adamw() -> Self {
        Rule::Adam {
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            decoupled: true,
        }
    }

    pub fn sgd(momentum: f64, nesterov: bool) -> Self {
        Rule::Sgd {
            momentum,
            dampening: 0.0,
            nesterov,
        }
    }

    fn name(&self) -> &'static str {
        match self {
            Rule::Sgd { .. } => "SGD",
            Rule::Adam {
                decoupled: false, ..
            } => "Adam",
            Rule::Adam {
                decoupled: true, ..
            } => "AdamW",
        }
    }

    /// Names of the per-parameter state buffers, as PyTorch's optimizer state_dict names them.
    pub fn slot_names(&self) -> &'static [&'static str] {
        match self {
            Rule::Sgd { .. } => &["momentum_buffer"],
            Rule::Adam { .. } => &["exp_avg", "exp_avg_sq"],
        }
    }

    fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::optimizer(self.name(), m));
        match *self {
            Rule::Sgd {
                momentum,
                dampening,
                nesterov,
            } => {
                if !non_negative(momentum) {
                    return bad(format!("momentum must be >= 0, got {momentum}"));
                }
                if nesterov && (momentum <= 0.0 || dampening != 0.0) {
                    return bad("Nesterov needs momentum > 0 and dampening 0".into());
                }
            }
            Rule::Adam {
                beta1, beta2, eps, ..
            } => {
                if !(0.0..1.0).contains(&beta1) || !(0.0..1.0).contains(&beta2) {
                    return bad(format!("betas must be in [0, 1), got ({beta1}, {beta2})"));
                }
                if !non_negative(eps) {
                    return bad(format!("eps must be >= 0, got {eps}"));
                }
            }
        }
        Ok(())
    }
}

/// Learning rate and weight decay of one group, as given to the constructor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroupSettings {
    pub lr: f64,
    pub weight_decay: f64,
}

/// A group as the optimizer runs it: `lr` is the current rate (schedules change it),
/// `initial_lr` the one schedules scale from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamGroup {
    pub lr: f64,
    pub initial_lr: f64,
    pub weight_decay: f64,
    /// Names of the member parameters, in the module's order.
    pub params: Vec<String>,
}

/// What the optimizer keeps for one parameter: its step count and its slot buffers.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamState<T: Float> {
    pub step: u64,
    pub slots: Vec<Vec<T>>,
}

pub struct Optimizer<T: Float> {
    rule: Rule,
    groups: Vec<ParamGroup>,
    group_of: HashMap<ParamId, usize>,
    state: HashMap<ParamId, ParamState<T>>,
}

impl<T: Float> Optimizer<T> {
    /// An optimizer over the parameters of `module`: `assign(name, param)` gives the index into
    /// `groups` of each parameter, or `None` to leave it frozen.
    pub fn new(
        rule: Rule,
        module: &dyn Module<T>,
        groups: &[GroupSettings],
        assign: impl Fn(&str, &Param<T>) -> Option<usize>,
    ) -> Result<Self> {
        rule.validate()?;
        let mut out = Optimizer {
            rule,
            groups: groups
                .iter()
                .map(|g| ParamGroup {
                    lr: g.lr,
                    initial_lr: g.lr,
                    weight_decay: g.weight_decay,
                    params: Vec::new(),
                })
                .collect(),
            group_of: HashMap::new(),
            state: HashMap::new(),
        };
        for g in groups {
            if !non_negative(g.lr) || !non_negative(g.weight_decay) {
                return Err(Error::optimizer(
                    rule.name(),
                    format!("lr and weight decay must be >= 0, got {g:?}"),
                ));
            }
        }
        for (name, p) in module.named_parameters() {
            let Some(gi) = assign(&name, p) else { continue };
            let group = out.groups.get_mut(gi).ok_or_else(|| {
                Error::optimizer(
                    rule.name(),
                    format!("{name} assigned to group {gi} of {}", groups.len()),
                )
            })?;
            group.params.push(name);
            out.group_of.insert(p.id(), gi);
        }
        Ok(out)
    }

    /// One group for every parameter.
    pub fn single_group(
        rule: Rule,
        module: &dyn Module<T>,
        lr: f64,
        weight_decay: f64,
    ) -> Result<Self> {
        Self::new(
            rule,
            module,
            &[GroupSettings { lr, weight_decay }],
            |_, _| Some(0),
        )
    }

    /// The reference's grouping: group 0 with `weight_decay`, group 1 with none holding every
    /// 1-D parameter (biases, batch-norm weights, the random walk's gamma).
    pub fn no_decay_for_1d(
        rule: Rule,
        module: &dyn Module<T>,
        lr: f64,
        weight_decay: f64,
    ) -> Result<Self> {
        Self::no_decay_for_1d_except(rule, module, lr, weight_decay, |_| false)
    }

    /// [`Optimizer::no_decay_for_1d`] with the parameters whose name `frozen` accepts left
    /// out: never updated, not even by weight decay.
    pub fn no_decay_for_1d_except(
        rule: Rule,
        module: &dyn Module<T>,
        lr: f64,
        weight_decay: f64,
        frozen: impl Fn(&str) -> bool,
    ) -> Result<Self> {
        let groups = [
            GroupSettings { lr, weight_decay },
            GroupSettings {
                lr,
                weight_decay: 0.0,
            },
        ];
        Self::new(rule, module, &groups, |name, p| {
            (!frozen(name)).then_some(if p.shape().len() <= 1 { 1 } else { 0 })
        })
    }

    pub fn rule(&self) -> Rule {
        self.rule
    }

    pub fn groups(&self) -> &[ParamGroup] {
        &self.groups
    }

    /// Sets each group's current rate from its initial one: `lr = f(initial_lr)`.
    pub fn set_lr_with(&mut self, f: impl Fn(f64) -> f64) {
        for g in &mut self.groups {
            g.lr = f(g.initial_lr);
        }
    }

    /// Applies one update to every parameter of `module` that belongs to a group and has a
    /// gradient in `grads`.
    pub fn step(&mut self, module: &dyn Module<T>, grads: &Gradients<T>) -> Result<()> {
        self.step_scaled(module, grads, 1.0)
    }

    /// `step` with every gradient multiplied by `factor` first: gradient clipping, with the
    /// factor of [`clip_factor`].
    pub fn step_scaled(
        &mut self,
        module: &dyn Module<T>,
        grads: &Gradients<T>,
        factor: f64,
    ) -> Result<()> {
        for (_, p) in module.named_parameters() {
            let Some(g) = grads.param(p.id()) else {
                continue;
            };
            if factor == 1.0 {
                self.update(p, g)?;
            } else {
                self.update(p, &g.mul_scalar(factor)?)?;
            }
        }
        Ok(())
    }

    /// The L2 norm of all the gradients `step` would apply (those of the parameters in a
    /// group), taken together: what `torch.nn.utils.clip_grad_norm_` measures over the
    /// optimizer's parameters.
    pub fn grad_norm(&self, module: &dyn Module<T>, grads: &Gradients<T>) -> f64 {
        let mut sum = 0.0;
        for (_, p) in module.named_parameters() {
            if !self.group_of.contains_key(&p.id()) {
                continue;
            }
            if let Some(g) = grads.param(p.id()) {
                sum += g.data().iter().map(|v| v.to_f64().powi(2)).sum::<f64>();
            }
        }
        sum.sqrt()
    }

    /// Applies one update to `p` with gradient `grad` (no-op for parameters in no group).
    pub fn update(&mut self, p: &Param<T>, grad: &Tensor<T>) -> Result<()> {
        let Some(&gi) = self.group_of.get(&p.id()) else {
            return Ok(());
        };
        let value = p.value();
        if grad.shape() != value.shape() {
            return Err(autograd::Error::ShapeMismatch {
                op: "Optimizer::update",
                lhs: value.shape().to_vec(),
                rhs: grad.shape().to_vec(),
            }
            .into());
        }
        let (lr, wd) = (self.groups[gi].lr, self.groups[gi].weight_decay);
        let n_slots = self.rule.slot_names().len();
        let state = self.state.entry(p.id()).or_insert_with(|| ParamState {
            step: 0,
            slots: vec![Vec::new(); n_slots],
        });
        state.step += 1;
        let mut x: Vec<f64> = value.data().iter().map(|v| v.to_f64()).collect();
        let g = grad.data();
        match self.rule {
            Rule::Sgd {
                momentum,
                dampening,
                nesterov,
            } => sgd(
                &mut x,
                g,
                &mut state.slots[0],
                lr,
                wd,
                momentum,
                dampening,
                nesterov,
            ),
            Rule::Adam {
                beta1,
                beta2,
                eps,
                decoupled,
            } => {
                let (m, v) = state.slots.split_at_mut(1);
                let hp = AdamStep {
                    lr,
                    wd,
                    beta1,
                    beta2,
                    eps,
                    decoupled,
                    step: state.step,
                };
                adam(&mut x, g, &mut m[0], &mut v[0], hp)
            }
        }
        let shape = value.shape().to_vec();
        p.set(Tensor::from_vec(
            x.into_iter().map(T::from_f64).collect(),
            &shape,
        )?)
    }

    /// The state of parameter `id`, if it has taken a step.
    pub fn state(&self, id: ParamId) -> Option<&ParamState<T>> {
        self.state.get(&id)
    }

    /// Restores the state of `p` (from a checkpoint); every slot must match its length.
    pub fn set_state(&mut self, p: &Param<T>, state: ParamState<T>) -> Result<()> {
        let n = p.numel();
        let slots_ok = state.slots.len() == self.rule.slot_names().len()
            && state.slots.iter().all(|s| s.len() == n || s.is_empty());
        if !slots_ok {
            return Err(Error::optimizer(
                self.rule.name(),
                format!(
                    "state with {} slots of lengths {:?} for a parameter of {n} elements",
                    state.slots.len(),
                    state.slots.iter().map(Vec::len).collect::<Vec<_>>()
                ),
            ));
        }
        self.state.insert(p.id(), state);
        Ok(())
    }

    /// Restores group rates (from a checkpoint); the group count must match.
    pub fn set_groups_lr(&mut self, groups: &[ParamGroup]) -> Result<()> {
        if groups.len() != self.groups.len() {
            return Err(Error::optimizer(
                self.rule.name(),
                format!(
                    "{} groups saved, {} configured",
                    groups.len(),
                    self.groups.len()
                ),
            ));
        }
        for (g, saved) in self.groups.iter_mut().zip(groups) {
            g.lr = saved.lr;
            g.initial_lr = saved.initial_lr;
            g.weight_decay = saved.weight_decay;
        }
        Ok(())
    }
}

/// `x >= 0`, false for NaN (so that NaN settings are refused).
fn non_negative(x: f64) -> bool {
    x >= 0.0
}

#[allow(clippy::too_many_arguments)]
fn sgd<T: Float>(
    x: &mut [f64],
    g: &[T],
    buf: &mut Vec<T>,
    lr: f64,
    wd: f64,
    momentum: f64,
    dampening: f64,
    nesterov: bool,
) {
    let first = buf.is_empty();
    if momentum != 0.0 && first {
        buf.resize(x.len(), T::ZERO);
    }
    for i in 0..x.len() {
        let mut d = g[i].to_f64() + wd * x[i];
        if momentum != 0.0 {
            let b = if first {
                d
            } else {
                momentum * buf[i].to_f64() + (1.0 - dampening) * d
            };
            buf[i] = T::from_f64(b);
            let b = buf[i].to_f64();
            d = if nesterov { d + momentum * b } else { b };
        }
        x[i] -= lr * d;
    }
}

struct AdamStep {
    lr: f64,
    wd: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    decoupled: bool,
    step: u64,
}

fn adam<T: Float>(x: &mut [f64], g: &[T], m: &mut Vec<T>, v: &mut Vec<T>, hp: AdamStep) {
    if m.is_empty() {
        m.resize(x.len(), T::ZERO);
        v.resize(x.len(), T::ZERO);
    }
    let bc1 = 1.0 - hp.beta1.powi(hp.step as i32);
    let bc2_sqrt = (1.0 - hp.beta2.powi(hp.step as i32)).sqrt();
    let step_size = hp.lr / bc1;
    for i in 0..x.len() {
        let mut gi = g[i].to_f64();
        if hp.decoupled {
            x[i] *= 1.0 - hp.lr * hp.wd;
        } else {
            gi += hp.wd * x[i];
        }
        let mi = m[i].to_f64() + (gi - m[i].to_f64()) * (1.0 - hp.beta1);
        let vi = hp.beta2 * v[i].to_f64() + (1.0 - hp.beta2) * gi * gi;
        m[i] = T::from_f64(mi);
        v[i] = T::from_f64(vi);
        let denom = v[i].to_f64().sqrt() / bc2_sqrt + hp.eps;
        x[i] -= step_size * m[i].to_f64() / denom;
    }
}
