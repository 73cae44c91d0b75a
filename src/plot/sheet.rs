//! The contact sheet: one row per scene, one column per (view, sampled frame), drawn with
//! orthographic projections.

use std::collections::HashMap;

use glam::Vec3;

use super::font::{GLYPH_H, draw_text, text_width, wrap};
use super::raster::{Rect, Rgb, RgbImage};
use crate::display::{CONTACT_COLOR_SRGB, contact_wrists, person_color};
use crate::scene::{HEAD, KINEMATIC_CHAINS, Mesh, NUM_BODY_JOINTS, Person, Scene, WRISTS};

/// An orthographic view (right-handed world, y up).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum View {
    /// Seen from +z: x to the right, y up.
    Front,
    /// Seen from above (+y): x to the right, −z up (so +z, the front, is at the bottom).
    Top,
    /// Seen from +x: −z to the right, y up.
    Side,
}

impl View {
    /// Screen coordinates `(right, up)` of a world point, metres.
    pub fn project(self, p: Vec3) -> [f32; 2] {
        match self {
            View::Front => [p.x, p.y],
            View::Top => [p.x, -p.z],
            View::Side => [-p.z, p.y],
        }
    }

    /// Distance towards the viewer (larger is nearer), for painter's ordering.
    fn depth(self, p: Vec3) -> f32 {
        match self {
            View::Front => p.z,
            View::Top => p.y,
            View::Side => p.x,
        }
    }

    /// Whether the view looks along the ground (shows the ground as a line).
    fn is_elevation(self) -> bool {
        !matches!(self, View::Top)
    }

    fn labels(self) -> [&'static str; 2] {
        match self {
            View::Front => ["FRONT (X-Y)", "FRONT"],
            View::Top => ["TOP (X-Z)", "TOP"],
            View::Side => ["SIDE (Z-Y)", "SIDE"],
        }
    }
}

/// Options of [`render_contact_sheet`].
#[derive(Clone, Debug, PartialEq)]
pub struct SheetOptions {
    /// Frames per view, evenly spaced over each scene (first and last included); 1 to 64.
    pub frames: usize,
    /// The views, each a group of `frames` columns; at most 8. Empty means `[Front, Top]`.
    pub views: Vec<View>,
    /// Side of the square cells in pixels, 48 to 1024 (reduced for very large sheets).
    pub cell_px: u32,
    /// Fit each view on its own (a scale per view and row) instead of one scale for the whole
    /// row; figures get larger when one view's extent (often the top view's depth) dominates.
    pub fit_each_view: bool,
}

impl Default for SheetOptions {
    fn default() -> Self {
        SheetOptions {
            frames: 6,
            views: vec![View::Front, View::Top],
            cell_px: 220,
            fit_each_view: false,
        }
    }
}

/// One row of a sheet: a title, the scene, and optionally per person per frame contact flags.
pub type SheetRow<'a> = (&'a str, &'a Scene, Option<&'a [Vec<bool>]>);

/// `n` frame indices evenly spaced over `total` frames, first and last included (`n = 1`: the
/// middle frame). Indices repeat when `total < n`; empty when `total = 0`.
pub fn sample_frames(total: usize, n: usize) -> Vec<usize> {
    if total == 0 || n == 0 {
        return Vec::new();
    }
    if n == 1 {
        return vec![(total - 1) / 2];
    }
    (0..n)
        .map(|i| ((i as f64 * (total - 1) as f64 / (n - 1) as f64).round() as usize).min(total - 1))
        .collect()
}

const SHEET_BG: Rgb = [236, 236, 236];
const CELL_BG: Rgb = [255, 255, 255];
const BELOW_GROUND: Rgb = [243, 241, 236];
const BORDER: Rgb = [190, 190, 190];
const GRID: Rgb = [228, 228, 228];
const AXIS: Rgb = [200, 200, 200];
const GROUND: Rgb = [120, 120, 120];
const TEXT: Rgb = [40, 40, 40];
const LABEL: Rgb = [110, 110, 110];
const OBJECT: Rgb = [70, 70, 70];
const CONTACT_RING: Rgb = [140, 0, 0];
/// Most pixels a sheet may have (the cells shrink to fit).
const MAX_PIXELS: u64 = 64_000_000;

fn scale_rgb(c: Rgb, f: f32) -> Rgb {
    c.map(|v| (v as f32 * f).round().clamp(0.0, 255.0) as u8)
}

fn lighten(c: Rgb, f: f32) -> Rgb {
    c.map(|v| {
        (v as f32 + (255.0 - v as f32) * f)
            .round()
            .clamp(0.0, 255.0) as u8
    })
}

/// Pixel sizes derived from the cell size.
struct Layout {
    cell: i64,
    text: u32,
    pad: i64,
    label_h: i64,
    bone_r: f32,
    wire_r: f32,
}

impl Layout {
    fn new(cell: u32) -> Layout {
        let text = (cell / 110).max(1);
        let pad = 4 * text as i64;
        Layout {
            cell: cell as i64,
            text,
            pad,
            label_h: GLYPH_H as i64 * text as i64 + pad,
            bone_r: (cell as f32 / 100.0).max(1.0),
            wire_r: (cell as f32 / 320.0).max(0.6),
        }
    }
}

/// Render a contact sheet: one row per scene (title on the left), `opts.frames` evenly spaced
/// frames for each of `opts.views` (columns grouped by view, view names on top). Each cell shows
/// the ground (grid, and the ground line in elevations), the object mesh's feature edges at that
/// frame's pose, every person's bones (left side lighter) and joints, red discs at the wrists in
/// contact, and the frame number. All cells of a row share one scale (unless
/// [`SheetOptions::fit_each_view`]), framed on the bounding
/// box of the persons and the object over all frames of that scene.
pub fn render_contact_sheet(rows: &[SheetRow<'_>], opts: &SheetOptions) -> RgbImage {
    let frames = opts.frames.clamp(1, 64);
    let mut views = opts.views.clone();
    if views.is_empty() {
        views = SheetOptions::default().views;
    }
    views.truncate(8);
    let ncols = (frames * views.len()) as u64;
    let nrows = rows.len().max(1) as u64;
    let mut cell = opts.cell_px.clamp(48, 1024);
    let fit = ((MAX_PIXELS / (ncols * nrows)) as f64).sqrt() as u32 * 9 / 10;
    cell = cell.min(fit.max(16));
    let lay = Layout::new(cell);

    let max_chars = 10;
    let titles: Vec<Vec<String>> = rows.iter().map(|r| wrap(r.0, max_chars)).collect();
    let title_w = titles
        .iter()
        .flatten()
        .map(|l| text_width(l, lay.text) as i64)
        .max()
        .unwrap_or(0)
        .max(text_width("ROW", lay.text) as i64)
        + 2 * lay.pad;
    let gap = (lay.cell / 16).max(4);
    let row_gap = 2;
    let header_h = GLYPH_H as i64 * lay.text as i64 + 2 * lay.pad;
    let group_w = frames as i64 * lay.cell;
    let width = title_w + views.len() as i64 * (group_w + gap) - gap + lay.pad;
    let height = header_h + rows.len() as i64 * (lay.cell + row_gap) - row_gap + lay.pad;
    let mut img = RgbImage::new(width as u32, height as u32, SHEET_BG);
    let all = img.bounds();

    for (v, view) in views.iter().enumerate() {
        let gx = title_w + v as i64 * (group_w + gap);
        let label = view
            .labels()
            .into_iter()
            .find(|l| text_width(l, lay.text) as i64 <= group_w)
            .unwrap_or("");
        let lw = text_width(label, lay.text) as i64;
        let clip = Rect::new(gx, 0, group_w, header_h);
        draw_text(
            &mut img,
            gx + (group_w - lw) / 2,
            lay.pad,
            label,
            lay.text,
            TEXT,
            clip,
        );
    }

    for (r, (row, lines)) in rows.iter().zip(&titles).enumerate() {
        let y0 = header_h + r as i64 * (lay.cell + row_gap);
        let line_h = (GLYPH_H as i64 + 3) * lay.text as i64;
        let text_h = lines.len() as i64 * line_h;
        let clip = Rect::new(0, y0, title_w, lay.cell);
        for (k, line) in lines.iter().enumerate() {
            let y = y0 + (lay.cell - text_h) / 2 + k as i64 * line_h;
            draw_text(&mut img, lay.pad, y, line, lay.text, TEXT, clip);
        }
        let scene = row.1;
        let plan = RowPlan::new(scene, &views, &lay, opts.fit_each_view);
        let picks = sample_frames(scene.frames(), frames);
        for (v, view) in views.iter().enumerate() {
            for c in 0..frames {
                let x0 = title_w + v as i64 * (group_w + gap) + c as i64 * lay.cell;
                let rect = Rect::new(x0, y0, lay.cell, lay.cell);
                img.fill_rect(rect, CELL_BG);
                match picks.get(c) {
                    Some(&t) => plan.draw_cell(&mut img, rect, *view, v, scene, row.2, t),
                    None => {
                        let clip = rect.intersect(all);
                        draw_text(
                            &mut img,
                            x0 + lay.pad,
                            y0 + lay.pad,
                            "-",
                            lay.text,
                            LABEL,
                            clip,
                        );
                    }
                }
                img.stroke_rect(rect, BORDER);
            }
        }
    }
    img
}

/// Per-row framing and cached geometry.
struct RowPlan<'a> {
    lay: &'a Layout,
    /// Per view, pixels per metre (the same for all views unless `fit_each_view`).
    scales: Vec<f32>,
    /// Per view, the world-space centre `(u, v)` of the framed box.
    centres: Vec<[f32; 2]>,
    /// The object's feature edges (vertex index pairs).
    edges: Vec<[u32; 2]>,
}

/// All finite joint positions and object vertices over every frame (object vertices as the
/// transformed box corners when the mesh is large).
fn scene_bounds(scene: &Scene) -> (Vec3, Vec3) {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    let mut add = |p: Vec3| {
        if p.is_finite() {
            lo = lo.min(p);
            hi = hi.max(p);
        }
    };
    for p in &scene.persons {
        p.joints.iter().copied().for_each(&mut add);
    }
    let verts: Vec<Vec3> = match scene.mesh.bounds() {
        Some(_) if scene.mesh.vertices.len() * scene.frames() <= 4_000_000 => {
            scene.mesh.vertices.clone()
        }
        Some((a, b)) => (0..8)
            .map(|k| {
                Vec3::new(
                    if k & 1 == 0 { a.x } else { b.x },
                    if k & 2 == 0 { a.y } else { b.y },
                    if k & 4 == 0 { a.z } else { b.z },
                )
            })
            .collect(),
        None => Vec::new(),
    };
    for pose in &scene.object.poses {
        for v in &verts {
            add(pose.transform_point(*v));
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 2.0, 1.0));
    }
    // Always show the ground.
    lo.y = lo.y.min(0.0);
    hi.y = hi.y.max(0.0);
    let centre = (lo + hi) * 0.5;
    let half = ((hi - lo) * 0.5).max(Vec3::splat(0.25));
    let margin = 0.05 + 0.04 * half.max_element();
    (centre - half - margin, centre + half + margin)
}

/// Edges of the mesh that are not between two coplanar triangles (so a box shows 12 edges).
fn feature_edges(mesh: &Mesh) -> Vec<[u32; 2]> {
    let n = mesh.vertices.len();
    let normal = |f: &[u32; 3]| {
        let [a, b, c] = f.map(|k| mesh.vertices[k as usize]);
        (b - a).cross(c - a).normalize_or_zero()
    };
    let mut adj: HashMap<[u32; 2], Vec<Vec3>> = HashMap::new();
    for f in &mesh.faces {
        if f.iter().any(|&k| k as usize >= n) {
            continue;
        }
        let nf = normal(f);
        for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
            if a != b {
                adj.entry([a.min(b), a.max(b)]).or_default().push(nf);
            }
        }
    }
    let mut edges: Vec<[u32; 2]> = adj
        .into_iter()
        .filter(|(_, ns)| {
            !(ns.len() == 2
                && ns[0] != Vec3::ZERO
                && ns[1] != Vec3::ZERO
                && ns[0].dot(ns[1]).abs() > 0.999)
        })
        .map(|(e, _)| e)
        .collect();
    edges.sort_unstable();
    edges
}

impl<'a> RowPlan<'a> {
    fn new(scene: &Scene, views: &[View], lay: &'a Layout, fit_each_view: bool) -> RowPlan<'a> {
        let (lo, hi) = scene_bounds(scene);
        let corners: Vec<Vec3> = (0..8)
            .map(|k| {
                Vec3::new(
                    if k & 1 == 0 { lo.x } else { hi.x },
                    if k & 2 == 0 { lo.y } else { hi.y },
                    if k & 4 == 0 { lo.z } else { hi.z },
                )
            })
            .collect();
        let avail_w = (lay.cell - 2 * lay.pad).max(1) as f32;
        let avail_h = (lay.cell - 2 * lay.pad - lay.label_h).max(1) as f32;
        let mut fits = Vec::new();
        let mut boxes = Vec::new();
        for view in views {
            let (mut a, mut b) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
            for c in &corners {
                let p = view.project(*c);
                for k in 0..2 {
                    a[k] = a[k].min(p[k]);
                    b[k] = b[k].max(p[k]);
                }
            }
            let fit = (avail_w / (b[0] - a[0])).min(avail_h / (b[1] - a[1]));
            fits.push(if fit.is_finite() && fit > 0.0 {
                fit
            } else {
                1.0
            });
            boxes.push((a, b));
        }
        let shared = fits.iter().copied().fold(f32::INFINITY, f32::min);
        let mut scales = Vec::new();
        let mut centres = Vec::new();
        for ((view, fit), (a, b)) in views.iter().zip(fits).zip(boxes) {
            let s = if fit_each_view { fit } else { shared };
            // Elevations stand on the bottom of the cell; plans are centred.
            let vc = if view.is_elevation() {
                a[1] + 0.5 * avail_h / s
            } else {
                (a[1] + b[1]) * 0.5
            };
            scales.push(s);
            centres.push([(a[0] + b[0]) * 0.5, vc]);
        }
        RowPlan {
            lay,
            scales,
            centres,
            edges: feature_edges(&scene.mesh),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn draw_cell(
        &self,
        img: &mut RgbImage,
        rect: Rect,
        view: View,
        view_index: usize,
        scene: &Scene,
        contacts: Option<&[Vec<bool>]>,
        t: usize,
    ) {
        let lay = self.lay;
        let clip = Rect {
            x0: rect.x0 + 1,
            y0: rect.y0 + 1,
            x1: rect.x1 - 1,
            y1: rect.y1 - 1,
        };
        let [uc, vc] = self.centres[view_index];
        let cx = rect.x0 as f32 + lay.cell as f32 * 0.5;
        let cy = (rect.y0 + lay.label_h + lay.pad) as f32
            + (lay.cell - 2 * lay.pad - lay.label_h) as f32 * 0.5;
        let s = self.scales[view_index];
        // Clamp far-off points so the rasteriser never sees huge coordinates.
        let to_px = |p: Vec3| {
            let [u, v] = view.project(p);
            [
                (cx + (u - uc) * s).clamp(-1.0e5, 1.0e5),
                (cy - (v - vc) * s).clamp(-1.0e5, 1.0e5),
            ]
        };
        let u_at = |x: f32| uc + (x - cx) / s;
        let v_at = |y: f32| vc - (y - cy) / s;

        // Ground: grid, and in elevations the ground line with the area below it shaded.
        let (u0, u1) = (u_at(rect.x0 as f32), u_at(rect.x1 as f32));
        let (v0, v1) = (v_at(rect.y1 as f32), v_at(rect.y0 as f32));
        let span = (u1 - u0).max(v1 - v0);
        let step = [
            0.1f32, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 1000.0,
        ]
        .into_iter()
        .find(|st| span / st <= 10.0)
        .unwrap_or(1.0e4);
        let ground_px = cy - (0.0 - vc) * s;
        if view.is_elevation() && ground_px < rect.y1 as f32 {
            let gy = (ground_px.round() as i64).max(clip.y0);
            img.fill_rect(Rect { y0: gy, ..clip }, BELOW_GROUND);
        }
        let lines = |lo: f32, hi: f32| {
            let k0 = (lo / step).ceil() as i64;
            let k1 = (hi / step).floor() as i64;
            (k0..=k1.min(k0 + 200)).map(move |k| (k, k as f32 * step))
        };
        for (k, u) in lines(u0, u1) {
            let x = cx + (u - uc) * s;
            let color = if k == 0 { AXIS } else { GRID };
            let (ya, yb) = if view.is_elevation() {
                (rect.y0 as f32, ground_px)
            } else {
                (rect.y0 as f32, rect.y1 as f32)
            };
            img.line([x, ya], [x, yb], 0.5, color, 1.0, clip);
        }
        for (k, v) in lines(v0, v1) {
            if view.is_elevation() && v < 0.0 {
                continue;
            }
            let y = cy - (v - vc) * s;
            let color = if k == 0 && !view.is_elevation() {
                AXIS
            } else {
                GRID
            };
            img.line(
                [rect.x0 as f32, y],
                [rect.x1 as f32, y],
                0.5,
                color,
                1.0,
                clip,
            );
        }
        if view.is_elevation() {
            img.line(
                [rect.x0 as f32, ground_px],
                [rect.x1 as f32, ground_px],
                0.8,
                GROUND,
                1.0,
                clip,
            );
        }

        // Painter's order: the object and the persons, farthest first.
        enum Item<'p> {
            Object,
            Person(usize, &'p Person),
        }
        let mut items: Vec<(f32, Item<'_>)> = Vec::new();
        if let Some(pose) = scene.object.poses.get(t) {
            items.push((view.depth(pose.translation), Item::Object));
        }
        for (i, p) in scene.persons.iter().enumerate() {
            let Some(js) = person_frame(p, t) else {
                continue;
            };
            let d = js.iter().map(|j| view.depth(*j)).filter(|d| d.is_finite());
            let (sum, n) = d.fold((0.0, 0usize), |(s, n), d| (s + d, n + 1));
            items.push((if n > 0 { sum / n as f32 } else { 0.0 }, Item::Person(i, p)));
        }
        items.sort_by(|a, b| a.0.total_cmp(&b.0));

        for (_, item) in &items {
            match item {
                Item::Object => {
                    let pose = scene.object.poses[t];
                    let verts = &scene.mesh.vertices;
                    for [a, b] in &self.edges {
                        let (pa, pb) = (verts[*a as usize], verts[*b as usize]);
                        let (pa, pb) = (pose.transform_point(pa), pose.transform_point(pb));
                        img.line(to_px(pa), to_px(pb), lay.wire_r, OBJECT, 0.9, clip);
                    }
                }
                Item::Person(i, p) => {
                    let Some(js) = person_frame(p, t) else {
                        continue;
                    };
                    let base = person_color(*i);
                    for (ci, chain) in KINEMATIC_CHAINS.iter().enumerate() {
                        // Chains 1 and 4 are the left leg and arm.
                        let c = if ci == 1 || ci == 4 {
                            lighten(base, 0.45)
                        } else {
                            base
                        };
                        for w in chain.windows(2) {
                            img.line(to_px(js[w[0]]), to_px(js[w[1]]), lay.bone_r, c, 1.0, clip);
                        }
                    }
                    let dark = scale_rgb(base, 0.6);
                    for (j, &pj) in js.iter().enumerate() {
                        let r = if j < NUM_BODY_JOINTS {
                            lay.bone_r * 1.2
                        } else {
                            lay.bone_r * 0.6
                        };
                        img.disc(to_px(pj), r, dark, 1.0, clip);
                    }
                    img.disc(to_px(js[HEAD]), lay.bone_r * 2.8, base, 1.0, clip);
                    img.disc(to_px(js[HEAD]), lay.bone_r * 1.2, dark, 1.0, clip);
                }
            }
        }

        // Contacts on top of everything.
        if let Some(flags) = contacts {
            for (p, f) in scene.persons.iter().zip(flags) {
                if !f.get(t).copied().unwrap_or(false) {
                    continue;
                }
                let Some(js) = person_frame(p, t) else {
                    continue;
                };
                let on = contact_wrists(scene, p, t);
                for (k, &w) in WRISTS.iter().enumerate() {
                    if on[k] {
                        let c = to_px(js[w]);
                        img.disc(c, lay.bone_r * 2.6, CONTACT_RING, 1.0, clip);
                        img.disc(c, lay.bone_r * 2.0, CONTACT_COLOR_SRGB, 1.0, clip);
                    }
                }
            }
        }

        let label = t.to_string();
        draw_text(
            img,
            rect.x0 + lay.pad,
            rect.y0 + lay.pad,
            &label,
            lay.text,
            LABEL,
            clip,
        );
    }
}

/// The joints of person `p` at frame `t`, when it has that frame and at least the body joints.
fn person_frame(p: &Person, t: usize) -> Option<&[Vec3]> {
    if p.num_joints < NUM_BODY_JOINTS {
        return None;
    }
    let start = t.checked_mul(p.num_joints)?;
    p.joints.get(start..start.checked_add(p.num_joints)?)
}
