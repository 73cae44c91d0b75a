//! Tests of the CMU clip reader, forward kinematics, body-joint map and conversion. The fixtures
//! are built here (the 38-joint skeleton is a copy of `skeleton_cmu38.json`'s numbers); the
//! `#[ignore]` tests read the real files named by `MOCHI_CMU_TAR` and `MOCHI_CMU_SKELETON`.

use std::f64::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3, Vec3};
use proptest::prelude::*;

use std::collections::BTreeMap;

use super::archive::natural_key;
use super::floor::percentile;
use super::*;
use crate::io::bvh_map::{JointMap, JointSource};
use crate::io::read_npy_f32;
use crate::scene::{JOINT_NAMES, NUM_BODY_JOINTS, Person, TOES};

/// `skeleton_cmu38.json` parents.
const PARENTS: [i64; 38] = [
    -1, 0, 1, 2, 3, 4, 5, 0, 7, 8, 9, 10, 11, 0, 13, 14, 15, 16, 17, 18, 15, 20, 21, 22, 23, 24,
    25, 23, 27, 15, 29, 30, 31, 32, 33, 34, 32, 36,
];

/// `skeleton_cmu38.json` offsets / 70 (ASF units).
const OFFSETS: [[f64; 3]; 38] = [
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0],
    [1.65674, -1.80282, 0.62477],
    [2.5972, -7.13576, 0.0],
    [2.49236, -6.8477, 0.0],
    [0.19704, -0.54136, 2.14581],
    [0.0, 0.0, 1.11249],
    [0.0, 0.0, 0.0],
    [-1.6107, -1.80282, 0.62476],
    [-2.59502, -7.12977, 0.0],
    [-2.4678, -6.78024, 0.0],
    [-0.23024, -0.63258, 2.13368],
    [0.0, 0.0, 1.11569],
    [0.0, 0.0, 0.0],
    [0.01961, 2.0545, -0.14112],
    [0.01021, 2.06436, -0.05921],
    [0.0, 0.0, 0.0],
    [0.00713, 1.56711, 0.14968],
    [0.03429, 1.56041, -0.10006],
    [0.01305, 1.6256, -0.05265],
    [0.0, 0.0, 0.0],
    [3.54205, 0.90436, -0.17364],
    [4.86513, 0.0, 0.0],
    [3.35554, 0.0, 0.0],
    [0.0, 0.0, 0.0],
    [0.66117, 0.0, 0.0],
    [0.53306, 0.0, 0.0],
    [0.0, 0.0, 0.0],
    [0.5412, 0.0, 0.5412],
    [0.0, 0.0, 0.0],
    [-3.49802, 0.75994, -0.32616],
    [-5.02649, 0.0, 0.0],
    [-3.36431, 0.0, 0.0],
    [0.0, 0.0, 0.0],
    [-0.73041, 0.0, 0.0],
    [-0.58887, 0.0, 0.0],
    [0.0, 0.0, 0.0],
    [-0.59786, 0.0, 0.59786],
];

/// The 38-joint skeleton as JSON text, offsets × 70 as in the data.
fn cmu38_json() -> String {
    let offsets: Vec<[f64; 3]> = OFFSETS
        .iter()
        .map(|o| [o[0] * 70.0, o[1] * 70.0, o[2] * 70.0])
        .collect();
    serde_json::json!({
        "source": "test fixture",
        "parent_index_minus1_root": PARENTS.to_vec(),
        "offset_xyz": offsets,
    })
    .to_string()
}

fn cmu38() -> CmuSkeleton {
    CmuSkeleton::from_json_str(&cmu38_json()).expect("fixture skeleton")
}

const U: f64 = CMU_ASF_UNIT_M;

fn close(a: Vec3, b: DVec3, tol: f64) -> bool {
    (a.as_dvec3() - b).length() <= tol
}

#[test]
fn fk_of_a_three_joint_chain_matches_hand_computed_positions() {
    // Root, a bone of one ASF unit up (70 in the file) and one of one unit along x.
    let json = r#"{"parent_index_minus1_root": [-1, 0, 1],
                   "offset_xyz": [[0, 0, 0], [0, 70, 0], [70, 0, 0]]}"#;
    let sk = CmuSkeleton::from_json_str(json).expect("skeleton");
    assert_eq!(sk.num_joints(), 3);
    assert_eq!(sk.row_len(), 12);
    let lengths = sk.bone_lengths();
    assert!((f64::from(lengths[1]) - U).abs() < 1e-7, "{lengths:?}");
    let h = FRAC_PI_2 as f32;

    // No rotation: the offsets add up, the root position is in ASF units.
    let p = sk.positions(&[1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!(close(p[0], DVec3::new(1.0, 2.0, 3.0) * U, 1e-6), "{p:?}");
    assert!(close(p[1], DVec3::new(1.0, 3.0, 3.0) * U, 1e-6), "{p:?}");
    assert!(close(p[2], DVec3::new(2.0, 3.0, 3.0) * U, 1e-6), "{p:?}");

    // Root expmap (0, 0, π/2): in the source's row-vector convention `offset · R`, i.e. the
    // column-vector rotation by −90° about z: up (0, 1, 0) → (1, 0, 0), x (1, 0, 0) → (0, −1, 0).
    // Joint 1 expmap (0, π/2, 0): −90° about y turns x into +z, then the root's z-rotation keeps z.
    let row = [1.0, 2.0, 3.0, 0.0, 0.0, h, 0.0, h, 0.0, 0.0, 0.0, 0.0];
    let p = sk.positions(&row);
    assert!(close(p[0], DVec3::new(1.0, 2.0, 3.0) * U, 1e-6), "{p:?}");
    assert!(close(p[1], DVec3::new(2.0, 2.0, 3.0) * U, 1e-6), "{p:?}");
    assert!(close(p[2], DVec3::new(2.0, 2.0, 4.0) * U, 1e-6), "{p:?}");

    // A rotation of the last joint moves nothing (it has no child).
    let row = [1.0, 2.0, 3.0, 0.0, 0.0, h, 0.0, h, 0.0, 0.3, -0.2, 1.0];
    let q = sk.positions(&row);
    assert!(close(q[2], p[2].as_dvec3(), 1e-6), "{q:?}");

    // Root rotation (π/2, 0, 0) alone: −90° about x turns up (0, 1, 0) into (0, 0, −1).
    let row = [0.0, 0.0, 0.0, h, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let p = sk.positions(&row);
    assert!(close(p[1], DVec3::new(0.0, 0.0, -1.0) * U, 1e-6), "{p:?}");
    assert!(close(p[2], DVec3::new(1.0, 0.0, -1.0) * U, 1e-6), "{p:?}");
}

/// Rodrigues' formula exactly as `data_utils.expmap2rotmat`.
fn expmap2rotmat(r: DVec3) -> DMat3 {
    let theta = r.length();
    let k = r / theta.max(f64::from(f32::EPSILON));
    // Columns of the skew matrix [k]×.
    let kx = DMat3::from_cols(
        DVec3::new(0.0, k.z, -k.y),
        DVec3::new(-k.z, 0.0, k.x),
        DVec3::new(k.y, -k.x, 0.0),
    );
    DMat3::IDENTITY + kx * theta.sin() + (kx * kx) * (1.0 - theta.cos())
}

/// `fkl` of `forward_kinematics_cmu.py` with row vectors (`v · M` = `Mᵀ v`), the root position
/// used in its stored order, metres.
fn source_fkl(row: &[f32]) -> Vec<DVec3> {
    let v = |i: usize| DVec3::new(row[i].into(), row[i + 1].into(), row[i + 2].into());
    let mut xyz = vec![DVec3::ZERO; 38];
    let mut rot = vec![DMat3::IDENTITY; 38];
    for j in 0..38 {
        let r = expmap2rotmat(v(3 + 3 * j));
        let off = DVec3::from_array(OFFSETS[j]) * U;
        if PARENTS[j] < 0 {
            xyz[j] = v(0) * U + off;
            rot[j] = r;
        } else {
            let p = PARENTS[j] as usize;
            xyz[j] = rot[p].transpose() * off + xyz[p];
            rot[j] = r * rot[p];
        }
    }
    xyz
}

fn row_strategy() -> impl Strategy<Value = Vec<f32>> {
    (
        prop::collection::vec(-40.0f32..40.0, 3),
        prop::collection::vec(-3.1f32..3.1, 3 * 38),
    )
        .prop_map(|(root, rot)| root.into_iter().chain(rot).collect())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn bone_lengths_are_preserved_under_random_expmaps(row in row_strategy()) {
        let sk = cmu38();
        let p = sk.positions(&row);
        let lengths = sk.bone_lengths();
        for (j, parent) in sk.parents().iter().enumerate() {
            if let Some(parent) = parent {
                let d = (p[j] - p[*parent]).length();
                prop_assert!((d - lengths[j]).abs() < 1e-5, "joint {j}: {d} vs {}", lengths[j]);
            }
        }
    }

    #[test]
    fn fk_matches_the_source_row_vector_formula(row in row_strategy()) {
        let p = cmu38().positions(&row);
        let q = source_fkl(&row);
        for j in 0..38 {
            prop_assert!(close(p[j], q[j], 1e-5), "joint {j}: {} vs {}", p[j], q[j]);
        }
    }
}

#[test]
fn fixture_matches_the_documented_proportions() {
    let sk = cmu38();
    let lengths = sk.bone_lengths();
    // Femur ≈ 0.43 m, tibia ≈ 0.41 m (module doc).
    assert!((0.42..0.44).contains(&lengths[3]), "{}", lengths[3]);
    assert!((0.40..0.42).contains(&lengths[4]), "{}", lengths[4]);
    let rest = sk.positions(&[0.0; CMU_ROW_LEN]);
    // Rest pose: toes forward (+z), left at +x, head above the root.
    assert!(rest[5].z > rest[4].z && rest[2].x > 0.0 && rest[8].x < 0.0);
    assert!(rest[CMU_HEAD_END].y > rest[18].y && rest[18].y > rest[17].y);
}

#[test]
fn body_map_gives_distinct_joints() {
    let sk = cmu38();
    let mut poses = vec![vec![0.0f32; CMU_ROW_LEN]];
    // A walking-like pose: some hip, knee and arm flexion.
    let mut walk = vec![0.0f32; CMU_ROW_LEN];
    for (j, r) in [
        (2, [0.4, 0.0, 0.0]),
        (3, [-0.6, 0.0, 0.0]),
        (21, [0.0, 0.0, 1.2]),
    ] {
        walk[3 + 3 * j..6 + 3 * j].copy_from_slice(&r);
    }
    poses.push(walk);
    for row in &poses {
        let body = body_joints(&sk.positions(row));
        for a in 0..NUM_BODY_JOINTS {
            for b in a + 1..NUM_BODY_JOINTS {
                let d = (body[a] - body[b]).length();
                assert!(
                    d > 0.02,
                    "`{}` and `{}` are {d} m apart",
                    JOINT_NAMES[a],
                    JOINT_NAMES[b]
                );
            }
        }
        // Left joints at +x (the skeleton's left) in the rest pose.
        if row.iter().all(|v| *v == 0.0) {
            for (l, r) in [
                (1, 2),
                (4, 5),
                (7, 8),
                (10, 11),
                (16, 17),
                (18, 19),
                (20, 21),
            ] {
                assert!(body[l].x > 0.0 && body[r].x < 0.0, "{l}/{r}");
            }
        }
    }
}

#[test]
fn body_map_agrees_with_the_cmu_bvh_map() {
    let index = |name: &str| {
        CMU_JOINT_NAMES
            .iter()
            .position(|n| *n == name)
            .unwrap_or_else(|| panic!("no CMU joint `{name}`"))
    };
    for (k, source) in JointMap::cmu().sources().iter().enumerate() {
        let expected = match source {
            JointSource::Joint(n) => (index(n), index(n), 0.0),
            JointSource::Blend { a, b, t } => (index(a), index(b), *t),
        };
        assert_eq!(CMU_TO_BODY[k], expected, "{}", JOINT_NAMES[k]);
    }
    // The names follow the skeleton's tree.
    let sk = cmu38();
    for (child, parent) in [
        ("LeftToe", "LeftAnkle"),
        ("Head", "Neck"),
        ("LeftWrist", "LeftElbow"),
    ] {
        assert_eq!(sk.parents()[index(child)], Some(index(parent)));
    }
}

fn row_text(row: &[f32]) -> String {
    row.iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

#[test]
fn csv_rows_parse() {
    let mut a = vec![0.0f32; CMU_ROW_LEN];
    a[0] = 10.4194;
    a[5] = 8.712_627e-7;
    let text = format!("{}\n\n{}\r\n", row_text(&a), "-0,".repeat(116) + "-0");
    let rows = parse_clip_csv(&text, Path::new("clip.txt")).expect("parse");
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0], a);
    assert!(rows[1].iter().all(|v| *v == 0.0));
}

#[test]
fn csv_parse_error_names_the_line_and_value() {
    let good = row_text(&[0.0; CMU_ROW_LEN]);
    let mut bad: Vec<String> = vec!["0".into(); CMU_ROW_LEN];
    bad[7] = "0.1x".into();
    let text = format!("{good}\n\n{}\n", bad.join(","));
    let err = parse_clip_csv(&text, Path::new("walk.txt")).expect_err("bad number");
    let msg = err.to_string();
    assert!(msg.contains("walk.txt"), "{msg}");
    assert!(msg.contains("line 3") && msg.contains("value 8"), "{msg}");
    assert!(msg.contains("`0.1x`") && msg.contains("frame 1"), "{msg}");
    bad[7] = "nan".into();
    let err = parse_clip_csv(&bad.join(","), Path::new("walk.txt")).expect_err("nan");
    assert!(err.to_string().contains("not finite"), "{err}");
}

#[test]
fn truncated_row_errors_with_its_line_number() {
    let good = row_text(&[0.0; CMU_ROW_LEN]);
    let short = row_text(&[0.0; CMU_ROW_LEN - 1]);
    let text = format!("{good}\n{good}\n{short}\n{good}\n");
    let err = parse_clip_csv(&text, Path::new("run.txt")).expect_err("short row");
    let msg = err.to_string();
    assert!(msg.contains("run.txt") && msg.contains("line 3"), "{msg}");
    assert!(msg.contains("116 values, expected 117"), "{msg}");
    let long = row_text(&[0.0; CMU_ROW_LEN + 1]);
    let err = parse_clip_csv(&long, Path::new("run.txt")).expect_err("long row");
    assert!(err.to_string().contains("line 1 has 118 values"), "{err}");
    let err = parse_clip_csv("\n  \n", Path::new("run.txt")).expect_err("empty");
    assert!(err.to_string().contains("no rows"), "{err}");
}

#[test]
fn read_clip_csv_names_a_missing_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("none.txt");
    let err = read_clip_csv(&path).expect_err("missing");
    assert!(err.to_string().contains("none.txt"), "{err}");
    std::fs::write(&path, row_text(&[0.5; CMU_ROW_LEN])).expect("write");
    assert_eq!(read_clip_csv(&path).expect("read").len(), 1);
}

#[test]
fn clip_names_come_from_archive_paths() {
    let n = |p: &str| clip_name(p);
    assert_eq!(
        n("data/cmu_mocap/train/walking/walking_1.txt").as_deref(),
        Some("train/walking/walking_1")
    );
    assert_eq!(
        n("./data/cmu_mocap/test/walking_extra/walking_9.txt").as_deref(),
        Some("test/walking_extra/walking_9")
    );
    assert_eq!(
        n("cmu_mocap/jumping/jumping_1.txt").as_deref(),
        Some("jumping/jumping_1")
    );
    assert_eq!(n("data/foo/bar.csv").as_deref(), Some("foo/bar"));
    assert_eq!(n("clip.txt").as_deref(), Some("clip"));
    assert_eq!(n("data/cmu_mocap/README.md"), None);
    assert_eq!(n("data/cmu_mocap/train/._walking_1.txt"), None);
    assert_eq!(n("data/cmu_mocap/train/walking/"), None);
    assert_eq!(
        flat_name("train/walking/walking_1"),
        "train-walking-walking_1"
    );
    let mut v = vec!["w/walking_10", "w/walking_2", "w/walking_1", "a/x"];
    v.sort_by_cached_key(|s| natural_key(s));
    assert_eq!(v, ["a/x", "w/walking_1", "w/walking_2", "w/walking_10"]);
}

/// A synthetic walk of `frames` rows: rest pose, the root 17.1 ASF units high moving along +z
/// at 1.2 m/s (at 120 fps), the legs swinging so the toes touch the floor in turn.
fn walk_rows(frames: usize) -> Vec<Vec<f32>> {
    let step = (1.2 / CMU_CSV_FPS / U) as f32;
    (0..frames)
        .map(|t| {
            let mut row = vec![0.0f32; CMU_ROW_LEN];
            row[1] = 17.1;
            row[2] = step * t as f32;
            let phase = (t as f32 / 66.0 * std::f32::consts::PI).sin() * 0.3;
            row[3 + 3 * 2] = phase;
            row[3 + 3 * 8] = -phase;
            row
        })
        .collect()
}

#[test]
fn clip_to_person_is_in_metres_y_up_and_grounded() {
    let sk = cmu38();
    let person = clip_to_person("train/walking/fake", &walk_rows(240), &sk).expect("person");
    assert_eq!(person.num_joints, 22);
    assert_eq!(person.frames(), 240);
    assert_eq!(person.name, "train/walking/fake");
    let lower: Vec<f32> = (0..240)
        .map(|t| person.joint(t, TOES[0]).y.min(person.joint(t, TOES[1]).y))
        .collect();
    let p5 = percentile(lower.clone(), GROUND_PERCENTILE).expect("p5");
    assert!((p5 - GROUND_CLEARANCE_M).abs() < 1e-4, "{p5}");
    // Head above pelvis above the feet; moving along +z at 1.2 m/s; facing kept.
    let (pelvis, head) = (person.joint(0, 0), person.joint(0, 15));
    assert!(head.y > pelvis.y + 0.3 && pelvis.y > 0.8, "{pelvis} {head}");
    let v = (person.joint(239, 0) - person.joint(0, 0)) * (CMU_CSV_FPS as f32 / 239.0);
    assert!((v.z - 1.2).abs() < 0.01 && v.x.abs() < 0.01, "{v}");
    assert!(
        person.joint(0, 10).z > person.joint(0, 7).z,
        "toes ahead of the ankle"
    );
    crate::io::validate_person(Path::new("fake"), "joints", &person).expect("valid");
}

#[test]
fn level_and_ground_removes_a_floor_tilt() {
    let sk = cmu38();
    let mut person = clip_to_person("w", &walk_rows(480), &sk).expect("person");
    let flat = person.clone();
    // Tilt the world by 1° about x: the floor rises along +z.
    let q = glam::Quat::from_rotation_x(-1f32.to_radians());
    for p in &mut person.joints {
        *p = q * *p;
    }
    // Local rotations (if any) follow the joints.
    person.rotations = Some(crate::scene::LocalRotations {
        root_translation: person.track(0),
        local: vec![glam::Quat::IDENTITY; person.frames() * 22],
    });
    let end = |p: &Person| p.joint(p.frames() - 1, TOES[0]).y;
    assert!((end(&person) - end(&flat)).abs() > 0.05);
    let g = level_and_ground(&mut person, CMU_CSV_FPS);
    assert!((g.tilt_deg - 1.0).abs() < 0.2, "{g:?}");
    let rot = person.rotations.as_ref().expect("rotations");
    for t in [0, 200, 479] {
        assert!((rot.root_translation[t] - person.joint(t, 0)).length() < 1e-5);
        assert!(rot.local[t * 22].angle_between(glam::Quat::IDENTITY) > 0.5f32.to_radians());
        assert_eq!(rot.local[t * 22 + 1], glam::Quat::IDENTITY);
    }
    assert!(
        (end(&person) - end(&flat)).abs() < 0.01,
        "{} vs {}",
        end(&person),
        end(&flat)
    );
    // A standing clip keeps its tilt at zero.
    let still: Vec<Vec<f32>> = (0..100)
        .map(|_| {
            let mut r = vec![0.0f32; CMU_ROW_LEN];
            r[1] = 17.1;
            r
        })
        .collect();
    let (_, g) = clip_to_person_grounded("still", &still, &sk).expect("still");
    assert!(g.tilt_deg < 0.05, "{g:?}");
}

#[test]
fn clip_to_person_errors_name_clip_and_frame() {
    let sk = cmu38();
    let mut rows = walk_rows(50);
    rows[17][40] = f32::NAN;
    let err = clip_to_person("train/walking/broken", &rows, &sk).expect_err("nan");
    let msg = err.to_string();
    assert!(
        msg.contains("train/walking/broken") && msg.contains("frame 17"),
        "{msg}"
    );
    assert!(
        msg.contains("LeftKnee") || msg.contains("joint 12"),
        "{msg}"
    );
    let mut rows = walk_rows(50);
    rows[30][2] += 100.0;
    let err = clip_to_person("jumpy", &rows, &sk).expect_err("jump");
    assert!(
        err.to_string().contains("frame 30") && err.to_string().contains("jumps"),
        "{err}"
    );
    let mut rows = walk_rows(5);
    rows[3].pop();
    let err = clip_to_person("short", &rows, &sk).expect_err("short");
    assert!(
        err.to_string().contains("frame 3") && err.to_string().contains("116"),
        "{err}"
    );
    let small = CmuSkeleton::from_json_str(
        r#"{"parent_index_minus1_root": [-1], "offset_xyz": [[0, 0, 0]]}"#,
    )
    .expect("one joint");
    let err = clip_to_person("x", &[vec![0.0; 6]], &small).expect_err("joints");
    assert!(err.to_string().contains("38-joint"), "{err}");
    assert!(clip_to_person("x", &[], &sk).is_err());
}

#[test]
fn skeleton_json_errors_name_the_field() {
    let e = |json: &str| {
        CmuSkeleton::from_json_str(json)
            .expect_err(json)
            .to_string()
    };
    let m = e(r#"{"parent_index_minus1_root": [-1, 0], "offset_xyz": [[0, 0, 0]]}"#);
    assert!(
        m.contains("offset_xyz") && m.contains("1 offsets for 2"),
        "{m}"
    );
    let m =
        e(r#"{"parent_index_minus1_root": [-1, 2, 0], "offset_xyz": [[0,0,0],[0,0,0],[0,0,0]]}"#);
    assert!(m.contains("parent_index_minus1_root[1]"), "{m}");
    let m = e(r#"{"parent_index_minus1_root": [-1, -1], "offset_xyz": [[0,0,0],[0,0,0]]}"#);
    assert!(m.contains("parent_index_minus1_root[1]"), "{m}");
    let m = e(r#"{"offset_xyz": []}"#);
    assert!(m.contains("parent_index_minus1_root"), "{m}");
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("sk.json");
    std::fs::write(&path, "{").expect("write");
    let m = CmuSkeleton::from_json(&path)
        .expect_err("bad json")
        .to_string();
    assert!(m.contains("sk.json") && m.contains("JSON"), "{m}");
}

/// A `.tar.gz` with the given `(member path, text)` files.
fn make_tar(dir: &Path, files: &[(&str, String)]) -> PathBuf {
    let path = dir.join("clips.tar.gz");
    let file = std::fs::File::create(&path).expect("create");
    let gz = flate2::write::GzEncoder::new(file, flate2::Compression::fast());
    let mut tar = tar::Builder::new(gz);
    for (name, text) in files {
        let mut header = tar::Header::new_gnu();
        header.set_size(text.len() as u64);
        header.set_mode(0o644);
        header.set_cksum();
        tar.append_data(&mut header, name, text.as_bytes())
            .expect("append");
    }
    tar.into_inner().expect("tar").finish().expect("gz");
    path
}

fn clip_text(rows: &[Vec<f32>]) -> String {
    rows.iter().map(|r| row_text(r) + "\n").collect()
}

#[test]
fn tar_clips_are_listed_read_and_converted() {
    let dir = tempfile::tempdir().expect("tmp");
    let walk = clip_text(&walk_rows(121));
    let tar = make_tar(
        dir.path(),
        &[
            ("data/cmu_mocap/train/walking/walking_10.txt", walk.clone()),
            ("data/cmu_mocap/train/walking/walking_2.txt", walk.clone()),
            ("data/cmu_mocap/README.md", "not a clip".into()),
            (
                "data/cmu_mocap/test/running/running_1.txt",
                clip_text(&walk_rows(30)),
            ),
        ],
    );
    let names = list_clips(&tar).expect("list");
    assert_eq!(
        names,
        [
            "test/running/running_1",
            "train/walking/walking_2",
            "train/walking/walking_10"
        ]
    );
    let clips = read_clips_from_tar(
        &tar,
        &["train/walking/walking_10", "test/running/running_1"],
    )
    .expect("read");
    assert_eq!(clips.len(), 2);
    assert_eq!(clips[0].0, "train/walking/walking_10");
    assert_eq!((clips[0].1.len(), clips[1].1.len()), (121, 30));
    let twice = read_clips_from_tar(&tar, &["test/running/running_1", "test/running/running_1"])
        .expect("read twice");
    assert_eq!(twice.len(), 2);
    assert_eq!(twice[0], twice[1]);
    let err = read_clips_from_tar(&tar, &["train/walking/walking_3"]).expect_err("missing");
    assert!(
        err.to_string().contains("`train/walking/walking_3`"),
        "{err}"
    );

    let skeleton = dir.path().join("skeleton.json");
    std::fs::write(&skeleton, cmu38_json()).expect("write");
    let out = dir.path().join("out");
    let files = convert_clips(
        &tar,
        &skeleton,
        &["train/walking/walking_2", "test/running/running_1"],
        &out,
        20.0,
    )
    .expect("convert");
    assert_eq!(files.len(), 4);
    assert_eq!(files[0], out.join("train-walking-walking_2.npy"));
    let (shape, data) = read_npy_f32(&files[0]).expect("npy");
    assert_eq!(shape, [21, 22, 3]);
    // 120 fps → 20 fps keeps every 6th frame exactly.
    let person = clip_to_person("w", &walk_rows(121), &cmu38()).expect("person");
    let expected = person.joint(36, 15);
    let got = Vec3::new(data[6 * 66 + 45], data[6 * 66 + 46], data[6 * 66 + 47]);
    assert!((got - expected).length() < 1e-5, "{got} vs {expected}");
    let index = std::fs::read_to_string(out.join("clips.toml")).expect("index");
    assert!(index.contains(CMU_CREDIT), "{index}");
    let parsed: toml::Value = toml::from_str(&index).expect("toml");
    let clip = &parsed["clip"][1];
    assert_eq!(clip["name"].as_str(), Some("test/running/running_1"));
    assert_eq!(
        clip["source"].as_str(),
        Some("data/cmu_mocap/test/running/running_1.txt")
    );
    assert_eq!(clip["source_frames"].as_integer(), Some(30));
    assert_eq!(clip["frames"].as_integer(), Some(5));
    assert_eq!(parsed["source_fps"].as_float(), Some(120.0));
    let credits = std::fs::read_to_string(out.join("CREDITS.md")).expect("credits");
    assert!(credits.contains(CMU_CREDIT) && credits.contains(CMU_TERMS));
}

#[test]
fn convert_reports_every_failing_clip_and_writes_nothing() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut broken = walk_rows(60);
    broken[42][3 + 3 * 5] = f32::INFINITY;
    let mut jump = walk_rows(60);
    jump[11][0] += 80.0;
    // A clip whose body is far too small: the root near the floor and every bone folded.
    let tar = make_tar(
        dir.path(),
        &[
            (
                "data/cmu_mocap/train/walking/walking_1.txt",
                clip_text(&walk_rows(60)),
            ),
            (
                "data/cmu_mocap/train/walking/walking_2.txt",
                clip_text(&broken).replace("inf", "NaN"),
            ),
            (
                "data/cmu_mocap/train/walking/walking_3.txt",
                clip_text(&jump),
            ),
        ],
    );
    let skeleton = dir.path().join("skeleton.json");
    std::fs::write(&skeleton, cmu38_json()).expect("write");
    let out = dir.path().join("out");
    // The NaN is caught by the CSV reader, naming the member, line and frame.
    let err =
        convert_clips(&tar, &skeleton, &["train/walking/walking_2"], &out, 20.0).expect_err("nan");
    let msg = err.to_string();
    assert!(
        msg.contains("walking_2.txt") && msg.contains("line 43"),
        "{msg}"
    );
    let err = convert_clips(
        &tar,
        &skeleton,
        &["train/walking/walking_1", "train/walking/walking_3"],
        &out,
        20.0,
    )
    .expect_err("jump");
    let msg = err.to_string();
    assert!(msg.contains("1 of 2 clips failed"), "{msg}");
    assert!(
        msg.contains("`train/walking/walking_3`") && msg.contains("frame 11"),
        "{msg}"
    );
    assert!(!out.exists(), "nothing written");
    let err =
        convert_clips(&tar, &skeleton, &["train/walking/walking_1"], &out, 0.0).expect_err("fps");
    assert!(err.to_string().contains("fps_out"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// Real data (ignored): MOCHI_CMU_TAR, MOCHI_CMU_SKELETON.

fn real_paths() -> Option<(PathBuf, PathBuf)> {
    let tar = std::env::var_os("MOCHI_CMU_TAR")?;
    let sk = std::env::var_os("MOCHI_CMU_SKELETON")?;
    Some((PathBuf::from(tar), PathBuf::from(sk)))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

/// Horizontal root speed per frame (m/frame), frames `1..T`.
fn root_steps(person: &Person) -> Vec<f64> {
    (1..person.frames())
        .map(|t| {
            let d = person.joint(t, 0) - person.joint(t - 1, 0);
            f64::from(d.x.hypot(d.z))
        })
        .collect()
}

#[test]
#[ignore = "needs MOCHI_CMU_TAR and MOCHI_CMU_SKELETON"]
fn real_walking_clips_convert_with_plausible_size_ground_and_speed() {
    let Some((tar, sk_path)) = real_paths() else {
        eprintln!("MOCHI_CMU_TAR / MOCHI_CMU_SKELETON not set; skipped");
        return;
    };
    let names = ["train/walking/walking_1", "test/walking/walking_1"];
    let dir = tempfile::tempdir().expect("tmp");
    let files = convert_clips(&tar, &sk_path, &names, dir.path(), 20.0).expect("convert");
    assert_eq!(files.len(), 4);
    let sk = CmuSkeleton::from_json(&sk_path).expect("skeleton");
    for (name, rows) in read_clips_from_tar(&tar, &names).expect("read") {
        let person = clip_to_person(&name, &rows, &sk).expect("person");
        // Height: the head end site above the lowest toe point, per frame (38-joint FK).
        let stature = median(
            rows.iter()
                .map(|r| {
                    let p = sk.positions(r);
                    let low = [5, 6, 11, 12]
                        .iter()
                        .map(|j| p[*j].y)
                        .fold(f32::MAX, f32::min);
                    f64::from(p[CMU_HEAD_END].y - low)
                })
                .collect(),
        );
        let lower: Vec<f64> = (0..person.frames())
            .map(|t| f64::from(person.joint(t, TOES[0]).y.min(person.joint(t, TOES[1]).y)))
            .collect();
        let (lo, med) = (
            lower.iter().copied().fold(f64::MAX, f64::min),
            median(lower.clone()),
        );
        let speed =
            root_steps(&person).iter().sum::<f64>() / (person.frames() - 1) as f64 * CMU_CSV_FPS;
        eprintln!(
            "{name}: {} frames, stature {stature:.3} m, lower toe min {lo:.3} median {med:.3} m, \
             speed {speed:.2} m/s",
            person.frames()
        );
        assert!((1.4..2.0).contains(&stature), "{name}: height {stature}");
        assert!(lo > -0.05 && med < 0.06, "{name}: feet {lo} {med}");
        assert!((0.8..2.0).contains(&speed), "{name}: speed {speed}");
        // The converted file holds the same motion at 20 fps.
        let (shape, _) =
            read_npy_f32(&dir.path().join(format!("{}.npy", flat_name(&name)))).expect("npy");
        assert_eq!(shape[0], (person.frames() - 1) / 6 + 1);
    }
}

/// Stride period in frames: the first autocorrelation peak (> 0.3 of the variance) of the
/// left-minus-right ankle height within 50–300 frames.
fn stride_period(person: &Person) -> Option<usize> {
    let d: Vec<f64> = (0..person.frames())
        .map(|t| f64::from(person.joint(t, 7).y - person.joint(t, 8).y))
        .collect();
    let n = d.len();
    let mean = d.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = d.iter().map(|x| x - mean).collect();
    let var = d.iter().map(|x| x * x).sum::<f64>() / n as f64;
    let ac = |lag: usize| (0..n - lag).map(|t| d[t] * d[t + lag]).sum::<f64>() / (n - lag) as f64;
    let top = 300.min(n.saturating_sub(50));
    if top <= 52 {
        return None;
    }
    let a: Vec<f64> = (49..=top).map(ac).collect();
    (1..a.len() - 1)
        .find(|&i| a[i] > a[i - 1] && a[i] >= a[i + 1] && a[i] > 0.3 * var)
        .map(|i| i + 49)
}

/// Longest stretch (metres, seconds) over which the root keeps within 10° of one heading at
/// more than 0.5 m/s (smoothed over 0.25 s).
fn longest_straight(person: &Person) -> (f64, f64) {
    let w = 15;
    let t_max = person.frames();
    if t_max <= 2 * w {
        return (0.0, 0.0);
    }
    let root = |t: usize| person.joint(t, 0).as_dvec3();
    let vel: Vec<DVec3> = (w..t_max - w)
        .map(|t| {
            let d = root(t + w) - root(t - w);
            DVec3::new(d.x, 0.0, d.z) * (CMU_CSV_FPS / (2 * w) as f64)
        })
        .collect();
    let mut best = (0.0, 0.0);
    let mut s = 0;
    while s < vel.len() {
        if vel[s].length() < 0.5 {
            s += 1;
            continue;
        }
        let dir = vel[s].normalize();
        let mut e = s;
        while e + 1 < vel.len()
            && vel[e + 1].length() >= 0.5
            && vel[e + 1].normalize().dot(dir) > 10f64.to_radians().cos()
        {
            e += 1;
        }
        let d = root(e + w) - root(s + w);
        let len = d.x.hypot(d.z);
        if len > best.0 {
            best = (len, (e - s) as f64 / CMU_CSV_FPS);
        }
        s += 1.max((e - s) / 4);
    }
    best
}

#[test]
#[ignore = "needs MOCHI_CMU_TAR and MOCHI_CMU_SKELETON; prints a table of every clip"]
fn survey_all_clips() {
    // Range (cm) of the per-second floor points (mean of the 10 % lowest lower-toe heights).
    let floor_range = |lower: &[f32]| {
        let pts: Vec<f64> = lower
            .chunks(120)
            .filter(|c| c.len() >= 60)
            .map(|c| {
                let mut c = c.to_vec();
                c.sort_by(f32::total_cmp);
                let k = c.len().div_ceil(10);
                c[..k].iter().map(|v| f64::from(*v)).sum::<f64>() / k as f64
            })
            .collect();
        let hi = pts.iter().copied().fold(f64::MIN, f64::max);
        let lo = pts.iter().copied().fold(f64::MAX, f64::min);
        (hi - lo) * 100.0
    };
    let Some((tar, sk_path)) = real_paths() else {
        eprintln!("MOCHI_CMU_TAR / MOCHI_CMU_SKELETON not set; skipped");
        return;
    };
    let sk = CmuSkeleton::from_json(&sk_path).expect("skeleton");
    let names = list_clips(&tar).expect("list");
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let clips = read_clips_from_tar(&tar, &refs).expect("read");
    let mut categories: BTreeMap<String, usize> = BTreeMap::new();
    let (mut strides, mut speeds) = (Vec::new(), Vec::new());
    println!(
        "name | frames | s | speed m/s | net/path | straight m (s) | v_start v_end | tilt° | \
         floor range cm raw→levelled | stride fr | extent m | stature m | valid"
    );
    for (name, rows) in &clips {
        let parts: Vec<&str> = name.split('/').collect();
        *categories
            .entry(parts[..parts.len() - 1].join("/"))
            .or_default() += 1;
        let (person, g) = match clip_to_person_grounded(name, rows, &sk) {
            Ok(x) => x,
            Err(e) => {
                println!("{name} | FAILED: {e}");
                continue;
            }
        };
        let t = person.frames();
        let steps = root_steps(&person);
        let path: f64 = steps.iter().sum();
        let speed = path / (t - 1) as f64 * CMU_CSV_FPS;
        let net = {
            let d = person.joint(t - 1, 0) - person.joint(0, 0);
            f64::from(d.x.hypot(d.z))
        };
        let edge = |r: std::ops::Range<usize>| {
            let n = r.len().max(1) as f64;
            r.map(|i| steps[i]).sum::<f64>() / n * CMU_CSV_FPS
        };
        let k = 60.min(steps.len());
        let (v0, v1) = (edge(0..k), edge(steps.len() - k..steps.len()));
        let (straight, straight_s) = longest_straight(&person);
        let stride = stride_period(&person);
        let ext = median(
            (0..t)
                .map(|i| {
                    let f = person.frame(i);
                    let lo = f.iter().map(|p| p.y).fold(f32::MAX, f32::min);
                    let hi = f.iter().map(|p| p.y).fold(f32::MIN, f32::max);
                    f64::from(hi - lo)
                })
                .collect(),
        );
        let stature = median(
            rows.iter()
                .map(|r| {
                    let p = sk.positions(r);
                    let low = [5, 6, 11, 12]
                        .iter()
                        .map(|j| p[*j].y)
                        .fold(f32::MAX, f32::min);
                    f64::from(p[CMU_HEAD_END].y - low)
                })
                .collect(),
        );
        let lower = |p: &[Vec3]| p[TOES[0]].y.min(p[TOES[1]].y);
        let raw: Vec<f32> = rows
            .iter()
            .map(|r| lower(&body_joints(&sk.positions(r))))
            .collect();
        let levelled: Vec<f32> = (0..t).map(|i| lower(person.frame(i))).collect();
        let (range_raw, range_level) = (floor_range(&raw), floor_range(&levelled));
        let valid = crate::io::validate_person(Path::new(name), "joints", &person)
            .map_or_else(|e| e.to_string(), |_| "ok".into());
        if name.contains("/walking") {
            if let Some(s) = stride {
                strides.push(s as f64);
            }
            speeds.push(path / (t - 1) as f64);
        }
        println!(
            "{name} | {t} | {:.1} | {speed:.2} | {:.2} | {straight:.1} ({straight_s:.1}) | \
             {v0:.2} {v1:.2} | {:.2} | {range_raw:.1}→{range_level:.1} | {} | {ext:.2} | \
             {stature:.2} | {valid}",
            (t - 1) as f64 / CMU_CSV_FPS,
            net / path.max(1e-9),
            g.tilt_deg,
            stride.map_or("-".into(), |s| s.to_string()),
        );
    }
    println!("categories: {categories:?}");
    // Every clip converts and validates at 20 fps.
    let dir = tempfile::tempdir().expect("tmp");
    let files = convert_clips(&tar, &sk_path, &refs, dir.path(), 20.0).expect("convert all");
    let index = std::fs::read_to_string(dir.path().join("clips.toml")).expect("index");
    println!(
        "converted {} clips at 20 fps; clips.toml starts:\n{}",
        files.len() - 2,
        index.lines().take(32).collect::<Vec<_>>().join("\n")
    );
    // The FK convention: exp(−r) (the source's row vectors) against exp(+r).
    if let Some((_, rows)) = clips.iter().find(|(n, _)| n == "train/walking/walking_1") {
        for sign in [-1.0f64, 1.0] {
            let fk = |row: &[f32]| -> Vec<DVec3> {
                let v = |i: usize| DVec3::new(row[i].into(), row[i + 1].into(), row[i + 2].into());
                let mut pos = vec![DVec3::ZERO; 38];
                let mut rot = vec![glam::DQuat::IDENTITY; 38];
                for j in 0..38 {
                    let local = glam::DQuat::from_scaled_axis(v(3 + 3 * j) * sign);
                    let off = DVec3::from_array(OFFSETS[j]) * U;
                    if PARENTS[j] < 0 {
                        pos[j] = v(0) * U + off;
                        rot[j] = local;
                    } else {
                        let p = PARENTS[j] as usize;
                        pos[j] = pos[p] + rot[p] * off;
                        rot[j] = rot[p] * local;
                    }
                }
                pos
            };
            let frames: Vec<Vec<DVec3>> = rows.iter().map(|r| fk(r)).collect();
            let low = |f: &[DVec3]| if f[5].y <= f[11].y { 5 } else { 11 };
            let skate: f64 = (1..frames.len())
                .map(|t| {
                    let j = low(&frames[t]);
                    let d = frames[t][j] - frames[t - 1][j];
                    d.x.hypot(d.z)
                })
                .sum::<f64>()
                / (frames.len() - 1) as f64;
            let (lo, hi) = frames.iter().fold((f64::MAX, f64::MIN), |(lo, hi), f| {
                let y = f[low(f)].y;
                (lo.min(y), hi.max(y))
            });
            println!(
                "walking_1 with exp({}r): lower toe moves {:.2} mm/frame ({:.2} m/s), height \
                 {lo:.3}..{hi:.3} m (raw)",
                if sign < 0.0 { "−" } else { "+" },
                skate * 1000.0,
                skate * CMU_CSV_FPS
            );
        }
    }
    let (s, v) = (median(strides.clone()), median(speeds.clone()));
    println!(
        "walking clips: {} with a stride; median stride {s} frames, median speed {v:.5} m/frame; \
         at {CMU_CSV_FPS} fps: cadence {:.2} steps/s, speed {:.2} m/s, stride length {:.2} m",
        strides.len(),
        2.0 * CMU_CSV_FPS / s,
        v * CMU_CSV_FPS,
        v * s
    );
}
