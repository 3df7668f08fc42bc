//! A run cache: the results of finished runs kept in a directory, one JSON file per run
//! key, so a repeated comparison, sweep or diagnosis re-runs nothing and an interrupted
//! one loses only the runs in flight.
//!
//! - **Keys.** A run key names what determines the result: normally
//!   [`Model::hash`](crate::model::Model::hash) (32 hex digits over the document after
//!   defaults, its seed, the files it references, the registered effects and sections and
//!   the code version), plus a suffix for what the caller measured from the run
//!   ([`RunCache::run_key`]). Keys are file names: ASCII letters, digits, `.`, `_` and
//!   `-`, 1 to 200 characters, not starting with a dot.
//! - **Entries.** `<dir>/<key>.json` holds `{"format": "dem-run-cache", "version": 1,
//!   "key": ..., "code_version": ..., "value": ...}`; the value is whatever the caller
//!   stored (serde).
//! - **Writes are atomic** ([`crate::output::write_atomic`]: a temporary file next to the
//!   entry, synced, renamed over it), so a reader sees a whole entry or none, and separate
//!   processes may write entries of different keys into one directory at once (shards of
//!   a cluster job on a shared file system). Two writers of the same key both write whole
//!   entries; the last rename wins.
//! - **A damaged entry is absent.** An entry that does not parse, has another format
//!   version, names another key or does not hold the type asked for reads as a miss (the
//!   run is done again and its entry replaced), never a panic; the reason is kept
//!   ([`RunCache::problems`]) for the caller to print. [`RunCache::lookup`] gives it
//!   directly.
//! - **Merging shards.** [`RunCache::merge_from`] copies the entries another cache
//!   directory holds and this one lacks (`straw merge`).
//! - **Failures are results too.** A run that fails the same way every time (unstable,
//!   a configuration the code refuses) is recorded with [`RunCache::put_failure`] under
//!   `<key>.failed`, so a repeated diagnosis reports it without running it again;
//!   an interrupted run or a full disk is not a result and is not recorded. A success
//!   stored later removes the failure.
//!
//! ```
//! use dem_core::cache::RunCache;
//! let dir = std::env::temp_dir().join(format!("dem_cache_doc_{}", std::process::id()));
//! let cache = RunCache::open(&dir)?;
//! let key = RunCache::run_key("0123456789abcdef0123456789abcdef", "pile-observables");
//! assert!(cache.get::<Vec<f64>>(&key).is_none());
//! cache.put(&key, &vec![29.1, 28.7])?;
//! assert_eq!(cache.get::<Vec<f64>>(&key), Some(vec![29.1, 28.7]));
//! assert_eq!(cache.keys()?, vec![key.clone()]);
//!
//! // Another directory (a shard) merged in: what this one lacks is copied.
//! let shard = RunCache::open(dir.join("shard-2"))?;
//! shard.put("other-run", &1.5f64)?;
//! let merged = cache.merge_from(shard.dir())?;
//! assert_eq!((merged.copied, merged.present), (1, 0));
//! assert_eq!(cache.get::<f64>("other-run"), Some(1.5));
//!
//! // A run that failed deterministically is kept as its failure.
//! cache.put_failure("unstable-run", "unstable at step 12: reduce run.dt")?;
//! assert_eq!(cache.failure("unstable-run").as_deref(), Some("unstable at step 12: reduce run.dt"));
//! cache.put("unstable-run", &2.0f64)?; // it ran after all (a fixed code version ...)
//! assert_eq!(cache.failure("unstable-run"), None);
//! # std::fs::remove_dir_all(&dir).ok();
//! # Ok::<(), dem_core::cache::CacheError>(())
//! ```

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::Serialize;
use serde::de::DeserializeOwned;

/// The `format` field of every entry.
pub const FORMAT: &str = "dem-run-cache";

/// The entry layout's version; an entry of another version reads as absent.
pub const FORMAT_VERSION: u32 = 1;

/// Longest key accepted.
pub const MAX_KEY_LEN: usize = 200;

/// What can go wrong writing to or listing a cache (reading never errors: a damaged
/// entry is a miss).
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    /// A file-system operation failed.
    #[error("run cache `{}`: {source}", .path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A key that cannot be a file name.
    #[error("run cache key {key:?}: {reason}; use ASCII letters, digits, `.`, `_` and `-` (e.g. a model hash and a suffix)")]
    BadKey {
        /// The key.
        key: String,
        /// Why it is refused.
        reason: String,
    },
    /// A value that serde cannot write as JSON (a map with non-string keys ...).
    #[error("run cache key {key:?}: the value cannot be written as JSON: {message}")]
    Encode {
        /// The key.
        key: String,
        /// serde's message.
        message: String,
    },
}

/// The result of [`RunCache::lookup`].
#[derive(Clone, Debug, PartialEq)]
pub enum Lookup<T> {
    /// The entry, read.
    Hit(T),
    /// No entry for the key.
    Missing,
    /// An entry exists but cannot be used (half-written by a crashed writer of an older
    /// code, edited, another format version, another type); the run must be done again.
    Unreadable {
        /// The entry file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

/// What [`RunCache::merge_from`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct MergeReport {
    /// Entries copied (this cache lacked them).
    pub copied: usize,
    /// Entries this cache already held with the same value.
    pub present: usize,
    /// Keys this cache already held with another value (kept as they were): the same
    /// run gave two results, which a deterministic run never does.
    pub differing: Vec<String>,
    /// Entries of the other directory that cannot be used, with the reason (not copied).
    pub unreadable: Vec<(PathBuf, String)>,
}

/// A directory of run results keyed by run key; see the [module docs](self).
#[derive(Debug)]
pub struct RunCache {
    dir: PathBuf,
    problems: Mutex<Vec<String>>,
}

/// The envelope of an entry as it is read.
#[derive(serde::Deserialize)]
struct EntryIn {
    format: String,
    version: u32,
    key: String,
    value: serde_json::Value,
}

/// The envelope of an entry as it is written.
#[derive(Serialize)]
struct EntryOut<'a, T: Serialize> {
    format: &'static str,
    version: u32,
    key: &'a str,
    code_version: String,
    value: &'a T,
}

impl RunCache {
    /// Opens the cache in `dir`, creating the directory when missing.
    pub fn open(dir: impl AsRef<Path>) -> Result<RunCache, CacheError> {
        let dir = dir.as_ref().to_path_buf();
        std::fs::create_dir_all(&dir).map_err(|source| CacheError::Io { path: dir.clone(), source })?;
        Ok(RunCache { dir, problems: Mutex::new(Vec::new()) })
    }

    /// The cache directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The key of a run: `<model_hash>-<what>` (`what` names what was measured from the
    /// run, so two measurements of one run do not collide; characters outside the key
    /// alphabet become `_`), or the hash alone when `what` is empty.
    ///
    /// ```
    /// assert_eq!(dem_core::cache::RunCache::run_key("ab12", "pile observables"), "ab12-pile_observables");
    /// ```
    pub fn run_key(model_hash: &str, what: &str) -> String {
        let clean = |s: &str| -> String {
            s.chars().map(|c| if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') { c } else { '_' }).collect()
        };
        if what.is_empty() { clean(model_hash) } else { format!("{}-{}", clean(model_hash), clean(what)) }
    }

    /// Checks that `key` can be an entry's file name.
    pub fn check_key(key: &str) -> Result<(), CacheError> {
        let bad = |reason: &str| Err(CacheError::BadKey { key: key.to_string(), reason: reason.to_string() });
        if key.is_empty() {
            return bad("the key is empty");
        }
        if key.len() > MAX_KEY_LEN {
            return bad(&format!("the key is longer than {MAX_KEY_LEN} characters"));
        }
        if key.starts_with('.') {
            return bad("the key starts with a dot (names of temporary files do)");
        }
        if let Some(c) = key.chars().find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))) {
            return bad(&format!("the character {c:?} cannot be part of a file name here"));
        }
        Ok(())
    }

    /// The file of `key`'s entry.
    pub fn path_of(&self, key: &str) -> PathBuf {
        self.dir.join(format!("{key}.json"))
    }

    /// Whether a usable entry for `key` exists (parsed, of this format version, naming
    /// this key; the value's type is not checked).
    pub fn contains(&self, key: &str) -> bool {
        matches!(self.lookup::<serde_json::Value>(key), Lookup::Hit(_))
    }

    /// The entry of `key`, or why there is none. Never records a problem.
    pub fn lookup<T: DeserializeOwned>(&self, key: &str) -> Lookup<T> {
        if let Err(e) = Self::check_key(key) {
            return Lookup::Unreadable { path: self.dir.clone(), reason: e.to_string() };
        }
        let path = self.path_of(key);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Lookup::Missing,
            Err(e) => return Lookup::Unreadable { path, reason: format!("cannot read it: {e}") },
        };
        match decode::<T>(&bytes, Some(key)) {
            Ok(v) => Lookup::Hit(v),
            Err(reason) => Lookup::Unreadable { path, reason },
        }
    }

    /// The value stored under `key`, or `None` when there is no usable entry. An entry
    /// that exists but cannot be used is treated as absent and its reason recorded in
    /// [`problems`](Self::problems).
    pub fn get<T: DeserializeOwned>(&self, key: &str) -> Option<T> {
        match self.lookup(key) {
            Lookup::Hit(v) => Some(v),
            Lookup::Missing => None,
            Lookup::Unreadable { path, reason } => {
                self.problems
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push(format!("ignored the run cache entry {}: {reason}; the run is done again", path.display()));
                None
            }
        }
    }

    /// The problems [`get`](Self::get) met so far (one line each), to print.
    pub fn problems(&self) -> Vec<String> {
        self.problems.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// Stores `value` under `key`, atomically, replacing any entry.
    pub fn put<T: Serialize>(&self, key: &str, value: &T) -> Result<(), CacheError> {
        Self::check_key(key)?;
        let entry = EntryOut { format: FORMAT, version: FORMAT_VERSION, key, code_version: crate::model::code_version(), value };
        let text = serde_json::to_vec_pretty(&entry).map_err(|e| CacheError::Encode { key: key.to_string(), message: e.to_string() })?;
        self.write_entry(key, &text)?;
        if !key.ends_with(".failed") {
            let _ = std::fs::remove_file(self.path_of(&Self::failure_key(key)));
        }
        Ok(())
    }

    /// The key under which the failure of `key`'s run is kept.
    fn failure_key(key: &str) -> String {
        format!("{key}.failed")
    }

    /// Records that `key`'s run failed with `message`, a failure that running it again
    /// would repeat (the run is deterministic): an unstable run, a refused configuration.
    pub fn put_failure(&self, key: &str, message: &str) -> Result<(), CacheError> {
        Self::check_key(key)?;
        self.put(&Self::failure_key(key), &message)
    }

    /// The recorded failure of `key`'s run, if there is one and no result.
    pub fn failure(&self, key: &str) -> Option<String> {
        if Self::check_key(key).is_err() || self.contains(key) {
            return None;
        }
        match self.lookup::<String>(&Self::failure_key(key)) {
            Lookup::Hit(m) => Some(m),
            _ => None,
        }
    }

    fn write_entry(&self, key: &str, bytes: &[u8]) -> Result<(), CacheError> {
        let path = self.path_of(key);
        crate::output::write_atomic(&path, bytes).map_err(|e| CacheError::Io { path, source: std::io::Error::other(e.to_string()) })
    }

    /// The keys of the entries in the directory, sorted (temporary files of writers in
    /// progress are left out; damaged entries are listed, as `get` will say).
    pub fn keys(&self) -> Result<Vec<String>, CacheError> {
        list_keys(&self.dir)
    }

    /// Copies into this cache every usable entry of the cache directory `other` that this
    /// one lacks (an entry damaged here is replaced); entries present in both are compared
    /// by value and kept.
    pub fn merge_from(&self, other: impl AsRef<Path>) -> Result<MergeReport, CacheError> {
        let other = other.as_ref();
        let mut report = MergeReport::default();
        for key in list_keys(other)? {
            let path = other.join(format!("{key}.json"));
            let bytes = match std::fs::read(&path) {
                Ok(b) => b,
                Err(e) => {
                    report.unreadable.push((path, format!("cannot read it: {e}")));
                    continue;
                }
            };
            let theirs = match decode::<serde_json::Value>(&bytes, Some(&key)) {
                Ok(v) => v,
                Err(reason) => {
                    report.unreadable.push((path, reason));
                    continue;
                }
            };
            match self.lookup::<serde_json::Value>(&key) {
                Lookup::Hit(ours) if ours == theirs => report.present += 1,
                Lookup::Hit(_) => report.differing.push(key),
                Lookup::Missing | Lookup::Unreadable { .. } => {
                    self.write_entry(&key, &bytes)?;
                    report.copied += 1;
                }
            }
        }
        Ok(report)
    }
}

/// Reads an entry's bytes: the envelope, the key it names (when `key` is given) and the
/// value as `T`.
fn decode<T: DeserializeOwned>(bytes: &[u8], key: Option<&str>) -> Result<T, String> {
    let entry: EntryIn = serde_json::from_slice(bytes).map_err(|e| format!("not a whole cache entry ({e})"))?;
    if entry.format != FORMAT {
        return Err(format!("format `{}` where `{FORMAT}` is expected", entry.format));
    }
    if entry.version != FORMAT_VERSION {
        return Err(format!("format version {} where {FORMAT_VERSION} is expected", entry.version));
    }
    if let Some(k) = key
        && entry.key != k
    {
        return Err(format!("the entry names the key {:?}, not {k:?} (a renamed file?)", entry.key));
    }
    T::deserialize(entry.value).map_err(|e| format!("the value is not of the type asked for ({e})"))
}

fn list_keys(dir: &Path) -> Result<Vec<String>, CacheError> {
    let io = |source| CacheError::Io { path: dir.to_path_buf(), source };
    let mut keys = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let entry = entry.map_err(io)?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        if let Some(key) = name.strip_suffix(".json")
            && RunCache::check_key(key).is_ok()
            && entry.file_type().map(|t| t.is_file()).unwrap_or(false)
        {
            keys.push(key.to_string());
        }
    }
    keys.sort();
    Ok(keys)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("dem_cache_test_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[derive(Serialize, serde::Deserialize, Debug, PartialEq)]
    struct Obs {
        name: String,
        values: Vec<f64>,
    }

    #[test]
    fn round_trip_keeps_the_value_bit_for_bit() {
        let dir = temp("round");
        let c = RunCache::open(&dir).unwrap();
        let v = Obs { name: "angle".into(), values: vec![0.1 + 0.2, 1e-300, -3.5, 29.156] };
        assert!(!c.contains("k1"));
        c.put("k1", &v).unwrap();
        assert!(c.contains("k1"));
        assert_eq!(c.get::<Obs>("k1").unwrap(), v);
        // A second open of the directory (another process) sees it.
        assert_eq!(RunCache::open(&dir).unwrap().get::<Obs>("k1").unwrap(), v);
        assert_eq!(c.keys().unwrap(), ["k1"]);
        assert!(c.problems().is_empty());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn damaged_entries_read_as_absent_and_are_reported() {
        let dir = temp("corrupt");
        let c = RunCache::open(&dir).unwrap();
        c.put("whole", &1.0f64).unwrap();
        let text = std::fs::read_to_string(c.path_of("whole")).unwrap();
        // Half-written: cut in the middle.
        std::fs::write(c.path_of("half"), &text[..text.len() / 2]).unwrap();
        // Another key inside (a renamed file), another version, another type.
        std::fs::write(c.path_of("renamed"), &text).unwrap();
        std::fs::write(c.path_of("old"), text.replace("\"version\": 1", "\"version\": 0")).unwrap();
        std::fs::write(c.path_of("empty"), b"").unwrap();
        for key in ["half", "renamed", "old", "empty"] {
            assert!(c.get::<f64>(key).is_none(), "{key}");
            assert!(!c.contains(key), "{key}");
        }
        assert!(c.get::<Obs>("whole").is_none());
        let p = c.problems();
        assert_eq!(p.len(), 5, "{p:?}");
        assert!(p[0].contains("half.json") && p[0].contains("not a whole cache entry"), "{}", p[0]);
        assert!(p[1].contains("names the key \"whole\""), "{}", p[1]);
        assert!(p[2].contains("format version 0"), "{}", p[2]);
        assert!(p[4].contains("not of the type"), "{}", p[4]);
        assert!(matches!(c.lookup::<f64>("half"), Lookup::Unreadable { .. }));
        assert_eq!(c.lookup::<f64>("none"), Lookup::Missing);
        // The run is done again: its entry replaces the damaged one.
        c.put("half", &2.0f64).unwrap();
        assert_eq!(c.get::<f64>("half"), Some(2.0));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn bad_keys_are_refused_and_temporary_files_are_not_keys() {
        let dir = temp("keys");
        let c = RunCache::open(&dir).unwrap();
        for key in ["", "../x", "a/b", ".hidden", "a b", &"x".repeat(201)] {
            let e = c.put(key, &1).unwrap_err().to_string();
            assert!(e.contains("run cache key"), "{e}");
            assert!(c.get::<i32>(key).is_none());
        }
        std::fs::write(dir.join(".k.json.123.0.tmp"), b"{").unwrap();
        std::fs::write(dir.join("notes.txt"), b"").unwrap();
        c.put("k", &1).unwrap();
        assert_eq!(c.keys().unwrap(), ["k"]);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn merge_copies_what_is_missing_and_flags_disagreement() {
        let (a, b) = (temp("merge_a"), temp("merge_b"));
        let ours = RunCache::open(&a).unwrap();
        let theirs = RunCache::open(&b).unwrap();
        ours.put("same", &1).unwrap();
        theirs.put("same", &1).unwrap();
        ours.put("clash", &1).unwrap();
        theirs.put("clash", &2).unwrap();
        theirs.put("new1", &3).unwrap();
        theirs.put("new2", &4).unwrap();
        std::fs::write(theirs.path_of("broken"), b"{\"format\":").unwrap();
        std::fs::write(ours.path_of("fixme"), b"nonsense").unwrap();
        theirs.put("fixme", &5).unwrap();
        let r = ours.merge_from(&b).unwrap();
        assert_eq!((r.copied, r.present), (3, 1), "{r:?}");
        assert_eq!(r.differing, ["clash"]);
        assert_eq!(r.unreadable.len(), 1);
        assert_eq!(ours.get::<i32>("clash"), Some(1));
        assert_eq!(ours.get::<i32>("fixme"), Some(5));
        assert_eq!(ours.keys().unwrap(), ["clash", "fixme", "new1", "new2", "same"]);
        // Merging again copies nothing.
        let again = ours.merge_from(&b).unwrap();
        assert_eq!((again.copied, again.present), (0, 4));
        std::fs::remove_dir_all(&a).ok();
        std::fs::remove_dir_all(&b).ok();
    }

    #[test]
    fn concurrent_writers_of_different_keys_all_land() {
        let dir = temp("concurrent");
        std::thread::scope(|s| {
            for t in 0..4 {
                let dir = dir.clone();
                s.spawn(move || {
                    // Each thread its own handle, as separate processes would have.
                    let c = RunCache::open(&dir).unwrap();
                    for k in 0..25 {
                        c.put(&format!("t{t}-k{k}"), &vec![t as f64, k as f64]).unwrap();
                    }
                });
            }
        });
        let c = RunCache::open(&dir).unwrap();
        assert_eq!(c.keys().unwrap().len(), 100);
        assert_eq!(c.get::<Vec<f64>>("t3-k24"), Some(vec![3.0, 24.0]));
        assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().ends_with(".tmp")));
        std::fs::remove_dir_all(&dir).ok();
    }
}
