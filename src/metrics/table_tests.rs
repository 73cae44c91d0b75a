use super::*;

fn label(scene: &str, method: &str) -> Vec<(String, String)> {
    vec![
        ("scene".into(), scene.into()),
        ("method".into(), method.into()),
    ]
}

/// 2 rows × 2 metric columns, one missing value.
fn table() -> Table {
    let mut t = Table::new("Motion metrics", vec!["FS".into(), "Jitter".into()]);
    t.push_row(label("demo", "input"), vec![Some(1.23456), None]);
    t.push_row(label("demo", "ours"), vec![Some(0.5), Some(-0.00001)]);
    t
}

#[test]
fn markdown_exact() {
    let want = "## Motion metrics\n\n\
                | scene | method | FS | Jitter |\n\
                | --- | --- | ---: | ---: |\n\
                | demo | input | 1.2346 | – |\n\
                | demo | ours | 0.5000 | 0.0000 |\n";
    assert_eq!(table().to_markdown(), want);
}

#[test]
fn csv_exact() {
    let want = "scene,method,FS,Jitter\ndemo,input,1.2346,\ndemo,ours,0.5000,0.0000\n";
    assert_eq!(table().to_csv(), want);
}

#[test]
fn json_exact_and_valid() {
    let want = "{\n  \"title\": \"Motion metrics\",\n  \"columns\": [\"FS\", \"Jitter\"],\n  \"rows\": [\n    \
                {\"label\": {\"scene\": \"demo\", \"method\": \"input\"}, \"values\": [1.2346, null]},\n    \
                {\"label\": {\"scene\": \"demo\", \"method\": \"ours\"}, \"values\": [0.5000, 0.0000]}\n  ]\n}\n";
    let json = table().to_json();
    assert_eq!(json, want);
    let v: serde_json::Value = serde_json::from_str(&json).expect("valid JSON");
    assert_eq!(v["rows"][1]["values"][0], serde_json::json!(0.5));
    assert!(v["rows"][0]["values"][1].is_null());
}

#[test]
fn escaping_padding_and_empty() {
    let mut t = Table::new("", vec!["a".into(), "b".into()]);
    t.push_row(
        vec![("name".into(), "x,\"y\"|z".into())],
        vec![Some(f64::NAN)],
    );
    assert_eq!(t.to_csv(), "name,a,b\n\"x,\"\"y\"\"|z\",,\n");
    assert_eq!(
        t.to_markdown(),
        "| name | a | b |\n| --- | ---: | ---: |\n| x,\"y\"\\|z | – | – |\n"
    );
    let empty = Table::new("e", vec![]);
    assert_eq!(
        empty.to_json(),
        "{\n  \"title\": \"e\",\n  \"columns\": [],\n  \"rows\": []\n}\n"
    );
    assert!(serde_json::from_str::<serde_json::Value>(&t.to_json()).is_ok());
}

#[test]
fn number_format() {
    assert_eq!(format_number(2.0).as_deref(), Some("2.0000"));
    assert_eq!(format_number(-0.0).as_deref(), Some("0.0000"));
    assert_eq!(format_number(-1.5).as_deref(), Some("-1.5000"));
    assert_eq!(format_number(f64::INFINITY), None);
}

#[test]
fn write_all_is_atomic_and_byte_identical_on_repeat() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("tables");
    let t = table();
    let first = t.write_all(&out, "motion").expect("write");
    let names: Vec<String> = first
        .iter()
        .map(|p| {
            p.file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    assert_eq!(names, ["motion.md", "motion.csv", "motion.json"]);
    let bytes: Vec<Vec<u8>> = first.iter().map(|p| fs::read(p).expect("read")).collect();
    assert_eq!(bytes[1], t.to_csv().as_bytes());
    let second = t.write_all(&out, "motion").expect("rewrite");
    assert_eq!(first, second);
    for (p, b) in second.iter().zip(&bytes) {
        assert_eq!(&fs::read(p).expect("read"), b);
    }
    // No temporary files left behind.
    assert_eq!(fs::read_dir(&out).expect("list").count(), 3);
    assert!(t.write_all(&out, "../x").is_err());
    assert!(t.write_all(&out, "").is_err());
}
