//! Motion algorithms: frame-rate conversion, Stage 0 object trajectory cleanup, Stage 1 contact
//! phases and cylinders (the hand transitions, which read the grasps, live in
//! [`crate::grasp::transition`]).

pub mod compose;
pub mod contact;
pub mod cylinder;
pub mod ik;
pub mod noise;
pub mod object_clean;
pub mod resample;
pub mod smooth;
