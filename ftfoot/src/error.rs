//! The one error type of training, evaluation, prediction and the command line. Each variant
//! says what failed and keeps what caused it as its `source`, so the whole chain can be shown
//! ([`chain`]).

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Data(#[from] crate::data::DataError),
    #[error(transparent)]
    World(#[from] crate::world::WorldError),
    /// A dataset file that could not be read or written.
    #[error(transparent)]
    Format(#[from] crate::formats::FormatError),
    #[error(transparent)]
    Planning(#[from] crate::planning::PlanningError),
    #[error(transparent)]
    Plot(#[from] crate::plotting::PlotError),
    #[error(transparent)]
    Layers(#[from] layers::Error),
    #[error(transparent)]
    Tensor(#[from] autograd::Error),
    /// Ground-truth masks the row-only oracle cannot be fitted on (sizes that disagree).
    #[error("cannot fit the row-only oracle")]
    RowPrior(#[from] crate::eval::row_prior::RowPriorError),
    /// A file or folder that could not be created, read or written.
    #[error("cannot {action} {}", path.display())]
    Io {
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An image (prediction, curve) that could not be written.
    #[error("cannot write the image {}", path.display())]
    Image {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    /// A TOML config file that does not parse as a training config; `hint` may suggest the
    /// key that was meant.
    #[error("{} is not a valid config{hint}", path.display())]
    ConfigFile {
        path: PathBuf,
        hint: String,
        #[source]
        source: Box<toml::de::Error>,
    },
    #[error("cannot write the config as TOML")]
    ConfigToml(#[from] toml::ser::Error),
    #[error("cannot write JSON")]
    Json(#[from] serde_json::Error),
    #[error("bad progress bar template")]
    Progress(#[from] indicatif::style::TemplateError),
    /// A configuration that cannot work.
    #[error("bad config: {0}")]
    Config(String),
    /// A size or width the machine's memory cannot hold, refused before allocating.
    #[error("too large: {0}")]
    TooLarge(String),
    #[error("unknown variant {0:?}: GFL4, GUIDE4 or STANDARD4")]
    UnknownVariant(String),
    #[error("{term} became {value} at epoch {epoch}, step {step}; training stopped, the last good checkpoint is {checkpoint}")]
    NonFinite {
        term: String,
        value: f64,
        epoch: usize,
        step: usize,
        checkpoint: String,
    },
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// For `map_err`: an I/O error while trying to `action` ("write", "read", ...) `path`.
    pub fn io(
        action: &'static str,
        path: impl Into<PathBuf>,
    ) -> impl FnOnce(std::io::Error) -> Error {
        let path = path.into();
        move |source| Error::Io {
            action,
            path,
            source,
        }
    }
}

/// `error: <message>` and a `caused by: <cause>` line for every cause below it. A cause whose
/// text the line above already contains is not repeated (some errors, such as the data
/// side's, put their cause into their own message).
pub fn chain(error: &(dyn std::error::Error + 'static)) -> String {
    let mut text = format!("error: {error}");
    let mut above = error.to_string();
    let mut cause = error.source();
    while let Some(c) = cause {
        let line = c.to_string();
        if !above.contains(&line) {
            text.push_str("\n  caused by: ");
            text.push_str(&line);
        }
        above = line;
        cause = c.source();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chain_shows_every_cause_once() {
        let e = Error::io("read", "cfg.toml")(std::io::Error::other("disk on fire"));
        assert_eq!(
            chain(&e),
            "error: cannot read cfg.toml\n  caused by: disk on fire"
        );
        // The data side's I/O error already names its cause: it is not printed twice.
        let data = crate::data::DataError::io("a.png", std::io::Error::other("gone"));
        let e = Error::from(data);
        assert_eq!(chain(&e), "error: a.png: gone");
    }
}
