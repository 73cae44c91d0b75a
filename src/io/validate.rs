//! Validation of the motion parts of a scene (SPEC §2): persons and object poses, plus the
//! conversions from raw arrays (`(T, J, 3)` joints, `(T, 4, 4)` matrices) that check shapes.
//! Mesh validation is [`super::mesh::validate_mesh`].

use std::path::Path;

use glam::{DMat3, DQuat, DVec3, Vec3};

use super::DataError;
use crate::scene::{JOINT_NAMES, NUM_BODY_JOINTS, NUM_HAND_LAYOUT_JOINTS, Person, Pose};

/// Plausible range of the median vertical joint extent, metres. The joints stop ≈ 15 cm below
/// the top of the head, so a 1.7 m person spans ≈ 1.5 m.
pub const BODY_EXTENT_RANGE: (f32, f32) = (0.4, 2.5);
/// Largest accepted deviation of a pose's 3×3 block from orthonormal, `max |RᵀR − I|`.
pub const ROTATION_TOLERANCE: f64 = 1e-3;
/// Largest accepted deviation of a quaternion norm from 1.
pub const QUAT_NORM_TOLERANCE: f32 = 1e-3;
/// Largest accepted deviation of a pose matrix's bottom row from `[0, 0, 0, 1]`.
pub const BOTTOM_ROW_TOLERANCE: f64 = 1e-5;

fn shape_text(shape: &[usize]) -> String {
    let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
    format!("({})", dims.join(", "))
}

/// The name of joint `j` of the 22- or 52-joint layout, for messages.
pub fn joint_label(j: usize) -> String {
    match j {
        j if j < NUM_BODY_JOINTS => format!("`{}` ({j})", JOINT_NAMES[j]),
        j if j < NUM_BODY_JOINTS + 15 => format!("left hand joint {} ({j})", j - NUM_BODY_JOINTS),
        j => format!("right hand joint {} ({j})", j - NUM_BODY_JOINTS - 15),
    }
}

/// A person from a `(T, 22, 3)` or `(T, 52, 3)` array (row-major, metres, y up); checks the
/// shape only (see [`validate_person`]).
pub fn person_from_array(
    path: &Path,
    field: &str,
    name: &str,
    shape: &[usize],
    data: &[f32],
) -> Result<Person, DataError> {
    let ok = matches!(shape, [t, j, 3] if *t >= 1 && (*j == NUM_BODY_JOINTS || *j == NUM_HAND_LAYOUT_JOINTS));
    if !ok || data.len() != shape.iter().product::<usize>() {
        return Err(DataError::invalid(
            path,
            field,
            None,
            format!(
                "wrong array shape {}: expected (T, 22, 3) or (T, 52, 3) joint positions with T ≥ 1",
                shape_text(shape)
            ),
        ));
    }
    Ok(Person {
        name: name.to_string(),
        num_joints: shape[1],
        joints: data
            .chunks_exact(3)
            .map(|p| Vec3::new(p[0], p[1], p[2]))
            .collect(),
        rotations: None,
    })
}

fn median(v: Vec<f32>) -> f32 {
    let v: Vec<f64> = v.into_iter().map(f64::from).collect();
    crate::stats::median(&v).unwrap_or(0.0) as f32
}

/// Check a person: 22 or 52 joints, T ≥ 1, finite positions (the error names frame and joint),
/// consistent optional rotations, and a plausible size — the median over frames of the vertical
/// (y) joint extent within [`BODY_EXTENT_RANGE`].
pub fn validate_person(path: &Path, field: &str, person: &Person) -> Result<(), DataError> {
    let invalid = |frame, message: String| DataError::invalid(path, field, frame, message);
    let nj = person.num_joints;
    if nj != NUM_BODY_JOINTS && nj != NUM_HAND_LAYOUT_JOINTS {
        return Err(invalid(
            None,
            format!(
                "person `{}` has {nj} joints per frame; expected 22 (body) or 52 (body + hands)",
                person.name
            ),
        ));
    }
    if person.joints.is_empty() || !person.joints.len().is_multiple_of(nj) {
        return Err(invalid(
            None,
            format!(
                "person `{}` has {} joint positions, not a positive multiple of {nj}",
                person.name,
                person.joints.len()
            ),
        ));
    }
    let frames = person.frames();
    for (i, p) in person.joints.iter().enumerate() {
        if !p.is_finite() {
            return Err(invalid(
                Some(i / nj),
                format!("joint {} is not finite ({p})", joint_label(i % nj)),
            ));
        }
    }
    if let Some(rot) = &person.rotations {
        if rot.root_translation.len() != frames
            || (rot.local.len() != frames * nj && rot.local.len() != frames * NUM_BODY_JOINTS)
        {
            return Err(invalid(
                None,
                format!(
                    "rotations cover {} root translations and {} local rotations for {frames} frames",
                    rot.root_translation.len(),
                    rot.local.len()
                ),
            ));
        }
        let per_frame = rot.local.len() / frames;
        if let Some(t) = rot.root_translation.iter().position(|p| !p.is_finite()) {
            return Err(invalid(Some(t), "root translation is not finite".into()));
        }
        if let Some(i) = rot
            .local
            .iter()
            .position(|q| !q.is_finite() || (q.length() - 1.0).abs() > QUAT_NORM_TOLERANCE)
        {
            return Err(invalid(
                Some(i / per_frame),
                format!(
                    "local rotation of joint {} is not a unit quaternion",
                    joint_label(i % per_frame)
                ),
            ));
        }
    }
    let extent = |axis: usize| {
        median(
            (0..frames)
                .map(|t| {
                    let f = person.frame(t);
                    let lo = f.iter().map(|p| p[axis]).fold(f32::INFINITY, f32::min);
                    let hi = f.iter().map(|p| p[axis]).fold(f32::NEG_INFINITY, f32::max);
                    hi - lo
                })
                .collect(),
        )
    };
    let (lo, hi) = BODY_EXTENT_RANGE;
    let height = extent(1);
    if !(lo..=hi).contains(&height) {
        let depth = extent(2);
        let hint = if (lo..=hi).contains(&depth) && depth > 2.0 * height {
            format!(
                "the z extent is {depth:.2} m: the data look z-up; rotate them to y up (SPEC §1)"
            )
        } else if height > hi {
            "are the positions in centimetres or millimetres? convert them to metres".to_string()
        } else {
            "are the positions in metres with y up? convert other units or a z-up frame".to_string()
        };
        return Err(invalid(
            None,
            format!(
                "person `{}` is implausibly sized: the median vertical joint extent is {height:.3} m, \
                 outside {lo}–{hi} m; {hint}",
                person.name
            ),
        ));
    }
    Ok(())
}

/// Check an object trajectory: T ≥ 1, finite translations and unit rotations.
pub fn validate_poses(path: &Path, poses: &[Pose]) -> Result<(), DataError> {
    let invalid = |frame, message: String| DataError::invalid(path, "poses", frame, message);
    if poses.is_empty() {
        return Err(invalid(None, "the object trajectory has no frames".into()));
    }
    for (t, p) in poses.iter().enumerate() {
        if !p.translation.is_finite() {
            return Err(invalid(
                Some(t),
                format!("translation is not finite ({})", p.translation),
            ));
        }
        let norm = p.rotation.length();
        if !p.rotation.is_finite() || (norm - 1.0).abs() > QUAT_NORM_TOLERANCE {
            return Err(invalid(
                Some(t),
                format!(
                    "rotation {} is not a unit quaternion (norm {norm})",
                    p.rotation
                ),
            ));
        }
    }
    Ok(())
}

/// Object-to-world poses from a `(T, 4, 4)` array of row-major homogeneous matrices
/// (`x_world = M · x_object`, translation in the last column). Rejects a wrong shape,
/// non-finite values, a bottom row other than `[0, 0, 0, 1]`, and 3×3 blocks that are not a
/// rotation within [`ROTATION_TOLERANCE`] (scale, shear, reflection). The quaternions are
/// normalised with `w ≥ 0`.
pub fn poses_from_matrices(
    path: &Path,
    field: &str,
    shape: &[usize],
    data: &[f32],
) -> Result<Vec<Pose>, DataError> {
    if !matches!(shape, [t, 4, 4] if *t >= 1) || data.len() != shape.iter().product::<usize>() {
        return Err(DataError::invalid(
            path,
            field,
            None,
            format!(
                "wrong array shape {}: expected (T, 4, 4) object-to-world matrices with T ≥ 1",
                shape_text(shape)
            ),
        ));
    }
    let invalid = |frame, message: String| DataError::invalid(path, field, Some(frame), message);
    let mut poses = Vec::with_capacity(shape[0]);
    for (t, m) in data.chunks_exact(16).enumerate() {
        if m.iter().any(|x| !x.is_finite()) {
            return Err(invalid(t, "the matrix has non-finite entries".into()));
        }
        let e = |r: usize, c: usize| f64::from(m[4 * r + c]);
        let bottom = [e(3, 0), e(3, 1), e(3, 2), e(3, 3) - 1.0];
        if bottom.iter().any(|x| x.abs() > BOTTOM_ROW_TOLERANCE) {
            return Err(invalid(
                t,
                format!(
                    "bottom row is [{}, {}, {}, {}], expected [0, 0, 0, 1] (a rigid transform)",
                    m[12], m[13], m[14], m[15]
                ),
            ));
        }
        let r = DMat3::from_cols(
            DVec3::new(e(0, 0), e(1, 0), e(2, 0)),
            DVec3::new(e(0, 1), e(1, 1), e(2, 1)),
            DVec3::new(e(0, 2), e(1, 2), e(2, 2)),
        );
        let err = (r.transpose() * r - DMat3::IDENTITY)
            .to_cols_array()
            .iter()
            .fold(0.0f64, |acc, x| acc.max(x.abs()));
        if err > ROTATION_TOLERANCE {
            return Err(invalid(
                t,
                format!(
                    "the 3×3 block is not a rotation: max |RᵀR − I| = {err:.2e} > {ROTATION_TOLERANCE:.0e} \
                     (scaled or sheared matrix? poses must be rigid)"
                ),
            ));
        }
        if r.determinant() <= 0.0 {
            return Err(invalid(
                t,
                "the 3×3 block is a reflection (determinant < 0)".into(),
            ));
        }
        let mut q = DQuat::from_mat3(&r).normalize();
        if q.w < 0.0 {
            q = -q;
        }
        poses.push(Pose {
            rotation: q.as_quat(),
            translation: Vec3::new(m[3], m[7], m[11]),
        });
    }
    Ok(poses)
}

/// The inverse of [`poses_from_matrices`]: `T × 16` row-major matrices.
pub fn poses_to_matrices(poses: &[Pose]) -> Vec<f32> {
    poses
        .iter()
        .flat_map(|p| {
            let m = p.to_mat4().transpose();
            m.to_cols_array()
        })
        .collect()
}
