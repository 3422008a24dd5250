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

/// docs/cli.md, the command-line reference: `sextant --help` and every command's `--help`, as
/// the binary prints them. After changing an option, run this test with `SEXTANT_BLESS=1` in its
/// environment to rewrite the page.
fn cli_reference(exe: &Path) -> String {
    let help = |args: &[&str]| {
        let o = Command::new(exe).args(args).env("COLUMNS", "100").output().expect("runs");
        assert!(o.status.success(), "sextant {args:?}: {}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).expect("utf-8").trim_end().to_string()
    };
    let top = help(&["--help"]);
    // The commands of the top-level help's "Commands:" section, `help` aside.
    let commands: Vec<String> = top
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter(|l| l.as_bytes().get(2).is_some_and(|b| !b.is_ascii_whitespace()))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|c| c != "help")
        .collect();
    let mut md = String::from(
        "# `sextant` command reference\n\n\
         Every command and option, as `sextant --help` and `sextant COMMAND --help` print them \
         (generated: the test `cli_reference_is_the_binarys_help` of `crates/sextant-cli/tests/docs.rs` \
         checks that this page is the binary's help, and rewrites it when run with `SEXTANT_BLESS=1` \
         in its environment). How to use them: [getting-started.md](getting-started.md) and the how-to \
         pages of [the index](README.md).\n\n",
    );
    for c in &commands {
        md.push_str(&format!("- [`sextant {c}`](#sextant-{c})\n"));
    }
    md.push_str(&format!("\n## sextant\n\n```text\n{top}\n```\n"));
    for c in &commands {
        md.push_str(&format!("\n## sextant {c}\n\n```text\n{}\n```\n", help(&[c, "--help"])));
    }
    md
}

#[test]
fn cli_reference_is_the_binarys_help() {
    let page_path = repository().join("docs/cli.md");
    let want = cli_reference(Path::new(env!("CARGO_BIN_EXE_sextant")));
    assert!(want.matches("\n## sextant ").count() >= 10, "{want}");
    if std::env::var_os("SEXTANT_BLESS").is_some() {
        std::fs::write(&page_path, &want).expect("write docs/cli.md");
    }
    let page = std::fs::read_to_string(&page_path).unwrap_or_default();
    assert!(page == want, "docs/cli.md is not the binary's help: run this test with SEXTANT_BLESS=1 set to rewrite it");
}
