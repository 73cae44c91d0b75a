//! One error test per validation rule of the readers (SPEC §2): each checks that the message
//! names the file, the field and, where it applies, the frame.

use std::path::{Path, PathBuf};

use glam::{Mat4, Quat, Vec3};

use super::*;
use crate::scene::{Mesh, ObjectTrack, Person, Pose, Scene};

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

fn standing(name: &str, frames: usize, height: f32) -> Person {
    let joints = (0..frames * 22)
        .map(|i| {
            let j = i % 22;
            Vec3::new(0.01 * (j % 3) as f32, height * j as f32 / 21.0, 0.0)
        })
        .collect();
    Person {
        name: name.into(),
        num_joints: 22,
        joints,
        rotations: None,
    }
}

fn cube(size: f32) -> Mesh {
    let s = size;
    Mesh {
        vertices: vec![
            Vec3::ZERO,
            Vec3::new(s, 0.0, 0.0),
            Vec3::new(0.0, s, 0.0),
            Vec3::new(0.0, 0.0, s),
        ],
        faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    }
}

fn scene(frames: usize) -> Scene {
    Scene {
        fps: 30.0,
        persons: vec![standing("a", frames, 1.5), standing("b", frames, 1.6)],
        object: ObjectTrack {
            poses: vec![Pose::IDENTITY; frames],
        },
        mesh: cube(0.4),
        repaired_frames: vec![],
    }
}

/// A valid scene on disk; returns (dir guard, manifest path).
fn scene_on_disk(frames: usize) -> (tempfile::TempDir, PathBuf) {
    let dir = tmp();
    let manifest = write_scene(&scene(frames), dir.path(), "s").expect("write");
    (dir, manifest)
}

fn edit(path: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(path).expect("read");
    assert!(text.contains(from), "{from:?} not in {text}");
    std::fs::write(path, text.replacen(from, to, 1)).expect("write");
}

fn contains_all(err: &DataError, parts: &[&str]) {
    let msg = err.to_string();
    for p in parts {
        assert!(msg.contains(p), "{p:?} not in: {msg}");
    }
    let first = msg.trim_start_matches(['`']).chars().next().unwrap_or('a');
    assert!(!first.is_uppercase(), "lowercase message: {msg}");
}

#[test]
fn non_finite_joint_names_frame_and_joint() {
    let mut p = standing("a", 5, 1.5);
    p.joints[3 * 22 + 20].y = f32::NAN;
    let err = validate_person(Path::new("a.npy"), "joints", &p).expect_err("nan");
    contains_all(&err, &["a.npy", "`joints`", "frame 3", "`left_wrist`"]);
}

#[test]
fn wrong_joint_array_shape_is_rejected() {
    let err = person_from_array(Path::new("a.npy"), "joints", "a", &[2, 21, 3], &[0.0; 126])
        .expect_err("21 joints");
    contains_all(&err, &["a.npy", "(2, 21, 3)", "(T, 22, 3)"]);
    let err =
        person_from_array(Path::new("a.npy"), "joints", "a", &[0, 22, 3], &[]).expect_err("T=0");
    contains_all(&err, &["T ≥ 1"]);
}

#[test]
fn implausible_body_size_hints_at_units_and_axes() {
    let cm = standing("a", 3, 150.0);
    let err = validate_person(Path::new("a.npy"), "joints", &cm).expect_err("cm");
    contains_all(&err, &["a.npy", "150", "centimetres"]);
    let mut zup = standing("a", 3, 1.5);
    for p in &mut zup.joints {
        *p = Vec3::new(p.x, 0.1 * p.y, p.y);
    }
    let err = validate_person(Path::new("a.npy"), "joints", &zup).expect_err("z-up");
    contains_all(&err, &["z-up"]);
    validate_person(Path::new("a.npy"), "joints", &standing("a", 3, 1.5)).expect("plausible");
}

fn matrices(ms: &[Mat4]) -> Vec<f32> {
    ms.iter()
        .flat_map(|m| m.transpose().to_cols_array())
        .collect()
}

#[test]
fn pose_matrices_must_be_rigid() {
    let good = Mat4::from_rotation_translation(Quat::from_rotation_x(0.3), Vec3::ONE);
    let path = Path::new("p.npy");
    let poses = poses_from_matrices(path, "poses", &[1, 4, 4], &matrices(&[good])).expect("ok");
    assert!(poses[0].rotation.angle_between(Quat::from_rotation_x(0.3)) < 1e-6);
    assert_eq!(poses[0].translation, Vec3::ONE);

    let scaled = Mat4::from_scale(Vec3::splat(2.0));
    let err = poses_from_matrices(path, "poses", &[2, 4, 4], &matrices(&[good, scaled]))
        .expect_err("scale");
    contains_all(&err, &["p.npy", "`poses`", "frame 1", "not a rotation"]);
    let mirror = Mat4::from_scale(Vec3::new(-1.0, 1.0, 1.0));
    let err =
        poses_from_matrices(path, "poses", &[1, 4, 4], &matrices(&[mirror])).expect_err("mirror");
    contains_all(&err, &["frame 0", "reflection"]);
    let mut data = matrices(&[good]);
    data[12] = 0.5;
    let err = poses_from_matrices(path, "poses", &[1, 4, 4], &data).expect_err("bottom row");
    contains_all(&err, &["bottom row"]);
    data[12] = f32::NAN;
    let err = poses_from_matrices(path, "poses", &[1, 4, 4], &data).expect_err("nan");
    contains_all(&err, &["frame 0", "non-finite"]);
    let err = poses_from_matrices(path, "poses", &[1, 3, 4], &data[..12]).expect_err("shape");
    contains_all(&err, &["(1, 3, 4)", "(T, 4, 4)"]);
}

#[test]
fn poses_must_be_finite_unit_quaternions() {
    let mut poses = vec![Pose::IDENTITY; 3];
    validate_poses(Path::new("p.npy"), &poses).expect("ok");
    poses[2].rotation = Quat::from_xyzw(0.0, 0.0, 0.0, 2.0);
    let err = validate_poses(Path::new("p.npy"), &poses).expect_err("norm");
    contains_all(&err, &["p.npy", "frame 2", "unit quaternion"]);
    poses[2] = Pose::IDENTITY;
    poses[1].translation.x = f32::INFINITY;
    let err = validate_poses(Path::new("p.npy"), &poses).expect_err("inf");
    contains_all(&err, &["frame 1", "translation"]);
    let err = validate_poses(Path::new("p.npy"), &[]).expect_err("empty");
    contains_all(&err, &["no frames"]);
}

#[test]
fn meshes_are_validated() {
    let path = Path::new("m.obj");
    validate_mesh(path, &cube(0.4)).expect("ok");
    let empty = Mesh {
        vertices: vec![],
        faces: vec![],
    };
    contains_all(
        &validate_mesh(path, &empty).expect_err("empty"),
        &["m.obj", "empty"],
    );
    let mut flat = cube(0.4);
    for v in &mut flat.vertices {
        v.z = 0.0;
        v.y = v.x;
    }
    contains_all(
        &validate_mesh(path, &flat).expect_err("degenerate"),
        &["all 4 triangles have zero area"],
    );
    let tiny = validate_mesh(path, &cube(0.001)).expect_err("tiny");
    contains_all(&tiny, &["m.obj", "`mesh-scale`"]);
    let huge = validate_mesh(path, &cube(400.0)).expect_err("huge");
    contains_all(&huge, &["`mesh-scale`", "millimetres"]);
    let mut bad_index = cube(0.4);
    bad_index.faces[1][2] = 9;
    contains_all(
        &validate_mesh(path, &bad_index).expect_err("index"),
        &["triangle 1", "vertex"],
    );
    let mut nan = cube(0.4);
    nan.vertices[2].x = f32::NAN;
    contains_all(
        &validate_mesh(path, &nan).expect_err("nan"),
        &["vertex 2", "not finite"],
    );
    let err = read_mesh(Path::new("m.fbx"), 1.0).expect_err("fbx");
    contains_all(&err, &["m.fbx", "`.fbx`"]);
}

#[test]
fn empty_mesh_file_is_rejected_by_read_scene() {
    let (dir, manifest) = scene_on_disk(3);
    std::fs::write(dir.path().join("empty.obj"), "# nothing\n").expect("obj");
    edit(&manifest, "s_mesh.ply", "empty.obj");
    let err = read_scene(&manifest).expect_err("empty");
    contains_all(&err, &["empty.obj", "empty"]);
}

#[test]
fn unknown_manifest_keys_name_their_key_path() {
    let (_dir, manifest) = scene_on_disk(3);
    edit(&manifest, "mesh-scale", "mesh-scael");
    let err = read_scene(&manifest).expect_err("unknown");
    contains_all(&err, &["s.toml", "object", "`mesh-scael`"]);
    println!("{err}");

    let (_dir, manifest) = scene_on_disk(3);
    edit(&manifest, "name = \"b\"", "name = \"b\"\ncolour = \"red\"");
    let err = read_scene(&manifest).expect_err("unknown");
    contains_all(&err, &["person[1]", "`colour`"]);

    let (_dir, manifest) = scene_on_disk(3);
    edit(&manifest, "fps = 30.0", "fps = \"fast\"");
    let err = read_scene(&manifest).expect_err("type");
    contains_all(&err, &["`fps`", "line 1"]);

    let (_dir, manifest) = scene_on_disk(3);
    edit(&manifest, "fps = 30.0", "fps = = 30");
    let err = read_scene(&manifest).expect_err("syntax");
    contains_all(&err, &["s.toml", "line 1"]);
}

#[test]
fn missing_files_are_named() {
    let err = read_scene(Path::new("/nonexistent/scene.toml")).expect_err("missing manifest");
    contains_all(&err, &["/nonexistent/scene.toml"]);
    let (_dir, manifest) = scene_on_disk(3);
    edit(&manifest, "s_a_joints.npy", "gone.npy");
    let err = read_scene(&manifest).expect_err("missing array");
    assert!(matches!(err, DataError::Io { .. }), "{err}");
    contains_all(&err, &["gone.npy"]);
}

#[test]
fn mismatched_lengths_name_the_person_and_both_lengths() {
    let (dir, manifest) = scene_on_disk(3);
    let long = standing("b", 5, 1.5);
    let data: Vec<f32> = long.joints.iter().flat_map(|v| v.to_array()).collect();
    write_npy_f32(&dir.path().join("s_b_joints.npy"), &[5, 22, 3], &data).expect("write");
    let err = read_scene(&manifest).expect_err("lengths");
    contains_all(&err, &["s.toml", "person[1]", "`b`", "5 frames", "has 3"]);
}

#[test]
fn wrong_array_shape_in_a_manifest_names_the_file() {
    let (dir, manifest) = scene_on_disk(3);
    write_npy_f32(&dir.path().join("s_a_joints.npy"), &[3, 21, 3], &[0.0; 189]).expect("write");
    let err = read_scene(&manifest).expect_err("shape");
    contains_all(&err, &["s_a_joints.npy", "person[0].joints", "(3, 21, 3)"]);
    write_npy_f32(&dir.path().join("s_object_poses.npy"), &[3, 16], &[0.0; 48]).expect("write");
    write_npy_f32(&dir.path().join("s_a_joints.npy"), &[1], &[0.0]).expect("write");
    edit(&manifest, "s_a_joints.npy", "s_b_joints.npy");
    let err = read_scene(&manifest).expect_err("shape");
    contains_all(&err, &["s_object_poses.npy", "object.poses", "(3, 16)"]);
}

#[test]
fn non_rigid_pose_in_a_manifest_names_the_frame() {
    let (dir, manifest) = scene_on_disk(3);
    let ms = [
        Mat4::IDENTITY,
        Mat4::IDENTITY,
        Mat4::from_scale(Vec3::splat(1.1)),
    ];
    write_npy_f32(
        &dir.path().join("s_object_poses.npy"),
        &[3, 4, 4],
        &matrices(&ms),
    )
    .expect("write");
    let err = read_scene(&manifest).expect_err("scaled");
    contains_all(&err, &["s_object_poses.npy", "frame 2", "not a rotation"]);
}

#[test]
fn person_names_and_sources_are_checked() {
    let (_dir, manifest) = scene_on_disk(3);
    edit(&manifest, "name = \"b\"", "name = \"a\"");
    let err = read_scene(&manifest).expect_err("duplicate");
    contains_all(&err, &["person[1].name", "`a`", "twice"]);

    let (_dir, manifest) = scene_on_disk(3);
    edit(&manifest, "joints = \"s_a_joints.npy\"", "bvh-scale = 0.01");
    let err = read_scene(&manifest).expect_err("no source");
    contains_all(&err, &["person[0]", "`joints`", "`bvh`"]);

    let dir = tmp();
    let path = dir.path().join("none.toml");
    std::fs::write(
        &path,
        "fps = 30.0\n[object]\nposes = \"p.npy\"\nmesh = \"m.obj\"\n",
    )
    .expect("write");
    let err = read_scene(&path).expect_err("no person");
    contains_all(&err, &["none.toml", "`[[person]]`"]);
}

#[test]
fn repaired_frames_must_be_in_range() {
    let (_dir, manifest) = scene_on_disk(3);
    edit(
        &manifest,
        "mesh-scale = 1.0",
        "mesh-scale = 1.0\nrepaired-frames = [1, 7]",
    );
    let err = read_scene(&manifest).expect_err("range");
    contains_all(&err, &["object.repaired-frames", "frame 7"]);
}

const TWO_JOINT_BVH: &str = "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\n\
    CHANNELS 3 Xposition Yposition Zposition\nJOINT Head\n{\nOFFSET 0 1.5 0\nCHANNELS 0\n\
    End Site\n{\nOFFSET 0 0.1 0\n}\n}\n}\nMOTION\nFrames: 3\nFrame Time: 0.008333\n\
    0 0 0\n0 0 0\n0 0 0\n";

#[test]
fn bvh_frame_rate_must_match_the_manifest() {
    let (dir, manifest) = scene_on_disk(3);
    std::fs::write(dir.path().join("m.bvh"), TWO_JOINT_BVH).expect("bvh");
    edit(&manifest, "joints = \"s_a_joints.npy\"", "bvh = \"m.bvh\"");
    let err = read_scene(&manifest).expect_err("fps");
    contains_all(&err, &["s.toml", "person[0].bvh", "120.0", "`fps` is 30"]);
}

#[test]
fn bvh_map_names_the_missing_joint() {
    let (dir, manifest) = scene_on_disk(3);
    let bvh = TWO_JOINT_BVH.replace("0.008333", "0.0333333");
    std::fs::write(dir.path().join("m.bvh"), bvh).expect("bvh");
    edit(&manifest, "joints = \"s_a_joints.npy\"", "bvh = \"m.bvh\"");
    let err = read_scene(&manifest).expect_err("cmu map on a 2-joint skeleton");
    contains_all(
        &err,
        &["person[0].bvh-map.left_hip", "`LeftHip`", "`Hips`, `Head`"],
    );
    let parsed = parse_bvh(TWO_JOINT_BVH, Path::new("m.bvh")).expect("parse");
    let err = parsed
        .to_body_joints(&JointMap::cmu(), 1.0)
        .expect_err("missing");
    contains_all(&err, &["m.bvh", "bvh-map.left_hip"]);
    let err = parsed
        .to_body_joints(&JointMap::cmu(), -1.0)
        .expect_err("scale");
    contains_all(&err, &["`bvh-scale`"]);
}

#[test]
fn malformed_bvh_files_give_located_errors() {
    let path = Path::new("m.bvh");
    let truncated = TWO_JOINT_BVH
        .trim_end()
        .trim_end_matches("0 0 0")
        .to_string();
    let err = parse_bvh(&truncated, path).expect_err("truncated");
    contains_all(&err, &["m.bvh", "`MOTION`", "frame 2"]);
    let nan = TWO_JOINT_BVH.replacen("0 0 0\n0 0 0\n0 0 0\n", "0 0 0\n0 nan 0\n0 0 0\n", 1);
    let err = parse_bvh(&nan, path).expect_err("nan");
    contains_all(&err, &["frame 1", "not finite"]);
    let word = TWO_JOINT_BVH.replacen("0 0 0\n0 0 0\n0 0 0\n", "0 0 0\n0 0 0\n0 x 0\n", 1);
    contains_all(
        &parse_bvh(&word, path).expect_err("word"),
        &["frame 2", "`x`"],
    );
    let channel = TWO_JOINT_BVH.replace("Zposition", "Wposition");
    contains_all(
        &parse_bvh(&channel, path).expect_err("channel"),
        &["line 5", "`Wposition`"],
    );
    let unclosed = TWO_JOINT_BVH
        .split("MOTION")
        .next()
        .unwrap_or("")
        .replacen("}\n}\n}\n", "", 1);
    contains_all(
        &parse_bvh(&unclosed, path).expect_err("unclosed"),
        &["m.bvh", "end of the file"],
    );
    contains_all(&parse_bvh("", path).expect_err("empty"), &["`HIERARCHY`"]);
    let extra = format!("{TWO_JOINT_BVH}0 0 0\n");
    contains_all(
        &parse_bvh(&extra, path).expect_err("extra"),
        &["line 22", "after the 3 frames"],
    );
}

#[test]
fn manifest_bvh_map_tables_are_read_and_checked() {
    let (dir, manifest) = scene_on_disk(3);
    let bvh = TWO_JOINT_BVH.replace("0.008333", "0.0333333");
    std::fs::write(dir.path().join("m.bvh"), bvh).expect("bvh");
    let table: String = crate::scene::JOINT_NAMES
        .iter()
        .enumerate()
        .map(|(j, n)| {
            format!(
                "{n} = {{ a = \"Hips\", b = \"Head\", t = {} }}\n",
                j as f32 / 21.0
            )
        })
        .collect();
    let original = std::fs::read_to_string(&manifest).expect("read");
    edit(
        &manifest,
        "joints = \"s_a_joints.npy\"",
        &format!("bvh = \"m.bvh\"\nbvh-scale = 1.2\n\n[person.bvh-map]\n{table}"),
    );
    let scene = read_scene(&manifest).expect("custom map");
    let head = scene.persons[0].joint(0, 21);
    assert!((head.y - 1.8).abs() < 1e-5, "scaled by `bvh-scale`: {head}");

    std::fs::write(&manifest, &original).expect("restore");
    let bad = table.replace("neck = {", "nek = {");
    edit(
        &manifest,
        "joints = \"s_a_joints.npy\"",
        &format!("bvh = \"m.bvh\"\n\n[person.bvh-map]\n{bad}"),
    );
    let err = read_scene(&manifest).expect_err("unknown joint");
    contains_all(&err, &["person[0].bvh-map", "`nek`"]);
}
