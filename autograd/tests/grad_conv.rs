//! conv2d and conv_transpose2d: f64 gradchecks over proptest-generated configurations, equality
//! with naive loop references, the adjoint identity between the two, and the typed errors.

use autograd::ops::conv::conv_out_len;
use autograd::{gradcheck, Conv2dParams, ConvTranspose2dParams, Error, GradcheckOptions, Tensor};
use proptest::prelude::*;

/// A conv configuration: sizes per group so that any group count divides the channels.
#[derive(Clone, Debug)]
struct Case {
    batch: usize,
    groups: usize,
    cin_g: usize,
    cout_g: usize,
    hw: (usize, usize),
    kernel: (usize, usize),
    stride: (usize, usize),
    padding: (usize, usize),
    dilation: (usize, usize),
    bias: bool,
}

impl Case {
    fn params(&self) -> Conv2dParams {
        Conv2dParams {
            stride: self.stride,
            padding: self.padding,
            dilation: self.dilation,
            groups: self.groups,
        }
    }

    fn out_hw(&self) -> Option<(usize, usize)> {
        let h = conv_out_len(
            self.hw.0,
            self.kernel.0,
            self.stride.0,
            self.padding.0,
            self.dilation.0,
        )?;
        let w = conv_out_len(
            self.hw.1,
            self.kernel.1,
            self.stride.1,
            self.padding.1,
            self.dilation.1,
        )?;
        Some((h, w))
    }

    fn x_shape(&self) -> [usize; 4] {
        [self.batch, self.cin_g * self.groups, self.hw.0, self.hw.1]
    }

    fn w_shape(&self) -> [usize; 4] {
        [
            self.cout_g * self.groups,
            self.cin_g,
            self.kernel.0,
            self.kernel.1,
        ]
    }
}

fn case() -> impl Strategy<Value = Case> {
    (
        (
            1usize..=3,
            1usize..=3,
            1usize..=2,
            1usize..=2,
            any::<bool>(),
        ),
        ((1usize..=7, 1usize..=7), (1usize..=3, 1usize..=3)),
        (
            (1usize..=3, 1usize..=3),
            (0usize..=2, 0usize..=2),
            (1usize..=2, 1usize..=2),
        ),
    )
        .prop_map(
            |((batch, groups, cin_g, cout_g, bias), (hw, kernel), (stride, padding, dilation))| {
                Case {
                    batch,
                    groups,
                    cin_g,
                    cout_g,
                    hw,
                    kernel,
                    stride,
                    padding,
                    dilation,
                    bias,
                }
            },
        )
        .prop_filter("the kernel must fit the padded input", |c| {
            c.out_hw().is_some()
        })
}

fn t(shape: &[usize], seed: u64) -> Tensor<f64> {
    Tensor::uniform(shape, -1.0, 1.0, seed)
}

/// Conv2d by its definition: seven nested loops (batch, out channel, out row, out column, in
/// channel of the group, kernel row, kernel column).
fn naive_conv2d(x: &Tensor<f64>, w: &Tensor<f64>, b: Option<&Tensor<f64>>, c: &Case) -> Vec<f64> {
    let [nb, cin, h, wd] = c.x_shape();
    let [cout, cin_g, kh, kw] = c.w_shape();
    let (ho, wo) = c.out_hw().unwrap();
    let (xd, wdt) = (x.data(), w.data());
    let mut y = vec![0.0; nb * cout * ho * wo];
    for bi in 0..nb {
        for co in 0..cout {
            let grp = co / c.cout_g;
            for oh in 0..ho {
                for ow in 0..wo {
                    let mut acc = b.map_or(0.0, |b| b.data()[co]);
                    for ci in 0..cin_g {
                        for ki in 0..kh {
                            for kj in 0..kw {
                                let ih = (oh * c.stride.0 + ki * c.dilation.0) as isize
                                    - c.padding.0 as isize;
                                let iw = (ow * c.stride.1 + kj * c.dilation.1) as isize
                                    - c.padding.1 as isize;
                                if ih < 0 || iw < 0 || ih as usize >= h || iw as usize >= wd {
                                    continue;
                                }
                                let xi = ((bi * cin + grp * cin_g + ci) * h + ih as usize) * wd
                                    + iw as usize;
                                let wi = ((co * cin_g + ci) * kh + ki) * kw + kj;
                                acc += xd[xi] * wdt[wi];
                            }
                        }
                    }
                    y[((bi * cout + co) * ho + oh) * wo + ow] = acc;
                }
            }
        }
    }
    y
}

/// The transposed-conv parameters that map the conv's output back to exactly its input shape.
fn adjoint_params(c: &Case) -> ConvTranspose2dParams {
    let (ho, wo) = c.out_hw().unwrap();
    let op = |len: usize, out: usize, k: usize, s: usize, p: usize, d: usize| {
        len + 2 * p - d * (k - 1) - 1 - (out - 1) * s
    };
    ConvTranspose2dParams {
        stride: c.stride,
        padding: c.padding,
        output_padding: (
            op(
                c.hw.0,
                ho,
                c.kernel.0,
                c.stride.0,
                c.padding.0,
                c.dilation.0,
            ),
            op(
                c.hw.1,
                wo,
                c.kernel.1,
                c.stride.1,
                c.padding.1,
                c.dilation.1,
            ),
        ),
        dilation: c.dilation,
        groups: c.groups,
    }
}

fn check(f: impl Fn(&[Tensor<f64>]) -> autograd::Result<Tensor<f64>>, xs: &[Tensor<f64>]) {
    gradcheck(f, xs, GradcheckOptions::default())
        .unwrap()
        .check(1e-6)
        .unwrap();
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    #[test]
    fn conv2d_equals_the_naive_loops_and_its_gradients_are_exact(c in case(), seed in 0u64..1000) {
        let (x, w, b) = (t(&c.x_shape(), seed), t(&c.w_shape(), seed + 1), t(&[c.cout_g * c.groups], seed + 2));
        let bias = c.bias.then_some(&b);
        let y = x.conv2d(&w, bias, c.params()).unwrap();
        let (ho, wo) = c.out_hw().unwrap();
        prop_assert_eq!(y.shape(), &[c.batch, c.cout_g * c.groups, ho, wo]);
        let reference = naive_conv2d(&x, &w, bias, &c);
        let err = y.data().iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        prop_assert!(err < 1e-12, "max error {err} against the naive conv");
        let p = c.params();
        if c.bias {
            check(|v| v[0].conv2d(&v[1], Some(&v[2]), p), &[x, w, b]);
        } else {
            check(|v| v[0].conv2d(&v[1], None, p), &[x, w]);
        }
    }

    #[test]
    fn conv_transpose2d_is_the_adjoint_of_conv2d_and_its_gradients_are_exact(c in case(), seed in 0u64..1000) {
        let (ho, wo) = c.out_hw().unwrap();
        let cout = c.cout_g * c.groups;
        let (x, w) = (t(&c.x_shape(), seed), t(&c.w_shape(), seed + 1));
        let y = t(&[c.batch, cout, ho, wo], seed + 2);
        let tp = adjoint_params(&c);
        let back = y.conv_transpose2d(&w, None, tp).unwrap();
        prop_assert_eq!(back.shape(), x.shape());
        // <conv2d(x, w), y> = <x, conv_transpose2d(y, w)>
        let lhs: f64 = x.conv2d(&w, None, c.params()).unwrap().data().iter().zip(y.data()).map(|(a, b)| a * b).sum();
        let rhs: f64 = x.data().iter().zip(back.data()).map(|(a, b)| a * b).sum();
        prop_assert!((lhs - rhs).abs() < 1e-10 * (1.0 + lhs.abs()), "{lhs} vs {rhs}");
        let b = t(&[c.cin_g * c.groups], seed + 3);
        if c.bias {
            check(|v| v[0].conv_transpose2d(&v[1], Some(&v[2]), tp), &[y, w, b]);
        } else {
            check(|v| v[0].conv_transpose2d(&v[1], None, tp), &[y, w]);
        }
    }
}

#[test]
fn large_images_use_several_bands_and_still_match_the_naive_loops() {
    // Big enough for the kernels to cut the image into many row bands and chunks.
    let c = Case {
        batch: 2,
        groups: 2,
        cin_g: 3,
        cout_g: 4,
        hw: (61, 47),
        kernel: (3, 5),
        stride: (2, 1),
        padding: (1, 2),
        dilation: (1, 2),
        bias: true,
    };
    let (x, w, b) = (t(&c.x_shape(), 1), t(&c.w_shape(), 2), t(&[8], 3));
    let y = x.conv2d(&w, Some(&b), c.params()).unwrap();
    let reference = naive_conv2d(&x, &w, Some(&b), &c);
    assert!(y
        .data()
        .iter()
        .zip(&reference)
        .all(|(a, b)| (a - b).abs() < 1e-12));
    // Adjoint identity at this size exercises the two-phase col2im.
    let (ho, wo) = c.out_hw().unwrap();
    let g = t(&[2, 8, ho, wo], 4);
    let back = g.conv_transpose2d(&w, None, adjoint_params(&c)).unwrap();
    let lhs: f64 = x
        .conv2d(&w, None, c.params())
        .unwrap()
        .data()
        .iter()
        .zip(g.data())
        .map(|(a, b)| a * b)
        .sum();
    let rhs: f64 = x.data().iter().zip(back.data()).map(|(a, b)| a * b).sum();
    assert!(
        (lhs - rhs).abs() < 1e-9 * (1.0 + lhs.abs()),
        "{lhs} vs {rhs}"
    );
}

#[test]
fn impossible_configurations_are_typed_errors() {
    let x = Tensor::<f32>::zeros(&[1, 4, 5, 5]);
    let w = Tensor::<f32>::zeros(&[8, 4, 7, 7]);
    let err = x.conv2d(&w, None, Conv2dParams::default()).unwrap_err();
    assert!(
        matches!(err, Error::InvalidArgument { op: "conv2d", .. }),
        "{err}"
    );
    assert!(err.to_string().contains("kernel (7, 7)"), "{err}");
    let p = Conv2dParams {
        padding: (1, 1),
        ..Default::default()
    };
    assert!(x.conv2d(&w, None, p).is_ok());
    let grouped = Conv2dParams {
        groups: 3,
        ..Default::default()
    };
    let err = x
        .conv2d(&Tensor::zeros(&[6, 1, 3, 3]), None, grouped)
        .unwrap_err();
    assert!(err.to_string().contains("groups 3"), "{err}");
    let wrong_cin = x.conv2d(&Tensor::zeros(&[8, 3, 3, 3]), None, Conv2dParams::default());
    assert!(matches!(wrong_cin, Err(Error::ShapeMismatch { .. })));
    let wrong_bias = x.conv2d(
        &Tensor::zeros(&[8, 4, 3, 3]),
        Some(&Tensor::zeros(&[7])),
        Conv2dParams::default(),
    );
    assert!(matches!(wrong_bias, Err(Error::ShapeMismatch { .. })));
    let zero_stride = Conv2dParams {
        stride: (0, 1),
        ..Default::default()
    };
    assert!(x
        .conv2d(&Tensor::zeros(&[8, 4, 3, 3]), None, zero_stride)
        .is_err());
    let tp = ConvTranspose2dParams {
        stride: (2, 2),
        output_padding: (2, 0),
        ..Default::default()
    };
    let err = x
        .conv_transpose2d(&Tensor::zeros(&[4, 2, 3, 3]), None, tp)
        .unwrap_err();
    assert!(err.to_string().contains("output_padding"), "{err}");
}

#[test]
fn conv_transpose2d_output_size_follows_pytorch() {
    // The model's upsampling: kernel 3, stride 2, padding 1, output_padding 1 doubles the size.
    let x = Tensor::<f32>::ones(&[1, 4, 45, 80]);
    let w = Tensor::<f32>::ones(&[4, 2, 3, 3]);
    let p = ConvTranspose2dParams {
        stride: (2, 2),
        padding: (1, 1),
        output_padding: (1, 1),
        ..Default::default()
    };
    assert_eq!(
        x.conv_transpose2d(&w, None, p).unwrap().shape(),
        &[1, 2, 90, 160]
    );
    // Kernel 4, stride 2, padding 1 doubles it too.
    let w4 = Tensor::<f32>::ones(&[4, 2, 4, 4]);
    let p4 = ConvTranspose2dParams {
        stride: (2, 2),
        padding: (1, 1),
        ..Default::default()
    };
    assert_eq!(
        x.conv_transpose2d(&w4, None, p4).unwrap().shape(),
        &[1, 2, 90, 160]
    );
}
