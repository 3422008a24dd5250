//! `sextant campaign`: a trade study to Parquet, whole or one shard of a job array, and the merge.

use crate::args::{CampaignArgs, CampaignCommand};
use anyhow::Result;
use sextant_campaign::shard::{merged_path, part_path};
use sextant_campaign::{chain_for, merge, run_shard, Plan, Shard, ShardStatus};
use std::time::Instant;

/// Threads: `--threads`, else the Slurm task's CPUs, else every core.
fn threads(a: &CampaignArgs) -> usize {
    a.threads
        .or_else(|| std::env::var("SLURM_CPUS_PER_TASK").ok().and_then(|v| v.trim().parse().ok()))
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1)
}

pub fn run(a: &CampaignArgs) -> Result<()> {
    if let Some(CampaignCommand::Merge { dir, if_complete }) = &a.command {
        if *if_complete {
            if let Some(missing) = sextant_campaign::shard::parts_missing(dir)? {
                println!("not merged yet: {missing}");
                return Ok(());
            }
        }
        return merge_dir(dir);
    }
    let Some(config) = &a.config else {
        anyhow::bail!("give the campaign file: sextant campaign CONFIG.toml --out DIR")
    };
    let plan = Plan::from_file(config)?;
    let env = |k: &str| std::env::var(k).ok();
    let shard = match &a.shard {
        Some(s) => {
            let s = Shard::parse(s)?;
            if let Some(n) = a.shards.filter(|&n| n != s.count) {
                anyhow::bail!("--shards {n} disagrees with --shard {s}");
            }
            Some(s)
        }
        None => Shard::from_env(&env, a.shards)?,
    };
    if a.shards.is_some() && shard.is_none() {
        anyhow::bail!(
            "--shards N needs the shard's index: --shard I/N, SLURM_ARRAY_TASK_ID (a Slurm job array) or \
             JOB_COMPLETION_INDEX (a Kubernetes Indexed Job)"
        );
    }
    if a.dry_run {
        println!("campaign {} ({}): {} runs", plan.hash(), config.display(), plan.runs());
        for (k, f) in plan.axis_fields().iter().enumerate() {
            let n = plan.axis_values(k).len();
            if n == 0 {
                println!("  axis {}: {f}, drawn in a range", k + 1);
            } else {
                println!("  axis {}: {f}, {n} values", k + 1);
            }
        }
        if let Some(s) = shard {
            println!("shard {s}: {} runs", s.len(plan.runs()));
        }
        return Ok(());
    }
    let threads = threads(a);
    let t0 = Instant::now();
    let chain = chain_for(&plan)?;
    let which = shard.unwrap_or(Shard::WHOLE);
    let n = which.len(plan.runs());
    let bar = indicatif::ProgressBar::new(n);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} runs, {per_sec}, eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(format!("shard {which}"));
    let status = run_shard(&plan, &chain, &a.out, which, threads, &|k| bar.inc(k))?;
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    match status {
        ShardStatus::Complete { rows } => {
            println!("shard {which}: {} is complete ({rows} runs): skipped", part_path(&a.out, which).display())
        }
        ShardStatus::Written { rows } => {
            let fps = rows as f64 / secs;
            println!(
                "shard {which}: {rows} frames in {secs:.1} s on {threads} thread{}: {fps:.1} frames/s, {:.1} frames/s per core -> {}",
                if threads == 1 { "" } else { "s" },
                fps / threads as f64,
                part_path(&a.out, which).display()
            );
        }
    }
    if shard.is_none() {
        merge_dir(&a.out)?;
    } else {
        println!("when every shard is done: sextant campaign merge {}", a.out.display());
    }
    Ok(())
}

fn merge_dir(dir: &std::path::Path) -> Result<()> {
    let t0 = Instant::now();
    let m = merge(dir)?;
    println!(
        "merged {} runs from {} part{} in {:.2} s -> {}; report {}",
        m.rows,
        m.parts,
        if m.parts == 1 { "" } else { "s" },
        t0.elapsed().as_secs_f64(),
        merged_path(dir).display(),
        m.report.display()
    );
    Ok(())
}
