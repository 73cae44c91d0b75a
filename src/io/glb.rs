//! The building blocks of a binary glTF 2.0 (`.glb`) file: the binary chunk with its buffer views
//! and accessors, unit shapes (cylinder, sphere), sRGB → linear colours, and the GLB container.
//! Shared by the animated scene export ([`super::glb_scene`]) and the mesh writer
//! ([`super::mesh_write`]).

use serde_json::{Value, json};

/// The binary chunk being built, with its buffer views and accessors.
#[derive(Default)]
pub(super) struct Bin {
    pub(super) data: Vec<u8>,
    pub(super) views: Vec<Value>,
    pub(super) accessors: Vec<Value>,
}

pub(super) const FLOAT: u32 = 5126;
pub(super) const UNSIGNED_INT: u32 = 5125;
pub(super) const ARRAY_BUFFER: u32 = 34962;
pub(super) const ELEMENT_ARRAY_BUFFER: u32 = 34963;

impl Bin {
    /// Append a buffer view of `bytes` (4-byte aligned) and return its index.
    pub(super) fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.data.len().is_multiple_of(4) {
            self.data.push(0);
        }
        let mut v = json!({
            "buffer": 0, "byteOffset": self.data.len(), "byteLength": bytes.len()
        });
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.data.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }

    /// Append a float accessor of `N`-component elements (`ty` = `SCALAR`, `VEC3`, `VEC4`),
    /// with `min`/`max` when `bounds` is set, and return its index.
    pub(super) fn floats<const N: usize>(
        &mut self,
        items: &[[f32; N]],
        ty: &str,
        target: Option<u32>,
        bounds: bool,
    ) -> usize {
        let mut bytes = Vec::with_capacity(4 * N * items.len());
        for x in items.iter().flatten() {
            bytes.extend_from_slice(&x.to_le_bytes());
        }
        let view = self.view(&bytes, target);
        let mut a = json!({
            "bufferView": view, "componentType": FLOAT, "count": items.len(), "type": ty
        });
        if bounds && let Some(first) = items.first() {
            let (lo, hi) = items.iter().fold((*first, *first), |(mut lo, mut hi), v| {
                for k in 0..N {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
                (lo, hi)
            });
            a["min"] = json!(lo.to_vec());
            a["max"] = json!(hi.to_vec());
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    /// Append a `u32` index accessor and return its index.
    pub(super) fn indices(&mut self, items: &[u32]) -> usize {
        let mut bytes = Vec::with_capacity(4 * items.len());
        for x in items {
            bytes.extend_from_slice(&x.to_le_bytes());
        }
        let view = self.view(&bytes, Some(ELEMENT_ARRAY_BUFFER));
        self.accessors.push(json!({
            "bufferView": view, "componentType": UNSIGNED_INT, "count": items.len(),
            "type": "SCALAR"
        }));
        self.accessors.len() - 1
    }
}

/// A triangle mesh with normals, for the built-in shapes.
pub(super) struct Shape {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    indices: Vec<u32>,
}

/// An open cylinder of radius 1 along `+y` from 0 to 1 (the joint spheres cover its ends).
pub(super) fn cylinder(sides: u32) -> Shape {
    let mut s = Shape {
        positions: Vec::new(),
        normals: Vec::new(),
        indices: Vec::new(),
    };
    for i in 0..sides {
        let a = std::f32::consts::TAU * i as f32 / sides as f32;
        let (sin, cos) = a.sin_cos();
        for y in [0.0, 1.0] {
            s.positions.push([cos, y, sin]);
            s.normals.push([cos, 0.0, sin]);
        }
    }
    for i in 0..sides {
        let j = (i + 1) % sides;
        let (a0, a1, b0, b1) = (2 * i, 2 * i + 1, 2 * j, 2 * j + 1);
        // Counter-clockwise seen from outside.
        s.indices.extend_from_slice(&[a0, a1, b1, a0, b1, b0]);
    }
    s
}

/// A UV sphere of radius 1.
pub(super) fn sphere(rings: u32, segments: u32) -> Shape {
    let mut s = Shape {
        positions: Vec::new(),
        normals: Vec::new(),
        indices: Vec::new(),
    };
    for r in 0..=rings {
        let phi = std::f32::consts::PI * r as f32 / rings as f32;
        let (sp, cp) = phi.sin_cos();
        for k in 0..=segments {
            let th = std::f32::consts::TAU * k as f32 / segments as f32;
            let (st, ct) = th.sin_cos();
            let p = [sp * ct, cp, sp * st];
            s.positions.push(p);
            s.normals.push(p);
        }
    }
    let row = segments + 1;
    for r in 0..rings {
        for k in 0..segments {
            let a = r * row + k;
            let b = a + row;
            s.indices.extend_from_slice(&[a, a + 1, b, a + 1, b + 1, b]);
        }
    }
    s
}

/// Add a shape's accessors and return the `attributes`/`indices` of its primitive.
pub(super) fn add_shape(bin: &mut Bin, shape: &Shape) -> (Value, usize) {
    let pos = bin.floats(&shape.positions, "VEC3", Some(ARRAY_BUFFER), true);
    let nrm = bin.floats(&shape.normals, "VEC3", Some(ARRAY_BUFFER), false);
    let idx = bin.indices(&shape.indices);
    (json!({ "POSITION": pos, "NORMAL": nrm }), idx)
}

/// sRGB (0–255) to a linear glTF `baseColorFactor`.
pub(super) fn linear_rgba(c: [u8; 3], scale: f32) -> [f32; 4] {
    let lin = |v: u8| {
        let v = v as f32 / 255.0 * scale;
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    };
    [lin(c[0]), lin(c[1]), lin(c[2]), 1.0]
}

/// Frame a glTF JSON document and its binary buffer as a GLB 2.0 file (header, `JSON` chunk
/// padded with spaces, `BIN` chunk padded with zeros).
pub(crate) fn glb_container(doc: &Value, mut bin: Vec<u8>) -> Result<Vec<u8>, String> {
    let mut json = serde_json::to_vec(doc).map_err(|e| e.to_string())?;
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let total = u32::try_from(total).map_err(|_| "the scene is too large for a GLB (4 GiB)")?;
    let mut out = Vec::with_capacity(total as usize);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total.to_le_bytes());
    for (chunk, kind) in [(&json, b"JSON"), (&bin, b"BIN\0")] {
        // Both lengths are below `total`, which fits u32.
        out.extend_from_slice(&(chunk.len() as u32).to_le_bytes());
        out.extend_from_slice(kind);
        out.extend_from_slice(chunk);
    }
    Ok(out)
}
