//! Synthetic grasp problems for `mochi bench grasp` and the quality report: an object, its SDF
//! and surface samples, and the cylinders of a synthetic forearm (no scene needed).

use std::path::Path;

use glam::Vec3;
use indicatif::ProgressBar;

use super::batch::{BatchConfig, PhaseId, optimise_phase};
use super::energy::{EnergyWeights, HandModel, ObjectModel, RegWeight};
use super::optimize::{AnnealParams, PerturbParams, Problem};
use super::setup::{GraspParams, hand_models, surface_grid};
use super::types::PhaseGrasp;
use super::volume::SampleGrid;
use crate::geom::sdf::{SdfGrid, SdfParams};
use crate::hand::forward;
use crate::motion::cylinder::{CylinderFrame, Cylinders};
use crate::scene::Hand;
use crate::scene::Mesh;
use crate::scene::phases::FrameRange;

/// A baked object with a synthetic right forearm in contact.
pub struct Setup {
    /// The object mesh.
    pub mesh: Mesh,
    /// Its SDF.
    pub sdf: SdfGrid,
    /// 2000 surface samples.
    pub samples: SampleGrid,
    /// The cylinders of the synthetic forearm.
    pub cylinders: Cylinders,
}

/// Cylinders for `frames` frames of a forearm whose wrist is at `wrist` and whose elbow is at
/// `wrist + arm`, the arm swaying by ±10 % across the frames (r 0.07, δ 0.8).
pub fn forearm_cylinders(wrist: Vec3, arm: Vec3, frames: usize) -> Cylinders {
    let side = arm.any_orthonormal_vector() * arm.length();
    let arms: Vec<Vec3> = (0..frames)
        .map(|i| arm + side * 0.1 * ((i as f32) * 2.3).sin())
        .collect();
    Cylinders {
        mean_wrist: wrist,
        inliers: (0..frames).collect(),
        frames: arms
            .iter()
            .enumerate()
            .map(|(i, a)| CylinderFrame {
                frame: i,
                upper: wrist + *a,
                lower: wrist - 0.8 * *a,
            })
            .collect(),
        radius: 0.07,
        delta: 0.8,
    }
}

impl Setup {
    /// A 24 × 16 × 16 cm box at the origin, the wrist 5 cm off its +x face, the elbow out and up.
    pub fn boxed(frames: usize) -> anyhow::Result<Setup> {
        let mesh = crate::geom::shapes::centered_box(Vec3::new(0.12, 0.08, 0.08));
        Self::with(
            mesh,
            Vec3::new(0.17, 0.0, 0.0),
            Vec3::new(0.2, 0.15, 0.0),
            frames,
        )
    }

    /// `assets/objects/stool.ply` (seat top at 0.58 m, radius ≈ 0.2 m), the wrist 4 cm off the
    /// seat rim, the elbow out and up.
    pub fn stool(root: &Path, frames: usize) -> anyhow::Result<Setup> {
        let path = root.join("assets/objects/stool.ply");
        let mesh = crate::io::mesh::read_mesh(&path, 1.0)?;
        Self::with(
            mesh,
            Vec3::new(0.24, 0.56, 0.0),
            Vec3::new(0.2, 0.15, 0.05),
            frames,
        )
    }

    fn with(mesh: Mesh, wrist: Vec3, arm: Vec3, frames: usize) -> anyhow::Result<Setup> {
        let sdf = SdfGrid::bake(&mesh, &SdfParams::default())?;
        let samples = surface_grid(&mesh, 2000, 11);
        Ok(Setup {
            mesh,
            sdf,
            samples,
            cylinders: forearm_cylinders(wrist, arm, frames),
        })
    }

    /// Optimises the right hand's batch (`frames × perturbations` candidates).
    pub fn run(
        &self,
        hand: &HandModel,
        steps: usize,
        batch: &BatchConfig,
        seed: u64,
    ) -> anyhow::Result<PhaseGrasp> {
        let weights = EnergyWeights::default();
        let anneal = AnnealParams {
            steps,
            ..AnnealParams::default()
        };
        let perturb = PerturbParams::default();
        let problem = Problem {
            hand,
            object: ObjectModel {
                sdf: &self.sdf,
                samples: &self.samples,
            },
            weights: &weights,
            reg: RegWeight::new(batch.init, GraspParams::default().lambda_reg),
            anneal: &anneal,
            perturb: &perturb,
        };
        let id = PhaseId {
            person: 0,
            hand: Hand::Right,
            phase: 0,
            contact: FrameRange::new(0, self.cylinders.frames.len()),
        };
        Ok(optimise_phase(
            &problem,
            &self.cylinders,
            batch,
            &id,
            seed,
            &ProgressBar::hidden(),
        )?)
    }
}

/// The quality figures of a grasp.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Quality {
    /// Mean `|sdf|` of the 4 contacts (m).
    pub contact_distance: f32,
    /// Deepest hand-mesh vertex inside the object, `max(0, −min sdf)` (m).
    pub penetration: f32,
    /// Force-closure energy.
    pub fc: f32,
    /// Fraction of the hand vertices inside the mean cylinder.
    pub inside_cylinder: f32,
    /// Distance of the wrist from `w̄` (m).
    pub drift: f32,
}

/// The quality figures of `g` against `sdf`.
pub fn quality(g: &PhaseGrasp, hand: &HandModel, sdf: &SdfGrid) -> anyhow::Result<Quality> {
    let posed = forward(&hand.asset, &g.h)?;
    let min = posed
        .vertices
        .iter()
        .map(|v| sdf.sample(*v))
        .fold(f32::INFINITY, f32::min);
    Ok(Quality {
        contact_distance: g.energy.dis / g.contacts.len().max(1) as f32,
        penetration: (-min).max(0.0),
        fc: g.energy.fc,
        inside_cylinder: g.inside_cylinder,
        drift: g.drift,
    })
}

/// The right hand model.
pub fn right_hand() -> anyhow::Result<HandModel> {
    let [_, right] = hand_models(&crate::hand::HandModels::builtin()?);
    Ok(right)
}
