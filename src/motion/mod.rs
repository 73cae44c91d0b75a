//! Motion algorithms: frame-rate conversion and Stage 0 object trajectory cleanup.

pub mod object_clean;
pub mod resample;
