//! How kernels run on this CPU: which instruction sets they may use (`FOOTPRINTS_MAX_ISA`), the
//! AVX-512 copies of hot loops, the vector state after a GEMM, flush-to-zero for denormals, and
//! the recycling allocator binaries can opt into.

pub(crate) mod alloc;
pub(crate) mod denormals;
pub(crate) mod isa;
pub(crate) mod simd_state;
pub(crate) mod wide;
