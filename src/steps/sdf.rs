//! `sdf`: bake an object's signed distance field once per mesh (SPEC §5), so every grasp
//! candidate queries a grid instead of the mesh.
//!
//! - Inputs: exactly one of `mesh` — a file (OBJ, PLY, STL, glTF/GLB, scaled by `mesh-scale`)
//!   — or `object` — a [`Mesh`] value, e.g. from the `object-mesh` step (the scene's object as
//!   the scene uses it: `compose` may turn the file's mesh, so grasping a composed scene needs
//!   this one).
//! - Output: [`SdfGrid`] (8 mm coarse grid + 2 mm bricks within 1 cm of the surface, trilinear
//!   with analytic gradient; see [`crate::geom::sdf`]).
//! - Params: [`SdfStepParams`]: the grid's [`SdfParams`] keys plus `mesh-scale`.
//! - Key parts: the mesh file's digest, params, `VERSION`.
//! - Export: none (the grid is an intermediate).
//!
//! Versions: 1 — first version; 2 — the `object` input; 3 — 16-bit bricks, tighter brick test
//! (twice the bricks fit the size cap: finer bricks on large objects); 4 — meshes that are not
//! watertight get their signs from the hierarchical winding number once per component of nodes
//! on one side ([`crate::geom::sdf_sign`]; watertight meshes are unchanged), 30–300× faster.

use crate::geom::sdf::{SdfGrid, SdfParams};
use crate::graph::step::{ParamError, check_positive};
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::scene::Mesh;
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
    const VERSION: u32 = 4;
    type Params = SdfStepParams;
    type Output = SdfGrid;

    fn slots() -> Vec<Slot> {
        vec![
            Slot::file("mesh").optional(),
            Slot::value::<Mesh>("object").optional(),
        ]
    }

    fn validate(p: &SdfStepParams) -> Result<(), ParamError> {
        check_positive("mesh-scale", p.mesh_scale)
    }

    fn run(_: &Ctx, p: &SdfStepParams, inputs: &Inputs) -> Result<SdfGrid, StepError> {
        let value = inputs.optional::<Mesh>("object")?;
        let mesh = match (inputs.optional_file("mesh"), value) {
            (Some(file), None) => {
                let path = &file.path;
                let mesh =
                    crate::io::mesh::read_mesh(path, p.mesh_scale).map_err(StepError::bad_input)?;
                crate::io::mesh::validate_mesh(path, &mesh).map_err(StepError::bad_input)?;
                mesh
            }
            (None, Some(mesh)) => mesh.clone(),
            _ => {
                return Err(StepError::bad_input(
                    "connect exactly one of `mesh` (a file) and `object` (a mesh value)",
                ));
            }
        };
        SdfGrid::bake(&mesh, &p.grid).map_err(StepError::bad_input)
    }
}
