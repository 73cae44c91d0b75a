//! Motion algorithms: frame-rate conversion, Stage 0 object trajectory cleanup, Stage 1 contact
//! phases, cylinders and hand transitions.

pub mod compose;
pub mod contact;
pub mod cylinder;
pub mod ik;
pub mod noise;
pub mod object_clean;
pub mod resample;
pub mod smooth;
pub mod transition;
