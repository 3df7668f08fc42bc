//! The run cache written by separate processes at once (shards of one job on a shared
//! directory): every entry lands whole, none is lost, and merging two shard directories
//! gives the union.
//!
//! The test binary runs itself as the writer processes: `writer_process` does nothing
//! unless `DEM_CACHE_TEST_DIR` is set, which only the parent test sets for its children.

use dem_core::cache::RunCache;
use std::process::Command;

const WRITERS: usize = 4;
const KEYS: usize = 40;

#[test]
fn writer_process() {
    let (Ok(dir), Ok(id)) = (std::env::var("DEM_CACHE_TEST_DIR"), std::env::var("DEM_CACHE_TEST_WRITER")) else {
        return;
    };
    let cache = RunCache::open(&dir).unwrap();
    for k in 0..KEYS {
        // Every writer also writes the shared key `common`: the same key from several
        // processes must end as one whole entry.
        cache.put(&format!("w{id}-k{k}"), &vec![id.parse::<f64>().unwrap(), k as f64]).unwrap();
        cache.put("common", &k).unwrap();
    }
}

fn spawn_writers(dir: &std::path::Path, ids: std::ops::Range<usize>) -> Vec<std::process::Child> {
    let exe = std::env::current_exe().unwrap();
    ids.map(|id| {
        Command::new(&exe)
            .args(["--exact", "writer_process", "--test-threads", "1"])
            .env("DEM_CACHE_TEST_DIR", dir)
            .env("DEM_CACHE_TEST_WRITER", id.to_string())
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap()
    })
    .collect()
}

#[test]
fn separate_processes_write_one_cache_directory_at_once() {
    let dir = std::env::temp_dir().join(format!("cache_processes_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    for mut child in spawn_writers(&dir, 0..WRITERS) {
        assert!(child.wait().unwrap().success());
    }
    let cache = RunCache::open(&dir).unwrap();
    let keys = cache.keys().unwrap();
    assert_eq!(keys.len(), WRITERS * KEYS + 1, "{keys:?}");
    for id in 0..WRITERS {
        for k in 0..KEYS {
            assert_eq!(cache.get::<Vec<f64>>(&format!("w{id}-k{k}")), Some(vec![id as f64, k as f64]));
        }
    }
    assert_eq!(cache.get::<usize>("common"), Some(KEYS - 1));
    assert!(cache.problems().is_empty(), "{:?}", cache.problems());
    // No temporary file is left behind.
    let leftovers: Vec<_> =
        std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()).filter(|e| e.file_name().to_string_lossy().ends_with(".tmp")).collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn shards_in_their_own_directories_merge_into_the_union() {
    let root = std::env::temp_dir().join(format!("cache_shards_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let shards: Vec<_> = (0..2).map(|s| root.join(format!("shard-{s}"))).collect();
    let mut children = spawn_writers(&shards[0], 0..2);
    children.extend(spawn_writers(&shards[1], 2..4));
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    let merged = RunCache::open(root.join("merged")).unwrap();
    let a = merged.merge_from(&shards[0]).unwrap();
    let b = merged.merge_from(&shards[1]).unwrap();
    assert_eq!((a.copied, b.copied, b.present), (2 * KEYS + 1, 2 * KEYS, 1), "{a:?} {b:?}");
    assert!(a.differing.is_empty() && b.differing.is_empty());
    assert_eq!(merged.keys().unwrap().len(), WRITERS * KEYS + 1);
    std::fs::remove_dir_all(&root).ok();
}
