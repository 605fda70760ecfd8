//! Modules on the autograd tape: the vocabulary the FtFoot model is written in.
//!
//! A module owns its parameters ([`Param`]) and buffers and names them as PyTorch's
//! `state_dict` would ([`Module::visit`]); forward takes the tape on which parameters are
//! recorded, so gradients are found by parameter id afterwards. Optimizers ([`optim`]) and
//! safetensors checkpoints ([`checkpoint`]) work on any module through the same visitor.
//!
//! Every module is generic over the element type: f32 for training, f64 for exact gradient
//! checks of whole models.
//!
//! ```
//! use autograd::{Tape, Tensor};
//! use layers::optim::{Optimizer, Rule};
//! use layers::{BasicBlock, BnConfig, Forward, Init, Module};
//!
//! let block = BasicBlock::<f32>::new(3, 8, 2, true, BnConfig::reference(), &mut Init::new(0))?;
//! assert_eq!(block.named_parameters()[0].0, "conv1.weight");
//! let mut opt = Optimizer::no_decay_for_1d(Rule::adamw(), &block, 1e-3, 0.05)?;
//! let tape = Tape::new();
//! let x = Tensor::uniform(&[1, 3, 16, 16], 0.0, 1.0, 1);
//! let loss = block.forward(&tape, &x)?.mean()?;
//! let grads = tape.backward(&loss)?;
//! opt.step(&block, &grads)?;
//! # Ok::<(), layers::Error>(())
//! ```

pub mod activation;
pub mod basic;
pub mod batch_norm;
pub mod checkpoint;
pub mod conv;
pub mod dropout;
pub mod error;
pub mod fusion;
pub mod guide_filter;
pub mod init;
pub mod linear;
pub mod module;
pub mod optim;
pub mod random_walk;
pub mod resnet;
pub mod sequential;
pub mod standard_fusion;

pub use activation::Relu;
pub use basic::{Basic2d, Basic2dLocal, Basic2dTrans};
pub use batch_norm::{BatchNorm2d, BnConfig, BnFlavor};
pub use checkpoint::CheckpointMeta;
pub use conv::{Conv2d, ConvTranspose2d};
pub use dropout::Dropout2d;
pub use error::{Error, Result};
pub use fusion::{Fused, Fusion};
pub use guide_filter::GuideFilterLayer;
pub use init::Init;
pub use linear::Linear;
pub use module::{child, Buffer, Counter, Entry, Forward, Module, Param, TrainFlag};
pub use random_walk::RandomWalk;
pub use resnet::{BasicBlock, Layer};
pub use sequential::Sequential;
pub use standard_fusion::StandardFusion;
