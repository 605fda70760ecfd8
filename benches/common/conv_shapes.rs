//! The convolution-family shapes benchmarked by `benches/conv.rs` and `benches/conv_compare.rs`:
//! the FtFoot network's layers at 360x640, batch 1 ("model", `docs/method.md` section 2.3),
//! and the peer shapes of `docs/method.md` section 8 ("peer").

use autograd::ops::conv::conv2d_geometry;
use autograd::ops::conv_transpose::conv_transpose2d_geometry;
use autograd::ops::norm::BatchNormMode;
use autograd::{Conv2dParams, ConvTranspose2dParams, Tape, Tensor};

#[derive(Clone, Copy, Debug)]
pub enum Op {
    Conv(Conv2dParams),
    ConvT(ConvTranspose2dParams),
    BatchNorm,
}

#[derive(Clone, Debug)]
pub struct Case {
    pub name: &'static str,
    pub group: &'static str,
    pub x: [usize; 4],
    /// The weight shape; for batch norm `[C, 0, 0, 0]` (gamma and beta of C values).
    pub w: [usize; 4],
    pub op: Op,
}

fn conv(
    name: &'static str,
    group: &'static str,
    x: [usize; 4],
    w: [usize; 4],
    s: usize,
    p: usize,
) -> Case {
    let params = Conv2dParams {
        stride: (s, s),
        padding: (p, p),
        ..Default::default()
    };
    Case {
        name,
        group,
        x,
        w,
        op: Op::Conv(params),
    }
}

fn convt(name: &'static str, group: &'static str, x: [usize; 4], w: [usize; 4], op: usize) -> Case {
    let params = ConvTranspose2dParams {
        stride: (2, 2),
        padding: (1, 1),
        output_padding: (op, op),
        ..Default::default()
    };
    Case {
        name,
        group,
        x,
        w,
        op: Op::ConvT(params),
    }
}

fn bn(name: &'static str, x: [usize; 4]) -> Case {
    Case {
        name,
        group: "model",
        x,
        w: [x[1], 0, 0, 0],
        op: Op::BatchNorm,
    }
}

pub fn cases() -> Vec<Case> {
    vec![
        conv(
            "conv5x5 4->8 @360x640",
            "model",
            [1, 4, 360, 640],
            [8, 4, 5, 5],
            1,
            2,
        ),
        conv(
            "conv3x3/2 8->16 @360x640",
            "model",
            [1, 8, 360, 640],
            [16, 8, 3, 3],
            2,
            1,
        ),
        conv(
            "conv3x3 16->16 @180x320",
            "model",
            [1, 16, 180, 320],
            [16, 16, 3, 3],
            1,
            1,
        ),
        conv(
            "conv3x3 32->32 @90x160",
            "model",
            [1, 32, 90, 160],
            [32, 32, 3, 3],
            1,
            1,
        ),
        conv(
            "conv3x3 64->64 @45x80",
            "model",
            [1, 64, 45, 80],
            [64, 64, 3, 3],
            1,
            1,
        ),
        convt(
            "convT3x3/2 32->16 ->360x640",
            "model",
            [1, 32, 180, 320],
            [32, 16, 3, 3],
            1,
        ),
        convt(
            "convT3x3/2 128->64 ->46x80",
            "model",
            [1, 128, 23, 40],
            [128, 64, 3, 3],
            1,
        ),
        bn("bn 8 @360x640", [1, 8, 360, 640]),
        bn("bn 32 @90x160", [1, 32, 90, 160]),
        conv(
            "conv3x3 (1,64,64,64)->64",
            "peer",
            [1, 64, 64, 64],
            [64, 64, 3, 3],
            1,
            1,
        ),
        conv(
            "conv3x3 (1,128,32,32)->128",
            "peer",
            [1, 128, 32, 32],
            [128, 128, 3, 3],
            1,
            1,
        ),
        conv(
            "conv3x3 (1,64,128,128)->64",
            "peer",
            [1, 64, 128, 128],
            [64, 64, 3, 3],
            1,
            1,
        ),
        conv(
            "conv3x3 (4,64,64,64)->64",
            "peer",
            [4, 64, 64, 64],
            [64, 64, 3, 3],
            1,
            1,
        ),
        conv(
            "conv7x7/2 (1,4,256,256)->64",
            "peer",
            [1, 4, 256, 256],
            [64, 4, 7, 7],
            2,
            3,
        ),
        Case {
            name: "convT4x4/2 (1,128,32,32)->64",
            group: "peer",
            x: [1, 128, 32, 32],
            w: [128, 64, 4, 4],
            op: Op::ConvT(ConvTranspose2dParams {
                stride: (2, 2),
                padding: (1, 1),
                ..Default::default()
            }),
        },
        convt(
            "convT3x3/2 (1,256,16,16)->128",
            "peer",
            [1, 256, 16, 16],
            [256, 128, 3, 3],
            1,
        ),
    ]
}

/// The inputs of one case: x, the weight (or gamma), beta for batch norm, and a cotangent.
pub struct Inputs {
    pub x: Tensor<f32>,
    pub w: Tensor<f32>,
    pub beta: Tensor<f32>,
    pub g: Tensor<f32>,
}

impl Case {
    pub fn inputs(&self) -> Inputs {
        let x = Tensor::normal(&self.x, 0.0, 1.0, 1);
        let w_shape: Vec<usize> = self.w.iter().copied().filter(|&d| d > 0).collect();
        let w = Tensor::normal(&w_shape, 0.0, 0.1, 2);
        let beta = Tensor::normal(&[self.x[1]], 0.0, 1.0, 3);
        let y = self.forward(&x, &w, &beta);
        let g = Tensor::normal(y.shape(), 0.0, 1.0, 4);
        Inputs { x, w, beta, g }
    }

    pub fn forward(&self, x: &Tensor<f32>, w: &Tensor<f32>, beta: &Tensor<f32>) -> Tensor<f32> {
        match self.op {
            Op::Conv(p) => x.conv2d(w, None, p).unwrap(),
            Op::ConvT(p) => x.conv_transpose2d(w, None, p).unwrap(),
            Op::BatchNorm => {
                x.batch_norm2d(Some(w), Some(beta), BatchNormMode::Train { eps: 1e-5 })
                    .unwrap()
                    .0
            }
        }
    }

    /// Forward on a tape, then backward of `sum(y * g)` to every input.
    pub fn forward_backward(&self, i: &Inputs) {
        let tape = Tape::new();
        let (x, w, beta) = (tape.leaf(&i.x), tape.leaf(&i.w), tape.leaf(&i.beta));
        let y = self.forward(&x, &w, &beta);
        let loss = y.mul(&i.g).unwrap().sum().unwrap();
        let grads = tape.backward(&loss).unwrap();
        assert!(grads.get(&x).is_some());
    }

    /// FLOP of the forward (2 per multiply-add), as `docs/method.md` section 8 counts them.
    pub fn flops(&self) -> f64 {
        match self.op {
            Op::Conv(p) => conv2d_geometry(&self.x, &self.w, p).unwrap().flops(),
            Op::ConvT(p) => conv_transpose2d_geometry(&self.x, &self.w, p)
                .unwrap()
                .flops(),
            Op::BatchNorm => 0.0,
        }
    }
}
