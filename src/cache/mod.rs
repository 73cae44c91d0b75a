//! The on-disk cache: content digests, node keys and the entry store.
//!
//! This module knows nothing about motion: it stores opaque bytes under keys computed from
//! opaque, canonically encoded key parts.

pub mod canon;
pub mod digest;
pub mod key;
pub mod store;

pub use digest::Digest;
pub use key::{Change, KEY_SCHEMA, KeyParts};
pub use store::{Entry, Lookup, Store, StoreError};
