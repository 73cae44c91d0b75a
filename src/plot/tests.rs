//! Tests of the contact sheet.

use glam::Vec3;

use super::*;
use crate::display::CONTACT_COLOR_SRGB;
use crate::io::glb_scene::tests::synthetic_scene;
use crate::scene::{Mesh, Scene};

fn count_color(img: &RgbImage, c: Rgb) -> usize {
    img.as_raw().chunks_exact(3).filter(|p| *p == c).count()
}

fn small_opts() -> SheetOptions {
    SheetOptions {
        frames: 4,
        cell_px: 120,
        ..Default::default()
    }
}

/// The pixel size of a sheet, from the same layout rules as the renderer.
fn expected_size(rows: &[SheetRow<'_>], opts: &SheetOptions) -> (u32, u32) {
    let cell = opts.cell_px as i64;
    let s = (opts.cell_px / 110).max(1);
    let pad = 4 * s as i64;
    let title_w = rows
        .iter()
        .flat_map(|r| font::wrap(r.0, 10))
        .map(|l| font::text_width(&l, s) as i64)
        .max()
        .unwrap_or(0)
        .max(font::text_width("ROW", s) as i64)
        + 2 * pad;
    let gap = (cell / 16).max(4);
    let header = 7 * s as i64 + 2 * pad;
    let nv = opts.views.len() as i64;
    let w = title_w + nv * (opts.frames as i64 * cell + gap) - gap + pad;
    let h = header + rows.len() as i64 * (cell + 2) - 2 + pad;
    (w as u32, h as u32)
}

#[test]
fn frames_are_evenly_spaced() {
    assert_eq!(sample_frames(100, 6), [0, 20, 40, 59, 79, 99]);
    assert_eq!(sample_frames(1, 3), [0, 0, 0]);
    assert_eq!(sample_frames(9, 1), [4]);
    assert!(sample_frames(0, 6).is_empty());
    assert_eq!(sample_frames(3, 3), [0, 1, 2]);
}

#[test]
fn sheet_has_the_expected_size_and_shows_the_persons() {
    let a = synthetic_scene(2, 30);
    let b = synthetic_scene(1, 12);
    let contacts = vec![vec![true; 30], vec![false; 30]];
    let rows: Vec<SheetRow<'_>> = vec![
        ("input", &a, None),
        ("ground truth", &a, Some(&contacts)),
        ("out", &b, None),
    ];
    let opts = small_opts();
    let img = render_contact_sheet(&rows, &opts);
    assert_eq!((img.width(), img.height()), expected_size(&rows, &opts));
    // Not blank: both person colours and the contact colour appear.
    assert!(count_color(&img, person_color(0)) > 200);
    assert!(count_color(&img, person_color(1)) > 100);
    assert!(count_color(&img, CONTACT_COLOR_SRGB) > 20);
    // Default options: 6 frames × 2 views at 220 px.
    let opts = SheetOptions::default();
    let img = render_contact_sheet(&rows[..1], &opts);
    assert_eq!(
        (img.width(), img.height()),
        expected_size(&rows[..1], &opts)
    );
    assert!(img.width() > 12 * 220 && img.height() > 220);
}

#[test]
fn contacts_only_draw_red_where_flagged() {
    let a = synthetic_scene(1, 10);
    let none = vec![vec![false; 10]];
    let img = render_contact_sheet(&[("x", &a, Some(&none))], &small_opts());
    assert_eq!(count_color(&img, CONTACT_COLOR_SRGB), 0);
    let some = vec![vec![true; 10]];
    let img = render_contact_sheet(&[("x", &a, Some(&some))], &small_opts());
    assert!(count_color(&img, CONTACT_COLOR_SRGB) > 0);
}

#[test]
fn rendering_is_deterministic_and_round_trips_as_png() {
    let a = synthetic_scene(2, 20);
    let rows: Vec<SheetRow<'_>> = vec![("a", &a, None)];
    let img = render_contact_sheet(&rows, &small_opts());
    let again = render_contact_sheet(&rows, &small_opts());
    let (p1, p2) = (
        encode_png(&img).expect("png"),
        encode_png(&again).expect("png"),
    );
    assert_eq!(p1, p2);
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join("sheet.png");
    write_png(&path, &img).expect("write");
    let bytes = std::fs::read(&path).expect("read");
    assert_eq!(bytes, p1);
    let mut dec = png::Decoder::new(std::io::Cursor::new(&bytes))
        .read_info()
        .expect("header");
    let mut buf = vec![0; dec.output_buffer_size().expect("size")];
    let info = dec.next_frame(&mut buf).expect("frame");
    assert_eq!((info.width, info.height), (img.width(), img.height()));
    assert_eq!(&buf[..info.buffer_size()], img.as_raw());
}

#[test]
fn front_view_is_upright() {
    // The head (y ≈ 1.6) must be drawn above the feet: the person's colour appears in the upper
    // part of the first cell and the ground line below it.
    let a = synthetic_scene(1, 1);
    let opts = SheetOptions {
        frames: 1,
        views: vec![View::Front],
        cell_px: 200,
        ..Default::default()
    };
    let img = render_contact_sheet(&[("a", &a, None)], &opts);
    let c = person_color(0);
    let mut rows_with = Vec::new();
    for y in 0..img.height() {
        if (0..img.width()).any(|x| img.get(x, y) == Some(c)) {
            rows_with.push(y);
        }
    }
    let (top, bottom) = (rows_with[0], *rows_with.last().expect("rows"));
    // The head disc is the widest blob at the top; check the head is at the top by finding the
    // row with most person pixels in the upper half.
    let width_at = |y: u32| {
        (0..img.width())
            .filter(|&x| img.get(x, y) == Some(c))
            .count()
    };
    let widest = (top..=bottom).max_by_key(|&y| width_at(y)).expect("widest");
    assert!(
        widest < (top + bottom) / 2,
        "head should be up: {top}..{bottom}, widest {widest}"
    );
}

#[test]
fn degenerate_input_does_not_panic() {
    let mut empty = synthetic_scene(1, 3);
    empty.object.poses.clear();
    empty.persons[0].joints.clear();
    let mut nan = synthetic_scene(2, 5);
    nan.persons[0].joints[3] = Vec3::NAN;
    nan.persons[1].joints.truncate(30);
    nan.mesh.faces.push([0, 1, 1000]);
    nan.object.poses[1].translation = Vec3::splat(f32::INFINITY);
    let mut meshless = synthetic_scene(1, 2);
    meshless.mesh = Mesh {
        vertices: Vec::new(),
        faces: Vec::new(),
    };
    let mut far = synthetic_scene(1, 2);
    far.persons[0].joints[5] = Vec3::splat(1.0e30);
    let flags = vec![vec![true]];
    let rows: Vec<SheetRow<'_>> = vec![
        ("", &empty, Some(&flags)),
        ("nan", &nan, Some(&[])),
        ("a very long title that needs wrapping", &meshless, None),
        ("far", &far, Some(&flags)),
    ];
    for opts in [
        SheetOptions {
            frames: 0,
            views: Vec::new(),
            cell_px: 0,
            fit_each_view: true,
        },
        SheetOptions {
            frames: 1000,
            views: vec![View::Side; 20],
            cell_px: 100_000,
            fit_each_view: false,
        },
        small_opts(),
    ] {
        let img = render_contact_sheet(&rows, &opts);
        assert!(img.width() > 0 && img.height() > 0);
    }
    let none: [SheetRow<'_>; 0] = [];
    let img = render_contact_sheet(&none, &small_opts());
    assert!(img.width() > 0 && img.height() > 0);
}

/// Renders the demo scene to `/tmp/demo_sheet.png` (run with `--ignored`, then look at it).
#[test]
#[ignore]
fn demo_scene_sheet() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene: Scene =
        crate::io::read_scene(&root.join("assets/demo/scene.toml")).expect("demo scene");
    let frames = scene.frames();
    let contacts: Vec<Vec<bool>> = scene
        .persons
        .iter()
        .map(|_| (0..frames).map(|t| t >= frames / 3).collect())
        .collect();
    let rows: Vec<SheetRow<'_>> = vec![
        ("input", &scene, None),
        ("with contacts", &scene, Some(&contacts)),
    ];
    let img = render_contact_sheet(&rows, &SheetOptions::default());
    write_png(std::path::Path::new("/tmp/demo_sheet.png"), &img).expect("write");
    let detail = SheetOptions {
        frames: 3,
        views: vec![View::Front, View::Top, View::Side],
        cell_px: 300,
        fit_each_view: true,
    };
    let img = render_contact_sheet(&rows[1..], &detail);
    write_png(std::path::Path::new("/tmp/demo_sheet_detail.png"), &img).expect("write");
    let one = SheetOptions {
        frames: 1,
        cell_px: 420,
        ..detail
    };
    let img = render_contact_sheet(&rows[1..], &one);
    write_png(std::path::Path::new("/tmp/demo_sheet_one.png"), &img).expect("write");
}
