//! Writers: the RELLIS-3D and ORFD layouts (through `crate::formats`), the world's extras.

pub mod extras;
pub mod orfd_layout;
pub mod rellis_layout;
