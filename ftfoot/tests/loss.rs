//! The training losses: values against direct formulas and f64 gradchecks.

use autograd::{gradcheck, GradcheckOptions, Tensor};
use ftfoot::loss::{
    consistency, entropy, footprint_cross_entropy, surface_normal_rmse, NEGATIVE_RATIO,
};

fn check(f: impl Fn(&[Tensor<f64>]) -> autograd::Result<Tensor<f64>>, xs: &[Tensor<f64>]) {
    gradcheck(f, xs, GradcheckOptions::default())
        .unwrap()
        .check(1e-6)
        .unwrap();
}

fn footprint(b: usize, h: usize, w: usize) -> Tensor<f64> {
    let v = (0..b * h * w)
        .map(|i| ((i * 7) % 3 == 0) as u8 as f64)
        .collect();
    Tensor::from_vec(v, &[b, h, w]).unwrap()
}

#[test]
fn normal_rmse_is_per_image_over_valid_elements() {
    let pred = Tensor::<f64>::uniform(&[2, 3, 4, 5], -1.0, 1.0, 1);
    let mut t = Tensor::<f64>::uniform(&[2, 3, 4, 5], -0.9, 1.0, 2).into_vec();
    for v in t.iter_mut().step_by(4) {
        *v = -1.0; // invalid
    }
    let target = Tensor::from_vec(t, &[2, 3, 4, 5]).unwrap();
    let got = surface_normal_rmse(&pred, &target).unwrap().item().unwrap();
    let per = 60;
    let want: f64 = (0..2)
        .map(|b| {
            let idx = b * per..(b + 1) * per;
            let (mut s, mut n) = (0.0, 0.0);
            for i in idx {
                if target.data()[i] > -1.0 {
                    s += (target.data()[i] - pred.data()[i]).powi(2);
                    n += 1.0;
                }
            }
            (s / n).sqrt()
        })
        .sum::<f64>()
        / 2.0;
    assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    check(|x| surface_normal_rmse(&x[0], &target), &[pred]);
}

#[test]
fn footprint_ce_weights_negatives_by_a_tenth() {
    let logits = Tensor::<f64>::uniform(&[1, 2, 3, 4], -2.0, 2.0, 3);
    let label = footprint(1, 3, 4);
    let got = footprint_cross_entropy(&logits, &label, NEGATIVE_RATIO)
        .unwrap()
        .item()
        .unwrap();
    let (mut pos, mut np, mut neg, mut nn) = (0.0, 0.0, 0.0, 0.0);
    for p in 0..12 {
        let (l0, l1) = (logits.data()[p], logits.data()[12 + p]);
        let lse = (l0.exp() + l1.exp()).ln();
        if label.data()[p] > 0.0 {
            pos += lse - l1;
            np += 1.0;
        } else {
            neg += lse - l0;
            nn += 1.0;
        }
    }
    let want = pos / np + 0.1 * neg / nn;
    assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    check(
        |x| footprint_cross_entropy(&x[0], &label, NEGATIVE_RATIO),
        &[logits],
    );
}

#[test]
fn footprint_ce_weights_negatives_by_the_given_ratio() {
    let logits = Tensor::<f64>::uniform(&[1, 2, 3, 4], -2.0, 2.0, 5);
    let label = footprint(1, 3, 4);
    let ce = |r: f64| {
        footprint_cross_entropy(&logits, &label, r)
            .unwrap()
            .item()
            .unwrap()
    };
    // Linear in the ratio: ce(r) = pos + r * neg.
    let (pos, neg) = (ce(0.0), ce(1.0) - ce(0.0));
    assert!(neg > 0.0);
    assert!((ce(0.3) - (pos + 0.3 * neg)).abs() < 1e-12);
    check(|x| footprint_cross_entropy(&x[0], &label, 0.7), &[logits]);
}

#[test]
fn footprint_ce_without_footprint_pixels_is_the_negative_term_only() {
    let logits = Tensor::<f64>::uniform(&[1, 2, 2, 2], -2.0, 2.0, 4);
    let label = Tensor::<f64>::zeros(&[1, 2, 2]);
    let got = footprint_cross_entropy(&logits, &label, NEGATIVE_RATIO)
        .unwrap()
        .item()
        .unwrap();
    let want: f64 = (0..4)
        .map(|p| {
            let (l0, l1) = (logits.data()[p], logits.data()[4 + p]);
            (l0.exp() + l1.exp()).ln() - l0
        })
        .sum::<f64>()
        / 4.0
        * 0.1;
    assert!((got - want).abs() < 1e-12);
}

#[test]
fn entropy_is_ln2_for_even_logits_and_has_exact_gradients() {
    let even = Tensor::<f64>::zeros(&[1, 2, 3, 3]);
    let h = entropy(&even, None).unwrap().item().unwrap();
    assert!((h - 2f64.ln()).abs() < 1e-12);
    let logits = Tensor::<f64>::uniform(&[2, 2, 3, 3], -3.0, 3.0, 5);
    check(|x| entropy(&x[0], None), std::slice::from_ref(&logits));
    let w = Tensor::<f64>::uniform(&[2, 3, 3], 0.5, 1.0, 6);
    check(|x| entropy(&x[0], Some(&w)), &[logits]);
}

#[test]
fn consistency_sends_no_gradient_to_its_target() {
    let feat = Tensor::<f64>::uniform(&[1, 4, 3, 3], -1.0, 1.0, 7);
    let target = Tensor::<f64>::uniform(&[1, 4, 3, 3], -1.0, 1.0, 8);
    let tape = autograd::Tape::new();
    let (f, t) = (tape.leaf(&feat), tape.leaf(&target));
    let l = consistency(&f, &t).unwrap();
    let g = tape.backward(&l).unwrap();
    assert!(g.get(&t).is_none());
    let want: Vec<f64> = feat
        .data()
        .iter()
        .zip(target.data())
        .map(|(a, b)| 2.0 * (a - b) / 36.0)
        .collect();
    let got = g.get(&f).unwrap();
    assert!(got.allclose(
        &Tensor::from_vec(want, &[1, 4, 3, 3]).unwrap(),
        1e-12,
        1e-14
    ));
}
