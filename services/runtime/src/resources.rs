//! Per-run iceoryx2 configuration and clean-up of a run's shared-memory resources.

use crate::service::StackService;
use iceoryx2::prelude::*;
use std::path::PathBuf;

/// File-name prefix of every iceoryx2 resource of a run.
fn file_prefix(prefix: &str) -> String {
    format!("iox2_{prefix}_")
}

/// The iceoryx2 configuration of a run: every file it creates starts with `iox2_<prefix>_`, so
/// parallel runs never share a resource and a run's leftovers can be found and removed.
pub fn iceoryx_config(prefix: &str) -> Config {
    let mut config = Config::default();
    if let Ok(p) = FileName::new(file_prefix(prefix).as_bytes()) {
        config.global.prefix = p;
    }
    config
}

/// Directories where iceoryx2 keeps a run's files.
fn resource_dirs() -> Vec<PathBuf> {
    let root = PathBuf::from(Config::default().global.root_path().to_string());
    vec![PathBuf::from("/dev/shm"), root]
}

/// Every file of the run still present (shared memory, service and node records).
pub fn run_files(prefix: &str) -> Vec<PathBuf> {
    let fp = file_prefix(prefix);
    let mut found = Vec::new();
    for dir in resource_dirs() {
        collect(&dir, &fp, &mut found, 0);
    }
    found
}

fn collect(dir: &std::path::Path, fp: &str, out: &mut Vec<PathBuf>, depth: usize) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let path = e.path();
        let name = e.file_name().to_string_lossy().to_string();
        if name.starts_with(fp) {
            out.push(path);
        } else if depth < 4 && e.file_type().map(|t| t.is_dir()).unwrap_or(false) {
            collect(&path, fp, out, depth + 1);
        }
    }
}

/// Removes the resources of a finished run: first the stale resources of its dead nodes, the
/// way iceoryx2 itself does, then any file of the run's prefix that is left. Call only when no
/// process of the run is alive. Returns the number of files that had to be removed by hand.
pub fn cleanup_run(prefix: &str) -> usize {
    cleanup_dead_nodes(prefix);
    let left = run_files(prefix);
    let mut removed = 0;
    for f in &left {
        let r = if f.is_dir() {
            std::fs::remove_dir_all(f)
        } else {
            std::fs::remove_file(f)
        };
        if r.is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Number of live nodes of a run (another launch using the same prefix, or processes of this one).
pub fn alive_nodes(prefix: &str) -> usize {
    let config = iceoryx_config(prefix);
    let mut n = 0;
    let _ = Node::<StackService>::list(&config, |state| {
        if let NodeState::Alive(_) = state {
            n += 1;
        }
        CallbackProgression::Continue
    });
    n
}

/// Removes the stale resources of the run's dead nodes (a crashed process), leaving live ones.
pub fn cleanup_dead_nodes(prefix: &str) {
    let config = iceoryx_config(prefix);
    let mut dead = Vec::new();
    let _ = Node::<StackService>::list(&config, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    });
    for view in dead {
        let _ = view.try_remove_stale_resources();
    }
}
