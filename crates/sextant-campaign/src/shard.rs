//! Shards, their parts, and the merge.
//!
//! Shard `I/N` runs the runs whose index ≡ I (mod N) and writes
//! `DIR/parts/part-IIIII-of-NNNNN.parquet` (written at `….partial` and renamed when complete).
//! A shard whose part is already complete (readable, of this campaign, all its rows) skips it;
//! anything else at that name, and any `.partial`, is rewritten. Nothing else is shared between
//! shards, so any engine (Slurm arrays, Kubernetes Indexed Jobs, Dask, a shell loop) can place,
//! retry and scale them. [`merge`] checks that every index is present exactly once and writes
//! `DIR/campaign.parquet`, whose bytes depend on the campaign alone (not on N, the order shards
//! ran in, or the threads they used), and the report.

use crate::chain::{Chain, RunScores};
use crate::plan::Plan;
use crate::report::Report;
use crate::table::{self, keys, Layout, Row, TableWriter};
use anyhow::{anyhow, bail, Context, Result};
use std::path::{Path, PathBuf};

/// One shard of N.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// Which, 0 to count − 1.
    pub index: u64,
    /// How many.
    pub count: u64,
}

impl Shard {
    /// The whole campaign in one shard.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// A checked shard.
    pub fn new(index: u64, count: u64) -> Result<Shard> {
        if count == 0 || index >= count {
            bail!("shard {index}/{count}: need 0 <= I < N");
        }
        Ok(Shard { index, count })
    }

    /// `I/N`.
    pub fn parse(text: &str) -> Result<Shard> {
        let (i, n) = text.split_once('/').ok_or_else(|| anyhow!("--shard {text}: expected I/N, e.g. 0/8"))?;
        let i = i.trim().parse().map_err(|_| anyhow!("--shard {text}: I is not a number"))?;
        let n = n.trim().parse().map_err(|_| anyhow!("--shard {text}: N is not a number"))?;
        Shard::new(i, n)
    }

    /// The shard an array job's environment names, if any:
    /// - a Slurm job array with `shards` N given (`--shards N`, what `campaigns/slurm.sbatch`
    ///   does): shard `SLURM_ARRAY_TASK_ID` of N, so a retry of some tasks (`--array=3,17`, a
    ///   smaller array) runs the same shards as the first submission did;
    /// - a Slurm job array without it: `SLURM_ARRAY_TASK_ID` − `SLURM_ARRAY_TASK_MIN` of
    ///   `SLURM_ARRAY_TASK_COUNT` (right for a first, whole submission only);
    /// - a Kubernetes Indexed Job: `JOB_COMPLETION_INDEX` of `shards` (Kubernetes does not export
    ///   the count: give it as `--shards`).
    pub fn from_env(env: &dyn Fn(&str) -> Option<String>, shards: Option<u64>) -> Result<Option<Shard>> {
        let num = |k: &str| -> Result<Option<u64>> {
            env(k).map(|v| v.trim().parse::<u64>().map_err(|_| anyhow!("{k}={v}: not a whole number"))).transpose()
        };
        if let (Some(id), Some(n)) = (num("SLURM_ARRAY_TASK_ID")?, shards) {
            return Shard::new(id, n)
                .with_context(|| {
                    format!("SLURM_ARRAY_TASK_ID={id} with --shards {n} (task ids are shard indices 0..{n})")
                })
                .map(Some);
        }
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let count = num("SLURM_ARRAY_TASK_COUNT")?
                .ok_or_else(|| anyhow!("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not"))?;
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let index =
                id.checked_sub(min).ok_or_else(|| anyhow!("SLURM_ARRAY_TASK_ID={id} < SLURM_ARRAY_TASK_MIN={min}"))?;
            return Shard::new(index, count)
                .with_context(|| format!("the Slurm array (tasks {min}..{}, step 1 expected)", min + count - 1))
                .map(Some);
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let n = shards.ok_or_else(|| {
                anyhow!("JOB_COMPLETION_INDEX={index} is set: give the Job's completions as --shards N")
            })?;
            return Shard::new(index, n).map(Some);
        }
        Ok(None)
    }

    /// The indices of this shard.
    pub fn indices(self, runs: u64) -> impl Iterator<Item = u64> {
        (self.index..runs).step_by(self.count as usize)
    }

    /// How many runs this shard has.
    pub fn len(self, runs: u64) -> u64 {
        if self.index >= runs {
            0
        } else {
            (runs - self.index).div_ceil(self.count)
        }
    }

    /// Whether this shard has no runs.
    pub fn is_empty(self, runs: u64) -> bool {
        self.len(runs) == 0
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The part file of `shard`.
pub fn part_path(dir: &Path, shard: Shard) -> PathBuf {
    dir.join("parts").join(format!("part-{:05}-of-{:05}.parquet", shard.index, shard.count))
}

/// The merged table.
pub fn merged_path(dir: &Path) -> PathBuf {
    dir.join("campaign.parquet")
}

/// What a shard did.
#[derive(Clone, Debug, PartialEq)]
pub enum ShardStatus {
    /// Its part was complete: nothing run.
    Complete {
        /// Rows in the part.
        rows: u64,
    },
    /// Run and written.
    Written {
        /// Rows written.
        rows: u64,
    },
}

/// Record the campaign in `dir` (`campaign.toml`, the canonical form), or check that the one
/// there is the same.
pub fn claim_dir(dir: &Path, plan: &Plan, shard: Shard) -> Result<()> {
    std::fs::create_dir_all(dir.join("parts")).with_context(|| format!("creating {}", dir.join("parts").display()))?;
    let path = dir.join("campaign.toml");
    let text = toml::to_string(plan.config()).context("writing the campaign's canonical form")?;
    if path.exists() {
        let other = Plan::from_file(&path)?;
        if other.hash() != plan.hash() {
            bail!(
                "{} holds another campaign (hash {}; this one is {}): give another --out, or remove the directory",
                dir.display(),
                other.hash(),
                plan.hash()
            );
        }
        return Ok(());
    }
    // Shards may start together: each writes its own temporary and renames it (same bytes).
    let tmp = dir.join(format!("campaign.toml.{}-{}.tmp", shard.index, std::process::id()));
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("renaming {}", tmp.display()))?;
    Ok(())
}

/// Whether `path` is a complete part of `shard` of this campaign: readable, its metadata this
/// campaign and shard, its rows the shard's indices in order.
fn complete_part(path: &Path, plan: &Plan, shard: Shard) -> bool {
    let Ok(mut r) = table::TableReader::open(path, 8192) else { return false };
    if r.meta(keys::CAMPAIGN_HASH) != Some(plan.hash()) || r.meta(keys::SHARD) != Some(shard.to_string().as_str()) {
        return false;
    }
    if r.rows != shard.len(plan.runs()) {
        return false;
    }
    let mut expected = shard.indices(plan.runs());
    loop {
        match r.next_batch() {
            Ok(Some(b)) => {
                if !index_column(&b).is_some_and(|c| c.values().iter().all(|&i| expected.next() == Some(i))) {
                    return false;
                }
            }
            Ok(None) => return expected.next().is_none(),
            Err(_) => return false,
        }
    }
}

fn index_column(b: &arrow_array::RecordBatch) -> Option<&arrow_array::UInt64Array> {
    b.column_by_name("index").and_then(|c| c.as_any().downcast_ref::<arrow_array::UInt64Array>())
}

/// The table layout of a campaign (run 0's configuration's leaves).
pub fn layout(plan: &Plan) -> Result<Layout> {
    Ok(Layout::new(&table::flatten(&plan.run(0)?)?))
}

/// Runs per chunk written at once (per thread).
const CHUNK_PER_THREAD: usize = 16;

/// Run `shard` of `plan` into `dir` on `threads` threads, calling `progress(k)` as runs finish
/// (k at a time). The scores do not depend on `threads`.
pub fn run_shard(
    plan: &Plan,
    chain: &Chain,
    dir: &Path,
    shard: Shard,
    threads: usize,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<ShardStatus> {
    claim_dir(dir, plan, shard)?;
    let path = part_path(dir, shard);
    if complete_part(&path, plan, shard) {
        return Ok(ShardStatus::Complete { rows: shard.len(plan.runs()) });
    }
    let layout = layout(plan)?;
    let metadata = vec![
        (keys::CAMPAIGN_HASH.to_string(), plan.hash().to_string()),
        (keys::RUNS.to_string(), plan.runs().to_string()),
        (keys::SHARD.to_string(), shard.to_string()),
    ];
    let mut writer = TableWriter::create(&path, layout.schema(), metadata)?;
    let threads = threads.max(1);
    let all: Vec<u64> = shard.indices(plan.runs()).collect();
    for chunk in all.chunks(CHUNK_PER_THREAD * threads) {
        let rows = run_chunk(plan, chain, chunk, threads, progress)?;
        writer.write(&layout.batch(&rows)?)?;
    }
    writer.finish()?;
    Ok(ShardStatus::Written { rows: all.len() as u64 })
}

/// One run's row.
pub fn run_row(plan: &Plan, chain: &Chain, index: u64) -> Result<Row> {
    let cfg = plan.run(index)?;
    let seed = plan.seed(index);
    let scores: RunScores = chain.run(&cfg, seed).with_context(|| format!("run {index}"))?;
    Ok(Row { index, seed, inputs: table::flatten(&cfg)?, scores })
}

fn run_chunk(
    plan: &Plan,
    chain: &Chain,
    indices: &[u64],
    threads: usize,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<Row>> {
    // A failed run starts no new ones (the runs in flight finish); the first failure in run
    // order is the one reported.
    let rows = sextant_core::parallel::map_items(
        indices.len(),
        threads,
        &|k| {
            let row = run_row(plan, chain, indices[k]);
            progress(1);
            row
        },
        &|row| row.is_err(),
    );
    rows.into_iter().map(|r| r.unwrap_or_else(|| Err(anyhow!("a run was not done")))).collect()
}

/// What a merge found.
#[derive(Clone, Debug)]
pub struct MergeSummary {
    /// Rows merged.
    pub rows: u64,
    /// Parts read.
    pub parts: u64,
    /// The merged table's path.
    pub table: PathBuf,
    /// The report's path.
    pub report: PathBuf,
}

/// The parts still to come before `dir` can be merged: `None` when every shard's part is there
/// (merge it), else a sentence naming how many are missing, e.g. `2 of 100 parts missing:
/// shards 3/100, 17/100`. Parts appear whole (written to a temporary name, then renamed), so a
/// job array's last task to finish sees them all: `sextant campaign merge --if-complete`.
pub fn parts_missing(dir: &Path) -> Result<Option<String>> {
    match merge_inputs(dir) {
        Ok(_) => Ok(None),
        Err(e) if e.downcast_ref::<PartsMissing>().is_some() => Ok(Some(e.to_string())),
        Err(e) => Err(e),
    }
}

/// The error of a merge with parts still missing (see [`parts_missing`]).
#[derive(Debug)]
struct PartsMissing(String);

impl std::fmt::Display for PartsMissing {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PartsMissing {}

/// Merge the parts in `dir`: every index of the campaign present exactly once, from parts of one
/// shard count; writes `campaign.parquet`, `report.md` and its figures.
pub fn merge(dir: &Path) -> Result<MergeSummary> {
    let (plan, parts) = merge_inputs(dir)?;
    merge_parts(dir, &plan, &parts)
}

/// The campaign of `dir` and its parts, sorted by index; an error naming what is missing or mixed.
fn merge_inputs(dir: &Path) -> Result<(Plan, Vec<(Shard, PathBuf)>)> {
    let conf = dir.join("campaign.toml");
    let text = std::fs::read_to_string(&conf)
        .with_context(|| format!("reading {} (is {} a campaign directory?)", conf.display(), dir.display()))?;
    let plan = Plan::from_toml(&text).with_context(|| conf.display().to_string())?;
    let parts_dir = dir.join("parts");
    let mut parts: Vec<(Shard, PathBuf)> = Vec::new();
    let entries = std::fs::read_dir(&parts_dir).with_context(|| format!("reading {}", parts_dir.display()))?;
    for e in entries {
        let path = e.with_context(|| format!("reading {}", parts_dir.display()))?.path();
        let Some(name) = path.file_name().and_then(|n| n.to_str()) else { continue };
        let Some(stem) = name.strip_prefix("part-").and_then(|n| n.strip_suffix(".parquet")) else { continue };
        let shard = stem
            .split_once("-of-")
            .and_then(|(i, n)| Some((i.parse().ok()?, n.parse().ok()?)))
            .and_then(|(i, n)| Shard::new(i, n).ok())
            .ok_or_else(|| anyhow!("{}: not a part name (part-IIIII-of-NNNNN.parquet)", path.display()))?;
        parts.push((shard, path));
    }
    parts.sort_by_key(|(s, _)| (s.count, s.index));
    let Some(&(first, _)) = parts.first() else {
        return Err(PartsMissing(format!(
            "{}: no parts (run the shards first: sextant campaign CONFIG --out {} --shard I/N)",
            parts_dir.display(),
            dir.display()
        ))
        .into());
    };
    if let Some((other, p)) = parts.iter().find(|(s, _)| s.count != first.count) {
        bail!(
            "{} is a part of {} shards but {} is of {}: remove the parts of the shard count not wanted",
            p.display(),
            other.count,
            parts[0].1.display(),
            first.count
        );
    }
    let missing: Vec<u64> = (0..first.count).filter(|i| !parts.iter().any(|(s, _)| s.index == *i)).collect();
    if !missing.is_empty() {
        let list: Vec<String> = missing.iter().take(20).map(|i| format!("{i}/{}", first.count)).collect();
        return Err(PartsMissing(format!(
            "{} of {} parts missing: shard{} {}{} (run each with --shard I/N)",
            missing.len(),
            first.count,
            if missing.len() == 1 { "" } else { "s" },
            list.join(", "),
            if missing.len() > 20 { ", ..." } else { "" }
        ))
        .into());
    }
    Ok((plan, parts))
}

fn merge_parts(dir: &Path, plan: &Plan, parts: &[(Shard, PathBuf)]) -> Result<MergeSummary> {
    let first = parts[0].0;
    let runs = plan.runs();
    let n = first.count;
    // The merged order is round robin over the parts (index i is row i / N of part i mod N), so
    // the merge streams: one batch per part in memory, about a row group in all.
    let batch_rows = (table::ROW_GROUP_ROWS / n as usize).clamp(16, 8192);
    let layout = layout(plan)?;
    let mut readers = Vec::with_capacity(parts.len());
    for (shard, path) in parts {
        let r = table::TableReader::open(path, batch_rows)?;
        if r.meta(keys::CAMPAIGN_HASH) != Some(plan.hash()) {
            bail!(
                "{}: a part of another campaign (hash {:?}, this is {})",
                path.display(),
                r.meta(keys::CAMPAIGN_HASH),
                plan.hash()
            );
        }
        if r.meta(keys::SHARD) != Some(shard.to_string().as_str()) {
            bail!("{}: its metadata says shard {:?}", path.display(), r.meta(keys::SHARD));
        }
        if r.rows != shard.len(runs) {
            bail!(
                "{}: {} rows, shard {shard} has {}: re-run it (sextant campaign CONFIG --out {} --shard {shard})",
                path.display(),
                r.rows,
                shard.len(runs),
                dir.display()
            );
        }
        if r.schema.fields() != layout.schema().fields() {
            bail!("{}: its columns are not this campaign's (written by another version of Sextant?)", path.display());
        }
        readers.push(PartCursor { reader: r, batch: None, row: 0, source: 0 });
    }
    let table_path = merged_path(dir);
    let metadata =
        vec![(keys::CAMPAIGN_HASH.to_string(), plan.hash().to_string()), (keys::RUNS.to_string(), runs.to_string())];
    let mut writer = TableWriter::create(&table_path, layout.schema(), metadata)?;
    let mut report = Report::new(plan);
    let mut start = 0u64;
    while start < runs {
        let end = (start + table::ROW_GROUP_ROWS as u64).min(runs);
        let mut sources: Vec<arrow_array::RecordBatch> = Vec::new();
        let mut idx = Vec::with_capacity((end - start) as usize);
        for c in &mut readers {
            c.source = usize::MAX;
        }
        for i in start..end {
            let p = (i % n) as usize;
            let (shard, path) = &parts[p];
            let c = &mut readers[p];
            if c.batch.as_ref().is_none_or(|b| c.row >= b.num_rows()) {
                let b = c
                    .reader
                    .next_batch()?
                    .ok_or_else(|| anyhow!("{}: ends before index {i} (shard {shard})", path.display()))?;
                c.batch = Some(b.clone());
                c.row = 0;
                c.source = sources.len();
                sources.push(b);
            } else if c.source == usize::MAX {
                // A batch fetched during an earlier chunk: one of this chunk's sources too.
                c.source = sources.len();
                sources.extend(c.batch.clone());
            }
            let b = c.batch.as_ref().ok_or_else(|| anyhow!("internal: no batch"))?;
            let got =
                index_column(b).ok_or_else(|| anyhow!("{}: no uint64 `index` column", path.display()))?.value(c.row);
            if got != i {
                bail!(
                    "{}: row {} is index {got}, expected {i}: the part is not shard {shard}'s",
                    path.display(),
                    c.row
                );
            }
            idx.push((c.source, c.row));
            c.row += 1;
        }
        let refs: Vec<&arrow_array::RecordBatch> = sources.iter().collect();
        let out = arrow_select::interleave::interleave_record_batch(&refs, &idx).context("merging")?;
        report.add(&out)?;
        writer.write(&out)?;
        start = end;
    }
    writer.finish()?;
    let report_path = report.write(dir)?;
    Ok(MergeSummary { rows: runs, parts: parts.len() as u64, table: table_path, report: report_path })
}

/// A part being merged: its reader, its current batch and row, and where that batch is among the
/// current chunk's sources (`usize::MAX`: not yet one of them).
struct PartCursor {
    reader: table::TableReader,
    batch: Option<arrow_array::RecordBatch>,
    row: usize,
    source: usize,
}
