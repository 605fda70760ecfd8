//! Follow the Footprints.

pub mod data;
