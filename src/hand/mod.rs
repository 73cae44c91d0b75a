//! The open hand model: a MakeHuman-derived (CC0) right hand, linear-blend skinned with the
//! 16 MANO-ordered joints, plus the derived data the hand stage needs (palm-side and contact
//! candidate vertices, self-penetration keypoints, joint limits and a Gaussian pose prior).
//!
//! - [`asset`]: the [`HandAsset`] data model, load/save/validate and mirroring to the left hand.
//! - [`convert`]: the converter from the MakeHuman files (`base.obj`, `default.mhskel`,
//!   `default_weights.mhw`) to the committed asset `assets/hand/right_hand.json`.
//! - [`derive`]: the derived data (limits, prior, palm/contact vertices, keypoints) of any
//!   skinned right-hand mesh.
//! - [`model_file`]: the [`HandSource`] trait — the built-in hand, a mochi asset file, or a
//!   user-supplied MANO / SMPL-X `.npz`.
//! - [`kinematics`]: forward kinematics and skinning for `h ∈ R^51`.
//!
//! # Frame conventions (wrist-local, metres)
//! The wrist joint is the origin. For the **right** hand at rest (MakeHuman rest pose):
//! - `-x` points from the wrist towards the middle-finger MCP (the fingers extend along −x),
//! - `+y` is the back-of-hand (dorsal) normal: the palm faces −y,
//! - `+z = x × y` points to the thumb (radial) side.
//!
//! This is the MANO/SMPL T-pose convention for the right hand (arm along −x, palm down, thumb
//! forward), so the left hand is the mirror image `x → −x` ([`HandAsset::mirror_left`]): its
//! fingers extend along +x, the palm still faces −y and the thumb still points to +z.
//! Finger flexion is (mostly) a positive rotation about +z for the right hand; each joint's exact
//! anatomical axes (flexion from the MakeHuman bone rotation plane, abduction, twist = bone
//! direction) are stored in [`JointLimit::axes`].
//!
//! # Pose vector
//! `h[0..3]` wrist rotation vector, `h[3..6]` wrist joint position (the rest wrist is the
//! origin, so this is also the model translation), `h[6..51]` 15 finger rotation vectors in MANO
//! order (index 1-3, middle 1-3, pinky 1-3, ring 1-3, thumb 1-3), all in rest wrist-local axes.
//! Mirror a right-hand pose for the left hand with [`mirror_pose`].
//!
//! # Source mapping
//! MakeHuman `wrist.R` + `metacarpal1-4.R` (+ any forearm weight on hand vertices) → wrist;
//! `finger2` = index, `finger3` = middle, `finger4` = ring, `finger5` = pinky, `finger1` =
//! thumb; joints are bone heads (means of the `joint-*` helper cubes), tips the distal tails.
//! The hand region is every `body` vertex whose dominant MakeHuman weight is a right-hand bone;
//! quads are split into triangles.

pub mod asset;
pub mod convert;
pub mod derive;
pub mod grad;
pub mod kinematics;
pub mod model_file;

use std::path::PathBuf;

pub use asset::{HandAsset, JointLimit, Keypoint, PosePrior};
pub use convert::convert_makehuman;
pub use kinematics::{POSE_DIM, PosedHand, forward, mirror_pose};
pub use model_file::{Builtin, HandModels, HandSource, ModelFile, ModelFormat};

/// Number of hand joints (wrist + 15 finger joints).
pub const NUM_JOINTS: usize = 16;
/// Number of articulated finger joints.
pub const NUM_FINGER_JOINTS: usize = 15;

/// Joint names in MANO order.
pub const JOINT_NAMES: [&str; NUM_JOINTS] = [
    "wrist", "index1", "index2", "index3", "middle1", "middle2", "middle3", "pinky1", "pinky2",
    "pinky3", "ring1", "ring2", "ring3", "thumb1", "thumb2", "thumb3",
];

/// Kinematic parents in MANO order (`None` for the wrist).
pub const PARENTS: [Option<usize>; NUM_JOINTS] = [
    None,
    Some(0),
    Some(1),
    Some(2),
    Some(0),
    Some(4),
    Some(5),
    Some(0),
    Some(7),
    Some(8),
    Some(0),
    Some(10),
    Some(11),
    Some(0),
    Some(13),
    Some(14),
];

/// Errors of the hand asset, its converter and kinematics. Each names the file and field.
#[derive(Debug, thiserror::Error)]
pub enum HandError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: invalid JSON: {source}")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("{path}:{line}: {msg}")]
    Parse {
        path: PathBuf,
        line: usize,
        msg: String,
    },
    #[error("{path}: field `{field}`: {msg}")]
    Invalid {
        path: PathBuf,
        field: String,
        msg: String,
    },
    #[error("hand pose: {0}")]
    Pose(String),
}

impl HandError {
    pub(crate) fn invalid(
        path: impl Into<PathBuf>,
        field: impl Into<String>,
        msg: impl Into<String>,
    ) -> Self {
        HandError::Invalid {
            path: path.into(),
            field: field.into(),
            msg: msg.into(),
        }
    }
}
