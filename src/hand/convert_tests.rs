//! Tests of the MakeHuman hand converter.

use super::*;
use crate::hand::derive::fps;

/// Regenerates the committed asset from the MakeHuman files (not run by default):
/// `MOCHI_MAKEHUMAN_DIR=… cargo test --lib hand::convert -- --ignored`.
#[test]
#[ignore]
fn generate_committed_asset() {
    let dir = std::env::var("MOCHI_MAKEHUMAN_DIR")
        .unwrap_or_else(|_| "/work/shared/data/makehuman".into());
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hand");
    let files = convert_makehuman(Path::new(&dir), &out).unwrap();
    let a = HandAsset::load(&files[0]).unwrap();
    eprintln!(
        "vertices {} faces {} palm {} contact {} keypoints {} pairs {}",
        a.vertices.len(),
        a.faces.len(),
        a.palm_vertices.len(),
        a.contact_vertices.len(),
        a.keypoints.len(),
        a.keypoint_pairs.len()
    );
    for (n, j) in a.joint_names.iter().zip(&a.joints) {
        eprintln!("{n:8} {j:?}");
    }
    for (i, l) in a.limits.iter().enumerate() {
        eprintln!("limit {} axes {:?}", i + 1, l.axes);
    }
    for k in &a.keypoints {
        eprintln!("kp {k:?}");
    }
    eprintln!(
        "body axes {:?} pos {:?}",
        a.body_wrist_axes, a.body_wrist_position
    );
}

#[test]
fn obj_parser_reads_body_group_and_reports_lines() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\ng other\nf 1 2 3\ng body\nf 1/1 2/2 4/3 3/4\n";
    let obj = parse_obj(Path::new("t.obj"), text).unwrap();
    assert_eq!(obj.vertices.len(), 4);
    assert_eq!(obj.body_faces, vec![vec![0, 1, 3, 2]]);
    let err = parse_obj(Path::new("t.obj"), "v 0 0\n").unwrap_err();
    assert!(err.to_string().contains("t.obj:1"), "{err}");
    let err = parse_obj(Path::new("t.obj"), "v 0 0 0\ng body\nf 1 2 9\n").unwrap_err();
    assert!(err.to_string().contains("t.obj:3"), "{err}");
}

#[test]
fn fps_is_spread_and_deterministic() {
    let pos: Vec<DVec3> = (0..50).map(|i| DVec3::new(i as f64, 0.0, 0.0)).collect();
    let cand: Vec<usize> = (0..50).collect();
    let s = fps(&cand, &pos, 3, DVec3::ZERO);
    assert_eq!(s, vec![0, 25, 49]);
    assert_eq!(fps(&cand[..2], &pos, 3, DVec3::ZERO), vec![0, 1]);
}

/// Writes a tiny synthetic MakeHuman-like hand (one box per bone) into `dir`.
/// Fingers point along +z (decimetres), the back of the hand is +y.
fn write_fixture(dir: &Path, drop_bone: Option<&str>) {
    let mut verts: Vec<[f64; 3]> = Vec::new();
    let mut faces: Vec<[usize; 4]> = Vec::new();
    let mut weights: BTreeMap<String, Vec<(usize, f64)>> = BTreeMap::new();
    let mut boxed = |lo: [f64; 3], hi: [f64; 3], bone: &str, verts: &mut Vec<[f64; 3]>| {
        let base = verts.len();
        for i in 0..8 {
            let c = |k: usize| if i & (1 << k) != 0 { hi[k] } else { lo[k] };
            verts.push([c(0), c(1), c(2)]);
        }
        for f in [
            [0, 4, 6, 2],
            [1, 3, 7, 5],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 2, 3, 1],
            [4, 5, 7, 6],
        ] {
            faces.push(f.map(|k| base + k));
        }
        weights
            .entry(bone.to_string())
            .or_default()
            .extend((base..base + 8).map(|v| (v, 1.0)));
    };
    let seg = |a: [f64; 3], b: [f64; 3]| {
        let lo = [0, 1, 2].map(|k| a[k].min(b[k]) - 0.06);
        let hi = [0, 1, 2].map(|k| a[k].max(b[k]) + 0.06);
        (lo, hi)
    };
    let mut heads: BTreeMap<String, [f64; 3]> = BTreeMap::new();
    let mut tails: BTreeMap<String, [f64; 3]> = BTreeMap::new();
    heads.insert("wrist.R".into(), [0.0, 0.0, 0.0]);
    tails.insert("wrist.R".into(), [0.0, 0.0, 0.3]);
    let mcp = [
        (2, 0.3, 1.0),
        (3, 0.1, 1.05),
        (4, -0.1, 1.0),
        (5, -0.3, 0.9),
    ];
    for (f, x, z) in mcp {
        for s in 1..=3 {
            let a = [x, 0.0, z + 0.3 * (s - 1) as f64];
            let b = [x, 0.0, z + 0.3 * s as f64];
            heads.insert(format!("finger{f}-{s}.R"), a);
            tails.insert(format!("finger{f}-{s}.R"), b);
        }
        let m = format!("metacarpal{}.R", f - 1);
        heads.insert(m.clone(), [0.0, 0.0, 0.3]);
        tails.insert(m, [x, 0.0, z]);
    }
    let thumb = [
        [0.3, -0.1, 0.2],
        [0.6, -0.15, 0.5],
        [0.8, -0.2, 0.8],
        [0.9, -0.2, 1.0],
    ];
    for s in 1..=3 {
        heads.insert(format!("finger1-{s}.R"), thumb[s - 1]);
        tails.insert(format!("finger1-{s}.R"), thumb[s]);
    }
    boxed([-0.4, -0.12, 0.0], [0.4, 0.12, 0.9], "wrist.R", &mut verts);
    boxed(
        [-0.3, -0.1, -1.0],
        [0.3, 0.1, -0.05],
        "lowerarm02.R",
        &mut verts,
    );
    for (b, h) in &heads {
        if b.starts_with("finger") {
            let (lo, hi) = seg(*h, tails[b]);
            boxed(lo, hi, b, &mut verts);
        }
    }
    // A metacarpal-weighted box inside the palm: merged into the wrist.
    boxed(
        [0.1, -0.05, 0.5],
        [0.2, 0.05, 0.6],
        "metacarpal1.R",
        &mut verts,
    );
    let nbody = verts.len();
    let mut joints = serde_json::Map::new();
    let mut bones = serde_json::Map::new();
    for (b, h) in &heads {
        for (kind, p) in [("head", *h), ("tail", tails[b])] {
            joints.insert(format!("{b}____{kind}"), serde_json::json!([verts.len()]));
            verts.push(p);
        }
        bones.insert(
            b.clone(),
            serde_json::json!({"head": format!("{b}____head"), "tail": format!("{b}____tail"), "parent": null}),
        );
    }
    if let Some(b) = drop_bone {
        weights.remove(b);
    }
    let mut obj = String::from("# fixture\n");
    for v in &verts {
        obj += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    obj += "g body\n";
    for f in &faces {
        obj += &format!("f {} {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1, f[3] + 1);
    }
    obj += &format!("g joint-x\nf {} {} {}\n", nbody + 1, nbody + 2, nbody + 3);
    std::fs::write(dir.join("base.obj"), obj).unwrap();
    let skel = serde_json::json!({"bones": bones, "joints": joints, "name": "fixture"});
    std::fs::write(dir.join("default.mhskel"), skel.to_string()).unwrap();
    let mhw = serde_json::json!({"weights": weights, "license": "CC0"});
    std::fs::write(dir.join("default_weights.mhw"), mhw.to_string()).unwrap();
}

#[test]
fn converts_a_synthetic_fixture() {
    let dir = tempfile::tempdir().unwrap();
    write_fixture(dir.path(), None);
    let out = dir.path().join("out");
    let files = convert_makehuman(dir.path(), &out).unwrap();
    assert_eq!(files.len(), 2);
    assert!(std::fs::read_to_string(&files[1]).unwrap().contains("CC0"));
    let a = HandAsset::load(&files[0]).unwrap();
    // Palm + 15 segments + metacarpal box; the forearm box is cut away.
    assert_eq!(a.vertices.len(), 17 * 8);
    assert_eq!(a.faces.len(), 17 * 12);
    assert_eq!(a.joints[0], [0.0; 3]);
    // The middle MCP (0.1, 0, 1.05) dm lies on −x; index on the thumb side (+z), pinky −z.
    let len = 0.1 * (0.1f32 * 0.1 + 1.05 * 1.05).sqrt();
    let m = a.joints[4];
    assert!(
        (m[0] + len).abs() < 1e-5 && m[1].abs() < 1e-6 && m[2].abs() < 1e-6,
        "{m:?}"
    );
    assert!(a.joints[1][2] > 0.01 && a.joints[7][2] < -0.01);
    // Thumb sits palmar (−y) of the palm plane.
    assert!(a.joints[13][1] < 0.0);
    // Metacarpal weights went to the wrist: 8 + 8 vertices dominated by joint 0.
    let wrist = a
        .weights
        .iter()
        .filter(|w| w == &&vec![(0u8, 1.0f32)])
        .count();
    assert_eq!(wrist, 16);
    assert!(!a.palm_vertices.is_empty() && !a.contact_vertices.is_empty());
    assert!(
        a.palm_vertices
            .iter()
            .all(|&v| a.vertices[v as usize][1] < 0.0)
    );
    assert_eq!(a.keypoints.len(), 28);
}

#[test]
fn missing_bone_weights_are_named() {
    let dir = tempfile::tempdir().unwrap();
    write_fixture(dir.path(), Some("finger2-1.R"));
    let e = build_asset(dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("default_weights.mhw") && e.contains("`weights.finger2-1.R`"),
        "{e}"
    );
}

#[test]
fn missing_directory_names_the_file() {
    let err = build_asset(Path::new("/nonexistent-mh")).unwrap_err();
    assert!(err.to_string().contains("base.obj"), "{err}");
}
