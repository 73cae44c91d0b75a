//! Mesh writers: OBJ, ascii PLY, binary STL and GLB 2.0. Every writer is atomic and writes
//! `f32` coordinates so that they read back bit for bit (shortest round-trip decimals in the
//! text formats).

use std::fmt::Write as _;
use std::path::Path;

use serde_json::json;

use super::DataError;
use super::fsutil::write_atomic;
use crate::scene::Mesh;

/// Write a Wavefront OBJ: `v x y z` lines then `f a b c` (1-based) lines.
pub fn write_obj(path: &Path, mesh: &Mesh) -> Result<(), DataError> {
    let mut s = String::from("# written by mochi\n");
    for v in &mesh.vertices {
        let _ = writeln!(s, "v {} {} {}", v.x, v.y, v.z);
    }
    for [a, b, c] in &mesh.faces {
        let _ = writeln!(
            s,
            "f {} {} {}",
            u64::from(*a) + 1,
            u64::from(*b) + 1,
            u64::from(*c) + 1
        );
    }
    write_atomic(path, s.as_bytes())
}

/// Write an ascii PLY with `vertex` (`float x, y, z`) and `face` (`list uchar int
/// vertex_indices`) elements.
pub fn write_ply(path: &Path, mesh: &Mesh) -> Result<(), DataError> {
    if let Some(bad) = mesh.faces.iter().flatten().find(|&&i| i > i32::MAX as u32) {
        return Err(DataError::invalid(
            path,
            "faces",
            None,
            format!("vertex index {bad} does not fit a PLY `int`"),
        ));
    }
    let mut s = format!(
        "ply\nformat ascii 1.0\ncomment written by mochi\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\nelement face {}\n\
         property list uchar int vertex_indices\nend_header\n",
        mesh.vertices.len(),
        mesh.faces.len()
    );
    for v in &mesh.vertices {
        let _ = writeln!(s, "{} {} {}", v.x, v.y, v.z);
    }
    for [a, b, c] in &mesh.faces {
        let _ = writeln!(s, "3 {a} {b} {c}");
    }
    write_atomic(path, s.as_bytes())
}

/// Write a binary STL (one facet per triangle, unit normals, zero normal for a degenerate
/// triangle). STL stores no indices: reading it back merges identical vertices.
pub fn write_stl(path: &Path, mesh: &Mesh) -> Result<(), DataError> {
    let n = mesh.vertices.len();
    let count = u32::try_from(mesh.faces.len())
        .map_err(|_| DataError::invalid(path, "faces", None, "more than 2³² triangles"))?;
    let mut out = Vec::with_capacity(84 + 50 * mesh.faces.len());
    let mut header = [0u8; 80];
    let text = b"binary STL written by mochi";
    header[..text.len()].copy_from_slice(text);
    out.extend_from_slice(&header);
    out.extend_from_slice(&count.to_le_bytes());
    for (i, f) in mesh.faces.iter().enumerate() {
        if f.iter().any(|&k| k as usize >= n) {
            return Err(DataError::invalid(
                path,
                "faces",
                None,
                format!("triangle {i} refers to vertex {f:?}, but the mesh has {n} vertices"),
            ));
        }
        let [a, b, c] = f.map(|k| mesh.vertices[k as usize]);
        let normal = (b - a).cross(c - a).normalize_or_zero();
        for v in [normal, a, b, c] {
            for x in v.to_array() {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        out.extend_from_slice(&[0, 0]);
    }
    write_atomic(path, &out)
}

/// Write a binary glTF 2.0 (`.glb`) holding one node with one triangle mesh: `POSITION`
/// (`VEC3` `f32`, with `min`/`max`) and `u32` indices.
pub fn write_glb(path: &Path, mesh: &Mesh) -> Result<(), DataError> {
    let bytes = encode_glb(mesh).map_err(|m| DataError::invalid(path, "mesh", None, m))?;
    write_atomic(path, &bytes)
}

fn encode_glb(mesh: &Mesh) -> Result<Vec<u8>, String> {
    let (lo, hi) = mesh
        .bounds()
        .ok_or("cannot write an empty mesh as glTF (accessors need at least one element)")?;
    if mesh.faces.is_empty() {
        return Err("cannot write a mesh without triangles as glTF".into());
    }
    let n = mesh.vertices.len();
    let mut bin = Vec::with_capacity(12 * n + 12 * mesh.faces.len());
    for v in &mesh.vertices {
        for x in v.to_array() {
            bin.extend_from_slice(&x.to_le_bytes());
        }
    }
    let positions_len = bin.len();
    for (i, f) in mesh.faces.iter().enumerate() {
        if f.iter().any(|&k| k as usize >= n) {
            return Err(format!(
                "triangle {i} refers to vertex {f:?}, but the mesh has {n} vertices"
            ));
        }
        for k in f {
            bin.extend_from_slice(&k.to_le_bytes());
        }
    }
    let indices_len = bin.len() - positions_len;
    let doc = json!({
        "asset": { "version": "2.0", "generator": "mochi" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1, "mode": 4 }] }],
        "buffers": [{ "byteLength": bin.len() }],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": positions_len, "target": 34962 },
            { "buffer": 0, "byteOffset": positions_len, "byteLength": indices_len, "target": 34963 }
        ],
        "accessors": [
            {
                "bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3",
                "min": lo.to_array(), "max": hi.to_array()
            },
            {
                "bufferView": 1, "componentType": 5125, "count": 3 * mesh.faces.len(),
                "type": "SCALAR"
            }
        ]
    });
    super::glb::glb_container(&doc, bin)
}
