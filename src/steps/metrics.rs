//! `metrics`: the evaluation table (SPEC §7) over any number of scenes.
//!
//! - Inputs: `scenes` — gathers every [`Scene`] of the steps it names (one row group each,
//!   labelled by node name).
//! - Output: a [`Table`] with one row per scene and person, a per-scene mean row and an object
//!   row (jitter of the object translation); columns
//!   Jitter (m/s³), FS (mm, OMOMO), skating ratio (%).
//! - Params: `title`.
//! - Key parts: upstream scene digests (in plan order), params, `VERSION`.
//! - Export: `metrics.md`, `metrics.csv`, `metrics.json` (byte-stable).
//!
//! Versions: 1 — Jitter, FS, skating ratio; 2 — adds the object row.

use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::metrics::motion::{jitter, person_row};
use crate::metrics::table::{Row, Table};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The `metrics` step.
pub struct Metrics;

/// Parameters of [`Metrics`].
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct MetricsParams {
    /// The table title.
    #[serde(default = "default_title")]
    pub title: String,
}

fn default_title() -> String {
    "Motion quality".into()
}

/// The column names of the table.
pub const COLUMNS: [&str; 3] = ["jitter_m_s3", "foot_skate_mm", "skating_ratio_pct"];

impl Step for Metrics {
    const NAME: &'static str = "metrics";
    const VERSION: u32 = 2;
    type Params = MetricsParams;
    type Output = Table;

    fn slots() -> Vec<Slot> {
        vec![Slot::many::<Scene>("scenes")]
    }

    fn run(_: &Ctx, p: &MetricsParams, inputs: &Inputs) -> Result<Table, StepError> {
        let mut rows = Vec::new();
        for (node, scene) in inputs.many::<Scene>("scenes")? {
            let per: Vec<[f64; 3]> = scene
                .persons
                .iter()
                .map(|person| person_row(person, scene.fps))
                .collect();
            for (person, vals) in scene.persons.iter().zip(&per) {
                rows.push(Row {
                    label: vec![
                        ("scene".into(), node.to_string()),
                        ("person".into(), person.name.clone()),
                    ],
                    values: vals.iter().map(|v| Some(*v)).collect(),
                });
            }
            // The object's translation as a one-joint track: jitter only (foot metrics are NaN).
            let object = crate::scene::Person {
                name: "object".into(),
                num_joints: 1,
                joints: scene.object.poses.iter().map(|p| p.translation).collect(),
                rotations: None,
            };
            let n = per.len().max(1) as f64;
            rows.push(Row {
                label: vec![
                    ("scene".into(), node.to_string()),
                    ("person".into(), "mean".into()),
                ],
                values: (0..COLUMNS.len())
                    .map(|c| Some(per.iter().map(|r| r[c]).sum::<f64>() / n))
                    .collect(),
            });
            rows.push(Row {
                label: vec![
                    ("scene".into(), node.to_string()),
                    ("person".into(), "object".into()),
                ],
                values: vec![Some(jitter(&object, scene.fps)), None, None],
            });
        }
        Ok(Table {
            title: p.title.clone(),
            columns: COLUMNS.iter().map(|c| c.to_string()).collect(),
            rows,
        })
    }

    fn export(table: &Table, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        table.write_all(dir, "metrics").map_err(StepError::internal)
    }
}
