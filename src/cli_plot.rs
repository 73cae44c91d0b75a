//! `mochi plot-grasps`: pictures of optimised grasps (see [`crate::plot::shaded`]).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use crate::grasp::Grasps;
use crate::hand::HandAsset;
use crate::metrics::hand::hand_mesh;
use crate::plot::shaded::{GraspPanel, render_grasp_sheet};
use crate::scene::Hand;
use crate::scene::Mesh;

/// What to draw.
pub struct GraspPlot<'a> {
    /// `grasps.json` files.
    pub grasps: &'a [PathBuf],
    /// One mesh for all files, or one per file.
    pub meshes: &'a [PathBuf],
    /// Mesh scale.
    pub mesh_scale: f32,
    /// Labels per file (missing: the folder name).
    pub labels: &'a [String],
    /// Grasps drawn per file.
    pub per_file: usize,
    /// Pixels per view.
    pub cell: u32,
    /// Output PNG.
    pub out: &'a Path,
}

fn folder_name(p: &Path) -> String {
    p.parent()
        .and_then(|d| d.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// Render the grasps of every file (the first `per_file` each) and write the PNG.
pub fn plot_grasps(p: &GraspPlot<'_>) -> anyhow::Result<()> {
    if p.meshes.len() != 1 && p.meshes.len() != p.grasps.len() {
        bail!(
            "give one --mesh for all files or one per file ({} files, {} meshes)",
            p.grasps.len(),
            p.meshes.len()
        );
    }
    let assets = [
        HandAsset::builtin(Hand::Left)?,
        HandAsset::builtin(Hand::Right)?,
    ];
    let mut rows: Vec<(String, usize, Mesh)> = Vec::new();
    let mut objects: Vec<Mesh> = Vec::new();
    for (i, file) in p.grasps.iter().enumerate() {
        let text = std::fs::read_to_string(file)
            .with_context(|| format!("reading `{}`", file.display()))?;
        let g: Grasps = serde_json::from_str(&text).with_context(|| {
            format!(
                "`{}` is not a grasps.json of the grasp step",
                file.display()
            )
        })?;
        let mesh_path = &p.meshes[i.min(p.meshes.len() - 1)];
        objects.push(if crate::io::fsutil::extension(mesh_path) == "toml" {
            crate::io::read_scene(mesh_path)?.mesh
        } else {
            crate::io::mesh::read_mesh(mesh_path, p.mesh_scale)?
        });
        let label = p
            .labels
            .get(i)
            .cloned()
            .unwrap_or_else(|| folder_name(file));
        for pg in g.grasps.iter().take(p.per_file) {
            let h = pg
                .pose()
                .with_context(|| format!("`{}`: a pose without 51 values", file.display()))?;
            let hand = hand_mesh(&assets[pg.hand.index()], &h)?;
            let side = if pg.hand == Hand::Left { "L" } else { "R" };
            let title = format!(
                "{label} P{} {side} #{}  EFC {:.2}  PEN {:.2}  DIS {:.3}",
                pg.person, pg.phase, pg.energy.fc, pg.energy.pen, pg.energy.dis
            );
            rows.push((title, i, hand));
        }
    }
    if rows.is_empty() {
        bail!("no grasp in the given files");
    }
    let panels: Vec<GraspPanel> = rows
        .iter()
        .map(|(title, i, hand)| GraspPanel {
            title: title.clone(),
            object: &objects[*i],
            hand,
        })
        .collect();
    let image = render_grasp_sheet(&panels, p.cell);
    crate::plot::write_png(p.out, &image)?;
    println!("wrote {} ({} grasps)", p.out.display(), panels.len());
    Ok(())
}
