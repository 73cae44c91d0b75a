//! `sdf`: bake an object's signed distance field once per mesh (SPEC §5), so every grasp
//! candidate queries a grid instead of the mesh.
//!
//! - Inputs: `mesh` — a file (OBJ, PLY, STL, glTF/GLB).
//! - Output: [`SdfGrid`] (8 mm coarse grid + 2 mm bricks within 1 cm of the surface, trilinear
//!   with analytic gradient; see [`crate::geom::sdf`]).
//! - Params: [`SdfStepParams`]: the grid's [`SdfParams`] keys plus `mesh-scale`.
//! - Key parts: the mesh file's digest, params, `VERSION`.
//! - Export: none (the grid is an intermediate).
//!
//! Versions: 1 — first version.

use crate::geom::sdf::{SdfGrid, SdfParams};
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use serde::{Deserialize, Serialize};

/// The `sdf` step.
pub struct Sdf;

/// Parameters of [`Sdf`].
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct SdfStepParams {
    /// The grid parameters.
    #[serde(default)]
    pub grid: SdfParams,
    /// Scale applied to the mesh file.
    #[serde(default = "one")]
    pub mesh_scale: f32,
}

fn one() -> f32 {
    1.0
}

impl Step for Sdf {
    const NAME: &'static str = "sdf";
    const VERSION: u32 = 1;
    type Params = SdfStepParams;
    type Output = SdfGrid;

    fn slots() -> Vec<Slot> {
        vec![Slot::file("mesh")]
    }

    fn validate(p: &SdfStepParams) -> Result<(), (String, String)> {
        if !(p.mesh_scale.is_finite() && p.mesh_scale > 0.0) {
            return Err(("mesh-scale".into(), "must be positive".into()));
        }
        Ok(())
    }

    fn run(_: &Ctx, p: &SdfStepParams, inputs: &Inputs) -> Result<SdfGrid, StepError> {
        let path = &inputs.file("mesh")?.path;
        let mesh = crate::io::mesh::read_mesh(path, p.mesh_scale).map_err(StepError::bad_input)?;
        crate::io::mesh::validate_mesh(path, &mesh).map_err(StepError::bad_input)?;
        SdfGrid::bake(&mesh, &p.grid).map_err(StepError::bad_input)
    }
}
