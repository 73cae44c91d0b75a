//! Procedural object meshes for benchmarks and augmentation sweeps: box, table, stool, chair and
//! barrel, each a union of closed parts (boxes, cylinders) in the object's canonical frame
//! (y up, resting on y = 0, centred on the y axis); [`canonicalize`] brings a loaded mesh into
//! that frame.

use crate::scene::Mesh;
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// A procedural object and its dimensions (metres).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Shape {
    /// A closed box of full extents `size` (x, y, z).
    Box {
        /// Full extents.
        size: [f32; 3],
    },
    /// A table: a top of `size` (x, thickness, z) at `height`, four square legs.
    Table {
        /// Top extents (x, thickness y, z).
        size: [f32; 3],
        /// Height of the top surface.
        height: f32,
        /// Leg side length.
        leg: f32,
    },
    /// A square stool: seat of side `side` at `height`, four legs.
    Stool {
        /// Seat side.
        side: f32,
        /// Seat height.
        height: f32,
        /// Leg side length.
        leg: f32,
    },
    /// A chair: a stool with a back rest of `back` height.
    Chair {
        /// Seat side.
        side: f32,
        /// Seat height.
        height: f32,
        /// Back rest height above the seat.
        back: f32,
    },
    /// A barrel: a closed cylinder of `radius` and `height` with `segments` sides.
    Barrel {
        /// Radius.
        radius: f32,
        /// Height.
        height: f32,
        /// Number of sides (≥ 3).
        segments: u32,
    },
}

impl Shape {
    /// Check the dimensions: `Err(message)` when one is not positive and finite.
    pub fn check(&self) -> Result<(), String> {
        let dims: Vec<f32> = match self {
            Shape::Box { size } => size.to_vec(),
            Shape::Table { size, height, leg } => vec![size[0], size[1], size[2], *height, *leg],
            Shape::Stool { side, height, leg } => vec![*side, *height, *leg],
            Shape::Chair { side, height, back } => vec![*side, *height, *back],
            Shape::Barrel {
                radius,
                height,
                segments,
            } => {
                if *segments < 3 {
                    return Err(format!("`segments` is {segments}, needs at least 3"));
                }
                vec![*radius, *height]
            }
        };
        if dims.iter().all(|d| d.is_finite() && *d > 0.0) {
            Ok(())
        } else {
            Err(format!("every dimension must be positive: {dims:?}"))
        }
    }

    /// The mesh of this shape.
    pub fn mesh(&self) -> Mesh {
        let mut m = Mesh {
            vertices: Vec::new(),
            faces: Vec::new(),
        };
        match *self {
            Shape::Box { size } => {
                let s = Vec3::from(size);
                add_box(&mut m, Vec3::new(0.0, s.y * 0.5, 0.0), s);
            }
            Shape::Table { size, height, leg } => {
                let s = Vec3::from(size);
                add_box(&mut m, Vec3::new(0.0, height - s.y * 0.5, 0.0), s);
                add_legs(&mut m, s.x, s.z, height - s.y, leg);
            }
            Shape::Stool { side, height, leg } => {
                let t = 0.04;
                add_box(
                    &mut m,
                    Vec3::new(0.0, height - t * 0.5, 0.0),
                    Vec3::new(side, t, side),
                );
                add_legs(&mut m, side, side, height - t, leg);
            }
            Shape::Chair { side, height, back } => {
                let t = 0.04;
                let leg = 0.04;
                add_box(
                    &mut m,
                    Vec3::new(0.0, height - t * 0.5, 0.0),
                    Vec3::new(side, t, side),
                );
                add_legs(&mut m, side, side, height - t, leg);
                add_box(
                    &mut m,
                    Vec3::new(0.0, height + back * 0.5, -side * 0.5 + t * 0.5),
                    Vec3::new(side, back, t),
                );
            }
            Shape::Barrel {
                radius,
                height,
                segments,
            } => add_cylinder(&mut m, radius, height, segments),
        }
        m
    }
}

fn add_legs(m: &mut Mesh, sx: f32, sz: f32, h: f32, leg: f32) {
    let (x, z) = ((sx - leg) * 0.5, (sz - leg) * 0.5);
    for (px, pz) in [(-x, -z), (x, -z), (-x, z), (x, z)] {
        add_box(m, Vec3::new(px, h * 0.5, pz), Vec3::new(leg, h, leg));
    }
}

/// A closed box centred at the origin with half extents `half` (8 vertices, 12 outward
/// triangles).
pub fn centered_box(half: Vec3) -> Mesh {
    let mut m = Mesh {
        vertices: Vec::new(),
        faces: Vec::new(),
    };
    add_box(&mut m, Vec3::ZERO, half * 2.0);
    m
}

/// Append a closed box centred at `c` with full extents `s` (counter-clockwise from outside).
pub fn add_box(m: &mut Mesh, c: Vec3, s: Vec3) {
    let base = m.vertices.len() as u32;
    let h = s * 0.5;
    for i in 0..8 {
        m.vertices.push(
            c + Vec3::new(
                if i & 1 == 0 { -h.x } else { h.x },
                if i & 2 == 0 { -h.y } else { h.y },
                if i & 4 == 0 { -h.z } else { h.z },
            ),
        );
    }
    const F: [[u32; 3]; 12] = [
        [0, 4, 6],
        [0, 6, 2],
        [1, 3, 7],
        [1, 7, 5],
        [0, 1, 5],
        [0, 5, 4],
        [2, 6, 7],
        [2, 7, 3],
        [0, 2, 3],
        [0, 3, 1],
        [4, 5, 7],
        [4, 7, 6],
    ];
    m.faces
        .extend(F.iter().map(|f| [base + f[0], base + f[1], base + f[2]]));
}

fn add_cylinder(m: &mut Mesh, r: f32, h: f32, n: u32) {
    let base = m.vertices.len() as u32;
    for k in 0..n {
        let a = std::f32::consts::TAU * k as f32 / n as f32;
        let (x, z) = (r * a.cos(), -r * a.sin());
        m.vertices.push(Vec3::new(x, 0.0, z));
        m.vertices.push(Vec3::new(x, h, z));
    }
    let bottom = base + 2 * n;
    let top = bottom + 1;
    m.vertices.push(Vec3::ZERO);
    m.vertices.push(Vec3::new(0.0, h, 0.0));
    for k in 0..n {
        let (b0, t0) = (base + 2 * k, base + 2 * k + 1);
        let (b1, t1) = (base + 2 * ((k + 1) % n), base + 2 * ((k + 1) % n) + 1);
        m.faces.push([b0, b1, t1]);
        m.faces.push([b0, t1, t0]);
        m.faces.push([bottom, b1, b0]);
        m.faces.push([top, t0, t1]);
    }
}

/// Bring a mesh into the canonical object frame: y up, resting on y = 0, centred in x and z.
pub fn canonicalize(mut mesh: Mesh, z_up: bool) -> Mesh {
    if z_up {
        // (x, y, z) z-up → (x, z, −y) y-up.
        for v in &mut mesh.vertices {
            *v = Vec3::new(v.x, v.z, -v.y);
        }
    }
    if let Some((lo, hi)) = mesh.bounds() {
        let shift = Vec3::new(-(lo.x + hi.x) * 0.5, -lo.y, -(lo.z + hi.z) * 0.5);
        for v in &mut mesh.vertices {
            *v += shift;
        }
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Signed volume by the divergence theorem: positive for outward (CCW) winding.
    fn volume(m: &Mesh) -> f32 {
        m.faces
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| m.vertices[i as usize]);
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    #[test]
    fn box_volume_and_bounds() {
        let m = Shape::Box {
            size: [0.5, 0.3, 0.4],
        }
        .mesh();
        assert!((volume(&m) - 0.06).abs() < 1e-6);
        let (lo, hi) = m.bounds().unwrap();
        assert!((lo - Vec3::new(-0.25, 0.0, -0.2)).length() < 1e-6);
        assert!((hi - Vec3::new(0.25, 0.3, 0.2)).length() < 1e-6);
    }

    #[test]
    fn table_volume_is_top_plus_legs() {
        let m = Shape::Table {
            size: [1.2, 0.05, 0.8],
            height: 0.75,
            leg: 0.05,
        }
        .mesh();
        let expected = 1.2 * 0.05 * 0.8 + 4.0 * 0.05 * 0.05 * 0.7;
        assert!((volume(&m) - expected).abs() < 1e-5, "{}", volume(&m));
        assert_eq!(m.bounds().unwrap().1.y, 0.75);
    }

    #[test]
    fn barrel_volume_approaches_the_cylinder() {
        let m = Shape::Barrel {
            radius: 0.3,
            height: 0.9,
            segments: 64,
        }
        .mesh();
        let exact = std::f32::consts::PI * 0.09 * 0.9;
        assert!(volume(&m) > 0.0);
        assert!((volume(&m) - exact).abs() / exact < 0.01);
    }

    #[test]
    fn every_shape_is_outward_and_checked() {
        for s in [
            Shape::Stool {
                side: 0.35,
                height: 0.58,
                leg: 0.04,
            },
            Shape::Chair {
                side: 0.45,
                height: 0.45,
                back: 0.45,
            },
        ] {
            s.check().unwrap();
            assert!(volume(&s.mesh()) > 0.0);
        }
        assert!(
            Shape::Box {
                size: [0.0, 1.0, 1.0]
            }
            .check()
            .is_err()
        );
        assert!(
            Shape::Barrel {
                radius: 0.3,
                height: 1.0,
                segments: 2
            }
            .check()
            .is_err()
        );
    }
}
