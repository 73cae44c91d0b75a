//! The derived data of a hand asset (shared by every hand source: the MakeHuman converter and
//! the MANO / SMPL-X loaders): from a skinned right-hand mesh in the wrist-local frame of
//! [`crate::hand`] to the full [`HandAsset`] — outward winding, joint limits with their
//! anatomical axes, the Gaussian pose prior, ~100 palm-side vertices, ~80 contact candidates
//! (finger pads and palm), self-penetration keypoints and their pairs.
//!
//! Keypoints (28): four palm spheres at 55 % of the way from the wrist to the index, middle,
//! pinky and ring MCPs; four per finger (the middles of the two proximal bones, 35 % and 80 % of
//! the distal bone); and four heel spheres, the palm row moved to [`HEEL_FRACTION`] of its
//! distance from the wrist along the fingers. Each radius is the distance to the nearest rest
//! vertex (the spheres are inscribed).
//!
//! Flexion axes come from the source's rotation planes where it has them (MakeHuman); without
//! one, a joint flexes about `bone × target`, so that its pad turns towards the palm (`−y`) or,
//! for the thumb, towards the palm centre.

use std::path::Path;

use glam::{DVec3, Vec3};

use super::asset::{FORMAT_VERSION, HandAsset, JointLimit, Keypoint, PosePrior};
use super::{HandError, JOINT_NAMES, NUM_JOINTS, PARENTS};
use crate::scene::Hand;

/// Anatomical limits (flexion, abduction, twist) in radians per segment, relative to the
/// MakeHuman rest pose: rows = finger MCP, PIP, DIP, then thumb CMC, MCP, IP.
const LIMITS: [([f32; 3], [f32; 3]); 6] = [
    ([-0.35, -0.35, -0.17], [1.57, 0.35, 0.17]),
    ([-0.10, -0.10, -0.10], [1.75, 0.10, 0.10]),
    ([-0.17, -0.10, -0.10], [1.40, 0.10, 0.10]),
    ([-0.60, -0.60, -0.50], [0.90, 0.90, 0.50]),
    ([-0.20, -0.20, -0.20], [1.00, 0.20, 0.20]),
    ([-0.35, -0.10, -0.10], [1.40, 0.10, 0.10]),
];

/// Where the heel keypoints sit, as a fraction of the palm row's distance from the wrist along
/// the fingers (the wrist end of the mesh is at 0).
pub const HEEL_FRACTION: f64 = 0.45;

/// Relaxed, slightly flexed prior mean (flexion only) per segment, same rows as [`LIMITS`].
const PRIOR_FLEX: [f32; 6] = [0.30, 0.35, 0.20, 0.15, 0.20, 0.15];

/// A skinned right-hand mesh in the wrist-local frame (metres, fingers along −x, palm −y).
pub struct RawHand {
    /// Rest vertices.
    pub pos: Vec<DVec3>,
    /// Triangles (either winding: [`derive_asset`] makes it outward).
    pub faces: Vec<[u32; 3]>,
    /// Sparse skin weights per vertex over the 16 MANO-ordered joints, summing to 1.
    pub weights: Vec<Vec<(u8, f32)>>,
    /// The 16 rest joints (MANO order), the wrist at the origin.
    pub joints: Vec<DVec3>,
    /// The 5 fingertips (index, middle, pinky, ring, thumb).
    pub tips: Vec<DVec3>,
    /// The tail of each finger joint's bone (15: the child joint or the tip).
    pub tails: Vec<DVec3>,
    /// The source's rotation-plane normal per finger joint (15), if it has one.
    pub planes: Vec<Option<DVec3>>,
}

/// Provenance fields of the asset.
pub struct Provenance {
    /// [`HandAsset::source`].
    pub source: String,
    /// [`HandAsset::body_wrist_axes`]: the wrist-local axes in the source's frame.
    pub body_wrist_axes: [[f32; 3]; 3],
    /// [`HandAsset::body_wrist_position`]: the wrist in the source's frame (m).
    pub body_wrist_position: [f32; 3],
}

/// Sparse skin weights of one vertex from its accumulated weight per MANO joint: the joints
/// with at least 1e-4, normalised to sum to 1; and the dominant joint.
pub fn sparse_weights(acc: &[f64; NUM_JOINTS]) -> (Vec<(u8, f32)>, usize) {
    let total: f64 = acc.iter().filter(|&&w| w >= 1e-4).sum();
    let mut list: Vec<(u8, f32)> = Vec::new();
    for (j, &w) in acc.iter().enumerate() {
        if w >= 1e-4 {
            list.push((j as u8, (w / total) as f32));
        }
    }
    let s: f32 = list.iter().map(|p| p.1).sum();
    for p in &mut list {
        p.1 /= s;
    }
    let dom = dominant_joint(&list);
    (list, dom)
}

/// The joint of a vertex's largest weight (0 when it has none).
pub fn dominant_joint(weights: &[(u8, f32)]) -> usize {
    weights
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0, |p| p.0 as usize)
}

/// The full asset of `raw` (see the module documentation), validated; `path` names the source
/// in errors.
pub fn derive_asset(raw: RawHand, meta: Provenance, path: &Path) -> Result<HandAsset, HandError> {
    let RawHand {
        pos,
        mut faces,
        weights,
        joints,
        tips,
        tails,
        planes,
    } = raw;
    let dominant: Vec<usize> = weights.iter().map(|w| dominant_joint(w)).collect();
    if joints.len() != NUM_JOINTS || tips.len() != 5 || tails.len() != 15 || planes.len() != 15 {
        return Err(HandError::invalid(
            path,
            "joints",
            "a hand needs 16 joints, 5 tips and 15 bones",
        ));
    }
    if pos.len() != weights.len() || faces.is_empty() {
        return Err(HandError::invalid(
            path,
            "vertices",
            "vertices, weights and faces do not match",
        ));
    }
    // Outward vertex normals (area weighted); flip the winding if it points inwards.
    let mut normals = vec![DVec3::ZERO; pos.len()];
    for f in &faces {
        let [a, b, c] = f.map(|i| pos[i as usize]);
        let n = (b - a).cross(c - a);
        for &i in f {
            normals[i as usize] += n;
        }
    }
    let centroid = pos.iter().copied().sum::<DVec3>() / pos.len() as f64;
    let outward: f64 = pos
        .iter()
        .zip(&normals)
        .map(|(p, n)| n.dot(*p - centroid))
        .sum();
    if outward < 0.0 {
        for f in &mut faces {
            f.swap(1, 2);
        }
        for n in &mut normals {
            *n = -*n;
        }
    }
    let normals: Vec<DVec3> = normals.iter().map(|n| n.normalize_or_zero()).collect();

    // Limits, flexion axes and the prior.
    let palmar = DVec3::new(0.0, -1.0, 0.0);
    let palm_target = 0.5 * (joints[4] + joints[10]) * 0.6 - 0.02 * DVec3::Y;
    let mut limits = Vec::new();
    let mut pad_dir = vec![palmar; NUM_JOINTS];
    let mut prior_mean = Vec::new();
    let mut prior_std = Vec::new();
    for j in 1..NUM_JOINTS {
        let (h, t) = (joints[j], tails[j - 1]);
        let d = (t - h).normalize_or_zero();
        if d == DVec3::ZERO {
            return Err(HandError::invalid(
                path,
                format!("joints.{}", JOINT_NAMES[j]),
                "zero-length bone",
            ));
        }
        let thumb = j >= 13;
        let target = if thumb {
            (palm_target - t).normalize_or_zero()
        } else {
            palmar
        };
        let mut a = match planes[j - 1] {
            Some(n) => {
                let n = n - n.dot(d) * d;
                if n.length() > 1e-9 {
                    n.normalize()
                } else {
                    DVec3::Z
                }
            }
            // No rotation plane: flex so that the pad turns towards `target`.
            None => d.cross(target).normalize_or_zero(),
        };
        if a.cross(d).dot(target) < 0.0 {
            a = -a;
        }
        pad_dir[j] = a.cross(d).normalize_or_zero();
        let ab = d.cross(a);
        let axes = [a, ab, d];
        let row = (j - 1) % 3 + if thumb { 3 } else { 0 };
        let (lo, hi) = LIMITS[row];
        let mu = [PRIOR_FLEX[row] as f64, 0.0, 0.0];
        let sig: Vec<f64> = (0..3).map(|k| (hi[k] - lo[k]) as f64 / 4.0).collect();
        let mean = axes[0] * mu[0] + axes[1] * mu[1] + axes[2] * mu[2];
        for c in 0..3 {
            prior_mean.push(mean[c] as f32);
            let var: f64 = (0..3).map(|k| axes[k][c].powi(2) * sig[k].powi(2)).sum();
            prior_std.push(var.sqrt() as f32);
        }
        limits.push(JointLimit {
            axes: axes.map(|v| v.as_vec3().to_array()),
            lower: lo,
            upper: hi,
        });
    }

    // Palm-side vertices: normals facing −y, farthest-point sampled.
    let palm_cand: Vec<usize> = (0..pos.len())
        .filter(|&i| normals[i].dot(palmar) > 0.5 && pos[i].x < 0.01)
        .collect();
    let palm_vertices = fps(&palm_cand, &pos, 100, palm_target);

    // Contact candidates: per-segment pads (normal along the segment's flexion direction).
    let mut contact = Vec::new();
    for j in 0..NUM_JOINTS {
        let quota = if j == 0 { 15 } else { [2, 4, 7][(j - 1) % 3] };
        let cand: Vec<usize> = (0..pos.len())
            .filter(|&i| {
                dominant[i] == j && normals[i].dot(pad_dir[j]) > 0.5 && (j != 0 || pos[i].x < -0.01)
            })
            .collect();
        let start = if j == 0 {
            palm_target
        } else {
            tips[(j - 1) / 3]
        };
        contact.extend(fps(&cand, &pos, quota, start));
    }
    contact.sort_unstable();

    // Self-penetration keypoints.
    let mut kp: Vec<(DVec3, usize, usize)> = Vec::new();
    for f in [1usize, 4, 7, 10] {
        kp.push((joints[f] * 0.55, 0, 0));
    }
    for (fi, base) in [1usize, 4, 7, 10, 13].iter().enumerate() {
        let (j1, j2, j3) = (*base, base + 1, base + 2);
        let tip = tips[fi];
        kp.push((joints[j1].lerp(joints[j2], 0.5), j1, fi + 1));
        kp.push((joints[j2].lerp(joints[j3], 0.5), j2, fi + 1));
        kp.push((joints[j3].lerp(tip, 0.35), j3, fi + 1));
        kp.push((joints[j3].lerp(tip, 0.8), j3, fi + 1));
    }
    // The heel of the palm, between the wrist and the palm row: without it an object edge can
    // pass through the hand's wrist end unseen by `E_pen`'s hand volume.
    for f in [1usize, 4, 7, 10] {
        let p = joints[f] * 0.55;
        kp.push((DVec3::new(p.x * HEEL_FRACTION, p.y, p.z), 0, 0));
    }
    let keypoints: Vec<Keypoint> = kp
        .iter()
        .map(|&(p, joint, finger)| {
            let r = pos
                .iter()
                .map(|v| (*v - p).length())
                .fold(f64::INFINITY, f64::min)
                .max(0.002);
            Keypoint {
                position: q3(p),
                radius: q(r),
                joint,
                finger,
            }
        })
        .collect();
    let mut keypoint_pairs = Vec::new();
    for i in 0..keypoints.len() {
        for k in i + 1..keypoints.len() {
            let (a, b) = (&keypoints[i], &keypoints[k]);
            let dist = (kp[i].0 - kp[k].0).length() as f32;
            if a.finger != b.finger && dist > a.radius + b.radius + 0.002 {
                keypoint_pairs.push((i as u16, k as u16));
            }
        }
    }

    let asset = HandAsset {
        format_version: FORMAT_VERSION,
        side: Hand::Right,
        source: meta.source,
        frame: "right hand, wrist-local metres: wrist at origin, fingers along -x, \
                back of hand +y (palm faces -y), thumb side +z = x cross y"
            .into(),
        joint_names: JOINT_NAMES.iter().map(|s| s.to_string()).collect(),
        parents: PARENTS.to_vec(),
        joints: joints.iter().map(|&p| q3(p)).collect(),
        tips: tips.iter().map(|&p| q3(p)).collect(),
        vertices: pos.iter().map(|&p| q3(p)).collect(),
        faces,
        weights,
        limits,
        palm_vertices: palm_vertices.iter().map(|&i| i as u32).collect(),
        contact_vertices: contact.iter().map(|&i| i as u32).collect(),
        keypoints,
        keypoint_pairs,
        prior: PosePrior {
            mean: prior_mean,
            std: prior_std,
        },
        body_wrist_axes: meta.body_wrist_axes,
        body_wrist_position: meta.body_wrist_position,
    };
    asset.validate(path)?;
    Ok(asset)
}

/// Farthest-point sampling of `k` of `cand` (deterministic: starts nearest to `start`).
pub(crate) fn fps(cand: &[usize], pos: &[DVec3], k: usize, start: DVec3) -> Vec<usize> {
    if cand.len() <= k {
        return cand.to_vec();
    }
    let first = cand
        .iter()
        .copied()
        .min_by(|&a, &b| {
            (pos[a] - start)
                .length_squared()
                .total_cmp(&(pos[b] - start).length_squared())
        })
        .unwrap_or(cand[0]);
    let mut out = vec![first];
    let mut dist: Vec<f64> = cand
        .iter()
        .map(|&c| (pos[c] - pos[first]).length())
        .collect();
    while out.len() < k {
        let (bi, _) = dist
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap_or((0, &0.0));
        let b = cand[bi];
        out.push(b);
        for (d, &c) in dist.iter_mut().zip(cand) {
            *d = d.min((pos[c] - pos[b]).length());
        }
    }
    out.sort_unstable();
    out
}

fn q(x: f64) -> f32 {
    ((x * 1e5).round() / 1e5) as f32
}

fn q3(p: DVec3) -> [f32; 3] {
    [q(p.x), q(p.y), q(p.z)]
}

/// The palm-side vertices of `asset`: rest normal · palm normal > 0.3, the palm normal being the
/// mean rest normal of the asset's palm vertices.
pub fn inner_vertices(asset: &HandAsset) -> Vec<u32> {
    let v: Vec<Vec3> = asset
        .vertices
        .iter()
        .map(|p| Vec3::from_array(*p))
        .collect();
    let mut normals = vec![Vec3::ZERO; v.len()];
    for f in &asset.faces {
        let [a, b, c] = f.map(|i| i as usize);
        if a >= v.len() || b >= v.len() || c >= v.len() {
            continue;
        }
        let n = (v[b] - v[a]).cross(v[c] - v[a]);
        for i in [a, b, c] {
            normals[i] += n;
        }
    }
    let palm: Vec3 = asset
        .palm_vertices
        .iter()
        .filter_map(|&i| normals.get(i as usize))
        .map(|n| n.normalize_or_zero())
        .sum::<Vec3>()
        .normalize_or_zero();
    (0..v.len() as u32)
        .filter(|&i| normals[i as usize].normalize_or_zero().dot(palm) > 0.3)
        .collect()
}
