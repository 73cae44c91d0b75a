//! `evaluate`: the evaluation table (SPEC §7) of any number of methods' scenes against one
//! ground truth.
//!
//! - Inputs: `truth` — a [`GroundTruth`]; `methods` — gathers the [`Scene`]s to score.
//! - Output: a [`Table`], one row for the ground truth itself and one per method, labelled
//!   `(scene, method)` by node names.
//! - Columns: MPJPE global and root-relative (cm), Root PE (cm), Jitter (m/s³), FS (mm),
//!   skating ratio (%), InterPene (%), contact precision, recall and F1 (palm point within 6 cm
//!   of the surface vs the exact labels, pooled over persons and frames).
//! - Params: none.
//! - Key parts: upstream digests, `VERSION`.
//! - Export: `evaluation.md|csv|json`.
//!
//! Versions: 1 — first version.

use crate::geom::mesh_query::MeshQuery;
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::metrics::collision::inter_penetration;
use crate::metrics::contact::{ContactScores, person_contacts};
use crate::metrics::motion::person_row;
use crate::metrics::pose::scene_pose_errors;
use crate::metrics::table::{Row, Table};
use crate::motion::compose::GroundTruth;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The `evaluate` step.
pub struct Evaluate;

/// Parameters of [`Evaluate`] (none yet).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluateParams {}

/// The columns of the evaluation table.
pub const COLUMNS: [&str; 10] = [
    "mpjpe_cm",
    "mpjpe_rr_cm",
    "root_pe_cm",
    "jitter_m_s3",
    "foot_skate_mm",
    "skating_ratio_pct",
    "interpene_pct",
    "contact_precision",
    "contact_recall",
    "contact_f1",
];

/// One row of values for `scene` against `truth`.
pub fn evaluate_scene(
    scene: &Scene,
    truth: &GroundTruth,
    query: &MeshQuery,
) -> Result<Vec<Option<f64>>, StepError> {
    let pose = scene_pose_errors(scene, &truth.scene).map_err(StepError::bad_input)?;
    let n = scene.persons.len().max(1) as f64;
    let mut motion = [0.0; 3];
    for p in &scene.persons {
        for (m, v) in motion.iter_mut().zip(person_row(p, scene.fps)) {
            *m += v / n;
        }
    }
    let interpene = inter_penetration(&scene.persons).map_err(StepError::bad_input)?;
    let dist = |p: glam::Vec3, t: usize| {
        scene.object.poses.get(t).map_or(f32::INFINITY, |pose| {
            query.distance(pose.inverse_transform_point(p))
        })
    };
    let mut counts = Vec::new();
    for (i, person) in scene.persons.iter().enumerate() {
        let predicted = person_contacts(person, &dist).map_err(StepError::bad_input)?;
        let labels = truth.contact.get(i).ok_or_else(|| {
            StepError::bad_input(format!("no ground-truth contact for person {i}"))
        })?;
        let actual: Vec<bool> = labels[0]
            .iter()
            .zip(&labels[1])
            .map(|(l, r)| *l || *r)
            .collect();
        counts.push(
            crate::metrics::contact::contact_scores(&predicted, &actual)
                .map_err(StepError::bad_input)?,
        );
    }
    let c = ContactScores::pooled(&counts);
    Ok([
        pose.mpjpe_cm,
        pose.mpjpe_root_relative_cm,
        pose.root_pe_cm,
        motion[0],
        motion[1],
        motion[2],
        interpene,
        c.precision,
        c.recall,
        c.f1,
    ]
    .into_iter()
    .map(Some)
    .collect())
}

impl Step for Evaluate {
    const NAME: &'static str = "evaluate";
    const VERSION: u32 = 1;
    type Params = EvaluateParams;
    type Output = Table;

    fn slots() -> Vec<Slot> {
        vec![
            Slot::value::<GroundTruth>("truth"),
            Slot::many::<Scene>("methods"),
        ]
    }

    fn run(ctx: &Ctx, _: &EvaluateParams, inputs: &Inputs) -> Result<Table, StepError> {
        let truth = inputs.value::<GroundTruth>("truth")?;
        let query = MeshQuery::new(&truth.scene.mesh).map_err(StepError::bad_input)?;
        let scene_label = super::shared::scene_label(ctx.node);
        let mut rows = vec![Row {
            label: vec![
                ("scene".into(), scene_label.clone()),
                ("method".into(), "ground-truth".into()),
            ],
            values: evaluate_scene(&truth.scene, truth, &query)?,
        }];
        for (node, scene) in inputs.many::<Scene>("methods")? {
            let method = node.split('[').next().unwrap_or(node).to_string();
            rows.push(Row {
                label: vec![
                    ("scene".into(), scene_label.clone()),
                    ("method".into(), method),
                ],
                values: evaluate_scene(scene, truth, &query)?,
            });
        }
        Ok(Table {
            title: "Evaluation".into(),
            columns: COLUMNS.iter().map(|c| c.to_string()).collect(),
            rows,
        })
    }

    fn export(table: &Table, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        table
            .write_all(dir, "evaluation")
            .map_err(StepError::internal)
    }
}
