//! The clips of the CMU `.tar.gz`: clip names from member paths, the listing in natural order,
//! and reading named clips in one streaming pass.

use std::collections::{BTreeSet, HashMap};
use std::io::Read;
use std::path::Path;

use super::csv::parse_clip_csv;
use crate::io::DataError;

/// The clip name of an archive member: the path without its extension and without the folders
/// above the first `train`/`test` component (else above a `cmu_mocap` folder, else a leading
/// `data/`). `None` for what is not a clip (`.txt`/`.csv`, no hidden `._` file).
pub fn clip_name(archive_path: &str) -> Option<String> {
    let path = archive_path.trim_start_matches("./");
    let (stem, ext) = path.rsplit_once('.')?;
    if !matches!(ext, "txt" | "csv") || stem.ends_with('/') || stem.is_empty() {
        return None;
    }
    let parts: Vec<&str> = stem.split('/').filter(|s| !s.is_empty()).collect();
    let file = parts.last()?;
    if file.starts_with("._") || parts.iter().any(|p| p.starts_with('.')) {
        return None;
    }
    let start = parts
        .iter()
        .position(|p| *p == "train" || *p == "test")
        .or_else(|| parts.iter().position(|p| *p == "cmu_mocap").map(|i| i + 1))
        .or_else(|| (parts.len() > 1 && parts[0] == "data").then_some(1))
        .unwrap_or(0);
    (start < parts.len()).then(|| parts[start..].join("/"))
}

/// The file stem of a converted clip: the name with `/` replaced by `-`.
pub fn flat_name(name: &str) -> String {
    name.replace('/', "-")
}

/// Order names with their digit runs compared as numbers (`walking_2` before `walking_10`).
pub(super) fn natural_key(s: &str) -> Vec<(String, u64)> {
    let mut key = Vec::new();
    let mut text = String::new();
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        if c.is_ascii_digit() {
            let mut digits = String::from(c);
            while let Some(d) = chars.peek().filter(|d| d.is_ascii_digit()) {
                digits.push(*d);
                chars.next();
            }
            key.push((
                std::mem::take(&mut text),
                digits.parse().unwrap_or(u64::MAX),
            ));
        } else {
            text.push(c);
        }
    }
    key.push((text, 0));
    key
}

/// Walk the regular files of a `.tar.gz`, calling `visit(entry path, reader)` for each.
fn for_each_entry(
    tar_gz: &Path,
    mut visit: impl FnMut(&str, &mut dyn Read) -> Result<(), DataError>,
) -> Result<(), DataError> {
    let io = |e: std::io::Error| DataError::io(tar_gz, e);
    let file = std::fs::File::open(tar_gz).map_err(io)?;
    let gz = flate2::read::GzDecoder::new(std::io::BufReader::new(file));
    let mut archive = tar::Archive::new(gz);
    for entry in archive.entries().map_err(io)? {
        let mut entry = entry.map_err(io)?;
        if !entry.header().entry_type().is_file() {
            continue;
        }
        let path = entry.path().map_err(io)?.to_string_lossy().into_owned();
        visit(&path, &mut entry)?;
    }
    Ok(())
}

/// The clip names in a `.tar.gz` ([`clip_name`]), in natural order.
pub fn list_clips(tar_gz: &Path) -> Result<Vec<String>, DataError> {
    let mut names = Vec::new();
    for_each_entry(tar_gz, |path, _| {
        if let Some(name) = clip_name(path) {
            names.push(name);
        }
        Ok(())
    })?;
    names.sort_by_cached_key(|n| natural_key(n));
    names.dedup();
    Ok(names)
}

/// One clip read from an archive.
pub(super) struct RawClip {
    pub(super) name: String,
    pub(super) entry: String,
    pub(super) rows: Vec<Vec<f32>>,
}

/// The named clips with their archive members ([`read_clips_from_tar`] keeps name and rows).
pub(super) fn read_raw_clips(tar_gz: &Path, names: &[&str]) -> Result<Vec<RawClip>, DataError> {
    let wanted: BTreeSet<&str> = names.iter().copied().collect();
    let mut found: HashMap<String, RawClip> = HashMap::new();
    for_each_entry(tar_gz, |path, reader| {
        let Some(name) = clip_name(path) else {
            return Ok(());
        };
        if !wanted.contains(name.as_str()) || found.contains_key(&name) {
            return Ok(());
        }
        let origin = tar_gz.join(path);
        let mut bytes = Vec::new();
        reader
            .read_to_end(&mut bytes)
            .map_err(|e| DataError::io(&origin, e))?;
        let text = String::from_utf8(bytes).map_err(|e| {
            DataError::parse(
                &origin,
                "text",
                format!("not valid UTF-8 (at byte {})", e.utf8_error().valid_up_to()),
            )
        })?;
        let rows = parse_clip_csv(&text, &origin)?;
        found.insert(
            name.clone(),
            RawClip {
                name,
                entry: path.to_string(),
                rows,
            },
        );
        Ok(())
    })?;
    let missing: Vec<String> = wanted
        .iter()
        .filter(|n| !found.contains_key(**n))
        .map(|n| format!("`{n}`"))
        .collect();
    if !missing.is_empty() {
        return Err(DataError::invalid(
            tar_gz,
            "clips",
            None,
            format!(
                "no clip {} in the archive; names look like `train/walking/walking_1` \
                 (see `list_clips`)",
                missing.join(", ")
            ),
        ));
    }
    let mut out = Vec::with_capacity(names.len());
    for (i, name) in names.iter().enumerate() {
        // Move each clip out at its last request, clone it for earlier repeats.
        let clip = if names[i + 1..].contains(name) {
            found.get(*name).map(|c| RawClip {
                name: c.name.clone(),
                entry: c.entry.clone(),
                rows: c.rows.clone(),
            })
        } else {
            found.remove(*name)
        };
        out.extend(clip);
    }
    Ok(out)
}

/// A clip's name and rows.
pub type NamedClip = (String, Vec<Vec<f32>>);

/// Read the named clips from a `.tar.gz` in one streaming pass; returned in the order of
/// `names`. A name not in the archive is an error that lists it.
pub fn read_clips_from_tar(tar_gz: &Path, names: &[&str]) -> Result<Vec<NamedClip>, DataError> {
    Ok(read_raw_clips(tar_gz, names)?
        .into_iter()
        .map(|c| (c.name, c.rows))
        .collect())
}
