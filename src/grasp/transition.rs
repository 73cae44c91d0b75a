//! Stage 1 transitions (SPEC §5 "Transitions"): per-frame hand poses of every person, from the
//! body-attached hand far from the object, through a proximity-driven closing *(HOIFHLI)* in the
//! pre-contact second, the object-attached grasp during contact, and the mirror-image opening in
//! the post-contact second.
//!
//! # Per hand and frame `t`
//! All hand poses `h ∈ R^51` are in the **object frame** (SPEC §1): wrist rotation vector, wrist
//! joint position, 15 finger rotation vectors of that side's asset (the left hand is the mirrored
//! asset, [`HandAsset::builtin`]).
//!
//! - **Free** (outside every pre/contact/post range of a phase that has a grasp): the
//!   *body-attached wrist* ([`body_wrist_rotation`]: position = the body's wrist joint, orientation
//!   from the forearm direction elbow → wrist plus a roll fixed by the body's facing, so that a
//!   hanging arm has the palm towards the thigh and the thumb forward, and arms held forward have
//!   the thumbs up and the palms facing each other), mapped into the object frame, with the **rest
//!   fingers** ([`RestFingers`]: the prior mean μ — a relaxed, slightly flexed hand — by default,
//!   or the flat MakeHuman rest pose).
//! - **Contact**: the phase's grasp `h`, copied bit for bit (constant in the object frame).
//! - **Pre** `[a, c)` before a contact `[c, e)`: a time parameter `x = (t − a + 1)/(c − a + 1)`
//!   (0 at the last free frame `a − 1`, 1 at the first contact frame `c`), eased by the C²
//!   smootherstep `s = 6x⁵ − 15x⁴ + 10x³`. **Post** `[e, b)`: `x = 1 − (t − e + 1)/(b − e + 1)`.
//!   - wrist: `p = lerp(p_body, p_grasp, s)`, `q = slerp(q_body, q_grasp, s_r)` (object frame)
//!     with `s_r = smootherstep(x / rotation-lead)`, `rotation-lead` = 0.7: the wrist has turned
//!     to the grasp orientation by 70 % of the closing (and keeps it for the first 30 % of the
//!     opening), so the final approach and the lift-off happen in the grasp orientation;
//!   - proximity: `d` = the smallest object SDF value over the asset's 100 palm vertices posed with
//!     that wrist and the rest fingers, clamped to `[0, D]`, `D = max-distance` = 0.15 m; `d_g`
//!     the same for the grasp's wrist. The proximity weight is
//!     `w_p = 1 − clamp((d − d_g)/(D − d_g), 0, 1)` (1 at the grasp, 0 from 15 cm on), so a
//!     fingertip grasp with the palm 2 cm off the surface still closes completely;
//!   - closing weight `w = s · w_p` (the time factor makes `w` reach 0 at the free frame, so the
//!     fingers are continuous even when the body wrist is already near the object);
//!   - fingers `θ = θ_rest + w (θ_grasp − θ_rest)` (componentwise on the rotation vectors).
//! - **No finger inside the object**: the tips and self-penetration keypoints of the pose are
//!   tested against the SDF. The threshold is `τ = −(clearance + g)`, `g ≥ 0` the depth of the
//!   grasp's own deepest tip/keypoint (so the grasp itself always passes and the first contact
//!   frame stays continuous). When a point is below `τ`, the weights `w·(1 − k/N)`, k = 1..N
//!   (`N = open-steps`; opening back towards the rest fingers) and the weights above
//!   `w` up to 1 in the same steps (towards the grasp, for a rest pose that is itself more flexed
//!   than the grasp); the clear one nearest to `w` is used (the more open one on a tie). When none is clear (the blended wrist itself puts the palm
//!   into the object, e.g. a noisy body wrist), the wrist is pushed out along the SDF gradient
//!   at the deepest point, at most [`MAX_PUSHES`] times; such frames are flagged in
//!   [`PersonHands::pushed`].
//!
//! A phase without a grasp in [`Grasps`] is treated as free (logged). When the hand's phases
//! come from a [`ContactPhases`] value the pre/post ranges never overlap, so every frame has one
//! state.
//!
//! # 52-joint world positions
//! `(T, 52, 3)`: the person's 22 body joints as given (not moved to the grasp wrist; Stage 2
//! does that), then hand joints 1..=15 (MANO order) of the left hand (22–36) and of the right hand
//! (37–51), posed by `h` and mapped to the world by the frame's object pose.

use std::ops::Bound;

use glam::{Mat3, Quat, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::{Grasps, PhaseGrasp};
use crate::geom::sdf::SdfGrid;
use crate::graph::step::{
    ParamError, check_count, check_non_negative, check_positive, check_range,
};
use crate::hand::{HandAsset, HandError, HandModels, NUM_JOINTS, POSE_DIM, PosedHand, forward};
use crate::scene::phases::ContactPhases;
use crate::scene::{
    Hand, LEFT_HIP, LEFT_SHOULDER, NUM_BODY_JOINTS, NUM_HAND_LAYOUT_JOINTS, Person, RIGHT_HIP,
    RIGHT_SHOULDER, Scene,
};

/// Number of finger components of `h` (15 joints × 3).
pub const FINGER_DIM: usize = 45;
/// Most wrist push-outs per frame when no finger weight clears the object.
pub const MAX_PUSHES: usize = 8;

/// The finger pose of a free hand.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestFingers {
    /// The pose prior's mean μ: relaxed, slightly flexed (the default).
    #[default]
    PriorMean,
    /// The flat MakeHuman rest pose (all finger rotations zero).
    Flat,
}

/// Parameters of the transitions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct TransitionParams {
    /// Palm distance (m) from which on the fingers stay at rest (*HOIFHLI*: 0.15).
    #[serde(default = "default_max_distance")]
    pub max_distance: f32,
    /// The free hand's fingers.
    #[serde(default)]
    pub rest: RestFingers,
    /// How far (m) a tip or keypoint may be inside the object beyond the grasp's own depth.
    #[serde(default = "default_clearance")]
    pub clearance: f32,
    /// Number of weights tried when opening the fingers back.
    #[serde(default = "default_open_steps")]
    pub open_steps: usize,
    /// Fraction of the transition time after which the wrist has its grasp orientation (pre) or
    /// before which it keeps it (post), in `(0, 1]`.
    #[serde(default = "default_rotation_lead")]
    pub rotation_lead: f32,
}

fn default_max_distance() -> f32 {
    0.15
}
fn default_clearance() -> f32 {
    0.001
}
fn default_open_steps() -> usize {
    10
}
fn default_rotation_lead() -> f32 {
    0.7
}

impl Default for TransitionParams {
    fn default() -> Self {
        Self {
            max_distance: default_max_distance(),
            rest: RestFingers::default(),
            clearance: default_clearance(),
            open_steps: default_open_steps(),
            rotation_lead: default_rotation_lead(),
        }
    }
}

impl TransitionParams {
    /// Checks the values, naming the key.
    pub fn check(&self) -> Result<(), ParamError> {
        check_positive("max-distance", self.max_distance)?;
        check_non_negative("clearance", self.clearance)?;
        check_range(
            "rotation-lead",
            self.rotation_lead,
            (Bound::Excluded(0.0), Bound::Included(1.0)),
        )?;
        check_count("open-steps", self.open_steps, 1..=1000)
    }
}

/// What a hand does at a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HandState {
    /// Body-attached, rest fingers.
    #[default]
    Free,
    /// Closing towards a grasp.
    Pre,
    /// Holding the grasp.
    Contact,
    /// Opening after a grasp.
    Post,
}

/// The hands of one person.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PersonHands {
    /// The person's name.
    pub name: String,
    /// Number of frames `T`.
    pub frames: usize,
    /// Hand poses, `T × 2 × 51` row-major (`[left, right]`), object frame (SPEC §1).
    pub hands: Vec<f32>,
    /// World joint positions, `T × 52 × 3` row-major (22 body, 15 left, 15 right finger joints).
    pub joints52: Vec<f32>,
    /// Applied closing weight per frame and hand, `T × [left, right]` (1 during contact).
    pub closing: Vec<[f32; 2]>,
    /// State per frame and hand, `T × [left, right]`.
    pub states: Vec<[HandState; 2]>,
    /// Whether the wrist had to be pushed out of the object, `T × [left, right]`.
    pub pushed: Vec<[bool; 2]>,
}

impl PersonHands {
    /// The pose of `hand` at frame `t` (51 values).
    pub fn pose(&self, t: usize, hand: Hand) -> &[f32] {
        let o = (t * 2 + hand.index()) * POSE_DIM;
        &self.hands[o..o + POSE_DIM]
    }

    /// World position of layout joint `j` (0..52) at frame `t`.
    pub fn joint(&self, t: usize, j: usize) -> Vec3 {
        let o = (t * NUM_HAND_LAYOUT_JOINTS + j) * 3;
        Vec3::from_slice(&self.joints52[o..o + 3])
    }
}

/// The hands of every person of a scene (the output of the `hands` step).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SceneHands {
    /// One entry per scene person, in order.
    pub persons: Vec<PersonHands>,
}

/// Why the transitions could not be built.
#[derive(Debug, Error)]
pub enum TransitionError {
    /// The hand asset or kinematics failed.
    #[error("hand model: {0}")]
    Hand(#[from] HandError),
    /// The inputs do not fit together.
    #[error("{0}")]
    Shape(String),
    /// A grasp is unusable.
    #[error("grasp of person {person} `{hand:?}` phase {phase}: {msg}")]
    Grasp {
        person: usize,
        hand: Hand,
        phase: usize,
        msg: String,
    },
    /// A body joint is not finite.
    #[error("person `{person}` frame {frame}: joint {joint} is not finite")]
    NonFinite {
        person: String,
        frame: usize,
        joint: usize,
    },
}

/// C² smootherstep `6x⁵ − 15x⁴ + 10x³` of `x` clamped to `[0, 1]`.
pub fn smootherstep(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (x * (6.0 * x - 15.0) + 10.0)
}

/// World rotation of the body-attached wrist of `hand` (maps that side's rest wrist-local axes to
/// the world) from one frame of body joints (`frame.len() ≥ 22`, HumanML3D order).
///
/// With `d` = unit forearm direction (elbow → wrist), `L` = the person's left (hips and
/// shoulders, right → left, made horizontal; `+x` when degenerate) and `F = L × up` the facing:
/// the thumb axis (local `+z`) is `d × L`, with `F` blended in when `|d × L| < 0.5` (an arm held
/// sideways), orthogonalised against `d`; the finger axis is `−d` for the right hand (local `−x`
/// points to the fingers) and `+d` for the mirrored left; `y = z × x`.
pub fn body_wrist_rotation(frame: &[Vec3], hand: Hand) -> Quat {
    let up = Vec3::Y;
    let flat = |v: Vec3| Vec3::new(v.x, 0.0, v.z);
    let left =
        flat((frame[LEFT_HIP] - frame[RIGHT_HIP]) + (frame[LEFT_SHOULDER] - frame[RIGHT_SHOULDER]))
            .normalize_or(Vec3::X);
    let facing = left.cross(up);
    let d = (frame[hand.wrist_joint()] - frame[hand.elbow_joint()]).normalize_or(-up);
    let raw = d.cross(left);
    let mut thumb = raw + (0.5 - raw.length()).max(0.0) * facing;
    thumb = (thumb - d * d.dot(thumb)).normalize_or(d.any_orthonormal_vector());
    let x = match hand {
        Hand::Right => -d,
        Hand::Left => d,
    };
    let y = thumb.cross(x);
    Quat::from_mat3(&Mat3::from_cols(x, y, thumb)).normalize()
}

/// A pose from a wrist rotation, wrist position and 45 finger values.
pub fn compose_pose(rotation: Quat, position: Vec3, fingers: &[f32]) -> [f32; POSE_DIM] {
    let mut h = [0.0f32; POSE_DIM];
    h[0..3].copy_from_slice(&rotation.to_scaled_axis().to_array());
    h[3..6].copy_from_slice(&position.to_array());
    h[6..].copy_from_slice(&fingers[..FINGER_DIM]);
    h
}

/// The rest fingers (45 values) of `asset` for `rest`.
pub fn rest_fingers(asset: &HandAsset, rest: RestFingers) -> Result<[f32; FINGER_DIM], HandError> {
    match rest {
        RestFingers::Flat => Ok([0.0; FINGER_DIM]),
        RestFingers::PriorMean => asset.prior.mean.as_slice().try_into().map_err(|_| {
            HandError::Pose(format!(
                "the prior mean has {} values, expected {FINGER_DIM}",
                asset.prior.mean.len()
            ))
        }),
    }
}

/// Smallest SDF value of the palm vertices of a posed hand, clamped to `[0, max]`.
pub fn palm_distance(asset: &HandAsset, posed: &PosedHand, sdf: &SdfGrid, max: f32) -> f32 {
    asset
        .palm_vertices
        .iter()
        .filter_map(|&i| posed.vertices.get(i as usize))
        .map(|&v| sdf.sample(v))
        .fold(f32::INFINITY, f32::min)
        .clamp(0.0, max)
}

/// The points tested for penetration: fingertips then keypoint centres of a posed hand.
pub fn finger_points(posed: &PosedHand) -> impl Iterator<Item = Vec3> + '_ {
    posed.tips.iter().chain(&posed.keypoints).copied()
}

/// The deepest tested point of a posed hand: `(sdf value, point)`.
pub fn deepest_point(posed: &PosedHand, sdf: &SdfGrid) -> (f32, Vec3) {
    finger_points(posed)
        .map(|p| (sdf.sample(p), p))
        .fold(
            (f32::INFINITY, Vec3::ZERO),
            |a, b| if b.0 < a.0 { b } else { a },
        )
}

/// A grasp prepared for blending.
#[derive(Clone, Debug)]
pub struct GraspTarget {
    /// The grasp pose.
    pub h: [f32; POSE_DIM],
    /// Its wrist rotation.
    pub rotation: Quat,
    /// Its wrist position (object frame).
    pub position: Vec3,
    /// `d_g`: its palm distance with the rest fingers.
    pub palm_distance: f32,
    /// `τ`: the penetration threshold of every blended pose.
    pub threshold: f32,
}

impl GraspTarget {
    /// Prepares `h` (object frame) for blending with `rest` fingers.
    pub fn new(
        asset: &HandAsset,
        h: [f32; POSE_DIM],
        rest: &[f32; FINGER_DIM],
        sdf: &SdfGrid,
        params: &TransitionParams,
    ) -> Result<Self, HandError> {
        let rotation = Quat::from_scaled_axis(Vec3::new(h[0], h[1], h[2]));
        let position = Vec3::new(h[3], h[4], h[5]);
        let open = forward(asset, &compose_pose(rotation, position, rest))?;
        let grasp = forward(asset, &h)?;
        let depth = (-deepest_point(&grasp, sdf).0).max(0.0);
        Ok(Self {
            h,
            rotation,
            position,
            palm_distance: palm_distance(asset, &open, sdf, params.max_distance),
            threshold: -(params.clearance + depth),
        })
    }
}

/// One blended frame: the pose, the applied closing weight and whether the wrist was pushed.
#[derive(Clone, Debug)]
pub struct Blended {
    /// The pose (object frame).
    pub h: [f32; POSE_DIM],
    /// The applied closing weight.
    pub weight: f32,
    /// Whether the wrist was pushed out of the object.
    pub pushed: bool,
}

/// The transition pose at time `x ∈ [0, 1]` (0 free, 1 grasp) between the body-attached wrist
/// (`body_rotation`, `body_position`, object frame) and `target` (see the module documentation).
pub fn blend(
    asset: &HandAsset,
    sdf: &SdfGrid,
    params: &TransitionParams,
    rest: &[f32; FINGER_DIM],
    target: &GraspTarget,
    (body_rotation, body_position): (Quat, Vec3),
    x: f32,
) -> Result<Blended, HandError> {
    let s_rot = smootherstep(x / params.rotation_lead);
    let s = smootherstep(x);
    let rotation = body_rotation.slerp(target.rotation, s_rot).normalize();
    let mut position = body_position.lerp(target.position, s);
    let open = forward(asset, &compose_pose(rotation, position, rest))?;
    let d = palm_distance(asset, &open, sdf, params.max_distance);
    let span = (params.max_distance - target.palm_distance).max(1e-6);
    let proximity = 1.0 - ((d - target.palm_distance) / span).clamp(0.0, 1.0);
    let wanted = s * proximity;
    let fingers_at = |w: f32| -> [f32; FINGER_DIM] {
        std::array::from_fn(|i| rest[i] + w * (target.h[6 + i] - rest[i]))
    };
    let n = params.open_steps;
    // Candidates: the wanted weight, then weights opening back towards the rest fingers and
    // closing up to the grasp, interleaved by distance from the wanted weight (opening first).
    let opening = (1..=n).map(|k| wanted * (1.0 - k as f32 / n as f32));
    let closing = (1..=n).map(|k| wanted + (1.0 - wanted) * k as f32 / n as f32);
    let mut candidates: Vec<f32> = std::iter::once(wanted)
        .chain(opening.zip(closing).flat_map(|(a, b)| [a, b]))
        .collect();
    candidates.sort_by(|a, b| {
        (a - wanted)
            .abs()
            .total_cmp(&(b - wanted).abs())
            .then(a.total_cmp(b))
    });
    for w in candidates {
        let h = compose_pose(rotation, position, &fingers_at(w));
        if deepest_point(&forward(asset, &h)?, sdf).0 >= target.threshold {
            return Ok(Blended {
                h,
                weight: w,
                pushed: false,
            });
        }
    }
    // No weight clears: push the wrist out with the wanted fingers.
    let fingers = fingers_at(wanted);
    let mut h = compose_pose(rotation, position, &fingers);
    for _ in 0..MAX_PUSHES {
        let (value, point) = deepest_point(&forward(asset, &h)?, sdf);
        if value >= target.threshold {
            break;
        }
        let g = sdf.gradient(point).normalize_or(Vec3::Y);
        position += g * (target.threshold - value + 1e-4);
        h = compose_pose(rotation, position, &fingers);
    }
    Ok(Blended {
        h,
        weight: wanted,
        pushed: true,
    })
}

/// Per frame of one hand: its state, the phase index and the time parameter `x`.
fn schedule(
    phases: &ContactPhases,
    grasps: &Grasps,
    person: usize,
    hand: Hand,
    frames: usize,
) -> Vec<(HandState, usize, f32)> {
    let mut out = vec![(HandState::Free, 0, 0.0); frames];
    for (k, phase) in phases.phases(person, hand).iter().enumerate() {
        if grasps.get(person, hand, k).is_none() {
            tracing::warn!(
                person,
                ?hand,
                phase = k,
                "no grasp for a contact phase: hand left free"
            );
            continue;
        }
        let (a, c) = (phase.pre.start, phase.contact.start);
        for t in phase.pre.frames().filter(|&t| t < frames) {
            out[t] = (HandState::Pre, k, (t + 1 - a) as f32 / (c + 1 - a) as f32);
        }
        for t in phase.contact.frames().filter(|&t| t < frames) {
            out[t] = (HandState::Contact, k, 1.0);
        }
        let (e, b) = (phase.post.start, phase.post.end);
        for t in phase.post.frames().filter(|&t| t < frames) {
            out[t] = (
                HandState::Post,
                k,
                1.0 - (t + 1 - e) as f32 / (b + 1 - e) as f32,
            );
        }
    }
    out
}

fn grasp_pose(g: &PhaseGrasp) -> Result<[f32; POSE_DIM], TransitionError> {
    let bad = |msg: String| TransitionError::Grasp {
        person: g.person,
        hand: g.hand,
        phase: g.phase,
        msg,
    };
    let h = g
        .pose()
        .ok_or_else(|| bad(format!("`h` has {} values, expected {POSE_DIM}", g.h.len())))?;
    if let Some(i) = h.iter().position(|v| !v.is_finite()) {
        return Err(bad(format!("`h[{i}]` is not finite")));
    }
    Ok(h)
}

/// The hands of one person (see the module documentation).
pub fn person_hands(
    scene: &Scene,
    person: usize,
    phases: &ContactPhases,
    grasps: &Grasps,
    sdf: &SdfGrid,
    params: &TransitionParams,
    assets: &[HandAsset; 2],
) -> Result<PersonHands, TransitionError> {
    let p: &Person = &scene.persons[person];
    let frames = scene.frames();
    if p.frames() != frames || p.num_joints < NUM_BODY_JOINTS {
        return Err(TransitionError::Shape(format!(
            "person `{}` has {} frames of {} joints; the object has {frames} frames and 22 joints are needed",
            p.name,
            p.frames(),
            p.num_joints
        )));
    }
    for t in 0..frames {
        if let Some(j) = p.frame(t)[..NUM_BODY_JOINTS]
            .iter()
            .position(|v| !v.is_finite())
        {
            return Err(TransitionError::NonFinite {
                person: p.name.clone(),
                frame: t,
                joint: j,
            });
        }
    }
    let mut hands = vec![0.0f32; frames * 2 * POSE_DIM];
    let mut joints52 = vec![0.0f32; frames * NUM_HAND_LAYOUT_JOINTS * 3];
    let mut closing = vec![[0.0f32; 2]; frames];
    let mut states = vec![[HandState::Free; 2]; frames];
    let mut pushed = vec![[false; 2]; frames];
    for t in 0..frames {
        for (j, v) in p.frame(t)[..NUM_BODY_JOINTS].iter().enumerate() {
            let o = (t * NUM_HAND_LAYOUT_JOINTS + j) * 3;
            joints52[o..o + 3].copy_from_slice(&v.to_array());
        }
    }
    for hand in Hand::BOTH {
        let asset = &assets[hand.index()];
        let rest = rest_fingers(asset, params.rest)?;
        let plan = schedule(phases, grasps, person, hand, frames);
        let mut targets: Vec<Option<GraspTarget>> = Vec::new();
        for k in 0..phases.phases(person, hand).len() {
            targets.push(match grasps.get(person, hand, k) {
                Some(g) => Some(GraspTarget::new(asset, grasp_pose(g)?, &rest, sdf, params)?),
                None => None,
            });
        }
        for (t, &(state, k, x)) in plan.iter().enumerate() {
            let pose = scene.object.poses[t];
            let inv = pose.rotation.inverse();
            let body = (
                (inv * body_wrist_rotation(p.frame(t), hand)).normalize(),
                pose.inverse_transform_point(p.joint(t, hand.wrist_joint())),
            );
            let (h, w) = match (state, targets.get(k).and_then(Option::as_ref)) {
                (HandState::Contact, Some(g)) => (g.h, 1.0),
                (HandState::Pre | HandState::Post, Some(g)) => {
                    let b = blend(asset, sdf, params, &rest, g, body, x)?;
                    pushed[t][hand.index()] = b.pushed;
                    (b.h, b.weight)
                }
                _ => (compose_pose(body.0, body.1, &rest), 0.0),
            };
            let o = (t * 2 + hand.index()) * POSE_DIM;
            hands[o..o + POSE_DIM].copy_from_slice(&h);
            closing[t][hand.index()] = w;
            states[t][hand.index()] = state;
            let posed = forward(asset, &h)?;
            let base = NUM_BODY_JOINTS + 15 * hand.index();
            for j in 1..NUM_JOINTS {
                let world = pose.transform_point(posed.joints[j]);
                let o = (t * NUM_HAND_LAYOUT_JOINTS + base + j - 1) * 3;
                joints52[o..o + 3].copy_from_slice(&world.to_array());
            }
        }
    }
    Ok(PersonHands {
        name: p.name.clone(),
        frames,
        hands,
        joints52,
        closing,
        states,
        pushed,
    })
}

/// The hands of every person of `scene` (persons in parallel, results in order).
pub fn scene_hands(
    scene: &Scene,
    phases: &ContactPhases,
    grasps: &Grasps,
    sdf: &SdfGrid,
    hands: &HandModels,
    params: &TransitionParams,
) -> Result<SceneHands, TransitionError> {
    if phases.hands.len() != scene.persons.len() {
        return Err(TransitionError::Shape(format!(
            "the contact phases cover {} persons, the scene has {}",
            phases.hands.len(),
            scene.persons.len()
        )));
    }
    let assets = &hands.hands;
    let persons = (0..scene.persons.len())
        .into_par_iter()
        .map(|i| person_hands(scene, i, phases, grasps, sdf, params, assets))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(SceneHands { persons })
}

#[cfg(test)]
#[path = "transition_tests.rs"]
mod tests;
