//! Contact refinement of the chosen grasp (a mochi addition after SPEC §5's optimisation, on by
//! default, `refine.steps = 0` turns it off). The annealing only pulls its 4 contact points onto
//! the surface (`E_dis`); refinement continues from the settled pose with plain gradient steps
//! (Adam, learning rate decaying linearly to 0, the lowest-energy iterate kept) on
//!
//! `E_ref = E(h; contacts fixed, object unperturbed, late cylinder)`
//! `      + w_cover Σ_{v ∈ inner} clamp(sdf(v), 0, reach)`
//! `      + w_inside Σ_{v} max(0, −sdf(v) − tolerance)`
//!
//! where `E` is the full SPEC energy ([`evaluate`]), `inner` are the palm-side vertices (rest
//! normal within ≈ 72° of the palm normal: palm and the inner side of the fingers), pulled onto
//! the surface when within `reach`, and the last term keeps every hand vertex out of the object.
//! Gradients are exact (the kinematics VJP with sparse vertex cotangents).

use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::energy::{EnergyWeights, HandModel, ObjectModel, Perturb, Reg, Scratch, evaluate};
use crate::graph::step::{ParamError, check_count, check_non_negative};
use crate::hand::grad::{Cotangents, Tape, backward_all};
use crate::hand::{HandAsset, HandError, POSE_DIM};

/// Parameters of [`Refinement::refine`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RefineParams {
    /// Gradient steps (default 1500; 0 = off).
    pub steps: usize,
    /// Initial learning rate (default 0.002, in the units of `h`: rad and m).
    pub lr: f32,
    /// Weight of the coverage pull (default 30).
    pub w_cover: f32,
    /// Distance up to which palm-side vertices are pulled (m, default 0.04).
    pub reach: f32,
    /// Weight of the vertex-inside term (default 300).
    pub w_inside: f32,
    /// Depth a vertex may reach without cost (m, default 0.001).
    pub tolerance: f32,
}

impl Default for RefineParams {
    fn default() -> Self {
        Self {
            steps: 1500,
            lr: 0.002,
            w_cover: 30.0,
            reach: 0.04,
            w_inside: 300.0,
            tolerance: 0.001,
        }
    }
}

impl RefineParams {
    /// An error naming the key for unusable values.
    pub fn check(&self) -> Result<(), ParamError> {
        check_non_negative("lr", self.lr)?;
        check_non_negative("w-cover", self.w_cover)?;
        check_non_negative("reach", self.reach)?;
        check_non_negative("w-inside", self.w_inside)?;
        check_non_negative("tolerance", self.tolerance)?;
        check_count("steps", self.steps, 0..=100_000)
    }
}

/// The extra terms of `E_ref` at `tape` and their sparse vertex cotangents (appended).
fn extra(
    asset: &HandAsset,
    tape: &Tape,
    object: &ObjectModel,
    inner: &[u32],
    p: &RefineParams,
    sparse: &mut Vec<(u32, Vec3)>,
) -> f32 {
    let mut e = 0.0;
    for &i in inner {
        let Some(v) = tape.vertex(asset, i as usize) else {
            continue;
        };
        let (d, g) = object.sdf.sample_with_gradient(v);
        if d > 0.0 && d < p.reach {
            e += p.w_cover * d;
            sparse.push((i, p.w_cover * g));
        }
    }
    for i in 0..asset.vertices.len() {
        let Some(v) = tape.vertex(asset, i) else {
            continue;
        };
        let (d, g) = object.sdf.sample_with_gradient(v);
        if d < -p.tolerance {
            e += p.w_inside * (-d - p.tolerance);
            sparse.push((i as u32, -p.w_inside * g));
        }
    }
    e
}

/// One grasp's refinement: everything `E_ref` depends on but the pose.
#[derive(Clone, Copy)]
pub struct Refinement<'a> {
    /// The hand.
    pub hand: &'a HandModel,
    /// The object, unperturbed.
    pub object: &'a ObjectModel<'a>,
    /// The contact indices (into the asset's contact candidates), fixed.
    pub contacts: &'a [u16; 4],
    /// `E_reg` against the late-stage cylinder, if on.
    pub reg: Option<Reg<'a>>,
    /// The SPEC energy weights.
    pub weights: &'a EnergyWeights,
    /// The refinement parameters.
    pub params: &'a RefineParams,
}

impl Refinement<'_> {
    /// `E_ref` at `x` and, when `grad`, its gradient (zeros otherwise); `scratch` and `sparse`
    /// are reused buffers.
    fn energy(
        &self,
        x: &[f32; POSE_DIM],
        scratch: &mut Scratch,
        sparse: &mut Vec<(u32, Vec3)>,
        grad: bool,
    ) -> Result<(f32, [f32; POSE_DIM]), HandError> {
        let asset = &self.hand.asset;
        let base = evaluate(
            self.hand,
            self.object,
            x,
            self.contacts,
            &Perturb::IDENTITY,
            self.reg,
            self.weights,
            scratch,
            grad,
        )?;
        let tape = Tape::new(asset, x)?;
        sparse.clear();
        let inner = &self.hand.inner_vertices;
        let e = extra(asset, &tape, self.object, inner, self.params, sparse);
        let mut g = base.grad;
        if grad {
            let ct = Cotangents {
                sparse_vertices: sparse,
                ..Cotangents::default()
            };
            for (a, b) in g.iter_mut().zip(&backward_all(asset, &tape, &ct)?) {
                *a += b;
            }
        }
        Ok((base.terms.total + e, g))
    }

    /// `E_ref` at `h` (see the module documentation), without gradients: the score by which
    /// [`super::batch`] chooses among its polished candidates.
    pub fn objective(&self, h: &[f32; POSE_DIM]) -> Result<f32, HandError> {
        let (e, _) = self.energy(h, &mut Scratch::default(), &mut Vec::new(), false)?;
        Ok(e)
    }

    /// The refined pose (see the module documentation); `h` itself when `steps = 0`.
    pub fn refine(&self, h: &[f32; POSE_DIM]) -> Result<[f32; POSE_DIM], HandError> {
        let p = self.params;
        if p.steps == 0 {
            return Ok(*h);
        }
        let mut scratch = Scratch::default();
        let mut sparse = Vec::new();
        let mut energy = |x: &[f32; POSE_DIM]| self.energy(x, &mut scratch, &mut sparse, true);
        let (mut x, mut m, mut v) = (*h, [0.0f32; POSE_DIM], [0.0f32; POSE_DIM]);
        let (e0, mut g) = energy(&x)?;
        let (mut best, mut best_e) = (x, e0);
        let (b1, b2) = (0.9f32, 0.999f32);
        for k in 0..p.steps {
            let lr = p.lr * (1.0 - k as f32 / p.steps as f32);
            let (c1, c2) = (1.0 - b1.powi(k as i32 + 1), 1.0 - b2.powi(k as i32 + 1));
            for i in 0..POSE_DIM {
                m[i] = b1 * m[i] + (1.0 - b1) * g[i];
                v[i] = b2 * v[i] + (1.0 - b2) * g[i] * g[i];
                x[i] -= lr * (m[i] / c1) / ((v[i] / c2).sqrt() + 1e-8);
            }
            let (e, gn) = energy(&x)?;
            if !e.is_finite() {
                break;
            }
            if e < best_e {
                best = x;
                best_e = e;
            }
            g = gn;
        }
        tracing::debug!(before = e0, after = best_e, "refine");
        Ok(best)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::sdf::{SdfGrid, SdfParams};
    use crate::geom::shapes::centered_box;
    use crate::grasp::setup::surface_grid;
    use crate::hand::derive::inner_vertices;
    use crate::hand::forward;
    use crate::scene::Hand;

    /// A right hand palm down, `gap` above a 30 × 6 × 24 cm slab, fingers at the prior mean.
    fn setup(
        gap: f32,
    ) -> (
        HandModel,
        SdfGrid,
        crate::grasp::volume::SampleGrid,
        [f32; POSE_DIM],
    ) {
        let asset = HandAsset::builtin(Hand::Right).unwrap();
        let slab = centered_box(Vec3::new(0.15, 0.03, 0.12));
        let sdf = SdfGrid::bake(&slab, &SdfParams::default()).unwrap();
        let samples = surface_grid(&slab, 1000, 3);
        let mut h = [0.0f32; POSE_DIM];
        h[6..].copy_from_slice(&asset.prior.mean);
        let posed = forward(&asset, &h).unwrap();
        let low = posed
            .vertices
            .iter()
            .map(|v| v.y)
            .fold(f32::INFINITY, f32::min);
        h[3] = 0.1;
        h[4] = 0.03 - low + gap;
        (HandModel::new(asset), sdf, samples, h)
    }

    fn covered(hand: &HandModel, sdf: &SdfGrid, h: &[f32; POSE_DIM]) -> (usize, f32) {
        let posed = forward(&hand.asset, h).unwrap();
        let d: Vec<f32> = posed.vertices.iter().map(|v| sdf.sample(*v)).collect();
        (
            d.iter().filter(|x| x.abs() < 0.005).count(),
            d.iter().copied().fold(f32::INFINITY, f32::min),
        )
    }

    #[test]
    fn refinement_brings_the_palm_side_into_contact_and_keeps_it_out_of_the_object() {
        let (hand, sdf, samples, h) = setup(0.01);
        let object = ObjectModel {
            sdf: &sdf,
            samples: &samples,
        };
        let contacts = [0, 10, 20, 30];
        let weights = EnergyWeights::default();
        let run = |p: &RefineParams| {
            Refinement {
                hand: &hand,
                object: &object,
                contacts: &contacts,
                reg: None,
                weights: &weights,
                params: p,
            }
            .refine(&h)
        };
        let r = run(&RefineParams::default()).unwrap();
        let (before, _) = covered(&hand, &sdf, &h);
        let (after, deepest) = covered(&hand, &sdf, &r);
        assert!(after > before + 50, "covered vertices {before} → {after}");
        // The pull (10 per vertex) against the inside cost (100 per vertex beyond 1 mm) lets a
        // few vertices sink a few millimetres; never a centimetre.
        assert!(deepest > -0.006, "deepest vertex {deepest}");
        let off = RefineParams {
            steps: 0,
            ..RefineParams::default()
        };
        assert_eq!(run(&off).unwrap(), h);
    }

    #[test]
    fn extra_terms_gradient_matches_finite_differences() {
        // The lowest vertex 2 mm inside the slab, the hand tilted: some inner vertices within reach, some
        // vertices inside.
        let (hand, sdf, samples, mut h) = setup(-0.002);
        h[2] = 0.15;
        let object = ObjectModel {
            sdf: &sdf,
            samples: &samples,
        };
        let asset = &hand.asset;
        let inner = inner_vertices(asset);
        assert!(
            inner.len() > asset.vertices.len() / 4,
            "{} inner",
            inner.len()
        );
        let p = RefineParams::default();
        let value = |x: &[f32; POSE_DIM]| {
            let tape = Tape::new(asset, x).unwrap();
            extra(asset, &tape, &object, &inner, &p, &mut Vec::new()) as f64
        };
        let tape = Tape::new(asset, &h).unwrap();
        let mut sparse = Vec::new();
        let e = extra(asset, &tape, &object, &inner, &p, &mut sparse);
        assert!(e > 0.0);
        let g = backward_all(
            asset,
            &tape,
            &Cotangents {
                sparse_vertices: &sparse,
                ..Cotangents::default()
            },
        )
        .unwrap();
        for i in [0, 1, 2, 3, 4, 5, 6, 9, 18] {
            let eps = 1e-4;
            let (mut a, mut b) = (h, h);
            a[i] += eps;
            b[i] -= eps;
            let fd = (value(&a) - value(&b)) / (2.0 * eps as f64);
            let tol = 0.05 * fd.abs().max(g[i].abs() as f64) + 0.05;
            assert!(
                (fd - g[i] as f64).abs() <= tol,
                "component {i}: fd {fd} vs {}",
                g[i]
            );
        }
    }
}
