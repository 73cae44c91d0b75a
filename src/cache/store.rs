//! The entry store: `<root>/v2/<step>/<key>/`.
//!
//! Format version 2 (the `v2` folder; bump it and describe the change here when the layout
//! changes):
//! - `output.bin`: the step's output bytes;
//! - `key.json`: the readable [`KeyParts`] of the entry;
//! - `meta.json`: payload digest and length, the entry's key and step, written last.
//!
//! An entry is served only when all of it belongs to the folder it sits in: the payload matches
//! the meta's digest and length, the meta names this folder's key and step, and `key.json`'s
//! parts hash to that key. An entry copied into another key's folder (by hand, by a sync tool,
//! on a cache shared between machines) is therefore a corrupt miss, never another node's data.
//! Version 1 had no key in the meta; its `v1` folder is ignored.
//!
//! Besides the entries, `<root>/v2/last/<node>.json` holds the last key parts seen for a node
//! identity, so a miss can be explained.
//!
//! Writes go to a temporary folder beside the entry and are renamed into place, so a reader sees
//! a whole entry or none. Two runs writing the same key race harmlessly: the loser finds a valid
//! entry and drops its copy. A corrupt or truncated entry reads as a miss with a reason.

use super::digest::Digest;
use super::key::KeyParts;
use serde::{Deserialize, Serialize};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

const LAYOUT: &str = "v2";
const OUTPUT: &str = "output.bin";
const KEY: &str = "key.json";
const META: &str = "meta.json";

static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// An error of a store operation the caller asked for (writing, listing, collecting).
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// A file system operation failed.
    #[error("cache: cannot {what} `{path}`: {source}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The path.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}

fn io_err<'a>(
    what: &'static str,
    path: &'a Path,
) -> impl FnOnce(std::io::Error) -> StoreError + 'a {
    move |source| StoreError::Io {
        what,
        path: path.to_path_buf(),
        source,
    }
}

/// Entry metadata, written last.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Meta {
    /// Digest of `output.bin`.
    pub payload: Digest,
    /// Length of `output.bin` in bytes.
    pub len: u64,
    /// The step name.
    pub step: String,
    /// The entry's key (its folder name).
    pub key: Digest,
    /// Seconds since the Unix epoch when written (for `gc`; never part of a key).
    pub created: u64,
}

/// A valid entry read from the store.
#[derive(Clone, Debug)]
pub struct Entry {
    /// The output bytes, verified against their digest.
    pub bytes: Vec<u8>,
    /// Their digest.
    pub digest: Digest,
}

/// The result of a lookup.
#[derive(Debug)]
pub enum Lookup {
    /// A valid entry.
    Hit(Entry),
    /// No entry under this key.
    Missing,
    /// An entry exists but is unreadable; the reason.
    Corrupt(String),
}

/// The cache store rooted at a folder.
#[derive(Clone, Debug)]
pub struct Store {
    root: PathBuf,
}

impl Store {
    /// A store rooted at `root` (created lazily).
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Store { root: root.into() }
    }

    /// The root folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    fn layout(&self) -> PathBuf {
        self.root.join(LAYOUT)
    }

    /// The folder of an entry.
    pub fn entry_dir(&self, step: &str, key: &Digest) -> PathBuf {
        self.layout().join(step).join(key.to_hex())
    }

    /// Look up an entry, verifying its payload.
    pub fn get(&self, step: &str, key: &Digest) -> Lookup {
        let dir = self.entry_dir(step, key);
        if !dir.exists() {
            return Lookup::Missing;
        }
        match read_entry(&dir) {
            Ok(e) => Lookup::Hit(e),
            Err(why) => Lookup::Corrupt(why),
        }
    }

    /// Store an entry atomically. An existing valid entry is kept; a corrupt one is replaced.
    pub fn put(&self, parts: &KeyParts, key: &Digest, bytes: &[u8]) -> Result<Digest, StoreError> {
        let step_dir = self.layout().join(&parts.step);
        fs::create_dir_all(&step_dir).map_err(io_err("create", &step_dir))?;
        let tmp = step_dir.join(format!(
            ".tmp-{}-{}-{}",
            key.short(),
            std::process::id(),
            TMP_COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        fs::create_dir_all(&tmp).map_err(io_err("create", &tmp))?;
        let digest = Digest::of(bytes);
        let meta = Meta {
            payload: digest,
            len: bytes.len() as u64,
            step: parts.step.clone(),
            key: *key,
            created: now(),
        };
        let result = (|| {
            write_file(&tmp.join(OUTPUT), bytes)?;
            write_file(&tmp.join(KEY), &to_json(parts))?;
            write_file(&tmp.join(META), &to_json(&meta))?;
            let dest = self.entry_dir(&parts.step, key);
            match fs::rename(&tmp, &dest) {
                Ok(()) => Ok(()),
                Err(_) if dest.exists() => {
                    if read_entry(&dest).is_ok() {
                        // Another run stored the same key first.
                        let _ = fs::remove_dir_all(&tmp);
                        Ok(())
                    } else {
                        let trash = step_dir.join(format!(
                            ".trash-{}-{}-{}",
                            key.short(),
                            std::process::id(),
                            TMP_COUNTER.fetch_add(1, Ordering::Relaxed)
                        ));
                        let _ = fs::rename(&dest, &trash);
                        let _ = fs::remove_dir_all(&trash);
                        match fs::rename(&tmp, &dest) {
                            Ok(()) => Ok(()),
                            Err(_) if read_entry(&dest).is_ok() => {
                                let _ = fs::remove_dir_all(&tmp);
                                Ok(())
                            }
                            Err(e) => Err(StoreError::Io {
                                what: "rename into",
                                path: dest.clone(),
                                source: e,
                            }),
                        }
                    }
                }
                Err(e) => Err(StoreError::Io {
                    what: "rename into",
                    path: dest.clone(),
                    source: e,
                }),
            }
        })();
        if result.is_err() {
            let _ = fs::remove_dir_all(&tmp);
        }
        result.map(|()| digest)
    }

    fn last_path(&self, node_identity: &str) -> PathBuf {
        self.layout().join("last").join(format!(
            "{}.json",
            Digest::of(node_identity.as_bytes()).short()
        ))
    }

    /// The key parts last recorded for a node identity, if readable.
    pub fn last_parts(&self, node_identity: &str) -> Option<KeyParts> {
        let bytes = fs::read(self.last_path(node_identity)).ok()?;
        serde_json::from_slice::<LastRecord>(&bytes)
            .ok()
            .filter(|r| r.node == node_identity)
            .map(|r| r.parts)
    }

    /// Record the key parts of a node identity (atomic).
    pub fn set_last_parts(&self, node_identity: &str, parts: &KeyParts) -> Result<(), StoreError> {
        let path = self.last_path(node_identity);
        if let Some(dir) = path.parent() {
            fs::create_dir_all(dir).map_err(io_err("create", dir))?;
        }
        let rec = LastRecord {
            node: node_identity.to_string(),
            parts: parts.clone(),
        };
        write_atomic(&path, &to_json(&rec))
    }

    /// Every entry folder, as `(step, key dir)`, sorted.
    pub fn entries(&self) -> Result<Vec<(String, PathBuf)>, StoreError> {
        let mut out = Vec::new();
        let layout = self.layout();
        if !layout.exists() {
            return Ok(out);
        }
        for step in sorted_dir(&layout)? {
            let name = file_name(&step);
            if name == "last" || !step.is_dir() {
                continue;
            }
            for entry in sorted_dir(&step)? {
                if entry.is_dir() && !file_name(&entry).starts_with('.') {
                    out.push((name.clone(), entry));
                }
            }
        }
        Ok(out)
    }

    /// Leftover temporary folders of interrupted writes.
    pub fn leftovers(&self) -> Result<Vec<PathBuf>, StoreError> {
        let mut out = Vec::new();
        let layout = self.layout();
        if !layout.exists() {
            return Ok(out);
        }
        for step in sorted_dir(&layout)? {
            if !step.is_dir() {
                continue;
            }
            for entry in sorted_dir(&step)? {
                if file_name(&entry).starts_with('.') {
                    out.push(entry);
                }
            }
        }
        Ok(out)
    }

    /// Remove a leftover of [`Store::leftovers`]: a temporary entry folder or a temporary file
    /// of an interrupted atomic write (e.g. in `last/`).
    pub fn remove_leftover(path: &Path) -> Result<(), StoreError> {
        if path.is_dir() {
            fs::remove_dir_all(path).map_err(io_err("remove", path))
        } else {
            fs::remove_file(path).map_err(io_err("remove", path))
        }
    }

    /// Verify one entry folder; `Err(reason)` when unreadable.
    pub fn verify_dir(dir: &Path) -> Result<u64, String> {
        read_entry(dir).map(|e| e.bytes.len() as u64)
    }

    /// The creation time of an entry folder (from its meta), if readable.
    pub fn created(dir: &Path) -> Option<u64> {
        let bytes = fs::read(dir.join(META)).ok()?;
        serde_json::from_slice::<Meta>(&bytes)
            .ok()
            .map(|m| m.created)
    }
}

#[derive(Serialize, Deserialize)]
struct LastRecord {
    node: String,
    parts: KeyParts,
}

fn read_entry(dir: &Path) -> Result<Entry, String> {
    let meta_bytes = fs::read(dir.join(META)).map_err(|e| format!("no readable `{META}`: {e}"))?;
    let meta: Meta =
        serde_json::from_slice(&meta_bytes).map_err(|e| format!("garbled `{META}`: {e}"))?;
    // The entry must belong to its folder: `<step>/<key>`.
    let folder_key = Digest::from_hex(&file_name(dir));
    let folder_step = dir.parent().map(file_name).unwrap_or_default();
    if folder_key != Some(meta.key) {
        return Err(format!(
            "`{META}` belongs to key {}, not to this folder's {}",
            meta.key.to_hex(),
            file_name(dir)
        ));
    }
    if meta.step != folder_step {
        return Err(format!(
            "`{META}` belongs to step `{}`, not to `{folder_step}`",
            meta.step
        ));
    }
    let parts_bytes = fs::read(dir.join(KEY)).map_err(|e| format!("no readable `{KEY}`: {e}"))?;
    let parts: KeyParts =
        serde_json::from_slice(&parts_bytes).map_err(|e| format!("garbled `{KEY}`: {e}"))?;
    if parts.digest() != meta.key {
        return Err(format!(
            "`{KEY}` hashes to {}, not to the entry's key {}",
            parts.digest().to_hex(),
            meta.key.to_hex()
        ));
    }
    let bytes = fs::read(dir.join(OUTPUT)).map_err(|e| format!("no readable `{OUTPUT}`: {e}"))?;
    if bytes.len() as u64 != meta.len {
        return Err(format!(
            "`{OUTPUT}` is {} bytes, meta says {} (truncated?)",
            bytes.len(),
            meta.len
        ));
    }
    let digest = Digest::of(&bytes);
    if digest != meta.payload {
        return Err(format!(
            "`{OUTPUT}` digest {} does not match meta {} (garbled?)",
            digest.to_hex(),
            meta.payload.to_hex()
        ));
    }
    Ok(Entry { bytes, digest })
}

fn to_json<T: Serialize>(v: &T) -> Vec<u8> {
    let mut s = serde_json::to_vec_pretty(v).unwrap_or_default();
    s.push(b'\n');
    s
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), StoreError> {
    let mut f = fs::File::create(path).map_err(io_err("create", path))?;
    f.write_all(bytes).map_err(io_err("write", path))?;
    Ok(())
}

/// Write a file atomically: a temporary file in the same folder, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), StoreError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let tmp = dir.join(format!(
        ".{}.tmp-{}-{}",
        file_name(path),
        std::process::id(),
        TMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    write_file(&tmp, bytes)?;
    fs::rename(&tmp, path).map_err(|e| {
        let _ = fs::remove_file(&tmp);
        StoreError::Io {
            what: "rename into",
            path: path.to_path_buf(),
            source: e,
        }
    })
}

fn sorted_dir(dir: &Path) -> Result<Vec<PathBuf>, StoreError> {
    let mut v: Vec<PathBuf> = fs::read_dir(dir)
        .map_err(io_err("list", dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    v.sort();
    Ok(v)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn now() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn parts() -> KeyParts {
        KeyParts {
            step: "toy".into(),
            version: 1,
            params: json!({}),
            inputs: vec![],
            files: vec![],
            seed: None,
            backend: None,
        }
    }

    #[test]
    fn put_then_get() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::new(dir.path());
        let p = parts();
        let k = p.digest();
        assert!(matches!(store.get("toy", &k), Lookup::Missing));
        store.put(&p, &k, b"hello").unwrap();
        match store.get("toy", &k) {
            Lookup::Hit(e) => assert_eq!(e.bytes, b"hello"),
            other => panic!("{other:?}"),
        }
        // A second put of the same key keeps the valid entry.
        store.put(&p, &k, b"hello").unwrap();
        assert!(store.leftovers().unwrap().is_empty());
    }

    #[test]
    fn an_entry_copied_into_another_keys_folder_is_never_served() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::new(dir.path());
        let (a, mut b) = (parts(), parts());
        b.version = 2;
        let (ka, kb) = (a.digest(), b.digest());
        store.put(&a, &ka, b"output of a").unwrap();
        // Copy a's whole folder (payload, key.json, meta.json) to where b's entry would be.
        let (src, dst) = (store.entry_dir("toy", &ka), store.entry_dir("toy", &kb));
        fs::create_dir_all(&dst).unwrap();
        for f in [OUTPUT, KEY, META] {
            fs::copy(src.join(f), dst.join(f)).unwrap();
        }
        match store.get("toy", &kb) {
            Lookup::Corrupt(why) => assert!(why.contains("belongs to key"), "{why}"),
            other => panic!("{other:?}"),
        }
        // Also with the meta rewritten for b's key: key.json still hashes to a's key.
        let meta: Meta = serde_json::from_slice(&fs::read(dst.join(META)).unwrap()).unwrap();
        let forged = Meta { key: kb, ..meta };
        fs::write(dst.join(META), to_json(&forged)).unwrap();
        match store.get("toy", &kb) {
            Lookup::Corrupt(why) => assert!(why.contains("hashes to"), "{why}"),
            other => panic!("{other:?}"),
        }
        // Or under another step's folder.
        let other = dir.path().join(LAYOUT).join("other").join(ka.to_hex());
        fs::create_dir_all(&other).unwrap();
        for f in [OUTPUT, KEY, META] {
            fs::copy(src.join(f), other.join(f)).unwrap();
        }
        let why = Store::verify_dir(&other).unwrap_err();
        assert!(why.contains("belongs to step"), "{why}");
        assert!(Store::verify_dir(&src).is_ok());
    }

    #[test]
    fn a_leftover_temporary_file_in_last_is_removed() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::new(dir.path());
        store.set_last_parts("node", &parts()).unwrap();
        let stray = dir.path().join(LAYOUT).join("last").join(".x.json.tmp-1-2");
        fs::write(&stray, b"half").unwrap();
        let left = store.leftovers().unwrap();
        assert_eq!(left, vec![stray.clone()]);
        for l in &left {
            Store::remove_leftover(l).unwrap();
        }
        assert!(!stray.exists());
        assert!(store.last_parts("node").is_some());
    }

    #[test]
    fn truncated_and_garbled_entries_are_misses_with_reasons() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::new(dir.path());
        let p = parts();
        let k = p.digest();
        store.put(&p, &k, b"0123456789").unwrap();
        let out = store.entry_dir("toy", &k).join(OUTPUT);
        fs::write(&out, b"01234").unwrap();
        match store.get("toy", &k) {
            Lookup::Corrupt(why) => assert!(why.contains("truncated"), "{why}"),
            other => panic!("{other:?}"),
        }
        fs::write(&out, b"0123456780").unwrap();
        match store.get("toy", &k) {
            Lookup::Corrupt(why) => assert!(why.contains("garbled"), "{why}"),
            other => panic!("{other:?}"),
        }
        fs::write(store.entry_dir("toy", &k).join(META), b"{not json").unwrap();
        assert!(matches!(store.get("toy", &k), Lookup::Corrupt(_)));
        // Replacing a corrupt entry works.
        store.put(&p, &k, b"0123456789").unwrap();
        assert!(matches!(store.get("toy", &k), Lookup::Hit(_)));
    }

    #[test]
    fn last_parts_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::new(dir.path());
        assert!(store.last_parts("pipe/node").is_none());
        store.set_last_parts("pipe/node", &parts()).unwrap();
        assert_eq!(store.last_parts("pipe/node"), Some(parts()));
        assert!(store.last_parts("pipe/other").is_none());
    }
}
