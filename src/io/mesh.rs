//! Triangle meshes: readers for OBJ, PLY, STL and glTF/GLB, and mesh validation.
//!
//! Every reader returns one [`Mesh`]: `vertices` (`V` positions) and `faces` (`F` triangles of
//! vertex indices); polygons are triangulated as fans, multi-part files are merged. Writers are
//! in [`super::mesh_write`].

use std::path::Path;

use glam::{Mat4, Vec3};

use super::DataError;
use super::fsutil::{extension, lower_first, read_bytes};
use crate::scene::Mesh;

/// Read a mesh, choosing the format by extension (`.obj`, `.ply`, `.stl`, `.gltf`, `.glb`), and
/// multiply its vertices by `scale` (e.g. 0.01 for a mesh modelled in centimetres).
pub fn read_mesh(path: &Path, scale: f32) -> Result<Mesh, DataError> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(DataError::invalid(
            path,
            "mesh-scale",
            None,
            format!("`mesh-scale` must be a positive number, got {scale}"),
        ));
    }
    let ext = extension(path);
    let mut mesh = match ext.as_str() {
        "obj" => read_obj(path)?,
        "ply" => read_ply(path)?,
        "stl" => read_stl(path)?,
        "gltf" | "glb" => read_gltf(path)?,
        _ => {
            return Err(DataError::invalid(
                path,
                "mesh",
                None,
                format!(
                    "unsupported mesh format `.{ext}`; expected `.obj`, `.ply`, `.stl`, \
                     `.gltf` or `.glb`"
                ),
            ));
        }
    };
    if scale != 1.0 {
        for v in &mut mesh.vertices {
            *v *= scale;
        }
    }
    Ok(mesh)
}

fn index_u32(path: &Path, format: &'static str, n: usize) -> Result<u32, DataError> {
    u32::try_from(n).map_err(|_| DataError::parse(path, format, "more than 2³² vertices"))
}

/// OBJ: all objects/groups merged, polygons triangulated; materials are ignored.
fn read_obj(path: &Path) -> Result<Mesh, DataError> {
    let bytes = read_bytes(path)?;
    // `LoadOptions` has fields behind optional tobj features: keep the struct update.
    #[allow(clippy::needless_update)]
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let (models, _materials) = tobj::load_obj_buf(&mut bytes.as_slice(), &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| DataError::parse(path, "OBJ", lower_first(&e.to_string())))?;
    let mut mesh = Mesh {
        vertices: Vec::new(),
        faces: Vec::new(),
    };
    for model in models {
        let base = index_u32(path, "OBJ", mesh.vertices.len())?;
        let m = model.mesh;
        mesh.vertices.extend(
            m.positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        for tri in m.indices.chunks_exact(3) {
            let f = [tri[0], tri[1], tri[2]].map(|i| i.checked_add(base));
            match f {
                [Some(a), Some(b), Some(c)] => mesh.faces.push([a, b, c]),
                _ => return Err(DataError::parse(path, "OBJ", "vertex index overflow")),
            }
        }
    }
    Ok(mesh)
}

fn ply_scalar(p: &ply_rs::ply::Property) -> Option<f64> {
    use ply_rs::ply::Property as P;
    Some(match *p {
        P::Char(v) => f64::from(v),
        P::UChar(v) => f64::from(v),
        P::Short(v) => f64::from(v),
        P::UShort(v) => f64::from(v),
        P::Int(v) => f64::from(v),
        P::UInt(v) => f64::from(v),
        P::Float(v) => f64::from(v),
        P::Double(v) => v,
        _ => return None,
    })
}

fn ply_index_list(p: &ply_rs::ply::Property) -> Option<Vec<i64>> {
    use ply_rs::ply::Property as P;
    Some(match p {
        P::ListChar(v) => v.iter().map(|&x| i64::from(x)).collect(),
        P::ListUChar(v) => v.iter().map(|&x| i64::from(x)).collect(),
        P::ListShort(v) => v.iter().map(|&x| i64::from(x)).collect(),
        P::ListUShort(v) => v.iter().map(|&x| i64::from(x)).collect(),
        P::ListInt(v) => v.iter().map(|&x| i64::from(x)).collect(),
        P::ListUInt(v) => v.iter().map(|&x| i64::from(x)).collect(),
        _ => return None,
    })
}

/// PLY (ascii, binary little/big endian): `vertex` x/y/z and `face`
/// `vertex_indices`/`vertex_index` lists, polygons triangulated as fans.
fn read_ply(path: &Path) -> Result<Mesh, DataError> {
    let bytes = read_bytes(path)?;
    let parser = ply_rs::parser::Parser::<ply_rs::ply::DefaultElement>::new();
    let ply = parser
        .read_ply(&mut bytes.as_slice())
        .map_err(|e| DataError::parse(path, "PLY", lower_first(&e.to_string())))?;
    let no_vertices = || DataError::invalid(path, "vertex", None, "no `vertex` element");
    let vertices = ply.payload.get("vertex").ok_or_else(no_vertices)?;
    let mut mesh = Mesh {
        vertices: Vec::with_capacity(vertices.len()),
        faces: Vec::new(),
    };
    for (i, v) in vertices.iter().enumerate() {
        let mut xyz = [0.0f32; 3];
        for (c, axis) in xyz.iter_mut().zip(["x", "y", "z"]) {
            *c = v.get(axis).and_then(ply_scalar).ok_or_else(|| {
                DataError::invalid(
                    path,
                    format!("vertex.{axis}"),
                    None,
                    format!("vertex {i} has no numeric property `{axis}`"),
                )
            })? as f32;
        }
        mesh.vertices.push(Vec3::from_array(xyz));
    }
    let faces = ply
        .payload
        .get("face")
        .map(Vec::as_slice)
        .unwrap_or_default();
    for (i, f) in faces.iter().enumerate() {
        let list = f
            .get("vertex_indices")
            .or_else(|| f.get("vertex_index"))
            .and_then(ply_index_list)
            .ok_or_else(|| {
                DataError::invalid(
                    path,
                    "face.vertex_indices",
                    None,
                    format!("face {i} has no integer list `vertex_indices` or `vertex_index`"),
                )
            })?;
        let list: Vec<u32> = list
            .iter()
            .map(|&x| u32::try_from(x))
            .collect::<Result<_, _>>()
            .map_err(|_| {
                DataError::invalid(
                    path,
                    "face.vertex_indices",
                    None,
                    format!("face {i} has a negative or too large vertex index"),
                )
            })?;
        if list.len() < 3 {
            return Err(DataError::invalid(
                path,
                "face.vertex_indices",
                None,
                format!(
                    "face {i} has {} vertices; a face needs at least 3",
                    list.len()
                ),
            ));
        }
        for k in 1..list.len() - 1 {
            mesh.faces.push([list[0], list[k], list[k + 1]]);
        }
    }
    Ok(mesh)
}

/// STL, ascii or binary; identical vertices are merged.
fn read_stl(path: &Path) -> Result<Mesh, DataError> {
    let bytes = read_bytes(path)?;
    let indexed = stl_io::read_stl(&mut std::io::Cursor::new(bytes))
        .map_err(|e| DataError::parse(path, "STL", lower_first(&e.to_string())))?;
    let vertices = indexed
        .vertices
        .iter()
        .map(|v| Vec3::from_array(v.0))
        .collect();
    let mut faces = Vec::with_capacity(indexed.faces.len());
    for f in &indexed.faces {
        let [a, b, c] = f.vertices;
        faces.push([
            index_u32(path, "STL", a)?,
            index_u32(path, "STL", b)?,
            index_u32(path, "STL", c)?,
        ]);
    }
    Ok(Mesh { vertices, faces })
}

/// glTF 2.0 (`.gltf` with external or embedded buffers, or `.glb`): every triangle primitive
/// (`TRIANGLES`, `TRIANGLE_STRIP`, `TRIANGLE_FAN`) of every node of the default scene (or the
/// first scene), with the node transforms applied; points and lines are skipped.
fn read_gltf(path: &Path) -> Result<Mesh, DataError> {
    const FORMAT: &str = "glTF";
    let bytes = read_bytes(path)?;
    let gltf = gltf::Gltf::from_slice(&bytes)
        .map_err(|e| DataError::parse(path, FORMAT, lower_first(&e.to_string())))?;
    let gltf::Gltf { document, blob } = gltf;
    let buffers = gltf::import_buffers(&document, path.parent(), blob)
        .map_err(|e| DataError::parse(path, FORMAT, lower_first(&e.to_string())))?;
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next())
        .ok_or_else(|| DataError::invalid(path, "scenes", None, "the file has no scene"))?;
    let mut mesh = Mesh {
        vertices: Vec::new(),
        faces: Vec::new(),
    };
    let mut stack: Vec<(gltf::Node, Mat4, usize)> =
        scene.nodes().map(|n| (n, Mat4::IDENTITY, 0)).collect();
    let mut visits = 0usize;
    while let Some((node, parent, depth)) = stack.pop() {
        visits += 1;
        if depth > 256 || visits > 1_000_000 {
            return Err(DataError::invalid(
                path,
                "nodes",
                None,
                "the node hierarchy is cyclic or too deep",
            ));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(m) = node.mesh() {
            for (pi, prim) in m.primitives().enumerate() {
                let field = format!("meshes[{}].primitives[{pi}]", m.index());
                append_primitive(path, &field, &prim, &buffers, world, &mut mesh)?;
            }
        }
        stack.extend(node.children().map(|c| (c, world, depth + 1)));
    }
    Ok(mesh)
}

fn append_primitive(
    path: &Path,
    field: &str,
    prim: &gltf::Primitive,
    buffers: &[gltf::buffer::Data],
    world: Mat4,
    mesh: &mut Mesh,
) -> Result<(), DataError> {
    use gltf::mesh::Mode;
    let mode = prim.mode();
    if !matches!(
        mode,
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        return Ok(());
    }
    let reader = prim.reader(|b| buffers.get(b.index()).map(|d| d.0.as_slice()));
    let positions: Vec<Vec3> = reader
        .read_positions()
        .ok_or_else(|| DataError::invalid(path, field, None, "the primitive has no `POSITION`"))?
        .map(|p| world.transform_point3(Vec3::from_array(p)))
        .collect();
    let indices: Vec<u32> = match reader.read_indices() {
        Some(i) => i.into_u32().collect(),
        None => (0..index_u32(path, "glTF", positions.len())?).collect(),
    };
    if let Some(&bad) = indices.iter().find(|&&i| i as usize >= positions.len()) {
        return Err(DataError::invalid(
            path,
            field,
            None,
            format!(
                "index {bad} is out of range for {} positions",
                positions.len()
            ),
        ));
    }
    let tris: Vec<[u32; 3]> = match mode {
        Mode::TriangleStrip => (0..indices.len().saturating_sub(2))
            .map(|k| {
                let (a, b, c) = (indices[k], indices[k + 1], indices[k + 2]);
                if k % 2 == 0 { [a, b, c] } else { [b, a, c] }
            })
            .collect(),
        Mode::TriangleFan => (1..indices.len().saturating_sub(1))
            .map(|k| [indices[0], indices[k], indices[k + 1]])
            .collect(),
        _ => indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect(),
    };
    let mirrored = world.determinant() < 0.0;
    let base = index_u32(path, "glTF", mesh.vertices.len())?;
    mesh.vertices.extend(positions);
    for [a, b, c] in tris {
        let t = if mirrored { [a, c, b] } else { [a, b, c] };
        mesh.faces.push(t.map(|i| i + base));
    }
    Ok(())
}

/// Check a mesh read from `path` (already scaled): vertices present and finite, indices in range,
/// at least one triangle of non-zero area, and a bounding-box diagonal within 1 cm – 20 m.
pub fn validate_mesh(path: &Path, mesh: &Mesh) -> Result<(), DataError> {
    let invalid = |field: &str, message: String| DataError::invalid(path, field, None, message);
    if mesh.vertices.is_empty() || mesh.faces.is_empty() {
        return Err(invalid(
            "faces",
            format!(
                "the mesh is empty ({} vertices, {} triangles); the object needs a surface",
                mesh.vertices.len(),
                mesh.faces.len()
            ),
        ));
    }
    if let Some((i, v)) = mesh
        .vertices
        .iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite())
    {
        return Err(invalid(
            "vertices",
            format!("vertex {i} is not finite ({v})"),
        ));
    }
    let n = mesh.vertices.len();
    if let Some((i, f)) = mesh
        .faces
        .iter()
        .enumerate()
        .find(|(_, f)| f.iter().any(|&k| k as usize >= n))
    {
        return Err(invalid(
            "faces",
            format!("triangle {i} refers to vertex {f:?}, but the mesh has {n} vertices"),
        ));
    }
    let degenerate = mesh
        .faces
        .iter()
        .filter(|f| {
            let [a, b, c] = f.map(|k| mesh.vertices[k as usize]);
            (b - a).cross(c - a).length_squared() == 0.0
        })
        .count();
    if degenerate == mesh.faces.len() {
        return Err(invalid(
            "faces",
            format!("all {degenerate} triangles have zero area"),
        ));
    }
    if let Some((lo, hi)) = mesh.bounds() {
        let diagonal = (hi - lo).length();
        if !(0.01..=20.0).contains(&diagonal) {
            return Err(invalid(
                "vertices",
                format!(
                    "the bounding box diagonal is {diagonal} m, outside 0.01–20 m; the mesh is \
                     probably in other units: set `mesh-scale` (0.01 for centimetres, 0.001 for \
                     millimetres)"
                ),
            ));
        }
    }
    Ok(())
}
