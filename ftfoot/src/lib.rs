//! Follow the Footprints.
pub mod world;
