//! Outputs and gradients against PyTorch, from the fixtures written once by
//! `tests/fixtures/pytorch/make_fixtures.py` (float64; each case stores its inputs, a cotangent
//! `g`, the output `y` and the gradients of `sum(y * g)`).

use std::path::PathBuf;

use autograd::{BatchNormMode, Conv2dParams, ConvTranspose2dParams, Tape, Tensor};

/// Reads a little-endian float64 C-order .npy file (the only kind the script writes).
fn npy(case: &str, name: &str) -> Tensor<f64> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join(format!("tests/fixtures/pytorch/{case}_{name}.npy"));
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        &bytes[..6],
        b"\x93NUMPY",
        "{}: not a .npy file",
        path.display()
    );
    let (header_len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        _ => (
            u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize,
            12,
        ),
    };
    let header = std::str::from_utf8(&bytes[start..start + header_len]).unwrap();
    assert!(
        header.contains("'<f8'") && header.contains("'fortran_order': False"),
        "{header}"
    );
    let dims = header
        .split("'shape': (")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap();
    let shape: Vec<usize> = dims
        .split(',')
        .filter_map(|d| d.trim().parse().ok())
        .collect();
    let data = bytes[start + header_len..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    Tensor::from_vec(data, &shape).unwrap()
}

/// Runs `f` on the case's inputs on a tape and compares the output and every input gradient.
fn compare(
    case: &str,
    inputs: &[&str],
    f: impl Fn(&[Tensor<f64>]) -> autograd::Result<Tensor<f64>>,
) {
    let tape = Tape::new();
    let leaves: Vec<Tensor<f64>> = inputs.iter().map(|n| tape.leaf(&npy(case, n))).collect();
    let y = f(&leaves).unwrap();
    let expected = npy(case, "y");
    assert!(
        y.allclose(&expected, 1e-10, 1e-10),
        "{case}: output differs by {}",
        y.max_abs_diff(&expected)
    );
    let loss = y.mul(&npy(case, "g")).unwrap().sum().unwrap();
    let grads = tape.backward(&loss).unwrap();
    for (name, leaf) in inputs.iter().zip(&leaves) {
        let want = npy(case, &format!("grad_{name}"));
        let got = grads.get(leaf).unwrap();
        assert!(
            got.allclose(&want, 1e-10, 1e-10),
            "{case}: grad of {name} differs by {}",
            got.max_abs_diff(&want)
        );
    }
}

#[test]
fn conv2d_matches_pytorch() {
    let grouped = Conv2dParams {
        stride: (2, 1),
        padding: (1, 2),
        dilation: (1, 2),
        groups: 2,
    };
    compare("conv_grouped", &["x", "w", "b"], |v| {
        v[0].conv2d(&v[1], Some(&v[2]), grouped)
    });
    let depthwise = Conv2dParams {
        stride: (2, 2),
        padding: (1, 1),
        groups: 3,
        ..Default::default()
    };
    compare("conv_depthwise", &["x", "w"], |v| {
        v[0].conv2d(&v[1], None, depthwise)
    });
    let five = Conv2dParams {
        padding: (2, 2),
        ..Default::default()
    };
    compare("conv_5x5", &["x", "w", "b"], |v| {
        v[0].conv2d(&v[1], Some(&v[2]), five)
    });
}

#[test]
fn conv_transpose2d_matches_pytorch() {
    let up = ConvTranspose2dParams {
        stride: (2, 2),
        padding: (1, 1),
        output_padding: (1, 1),
        ..Default::default()
    };
    compare("convt_up", &["x", "w", "b"], |v| {
        v[0].conv_transpose2d(&v[1], Some(&v[2]), up)
    });
    let grouped = ConvTranspose2dParams {
        stride: (2, 2),
        padding: (1, 1),
        output_padding: (0, 1),
        dilation: (1, 2),
        groups: 2,
    };
    compare("convt_grouped", &["x", "w"], |v| {
        v[0].conv_transpose2d(&v[1], None, grouped)
    });
}

#[test]
fn batch_norm_matches_pytorch_including_running_stats() {
    let train = BatchNormMode::Train { eps: 1e-5 };
    compare("bn_train", &["x", "gamma", "beta"], |v| {
        Ok(v[0].batch_norm2d(Some(&v[1]), Some(&v[2]), train)?.0)
    });
    let (_, stats) = npy("bn_train", "x")
        .batch_norm2d(None, None, train)
        .unwrap();
    let (mut mean, mut var) = (vec![0.0; 3], vec![1.0; 3]);
    autograd::update_running_stats(&mut mean, &mut var, &stats.unwrap(), 0.1, true);
    let (want_mean, want_var) = (
        npy("bn_train", "running_mean"),
        npy("bn_train", "running_var"),
    );
    assert!(Tensor::from_vec(mean, &[3])
        .unwrap()
        .allclose(&want_mean, 1e-10, 1e-12));
    assert!(Tensor::from_vec(var, &[3])
        .unwrap()
        .allclose(&want_var, 1e-10, 1e-12));
}

#[test]
fn pooling_and_resizing_match_pytorch() {
    compare("maxpool", &["x"], |v| {
        v[0].max_pool2d((3, 3), (2, 2), (1, 1))
    });
    compare("avgpool", &["x"], |v| {
        v[0].avg_pool2d((3, 3), (2, 2), (1, 1))
    });
    compare("bilinear", &["x"], |v| v[0].resize_bilinear((8, 4), false));
    compare("bilinear_corners", &["x"], |v| {
        v[0].resize_bilinear((9, 13), true)
    });
    compare("nearest", &["x"], |v| v[0].resize_nearest((9, 11)));
}
