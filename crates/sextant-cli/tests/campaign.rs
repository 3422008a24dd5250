//! `sextant campaign` as users run it: whole, as a Slurm job array (the shipped batch script with
//! Slurm's environment), as a Kubernetes Indexed Job (the shipped manifest's command with
//! JOB_COMPLETION_INDEX), with a shard process killed with SIGKILL mid-run and re-run alone. Every
//! merged table must be the one-process table, byte for byte.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

fn sextant() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sextant"));
    c.current_dir(repo());
    for k in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_CPUS_PER_TASK",
        "JOB_COMPLETION_INDEX",
    ] {
        c.env_remove(k);
    }
    c
}

const CONFIG: &str = "campaigns/exposure-by-algorithm.toml";

fn ok(c: &mut Command) -> String {
    let out = c.output().unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{c:?}: {text}");
    text
}

fn merged(dir: &Path) -> Vec<u8> {
    std::fs::read(dir.join("campaign.parquet")).unwrap()
}

/// The documented one-process run (README, docs/campaigns.md), into a temporary directory.
fn whole(tmp: &Path) -> Vec<u8> {
    let dir = tmp.join("whole");
    let text = ok(sextant().args(["campaign", CONFIG, "--out"]).arg(&dir));
    assert!(text.contains("shard 0/1: 24 frames in") && text.contains("frames/s per core"), "{text}");
    assert!(text.contains("merged 24 runs from 1 part"), "{text}");
    merged(&dir)
}

#[test]
fn the_slurm_script_and_the_kubernetes_job_give_the_one_process_table() {
    let tmp = tempfile::tempdir().unwrap();
    let one = whole(tmp.path());
    // Slurm: the shipped batch script, as sbatch runs it for `--array=0-2 ... 3`, but task 1
    // first fails (killed) and is retried alone, as `--array=1` (a one-task array: task id 1,
    // SLURM_ARRAY_TASK_MIN=1, SLURM_ARRAY_TASK_COUNT=1). The last task to finish merges.
    let slurm = tmp.path().join("slurm");
    let task = |id: u32, min: u32, count: u32| {
        ok(Command::new("bash")
            .current_dir(repo())
            .arg("campaigns/slurm.sbatch")
            .arg(CONFIG)
            .arg(&slurm)
            .arg("3")
            .env("SEXTANT", env!("CARGO_BIN_EXE_sextant"))
            .env("SLURM_ARRAY_TASK_ID", id.to_string())
            .env("SLURM_ARRAY_TASK_MIN", min.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", count.to_string())
            .env("SLURM_CPUS_PER_TASK", "1"))
    };
    for (id, missing) in [(2, "2 of 3 parts missing: shards 0/3, 1/3"), (0, "1 of 3 parts missing: shard 1/3")] {
        let text = task(id, 0, 3);
        assert!(text.contains(&format!("shard {id}/3: 8 frames in")) && text.contains("on 1 thread:"), "{text}");
        assert!(text.contains(&format!("not merged yet: {missing}")), "{text}");
    }
    let text = task(1, 1, 1);
    assert!(text.contains("shard 1/3: 8 frames in") && text.contains("merged 24 runs from 3 parts"), "{text}");
    assert!(merged(&slurm) == one, "the Slurm array's table differs");
    // A retry of a task whose part is complete skips it and merges again (same bytes).
    let text = task(2, 2, 1);
    assert!(text.contains("is complete (8 runs): skipped") && text.contains("merged 24 runs"), "{text}");
    assert!(merged(&slurm) == one, "the Slurm array's table differs after a second merge");
    // Kubernetes: the manifest's command, once per completion index.
    let yaml = std::fs::read_to_string(repo().join("campaigns/k8s-indexed-job.yaml")).unwrap();
    let job: serde_yaml::Value = serde_yaml::from_str(&yaml).unwrap();
    assert_eq!(job["spec"]["completionMode"].as_str(), Some("Indexed"));
    let completions = job["spec"]["completions"].as_u64().unwrap();
    let command: Vec<String> = job["spec"]["template"]["spec"]["containers"][0]["command"]
        .as_sequence()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    assert_eq!(command[..2], ["sextant".to_string(), "campaign".to_string()]);
    let shards_at = command.iter().position(|a| a == "--shards").unwrap();
    assert_eq!(command[shards_at + 1].parse::<u64>().unwrap(), completions, "--shards must be the Job's completions");
    let k8s = tmp.path().join("k8s");
    for index in (0..completions).rev() {
        let args: Vec<String> = command[1..]
            .iter()
            .map(|a| match a.as_str() {
                "/campaign/campaign.toml" => CONFIG.to_string(),
                "/results/campaign" => k8s.display().to_string(),
                other => other.to_string(),
            })
            .collect();
        ok(sextant().args(&args).env("JOB_COMPLETION_INDEX", index.to_string()));
    }
    let text = ok(sextant().args(["campaign", "merge"]).arg(&k8s));
    assert!(text.contains(&format!("merged 24 runs from {completions} parts")), "{text}");
    assert!(merged(&k8s) == one, "the Indexed Job's table differs");
}

#[test]
fn a_shard_killed_mid_run_is_rerun_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let one = whole(tmp.path());
    let dir = tmp.path().join("killed");
    for s in ["0/3", "2/3"] {
        ok(sextant().args(["campaign", CONFIG, "--threads", "1", "--shard", s, "--out"]).arg(&dir));
    }
    let part = dir.join("parts/part-00001-of-00003.parquet");
    let partial = dir.join("parts/part-00001-of-00003.parquet.partial");
    let mut child =
        sextant().args(["campaign", CONFIG, "--threads", "1", "--shard", "1/3", "--out"]).arg(&dir).spawn().unwrap();
    let t0 = Instant::now();
    while !partial.exists() {
        assert!(t0.elapsed() < Duration::from_secs(60), "no partial part after 60 s");
        assert!(child.try_wait().unwrap().is_none(), "the shard ended before it could be killed");
        std::thread::sleep(Duration::from_millis(1));
    }
    child.kill().unwrap(); // SIGKILL: no cleanup
    child.wait().unwrap();
    assert!(!part.exists(), "a killed shard left a complete-looking part");
    let out = sextant().args(["campaign", "merge"]).arg(&dir).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("1 of 3 parts missing: shard 1/3"), "{err}");
    // Re-run alone; the others are complete and skipped.
    let text = ok(sextant().args(["campaign", CONFIG, "--shard", "1/3", "--out"]).arg(&dir));
    assert!(text.contains("shard 1/3: 8 frames in"), "{text}");
    let text = ok(sextant().args(["campaign", CONFIG, "--shard", "0/3", "--out"]).arg(&dir));
    assert!(text.contains("is complete (8 runs): skipped"), "{text}");
    ok(sextant().args(["campaign", "merge"]).arg(&dir));
    assert!(merged(&dir) == one, "the re-run shard's table differs");
}

#[test]
fn bad_campaign_commands_say_what_is_wrong() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, "[[axis]]\nfield = \"model.exposure_s\"\nvalues = [0.1, -2.0]\n").unwrap();
    type Case<'a> = (Vec<String>, Vec<(&'a str, &'a str)>, &'a str);
    let cases: Vec<Case> = vec![
        (vec!["campaign".into(), bad.display().to_string()], vec![], "axis 1 (`model.exposure_s`) = -2"),
        (vec!["campaign".into(), "nope.toml".into()], vec![], "reading nope.toml"),
        (vec!["campaign".into(), CONFIG.into(), "--shard".into(), "3/3".into()], vec![], "need 0 <= I < N"),
        (
            vec!["campaign".into(), CONFIG.into(), "--shards".into(), "4".into()],
            vec![],
            "--shards N needs the shard's index",
        ),
        (
            vec!["campaign".into(), CONFIG.into()],
            vec![("JOB_COMPLETION_INDEX", "1")],
            "give the Job's completions as --shards N",
        ),
        (vec!["campaign".into(), "merge".into(), tmp.path().display().to_string()], vec![], "a campaign directory"),
    ];
    for (args, env, words) in cases {
        let mut c = sextant();
        c.args(&args).arg("--out").arg(tmp.path().join("o"));
        if args[1] == "merge" {
            c = sextant();
            c.args(&args);
        }
        for (k, v) in env {
            c.env(k, v);
        }
        let out = c.output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(words), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let text = ok(sextant().args(["campaign", CONFIG, "--dry-run"]));
    assert!(text.contains(": 24 runs") && text.contains("axis 1: model.exposure_s, 3 values"), "{text}");
    let text = ok(sextant().args(["campaign", CONFIG, "--dry-run", "--shard", "1/5"]));
    assert!(
        text.contains(": 24 runs")
            && text.contains("axis 2: algorithm, 2 values")
            && text.contains("shard 1/5: 5 runs"),
        "{text}"
    );
}

/// docs/campaigns.md's throughput command: 200 frames of the default camera with gauss_fit.
#[test]
fn the_throughput_campaign_reports_frames_per_second_per_core() {
    let tmp = tempfile::tempdir().unwrap();
    let text = ok(sextant().args(["campaign", "campaigns/throughput.toml", "--threads", "1", "--out"]).arg(tmp.path()));
    assert!(text.contains("shard 0/1: 200 frames in") && text.contains("on 1 thread:"), "{text}");
    assert!(text.contains("frames/s per core"), "{text}");
    let report = std::fs::read_to_string(tmp.path().join("report.md")).unwrap();
    // Still frames of the default camera at random attitudes: lost in space solves every one.
    assert!(report.contains("| 200 | 200 (100.00 %) | 0 |"), "{report}");
}
