//! The scene data model (SPEC §2): persons, an object trajectory and an object mesh; the
//! 22-joint skeleton table (SPEC §1: names, chains, named indices, left/right pairs) and [`Hand`].
//! [`phases`] holds the contact phases the stages share.
//!
//! Conventions (SPEC §1): metres, seconds, radians; right-handed world, **y up**, ground y = 0.
//! Arrays are stored row-major: `joints[t * num_joints + j]`.

use glam::{Mat4, Quat, Vec3};
use serde::{Deserialize, Serialize};

pub mod phases;

/// Number of body joints (the 22 SMPL joints in HumanML3D order).
pub const NUM_BODY_JOINTS: usize = 22;
/// Number of joints of the body + hands layout (22 body + 15 left hand + 15 right hand).
pub const NUM_HAND_LAYOUT_JOINTS: usize = 52;

/// The 22 body joints in HumanML3D order.
pub const JOINT_NAMES: [&str; NUM_BODY_JOINTS] = [
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
];

/// Kinematic chains (MDM paramUtil).
pub const KINEMATIC_CHAINS: [&[usize]; 5] = [
    &[0, 2, 5, 8, 11],
    &[0, 1, 4, 7, 10],
    &[0, 3, 6, 9, 12, 15],
    &[9, 14, 17, 19, 21],
    &[9, 13, 16, 18, 20],
];

/// The fingers of the 52-joint layout in MANO order; each has 3 joints (base, middle, tip side).
pub const FINGER_NAMES: [&str; 5] = ["index", "middle", "pinky", "ring", "thumb"];

/// The bones of [`KINEMATIC_CHAINS`] as `(parent, child)` joint pairs, chain by chain.
pub fn body_bones() -> impl Iterator<Item = (usize, usize)> {
    KINEMATIC_CHAINS
        .iter()
        .flat_map(|chain| chain.windows(2).map(|w| (w[0], w[1])))
}

/// The bones of a person with `num_joints` joints per frame: the body's, then for the 52-joint
/// layout each hand's fingers (wrist → joint 1 → 2 → 3 of every finger, left hand first).
pub fn bones(num_joints: usize) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = body_bones().collect();
    if num_joints >= NUM_HAND_LAYOUT_JOINTS {
        for (side, wrist) in WRISTS.iter().enumerate() {
            for finger in 0..FINGER_NAMES.len() {
                let base = NUM_BODY_JOINTS + 15 * side + 3 * finger;
                out.extend([(*wrist, base), (base, base + 1), (base + 1, base + 2)]);
            }
        }
    }
    out
}

/// The name of joint `j` of the 52-joint layout: a body joint's HumanML3D name, or e.g.
/// `left_index1` / `right_thumb3`.
pub fn joint_name(j: usize) -> String {
    match j.checked_sub(NUM_BODY_JOINTS) {
        None => JOINT_NAMES[j].to_string(),
        Some(k) => format!(
            "{}_{}{}",
            if k < 15 { "left" } else { "right" },
            FINGER_NAMES[(k % 15) / 3],
            k % 3 + 1
        ),
    }
}

/// Joint indices by name (HumanML3D order, the names of [`JOINT_NAMES`]).
pub const PELVIS: usize = 0;
pub const LEFT_HIP: usize = 1;
pub const RIGHT_HIP: usize = 2;
pub const SPINE1: usize = 3;
pub const LEFT_KNEE: usize = 4;
pub const RIGHT_KNEE: usize = 5;
pub const SPINE2: usize = 6;
pub const LEFT_ANKLE: usize = 7;
pub const RIGHT_ANKLE: usize = 8;
pub const SPINE3: usize = 9;
/// The left toe joint (`left_foot`).
pub const LEFT_FOOT: usize = 10;
/// The right toe joint (`right_foot`).
pub const RIGHT_FOOT: usize = 11;
pub const NECK: usize = 12;
pub const LEFT_COLLAR: usize = 13;
pub const RIGHT_COLLAR: usize = 14;
pub const HEAD: usize = 15;
pub const LEFT_SHOULDER: usize = 16;
pub const RIGHT_SHOULDER: usize = 17;
pub const LEFT_ELBOW: usize = 18;
pub const RIGHT_ELBOW: usize = 19;
pub const LEFT_WRIST: usize = 20;
pub const RIGHT_WRIST: usize = 21;

/// Hip joints (left, right).
pub const HIPS: [usize; 2] = [LEFT_HIP, RIGHT_HIP];
/// Ankle joints (left, right).
pub const ANKLES: [usize; 2] = [LEFT_ANKLE, RIGHT_ANKLE];
/// Toe ("foot") joints (left, right).
pub const TOES: [usize; 2] = [LEFT_FOOT, RIGHT_FOOT];
/// Shoulder joints (left, right).
pub const SHOULDERS: [usize; 2] = [LEFT_SHOULDER, RIGHT_SHOULDER];
/// Elbow joints (left, right).
pub const ELBOWS: [usize; 2] = [LEFT_ELBOW, RIGHT_ELBOW];
/// Wrist joints (left, right).
pub const WRISTS: [usize; 2] = [LEFT_WRIST, RIGHT_WRIST];

/// Left/right joint pairs, swapped by a left–right mirror.
pub const MIRROR_PAIRS: [(usize, usize); 8] = [
    (LEFT_HIP, RIGHT_HIP),
    (LEFT_KNEE, RIGHT_KNEE),
    (LEFT_ANKLE, RIGHT_ANKLE),
    (LEFT_FOOT, RIGHT_FOOT),
    (LEFT_COLLAR, RIGHT_COLLAR),
    (LEFT_SHOULDER, RIGHT_SHOULDER),
    (LEFT_ELBOW, RIGHT_ELBOW),
    (LEFT_WRIST, RIGHT_WRIST),
];

/// Index of a joint by its HumanML3D name.
pub fn joint_index(name: &str) -> Option<usize> {
    JOINT_NAMES.iter().position(|n| *n == name)
}

/// A hand (or body side). Serialised as `"left"` / `"right"`; left first wherever hands are
/// listed or indexed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Hand {
    /// The left hand (wrist joint 20, elbow 18, shoulder 16).
    Left,
    /// The right hand (wrist joint 21, elbow 19, shoulder 17).
    Right,
}

impl Hand {
    /// Both hands, in index order.
    pub const BOTH: [Hand; 2] = [Hand::Left, Hand::Right];

    /// 0 for the left hand, 1 for the right.
    pub fn index(self) -> usize {
        match self {
            Hand::Left => 0,
            Hand::Right => 1,
        }
    }

    /// The other hand.
    pub fn other(self) -> Hand {
        match self {
            Hand::Left => Hand::Right,
            Hand::Right => Hand::Left,
        }
    }

    /// The wrist joint index.
    pub fn wrist_joint(self) -> usize {
        WRISTS[self.index()]
    }

    /// The elbow joint index.
    pub fn elbow_joint(self) -> usize {
        ELBOWS[self.index()]
    }

    /// The shoulder joint index.
    pub fn shoulder_joint(self) -> usize {
        SHOULDERS[self.index()]
    }

    /// The arm's joints: shoulder, elbow, wrist.
    pub fn arm_joints(self) -> [usize; 3] {
        [
            self.shoulder_joint(),
            self.elbow_joint(),
            self.wrist_joint(),
        ]
    }
}

/// Local joint rotations of a person, when the input carried them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LocalRotations {
    /// Root translation per frame, `T`.
    pub root_translation: Vec<Vec3>,
    /// Local rotation of every joint per frame, `T × J` row-major (joint 0 = global root rotation).
    pub local: Vec<Quat>,
}

/// One person's motion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Person {
    /// A name unique within the scene.
    pub name: String,
    /// Number of joints per frame: 22 (body) or 52 (body + hands).
    pub num_joints: usize,
    /// Joint positions, `T × num_joints` row-major, metres, world frame.
    pub joints: Vec<Vec3>,
    /// Optional local rotations.
    pub rotations: Option<LocalRotations>,
}

impl Person {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.joints.len().checked_div(self.num_joints).unwrap_or(0)
    }

    /// The joints of frame `t`, `num_joints` long.
    pub fn frame(&self, t: usize) -> &[Vec3] {
        &self.joints[t * self.num_joints..(t + 1) * self.num_joints]
    }

    /// Position of joint `j` at frame `t`.
    pub fn joint(&self, t: usize, j: usize) -> Vec3 {
        self.joints[t * self.num_joints + j]
    }

    /// Trajectory of joint `j`, `T` long.
    pub fn track(&self, j: usize) -> Vec<Vec3> {
        (0..self.frames()).map(|t| self.joint(t, j)).collect()
    }
}

/// A rigid pose, object-to-world: `x_world = rotation * x_object + translation`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Unit quaternion.
    pub rotation: Quat,
    /// Translation, metres.
    pub translation: Vec3,
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Pose = Pose {
        rotation: Quat::IDENTITY,
        translation: Vec3::ZERO,
    };

    /// The 4×4 homogeneous matrix of this pose.
    pub fn to_mat4(&self) -> Mat4 {
        Mat4::from_rotation_translation(self.rotation, self.translation)
    }

    /// Apply the pose to a point in the object frame.
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        self.rotation * p + self.translation
    }

    /// Map a world point into the object frame.
    pub fn inverse_transform_point(&self, p: Vec3) -> Vec3 {
        self.rotation.inverse() * (p - self.translation)
    }
}

/// The object trajectory: one pose per frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectTrack {
    /// Object-to-world pose per frame, `T`.
    pub poses: Vec<Pose>,
}

/// A triangle mesh in its canonical (object) frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mesh {
    /// Vertex positions, metres.
    pub vertices: Vec<Vec3>,
    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub faces: Vec<[u32; 3]>,
}

impl Mesh {
    /// Axis-aligned bounds `(min, max)`; `None` for an empty mesh.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let first = *self.vertices.first()?;
        Some(
            self.vertices
                .iter()
                .fold((first, first), |(lo, hi), v| (lo.min(*v), hi.max(*v))),
        )
    }
}

/// A scene: the input of the pipeline, and (refined) its output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// Frames per second of every part.
    pub fps: f64,
    /// The persons, N ≥ 1.
    pub persons: Vec<Person>,
    /// The object trajectory, same length as every person.
    pub object: ObjectTrack,
    /// The object mesh in its canonical frame.
    pub mesh: Mesh,
    /// Object frames repaired by Stage 0 (sorted, unique); empty before cleanup.
    pub repaired_frames: Vec<u32>,
}

impl Scene {
    /// Number of frames (of the object trajectory, which every person matches).
    pub fn frames(&self) -> usize {
        self.object.poses.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_joints_match_the_name_table() {
        let named = [
            (PELVIS, "pelvis"),
            (LEFT_HIP, "left_hip"),
            (RIGHT_HIP, "right_hip"),
            (SPINE1, "spine1"),
            (LEFT_KNEE, "left_knee"),
            (RIGHT_KNEE, "right_knee"),
            (SPINE2, "spine2"),
            (LEFT_ANKLE, "left_ankle"),
            (RIGHT_ANKLE, "right_ankle"),
            (SPINE3, "spine3"),
            (LEFT_FOOT, "left_foot"),
            (RIGHT_FOOT, "right_foot"),
            (NECK, "neck"),
            (LEFT_COLLAR, "left_collar"),
            (RIGHT_COLLAR, "right_collar"),
            (HEAD, "head"),
            (LEFT_SHOULDER, "left_shoulder"),
            (RIGHT_SHOULDER, "right_shoulder"),
            (LEFT_ELBOW, "left_elbow"),
            (RIGHT_ELBOW, "right_elbow"),
            (LEFT_WRIST, "left_wrist"),
            (RIGHT_WRIST, "right_wrist"),
        ];
        for (j, name) in named {
            assert_eq!(JOINT_NAMES[j], name);
            assert_eq!(joint_index(name), Some(j));
        }
    }

    #[test]
    fn mirror_pairs_are_every_left_right_pair() {
        let mut pairs: Vec<(usize, usize)> = JOINT_NAMES
            .iter()
            .enumerate()
            .filter_map(|(l, n)| {
                joint_index(&format!("right_{}", n.strip_prefix("left_")?)).map(|r| (l, r))
            })
            .collect();
        pairs.sort();
        assert_eq!(pairs, MIRROR_PAIRS.to_vec());
        for h in Hand::BOTH {
            let side = if h == Hand::Left { "left" } else { "right" };
            assert_eq!(JOINT_NAMES[h.wrist_joint()], format!("{side}_wrist"));
            assert_eq!(JOINT_NAMES[h.elbow_joint()], format!("{side}_elbow"));
            assert_eq!(JOINT_NAMES[h.shoulder_joint()], format!("{side}_shoulder"));
            assert_eq!(h.other().other(), h);
        }
    }
}
