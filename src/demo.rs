//! `mochi assets demo`: the bundled demo scene, built from one CMU BVH clip.
//!
//! Two persons walk side by side (the same CMU clip 131_01 "start, walk, stop", the second
//! person 0.9 m to the first one's left) carrying a procedural box between them at wrist height.
//! The object trajectory gets two capture glitches for Stage 0 to repair: a 6 cm spike at frame
//! 40 and a 6-frame stall (frames 90–95) followed by a jump.
//!
//! CMU credit: "The data used in this project was obtained from mocap.cs.cmu.edu. The database
//! was created with funding from NSF EIA-0196217."

use crate::geom::interp::resample_vec3;
use crate::io::DataError;
use crate::io::bvh::read_bvh;
use crate::io::bvh_map::JointMap;
use crate::io::{scene_files, write_scene};
use crate::scene::{ANKLES, Mesh, NUM_BODY_JOINTS, ObjectTrack, Person, Pose, Scene, TOES, WRISTS};
use glam::{Quat, Vec3};
use std::path::{Path, PathBuf};

/// Frame rate of the demo scene.
pub const DEMO_FPS: f64 = 30.0;
/// Frame of the injected spike.
pub const SPIKE_FRAME: usize = 40;
/// Frames of the injected stall (the object freezes, then jumps back onto its path).
pub const STALL_FRAMES: std::ops::Range<usize> = 90..96;

/// An axis-aligned box mesh centred at the origin with the given full extents.
pub fn box_mesh(size: Vec3) -> Mesh {
    let mut m = Mesh {
        vertices: Vec::new(),
        faces: Vec::new(),
    };
    crate::geom::shapes::add_box(&mut m, Vec3::ZERO, size);
    m
}

/// Build the demo scene from a metre-scaled CMU BVH clip and write it under `out`.
pub fn build_demo(bvh_path: &Path, out: &Path) -> Result<Vec<PathBuf>, DataError> {
    let scene = demo_scene(bvh_path)?;
    std::fs::create_dir_all(out).map_err(|e| DataError::io(out, e))?;
    let manifest = write_scene(&scene, out, "scene")?;
    let notice = out.join("CREDITS.md");
    crate::io::fsutil::write_atomic(
        &notice,
        b"Demo scene built by `mochi assets demo` from CMU clip 131_01 (scaled BVH).\n\n\
The data used in this project was obtained from mocap.cs.cmu.edu. The database was created \
with funding from NSF EIA-0196217.\n",
    )?;
    let mut files = scene_files(&manifest)?;
    files.push(notice);
    Ok(files)
}

/// The demo scene, in memory.
pub fn demo_scene(bvh_path: &Path) -> Result<Scene, DataError> {
    let bvh = read_bvh(bvh_path)?;
    let raw = bvh.to_body_joints(&JointMap::cmu(), 1.0)?;
    let t_in = raw.len() / NUM_BODY_JOINTS;
    let tracks: Vec<Vec<Vec3>> = (0..NUM_BODY_JOINTS)
        .map(|j| {
            let track: Vec<Vec3> = (0..t_in).map(|t| raw[t * NUM_BODY_JOINTS + j]).collect();
            resample_vec3(&track, bvh.fps(), DEMO_FPS)
        })
        .collect();
    let frames = tracks[0].len();
    let mut a: Vec<Vec3> = (0..frames)
        .flat_map(|t| tracks.iter().map(move |tr| tr[t]))
        .collect();
    // Feet on the ground: the lowest toe or ankle sample at 2 cm.
    let floor = a
        .chunks(NUM_BODY_JOINTS)
        .flat_map(|f| TOES.iter().chain(ANKLES.iter()).map(move |j| f[*j].y))
        .fold(f32::INFINITY, f32::min);
    for p in &mut a {
        p.y -= floor - 0.02;
    }
    let root = |t: usize| a[t * NUM_BODY_JOINTS];
    let mut dir = root(frames - 1) - root(0);
    dir.y = 0.0;
    let dir = dir.try_normalize().unwrap_or(Vec3::Z);
    // The first person's left, from their wrists at frame 0.
    let mut left = Vec3::Y.cross(dir);
    let (lw, rw) = (a[WRISTS[0]], a[WRISTS[1]]);
    if (lw - rw).dot(left) < 0.0 {
        left = -left;
    }
    let offset = left * 0.9;
    let b: Vec<Vec3> = a.iter().map(|p| *p + offset).collect();
    let wrist_height = (0..frames)
        .map(|t| a[t * NUM_BODY_JOINTS + WRISTS[0]].y)
        .sum::<f32>()
        / frames as f32;
    let yaw = Quat::from_rotation_arc(Vec3::Z, dir);
    let mut poses: Vec<Pose> = (0..frames)
        .map(|t| {
            let mut c = root(t) + offset * 0.5 + dir * 0.3;
            c.y = wrist_height;
            Pose {
                rotation: yaw,
                translation: c,
            }
        })
        .collect();
    // Capture glitches.
    if frames > STALL_FRAMES.end + 2 {
        poses[SPIKE_FRAME].translation.y += 0.06;
        let held = poses[STALL_FRAMES.start - 1];
        for p in &mut poses[STALL_FRAMES] {
            *p = held;
        }
    }
    let person = |name: &str, joints: Vec<Vec3>| Person {
        name: name.to_string(),
        num_joints: NUM_BODY_JOINTS,
        joints,
        rotations: None,
    };
    Ok(Scene {
        fps: DEMO_FPS,
        persons: vec![person("a", a), person("b", b)],
        object: ObjectTrack { poses },
        mesh: box_mesh(Vec3::new(0.5, 0.3, 0.35)),
        repaired_frames: Vec::new(),
    })
}
