//! The FtFoot model: the reference's state_dict names, shapes and parameter counts, output
//! sizes, and exact gradients of the whole training loss in f64.

use std::collections::BTreeMap;
use std::path::PathBuf;

use autograd::{Tape, Tensor};
use ftfoot::loss::LossWeights;
use ftfoot::model::{FtFoot, ModelConfig, Variant};
use ftfoot::train::selfsup::Transform;
use ftfoot::train::step::{step_losses, StepInput};
use layers::{Entry, Module};

/// name -> shape, from the listing `<NAME>-state-dict.txt` of the reference's state_dict
/// (the fixtures of the `layers` crate, whose tests check the blocks against the same files).
fn reference_state_dict(name: &str) -> (Vec<(String, Vec<usize>)>, usize) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../layers/tests/fixtures/state-dicts")
        .join(format!("{name}-state-dict.txt"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let params: usize = header
        .split_whitespace()
        .find_map(|w| w.parse().ok().filter(|&n: &usize| n > 1000))
        .expect("parameter count in the header");
    let entries = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let (n, s) = l.split_once('\t').unwrap();
            let dims = s
                .trim_matches(|c| c == '(' || c == ')')
                .split(',')
                .filter_map(|d| d.trim().parse().ok())
                .collect();
            (n.to_string(), dims)
        })
        .collect();
    (entries, params)
}

fn our_state_dict(model: &FtFoot<f32>) -> Vec<(String, Vec<usize>)> {
    model
        .state_entries()
        .into_iter()
        .map(|(n, e)| {
            let shape = match e {
                Entry::Param(p) => p.shape(),
                Entry::Buffer(b) => b.shape(),
                _ => vec![],
            };
            (n, shape)
        })
        .collect()
}

#[test]
fn every_variant_has_the_reference_names_shapes_order_and_size() {
    for (variant, name) in [
        (Variant::Gfl4, "GFL4"),
        (Variant::Guide4, "GUIDE4"),
        (Variant::Standard4, "STANDARD4"),
    ] {
        let model = FtFoot::<f32>::new(ModelConfig {
            variant,
            ..ModelConfig::default()
        })
        .unwrap();
        let (want, params) = reference_state_dict(name);
        let got = our_state_dict(&model);
        let want_map: BTreeMap<_, _> = want.iter().cloned().collect();
        for (n, s) in &got {
            assert_eq!(
                want_map.get(n),
                Some(s),
                "{name}: {n} {s:?} not in the reference"
            );
        }
        assert_eq!(got, want, "{name}: order differs");
        assert_eq!(model.num_parameters(), params, "{name}");
    }
    assert_eq!(
        FtFoot::<f32>::new(ModelConfig::default())
            .unwrap()
            .num_parameters(),
        2_435_662
    );
}

#[test]
fn output_sizes_follow_the_strides_and_crops() {
    let model = FtFoot::<f32>::new(ModelConfig::default()).unwrap();
    let tape = Tape::new();
    let _g = tape.no_grad();
    for (h, w, th, tw) in [(180, 320, 24, 40), (97, 131, 14, 18), (64, 96, 8, 12)] {
        let x = Tensor::<f32>::uniform(&[1, 4, h, w], 0.0, 1.0, 1);
        let o = model.forward(&tape, &x).unwrap();
        assert_eq!(o.trav.shape(), &[1, 2, th, tw], "{h}x{w}");
        assert_eq!(o.feat.shape(), &[1, 64, th, tw]);
        assert_eq!(o.sn.shape(), &[1, 3, 2 * h.div_ceil(2), 2 * w.div_ceil(2)]);
        assert_eq!(o.confidences.iter().filter(|c| c.is_some()).count(), 4);
    }
    assert!(model
        .forward(&tape, &Tensor::<f32>::zeros(&[1, 3, 64, 64]))
        .is_err());
}

/// The directional derivative of the whole weighted training loss along a random direction of
/// all parameters (or of one module's) equals the tape gradient's projection, in f64.
#[test]
fn whole_model_gradients_are_exact_in_f64() {
    let cfg = ModelConfig {
        dropout: 0.0,
        ..ModelConfig::default()
    };
    let model = FtFoot::<f64>::new(cfg).unwrap();
    // The normal head leaves vectors shorter than 0.1 unnormalised: a jump a finite difference
    // cannot cross. A bias keeps every raw normal well away from it.
    let (_, head_bias) = model
        .named_parameters()
        .into_iter()
        .find(|(n, _)| n == "layer2_0.bias")
        .unwrap();
    head_bias
        .set(Tensor::from_vec(vec![0.5, 0.5, -2.0], &[3]).unwrap())
        .unwrap();
    let (h, w) = (64, 64);
    let rgbd = Tensor::<f64>::uniform(&[1, 4, h, w], 0.0, 1.0, 2);
    let mut n = Tensor::<f64>::uniform(&[1, 3, h, w], -0.9, 0.9, 3).into_vec();
    n.iter_mut().step_by(3).for_each(|v| *v = -1.0);
    let normals = Tensor::from_vec(n, &[1, 3, h, w]).unwrap();
    let foot: Vec<f64> = (0..h * w)
        .map(|i| ((i / w) > h / 2 && (i % w) > w / 3) as u8 as f64)
        .collect();
    let footprint = Tensor::from_vec(foot, &[1, h, w]).unwrap();
    // L_ss is left out: its target is a detached forward with the same parameters, so the
    // finite difference would also move the target, which the training gradient ignores by
    // design (tests/loss.rs checks that detachment). The other terms cover the whole network.
    let weights = LossWeights {
        ss: 0.0,
        ..LossWeights::RELLIS
    };
    let loss = |tape: &Tape<f64>| {
        let input = StepInput {
            rgbd: &rgbd,
            normals: &normals,
            footprint: &footprint,
            entropy_weight: None,
            ce_negative: weights.ce_negative,
        };
        let (terms, _) = step_losses(&model, tape, &input, Transform::Flip).unwrap();
        terms.total(&weights).unwrap()
    };
    let tape = Tape::new();
    let l = loss(&tape);
    let grads = tape.backward(&l).unwrap();
    let params = model.named_parameters();
    let scopes = [
        "",
        "layer1_0.",
        "layer1_1.",
        "layer1_5.",
        "dlayer1_4.",
        "dlayer1_0.",
        "layer2_0.",
        "guide1.",
        "guide4.",
        "layer3_1.",
        "layer3_5.",
        "dlayer4_3.",
        "random_walk.",
        "layer5_1.",
        "layer5_2.",
    ];
    for (k, scope) in scopes.iter().enumerate() {
        let seed = 10 + k as u64;
        let raw: Vec<Option<Tensor<f64>>> = params
            .iter()
            .enumerate()
            .map(|(i, (name, p))| {
                name.starts_with(scope)
                    .then(|| Tensor::<f64>::normal(&p.shape(), 0.0, 1.0, seed * 1000 + i as u64))
            })
            .collect();
        // A unit direction, so that eps is the length of the step in parameter space.
        let norm: f64 = raw
            .iter()
            .flatten()
            .map(|d| d.data().iter().map(|v| v * v).sum::<f64>())
            .sum::<f64>()
            .sqrt();
        let dirs: Vec<Option<Tensor<f64>>> = raw
            .into_iter()
            .map(|d| d.map(|d| d.mul_scalar(1.0 / norm).unwrap()))
            .collect();
        let analytic: f64 = params
            .iter()
            .zip(&dirs)
            .filter_map(|((_, p), d)| {
                let d = d.as_ref()?;
                let g = grads.param(p.id())?;
                Some(
                    g.data()
                        .iter()
                        .zip(d.data())
                        .map(|(a, b)| a * b)
                        .sum::<f64>(),
                )
            })
            .sum();
        let originals: Vec<Tensor<f64>> = params.iter().map(|(_, p)| p.value()).collect();
        let at = |eps: f64| {
            for (((_, p), d), v) in params.iter().zip(&dirs).zip(&originals) {
                if let Some(d) = d {
                    p.set(v.add(&d.mul_scalar(eps).unwrap()).unwrap()).unwrap();
                }
            }
            let t = Tape::new();
            let _g = t.no_grad();
            loss(&t).item().unwrap()
        };
        // ReLU kinks cap the agreement of a finite difference at about 1e-6 here.
        let eps = 1e-6;
        let numeric = (at(eps) - at(-eps)) / (2.0 * eps);
        for ((_, p), v) in params.iter().zip(&originals) {
            p.set(v.clone()).unwrap();
        }
        let rel = (analytic - numeric).abs() / analytic.abs().max(numeric.abs()).max(1e-12);
        assert!(
            rel < 1e-5,
            "scope {scope:?}: analytic {analytic:e} vs numeric {numeric:e} (rel {rel:e})"
        );
        assert!(analytic.abs() > 1e-8, "scope {scope:?} gets no gradient");
    }
}
