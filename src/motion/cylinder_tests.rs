use glam::{Quat, Vec3};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::scene::phases::Interaction;
use crate::scene::{NUM_BODY_JOINTS, Pose};

fn near(a: Vec3, b: Vec3) -> bool {
    a.distance(b) < 1e-5
}

#[test]
fn formula_on_a_constructed_arm() {
    // Wrists at (0,0,0) and (0.02,0,0); elbows 0.25 m above each.
    let frames = [10, 11];
    let wrists = [Vec3::ZERO, Vec3::new(0.02, 0.0, 0.0)];
    let elbows = [Vec3::new(0.0, 0.25, 0.0), Vec3::new(0.02, 0.2, 0.1)];
    let c = cylinders_from_arm(&frames, &wrists, &elbows, &CylinderParams::default()).unwrap();
    let mean = Vec3::new(0.01, 0.0, 0.0);
    assert!(near(c.mean_wrist, mean));
    assert_eq!(c.inliers, vec![10, 11]);
    assert_eq!(c.radius, 0.07);
    // Frame 10: arm (0, 0.25, 0); frame 11: arm (0, 0.2, 0.1).
    assert_eq!(c.frames[0].frame, 10);
    assert!(near(c.frames[0].upper, Vec3::new(0.01, 0.25, 0.0)));
    assert!(near(c.frames[0].lower, Vec3::new(0.01, -0.2, 0.0)));
    assert!(near(c.frames[1].upper, Vec3::new(0.01, 0.2, 0.1)));
    assert!(near(c.frames[1].lower, Vec3::new(0.01, -0.16, -0.08)));
    let m = c.mean_segment();
    assert!(near(m.upper, Vec3::new(0.01, 0.225, 0.05)));
    assert!(near(m.lower, Vec3::new(0.01, -0.18, -0.04)));
}

#[test]
fn one_far_wrist_is_rejected_as_an_outlier() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let n = 30;
    let mut wrists: Vec<Vec3> = (0..n)
        .map(|_| {
            Vec3::new(
                0.3 + rng.random_range(-0.01..0.01),
                0.1 + rng.random_range(-0.01..0.01),
                rng.random_range(-0.01..0.01),
            )
        })
        .collect();
    wrists[17] = Vec3::new(0.9, 0.5, -0.4);
    let elbows: Vec<Vec3> = wrists
        .iter()
        .map(|w| *w + Vec3::new(0.0, 0.25, 0.0))
        .collect();
    let frames: Vec<usize> = (100..100 + n).collect();
    let c = cylinders_from_arm(&frames, &wrists, &elbows, &CylinderParams::default()).unwrap();
    assert!(!c.inliers.contains(&117));
    assert!(c.inliers.len() >= n / 2, "{}", c.inliers.len());
    assert!(c.mean_wrist.distance(Vec3::new(0.3, 0.1, 0.0)) < 0.01);
    assert_eq!(c.frames.len(), c.inliers.len());
}

#[test]
fn degenerate_inputs_are_handled() {
    let p = CylinderParams::default();
    // One frame.
    let c = cylinders_from_arm(&[4], &[Vec3::X], &[Vec3::new(1.0, 0.3, 0.0)], &p).unwrap();
    assert_eq!(c.inliers, vec![4]);
    assert!(near(c.mean_wrist, Vec3::X));
    assert!(near(c.frames[0].upper, Vec3::new(1.0, 0.3, 0.0)));
    assert!(near(c.frames[0].lower, Vec3::new(1.0, -0.24, 0.0)));
    // Identical frames: every frame is an inlier.
    let c = cylinders_from_arm(
        &[1, 2, 3, 4, 5, 6, 7, 8],
        &[Vec3::Y; 8],
        &[Vec3::ONE; 8],
        &p,
    )
    .unwrap();
    assert_eq!(c.inliers.len(), 8);
    // Collinear wrists (rank-1 covariance) still work.
    let w: Vec<Vec3> = (0..10)
        .map(|i| Vec3::new(i as f32 * 0.01, 0.0, 0.0))
        .collect();
    let c = cylinders_from_arm(&(0..10).collect::<Vec<_>>(), &w, &w, &p).unwrap();
    assert!(!c.inliers.is_empty());
    // Zero-length arm: a degenerate axis.
    assert!(near(c.frames[0].upper, c.frames[0].lower));
    // No usable frame, length mismatch.
    assert_eq!(
        cylinders_from_arm(&[], &[], &[], &p).unwrap_err(),
        CylinderError::NoFrames
    );
    assert_eq!(
        cylinders_from_arm(&[0], &[Vec3::NAN], &[Vec3::ZERO], &p).unwrap_err(),
        CylinderError::NoFrames
    );
    assert!(matches!(
        cylinders_from_arm(&[0, 1], &[Vec3::ZERO], &[Vec3::ZERO], &p),
        Err(CylinderError::LengthMismatch { .. })
    ));
}

#[test]
fn arm_cylinders_read_the_scene_in_the_object_frame() {
    let t = 5;
    let mut joints = vec![Vec3::ZERO; t * NUM_BODY_JOINTS];
    for k in 0..t {
        joints[k * NUM_BODY_JOINTS + 21] = Vec3::new(1.0 + k as f32, 1.0, 0.0); // right wrist
        joints[k * NUM_BODY_JOINTS + 19] = Vec3::new(1.0 + k as f32, 1.3, 0.0); // right elbow
    }
    let person = Person {
        name: "a".into(),
        num_joints: NUM_BODY_JOINTS,
        joints,
        rotations: None,
    };
    // The object follows the wrist and is rotated 90° about y.
    let track = ObjectTrack {
        poses: (0..t)
            .map(|k| Pose {
                rotation: Quat::from_rotation_y(std::f32::consts::FRAC_PI_2),
                translation: Vec3::new(k as f32, 1.0, 0.0),
            })
            .collect(),
    };
    let c = arm_cylinders(
        &person,
        Hand::Right,
        &track,
        &[0, 1, 2, 3, 4, 9],
        &CylinderParams::default(),
    )
    .unwrap();
    assert_eq!(c.inliers, vec![0, 1, 2, 3, 4]);
    // World wrist offset (1, 0, 0) → object frame (0, 0, 1).
    assert!(near(c.mean_wrist, Vec3::new(0.0, 0.0, 1.0)));
    assert!(near(c.frames[0].upper, Vec3::new(0.0, 0.3, 1.0)));
    let phase = Phase {
        pre: FrameRange::new(0, 0),
        contact: FrameRange::new(1, 4),
        post: FrameRange::new(4, 5),
        observed: vec![],
        interaction: Interaction::Single,
    };
    let c = phase_cylinders(
        &person,
        Hand::Right,
        &track,
        &phase,
        &CylinderParams::default(),
    )
    .unwrap();
    assert_eq!(c.inliers, vec![1, 2, 3]);
    assert_eq!(
        phase_cylinders(
            &person,
            Hand::Left,
            &track,
            &phase,
            &CylinderParams::default()
        )
        .map(|c| c.inliers.len()),
        Ok(3),
        "left wrist and elbow exist (at the origin)"
    );
}

#[test]
fn distance_outside_a_capped_cylinder() {
    let s = Segment {
        upper: Vec3::new(0.0, 1.0, 0.0),
        lower: Vec3::ZERO,
    };
    let r = 0.1;
    let close = |a: f32, b: f32| (a - b).abs() < 1e-6;
    assert_eq!(distance_outside(&s, r, Vec3::new(0.05, 0.5, 0.0)), 0.0);
    assert_eq!(distance_outside(&s, r, Vec3::new(0.0, 1.0, 0.1)), 0.0);
    assert!(close(
        distance_outside(&s, r, Vec3::new(0.3, 0.5, 0.0)),
        0.2
    ));
    assert!(close(
        distance_outside(&s, r, Vec3::new(0.0, 1.2, 0.05)),
        0.2
    ));
    assert!(close(
        distance_outside(&s, r, Vec3::new(0.0, -0.3, 0.0)),
        0.3
    ));
    // Beyond the rim: distance to the circle edge.
    assert!(close(
        distance_outside(&s, r, Vec3::new(0.4, 1.4, 0.0)),
        0.5
    ));
    // Degenerate axis → ball.
    let p = Segment {
        upper: Vec3::ONE,
        lower: Vec3::ONE,
    };
    assert!(close(
        distance_outside(&p, r, Vec3::new(1.0, 1.5, 1.0)),
        0.4
    ));
    // Lower part from 0.02 below the wrist at y = 0.6.
    let low = s.lower_part(Vec3::new(0.3, 0.6, 0.0), -0.02);
    assert!(near(low.upper, Vec3::new(0.0, 0.58, 0.0)) && near(low.lower, Vec3::ZERO));
}

#[test]
fn segment_distances() {
    let a = Segment {
        upper: Vec3::new(1.0, 0.0, 0.0),
        lower: Vec3::new(-1.0, 0.0, 0.0),
    };
    let b = Segment {
        upper: Vec3::new(0.0, 1.0, 0.5),
        lower: Vec3::new(0.0, -1.0, 0.5),
    };
    assert!((segment_distance(&a, &b) - 0.5).abs() < 1e-6);
    let c = Segment {
        upper: Vec3::new(3.0, 0.0, 0.0),
        lower: Vec3::new(2.0, 0.0, 0.0),
    };
    assert!((segment_distance(&a, &c) - 1.0).abs() < 1e-6);
    let p = Segment {
        upper: Vec3::new(0.0, 2.0, 0.0),
        lower: Vec3::new(0.0, 2.0, 0.0),
    };
    assert!((segment_distance(&a, &p) - 2.0).abs() < 1e-6);
    assert!((segment_distance(&p, &p)).abs() < 1e-6);
}

fn cyl(wrist: Vec3, arm: Vec3, radius: f32) -> Cylinders {
    Cylinders {
        mean_wrist: wrist,
        inliers: vec![0],
        frames: vec![CylinderFrame {
            frame: 0,
            upper: wrist + arm,
            lower: wrist - 0.8 * arm,
        }],
        radius,
        delta: 0.8,
    }
}

fn arm(person: usize, c: Cylinders) -> ArmCylinder {
    ArmCylinder {
        person,
        hand: Hand::Left,
        contact: FrameRange::new(0, 10),
        cylinders: c,
    }
}

fn assert_clear(arms: &[ArmCylinder], margin: f32) {
    for i in 0..arms.len() {
        for j in i + 1..arms.len() {
            if arms[i].person == arms[j].person || !arms[i].contact.intersects(&arms[j].contact) {
                continue;
            }
            let d = segment_distance(
                &arms[i].cylinders.mean_segment(),
                &arms[j].cylinders.mean_segment(),
            );
            let need = arms[i].cylinders.radius + arms[j].cylinders.radius + margin;
            assert!(d >= need - 1e-5, "{i} {j}: {d} < {need}");
        }
    }
}

#[test]
fn repulsion_separates_two_overlapping_hands_symmetrically() {
    let up = Vec3::new(0.0, 0.25, 0.0);
    let mut arms = vec![
        arm(0, cyl(Vec3::new(-0.02, 0.0, 0.0), up, 0.07)),
        arm(1, cyl(Vec3::new(0.02, 0.0, 0.0), up, 0.07)),
        // Same person as 0: never pushed against it.
        arm(0, cyl(Vec3::new(-0.03, 0.0, 0.0), up, 0.07)),
    ];
    arms[2].contact = FrameRange::new(20, 30); // and no shared frame with person 1 either
    let p = CylinderParams::default();
    let report = repel(&mut arms, None, &p);
    assert!(report.converged && report.pushes >= 1);
    assert_clear(&arms, p.repulsion_margin);
    // Each moved half-way along ±x.
    assert!((arms[0].cylinders.mean_wrist.x + 0.0725).abs() < 1e-4);
    assert!((arms[1].cylinders.mean_wrist.x - 0.0725).abs() < 1e-4);
    assert!(near(
        arms[2].cylinders.mean_wrist,
        Vec3::new(-0.03, 0.0, 0.0)
    ));
    // Per-frame cylinders moved with the mean.
    assert!(near(
        arms[1].cylinders.frames[0].upper,
        arms[1].cylinders.mean_wrist + up
    ));
}

#[test]
fn repulsion_handles_coincident_cylinders() {
    let up = Vec3::new(0.0, 0.25, 0.0);
    let mut arms = vec![
        arm(0, cyl(Vec3::ZERO, up, 0.07)),
        arm(1, cyl(Vec3::ZERO, up, 0.07)),
        arm(2, cyl(Vec3::ZERO, Vec3::ZERO, 0.07)),
    ];
    let p = CylinderParams::default();
    let report = repel(&mut arms, None, &p);
    assert!(report.converged);
    assert_clear(&arms, p.repulsion_margin);
}

#[test]
fn repulsion_on_a_mesh_slides_along_the_surface() {
    // Four hands on the top face (y = 0.2) of a box, arms pointing up.
    let h = 0.2;
    let mesh = crate::geom::shapes::centered_box(Vec3::splat(h));
    let q = MeshQuery::new(&mesh).unwrap();
    let up = Vec3::new(0.0, 0.3, 0.0);
    let mut arms: Vec<ArmCylinder> = [(-0.03, 0.0), (0.03, 0.01), (0.0, 0.04), (0.01, -0.03)]
        .iter()
        .enumerate()
        .map(|(i, &(x, z))| {
            arm(
                i,
                cyl(Vec3::new(x, 0.21, z), up + Vec3::new(x, 0.0, z), 0.05),
            )
        })
        .collect();
    let p = CylinderParams::default();
    let report = repel(&mut arms, Some(&q), &p);
    assert!(report.converged);
    assert_clear(&arms, p.repulsion_margin);
    for a in &arms {
        assert!(
            (a.cylinders.mean_wrist.y - 0.21).abs() < 1e-4,
            "{}",
            a.cylinders.mean_wrist
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn repulsion_leaves_no_overlap(
        specs in prop::collection::vec(
            ((-0.1f32..0.1, -0.1f32..0.1, -0.1f32..0.1),
             (-0.3f32..0.3, -0.3f32..0.3, -0.3f32..0.3),
             0.03f32..0.09,
             0usize..4),
            2..7),
    ) {
        let mut arms: Vec<ArmCylinder> = specs
            .iter()
            .map(|&((x, y, z), (ax, ay, az), r, person)| {
                arm(person, cyl(Vec3::new(x, y, z), Vec3::new(ax, ay, az), r))
            })
            .collect();
        let p = CylinderParams::default();
        let report = repel(&mut arms, None, &p);
        prop_assert!(report.converged, "{report:?}");
        assert_clear(&arms, p.repulsion_margin);
    }
}
