//! Follow the Footprints: the FtFoot model, its losses, data, training, evaluation and planning.

pub mod cli;
pub mod data;
pub mod error;
pub mod eval;
pub mod experiments;
pub mod formats;
pub mod loss;
pub mod model;
pub mod planning;
pub mod plotting;
pub mod train;
pub mod world;

pub use error::{Error, Result};
