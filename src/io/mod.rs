//! Readers and writers of the scene formats (SPEC §2).

pub mod error;

pub use error::DataError;
