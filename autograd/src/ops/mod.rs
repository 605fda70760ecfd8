//! Ops: one file per family, each with its forward kernel and its backward; README.md in this
//! folder gives the convention and where each family's tests are.

pub mod broadcast;
pub mod channel_mix;
pub mod conv;
pub mod conv_transpose;
pub mod dropout;
pub mod elementwise;
pub mod local_conv;
pub mod loss;
pub mod matmul;
pub mod norm;
pub mod pool;
pub mod random_walk;
pub mod reduce;
pub mod resize;
pub mod shape;
pub mod softmax;
