use glam::Vec3;
use proptest::prelude::*;

use super::*;

/// The axis-aligned box `[-h, h]³` as 8 vertices and 12 outward (counter-clockwise) triangles.
pub(crate) fn box_mesh(h: Vec3) -> Mesh {
    let vertices = (0..8)
        .map(|i| {
            Vec3::new(
                if i & 1 == 0 { -h.x } else { h.x },
                if i & 2 == 0 { -h.y } else { h.y },
                if i & 4 == 0 { -h.z } else { h.z },
            )
        })
        .collect();
    let faces = vec![
        [0, 2, 1],
        [1, 2, 3], // z = −h
        [4, 5, 6],
        [5, 7, 6], // z = +h
        [0, 1, 4],
        [1, 5, 4], // y = −h
        [2, 6, 3],
        [3, 6, 7], // y = +h
        [0, 4, 2],
        [2, 4, 6], // x = −h
        [1, 3, 5],
        [3, 7, 5], // x = +h
    ];
    Mesh { vertices, faces }
}

fn unit_box() -> Mesh {
    box_mesh(Vec3::splat(0.5))
}

/// Analytic signed distance of the box `[-0.5, 0.5]³`.
fn box_sdf(p: Vec3) -> f32 {
    let q = p.abs() - Vec3::splat(0.5);
    q.max(Vec3::ZERO).length() + q.max_element().min(0.0)
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() < 1e-5
}

#[test]
fn unit_box_is_watertight_and_distances_match_hand_computed_values() {
    let q = MeshQuery::new(&unit_box()).unwrap();
    assert!(q.is_watertight());
    let cases = [
        (Vec3::ZERO, -0.5),
        (Vec3::new(0.4, 0.0, 0.0), -0.1),
        (Vec3::new(0.4, 0.4, 0.4), -0.1),
        (Vec3::new(0.0, -0.45, 0.2), -0.05),
        (Vec3::new(1.0, 0.0, 0.0), 0.5),
        (Vec3::new(0.0, 0.0, -0.6), 0.1),
        (Vec3::new(1.0, 1.0, 0.0), 0.5f32.sqrt()),
        (Vec3::splat(1.0), 0.75f32.sqrt()),
        (Vec3::new(-0.5, 0.2, 0.1), 0.0),
        (Vec3::splat(0.5), 0.0),
    ];
    for (p, expected) in cases {
        assert!(
            close(q.signed_distance(p), expected),
            "{p}: {} vs {expected}",
            q.signed_distance(p)
        );
        assert!(close(q.distance(p), expected.abs()), "{p}");
    }
}

#[test]
fn closest_points_on_the_unit_box() {
    let q = MeshQuery::new(&unit_box()).unwrap();
    let cases = [
        (Vec3::splat(1.0), Vec3::splat(0.5)),
        (Vec3::new(2.0, 0.1, -0.2), Vec3::new(0.5, 0.1, -0.2)),
        (Vec3::new(0.1, 0.45, 0.0), Vec3::new(0.1, 0.5, 0.0)),
        (Vec3::new(1.0, -1.0, 0.3), Vec3::new(0.5, -0.5, 0.3)),
    ];
    for (p, expected) in cases {
        assert!(q.closest_point(p).distance(expected) < 1e-5, "{p}");
    }
}

#[test]
fn project_gives_outward_normals_inside_and_outside() {
    let q = MeshQuery::new(&unit_box()).unwrap();
    let out = q.project(Vec3::new(1.0, 0.1, 0.0)).unwrap();
    assert!(out.normal.distance(Vec3::X) < 1e-5);
    assert!(close(out.signed_distance, 0.5));
    let inside = q.project(Vec3::new(0.0, 0.42, 0.1)).unwrap();
    assert!(inside.normal.distance(Vec3::Y) < 1e-5);
    assert!(close(inside.signed_distance, -0.08));
    let on = q.project(Vec3::new(0.1, 0.2, 0.5)).unwrap();
    assert!(on.normal.distance(Vec3::Z) < 1e-5);
    assert!(q.project(Vec3::NAN).is_none());
}

#[test]
fn inside_out_box_is_flipped() {
    let mut m = unit_box();
    for f in &mut m.faces {
        f.swap(0, 1);
    }
    let q = MeshQuery::new(&m).unwrap();
    assert!(q.is_watertight());
    assert!(close(q.signed_distance(Vec3::ZERO), -0.5));
    assert!(close(q.signed_distance(Vec3::new(0.0, 2.0, 0.0)), 1.5));
}

#[test]
fn unshared_vertices_are_merged_into_a_watertight_mesh() {
    let m = unit_box();
    let soup = Mesh {
        vertices: m
            .faces
            .iter()
            .flat_map(|f| f.map(|i| m.vertices[i as usize]))
            .collect(),
        faces: (0..m.faces.len() as u32)
            .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
            .collect(),
    };
    let q = MeshQuery::new(&soup).unwrap();
    assert!(q.is_watertight());
    assert!(close(q.signed_distance(Vec3::new(0.3, 0.0, 0.0)), -0.2));
}

#[test]
fn open_box_falls_back_to_the_winding_number() {
    let mut m = unit_box();
    m.faces.drain(2..4); // remove the z = +h face
    let q = MeshQuery::new(&m).unwrap();
    assert!(!q.is_watertight());
    assert!((q.winding_number(Vec3::ZERO) - 5.0 / 6.0).abs() < 1e-6);
    assert!(close(q.signed_distance(Vec3::ZERO), -0.5));
    assert!(close(q.signed_distance(Vec3::new(0.0, 0.0, -0.3)), -0.2));
    assert!(close(q.signed_distance(Vec3::new(0.0, 0.0, -0.8)), 0.3));
    assert!(close(q.signed_distance(Vec3::new(1.0, 0.0, 0.0)), 0.5));
    // Far above the hole the point is outside.
    assert!(q.signed_distance(Vec3::new(0.0, 0.0, 2.0)) > 0.0);
}

#[test]
fn non_manifold_duplicate_face_uses_the_fallback() {
    let mut m = unit_box();
    m.faces.push(m.faces[0]);
    let q = MeshQuery::new(&m).unwrap();
    assert!(!q.is_watertight());
    assert!(close(q.signed_distance(Vec3::new(0.1, 0.0, 0.0)), -0.4));
    assert!(close(q.signed_distance(Vec3::new(0.0, 3.0, 0.0)), 2.5));
}

#[test]
fn invalid_meshes_are_errors() {
    let empty = Mesh {
        vertices: vec![],
        faces: vec![],
    };
    assert_eq!(
        MeshQuery::new(&empty).unwrap_err(),
        MeshQueryError::NoVertices
    );
    let no_faces = Mesh {
        vertices: vec![Vec3::ZERO],
        faces: vec![],
    };
    assert_eq!(
        MeshQuery::new(&no_faces).unwrap_err(),
        MeshQueryError::NoFaces
    );
    let out_of_range = Mesh {
        vertices: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
        faces: vec![[0, 1, 3]],
    };
    assert!(matches!(
        MeshQuery::new(&out_of_range).unwrap_err(),
        MeshQueryError::IndexOutOfRange {
            face: 0,
            index: 3,
            ..
        }
    ));
    let nan = Mesh {
        vertices: vec![Vec3::ZERO, Vec3::X, Vec3::new(f32::NAN, 0.0, 0.0)],
        faces: vec![[0, 1, 2]],
    };
    assert_eq!(
        MeshQuery::new(&nan).unwrap_err(),
        MeshQueryError::NonFiniteVertex(2)
    );
    let collinear = Mesh {
        vertices: vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0, Vec3::X],
        faces: vec![[0, 1, 2], [0, 1, 3], [1, 1, 2]],
    };
    assert_eq!(
        MeshQuery::new(&collinear).unwrap_err(),
        MeshQueryError::Degenerate
    );
}

#[test]
fn single_triangle_is_a_valid_open_mesh() {
    let m = Mesh {
        vertices: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
        faces: vec![[0, 1, 2]],
    };
    let q = MeshQuery::new(&m).unwrap();
    assert!(!q.is_watertight());
    assert!(close(q.signed_distance(Vec3::new(0.2, 0.2, -0.3)), 0.3));
    assert!(close(q.distance(Vec3::new(0.2, 0.2, 0.3)), 0.3));
    assert!(q.distance(Vec3::NAN).is_nan());
}

proptest! {
    #[test]
    fn box_signed_distance_matches_the_analytic_sdf(
        x in -1.5f32..1.5, y in -1.5f32..1.5, z in -1.5f32..1.5
    ) {
        let q = MeshQuery::new(&unit_box()).unwrap();
        let p = Vec3::new(x, y, z);
        let expected = box_sdf(p);
        prop_assert!((q.signed_distance(p) - expected).abs() < 1e-5,
            "{p}: {} vs {expected}", q.signed_distance(p));
        prop_assert!((q.closest_point(p).distance(p) - expected.abs()).abs() < 1e-5);
        prop_assert!((q.winding_number(p).abs() >= 0.5) == (expected < 0.0) || expected.abs() < 1e-4);
    }
}

#[test]
fn closed_cycles_are_told_from_open_and_flipped_meshes() {
    use crate::geom::shapes::centered_box;
    let closed = centered_box(Vec3::splat(0.1));
    let q = MeshQuery::new(&closed).unwrap();
    assert!(q.is_watertight() && q.is_closed_cycle());
    // Two overlapping closed boxes: not watertight (non-manifold as one mesh), still a cycle.
    let mut two = closed.clone();
    let n = two.vertices.len() as u32;
    two.vertices.extend(
        closed
            .vertices
            .iter()
            .map(|v| *v + Vec3::new(0.05, 0.0, 0.0)),
    );
    two.faces
        .extend(closed.faces.iter().map(|f| f.map(|i| i + n)));
    let q = MeshQuery::new(&two).unwrap();
    assert!(q.is_closed_cycle());
    // Without one face: open.
    let mut open = closed.clone();
    open.faces.pop();
    assert!(!MeshQuery::new(&open).unwrap().is_closed_cycle());
    // One face flipped: closed but not a cycle.
    let mut flipped = closed.clone();
    flipped.faces[0].swap(1, 2);
    assert!(!MeshQuery::new(&flipped).unwrap().is_closed_cycle());
}
