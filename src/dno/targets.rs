//! What one person's optimisation compares against, at the prior's frame rate: the input joints,
//! the wrist targets of the Stage 1 grasps carried by the (Stage 0) object, the frames where
//! `L_body` turns root-relative, and the other persons.

use super::objectives::{J, Other, Targets};
use super::windows::resample;
use crate::geom::sdf::SdfGrid;
use crate::grasp::Grasps;
use crate::motion::resample::resample_len;
use crate::scene::Hand;
use crate::scene::phases::ContactPhases;
use crate::scene::{ObjectTrack, Pose, Scene};
use glam::Vec3;

/// One person's targets over the whole sequence at the prior's rate.
#[derive(Clone, Debug, Default)]
pub struct Track {
    /// Frames at the prior's rate.
    pub frames: usize,
    /// Input joints, `frames × 22`.
    pub input: Vec<Vec3>,
    /// Wrist targets per frame `[left, right]`.
    pub contact: Vec<[Option<Vec3>; 2]>,
    /// Frames where `L_body` is root-relative.
    pub root_relative: Vec<bool>,
    /// The other persons, `frames × 22` each.
    pub others: Vec<Other>,
    /// The object poses per frame.
    pub poses: Vec<Pose>,
    /// Frames with a contact target.
    pub contact_frames: usize,
}

impl Track {
    /// The window `[start, start + len)` as objective targets (frames past the end hold the last
    /// frame).
    pub fn window<'a>(&self, start: usize, len: usize, sdf: Option<&'a SdfGrid>) -> Targets<'a> {
        let frame = |f: usize| (start + f).min(self.frames.saturating_sub(1));
        let joints = |src: &[Vec3]| -> Vec<Vec3> {
            (0..len)
                .flat_map(|f| src[frame(f) * J..(frame(f) + 1) * J].iter().copied())
                .collect()
        };
        Targets {
            frames: len,
            input: joints(&self.input),
            root_relative: (0..len).map(|f| self.root_relative[frame(f)]).collect(),
            contact: (0..len).map(|f| self.contact[frame(f)]).collect(),
            others: self
                .others
                .iter()
                .map(|o| Other {
                    joints: joints(&o.joints),
                    input: joints(&o.input),
                    collide: o.collide,
                })
                .collect(),
            object: sdf.map(|g| (g, (0..len).map(|f| self.poses[frame(f)]).collect())),
        }
    }
}

/// The object poses at `fps` ([`crate::motion::resample::resample_object`]), held at the last pose
/// to `frames` long.
fn object_at(track: &ObjectTrack, fps_in: f64, fps: f64, frames: usize) -> Vec<Pose> {
    let mut poses = crate::motion::resample::resample_object(track, fps_in, fps).poses;
    let last = poses.last().copied().unwrap_or(Pose {
        rotation: glam::Quat::IDENTITY,
        translation: Vec3::ZERO,
    });
    poses.resize(frames, last);
    poses
}

/// The targets of person `person` of `scene` at `fps`. `current[i]` is person `i`'s joints at the
/// scene's rate to use for the others: the refined motion of earlier persons (then they also
/// collide), `None` for the input.
pub fn person_track(
    scene: &Scene,
    person: usize,
    phases: Option<&ContactPhases>,
    grasps: Option<&Grasps>,
    current: &[Option<&[Vec3]>],
    fps: f64,
    root_relative_distance: f32,
) -> Track {
    let p = &scene.persons[person];
    let t_in = p.frames();
    let frames = resample_len(t_in, scene.fps, fps);
    let body = |joints: &[Vec3], n: usize| -> Vec<Vec3> {
        let nj = joints.len() / n.max(1);
        let body: Vec<Vec3> = (0..n)
            .flat_map(|f| joints[f * nj..f * nj + J].iter().copied())
            .collect();
        let mut r = resample(&body, J, scene.fps, fps);
        r.truncate(frames * J);
        r.resize(frames * J, r.last().copied().unwrap_or_default());
        r
    };
    let input = body(&p.joints, t_in);
    let poses = object_at(&scene.object, scene.fps, fps, frames);
    let mut contact = vec![[None, None]; frames];
    if let (Some(phases), Some(grasps)) = (phases, grasps) {
        for hand in Hand::BOTH {
            for (k, phase) in phases.phases(person, hand).iter().enumerate() {
                let Some(pose) = grasps.get(person, hand, k).and_then(|g| g.pose()) else {
                    continue;
                };
                let local = Vec3::new(pose[3], pose[4], pose[5]);
                for (f, slot) in contact.iter_mut().enumerate() {
                    let src = ((f as f64) * scene.fps / fps).round() as usize;
                    if phase.contact.contains(src) {
                        slot[hand.index()] = Some(poses[f].transform_point(local));
                    }
                }
            }
        }
    }
    let root_relative = (0..frames)
        .map(|f| {
            Hand::BOTH.iter().any(|h| {
                contact[f][h.index()].is_some_and(|target| {
                    input[f * J + h.wrist_joint()].distance(target) > root_relative_distance
                })
            })
        })
        .collect();
    let others = (0..scene.persons.len())
        .filter(|&i| i != person)
        .map(|i| {
            let o = &scene.persons[i];
            let input = body(&o.joints, o.frames());
            match current.get(i).copied().flatten() {
                Some(refined) => Other {
                    joints: body(refined, refined.len() / J),
                    input,
                    collide: true,
                },
                None => Other {
                    joints: input.clone(),
                    input,
                    collide: false,
                },
            }
        })
        .collect();
    let contact_frames = contact
        .iter()
        .filter(|c| c[0].is_some() || c[1].is_some())
        .count();
    Track {
        frames,
        input,
        contact,
        root_relative,
        others,
        poses,
        contact_frames,
    }
}
