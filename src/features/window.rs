//! Input checks and the fixed-length window of the DNO stage (SPEC §6: z spans 120 frames, 6 s
//! at 20 fps).
//!
//! - [`check_motion`]: a joint motion `(T, 22, 3)` must be whole frames of finite positions with
//!   no collapsed bone; [`crate::features::to_features`] itself accepts zero-length bones (its IK
//!   gives them the identity), so DNO calls this first and reports a broken skeleton clearly.
//! - [`pad_to_window`]: a motion shorter than the window is **padded by holding its last pose**:
//!   padded feature frames copy the last frame's root height, ric, rot6d and contacts, with
//!   every velocity (root rotation, root linear, local) zero, so [`crate::features::recover_from_ric`]
//!   of the padded features reproduces the motion and then stands still. The caller masks the
//!   padded frames out of its losses (the number of real frames is returned). A motion longer
//!   than the window is an error here (longer sequences are cut into overlapping windows).

use glam::Vec3;

use super::{FEATURE_DIM, LOCAL_VEL, NUM_JOINTS, ROOT_LIN_VEL, ROOT_ROT_VEL};
use crate::scene::KINEMATIC_CHAINS;

/// Frames of one DNO window (6 s at 20 fps).
pub const DNO_WINDOW: usize = 120;

/// Shortest bone (m) that [`check_motion`] accepts by default: 5 mm.
pub const MIN_BONE_M: f32 = 5e-3;

/// Why a motion cannot enter the DNO stage.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionError {
    /// No frames at all.
    #[error("the motion is empty")]
    Empty,
    /// The joint array is not a whole number of 22-joint frames.
    #[error("{joints} joint positions are not whole frames of {NUM_JOINTS} joints")]
    IncompleteFrame {
        /// Joint positions given.
        joints: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("frame {frame}, joint {joint}: non-finite position {value:?}")]
    NonFinite {
        /// Frame index.
        frame: usize,
        /// Joint index.
        joint: usize,
        /// The offending position.
        value: [f32; 3],
    },
    /// A bone is (nearly) zero-length: the skeleton is broken (e.g. two joints merged).
    #[error(
        "frame {frame}: bone {parent}→{child} is {length:.2e} m long (below {min} m): broken skeleton"
    )]
    ZeroBone {
        /// Frame index.
        frame: usize,
        /// Parent joint.
        parent: usize,
        /// Child joint.
        child: usize,
        /// Its length, m.
        length: f32,
        /// The threshold, m.
        min: f32,
    },
    /// More frames than one window holds.
    #[error("{frames} feature frames do not fit one {window}-frame window")]
    TooLong {
        /// Feature frames given.
        frames: usize,
        /// The window length.
        window: usize,
    },
}

/// Check a joint motion `(T, 22, 3)` (row-major `Vec3`s): non-empty, whole frames, finite, and
/// every bone of the kinematic chains at least `min_bone` m long in every frame. Returns `T`.
///
/// # Errors
/// The first problem found, naming the frame (and joint or bone).
pub fn check_motion(joints: &[Vec3], min_bone: f32) -> Result<usize, MotionError> {
    if joints.is_empty() {
        return Err(MotionError::Empty);
    }
    if !joints.len().is_multiple_of(NUM_JOINTS) {
        return Err(MotionError::IncompleteFrame {
            joints: joints.len(),
        });
    }
    for (frame, pose) in joints.chunks_exact(NUM_JOINTS).enumerate() {
        if let Some(joint) = pose.iter().position(|p| !p.is_finite()) {
            return Err(MotionError::NonFinite {
                frame,
                joint,
                value: pose[joint].to_array(),
            });
        }
        for chain in KINEMATIC_CHAINS {
            for w in chain.windows(2) {
                let length = (pose[w[1]] - pose[w[0]]).length();
                if length < min_bone {
                    return Err(MotionError::ZeroBone {
                        frame,
                        parent: w[0],
                        child: w[1],
                        length,
                        min: min_bone,
                    });
                }
            }
        }
    }
    Ok(joints.len() / NUM_JOINTS)
}

/// Features `(frames, 263)` padded to `(window, 263)` by holding the last pose (see the module
/// docs); returns the padded features and the number of real frames.
///
/// # Errors
/// [`MotionError::Empty`] for no frames (or fewer values than `frames` rows),
/// [`MotionError::TooLong`] for `frames > window`.
pub fn pad_to_window(
    features: &[f32],
    frames: usize,
    window: usize,
) -> Result<(Vec<f32>, usize), MotionError> {
    if frames == 0 || features.len() < frames * FEATURE_DIM {
        return Err(MotionError::Empty);
    }
    if frames > window {
        return Err(MotionError::TooLong { frames, window });
    }
    let mut out = features[..frames * FEATURE_DIM].to_vec();
    let mut held = out[(frames - 1) * FEATURE_DIM..].to_vec();
    for range in [ROOT_ROT_VEL, ROOT_LIN_VEL, LOCAL_VEL] {
        held[range].fill(0.0);
    }
    // The contacts stay those of the last frame: a held pose does not slide.
    for _ in frames..window {
        out.extend_from_slice(&held);
    }
    Ok((out, frames))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{RAW_OFFSETS, recover_from_ric, to_features};

    /// `frames` frames of a rest pose walking +z at 1 m/s (20 fps), bones 0.2 m.
    fn walk(frames: usize) -> Vec<Vec3> {
        let mut rest = vec![Vec3::ZERO; NUM_JOINTS];
        rest[0] = Vec3::new(0.0, 0.9, 0.0);
        for chain in KINEMATIC_CHAINS {
            for w in chain.windows(2) {
                rest[w[1]] = rest[w[0]] + 0.2 * Vec3::from_array(RAW_OFFSETS[w[1]]);
            }
        }
        (0..frames)
            .flat_map(|t| {
                rest.iter()
                    .map(move |p| *p + Vec3::new(0.0, 0.0, 0.05 * t as f32))
            })
            .collect()
    }

    #[test]
    fn bad_motions_are_clear_errors() {
        let good = walk(4);
        assert_eq!(check_motion(&good, MIN_BONE_M), Ok(4));
        assert_eq!(check_motion(&[], MIN_BONE_M), Err(MotionError::Empty));
        assert_eq!(
            check_motion(&good[..30], MIN_BONE_M),
            Err(MotionError::IncompleteFrame { joints: 30 })
        );
        let mut nan = good.clone();
        nan[2 * NUM_JOINTS + 7].x = f32::NAN;
        let e = check_motion(&nan, MIN_BONE_M).unwrap_err();
        assert!(
            matches!(
                e,
                MotionError::NonFinite {
                    frame: 2,
                    joint: 7,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("frame 2, joint 7"), "{e}");
        // A collapsed knee (left knee 4 on the left hip 1) in frame 3.
        let mut broken = good.clone();
        broken[3 * NUM_JOINTS + 4] = broken[3 * NUM_JOINTS + 1];
        let e = check_motion(&broken, MIN_BONE_M).unwrap_err();
        assert!(
            matches!(
                e,
                MotionError::ZeroBone {
                    frame: 3,
                    parent: 1,
                    child: 4,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("broken skeleton"), "{e}");
        // The feature extractor alone accepts it (identity IK), which is why DNO checks first.
        assert!(to_features(&broken, 20.0).is_ok());
    }

    #[test]
    fn a_short_motion_is_padded_by_holding_its_last_pose() {
        let joints = walk(31);
        let f = to_features(&joints, 20.0).unwrap();
        assert_eq!(f.frames, 30);
        let (padded, real) = pad_to_window(&f.data, f.frames, DNO_WINDOW).unwrap();
        assert_eq!((padded.len(), real), (DNO_WINDOW * FEATURE_DIM, 30));
        let rec = recover_from_ric(&padded, DNO_WINDOW);
        let orig = recover_from_ric(&f.data, f.frames);
        // The real frames are unchanged ...
        assert_eq!(&rec[..orig.len()], &orig[..]);
        // ... the first padded frame is the motion's last joint frame (its velocity is the last
        // real feature frame's), and from there the pose stands still.
        let last = &rec[30 * NUM_JOINTS..31 * NUM_JOINTS];
        let expect: Vec<Vec3> = joints[30 * NUM_JOINTS..]
            .iter()
            .map(|p| f.canonical.to_canonical(*p))
            .collect();
        for (a, b) in last.iter().zip(&expect) {
            assert!((*a - *b).length() < 1e-4, "{a} vs {b}");
        }
        for t in 31..DNO_WINDOW {
            assert_eq!(
                &rec[t * NUM_JOINTS..(t + 1) * NUM_JOINTS],
                last,
                "frame {t}"
            );
        }
        // Contacts of the held frames are those of the last real frame.
        assert_eq!(
            padded[(DNO_WINDOW - 1) * FEATURE_DIM + crate::features::FOOT_CONTACT.start..].to_vec(),
            f.data[29 * FEATURE_DIM + crate::features::FOOT_CONTACT.start..30 * FEATURE_DIM]
                .to_vec()
        );
        // Exactly one window: unchanged; longer or empty: errors.
        let (same, _) = pad_to_window(&padded, DNO_WINDOW, DNO_WINDOW).unwrap();
        assert_eq!(same, padded);
        assert_eq!(
            pad_to_window(&padded, DNO_WINDOW, 100),
            Err(MotionError::TooLong {
                frames: DNO_WINDOW,
                window: 100
            })
        );
        assert_eq!(pad_to_window(&[], 0, DNO_WINDOW), Err(MotionError::Empty));
        assert_eq!(
            pad_to_window(&f.data, 31, DNO_WINDOW),
            Err(MotionError::Empty)
        );
    }
}
