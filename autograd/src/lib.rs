//! `autograd`: dense CPU tensors, a reverse-mode tape and fast kernels.
//!
//! Module map, in layers that import only the layers above them:
//! - `maths` (crate-private): the vectorisable f32 `exp`, `ln`, `powf`, `tanh` behind `Float`;
//!   `cpu` (crate-private, but for `RecyclingAlloc`): AVX-512 dispatch, the vector state after
//!   a GEMM, flush-to-zero, the recycling allocator;
//! - `error`, `float` (the element types and their GEMM), `shape` (shape rules);
//! - `kernels` (crate-private): slice functions shared by ops (parallel fills, the GEMM
//!   threshold, the tiled transpose, the row max, softmax exponentials);
//! - `tensor` and `tape` (recording, backward, gradients), then `npy` and `gradcheck`;
//! - `ops`: one file per op family, forward kernel and backward, as methods on `Tensor`.
//!
//! ```
//! use autograd::{Tape, Tensor};
//! let tape = Tape::<f64>::new();
//! let x = tape.leaf(&Tensor::from_vec(vec![1.0, 2.0, 3.0], &[3]).unwrap());
//! let y = x.mul(&x).unwrap().sum().unwrap(); // y = sum(x^2)
//! let grads = tape.backward(&y).unwrap();
//! assert_eq!(grads.get(&x).unwrap().data(), &[2.0, 4.0, 6.0]);
//! ```

mod cpu;
pub mod error;
pub mod float;
pub mod gradcheck;
mod kernels;
mod maths;
pub mod npy;
pub mod ops;
pub mod shape;
pub mod tape;
pub mod tensor;

pub use cpu::alloc::RecyclingAlloc;
pub use error::{Error, Result};
pub use float::Float;
pub use gradcheck::{gradcheck, GradcheckOptions, GradcheckReport};
pub use ops::conv::Conv2dParams;
pub use ops::conv_transpose::ConvTranspose2dParams;
pub use ops::loss::{BceOptions, CrossEntropyOptions, Reduction};
pub use ops::norm::{update_running_stats, BatchNormMode, BatchStats};
pub use ops::random_walk::{random_walk, RandomWalkMode};
pub use tape::{Gradients, NoGradGuard, ParamId, Tape};
pub use tensor::Tensor;
