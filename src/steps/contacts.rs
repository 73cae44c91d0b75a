//! `contacts`: per-hand contact labels and pre/contact/post phases (SPEC §5, paper §3.2).
//!
//! - Inputs: `scene` — a [`Scene`].
//! - Output: [`ContactPhases`] (moving segments, their interaction kind, and per person and
//!   hand the phases).
//! - Params: [`ContactParams`] (8 cm, 0.2 s window, 3 cm/s and 5°/s moving thresholds, 1 s
//!   pre/post phases, scenario `auto`).
//! - Key parts: upstream digest, params, `VERSION`.
//! - Export: `contacts.json` (the phases as frame ranges).
//!
//! Versions: 1 — first version.

use crate::geom::mesh_query::MeshQuery;
use crate::graph::step::ParamError;
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::motion::contact::{ContactParams, contact_phases};
use crate::scene::Scene;
use crate::scene::phases::ContactPhases;
use std::path::{Path, PathBuf};

/// The `contacts` step.
pub struct Contacts;

impl Step for Contacts {
    const NAME: &'static str = "contacts";
    const VERSION: u32 = 1;
    type Params = ContactParams;
    type Output = ContactPhases;

    fn slots() -> Vec<Slot> {
        vec![Slot::value::<Scene>("scene")]
    }

    fn validate(p: &ContactParams) -> Result<(), ParamError> {
        p.check()
    }

    fn run(_: &Ctx, p: &ContactParams, inputs: &Inputs) -> Result<ContactPhases, StepError> {
        let scene = inputs.value::<Scene>("scene")?;
        let query = MeshQuery::new(&scene.mesh).map_err(StepError::bad_input)?;
        Ok(contact_phases(
            &scene.persons,
            &scene.object,
            &query,
            scene.fps,
            p,
        ))
    }

    fn export(phases: &ContactPhases, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        let json = serde_json::to_string_pretty(phases).map_err(StepError::internal)?;
        let path = dir.join("contacts.json");
        crate::io::fsutil::write_atomic(&path, format!("{json}\n").as_bytes())
            .map_err(StepError::internal)?;
        Ok(vec![path])
    }
}
