//! The f32 element functions behind `Float` (branch-free polynomials the compiler vectorises,
//! where libm's are opaque scalar calls); f64 keeps libm's.

pub(crate) mod expf;
pub(crate) mod lnf;
pub(crate) mod powf;
pub(crate) mod tanhf;
