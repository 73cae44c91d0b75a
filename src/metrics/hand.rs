//! Hand metrics of Stage 1 (SPEC §7, paper §5): contact coverage and penetration of the
//! synthesized grasps, plus the grasp figures of the cylinder ablation (force closure, share of
//! the hand inside the cylinder, wrist drift).
//!
//! During a contact phase the hand is constant in the object frame (the grasp `h`), so every
//! contact frame of a phase has the same figures: each grasp is evaluated once, in the object
//! frame, and the pooled metrics weight it by its number of contact frames. Over a whole
//! [`Grasps`] value ([`summarize`]):
//!
//! - **CC** (%): over all contact frames of all grasps, the share of posed hand vertices whose
//!   *unsigned* distance to the object surface ([`MeshQuery::distance`], exact) is below
//!   [`COVERAGE_THRESHOLD`](super::contact::COVERAGE_THRESHOLD) = 5 mm (per grasp [`contact_coverage`], pooled
//!   `Σ n_g·V·cc_g / Σ n_g·V`, `n_g` contact frames, `V` hand vertices). A vertex deeper than
//!   5 mm inside the object does not count (it penetrates rather than covers).
//! - **Penetration** (cm): object surface samples ([`sample_surface`], `samples` points, area
//!   weighted, fixed seed) inside the posed hand mesh; depth = distance to the hand surface. The
//!   MakeHuman hand is open at the wrist, so "inside" is the generalised winding number of the
//!   hand mesh ≥ 0.5 ([`MeshQuery::signed_distance`] on a non-watertight mesh); the opening is
//!   not capped. Per grasp [`penetration_stats`]; pooled over every inside sample of every
//!   contact frame (`Σ n_g·sum_g / Σ n_g·count_g`), 0 when none is inside. `pen_max_cm` is the
//!   deepest sample.
//! - **E_fc**, **in-cylinder** (%), **drift** (cm): the plain mean over grasps of the recorded
//!   `energy.fc`, `inside_cylinder × 100` and `‖h[3..6] − w̄‖ × 100` (recomputed from the pose and
//!   the recorded mean input wrist `w̄`, object frame).
//!
//! Every pooled value is NaN without a contact frame (missing in the table).

use glam::Vec3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::contact::{contact_coverage, penetration_stats, sample_depths};
use crate::geom::mesh_query::{MeshQuery, MeshQueryError};
use crate::geom::surface::sample_surface;
use crate::grasp::{Grasps, PhaseGrasp};
use crate::hand::{HandAsset, HandError, HandModels, POSE_DIM, forward};
use crate::scene::Hand;
use crate::scene::Mesh;

/// Default number of object surface samples for the penetration metric (SPEC §5: ~2000).
pub const DEFAULT_SAMPLES: usize = 2000;
/// Seed of the surface samples (fixed, so the metric does not depend on the pipeline seed).
pub const SAMPLE_SEED: u64 = 0x4841_4e44;

/// Why the hand metrics could not be computed.
#[derive(Debug, Error)]
pub enum HandMetricsError {
    /// The hand model failed (bad asset or pose).
    #[error("grasp of person {person} `{hand:?}` phase {phase}: {source}")]
    Hand {
        person: usize,
        hand: Hand,
        phase: usize,
        #[source]
        source: HandError,
    },
    /// A mesh (object or posed hand) cannot be queried.
    #[error("{what}: {source}")]
    Mesh {
        what: String,
        #[source]
        source: MeshQueryError,
    },
}

/// The figures of one grasp.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspFigures {
    /// Person index.
    pub person: usize,
    /// Hand.
    pub hand: Hand,
    /// Phase index.
    pub phase: usize,
    /// Contact frames of the phase (the pooling weight).
    pub contact_frames: usize,
    /// Hand vertices.
    pub vertices: usize,
    /// CC of this grasp (%).
    pub cc_pct: f64,
    /// Object samples inside the hand.
    pub inside_samples: usize,
    /// Mean depth of those samples (cm; 0 when none).
    pub pen_mean_cm: f64,
    /// Deepest sample (cm; 0 when none).
    pub pen_max_cm: f64,
    /// Recorded force-closure energy.
    pub e_fc: f64,
    /// Recorded share of hand vertices inside the cylinder (%).
    pub in_cylinder_pct: f64,
    /// Wrist distance from the mean input wrist (cm).
    pub drift_cm: f64,
}

/// The pooled hand metrics of a set of grasps (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandSummary {
    /// Number of grasps.
    pub grasps: usize,
    /// Contact frames summed over grasps.
    pub contact_frames: usize,
    /// Contact coverage (%).
    pub cc_pct: f64,
    /// Penetration (cm).
    pub pen_cm: f64,
    /// Deepest penetration (cm).
    pub pen_max_cm: f64,
    /// Mean force-closure energy.
    pub e_fc: f64,
    /// Mean share of the hand inside the cylinder (%).
    pub in_cylinder_pct: f64,
    /// Mean wrist drift (cm).
    pub drift_cm: f64,
}

/// The posed hand mesh of `h` (in the frame of `h`, usually the object frame).
pub fn hand_mesh(asset: &HandAsset, h: &[f32]) -> Result<Mesh, HandError> {
    let posed = forward(asset, h)?;
    Ok(Mesh {
        vertices: posed.vertices,
        faces: asset.faces.clone(),
    })
}

/// Depths (m, positive) of the `samples` inside the closed-or-open mesh `hand` (winding number
/// ≥ 0.5 for an open mesh), one per inside sample, in sample order.
pub fn penetration_depths(hand: &Mesh, samples: &[Vec3]) -> Result<Vec<f32>, MeshQueryError> {
    let query = MeshQuery::new(hand)?;
    let mut depths = sample_depths(samples, &[true], &|s, _| query.signed_distance(s));
    Ok(depths.pop().unwrap_or_default())
}

/// The figures of one grasp against the object `query` and its surface `samples` (object
/// frame); `asset` is the grasp's side.
pub fn grasp_figures(
    g: &PhaseGrasp,
    asset: &HandAsset,
    query: &MeshQuery,
    samples: &[Vec3],
) -> Result<GraspFigures, HandMetricsError> {
    let hand_err = |source| HandMetricsError::Hand {
        person: g.person,
        hand: g.hand,
        phase: g.phase,
        source,
    };
    let h = g.pose().ok_or_else(|| {
        hand_err(HandError::Pose(format!(
            "expected {POSE_DIM} values, got {}",
            g.h.len()
        )))
    })?;
    let mesh = hand_mesh(asset, &h).map_err(hand_err)?;
    let dist = |p: Vec3, _: usize| query.distance(p);
    let cc = contact_coverage(std::slice::from_ref(&mesh.vertices), &[true], &dist)
        .map_err(|e| hand_err(HandError::Pose(e.to_string())))?;
    let depths = penetration_depths(&mesh, samples).map_err(|source| HandMetricsError::Mesh {
        what: format!(
            "posed hand of person {} `{:?}` phase {}",
            g.person, g.hand, g.phase
        ),
        source,
    })?;
    let pen = penetration_stats(&[depths], &[true])
        .map_err(|e| hand_err(HandError::Pose(e.to_string())))?;
    let wrist = Vec3::new(h[3], h[4], h[5]);
    Ok(GraspFigures {
        person: g.person,
        hand: g.hand,
        phase: g.phase,
        contact_frames: g.contact.len(),
        vertices: mesh.vertices.len(),
        cc_pct: cc,
        inside_samples: pen.inside_samples,
        pen_mean_cm: pen.mean_depth_cm,
        pen_max_cm: pen.max_depth_cm,
        e_fc: f64::from(g.energy.fc),
        in_cylinder_pct: f64::from(g.inside_cylinder) * 100.0,
        drift_cm: f64::from(wrist.distance(g.mean_wrist)) * 100.0,
    })
}

/// Pools per-grasp figures (see the module documentation).
pub fn summarize(figures: &[GraspFigures]) -> HandSummary {
    let frames: usize = figures.iter().map(|f| f.contact_frames).sum();
    let (mut cc_num, mut cc_den, mut pen_sum, mut pen_count) = (0.0, 0.0, 0.0, 0.0);
    let mut pen_max = 0.0f64;
    for f in figures.iter().filter(|f| f.contact_frames > 0) {
        let w = f.contact_frames as f64;
        if f.cc_pct.is_finite() {
            cc_num += w * f.vertices as f64 * f.cc_pct;
            cc_den += w * f.vertices as f64;
        }
        pen_sum += w * f.inside_samples as f64 * f.pen_mean_cm;
        pen_count += w * f.inside_samples as f64;
        pen_max = pen_max.max(f.pen_max_cm);
    }
    let n = figures.len() as f64;
    let mean = |v: fn(&GraspFigures) -> f64| {
        if figures.is_empty() {
            f64::NAN
        } else {
            figures.iter().map(v).sum::<f64>() / n
        }
    };
    let (cc, pen, max) = match (frames, pen_count > 0.0) {
        (0, _) => (f64::NAN, f64::NAN, f64::NAN),
        (_, false) => (cc_num / cc_den, 0.0, 0.0),
        _ => (cc_num / cc_den, pen_sum / pen_count, pen_max),
    };
    HandSummary {
        grasps: figures.len(),
        contact_frames: frames,
        cc_pct: cc,
        pen_cm: pen,
        pen_max_cm: max,
        e_fc: mean(|f| f.e_fc),
        in_cylinder_pct: mean(|f| f.in_cylinder_pct),
        drift_cm: mean(|f| f.drift_cm),
    }
}

/// Figures of every grasp of `grasps` against `mesh` (object frame) with `samples` surface
/// samples, and their summary.
pub fn grasps_summary(
    grasps: &Grasps,
    mesh: &Mesh,
    hands: &HandModels,
    samples: usize,
) -> Result<(Vec<GraspFigures>, HandSummary), HandMetricsError> {
    let query = MeshQuery::new(mesh).map_err(|source| HandMetricsError::Mesh {
        what: "object mesh".into(),
        source,
    })?;
    let points: Vec<Vec3> = sample_surface(mesh, samples, SAMPLE_SEED)
        .into_iter()
        .map(|(p, _)| p)
        .collect();
    let assets = &hands.hands;
    let figures = grasps
        .grasps
        .iter()
        .map(|g| grasp_figures(g, &assets[g.hand.index()], &query, &points))
        .collect::<Result<Vec<_>, _>>()?;
    let summary = summarize(&figures);
    Ok((figures, summary))
}

#[cfg(test)]
#[path = "hand_tests.rs"]
mod tests;
