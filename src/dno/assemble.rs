//! The result of Stage 2 as a scene: the refined bodies ([`refined_scene`]) and the Stage 1 hands
//! put on their wrists ([`assemble`]).
//!
//! During contact the hand keeps its optimised grasp (fingers and wrist rotation in the object
//! frame) but sits on the refined body's wrist: its wrist translation becomes the mean, over the
//! phase's contact frames, of the refined wrist in the object frame. The transitions then blend
//! between the refined body wrist and that placed grasp. What the refined wrist misses is not
//! hidden: [`MissRow`] gives, per contact frame and hand, its distance from Stage 1's target and
//! from the placed hand's wrist.

use super::RefinedPerson;
use crate::geom::sdf::SdfGrid;
use crate::grasp::Grasps;
use crate::grasp::transition::{SceneHands, TransitionError, TransitionParams, scene_hands};
use crate::hand::HandModels;
use crate::scene::Hand;
use crate::scene::phases::ContactPhases;
use crate::scene::{NUM_BODY_JOINTS, NUM_HAND_LAYOUT_JOINTS, Person, Scene};
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// `scene` with the bodies of `refined` (22 joints, no local rotations: they no longer match);
/// persons without a refined motion keep their input, and a note says so.
pub fn refined_scene(scene: &Scene, refined: &[&RefinedPerson]) -> (Scene, Vec<String>) {
    let mut out = scene.clone();
    let mut notes = Vec::new();
    for (i, person) in out.persons.iter_mut().enumerate() {
        match refined.iter().find(|r| r.person == i) {
            Some(r) if r.frames == person.frames() => {
                *person = Person {
                    name: person.name.clone(),
                    num_joints: NUM_BODY_JOINTS,
                    joints: r.joints.clone(),
                    rotations: None,
                };
            }
            Some(r) => notes.push(format!(
                "person `{}`: the refined motion has {} frames, the scene {}; input kept",
                person.name,
                r.frames,
                person.frames()
            )),
            None => notes.push(format!(
                "person `{}` was not refined: input kept",
                person.name
            )),
        }
    }
    (out, notes)
}

/// How far a refined wrist is from its hand during one contact frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MissRow {
    /// Person index.
    pub person: usize,
    /// Hand.
    pub hand: Hand,
    /// Frame.
    pub frame: usize,
    /// Distance of the refined wrist from Stage 1's grasp wrist (m).
    pub target: f32,
    /// Distance of the refined wrist from the placed hand's wrist (m): the gap a viewer sees.
    pub gap: f32,
}

/// Stage 2's result with hands.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Assembled {
    /// The scene with 52-joint persons (22 body + 15 + 15 finger joints).
    pub scene: Scene,
    /// Per person and frame the hand poses (object frame) and states.
    pub hands: SceneHands,
    /// The grasps as placed on the refined wrists (what the hand metrics measure).
    pub grasps: Grasps,
    /// One row per contact frame and hand.
    pub misses: Vec<MissRow>,
}

/// Put the hands of `grasps` on the refined bodies of `bodies` (see the module documentation).
pub fn assemble(
    bodies: &Scene,
    phases: &ContactPhases,
    grasps: &Grasps,
    sdf: &SdfGrid,
    models: &HandModels,
    params: &TransitionParams,
) -> Result<Assembled, TransitionError> {
    let mut placed = grasps.clone();
    let mut misses = Vec::new();
    for g in &mut placed.grasps {
        let Some(person) = bodies.persons.get(g.person) else {
            continue;
        };
        let h = g.pose().ok_or_else(|| TransitionError::Grasp {
            person: g.person,
            hand: g.hand,
            phase: g.phase,
            msg: format!("pose has {} values", g.h.len()),
        })?;
        let target = Vec3::new(h[3], h[4], h[5]);
        let frames: Vec<usize> = g
            .contact
            .frames()
            .filter(|&t| t < person.frames() && t < bodies.object.poses.len())
            .collect();
        if frames.is_empty() {
            continue;
        }
        let local: Vec<Vec3> = frames
            .iter()
            .map(|&t| {
                bodies.object.poses[t]
                    .inverse_transform_point(person.joint(t, g.hand.wrist_joint()))
            })
            .collect();
        let mean = local.iter().copied().sum::<Vec3>() / local.len() as f32;
        for (&t, l) in frames.iter().zip(&local) {
            misses.push(MissRow {
                person: g.person,
                hand: g.hand,
                frame: t,
                target: l.distance(target),
                gap: l.distance(mean),
            });
        }
        g.h[3..6].copy_from_slice(&mean.to_array());
    }
    misses.sort_by_key(|m| (m.person, m.frame, m.hand));
    let hands = scene_hands(bodies, phases, &placed, sdf, models, params)?;
    let mut scene = bodies.clone();
    for (person, h) in scene.persons.iter_mut().zip(&hands.persons) {
        person.num_joints = NUM_HAND_LAYOUT_JOINTS;
        person.joints = h.joints52.chunks_exact(3).map(Vec3::from_slice).collect();
        person.rotations = None;
    }
    Ok(Assembled {
        scene,
        hands,
        grasps: placed,
        misses,
    })
}

/// Per person and hand: contact frames, mean and max of [`MissRow::target`] and
/// [`MissRow::gap`] (cm) — the Markdown summary of the miss table.
pub fn miss_summary(misses: &[MissRow], persons: &[Person]) -> String {
    let mut out = String::from(
        "| person | hand | contact frames | target mean cm | target max cm | gap mean cm | gap max cm |\n|---|---|---:|---:|---:|---:|---:|\n",
    );
    for (i, p) in persons.iter().enumerate() {
        for hand in Hand::BOTH {
            let rows: Vec<&MissRow> = misses
                .iter()
                .filter(|m| m.person == i && m.hand == hand)
                .collect();
            if rows.is_empty() {
                continue;
            }
            let n = rows.len() as f32;
            let stat = |f: fn(&MissRow) -> f32| {
                let mean = rows.iter().map(|m| f(m)).sum::<f32>() / n;
                let max = rows.iter().map(|m| f(m)).fold(0.0f32, f32::max);
                (100.0 * mean, 100.0 * max)
            };
            let (tm, tx) = stat(|m| m.target);
            let (gm, gx) = stat(|m| m.gap);
            out.push_str(&format!(
                "| {} | {:?} | {} | {tm:.2} | {tx:.2} | {gm:.2} | {gx:.2} |\n",
                p.name,
                hand,
                rows.len()
            ));
        }
    }
    out
}
