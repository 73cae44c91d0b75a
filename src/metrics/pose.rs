//! Pose-accuracy metrics (SPEC §7): MPJPE, global and root-relative, and Root PE, in centimetres,
//! of a (refined) person against its ground truth.
//!
//! Persons are `T × J` joint positions in metres, row-major (`joints[t * J + j]`, SPEC §2); the
//! root is the pelvis, joint 0. Both persons must have the same `T` and `J` (compare a 52-joint
//! person with a 22-joint one by truncating it first); a mismatch, or a joint array that is not
//! `T × J`, is a [`ShapeError`]. All arithmetic is in f64. With `T = 0` there is nothing to
//! average and every metric is NaN (missing in the table); a non-finite joint makes it NaN too.
//!
//! [`ShapeError`] is shared by the other metric modules ([`super::contact`],
//! [`super::collision`]).

use glam::DVec3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::scene::{Person, Scene};

/// Index of the root joint (pelvis).
pub const ROOT_JOINT: usize = 0;
/// Metres to centimetres.
const CM: f64 = 100.0;

/// Inputs of a metric whose shapes do not fit.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum ShapeError {
    /// Two inputs that must agree in one dimension do not.
    #[error("{what} differ: {left} vs {right}")]
    Mismatch {
        /// The dimension, e.g. "frame counts of `a` and `b`".
        what: String,
        /// Size on the left (first) input.
        left: usize,
        /// Size on the right (second) input.
        right: usize,
    },
    /// A person whose joint array is not `T × num_joints`.
    #[error(
        "person `{person}`: {len} joint positions are not a multiple of `num_joints` = {num_joints}"
    )]
    Ragged {
        /// Person name.
        person: String,
        /// Length of its joint array.
        len: usize,
        /// Its declared joints per frame.
        num_joints: usize,
    },
    /// A person lacks a joint the metric needs.
    #[error("person `{person}` has {num_joints} joints; {metric} needs joint {joint}")]
    MissingJoint {
        /// Person name.
        person: String,
        /// Its joints per frame.
        num_joints: usize,
        /// The metric.
        metric: &'static str,
        /// The highest joint index the metric reads.
        joint: usize,
    },
}

/// Number of frames `T` of a person whose joint array is exactly `T × num_joints`.
pub fn checked_frames(p: &Person) -> Result<usize, ShapeError> {
    let ragged = || ShapeError::Ragged {
        person: p.name.clone(),
        len: p.joints.len(),
        num_joints: p.num_joints,
    };
    if p.num_joints == 0 {
        return if p.joints.is_empty() {
            Ok(0)
        } else {
            Err(ragged())
        };
    }
    if !p.joints.len().is_multiple_of(p.num_joints) {
        return Err(ragged());
    }
    Ok(p.joints.len() / p.num_joints)
}

/// Check that a person is `T × J` with at least `joint + 1` joints; returns `T`.
pub(crate) fn require_joint(
    p: &Person,
    joint: usize,
    metric: &'static str,
) -> Result<usize, ShapeError> {
    let t = checked_frames(p)?;
    if p.num_joints <= joint {
        return Err(ShapeError::MissingJoint {
            person: p.name.clone(),
            num_joints: p.num_joints,
            metric,
            joint,
        });
    }
    Ok(t)
}

/// The three pose errors of one person (or the mean over the persons of a scene), cm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseErrors {
    /// MPJPE: mean over frames and joints of `‖x̂_tj − x_tj‖`, cm.
    pub mpjpe_cm: f64,
    /// Root-relative MPJPE: the same after subtracting each frame's root (joint 0) from both
    /// persons; the root itself counts with error 0, so the mean is over all `J` joints.
    pub mpjpe_root_relative_cm: f64,
    /// Root PE: mean over frames of `‖x̂_t0 − x_t0‖` (pelvis), cm.
    pub root_pe_cm: f64,
}

/// All three pose errors of `pred` against `gt` (both `T × J`, same `T` and `J ≥ 1`).
pub fn pose_errors(pred: &Person, gt: &Person) -> Result<PoseErrors, ShapeError> {
    let t = require_joint(pred, ROOT_JOINT, "MPJPE")?;
    let t_gt = require_joint(gt, ROOT_JOINT, "MPJPE")?;
    if pred.num_joints != gt.num_joints {
        return Err(ShapeError::Mismatch {
            what: format!("joint counts of `{}` and `{}`", pred.name, gt.name),
            left: pred.num_joints,
            right: gt.num_joints,
        });
    }
    if t != t_gt {
        return Err(ShapeError::Mismatch {
            what: format!("frame counts of `{}` and `{}`", pred.name, gt.name),
            left: t,
            right: t_gt,
        });
    }
    if t == 0 {
        return Ok(PoseErrors {
            mpjpe_cm: f64::NAN,
            mpjpe_root_relative_cm: f64::NAN,
            root_pe_cm: f64::NAN,
        });
    }
    let j = pred.num_joints;
    let (mut global, mut relative, mut root) = (0.0, 0.0, 0.0);
    for f in 0..t {
        let a = &pred.joints[f * j..(f + 1) * j];
        let b = &gt.joints[f * j..(f + 1) * j];
        let (ra, rb) = (a[ROOT_JOINT].as_dvec3(), b[ROOT_JOINT].as_dvec3());
        root += (ra - rb).length();
        for (x, y) in a.iter().zip(b) {
            let (x, y): (DVec3, DVec3) = (x.as_dvec3(), y.as_dvec3());
            global += (x - y).length();
            relative += ((x - ra) - (y - rb)).length();
        }
    }
    let n = (t * j) as f64;
    Ok(PoseErrors {
        mpjpe_cm: global / n * CM,
        mpjpe_root_relative_cm: relative / n * CM,
        root_pe_cm: root / t as f64 * CM,
    })
}

/// Global MPJPE (cm) of `pred` against `gt`: see [`PoseErrors::mpjpe_cm`].
pub fn mpjpe_cm(pred: &Person, gt: &Person) -> Result<f64, ShapeError> {
    pose_errors(pred, gt).map(|e| e.mpjpe_cm)
}

/// Root-relative MPJPE (cm): see [`PoseErrors::mpjpe_root_relative_cm`].
pub fn mpjpe_root_relative_cm(pred: &Person, gt: &Person) -> Result<f64, ShapeError> {
    pose_errors(pred, gt).map(|e| e.mpjpe_root_relative_cm)
}

/// Root PE (cm, pelvis): see [`PoseErrors::root_pe_cm`].
pub fn root_pe_cm(pred: &Person, gt: &Person) -> Result<f64, ShapeError> {
    pose_errors(pred, gt).map(|e| e.root_pe_cm)
}

/// Pose errors of a scene against its ground truth: persons are matched by index (the counts
/// must agree), and each error is the mean of the per-person values (NaN without persons).
pub fn scene_pose_errors(pred: &Scene, gt: &Scene) -> Result<PoseErrors, ShapeError> {
    if pred.persons.len() != gt.persons.len() {
        return Err(ShapeError::Mismatch {
            what: "person counts".into(),
            left: pred.persons.len(),
            right: gt.persons.len(),
        });
    }
    let per: Vec<PoseErrors> = pred
        .persons
        .iter()
        .zip(&gt.persons)
        .map(|(a, b)| pose_errors(a, b))
        .collect::<Result<_, _>>()?;
    let n = per.len() as f64;
    let mean = |f: fn(&PoseErrors) -> f64| {
        if per.is_empty() {
            f64::NAN
        } else {
            per.iter().map(f).sum::<f64>() / n
        }
    };
    Ok(PoseErrors {
        mpjpe_cm: mean(|e| e.mpjpe_cm),
        mpjpe_root_relative_cm: mean(|e| e.mpjpe_root_relative_cm),
        root_pe_cm: mean(|e| e.root_pe_cm),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn person(name: &str, t: usize, j: usize, pos: impl Fn(usize, usize) -> Vec3) -> Person {
        Person {
            name: name.into(),
            num_joints: j,
            joints: (0..t * j).map(|i| pos(i / j, i % j)).collect(),
            rotations: None,
        }
    }

    #[test]
    fn identical_persons_have_zero_error() {
        let p = person("a", 10, 22, |f, j| Vec3::new(f as f32, j as f32, 0.3));
        let e = pose_errors(&p, &p).unwrap();
        assert_eq!(
            e,
            PoseErrors {
                mpjpe_cm: 0.0,
                mpjpe_root_relative_cm: 0.0,
                root_pe_cm: 0.0
            }
        );
    }

    #[test]
    fn translated_person_has_only_global_error() {
        // A constant 3-4-0 cm shift: 5 cm globally and at the root, 0 root-relative.
        let gt = person("gt", 8, 22, |f, j| {
            Vec3::new(0.1 * f as f32, 0.05 * j as f32, 0.0)
        });
        let pred = person("p", 8, 22, |f, j| {
            gt.joint(f, j) + Vec3::new(0.03, 0.04, 0.0)
        });
        let e = pose_errors(&pred, &gt).unwrap();
        assert!((e.mpjpe_cm - 5.0).abs() < 1e-4, "{e:?}");
        assert!((e.root_pe_cm - 5.0).abs() < 1e-4);
        assert!(e.mpjpe_root_relative_cm < 1e-4);
    }

    #[test]
    fn single_joint_error() {
        // Joint 5 off by 10 cm in every frame, root exact: MPJPE = 10 / J cm (both variants).
        let j = 22;
        let gt = person("gt", 4, j, |_, k| Vec3::splat(k as f32 * 0.1));
        let pred = person("p", 4, j, |f, k| {
            gt.joint(f, k) + if k == 5 { Vec3::X * 0.1 } else { Vec3::ZERO }
        });
        let e = pose_errors(&pred, &gt).unwrap();
        assert!((e.mpjpe_cm - 10.0 / j as f64).abs() < 1e-5);
        assert!((e.mpjpe_root_relative_cm - 10.0 / j as f64).abs() < 1e-5);
        assert_eq!(e.root_pe_cm, 0.0);
        // Only the root moved: root-relative error on every other joint.
        let pred = person("p", 4, j, |f, k| {
            gt.joint(f, k) + if k == 0 { Vec3::Y * 0.1 } else { Vec3::ZERO }
        });
        let e = pose_errors(&pred, &gt).unwrap();
        assert!((e.root_pe_cm - 10.0).abs() < 1e-4);
        assert!((e.mpjpe_root_relative_cm - 10.0 * (j - 1) as f64 / j as f64).abs() < 1e-4);
    }

    #[test]
    fn shape_errors() {
        let a = person("a", 5, 22, |_, _| Vec3::ZERO);
        let b = person("b", 6, 22, |_, _| Vec3::ZERO);
        let c = person("c", 5, 52, |_, _| Vec3::ZERO);
        assert!(matches!(
            mpjpe_cm(&a, &b),
            Err(ShapeError::Mismatch {
                left: 5,
                right: 6,
                ..
            })
        ));
        assert!(matches!(
            root_pe_cm(&a, &c),
            Err(ShapeError::Mismatch { .. })
        ));
        let mut ragged = a.clone();
        ragged.joints.pop();
        assert!(matches!(
            mpjpe_root_relative_cm(&ragged, &a),
            Err(ShapeError::Ragged { .. })
        ));
        let empty = person("e", 0, 0, |_, _| Vec3::ZERO);
        assert!(matches!(
            mpjpe_cm(&empty, &empty),
            Err(ShapeError::MissingJoint { .. })
        ));
        let err = mpjpe_cm(&a, &b).unwrap_err().to_string();
        assert_eq!(err, "frame counts of `a` and `b` differ: 5 vs 6");
    }

    #[test]
    fn scene_errors_average_the_persons() {
        use crate::scene::{Mesh, ObjectTrack};
        let scene = |persons: Vec<Person>| Scene {
            fps: 30.0,
            persons,
            object: ObjectTrack { poses: vec![] },
            mesh: Mesh {
                vertices: vec![],
                faces: vec![],
            },
            repaired_frames: vec![],
        };
        let a = person("a", 3, 22, |_, _| Vec3::ZERO);
        let b = person("b", 3, 22, |_, _| Vec3::ONE);
        let gt = scene(vec![a.clone(), b.clone()]);
        // Person a shifted by 2 cm, person b exact: the mean is 1 cm.
        let a2 = person("a", 3, 22, |_, _| Vec3::X * 0.02);
        let e = scene_pose_errors(&scene(vec![a2, b.clone()]), &gt).unwrap();
        assert!((e.mpjpe_cm - 1.0).abs() < 1e-5 && (e.root_pe_cm - 1.0).abs() < 1e-5);
        assert!(scene_pose_errors(&scene(vec![a]), &gt).is_err());
    }

    #[test]
    fn empty_sequence_is_nan() {
        let a = person("a", 0, 22, |_, _| Vec3::ZERO);
        let e = pose_errors(&a, &a).unwrap();
        assert!(e.mpjpe_cm.is_nan() && e.root_pe_cm.is_nan());
    }
}
