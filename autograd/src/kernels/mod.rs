//! Plain slice functions below the ops, shared by several of them: the parallel loops that
//! fill output buffers, the initialisation of uninitialised slices, the tiled transpose (with
//! its AVX block), the row max and the exponentials of a softmax row.

pub(crate) mod max;
pub(crate) mod parallel;
pub(crate) mod softmax_exp;
pub(crate) mod transpose;
pub(crate) mod transpose_block;
pub(crate) mod uninit;
