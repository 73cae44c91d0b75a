//! The composer's carriers: each clip normalised (walking along +z, lateral drift removed),
//! where each carrier stands and holds the object in each layout (its [`Slot`]), and the clip
//! placed in the scene by its slot.

use super::{ComposeError, ComposeParams, Layout};
use crate::scene::{Hand, LEFT_HIP, MIRROR_PAIRS, NUM_BODY_JOINTS, PELVIS, Person, RIGHT_HIP};
use crate::seed::SplitMix;
use glam::{Quat, Vec3};
use std::ops::Range;

/// One carrier.
pub(super) struct Slot {
    pub(super) clip: usize,
    pub(super) mirror: bool,
    /// Pelvis position relative to the object centre (object frame, x and z used).
    pub(super) offset: Vec3,
    /// Grasp points (object frame) per hand.
    pub(super) grasp: [Option<Vec3>; 2],
    /// Frames in contact.
    pub(super) contact: Range<usize>,
    /// Frame shift of the clip (the clip's frame `t - shift` plays at scene frame `t`).
    pub(super) shift: isize,
}

pub(super) fn layout_slots(
    p: &ComposeParams,
    clips: &[Person],
    frames: usize,
    fps: f64,
    lo: Vec3,
    hi: Vec3,
    rng: &mut SplitMix,
) -> Result<Vec<Slot>, ComposeError> {
    let (moving, straight) = moving_span(&clips[0], fps, frames);
    let margin = (0.3 * fps).round() as usize;
    let moving_start = moving.start;
    let contact = moving.start.saturating_sub(margin).max(straight.start)
        ..(moving.end + margin).min(straight.end);
    let top = hi.y - 0.03;
    let mut jit = || (rng.unit() * 2.0 - 1.0) * p.grasp_jitter;
    let side = |x_face: f32, z: f32, hand: Hand, jz: f32| {
        let mut g = [None, None];
        g[hand.index()] = Some(Vec3::new(x_face, top, z + jz));
        g
    };
    let half = 0.5 * (hi.x - lo.x);
    if half > 0.8 && p.layout != Layout::Group {
        return Err(ComposeError::Object(format!(
            "{:.2} m wide: too wide for two carriers side by side (use `group`)",
            hi.x - lo.x
        )));
    }
    Ok(match p.layout {
        Layout::SideBySide => vec![
            Slot {
                clip: 0,
                mirror: false,
                offset: Vec3::new(lo.x - p.gap, 0.0, 0.0),
                grasp: side(lo.x, 0.0, Hand::Left, jit()),
                contact: contact.clone(),
                shift: 0,
            },
            Slot {
                clip: 0,
                mirror: true,
                offset: Vec3::new(hi.x + p.gap, 0.0, 0.0),
                grasp: side(hi.x, 0.0, Hand::Right, jit()),
                contact,
                shift: 0,
            },
        ],
        Layout::FrontBack => {
            let xh = (half - 0.03).clamp(0.05, 0.18);
            let y = top.min(lo.y + 0.5 * (hi.y - lo.y));
            vec![
                Slot {
                    clip: 0,
                    mirror: false,
                    offset: Vec3::new(0.0, 0.0, hi.z + 0.55 * p.gap),
                    grasp: [
                        Some(Vec3::new(xh + jit(), y, hi.z)),
                        Some(Vec3::new(-xh + jit(), y, hi.z)),
                    ],
                    contact: contact.clone(),
                    shift: 0,
                },
                Slot {
                    clip: 0,
                    mirror: true,
                    offset: Vec3::new(0.0, 0.0, lo.z - 0.7 * p.gap),
                    grasp: [
                        Some(Vec3::new(xh + jit(), y, lo.z)),
                        Some(Vec3::new(-xh + jit(), y, lo.z)),
                    ],
                    contact,
                    shift: 0,
                },
            ]
        }
        Layout::Group => {
            // Along each long side, carriers at least 0.6 m apart; who does not fit there
            // holds an end (front or back, both hands).
            let depth = hi.z - lo.z;
            let per_side = (((depth - 0.2) / 0.6).floor() as usize + 1).clamp(1, 2);
            let sides = (2 * per_side).min(p.persons);
            let left = sides.div_ceil(2);
            let right = sides - left;
            let zs = |n: usize| -> Vec<f32> {
                let mid = 0.5 * (lo.z + hi.z);
                match n {
                    0 => vec![],
                    1 => vec![mid],
                    _ => vec![mid - 0.3, mid + 0.3],
                }
            };
            let mut v = Vec::new();
            for z in zs(left) {
                v.push(Slot {
                    clip: 0,
                    mirror: false,
                    offset: Vec3::new(lo.x - p.gap, 0.0, z),
                    grasp: side(lo.x, z, Hand::Left, jit()),
                    contact: contact.clone(),
                    shift: 0,
                });
            }
            for z in zs(right) {
                v.push(Slot {
                    clip: 0,
                    mirror: true,
                    offset: Vec3::new(hi.x + p.gap, 0.0, z),
                    grasp: side(hi.x, z, Hand::Right, jit()),
                    contact: contact.clone(),
                    shift: 0,
                });
            }
            let xh = (half - 0.03).clamp(0.05, 0.18);
            let ends = [
                (hi.z, hi.z + 0.55 * p.gap, false),
                (lo.z, lo.z - 0.7 * p.gap, true),
            ];
            for (face, z, mirror) in ends.into_iter().take(p.persons - sides) {
                v.push(Slot {
                    clip: 0,
                    mirror,
                    offset: Vec3::new(0.0, 0.0, z),
                    grasp: [
                        Some(Vec3::new(xh + jit(), top, face)),
                        Some(Vec3::new(-xh + jit(), top, face)),
                    ],
                    contact: contact.clone(),
                    shift: 0,
                });
            }
            v
        }
        Layout::Handover => {
            // A carries from the start of its walk; B joins at 55 % of it, both hold 0.5 s.
            let span = contact.end.saturating_sub(contact.start);
            let t1 = contact.start + span * 55 / 100;
            let t2 = (t1 + (0.5 * fps).round() as usize).min(frames - 1);
            // B's clip starts walking so that it is in step with A at t1.
            let (b_moving, _) = moving_span(&clips[1], fps, clips[1].frames());
            let shift = moving_start as isize - b_moving.start as isize;
            vec![
                Slot {
                    clip: 0,
                    mirror: false,
                    offset: Vec3::new(lo.x - p.gap, 0.0, 0.0),
                    grasp: side(lo.x, 0.0, Hand::Left, jit()),
                    contact: contact.start..t2,
                    shift: 0,
                },
                Slot {
                    clip: 1,
                    mirror: true,
                    offset: Vec3::new(hi.x + p.gap, 0.0, 0.0),
                    grasp: side(hi.x, 0.0, Hand::Right, jit()),
                    contact: t1..frames,
                    shift,
                },
            ]
        }
    })
}

/// The frames a carrier can hold the object: `(moving, straight)` where `straight` is the
/// longest run of frames facing within 35° of +z (a carrier who turns lets go) and `moving` its
/// part in which the pelvis moves faster than 0.2 m/s.
fn moving_span(c: &Person, fps: f64, frames: usize) -> (Range<usize>, Range<usize>) {
    let n = frames.min(c.frames());
    let (s, e) = raw_moving_span(c, fps, frames);
    let facing_ok: Vec<bool> = (0..n)
        .map(|t| {
            let across = c.joint(t, LEFT_HIP) - c.joint(t, RIGHT_HIP);
            let fwd = across.cross(Vec3::Y);
            let fwd = Vec3::new(fwd.x, 0.0, fwd.z).normalize_or_zero();
            fwd.z > 35f32.to_radians().cos()
        })
        .collect();
    let mut best = 0..0;
    let mut t = 0;
    while t < n {
        if facing_ok[t] {
            let start = t;
            while t < n && facing_ok[t] {
                t += 1;
            }
            if t - start > best.len() {
                best = start..t;
            }
        } else {
            t += 1;
        }
    }
    if best.is_empty() {
        best = 0..n;
    }
    let moving = s.max(best.start)..e.min(best.end);
    if moving.is_empty() {
        (best.clone(), best)
    } else {
        (moving, best)
    }
}

fn raw_moving_span(c: &Person, fps: f64, frames: usize) -> (usize, usize) {
    let n = frames.min(c.frames());
    let speed = |t: usize| {
        let d = c.joint(t + 1, PELVIS) - c.joint(t, PELVIS);
        (d.x * d.x + d.z * d.z).sqrt() * fps as f32
    };
    let moving: Vec<bool> = (0..n.saturating_sub(1)).map(|t| speed(t) > 0.2).collect();
    let start = moving.iter().position(|m| *m).unwrap_or(0);
    let end = moving.iter().rposition(|m| *m).map_or(n, |e| e + 2).min(n);
    (start, end.max(start + 1))
}

/// Rotate a clip so it walks along +z, start its pelvis at the origin (x, z), and remove its
/// slow lateral drift (the gait's sway is kept).
pub(super) fn normalize(c: &Person, fps: f64) -> Person {
    let t = c.frames();
    let root: Vec<Vec3> = (0..t).map(|i| c.joint(i, PELVIS)).collect();
    let mut d = root[t - 1] - root[0];
    d.y = 0.0;
    let yaw = if d.length() > 0.3 {
        Quat::from_rotation_arc(d.normalize(), Vec3::Z)
    } else {
        Quat::IDENTITY
    };
    let start = Vec3::new(root[0].x, 0.0, root[0].z);
    let mut joints: Vec<Vec3> = c.joints.iter().map(|p| yaw * (*p - start)).collect();
    let lateral: Vec<Vec3> = (0..t)
        .map(|i| Vec3::new(joints[i * c.num_joints].x, 0.0, 0.0))
        .collect();
    let drift = smooth(&lateral, 0.75 * fps as f32);
    for i in 0..t {
        for j in 0..c.num_joints {
            joints[i * c.num_joints + j].x -= drift[i].x;
        }
    }
    Person {
        name: c.name.clone(),
        num_joints: c.num_joints,
        joints,
        rotations: None,
    }
}

/// A clip placed in a slot: mirrored if asked, time-shifted (held at the ends), its pelvis at
/// the slot offset at the clip's first frame.
pub(super) fn place(c: &Person, s: &Slot, frames: usize) -> Vec<Vec3> {
    let n = c.frames() as isize;
    let mut out = Vec::with_capacity(frames * NUM_BODY_JOINTS);
    for t in 0..frames {
        let src = (t as isize - s.shift).clamp(0, n - 1) as usize;
        let f = c.frame(src);
        let mut frame: Vec<Vec3> = f.to_vec();
        if s.mirror {
            for p in &mut frame {
                p.x = -p.x;
            }
            for (a, b) in MIRROR_PAIRS {
                frame.swap(a, b);
            }
        }
        out.extend(
            frame
                .into_iter()
                .map(|p| p + Vec3::new(s.offset.x, 0.0, s.offset.z)),
        );
    }
    out
}

/// Gaussian smoothing along time with standard deviation `sigma` frames (edges renormalised).
pub(super) fn smooth(xs: &[Vec3], sigma: f32) -> Vec<Vec3> {
    if sigma <= 0.0 || xs.len() < 3 {
        return xs.to_vec();
    }
    let r = (3.0 * sigma).ceil() as isize;
    let w: Vec<f32> = (-r..=r)
        .map(|k| (-0.5 * (k as f32 / sigma).powi(2)).exp())
        .collect();
    let n = xs.len() as isize;
    (0..n)
        .map(|i| {
            let (mut s, mut ws) = (Vec3::ZERO, 0.0);
            for k in -r..=r {
                let j = i + k;
                if (0..n).contains(&j) {
                    let wk = w[(k + r) as usize];
                    s += xs[j as usize] * wk;
                    ws += wk;
                }
            }
            s / ws
        })
        .collect()
}
