//! Documented behaviour on degenerate scenes: a person with one frame, an object that never
//! moves, mismatched lengths.

use mochi::geom::mesh_query::MeshQuery;
use mochi::motion::contact::{ContactParams, contact_phases};
use std::path::Path;

fn demo() -> mochi::scene::Scene {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo/scene.toml");
    mochi::io::read_scene(&p).unwrap()
}

#[test]
fn a_one_frame_scene_loads_and_measures_as_zero_motion() {
    let mut s = demo();
    for p in &mut s.persons {
        p.joints.truncate(p.num_joints);
    }
    s.object.poses.truncate(1);
    let dir = tempfile::tempdir().unwrap();
    let manifest = mochi::io::write_scene(&s, dir.path(), "one").unwrap();
    let back = mochi::io::read_scene(&manifest).unwrap();
    assert_eq!(back.frames(), 1);
    for p in &back.persons {
        // Jitter, foot skate and skating ratio are 0 for sequences too short to differentiate.
        assert_eq!(
            mochi::metrics::motion::person_row(p, back.fps),
            [0.0, 0.0, 0.0]
        );
    }
    // Stage 0 leaves it unchanged; contact detection finds no phases.
    let clean = mochi::motion::object_clean::clean_object_track(
        &back.object.poses,
        back.fps,
        &Default::default(),
    );
    assert!(clean.repaired.is_empty());
    let q = MeshQuery::new(&back.mesh).unwrap();
    let phases = contact_phases(
        &back.persons,
        &back.object,
        &q,
        back.fps,
        &ContactParams::default(),
    );
    assert!(phases.segments.is_empty());
}

#[test]
fn an_object_that_never_moves_has_no_contact_phases() {
    let mut s = demo();
    let still = s.object.poses[0];
    for p in &mut s.object.poses {
        *p = still;
    }
    let q = MeshQuery::new(&s.mesh).unwrap();
    let phases = contact_phases(&s.persons, &s.object, &q, s.fps, &ContactParams::default());
    assert!(phases.moving.iter().all(|m| !m));
    for hands in &phases.hands {
        assert!(hands.iter().all(|h| h.is_empty()), "{hands:?}");
    }
}

#[test]
fn mismatched_lengths_are_an_error_naming_the_part() {
    let mut s = demo();
    let dir = tempfile::tempdir().unwrap();
    let j = s.persons[1].num_joints;
    s.persons[1].joints.truncate(10 * j);
    let manifest = mochi::io::write_scene(&s, dir.path(), "bad").unwrap();
    let err = mochi::io::read_scene(&manifest).unwrap_err().to_string();
    assert!(err.contains("bad.toml"), "{err}");
    assert!(err.contains('b') && err.contains("10"), "{err}");
}
