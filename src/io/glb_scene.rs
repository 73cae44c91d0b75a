//! Animated scene export: a binary glTF 2.0 (`.glb`) that plays a whole [`Scene`] in Blender or
//! a browser viewer.
//!
//! Layout of the file:
//! - one root node per person (`<name>`), no transform, whose children are
//!   - one node per bone of [`crate::scene::bones`] (`<name>/<parent>-<child>`: the body's
//!     kinematic chains, and the finger bones for 52-joint persons), holding a unit
//!     cylinder (radius 1, from `y = 0` to `y = 1`) animated with translation, rotation and scale
//!     so that it spans its two joints every frame,
//!   - one node per joint (`<name>/<joint>`, 22 or 52), a sphere animated with translation,
//!   - with [`GlbSceneOptions::contacts`], one red sphere per wrist (`<name>/contact_left`,
//!     `<name>/contact_right`) whose scale is stepped to 0 in frames without contact;
//! - one `object` node with the object mesh, animated with the object poses.
//!
//! All keyframes are at `t / fps`; translation, rotation and bone scale are `LINEAR`, the contact
//! markers' scale is `STEP` (on/off). Each person has its own base colour.

use std::path::Path;

use glam::{Quat, Vec3};
use serde_json::{Value, json};

use super::DataError;
use super::fsutil::write_atomic;
use super::glb::{ARRAY_BUFFER, Bin, add_shape, cylinder, glb_container, linear_rgba, sphere};
use crate::display::{CONTACT_COLOR_SRGB, contact_wrists, person_color};
use crate::scene::{NUM_BODY_JOINTS, NUM_HAND_LAYOUT_JOINTS, Scene, WRISTS, bones, joint_name};

/// Options of [`write_scene_glb`].
#[derive(Clone, Copy, Debug)]
pub struct GlbSceneOptions<'a> {
    /// Per person (scene order), per frame: whether the person is in contact with the object.
    /// A red sphere is shown at the wrist(s) nearest the object in those frames (see
    /// [`contact_wrists`]). Missing persons or frames count as "no contact".
    pub contacts: Option<&'a [Vec<bool>]>,
    /// Radius of the bone cylinders, metres.
    pub bone_radius: f32,
    /// Radius of the joint spheres, metres.
    pub joint_radius: f32,
    /// Radius of the contact spheres, metres.
    pub contact_radius: f32,
}

impl Default for GlbSceneOptions<'_> {
    fn default() -> Self {
        GlbSceneOptions {
            contacts: None,
            bone_radius: 0.018,
            joint_radius: 0.028,
            contact_radius: 0.05,
        }
    }
}

/// Write `scene` as an animated binary glTF 2.0 (see the module documentation).
///
/// Fails on a scene that cannot be animated: no frames, a non-positive `fps`, a person whose
/// frame count differs from the object's or with fewer than 22 joints, non-finite positions or
/// poses, or mesh triangles that index missing vertices.
pub fn write_scene_glb(
    path: &Path,
    scene: &Scene,
    opts: &GlbSceneOptions<'_>,
) -> Result<(), DataError> {
    let bytes = encode_scene_glb(scene, opts)
        .map_err(|e| DataError::invalid(path, e.field, e.frame, e.message))?;
    write_atomic(path, &bytes)
}

/// Why a scene could not be encoded.
#[derive(Debug)]
pub(crate) struct EncodeError {
    field: String,
    frame: Option<usize>,
    message: String,
}

fn bad(field: impl Into<String>, frame: Option<usize>, message: impl Into<String>) -> EncodeError {
    EncodeError {
        field: field.into(),
        frame,
        message: message.into(),
    }
}

/// One animation channel in the making.
struct Channel {
    node: usize,
    path: &'static str,
    output: usize,
    step: bool,
}

/// Make `q` the representative of its rotation nearest `prev` (no sign flips between keys).
fn continuous(q: Quat, prev: Option<Quat>) -> Quat {
    let q = q.normalize();
    match prev {
        Some(p) if p.dot(q) < 0.0 => -q,
        _ => q,
    }
}

fn check_scene(scene: &Scene) -> Result<usize, EncodeError> {
    let frames = scene.frames();
    if frames == 0 {
        return Err(bad(
            "object.poses",
            None,
            "the scene has no frames to animate",
        ));
    }
    if !(scene.fps.is_finite() && scene.fps > 0.0) {
        return Err(bad(
            "fps",
            None,
            format!("`fps` must be a positive number, got {}", scene.fps),
        ));
    }
    for (t, pose) in scene.object.poses.iter().enumerate() {
        if !(pose.rotation.is_finite() && pose.translation.is_finite())
            || pose.rotation.length_squared() < 1e-12
        {
            return Err(bad(
                "object.poses",
                Some(t),
                "the pose is not finite or its rotation is zero",
            ));
        }
    }
    for (i, p) in scene.persons.iter().enumerate() {
        let field = || format!("person[{i}] `{}`", p.name);
        if p.num_joints < NUM_BODY_JOINTS {
            return Err(bad(
                field(),
                None,
                format!(
                    "the person has {} joints per frame, at least {NUM_BODY_JOINTS} are needed",
                    p.num_joints
                ),
            ));
        }
        if p.joints.len() != frames * p.num_joints {
            return Err(bad(
                field(),
                None,
                format!(
                    "the person has {} joint positions, {frames} frames × {} joints were expected",
                    p.joints.len(),
                    p.num_joints
                ),
            ));
        }
        if let Some(k) = p.joints.iter().position(|v| !v.is_finite()) {
            return Err(bad(
                field(),
                Some(k / p.num_joints),
                format!("joint {} is not finite", k % p.num_joints),
            ));
        }
    }
    let n = scene.mesh.vertices.len();
    if let Some(v) = scene.mesh.vertices.iter().position(|v| !v.is_finite()) {
        return Err(bad("mesh", None, format!("vertex {v} is not finite")));
    }
    for (i, f) in scene.mesh.faces.iter().enumerate() {
        if f.iter().any(|&k| k as usize >= n) {
            return Err(bad(
                "mesh",
                None,
                format!("triangle {i} refers to vertex {f:?}, but the mesh has {n} vertices"),
            ));
        }
    }
    Ok(frames)
}

/// Encode `scene` as GLB bytes (see [`write_scene_glb`]).
pub(crate) fn encode_scene_glb(
    scene: &Scene,
    opts: &GlbSceneOptions<'_>,
) -> Result<Vec<u8>, EncodeError> {
    let frames = check_scene(scene)?;
    let radius = |r: f32, name: &str| {
        if r.is_finite() && r > 0.0 {
            Ok(r)
        } else {
            Err(bad(
                format!("options.{name}"),
                None,
                format!("must be a positive number, got {r}"),
            ))
        }
    };
    let bone_r = radius(opts.bone_radius, "bone_radius")?;
    let joint_r = radius(opts.joint_radius, "joint_radius")?;
    let contact_r = radius(opts.contact_radius, "contact_radius")?;

    let mut bin = Bin::default();
    let times: Vec<[f32; 1]> = (0..frames)
        .map(|t| [(t as f64 / scene.fps) as f32])
        .collect();
    let time_acc = bin.floats(&times, "SCALAR", None, true);

    // Materials: per person a bone colour and a darker joint colour, then contact and object.
    let mut materials = Vec::new();
    for i in 0..scene.persons.len() {
        let c = person_color(i);
        for (suffix, scale) in [("bones", 1.0), ("joints", 0.7)] {
            materials.push(json!({
                "name": format!("{}_{suffix}", scene.persons[i].name),
                "pbrMetallicRoughness": {
                    "baseColorFactor": linear_rgba(c, scale),
                    "metallicFactor": 0.0, "roughnessFactor": 0.6
                }
            }));
        }
    }
    let contact_mat = materials.len();
    let red = linear_rgba(CONTACT_COLOR_SRGB, 1.0);
    materials.push(json!({
        "name": "contact",
        "pbrMetallicRoughness": {
            "baseColorFactor": red, "metallicFactor": 0.0, "roughnessFactor": 0.5
        },
        "emissiveFactor": [red[0] * 0.5, red[1] * 0.5, red[2] * 0.5]
    }));
    let object_mat = materials.len();
    materials.push(json!({
        "name": "object",
        "pbrMetallicRoughness": {
            "baseColorFactor": [0.45, 0.45, 0.45, 1.0], "metallicFactor": 0.0,
            "roughnessFactor": 0.8
        },
        "doubleSided": true
    }));

    // Meshes: per person a bone cylinder and a joint sphere; one contact sphere; the object.
    let (cyl_attr, cyl_idx) = add_shape(&mut bin, &cylinder(10));
    let (sph_attr, sph_idx) = add_shape(&mut bin, &sphere(6, 10));
    let mut meshes = Vec::new();
    let prim = |attr: &Value, idx: usize, mat: usize| json!({ "attributes": attr, "indices": idx, "material": mat, "mode": 4 });
    for (i, p) in scene.persons.iter().enumerate() {
        meshes.push(json!({
            "name": format!("{}_bone", p.name),
            "primitives": [prim(&cyl_attr, cyl_idx, 2 * i)]
        }));
        meshes.push(json!({
            "name": format!("{}_joint", p.name),
            "primitives": [prim(&sph_attr, sph_idx, 2 * i + 1)]
        }));
    }
    let contact_mesh = meshes.len();
    meshes.push(json!({
        "name": "contact", "primitives": [prim(&sph_attr, sph_idx, contact_mat)]
    }));
    let object_mesh = if scene.mesh.vertices.is_empty() || scene.mesh.faces.is_empty() {
        None
    } else {
        let pos: Vec<[f32; 3]> = scene.mesh.vertices.iter().map(|v| v.to_array()).collect();
        let pos = bin.floats(&pos, "VEC3", Some(ARRAY_BUFFER), true);
        let idx: Vec<u32> = scene.mesh.faces.iter().flatten().copied().collect();
        let idx = bin.indices(&idx);
        meshes.push(json!({
            "name": "object",
            "primitives": [{
                "attributes": { "POSITION": pos }, "indices": idx, "material": object_mat,
                "mode": 4
            }]
        }));
        Some(meshes.len() - 1)
    };

    let mut nodes: Vec<Value> = Vec::new();
    let mut roots = Vec::new();
    let mut channels: Vec<Channel> = Vec::new();
    let mut animate = |node: usize, path: &'static str, output: usize, step: bool| {
        channels.push(Channel {
            node,
            path,
            output,
            step,
        });
    };

    for (i, p) in scene.persons.iter().enumerate() {
        let root = nodes.len();
        nodes.push(json!({ "name": p.name }));
        roots.push(root);
        let mut children = Vec::new();

        for (a, b) in bones(p.num_joints) {
            let mut tr = Vec::with_capacity(frames);
            let mut rot = Vec::with_capacity(frames);
            let mut sc = Vec::with_capacity(frames);
            let mut q_prev: Option<Quat> = None;
            for t in 0..frames {
                let (pa, pb) = (p.joint(t, a), p.joint(t, b));
                let d = pb - pa;
                let len = d.length();
                let q = match (q_prev, len > 1e-6) {
                    // Parallel transport from the previous frame: no twist, no flips.
                    (Some(prev), true) => {
                        let axis = (prev * Vec3::Y).normalize();
                        Quat::from_rotation_arc(axis, d / len) * prev
                    }
                    (Some(prev), false) => prev,
                    (None, true) => Quat::from_rotation_arc(Vec3::Y, d / len),
                    (None, false) => Quat::IDENTITY,
                };
                let q = continuous(q, q_prev);
                q_prev = Some(q);
                tr.push(pa.to_array());
                rot.push(q.to_array());
                sc.push([bone_r, len, bone_r]);
            }
            let node = nodes.len();
            nodes.push(json!({
                "name": format!("{}/{}-{}", p.name, joint_name(a), joint_name(b)),
                "mesh": 2 * i,
                "translation": tr[0], "rotation": rot[0], "scale": sc[0]
            }));
            children.push(node);
            let out = bin.floats(&tr, "VEC3", None, false);
            animate(node, "translation", out, false);
            let out = bin.floats(&rot, "VEC4", None, false);
            animate(node, "rotation", out, false);
            let out = bin.floats(&sc, "VEC3", None, false);
            animate(node, "scale", out, false);
        }

        for (j, name) in (0..p.num_joints.min(NUM_HAND_LAYOUT_JOINTS)).map(|j| (j, joint_name(j))) {
            let tr: Vec<[f32; 3]> = (0..frames).map(|t| p.joint(t, j).to_array()).collect();
            let node = nodes.len();
            nodes.push(json!({
                "name": format!("{}/{name}", p.name),
                "mesh": 2 * i + 1,
                "translation": tr[0], "scale": [joint_r, joint_r, joint_r]
            }));
            children.push(node);
            let out = bin.floats(&tr, "VEC3", None, false);
            animate(node, "translation", out, false);
        }

        if let Some(contacts) = opts.contacts {
            let flags = contacts.get(i).map(Vec::as_slice).unwrap_or(&[]);
            let on: Vec<[bool; 2]> = (0..frames)
                .map(|t| {
                    if flags.get(t).copied().unwrap_or(false) {
                        contact_wrists(scene, p, t)
                    } else {
                        [false, false]
                    }
                })
                .collect();
            for (k, (&w, side)) in WRISTS.iter().zip(["left", "right"]).enumerate() {
                let tr: Vec<[f32; 3]> = (0..frames).map(|t| p.joint(t, w).to_array()).collect();
                let sc: Vec<[f32; 3]> = on
                    .iter()
                    .map(|o| if o[k] { [contact_r; 3] } else { [0.0; 3] })
                    .collect();
                let node = nodes.len();
                nodes.push(json!({
                    "name": format!("{}/contact_{side}", p.name),
                    "mesh": contact_mesh,
                    "translation": tr[0], "scale": sc[0]
                }));
                children.push(node);
                let out = bin.floats(&tr, "VEC3", None, false);
                animate(node, "translation", out, false);
                let out = bin.floats(&sc, "VEC3", None, false);
                animate(node, "scale", out, true);
            }
        }
        nodes[root]["children"] = json!(children);
    }

    let mut tr = Vec::with_capacity(frames);
    let mut rot = Vec::with_capacity(frames);
    let mut q_prev = None;
    for pose in &scene.object.poses {
        let q = continuous(pose.rotation, q_prev);
        q_prev = Some(q);
        tr.push(pose.translation.to_array());
        rot.push(q.to_array());
    }
    let object = nodes.len();
    let mut node = json!({ "name": "object", "translation": tr[0], "rotation": rot[0] });
    if let Some(m) = object_mesh {
        node["mesh"] = json!(m);
    }
    nodes.push(node);
    roots.push(object);
    let out = bin.floats(&tr, "VEC3", None, false);
    animate(object, "translation", out, false);
    let out = bin.floats(&rot, "VEC4", None, false);
    animate(object, "rotation", out, false);

    let samplers: Vec<Value> = channels
        .iter()
        .map(|c| {
            json!({
                "input": time_acc, "output": c.output,
                "interpolation": if c.step { "STEP" } else { "LINEAR" }
            })
        })
        .collect();
    let anim_channels: Vec<Value> = channels
        .iter()
        .enumerate()
        .map(|(k, c)| json!({ "sampler": k, "target": { "node": c.node, "path": c.path } }))
        .collect();

    let doc = json!({
        "asset": { "version": "2.0", "generator": "mochi" },
        "scene": 0,
        "scenes": [{ "name": "scene", "nodes": roots }],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "animations": [{ "name": "motion", "samplers": samplers, "channels": anim_channels }],
        "buffers": [{ "byteLength": bin.data.len() }],
        "bufferViews": bin.views,
        "accessors": bin.accessors,
    });
    glb_container(&doc, bin.data).map_err(|m| bad("scene", None, m))
}

#[cfg(test)]
#[path = "glb_scene_tests.rs"]
pub(crate) mod tests;
