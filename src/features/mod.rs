//! Motion features for the Stage 2 prior (SPEC §6): the HumanML3D 263-d representation of a
//! 22-joint motion and its exact inverse.
//!
//! - [`humanml`]: joints (T × 22) → features ((T−1) × 263), with the canonicalisation that
//!   HumanML3D applies (floor, origin, facing +z at frame 0).
//! - [`recover`]: `recover_from_ric`, features → joints, the exact inverse of the position part.
//! - [`recover_grad`]: the differentiable `recover_from_ric` (burn tensors, `[B, T, 263]` →
//!   `[B, T, 22, 3]`) and its hand-written VJP on plain `f32` for the fast DNO path.
//! - [`window`]: DNO input checks (NaN, broken skeleton) and padding to the 120-frame window.
//! - [`stats`]: mean/std normalisation over a data set of feature frames.
//!
//! Everything here is plain `f32` and batch-free (one sequence per call), written so that every
//! step maps onto a tensor op for the differentiable (burn) port: shapes are given in the doc
//! comments as `(T, J, 3)` etc., rows are frames, storage is row-major.
//!
//! # Layout of one 263-d feature frame
//!
//! | block | range | size | meaning |
//! |---|---|---|---|
//! | root rotation velocity | `0..1` | 1 | half-angle yaw increment, rad/frame |
//! | root linear velocity | `1..3` | 2 | root xz displacement in the facing frame of `t+1`, m/frame |
//! | root height | `3..4` | 1 | pelvis y, m |
//! | ric | `4..67` | 21×3 | joints 1..21 relative to the root (xz), in the facing frame |
//! | rot6d | `67..193` | 21×6 | local joint rotations, first two matrix columns |
//! | local velocity | `193..259` | 22×3 | joint displacement `t→t+1` in the facing frame of `t` |
//! | foot contact | `259..263` | 4 | left ankle, left toe, right ankle, right toe ∈ {0, 1} |

pub mod humanml;
pub mod recover;
pub mod recover_grad;
pub mod stats;
pub mod window;

#[cfg(test)]
mod grad_tests;
#[cfg(test)]
mod tests;

use std::ops::Range;

use crate::scene::{
    LEFT_ANKLE, LEFT_FOOT, LEFT_HIP, LEFT_SHOULDER, RIGHT_ANKLE, RIGHT_FOOT, RIGHT_HIP,
    RIGHT_SHOULDER,
};

pub use humanml::{
    Canonical, FeatureConfig, FeatureError, Features, to_features, to_features_with,
};
pub use recover::recover_from_ric;
pub use recover_grad::{recover_from_ric_tensor, recover_from_ric_vjp};
pub use stats::{Normalizer, NormalizerConfig, StatsError, StdGrouping};
pub use window::{DNO_WINDOW, MIN_BONE_M, MotionError, check_motion, pad_to_window};

/// Number of joints the representation is defined on.
pub const NUM_JOINTS: usize = 22;
/// Width of one feature frame.
pub const FEATURE_DIM: usize = 263;

/// Root rotation velocity (1).
pub const ROOT_ROT_VEL: Range<usize> = 0..1;
/// Root linear velocity in xz (2).
pub const ROOT_LIN_VEL: Range<usize> = 1..3;
/// Root height (1).
pub const ROOT_Y: Range<usize> = 3..4;
/// Rotation-invariant joint positions of joints 1..21 (21 × 3).
pub const RIC: Range<usize> = 4..67;
/// 6-D local rotations of joints 1..21 (21 × 6).
pub const ROT6D: Range<usize> = 67..193;
/// Local velocities of all 22 joints (22 × 3).
pub const LOCAL_VEL: Range<usize> = 193..259;
/// Foot contacts: left ankle, left toe, right ankle, right toe (4).
pub const FOOT_CONTACT: Range<usize> = 259..263;

/// The blocks in order, with names (used by the grouped normalisation).
pub const BLOCKS: [(&str, Range<usize>); 7] = [
    ("root_rot_vel", ROOT_ROT_VEL),
    ("root_lin_vel", ROOT_LIN_VEL),
    ("root_y", ROOT_Y),
    ("ric", RIC),
    ("rot6d", ROT6D),
    ("local_vel", LOCAL_VEL),
    ("foot_contact", FOOT_CONTACT),
];

/// Raw offset directions of the 22 joints from their parents (HumanML3D `t2m_raw_offsets`,
/// SPEC §1): the rest-pose bone directions the inverse kinematics measures rotations from.
pub const RAW_OFFSETS: [[f32; 3]; NUM_JOINTS] = [
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, 1.0],
    [0.0, 1.0, 0.0],
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, -1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, -1.0, 0.0],
];

/// Face joints: right hip, left hip, right shoulder, left shoulder (SPEC §1 `[2,1,17,16]`).
pub const FACE_JOINTS: [usize; 4] = [RIGHT_HIP, LEFT_HIP, RIGHT_SHOULDER, LEFT_SHOULDER];
/// Joints whose contacts are stored, in layout order: left ankle, left toe, right ankle, right toe.
pub const CONTACT_JOINTS: [usize; 4] = [LEFT_ANKLE, LEFT_FOOT, RIGHT_ANKLE, RIGHT_FOOT];
