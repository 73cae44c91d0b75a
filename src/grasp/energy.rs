//! The grasp energy of SPEC §5 and its gradient w.r.t. the hand pose `h` (51):
//!
//! `E = w_fc E_fc + w_dis E_dis + w_pen E_pen + w_prior E_prior + w_spen E_spen + λ_reg E_reg
//!    + w_joints E_joints`.
//!
//! - `E_fc = ‖nᵀG‖² = ‖Σ n_i‖² + ‖Σ n_i × x_i‖²` over the `N = 4` contacts `x_i` (object frame),
//!   `G` stacking `[I₃ | [x_i]×]`; `n_i` is the normalised SDF gradient at `x_i`. As in
//!   DexGraspNet (whose normals come out of a non-differentiable closest-point query) the
//!   normals are **constants of the gradient** (stop-gradient): `∂E_fc/∂x_i = 2 τ × n_i` with
//!   `τ = Σ n_i × x_i`. Where the SDF is affine (near a flat face) this is the exact gradient.
//! - `E_dis = Σ |sdf(x_i)|`.
//! - `E_pen = Σ_p depth(p)` over the object surface samples inside the hand volume
//!   ([`super::volume`]: keypoint spheres + finger capsules) `+ Σ_k max(0, r_k − sdf(k_k))` over
//!   the keypoint spheres (an inscribed sphere reaching into the object means the mesh does; this
//!   keeps fingers out of parts thinner than the sample spacing).
//! - `E_spen = Σ max(0, r_i + r_j − ‖k_i − k_j‖)` over `keypoint_pairs`; `E_prior`, `E_joints`
//!   from [`crate::hand::grad`].
//! - `E_reg = Σ_v distance_outside(cylinder, v)` over a fixed subset of hand vertices: every
//!   [`REG_STRIDE`]-th vertex of the asset (≈ 200 of 1602), the cylinder being given per call
//!   (the optimiser passes the full axis, then its lower part after 50 % of the steps).
//!
//! **Object perturbation.** The object may be displaced by a rigid `(R, t)` ([`Perturb`]): the
//! object-dependent terms (fc, dis, pen) see the hand points `Rᵀ(x − t)` in the object's own
//! frame; the cylinder (attached to the arm) and the hand-only terms do not move.

use glam::{Mat3, Vec3};
use serde::{Deserialize, Serialize};

use super::types::{EnergyTerms, GraspInit};
use super::volume::{PenScratch, Primitive, SampleGrid, hand_primitives, penetration};
use crate::geom::sdf::SdfGrid;
use crate::graph::step::{ParamError, check_non_negative};
use crate::hand::derive::inner_vertices;
use crate::hand::grad::{Cotangents, Tape, backward_all, limit_energy_grad, prior_energy_grad};
use crate::hand::{HandAsset, HandError, POSE_DIM};
use crate::motion::cylinder::Segment;

/// Number of contact points.
pub const N_CONTACTS: usize = 4;
/// Every `REG_STRIDE`-th hand vertex enters `E_reg`.
pub const REG_STRIDE: usize = 8;

/// Weights of the energy terms (SPEC §5 defaults, DexGraspNet-MANO).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct EnergyWeights {
    /// Force closure (default 1).
    pub fc: f32,
    /// Contact distance (default 100).
    pub dis: f32,
    /// Hand–object penetration (default 100).
    pub pen: f32,
    /// Pose prior (default 0.5).
    pub prior: f32,
    /// Self-penetration (default 10).
    pub spen: f32,
    /// Joint limits (default 1).
    pub joints: f32,
}

impl Default for EnergyWeights {
    fn default() -> Self {
        Self {
            fc: 1.0,
            dis: 100.0,
            pen: 100.0,
            prior: 0.5,
            spen: 10.0,
            joints: 1.0,
        }
    }
}

impl EnergyWeights {
    /// Every weight finite and ≥ 0, else an error naming the key.
    pub fn check(&self) -> Result<(), ParamError> {
        check_non_negative("fc", self.fc)?;
        check_non_negative("dis", self.dis)?;
        check_non_negative("pen", self.pen)?;
        check_non_negative("prior", self.prior)?;
        check_non_negative("spen", self.spen)?;
        check_non_negative("joints", self.joints)
    }
}

/// The hand model with the derived data the energy needs.
#[derive(Clone, Debug)]
pub struct HandModel {
    /// The asset (right, or the mirrored left hand).
    pub asset: HandAsset,
    /// The volume primitives ([`hand_primitives`]).
    pub prims: Vec<Primitive>,
    /// Keypoint radii, one per keypoint.
    pub radii: Vec<f32>,
    /// The vertices entering `E_reg`.
    pub reg_vertices: Vec<u32>,
    /// The palm-side vertices of the refinement's coverage pull
    /// ([`inner_vertices`]).
    pub inner_vertices: Vec<u32>,
}

impl HandModel {
    /// Derives the volume, the `E_reg` subset and the palm-side vertices of `asset`.
    pub fn new(asset: HandAsset) -> HandModel {
        let prims = hand_primitives(&asset);
        let inner_vertices = inner_vertices(&asset);
        let radii = asset.keypoints.iter().map(|k| k.radius).collect();
        let reg_vertices = (0..asset.vertices.len() as u32)
            .step_by(REG_STRIDE)
            .collect();
        HandModel {
            asset,
            prims,
            radii,
            reg_vertices,
            inner_vertices,
        }
    }

    /// Number of contact candidates.
    pub fn candidates(&self) -> usize {
        self.asset.contact_vertices.len()
    }
}

/// The object as the energy sees it: its SDF and surface samples (object frame).
#[derive(Clone, Copy, Debug)]
pub struct ObjectModel<'a> {
    /// The baked SDF.
    pub sdf: &'a SdfGrid,
    /// The surface samples.
    pub samples: &'a SampleGrid,
}

/// A rigid displacement of the object: a point `x` is at `Rᵀ(x − t)` in the displaced object's
/// own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Perturb {
    /// Rotation `R`.
    pub rot: Mat3,
    /// Translation `t`.
    pub trans: Vec3,
}

impl Perturb {
    /// No displacement.
    pub const IDENTITY: Perturb = Perturb {
        rot: Mat3::IDENTITY,
        trans: Vec3::ZERO,
    };

    fn object_point(&self, x: Vec3) -> Vec3 {
        self.rot.transpose() * (x - self.trans)
    }
}

/// A capped cylinder for `E_reg`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegCylinder {
    /// Axis.
    pub segment: Segment,
    /// Radius (m).
    pub radius: f32,
}

/// `λ_reg`, the one switch of `E_reg`: off ([`RegWeight::OFF`]) for the random initialisation
/// or `λ_reg = 0`; every evaluation reads it through [`RegWeight::on`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegWeight(f32);

impl RegWeight {
    /// `E_reg` off.
    pub const OFF: RegWeight = RegWeight(0.0);

    /// `λ_reg = lambda` for the cylinder initialisation; off for the random one or `lambda ≤ 0`.
    pub fn new(init: GraspInit, lambda: f32) -> RegWeight {
        if init == GraspInit::Cylinder && lambda > 0.0 {
            RegWeight(lambda)
        } else {
            RegWeight::OFF
        }
    }

    /// Whether `E_reg` is on.
    pub fn is_on(self) -> bool {
        self.0 > 0.0
    }

    /// The term against `cylinder`; `None` when off.
    pub fn on(self, cylinder: &RegCylinder) -> Option<Reg<'_>> {
        self.is_on().then_some(Reg {
            cylinder,
            lambda: self.0,
        })
    }
}

/// The `E_reg` term of one evaluation: its cylinder and weight `λ_reg > 0` (made by
/// [`RegWeight::on`]).
#[derive(Clone, Copy, Debug)]
pub struct Reg<'a> {
    /// The cylinder.
    pub cylinder: &'a RegCylinder,
    /// `λ_reg`.
    pub lambda: f32,
}

/// Reusable buffers of one candidate.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    pen: PenScratch,
    sparse: Vec<(u32, Vec3)>,
    d_keypoints: Vec<Vec3>,
    keypoints: Vec<Vec3>,
}

/// The result of [`evaluate`].
#[derive(Clone, Copy, Debug)]
pub struct Evaluation {
    /// The terms (unweighted) and the weighted total.
    pub terms: EnergyTerms,
    /// `∂E/∂h` (zeros when not requested).
    pub grad: [f32; POSE_DIM],
    /// The deepest surface sample inside the hand volume (m).
    pub max_sample_depth: f32,
}

/// `E(h)` with `contacts` (indices into `asset.contact_vertices`), the object displaced by
/// `perturb`, `λ_reg E_reg` when `reg` is given, and its
/// gradient when `want_grad`. Errors for a non-finite `h`, bad contact indices or an
/// inconsistent asset.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    hand: &HandModel,
    object: &ObjectModel,
    h: &[f32; POSE_DIM],
    contacts: &[u16; N_CONTACTS],
    perturb: &Perturb,
    reg: Option<Reg>,
    weights: &EnergyWeights,
    scratch: &mut Scratch,
    want_grad: bool,
) -> Result<Evaluation, HandError> {
    let asset = &hand.asset;
    let tape = Tape::new(asset, h)?;
    let rot = perturb.rot;
    let mut t = EnergyTerms::default();
    scratch.sparse.clear();

    // Contacts: E_dis and E_fc.
    let mut xs = [Vec3::ZERO; N_CONTACTS];
    let mut ns = [Vec3::ZERO; N_CONTACTS];
    let mut vids = [0u32; N_CONTACTS];
    let mut d_dis = [Vec3::ZERO; N_CONTACTS];
    for (i, &c) in contacts.iter().enumerate() {
        let vid = *asset
            .contact_vertices
            .get(c as usize)
            .ok_or_else(|| HandError::Pose(format!("contact index {c} out of range")))?;
        let v = tape
            .vertex(asset, vid as usize)
            .ok_or_else(|| HandError::Pose(format!("contact vertex {vid} out of range")))?;
        let y = perturb.object_point(v);
        let (d, g) = object.sdf.sample_with_gradient(y);
        t.dis += d.abs();
        d_dis[i] = if d >= 0.0 { g } else { -g };
        xs[i] = y;
        ns[i] = g.normalize_or_zero();
        vids[i] = vid;
    }
    let force: Vec3 = ns.iter().copied().sum();
    let torque: Vec3 = ns.iter().zip(&xs).map(|(n, x)| n.cross(*x)).sum();
    t.fc = force.length_squared() + torque.length_squared();
    if want_grad {
        for i in 0..N_CONTACTS {
            let gy = weights.fc * 2.0 * torque.cross(ns[i]) + weights.dis * d_dis[i];
            scratch.sparse.push((vids[i], rot * gy));
        }
    }

    // Keypoints: E_spen and the SDF part of E_pen.
    let nk = asset.keypoints.len();
    scratch.keypoints.clear();
    for k in 0..nk {
        let p = tape
            .keypoint(asset, k)
            .ok_or_else(|| HandError::Pose(format!("keypoint {k} has a bad joint")))?;
        scratch.keypoints.push(p);
    }
    scratch.d_keypoints.clear();
    scratch.d_keypoints.resize(nk, Vec3::ZERO);
    let (kp, dk) = (&scratch.keypoints, &mut scratch.d_keypoints);
    for &(a, b) in &asset.keypoint_pairs {
        let (a, b) = (a as usize, b as usize);
        if a >= nk || b >= nk {
            continue;
        }
        let d = kp[a] - kp[b];
        let len = d.length();
        let v = hand.radii[a] + hand.radii[b] - len;
        if v > 0.0 {
            t.spen += v;
            if want_grad && len > 1e-9 {
                let u = d / len * weights.spen;
                dk[a] -= u;
                dk[b] += u;
            }
        }
    }
    let mut pen_sdf = 0.0;
    let mut local = Vec::with_capacity(nk);
    for k in 0..nk {
        let y = perturb.object_point(kp[k]);
        local.push(y);
        let (s, g) = object.sdf.sample_with_gradient(y);
        let v = hand.radii[k] - s;
        if v > 0.0 && v.is_finite() {
            pen_sdf += v;
            if want_grad {
                dk[k] -= weights.pen * (rot * g);
            }
        }
    }

    // Surface samples inside the hand volume (in the object's frame; gradient rotated back).
    let mut d_local = vec![Vec3::ZERO; if want_grad { nk } else { 0 }];
    let (pen_samples, max_sample_depth) = penetration(
        object.samples,
        &hand.prims,
        &local,
        &hand.radii,
        &mut scratch.pen,
        weights.pen,
        want_grad.then_some(d_local.as_mut_slice()),
    );
    for (d, g) in dk.iter_mut().zip(&d_local) {
        *d += rot * *g;
    }
    t.pen = pen_sdf + pen_samples;

    // Cylinder regulariser.
    let lambda_reg = reg.map_or(0.0, |r| r.lambda);
    if let Some(Reg { cylinder: cyl, .. }) = reg {
        for &vid in &hand.reg_vertices {
            let Some(v) = tape.vertex(asset, vid as usize) else {
                continue;
            };
            let (d, g) = distance_outside_grad(&cyl.segment, cyl.radius, v);
            if d > 0.0 {
                t.reg += d;
                if want_grad {
                    scratch.sparse.push((vid, lambda_reg * g));
                }
            }
        }
    }

    let (prior, g_prior) = prior_energy_grad(asset, h);
    let (joints, g_joints) = limit_energy_grad(asset, h);
    t.prior = prior;
    t.joints = joints;
    t.total = weights.fc * t.fc
        + weights.dis * t.dis
        + weights.pen * t.pen
        + weights.prior * t.prior
        + weights.spen * t.spen
        + lambda_reg * t.reg
        + weights.joints * t.joints;

    let mut grad = [0.0f32; POSE_DIM];
    if want_grad {
        let ct = Cotangents {
            sparse_vertices: &scratch.sparse,
            keypoints: &scratch.d_keypoints,
            ..Cotangents::default()
        };
        grad = backward_all(asset, &tape, &ct)?;
        for ((g, p), j) in grad.iter_mut().zip(&g_prior).zip(&g_joints) {
            *g += weights.prior * p + weights.joints * j;
        }
    }
    Ok(Evaluation {
        terms: t,
        grad,
        max_sample_depth,
    })
}

/// [`crate::motion::cylinder::distance_outside`] and its gradient w.r.t. `point` (zero inside;
/// a degenerate axis is a ball around `segment.lower`).
pub fn distance_outside_grad(segment: &Segment, radius: f32, point: Vec3) -> (f32, Vec3) {
    let axis = segment.upper - segment.lower;
    let len = axis.length();
    let rel = point - segment.lower;
    if len <= 1e-9 || !len.is_finite() {
        let l = rel.length();
        let d = (l - radius).max(0.0);
        return (d, if d > 0.0 { rel / l } else { Vec3::ZERO });
    }
    let u = axis / len;
    let t = rel.dot(u);
    let perp = rel - u * t;
    let radial = perp.length();
    let dr = (radial - radius).max(0.0);
    let (dt, gt) = if t < 0.0 {
        (-t, -u)
    } else if t > len {
        (t - len, u)
    } else {
        (0.0, Vec3::ZERO)
    };
    let d = (dr * dr + dt * dt).sqrt();
    if d <= 0.0 {
        return (0.0, Vec3::ZERO);
    }
    let gr = if dr > 0.0 { perp / radial } else { Vec3::ZERO };
    (d, (dr * gr + dt * gt) / d)
}
