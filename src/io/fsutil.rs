//! File-system helpers shared by the readers and writers: whole-file reads with
//! [`DataError`]s that name the file, atomic writes, and manifest-relative paths.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::DataError;

/// Read a whole file into memory.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, DataError> {
    std::fs::read(path).map_err(|e| DataError::io(path, e))
}

/// Read a whole UTF-8 text file into memory.
pub fn read_text(path: &Path) -> Result<String, DataError> {
    let bytes = read_bytes(path)?;
    String::from_utf8(bytes).map_err(|e| {
        DataError::parse(
            path,
            "text",
            format!("not valid UTF-8 (at byte {})", e.utf8_error().valid_up_to()),
        )
    })
}

/// Write `bytes` to `path` atomically: a temporary file in the same folder is written, flushed
/// to disk and renamed over `path`, so readers never see a partial file. The folder must exist.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), DataError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let io = |e: std::io::Error| DataError::io(path, e);
    let mut tmp = tempfile::Builder::new()
        .prefix(".mochi-tmp-")
        .tempfile_in(dir)
        .map_err(io)?;
    tmp.write_all(bytes).map_err(io)?;
    tmp.flush().map_err(io)?;
    tmp.as_file().sync_data().map_err(io)?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // `tempfile` creates files readable by the owner only; outputs are ordinary files.
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))
            .map_err(io)?;
    }
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}

/// `message` with its first letter in lower case (library messages are capitalised; ours are
/// not).
pub(crate) fn lower_first(message: &str) -> String {
    let mut chars = message.chars();
    match chars.next() {
        Some(c) => c.to_lowercase().chain(chars).collect(),
        None => String::new(),
    }
}

/// Resolve `relative` against the folder of `base_file` (absolute paths are kept as they are).
pub fn resolve_relative(base_file: &Path, relative: &Path) -> PathBuf {
    if relative.is_absolute() {
        return relative.to_path_buf();
    }
    match base_file.parent() {
        Some(dir) => dir.join(relative),
        None => relative.to_path_buf(),
    }
}

/// The lowercase extension of `path` (`""` when there is none).
pub fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp_file() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("a.bin");
        write_atomic(&path, b"first").expect("write");
        write_atomic(&path, b"second").expect("rewrite");
        assert_eq!(std::fs::read(&path).expect("read"), b"second");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .expect("list")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }

    #[test]
    fn atomic_write_into_missing_folder_names_the_file() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("missing").join("a.bin");
        let err = write_atomic(&path, b"x").expect_err("must fail");
        assert!(err.to_string().contains("a.bin"), "{err}");
    }

    #[test]
    fn relative_paths_resolve_against_the_manifest_folder() {
        let base = Path::new("/data/scene/scene.toml");
        assert_eq!(
            resolve_relative(base, Path::new("a.npy")),
            Path::new("/data/scene/a.npy")
        );
        assert_eq!(
            resolve_relative(base, Path::new("/abs/b.npy")),
            Path::new("/abs/b.npy")
        );
        assert_eq!(
            resolve_relative(Path::new("scene.toml"), Path::new("a.npy")),
            Path::new("a.npy")
        );
    }
}
