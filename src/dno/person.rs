//! One person's Stage 2: resample to the prior's rate, cut into overlapping windows, optimise
//! every window (in parallel; each has its own seed, so the result does not depend on the
//! thread count), blend the seams and resample back to the scene's rate.

use super::objectives::J;
use super::optimise::{OptimiseError, PriorParts, StepLog, optimise_window};
use super::params::{DnoParams, Mode};
use super::targets::person_track;
use super::windows::{blend, hold_pad, sample_frames, starts};
use crate::geom::sdf::SdfGrid;
use crate::grasp::Grasps;
use crate::scene::Scene;
use crate::scene::phases::ContactPhases;
use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// One window's record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowLog {
    /// Its first frame at the prior's rate.
    pub start: usize,
    /// One record per step, then the result's.
    pub steps: Vec<StepLog>,
}

/// A person after Stage 2.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RefinedPerson {
    /// Index in the scene.
    pub person: usize,
    /// Name in the scene.
    pub name: String,
    /// Refined body joints at the scene's rate, `T × 22`.
    pub joints: Vec<Vec3>,
    /// Frames `T`.
    pub frames: usize,
    /// Frames at the prior's rate.
    pub prior_frames: usize,
    /// Frames (prior's rate) with a contact target.
    pub contact_frames: usize,
    /// Per window, the optimisation record.
    pub windows: Vec<WindowLog>,
    /// What was switched off or adapted, in words.
    pub notes: Vec<String>,
}

/// The persons refined so far, in order: the output of a `dno` node (its own person last) and
/// the input of the next one.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RefinedPersons {
    /// The refined persons.
    pub persons: Vec<RefinedPerson>,
    /// What a node did not refine (e.g. a person index the scene does not have), in words.
    pub notes: Vec<String>,
    /// Whether the last entry of `persons` was refined by this node (false when it skipped).
    pub last_is_new: bool,
}

/// Errors of Stage 2 for one person.
#[derive(Debug, thiserror::Error)]
pub enum DnoError {
    /// The person index is not in the scene.
    #[error("person {person} is not in the scene ({count} persons)")]
    NoPerson {
        /// Requested index.
        person: usize,
        /// Persons in the scene.
        count: usize,
    },
    /// A joint is NaN or infinite.
    #[error("person {name} (index {person}), frame {frame}, joint {joint}: non-finite position")]
    NonFinite {
        /// Person index.
        person: usize,
        /// Person name.
        name: String,
        /// Frame.
        frame: usize,
        /// Joint.
        joint: usize,
    },
    /// The person has no frames.
    #[error("person {0} has no frames")]
    Empty(String),
    /// `mode = "prior"` without a prior.
    #[error("mode `prior` needs the prior")]
    NoPrior,
    /// A window failed.
    #[error("person {name}, window at frame {start}: {source}")]
    Window {
        /// Person name.
        name: String,
        /// Window start (prior's rate).
        start: usize,
        /// Cause.
        #[source]
        source: OptimiseError,
    },
}

/// Everything one person's refinement reads.
pub struct PersonJob<'a> {
    /// The (Stage 0-cleaned) scene.
    pub scene: &'a Scene,
    /// The contact phases of the scene.
    pub phases: Option<&'a ContactPhases>,
    /// The Stage 1 grasps.
    pub grasps: Option<&'a Grasps>,
    /// Earlier persons already refined.
    pub previous: &'a [&'a RefinedPerson],
    /// The object's SDF (for `col-object`).
    pub sdf: Option<&'a SdfGrid>,
    /// The prior (for `mode = "prior"`).
    pub prior: Option<&'a PriorParts>,
}

/// Refine person `p.person` of the job's scene.
pub fn refine_person(
    job: &PersonJob,
    p: &DnoParams,
    seed: u64,
    tick: &(dyn Fn() + Sync),
) -> Result<RefinedPerson, DnoError> {
    let p = &p.effective();
    let scene = job.scene;
    let count = scene.persons.len();
    let person = scene.persons.get(p.person).ok_or(DnoError::NoPerson {
        person: p.person,
        count,
    })?;
    let frames = person.frames();
    if frames == 0 {
        return Err(DnoError::Empty(person.name.clone()));
    }
    for (i, q) in person.joints.iter().enumerate() {
        if !q.is_finite() {
            return Err(DnoError::NonFinite {
                person: p.person,
                name: person.name.clone(),
                frame: i / person.num_joints.max(1),
                joint: i % person.num_joints.max(1),
            });
        }
    }
    if p.mode == Mode::Prior && job.prior.is_none() {
        return Err(DnoError::NoPrior);
    }
    let mut current: Vec<Option<&[Vec3]>> = vec![None; count];
    for r in job.previous {
        if r.person < count && r.person != p.person {
            current[r.person] = Some(&r.joints);
        }
    }
    let track = person_track(
        scene,
        p.person,
        job.phases,
        job.grasps,
        &current,
        p.fps,
        p.root_relative_distance,
    );
    let mut notes = Vec::new();
    let mut p = p.clone();
    if count == 1 && (p.ig_dir.value() > 0.0 || p.ig_vel.value() > 0.0) {
        // SPEC §6 single-person mode: the interaction graph is off.
        p.ig_dir.on = false;
        p.ig_vel.on = false;
        notes.push("one person: L_IG and person collision are off".to_string());
    }
    let p = &p;
    if track.contact_frames == 0 && p.contact.value() > 0.0 {
        notes.push("no contact target (no phase with a grasp): L_contact is inactive".to_string());
    }
    if count > 1 && !track.others.iter().any(|o| o.collide) && p.col.value() > 0.0 {
        notes.push("first person: person collision is inactive".to_string());
    }
    let padded = (track.frames + 1).max(p.window + 1);
    if track.frames < p.window {
        notes.push(format!(
            "{} frames at {} fps, shorter than one window: padded to {} by holding the last pose",
            track.frames, p.fps, p.window
        ));
    }
    let input = hold_pad(&track.input, padded);
    let sdf = if p.col_object.value() > 0.0 {
        job.sdf
    } else {
        None
    };
    if p.col_object.value() > 0.0 && job.sdf.is_none() {
        notes.push("col-object is on but no sdf input is connected: inactive".to_string());
    }
    let window_starts = starts(padded, p.window, p.overlap);
    let results: Vec<_> = window_starts
        .par_iter()
        .enumerate()
        .map(|(i, &start)| {
            let targets = track.window(start, p.window, sdf);
            let slice = &input[start * J..(start + p.window + 1) * J];
            let seed = crate::graph::plan::derive_seed(seed, "dno-window", &i.to_string());
            optimise_window(job.prior, slice, &targets, p, seed, tick)
                .map(|r| (start, r))
                .map_err(|source| DnoError::Window {
                    name: person.name.clone(),
                    start,
                    source,
                })
        })
        .collect();
    let mut blended_in = Vec::with_capacity(results.len());
    let mut windows = Vec::with_capacity(results.len());
    for r in results {
        let (start, w) = r?;
        windows.push(WindowLog {
            start,
            steps: w.log,
        });
        blended_in.push((start, w.joints));
    }
    let prior_joints = blend(&blended_in, track.frames, p.window, p.overlap);
    let joints = sample_frames(&prior_joints, J, p.fps, frames, scene.fps);
    Ok(RefinedPerson {
        person: p.person,
        name: person.name.clone(),
        joints,
        frames,
        prior_frames: track.frames,
        contact_frames: track.contact_frames,
        windows,
        notes,
    })
}
