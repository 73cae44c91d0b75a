//! Converter: MakeHuman CC0 files → the compact right-hand asset.
//!
//! Reads `base.obj` (the `body` group; joint helper cubes `joint-*` give bone heads/tails as the
//! mean of the vertices listed in the skeleton's `joints` table), `default.mhskel` (JSON bones,
//! joints, rotation planes) and `default_weights.mhw` (JSON `weights: bone → [[vertex, w]]`).
//! MakeHuman units are decimetres (the base mesh is ≈ 16.7 units tall), so positions are scaled
//! by 0.1 to metres and expressed in the wrist-local frame of [`crate::hand`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::DVec3;
use serde::Deserialize;

use super::asset::HandAsset;
use super::derive::{Provenance, RawHand, derive_asset, sparse_weights};
use super::{HandError, NUM_JOINTS};

/// MakeHuman decimetres → metres.
pub const MH_SCALE: f64 = 0.1;

/// MakeHuman bone of each MANO joint (the bone whose head is the joint).
pub const MH_BONES: [&str; NUM_JOINTS] = [
    "wrist.R",
    "finger2-1.R",
    "finger2-2.R",
    "finger2-3.R",
    "finger3-1.R",
    "finger3-2.R",
    "finger3-3.R",
    "finger5-1.R",
    "finger5-2.R",
    "finger5-3.R",
    "finger4-1.R",
    "finger4-2.R",
    "finger4-3.R",
    "finger1-1.R",
    "finger1-2.R",
    "finger1-3.R",
];

/// Metacarpals, rigid with the wrist (their weights go to joint 0).
pub const MH_METACARPALS: [&str; 4] = [
    "metacarpal1.R",
    "metacarpal2.R",
    "metacarpal3.R",
    "metacarpal4.R",
];

#[derive(Deserialize)]
struct MhBone {
    head: String,
    tail: String,
    #[serde(default)]
    rotation_plane: Option<String>,
}

#[derive(Deserialize)]
struct MhSkel {
    bones: BTreeMap<String, MhBone>,
    joints: BTreeMap<String, Vec<usize>>,
    #[serde(default)]
    planes: BTreeMap<String, Vec<String>>,
}

#[derive(Deserialize)]
struct MhWeights {
    weights: BTreeMap<String, Vec<(usize, f64)>>,
}

#[derive(Debug)]
struct Obj {
    vertices: Vec<DVec3>,
    /// Faces of the `body` group (0-based, polygons).
    body_faces: Vec<Vec<usize>>,
}

fn read(path: &Path) -> Result<String, HandError> {
    std::fs::read_to_string(path).map_err(|source| HandError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, HandError> {
    serde_json::from_str(&read(path)?).map_err(|source| HandError::Json {
        path: path.to_path_buf(),
        source,
    })
}

fn parse_obj(path: &Path, text: &str) -> Result<Obj, HandError> {
    let mut vertices = Vec::new();
    let mut body_faces = Vec::new();
    let mut group = String::new();
    for (ln, line) in text.lines().enumerate() {
        let err = |msg: String| HandError::Parse {
            path: path.to_path_buf(),
            line: ln + 1,
            msg,
        };
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let mut p = [0.0f64; 3];
                for c in &mut p {
                    *c = it
                        .next()
                        .and_then(|s| s.parse().ok())
                        .filter(|x: &f64| x.is_finite())
                        .ok_or_else(|| err("bad vertex".into()))?;
                }
                vertices.push(DVec3::from_array(p));
            }
            Some("g") => group = it.next().unwrap_or("").to_string(),
            Some("f") if group == "body" => {
                let mut f = Vec::new();
                for tok in it {
                    let i: i64 = tok
                        .split('/')
                        .next()
                        .and_then(|s| s.parse().ok())
                        .ok_or_else(|| err(format!("bad face index `{tok}`")))?;
                    let i = if i < 0 {
                        vertices.len() as i64 + i
                    } else {
                        i - 1
                    };
                    if i < 0 || i as usize >= vertices.len() {
                        return Err(err(format!("face index `{tok}` out of range")));
                    }
                    f.push(i as usize);
                }
                if f.len() < 3 {
                    return Err(err("face with < 3 vertices".into()));
                }
                body_faces.push(f);
            }
            _ => {}
        }
    }
    if body_faces.is_empty() {
        return Err(HandError::invalid(
            path,
            "g body",
            "no faces in group `body`",
        ));
    }
    Ok(Obj {
        vertices,
        body_faces,
    })
}

/// Converts the MakeHuman files in `dir` into `out/right_hand.json` and `out/CREDITS.md`
/// (creating `out`); returns the written paths.
pub fn convert_makehuman(dir: &Path, out: &Path) -> Result<Vec<PathBuf>, HandError> {
    let asset = build_asset(dir)?;
    std::fs::create_dir_all(out).map_err(|source| HandError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let json = out.join("right_hand.json");
    asset.save(&json)?;
    let credits = out.join("CREDITS.md");
    let commit = std::fs::read_to_string(dir.join("SOURCE_COMMIT.txt")).unwrap_or_default();
    std::fs::write(&credits, credits_text(commit.trim())).map_err(|source| HandError::Io {
        path: credits.clone(),
        source,
    })?;
    Ok(vec![json, credits])
}

fn credits_text(commit: &str) -> String {
    let lines = [
        "# Hand asset credits",
        "",
        "`right_hand.json` is derived from the MakeHuman base mesh `base.obj` (hm08), skeleton",
        "`default.mhskel` and skin weights `default_weights.mhw`: the right-hand region was cut",
        "out, re-weighted to 16 MANO-ordered joints (metacarpals merged into the wrist), rescaled",
        "from decimetres to metres and re-expressed in a wrist-local frame.",
        "",
        &format!("Source: {commit}"),
        "",
        "## Licence",
        "",
        "From the MakeHuman `LICENSE.md`, section C (\"The license for the bundled assets\"):",
        "",
        "> These assets have been released under CC0 1.0 Universal. In summary this means",
        "> that to the fullest extent possible, it is the intention of the MakeHuman",
        "> project that anyone can do whatever they want with it.",
        "",
        "The full legal text is the MakeHuman `LICENSE.ASSETS.md` (Creative Commons CC0 1.0",
        "Universal, https://creativecommons.org/publicdomain/zero/1.0/legalcode). The file",
        "headers state: \"This asset was explicitly released as CC0 in september 2020.\"",
        "",
        "Copyright holders at the time of the CC0 release:",
        "- mesh: (C) 2020 Data Collection AB (https://www.datacollection.se),",
        "  (C) 2020 Joel Palmius, (C) 2020 Jonas Hauquier",
        "- skeleton: (c) 2020 Data Collection AB, Joel Palmius, Jonas Hauquier",
        "- weights: (c) 2021 Data Collection AB, Joel Palmius, Jonas Hauquier",
        "",
        "See http://www.makehumancommunity.org. The derived asset is likewise offered under",
        "CC0 1.0. Regenerate it with `mochi::hand::convert_makehuman` (CLI: `mochi assets hand`).",
    ];
    let mut s = lines.join("\n");
    s.push('\n');
    s
}

/// Builds the asset in memory from the MakeHuman files in `dir`.
pub fn build_asset(dir: &Path) -> Result<HandAsset, HandError> {
    let obj_path = dir.join("base.obj");
    let skel_path = dir.join("default.mhskel");
    let w_path = dir.join("default_weights.mhw");
    let obj = parse_obj(&obj_path, &read(&obj_path)?)?;
    let skel: MhSkel = read_json(&skel_path)?;
    let mhw: MhWeights = read_json(&w_path)?;

    let jpos = |name: &str| -> Result<DVec3, HandError> {
        let ix = skel
            .joints
            .get(name)
            .filter(|ix| !ix.is_empty())
            .ok_or_else(|| HandError::invalid(&skel_path, format!("joints.{name}"), "missing"))?;
        let mut s = DVec3::ZERO;
        for &i in ix {
            s += *obj.vertices.get(i).ok_or_else(|| {
                HandError::invalid(
                    &skel_path,
                    format!("joints.{name}"),
                    format!("vertex {i} not in base.obj"),
                )
            })?;
        }
        Ok(s / ix.len() as f64)
    };
    let bone = |name: &str| -> Result<&MhBone, HandError> {
        skel.bones
            .get(name)
            .ok_or_else(|| HandError::invalid(&skel_path, format!("bones.{name}"), "missing"))
    };
    let head = |name: &str| jpos(&bone(name)?.head);
    let tail = |name: &str| jpos(&bone(name)?.tail);

    // Wrist-local frame (MakeHuman coordinates).
    let wrist = head("wrist.R")?;
    let x = -(head("finger3-1.R")? - wrist).normalize_or_zero();
    let zc = head("finger2-1.R")? - head("finger5-1.R")?;
    let z = (zc - zc.dot(x) * x).normalize_or_zero();
    let y = z.cross(x);
    if x == DVec3::ZERO || z == DVec3::ZERO {
        return Err(HandError::invalid(
            &skel_path,
            "bones",
            "degenerate hand frame",
        ));
    }
    let local = |p: DVec3| {
        let d = (p - wrist) * MH_SCALE;
        DVec3::new(d.dot(x), d.dot(y), d.dot(z))
    };

    // Skin weights: bone → MANO joint (hand bones), everything else → None.
    let mut hand_joint: BTreeMap<&str, usize> = BTreeMap::new();
    for (j, b) in MH_BONES.iter().enumerate() {
        hand_joint.insert(b, j);
    }
    for b in MH_METACARPALS {
        hand_joint.insert(b, 0);
    }
    for b in MH_BONES.iter() {
        if !mhw.weights.contains_key(*b) {
            return Err(HandError::invalid(
                &w_path,
                format!("weights.{b}"),
                "missing",
            ));
        }
    }
    let nv = obj.vertices.len();
    let mut per_vertex: Vec<Vec<(Option<usize>, f64)>> = vec![Vec::new(); nv];
    for (b, list) in &mhw.weights {
        let j = hand_joint.get(b.as_str()).copied();
        for &(v, w) in list {
            if v >= nv || !w.is_finite() || w < 0.0 {
                return Err(HandError::invalid(
                    &w_path,
                    format!("weights.{b}"),
                    format!("bad entry [{v}, {w}]"),
                ));
            }
            per_vertex[v].push((j, w));
        }
    }
    let mut in_region = vec![false; nv];
    let mut body_vertex = vec![false; nv];
    for f in &obj.body_faces {
        for &v in f {
            body_vertex[v] = true;
        }
    }
    for v in 0..nv {
        if let Some(&(j, w)) = per_vertex[v].iter().max_by(|a, b| a.1.total_cmp(&b.1)) {
            in_region[v] = body_vertex[v] && j.is_some() && w > 0.0;
        }
    }
    // Faces fully inside the region, triangulated as fans; compact vertex numbering.
    let mut remap = vec![u32::MAX; nv];
    let mut kept: Vec<usize> = Vec::new();
    let mut faces: Vec<[u32; 3]> = Vec::new();
    for f in &obj.body_faces {
        if !f.iter().all(|&v| in_region[v]) {
            continue;
        }
        let mut ids = Vec::with_capacity(f.len());
        for &v in f {
            if remap[v] == u32::MAX {
                remap[v] = kept.len() as u32;
                kept.push(v);
            }
            ids.push(remap[v]);
        }
        for k in 1..ids.len() - 1 {
            faces.push([ids[0], ids[k], ids[k + 1]]);
        }
    }
    if faces.is_empty() {
        return Err(HandError::invalid(
            &w_path,
            "weights",
            "no right-hand region found",
        ));
    }
    let pos: Vec<DVec3> = kept.iter().map(|&v| local(obj.vertices[v])).collect();
    let weights: Vec<_> = kept
        .iter()
        .map(|&v| {
            let mut acc = [0.0f64; NUM_JOINTS];
            for &(j, w) in &per_vertex[v] {
                acc[j.unwrap_or(0)] += w;
            }
            sparse_weights(&acc).0
        })
        .collect();

    // Joints, bone tails and rotation-plane normals of the finger joints.
    let joints: Vec<DVec3> = MH_BONES
        .iter()
        .map(|b| head(b).map(local))
        .collect::<Result<_, _>>()?;
    let tips: Vec<DVec3> = [3usize, 6, 9, 12, 15]
        .iter()
        .map(|&j| tail(MH_BONES[j]).map(local))
        .collect::<Result<_, _>>()?;
    let mut tails = Vec::new();
    let mut planes = Vec::new();
    for b in &MH_BONES[1..] {
        let b = bone(b)?;
        tails.push(local(jpos(&b.tail)?));
        let mut plane = None;
        if let Some(pts) = b.rotation_plane.as_ref().and_then(|p| skel.planes.get(p))
            && pts.len() == 3
        {
            let p: Vec<DVec3> = pts
                .iter()
                .map(|n| jpos(n).map(local))
                .collect::<Result<_, _>>()?;
            plane = Some((p[1] - p[0]).cross(p[2] - p[0]));
        }
        // MakeHuman bones without a plane flex about the wrist-local z (thumb side).
        planes.push(plane.or(Some(DVec3::Z)));
    }
    derive_asset(
        RawHand {
            pos,
            faces,
            weights,
            joints,
            tips,
            tails,
            planes,
        },
        Provenance {
            source: "MakeHuman hm08 base.obj + default.mhskel + default_weights.mhw (CC0 1.0), \
                     see assets/hand/CREDITS.md"
                .into(),
            body_wrist_axes: [x, y, z].map(|v| v.as_vec3().to_array()),
            body_wrist_position: (wrist * MH_SCALE).as_vec3().to_array(),
        },
        &obj_path,
    )
}

#[cfg(test)]
#[path = "convert_tests.rs"]
mod tests;
