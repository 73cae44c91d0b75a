//! `mochi bench dno`: the speed of Stage 2 on the committed default prior — one DNO step
//! (`dno_step_small_s`: the 10-step chain forward, the objectives, the backward to dL/dz and the
//! Adam update; 120 frames, batch 1) and one whole 6-s window (`window_s`: 500 steps, every
//! objective on, a second person for the interaction graph and collisions, wrist targets).

use super::objectives::J;
use super::optimise::{PriorParts, optimise_window};
use super::params::DnoParams;
use super::targets::Track;
use crate::scene::{KINEMATIC_CHAINS, Person, Pose};
use glam::{Quat, Vec3};
use std::sync::Mutex;
use std::time::Instant;

/// A person walking along +z at 1 m/s with swinging legs, `frames` frames at `fps`, offset `x`
/// to the side (bones 0.2 m along the HumanML3D raw offsets, pelvis 0.9 m up).
pub fn synthetic_walk(name: &str, frames: usize, fps: f32, x: f32) -> Person {
    let mut rest = vec![Vec3::ZERO; J];
    rest[0] = Vec3::new(0.0, 0.9, 0.0);
    for chain in KINEMATIC_CHAINS {
        for w in chain.windows(2) {
            rest[w[1]] = rest[w[0]] + 0.2 * Vec3::from_array(crate::features::RAW_OFFSETS[w[1]]);
        }
    }
    let joints = (0..frames)
        .flat_map(|t| {
            let time = t as f32 / fps;
            let phase = time * 12.0;
            rest.iter()
                .enumerate()
                .map(|(j, p)| {
                    let swing = if [4, 7, 10].contains(&j) {
                        0.05 * phase.sin()
                    } else if [5, 8, 11].contains(&j) {
                        -0.05 * phase.sin()
                    } else {
                        0.0
                    };
                    *p + Vec3::new(x, 0.0, time + swing)
                })
                .collect::<Vec<_>>()
        })
        .collect();
    Person {
        name: name.into(),
        num_joints: J,
        joints,
        rotations: None,
    }
}

/// The figures of [`bench_dno`], seconds.
#[derive(Clone, Copy, Debug)]
pub struct DnoFigures {
    /// Median of one DNO step.
    pub step_s: f64,
    /// One window of `steps` steps.
    pub window_s: f64,
    /// Steps of the window.
    pub steps: usize,
}

/// Time one window of `p.steps` steps (window 120 at 20 fps) through `prior`.
pub fn bench_dno(
    prior: &PriorParts,
    p: &DnoParams,
) -> Result<DnoFigures, super::optimise::OptimiseError> {
    let n = p.window;
    let a = synthetic_walk("a", n + 1, p.fps as f32, 0.0);
    let b = synthetic_walk("b", n + 1, p.fps as f32, 0.6);
    let contact = (0..n)
        .map(|f| {
            let w = a.joint(f, crate::scene::WRISTS[1]);
            [None, Some(w + Vec3::new(0.05, 0.0, 0.0))]
        })
        .collect();
    let track = Track {
        frames: n + 1,
        input: a.joints.clone(),
        contact,
        root_relative: vec![false; n + 1],
        others: vec![super::objectives::Other {
            joints: b.joints.clone(),
            input: b.joints.clone(),
            collide: true,
        }],
        poses: vec![
            Pose {
                rotation: Quat::IDENTITY,
                translation: Vec3::ZERO
            };
            n + 1
        ],
        contact_frames: n,
    };
    let targets = track.window(0, n, None);
    let stamps = Mutex::new(Vec::with_capacity(p.steps + 1));
    let start = Instant::now();
    if let Ok(mut s) = stamps.lock() {
        s.push(start);
    }
    let tick = || {
        if let Ok(mut s) = stamps.lock() {
            s.push(Instant::now());
        }
    };
    optimise_window(Some(prior), &a.joints, &targets, p, 0, &tick)?;
    let window_s = start.elapsed().as_secs_f64();
    let stamps = stamps.into_inner().unwrap_or_default();
    // Step i's time is stamps[i+1] − stamps[i]; the first interval also holds the inversion.
    let mut steps: Vec<f64> = stamps
        .windows(2)
        .skip(1)
        .map(|w| (w[1] - w[0]).as_secs_f64())
        .collect();
    steps.sort_by(f64::total_cmp);
    Ok(DnoFigures {
        step_s: steps.get(steps.len() / 2).copied().unwrap_or(window_s),
        window_s,
        steps: p.steps,
    })
}
