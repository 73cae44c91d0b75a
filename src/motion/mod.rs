//! Motion algorithms: frame-rate conversion and Stage 0 object trajectory cleanup.

pub mod compose;
pub mod contact;
pub mod cylinder;
pub mod ik;
pub mod noise;
pub mod object_clean;
pub mod resample;
pub mod smooth;
