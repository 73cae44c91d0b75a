//! Pipeline configuration: TOML → raw serde types (unknown keys rejected) → a validated
//! [`PipelineConfig`]. Errors name the file and the key path.

mod error;
mod pipeline;

pub use error::ConfigError;
pub use pipeline::{InputRef, PipelineConfig, StepConfig, Sweep, SweepMode, SweepTarget};

use std::path::Path;

/// Read a TOML file into raw type `T`, with unknown keys and type errors reported by key path.
pub fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        file: path.to_path_buf(),
        source,
    })?;
    parse_toml(path, &text)
}

/// Parse TOML text (from `path`, for messages) into raw type `T`.
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    path: &Path,
    text: &str,
) -> Result<T, ConfigError> {
    let de = toml::de::Deserializer::parse(text).map_err(|e| ConfigError::Syntax {
        file: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })?;
    serde_path_to_error::deserialize(de).map_err(|e| ConfigError::Invalid {
        file: path.to_path_buf(),
        key: e.path().to_string(),
        message: first_line(&e.inner().to_string()),
    })
}

fn first_line(s: &str) -> String {
    // toml's messages carry a source excerpt; keep the reason only.
    let lines: Vec<&str> = s.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
    lines
        .iter()
        .find(|l| !l.starts_with("TOML parse error") && !l.starts_with('|') && !l.contains(" | "))
        .map(|l| l.to_string())
        .unwrap_or_else(|| s.trim().to_string())
}
