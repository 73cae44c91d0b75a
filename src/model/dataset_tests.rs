use super::*;
use crate::model::clip_source::list_source;
use std::path::PathBuf;

fn assets_list() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/cmu/clips.toml")
}

/// A 20 fps clip read from the committed fixtures.
fn fixture_person(file: &str) -> Person {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/cmu")
        .join(file);
    let (_, data) = crate::io::read_npy_f32(&path).unwrap();
    let joints: Vec<Vec3> = data
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect();
    let p = Person {
        name: file.into(),
        num_joints: NUM_BODY_JOINTS,
        joints,
        rotations: None,
    };
    crate::motion::resample::resample_person(&p, 30.0, PRIOR_FPS)
}

#[test]
fn mirroring_swaps_sides_and_is_an_involution() {
    let p = fixture_person("train-walking-walking_3.npy");
    let m = mirror_joints(&p.joints);
    assert_eq!(mirror_joints(&m), p.joints);
    // Frame 0: the mirrored left hip is the reflected right hip; the pelvis stays on its x.
    assert_eq!(
        m[1],
        Vec3::new(-p.joints[2].x, p.joints[2].y, p.joints[2].z)
    );
    assert_eq!(
        m[0],
        Vec3::new(-p.joints[0].x, p.joints[0].y, p.joints[0].z)
    );
    // Features: the left foot contacts of the mirror are the right ones of the original, the
    // root height is unchanged.
    let f = to_features(&p.joints, 20.0).unwrap();
    let g = to_features(&m, 20.0).unwrap();
    for t in 0..f.frames {
        let (a, b) = (f.contacts(t).unwrap(), g.contacts(t).unwrap());
        assert_eq!([a[0], a[1]], [b[2], b[3]], "frame {t}");
        assert!((f.frame(t).unwrap()[3] - g.frame(t).unwrap()[3]).abs() < 1e-5);
    }
}

#[test]
fn windows_cover_the_clip_at_the_stated_stride() {
    let p = DatasetParams::default();
    let w = clip_windows(3, 130, &p);
    assert_eq!(
        w.iter().map(|w| (w.start, w.len)).collect::<Vec<_>>(),
        vec![(0, 120), (10, 120)]
    );
    assert!(w.iter().all(|w| w.clip == 3));
    // 95 frames: an 80-frame window (length step 20) at 0, 10 and one ending at the end.
    let w = clip_windows(0, 95, &p);
    assert_eq!(
        w.iter().map(|w| (w.start, w.len)).collect::<Vec<_>>(),
        vec![(0, 80), (10, 80), (15, 80)]
    );
    // Shorter than the minimum window: none.
    assert!(clip_windows(0, 39, &p).is_empty());
    assert_eq!(clip_windows(0, 40, &p).len(), 1);
}

#[test]
fn held_out_split_is_by_name_and_deterministic() {
    let names: Vec<String> = (0..400).map(|i| format!("clip_{i}")).collect();
    let held = names.iter().filter(|n| is_held_out(n, 0.1)).count();
    assert!((20..=60).contains(&held), "{held} of 400 held out at 10 %");
    assert!(
        names
            .iter()
            .all(|n| is_held_out(n, 0.1) == is_held_out(n, 0.1))
    );
    assert!(!names.iter().any(|n| is_held_out(n, 0.0)));
}

#[test]
fn builds_from_the_committed_clips() {
    let params = DatasetParams {
        held_out: 0.3,
        ..DatasetParams::default()
    };
    let ds = build_dataset(&assets_list(), &params).unwrap();
    assert!(ds.skipped.is_empty(), "{:?}", ds.skipped);
    let originals = ds.clips.iter().filter(|c| !c.mirrored).count();
    assert_eq!(originals, 6);
    // Every training clip has its mirror; held-out clips have none.
    for c in &ds.clips {
        let mirrored = ds
            .clips
            .iter()
            .any(|o| o.name == c.name && o.mirrored != c.mirrored);
        assert_eq!(mirrored, c.split == Split::Train, "{}", c.name);
        assert_eq!(c.source_fps, 30.0);
        assert_eq!(
            c.frames + 1,
            crate::motion::resample::resample_len(c.source_frames, 30.0, 20.0)
        );
    }
    // Windows lie inside their clips, and the training features are normalised.
    for w in &ds.windows {
        assert!(w.start + w.len <= ds.clips[w.clip].frames);
        assert_eq!(ds.window_features(w).len(), w.len * FEATURE_DIM);
    }
    let train: Vec<&Vec<f32>> = ds
        .clips
        .iter()
        .zip(&ds.features)
        .filter(|(c, _)| c.split == Split::Train)
        .map(|(_, f)| f)
        .collect();
    let n: usize = train.iter().map(|f| f.len() / FEATURE_DIM).sum();
    for col in [0, 3, 10, 100, 200] {
        let mean: f64 = train
            .iter()
            .flat_map(|f| f.chunks_exact(FEATURE_DIM).map(move |r| r[col] as f64))
            .sum::<f64>()
            / n as f64;
        assert!(mean.abs() < 1e-3, "column {col}: mean {mean}");
    }
    // Deterministic, and the hash follows the content.
    let again = build_dataset(&assets_list(), &params).unwrap();
    assert_eq!(again.data_hash, ds.data_hash);
    assert_eq!(again, ds);
    let other = build_dataset(
        &assets_list(),
        &DatasetParams {
            stride: 20,
            ..params
        },
    )
    .unwrap();
    assert_ne!(other.data_hash, ds.data_hash);
}

#[test]
fn bad_clips_are_skipped_with_their_reason() {
    let good = fixture_person("train-walking-walking_3.npy");
    let mut short = good.clone();
    short.joints.truncate(30 * NUM_BODY_JOINTS);
    let mut nan = good.clone();
    nan.joints[5 * NUM_BODY_JOINTS + 4].y = f32::NAN;
    // A broken skeleton: the left knee jumps 1 m off the leg in frames 20..25.
    let mut broken = good.clone();
    for t in 20..25 {
        broken.joints[t * NUM_BODY_JOINTS + 4].x += 1.0;
    }
    let persons = vec![
        ("good".to_string(), good),
        ("short".to_string(), short),
        ("nan".to_string(), nan),
        ("broken".to_string(), broken),
    ];
    let params = DatasetParams {
        held_out: 0.0,
        ..DatasetParams::default()
    };
    let ds = build_from_persons(&persons, &params).unwrap();
    assert_eq!(ds.clips.len(), 2, "the good clip and its mirror");
    let reason = |name: &str| {
        ds.skipped
            .iter()
            .find(|s| s.name == name)
            .map(|s| s.reason.clone())
            .unwrap_or_default()
    };
    assert_eq!(ds.skipped.len(), 3);
    assert!(
        reason("short").contains("shorter than the minimum window"),
        "{}",
        reason("short")
    );
    assert!(reason("nan").contains("frame 5"), "{}", reason("nan"));
    let b = reason("broken");
    assert!(
        b.contains("broken skeleton") && b.contains("left_knee"),
        "{b}"
    );
    // Nothing usable: an error that tells why.
    let err = build_from_persons(&persons[1..], &params)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("no training windows") && err.contains("skipped"),
        "{err}"
    );
}

#[test]
fn clip_lists_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let list = dir.path().join("list.toml");
    std::fs::write(&list, "[[clip]]\nfile = \"a.fbx\"\n").unwrap();
    let err = list_source(&list).unwrap_err().to_string();
    assert!(
        err.contains("clip[0].file") && err.contains("unknown clip format"),
        "{err}"
    );
    std::fs::write(&list, "[[clip]]\nfile = \"a.npy\"\n").unwrap();
    let err = list_source(&list).unwrap_err().to_string();
    assert!(err.contains("fps"), "{err}");
    std::fs::write(&list, "fps = 30.0\n[[clip]]\nfile = \"missing.npy\"\n").unwrap();
    let refs = list_source(&list).unwrap();
    assert_eq!(refs[0].name, "missing");
    // A listed file that does not exist is skipped with its reason, not a crash.
    let err = build_dataset(&list, &DatasetParams::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.npy"), "{err}");
    // Bad parameters name the key.
    let err = build_dataset(
        &list,
        &DatasetParams {
            stride: 0,
            ..DatasetParams::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("stride"), "{err}");
}
