use glam::{Quat, Vec3};
use proptest::prelude::*;

use super::*;
use crate::scene::phases::PhaseLabel;
use crate::scene::{Mesh, NUM_BODY_JOINTS, Pose};

const FPS: f64 = 30.0;

/// The box `[-h, h]³` (8 vertices, 12 outward triangles).
fn box_mesh(h: f32) -> Mesh {
    crate::geom::shapes::centered_box(Vec3::splat(h))
}

/// A 22-joint person whose joints all sit at `rest`, except the wrists given per frame.
fn person(name: &str, left: &[Vec3], right: &[Vec3], rest: Vec3) -> Person {
    let t = left.len();
    let mut joints = vec![rest; t * NUM_BODY_JOINTS];
    for k in 0..t {
        joints[k * NUM_BODY_JOINTS + 20] = left[k];
        joints[k * NUM_BODY_JOINTS + 21] = right[k];
    }
    Person {
        name: name.into(),
        num_joints: NUM_BODY_JOINTS,
        joints,
        rotations: None,
    }
}

fn track(translations: &[Vec3]) -> ObjectTrack {
    ObjectTrack {
        poses: translations
            .iter()
            .map(|&translation| Pose {
                rotation: Quat::IDENTITY,
                translation,
            })
            .collect(),
    }
}

/// Object at rest until `s`, moving along +x at `v` m/s until `e`, then at rest; `n` frames.
fn carry_path(n: usize, s: usize, e: usize, v: f32) -> Vec<Vec3> {
    (0..n)
        .map(|t| {
            let k = t.clamp(s, e) - s;
            Vec3::new(v * k as f32 / FPS as f32, 1.0, 0.0)
        })
        .collect()
}

/// Labels `n` long, true on the given ranges.
fn lab(n: usize, ranges: &[(usize, usize)]) -> Vec<bool> {
    let mut l = vec![false; n];
    for &(a, b) in ranges {
        l[a..b].fill(true);
    }
    l
}

fn moving(n: usize, a: usize, b: usize) -> Vec<bool> {
    lab(n, &[(a, b)])
}

#[test]
fn smoothing_closes_short_gaps_and_drops_blips() {
    // Gap of 5 < 6 is closed, gap of 6 stays.
    let l = lab(40, &[(0, 10), (15, 25), (31, 40)]);
    assert_eq!(
        runs(&smooth_labels(&l, 6)),
        vec![FrameRange::new(0, 25), FrameRange::new(31, 40)]
    );
    // Blip of 5 removed, run of 6 kept.
    let l = lab(40, &[(2, 7), (20, 26)]);
    assert_eq!(runs(&smooth_labels(&l, 6)), vec![FrameRange::new(20, 26)]);
    // Gaps at the ends are never filled.
    let l = lab(20, &[(3, 17)]);
    assert_eq!(smooth_labels(&l, 6), l);
    // A sequence shorter than the window keeps a full-length run.
    assert_eq!(smooth_labels(&[true; 4], 6), vec![true; 4]);
    assert!(smooth_labels(&[], 6).is_empty());
}

#[test]
fn noisy_labels_with_short_gaps_become_one_run() {
    let mut l = lab(100, &[(20, 80)]);
    for t in [25, 26, 40, 41, 42, 43, 60, 70, 71, 72, 73, 74] {
        l[t] = false;
    }
    l[5] = true; // isolated false positive
    l[90] = true;
    l[91] = true;
    assert_eq!(runs(&smooth_labels(&l, 6)), vec![FrameRange::new(20, 80)]);
}

#[test]
fn window_scales_with_fps() {
    let p = ContactParams::default();
    assert_eq!(p.window_frames(30.0), 6);
    assert_eq!(p.window_frames(20.0), 4);
    assert_eq!(p.window_frames(60.0), 12);
    assert_eq!(p.window_frames(1.0), 1);
    assert_eq!(p.window_frames(f64::NAN), 1);
    // A 10-frame gap is 1/6 s at 60 fps (closed) but 1/3 s at 30 fps (kept).
    let l = lab(100, &[(10, 40), (50, 90)]);
    let w60 = smooth_labels(&l, p.window_frames(60.0));
    let w30 = smooth_labels(&l, p.window_frames(30.0));
    assert_eq!(runs(&w60).len(), 1);
    assert_eq!(runs(&w30).len(), 2);
}

#[test]
fn object_moving_detects_motion_and_ignores_jitter() {
    let p = ContactParams::default();
    let path = carry_path(120, 30, 90, 0.5);
    let m = runs(&object_moving(&track(&path), FPS, &p));
    assert_eq!(m.len(), 1);
    assert!(
        (26..=30).contains(&m[0].start) && (90..=94).contains(&m[0].end),
        "{m:?}"
    );

    // ±1 mm jitter at rest is not motion (1 mm/frame would be 3 cm/s frame to frame).
    let jitter: Vec<Vec3> = (0..120)
        .map(|t| Vec3::new(if t % 2 == 0 { 0.001 } else { -0.001 }, 1.0, 0.0))
        .collect();
    assert!(object_moving(&track(&jitter), FPS, &p).iter().all(|m| !m));

    // Rotation at 10°/s moves, 2°/s does not.
    let spin = |deg_per_s: f32| ObjectTrack {
        poses: (0..60)
            .map(|t| Pose {
                rotation: Quat::from_rotation_y((deg_per_s * t as f32 / 30.0).to_radians()),
                translation: Vec3::Y,
            })
            .collect(),
    };
    assert!(object_moving(&spin(10.0), FPS, &p).iter().all(|&m| m));
    assert!(object_moving(&spin(2.0), FPS, &p).iter().all(|&m| !m));

    assert!(object_moving(&track(&[Vec3::ZERO]), FPS, &p) == vec![false]);
    assert!(object_moving(&track(&path), 0.0, &p).iter().all(|m| !m));
}

#[test]
fn joint_carry_contact_phases_match_the_moving_frames() {
    let n = 150;
    let path = carry_path(n, 40, 100, 0.6);
    let tr = track(&path);
    let mesh = MeshQuery::new(&box_mesh(0.2)).unwrap();
    // Wrists on the ±x faces (A) and ±z faces (B) of the box from frame 35 to 105, far otherwise.
    let far = Vec3::new(0.0, 1.0, 3.0);
    let on = |t: usize, offset: Vec3| {
        if (35..105).contains(&t) {
            path[t] + offset
        } else {
            far
        }
    };
    let a = person(
        "a",
        &(0..n)
            .map(|t| on(t, Vec3::new(-0.23, 0.0, 0.0)))
            .collect::<Vec<_>>(),
        &(0..n)
            .map(|t| on(t, Vec3::new(0.23, 0.0, 0.0)))
            .collect::<Vec<_>>(),
        far,
    );
    let b = person(
        "b",
        &(0..n)
            .map(|t| on(t, Vec3::new(0.0, 0.0, 0.22)))
            .collect::<Vec<_>>(),
        &(0..n)
            .map(|t| on(t, Vec3::new(0.05, 0.0, -0.25)))
            .collect::<Vec<_>>(),
        far,
    );
    let params = ContactParams::default();
    let phases = contact_phases(&[a, b], &tr, &mesh, FPS, &params);
    assert_eq!(phases.segments.len(), 1);
    let seg = &phases.segments[0];
    assert_eq!(seg.interaction, Some(Interaction::Joint));
    assert_eq!(seg.holders, vec![0, 1]);
    for p in 0..2 {
        for h in Hand::BOTH {
            let ph = phases.phases(p, h);
            assert_eq!(ph.len(), 1, "person {p} {h:?}");
            assert_eq!(ph[0].contact, seg.range);
            assert_eq!(ph[0].interaction, Interaction::Joint);
            assert_eq!(
                ph[0].pre,
                FrameRange::new(seg.range.start - 30, seg.range.start)
            );
            assert_eq!(
                ph[0].post,
                FrameRange::new(seg.range.end, seg.range.end + 30)
            );
            assert_eq!(ph[0].observed, seg.range.frames().collect::<Vec<_>>());
        }
    }
    let l = phases.labels(0, Hand::Left);
    assert_eq!(l.len(), n);
    assert_eq!(l[seg.range.start], PhaseLabel::Contact);
    assert_eq!(l[seg.range.start - 1], PhaseLabel::Pre);
    assert_eq!(l[seg.range.end], PhaseLabel::Post);
    assert_eq!(l[0], PhaseLabel::None);
    assert_eq!(l[n - 1], PhaseLabel::None);
}

#[test]
fn joint_carry_with_a_dropout_still_covers_the_segment() {
    let n = 120;
    let a = [lab(n, &[(20, 50), (62, 100)]), lab(n, &[(20, 100)])];
    let b = [lab(n, &[(22, 98)]), vec![false; n]];
    let phases = refine_contacts(&[a, b], &moving(n, 25, 95), FPS, &ContactParams::default());
    assert_eq!(phases.segments[0].interaction, Some(Interaction::Joint));
    let m = FrameRange::new(25, 95);
    assert_eq!(phases.phases(0, Hand::Left)[0].contact, m);
    assert_eq!(phases.phases(0, Hand::Right)[0].contact, m);
    assert_eq!(phases.phases(1, Hand::Left)[0].contact, m);
    // The other hand of b never touched: no phase.
    assert!(phases.phases(1, Hand::Right).is_empty());
    // The dropout frames are not in the grasp batch.
    assert!(!phases.phases(0, Hand::Left)[0].observed.contains(&55));
}

#[test]
fn handover_with_overlap_keeps_the_spans_and_covers_the_segment() {
    let n = 130;
    let a = [lab(n, &[(20, 70)]), lab(n, &[(20, 70)])];
    let b = [vec![false; n], lab(n, &[(60, 110)])];
    let phases = refine_contacts(&[a, b], &moving(n, 25, 105), FPS, &ContactParams::default());
    assert_eq!(phases.segments[0].interaction, Some(Interaction::Handover));
    assert_eq!(
        phases.phases(0, Hand::Left)[0].contact,
        FrameRange::new(25, 70)
    );
    assert_eq!(
        phases.phases(0, Hand::Right)[0].contact,
        FrameRange::new(25, 70)
    );
    assert_eq!(
        phases.phases(1, Hand::Right)[0].contact,
        FrameRange::new(60, 105)
    );
    assert!(phases.phases(1, Hand::Left).is_empty());
    assert_eq!(
        phases.phases(1, Hand::Right)[0].interaction,
        Interaction::Handover
    );
}

#[test]
fn handover_with_a_gap_gets_a_short_overlap() {
    let n = 130;
    let a = [lab(n, &[(20, 60)]), vec![false; n]];
    let b = [lab(n, &[(64, 110)]), vec![false; n]];
    let phases = refine_contacts(&[a, b], &moving(n, 25, 105), FPS, &ContactParams::default());
    assert_eq!(phases.segments[0].interaction, Some(Interaction::Handover));
    // Gap [60, 64), midpoint 62, overlap 6 frames (0.2 s) centred on it.
    assert_eq!(
        phases.phases(0, Hand::Left)[0].contact,
        FrameRange::new(25, 65)
    );
    assert_eq!(
        phases.phases(1, Hand::Left)[0].contact,
        FrameRange::new(59, 105)
    );
}

#[test]
fn object_at_rest_gets_no_phases_even_with_hands_near() {
    let n = 90;
    let path = vec![Vec3::new(0.0, 1.0, 0.0); n];
    let mesh = MeshQuery::new(&box_mesh(0.2)).unwrap();
    let near = vec![Vec3::new(0.22, 1.0, 0.0); n];
    let inside = vec![Vec3::new(0.1, 1.0, 0.0); n];
    let a = person("a", &near, &inside, Vec3::new(0.0, 1.0, 2.0));
    let params = ContactParams::default();
    let tr = track(&path);
    assert!(
        hand_contact_labels(&a, Hand::Left, &tr, &mesh, FPS, &params)
            .iter()
            .all(|&c| c)
    );
    assert!(
        hand_contact_labels(&a, Hand::Right, &tr, &mesh, FPS, &params)
            .iter()
            .all(|&c| c)
    );
    let phases = contact_phases(std::slice::from_ref(&a), &tr, &mesh, FPS, &params);
    assert!(phases.segments.is_empty());
    assert!(phases.phases(0, Hand::Left).is_empty() && phases.phases(0, Hand::Right).is_empty());

    let keep = ContactParams {
        static_contacts: true,
        ..ContactParams::default()
    };
    let phases = contact_phases(&[a], &tr, &mesh, FPS, &keep);
    let ph = phases.phases(0, Hand::Left);
    assert_eq!(ph.len(), 1);
    assert_eq!(ph[0].contact, FrameRange::new(0, n));
    assert_eq!(ph[0].interaction, Interaction::Static);
}

#[test]
fn moving_object_nobody_touches_is_recorded_untouched() {
    let n = 60;
    let phases = refine_contacts(
        &[[lab(n, &[(0, 8)]), vec![false; n]]],
        &moving(n, 20, 40),
        FPS,
        &ContactParams::default(),
    );
    assert_eq!(phases.segments.len(), 1);
    assert_eq!(phases.segments[0].interaction, None);
    assert!(phases.segments[0].holders.is_empty());
    assert!(phases.phases(0, Hand::Left).is_empty());
    assert!(phases.phases(7, Hand::Left).is_empty());
}

#[test]
fn forced_scenarios_override_auto_detection() {
    let n = 130;
    let labels = [
        [lab(n, &[(20, 70)]), vec![false; n]],
        [lab(n, &[(60, 110)]), vec![false; n]],
    ];
    let m = moving(n, 25, 105);
    let joint = ContactParams {
        scenario: Scenario::Joint,
        ..ContactParams::default()
    };
    let phases = refine_contacts(&labels, &m, FPS, &joint);
    assert_eq!(phases.segments[0].interaction, Some(Interaction::Joint));
    assert_eq!(
        phases.phases(1, Hand::Left)[0].contact,
        FrameRange::new(25, 105)
    );
    let single = ContactParams {
        scenario: Scenario::Single,
        ..ContactParams::default()
    };
    let phases = refine_contacts(&labels, &m, FPS, &single);
    assert_eq!(phases.segments[0].interaction, Some(Interaction::Single));
    assert_eq!(phases.segments[0].holders, vec![0]);
    assert!(phases.phases(1, Hand::Left).is_empty());
    // Forced handover with one participant is a single-person carry.
    let handover = ContactParams {
        scenario: Scenario::Handover,
        ..ContactParams::default()
    };
    let phases = refine_contacts(&labels[..1], &m, FPS, &handover);
    assert_eq!(phases.segments[0].interaction, Some(Interaction::Single));
    assert_eq!(
        phases.phases(0, Hand::Left)[0].contact,
        FrameRange::new(25, 105)
    );
}

#[test]
fn pre_and_post_are_clipped_and_split_between_phases() {
    let n = 200;
    let l = lab(n, &[(5, 40), (60, 100), (150, 195)]);
    let m = lab(n, &[(10, 40), (60, 100), (150, 195)]);
    let phases = refine_contacts(&[[l, vec![false; n]]], &m, FPS, &ContactParams::default());
    let ph = phases.phases(0, Hand::Left);
    assert_eq!(ph.len(), 3);
    assert_eq!(ph[0].pre, FrameRange::new(0, 10));
    assert_eq!(ph[0].post, FrameRange::new(40, 50));
    assert_eq!(ph[1].pre, FrameRange::new(50, 60));
    assert_eq!(ph[1].post, FrameRange::new(100, 125));
    assert_eq!(ph[2].pre, FrameRange::new(125, 150));
    assert_eq!(ph[2].post, FrameRange::new(195, 200));
    let labels = phases.labels(0, Hand::Left);
    assert_eq!(labels[49], PhaseLabel::Post);
    assert_eq!(labels[50], PhaseLabel::Pre);
    assert_eq!(labels[199], PhaseLabel::Post);
}

#[test]
fn missing_or_non_finite_wrists_are_not_in_contact() {
    let mesh = MeshQuery::new(&box_mesh(0.2)).unwrap();
    let mut left = vec![Vec3::new(0.21, 1.0, 0.0); 10];
    left[3] = Vec3::NAN;
    let p = person("a", &left, &left, Vec3::ZERO);
    let tr = track(&[Vec3::Y; 14]);
    let raw = raw_hand_contact(&p, Hand::Left, &tr, &mesh, &ContactParams::default());
    assert_eq!(raw.len(), 14);
    assert!(!raw[3] && raw[2] && raw[9] && !raw[10] && !raw[13]);
    let tiny = Person {
        name: "t".into(),
        num_joints: 3,
        joints: vec![Vec3::Y; 30],
        rotations: None,
    };
    let raw = raw_hand_contact(&tiny, Hand::Right, &tr, &mesh, &ContactParams::default());
    assert!(raw.iter().all(|c| !c));
    assert!(
        wrist_in_object(&tiny, Hand::Right, &tr)
            .iter()
            .all(Option::is_none)
    );
}

#[test]
fn params_parse_kebab_case_and_reject_unknown_keys() {
    let p: ContactParams =
        toml::from_str("distance = 0.05\nmoving-angular-speed = 3.0\nscenario = \"handover\"")
            .unwrap();
    assert_eq!(p.distance, 0.05);
    assert_eq!(p.scenario, Scenario::Handover);
    assert_eq!(p.window, 0.2);
    assert!(toml::from_str::<ContactParams>("distanse = 0.05").is_err());
    assert!(ContactParams::default().check().is_ok());
    let bad = ContactParams {
        window: 0.0,
        ..ContactParams::default()
    };
    assert_eq!(bad.check().unwrap_err().path, "window");
    let bad = ContactParams {
        joint_fraction: 1.5,
        ..ContactParams::default()
    };
    assert_eq!(bad.check().unwrap_err().path, "joint-fraction");
}

#[test]
fn contact_phases_round_trip_through_serde() {
    let n = 130;
    let a = [lab(n, &[(20, 70)]), lab(n, &[(20, 70)])];
    let b = [vec![false; n], lab(n, &[(60, 110)])];
    let phases = refine_contacts(&[a, b], &moving(n, 25, 105), FPS, &ContactParams::default());
    let json = serde_json::to_string(&phases).unwrap();
    assert!(json.contains("\"handover\""));
    let back: ContactPhases = serde_json::from_str(&json).unwrap();
    assert_eq!(back, phases);
}

proptest! {
    #[test]
    fn handover_union_equals_the_moving_frames(
        spans in prop::collection::vec((0usize..100, 8usize..60), 2..4),
        seg in (10usize..40, 40usize..90),
    ) {
        let n = 160;
        let (s, len) = seg;
        let m = moving(n, s, s + len);
        let labels: Vec<[Vec<bool>; 2]> = spans
            .iter()
            .map(|&(a, l)| [lab(n, &[(a, (a + l).min(n))]), vec![false; n]])
            .collect();
        let params = ContactParams { scenario: Scenario::Handover, ..ContactParams::default() };
        let phases = refine_contacts(&labels, &m, FPS, &params);
        let seg = &phases.segments[0];
        let mut covered = vec![false; n];
        for p in 0..labels.len() {
            for ph in phases.phases(p, Hand::Left) {
                prop_assert!(ph.contact.start >= s && ph.contact.end <= s + len);
                covered[ph.contact.frames()].fill(true);
            }
        }
        if seg.interaction.is_some() {
            prop_assert_eq!(covered, m);
        } else {
            prop_assert!(covered.iter().all(|c| !c));
        }
    }
}
