//! The CMU clip CSV files: one row of [`CMU_ROW_LEN`] comma-separated values per frame.

use std::path::Path;

use super::CMU_ROW_LEN;
use crate::io::DataError;
use crate::io::fsutil::read_text;

/// Read a clip CSV file: one row of [`CMU_ROW_LEN`] values per non-empty line.
pub fn read_clip_csv(path: &Path) -> Result<Vec<Vec<f32>>, DataError> {
    parse_clip_csv(&read_text(path)?, path)
}

/// Parse clip CSV text; errors name `origin`, the frame and the (1-based) line and value.
pub fn parse_clip_csv(text: &str, origin: &Path) -> Result<Vec<Vec<f32>>, DataError> {
    parse_rows(text, origin, CMU_ROW_LEN)
}

fn parse_rows(text: &str, origin: &Path, width: usize) -> Result<Vec<Vec<f32>>, DataError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let (n, frame) = (i + 1, rows.len());
        let invalid = |message: String| DataError::invalid(origin, "row", Some(frame), message);
        let mut row = Vec::with_capacity(width);
        for (k, token) in line.split(',').enumerate() {
            let token = token.trim();
            let v: f32 = token.parse().map_err(|_| {
                invalid(format!(
                    "line {n}, value {}: cannot parse `{token}` as a number",
                    k + 1
                ))
            })?;
            if !v.is_finite() {
                return Err(invalid(format!(
                    "line {n}, value {}: `{token}` is not finite",
                    k + 1
                )));
            }
            row.push(v);
        }
        if row.len() != width {
            return Err(invalid(format!(
                "line {n} has {} values, expected {width} (root position 3 + {} joints × 3)",
                row.len(),
                (width - 3) / 3
            )));
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(DataError::invalid(
            origin,
            "row",
            None,
            "the clip has no rows",
        ));
    }
    Ok(rows)
}
