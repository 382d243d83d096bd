//! Checks of `recorder.path` before a run starts: it names a file (not a directory) in a
//! directory this user can write, and neither it nor any segment a new run replaces is one of
//! the run's inputs (the launch file, the terrain file), which the run would destroy.

use anyhow::{Context, Result, bail};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// Checks the trace path `p` against the run's `inputs`; creates its directory if missing.
pub fn check(p: &Path, inputs: &[PathBuf]) -> Result<()> {
    if p.is_dir() || p.as_os_str().to_string_lossy().ends_with('/') {
        bail!(
            "recorder.path: `{}` is a directory; name the trace file, e.g. `{}`",
            p.display(),
            p.join("latest.mcap").display()
        );
    }
    let dir = p
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)
        .with_context(|| format!("recorder.path: cannot create directory {}", dir.display()))?;
    let probe = dir.join(format!(".rover-write-probe-{}", std::process::id()));
    std::fs::File::create(&probe).with_context(|| {
        format!(
            "recorder.path: cannot write in {} (for `{}`)",
            dir.display(),
            p.display()
        )
    })?;
    let _ = std::fs::remove_file(&probe);
    // A new run replaces the trace and its segments: none may be an input (the same file
    // under any name, through a symlink or a hard link).
    let replaced: Vec<(u64, u64, PathBuf)> = recorder::segments(p)
        .into_iter()
        .filter_map(|s| std::fs::metadata(&s).ok().map(|m| (m.dev(), m.ino(), s)))
        .collect();
    for input in inputs {
        let Ok(m) = std::fs::metadata(input) else {
            continue;
        };
        if let Some((_, _, seg)) = replaced
            .iter()
            .find(|(dev, ino, _)| (*dev, *ino) == (m.dev(), m.ino()))
        {
            bail!(
                "recorder.path: `{}` would replace `{}`, which this run reads; name another \
                 trace file",
                seg.display(),
                input.display()
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trace_that_is_an_input_under_any_name_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let launch = dir.path().join("launch.toml");
        std::fs::write(&launch, "[stack]\n").unwrap();
        let inputs = [launch.clone()];
        let e = check(&launch, &inputs).unwrap_err().to_string();
        assert!(e.contains("which this run reads"), "{e}");
        let link = dir.path().join("t.mcap");
        std::os::unix::fs::symlink(&launch, &link).unwrap();
        let e = check(&link, &inputs).unwrap_err().to_string();
        assert!(e.contains("t.mcap") && e.contains("launch.toml"), "{e}");
        let part = dir.path().join("u.mcap.part1");
        std::fs::hard_link(&launch, &part).unwrap();
        let e = check(&dir.path().join("u.mcap"), &inputs)
            .unwrap_err()
            .to_string();
        assert!(e.contains("u.mcap.part1"), "{e}");
        check(&dir.path().join("other.mcap"), &inputs).unwrap();
        let e = check(dir.path(), &inputs).unwrap_err().to_string();
        assert!(e.contains("is a directory"), "{e}");
    }
}
