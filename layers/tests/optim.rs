//! Optimizers and schedules against PyTorch: `fixtures/optim.json` holds, for fixed gradient
//! sequences, the parameters torch.optim produced after each step (see make_fixtures.py).

use autograd::{Float, Tensor};
use layers::optim::{GroupSettings, Optimizer, Rule, Schedule};
use layers::{Entry, Module, Param};
use serde_json::Value;

/// Two parameters, "w" (3, 4) and "b" (4,), like a tiny linear layer.
struct Two<T: Float> {
    w: Param<T>,
    b: Param<T>,
}

impl<T: Float> Module<T> for Two<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        f(&layers::child(prefix, "w"), Entry::Param(&self.w));
        f(&layers::child(prefix, "b"), Entry::Param(&self.b));
    }
}

fn fixtures() -> Value {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/optim.json"
    ))
    .unwrap();
    serde_json::from_str(&text).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn tensor<T: Float>(data: &[f64], shape: &[usize]) -> Tensor<T> {
    Tensor::from_vec(data.iter().map(|&x| T::from_f64(x)).collect(), shape).unwrap()
}

fn run_case<T: Float>(case: &Value, atol: f64) {
    let name = case["name"].as_str().unwrap();
    let shape_of = |k: &str| -> Vec<usize> {
        case["init"][k]["shape"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| d.as_u64().unwrap() as usize)
            .collect()
    };
    let (ws, bs) = (shape_of("w"), shape_of("b"));
    let m = Two {
        w: Param::new(tensor::<T>(&floats(&case["init"]["w"]["data"]), &ws)),
        b: Param::new(tensor::<T>(&floats(&case["init"]["b"]["data"]), &bs)),
    };
    let rule: Rule = serde_json::from_value(case["rule"].clone()).unwrap();
    let groups: Vec<GroupSettings> = serde_json::from_value(case["groups"].clone()).unwrap();
    let schedule: Option<Schedule> = serde_json::from_value(case["schedule"].clone()).unwrap();
    let group_of = case["group_of"].clone();
    let mut opt = Optimizer::new(rule, &m, &groups, |n, _| {
        Some(group_of[n].as_u64().unwrap() as usize)
    })
    .unwrap();
    let steps = case["grads"].as_array().unwrap();
    for (k, g) in steps.iter().enumerate() {
        if let Some(s) = &schedule {
            opt.set_lr_with(|initial| s.lr(initial, k));
        }
        for (gi, lr) in floats(&case["lrs"][k]).iter().enumerate() {
            let ours = opt.groups()[gi].lr;
            assert!(
                (ours - lr).abs() < 1e-12,
                "{name} step {k} group {gi}: lr {ours} vs {lr}"
            );
        }
        opt.update(&m.w, &tensor(&floats(&g["w"]), &ws)).unwrap();
        opt.update(&m.b, &tensor(&floats(&g["b"]), &bs)).unwrap();
        for (key, p) in [("w", &m.w), ("b", &m.b)] {
            let want = floats(&case["after"][k][key]);
            let got = p.value();
            for (i, (a, b)) in got.data().iter().zip(&want).enumerate() {
                let d = (a.to_f64() - b).abs();
                assert!(
                    d <= atol,
                    "{name} step {k} {key}[{i}]: {a} vs torch {b} (diff {d:e})"
                );
            }
        }
    }
}

#[test]
fn every_rule_matches_torch_in_f64() {
    let f = fixtures();
    let cases = f["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 7);
    for case in cases {
        run_case::<f64>(case, 1e-12);
    }
}

#[test]
fn every_rule_matches_torch_in_f32_to_1e_6() {
    for case in fixtures()["cases"].as_array().unwrap() {
        run_case::<f32>(case, 1e-6);
    }
}

#[test]
fn schedules_match_torch_schedulers_over_25_epochs() {
    for s in fixtures()["schedules"].as_array().unwrap() {
        let schedule: Schedule = serde_json::from_value(s["schedule"].clone()).unwrap();
        let initial = s["initial"].as_f64().unwrap();
        for (epoch, want) in floats(&s["lrs"]).iter().enumerate() {
            let got = schedule.lr(initial, epoch);
            assert!(
                (got - want).abs() < 1e-12,
                "{schedule:?} epoch {epoch}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn reference_grouping_puts_every_1d_parameter_in_the_no_decay_group() {
    let m = Two::<f64> {
        w: Param::new(Tensor::zeros(&[3, 4])),
        b: Param::new(Tensor::zeros(&[4])),
    };
    let opt = Optimizer::no_decay_for_1d(Rule::adamw(), &m, 1e-3, 0.05).unwrap();
    assert_eq!(opt.groups()[0].params, vec!["w".to_string()]);
    assert_eq!(opt.groups()[0].weight_decay, 0.05);
    assert_eq!(opt.groups()[1].params, vec!["b".to_string()]);
    assert_eq!(opt.groups()[1].weight_decay, 0.0);
}

#[test]
fn bad_settings_and_gradient_shapes_are_errors() {
    let m = Two::<f64> {
        w: Param::new(Tensor::zeros(&[3, 4])),
        b: Param::new(Tensor::zeros(&[4])),
    };
    let nesterov_without_momentum = Rule::Sgd {
        momentum: 0.0,
        dampening: 0.0,
        nesterov: true,
    };
    assert!(Optimizer::single_group(nesterov_without_momentum, &m, 0.1, 0.0).is_err());
    assert!(Optimizer::single_group(Rule::adam(), &m, -1.0, 0.0).is_err());
    assert!(Optimizer::new(Rule::adam(), &m, &[], |_, _| Some(0)).is_err());
    let mut opt = Optimizer::single_group(Rule::adam(), &m, 0.1, 0.0).unwrap();
    assert!(opt.update(&m.w, &Tensor::zeros(&[4, 3])).is_err());
}

/// `Two` with its gradients under `L = sum(cw * w) + sum(cb * b)`: `dL/dw = cw`, `dL/db = cb`.
fn two_with_gradients(cw: &[f64], cb: &[f64]) -> (Two<f64>, autograd::Gradients<f64>) {
    let m = Two::<f64> {
        w: Param::new(Tensor::ones(&[3, 4])),
        b: Param::new(Tensor::ones(&[4])),
    };
    let tape = autograd::Tape::<f64>::new();
    let lw =
        m.w.on(&tape)
            .mul(&tensor(cw, &[3, 4]))
            .unwrap()
            .sum()
            .unwrap();
    let lb = m.b.on(&tape).mul(&tensor(cb, &[4])).unwrap().sum().unwrap();
    let grads = tape.backward(&lw.add(&lb).unwrap()).unwrap();
    (m, grads)
}

#[test]
fn clipping_measures_the_total_norm_and_scales_every_gradient_alike() {
    let cw: Vec<f64> = (0..12).map(|i| i as f64 - 5.5).collect();
    let cb = [3.0, -1.0, 0.5, 2.0];
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let (m, grads) = two_with_gradients(&cw, &cb);
    let sgd = Rule::Sgd {
        momentum: 0.0,
        dampening: 0.0,
        nesterov: false,
    };
    // The norm covers the parameters the optimizer updates, and only those.
    let mut both = Optimizer::single_group(sgd, &m, 0.1, 0.0).unwrap();
    let total = (norm(&cw).powi(2) + norm(&cb).powi(2)).sqrt();
    assert!((both.grad_norm(&m, &grads) - total).abs() < 1e-12);
    let settings = [GroupSettings {
        lr: 0.1,
        weight_decay: 0.0,
    }];
    let w_only = Optimizer::new(sgd, &m, &settings, |n, _| (n == "w").then_some(0)).unwrap();
    assert!((w_only.grad_norm(&m, &grads) - norm(&cw)).abs() < 1e-12);

    // Clipped to 2: every gradient scaled by 2 / (norm + 1e-6), and the applied step has
    // norm 2 (SGD moves each parameter by lr times its scaled gradient).
    let factor = layers::optim::clip_factor(total, 2.0);
    assert!((factor - 2.0 / (total + 1e-6)).abs() < 1e-15);
    both.step_scaled(&m, &grads, factor).unwrap();
    let moved: Vec<f64> = [&m.w, &m.b]
        .iter()
        .flat_map(|p| {
            p.value()
                .data()
                .iter()
                .map(|v| (1.0 - v) / 0.1)
                .collect::<Vec<_>>()
        })
        .collect();
    let expected: Vec<f64> = cw.iter().chain(&cb).map(|g| g * factor).collect();
    for (a, b) in moved.iter().zip(&expected) {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }
    assert!((norm(&moved) - 2.0).abs() < 1e-5);
    // A norm within the bound is left alone.
    assert_eq!(layers::optim::clip_factor(total, 2.0 * total), 1.0);
}
