//! The reference's preprocessing of a frame: depth from LiDAR, footprints from poses, surface
//! normals (estimated, cached, splatted) and Pillow-exact resizing.

pub mod depth;
pub mod footprint;
pub mod kdtree;
pub mod normal_file;
pub mod normal_image;
pub mod normals;
pub mod resize;
