//! The committed assets load and validate on a fresh clone (no open-data folder needed).

use std::path::Path;

#[test]
fn bundled_objects_are_canonical_and_valid() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/objects");
    for name in ["stool", "table", "cracker_box", "sugar_box", "gelatin_box"] {
        let p = dir.join(format!("{name}.ply"));
        let m = mochi::io::mesh::read_mesh(&p, 1.0).unwrap();
        mochi::io::mesh::validate_mesh(&p, &m).unwrap();
        let (lo, hi) = m.bounds().unwrap();
        assert!(lo.y.abs() < 1e-6, "{name} rests on y = 0: {lo}");
        assert!(
            (lo.x + hi.x).abs() < 1e-5 && (lo.z + hi.z).abs() < 1e-5,
            "{name} centred"
        );
        assert!(hi.y > 0.02, "{name} is y-up with height {}", hi.y);
    }
}

#[test]
fn demo_scene_loads_with_its_glitches() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo/scene.toml");
    let s = mochi::io::read_scene(&p).unwrap();
    assert_eq!(s.persons.len(), 2);
    assert_eq!(s.fps, mochi::assets::DEMO_FPS);
    let t = mochi::assets::SPIKE_FRAME;
    let p = &s.object.poses;
    let bump = (p[t].translation - (p[t - 1].translation + p[t + 1].translation) * 0.5).length();
    assert!(bump > 0.05, "spike of {bump} m at frame {t}");
}
