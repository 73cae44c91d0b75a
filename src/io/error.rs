//! Errors of the readers and writers: every message names the file, the field and, where it
//! applies, the frame.

use std::path::PathBuf;

/// An error reading, validating or writing scene data.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The file could not be opened, read or written.
    #[error("cannot access `{path}`: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a valid instance of its format.
    #[error("`{path}`: cannot parse {format}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The format expected (`npy`, `BVH`, `OBJ`, …).
        format: &'static str,
        /// What went wrong.
        message: String,
    },
    /// The file parsed but its content is invalid.
    #[error("`{path}`: field `{field}`{}: {message}", frame.map(|f| format!(", frame {f}")).unwrap_or_default())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field (array name, manifest key path, mesh part).
        field: String,
        /// The frame, where the problem is in one frame.
        frame: Option<usize>,
        /// What is wrong, with a hint where there is one.
        message: String,
    },
}

impl DataError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        DataError::Io {
            path: path.into(),
            source,
        }
    }

    /// A parse error on `path`.
    pub fn parse(path: impl Into<PathBuf>, format: &'static str, message: impl ToString) -> Self {
        DataError::Parse {
            path: path.into(),
            format,
            message: message.to_string(),
        }
    }

    /// A validation error on `field` of `path`, optionally at `frame`.
    pub fn invalid(
        path: impl Into<PathBuf>,
        field: impl Into<String>,
        frame: Option<usize>,
        message: impl Into<String>,
    ) -> Self {
        DataError::Invalid {
            path: path.into(),
            field: field.into(),
            frame,
            message: message.into(),
        }
    }
}
