//! Errors of the core crate. Scene errors always carry `file:line:col`.

use std::fmt;
use std::path::PathBuf;
use std::sync::Arc;

/// A position in a scene file, 1-based line and column.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Loc {
    pub file: Arc<PathBuf>,
    pub line: u32,
    pub col: u32,
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file.display(), self.line, self.col)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Something wrong at a known place in a scene file.
    #[error("{loc}: {msg}")]
    Scene { loc: Loc, msg: String },
    /// A file that could not be read or decoded (mesh, texture, include).
    #[error("{}: {msg}", path.display())]
    File { path: PathBuf, msg: String },
    /// Invalid render parameters (command line or job).
    #[error("{0}")]
    Params(String),
}

impl Error {
    pub fn at(loc: &Loc, msg: impl Into<String>) -> Self {
        Error::Scene { loc: loc.clone(), msg: msg.into() }
    }
    pub fn file(path: impl Into<PathBuf>, msg: impl fmt::Display) -> Self {
        Error::File { path: path.into(), msg: msg.to_string() }
    }
    /// Attach a location to a file error raised while loading an asset the scene names.
    pub fn within(self, loc: &Loc) -> Self {
        match self {
            Error::File { path, msg } => Error::at(loc, format!("{}: {msg}", path.display())),
            other => other,
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;
