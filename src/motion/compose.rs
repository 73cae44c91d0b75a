//! The scene composer: ground-truth multi-person carry and handover scenes from real
//! single-person clips (SPEC §9).
//!
//! Every carrier gets a *slot*: where its pelvis stands relative to the object (object frame,
//! carriers walk along +z) and where each grasping hand holds the object. The object follows the
//! carriers in contact (the mean of their slot-predicted centres, smoothed); before the first and
//! after the last contact it rests where it was (on an unseen support at hand height). Arms are
//! placed on the object by two-bone IK — wrists 5 mm outside the surface, bone lengths kept —
//! with a 1 s blend into and out of each grasp (pre- and post-contact), so the contact phases are
//! known exactly.
//!
//! Layouts:
//! - `side-by-side`: two persons left and right of the object, one (near) hand each;
//! - `front-back`: one person in front, one behind, both hands each;
//! - `handover`: A carries alone (near hand), B joins, both hold for 0.5 s, A lets go and B
//!   carries on;
//! - `group`: 3 or 4 persons along the two long sides of a large object (a table).
//!
//! Side partners replay the same clip left–right mirrored, so they walk in step.

mod layout;

use crate::geom::mesh_query::MeshQuery;
use crate::motion::ik::two_bone;
use crate::scene::{Hand, Mesh, NUM_BODY_JOINTS, ObjectTrack, Person, Pose, Scene};
use crate::seed::{COMPOSE_JITTER_TAG, SplitMix, tagged};
use glam::{Quat, Vec3};
use layout::{layout_slots, normalize, place, smooth};
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// Which scene to compose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Layout {
    /// Two persons left and right of the object.
    SideBySide,
    /// One person in front of the object, one behind it.
    FrontBack,
    /// One person carries, a second one takes the object over.
    Handover,
    /// Three or four persons along the long sides.
    Group,
}

/// Composer parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct ComposeParams {
    /// The layout.
    pub layout: Layout,
    /// Persons of a `group` layout (3 or 4).
    pub persons: usize,
    /// Clear space between a carrier's pelvis and the object's side, metres.
    pub gap: f32,
    /// Random jitter of each grasp point along the object's surface, metres (seeded).
    pub grasp_jitter: f32,
    /// Keep at most this many frames.
    pub max_frames: Option<usize>,
}

impl Default for ComposeParams {
    fn default() -> Self {
        ComposeParams {
            layout: Layout::SideBySide,
            persons: 4,
            gap: 0.22,
            grasp_jitter: 0.03,
            max_frames: None,
        }
    }
}

/// A composed scene with its exact contact labels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// The scene.
    pub scene: Scene,
    /// Contact per person, per hand (0 left, 1 right), per frame.
    pub contact: Vec<[Vec<bool>; 2]>,
}

/// Why a scene cannot be composed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ComposeError {
    /// A clip is too short.
    #[error("clip `{name}` has {frames} frames; composing needs at least {needed} (2 s)")]
    TooShort {
        /// The clip.
        name: String,
        /// Its frames.
        frames: usize,
        /// Frames needed.
        needed: usize,
    },
    /// Not enough clips for the layout.
    #[error("layout `{layout:?}` needs {needed} clips, got {got}")]
    Clips {
        /// The layout.
        layout: Layout,
        /// Clips needed.
        needed: usize,
        /// Clips given.
        got: usize,
    },
    /// The object does not suit the layout.
    #[error("object: {0}")]
    Object(String),
    /// Parameters out of range.
    #[error("`{key}`: {message}")]
    Param {
        /// The key.
        key: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// Compose a ground-truth scene from clips (22 joints, metres, y up, feet on the ground).
///
/// `clips`: one clip for the carry layouts, two for `handover` (A, then B who takes over).
pub fn compose(
    clips: &[Person],
    fps: f64,
    mesh: &Mesh,
    p: &ComposeParams,
    seed: u64,
) -> Result<GroundTruth, ComposeError> {
    let needed_clips = if p.layout == Layout::Handover { 2 } else { 1 };
    if clips.len() < needed_clips {
        return Err(ComposeError::Clips {
            layout: p.layout,
            needed: needed_clips,
            got: clips.len(),
        });
    }
    if p.layout == Layout::Group && !(3..=4).contains(&p.persons) {
        return Err(ComposeError::Param {
            key: "persons",
            message: format!("a group has 3 or 4 persons, not {}", p.persons),
        });
    }
    let min_frames = (2.0 * fps).round() as usize;
    let mut norm: Vec<Person> = Vec::new();
    for c in &clips[..needed_clips] {
        if c.frames() < min_frames || c.num_joints != NUM_BODY_JOINTS {
            return Err(ComposeError::TooShort {
                name: c.name.clone(),
                frames: c.frames(),
                needed: min_frames,
            });
        }
        norm.push(normalize(c, fps));
    }
    let mut frames = norm[0].frames();
    if let Some(m) = p.max_frames {
        frames = frames.min(m.max(min_frames));
    }
    // Carriers walk along +z: turn the object so its longer horizontal side runs along z.
    let mesh = &long_side_along_z(mesh);
    let query = MeshQuery::new(mesh).map_err(|e| ComposeError::Object(e.to_string()))?;
    let (lo, hi) = query.bounds();
    let size = hi - lo;
    if size.max_element() > 3.0 {
        return Err(ComposeError::Object(format!(
            "{size} m is too large to carry"
        )));
    }
    let mut rng = SplitMix(tagged(seed, COMPOSE_JITTER_TAG));
    let slots = layout_slots(p, &norm, frames, fps, lo, hi, &mut rng)?;

    // Carriers' bodies before IK.
    let mut bodies: Vec<Vec<Vec3>> = slots
        .iter()
        .map(|s| place(&norm[s.clip], s, frames))
        .collect();
    let arm_len = |b: &[Vec3], h: usize| {
        let [s, e, w] = Hand::BOTH[h].arm_joints();
        (b[e] - b[s]).length() + (b[w] - b[e]).length()
    };
    // Object path: mean of the slot-predicted centres of the carriers in contact.
    let first = slots.iter().map(|s| s.contact.start).min().unwrap_or(0);
    let last = slots.iter().map(|s| s.contact.end).max().unwrap_or(frames);
    // Horizontal path: mean slot-predicted centre of the carriers in contact, smoothed.
    let frame_of =
        |body: &[Vec3], t: usize| body[t * NUM_BODY_JOINTS..(t + 1) * NUM_BODY_JOINTS].to_vec();
    let clamp_t = |t: usize| t.clamp(first, last.saturating_sub(1));
    let mut centre: Vec<Vec3> = (0..frames)
        .map(|t| {
            let tt = clamp_t(t);
            let (mut sum, mut n) = (Vec3::ZERO, 0.0f32);
            for (s, body) in slots.iter().zip(&bodies) {
                if s.contact.contains(&tt) {
                    let f0 = body[tt * NUM_BODY_JOINTS];
                    sum += Vec3::new(f0.x - s.offset.x, 0.0, f0.z - s.offset.z);
                    n += 1.0;
                }
            }
            sum / n.max(1.0)
        })
        .collect();
    centre = smooth(&centre, 0.15 * fps as f32);
    // Height: arms hanging (0.78 of the arm's length below the shoulder) where the grasp
    // allows, never lower than a comfortable reach (0.95 of the arm) from each shoulder.
    let mut preferred = vec![0.0f32; frames];
    let mut lowest = vec![f32::NEG_INFINITY; frames];
    for t in 0..frames {
        let tt = clamp_t(t);
        let mut pref = f32::INFINITY;
        for (s, body) in slots.iter().zip(&bodies) {
            if !s.contact.contains(&tt) {
                continue;
            }
            let f = frame_of(body, tt);
            for (h, g) in s.grasp.iter().enumerate() {
                let Some(g) = g else { continue };
                let shoulder = f[Hand::BOTH[h].shoulder_joint()];
                let len = arm_len(&f, h);
                pref = pref.min(shoulder.y - 0.78 * len - g.y);
                let target = centre[t] + Vec3::new(g.x, 0.0, g.z);
                let horiz = Vec3::new(target.x - shoulder.x, 0.0, target.z - shoulder.z).length();
                let reach = 0.95 * len;
                let drop = (reach * reach - horiz * horiz).max(0.0025).sqrt();
                lowest[t] = lowest[t].max(shoulder.y - drop - g.y);
            }
        }
        preferred[t] = if pref.is_finite() { pref } else { 0.0 };
    }
    let raw: Vec<Vec3> = (0..frames)
        .map(|t| Vec3::new(0.0, preferred[t].max(lowest[t]), 0.0))
        .collect();
    let smooth_y = smooth(&raw, 0.15 * fps as f32);
    let lift = (0..frames)
        .map(|t| lowest[t] - smooth_y[t].y)
        .fold(0.0f32, f32::max);
    for (t, c) in centre.iter_mut().enumerate() {
        c.y = (smooth_y[t].y + lift).max(0.0);
    }
    let poses: Vec<Pose> = centre
        .iter()
        .map(|c| Pose {
            rotation: Quat::IDENTITY,
            translation: *c,
        })
        .collect();

    // Arms onto the grasp points.
    let ramp = fps.round() as usize;
    let mut contact = Vec::new();
    for (s, body) in slots.iter().zip(bodies.iter_mut()) {
        let mut labels = [vec![false; frames], vec![false; frames]];
        for (h, grasp) in s.grasp.iter().enumerate() {
            let Some(g) = grasp else { continue };
            let g = surface_target(&query, *g);
            for t in 0..frames {
                let w = blend_weight(t, &s.contact, ramp);
                if w <= 0.0 {
                    continue;
                }
                labels[h][t] = s.contact.contains(&t);
                let f = &mut body[t * NUM_BODY_JOINTS..(t + 1) * NUM_BODY_JOINTS];
                let [js, je, jw] = Hand::BOTH[h].arm_joints();
                let target = f[jw].lerp(poses[t].transform_point(g), w);
                let (e, wr) = two_bone(f[js], f[je], f[jw], target);
                f[je] = e;
                f[jw] = wr;
            }
        }
        contact.push(labels);
    }
    let persons = bodies
        .into_iter()
        .enumerate()
        .map(|(i, joints)| Person {
            name: ["a", "b", "c", "d"]
                .get(i)
                .map_or_else(|| format!("p{i}"), |s| s.to_string()),
            num_joints: NUM_BODY_JOINTS,
            joints,
            rotations: None,
        })
        .collect();
    Ok(GroundTruth {
        scene: Scene {
            fps,
            persons,
            object: ObjectTrack { poses },
            mesh: mesh.clone(),
            repaired_frames: Vec::new(),
        },
        contact,
    })
}

/// The mesh turned 90° about y when it is wider (x) than deep (z).
fn long_side_along_z(mesh: &Mesh) -> Mesh {
    let Some((lo, hi)) = mesh.bounds() else {
        return mesh.clone();
    };
    if hi.x - lo.x <= hi.z - lo.z {
        return mesh.clone();
    }
    Mesh {
        vertices: mesh
            .vertices
            .iter()
            .map(|v| Vec3::new(-v.z, v.y, v.x))
            .collect(),
        faces: mesh.faces.clone(),
    }
}

/// Grasp weight of frame `t`: 1 in contact, a smoothstep over `ramp` frames before and after.
fn blend_weight(t: usize, contact: &Range<usize>, ramp: usize) -> f32 {
    let ramp = ramp.max(1) as f32;
    let x = if contact.contains(&t) {
        return 1.0;
    } else if t < contact.start {
        1.0 - (contact.start - t) as f32 / ramp
    } else {
        1.0 - (t + 1 - contact.end) as f32 / ramp
    };
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Distance of a grasping wrist from the object surface (m).
const WRIST_CLEARANCE: f32 = 0.005;

/// The point [`WRIST_CLEARANCE`] outside the surface next to `g` (object frame): from the
/// closest surface point along the outward direction, which for a `g` on the surface (the
/// layouts put grasp points on the faces) is the normal of the closest face.
fn surface_target(q: &MeshQuery, g: Vec3) -> Vec3 {
    match q.project(g) {
        Some(s) => s.point + s.normal * WRIST_CLEARANCE,
        None => g,
    }
}

#[cfg(test)]
#[path = "compose_tests.rs"]
mod tests;
