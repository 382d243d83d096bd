//! Per-run iceoryx2 configuration and clean-up of a run's shared-memory resources.

use crate::service::StackService;
use iceoryx2::prelude::*;
use rover_config::InvalidKey;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

/// File-name prefix of every iceoryx2 resource of a run. It ends in `.`, which `stack.prefix`
/// cannot contain, so no run's file prefix begins another's (`a_speed.` and `a_speed_sync.`):
/// cleaning up or counting one run never touches a run whose prefix merely starts the same.
fn file_prefix(prefix: &str) -> String {
    format!("iox2_{prefix}.")
}

/// How long opening a service waits for another process that is creating it. iceoryx2's 1 s
/// default is shorter than a loaded machine can deschedule the creator for: the opener then
/// failed at start-up (`HangsInCreation`, `DoesNotExist`) and was restarted.
const CREATION_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

/// The iceoryx2 configuration of a run: every file it creates starts with `iox2_<prefix>.`, so
/// parallel runs never share a resource and a run's leftovers can be found and removed. A prefix
/// that `stack.prefix` does not allow (empty, other characters, longer than
/// [`rover_config::MAX_PREFIX_LEN`], which keeps every path iceoryx2 builds within its limit) is
/// an error naming the prefix: iceoryx2's default prefix is never used.
pub fn iceoryx_config(prefix: &str) -> Result<Config, InvalidKey> {
    rover_config::check_prefix(prefix)?;
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(file_prefix(prefix).as_bytes()).map_err(|e| InvalidKey {
            key: "stack.prefix".into(),
            message: format!("`{prefix}` is not a file name for iceoryx2 ({e:?})"),
        })?;
    config.global.creation_timeout = CREATION_TIMEOUT;
    Ok(config)
}

/// Makes every file of the run owner-only (mode `rw-------` at most) and returns how many it
/// changed. iceoryx2 creates one file readable and writable by everyone: the global management
/// segment holding the node counter of a prefix (`/dev/shm/iox2_<prefix>.<type hash>_node.
/// <version>.global_mgmt`, opened with `enable_global_access(true)` in iceoryx2's
/// `node/global_management_segment.rs`), and its configuration has no setting for it; every
/// other file it creates is owner-only already. Symbolic links and files that vanish meanwhile
/// are left alone.
pub(crate) fn restrict_permissions(prefix: &str) -> std::io::Result<usize> {
    let mut changed = 0;
    for f in run_files(prefix) {
        let Ok(meta) = std::fs::symlink_metadata(&f) else {
            continue;
        };
        let mode = meta.permissions().mode();
        if !meta.file_type().is_file() || mode & 0o077 == 0 {
            continue;
        }
        match std::fs::set_permissions(&f, std::fs::Permissions::from_mode(mode & 0o700)) {
            Ok(()) => changed += 1,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(std::io::Error::new(
                    e.kind(),
                    format!("cannot make {} owner-only: {e}", f.display()),
                ));
            }
        }
    }
    Ok(changed)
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

fn collect(dir: &Path, fp: &str, out: &mut Vec<PathBuf>, depth: usize) {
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

/// Number of live nodes of a run (another launch using the same prefix, or processes of this one);
/// 0 for a prefix no run can have ([`iceoryx_config`] refuses it).
pub fn alive_nodes(prefix: &str) -> usize {
    let Ok(config) = iceoryx_config(prefix) else {
        return 0;
    };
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
    let Ok(config) = iceoryx_config(prefix) else {
        return;
    };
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Runtime, Wake};
    use shm_types::{HW_SENSORS, HwSensors};
    use std::time::Duration;

    /// A prefix of exactly `len` characters for this test process.
    fn prefix_of(tag: &str, len: usize) -> String {
        let mut p = format!("rt_{tag}_{}_", std::process::id());
        while p.len() < len {
            p.push('x');
        }
        p
    }

    #[test]
    fn the_longest_prefix_carries_samples_and_its_files_are_cleaned_up() {
        let prefix = prefix_of("long", rover_config::MAX_PREFIX_LEN);
        {
            let a = Runtime::new(&prefix, "producer").unwrap();
            let b = Runtime::new(&prefix, "consumer").unwrap();
            let out = a.output::<HwSensors>(&HW_SENSORS).unwrap();
            let mut inp = b.input::<HwSensors>(&HW_SENSORS).unwrap();
            let sample = HwSensors {
                header: shm_types::Header {
                    tick: 7,
                    ..Default::default()
                },
                ..Default::default()
            };
            out.publish(&sample).unwrap();
            assert_eq!(inp.wait(Duration::from_secs(1)).unwrap(), Wake::Input);
            assert_eq!(inp.take().unwrap().unwrap().header.tick, 7);
            assert!(!run_files(&prefix).is_empty());
        }
        cleanup_run(&prefix);
        assert_eq!(run_files(&prefix), Vec::<PathBuf>::new());
    }

    #[test]
    fn a_prefix_past_the_limit_is_an_error_not_the_default_namespace() {
        let prefix = prefix_of("over", rover_config::MAX_PREFIX_LEN + 1);
        let e = iceoryx_config(&prefix).unwrap_err();
        assert!(
            e.key == "stack.prefix" && e.message.contains("at most"),
            "{e}"
        );
        for p in [prefix.as_str(), "", "a/b", &"p".repeat(300)] {
            assert!(iceoryx_config(p).is_err(), "{p}");
            let e = Runtime::new(p, "node").unwrap_err().to_string();
            assert!(e.contains("stack.prefix"), "{e}");
        }
        assert_eq!(alive_nodes(&prefix), 0);
        assert!(run_files(&prefix).is_empty());
    }

    #[test]
    fn a_prefix_that_begins_another_leaves_the_other_runs_resources_alone() {
        // `rover compare` runs `<base>_speed` beside `<base>_speed_sync`.
        let short = format!("rt_pre_{}", std::process::id());
        let long = format!("{short}_sync");
        let other = Runtime::new(&long, "producer").unwrap();
        let _out = other.output::<HwSensors>(&HW_SENSORS).unwrap();
        let theirs = run_files(&long);
        assert!(!theirs.is_empty());
        assert_eq!(
            alive_nodes(&short),
            0,
            "the other run's node counts as ours"
        );
        assert!(run_files(&short).is_empty(), "{:?}", run_files(&short));
        cleanup_run(&short);
        assert_eq!(run_files(&long), theirs);
        assert_eq!(other.counts(&HW_SENSORS).unwrap(), (1, 0));
        drop(_out);
        drop(other);
        cleanup_run(&long);
        assert!(run_files(&long).is_empty());
    }

    #[test]
    fn every_file_of_a_run_is_owner_only() {
        let prefix = prefix_of("perm", 24);
        let files: Vec<(PathBuf, u32)>;
        {
            let a = Runtime::new(&prefix, "producer").unwrap();
            let b = Runtime::new(&prefix, "consumer").unwrap();
            let _out = a.output::<HwSensors>(&HW_SENSORS).unwrap();
            let _inp = b.input::<HwSensors>(&HW_SENSORS).unwrap();
            files = run_files(&prefix)
                .into_iter()
                .filter_map(|f| {
                    let mode = std::fs::symlink_metadata(&f).ok()?.permissions().mode();
                    Some((f, mode))
                })
                .collect();
        }
        cleanup_run(&prefix);
        assert!(
            files
                .iter()
                .any(|(f, _)| f.to_string_lossy().ends_with("global_mgmt")),
            "{files:?}"
        );
        let open: Vec<String> = files
            .iter()
            .filter(|(_, mode)| mode & 0o077 != 0)
            .map(|(f, mode)| format!("{} {mode:o}", f.display()))
            .collect();
        assert!(open.is_empty(), "not owner-only: {open:?}");
    }
}
