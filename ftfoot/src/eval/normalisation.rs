//! Which batch-norm statistics normalise a frame at inference: each frame's own (train mode
//! with dropout off, as training with batch 1 normalises every frame) or the running averages
//! (the reference's `model.eval()`). A frame normalised by its own statistics also updates
//! the running ones, so they are saved first and put back when the [`Normalisation`] is
//! dropped, on every path out, errors included; the model is then back in training mode.

use autograd::Tensor;
use layers::{Buffer, Entry, Module};

use crate::error::Result;
use crate::model::FtFoot;

pub struct Normalisation<'a> {
    model: &'a FtFoot<f32>,
    saved: Vec<(&'a Buffer<f32>, Tensor<f32>)>,
}

impl<'a> Normalisation<'a> {
    /// Saves the model's running statistics; the model starts with them (evaluation mode).
    pub fn new(model: &'a FtFoot<f32>) -> Self {
        let saved = model
            .state_entries()
            .into_iter()
            .filter_map(|(_, e)| match e {
                Entry::Buffer(b) => Some((b, b.value())),
                _ => None,
            })
            .collect();
        model.eval();
        Normalisation { model, saved }
    }

    /// Normalises the next forwards by each frame's own statistics (`true`) or by the running
    /// ones (`false`), which are first put back as saved.
    pub fn by_frame(&self, by_frame: bool) -> Result<()> {
        if by_frame {
            self.model.train();
            Module::<f32>::eval(self.model.dropout());
            return Ok(());
        }
        for (buffer, value) in &self.saved {
            buffer.set(value.clone())?;
        }
        self.model.eval();
        Ok(())
    }
}

impl Drop for Normalisation<'_> {
    fn drop(&mut self) {
        for (buffer, value) in &self.saved {
            // Same buffers, same shapes: setting them back cannot fail.
            let _ = buffer.set(value.clone());
        }
        self.model.train();
    }
}
