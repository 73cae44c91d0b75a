//! The scene data model (SPEC §2): persons, an object trajectory and an object mesh.
//!
//! Conventions (SPEC §1): metres, seconds, radians; right-handed world, **y up**, ground y = 0.
//! Arrays are stored row-major: `joints[t * num_joints + j]`.

use glam::{Mat4, Quat, Vec3};
use serde::{Deserialize, Serialize};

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

/// Left foot joints (ankle, toe).
pub const LEFT_FOOT: [usize; 2] = [7, 10];
/// Right foot joints (ankle, toe).
pub const RIGHT_FOOT: [usize; 2] = [8, 11];
/// Ankle joints (left, right).
pub const ANKLES: [usize; 2] = [7, 8];
/// Toe ("foot") joints (left, right).
pub const TOES: [usize; 2] = [10, 11];
/// Wrist joints (left, right).
pub const WRISTS: [usize; 2] = [20, 21];
/// Head joint.
pub const HEAD: usize = 15;

/// Index of a joint by its HumanML3D name.
pub fn joint_index(name: &str) -> Option<usize> {
    JOINT_NAMES.iter().position(|n| *n == name)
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
