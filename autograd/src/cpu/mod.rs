//! How kernels run on this CPU: the AVX-512 copies of hot loops, the vector state after a
//! GEMM, flush-to-zero for denormals, and the recycling allocator binaries can opt into.

pub(crate) mod alloc;
pub(crate) mod denormals;
pub(crate) mod simd_state;
pub(crate) mod wide;
