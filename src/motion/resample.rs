//! Frame-rate conversion of a whole scene (SPEC §1: "the pipeline resamples in and out — slerp for
//! rotations, cubic for positions").
//!
//! Durations are kept: `T` frames at `fps_in` become [`resample_len`]`(T, fps_in, fps_out)` frames
//! at `fps_out`, output frame `k` lying at time `k / fps_out` (see [`crate::geom::interp`]).

use glam::{DQuat, Quat, Vec3};

use crate::geom::interp::{self, rates_ok, resample_positions};
use crate::scene::{LocalRotations, ObjectTrack, Person, Pose, Scene};

/// Number of frames after resampling `t` frames from `fps_in` to `fps_out`:
/// `⌊(t − 1) · fps_out / fps_in⌋ + 1` (with a 1e-9 relative tolerance), 0 for `t = 0`, `t` for an
/// invalid (non-finite or non-positive) rate.
pub fn resample_len(t: usize, fps_in: f64, fps_out: f64) -> usize {
    interp::resampled_len(t, fps_in, fps_out)
}

/// Resample every part of `scene` to `fps`: joint positions and object translations by
/// Catmull-Rom, object rotations and local joint rotations by slerp, root translations by
/// Catmull-Rom. Each array keeps its own length rule, so a consistent scene stays consistent.
/// `repaired_frames` are mapped to the nearest new frame (sorted, deduplicated).
///
/// Returns an unchanged copy when `fps` equals `scene.fps` or either rate is not finite and
/// positive. A person whose `joints.len()` is not a multiple of `num_joints` loses the trailing
/// partial frame; local rotations whose length is not `T × J` for their root translation's `T` are
/// dropped (`None`).
pub fn resample_scene(scene: &Scene, fps: f64) -> Scene {
    let fps_in = scene.fps;
    if !rates_ok(fps_in, fps) || fps == fps_in {
        return scene.clone();
    }
    let persons = scene
        .persons
        .iter()
        .map(|p| resample_person(p, fps_in, fps))
        .collect();
    let object = resample_object(&scene.object, fps_in, fps);
    let n = object.poses.len();
    let mut repaired_frames: Vec<u32> = if n == 0 {
        Vec::new()
    } else {
        scene
            .repaired_frames
            .iter()
            .map(|&f| {
                let k = (f as f64 * fps / fps_in).round();
                (k.max(0.0) as usize).min(n - 1) as u32
            })
            .collect()
    };
    repaired_frames.sort_unstable();
    repaired_frames.dedup();
    Scene {
        fps,
        persons,
        object,
        mesh: scene.mesh.clone(),
        repaired_frames,
    }
}

/// Resample a `T × J` row-major array of rotations, returning `T' × J`.
fn resample_rotations(data: &[Quat], t: usize, j: usize, fps_in: f64, fps_out: f64) -> Vec<Quat> {
    let n = resample_len(t, fps_in, fps_out);
    let mut out = vec![Quat::IDENTITY; n * j];
    for joint in 0..j {
        let track: Vec<DQuat> = (0..t).map(|f| data[f * j + joint].as_dquat()).collect();
        for (k, q) in interp::resample_dquat(&track, fps_in, fps_out)
            .iter()
            .enumerate()
        {
            out[k * j + joint] = q.as_quat();
        }
    }
    out
}

/// Resample one person: joints cubic per joint track, and, when consistent, local rotations
/// (slerp) and root translations (cubic); a person without rotations keeps none.
pub fn resample_person(p: &Person, fps_in: f64, fps_out: f64) -> Person {
    let joints = resample_positions(&p.joints, p.frames(), p.num_joints, fps_in, fps_out);
    let rotations = p.rotations.as_ref().and_then(|r| {
        let t = r.root_translation.len();
        let j = r.local.len().checked_div(t)?;
        if j * t != r.local.len() {
            return None;
        }
        Some(LocalRotations {
            root_translation: interp::resample_vec3(&r.root_translation, fps_in, fps_out),
            local: resample_rotations(&r.local, t, j, fps_in, fps_out),
        })
    });
    Person {
        name: p.name.clone(),
        num_joints: p.num_joints,
        joints,
        rotations,
    }
}

/// Resample an object track: translation cubic, rotation slerp.
pub fn resample_object(o: &ObjectTrack, fps_in: f64, fps_out: f64) -> ObjectTrack {
    let tr: Vec<Vec3> = o.poses.iter().map(|p| p.translation).collect();
    let rot: Vec<Quat> = o.poses.iter().map(|p| p.rotation).collect();
    let tr = interp::resample_vec3(&tr, fps_in, fps_out);
    let rot = interp::resample_quat(&rot, fps_in, fps_out);
    ObjectTrack {
        poses: tr
            .into_iter()
            .zip(rot)
            .map(|(translation, rotation)| Pose {
                rotation,
                translation,
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::interp::quat_angle;
    use crate::scene::{Mesh, NUM_BODY_JOINTS};

    /// A walk at constant velocity `v` (every joint offset from the pelvis), an object carried at
    /// the same velocity while spinning at a constant rate, `t` frames at `fps`.
    fn walk(t: usize, fps: f64) -> Scene {
        let v = Vec3::new(1.2, 0.0, -0.4);
        let j = NUM_BODY_JOINTS;
        let mut joints = Vec::with_capacity(t * j);
        for f in 0..t {
            for k in 0..j {
                let offset = Vec3::new(0.1 * k as f32, 0.05 * k as f32, 0.0);
                joints.push(offset + v * (f as f64 / fps) as f32);
            }
        }
        let local = (0..t * 2)
            .map(|i| Quat::from_rotation_y((i / 2) as f32 * 0.05))
            .collect();
        let person = Person {
            name: "a".into(),
            num_joints: j,
            joints,
            rotations: Some(LocalRotations {
                root_translation: (0..t).map(|f| v * (f as f64 / fps) as f32).collect(),
                local,
            }),
        };
        let poses = (0..t)
            .map(|f| Pose {
                rotation: Quat::from_rotation_y((f as f64 / fps * 0.9) as f32),
                translation: Vec3::Y + v * (f as f64 / fps) as f32,
            })
            .collect();
        Scene {
            fps,
            persons: vec![person],
            object: ObjectTrack { poses },
            mesh: Mesh {
                vertices: vec![Vec3::ZERO],
                faces: vec![],
            },
            repaired_frames: vec![0, 14, 15, 30],
        }
    }

    #[test]
    fn identity_at_equal_fps() {
        let s = walk(31, 30.0);
        assert_eq!(resample_scene(&s, 30.0), s);
        assert_eq!(resample_scene(&s, f64::NAN), s);
        assert_eq!(resample_scene(&s, -1.0), s);
    }

    #[test]
    fn length_formula() {
        assert_eq!(resample_len(31, 30.0, 20.0), 21);
        assert_eq!(resample_len(30, 30.0, 20.0), 20);
        assert_eq!(resample_len(121, 20.0, 30.0), 181);
        assert_eq!(resample_len(0, 20.0, 30.0), 0);
        assert_eq!(resample_len(5, 0.0, 30.0), 5);
    }

    #[test]
    fn constant_velocity_walk_stays_exact() {
        let s = walk(31, 30.0);
        let r = resample_scene(&s, 20.0);
        assert_eq!(r.fps, 20.0);
        assert_eq!(r.frames(), 21);
        let p = &r.persons[0];
        assert_eq!(p.frames(), 21);
        let truth = walk(21, 20.0);
        for (a, b) in p.joints.iter().zip(&truth.persons[0].joints) {
            assert!((*a - *b).length() < 1e-5, "{a} vs {b}");
        }
        for (a, b) in r.object.poses.iter().zip(&truth.object.poses) {
            assert!((a.translation - b.translation).length() < 1e-5);
            assert!(quat_angle(a.rotation.as_dquat(), b.rotation.as_dquat()) < 1e-6);
        }
        let rot = p.rotations.as_ref().expect("rotations kept");
        assert_eq!(rot.root_translation.len(), 21);
        assert_eq!(rot.local.len(), 42);
        let want = Quat::from_rotation_y(0.05 * 1.5 * 10.0);
        assert!(quat_angle(rot.local[20].as_dquat(), want.as_dquat()) < 1e-6);
        // 0 → 0, 14 → 9.33 → 9, 15 → 10, 30 → 20.
        assert_eq!(r.repaired_frames, vec![0, 9, 10, 20]);
    }

    #[test]
    fn inconsistent_rotations_are_dropped() {
        let mut s = walk(10, 30.0);
        if let Some(r) = s.persons[0].rotations.as_mut() {
            r.local.pop();
        }
        let r = resample_scene(&s, 20.0);
        assert!(r.persons[0].rotations.is_none());
        assert_eq!(r.persons[0].frames(), resample_len(10, 30.0, 20.0));
    }
}
