//! Follow the Footprints.
pub mod eval;
