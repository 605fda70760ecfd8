//! Follow the Footprints.
