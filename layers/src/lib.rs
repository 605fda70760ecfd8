//! Modules on the autograd tape.
