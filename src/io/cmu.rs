//! The CMU motion-capture clips of `data/cmu/` (SPEC §3): the exponential-map CSV set, its
//! 38-joint skeleton, forward kinematics, the map to the 22 body joints and the conversion into
//! `(T, 22, 3)` `.npy` clips for the motion prior.
//!
//! # The data
//!
//! `cmu_mocap_expmap.tar.gz` holds 96 clips as `data/cmu_mocap/{train,test}/<action>/<action>_<k>.txt`
//! (the repackaging of the CMU database by the "Convolutional Sequence-to-Sequence Model for Human
//! Dynamics" repository). Each line is one frame of [`CMU_ROW_LEN`] = 117 comma-separated values:
//! the root position (3) and then 38 joints × an exponential-map rotation (3), the first block
//! being the root's global rotation. A clip is named by its archive path without the extension and
//! without the folders above `train/` or `test/` ([`clip_name`]): `train/walking/walking_1`.
//!
//! `skeleton_cmu38.json` holds the skeleton of `forward_kinematics_cmu.py` (`_some_variables`):
//! `parent_index_minus1_root` (38 parents, −1 for the root) and `offset_xyz` (38 offsets from the
//! parent joint, in the parent's frame, **× 70** as in the source).
//!
//! # Frame rate
//!
//! Undocumented; determined from the 64 walking clips (`walking`, `walking_extra`): the stride
//! period (two steps: the first autocorrelation peak of the left-minus-right ankle height) has a
//! median of 134 frames and the root's mean horizontal speed a median of 0.01002 m per frame
//! (stride length 1.34 m). At 120 fps that is a cadence of 1.79 steps/s and a speed of 1.20 m/s
//! — a normal adult walk (stride / hip height 1.54, Froude number v²/(g·0.87 m) = 0.17); at
//! 60 fps it would be 0.9 steps/s at 0.6 m/s, at 30 fps 0.45 steps/s at 0.3 m/s. The cadence alone
//! (1.8–2.0 steps/s) gives 121–134 fps, the speed alone (1.2–1.5 m/s) 120–150 fps; 120 fps is
//! also the CMU capture rate, so the CSV set is the full-rate capture: [`CMU_CSV_FPS`] = 120.
//! (The source repository keeps every second frame for training, i.e. it works at 60 fps.) The
//! fastest walking clips (`train/walking_extra/walking_13`–`17`, `29`, `30`) come out at
//! 1.5–1.75 m/s with 108–125-frame strides (1.9–2.2 steps/s), the running clips at 2.7–3.5 m/s.
//! The test `survey_all_clips` (ignored; `MOCHI_CMU_TAR`, `MOCHI_CMU_SKELETON`) prints these
//! numbers for every clip.
//!
//! # Clips
//!
//! 96 clips (the archive's `MISSING.txt` lists 10 more absent from the source snapshot): `train/`
//! basketball 5, basketball_signal 5, directing_traffic 2, jumping 5, running 5, soccer 5,
//! walking 5, walking_extra 40; `test/` basketball 1, jumping 1, running 1, soccer 1, walking 1,
//! walking_extra 18, washwindow 1. All 96 convert and pass [`validate_person`](super::validate_person) (22-joint extent
//! 1.26–1.38 m).
//!
//! Credit (required, SPEC §3): [`CMU_CREDIT`].
//!
//! # Parts
//!
//! - [`skeleton`]: the 38-joint skeleton, its forward kinematics, the map to the 22 body joints
//!   and [`clip_to_person`].
//! - [`floor`]: levelling the floor and putting the feet on y = 0 ([`level_and_ground`]).
//! - [`csv`]: the clip rows of one CSV file.
//! - [`archive`]: clip names and streaming the clips out of the `.tar.gz`.
//! - [`convert`]: the conversion into `.npy` clips with their index and credits
//!   ([`convert_clips`], `mochi assets cmu`).

pub mod archive;
pub mod convert;
pub mod csv;
pub mod floor;
pub mod skeleton;

pub use archive::{NamedClip, clip_name, flat_name, list_clips, read_clips_from_tar};
pub use convert::convert_clips;
pub use csv::{parse_clip_csv, read_clip_csv};
pub use floor::{
    GROUND_CLEARANCE_M, GROUND_PERCENTILE, Grounding, MAX_LEVEL_TILT_DEG, level_and_ground,
};
pub use skeleton::{
    CMU_HEAD_END, CMU_JOINT_NAMES, CMU_TO_BODY, CmuSkeleton, body_joints, clip_to_person,
    clip_to_person_grounded,
};

/// Frame rate of the CSV clips, determined from the walking clips (see the module doc).
pub const CMU_CSV_FPS: f64 = 120.0;
/// Metres per CMU ASF length unit: `1/0.45` inch (CMU FAQ).
pub const CMU_ASF_UNIT_M: f64 = 0.0254 / 0.45;
/// The factor the skeleton JSON's offsets carry over ASF units (as in the source).
pub const CMU_OFFSET_SCALE: f64 = 70.0;
/// Number of joints of the CMU skeleton.
pub const CMU_NUM_JOINTS: usize = 38;
/// Values per CSV row: root position (3) + 38 joints × exponential map (3).
pub const CMU_ROW_LEN: usize = 3 + 3 * CMU_NUM_JOINTS;
/// Largest plausible root speed between two frames, m/s (faster is a broken frame).
pub const MAX_ROOT_SPEED: f64 = 12.0;
/// The credit line the CMU terms require.
pub const CMU_CREDIT: &str = "The data used in this project was obtained from mocap.cs.cmu.edu. \
The database was created with funding from NSF EIA-0196217.";
/// The CMU licence terms.
pub const CMU_TERMS: &str = "This dataset of motions is free for all uses.";

#[cfg(test)]
#[path = "cmu_tests.rs"]
mod tests;
