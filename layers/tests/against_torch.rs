//! The reference's modules against PyTorch versions of them (fixtures/make_fixtures.py): a
//! state_dict saved by PyTorch's safetensors loads under our names, and then the outputs in
//! eval and train mode, the gradients of every input and parameter, and the running
//! statistics after a training forward all agree in f64.

use std::collections::HashMap;
use std::path::PathBuf;

use autograd::{Tape, Tensor};
use layers::checkpoint;
use layers::{
    Basic2dTrans, BasicBlock, BnConfig, Entry, Forward, Fusion, GuideFilterLayer, Init, Module,
    RandomWalk, StandardFusion,
};
use safetensors::tensor::{Dtype, SafeTensors};

type Run<'a> = dyn Fn(&Tape<f64>, &[Tensor<f64>]) -> layers::Result<Tensor<f64>> + 'a;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// Every f64 tensor of a safetensors file, by name.
fn read_io(name: &str) -> HashMap<String, Tensor<f64>> {
    let bytes = std::fs::read(fixture(name)).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    st.tensors()
        .into_iter()
        .map(|(n, v)| {
            assert_eq!(v.dtype(), Dtype::F64, "{n}");
            let data = v
                .data()
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
                .collect();
            (n, Tensor::from_vec(data, v.shape()).unwrap())
        })
        .collect()
}

fn assert_close(what: &str, got: &Tensor<f64>, want: &Tensor<f64>) {
    assert_eq!(got.shape(), want.shape(), "{what}: shape");
    let scale = want.data().iter().fold(1.0f64, |m, v| m.max(v.abs()));
    let d = got.max_abs_diff(want);
    assert!(
        d <= 1e-9 * scale,
        "{what}: max abs diff {d:e} (scale {scale})"
    );
}

/// Loads `<name>.state.safetensors` into `module`, then checks eval output, train output,
/// input and parameter gradients and running statistics against `<name>.io.safetensors`.
fn check_against_torch(name: &str, module: &dyn Module<f64>, n_inputs: usize, forward: &Run) {
    let state = fixture(&format!("{name}.state.safetensors"));
    let _: checkpoint::CheckpointMeta = checkpoint::load(&state, module, None).unwrap();
    let io = read_io(&format!("{name}.io.safetensors"));
    let inputs: Vec<Tensor<f64>> = (0..n_inputs)
        .map(|i| io[&format!("input.{i}")].clone())
        .collect();

    module.eval();
    let tape = Tape::new();
    let y = forward(&tape, &inputs).unwrap();
    assert_close(&format!("{name} eval output"), &y, &io["output.eval"]);

    module.train();
    let tape = Tape::new();
    let leaves: Vec<Tensor<f64>> = inputs.iter().map(|x| tape.leaf(x)).collect();
    let y = forward(&tape, &leaves).unwrap();
    assert_close(&format!("{name} train output"), &y, &io["output.train"]);
    let loss = y.mul(&io["r"]).unwrap().sum().unwrap();
    let grads = tape.backward(&loss).unwrap();
    for (i, l) in leaves.iter().enumerate() {
        let g = grads.get(l).unwrap();
        assert_close(
            &format!("{name} grad of input {i}"),
            g,
            &io[&format!("grad.input.{i}")],
        );
    }
    let mut checked = 0;
    for (pname, e) in module.state_entries() {
        match e {
            Entry::Param(p) => {
                let g = grads
                    .param(p.id())
                    .unwrap_or_else(|| panic!("{name}: no gradient for {pname}"));
                assert_close(
                    &format!("{name} grad of {pname}"),
                    g,
                    &io[&format!("grad.{pname}")],
                );
                checked += 1;
            }
            Entry::Buffer(b) => {
                assert_close(
                    &format!("{name} {pname} after a train step"),
                    &b.value(),
                    &io[&format!("after.{pname}")],
                );
            }
            Entry::Counter(c) => {
                assert_eq!(c.get(), 6, "{name} {pname}: loaded 5, one torch-style step")
            }
            Entry::Mode(_) => {}
        }
    }
    assert!(checked > 0);
}

#[test]
fn basic_blocks_match_torch() {
    let bn = BnConfig::torch();
    let m = BasicBlock::<f64>::new(3, 4, 2, true, bn, &mut Init::new(0)).unwrap();
    check_against_torch("basic_block", &m, 1, &|t, x| m.forward(t, &x[0]));
    let m = BasicBlock::<f64>::new(4, 4, 1, false, bn, &mut Init::new(0)).unwrap();
    assert!(m.downsample.is_none());
    check_against_torch("basic_block_noact", &m, 1, &|t, x| m.forward(t, &x[0]));
}

#[test]
fn basic2d_trans_matches_torch_and_doubles_the_size() {
    let m = Basic2dTrans::<f64>::new(4, 3, BnConfig::torch(), &mut Init::new(0)).unwrap();
    check_against_torch("basic2d_trans", &m, 1, &|t, x| {
        let y = m.forward(t, &x[0])?;
        assert_eq!(y.shape(), &[2, 3, 6, 10]);
        Ok(y)
    });
}

#[test]
fn guide_filter_layer_matches_torch() {
    let m = GuideFilterLayer::<f64>::new(4, true, BnConfig::torch(), &mut Init::new(0)).unwrap();
    check_against_torch("gfl", &m, 2, &|t, x| Ok(m.fuse(t, &x[0], &x[1])?.output));
}

#[test]
fn guide_ablation_matches_torch() {
    let m = GuideFilterLayer::<f64>::new(4, false, BnConfig::torch(), &mut Init::new(0)).unwrap();
    check_against_torch("guide", &m, 2, &|t, x| Ok(m.fuse(t, &x[0], &x[1])?.output));
}

#[test]
fn standard_ablation_matches_torch() {
    let m = StandardFusion::<f64>::new(3, BnConfig::torch(), &mut Init::new(0)).unwrap();
    check_against_torch("standard", &m, 2, &|t, x| {
        Ok(m.fuse(t, &x[0], &x[1])?.output)
    });
}

#[test]
fn random_walk_matches_torch() {
    let m = RandomWalk::<f64>::new(16, true, &mut Init::new(0)).unwrap();
    check_against_torch("random_walk", &m, 1, &|t, x| m.forward(t, &x[0]));
}
