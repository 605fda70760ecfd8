//! Trains a two-layer perceptron on a synthetic regression task with the tape and plain SGD,
//! printing a falling loss: the smallest end-to-end use of `autograd`.
//!
//! Run: `cargo run --release --example train_mlp`

use autograd::{ParamId, Tape, Tensor};

fn main() -> autograd::Result<()> {
    let (n, d, h) = (256, 8, 32);
    // Target: y = sin(x . a) + 0.5 * x_0^2, a smooth function an MLP can fit.
    let x = Tensor::<f32>::uniform(&[n, d], -1.0, 1.0, 1);
    let a = Tensor::<f32>::uniform(&[d, 1], -1.0, 1.0, 2);
    let proj = x.matmul(&a)?;
    let y: Vec<f32> = proj
        .data()
        .iter()
        .zip(x.data().chunks(d))
        .map(|(p, row)| p.sin() + 0.5 * row[0] * row[0])
        .collect();
    let y = Tensor::from_vec(y, &[n, 1])?;

    let scale1 = (2.0 / d as f64).sqrt();
    let scale2 = (1.0 / h as f64).sqrt();
    let mut params = [
        (
            ParamId::fresh(),
            Tensor::<f32>::normal(&[d, h], 0.0, scale1, 3),
        ),
        (ParamId::fresh(), Tensor::<f32>::zeros(&[1, h])),
        (
            ParamId::fresh(),
            Tensor::<f32>::normal(&[h, 1], 0.0, scale2, 4),
        ),
        (ParamId::fresh(), Tensor::<f32>::zeros(&[1, 1])),
    ];
    let lr = 0.1f32;
    let tape = Tape::<f32>::new();
    for step in 0..=400 {
        tape.clear();
        let p: Vec<Tensor<f32>> = params.iter().map(|(id, v)| tape.param(*id, v)).collect();
        let hidden = x.matmul(&p[0])?.add(&p[1])?.tanh()?;
        let pred = hidden.matmul(&p[2])?.add(&p[3])?;
        let diff = pred.sub(&y)?;
        let loss = diff.mul(&diff)?.mean()?;
        let grads = tape.backward(&loss)?;
        for (id, value) in params.iter_mut() {
            let g = grads.param(*id).expect("every parameter reaches the loss");
            let updated: Vec<f32> = value
                .data()
                .iter()
                .zip(g.data())
                .map(|(v, g)| v - lr * g)
                .collect();
            *value = Tensor::from_vec(updated, value.shape())?;
        }
        if step % 50 == 0 {
            println!("step {step:4}  mse {:.5}", loss.item()?);
        }
    }
    Ok(())
}
