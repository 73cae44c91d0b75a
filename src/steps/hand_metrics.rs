//! `hand-metrics`: the Stage 1 hand metrics (SPEC §7, paper §5) of any number of grasp results
//! of one scene, as a table.
//!
//! - Inputs: `scene` — the [`Scene`] whose object was grasped; `grasps` — gathers [`Grasps`]
//!   (e.g. the cylinder-bounded grasps and the no-cylinder ablation); `assembled` (optional) —
//!   gathers `assemble` results, measured on their grasps as placed on the refined wrists (one
//!   row each, after the `grasps` rows); `hand` (optional) — the
//!   `hand-model` step's hands the grasps were made with (default: the built-in hand).
//! - Output: a [`Table`], one row per `grasps` input labelled `(scene, method)` by node names;
//!   columns [`COLUMNS`]: contact coverage (%), penetration mean and max (cm), mean E_fc, share
//!   of the hand inside the cylinder (%), wrist drift from the mean input wrist (cm), and the
//!   number of grasps (see [`crate::metrics::hand`]).
//! - Params: `samples` — object surface samples of the penetration metric (2000); `per-grasp`
//!   (false) — also one row per grasp after each pooled row, labelled `grasp = p<person>
//!   <hand> <phase>` (the pooled row's `grasp` is `all`), so that a hand that ends without
//!   contact shows even when the others carry the scene's figure.
//! - Key parts: upstream digests, the built-in hand (embedded), params, `VERSION`.
//! - Export: `hand_metrics.md|csv|json`.
//!
//! Versions: 1 — first version. (The `assembled` input adds rows; existing keys are unchanged.)

use crate::graph::step::{ParamError, check_count};
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::grasp::Grasps;
use crate::metrics::hand::{DEFAULT_SAMPLES, grasps_summary};
use crate::metrics::table::{Row, Table};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The `hand-metrics` step.
pub struct HandMetrics;

/// Parameters of [`HandMetrics`].
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct HandMetricsParams {
    /// Object surface samples for the penetration metric.
    #[serde(default = "default_samples")]
    pub samples: usize,
    /// Also one row per grasp.
    #[serde(default)]
    pub per_grasp: bool,
}

fn default_samples() -> usize {
    DEFAULT_SAMPLES
}

impl Default for HandMetricsParams {
    fn default() -> Self {
        Self {
            samples: DEFAULT_SAMPLES,
            per_grasp: false,
        }
    }
}

/// The columns of the hand table.
pub const COLUMNS: [&str; 7] = [
    "cc_pct",
    "pen_cm",
    "pen_max_cm",
    "e_fc",
    "in_cylinder_pct",
    "drift_cm",
    "grasps",
];

impl Step for HandMetrics {
    const NAME: &'static str = "hand-metrics";
    const VERSION: u32 = 1;
    type Params = HandMetricsParams;
    type Output = Table;

    fn embedded() -> Vec<(&'static str, &'static [u8])> {
        super::shared::builtin_hand_data()
    }

    fn slots() -> Vec<Slot> {
        vec![
            Slot::value::<Scene>("scene"),
            Slot::many::<Grasps>("grasps"),
            Slot::many::<crate::dno::assemble::Assembled>("assembled").optional(),
            Slot::value::<crate::hand::HandModels>("hand").optional(),
        ]
    }

    fn validate(p: &HandMetricsParams) -> Result<(), ParamError> {
        check_count("samples", p.samples, 1..=1_000_000)
    }

    fn run(ctx: &Ctx, p: &HandMetricsParams, inputs: &Inputs) -> Result<Table, StepError> {
        let scene = inputs.value::<Scene>("scene")?;
        let label = super::shared::scene_label(ctx.node);
        let hand = super::shared::hands_or_builtin(inputs)?;
        let mut rows = Vec::new();
        let assembled = inputs.many::<crate::dno::assemble::Assembled>("assembled")?;
        let sources = inputs
            .many::<Grasps>("grasps")?
            .into_iter()
            .chain(assembled.into_iter().map(|(node, a)| (node, &a.grasps)));
        for (node, grasps) in sources {
            let (figures, s) = grasps_summary(grasps, &scene.mesh, &hand, p.samples)
                .map_err(StepError::bad_input)?;
            let method = node.split('[').next().unwrap_or(node).to_string();
            let label = |grasp: Option<String>| {
                let mut l = vec![
                    ("scene".to_string(), label.clone()),
                    ("method".to_string(), method.clone()),
                ];
                l.extend(grasp.map(|g| ("grasp".to_string(), g)));
                l
            };
            let values = |v: [f64; 7]| v.into_iter().map(Some).collect();
            rows.push(Row {
                label: label(p.per_grasp.then(|| "all".to_string())),
                values: values([
                    s.cc_pct,
                    s.pen_cm,
                    s.pen_max_cm,
                    s.e_fc,
                    s.in_cylinder_pct,
                    s.drift_cm,
                    s.grasps as f64,
                ]),
            });
            if !p.per_grasp {
                continue;
            }
            for f in &figures {
                let name = format!("p{} {:?} {}", f.person, f.hand, f.phase).to_lowercase();
                rows.push(Row {
                    label: label(Some(name)),
                    values: values([
                        f.cc_pct,
                        f.pen_mean_cm,
                        f.pen_max_cm,
                        f.e_fc,
                        f.in_cylinder_pct,
                        f.drift_cm,
                        1.0,
                    ]),
                });
            }
        }
        Ok(Table {
            title: "Hand metrics".into(),
            columns: COLUMNS.iter().map(|c| c.to_string()).collect(),
            rows,
        })
    }

    fn export(table: &Table, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        table
            .write_all(dir, "hand_metrics")
            .map_err(StepError::internal)
    }
}
