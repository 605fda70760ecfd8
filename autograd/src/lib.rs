//! Tensors and tape.
