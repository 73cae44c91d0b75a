//! Configuration errors.

use std::path::PathBuf;

/// An error in a pipeline or config file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read `{file}`: {source}")]
    Read {
        /// The file.
        file: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML.
    #[error("`{file}`: invalid TOML: {message}")]
    Syntax {
        /// The file.
        file: PathBuf,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A key has a wrong value or should not be there.
    #[error("`{file}`: `{key}`: {message}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Dotted key path, e.g. `steps.clean.params.threshold`.
        key: String,
        /// What is wrong, with a hint where there is one.
        message: String,
    },
}

impl ConfigError {
    /// An [`ConfigError::Invalid`] error.
    pub fn invalid(
        file: impl Into<PathBuf>,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        ConfigError::Invalid {
            file: file.into(),
            key: key.into(),
            message: message.into(),
        }
    }
}
