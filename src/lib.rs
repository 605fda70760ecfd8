pub use autograd;
pub use ftfoot;
pub use layers;
