use super::*;
use crate::geom::shapes::Shape;
use crate::scene::{KINEMATIC_CHAINS, TOES, WRISTS};

fn walker() -> (Person, f64) {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo/scene.toml");
    let s = crate::io::read_scene(&p).expect("bundled demo scene");
    (s.persons[0].clone(), s.fps)
}

fn bone_lengths(p: &Person, t: usize) -> Vec<f32> {
    chain_bones(p, t, [0, 1, 2, 3, 4])
}

/// Bone lengths chain by chain in the given chain order (`[1, 0, 2, 4, 3]` swaps left and
/// right, as mirroring does).
fn chain_bones(p: &Person, t: usize, order: [usize; 5]) -> Vec<f32> {
    order
        .iter()
        .map(|c| KINEMATIC_CHAINS[*c])
        .flat_map(|c| {
            c.windows(2)
                .map(|w| (p.joint(t, w[1]) - p.joint(t, w[0])).length())
        })
        .collect()
}

fn check(gt: &GroundTruth, clip: &Person) {
    let q = MeshQuery::new(&gt.scene.mesh).unwrap();
    // Each bone's length range over the clip (resampling makes it vary by a few mm).
    // A mirrored partner has the clip's left bones on its right: accept either side.
    let per_frame: Vec<Vec<f32>> = (0..clip.frames())
        .flat_map(|t| [bone_lengths(clip, t), chain_bones(clip, t, [1, 0, 2, 4, 3])])
        .collect();
    let range: Vec<(f32, f32)> = (0..per_frame[0].len())
        .map(|b| {
            per_frame
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), f| {
                    (lo.min(f[b]), hi.max(f[b]))
                })
        })
        .collect();
    let mut contact_frames = 0;
    for (i, person) in gt.scene.persons.iter().enumerate() {
        for t in 0..person.frames() {
            // No limb stretched: bone lengths as in the clip.
            for (a, (lo, hi)) in bone_lengths(person, t).iter().zip(&range) {
                assert!(
                    *a > lo - 1e-3 && *a < hi + 1e-3,
                    "person {i} frame {t}: bone {a} outside [{lo}, {hi}]"
                );
            }
            for (h, wrist) in WRISTS.iter().enumerate() {
                if gt.contact[i][h][t] {
                    contact_frames += 1;
                    let w =
                        gt.scene.object.poses[t].inverse_transform_point(person.joint(t, *wrist));
                    let d = q.distance(w);
                    assert!(
                        d < 0.01,
                        "{:?} person {i} hand {h} frame {t}: wrist {d} m off the surface",
                        gt.scene.persons.len()
                    );
                }
            }
        }
        // Feet on the ground.
        let lowest = (0..person.frames())
            .flat_map(|t| TOES.iter().map(move |j| person.joint(t, *j).y))
            .fold(f32::INFINITY, f32::min);
        assert!((-0.01..0.06).contains(&lowest), "lowest toe {lowest}");
    }
    assert!(contact_frames > 0);
    // The object never goes below the ground.
    for p in &gt.scene.object.poses {
        assert!(p.translation.y >= 0.0);
    }
}

fn box_mesh() -> Mesh {
    Shape::Box {
        size: [0.5, 0.35, 0.4],
    }
    .mesh()
}

#[test]
fn every_layout_passes_its_sanity_checks() {
    let (clip, fps) = walker();
    let table = Shape::Table {
        size: [1.6, 0.05, 0.9],
        height: 0.75,
        leg: 0.05,
    }
    .mesh();
    for (layout, mesh, persons) in [
        (Layout::SideBySide, box_mesh(), 2),
        (Layout::FrontBack, box_mesh(), 2),
        (Layout::Handover, box_mesh(), 2),
        (Layout::Group, table.clone(), 4),
    ] {
        let p = ComposeParams {
            layout,
            persons,
            ..Default::default()
        };
        let clips = [clip.clone(), clip.clone()];
        let gt = compose(&clips, fps, &mesh, &p, 7).unwrap();
        assert_eq!(gt.scene.persons.len(), persons, "{layout:?}");
        check(&gt, &clip);
    }
    let p = ComposeParams {
        layout: Layout::Group,
        persons: 3,
        ..Default::default()
    };
    let gt = compose(std::slice::from_ref(&clip), fps, &table, &p, 1).unwrap();
    assert_eq!(gt.scene.persons.len(), 3);
    check(&gt, &clip);
}

#[test]
fn handover_overlaps_briefly_and_covers_the_motion() {
    let (clip, fps) = walker();
    let p = ComposeParams {
        layout: Layout::Handover,
        ..Default::default()
    };
    let gt = compose(&[clip.clone(), clip.clone()], fps, &box_mesh(), &p, 3).unwrap();
    let a = &gt.contact[0][0];
    let b = &gt.contact[1][1];
    let overlap = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    assert_eq!(overlap, (0.5 * fps).round() as usize);
    let a_end = a.iter().rposition(|c| *c).unwrap();
    let b_start = b.iter().position(|c| *c).unwrap();
    assert!(b_start < a_end);
    assert!(b[b.len() - 1], "B holds the object at the end");
}

#[test]
fn deterministic_per_seed() {
    let (clip, fps) = walker();
    let p = ComposeParams::default();
    let a = compose(std::slice::from_ref(&clip), fps, &box_mesh(), &p, 5).unwrap();
    let b = compose(std::slice::from_ref(&clip), fps, &box_mesh(), &p, 5).unwrap();
    let c = compose(std::slice::from_ref(&clip), fps, &box_mesh(), &p, 6).unwrap();
    assert_eq!(a, b);
    assert_ne!(a.scene.persons, c.scene.persons);
}

#[test]
fn bad_inputs_are_errors() {
    let (clip, fps) = walker();
    let mut short = clip.clone();
    short.joints.truncate(10 * NUM_BODY_JOINTS);
    let p = ComposeParams::default();
    assert!(matches!(
        compose(&[short], fps, &box_mesh(), &p, 0),
        Err(ComposeError::TooShort { .. })
    ));
    let p = ComposeParams {
        layout: Layout::Handover,
        ..Default::default()
    };
    assert!(matches!(
        compose(std::slice::from_ref(&clip), fps, &box_mesh(), &p, 0),
        Err(ComposeError::Clips { .. })
    ));
    let p = ComposeParams {
        layout: Layout::Group,
        persons: 5,
        ..Default::default()
    };
    assert!(matches!(
        compose(std::slice::from_ref(&clip), fps, &box_mesh(), &p, 0),
        Err(ComposeError::Param { .. })
    ));
    let wide = Shape::Box {
        size: [2.0, 0.3, 1.9],
    }
    .mesh();
    assert!(matches!(
        compose(&[clip], fps, &wide, &ComposeParams::default(), 0),
        Err(ComposeError::Object(_))
    ));
}

#[test]
fn group_carriers_keep_their_distance() {
    let (clip, fps) = walker();
    // A shallow table: two carriers on the long sides, two at the ends.
    let table = Shape::Table {
        size: [1.1, 0.05, 0.7],
        height: 0.75,
        leg: 0.05,
    }
    .mesh();
    let p = ComposeParams {
        layout: Layout::Group,
        persons: 4,
        ..Default::default()
    };
    let gt = compose(std::slice::from_ref(&clip), fps, &table, &p, 2).unwrap();
    check(&gt, &clip);
    let pene = crate::metrics::collision::inter_penetration(&gt.scene.persons).unwrap();
    assert!(
        pene < 5.0,
        "ground-truth carriers overlap in {pene} % of frames"
    );
}

#[test]
fn wrists_sit_5_mm_outside_vertical_faces() {
    let mesh = box_mesh();
    let q = MeshQuery::new(&mesh).unwrap();
    let (lo, hi) = q.bounds();
    let mid = 0.5 * (lo + hi);
    // A grasp point on the −x face goes 5 mm out along −x (not up along the face).
    let t = surface_target(&q, Vec3::new(lo.x, mid.y, mid.z));
    let want = Vec3::new(lo.x - WRIST_CLEARANCE, mid.y, mid.z);
    assert!(t.distance(want) < 1e-5, "{t} instead of {want}");
    // Composed scenes (the mesh as placed in the scene): every contact frame's wrist is
    // 5 mm ± 1 mm outside the box.
    let (clip, fps) = walker();
    for layout in [Layout::SideBySide, Layout::Handover] {
        let p = ComposeParams {
            layout,
            ..Default::default()
        };
        let gt = compose(&[clip.clone(), clip.clone()], fps, &mesh, &p, 7).unwrap();
        let q = MeshQuery::new(&gt.scene.mesh).unwrap();
        let mut frames = 0;
        for (i, person) in gt.scene.persons.iter().enumerate() {
            for (h, wrist) in WRISTS.iter().enumerate() {
                for t in (0..person.frames()).filter(|&t| gt.contact[i][h][t]) {
                    let w =
                        gt.scene.object.poses[t].inverse_transform_point(person.joint(t, *wrist));
                    let d = q.signed_distance(w);
                    assert!(
                        (d - WRIST_CLEARANCE).abs() < 1e-3,
                        "{layout:?} person {i} hand {h} frame {t}: wrist {d} m from the surface"
                    );
                    frames += 1;
                }
            }
        }
        assert!(frames > 0, "{layout:?}");
    }
}
