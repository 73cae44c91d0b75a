//! Tests of the animated GLB writer, reading the files back with the `gltf` crate.

use glam::{Mat4, Quat, Vec3};

use super::*;
use crate::scene::{Mesh, NUM_BODY_JOINTS, ObjectTrack, Person, Pose, Scene};

/// A standing rest pose (y up, facing +z, left = +x), metres.
const REST: [[f32; 3]; NUM_BODY_JOINTS] = [
    [0.0, 0.95, 0.0],
    [0.08, 0.90, 0.0],
    [-0.08, 0.90, 0.0],
    [0.0, 1.05, 0.0],
    [0.09, 0.50, 0.0],
    [-0.09, 0.50, 0.0],
    [0.0, 1.18, 0.0],
    [0.09, 0.08, 0.0],
    [-0.09, 0.08, 0.0],
    [0.0, 1.25, 0.0],
    [0.09, 0.02, 0.12],
    [-0.09, 0.02, 0.12],
    [0.0, 1.45, 0.0],
    [0.07, 1.38, 0.0],
    [-0.07, 1.38, 0.0],
    [0.0, 1.60, 0.02],
    [0.18, 1.40, 0.0],
    [-0.18, 1.40, 0.0],
    [0.20, 1.12, 0.05],
    [-0.20, 1.12, 0.05],
    [0.22, 0.88, 0.15],
    [-0.22, 0.88, 0.15],
];

/// A synthetic scene: `persons` people walking along +x side by side, swinging their arms, and
/// a 0.5 × 0.3 × 0.35 m box carried between them, turning about y.
pub(crate) fn synthetic_scene(persons: usize, frames: usize) -> Scene {
    let persons = (0..persons)
        .map(|i| {
            let mut joints = Vec::with_capacity(frames * NUM_BODY_JOINTS);
            for t in 0..frames {
                let phase = t as f32 * 0.3 + i as f32;
                let offset = Vec3::new(0.02 * t as f32, 0.0, 1.0 * i as f32);
                for (j, r) in REST.iter().enumerate() {
                    let mut p = Vec3::from_array(*r) + offset;
                    if j == 18 || j == 20 {
                        p.z += 0.1 * phase.sin() * (j as f32 - 16.0) / 4.0;
                    }
                    if j == 19 || j == 21 {
                        p.z -= 0.1 * phase.sin() * (j as f32 - 17.0) / 4.0;
                    }
                    joints.push(p);
                }
            }
            Person {
                name: format!("p{i}"),
                num_joints: NUM_BODY_JOINTS,
                joints,
                rotations: None,
            }
        })
        .collect();
    let poses = (0..frames)
        .map(|t| Pose {
            rotation: Quat::from_rotation_y(0.05 * t as f32),
            translation: Vec3::new(0.02 * t as f32, 0.9, 0.5),
        })
        .collect();
    let crate::scene::Mesh { vertices, faces } =
        crate::geom::shapes::centered_box(Vec3::new(0.25, 0.15, 0.175));
    Scene {
        fps: 30.0,
        persons,
        object: ObjectTrack { poses },
        mesh: Mesh { vertices, faces },
        repaired_frames: Vec::new(),
    }
}

fn encode(scene: &Scene, opts: &GlbSceneOptions<'_>) -> Vec<u8> {
    encode_scene_glb(scene, opts).expect("encode")
}

const BONES: usize = 21;

/// Node names, from the JSON chunk (the `gltf` crate is built without its `names` feature).
fn node_names(bytes: &[u8]) -> Vec<String> {
    let glb = gltf::Glb::from_slice(bytes).expect("glb");
    let json: serde_json::Value = serde_json::from_slice(&glb.json).expect("json");
    json["nodes"]
        .as_array()
        .expect("nodes")
        .iter()
        .map(|n| n["name"].as_str().unwrap_or_default().to_string())
        .collect()
}

fn node_named<'a>(doc: &'a gltf::Document, names: &[String], name: &str) -> gltf::Node<'a> {
    let i = names.iter().position(|n| n == name).expect("node name");
    doc.nodes().nth(i).expect("node")
}

#[test]
fn bone_list_covers_the_kinematic_chains() {
    assert_eq!(crate::scene::bones(22).len(), BONES);
    assert!(
        crate::scene::bones(22)
            .iter()
            .all(|&(a, b)| a < NUM_BODY_JOINTS && b < NUM_BODY_JOINTS)
    );
    // The 52-joint layout adds 3 bones per finger, each ending at a finger joint.
    let hand = crate::scene::bones(52);
    assert_eq!(hand.len(), BONES + 30);
    assert!(hand[BONES..].iter().all(|&(_, b)| (22..52).contains(&b)));
    assert_eq!(crate::scene::joint_name(22), "left_index1");
    assert_eq!(crate::scene::joint_name(51), "right_thumb3");
}

#[test]
fn glb_reads_back_with_expected_structure() {
    let (persons, frames) = (2, 17);
    let scene = synthetic_scene(persons, frames);
    let bytes = encode(&scene, &GlbSceneOptions::default());
    let gltf = gltf::Gltf::from_slice(&bytes).expect("valid glTF");
    let doc = &gltf.document;
    assert_eq!(
        doc.nodes().count(),
        persons * (1 + BONES + NUM_BODY_JOINTS) + 1
    );
    assert_eq!(doc.scenes().count(), 1);
    assert_eq!(
        doc.scenes().next().expect("scene").nodes().count(),
        persons + 1
    );
    assert_eq!(doc.materials().count(), 2 * persons + 2);
    let anims: Vec<_> = doc.animations().collect();
    assert_eq!(anims.len(), 1);
    assert_eq!(
        anims[0].channels().count(),
        persons * (3 * BONES + NUM_BODY_JOINTS) + 2
    );
    for ch in anims[0].channels() {
        let s = ch.sampler();
        assert_eq!(s.input().count(), frames);
        assert_eq!(s.output().count(), frames);
        assert_eq!(s.interpolation(), gltf::animation::Interpolation::Linear);
        assert!(s.input().min().is_some() && s.input().max().is_some());
    }
    for mesh in doc.meshes() {
        for prim in mesh.primitives() {
            let pos = prim.get(&gltf::Semantic::Positions).expect("positions");
            assert!(
                pos.min().is_some() && pos.max().is_some(),
                "mesh {}",
                mesh.index()
            );
            assert!(prim.material().index().is_some());
        }
    }
    let names = node_names(&bytes);
    let object = node_named(doc, &names, "object");
    assert!(object.mesh().is_some());
    // The whole file is importable (buffers decode).
    gltf::import_slice(&bytes).expect("import");
}

/// The animated local matrix of `node` at keyframe `k`.
fn trs_at(
    anim: &gltf::Animation<'_>,
    buffers: &[gltf::buffer::Data],
    node: usize,
    k: usize,
) -> Mat4 {
    let (s, r, t) = keys_at(anim, buffers, node, k);
    Mat4::from_scale_rotation_translation(s, r, t)
}

/// The animated scale, rotation (as stored) and translation of `node` at keyframe `k`.
fn keys_at(
    anim: &gltf::Animation<'_>,
    buffers: &[gltf::buffer::Data],
    node: usize,
    k: usize,
) -> (Vec3, Quat, Vec3) {
    use gltf::animation::util::ReadOutputs;
    let (mut t, mut r, mut s) = (Vec3::ZERO, Quat::IDENTITY, Vec3::ONE);
    for ch in anim
        .channels()
        .filter(|c| c.target().node().index() == node)
    {
        let reader = ch.reader(|b| Some(&buffers[b.index()]));
        match reader.read_outputs().expect("outputs") {
            ReadOutputs::Translations(mut it) => t = Vec3::from_array(it.nth(k).expect("key")),
            ReadOutputs::Rotations(it) => {
                r = Quat::from_array(it.into_f32().nth(k).expect("key"));
            }
            ReadOutputs::Scales(mut it) => s = Vec3::from_array(it.nth(k).expect("key")),
            ReadOutputs::MorphTargetWeights(_) => panic!("no morph targets"),
        }
    }
    (s, r, t)
}

#[test]
fn bones_follow_their_joints_every_frame() {
    let frames = 12;
    let mut scene = synthetic_scene(1, frames);
    // Make one bone flip through straight down/up to exercise the rotation continuity.
    for t in 0..frames {
        let a = scene.persons[0].joint(t, 18);
        let ang = t as f32 * 0.6;
        scene.persons[0].joints[t * NUM_BODY_JOINTS + 20] =
            a + 0.25 * Vec3::new(ang.sin(), ang.cos(), 0.0);
    }
    let bytes = encode(&scene, &GlbSceneOptions::default());
    let (doc, buffers, _) = gltf::import_slice(&bytes).expect("import");
    let anim = doc.animations().next().expect("animation");
    let p = &scene.persons[0];
    let names = node_names(&bytes);
    for node in doc.nodes() {
        let name = names[node.index()].clone();
        let Some((_, bone)) = name.split_once('/') else {
            continue;
        };
        if let Some((a, b)) = bone.split_once('-') {
            let (a, b) = (
                crate::scene::joint_index(a).expect("joint"),
                crate::scene::joint_index(b).expect("joint"),
            );
            let mut prev: Option<Quat> = None;
            for t in 0..frames {
                let m = trs_at(&anim, &buffers, node.index(), t);
                let base = m.transform_point3(Vec3::ZERO);
                let tip = m.transform_point3(Vec3::Y);
                assert!((base - p.joint(t, a)).length() < 1e-5, "{name} frame {t}");
                assert!((tip - p.joint(t, b)).length() < 1e-5, "{name} frame {t}");
                let (_, r, _) = keys_at(&anim, &buffers, node.index(), t);
                if let Some(q) = prev {
                    assert!(q.dot(r) > 0.0, "{name} frame {t}: quaternion sign flip");
                }
                prev = Some(r);
            }
        } else if let Some(j) = crate::scene::joint_index(bone) {
            for t in 0..frames {
                let m = trs_at(&anim, &buffers, node.index(), t);
                let c = m.transform_point3(Vec3::ZERO);
                assert!((c - p.joint(t, j)).length() < 1e-6, "{name} frame {t}");
            }
        }
    }
    let object = node_named(&doc, &names, "object");
    for t in 0..frames {
        let m = trs_at(&anim, &buffers, object.index(), t);
        let want = scene.object.poses[t].to_mat4();
        assert!(m.abs_diff_eq(want, 1e-5), "frame {t}");
    }
}

#[test]
fn contact_markers_are_hidden_without_contact() {
    let frames = 8;
    let scene = synthetic_scene(2, frames);
    let contacts = vec![
        (0..frames).map(|t| t % 3 == 0).collect::<Vec<_>>(),
        vec![true; 3], // shorter than the scene: the rest counts as no contact
    ];
    let opts = GlbSceneOptions {
        contacts: Some(&contacts),
        ..Default::default()
    };
    let bytes = encode(&scene, &opts);
    let (doc, buffers, _) = gltf::import_slice(&bytes).expect("import");
    assert_eq!(
        doc.nodes().count(),
        2 * (1 + BONES + NUM_BODY_JOINTS + 2) + 1
    );
    let anim = doc.animations().next().expect("animation");
    assert_eq!(
        anim.channels().count(),
        2 * (3 * BONES + NUM_BODY_JOINTS + 4) + 2
    );
    let mut seen = 0;
    let names = node_names(&bytes);
    for node in doc.nodes() {
        let name = names[node.index()].as_str();
        if !name.contains("/contact_") {
            continue;
        }
        seen += 1;
        let person = usize::from(name.starts_with("p1"));
        let side = usize::from(name.ends_with("right"));
        let scale_ch = anim
            .channels()
            .find(|c| {
                c.target().node().index() == node.index()
                    && c.target().property() == gltf::animation::Property::Scale
            })
            .expect("scale channel");
        assert_eq!(
            scale_ch.sampler().interpolation(),
            gltf::animation::Interpolation::Step
        );
        for t in 0..frames {
            let m = trs_at(&anim, &buffers, node.index(), t);
            let (s, _, tr) = m.to_scale_rotation_translation();
            let wrist = scene.persons[person].joint(t, WRISTS[side]);
            assert!((tr - wrist).length() < 1e-6);
            let flag = contacts[person].get(t).copied().unwrap_or(false);
            let on = flag && contact_wrists(&scene, &scene.persons[person], t)[side];
            assert_eq!(s.x > 0.0, on, "{name} frame {t}");
        }
    }
    assert_eq!(seen, 4);
}

#[test]
fn contact_wrists_prefers_the_nearer_hand() {
    let mut scene = synthetic_scene(1, 1);
    // Both wrists near the box (which is centred at z = 0.5): both shown.
    assert_eq!(contact_wrists(&scene, &scene.persons[0], 0), [true, true]);
    // Move the right wrist far away.
    scene.persons[0].joints[WRISTS[1]] = Vec3::new(-1.0, 0.2, -1.0);
    assert_eq!(contact_wrists(&scene, &scene.persons[0], 0), [true, false]);
    // Out-of-range frame: both.
    assert_eq!(contact_wrists(&scene, &scene.persons[0], 5), [true, true]);
}

#[test]
fn single_frame_and_meshless_scenes_encode() {
    let mut scene = synthetic_scene(1, 1);
    scene.mesh = Mesh {
        vertices: Vec::new(),
        faces: Vec::new(),
    };
    let bytes = encode(&scene, &GlbSceneOptions::default());
    let gltf = gltf::Gltf::from_slice(&bytes).expect("valid");
    let object = node_named(&gltf.document, &node_names(&bytes), "object");
    assert!(object.mesh().is_none());
}

#[test]
fn invalid_scenes_are_errors_not_panics() {
    let opts = GlbSceneOptions::default();
    let base = synthetic_scene(2, 5);

    let mut s = base.clone();
    s.object.poses.clear();
    assert!(encode_scene_glb(&s, &opts).is_err());

    let mut s = base.clone();
    s.fps = 0.0;
    assert!(encode_scene_glb(&s, &opts).is_err());

    let mut s = base.clone();
    s.persons[1].joints[10].y = f32::NAN;
    let e = encode_scene_glb(&s, &opts).expect_err("nan");
    assert_eq!(e.frame, Some(0));

    let mut s = base.clone();
    s.persons[0].joints.truncate(NUM_BODY_JOINTS * 3);
    assert!(encode_scene_glb(&s, &opts).is_err());

    let mut s = base.clone();
    s.persons[0].num_joints = 5;
    assert!(encode_scene_glb(&s, &opts).is_err());

    let mut s = base.clone();
    s.mesh.faces.push([0, 1, 99]);
    assert!(encode_scene_glb(&s, &opts).is_err());

    let mut s = base.clone();
    s.object.poses[2].rotation = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    assert!(encode_scene_glb(&s, &opts).is_err());

    let bad_opts = GlbSceneOptions {
        bone_radius: -1.0,
        ..Default::default()
    };
    assert!(encode_scene_glb(&base, &bad_opts).is_err());

    // The error of the public writer names the file.
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join("bad.glb");
    let mut s = base.clone();
    s.fps = f64::NAN;
    let err = write_scene_glb(&path, &s, &opts).expect_err("nan fps");
    assert!(err.to_string().contains("bad.glb"), "{err}");
    assert!(!path.exists());
}

#[test]
fn write_scene_glb_writes_a_loadable_file() {
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join("scene.glb");
    let scene = synthetic_scene(3, 4);
    write_scene_glb(&path, &scene, &GlbSceneOptions::default()).expect("write");
    let bytes = std::fs::read(&path).expect("read");
    assert_eq!(&bytes[..4], b"glTF");
    assert_eq!(
        u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes")) as usize,
        bytes.len()
    );
    gltf::import(&path).expect("import from disk");
    // Deterministic.
    assert_eq!(bytes, encode(&scene, &GlbSceneOptions::default()));
}

/// Writes `/tmp/demo.glb` from the demo scene (run with `--ignored`).
#[test]
#[ignore]
fn demo_scene_to_glb() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = crate::io::read_scene(&root.join("assets/demo/scene.toml")).expect("demo scene");
    let frames = scene.frames();
    let contacts: Vec<Vec<bool>> = scene
        .persons
        .iter()
        .map(|_| (0..frames).map(|t| t >= frames / 3).collect())
        .collect();
    let opts = GlbSceneOptions {
        contacts: Some(&contacts),
        ..Default::default()
    };
    let path = std::path::Path::new("/tmp/demo.glb");
    write_scene_glb(path, &scene, &opts).expect("write");
    let (doc, _, _) = gltf::import(path).expect("load");
    let anim = doc.animations().next().expect("animation");
    assert!(
        anim.channels()
            .all(|c| c.sampler().input().count() == frames)
    );
}
