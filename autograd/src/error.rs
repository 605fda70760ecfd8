//! The one error type of the crate: every fallible operation names the op and the values involved.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Two operands whose shapes do not fit together.
    #[error("{op}: shapes {lhs:?} and {rhs:?} do not match")]
    ShapeMismatch {
        op: &'static str,
        lhs: Vec<usize>,
        rhs: Vec<usize>,
    },
    /// A buffer whose length does not equal the product of the shape.
    #[error("{op}: {len} elements cannot have shape {shape:?}")]
    ElementCount {
        op: &'static str,
        len: usize,
        shape: Vec<usize>,
    },
    /// An operand of the wrong rank (an image op given something that is not NCHW, padding
    /// pairs for another rank).
    #[error("{op}: expected a tensor of rank {expected}, got shape {shape:?}")]
    RankMismatch {
        op: &'static str,
        expected: usize,
        shape: Vec<usize>,
    },
    /// An operand whose shape the op cannot take, for the reason in `expected` (an empty axis
    /// where it needs values, more than one value...).
    #[error("{op}: expected {expected}, got shape {shape:?}")]
    InvalidShape {
        op: &'static str,
        expected: &'static str,
        shape: Vec<usize>,
    },
    /// An axis the operand does not have (negative axes count from the end).
    #[error("{op}: axis {axis} is out of range for a tensor of rank {rank}")]
    AxisOutOfRange {
        op: &'static str,
        axis: isize,
        rank: usize,
    },
    /// A list of axes that does not fit the operand (an axis twice, not a permutation).
    #[error("{op}: axes {axes:?} of a tensor of rank {rank}: expected {expected}")]
    InvalidAxes {
        op: &'static str,
        axes: Vec<isize>,
        rank: usize,
        expected: &'static str,
    },
    /// A range along an axis that reaches past its end.
    #[error("{op}: range {start}..{end} is outside axis {axis} of shape {shape:?}")]
    RangeOutOfAxis {
        op: &'static str,
        axis: usize,
        start: usize,
        end: usize,
        shape: Vec<usize>,
    },
    /// An argument that is out of range or inconsistent where no shape rule above fits (a
    /// kernel size, a stride, a probability...).
    #[error("{op}: {message}")]
    InvalidArgument { op: &'static str, message: String },
    /// Tensors recorded on different tapes were combined.
    #[error("{op}: operands come from different tapes")]
    TapeMismatch { op: &'static str },
    /// A tensor recorded before `Tape::clear` was used afterwards.
    #[error("{op}: the tensor was recorded before the tape was cleared")]
    StaleTensor { op: &'static str },
    /// `backward` was called twice through the same recorded op.
    #[error("backward: the graph through `{op}` was already consumed by an earlier backward")]
    GraphConsumed { op: &'static str },
    /// `backward` from something that is not a scalar or not on the tape.
    #[error("backward: {message}")]
    Backward { message: String },
    /// A file that cannot be read or written as asked.
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub(crate) fn invalid(op: &'static str, message: impl Into<String>) -> Self {
        Error::InvalidArgument {
            op,
            message: message.into(),
        }
    }
}
