//! Shaded mesh pictures: a z-buffered, flat-shaded (two-sided Lambert) triangle rasteriser, and
//! [`render_grasp_sheet`], one row per grasp (object and posed hand) seen from three directions.

use glam::{Mat3, Vec3};

use super::font::{GLYPH_H, draw_text};
use super::raster::{Rect, Rgb, RgbImage};
use crate::scene::Mesh;

/// An orthographic camera: a world → camera rotation whose rows are the screen's right, the
/// screen's up and the direction towards the viewer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// World → camera rotation.
    pub rotation: Mat3,
}

impl Camera {
    /// A camera looking back along `toward` (from the viewer's side, world), with world +y as
    /// up where possible.
    pub fn looking_from(toward: Vec3) -> Camera {
        let t = toward.normalize_or_zero();
        let t = if t == Vec3::ZERO { Vec3::Z } else { t };
        let mut right = Vec3::Y.cross(t);
        if right.length_squared() < 1e-6 {
            right = Vec3::X;
        }
        let right = right.normalize();
        let up = t.cross(right);
        Camera {
            rotation: Mat3::from_cols(right, up, t).transpose(),
        }
    }
}

/// A mesh to draw and its base colour.
pub type Shaded<'a> = (&'a Mesh, Rgb);

/// Draw `meshes` into `rect` of `img` seen by `camera`, with `center` (world) at the middle of
/// the rectangle and `scale` pixels per metre. Triangles are filled with a per-rectangle
/// z-buffer and shaded by `0.3 + 0.7 |n · l|`, `l` a light from the upper left front.
pub fn draw_meshes(
    img: &mut RgbImage,
    rect: Rect,
    meshes: &[Shaded<'_>],
    camera: Camera,
    center: Vec3,
    scale: f32,
) {
    let (w, h) = ((rect.x1 - rect.x0).max(0), (rect.y1 - rect.y0).max(0));
    if w == 0 || h == 0 {
        return;
    }
    let r = camera.rotation;
    let light = Vec3::new(-0.4, 0.6, 0.7).normalize();
    let mut zbuf = vec![f32::NEG_INFINITY; (w * h) as usize];
    let (cx, cy) = (
        rect.x0 as f32 + w as f32 / 2.0,
        rect.y0 as f32 + h as f32 / 2.0,
    );
    for (mesh, color) in meshes {
        let cam: Vec<Vec3> = mesh.vertices.iter().map(|v| r * (*v - center)).collect();
        for f in &mesh.faces {
            let idx = |i: u32| cam.get(i as usize).copied();
            let (Some(a), Some(b), Some(c)) = (idx(f[0]), idx(f[1]), idx(f[2])) else {
                continue;
            };
            let n = (b - a).cross(c - a).normalize_or_zero();
            if n == Vec3::ZERO || !n.is_finite() {
                continue;
            }
            let shade = 0.3 + 0.7 * n.dot(light).abs();
            let col = color.map(|v| (v as f32 * shade).round().clamp(0.0, 255.0) as u8);
            let px = |p: Vec3| [cx + p.x * scale, cy - p.y * scale, p.z];
            let (p0, p1, p2) = (px(a), px(b), px(c));
            fill_triangle(img, rect, &mut zbuf, [p0, p1, p2], col);
        }
    }
}

/// Fill one screen triangle (`[x, y, depth]` corners) with depth test against `zbuf`
/// (`rect`-sized, row-major; larger depth is nearer).
fn fill_triangle(img: &mut RgbImage, rect: Rect, zbuf: &mut [f32], t: [[f32; 3]; 3], col: Rgb) {
    let w = rect.x1 - rect.x0;
    let [p0, p1, p2] = t;
    let area = (p1[0] - p0[0]) * (p2[1] - p0[1]) - (p2[0] - p0[0]) * (p1[1] - p0[1]);
    if area.abs() < 1e-9 || !area.is_finite() {
        return;
    }
    let xs = [p0[0], p1[0], p2[0]];
    let ys = [p0[1], p1[1], p2[1]];
    let lo = |v: [f32; 3]| v.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = |v: [f32; 3]| v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let x0 = (lo(xs).floor() as i64).max(rect.x0);
    let x1 = (hi(xs).ceil() as i64).min(rect.x1 - 1);
    let y0 = (lo(ys).floor() as i64).max(rect.y0);
    let y1 = (hi(ys).ceil() as i64).min(rect.y1 - 1);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (fx, fy) = (x as f32 + 0.5, y as f32 + 0.5);
            let w0 = ((p1[0] - fx) * (p2[1] - fy) - (p2[0] - fx) * (p1[1] - fy)) / area;
            let w1 = ((p2[0] - fx) * (p0[1] - fy) - (p0[0] - fx) * (p2[1] - fy)) / area;
            let w2 = 1.0 - w0 - w1;
            if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                continue;
            }
            let z = w0 * p0[2] + w1 * p1[2] + w2 * p2[2];
            let k = ((y - rect.y0) * w + (x - rect.x0)) as usize;
            if z > zbuf[k] {
                zbuf[k] = z;
                img.blend(x, y, col, 1.0);
            }
        }
    }
}

/// One row of a grasp sheet: a title, the object mesh and the posed hand, both in the object
/// frame.
pub struct GraspPanel<'a> {
    /// Row title (drawn above the row).
    pub title: String,
    /// The object.
    pub object: &'a Mesh,
    /// The posed hand.
    pub hand: &'a Mesh,
}

const BG: Rgb = [236, 236, 236];
const CELL: Rgb = [255, 255, 255];
const OBJECT: Rgb = [150, 160, 175];
const HAND: Rgb = [222, 150, 110];
const TEXT: Rgb = [40, 40, 40];

/// The three view directions of a grasp row around the hand's outward direction `out` (from
/// the object towards the hand): from outside and above, and turned 75° to either side.
pub fn grasp_cameras(out: Vec3) -> [Camera; 3] {
    let out = out.normalize_or_zero();
    let out = if out == Vec3::ZERO { Vec3::Y } else { out };
    let side = out.any_orthonormal_vector();
    let axis = if out.cross(Vec3::Y).length_squared() > 1e-4 {
        Vec3::Y
    } else {
        side
    };
    let turn = |a: f32| glam::Quat::from_axis_angle(axis, a) * out;
    [
        Camera::looking_from(out + 0.4 * Vec3::Y),
        Camera::looking_from(turn(1.3) + 0.3 * Vec3::Y),
        Camera::looking_from(turn(-1.3) + 0.3 * Vec3::Y),
    ]
}

/// The faces of `mesh` whose bounding box reaches into the ball (`center`, `radius`).
fn crop(mesh: &Mesh, center: Vec3, radius: f32) -> Mesh {
    let faces = mesh
        .faces
        .iter()
        .filter(|f| {
            let v: Vec<Vec3> = f
                .iter()
                .filter_map(|&i| mesh.vertices.get(i as usize).copied())
                .collect();
            if v.len() < 3 {
                return false;
            }
            let lo = v[0].min(v[1]).min(v[2]);
            let hi = v[0].max(v[1]).max(v[2]);
            center.clamp(lo, hi).distance(center) <= radius
        })
        .copied()
        .collect();
    Mesh {
        vertices: mesh.vertices.clone(),
        faces,
    }
}

/// The direction from the object's closest surface point towards `center` (flipped when
/// `center` is inside the object); `None` when the mesh cannot be queried or `center` lies on
/// the surface.
fn outward(mesh: &Mesh, center: Vec3) -> Option<Vec3> {
    let q = crate::geom::mesh_query::MeshQuery::new(mesh).ok()?;
    let d = center - q.closest_point(center);
    let d = if q.signed_distance(center) < 0.0 {
        -d
    } else {
        d
    };
    (d.length() > 1e-5).then_some(d)
}

/// Area-weighted centroid of the faces of `mesh` (`None` without faces).
fn centroid(mesh: &Mesh) -> Option<Vec3> {
    let (mut sum, mut area) = (Vec3::ZERO, 0.0f32);
    for f in &mesh.faces {
        let [a, b, c] = f.map(|i| mesh.vertices[i as usize]);
        let w = (b - a).cross(c - a).length() / 2.0;
        sum += w * (a + b + c) / 3.0;
        area += w;
    }
    (area > 0.0).then(|| sum / area)
}

/// One row per panel (title above), three `cell`-pixel views each ([`grasp_cameras`] around the
/// direction from the nearby object towards the hand), framed on the hand: the hand's bounding
/// sphere fills 70 % of a cell and the object is cropped to the faces near it.
pub fn render_grasp_sheet(panels: &[GraspPanel<'_>], cell: u32) -> RgbImage {
    let cell = cell.clamp(64, 1024) as i64;
    let text = (cell / 110).max(1) as u32;
    let pad = 4 * text as i64;
    let title_h = GLYPH_H as i64 * text as i64 + 2 * pad;
    let cols = 3;
    let width = cols * (cell + pad) + pad;
    let height = panels.len().max(1) as i64 * (title_h + cell + pad) + pad;
    let mut img = RgbImage::new(width as u32, height as u32, BG);
    for (i, panel) in panels.iter().enumerate() {
        let top = pad + i as i64 * (title_h + cell + pad);
        let title_clip = Rect::new(pad, top, width - 2 * pad, title_h);
        let max_chars = ((width - 2 * pad) / (6 * text as i64)).max(1) as usize;
        let title: String = panel.title.chars().take(max_chars).collect();
        draw_text(&mut img, pad, top + pad, &title, text, TEXT, title_clip);
        let (lo, hi) = panel.hand.bounds().unwrap_or((Vec3::ZERO, Vec3::ZERO));
        let center = (lo + hi) / 2.0;
        let radius = ((hi - lo).length() / 2.0).max(0.02);
        let scale = 0.7 * cell as f32 / (2.0 * radius);
        let near = crop(panel.object, center, 1.6 * radius);
        let out = outward(panel.object, center)
            .unwrap_or_else(|| centroid(&near).map_or(Vec3::Y, |c| center - c));
        for (c, camera) in grasp_cameras(out).iter().enumerate() {
            let rect = Rect::new(pad + c as i64 * (cell + pad), top + title_h, cell, cell);
            img.fill_rect(rect, CELL);
            draw_meshes(
                &mut img,
                rect,
                &[(&near, OBJECT), (panel.hand, HAND)],
                *camera,
                center,
                scale,
            );
        }
    }
    img
}
