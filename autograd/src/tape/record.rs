//! How ops record themselves: the node an op's output gets on its inputs' tape, or nothing
//! when no input is tracked on a recording tape.

use super::{NodeRef, Tape};
use crate::{Error, Float, Result, Tensor};

/// Records an op: if some input is tracked on a recording tape, the output gets a node whose
/// backward is `backward`; otherwise `backward` is dropped unused and nothing is recorded.
pub(crate) fn record<T: Float>(
    op: &'static str,
    output: Tensor<T>,
    inputs: &[&Tensor<T>],
    backward: impl FnOnce(Vec<T>, &[bool]) -> Vec<Option<Vec<T>>> + Send + 'static,
) -> Result<Tensor<T>> {
    let Some(tape) = tape_of(op, inputs)? else {
        return Ok(output);
    };
    let mut s = tape.lock();
    if !s.recording {
        return Ok(output);
    }
    let mut ids = Vec::with_capacity(inputs.len());
    for t in inputs {
        ids.push(match &t.node {
            Some(n) if n.generation != s.generation => return Err(Error::StaleTensor { op }),
            Some(n) => Some(n.id),
            None => None,
        });
    }
    let shape = output.shape().to_vec();
    let node = Tape::push(&mut s, &tape, op, ids, Some(Box::new(backward)), shape);
    Ok(output.with_node(Some(node)))
}

/// Whether recording `inputs` would record anything: lets an op skip saving state for backward.
pub(crate) fn needs_grad<T: Float>(inputs: &[&Tensor<T>]) -> bool {
    inputs.iter().any(|t| {
        t.node
            .as_ref()
            .and_then(NodeRef::tape)
            .is_some_and(|tape| tape.is_recording())
    })
}

/// The one tape the tracked inputs share, or an error if they come from several.
fn tape_of<T: Float>(op: &'static str, inputs: &[&Tensor<T>]) -> Result<Option<Tape<T>>> {
    let mut found: Option<Tape<T>> = None;
    for t in inputs {
        if let Some(n) = &t.node {
            let tape = n.tape().ok_or(Error::StaleTensor { op })?;
            match &found {
                Some(f) if !f.same(&tape) => return Err(Error::TapeMismatch { op }),
                Some(_) => {}
                None => found = Some(tape),
            }
        }
    }
    Ok(found)
}
