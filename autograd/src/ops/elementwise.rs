//! Unary elementwise ops, each as a value `f(x)` and a derivative `df(x, y)` with `y = f(x)`.

use crate::kernels::parallel::{map, update_with2};
use crate::tape::{needs_grad, record};
use crate::{Float, Result, Tensor};

impl<T: Float> Tensor<T> {
    /// Records `y = f(x)` with `dL/dx = dL/dy * df(x, y)`.
    fn unary(
        &self,
        op: &'static str,
        f: impl Fn(T) -> T + Sync,
        df: impl Fn(T, T) -> T + Sync + Send + 'static,
    ) -> Result<Tensor<T>> {
        let y = Tensor::from_parts(map(self.data(), f), self.shape().to_vec());
        if !needs_grad(&[self]) {
            return Ok(y);
        }
        let (x_saved, y_saved) = (self.data_arc().clone(), y.data_arc().clone());
        record(op, y, &[self], move |mut g, _| {
            update_with2(&mut g, &x_saved, &y_saved, |g, x, y| g * df(x, y));
            vec![Some(g)]
        })
    }

    pub fn neg(&self) -> Result<Tensor<T>> {
        self.unary("neg", |x| -x, |_, _| -T::ONE)
    }

    pub fn exp(&self) -> Result<Tensor<T>> {
        self.unary("exp", T::exp, |_, y| y)
    }

    /// Natural logarithm.
    pub fn log(&self) -> Result<Tensor<T>> {
        self.unary("log", T::ln, |x, _| T::ONE / x)
    }

    pub fn sqrt(&self) -> Result<Tensor<T>> {
        self.unary("sqrt", T::sqrt, |_, y| T::from_f64(0.5) / y)
    }

    /// `|x|`, with PyTorch's subgradient 0 at 0.
    pub fn abs(&self) -> Result<Tensor<T>> {
        self.unary("abs", T::abs, |x, _| sign(x))
    }

    /// `x^p` for a constant exponent.
    pub fn powf(&self, p: f64) -> Result<Tensor<T>> {
        let pt = T::from_f64(p);
        let pm1 = T::from_f64(p - 1.0);
        self.unary("powf", move |x| x.powf(pt), move |x, _| pt * x.powf(pm1))
    }

    /// `max(x, 0)`, with gradient 0 at 0 as PyTorch.
    pub fn relu(&self) -> Result<Tensor<T>> {
        self.unary(
            "relu",
            |x| if x > T::ZERO { x } else { T::ZERO },
            |x, _| if x > T::ZERO { T::ONE } else { T::ZERO },
        )
    }

    pub fn sigmoid(&self) -> Result<Tensor<T>> {
        self.unary("sigmoid", sigmoid, |_, y| y * (T::ONE - y))
    }

    pub fn tanh(&self) -> Result<Tensor<T>> {
        self.unary("tanh", T::tanh, |_, y| T::ONE - y * y)
    }

    /// `min(max(x, low), high)`; the gradient passes where `low <= x <= high`, as PyTorch.
    pub fn clamp(&self, low: f64, high: f64) -> Result<Tensor<T>> {
        let (lo, hi) = (T::from_f64(low), T::from_f64(high));
        self.unary(
            "clamp",
            move |x| x.max(lo).min(hi),
            move |x, _| if x >= lo && x <= hi { T::ONE } else { T::ZERO },
        )
    }

    pub fn add_scalar(&self, c: f64) -> Result<Tensor<T>> {
        let c = T::from_f64(c);
        self.unary("add_scalar", move |x| x + c, |_, _| T::ONE)
    }

    pub fn mul_scalar(&self, c: f64) -> Result<Tensor<T>> {
        let c = T::from_f64(c);
        self.unary("mul_scalar", move |x| x * c, move |_, _| c)
    }

    /// `c - x`.
    pub fn rsub_scalar(&self, c: f64) -> Result<Tensor<T>> {
        let c = T::from_f64(c);
        self.unary("rsub_scalar", move |x| c - x, |_, _| -T::ONE)
    }

    /// `c / x`.
    pub fn rdiv_scalar(&self, c: f64) -> Result<Tensor<T>> {
        let c = T::from_f64(c);
        self.unary("rdiv_scalar", move |x| c / x, move |x, y| -y / x)
    }
}

fn sign<T: Float>(x: T) -> T {
    if x > T::ZERO {
        T::ONE
    } else if x < T::ZERO {
        -T::ONE
    } else {
        T::ZERO
    }
}

/// The logistic function, written to stay finite for large |x|.
pub(crate) fn sigmoid<T: Float>(x: T) -> T {
    // exp(-|x|) never overflows; one exponential and a select, so the loop vectorises.
    let e = (-x.abs()).exp();
    let s = T::ONE / (T::ONE + e);
    if x >= T::ZERO {
        s
    } else {
        e * s
    }
}
