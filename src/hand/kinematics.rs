//! Forward kinematics and linear-blend skinning (no gradients yet).
//!
//! `h ∈ R^51` = wrist rotation vector (3) + wrist translation (3) + 15 finger rotation vectors
//! (45, MANO order). All rotation vectors are expressed in the rest wrist-local axes (as in
//! MANO): joint `j`'s global rotation is `A_j = A_parent · R(θ_j)` and its posed position is
//! `P_j = P_parent + A_parent (J_j − J_parent)`, with `A_0 = R(h[0..3])`, `P_0 = h[3..6]`.
//! A vertex is posed by `Σ_j w_j (P_j + A_j (v − J_j))`, evaluated in displacement form so that
//! the zero pose reproduces the rest mesh bit for bit.

use glam::{Mat3, Quat, Vec3};

use super::{HandAsset, HandError, NUM_JOINTS};

/// Length of the hand pose vector.
pub const POSE_DIM: usize = 51;

/// Joint carrying each fingertip (index, middle, pinky, ring, thumb).
pub const TIP_JOINTS: [usize; 5] = [3, 6, 9, 12, 15];

/// A posed hand.
#[derive(Debug, Clone)]
pub struct PosedHand {
    /// Global rotation of each joint.
    pub rotations: Vec<Mat3>,
    /// Posed joint positions (16).
    pub joints: Vec<Vec3>,
    /// Posed fingertips (5).
    pub tips: Vec<Vec3>,
    /// Skinned vertices.
    pub vertices: Vec<Vec3>,
    /// Posed self-penetration keypoint centres.
    pub keypoints: Vec<Vec3>,
}

fn v3(p: [f32; 3]) -> Vec3 {
    Vec3::from_array(p)
}

fn rot(r: &[f32]) -> Mat3 {
    Mat3::from_quat(Quat::from_scaled_axis(Vec3::new(r[0], r[1], r[2])))
}

/// Global joint rotations `A_j` and displacements `D_j = P_j − J_j`.
pub fn joint_transforms(asset: &HandAsset, h: &[f32]) -> Result<(Vec<Mat3>, Vec<Vec3>), HandError> {
    if h.len() != POSE_DIM {
        return Err(HandError::Pose(format!(
            "expected {POSE_DIM} values, got {}",
            h.len()
        )));
    }
    if let Some(i) = h.iter().position(|x| !x.is_finite()) {
        return Err(HandError::Pose(format!("component {i} is not finite")));
    }
    let structural = asset.joints.len() == NUM_JOINTS
        && asset.parents.len() == NUM_JOINTS
        && asset.tips.len() == 5
        && asset.weights.len() == asset.vertices.len()
        && (1..NUM_JOINTS).all(|j| matches!(asset.parents[j], Some(p) if p < j))
        && asset.keypoints.iter().all(|k| k.joint < NUM_JOINTS)
        && asset
            .weights
            .iter()
            .all(|w| w.iter().all(|&(j, _)| (j as usize) < NUM_JOINTS));
    if !structural {
        return Err(HandError::Pose(
            "hand asset is inconsistent (run `HandAsset::validate`)".into(),
        ));
    }
    let rest: Vec<Vec3> = asset.joints.iter().map(|&p| v3(p)).collect();
    let mut a = vec![Mat3::IDENTITY; NUM_JOINTS];
    let mut d = vec![Vec3::ZERO; NUM_JOINTS];
    a[0] = rot(&h[0..3]);
    d[0] = Vec3::new(h[3], h[4], h[5]) + (a[0] - Mat3::IDENTITY) * rest[0];
    for j in 1..NUM_JOINTS {
        let p = asset.parents[j].unwrap_or(0);
        let o = 6 + 3 * (j - 1);
        a[j] = a[p] * rot(&h[o..o + 3]);
        d[j] = d[p] + (a[p] - Mat3::IDENTITY) * (rest[j] - rest[p]);
    }
    Ok((a, d))
}

/// Poses the asset with `h` (length 51).
pub fn forward(asset: &HandAsset, h: &[f32]) -> Result<PosedHand, HandError> {
    let (a, d) = joint_transforms(asset, h)?;
    let rest: Vec<Vec3> = asset.joints.iter().map(|&p| v3(p)).collect();
    let am: Vec<Mat3> = a.iter().map(|m| *m - Mat3::IDENTITY).collect();
    let rigid = |j: usize, p: Vec3| p + d[j] + am[j] * (p - rest[j]);
    let vertices = asset
        .vertices
        .iter()
        .zip(&asset.weights)
        .map(|(&v, w)| {
            let v = v3(v);
            let mut delta = Vec3::ZERO;
            for &(j, x) in w {
                let j = j as usize;
                delta += x * (d[j] + am[j] * (v - rest[j]));
            }
            v + delta
        })
        .collect();
    let joints = (0..NUM_JOINTS).map(|j| rest[j] + d[j]).collect();
    let tips = asset
        .tips
        .iter()
        .zip(TIP_JOINTS)
        .map(|(&t, j)| rigid(j, v3(t)))
        .collect();
    let keypoints = asset
        .keypoints
        .iter()
        .map(|k| rigid(k.joint, v3(k.position)))
        .collect();
    Ok(PosedHand {
        rotations: a,
        joints,
        tips,
        vertices,
        keypoints,
    })
}

/// Maps a right-hand pose to the mirrored (left) hand and back: rotation vectors
/// `(x, y, z) → (x, −y, −z)`, the wrist translation `(x, y, z) → (−x, y, z)`. Then
/// `forward(left, mirror_pose(h)) = M · forward(right, h)` with `M = diag(−1, 1, 1)`.
pub fn mirror_pose(h: &[f32; POSE_DIM]) -> [f32; POSE_DIM] {
    let mut out = *h;
    for k in 0..16 {
        let o = if k == 0 { 0 } else { 3 + 3 * k };
        out[o + 1] = -h[o + 1];
        out[o + 2] = -h[o + 2];
    }
    out[3] = -h[3];
    out
}

/// `E_joints`: sum of the limit violations of the 15 finger joints of `h`.
pub fn limit_violation(asset: &HandAsset, h: &[f32; POSE_DIM]) -> f32 {
    asset
        .limits
        .iter()
        .enumerate()
        .map(|(j, l)| {
            let o = 6 + 3 * j;
            l.violation([h[o], h[o + 1], h[o + 2]])
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::OnceLock;

    fn right() -> &'static HandAsset {
        static A: OnceLock<HandAsset> = OnceLock::new();
        A.get_or_init(|| HandAsset::load(HandAsset::default_path()).unwrap())
    }

    /// Deterministic pseudo-random pose within ±0.4 rad / ±0.1 m.
    fn some_pose(seed: u32) -> [f32; POSE_DIM] {
        let mut s = seed.wrapping_mul(747796405).wrapping_add(2891336453);
        let mut h = [0.0f32; POSE_DIM];
        for (i, x) in h.iter_mut().enumerate() {
            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
            let u = (s >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0;
            *x = if (3..6).contains(&i) {
                0.1 * u
            } else {
                0.4 * u
            };
        }
        h
    }

    #[test]
    fn rest_pose_reproduces_the_rest_mesh_exactly() {
        let a = right();
        let p = forward(a, &[0.0; POSE_DIM]).unwrap();
        for (v, r) in p.vertices.iter().zip(&a.vertices) {
            assert_eq!(v.to_array(), *r);
        }
        for (j, r) in p.joints.iter().zip(&a.joints) {
            assert_eq!(j.to_array(), *r);
        }
        for (k, r) in p.keypoints.iter().zip(&a.keypoints) {
            assert_eq!(k.to_array(), r.position);
        }
        assert_eq!(p.tips.len(), 5);
    }

    #[test]
    fn left_hand_mirrors_the_right() {
        let r = right();
        let l = r.mirror_left();
        for seed in 0..4 {
            let h = some_pose(seed);
            let pr = forward(r, &h).unwrap();
            let pl = forward(&l, &mirror_pose(&h)).unwrap();
            let m = |v: Vec3| Vec3::new(-v.x, v.y, v.z);
            for (a, b) in pr.vertices.iter().zip(&pl.vertices) {
                assert!((m(*a) - *b).length() < 1e-5, "{a} vs {b}");
            }
            for (a, b) in pr.joints.iter().zip(&pl.joints) {
                assert!((m(*a) - *b).length() < 1e-5);
            }
            assert!((limit_violation(r, &h) - limit_violation(&l, &mirror_pose(&h))).abs() < 1e-5);
        }
        assert_eq!(mirror_pose(&mirror_pose(&some_pose(9))), some_pose(9));
    }

    #[test]
    fn flexing_the_index_moves_only_index_weighted_vertices() {
        let a = right();
        let mut h = [0.0f32; POSE_DIM];
        let flex = a.limits[0].axes[0];
        for k in 0..3 {
            h[6 + k] = 0.9 * flex[k];
        }
        let p = forward(a, &h).unwrap();
        let mut moved = 0;
        for ((v, r), w) in p.vertices.iter().zip(&a.vertices).zip(&a.weights) {
            let wi: f32 = w
                .iter()
                .filter(|(j, _)| (1..=3).contains(j))
                .map(|p| p.1)
                .sum();
            if wi == 0.0 {
                assert_eq!(v.to_array(), *r);
            } else if wi > 0.5 {
                assert!((*v - Vec3::from_array(*r)).length() > 1e-3);
                moved += 1;
            }
        }
        assert!(moved > 50, "{moved} index vertices");
        for j in 0..NUM_JOINTS {
            if !(2..=3).contains(&j) {
                assert_eq!(p.joints[j].to_array(), a.joints[j]);
            }
        }
        // Flexion curls the finger towards the palm (−y).
        assert!(p.tips[0].y < a.tips[0][1] - 0.02);
    }

    #[test]
    fn one_joint_rotated_90_degrees_matches_rodrigues() {
        let a = right();
        let axis = Vec3::from_array(a.limits[1].axes[0]); // index2 flexion
        let mut h = [0.0f32; POSE_DIM];
        let o = 6 + 3;
        let r = axis * std::f32::consts::FRAC_PI_2;
        h[o..o + 3].copy_from_slice(&r.to_array());
        let p = forward(a, &h).unwrap();
        let j2 = Vec3::from_array(a.joints[2]);
        let rot90 = |v: Vec3| axis.cross(v) + axis * axis.dot(v); // Rodrigues at θ = π/2
        let want3 = j2 + rot90(Vec3::from_array(a.joints[3]) - j2);
        assert!((p.joints[3] - want3).length() < 1e-6);
        let want_tip = j2 + rot90(Vec3::from_array(a.tips[0]) - j2);
        assert!((p.tips[0] - want_tip).length() < 1e-6);
        // The middle phalanx is now perpendicular to its rest direction.
        let d0 = (Vec3::from_array(a.joints[3]) - j2).normalize();
        let d1 = (p.joints[3] - j2).normalize();
        assert!((d0.dot(d1) - axis.dot(d0).powi(2)).abs() < 1e-5);
    }

    #[test]
    fn wrist_rotation_and_translation_move_everything_rigidly() {
        let a = right();
        let mut h = [0.0f32; POSE_DIM];
        h[2] = std::f32::consts::FRAC_PI_2; // 90° about z
        h[3..6].copy_from_slice(&[0.1, 0.2, 0.3]);
        let p = forward(a, &h).unwrap();
        for (v, r) in p.vertices.iter().zip(&a.vertices) {
            let want = Vec3::new(-r[1] + 0.1, r[0] + 0.2, r[2] + 0.3);
            assert!((*v - want).length() < 1e-6);
        }
    }

    #[test]
    fn bad_poses_are_errors() {
        let a = right();
        assert!(forward(a, &[0.0; 50]).is_err());
        let mut h = [0.0f32; POSE_DIM];
        h[7] = f32::NAN;
        let e = forward(a, &h).unwrap_err();
        assert!(e.to_string().contains("component 7"), "{e}");
        let mut broken = a.clone();
        broken.weights[0].push((16, 0.0));
        assert!(forward(&broken, &[0.0; POSE_DIM]).is_err());
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]
        #[test]
        fn posing_preserves_bone_lengths_and_mirror_symmetry(
            v in proptest::collection::vec(-1.5f32..1.5, POSE_DIM)
        ) {
            let a = right();
            let mut h = [0.0f32; POSE_DIM];
            h.copy_from_slice(&v);
            let p = forward(a, &h).unwrap();
            for j in 1..NUM_JOINTS {
                let q = a.parents[j].unwrap();
                let rest = (Vec3::from_array(a.joints[j]) - Vec3::from_array(a.joints[q])).length();
                let now = (p.joints[j] - p.joints[q]).length();
                proptest::prop_assert!((rest - now).abs() < 1e-5);
            }
            let l = a.mirror_left();
            let pl = forward(&l, &mirror_pose(&h)).unwrap();
            for (x, y) in p.vertices.iter().zip(&pl.vertices).step_by(7) {
                proptest::prop_assert!((Vec3::new(-x.x, x.y, x.z) - *y).length() < 2e-5);
            }
        }
    }

    #[test]
    fn limits_penalise_only_outside_the_range() {
        let a = right();
        let mut h = [0.0f32; POSE_DIM];
        h[6..].copy_from_slice(&a.prior.mean);
        assert_eq!(limit_violation(a, &h), 0.0);
        let flex = a.limits[0].axes[0];
        for k in 0..3 {
            h[6 + k] = 2.0 * flex[k];
        }
        assert!(limit_violation(a, &h) > 0.4);
    }

    /// Debug picture (not run by default): `MOCHI_HAND_RENDER=/tmp/hand.png cargo test --lib
    /// hand::kinematics::tests::render -- --ignored`. Columns: rest, prior mean, fist; rows:
    /// palm view (x, z seen from −y) and side view (x, y). Grey mesh vertices, blue palm-side
    /// vertices, red contact candidates, green keypoint centres.
    #[test]
    #[ignore]
    fn render() {
        let Ok(path) = std::env::var("MOCHI_HAND_RENDER") else {
            return;
        };
        let a = right();
        let mut poses = vec![[0.0f32; POSE_DIM]; 3];
        poses[1][6..].copy_from_slice(&a.prior.mean);
        for (j, l) in a.limits.iter().enumerate() {
            for k in 0..3 {
                poses[2][6 + 3 * j + k] = 1.2 * l.axes[0][k];
            }
        }
        let (cw, ch, s) = (300usize, 300usize, 1400.0f32);
        let (w, hgt) = (3 * cw, 2 * ch);
        let mut img = vec![255u8; w * hgt * 3];
        let mut dot = |x: usize, y: usize, c: [u8; 3], r: i32| {
            for dy in -r..=r {
                for dx in -r..=r {
                    let (px, py) = (x as i32 + dx, y as i32 + dy);
                    if px >= 0 && py >= 0 && (px as usize) < w && (py as usize) < hgt {
                        let o = 3 * (py as usize * w + px as usize);
                        img[o..o + 3].copy_from_slice(&c);
                    }
                }
            }
        };
        for (col, h) in poses.iter().enumerate() {
            let p = forward(a, h).unwrap();
            for row in 0..2 {
                let proj = |v: Vec3| {
                    let u = (cw as f32 * 0.85 + v.x * s) as usize + col * cw;
                    let vv = if row == 0 { v.z } else { v.y };
                    let y = (ch as f32 * 0.5 - vv * s) as usize + row * ch;
                    (u.min(w - 1), y.min(hgt - 1))
                };
                for v in &p.vertices {
                    let (x, y) = proj(*v);
                    dot(x, y, [170, 170, 170], 0);
                }
                for &i in &a.palm_vertices {
                    let (x, y) = proj(p.vertices[i as usize]);
                    dot(x, y, [40, 80, 230], 1);
                }
                for &i in &a.contact_vertices {
                    let (x, y) = proj(p.vertices[i as usize]);
                    dot(x, y, [230, 30, 30], 1);
                }
                for k in &p.keypoints {
                    let (x, y) = proj(*k);
                    dot(x, y, [20, 170, 20], 2);
                }
            }
        }
        let f = std::fs::File::create(path).unwrap();
        let mut enc = png::Encoder::new(std::io::BufWriter::new(f), w as u32, hgt as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.write_header().unwrap().write_image_data(&img).unwrap();
    }
}
