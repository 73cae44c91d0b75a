//! Round trips of every scene reader/writer (`mochi::io`), BVH parsing and forward kinematics.
//! Fixtures are built in temporary folders; nothing outside them is read.

use std::path::Path;

use glam::{Quat, Vec3};
use mochi::io::{
    self, JointMap, read_mesh, read_npy_f32, read_npz_f32, read_scene, scene_files, write_glb,
    write_npy_f32, write_obj, write_ply, write_scene, write_stl,
};
use mochi::scene::{JOINT_NAMES, Mesh, ObjectTrack, Person, Pose, Scene};
use proptest::prelude::*;

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// An `.npy` file with a hand-written header (as numpy writes it) and raw payload.
fn npy_bytes(descr: &str, shape: &[usize], payload: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(payload);
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn npy_f32_round_trips_bit_for_bit(
        shape in prop::collection::vec(0usize..5, 0..4),
        seed in prop::collection::vec(any::<u32>(), 0..100),
    ) {
        let n: usize = shape.iter().product();
        let data: Vec<f32> = (0..n).map(|i| f32::from_bits(seed.get(i).copied().unwrap_or(i as u32))).collect();
        let dir = tmp();
        let path = dir.path().join("a.npy");
        write_npy_f32(&path, &shape, &data).expect("write");
        let (s, d) = read_npy_f32(&path).expect("read");
        prop_assert_eq!(s, shape);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        prop_assert_eq!(bits(&d), bits(&data));
    }
}

#[test]
fn npy_f32_keeps_a_signalling_nan() {
    // Found by the property test: reading `<f4` through f64 quieted 0x7f800001 to 0x7fc00001.
    let data = [
        f32::from_bits(0x7f80_0001),
        f32::from_bits(0xffbf_ffff),
        1.0,
    ];
    let dir = tmp();
    let path = dir.path().join("nan.npy");
    write_npy_f32(&path, &[3], &data).expect("write");
    let (_, d) = read_npy_f32(&path).expect("read");
    let bits: Vec<u32> = d.iter().map(|x| x.to_bits()).collect();
    assert_eq!(bits, [0x7f80_0001, 0xffbf_ffff, 1.0f32.to_bits()]);
}

#[test]
fn npy_f64_is_read_as_f32() {
    let values = [1.5f64, -2.25, 1e-3, 3.0e38, 0.1, 7.0];
    let payload: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    let dir = tmp();
    let path = dir.path().join("b.npy");
    std::fs::write(&path, npy_bytes("<f8", &[2, 3], &payload)).expect("fixture");
    let (shape, data) = read_npy_f32(&path).expect("read");
    assert_eq!(shape, vec![2, 3]);
    let expected: Vec<f32> = values.iter().map(|&v| v as f32).collect();
    assert_eq!(data, expected);
}

#[test]
fn npz_arrays_are_read_by_key() {
    use npyz::WriterBuilder;
    let dir = tmp();
    let path = dir.path().join("c.npz");
    let joints: Vec<f32> = (0..2 * 22 * 3).map(|i| i as f32 * 0.01).collect();
    {
        let mut npz = npyz::npz::NpzWriter::create(&path).expect("npz");
        let options = npyz::zip::write::FileOptions::default()
            .compression_method(npyz::zip::CompressionMethod::Deflated);
        let mut w = npz
            .array::<f32>("joints", options)
            .expect("entry")
            .default_dtype()
            .shape(&[2, 22, 3])
            .begin_nd()
            .expect("begin");
        w.extend(joints.iter().copied()).expect("data");
        w.finish().expect("finish");
        let mut w = npz
            .array::<f64>("betas", npyz::zip::write::FileOptions::default())
            .expect("entry")
            .default_dtype()
            .shape(&[2])
            .begin_nd()
            .expect("begin");
        w.extend([0.5f64, -0.5]).expect("data");
        w.finish().expect("finish");
    }
    let (shape, data) = read_npz_f32(&path, "joints").expect("joints");
    assert_eq!(shape, vec![2, 22, 3]);
    assert_eq!(data, joints);
    let (_, betas) = read_npz_f32(&path, "betas").expect("betas");
    assert_eq!(betas, vec![0.5, -0.5]);
    let err = read_npz_f32(&path, "poses").expect_err("no such key");
    let msg = err.to_string();
    assert!(
        msg.contains("`poses`") && msg.contains("`joints`") && msg.contains("c.npz"),
        "{msg}"
    );
}

/// A closed, non-degenerate test mesh: a unit tetrahedron plus a quad split in two.
fn test_mesh() -> Mesh {
    Mesh {
        vertices: vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.3, 0.0, 0.0),
            Vec3::new(0.0, 0.3, 0.0),
            Vec3::new(0.0, 0.0, 0.3),
            Vec3::new(0.123_456_79, -0.1, 0.7),
        ],
        faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3], [1, 4, 3]],
    }
}

/// The triangles as position triples, for format-independent comparison.
fn soup(m: &Mesh) -> Vec<[Vec3; 3]> {
    m.faces
        .iter()
        .map(|f| f.map(|i| m.vertices[i as usize]))
        .collect()
}

fn assert_same_surface(a: &Mesh, b: &Mesh) {
    let (sa, sb) = (soup(a), soup(b));
    assert_eq!(sa.len(), sb.len());
    for (ta, tb) in sa.iter().zip(&sb) {
        for (va, vb) in ta.iter().zip(tb) {
            assert!(va.distance(*vb) <= 1e-6, "{va} vs {vb}");
        }
    }
}

#[test]
fn mesh_writers_round_trip_through_the_readers() {
    let dir = tmp();
    let mesh = test_mesh();
    type Writer = fn(&Path, &Mesh) -> Result<(), io::DataError>;
    let writers: [(&str, Writer); 4] = [
        ("m.obj", write_obj),
        ("m.ply", write_ply),
        ("m.stl", write_stl),
        ("m.glb", write_glb),
    ];
    for (name, write) in writers {
        let path = dir.path().join(name);
        write(&path, &mesh).expect(name);
        let back = read_mesh(&path, 1.0).expect(name);
        assert_same_surface(&mesh, &back);
        io::validate_mesh(&path, &back).expect(name);
        // PLY and GLB keep the vertex order; OBJ (tobj) and STL renumber by first use.
        if name == "m.ply" || name == "m.glb" {
            assert_eq!(back, mesh, "{name} keeps vertices and indices");
        }
        let scaled = read_mesh(&path, 2.0).expect(name);
        let doubled = Mesh {
            vertices: back.vertices.iter().map(|v| *v * 2.0).collect(),
            faces: back.faces.clone(),
        };
        assert_eq!(scaled, doubled, "{name}");
    }
}

#[test]
fn obj_polygons_are_triangulated_and_objects_merged() {
    let dir = tmp();
    let path = dir.path().join("q.obj");
    let text = "mtllib missing.mtl\no a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n\
                o b\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf 5 6 7\n";
    std::fs::write(&path, text).expect("fixture");
    let mesh = read_mesh(&path, 1.0).expect("read");
    assert_eq!(mesh.vertices.len(), 7);
    assert_eq!(mesh.faces.len(), 3);
    assert_eq!(
        mesh.vertices[mesh.faces[2][0] as usize],
        Vec3::new(0.0, 0.0, 1.0)
    );
}

#[test]
fn binary_ply_and_ascii_stl_are_read() {
    let dir = tmp();
    // Binary little-endian PLY: 4 vertices (float x y z + an extra property), one quad.
    let mut ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n\
        property float y\nproperty float z\nproperty uchar red\nelement face 1\n\
        property list uchar uint vertex_index\nend_header\n"
        .to_vec();
    for v in [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ] {
        for x in v {
            ply.extend_from_slice(&x.to_le_bytes());
        }
        ply.push(255);
    }
    ply.push(4);
    for i in [0u32, 1, 2, 3] {
        ply.extend_from_slice(&i.to_le_bytes());
    }
    let path = dir.path().join("b.ply");
    std::fs::write(&path, ply).expect("fixture");
    let mesh = read_mesh(&path, 1.0).expect("binary ply");
    assert_eq!(mesh.vertices.len(), 4);
    assert_eq!(mesh.faces, vec![[0, 1, 2], [0, 2, 3]]);

    let stl = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n\
               endloop\nendfacet\nfacet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\n\
               vertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
    let path = dir.path().join("a.stl");
    std::fs::write(&path, stl).expect("fixture");
    let mesh = read_mesh(&path, 1.0).expect("ascii stl");
    assert_eq!(mesh.vertices.len(), 4, "shared vertices merged");
    assert_eq!(mesh.faces.len(), 2);
}

#[test]
fn gltf_node_transforms_are_applied() {
    let dir = tmp();
    let positions: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    let bin: Vec<u8> = positions.iter().flat_map(|x| x.to_le_bytes()).collect();
    std::fs::write(dir.path().join("tri.bin"), &bin).expect("bin");
    let gltf = r#"{
      "asset": {"version": "2.0"},
      "scene": 0,
      "scenes": [{"nodes": [0]}],
      "nodes": [
        {"translation": [0, 2, 0], "children": [1]},
        {"scale": [2, 2, 2], "mesh": 0},
        {"mesh": 0}
      ],
      "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
      "buffers": [{"uri": "tri.bin", "byteLength": 36}],
      "bufferViews": [{"buffer": 0, "byteLength": 36}],
      "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                     "min": [0, 0, 0], "max": [1, 1, 0]}]
    }"#;
    let path = dir.path().join("t.gltf");
    std::fs::write(&path, gltf).expect("gltf");
    let mesh = read_mesh(&path, 1.0).expect("read");
    // Node 2 is not in the scene: one triangle, scaled by 2 then lifted by 2.
    assert_eq!(mesh.faces, vec![[0, 1, 2]]);
    assert_eq!(
        mesh.vertices,
        vec![
            Vec3::new(0.0, 2.0, 0.0),
            Vec3::new(2.0, 2.0, 0.0),
            Vec3::new(0.0, 4.0, 0.0)
        ]
    );
}

/// A 3-joint chain with a known rotation; FK checked against hand-computed positions.
const CHAIN_BVH: &str = "HIERARCHY
ROOT root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT mid
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT tip
    {
      OFFSET 0 1 0
      CHANNELS 2 Xrotation Yrotation
      End Site
      {
        OFFSET 1 0 0
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 90 0 0 90 0 0 0 0
0 0 0 0 0 0 0 0 0
90 90
";

fn assert_close(a: Vec3, b: Vec3) {
    assert!(a.distance(b) < 1e-5, "{a} vs {b}");
}

#[test]
fn bvh_parses_and_forward_kinematics_match_hand_computation() {
    let bvh = io::parse_bvh(CHAIN_BVH, Path::new("chain.bvh")).expect("parse");
    assert_eq!(bvh.joints.len(), 3);
    assert_eq!(bvh.joints[1].parent, Some(0));
    assert_eq!(bvh.joints[2].parent, Some(1));
    assert_eq!(bvh.joints[2].end_site, Some(Vec3::X));
    assert_eq!(bvh.num_channels(), 11);
    assert_eq!(bvh.num_frames(), 2);
    assert!((bvh.fps() - 30.0).abs() < 1e-3);
    let g = bvh.global_positions();
    assert_eq!(g.len(), 2 * 3);
    // Frame 0: root at (1,2,3) turned 90° about z maps +y to −x; mid adds another 90° about z.
    assert_close(g[0], Vec3::new(1.0, 2.0, 3.0));
    assert_close(g[1], Vec3::new(0.0, 2.0, 3.0));
    assert_close(g[2], Vec3::new(0.0, 1.0, 3.0));
    // Frame 1 (values wrap lines): only the tip rotates, which moves nothing of the 3 joints.
    assert_close(g[3], Vec3::ZERO);
    assert_close(g[4], Vec3::new(0.0, 1.0, 0.0));
    assert_close(g[5], Vec3::new(0.0, 2.0, 0.0));
}

#[test]
fn bvh_channel_order_is_respected() {
    let make = |order: &str| {
        format!(
            "HIERARCHY\nROOT r\n{{\nOFFSET 0 0 0\nCHANNELS 2 {order}\nJOINT c\n{{\nOFFSET 1 0 0\n\
             CHANNELS 0\n}}\n}}\nMOTION\nFrames: 1\nFrame Time: 0.01\n90 90\n"
        )
    };
    // Rx(90)·Ry(90)·x̂ = Rx(90)·(−ẑ) = ŷ;  Ry(90)·Rx(90)·x̂ = Ry(90)·x̂ = −ẑ.
    let xy = io::parse_bvh(&make("Xrotation Yrotation"), Path::new("xy.bvh")).expect("xy");
    assert_close(xy.global_positions()[1], Vec3::Y);
    let yx = io::parse_bvh(&make("Yrotation Xrotation"), Path::new("yx.bvh")).expect("yx");
    assert_close(yx.global_positions()[1], -Vec3::Z);
}

/// `(name, parent, offset, end site)` of the CMU BVH skeleton (offsets of `scaled_131_01.bvh`).
#[allow(clippy::type_complexity)]
const CMU: &[(&str, Option<&str>, [f32; 3], Option<[f32; 3]>)] = &[
    ("Hips", None, [0.0, 0.0, 0.0], None),
    ("LHipJoint", Some("Hips"), [0.0, 0.0, 0.0], None),
    (
        "LeftHip",
        Some("LHipJoint"),
        [0.070429, -0.092715, 0.040477],
        None,
    ),
    (
        "LeftKnee",
        Some("LeftHip"),
        [0.140731, -0.386656, 0.0],
        None,
    ),
    (
        "LeftAnkle",
        Some("LeftKnee"),
        [0.133642, -0.367180, 0.0],
        None,
    ),
    (
        "LeftToe",
        Some("LeftAnkle"),
        [0.008365, -0.022983, 0.124964],
        Some([0.0, 0.0, 0.064059]),
    ),
    ("RHipJoint", Some("Hips"), [0.0, 0.0, 0.0], None),
    (
        "RightHip",
        Some("RHipJoint"),
        [-0.066785, -0.092715, 0.040477],
        None,
    ),
    (
        "RightKnee",
        Some("RightHip"),
        [-0.139168, -0.382361, 0.0],
        None,
    ),
    (
        "RightAnkle",
        Some("RightKnee"),
        [-0.134591, -0.369785, 0.0],
        None,
    ),
    (
        "RightToe",
        Some("RightAnkle"),
        [-0.009852, -0.027067, 0.114539],
        Some([0.0, 0.0, 0.059309]),
    ),
    ("lowerback", Some("Hips"), [0.0, 0.0, 0.0], None),
    (
        "Chest",
        Some("lowerback"),
        [-0.001301, 0.112132, 0.000180],
        None,
    ),
    (
        "Chest2",
        Some("Chest"),
        [-0.000405, 0.112342, -0.000301],
        None,
    ),
    ("lowerneck", Some("Chest2"), [0.0, 0.0, 0.0], None),
    (
        "Neck",
        Some("lowerneck"),
        [0.000054, 0.090883, 0.006038],
        None,
    ),
    (
        "Head",
        Some("Neck"),
        [-0.000598, 0.090268, 0.000743],
        Some([-0.000259, 0.092175, -0.000334]),
    ),
    ("LeftCollar", Some("Chest2"), [0.0, 0.0, 0.0], None),
    (
        "LeftShoulder",
        Some("LeftCollar"),
        [0.172369, 0.083022, -0.000958],
        None,
    ),
    (
        "LeftElbow",
        Some("LeftShoulder"),
        [0.0, -0.239947, 0.0],
        None,
    ),
    ("LeftWrist", Some("LeftElbow"), [0.0, -0.184906, 0.0], None),
    ("lhand", Some("LeftWrist"), [0.0, 0.0, 0.0], None),
    (
        "LFingers",
        Some("lhand"),
        [0.0, -0.037129, 0.0],
        Some([0.0, -0.029935, 0.0]),
    ),
    (
        "LThumb",
        Some("LeftWrist"),
        [0.0, 0.0, 0.0],
        Some([0.0, -0.030392, 0.030392]),
    ),
    ("RightCollar", Some("Chest2"), [0.0, 0.0, 0.0], None),
    (
        "RightShoulder",
        Some("RightCollar"),
        [-0.160129, 0.074291, -0.012798],
        None,
    ),
    (
        "RightElbow",
        Some("RightShoulder"),
        [0.0, -0.251781, 0.0],
        None,
    ),
    (
        "RightWrist",
        Some("RightElbow"),
        [0.0, -0.194402, 0.0],
        None,
    ),
    ("rhand", Some("RightWrist"), [0.0, 0.0, 0.0], None),
    (
        "RFingers",
        Some("rhand"),
        [0.0, -0.034798, 0.0],
        Some([0.0, -0.028055, 0.0]),
    ),
    (
        "RThumb",
        Some("RightWrist"),
        [0.0, 0.0, 0.0],
        Some([0.0, -0.028484, 0.028484]),
    ),
];

/// A CMU-skeleton BVH whose root walks along +z at hip height 0.87 m, all rotations zero.
fn cmu_bvh(frames: usize, frame_time: f64) -> String {
    fn emit(out: &mut String, index: usize, depth: usize) {
        let (name, parent, o, end) = CMU[index];
        let pad = "  ".repeat(depth);
        let kind = if parent.is_none() { "ROOT" } else { "JOINT" };
        let channels = if parent.is_none() {
            "6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"
        } else {
            "3 Zrotation Yrotation Xrotation"
        };
        out.push_str(&format!(
            "{pad}{kind} {name}\n{pad}{{\n{pad}  OFFSET {} {} {}\n{pad}  CHANNELS {channels}\n",
            o[0], o[1], o[2]
        ));
        for (child, c) in CMU.iter().enumerate() {
            if c.1 == Some(name) {
                emit(out, child, depth + 1);
            }
        }
        if let Some(e) = end {
            out.push_str(&format!(
                "{pad}  End Site\n{pad}  {{\n{pad}    OFFSET {} {} {}\n{pad}  }}\n",
                e[0], e[1], e[2]
            ));
        }
        out.push_str(&format!("{pad}}}\n"));
    }
    let mut out = String::from("HIERARCHY\n");
    emit(&mut out, 0, 0);
    out.push_str(&format!(
        "MOTION\nFrames: {frames}\nFrame Time: {frame_time}\n"
    ));
    for t in 0..frames {
        let mut values = vec![0.0f32; 6 + 3 * (CMU.len() - 1)];
        values[1] = 0.87;
        values[2] = 0.01 * t as f32;
        let line: Vec<String> = values.iter().map(|v| v.to_string()).collect();
        out.push_str(&line.join(" "));
        out.push('\n');
    }
    out
}

#[test]
fn cmu_map_gives_22_distinct_y_up_joints() {
    let bvh = io::parse_bvh(&cmu_bvh(2, 1.0 / 30.0), Path::new("cmu.bvh")).expect("parse");
    assert_eq!(bvh.joints.len(), 31);
    let body = bvh.to_body_joints(&JointMap::cmu(), 1.0).expect("map");
    assert_eq!(body.len(), 2 * 22);
    let f = &body[..22];
    for i in 0..22 {
        for j in 0..i {
            let d = f[i].distance(f[j]);
            assert!(
                d > 0.02,
                "`{}` and `{}` are {d} m apart",
                JOINT_NAMES[i],
                JOINT_NAMES[j]
            );
        }
    }
    let joint = |name: &str| f[mochi::scene::joint_index(name).expect(name)];
    assert!(joint("head").y > joint("neck").y && joint("neck").y > joint("spine3").y);
    assert!(joint("spine3").y > joint("spine2").y && joint("spine2").y > joint("spine1").y);
    assert!(joint("spine1").y > joint("pelvis").y);
    assert!(
        joint("left_hip").x > 0.0 && joint("right_hip").x < 0.0,
        "left is +x"
    );
    let feet = joint("left_foot").y.min(joint("right_foot").y);
    assert!(feet.abs() < 0.05, "feet near the ground: {feet}");
    // Scaling applies to every position; frame 1 moved 1 cm along z.
    let half = bvh.to_body_joints(&JointMap::cmu(), 0.5).expect("map");
    assert_close(half[3], f[3] * 0.5);
    assert_close(body[22] - f[0], Vec3::new(0.0, 0.0, 0.01));
}

/// Manual check against a real CMU file: `MOCHI_SAMPLE_BVH=…/scaled_131_01.bvh cargo test
/// --test io_roundtrip -- --ignored`.
#[test]
#[ignore = "needs MOCHI_SAMPLE_BVH pointing at a CMU BVH"]
fn sample_cmu_bvh_is_y_up_with_feet_near_the_ground() {
    let Ok(path) = std::env::var("MOCHI_SAMPLE_BVH") else {
        return;
    };
    let bvh = io::read_bvh(Path::new(&path)).expect("read");
    let body = bvh.to_body_joints(&JointMap::cmu(), 1.0).expect("map");
    let frames = body.len() / 22;
    let mut lowest = Vec::new();
    let mut heights = Vec::new();
    for f in body.chunks_exact(22) {
        lowest.push(f.iter().map(|p| p.y).fold(f32::INFINITY, f32::min));
        heights.push(f[15].y - lowest[lowest.len() - 1]);
    }
    lowest.sort_by(f32::total_cmp);
    heights.sort_by(f32::total_cmp);
    println!(
        "{frames} frames at {:.3} fps; lowest joint y median {:.3} (min {:.3}); head above lowest median {:.3}",
        bvh.fps(),
        lowest[frames / 2],
        lowest[0],
        heights[frames / 2]
    );
    assert!(lowest[frames / 2].abs() < 0.1);
    assert!(heights[frames / 2] > 1.2 && heights[frames / 2] < 2.0);
    let person = Person {
        name: "sample".into(),
        num_joints: 22,
        joints: body,
        rotations: None,
    };
    io::validate_person(Path::new(&path), "bvh", &person).expect("plausible");
}

/// A plausible two-person scene: standing stick figures and a box moving along x.
pub fn test_scene(frames: usize) -> Scene {
    let person = |name: &str, x: f32| {
        let mut joints = Vec::new();
        for t in 0..frames {
            for j in 0..22 {
                let y = 0.05 + 1.5 * (j as f32 / 21.0);
                joints.push(Vec3::new(x + 0.01 * (j % 3) as f32, y, 0.001 * t as f32));
            }
        }
        Person {
            name: name.into(),
            num_joints: 22,
            joints,
            rotations: None,
        }
    };
    let poses = (0..frames)
        .map(|t| Pose {
            rotation: Quat::from_rotation_y(0.1 * t as f32).normalize(),
            translation: Vec3::new(0.1 * t as f32, 0.8, -0.3),
        })
        .collect();
    Scene {
        fps: 29.97,
        persons: vec![person("alice", -0.5), person("bob o'neil", 0.5)],
        object: ObjectTrack { poses },
        mesh: test_mesh(),
        repaired_frames: vec![1, 3],
    }
}

fn assert_scenes_equal(a: &Scene, b: &Scene) {
    assert_eq!(a.fps, b.fps);
    assert_eq!(a.persons, b.persons);
    assert_eq!(a.mesh, b.mesh);
    assert_eq!(a.repaired_frames, b.repaired_frames);
    assert_eq!(a.object.poses.len(), b.object.poses.len());
    for (p, q) in a.object.poses.iter().zip(&b.object.poses) {
        assert_eq!(p.translation, q.translation);
        assert!(
            p.rotation.angle_between(q.rotation) < 1e-6,
            "{p:?} vs {q:?}"
        );
    }
}

#[test]
fn manifest_write_then_read_is_equal() {
    let dir = tmp();
    let scene = test_scene(5);
    let manifest = write_scene(&scene, &dir.path().join("out"), "s").expect("write");
    assert_eq!(manifest, dir.path().join("out").join("s.toml"));
    let back = read_scene(&manifest).expect("read");
    assert_scenes_equal(&scene, &back);
    let text = std::fs::read_to_string(&manifest).expect("manifest");
    assert!(text.contains("repaired-frames"), "{text}");
    let files = scene_files(&manifest).expect("files");
    let names: Vec<String> = files
        .iter()
        .map(|f| {
            f.file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("")
                .to_string()
        })
        .collect();
    assert_eq!(
        names,
        [
            "s.toml",
            "s_alice_joints.npy",
            "s_bob_o_neil_joints.npy",
            "s_object_poses.npy",
            "s_mesh.ply"
        ]
    );
    assert!(files.iter().all(|f| f.exists()), "{files:?}");
    // Writing the read-back scene again gives identical bytes.
    let again = write_scene(&back, &dir.path().join("again"), "s").expect("rewrite");
    for name in &names {
        let a = std::fs::read(manifest.with_file_name(name)).expect("a");
        let b = std::fs::read(again.with_file_name(name)).expect("b");
        assert_eq!(a, b, "{name}");
    }
}

#[test]
fn manifest_reads_bvh_and_npz_persons() {
    use npyz::WriterBuilder;
    let dir = tmp();
    let frames = 4;
    let scene = test_scene(frames);
    let manifest = write_scene(&scene, dir.path(), "s").expect("write");
    std::fs::write(dir.path().join("walk.bvh"), cmu_bvh(frames, 1.0 / 29.97)).expect("bvh");
    let joints: Vec<f32> = scene.persons[0]
        .joints
        .iter()
        .flat_map(|v| v.to_array())
        .collect();
    {
        let mut npz = npyz::npz::NpzWriter::create(dir.path().join("a.npz")).expect("npz");
        let mut w = npz
            .array::<f32>("pos", Default::default())
            .expect("entry")
            .default_dtype()
            .shape(&[frames as u64, 22, 3])
            .begin_nd()
            .expect("begin");
        w.extend(joints.iter().copied()).expect("data");
        w.finish().expect("finish");
    }
    let text = std::fs::read_to_string(&manifest).expect("manifest");
    let text = text
        .replacen(
            "joints = \"s_alice_joints.npy\"",
            "joints = \"a.npz\"\nnpz-key = \"pos\"",
            1,
        )
        .replacen(
            "joints = \"s_bob_o_neil_joints.npy\"",
            "bvh = \"walk.bvh\"\nbvh-scale = 1.0",
            1,
        );
    std::fs::write(&manifest, text).expect("edit");
    let back = read_scene(&manifest).expect("read");
    assert_eq!(back.persons[0], scene.persons[0]);
    let bob = &back.persons[1];
    assert_eq!(bob.frames(), frames);
    let expected = io::parse_bvh(&cmu_bvh(frames, 1.0 / 29.97), Path::new("walk.bvh"))
        .expect("parse")
        .to_body_joints(&JointMap::cmu(), 1.0)
        .expect("map");
    assert_eq!(bob.joints, expected);
    let files = scene_files(&manifest).expect("files");
    assert_eq!(files[1], dir.path().join("a.npz"));
    assert_eq!(files[2], dir.path().join("walk.bvh"));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Truncated or corrupted inputs give errors, never panics.
    #[test]
    fn readers_do_not_panic_on_damaged_files(cut in 0.0f64..1.0, at in 0.0f64..1.0, byte in any::<u8>()) {
        let damage = |bytes: &[u8]| {
            let mut b = bytes[..(bytes.len() as f64 * cut) as usize].to_vec();
            if !b.is_empty() {
                let i = ((b.len() - 1) as f64 * at) as usize;
                b[i] = byte;
            }
            b
        };
        let text = String::from_utf8_lossy(&damage(CHAIN_BVH.as_bytes())).to_string();
        let _ = io::parse_bvh(&text, Path::new("x.bvh")).map(|b| b.global_positions());
        let dir = tmp();
        let mesh = test_mesh();
        type Writer = fn(&Path, &Mesh) -> Result<(), io::DataError>;
        let writers: [(&str, Writer); 4] =
            [("m.obj", write_obj), ("m.ply", write_ply), ("m.stl", write_stl), ("m.glb", write_glb)];
        for (name, write) in writers {
            let path = dir.path().join(name);
            write(&path, &mesh).expect(name);
            let bytes = std::fs::read(&path).expect(name);
            std::fs::write(&path, damage(&bytes)).expect(name);
            if let Ok(m) = read_mesh(&path, 1.0) {
                let _ = io::validate_mesh(&path, &m);
            }
        }
        let path = dir.path().join("a.npy");
        write_npy_f32(&path, &[2, 3], &[1.0; 6]).expect("npy");
        let bytes = std::fs::read(&path).expect("npy");
        std::fs::write(&path, damage(&bytes)).expect("npy");
        let _ = read_npy_f32(&path);
    }
}
