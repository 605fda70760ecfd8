//! Follow the Footprints: the FtFoot model, its losses, data, training, evaluation and planning.

pub mod data;
pub mod eval;
pub mod loss;
pub mod world;
