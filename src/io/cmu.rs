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
//! # Ground
//!
//! [`clip_to_person`] puts the feet on y = 0 with [`level_and_ground`]. First it levels the
//! floor: each 1 s window of the clip gives one floor point (the mean of its 10 % lowest samples
//! of the lower toe joint, `left_foot`/`right_foot`); a plane is fitted through these points by
//! least squares, ridge-regularised so that a clip that stays in place keeps its tilt near zero,
//! refitted once without outliers, and the clip is rotated about a horizontal axis so that this
//! plane is level (tilt capped at [`MAX_LEVEL_TILT_DEG`]). The captured floors tilt by up to
//! 1.5° (`train/walking/walking_1`: 0.85°, its per-second floor points spread over 4.1 cm before
//! and 0.5 cm after levelling; `train/walking_extra/walking_15`: 1.5°, 6.0 → 0.0 cm). Then it
//! shifts y so that the [`GROUND_PERCENTILE`] (5th percentile) over frames of the lower toe height
//! is [`GROUND_CLEARANCE_M`] = 2 cm (the toe joint sits at the ball of the foot, about 2 cm above
//! the sole). A percentile rather than the minimum keeps a few frames of marker noise from
//! lifting the whole clip. Facing and horizontal position are kept.
//!
//! # Clips
//!
//! 96 clips (the archive's `MISSING.txt` lists 10 more absent from the source snapshot): `train/`
//! basketball 5, basketball_signal 5, directing_traffic 2, jumping 5, running 5, soccer 5,
//! walking 5, walking_extra 40; `test/` basketball 1, jumping 1, running 1, soccer 1, walking 1,
//! walking_extra 18, washwindow 1. All 96 convert and pass [`validate_person`] (22-joint extent
//! 1.26–1.38 m).
//!
//! Credit (required, SPEC §3): [`CMU_CREDIT`].

use std::collections::{BTreeSet, HashMap};
use std::io::Read;
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3, Vec3};
use serde::{Deserialize, Serialize};

use super::DataError;
use super::fsutil::{read_text, write_atomic};
use super::validate::validate_person;
use crate::geom::interp::resample_vec3;
use crate::scene::{JOINT_NAMES, NUM_BODY_JOINTS, Person, TOES};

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
/// Height of the lower toe joint at the [`GROUND_PERCENTILE`] after grounding, metres.
pub const GROUND_CLEARANCE_M: f32 = 0.02;
/// Percentile (fraction) of the lower toe height set to [`GROUND_CLEARANCE_M`].
pub const GROUND_PERCENTILE: f64 = 0.05;
/// Largest floor tilt that [`level_and_ground`] corrects, degrees (larger fits are capped).
pub const MAX_LEVEL_TILT_DEG: f64 = 3.0;
/// Largest plausible root speed between two frames, m/s (faster is a broken frame).
pub const MAX_ROOT_SPEED: f64 = 12.0;
/// The credit line the CMU terms require.
pub const CMU_CREDIT: &str = "The data used in this project was obtained from mocap.cs.cmu.edu. \
The database was created with funding from NSF EIA-0196217.";
/// The CMU licence terms.
pub const CMU_TERMS: &str = "This dataset of motions is free for all uses.";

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
/// [`super::bvh_map::JointMap::cmu`]: spine joints along `Hips → Chest → Chest2`, collars halfway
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

/// How [`level_and_ground`] moved a clip.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Grounding {
    /// Tilt of the fitted floor that was levelled, degrees.
    pub tilt_deg: f32,
    /// Vertical shift applied after levelling, metres.
    pub shift_m: f32,
}

/// Level the floor and put the feet on y = 0 (see the module doc): rotate about a horizontal
/// axis so the plane fitted under the lower toe joint is level, then shift y so the
/// [`GROUND_PERCENTILE`] of the lower toe height is [`GROUND_CLEARANCE_M`]. `fps` sets the 1 s
/// windows of the floor fit. Works on 22- or 52-joint persons (local rotations, if any, follow:
/// the root translation and the root rotation turn with the joints); an empty person is left
/// alone.
pub fn level_and_ground(person: &mut Person, fps: f64) -> Grounding {
    let nj = person.num_joints;
    let frames = person.frames();
    if frames == 0 || nj < NUM_BODY_JOINTS {
        return Grounding::default();
    }
    let lower_toe = |joints: &[Vec3], t: usize| {
        let (a, b) = (joints[t * nj + TOES[0]], joints[t * nj + TOES[1]]);
        if a.y <= b.y { a } else { b }
    };
    let samples: Vec<DVec3> = (0..frames)
        .map(|t| lower_toe(&person.joints, t).as_dvec3())
        .filter(|p| p.is_finite())
        .collect();
    let mut grounding = Grounding::default();
    if let Some((normal, pivot)) = fit_floor(&samples, fps) {
        let tilt = normal.angle_between(DVec3::Y);
        if tilt > 1e-6 {
            let q = DQuat::from_rotation_arc(normal, DVec3::Y);
            let turn = |p: &mut Vec3| *p = (pivot + q * (p.as_dvec3() - pivot)).as_vec3();
            person.joints.iter_mut().for_each(turn);
            if let Some(rot) = &mut person.rotations {
                rot.root_translation.iter_mut().for_each(turn);
                let per_frame = rot.local.len().checked_div(frames).unwrap_or(0);
                for root in rot.local.iter_mut().step_by(per_frame.max(1)) {
                    *root = (q * root.as_dquat()).normalize().as_quat();
                }
            }
            grounding.tilt_deg = tilt.to_degrees() as f32;
        }
    }
    let heights: Vec<f32> = (0..frames)
        .map(|t| lower_toe(&person.joints, t).y)
        .filter(|y| y.is_finite())
        .collect();
    if let Some(h) = percentile(heights, GROUND_PERCENTILE) {
        let shift = GROUND_CLEARANCE_M - h;
        for p in &mut person.joints {
            p.y += shift;
        }
        if let Some(rot) = &mut person.rotations {
            rot.root_translation.iter_mut().for_each(|p| p.y += shift);
        }
        grounding.shift_m = shift;
    }
    grounding
}

/// The `q`-quantile (0–1, nearest rank below) of finite values; `None` when empty.
fn percentile(mut v: Vec<f32>, q: f64) -> Option<f32> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f32::total_cmp);
    let i = ((v.len() - 1) as f64 * q.clamp(0.0, 1.0)).floor() as usize;
    Some(v[i])
}

/// Length of the windows whose lowest foot samples stand for the floor, seconds.
const FLOOR_WINDOW_S: f64 = 1.0;
/// Fraction of each window's samples (the lowest) averaged into its floor point.
const FLOOR_LOW_FRACTION: f64 = 0.1;
/// Ridge weight of the floor slope, m²: slopes measured over less horizontal spread (standard
/// deviation) than ≈ 0.3 m shrink towards level.
const FLOOR_RIDGE_M2: f64 = 0.3 * 0.3;

/// Fit the floor `y = a·x + b·z + c` under per-frame foot samples: each window of
/// [`FLOOR_WINDOW_S`] gives one floor point (the mean of its [`FLOOR_LOW_FRACTION`] lowest
/// samples, so every part of the path counts once whatever the foot does in between); a
/// ridge-regularised least-squares plane through the points, refitted once without outliers
/// (residual beyond 3 robust standard deviations and 1 cm); the tilt capped at
/// [`MAX_LEVEL_TILT_DEG`]. Returns the unit normal (y > 0) and a point on the plane.
fn fit_floor(samples: &[DVec3], fps: f64) -> Option<(DVec3, DVec3)> {
    let window = if fps.is_finite() && fps > 0.0 {
        ((FLOOR_WINDOW_S * fps).round() as usize).max(1)
    } else {
        samples.len().max(1)
    };
    let points: Vec<DVec3> = samples
        .chunks(window)
        .filter(|c| c.len() * 2 >= window.min(samples.len()))
        .map(|chunk| {
            let mut c = chunk.to_vec();
            c.sort_by(|u, v| u.y.total_cmp(&v.y));
            let k = ((c.len() as f64 * FLOOR_LOW_FRACTION).ceil() as usize).clamp(1, c.len());
            c[..k].iter().copied().sum::<DVec3>() / k as f64
        })
        .collect();
    let plane = |pts: &[DVec3]| -> Option<(f64, f64, DVec3)> {
        if pts.is_empty() {
            return None;
        }
        let n = pts.len() as f64;
        let centre = pts.iter().copied().sum::<DVec3>() / n;
        let (mut sxx, mut sxz, mut szz, mut sxy, mut szy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for p in pts {
            let d = *p - centre;
            sxx += d.x * d.x;
            sxz += d.x * d.z;
            szz += d.z * d.z;
            sxy += d.x * d.y;
            szy += d.z * d.y;
        }
        let ridge = FLOOR_RIDGE_M2 * n;
        let (m00, m01, m11) = (sxx + ridge, sxz, szz + ridge);
        let det = m00 * m11 - m01 * m01;
        if !(det.is_finite() && det > 0.0) {
            return None;
        }
        let a = (m11 * sxy - m01 * szy) / det;
        let b = (m00 * szy - m01 * sxy) / det;
        Some((a, b, centre))
    };
    let (mut a, mut b, mut centre) = plane(&points)?;
    let residual =
        |p: &DVec3, a: f64, b: f64, c: DVec3| p.y - c.y - a * (p.x - c.x) - b * (p.z - c.z);
    let mut abs: Vec<f32> = points
        .iter()
        .map(|p| residual(p, a, b, centre).abs() as f32)
        .collect();
    abs.sort_by(f32::total_cmp);
    let mad = f64::from(abs[abs.len() / 2]) * 1.4826;
    let limit = (3.0 * mad).max(0.01);
    let inliers: Vec<DVec3> = points
        .iter()
        .copied()
        .filter(|p| residual(p, a, b, centre).abs() <= limit)
        .collect();
    if inliers.len() < points.len()
        && let Some(refit) = plane(&inliers)
    {
        (a, b, centre) = refit;
    }
    let mut normal = DVec3::new(-a, 1.0, -b).normalize();
    let max = MAX_LEVEL_TILT_DEG.to_radians();
    if normal.angle_between(DVec3::Y) > max {
        let horizontal = DVec3::new(normal.x, 0.0, normal.z).normalize_or_zero();
        normal = DVec3::Y * max.cos() + horizontal * max.sin();
    }
    normal.is_finite().then_some((normal, centre))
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

/// Read a clip CSV file: one row of [`CMU_ROW_LEN`] values per non-empty line.
pub fn read_clip_csv(path: &Path) -> Result<Vec<Vec<f32>>, DataError> {
    parse_clip_csv(&read_text(path)?, path)
}

/// Parse clip CSV text; errors name `origin`, the frame and the (1-based) line and value.
pub fn parse_clip_csv(text: &str, origin: &Path) -> Result<Vec<Vec<f32>>, DataError> {
    parse_rows(text, origin, CMU_ROW_LEN)
}

fn parse_rows(text: &str, origin: &Path, width: usize) -> Result<Vec<Vec<f32>>, DataError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let (n, frame) = (i + 1, rows.len());
        let invalid = |message: String| DataError::invalid(origin, "row", Some(frame), message);
        let mut row = Vec::with_capacity(width);
        for (k, token) in line.split(',').enumerate() {
            let token = token.trim();
            let v: f32 = token.parse().map_err(|_| {
                invalid(format!(
                    "line {n}, value {}: cannot parse `{token}` as a number",
                    k + 1
                ))
            })?;
            if !v.is_finite() {
                return Err(invalid(format!(
                    "line {n}, value {}: `{token}` is not finite",
                    k + 1
                )));
            }
            row.push(v);
        }
        if row.len() != width {
            return Err(invalid(format!(
                "line {n} has {} values, expected {width} (root position 3 + {} joints × 3)",
                row.len(),
                (width - 3) / 3
            )));
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(DataError::invalid(
            origin,
            "row",
            None,
            "the clip has no rows",
        ));
    }
    Ok(rows)
}

/// The clip name of an archive member: the path without its extension and without the folders
/// above the first `train`/`test` component (else above a `cmu_mocap` folder, else a leading
/// `data/`). `None` for what is not a clip (`.txt`/`.csv`, no hidden `._` file).
pub fn clip_name(archive_path: &str) -> Option<String> {
    let path = archive_path.trim_start_matches("./");
    let (stem, ext) = path.rsplit_once('.')?;
    if !matches!(ext, "txt" | "csv") || stem.ends_with('/') || stem.is_empty() {
        return None;
    }
    let parts: Vec<&str> = stem.split('/').filter(|s| !s.is_empty()).collect();
    let file = parts.last()?;
    if file.starts_with("._") || parts.iter().any(|p| p.starts_with('.')) {
        return None;
    }
    let start = parts
        .iter()
        .position(|p| *p == "train" || *p == "test")
        .or_else(|| parts.iter().position(|p| *p == "cmu_mocap").map(|i| i + 1))
        .or_else(|| (parts.len() > 1 && parts[0] == "data").then_some(1))
        .unwrap_or(0);
    (start < parts.len()).then(|| parts[start..].join("/"))
}

/// The file stem of a converted clip: the name with `/` replaced by `-`.
pub fn flat_name(name: &str) -> String {
    name.replace('/', "-")
}

/// Order names with their digit runs compared as numbers (`walking_2` before `walking_10`).
fn natural_key(s: &str) -> Vec<(String, u64)> {
    let mut key = Vec::new();
    let mut text = String::new();
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        if c.is_ascii_digit() {
            let mut digits = String::from(c);
            while let Some(d) = chars.peek().filter(|d| d.is_ascii_digit()) {
                digits.push(*d);
                chars.next();
            }
            key.push((
                std::mem::take(&mut text),
                digits.parse().unwrap_or(u64::MAX),
            ));
        } else {
            text.push(c);
        }
    }
    key.push((text, 0));
    key
}

/// Walk the regular files of a `.tar.gz`, calling `visit(entry path, reader)` for each.
fn for_each_entry(
    tar_gz: &Path,
    mut visit: impl FnMut(&str, &mut dyn Read) -> Result<(), DataError>,
) -> Result<(), DataError> {
    let io = |e: std::io::Error| DataError::io(tar_gz, e);
    let file = std::fs::File::open(tar_gz).map_err(io)?;
    let gz = flate2::read::GzDecoder::new(std::io::BufReader::new(file));
    let mut archive = tar::Archive::new(gz);
    for entry in archive.entries().map_err(io)? {
        let mut entry = entry.map_err(io)?;
        if !entry.header().entry_type().is_file() {
            continue;
        }
        let path = entry.path().map_err(io)?.to_string_lossy().into_owned();
        visit(&path, &mut entry)?;
    }
    Ok(())
}

/// The clip names in a `.tar.gz` ([`clip_name`]), in natural order.
pub fn list_clips(tar_gz: &Path) -> Result<Vec<String>, DataError> {
    let mut names = Vec::new();
    for_each_entry(tar_gz, |path, _| {
        if let Some(name) = clip_name(path) {
            names.push(name);
        }
        Ok(())
    })?;
    names.sort_by_cached_key(|n| natural_key(n));
    names.dedup();
    Ok(names)
}

/// One clip read from an archive.
struct RawClip {
    name: String,
    entry: String,
    rows: Vec<Vec<f32>>,
}

fn read_raw_clips(tar_gz: &Path, names: &[&str]) -> Result<Vec<RawClip>, DataError> {
    let wanted: BTreeSet<&str> = names.iter().copied().collect();
    let mut found: HashMap<String, RawClip> = HashMap::new();
    for_each_entry(tar_gz, |path, reader| {
        let Some(name) = clip_name(path) else {
            return Ok(());
        };
        if !wanted.contains(name.as_str()) || found.contains_key(&name) {
            return Ok(());
        }
        let origin = tar_gz.join(path);
        let mut bytes = Vec::new();
        reader
            .read_to_end(&mut bytes)
            .map_err(|e| DataError::io(&origin, e))?;
        let text = String::from_utf8(bytes).map_err(|e| {
            DataError::parse(
                &origin,
                "text",
                format!("not valid UTF-8 (at byte {})", e.utf8_error().valid_up_to()),
            )
        })?;
        let rows = parse_clip_csv(&text, &origin)?;
        found.insert(
            name.clone(),
            RawClip {
                name,
                entry: path.to_string(),
                rows,
            },
        );
        Ok(())
    })?;
    let missing: Vec<String> = wanted
        .iter()
        .filter(|n| !found.contains_key(**n))
        .map(|n| format!("`{n}`"))
        .collect();
    if !missing.is_empty() {
        return Err(DataError::invalid(
            tar_gz,
            "clips",
            None,
            format!(
                "no clip {} in the archive; names look like `train/walking/walking_1` \
                 (see `list_clips`)",
                missing.join(", ")
            ),
        ));
    }
    let mut out = Vec::with_capacity(names.len());
    for (i, name) in names.iter().enumerate() {
        // Move each clip out at its last request, clone it for earlier repeats.
        let clip = if names[i + 1..].contains(name) {
            found.get(*name).map(|c| RawClip {
                name: c.name.clone(),
                entry: c.entry.clone(),
                rows: c.rows.clone(),
            })
        } else {
            found.remove(*name)
        };
        out.extend(clip);
    }
    Ok(out)
}

/// A clip's name and rows.
pub type NamedClip = (String, Vec<Vec<f32>>);

/// Read the named clips from a `.tar.gz` in one streaming pass; returned in the order of
/// `names`. A name not in the archive is an error that lists it.
pub fn read_clips_from_tar(tar_gz: &Path, names: &[&str]) -> Result<Vec<NamedClip>, DataError> {
    Ok(read_raw_clips(tar_gz, names)?
        .into_iter()
        .map(|c| (c.name, c.rows))
        .collect())
}

#[derive(Serialize)]
struct ClipIndex {
    credit: &'static str,
    terms: &'static str,
    source_archive: String,
    skeleton: String,
    source_fps: f64,
    fps: f64,
    joints: String,
    units: &'static str,
    ground: String,
    clip: Vec<ClipEntry>,
}

#[derive(Serialize)]
struct ClipEntry {
    name: String,
    file: String,
    source: String,
    source_frames: usize,
    frames: usize,
    fps: f64,
    duration_s: f64,
    floor_tilt_deg: f64,
    ground_shift_m: f64,
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// Convert the named clips: each to `<out_dir>/<flat_name>.npy` ([`flat_name`]), a `(T, 22, 3)`
/// f32 array resampled from [`CMU_CSV_FPS`] to `fps_out` (cubic, per joint), plus the index
/// `clips.toml` and `CREDITS.md`. Every clip is validated ([`clip_to_person`], then
/// [`validate_person`] at the source rate and after resampling) before anything is written; if
/// any fails, the error lists each failing clip with its reason and frame (a CSV frame, 0-based)
/// and no file is written. Returns the written files, clips first.
pub fn convert_clips(
    tar_gz: &Path,
    skeleton_json: &Path,
    names: &[&str],
    out_dir: &Path,
    fps_out: f64,
) -> Result<Vec<PathBuf>, DataError> {
    if !(fps_out.is_finite() && fps_out > 0.0) {
        return Err(DataError::invalid(
            out_dir,
            "fps_out",
            None,
            format!("the output frame rate {fps_out} must be finite and positive"),
        ));
    }
    let mut seen: HashMap<String, &str> = HashMap::new();
    for name in names {
        if let Some(other) = seen.insert(flat_name(name), name)
            && other != *name
        {
            return Err(DataError::invalid(
                out_dir,
                "clips",
                None,
                format!("clips `{other}` and `{name}` map to the same file name"),
            ));
        }
    }
    let skeleton = CmuSkeleton::from_json(skeleton_json)?;
    let mut unique: Vec<&str> = Vec::new();
    for n in names {
        if !unique.contains(n) {
            unique.push(n);
        }
    }
    let clips = read_raw_clips(tar_gz, &unique)?;
    let mut converted = Vec::new();
    let mut failures = Vec::new();
    let mut first_frame = None;
    for clip in &clips {
        let source = tar_gz.join(&clip.entry);
        let result = clip_to_person_grounded(&clip.name, &clip.rows, &skeleton)
            .map_err(|e| rename_path(e, &source))
            .and_then(|(person, grounding)| {
                // At the source rate first, so that a frame in the error is a CSV frame.
                validate_person(&source, "joints", &person)?;
                let person = resample_person(&person, CMU_CSV_FPS, fps_out);
                validate_person(&source, &format!("joints at {fps_out} fps"), &person)?;
                Ok((person, grounding))
            });
        match result {
            Ok(ok) => converted.push((clip, ok)),
            Err(e) => {
                if first_frame.is_none()
                    && let DataError::Invalid { frame, .. } = &e
                {
                    first_frame = *frame;
                }
                failures.push(format!("`{}`: {e}", clip.name));
            }
        }
    }
    if !failures.is_empty() {
        return Err(DataError::invalid(
            tar_gz,
            "clips",
            first_frame,
            format!(
                "{} of {} clips failed validation, nothing written: {}",
                failures.len(),
                clips.len(),
                failures.join("; ")
            ),
        ));
    }
    std::fs::create_dir_all(out_dir).map_err(|e| DataError::io(out_dir, e))?;
    let mut written = Vec::new();
    let mut entries = Vec::new();
    for (clip, (person, grounding)) in &converted {
        let file = format!("{}.npy", flat_name(&clip.name));
        let path = out_dir.join(&file);
        let frames = person.frames();
        let data: Vec<f32> = person.joints.iter().flat_map(|p| p.to_array()).collect();
        super::write_npy_f32(&path, &[frames, NUM_BODY_JOINTS, 3], &data)?;
        written.push(path);
        entries.push(ClipEntry {
            name: clip.name.clone(),
            file,
            source: clip.entry.clone(),
            source_frames: clip.rows.len(),
            frames,
            fps: fps_out,
            duration_s: round3((frames.saturating_sub(1)) as f64 / fps_out),
            floor_tilt_deg: round3(f64::from(grounding.tilt_deg)),
            ground_shift_m: round3(f64::from(grounding.shift_m)),
        });
    }
    let index = ClipIndex {
        credit: CMU_CREDIT,
        terms: CMU_TERMS,
        source_archive: file_name(tar_gz),
        skeleton: file_name(skeleton_json),
        source_fps: CMU_CSV_FPS,
        fps: fps_out,
        joints: format!("(T, 22, 3) f32, {}", JOINT_NAMES.join(", ")),
        units: "metres, right-handed, y up, ground y = 0, facing as captured",
        ground: format!(
            "floor levelled, then the {}th percentile of the lower toe height at {} m",
            (GROUND_PERCENTILE * 100.0).round(),
            GROUND_CLEARANCE_M
        ),
        clip: entries,
    };
    let text = toml::to_string(&index).map_err(|e| {
        DataError::invalid(out_dir.join("clips.toml"), "index", None, e.to_string())
    })?;
    let index_path = out_dir.join("clips.toml");
    write_atomic(
        &index_path,
        format!(
            "# CMU motion-capture clips converted by mochi (src/io/cmu.rs).\n# {CMU_CREDIT}\n\n\
             {text}"
        )
        .as_bytes(),
    )?;
    written.push(index_path);
    let credits_path = out_dir.join("CREDITS.md");
    write_atomic(
        &credits_path,
        credits_text(tar_gz, converted.len()).as_bytes(),
    )?;
    written.push(credits_path);
    Ok(written)
}

fn credits_text(tar_gz: &Path, count: usize) -> String {
    format!(
        "# CMU motion capture\n\n\
         {count} clips converted by mochi (`src/io/cmu.rs`) from `{}`: the exponential-map CSV \
         set of the CMU Graphics Lab Motion Capture Database as repackaged by \
         github.com/chaneyddtt/Convolutional-Sequence-to-Sequence-Model-for-Human-Dynamics \
         (repository MIT licence). Forward kinematics on its 38-joint skeleton, mapped to the 22 \
         SMPL/HumanML3D body joint positions (no SMPL model or data is used), metres, y up, \
         resampled from {CMU_CSV_FPS} fps; see `clips.toml`.\n\n\
         {CMU_CREDIT}\n\n\
         CMU terms: \"{CMU_TERMS}\"\n",
        file_name(tar_gz)
    )
}

/// `e` with its file replaced by `path` (the clip name becomes the archive member).
fn rename_path(e: DataError, path: &Path) -> DataError {
    match e {
        DataError::Invalid {
            field,
            frame,
            message,
            ..
        } => DataError::Invalid {
            path: path.to_path_buf(),
            field,
            frame,
            message,
        },
        other => other,
    }
}

/// A 22- or 52-joint person resampled per joint track (cubic), rotations dropped.
pub fn resample_person(person: &Person, fps_in: f64, fps_out: f64) -> Person {
    let nj = person.num_joints;
    let tracks: Vec<Vec<Vec3>> = (0..nj)
        .map(|j| resample_vec3(&person.track(j), fps_in, fps_out))
        .collect();
    let frames = tracks.first().map_or(0, Vec::len);
    Person {
        name: person.name.clone(),
        num_joints: nj,
        joints: (0..frames)
            .flat_map(|t| tracks.iter().map(move |tr| tr[t]))
            .collect(),
        rotations: None,
    }
}

#[cfg(test)]
#[path = "cmu_tests.rs"]
mod tests;
