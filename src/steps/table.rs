//! `table`: concatenates the rows of many tables with the same columns (e.g. the `evaluate`
//! tables of a sweep).
//!
//! - Inputs: `tables` — gathers [`Table`]s.
//! - Output: one [`Table`].
//! - Params: [`TableParams`]: `title`.
//! - Key parts: upstream digests, params, `VERSION`.
//! - Export: `table.md|csv|json`.
//!
//! Versions: 1 — first version.

use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::metrics::table::Table;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The `table` step.
pub struct TableStep;

/// Parameters of [`TableStep`].
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableParams {
    /// The title of the merged table.
    pub title: String,
}

impl Step for TableStep {
    const NAME: &'static str = "table";
    const VERSION: u32 = 1;
    type Params = TableParams;
    type Output = Table;

    fn slots() -> Vec<Slot> {
        vec![Slot::many::<Table>("tables")]
    }

    fn run(_: &Ctx, p: &TableParams, inputs: &Inputs) -> Result<Table, StepError> {
        let tables = inputs.many::<Table>("tables")?;
        let columns = tables
            .first()
            .map(|(_, t)| t.columns.clone())
            .unwrap_or_default();
        let mut rows = Vec::new();
        for (node, t) in tables {
            if t.columns != columns {
                return Err(StepError::bad_input(format!(
                    "table `{node}` has other columns than the first one"
                )));
            }
            rows.extend(t.rows.iter().cloned());
        }
        Ok(Table {
            title: p.title.clone(),
            columns,
            rows,
        })
    }

    fn export(table: &Table, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        table.write_all(dir, "table").map_err(StepError::internal)
    }
}
