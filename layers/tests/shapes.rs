//! Output shapes of each module at the sizes the model uses them (docs/method.md §2.3-2.8),
//! some at the real 360x640-input sizes and the big early stages at an
//! eighth of them (the shapes scale).

use autograd::{Tape, Tensor};
use layers::{
    Basic2d, Basic2dTrans, BasicBlock, BnConfig, Dropout2d, Forward, Fusion, GuideFilterLayer,
    Init, Layer, Module, RandomWalk, StandardFusion,
};

fn x(shape: &[usize]) -> Tensor<f32> {
    Tensor::uniform(shape, -1.0, 1.0, 1)
}

#[test]
fn extraction_stages_halve_with_ceiling_and_decoders_double() {
    let bn = BnConfig::reference();
    let mut init = Init::new(0);
    let tape = Tape::new();
    let _off = tape.no_grad();
    // Stem at an eighth of 360x640.
    let stem = Basic2d::<f32>::new(4, 8, Some(bn), 5, 2, &mut init).unwrap();
    assert_eq!(
        stem.forward(&tape, &x(&[1, 4, 45, 80])).unwrap().shape(),
        &[1, 8, 45, 80]
    );
    // x1_4 (23x40) from x1_3 (45x80) and x1_5 (12x20) from it: real sizes.
    let l4 = Layer::<f32>::new(64, 64, 2, bn, &mut init).unwrap();
    let x14 = l4.forward(&tape, &x(&[1, 64, 45, 80])).unwrap();
    assert_eq!(x14.shape(), &[1, 64, 23, 40]);
    let x15 = l4.forward(&tape, &x14).unwrap();
    assert_eq!(x15.shape(), &[1, 64, 12, 20]);
    let l1 = Layer::<f32>::new(8, 16, 2, bn, &mut init).unwrap();
    assert_eq!(
        l1.forward(&tape, &x(&[1, 8, 45, 80])).unwrap().shape(),
        &[1, 16, 23, 40]
    );
    // dx1_4: 12x20 -> 24x40 (then cropped by the model); dc4_3: 23x40 -> 46x80.
    let up = Basic2dTrans::<f32>::new(64, 64, bn, &mut init).unwrap();
    assert_eq!(up.forward(&tape, &x15).unwrap().shape(), &[1, 64, 24, 40]);
    let up = Basic2dTrans::<f32>::new(128, 64, bn, &mut init).unwrap();
    assert_eq!(
        up.forward(&tape, &x(&[1, 128, 23, 40])).unwrap().shape(),
        &[1, 64, 46, 80]
    );
}

#[test]
fn fusions_keep_the_shape_at_every_slot() {
    let bn = BnConfig::reference();
    let mut init = Init::new(0);
    let tape = Tape::new();
    let _off = tape.no_grad();
    // (name, has a confidence map, build for C channels)
    type Build = fn(usize, BnConfig, &mut Init) -> Box<dyn Fusion<f32>>;
    let fusions: [(&str, bool, Build); 3] = [
        ("gfl", true, |c, bn, init| {
            Box::new(GuideFilterLayer::new(c, true, bn, init).unwrap())
        }),
        ("guide", false, |c, bn, init| {
            Box::new(GuideFilterLayer::new(c, false, bn, init).unwrap())
        }),
        ("standard", false, |c, bn, init| {
            Box::new(StandardFusion::new(c, bn, init).unwrap())
        }),
    ];
    for (kind, confident, build) in fusions {
        // guide4 at its real size, guide1..3 at an eighth (their real sizes are 180x320 etc.).
        for (c, h, w) in [(16, 23, 40), (32, 12, 20), (64, 6, 10), (64, 23, 40)] {
            let f = build(c, bn, &mut init);
            let out = f.fuse(&tape, &x(&[1, c, h, w]), &x(&[1, c, h, w])).unwrap();
            assert_eq!(out.output.shape(), &[1, c, h, w], "{kind} C={c}");
            match &out.confidence {
                Some(m) => {
                    assert!(confident, "{kind} has a confidence map");
                    assert_eq!(m.shape(), &[1, 2, h, w]);
                    // A softmax over 2 channels: each pixel's weights sum to 1.
                    let s = m.sum_axes(&[1], false).unwrap();
                    assert!(s.data().iter().all(|v| (v - 1.0).abs() < 1e-5));
                }
                None => assert!(!confident, "{kind} has no confidence map"),
            }
        }
        let f = build(16, bn, &mut init);
        assert!(f
            .fuse(&tape, &x(&[1, 16, 4, 4]), &x(&[1, 16, 4, 5]))
            .is_err());
        assert!(f.fuse(&tape, &x(&[1, 8, 4, 4]), &x(&[1, 8, 4, 4])).is_err());
    }
}

#[test]
fn random_walk_and_head_at_the_real_46x80() {
    let bn = BnConfig::reference();
    let mut init = Init::new(0);
    let tape = Tape::new();
    let _off = tape.no_grad();
    let r0 = x(&[1, 64, 46, 80]);
    let rw = RandomWalk::<f32>::new(64, true, &mut init).unwrap();
    let feat = rw.forward(&tape, &r0).unwrap();
    assert_eq!(feat.shape(), &[1, 64, 46, 80]);
    // gamma starts at 0: the module starts as the identity.
    assert_eq!(feat.data(), r0.data());
    let head = BasicBlock::<f32>::new(64, 64, 1, false, bn, &mut init).unwrap();
    let y = head.forward(&tape, &feat).unwrap();
    assert_eq!(y.shape(), &[1, 64, 46, 80]);
    // No final ReLU: some outputs are negative.
    assert!(y.data().iter().any(|&v| v < 0.0));
    let drop = Dropout2d::new(0.1, 3).unwrap();
    let d = drop.forward(&tape, &y).unwrap();
    assert_eq!(d.shape(), y.shape());
    Module::<f32>::eval(&drop);
    assert_eq!(drop.forward(&tape, &y).unwrap().data(), y.data());
}
