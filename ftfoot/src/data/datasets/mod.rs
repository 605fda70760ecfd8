//! The two dataset layouts as the reference reads them, their scan report and the `-custom`
//! cache of preprocessed files.

pub mod cache;
pub mod orfd;
pub mod rellis;
mod rellis_files;
pub mod report;
