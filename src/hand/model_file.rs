//! Where the hand model comes from: the [`HandSource`] trait, the built-in MakeHuman hand, a
//! mochi asset JSON, and optional loaders for a user-supplied MANO or SMPL-X model file.
//!
//! Licensed models are never bundled; a user who has one points a pipeline at it (the
//! `hand-model` step) and every Stage 1 step then uses it instead of the built-in hand.
//!
//! **Formats** (NumPy `.npz`, the arrays of the official model files):
//! - **MANO** (`MANO_RIGHT.npz` / `MANO_LEFT.npz`): `v_template (778,3)`, `f (1538,3)`,
//!   `weights (778,16)`, `J_regressor (16,778)` (dense), `kintree_table (2,16)`. The official
//!   files are Python pickles; convert one once (needs `chumpy` to unpickle):
//!   `python -c "import pickle,numpy as np; d=pickle.load(open('MANO_RIGHT.pkl','rb'),
//!   encoding='latin1'); np.savez('MANO_RIGHT.npz', v_template=np.array(d['v_template']),
//!   f=np.array(d['f']), weights=np.array(d['weights']),
//!   J_regressor=d['J_regressor'].toarray(), kintree_table=np.array(d['kintree_table']))"`.
//!   MANO's joint order is mochi's ([`crate::hand::JOINT_NAMES`]); a left-hand file
//!   (`side = "left"`) is mirrored to a right hand.
//! - **SMPL-X** (`SMPLX_NEUTRAL.npz` as distributed): `v_template (10475,3)`, `f`,
//!   `weights (10475,55)`, `J_regressor (55,10475)`. The right hand is joint 21 (wrist) and
//!   40–54 (index, middle, pinky, ring, thumb, 3 each — MANO order); its region is every vertex
//!   whose largest weight is on one of them, the faces fully inside it; weight on any other
//!   joint (the forearm) goes to the wrist, as for MakeHuman.
//!
//! **Frame.** The model's rest pose is expressed in the wrist-local frame of [`crate::hand`]:
//! origin at the wrist joint, `−x` towards the middle MCP, `z` the index-to-pinky direction
//! reversed (thumb side) made orthogonal, `y = z × x`. Fingertips (which MANO and SMPL-X lack
//! as joints) are the finger's vertex farthest along its distal bone. The rest of the asset
//! (limits, prior, palm and contact vertices, keypoints) is derived by
//! [`super::derive::derive_asset`], like the built-in hand's.

use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

use super::derive::{Provenance, RawHand, derive_asset, sparse_weights};
use super::{HandAsset, HandError, NUM_JOINTS, PARENTS};
use crate::io::npy::read_npz_f64;
use crate::scene::Hand;

/// A provider of the right-hand model (left hands are its mirror image).
pub trait HandSource {
    /// The right hand.
    fn right_hand(&self) -> Result<HandAsset, HandError>;

    /// `[left, right]`.
    fn hands(&self) -> Result<[HandAsset; 2], HandError> {
        let right = self.right_hand()?;
        Ok([right.mirror_left(), right])
    }
}

/// Both hands of a model, `[left, right]` (the left one the mirror image of the right): the
/// output of the `hand-model` step and what the Stage 1 steps take.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandModels {
    /// `[left, right]`.
    pub hands: [HandAsset; 2],
}

impl HandModels {
    /// Both hands of `source`.
    pub fn from_source(source: &dyn HandSource) -> Result<Self, HandError> {
        Ok(Self {
            hands: source.hands()?,
        })
    }

    /// The built-in MakeHuman hands.
    pub fn builtin() -> Result<Self, HandError> {
        Self::from_source(&Builtin)
    }
}

/// The built-in MakeHuman hand (`assets/hand/right_hand.json`).
pub struct Builtin;

impl HandSource for Builtin {
    fn right_hand(&self) -> Result<HandAsset, HandError> {
        HandAsset::builtin(Hand::Right)
    }
}

/// A user-supplied model file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModelFile {
    /// The file.
    pub path: PathBuf,
    /// Its format.
    pub format: ModelFormat,
    /// The hand a MANO file models (`MANO_LEFT` is a left hand); SMPL-X always gives its right
    /// hand, a mochi asset says its side itself.
    pub side: Hand,
}

/// Formats of [`ModelFile`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelFormat {
    /// A mochi hand asset JSON (as `assets/hand/right_hand.json`).
    #[default]
    Mochi,
    /// A MANO `.npz`.
    Mano,
    /// An SMPL-X `.npz`.
    Smplx,
}

impl HandSource for ModelFile {
    fn right_hand(&self) -> Result<HandAsset, HandError> {
        let asset = match self.format {
            ModelFormat::Mochi => HandAsset::load(&self.path)?,
            ModelFormat::Mano => load_mano(&self.path, self.side)?,
            ModelFormat::Smplx => load_smplx(&self.path)?,
        };
        Ok(match asset.side {
            Hand::Right => asset,
            Hand::Left => asset.mirror_left(),
        })
    }
}

/// SMPL-X joints of the right hand in MANO order: wrist, then index, middle, pinky, ring, thumb.
pub const SMPLX_RIGHT_HAND: [usize; NUM_JOINTS] = [
    21, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50, 51, 52, 53, 54,
];

/// `(rows, cols, data)` of the 2-d array `key` of the `.npz` at `path` whose second dimension
/// is `cols` (any when `None`); finite values only.
fn matrix(
    path: &Path,
    key: &str,
    cols: Option<usize>,
) -> Result<(usize, usize, Vec<f64>), HandError> {
    let (shape, data) =
        read_npz_f64(path, key).map_err(|e| HandError::invalid(path, key, e.to_string()))?;
    match shape.as_slice() {
        [r, c] if cols.is_none_or(|k| k == *c) => {
            if data.iter().any(|v| !v.is_finite()) {
                return Err(HandError::invalid(path, key, "non-finite values"));
            }
            Ok((*r, *c, data))
        }
        _ => Err(HandError::invalid(
            path,
            key,
            format!(
                "shape {shape:?}, expected (n, {})",
                cols.map_or("m".to_string(), |c| c.to_string())
            ),
        )),
    }
}

/// A whole body or hand model: rest vertices, triangles, dense weights `(V, J)`, joints.
struct Model {
    vertices: Vec<DVec3>,
    faces: Vec<[usize; 3]>,
    weights: Vec<f64>,
    joints: Vec<DVec3>,
}

fn read_model(path: &Path) -> Result<Model, HandError> {
    let (nv, _, v) = matrix(path, "v_template", Some(3))?;
    let (_, _, f) = matrix(path, "f", Some(3))?;
    let (wv, nj, weights) = matrix(path, "weights", None)?;
    let (jr, jc, reg) = matrix(path, "J_regressor", Some(nv))?;
    if wv != nv {
        return Err(HandError::invalid(
            path,
            "weights",
            format!("{wv} rows for {nv} vertices"),
        ));
    }
    if jr != nj {
        return Err(HandError::invalid(
            path,
            "J_regressor",
            format!("{jr} joints, `weights` has {nj}"),
        ));
    }
    let vertices: Vec<DVec3> = v
        .chunks_exact(3)
        .map(|c| DVec3::new(c[0], c[1], c[2]))
        .collect();
    let mut faces = Vec::with_capacity(f.len() / 3);
    for c in f.chunks_exact(3) {
        let t = [c[0], c[1], c[2]];
        if t.iter()
            .any(|&i| i < 0.0 || i.fract() != 0.0 || i as usize >= nv)
        {
            return Err(HandError::invalid(
                path,
                "f",
                format!("face {t:?} is not a triple of vertex indices below {nv}"),
            ));
        }
        faces.push(t.map(|i| i as usize));
    }
    let joints = (0..nj)
        .map(|j| {
            let row = &reg[j * jc..(j + 1) * jc];
            row.iter()
                .zip(&vertices)
                .map(|(w, p)| *p * *w)
                .sum::<DVec3>()
        })
        .collect();
    Ok(Model {
        vertices,
        faces,
        weights,
        joints,
    })
}

/// Loads a MANO `.npz` (see the module documentation) as a right-hand asset; `side` is the
/// hand the file models (a left hand is mirrored).
pub fn load_mano(path: &Path, side: Hand) -> Result<HandAsset, HandError> {
    let model = read_model(path)?;
    if model.joints.len() != NUM_JOINTS {
        return Err(HandError::invalid(
            path,
            "weights",
            format!(
                "{} joints; a MANO hand has {NUM_JOINTS}",
                model.joints.len()
            ),
        ));
    }
    // The tree is optional (not every conversion keeps it); its first row is the parents.
    if let Ok((_, _, kin)) = matrix(path, "kintree_table", Some(NUM_JOINTS)) {
        let ok = (1..NUM_JOINTS).all(|j| PARENTS[j].is_some_and(|p| kin[j] == p as f64));
        if !ok {
            return Err(HandError::invalid(
                path,
                "kintree_table",
                "the parents are not MANO's (wrist, index 1-3, middle 1-3, pinky 1-3, ring 1-3, \
                 thumb 1-3)",
            ));
        }
    }
    let joints: [usize; NUM_JOINTS] = std::array::from_fn(|j| j);
    build(
        path,
        &model,
        &joints,
        side,
        "MANO model file (user-supplied; not redistributed)",
    )
}

/// Loads the right hand of an SMPL-X `.npz` (see the module documentation).
pub fn load_smplx(path: &Path) -> Result<HandAsset, HandError> {
    let model = read_model(path)?;
    if model.joints.len() <= SMPLX_RIGHT_HAND[NUM_JOINTS - 1] {
        return Err(HandError::invalid(
            path,
            "weights",
            format!(
                "{} joints; SMPL-X has 55 (right hand: 21, 40-54)",
                model.joints.len()
            ),
        ));
    }
    build(
        path,
        &model,
        &SMPLX_RIGHT_HAND,
        Hand::Right,
        "right hand of an SMPL-X model file (user-supplied; not redistributed)",
    )
}

/// The hand of `model` whose MANO-ordered joints are `map` (model joint indices).
fn build(
    path: &Path,
    model: &Model,
    map: &[usize; NUM_JOINTS],
    side: Hand,
    source: &str,
) -> Result<HandAsset, HandError> {
    let nj = model.joints.len();
    let mut hand_joint = vec![None; nj];
    for (k, &j) in map.iter().enumerate() {
        hand_joint[j] = Some(k);
    }
    let nv = model.vertices.len();
    // Region: vertices whose largest weight is a hand joint.
    let mut in_region = vec![false; nv];
    for (v, r) in in_region.iter_mut().enumerate() {
        let row = &model.weights[v * nj..(v + 1) * nj];
        let best = (0..nj).max_by(|&a, &b| row[a].total_cmp(&row[b]));
        *r = best.is_some_and(|j| hand_joint[j].is_some() && row[j] > 0.0);
    }
    // Kept faces; vertices keep the model's order (so MANO vertex ids stay valid).
    let kept_faces: Vec<[usize; 3]> = model
        .faces
        .iter()
        .filter(|f| f.iter().all(|&v| in_region[v]) && f[0] != f[1] && f[1] != f[2] && f[0] != f[2])
        .copied()
        .collect();
    let mut used = vec![false; nv];
    for f in &kept_faces {
        for &v in f {
            used[v] = true;
        }
    }
    let kept: Vec<usize> = (0..nv).filter(|&v| used[v]).collect();
    let mut remap = vec![u32::MAX; nv];
    for (i, &v) in kept.iter().enumerate() {
        remap[v] = i as u32;
    }
    let faces: Vec<[u32; 3]> = kept_faces.iter().map(|f| f.map(|v| remap[v])).collect();
    if faces.len() < 100 {
        return Err(HandError::invalid(
            path,
            "weights",
            format!("only {} faces in the hand region", faces.len()),
        ));
    }

    // Wrist-local frame: fingers along −x, thumb side +z; y = z × x is the back of a right
    // hand. A left hand's back is then −y: mirroring y makes it a right hand.
    let j = |k: usize| model.joints[map[k]];
    let wrist = j(0);
    let x = -(j(4) - wrist).normalize_or_zero();
    let zc = j(1) - j(7);
    let z = (zc - zc.dot(x) * x).normalize_or_zero();
    let y = z.cross(x);
    if x == DVec3::ZERO || z == DVec3::ZERO {
        return Err(HandError::invalid(
            path,
            "J_regressor",
            "degenerate hand frame",
        ));
    }
    let frame = DMat3::from_cols(x, y, z).transpose();
    let mirror = if side == Hand::Left { -1.0 } else { 1.0 };
    let local = |p: DVec3| {
        let l = frame * (p - wrist);
        DVec3::new(l.x, mirror * l.y, l.z)
    };
    let pos: Vec<DVec3> = kept.iter().map(|&v| local(model.vertices[v])).collect();
    let joints: Vec<DVec3> = (0..NUM_JOINTS).map(|k| local(j(k))).collect();
    let mut faces = faces;
    if side == Hand::Left {
        for f in &mut faces {
            f.swap(1, 2);
        }
    }

    // Weights: hand joints kept, everything else to the wrist.
    let mut weights = Vec::with_capacity(kept.len());
    let mut dominant = Vec::with_capacity(kept.len());
    for &v in &kept {
        let row = &model.weights[v * nj..(v + 1) * nj];
        let mut acc = [0.0f64; NUM_JOINTS];
        for (m, &w) in row.iter().enumerate() {
            if w > 0.0 {
                acc[hand_joint[m].unwrap_or(0)] += w;
            }
        }
        let (list, dom) = sparse_weights(&acc);
        weights.push(list);
        dominant.push(dom);
    }

    // Tips: per finger, its vertex farthest along the distal bone (from joint 2 to joint 3).
    let mut tips = Vec::new();
    for base in [1usize, 4, 7, 10, 13] {
        let (j2, j3) = (joints[base + 1], joints[base + 2]);
        let d = (j3 - j2).normalize_or_zero();
        let tip = (0..pos.len())
            .filter(|&i| dominant[i] == base + 2)
            .map(|i| pos[i])
            .max_by(|a, b| (*a - j3).dot(d).total_cmp(&(*b - j3).dot(d)))
            .ok_or_else(|| {
                HandError::invalid(
                    path,
                    "weights",
                    format!("no vertex is skinned to {}", super::JOINT_NAMES[base + 2]),
                )
            })?;
        // The tip on the bone's line, as far out as the farthest vertex.
        tips.push(j3 + d * (tip - j3).dot(d).max(0.005));
    }
    let tails: Vec<DVec3> = (1..NUM_JOINTS)
        .map(|k| {
            if (k - 1) % 3 == 2 {
                tips[(k - 1) / 3]
            } else {
                joints[k + 1]
            }
        })
        .collect();
    let q = |v: DVec3| v.as_vec3().to_array();
    derive_asset(
        RawHand {
            pos,
            faces,
            weights,
            joints,
            tips,
            tails,
            planes: vec![None; 15],
        },
        Provenance {
            source: format!("{source}: {}", file_name(path)),
            body_wrist_axes: [q(x), q(y), q(z)],
            body_wrist_position: q(wrist),
        },
        path,
    )
}

/// The file name only (provenance never records absolute paths).
fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

#[cfg(test)]
#[path = "model_file_tests.rs"]
mod tests;
