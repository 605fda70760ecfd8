//! Follow the Footprints.
pub mod eval;
pub mod loss;
