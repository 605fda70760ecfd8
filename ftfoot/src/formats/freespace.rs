//! The values of an ORFD ground-truth image (`gt_image/<ts>_fillcolor.png`, L8). The reference
//! counts a pixel traversable only where it is exactly [`TRAVERSABLE`]; the procedural world
//! also marks sky and rays that leave the map as [`UNREACHABLE`], so that scores can be taken
//! over the ground alone.

/// Ground the platform can stand on.
pub const TRAVERSABLE: u8 = 255;
/// Ground it cannot (obstacles, water, steep or rough ground).
pub const BLOCKED: u8 = 0;
/// No ground: sky, or a ray that leaves the map.
pub const UNREACHABLE: u8 = 128;
