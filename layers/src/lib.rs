//! Modules on the autograd tape: the vocabulary the FtFoot model is written in.
//!
//! A module owns its parameters ([`Param`]) and buffers and names them as PyTorch's
//! `state_dict` would ([`Module::visit`]); forward takes the tape on which parameters are
//! recorded, so gradients are found by parameter id afterwards. Optimizers ([`optim`]) and
//! safetensors checkpoints ([`checkpoint`]) work on any module through the same visitor.

pub mod activation;
pub mod checkpoint;
pub mod error;
pub mod init;
pub mod module;
pub mod optim;
pub mod sequential;

pub use activation::Relu;
pub use checkpoint::CheckpointMeta;
pub use error::{Error, Result};
pub use init::Init;
pub use module::{child, Buffer, Counter, Entry, Forward, Module, Param, TrainFlag};
pub use sequential::Sequential;
