//! The evaluation table (SPEC §7): written as Markdown, CSV and JSON, byte-identical for the same
//! inputs.
//!
//! A table has `columns` (metric names) and rows; each row carries a label — ordered `(key, value)`
//! pairs such as `[("scene", "demo"), ("method", "input")]` — and one value per column. The label
//! keys of all rows, in order of first appearance, become the leading columns of the Markdown and
//! CSV forms. Every number is printed with exactly [`DECIMALS`] decimals (`-0.0000` prints as
//! `0.0000`); a missing value (`None`, or a non-finite number) prints as `–` in Markdown, an empty
//! field in CSV and `null` in JSON. A row with fewer values than columns is padded with missing
//! values, extra values are ignored.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};

/// Decimals printed for every number.
pub const DECIMALS: usize = 4;
/// Markdown cell of a missing value.
pub const MISSING_MARKDOWN: &str = "–";

/// One row: its label and one value per column.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Ordered `(key, value)` label pairs, e.g. `[("scene", "demo"), ("method", "input")]`.
    pub label: Vec<(String, String)>,
    /// One value per column; `None` = missing.
    pub values: Vec<Option<f64>>,
}

/// A metrics table.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Table {
    /// Title (a Markdown heading and a JSON field; not in the CSV).
    pub title: String,
    /// Metric column names.
    pub columns: Vec<String>,
    /// The rows, in output order.
    pub rows: Vec<Row>,
}

/// A number with [`DECIMALS`] decimals; `None` when not finite.
pub fn format_number(v: f64) -> Option<String> {
    if !v.is_finite() {
        return None;
    }
    let s = format!("{v:.DECIMALS$}");
    // -0.0000 (a tiny negative number or −0) prints without the sign.
    Some(match s.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => s,
    })
}

/// Markdown cell text: `|` escaped, line breaks as spaces.
fn md_cell(s: &str) -> String {
    s.replace('|', "\\|").replace(['\r', '\n'], " ")
}

/// CSV field (RFC 4180): quoted when it holds a comma, a quote or a line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// JSON string literal.
fn json_str(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".to_string())
}

impl Table {
    /// An empty table with a title and metric columns.
    pub fn new(title: impl Into<String>, columns: Vec<String>) -> Self {
        Self {
            title: title.into(),
            columns,
            rows: Vec::new(),
        }
    }

    /// Append a row.
    pub fn push_row(&mut self, label: Vec<(String, String)>, values: Vec<Option<f64>>) {
        self.rows.push(Row { label, values });
    }

    /// The label keys of all rows, in order of first appearance.
    pub fn label_keys(&self) -> Vec<String> {
        let mut keys: Vec<String> = Vec::new();
        for (k, _) in self.rows.iter().flat_map(|r| &r.label) {
            if !keys.contains(k) {
                keys.push(k.clone());
            }
        }
        keys
    }

    /// The label cells of `row` (one per key, empty when the row lacks it) and its formatted
    /// values (one per column).
    fn cells(&self, keys: &[String], row: &Row) -> (Vec<String>, Vec<Option<String>>) {
        let labels = keys
            .iter()
            .map(|k| {
                let v = row.label.iter().find(|(rk, _)| rk == k);
                v.map(|(_, v)| v.clone()).unwrap_or_default()
            })
            .collect();
        let values = (0..self.columns.len())
            .map(|i| row.values.get(i).copied().flatten().and_then(format_number))
            .collect();
        (labels, values)
    }

    /// Markdown: `## title`, a blank line, then a pipe table (labels left-, numbers right-aligned).
    pub fn to_markdown(&self) -> String {
        let keys = self.label_keys();
        let mut out = String::new();
        if !self.title.is_empty() {
            out.push_str(&format!("## {}\n\n", md_cell(&self.title)));
        }
        let header: Vec<String> = keys
            .iter()
            .chain(&self.columns)
            .map(|s| md_cell(s))
            .collect();
        out.push_str(&format!("| {} |\n", header.join(" | ")));
        let align: Vec<&str> = keys
            .iter()
            .map(|_| "---")
            .chain(self.columns.iter().map(|_| "---:"))
            .collect();
        out.push_str(&format!("| {} |\n", align.join(" | ")));
        for row in &self.rows {
            let (labels, values) = self.cells(&keys, row);
            let cells: Vec<String> = labels
                .iter()
                .map(|s| md_cell(s))
                .chain(
                    values
                        .into_iter()
                        .map(|v| v.unwrap_or_else(|| MISSING_MARKDOWN.to_string())),
                )
                .collect();
            out.push_str(&format!("| {} |\n", cells.join(" | ")));
        }
        out
    }

    /// CSV: a header of label keys and columns, one line per row, `\n` line ends.
    pub fn to_csv(&self) -> String {
        let keys = self.label_keys();
        let header: Vec<String> = keys
            .iter()
            .chain(&self.columns)
            .map(|s| csv_field(s))
            .collect();
        let mut out = header.join(",") + "\n";
        for row in &self.rows {
            let (labels, values) = self.cells(&keys, row);
            let fields: Vec<String> = labels
                .iter()
                .map(|s| csv_field(s))
                .chain(values.into_iter().map(Option::unwrap_or_default))
                .collect();
            out.push_str(&fields.join(","));
            out.push('\n');
        }
        out
    }

    /// JSON: `{"title", "columns", "rows": [{"label": {key: value…}, "values": [number|null…]}]}`,
    /// one row per line, numbers with [`DECIMALS`] decimals.
    pub fn to_json(&self) -> String {
        let keys = self.label_keys();
        let columns: Vec<String> = self.columns.iter().map(|c| json_str(c)).collect();
        let mut out = format!(
            "{{\n  \"title\": {},\n  \"columns\": [{}],\n  \"rows\": [",
            json_str(&self.title),
            columns.join(", ")
        );
        for (i, row) in self.rows.iter().enumerate() {
            let label: Vec<String> = row
                .label
                .iter()
                .map(|(k, v)| format!("{}: {}", json_str(k), json_str(v)))
                .collect();
            let (_, values) = self.cells(&keys, row);
            let values: Vec<String> = values
                .into_iter()
                .map(|v| v.unwrap_or_else(|| "null".into()))
                .collect();
            out.push_str(if i == 0 { "\n" } else { ",\n" });
            out.push_str(&format!(
                "    {{\"label\": {{{}}}, \"values\": [{}]}}",
                label.join(", "),
                values.join(", ")
            ));
        }
        out.push_str(if self.rows.is_empty() {
            "]\n}\n"
        } else {
            "\n  ]\n}\n"
        });
        out
    }

    /// Write `<stem>.md`, `<stem>.csv` and `<stem>.json` into `dir` (created if missing), each
    /// atomically (temporary file in `dir`, then rename). Returns the three paths.
    pub fn write_all(&self, dir: impl AsRef<Path>, stem: &str) -> io::Result<Vec<PathBuf>> {
        let dir = dir.as_ref();
        if stem.is_empty() || stem.contains(['/', '\\']) || stem == "." || stem == ".." {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("table file stem {stem:?} must be a plain, non-empty file name"),
            ));
        }
        fs::create_dir_all(dir)?;
        let mut paths = Vec::with_capacity(3);
        for (ext, text) in [
            ("md", self.to_markdown()),
            ("csv", self.to_csv()),
            ("json", self.to_json()),
        ] {
            let path = dir.join(format!("{stem}.{ext}"));
            write_atomic(&path, text.as_bytes())?;
            paths.push(path);
        }
        Ok(paths)
    }
}

/// Write `bytes` to `path` atomically: a uniquely named temporary file in the same directory,
/// flushed to disk, then renamed over `path`. The temporary file is removed on failure.
fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}.{}.{n}.tmp", std::process::id()));
    let result = (|| {
        let mut f = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
#[path = "table_tests.rs"]
mod tests;
