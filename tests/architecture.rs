//! `docs/ARCHITECTURE.md` against the code: the crates' arrows it lists are `cargo metadata`'s
//! (every workspace crate in its table), every `src/proc` file and every test file is named in
//! its paragraph of the code map, and every file it names exists. A failure says what to change
//! in the document (or in the code).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository's root.
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn architecture() -> String {
    std::fs::read_to_string(root().join("docs/ARCHITECTURE.md")).unwrap()
}

/// Each workspace crate's workspace dependencies (normal ones, not dev or build), by its name,
/// from `cargo metadata`.
fn arrows_of_the_code() -> BTreeMap<String, BTreeSet<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(root())
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let packages = meta["packages"].as_array().unwrap();
    let names: BTreeSet<String> = packages
        .iter()
        .map(|p| p["name"].as_str().unwrap().to_owned())
        .collect();
    packages
        .iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].is_null())
                .map(|d| d["name"].as_str().unwrap().to_owned())
                .filter(|n| names.contains(n))
                .collect();
            (p["name"].as_str().unwrap().to_owned(), deps)
        })
        .collect()
}

/// The rows of the document's table of crates: `| `crate` | ... | `dep`, `dep` |`, the crate in
/// the first column and its workspace dependencies in the last ("–": none).
fn arrows_of_the_document(doc: &str) -> BTreeMap<String, BTreeSet<String>> {
    let start = doc
        .find("## Crates and their arrows")
        .expect("docs/ARCHITECTURE.md has a section `## Crates and their arrows`");
    let section = &doc[start..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |e| e + 3)];
    let ticked = |cell: &str| -> BTreeSet<String> {
        cell.split('`')
            .skip(1)
            .step_by(2)
            .map(str::to_owned)
            .collect()
    };
    section
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split('|').collect();
            let name = ticked(cells[0]).into_iter().next().unwrap();
            (name, ticked(cells[cells.len() - 1]))
        })
        .collect()
}

#[test]
fn the_documented_arrows_between_crates_are_the_codes() {
    let code = arrows_of_the_code();
    let doc = arrows_of_the_document(&architecture());
    let mut wrong = Vec::new();
    for (krate, deps) in &code {
        match doc.get(krate) {
            None => wrong.push(format!("`{krate}` is not in the table")),
            Some(listed) if listed != deps => {
                let missing: Vec<_> = deps.difference(listed).collect();
                let extra: Vec<_> = listed.difference(deps).collect();
                wrong.push(format!(
                    "`{krate}`: depends on {missing:?} besides the table's, not on {extra:?}"
                ));
            }
            Some(_) => {}
        }
    }
    for krate in doc.keys().filter(|k| !code.contains_key(*k)) {
        wrong.push(format!(
            "`{krate}` is in the table but not a workspace crate"
        ));
    }
    assert!(
        wrong.is_empty(),
        "docs/ARCHITECTURE.md, `## Crates and their arrows`:\n{}",
        wrong.join("\n")
    );
}

/// The `.rs` files of `dir` (not below it), by file name.
fn rust_files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".rs"))
        .collect();
    names.sort();
    names
}

/// The paragraph of the code map that starts with `**`heading`**`.
fn paragraph<'d>(doc: &'d str, heading: &str) -> &'d str {
    let start = doc
        .find(&format!("**`{heading}`**"))
        .unwrap_or_else(|| panic!("docs/ARCHITECTURE.md has no paragraph **`{heading}`**"));
    let rest = &doc[start..];
    &rest[..rest.find("\n\n").unwrap_or(rest.len())]
}

#[test]
fn every_process_file_and_every_test_file_is_named() {
    let doc = architecture();
    let (procs, tests) = (paragraph(&doc, "src/proc"), paragraph(&doc, "tests/"));
    let mut missing = Vec::new();
    for f in rust_files(&root().join("src/proc")) {
        // The wrappers are named by their process (`src/proc/<name>.rs`, the entry points).
        let process = f.trim_end_matches(".rs").replace('_', "-");
        let is_wrapper = shm_types::Process::ALL
            .iter()
            .any(|p| p.name() == process.as_str());
        if f != "mod.rs" && !is_wrapper && !procs.contains(&format!("`{f}`")) {
            missing.push(format!("src/proc/{f}"));
        }
    }
    for f in rust_files(&root().join("tests")) {
        if !tests.contains(&format!("`{f}`")) {
            missing.push(format!("tests/{f}"));
        }
    }
    assert!(
        missing.is_empty(),
        "docs/ARCHITECTURE.md does not name {missing:?}"
    );
}

/// Every file of the repository below `dir` (no `target`, no hidden directories), relative to
/// the root.
fn every_file(dir: &Path, out: &mut Vec<String>) {
    for e in std::fs::read_dir(dir).unwrap().filter_map(|e| e.ok()) {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || name == "target" || name == "runs" {
            continue;
        }
        let path = e.path();
        if path.is_dir() {
            every_file(&path, out);
        } else if let Ok(rel) = path.strip_prefix(root()) {
            out.push(rel.to_string_lossy().into_owned());
        }
    }
}

#[test]
fn every_file_the_document_names_exists() {
    let doc = architecture();
    let mut files = Vec::new();
    every_file(&root(), &mut files);
    let exists = |named: &str| {
        files
            .iter()
            .any(|f| f == named || f.ends_with(&format!("/{named}")))
    };
    let missing: Vec<&str> = doc
        .split('`')
        .skip(1)
        .step_by(2)
        .filter(|t| {
            !t.contains(' ')
                && !t.contains('<')
                && [".rs", ".toml", ".md", ".py"]
                    .iter()
                    .any(|x| t.ends_with(x))
        })
        .filter(|t| !exists(t))
        .collect();
    assert!(
        missing.is_empty(),
        "docs/ARCHITECTURE.md names files that do not exist: {missing:?}"
    );
}
