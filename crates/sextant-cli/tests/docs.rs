//! The commands the docs show, run as written: every `target/release/...` line of a `sh` block of
//! `docs/getting-started.md`, in order, in a scratch directory that sees the repository's
//! `tests/` (so the outputs land there, not in the checkout).

use std::path::{Path, PathBuf};
use std::process::Command;

fn repository() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("repository root")
}

/// The `target/release/...` command lines of `sh` blocks in `markdown`.
fn commands(markdown: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut in_sh = false;
    for line in markdown.lines() {
        let t = line.trim();
        if t.starts_with("```") {
            in_sh = !in_sh && t == "```sh";
            continue;
        }
        if in_sh && t.starts_with("target/release/") {
            out.push(t.to_string());
        }
    }
    out
}

#[test]
fn the_command_reader_takes_only_sh_blocks_release_lines() {
    let md = "```sh\ntarget/release/sextant a b\nlaunch-scripts/x\n```\ntarget/release/no\n```text\ntarget/release/no\n```\n";
    assert_eq!(commands(md), vec!["target/release/sextant a b"]);
}

#[test]
fn getting_started_commands_run() {
    let root = repository();
    let page = std::fs::read_to_string(root.join("docs/getting-started.md")).expect("docs/getting-started.md");
    let lines = commands(&page);
    assert!(lines.len() >= 6, "{lines:?}");
    let bin_dir = Path::new(env!("CARGO_BIN_EXE_sextant")).parent().expect("bin dir").to_path_buf();
    let scratch = tempfile::tempdir().expect("tempdir");
    std::os::unix::fs::symlink(root.join("tests"), scratch.path().join("tests")).expect("symlink tests/");
    let cache = scratch.path().join("databases");
    for line in &lines {
        let mut words = line.split_whitespace();
        let program = words.next().expect("a program");
        let exe = bin_dir.join(program.trim_start_matches("target/release/"));
        assert!(exe.exists(), "{line}: {} is not built (cargo build --all-targets builds it)", exe.display());
        let o = Command::new(&exe)
            .args(words)
            .current_dir(scratch.path())
            .env("SEXTANT_DATABASE_DIR", &cache)
            .output()
            .expect("runs");
        assert!(
            o.status.success(),
            "{line}: {}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        let stdout = String::from_utf8_lossy(&o.stdout);
        if line.contains(" solve ") {
            assert!(stdout.contains("boresight RA"), "{line}: {stdout}");
        }
        if line.contains(" eval ") {
            assert!(stdout.contains("| gauss_fit | 20/20 | 0 |"), "{line}: {stdout}");
        }
    }
    assert!(scratch.path().join("out/eval/report.md").exists());
    assert!(scratch.path().join("out/camera.toml").exists());
}
