//! Scene-level grasp tests: bad inputs and their documented fallbacks, determinism whatever the
//! thread count, and that the optimisation lowers the energy of its initialisation.

use glam::{Quat, Vec3};

use super::setup::{
    GraspParams, INSIDE_TARGET, grasp_scene, hand_reach_fallback, inside_fallback, reach_fallback,
};
use super::{GraspInit, Grasps, NoteKind};
use crate::geom::sdf::{SdfGrid, SdfParams};
use crate::geom::shapes::centered_box;
use crate::motion::cylinder::Cylinders;
use crate::scene::Hand;
use crate::scene::phases::{ContactPhases, FrameRange, Interaction, Phase};
use crate::scene::{Mesh, NUM_BODY_JOINTS, ObjectTrack, Person, Pose, Scene};
use crate::seed::{GRASP_SURFACE_TAG, tagged};

/// Half extents of the test box (30 × 20 × 20 cm).
const HALF: Vec3 = Vec3::new(0.15, 0.1, 0.1);
const OBJECT: Vec3 = Vec3::new(0.0, 0.8, 0.3);
const T: usize = 40;

fn builtin() -> crate::hand::HandModels {
    crate::hand::HandModels::builtin().expect("builtin hands")
}

fn sdf_of(mesh: &Mesh) -> SdfGrid {
    let params = SdfParams {
        voxel: 0.01,
        refine: 2,
        ..SdfParams::default()
    };
    SdfGrid::bake(mesh, &params).expect("bake")
}

/// A person facing +z whose right wrist rests `offset` from the box's +x face centre (world),
/// the forearm pointing out along +x and slightly up; the left arm hangs.
fn person(offset: Vec3) -> Person {
    let wrist = OBJECT + Vec3::new(HALF.x, 0.0, 0.0) + offset;
    let mut joints = Vec::new();
    for t in 0..T {
        let sway = Vec3::new(0.0, 0.01 * (t as f32 * 0.7).sin(), 0.0);
        let mut f = vec![Vec3::new(0.5, 1.0, 0.3); NUM_BODY_JOINTS];
        f[16] = Vec3::new(0.7, 1.4, 0.3);
        f[17] = Vec3::new(0.3, 1.4, 0.3);
        f[18] = Vec3::new(0.6, 1.1, 0.3);
        f[20] = Vec3::new(0.3, 0.85, 0.3);
        f[21] = wrist + sway;
        f[19] = wrist + sway + Vec3::new(0.25, 0.1, 0.0);
        joints.extend(f);
    }
    Person {
        name: "p".into(),
        num_joints: NUM_BODY_JOINTS,
        joints,
        rotations: None,
    }
}

fn scene(mesh: Mesh, offset: Vec3) -> Scene {
    Scene {
        fps: 30.0,
        persons: vec![person(offset)],
        object: ObjectTrack {
            poses: vec![
                Pose {
                    rotation: Quat::IDENTITY,
                    translation: OBJECT,
                };
                T
            ],
        },
        mesh,
        repaired_frames: vec![],
    }
}

/// One right-hand phase whose contact is `contact` (observed on all its frames).
fn phases(contact: FrameRange) -> ContactPhases {
    let phase = Phase {
        pre: FrameRange::new(contact.start.saturating_sub(5), contact.start),
        contact,
        post: FrameRange::new(contact.end, (contact.end + 5).min(T)),
        observed: contact.frames().collect(),
        interaction: Interaction::Single,
    };
    ContactPhases {
        frames: T,
        moving: vec![false; T],
        segments: vec![],
        hands: vec![[vec![], vec![phase]]],
    }
}

fn small(steps: usize) -> GraspParams {
    GraspParams {
        steps,
        frames: 2,
        perturbations: 2,
        samples: 400,
        ..GraspParams::default()
    }
}

fn run(scene: &Scene, phases: &ContactPhases, sdf: &SdfGrid, p: &GraspParams) -> Grasps {
    grasp_scene(scene, phases, sdf, p, &builtin(), 7, &|_, _| {
        indicatif::ProgressBar::hidden()
    })
    .expect("grasp_scene")
}

#[test]
fn a_phase_shorter_than_min_frames_is_skipped_with_a_note() {
    let mesh = centered_box(HALF);
    let sdf = sdf_of(&mesh);
    let s = scene(mesh, Vec3::new(0.04, 0.0, 0.0));
    let g = run(&s, &phases(FrameRange::new(10, 12)), &sdf, &small(50));
    assert!(g.grasps.is_empty());
    assert_eq!(g.notes.len(), 1);
    assert_eq!(g.notes[0].kind, NoteKind::Skipped);
    assert_eq!((g.notes[0].person, g.notes[0].hand), (0, Hand::Right));
    assert!(
        g.notes[0].message.contains("2 frames"),
        "{}",
        g.notes[0].message
    );
}

#[test]
fn a_cylinder_that_misses_the_object_is_moved_onto_it() {
    let mesh = centered_box(HALF);
    let sdf = sdf_of(&mesh);
    // The wrist 40 cm off the face: the cylinder (r 7 cm) cannot reach the box.
    let s = scene(mesh, Vec3::new(0.4, 0.0, 0.0));
    let g = run(&s, &phases(FrameRange::new(10, 30)), &sdf, &small(50));
    assert_eq!(g.grasps.len(), 1);
    let moved: Vec<_> = g
        .notes
        .iter()
        .filter(|n| n.kind == NoteKind::CylinderMoved)
        .collect();
    assert_eq!(moved.len(), 1, "{:?}", g.notes);
    // Drift still refers to the input wrist (object frame).
    let input = Vec3::new(HALF.x + 0.4, 0.0, 0.0);
    assert!(g.grasps[0].mean_wrist.distance(input) < 0.02);
}

/// Asserts that a fallback moved the cylinders by a translation: the mean axis keeps its
/// direction (`before` is the mean segment before the move).
fn assert_translated(before: &crate::motion::cylinder::Segment, after: &Cylinders) {
    let seg = after.mean_segment();
    let d0 = (before.upper - before.lower).normalize();
    assert!(d0.dot((seg.upper - seg.lower).normalize()) > 0.9999);
}

/// Asserts that `fallback` leaves the test cylinders of `wrist` and `arm` as they are.
fn assert_left_alone(wrist: Vec3, arm: Vec3, fallback: impl Fn(&mut Cylinders) -> Option<String>) {
    let mut c = super::bench::forearm_cylinders(wrist, arm, 4);
    let copy = c.clone();
    assert!(fallback(&mut c).is_none(), "wrist {wrist} arm {arm}");
    assert_eq!(c, copy);
}

#[test]
fn reach_fallback_puts_the_axis_within_half_a_radius_of_the_surface() {
    let mesh = centered_box(HALF);
    let sdf = sdf_of(&mesh);
    let wrist = Vec3::new(0.5, 0.0, 0.0);
    let mut c: Cylinders = super::bench::forearm_cylinders(wrist, Vec3::new(0.25, 0.0, 0.0), 4);
    let before = c.mean_segment();
    let msg = reach_fallback(&mut c, &sdf, 0.02).expect("moved");
    assert!(msg.contains("moved"), "{msg}");
    let seg = c.mean_segment();
    let closest = (0..=32)
        .map(|i| sdf.sample(seg.upper.lerp(seg.lower, i as f32 / 32.0)))
        .fold(f32::INFINITY, f32::min);
    assert!((closest - 0.035).abs() < 0.01, "closest {closest}");
    assert_translated(&before, &c);
    // A reaching cylinder is left alone.
    assert_left_alone(Vec3::new(0.2, 0.0, 0.0), Vec3::X * 0.25, |c| {
        reach_fallback(c, &sdf, 0.02)
    });
}

#[test]
fn hand_reach_fallback_brings_a_hand_pointing_away_onto_the_surface() {
    let mesh = centered_box(HALF);
    let sdf = sdf_of(&mesh);
    // Wrist 6 cm off the +x face, the forearm back through the box (the elbow 25 cm along −x):
    // the full axis crosses the object, so `reach_fallback` keeps it, but the hand's part
    // points away from the face.
    let wrist = Vec3::new(HALF.x + 0.06, 0.0, 0.0);
    let mut c: Cylinders = super::bench::forearm_cylinders(wrist, Vec3::new(-0.25, 0.0, 0.0), 4);
    assert!(reach_fallback(&mut c.clone(), &sdf, 0.02).is_none());
    let before = c.mean_segment();
    let msg = hand_reach_fallback(&mut c, &sdf, 0.035).expect("moved");
    assert!(msg.contains("hand-reach"), "{msg}");
    // The closest point of the hand's part (the wrist) now lies on the face, moved along −x.
    assert!(
        sdf.sample(c.mean_wrist).abs() < 0.003,
        "{}",
        sdf.sample(c.mean_wrist)
    );
    assert!((c.mean_wrist - wrist).normalize().dot(Vec3::NEG_X) > 0.99);
    assert_translated(&before, &c);
    // Within reach (3 cm off), the hand pointing at the box, or switched off: left alone.
    for (x, elbow, reach) in [
        (0.03, -0.25, 0.035),
        (0.06, 0.25, 0.035),
        (0.06, -0.25, 0.0),
    ] {
        let w = Vec3::new(HALF.x + x, 0.0, 0.0);
        assert_left_alone(w, Vec3::X * elbow, |c| hand_reach_fallback(c, &sdf, reach));
    }
}

#[test]
fn inside_fallback_moves_a_buried_wrist_just_outside_the_surface() {
    let mesh = centered_box(HALF);
    let sdf = sdf_of(&mesh);
    // Wrist 6 cm inside the +x face (9 cm from the centre along x), forearm out along +x.
    let wrist = Vec3::new(0.09, 0.0, 0.0);
    let mut c: Cylinders = super::bench::forearm_cylinders(wrist, Vec3::new(0.25, 0.0, 0.0), 4);
    let before = c.mean_segment();
    let msg = inside_fallback(&mut c, &sdf, 0.02).expect("moved");
    assert!(msg.contains("inside"), "{msg}");
    let s = sdf.sample(c.mean_wrist);
    assert!((s - INSIDE_TARGET).abs() < 0.003, "wrist sdf {s}");
    // Out through the nearest (+x) face, by a translation.
    assert!((c.mean_wrist - wrist).normalize().dot(Vec3::X) > 0.99);
    assert_translated(&before, &c);
    // 1 cm deep (under the 2 cm margin), outside, or switched off: left alone.
    for (w, margin) in [(0.14, 0.02), (0.2, 0.02), (0.09, 0.0)] {
        assert_left_alone(Vec3::new(w, 0.0, 0.0), Vec3::X * 0.25, |c| {
            inside_fallback(c, &sdf, margin)
        });
    }
}

#[test]
fn a_wrist_inside_the_object_is_moved_out_with_a_note() {
    let mesh = centered_box(HALF);
    let sdf = sdf_of(&mesh);
    // The wrist 8 cm inside the +x face.
    let s = scene(mesh.clone(), Vec3::new(-0.08, 0.0, 0.0));
    let g = run(&s, &phases(FrameRange::new(10, 30)), &sdf, &small(50));
    assert_eq!(g.grasps.len(), 1);
    let moved: Vec<_> = g
        .notes
        .iter()
        .filter(|n| n.kind == NoteKind::CylinderMoved)
        .collect();
    assert_eq!(moved.len(), 1, "{:?}", g.notes);
    assert!(moved[0].message.contains("inside"), "{}", moved[0].message);
    // The grasp's wrist ends outside the box; drift refers to the buried input wrist.
    let h = &g.grasps[0].h;
    assert!(sdf.sample(Vec3::new(h[3], h[4], h[5])) > 0.0);
    let input = Vec3::new(HALF.x - 0.08, 0.0, 0.0);
    assert!(g.grasps[0].mean_wrist.distance(input) < 0.02);
    // With the fallback off, no note.
    let off = GraspParams {
        inside_margin: 0.0,
        ..small(50)
    };
    let g = run(&s, &phases(FrameRange::new(10, 30)), &sdf, &off);
    assert!(g.notes.is_empty(), "{:?}", g.notes);
}

#[test]
fn an_open_box_with_a_degenerate_triangle_still_grasps() {
    // Remove the top face (a hole) and add a zero-area triangle: the SDF sign falls back to the
    // winding number and the degenerate face is ignored by the samples.
    let mut mesh = centered_box(HALF);
    let top: Vec<usize> = (0..mesh.faces.len())
        .filter(|&f| {
            mesh.faces[f]
                .iter()
                .all(|&v| (mesh.vertices[v as usize].y - HALF.y).abs() < 1e-6)
        })
        .collect();
    assert_eq!(top.len(), 2);
    for f in top.into_iter().rev() {
        mesh.faces.remove(f);
    }
    mesh.faces.push([0, 0, 1]);
    let sdf = sdf_of(&mesh);
    assert!(
        sdf.sample(Vec3::ZERO) < 0.0,
        "centre of the open box is inside"
    );
    let s = scene(mesh, Vec3::new(0.04, 0.0, 0.0));
    let g = run(&s, &phases(FrameRange::new(10, 30)), &sdf, &small(100));
    assert_eq!(g.grasps.len(), 1);
    assert!(g.grasps[0].energy.total.is_finite());
}

#[test]
fn same_seed_gives_the_same_grasps_whatever_the_thread_count() {
    let mesh = centered_box(HALF);
    let sdf = sdf_of(&mesh);
    let s = scene(mesh, Vec3::new(0.04, 0.0, 0.0));
    let ph = phases(FrameRange::new(10, 30));
    let p = small(150);
    let with = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| run(&s, &ph, &sdf, &p))
    };
    let one = with(1);
    let three = with(3);
    let bytes = |g: &Grasps| bincode::serde::encode_to_vec(g, bincode::config::standard()).unwrap();
    assert_eq!(bytes(&one), bytes(&three));
    assert_eq!(one.grasps.len(), 1);
}

#[test]
fn optimisation_lowers_the_energy_and_keeps_the_hand_near_the_cylinder() {
    let mesh = centered_box(HALF);
    let sdf = sdf_of(&mesh);
    let s = scene(mesh, Vec3::new(0.04, 0.0, 0.0));
    let ph = phases(FrameRange::new(10, 30));
    // The annealing alone: no settling or refinement of the winner.
    let bare = |steps| GraspParams {
        settle: super::settle::SettleParams {
            enabled: false,
            ..Default::default()
        },
        refine: super::refine::RefineParams {
            steps: 0,
            ..Default::default()
        },
        ..small(steps)
    };
    let short = run(&s, &ph, &sdf, &bare(1));
    let long = run(&s, &ph, &sdf, &bare(600));
    let (a, b) = (&short.grasps[0], &long.grasps[0]);
    assert!(
        b.energy.total < a.energy.total,
        "600 steps {} vs 1 step {}",
        b.energy.total,
        a.energy.total
    );
    assert!(b.inside_cylinder > 0.5, "inside {}", b.inside_cylinder);
    assert_eq!(b.init, GraspInit::Cylinder);
    assert!(b.energy.pen < 0.05, "pen {}", b.energy.pen);
}

#[test]
fn an_sdf_of_another_mesh_is_a_clear_error() {
    let mesh = centered_box(HALF);
    let turned = Mesh {
        vertices: mesh
            .vertices
            .iter()
            .map(|v| Vec3::new(v.z, v.y, v.x))
            .collect(),
        faces: mesh.faces.clone(),
    };
    let sdf = sdf_of(&turned);
    let s = scene(mesh, Vec3::new(0.04, 0.0, 0.0));
    let err = grasp_scene(
        &s,
        &phases(FrameRange::new(10, 30)),
        &sdf,
        &small(10),
        &builtin(),
        7,
        &|_, _| indicatif::ProgressBar::hidden(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("does not belong"), "{err}");
}

#[test]
fn polishing_more_candidates_never_ends_with_a_worse_refined_objective() {
    use super::energy::{HandModel, ObjectModel};
    use super::refine::Refinement;
    use super::setup::surface_grid;
    let mesh = centered_box(HALF);
    let sdf = sdf_of(&mesh);
    let s = scene(mesh.clone(), Vec3::new(0.04, 0.0, 0.0));
    let ph = phases(FrameRange::new(10, 30));
    // The random init has no cylinder term, so the objective needs no cylinder to recompute.
    let params = |polish| GraspParams {
        init: GraspInit::Random,
        polish,
        refine: super::refine::RefineParams {
            steps: 200,
            ..Default::default()
        },
        ..small(80)
    };
    let hand = HandModel::new(builtin().hands[1].clone());
    let samples = surface_grid(&mesh, params(1).samples, tagged(7, GRASP_SURFACE_TAG));
    let object = ObjectModel {
        sdf: &sdf,
        samples: &samples,
    };
    let score = |p: &GraspParams| {
        let g = &run(&s, &ph, &sdf, p).grasps[0];
        let contacts: Vec<u16> = g
            .contacts
            .iter()
            .map(|v| {
                hand.asset
                    .contact_vertices
                    .iter()
                    .position(|c| c == v)
                    .expect("a contact candidate") as u16
            })
            .collect();
        let contacts: [u16; 4] = contacts.try_into().expect("4 contacts");
        let h: [f32; 51] = g.h.clone().try_into().expect("51 values");
        Refinement {
            hand: &hand,
            object: &object,
            contacts: &contacts,
            reg: None,
            weights: &p.weights,
            params: &p.refine,
        }
        .objective(&h)
        .unwrap()
    };
    let (one, four) = (score(&params(1)), score(&params(4)));
    assert!(four <= one + 1e-4, "polish 4: {four}, polish 1: {one}");
}
