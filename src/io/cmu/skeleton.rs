//! The 38-joint CMU skeleton of `skeleton_cmu38.json`, its forward kinematics, the map to the
//! 22 body joints, and a clip's rows as a [`Person`] ([`clip_to_person`]).
//!
//! # Forward kinematics
//!
//! The source computes, with row vectors, `xyz_j = offset_j · R_parent + xyz_parent` and
//! `R_j = expmap(r_j) · R_parent` (`expmap` = Rodrigues' formula). With column vectors and the
//! global rotation `G_j = R_jᵀ` this is the usual chain with **negated** exponential maps:
//!
//! `p_j = G_parent · offset_j + p_parent`, `G_j = G_parent · exp(−r_j)`,
//! `p_root = root_position + offset_root`, `G_root = exp(−r_root)`.
//!
//! Checked on the data (`train/walking/walking_1`): with this convention the lower toe moves
//! 1.75 mm per frame on average (0.21 m/s, the stance foot stays put) and stays within
//! −0.03…0.07 m of the floor level; with `exp(+r)` it moves 19.6 mm per frame (2.4 m/s) and
//! floats 0.18–0.32 m up. The source reverses the root position (`[r_2, r_1, r_0]`); that never
//! mattered there because it adds unscaled root positions to ×70 offsets. Here the root
//! position is used in its stored order `(x, y, z)`: only then do the planted feet stay planted
//! while the root advances.
//!
//! # Units and axes
//!
//! The numbers are CMU ASF/AMC lengths: the root positions are raw ASF units and the offsets ASF
//! units × 70. One ASF unit is `1/0.45` inch = [`CMU_ASF_UNIT_M`] = 0.056444 m (CMU FAQ; the
//! metre-scaled BVH in `data/cmu/bvh/` uses the same factor). Both parts agree on that unit: the
//! root stands 17.1 units (0.97 m) high while the leg chain root → hip → knee → ankle → toe is
//! 16.3 units (0.92 m) tall. The legs come out anatomically sized for a ≈ 1.75 m adult — femur
//! 0.43 m, tibia 0.41 m, hip joints 0.87 m above the floor — and the walks at normal speed
//! (below). The upper body of this skeleton is short: it has no thorax bone (as in the CMU BVH
//! conversion), the head end site is only 0.50 m above the root, so the "stature" (head end
//! above the lowest toe point) is 1.43 m (median over frames of the walking clips; 1.34–1.48 m
//! over all 96 clips) and the 22-joint vertical extent 1.34 m. Scaling the whole body up to a
//! 1.6–1.8 m stature (e.g. reading the offsets as millimetres, ×0.001) would make the legs those
//! of a 2.1 m person (hip joints at 1.08 m, femur 0.53 m) and is not done.
//!
//! The ASF frame is right-handed and **y up**, and at rest the skeleton faces **+z** with its left
//! side at **+x** — the SMPL/HumanML3D convention — so no axis is swapped and the facing is kept.
//!

use std::path::Path;

use glam::{DQuat, DVec3, Vec3};
use serde::Deserialize;

use super::floor::{Grounding, level_and_ground};
use super::{CMU_ASF_UNIT_M, CMU_CSV_FPS, CMU_NUM_JOINTS, CMU_OFFSET_SCALE, MAX_ROOT_SPEED};
use crate::io::DataError;
use crate::io::fsutil::read_text;
use crate::scene::{NUM_BODY_JOINTS, Person};

/// The 38 CMU joints, named as in the CMU BVH conversion (`_End` = an end site).
pub const CMU_JOINT_NAMES: [&str; CMU_NUM_JOINTS] = [
    "Hips",
    "LHipJoint",
    "LeftHip",
    "LeftKnee",
    "LeftAnkle",
    "LeftToe",
    "LeftToe_End",
    "RHipJoint",
    "RightHip",
    "RightKnee",
    "RightAnkle",
    "RightToe",
    "RightToe_End",
    "lowerback",
    "Chest",
    "Chest2",
    "lowerneck",
    "Neck",
    "Head",
    "Head_End",
    "LeftCollar",
    "LeftShoulder",
    "LeftElbow",
    "LeftWrist",
    "lhand",
    "LFingers",
    "LFingers_End",
    "LThumb",
    "LThumb_End",
    "RightCollar",
    "RightShoulder",
    "RightElbow",
    "RightWrist",
    "rhand",
    "RFingers",
    "RFingers_End",
    "RThumb",
    "RThumb_End",
];

/// Index of the head end site (top of the head bone).
pub const CMU_HEAD_END: usize = 19;

/// Source of each of the 22 body joints (`JOINT_NAMES` order): `(a, b, t)` = `(1 − t)·a + t·b`
/// of two CMU joints (`a == b`, `t = 0` for a single joint). The same choices as the CMU BVH map
/// [`JointMap::cmu`](crate::io::bvh_map::JointMap::cmu): spine joints along `Hips → Chest → Chest2`, collars halfway
/// between `LeftCollar` (on `Chest2`) and `LeftShoulder`, the toes at `LeftToe` (ball of the foot).
pub const CMU_TO_BODY: [(usize, usize, f32); NUM_BODY_JOINTS] = [
    (0, 0, 0.0),    // pelvis = Hips
    (2, 2, 0.0),    // left_hip = LeftHip
    (8, 8, 0.0),    // right_hip = RightHip
    (0, 14, 0.6),   // spine1 = Hips → Chest 0.6
    (3, 3, 0.0),    // left_knee = LeftKnee
    (9, 9, 0.0),    // right_knee = RightKnee
    (14, 15, 0.35), // spine2 = Chest → Chest2 0.35
    (4, 4, 0.0),    // left_ankle = LeftAnkle
    (10, 10, 0.0),  // right_ankle = RightAnkle
    (14, 15, 0.65), // spine3 = Chest → Chest2 0.65
    (5, 5, 0.0),    // left_foot = LeftToe
    (11, 11, 0.0),  // right_foot = RightToe
    (17, 17, 0.0),  // neck = Neck
    (20, 21, 0.5),  // left_collar = LeftCollar → LeftShoulder 0.5
    (29, 30, 0.5),  // right_collar = RightCollar → RightShoulder 0.5
    (18, 18, 0.0),  // head = Head
    (21, 21, 0.0),  // left_shoulder = LeftShoulder
    (30, 30, 0.0),  // right_shoulder = RightShoulder
    (22, 22, 0.0),  // left_elbow = LeftElbow
    (31, 31, 0.0),  // right_elbow = RightElbow
    (23, 23, 0.0),  // left_wrist = LeftWrist
    (32, 32, 0.0),  // right_wrist = RightWrist
];

/// A kinematic tree with exponential-map joint rotations, as in the CMU CSV set.
#[derive(Clone, Debug, PartialEq)]
pub struct CmuSkeleton {
    parents: Vec<Option<usize>>,
    /// Offsets from the parent joint in the parent's frame, metres.
    offsets: Vec<DVec3>,
    /// Metres per unit of the rows' root position.
    root_unit: f64,
}

#[derive(Deserialize)]
struct SkeletonJson {
    #[serde(alias = "parents")]
    parent_index_minus1_root: Vec<i64>,
    #[serde(alias = "offsets")]
    offset_xyz: Vec<[f64; 3]>,
}

impl CmuSkeleton {
    /// Read a skeleton JSON (`parent_index_minus1_root`, `offset_xyz` × 70 ASF units).
    pub fn from_json(path: &Path) -> Result<Self, DataError> {
        Self::parse_json(&read_text(path)?, path)
    }

    /// Parse a skeleton JSON held in memory (errors name the file `<string>`).
    pub fn from_json_str(text: &str) -> Result<Self, DataError> {
        Self::parse_json(text, Path::new("<string>"))
    }

    fn parse_json(text: &str, path: &Path) -> Result<Self, DataError> {
        let raw: SkeletonJson =
            serde_json::from_str(text).map_err(|e| DataError::parse(path, "JSON", e))?;
        let n = raw.parent_index_minus1_root.len();
        if raw.offset_xyz.len() != n {
            return Err(DataError::invalid(
                path,
                "offset_xyz",
                None,
                format!(
                    "{} offsets for {n} parents; give one offset per joint",
                    raw.offset_xyz.len()
                ),
            ));
        }
        let parents = raw
            .parent_index_minus1_root
            .iter()
            .map(|&p| usize::try_from(p).ok())
            .collect();
        let unit = CMU_ASF_UNIT_M / CMU_OFFSET_SCALE;
        let offsets = raw
            .offset_xyz
            .iter()
            .map(|o| DVec3::from_array(*o) * unit)
            .collect();
        Self::new(parents, offsets, CMU_ASF_UNIT_M)
            .map_err(|(field, message)| DataError::invalid(path, field, None, message))
    }

    /// A skeleton from parents (`None` only for joint 0, every parent before its child), offsets
    /// in metres and the metres per unit of the rows' root position. The error names the field.
    pub fn new(
        parents: Vec<Option<usize>>,
        offsets_m: Vec<DVec3>,
        root_unit_m: f64,
    ) -> Result<Self, (String, String)> {
        if parents.is_empty() {
            return Err((
                "parent_index_minus1_root".into(),
                "the skeleton has no joints".into(),
            ));
        }
        if offsets_m.len() != parents.len() {
            return Err((
                "offset_xyz".into(),
                format!("{} offsets for {} joints", offsets_m.len(), parents.len()),
            ));
        }
        for (j, p) in parents.iter().enumerate() {
            let ok = match (j, p) {
                (0, None) => true,
                (0, Some(_)) | (_, None) => false,
                (j, Some(p)) => *p < j,
            };
            if !ok {
                return Err((
                    format!("parent_index_minus1_root[{j}]"),
                    format!(
                        "joint {j} has parent {}; joint 0 must be the only root (−1) and every \
                         parent must come before its child",
                        p.map_or("-1".to_string(), |p| p.to_string())
                    ),
                ));
            }
        }
        if let Some(j) = offsets_m.iter().position(|o| !o.is_finite()) {
            return Err((
                format!("offset_xyz[{j}]"),
                "the offset is not finite".into(),
            ));
        }
        if !(root_unit_m.is_finite() && root_unit_m > 0.0) {
            return Err((
                "root_unit".into(),
                format!("{root_unit_m} must be finite and positive"),
            ));
        }
        Ok(CmuSkeleton {
            parents,
            offsets: offsets_m,
            root_unit: root_unit_m,
        })
    }

    /// Number of joints.
    pub fn num_joints(&self) -> usize {
        self.parents.len()
    }

    /// Values per row: root position (3) + joints × exponential map (3).
    pub fn row_len(&self) -> usize {
        3 + 3 * self.parents.len()
    }

    /// The parent of each joint (`None` for the root).
    pub fn parents(&self) -> &[Option<usize>] {
        &self.parents
    }

    /// The offsets from the parent joints, metres.
    pub fn offsets(&self) -> Vec<Vec3> {
        self.offsets.iter().map(|o| o.as_vec3()).collect()
    }

    /// The bone lengths `|offset_j|`, metres (0 for the root).
    pub fn bone_lengths(&self) -> Vec<f32> {
        self.offsets
            .iter()
            .zip(&self.parents)
            .map(|(o, p)| if p.is_some() { o.length() as f32 } else { 0.0 })
            .collect()
    }

    /// Joint positions (metres, y up) of one row. Values missing at the end of a short row read
    /// as 0 and extra values are ignored; the readers check row lengths first.
    pub fn positions(&self, row: &[f32]) -> Vec<Vec3> {
        self.positions_f64(row)
            .iter()
            .map(|p| p.as_vec3())
            .collect()
    }

    fn positions_f64(&self, row: &[f32]) -> Vec<DVec3> {
        let value = |i: usize| row.get(i).map_or(0.0, |v| f64::from(*v));
        let vec = |i: usize| DVec3::new(value(i), value(i + 1), value(i + 2));
        let n = self.parents.len();
        let mut pos = vec![DVec3::ZERO; n];
        let mut rot = vec![DQuat::IDENTITY; n];
        for j in 0..n {
            let local = DQuat::from_scaled_axis(-vec(3 + 3 * j));
            match self.parents[j] {
                None => {
                    pos[j] = vec(0) * self.root_unit + self.offsets[j];
                    rot[j] = local;
                }
                Some(p) => {
                    pos[j] = pos[p] + rot[p] * self.offsets[j];
                    rot[j] = (rot[p] * local).normalize();
                }
            }
        }
        pos
    }
}

/// The 22 body joints of one frame of 38 CMU joint positions ([`CMU_TO_BODY`]).
pub fn body_joints(cmu: &[Vec3]) -> [Vec3; NUM_BODY_JOINTS] {
    let at = |i: usize| cmu.get(i).copied().unwrap_or(Vec3::NAN);
    std::array::from_fn(|k| {
        let (a, b, t) = CMU_TO_BODY[k];
        at(a).lerp(at(b), t)
    })
}

/// A clip as a person: forward kinematics per row, the 22 body joints, metres, y up, the floor
/// levelled and the feet on y = 0 ([`level_and_ground`]), facing unchanged. Errors name the clip
/// (as the file) and the frame: a row of the wrong length, a non-finite value, a root that jumps
/// faster than [`MAX_ROOT_SPEED`] at [`CMU_CSV_FPS`], a skeleton that is not the 38-joint one.
pub fn clip_to_person(
    name: &str,
    rows: &[Vec<f32>],
    skeleton: &CmuSkeleton,
) -> Result<Person, DataError> {
    clip_to_person_grounded(name, rows, skeleton).map(|(p, _)| p)
}

/// [`clip_to_person`] that also tells how the clip was grounded.
pub fn clip_to_person_grounded(
    name: &str,
    rows: &[Vec<f32>],
    skeleton: &CmuSkeleton,
) -> Result<(Person, Grounding), DataError> {
    let path = Path::new(name);
    let invalid = |frame, message: String| DataError::invalid(path, "rows", frame, message);
    if skeleton.num_joints() != CMU_NUM_JOINTS {
        return Err(DataError::invalid(
            path,
            "skeleton",
            None,
            format!(
                "the skeleton has {} joints; the map to the 22 body joints needs the \
                 {CMU_NUM_JOINTS}-joint CMU skeleton",
                skeleton.num_joints()
            ),
        ));
    }
    if rows.is_empty() {
        return Err(invalid(None, "the clip has no frames".into()));
    }
    let mut joints = Vec::with_capacity(rows.len() * NUM_BODY_JOINTS);
    let mut prev_root: Option<DVec3> = None;
    for (t, row) in rows.iter().enumerate() {
        if row.len() != skeleton.row_len() {
            return Err(invalid(
                Some(t),
                format!(
                    "the row has {} values, expected {} (root position 3 + {} joints × 3)",
                    row.len(),
                    skeleton.row_len(),
                    skeleton.num_joints()
                ),
            ));
        }
        if let Some(k) = row.iter().position(|v| !v.is_finite()) {
            return Err(invalid(
                Some(t),
                format!("value {} ({}) is not finite", k + 1, row_field(k)),
            ));
        }
        let cmu = skeleton.positions_f64(row);
        if let Some(j) = cmu.iter().position(|p| !p.is_finite()) {
            return Err(invalid(
                Some(t),
                format!(
                    "forward kinematics gives a non-finite position for joint `{}`",
                    CMU_JOINT_NAMES[j]
                ),
            ));
        }
        let root = cmu[0];
        if let Some(prev) = prev_root {
            let speed = (root - prev).length() * CMU_CSV_FPS;
            if speed > MAX_ROOT_SPEED {
                return Err(invalid(
                    Some(t),
                    format!(
                        "the root jumps {:.3} m from the previous frame ({speed:.1} m/s at \
                         {CMU_CSV_FPS} fps, more than {MAX_ROOT_SPEED} m/s): a broken frame",
                        (root - prev).length()
                    ),
                ));
            }
        }
        prev_root = Some(root);
        let cmu: Vec<Vec3> = cmu.iter().map(|p| p.as_vec3()).collect();
        joints.extend_from_slice(&body_joints(&cmu));
    }
    let mut person = Person {
        name: name.to_string(),
        num_joints: NUM_BODY_JOINTS,
        joints,
        rotations: None,
    };
    let grounding = level_and_ground(&mut person, CMU_CSV_FPS);
    Ok((person, grounding))
}

/// What value `k` (0-based) of a row holds, for messages.
fn row_field(k: usize) -> String {
    if k < 3 {
        return format!("root position {}", ["x", "y", "z"][k]);
    }
    let j = (k - 3) / 3;
    let name = CMU_JOINT_NAMES.get(j).copied().unwrap_or("?");
    format!(
        "joint {j} `{name}` rotation {}",
        ["x", "y", "z"][(k - 3) % 3]
    )
}
