//! Bundled assets, built from the open data by `mochi assets …`.
//!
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
use crate::geom::shapes::canonicalize;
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
    crate::geom::shapes::centered_box(size * 0.5)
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

/// A metre-scaled CMU BVH clip as a person at [`DEMO_FPS`], feet on the ground (the lowest
/// toe or ankle sample at 2 cm).
pub fn bvh_clip(bvh_path: &Path, name: &str) -> Result<Person, DataError> {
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
    let mut joints: Vec<Vec3> = (0..frames)
        .flat_map(|t| tracks.iter().map(move |tr| tr[t]))
        .collect();
    let floor = joints
        .chunks(NUM_BODY_JOINTS)
        .flat_map(|f| TOES.iter().chain(ANKLES.iter()).map(move |j| f[*j].y))
        .fold(f32::INFINITY, f32::min);
    for p in &mut joints {
        p.y -= floor - 0.02;
    }
    Ok(Person {
        name: name.to_string(),
        num_joints: NUM_BODY_JOINTS,
        joints,
        rotations: None,
    })
}

/// `mochi assets clips`: the CMU BVH clips of `bvh_dir` (`scaled_131_01.bvh`,
/// `scaled_131_02.bvh`: start, walk, stop) as `(T,22,3)` `.npy` files at 30 fps under `out`.
pub fn convert_bvh_clips(bvh_dir: &Path, out: &Path) -> Result<Vec<PathBuf>, DataError> {
    std::fs::create_dir_all(out).map_err(|e| DataError::io(out, e))?;
    let mut written = Vec::new();
    for name in ["131_01", "131_02"] {
        let p = bvh_clip(&bvh_dir.join(format!("scaled_{name}.bvh")), name)?;
        let dest = out.join(format!("{name}.npy"));
        let flat: Vec<f32> = p.joints.iter().flat_map(|v| v.to_array()).collect();
        crate::io::write_npy_f32(&dest, &[p.frames(), NUM_BODY_JOINTS, 3], &flat)?;
        written.push(dest);
    }
    let notice = out.join("CREDITS.md");
    crate::io::fsutil::write_atomic(
        &notice,
        b"# Clips\n\n`131_01.npy`, `131_02.npy`: CMU clips 131_01 and 131_02 (start, walk, stop) from \
the metre-scaled BVH, mapped to the 22 SMPL joints at 30 fps by `mochi assets clips`.\n\n\
The data used in this project was obtained from mocap.cs.cmu.edu. The database was created \
with funding from NSF EIA-0196217.\n",
    )?;
    written.push(notice);
    Ok(written)
}

/// The demo scene, in memory.
pub fn demo_scene(bvh_path: &Path) -> Result<Scene, DataError> {
    let a = bvh_clip(bvh_path, "a")?.joints;
    let frames = a.len() / NUM_BODY_JOINTS;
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

/// The CMU expmap clips bundled in `assets/cmu` (`mochi assets cmu`): straight walks, some
/// starting from standing (for pre-contact phases), at 30 fps.
pub const CMU_CLIPS: &[&str] = &[
    "train/walking_extra/walking_18",
    "train/walking_extra/walking_31",
    "train/walking_extra/walking_32",
    "train/walking_extra/walking_28",
    "train/walking/walking_3",
    "test/walking_extra/walking_8",
];

/// One open object of `../shared/data/objects` and how to bring it into the canonical frame.
struct ObjectSource {
    file: &'static str,
    name: &'static str,
    z_up: bool,
    licence: &'static str,
}

const OBJECTS: &[ObjectSource] = &[
    ObjectSource {
        file: "polyhaven_cc0/painted_wooden_stool_1k.gltf",
        name: "stool",
        z_up: false,
        licence: "CC0 1.0 (Poly Haven, painted wooden stool)",
    },
    ObjectSource {
        file: "polyhaven_cc0/wooden_table_02_1k.gltf",
        name: "table",
        z_up: false,
        licence: "CC0 1.0 (Poly Haven, wooden table 02)",
    },
    ObjectSource {
        file: "ycb_ccby4/003_cracker_box_textured.gltf",
        name: "cracker_box",
        z_up: false,
        licence: "CC BY 4.0, YCB Object and Model Set (003 cracker box)",
    },
    ObjectSource {
        file: "ycb_ccby4/004_sugar_box_textured.obj",
        name: "sugar_box",
        z_up: true,
        licence: "CC BY 4.0, YCB Object and Model Set (004 sugar box)",
    },
    ObjectSource {
        file: "ycb_ccby4/009_gelatin_box_textured.gltf",
        name: "gelatin_box",
        z_up: false,
        licence: "CC BY 4.0, YCB Object and Model Set (009 gelatin box)",
    },
];

/// `mochi assets objects`: convert the open objects of `from` (`../shared/data/objects`) into
/// canonical PLY meshes under `out`, with their licences.
pub fn convert_objects(from: &Path, out: &Path) -> Result<Vec<PathBuf>, DataError> {
    std::fs::create_dir_all(out).map_err(|e| DataError::io(out, e))?;
    let mut written = Vec::new();
    let mut credits = String::from(
        "# Objects\n\nConverted by `mochi assets objects` from `../shared/data/objects` into the \
canonical frame (y up, resting on y = 0, centred in x and z), metres.\n\n\
| file | source | licence |\n|---|---|---|\n",
    );
    for o in OBJECTS {
        let src = from.join(o.file);
        let mesh = canonicalize(crate::io::mesh::read_mesh(&src, 1.0)?, o.z_up);
        crate::io::mesh::validate_mesh(&src, &mesh)?;
        let dest = out.join(format!("{}.ply", o.name));
        crate::io::mesh_write::write_ply(&dest, &mesh)?;
        credits.push_str(&format!(
            "| `{}.ply` | `{}` | {} |\n",
            o.name, o.file, o.licence
        ));
        written.push(dest);
    }
    for (name, shape) in [
        (
            "box_medium",
            crate::geom::shapes::Shape::Box {
                size: [0.5, 0.35, 0.4],
            },
        ),
        (
            "table_large",
            crate::geom::shapes::Shape::Table {
                size: [1.6, 0.05, 0.9],
                height: 0.75,
                leg: 0.05,
            },
        ),
    ] {
        let dest = out.join(format!("{name}.ply"));
        crate::io::mesh_write::write_ply(&dest, &shape.mesh())?;
        credits.push_str(&format!(
            "| `{name}.ply` | procedural (`geom::shapes`) | CC0 1.0 (made by mochi) |\n"
        ));
        written.push(dest);
    }
    credits.push_str(
        "\nPoly Haven assets are CC0 1.0. YCB models are CC BY 4.0: credit \"YCB Object and \
Model Set\" (Calli et al.); see LICENSE-YCB.txt.\n",
    );
    let notice = out.join("CREDITS.md");
    crate::io::fsutil::write_atomic(&notice, credits.as_bytes())?;
    written.push(notice);
    let ycb = from.join("ycb_ccby4/LICENSE.txt");
    let lic = std::fs::read(&ycb).map_err(|e| DataError::io(&ycb, e))?;
    let dest = out.join("LICENSE-YCB.txt");
    crate::io::fsutil::write_atomic(&dest, &lic)?;
    written.push(dest);
    Ok(written)
}
