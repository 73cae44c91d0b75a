//! `object-mesh`: the object mesh of a scene (object frame), as its own value so that the `sdf`
//! step downstream re-runs only when the mesh itself changes (an unchanged output stops
//! propagation).
//!
//! - Inputs: `scene` — a [`Scene`].
//! - Output: its [`Mesh`].
//! - Params: none ([`NoParams`]).
//! - Key parts: upstream digest, `VERSION`.
//! - Export: none.
//!
//! Versions: 1 — first version.

use super::shared::NoParams;
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::scene::{Mesh, Scene};

/// The `object-mesh` step.
pub struct ObjectMesh;

impl Step for ObjectMesh {
    const NAME: &'static str = "object-mesh";
    const VERSION: u32 = 1;
    type Params = NoParams;
    type Output = Mesh;

    fn slots() -> Vec<Slot> {
        vec![Slot::value::<Scene>("scene")]
    }

    fn run(_: &Ctx, _: &NoParams, inputs: &Inputs) -> Result<Mesh, StepError> {
        Ok(inputs.value::<Scene>("scene")?.mesh.clone())
    }
}
