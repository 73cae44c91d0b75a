use super::*;
use crate::geom::sdf::SdfParams;
use crate::geom::shapes::centered_box;
use crate::grasp::{EnergyTerms, GraspInit};
use crate::hand::HandModels;
use crate::scene::phases::{FrameRange, Interaction, Phase};
use crate::scene::{Mesh, ObjectTrack, Pose};

/// The test object: a 30 × 20 × 20 cm box.
pub(crate) const HALF: Vec3 = Vec3::new(0.15, 0.1, 0.1);

pub(crate) fn box_mesh() -> Mesh {
    centered_box(HALF)
}

pub(crate) fn box_sdf() -> SdfGrid {
    let params = SdfParams {
        voxel: 0.01,
        refine: 2,
        ..SdfParams::default()
    };
    SdfGrid::bake(&box_mesh(), &params).unwrap()
}

fn right() -> HandAsset {
    HandAsset::builtin(Hand::Right).unwrap()
}

/// A right-hand pose (object frame) lying palm down on the box's top face, fingers flat along
/// −x, its lowest vertex `gap` above the face (negative: pushed into the box).
pub(crate) fn flat_on_top(asset: &HandAsset, gap: f32) -> [f32; POSE_DIM] {
    let min_y = asset
        .vertices
        .iter()
        .map(|v| v[1])
        .fold(f32::INFINITY, f32::min);
    let mut h = [0.0; POSE_DIM];
    h[3] = 0.12;
    h[4] = HALF.y - min_y + gap;
    h
}

/// A 22-joint person facing +z whose right wrist is at `wrist(t)` (world) with the elbow 25 cm
/// behind and 10 cm above it; the left arm hangs.
fn person(frames: usize, wrist: impl Fn(usize) -> Vec3) -> Person {
    let mut joints = Vec::new();
    for t in 0..frames {
        let mut f = vec![Vec3::new(0.0, 1.0, 0.0); NUM_BODY_JOINTS];
        f[1] = Vec3::new(0.1, 0.9, -0.5);
        f[2] = Vec3::new(-0.1, 0.9, -0.5);
        f[16] = Vec3::new(0.2, 1.4, -0.5);
        f[17] = Vec3::new(-0.2, 1.4, -0.5);
        f[18] = Vec3::new(0.22, 1.1, -0.5);
        f[20] = Vec3::new(0.22, 0.85, -0.5);
        let w = wrist(t);
        f[21] = w;
        f[19] = w + Vec3::new(0.0, 0.1, -0.25);
        joints.extend(f);
    }
    Person {
        name: "p".into(),
        num_joints: NUM_BODY_JOINTS,
        joints,
        rotations: None,
    }
}

const T: usize = 120;
const OBJECT: Vec3 = Vec3::new(0.0, 0.8, 0.3);

/// A scene of `T` frames: the box rests at `OBJECT` (rotated 30° about y when `rotated`), the
/// right wrist comes in from 60 cm away and rests 8 cm above the grasp wrist during frames 60..90.
fn scene(rotated: bool) -> (Scene, ContactPhases, Grasps) {
    let asset = right();
    let rotation = if rotated {
        Quat::from_rotation_y(0.5)
    } else {
        Quat::IDENTITY
    };
    let pose = Pose {
        rotation,
        translation: OBJECT,
    };
    let h = flat_on_top(&asset, 0.001);
    let grasp_world = pose.transform_point(Vec3::new(h[3], h[4], h[5]));
    let rest_world = grasp_world + Vec3::new(0.0, 0.08, 0.0);
    let far = rest_world + Vec3::new(-0.1, 0.1, -0.4);
    let p = person(T, |t| {
        let x = (t as f32 / 60.0).min(1.0);
        far.lerp(rest_world, smootherstep(x))
    });
    let scene = Scene {
        fps: 30.0,
        persons: vec![p],
        object: ObjectTrack {
            poses: vec![pose; T],
        },
        mesh: box_mesh(),
        repaired_frames: vec![],
    };
    let phase = Phase {
        pre: FrameRange::new(30, 60),
        contact: FrameRange::new(60, 90),
        post: FrameRange::new(90, 120),
        observed: (60..90).collect(),
        interaction: Interaction::Single,
    };
    let phases = ContactPhases {
        frames: T,
        moving: vec![false; T],
        segments: vec![],
        hands: vec![[vec![], vec![phase]]],
    };
    let grasps = Grasps {
        grasps: vec![PhaseGrasp {
            person: 0,
            hand: Hand::Right,
            phase: 0,
            contact: FrameRange::new(60, 90),
            h: h.to_vec(),
            energy: EnergyTerms::default(),
            contacts: vec![],
            mean_wrist: Vec3::new(h[3], h[4] + 0.08, h[5]),
            drift: 0.08,
            inside_cylinder: 1.0,
            frame: 60,
            init: GraspInit::Cylinder,
        }],
        candidates: 1,
        steps: 0,
        notes: vec![],
    };
    (scene, phases, grasps)
}

#[test]
fn smootherstep_is_an_ease() {
    assert_eq!(smootherstep(0.0), 0.0);
    assert_eq!(smootherstep(1.0), 1.0);
    assert!((smootherstep(0.5) - 0.5).abs() < 1e-7);
    assert_eq!(smootherstep(-3.0), 0.0);
    let mut last = 0.0;
    for i in 1..=100 {
        let v = smootherstep(i as f32 / 100.0);
        assert!(v >= last);
        // Slope ≤ 15/8.
        assert!(v - last <= 1.875 / 100.0 + 1e-6);
        last = v;
    }
}

#[test]
fn body_wrist_of_a_hanging_arm() {
    // Facing +z (left = +x): arms straight down, palms to the thighs, thumbs forward.
    let mut f = vec![Vec3::ZERO; NUM_BODY_JOINTS];
    f[1] = Vec3::new(0.1, 0.9, 0.0);
    f[2] = Vec3::new(-0.1, 0.9, 0.0);
    f[16] = Vec3::new(0.2, 1.4, 0.0);
    f[17] = Vec3::new(-0.2, 1.4, 0.0);
    f[18] = Vec3::new(0.2, 1.1, 0.0);
    f[20] = Vec3::new(0.2, 0.85, 0.0);
    f[19] = Vec3::new(-0.2, 1.1, 0.0);
    f[21] = Vec3::new(-0.2, 0.85, 0.0);
    let r = body_wrist_rotation(&f, Hand::Right);
    assert!(
        (r * Vec3::NEG_X - Vec3::NEG_Y).length() < 1e-5,
        "fingers down"
    );
    assert!((r * Vec3::NEG_Y - Vec3::X).length() < 1e-5, "palm medial");
    assert!((r * Vec3::Z - Vec3::Z).length() < 1e-5, "thumb forward");
    let l = body_wrist_rotation(&f, Hand::Left);
    assert!((l * Vec3::X - Vec3::NEG_Y).length() < 1e-5);
    assert!((l * Vec3::NEG_Y - Vec3::NEG_X).length() < 1e-5);
    assert!((l * Vec3::Z - Vec3::Z).length() < 1e-5);
    // The posed hands: the right palm points face +x from the wrist.
    let asset = right();
    let h = compose_pose(r, f[21], &[0.0; FINGER_DIM]);
    let posed = forward(&asset, &h).unwrap();
    let palm = asset
        .palm_vertices
        .iter()
        .map(|&i| posed.vertices[i as usize])
        .sum::<Vec3>()
        / asset.palm_vertices.len() as f32;
    assert!(palm.y < f[21].y - 0.03, "the palm is below the wrist");
    // Arms held forward: thumbs up, palms facing each other.
    f[20] = f[18] + Vec3::new(0.0, 0.0, 0.25);
    f[21] = f[19] + Vec3::new(0.0, 0.0, 0.25);
    let r = body_wrist_rotation(&f, Hand::Right);
    assert!((r * Vec3::Z - Vec3::Y).length() < 1e-5);
    assert!((r * Vec3::NEG_Y - Vec3::X).length() < 1e-5);
    // Sideways (degenerate cross product): still a rotation, thumb forward.
    f[21] = f[19] + Vec3::new(-0.25, 0.0, 0.0);
    let r = body_wrist_rotation(&f, Hand::Right);
    assert!(r.is_normalized());
    assert!((r * Vec3::Z - Vec3::Z).length() < 1e-5);
}

fn run(rotated: bool, params: &TransitionParams) -> (Scene, Grasps, PersonHands) {
    let (scene, phases, grasps) = scene(rotated);
    let hands = scene_hands(
        &scene,
        &phases,
        &grasps,
        &box_sdf(),
        &HandModels::builtin().unwrap(),
        params,
    )
    .unwrap();
    (scene, grasps, hands.persons.into_iter().next().unwrap())
}

#[test]
fn contact_frames_reproduce_the_grasp() {
    for rotated in [false, true] {
        let (scene, grasps, hands) = run(rotated, &TransitionParams::default());
        assert_eq!(hands.hands.len(), T * 2 * POSE_DIM);
        assert_eq!(hands.joints52.len(), T * NUM_HAND_LAYOUT_JOINTS * 3);
        let g = &grasps.grasps[0].h;
        for t in 60..90 {
            assert_eq!(hands.pose(t, Hand::Right), g.as_slice(), "frame {t}");
            assert_eq!(hands.states[t][1], HandState::Contact);
            assert_eq!(hands.closing[t][1], 1.0);
        }
        // The world joints of the right hand are the grasp's joints posed by the object.
        let posed = forward(&right(), g).unwrap();
        let pose = scene.object.poses[70];
        for j in 1..16 {
            let want = pose.transform_point(posed.joints[j]);
            assert!((hands.joint(70, 36 + j) - want).length() < 1e-6);
        }
        // The body joints are the input's.
        for j in 0..NUM_BODY_JOINTS {
            assert_eq!(hands.joint(70, j), scene.persons[0].joint(70, j));
        }
    }
}

#[test]
fn free_hands_are_body_attached_with_rest_fingers() {
    let (scene, _, hands) = run(true, &TransitionParams::default());
    let mean = right().prior.mean;
    let pose = scene.object.poses[0];
    let p = &scene.persons[0];
    for t in (0..30).chain(0..T) {
        for hand in Hand::BOTH {
            if hands.states[t][hand.index()] != HandState::Free {
                continue;
            }
            let h = hands.pose(t, hand);
            let wrist = pose.transform_point(Vec3::new(h[3], h[4], h[5]));
            assert!((wrist - p.joint(t, hand.wrist_joint())).length() < 1e-5);
            let want = body_wrist_rotation(p.frame(t), hand);
            let got = pose.rotation * Quat::from_scaled_axis(Vec3::new(h[0], h[1], h[2]));
            assert!(got.dot(want).abs() > 1.0 - 1e-5, "frame {t}");
            let rest = match hand {
                Hand::Right => mean.clone(),
                Hand::Left => HandAsset::builtin(Hand::Left).unwrap().prior.mean,
            };
            assert_eq!(&h[6..], rest.as_slice());
        }
    }
    // The left hand never has a phase.
    assert!(hands.states.iter().all(|s| s[0] == HandState::Free));
}

#[test]
fn fingers_open_far_from_the_object_and_close_near_it() {
    let params = TransitionParams {
        rest: RestFingers::Flat,
        ..TransitionParams::default()
    };
    let (_, _, hands) = run(false, &params);
    // At the start of the pre phase the fingers are (almost) at rest.
    assert_eq!(hands.states[30][1], HandState::Pre);
    assert!(hands.closing[30][1] < 1e-3);
    assert!(
        hands.pose(30, Hand::Right)[6..]
            .iter()
            .all(|&v| v.abs() < 1e-3)
    );
    // The closing weight rises through the pre phase and falls through the post phase.
    for t in 31..60 {
        assert!(hands.closing[t][1] >= hands.closing[t - 1][1] - 1e-6, "{t}");
    }
    assert!(hands.closing[59][1] > 0.8);
    for t in 91..120 {
        assert!(hands.closing[t][1] <= hands.closing[t - 1][1] + 1e-6, "{t}");
    }
    assert!(hands.closing[119][1] < 0.05);
}

#[test]
fn no_closing_beyond_the_proximity_range() {
    // The palm 40 cm above the box late in the transition: weight exactly 0, fingers at rest;
    // at the grasp wrist the weight is the time factor alone.
    let asset = right();
    let sdf = box_sdf();
    let params = TransitionParams::default();
    let rest = rest_fingers(&asset, RestFingers::PriorMean).unwrap();
    let mut grasp = flat_on_top(&asset, 0.001);
    grasp[6..].copy_from_slice(&[0.05; FINGER_DIM]);
    let target = GraspTarget::new(&asset, grasp, &rest, &sdf, &params).unwrap();
    let far = (Quat::IDENTITY, target.position + Vec3::new(0.0, 0.8, 0.0));
    // x = 0.5: the wrist is halfway, 40 cm above the grasp.
    let b = blend(&asset, &sdf, &params, &rest, &target, far, 0.5).unwrap();
    assert_eq!(b.weight, 0.0);
    assert_eq!(&b.h[6..], rest.as_slice());
    let near = (target.rotation, target.position);
    let b = blend(&asset, &sdf, &params, &rest, &target, near, 0.5).unwrap();
    assert!((b.weight - 0.5).abs() < 1e-6, "{}", b.weight);
}

/// Largest per-frame displacement of any of the right hand's 15 world finger joints and its
/// posed wrist.
fn max_jump(scene: &Scene, hands: &PersonHands, frames: std::ops::Range<usize>) -> f32 {
    let asset = right();
    let world = |t: usize| {
        let posed = forward(&asset, hands.pose(t, Hand::Right)).unwrap();
        let pose = scene.object.poses[t];
        posed
            .joints
            .iter()
            .map(|&j| pose.transform_point(j))
            .collect::<Vec<_>>()
    };
    frames
        .map(|t| {
            world(t)
                .iter()
                .zip(world(t + 1))
                .map(|(a, b)| a.distance(b))
                .fold(0.0, f32::max)
        })
        .fold(0.0, f32::max)
}

#[test]
fn transitions_are_continuous() {
    let (scene, _, hands) = run(true, &TransitionParams::default());
    // Bound: the wrist offset body → grasp is 8 cm, spread over 31 frames by an ease of slope
    // ≤ 1.875 (0.5 cm/frame), plus the body wrist's own speed (≤ 1.4 cm/frame here) and the
    // fingers closing (≤ 0.5 cm/frame): 2.5 cm per frame. Without transitions the grasp wrist
    // would jump 8 cm at frames 60 and 90.
    let all = max_jump(&scene, &hands, 0..T - 1);
    assert!(all < 0.025, "max jump {all}");
    let boundaries = [29, 59, 89, 119 - 1];
    for b in boundaries {
        let j = max_jump(&scene, &hands, b..b + 1);
        assert!(j < 0.02, "jump {j} at {b}");
    }
}

#[test]
fn no_finger_point_inside_the_object() {
    for rest in [RestFingers::PriorMean, RestFingers::Flat] {
        let params = TransitionParams {
            rest,
            ..TransitionParams::default()
        };
        let sdf = box_sdf();
        let (_, grasps, hands) = run(false, &params);
        let asset = right();
        let grasp = forward(&asset, &grasps.grasps[0].h).unwrap();
        let tau = -(params.clearance + (-deepest_point(&grasp, &sdf).0).max(0.0));
        for t in 0..T {
            let posed = forward(&asset, hands.pose(t, Hand::Right)).unwrap();
            let (d, _) = deepest_point(&posed, &sdf);
            assert!(d >= tau, "{rest:?} frame {t}: {d} < {tau}");
        }
    }
}

#[test]
fn blend_opens_fingers_that_would_enter_the_object() {
    // Palm 5 mm above the top face, strongly flexed rest fingers (2.5 × the prior mean) that curl
    // into the box, a flat grasp: the wanted blend penetrates, the chosen one does not.
    let asset = right();
    let sdf = box_sdf();
    let params = TransitionParams::default();
    let rest: [f32; FINGER_DIM] = std::array::from_fn(|i| 2.5 * asset.prior.mean[i]);
    let grasp = flat_on_top(&asset, 0.001);
    let target = GraspTarget::new(&asset, grasp, &rest, &sdf, &params).unwrap();
    let body = (
        Quat::IDENTITY,
        Vec3::new(grasp[3], grasp[4] + 0.004, grasp[5]),
    );
    let x = 0.3;
    let naive = compose_pose(body.0, body.1.lerp(target.position, smootherstep(x)), &rest);
    let (d, _) = deepest_point(&forward(&asset, &naive).unwrap(), &sdf);
    assert!(
        d < target.threshold - 0.005,
        "the test pose must penetrate: {d}"
    );
    let b = blend(&asset, &sdf, &params, &rest, &target, body, x).unwrap();
    let (d, _) = deepest_point(&forward(&asset, &b.h).unwrap(), &sdf);
    assert!(d >= target.threshold, "{d}");
    assert!(!b.pushed);
    // A wrist placed inside the box is pushed out.
    let inside = (Quat::IDENTITY, Vec3::new(0.0, 0.05, 0.0));
    let b = blend(&asset, &sdf, &params, &rest, &target, inside, 0.0).unwrap();
    assert!(b.pushed);
    let (d, _) = deepest_point(&forward(&asset, &b.h).unwrap(), &sdf);
    assert!(d >= target.threshold - 1e-3, "{d}");
}

#[test]
fn mismatched_inputs_are_errors() {
    let (scene, mut phases, mut grasps) = scene(false);
    let sdf = box_sdf();
    let hands = HandModels::builtin().unwrap();
    let params = TransitionParams::default();
    grasps.grasps[0].h.pop();
    let e = scene_hands(&scene, &phases, &grasps, &sdf, &hands, &params);
    assert!(matches!(e, Err(TransitionError::Grasp { .. })));
    phases.hands.clear();
    let e = scene_hands(&scene, &phases, &grasps, &sdf, &hands, &params);
    assert!(matches!(e, Err(TransitionError::Shape(_))));
    assert!(
        TransitionParams {
            max_distance: 0.0,
            ..TransitionParams::default()
        }
        .check()
        .is_err()
    );
}
