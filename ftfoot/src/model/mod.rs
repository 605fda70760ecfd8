//! The FtFoot network: extraction encoder-decoder and surface-normal head, fusion network with
//! guide filter layers, footprint supervision module (random walk) and head.
//!
//! For a (B, 4, H, W) RGB-D input (any size of at least [`MIN_SIDE`] on each side; the decoder
//! crops handle odd sizes) the outputs are `feat` (B, 16 bc, h, w), `sn` (B, 3, 2 ceil(H/2), 2 ceil(W/2)) and
//! `trav` (B, 2, h, w) with h = 2 ceil(H/16), w = 2 ceil(W/16): 46 x 80 for 360 x 640.

pub mod config;
pub mod extraction;
pub mod fsm;
pub mod fusion;
pub mod fusion_kind;
pub mod memory;

use autograd::{Float, Tape, Tensor};
use layers::{Entry, Init, Module};

pub use config::{ModelConfig, Variant};
pub use fusion_kind::FusionKind;

use extraction::Extraction;
use fsm::Fsm;
use fusion::FusionNet;

/// The smallest input height and width: at 32 the deepest level is 1 x 1, and a batch norm
/// normalising one frame by its own statistics needs more than one value per channel.
pub const MIN_SIDE: usize = 33;

/// Everything one forward produces.
pub struct Output<T: Float> {
    /// The random-walk feature the self-supervised loss compares.
    pub feat: Tensor<T>,
    /// Unit surface normals.
    pub sn: Tensor<T>,
    /// Two logits per output pixel; channel 1 = traversable.
    pub trav: Tensor<T>,
    /// Each fusion layer's confidence map, where it has one (GFL4).
    pub confidences: Vec<Option<Tensor<T>>>,
}

pub struct FtFoot<T: Float> {
    pub config: ModelConfig,
    extraction: Extraction<T>,
    fusion: FusionNet<T>,
    fsm: Fsm<T>,
}

impl<T: Float> FtFoot<T> {
    pub fn new(config: ModelConfig) -> layers::Result<Self> {
        let bc = config.base_channels;
        if bc == 0 {
            return Err(layers::Error::config(
                "FtFoot",
                "base_channels must be positive",
            ));
        }
        let bn = config.batch_norm();
        let mut init = Init::new(config.seed);
        let extraction = Extraction::new(bc, bn, &mut init)?;
        let fusion = FusionNet::new(bc, config.variant.fusion(), bn, &mut init)?;
        let fsm = Fsm::new(
            16 * bc,
            config.projection_free_walk,
            config.random_walk,
            config.dropout,
            config.seed ^ 0xd20f,
            bn,
            &mut init,
        )?;
        Ok(FtFoot {
            config,
            extraction,
            fusion,
            fsm,
        })
    }

    /// One forward pass; parameters are recorded on `tape` (use `tape.no_grad()` for none).
    pub fn forward(&self, tape: &Tape<T>, rgbd: &Tensor<T>) -> layers::Result<Output<T>> {
        let s = rgbd.shape();
        if rgbd.rank() != 4 || s[1] != 4 || s[2] < MIN_SIDE || s[3] < MIN_SIDE {
            return Err(layers::Error::config(
                "FtFoot",
                format!("input {s:?} is not (B, 4, H, W) with H, W >= {MIN_SIDE}"),
            ));
        }
        let e = self.extraction.forward(tape, rgbd)?;
        let f = self
            .fusion
            .forward(tape, &e.normals, &e.decoder, &e.deepest)?;
        let (feat, trav) = self.fsm.forward(tape, &f.feature)?;
        Ok(Output {
            feat,
            sn: e.normals,
            trav,
            confidences: f.confidences,
        })
    }

    /// The head's dropout (its call counter is part of a run's state for exact resumes).
    pub fn dropout(&self) -> &layers::Dropout2d {
        self.fsm.dropout()
    }
}

impl<T: Float> Module<T> for FtFoot<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        self.extraction.visit(prefix, f);
        self.fusion.visit(prefix, f);
        self.fsm.visit(prefix, f);
    }
}

/// `x` cut to the height and width of `like` (the first rows and columns are kept).
pub(crate) fn crop_like<T: Float>(x: &Tensor<T>, like: &Tensor<T>) -> autograd::Result<Tensor<T>> {
    let (h, w) = (like.shape()[2], like.shape()[3]);
    let x = if x.shape()[2] > h {
        x.narrow(2, 0, h)?
    } else {
        x.clone()
    };
    if x.shape()[3] > w {
        x.narrow(3, 0, w)
    } else {
        Ok(x)
    }
}
