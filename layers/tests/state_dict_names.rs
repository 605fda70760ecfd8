//! Our modules name and shape their entries exactly as the reference's GFL4 / GUIDE4 /
//! STANDARD4 state_dicts do (fixtures/state-dicts/, copied from the reference listings), so
//! the model built from them reproduces those names, and the parameter counts agree.

use layers::{
    Basic2d, Basic2dTrans, BasicBlock, BnConfig, Entry, Fusion, GuideFilterLayer, Init, Layer,
    Module, RandomWalk, StandardFusion,
};

type BuildFusion = fn(usize, BnConfig, &mut Init) -> Box<dyn Fusion<f32>>;

fn gfl(c: usize, bn: BnConfig, init: &mut Init) -> Box<dyn Fusion<f32>> {
    Box::new(GuideFilterLayer::new(c, true, bn, init).unwrap())
}

fn guide(c: usize, bn: BnConfig, init: &mut Init) -> Box<dyn Fusion<f32>> {
    Box::new(GuideFilterLayer::new(c, false, bn, init).unwrap())
}

fn standard(c: usize, bn: BnConfig, init: &mut Init) -> Box<dyn Fusion<f32>> {
    Box::new(StandardFusion::new(c, bn, init).unwrap())
}

/// (name, shape) of every line of the listing whose name starts with `prefix.`.
fn reference(file: &str, prefix: &str) -> Vec<(String, Vec<usize>)> {
    let path = format!(
        "{}/tests/fixtures/state-dicts/{file}",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| l.split_once('\t'))
        .filter(|(n, _)| n.starts_with(&format!("{prefix}.")))
        .map(|(n, s)| {
            let dims = s
                .trim_matches(|c| c == '(' || c == ')')
                .split(',')
                .filter(|d| !d.trim().is_empty())
                .map(|d| d.trim().parse().unwrap())
                .collect();
            (n.to_string(), dims)
        })
        .collect()
}

fn ours(m: &dyn Module<f32>, prefix: &str) -> Vec<(String, Vec<usize>)> {
    let mut out = Vec::new();
    m.visit(prefix, &mut |name, e| {
        let shape = match e {
            Entry::Param(p) => p.shape(),
            Entry::Buffer(b) => b.shape(),
            Entry::Counter(_) => vec![],
            Entry::Mode(_) => return,
        };
        out.push((name.to_string(), shape));
    });
    out
}

fn assert_same(m: &dyn Module<f32>, file: &str, prefix: &str) {
    let want = reference(file, prefix);
    assert!(!want.is_empty(), "{prefix} not in {file}");
    assert_eq!(ours(m, prefix), want, "{file} {prefix}");
}

#[test]
fn extraction_units_are_named_as_the_reference() {
    let bn = BnConfig::reference();
    let mut init = Init::new(0);
    let stem = Basic2d::<f32>::new(4, 8, Some(bn), 5, 2, &mut init).unwrap();
    assert_same(&stem, "GFL4-state-dict.txt", "layer1_0");
    let layer = Layer::<f32>::new(8, 16, 2, bn, &mut init).unwrap();
    assert_same(&layer, "GFL4-state-dict.txt", "layer1_1");
    let layer = Layer::<f32>::new(64, 64, 2, bn, &mut init).unwrap();
    assert_same(&layer, "GFL4-state-dict.txt", "layer1_5");
    let up = Basic2dTrans::<f32>::new(128, 64, bn, &mut init).unwrap();
    assert_same(&up, "GFL4-state-dict.txt", "dlayer1_3");
    let sn = layers::Conv2d::<f32>::square(16, 3, 3, 1, 1, true, &mut init).unwrap();
    assert_same(&sn, "GFL4-state-dict.txt", "layer2_0");
    let head = BasicBlock::<f32>::new(64, 64, 1, false, bn, &mut init).unwrap();
    assert_same(&head, "GFL4-state-dict.txt", "layer5_1");
    let rw = RandomWalk::<f32>::new(64, true, &mut init).unwrap();
    assert_same(&rw, "GFL4-state-dict.txt", "random_walk");
}

#[test]
fn fusions_are_named_and_sized_as_the_reference() {
    let bn = BnConfig::reference();
    let mut init = Init::new(0);
    let fusions: [(BuildFusion, &str); 3] = [
        (gfl, "GFL4-state-dict.txt"),
        (guide, "GUIDE4-state-dict.txt"),
        (standard, "STANDARD4-state-dict.txt"),
    ];
    for (build, file) in fusions {
        for (slot, c) in [
            ("guide1", 16),
            ("guide2", 32),
            ("guide3", 64),
            ("guide4", 64),
        ] {
            let f = build(c, bn, &mut init);
            assert_same(f.as_ref(), file, slot);
        }
    }
    // Section 2.10: GFL sizes 19,026 / 90,786 / 490,818 for C = 16 / 32 / 64.
    for (c, n) in [(16, 19_026), (32, 90_786), (64, 490_818)] {
        let f = gfl(c, bn, &mut init);
        assert_eq!(f.num_parameters(), n, "GFL C={c}");
    }
}

#[test]
fn encoders_have_the_reference_parameter_counts() {
    // Section 2.10: extraction encoder (layer1_0..layer1_5) 478,352; fusion encoder
    // (layer3_1..layer3_5) 476,736.
    let bn = BnConfig::reference();
    let mut init = Init::new(0);
    let stem = Basic2d::<f32>::new(4, 8, Some(bn), 5, 2, &mut init).unwrap();
    let mut extraction = stem.num_parameters();
    for (i, o) in [(8, 16), (16, 32), (32, 64), (64, 64), (64, 64)] {
        extraction += Layer::<f32>::new(i, o, 2, bn, &mut init)
            .unwrap()
            .num_parameters();
    }
    assert_eq!(extraction, 478_352);
    let mut fusion = 0;
    for (i, o) in [(3, 16), (16, 32), (32, 64), (64, 64), (64, 64)] {
        fusion += Layer::<f32>::new(i, o, 2, bn, &mut init)
            .unwrap()
            .num_parameters();
    }
    assert_eq!(fusion, 476_736);
}
