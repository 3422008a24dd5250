//! The layout's promises that a program can check, read from the source itself: inside every
//! crate of the workspace, module imports point one way (no import circle: a module that uses
//! another is not used by it, through any chain); no source file over 900 lines; the measurement
//! nodes' logic never names the simulator.
//!
//! A module is a file (`src/a/b.rs` is `a::b`, `src/a/mod.rs` is `a`); its imports are the
//! `crate::…` and `super::…` paths of its non-comment lines before its first `#[cfg(test)]` (test
//! modules may use anything), resolved to the longest module they name. A parent and its own
//! children are not an edge (a module declares its children).

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The `src/` directories of the workspace's crates.
fn crate_sources() -> Vec<PathBuf> {
    let root = workspace();
    let mut out = Vec::new();
    for parent in ["crates", "."] {
        let Ok(dirs) = std::fs::read_dir(root.join(parent)) else { continue };
        for d in dirs.flatten() {
            let src = d.path().join("src");
            if d.path().join("Cargo.toml").exists() && src.is_dir() {
                out.push(src);
            }
        }
    }
    out.sort();
    out
}

fn rs_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            rs_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `a::b` for `src/a/b.rs` and `src/a/b/mod.rs`; `None` for crate roots and `bin/` targets.
fn module_of(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).ok()?;
    let mut parts: Vec<String> = rel.iter().map(|c| c.to_string_lossy().into_owned()).collect();
    if parts.first().is_some_and(|p| p == "bin") {
        return None;
    }
    let last = parts.pop()?;
    match last.as_str() {
        "lib.rs" | "main.rs" if parts.is_empty() => return None,
        "mod.rs" => {}
        name => parts.push(name.trim_end_matches(".rs").to_string()),
    }
    (!parts.is_empty()).then(|| parts.join("::"))
}

/// The module paths a line names, `crate::` or `super::` relative to `module`.
fn named_paths(line: &str, module: &str) -> Vec<String> {
    let mut out = Vec::new();
    let bytes = line.as_bytes();
    let ident = |b: u8| b.is_ascii_alphanumeric() || b == b'_' || b == b':';
    for (prefix, base) in [
        ("crate::", String::new()),
        ("super::", module.rsplit_once("::").map_or(String::new(), |(p, _)| p.to_string())),
    ] {
        let mut from = 0;
        while let Some(i) = line[from..].find(prefix) {
            let at = from + i;
            from = at + prefix.len();
            if at > 0 && ident(bytes[at - 1]) {
                continue; // `self::super::`, `sextant_core::crate…`: not a path start here
            }
            let end = line[from..].bytes().position(|b| !ident(b)).map_or(line.len(), |k| from + k);
            let tail = line[from..end].trim_end_matches(':');
            if tail.is_empty() {
                continue;
            }
            out.push(if base.is_empty() { tail.to_string() } else { format!("{base}::{tail}") });
        }
    }
    out
}

/// The lines of `file` before its first `#[cfg(test)]`, comments left out, with their numbers.
fn code_lines(file: &Path) -> Vec<(usize, String)> {
    let text = std::fs::read_to_string(file).unwrap();
    let code = text.split("#[cfg(test)]").next().unwrap_or("").to_string();
    code.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim_start().starts_with("//"))
        .map(|(i, l)| (i + 1, l.to_string()))
        .collect()
}

/// The module graph of one crate: module → the modules it imports.
fn imports(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    rs_files(src, &mut files);
    let modules: BTreeMap<String, PathBuf> =
        files.iter().filter_map(|f| module_of(src, f).map(|m| (m, f.clone()))).collect();
    let resolve = |path: &str| -> Option<String> {
        let parts: Vec<&str> = path.split("::").collect();
        (1..=parts.len()).rev().map(|n| parts[..n].join("::")).find(|m| modules.contains_key(m))
    };
    let mut graph = BTreeMap::new();
    for (m, file) in &modules {
        let mut to = BTreeSet::new();
        for (_, line) in code_lines(file) {
            for p in named_paths(line.trim_start(), m) {
                if let Some(t) = resolve(&p) {
                    let family = t == *m || t.starts_with(&format!("{m}::")) || m.starts_with(&format!("{t}::"));
                    if !family {
                        to.insert(t);
                    }
                }
            }
        }
        graph.insert(m.clone(), to);
    }
    graph
}

/// A circle in `graph`, as the modules along it, if there is one.
fn find_circle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Open,
        Done,
    }
    fn visit(
        m: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        mark: &mut BTreeMap<String, Mark>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        mark.insert(m.to_string(), Mark::Open);
        stack.push(m.to_string());
        for t in graph.get(m).into_iter().flatten() {
            match mark.get(t.as_str()).copied().unwrap_or(Mark::New) {
                Mark::Open => {
                    let from = stack.iter().position(|s| s == t).unwrap();
                    let mut c = stack[from..].to_vec();
                    c.push(t.clone());
                    return Some(c);
                }
                Mark::New => {
                    if let Some(c) = visit(t, graph, mark, stack) {
                        return Some(c);
                    }
                }
                Mark::Done => {}
            }
        }
        stack.pop();
        mark.insert(m.to_string(), Mark::Done);
        None
    }
    let mut mark = BTreeMap::new();
    for m in graph.keys() {
        if mark.get(m.as_str()).copied().unwrap_or(Mark::New) == Mark::New {
            if let Some(c) = visit(m, graph, &mut mark, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn modules_import_in_one_direction_inside_every_crate() {
    let sources = crate_sources();
    assert!(sources.len() >= 8, "found only {sources:?}");
    let mut edges = 0;
    let mut circles = Vec::new();
    for src in &sources {
        let g = imports(src);
        edges += g.values().map(BTreeSet::len).sum::<usize>();
        if let Some(c) = find_circle(&g) {
            circles.push(format!("{}: {}", src.display(), c.join(" -> ")));
        }
    }
    // The checker sees the imports it should: the core's world modules use time.
    let core = imports(&workspace().join("crates/sextant-core/src"));
    assert!(core["world::orbit"].contains("world::time"), "{:?}", core["world::orbit"]);
    assert!(edges > 100, "only {edges} imports found");
    assert!(circles.is_empty(), "import circles:\n{}", circles.join("\n"));
}

#[test]
fn the_checker_finds_a_circle_and_resolves_paths() {
    let g: BTreeMap<String, BTreeSet<String>> = [("a", vec!["b"]), ("b", vec!["c"]), ("c", vec!["a"]), ("d", vec![])]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.into_iter().map(str::to_string).collect()))
        .collect();
    assert_eq!(find_circle(&g).unwrap(), ["a", "b", "c", "a"]);
    let mut line = g.clone();
    line.get_mut("c").unwrap().clear();
    assert_eq!(find_circle(&line), None);
    assert_eq!(
        named_paths("use crate::world::time::{a, b}; let x = super::glare::f();", "sim::frame"),
        ["world::time", "sim::glare::f"]
    );
    assert!(named_paths("let t = my_crate::x;", "m").is_empty());
}

/// No source file outside tests grows past 900 lines (issue 29): a file that long holds more
/// than one idea. Test files (`tests/` directories, `tests.rs` modules) are exempt.
#[test]
fn no_source_file_is_over_900_lines() {
    let mut long = Vec::new();
    let mut seen = 0;
    for src in crate_sources() {
        let mut files = Vec::new();
        rs_files(&src, &mut files);
        for f in files {
            if f.file_name().is_some_and(|n| n == "tests.rs") {
                continue;
            }
            seen += 1;
            let n = std::fs::read_to_string(&f).unwrap().lines().count();
            if n > 900 {
                long.push(format!("{}: {n} lines", f.display()));
            }
        }
    }
    assert!(seen > 50, "only {seen} files");
    assert!(long.is_empty(), "files over 900 lines:\n{}", long.join("\n"));
}

/// `files`' code lines (outside tests) name none of `names`.
fn assert_never_named(files: &[PathBuf], names: &[&str], what: &str) {
    for f in files {
        let lines = code_lines(f);
        assert!(!lines.is_empty(), "{}: nothing read", f.display());
        for (n, line) in lines {
            assert!(!names.iter().any(|x| line.contains(x)), "{}:{n}: {what} names the simulator: {line}", f.display());
        }
    }
}

/// The layout's promise: no non-test line of the core's `measure/` (flight code) names the
/// simulator; test modules (`#[cfg(test)]`, `tests.rs`) may render frames to test against.
#[test]
fn measure_code_never_imports_the_simulator() {
    let mut files = Vec::new();
    rs_files(&workspace().join("crates/sextant-core/src/measure"), &mut files);
    files.retain(|f| f.file_name().is_some_and(|n| n != "tests.rs"));
    assert!(files.len() >= 10, "only {} files checked", files.len());
    assert_never_named(&files, &["crate::sim", "sim::", "FrameModel"], "measurement code");
}

/// The measurement nodes' logic (the centroider, the estimator, the gyro and TF helpers they
/// use, and the chain that runs the two for the other doors) never names the simulator outside its tests: the core's promise above, carried up to the
/// nodes. Camera files reach them as an `InstrumentModel` (`load_instrument_file`), not the
/// renderer's `FrameModel`.
#[test]
fn measurement_nodes_never_import_the_simulator() {
    let src = workspace().join("crates/sextant-pipeline/src");
    let files: Vec<PathBuf> = ["centroider.rs", "estimator.rs", "gyro.rs", "tf.rs", "chain.rs", "heads.rs"]
        .iter()
        .map(|f| src.join(f))
        .collect();
    assert_never_named(&files, &["sim::", "FrameModel", "load_camera_file"], "measurement code");
}
