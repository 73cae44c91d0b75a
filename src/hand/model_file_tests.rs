//! Tests of the MANO / SMPL-X loaders on synthetic model files built from the built-in hand
//! (moved and turned into a model frame, with exact joint regressors), so that what a loader
//! recovers can be compared with the asset it came from.

use std::path::Path;

use glam::{DMat3, DQuat, DVec3};
use npyz::WriterBuilder;

use super::{HandSource, ModelFile, ModelFormat, SMPLX_RIGHT_HAND, load_mano};
use crate::hand::{HandAsset, NUM_JOINTS, PARENTS, forward};
use crate::scene::Hand;

/// An `.npz` array: name, shape, values (written as `f64`, or `i64` when `int`).
struct Array {
    name: &'static str,
    shape: Vec<u64>,
    data: Vec<f64>,
    int: bool,
}

fn write_npz(path: &Path, arrays: &[Array]) {
    let mut npz = npyz::npz::NpzWriter::create(path).expect("npz");
    for a in arrays {
        let opts = npyz::zip::write::FileOptions::default();
        if a.int {
            let mut w = npz
                .array::<i64>(a.name, opts)
                .expect("entry")
                .default_dtype()
                .shape(&a.shape)
                .begin_nd()
                .expect("begin");
            w.extend(a.data.iter().map(|&v| v as i64)).expect("data");
            w.finish().expect("finish");
        } else {
            let mut w = npz
                .array::<f64>(a.name, opts)
                .expect("entry")
                .default_dtype()
                .shape(&a.shape)
                .begin_nd()
                .expect("begin");
            w.extend(a.data.iter().copied()).expect("data");
            w.finish().expect("finish");
        }
    }
}

/// Regressor row (over `verts`) whose weighted sum is exactly `target`: barycentric
/// coordinates over 4 nearby vertices spanning a tetrahedron.
fn regressor_row(verts: &[DVec3], target: DVec3) -> Vec<f64> {
    let mut near: Vec<usize> = (0..verts.len()).collect();
    near.sort_by(|&a, &b| {
        (verts[a] - target)
            .length()
            .total_cmp(&(verts[b] - target).length())
    });
    let near = &near[..24.min(near.len())];
    let a = near[0];
    let far = |score: &dyn Fn(DVec3) -> f64| {
        *near
            .iter()
            .max_by(|&&i, &&k| score(verts[i]).total_cmp(&score(verts[k])))
            .expect("vertices")
    };
    let b = far(&|p| (p - verts[a]).length());
    let ab = (verts[b] - verts[a]).normalize();
    let c = far(&|p| (p - verts[a]).cross(ab).length());
    let n = ab.cross(verts[c] - verts[a]).normalize();
    let d = far(&|p| (p - verts[a]).dot(n).abs());
    let m = DMat3::from_cols(
        verts[b] - verts[a],
        verts[c] - verts[a],
        verts[d] - verts[a],
    );
    let l = m.inverse() * (target - verts[a]);
    let mut row = vec![0.0; verts.len()];
    row[a] += 1.0 - l.x - l.y - l.z;
    row[b] += l.x;
    row[c] += l.y;
    row[d] += l.z;
    row
}

/// The model-frame placement of the test hands.
fn placement() -> (DQuat, DVec3) {
    (
        DQuat::from_axis_angle(DVec3::new(0.3, -1.0, 0.5).normalize(), 2.1),
        DVec3::new(0.7, 1.1, -0.2),
    )
}

/// Writes `asset` as a MANO-format `.npz` (its vertices placed by [`placement`]); `extra`
/// appends `(position, joint)` vertices weighted fully to a model joint, and `map` says which
/// model joint each MANO joint is (the model has `joints` joints).
fn write_model(
    path: &Path,
    asset: &HandAsset,
    joints: usize,
    map: &[usize; NUM_JOINTS],
    extra: &[(DVec3, usize)],
    kintree: Option<&[f64]>,
) {
    let (rot, shift) = placement();
    let place = |p: [f32; 3]| rot * DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) + shift;
    let mut verts: Vec<DVec3> = asset.vertices.iter().map(|&p| place(p)).collect();
    let mut weights = vec![0.0; (verts.len() + extra.len()) * joints];
    for (v, list) in asset.weights.iter().enumerate() {
        for &(j, w) in list {
            weights[v * joints + map[j as usize]] += w as f64;
        }
    }
    for (k, &(_, j)) in extra.iter().enumerate() {
        weights[(verts.len() + k) * joints + j] = 1.0;
    }
    let hand_vertices = verts.len();
    verts.extend(extra.iter().map(|e| e.0));
    let mut reg = vec![0.0; joints * verts.len()];
    let hand = &verts[..hand_vertices];
    for (k, &j) in map.iter().enumerate() {
        let row = regressor_row(hand, place(asset.joints[k]));
        reg[j * verts.len()..j * verts.len() + hand_vertices].copy_from_slice(&row);
    }
    let nv = verts.len() as u64;
    let mut arrays = vec![
        Array {
            name: "v_template",
            shape: vec![nv, 3],
            data: verts.iter().flat_map(|p| p.to_array()).collect(),
            int: false,
        },
        Array {
            name: "f",
            shape: vec![asset.faces.len() as u64, 3],
            data: asset
                .faces
                .iter()
                .flat_map(|f| f.map(|i| i as f64))
                .collect(),
            int: true,
        },
        Array {
            name: "weights",
            shape: vec![nv, joints as u64],
            data: weights,
            int: false,
        },
        Array {
            name: "J_regressor",
            shape: vec![joints as u64, nv],
            data: reg,
            int: false,
        },
    ];
    if let Some(kin) = kintree {
        arrays.push(Array {
            name: "kintree_table",
            shape: vec![2, NUM_JOINTS as u64],
            data: kin.to_vec(),
            int: true,
        });
    }
    write_npz(path, &arrays);
}

/// MANO's `kintree_table`: parents (−1 for the wrist, as `uint32` max in the pickles), then
/// the joint ids.
fn mano_tree() -> Vec<f64> {
    let mut kin = vec![0.0; 2 * NUM_JOINTS];
    for j in 0..NUM_JOINTS {
        kin[j] = PARENTS[j].map_or(-1.0, |p| p as f64);
        kin[NUM_JOINTS + j] = j as f64;
    }
    kin
}

fn builtin() -> HandAsset {
    HandAsset::builtin(Hand::Right).expect("builtin")
}

fn close(a: &[[f32; 3]], b: &[[f32; 3]], tol: f32) -> f32 {
    assert_eq!(a.len(), b.len());
    let worst = a
        .iter()
        .zip(b)
        .map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0, f32::max))
        .fold(0.0, f32::max);
    assert!(worst <= tol, "worst difference {worst} > {tol}");
    worst
}

#[test]
fn a_mano_file_of_the_builtin_hand_gives_back_its_mesh_joints_and_weights() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("MANO_RIGHT.npz");
    let b = builtin();
    let map: [usize; NUM_JOINTS] = std::array::from_fn(|j| j);
    write_model(&path, &b, NUM_JOINTS, &map, &[], Some(&mano_tree()));
    let a = load_mano(&path, Hand::Right).expect("load");
    // The model frame is undone exactly (up to f32 rounding of the placed positions).
    close(&a.vertices, &b.vertices, 2e-5);
    close(&a.joints, &b.joints, 2e-5);
    assert_eq!(a.faces, b.faces);
    for (wa, wb) in a.weights.iter().zip(&b.weights) {
        assert_eq!(wa.len(), wb.len());
        for (x, y) in wa.iter().zip(wb) {
            assert_eq!(x.0, y.0);
            assert!((x.1 - y.1).abs() < 1e-4);
        }
    }
    // Derived data: tips from the distal vertices, generic flexion axes.
    close(&a.tips, &b.tips, 0.015);
    for (la, lb) in a.limits.iter().zip(&b.limits).take(12) {
        let (fa, fb) = (glam::Vec3::from(la.axes[0]), glam::Vec3::from(lb.axes[0]));
        assert!(fa.dot(fb) > 0.85, "flexion axes {fa} vs {fb}");
    }
    assert!((80..=100).contains(&a.palm_vertices.len()));
    assert!((60..=90).contains(&a.contact_vertices.len()));
    assert_eq!(a.keypoints.len(), b.keypoints.len());
    assert!(a.source.contains("MANO_RIGHT.npz") && !a.source.contains('/'));
    // Flexing every finger joint curls the fingertips towards the palm (−y).
    let mut h = [0.0f32; 51];
    for j in 0..15 {
        let ax = a.limits[j].axes[0];
        for k in 0..3 {
            h[6 + 3 * j + k] = 0.6 * ax[k];
        }
    }
    let rest = forward(&a, &[0.0; 51]).expect("rest");
    let bent = forward(&a, &h).expect("bent");
    close(
        &rest
            .vertices
            .iter()
            .map(|v| v.to_array())
            .collect::<Vec<_>>(),
        &a.vertices,
        1e-5,
    );
    let nearest = |p: glam::Vec3| {
        (0..a.vertices.len())
            .min_by(|&i, &k| {
                (glam::Vec3::from(a.vertices[i]) - p)
                    .length()
                    .total_cmp(&(glam::Vec3::from(a.vertices[k]) - p).length())
            })
            .expect("vertices")
    };
    for t in 0..4 {
        let near = nearest(glam::Vec3::from(a.tips[t]));
        let dy = bent.vertices[near].y - rest.vertices[near].y;
        assert!(dy < -0.01, "finger {t} tip moved {dy} along y");
    }
    // The thumb tip comes closer to the palm centre.
    let palm = glam::Vec3::from(a.joints[4]).lerp(glam::Vec3::from(a.joints[10]), 0.5) * 0.6;
    let near = nearest(glam::Vec3::from(a.tips[4]));
    assert!(bent.vertices[near].distance(palm) < rest.vertices[near].distance(palm) - 0.005);
}

#[test]
fn a_left_mano_file_mirrors_to_the_same_right_hand() {
    let dir = tempfile::tempdir().expect("tmp");
    let b = builtin();
    let map: [usize; NUM_JOINTS] = std::array::from_fn(|j| j);
    let right = dir.path().join("MANO_RIGHT.npz");
    let left = dir.path().join("MANO_LEFT.npz");
    write_model(&right, &b, NUM_JOINTS, &map, &[], Some(&mano_tree()));
    write_model(
        &left,
        &b.mirror_left(),
        NUM_JOINTS,
        &map,
        &[],
        Some(&mano_tree()),
    );
    let src = |path: &Path, side| ModelFile {
        path: path.to_path_buf(),
        format: ModelFormat::Mano,
        side,
    };
    let r = src(&right, Hand::Right).right_hand().expect("right");
    let l = src(&left, Hand::Left).right_hand().expect("left");
    assert_eq!(l.side, Hand::Right);
    close(&l.vertices, &r.vertices, 3e-5);
    close(&l.joints, &r.joints, 3e-5);
    assert_eq!(l.palm_vertices, r.palm_vertices);
    let [lh, rh] = src(&left, Hand::Left).hands().expect("hands");
    assert_eq!((lh.side, rh.side), (Hand::Left, Hand::Right));
}

#[test]
fn the_right_hand_is_cut_out_of_an_smplx_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("SMPLX_NEUTRAL.npz");
    let b = builtin();
    // A forearm ring on the elbow joint (19) and a second hand copy on the left-hand joints
    // (20, 25-39), far away: neither belongs to the right hand.
    let mut extra: Vec<(DVec3, usize)> = (0..12)
        .map(|i| {
            let a = i as f64 * 0.5;
            (DVec3::new(0.0, a.cos() * 0.03, a.sin() * 0.03), 19)
        })
        .collect();
    extra.extend((0..30).map(|i| (DVec3::new(-1.0, 0.01 * i as f64, 0.0), 20 + (i % 16))));
    write_model(&path, &b, 55, &SMPLX_RIGHT_HAND, &extra, None);
    let a = ModelFile {
        path: path.clone(),
        format: ModelFormat::Smplx,
        side: Hand::Right,
    }
    .right_hand()
    .expect("smplx");
    assert_eq!(a.vertices.len(), b.vertices.len());
    close(&a.vertices, &b.vertices, 2e-5);
    close(&a.joints, &b.joints, 2e-5);
}

#[test]
fn bad_model_files_name_the_array() {
    let dir = tempfile::tempdir().expect("tmp");
    let b = builtin();
    let map: [usize; NUM_JOINTS] = std::array::from_fn(|j| j);
    // A MANO loader given an SMPL-X-sized file.
    let smplx = dir.path().join("smplx.npz");
    write_model(&smplx, &b, 55, &SMPLX_RIGHT_HAND, &[], None);
    let e = load_mano(&smplx, Hand::Right).unwrap_err().to_string();
    assert!(e.contains("weights") && e.contains("55 joints"), "{e}");
    // Missing arrays.
    let empty = dir.path().join("empty.npz");
    write_npz(
        &empty,
        &[Array {
            name: "v_template",
            shape: vec![1, 3],
            data: vec![0.0; 3],
            int: false,
        }],
    );
    let e = load_mano(&empty, Hand::Right).unwrap_err().to_string();
    assert!(e.contains("`f`"), "{e}");
    // A foreign kinematic tree (every joint on the wrist); a file without one is accepted.
    let wrong = dir.path().join("wrong.npz");
    let mut kin = mano_tree();
    kin[1..NUM_JOINTS].fill(0.0);
    write_model(&wrong, &b, NUM_JOINTS, &map, &[], Some(&kin));
    let e = load_mano(&wrong, Hand::Right).unwrap_err().to_string();
    assert!(e.contains("kintree_table"), "{e}");
    write_model(&wrong, &b, NUM_JOINTS, &map, &[], None);
    assert!(load_mano(&wrong, Hand::Right).is_ok());
}
