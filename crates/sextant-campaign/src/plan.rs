//! A campaign's plan: which run has which configuration and seed.
//!
//! A campaign is a base [`RunConfig`] and a list of axes, each naming one field of it by its TOML
//! path (`model.exposure_s`, `detection.detect_k_sigma`, `algorithm`, `attitude`...). Run `i`'s
//! configuration is the base with every axis' value for `i` written into that field, read back
//! through the run configuration's own (strict) schema, so any field can be an axis and a typo is
//! an error naming the axis. Run `i`'s seed is drawn from the stream `(campaign seed, i)`: it does
//! not depend on which process, shard or thread runs it.
//!
//! - `sample = "grid"`: every combination of the axes' values (the first axis varies slowest),
//!   each repeated `repeats` times with its own seed: `runs = repeats × Π levels`.
//! - `sample = "random"`: `runs` runs, every axis drawn for each run from its own stream
//!   `(campaign seed, i, axis)`: a `values` list uniformly, a `range = [lo, hi]` uniformly in
//!   between.

use crate::chain::RunConfig;
use anyhow::{anyhow, bail, Context, Result};
use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};
use sextant_core::rng::stream;

/// Most values one axis may expand to (`steps`, `sky_grid`, or a `values` list): each is held in
/// memory and checked against the run configuration while planning.
pub const MAX_AXIS_VALUES: u64 = 100_000;

/// Most runs a campaign may have: 10⁹ runs take about 200 core-days at the measured ~56 runs/s
/// a core; split a larger study into several campaigns.
pub const MAX_RUNS: u64 = 1_000_000_000;

/// Refuse an axis of `n` values over [`MAX_AXIS_VALUES`], before anything is allocated for it.
fn check_axis_size(name: &str, what: &str, n: u64) -> Result<()> {
    if n > MAX_AXIS_VALUES {
        bail!(
            "{name}: `{what}` = {n}: at most {MAX_AXIS_VALUES} values an axis (each is held and checked while \
             planning); a finer axis is a random sample (`sample = \"random\"` with `range`)"
        );
    }
    Ok(())
}

/// Stream key of run seeds.
const SEED_KEY: u64 = 0xca3b_5eed;
/// Stream key of the random sample's axis draws.
const DRAW_KEY: u64 = 0xca3b_d7a3;

/// How runs are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Sample {
    /// Every combination of the axes' values.
    #[default]
    Grid,
    /// `runs` independent draws.
    Random,
}

/// One field varied over the campaign. Exactly one of `values`, `range` or `sky_grid`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// The field's TOML path in the run configuration, e.g. `model.sensor.read_noise_e`.
    pub field: String,
    /// The values it takes (any TOML values the field accepts).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<toml::Value>>,
    /// A numeric interval `[lo, hi]`: uniform draws (random sample), or `steps` evenly spaced
    /// values from `lo` to `hi` inclusive (grid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<[f64; 2]>,
    /// With `range` in a grid: the number of values (≥ 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<u32>,
    /// For `field = "attitude"`: this many boresights spread evenly over the sphere (a Fibonacci
    /// lattice, roll 0), as `{ ra_deg, dec_deg, roll_deg }` tables.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sky_grid: Option<u32>,
}

/// The campaign file (`sextant campaign CONFIG.toml`). `docs/campaigns.md` has an example.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignConfig {
    /// Campaign seed: every run's seed derives from it and the run's index.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Star catalog: `hipparcos` (the compiled-in copy to V 7.5), `synthetic`, or a CSV path in
    /// the `data/hipparcos.csv` format (relative to the working directory).
    #[serde(default = "default_catalog")]
    pub catalog: String,
    /// `grid` or `random`.
    #[serde(default)]
    pub sample: Sample,
    /// Grid: runs per combination (each with its own seed). Default 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repeats: Option<u64>,
    /// Random sample: the number of runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runs: Option<u64>,
    /// The configuration every run starts from (missing fields take their defaults).
    #[serde(default = "empty_table")]
    pub base: toml::Value,
    /// The fields varied.
    #[serde(default, rename = "axis")]
    pub axes: Vec<Axis>,
}

fn default_seed() -> u64 {
    1
}
fn default_catalog() -> String {
    "hipparcos".into()
}
fn empty_table() -> toml::Value {
    toml::Value::Table(toml::Table::new())
}

/// Where an axis stands in one run.
#[derive(Clone, Debug, PartialEq)]
pub enum Level {
    /// The index into the axis' discrete values.
    Index(usize),
    /// A value drawn from a `range` (random sample).
    Drawn(f64),
}

/// An axis with its values expanded.
#[derive(Clone, Debug)]
struct Expanded {
    field: String,
    /// Discrete values (empty for a drawn range).
    values: Vec<toml::Value>,
    /// A random sample's range.
    range: Option<[f64; 2]>,
    /// The values were generated (a grid's `steps`, a `sky_grid`): evenly spaced numbers or
    /// boresights, so the first and last stand for all of them when checking.
    generated: bool,
}

/// A checked campaign: its runs, and for each its configuration and seed.
#[derive(Clone, Debug)]
pub struct Plan {
    config: CampaignConfig,
    axes: Vec<Expanded>,
    runs: u64,
    repeats: u64,
    hash: String,
}

impl Plan {
    /// Read and check the campaign file at `path` (errors name it).
    pub fn from_file(path: &std::path::Path) -> Result<Plan> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Plan::from_toml(&text).with_context(|| path.display().to_string())
    }

    /// Parse a campaign file's text.
    pub fn from_toml(text: &str) -> Result<Plan> {
        let config: CampaignConfig =
            toml::from_str(text).map_err(sextant_pipeline::toml_error).context("parsing the campaign file")?;
        Plan::new(config)
    }

    /// Check a campaign: every axis well formed, every axis value accepted by the run
    /// configuration, the base itself valid. Errors name the axis and field.
    pub fn new(config: CampaignConfig) -> Result<Plan> {
        if !config.base.is_table() {
            bail!("campaign: `base` must be a table (the run configuration)");
        }
        // The base alone first, so that its errors are not blamed on an axis.
        RunConfig::from_value(config.base.clone()).context("campaign `base`")?;
        let mut axes = Vec::new();
        for (k, a) in config.axes.iter().enumerate() {
            let name = format!("axis {} (`{}`)", k + 1, a.field);
            if a.field.trim().is_empty() || a.field.split('.').any(str::is_empty) {
                bail!("{name}: `field` must be a dotted path such as model.exposure_s");
            }
            let given = [a.values.is_some(), a.range.is_some(), a.sky_grid.is_some()].iter().filter(|&&b| b).count();
            if given != 1 {
                bail!("{name}: give exactly one of `values`, `range` or `sky_grid`");
            }
            if a.steps.is_some() && a.range.is_none() {
                bail!("{name}: `steps` goes with `range`");
            }
            let mut e = Expanded { field: a.field.clone(), values: Vec::new(), range: None, generated: false };
            if let Some(v) = &a.values {
                if v.is_empty() {
                    bail!("{name}: `values` is empty");
                }
                check_axis_size(&name, "values", v.len() as u64)?;
                e.values = v.clone();
            } else if let Some([lo, hi]) = a.range {
                if !(lo.is_finite() && hi.is_finite() && hi >= lo) {
                    bail!("{name}: `range` = [{lo}, {hi}]: need finite lo <= hi");
                }
                match (config.sample, a.steps) {
                    (Sample::Random, None) => e.range = Some([lo, hi]),
                    (Sample::Random, Some(_)) => {
                        bail!("{name}: `steps` is for grids; a random sample draws in `range`")
                    }
                    (Sample::Grid, None) => bail!("{name}: a grid needs `steps` with `range`"),
                    (Sample::Grid, Some(s)) if s < 2 => bail!("{name}: `steps` = {s}: need at least 2"),
                    (Sample::Grid, Some(s)) => {
                        check_axis_size(&name, "steps", u64::from(s))?;
                        e.generated = true;
                        e.values = (0..s)
                            .map(|i| toml::Value::Float(lo + (hi - lo) * f64::from(i) / f64::from(s - 1)))
                            .collect();
                    }
                }
            } else if let Some(n) = a.sky_grid {
                if a.field != "attitude" {
                    bail!("{name}: `sky_grid` sets `attitude`, not `{}`", a.field);
                }
                if n == 0 {
                    bail!("{name}: `sky_grid` = 0");
                }
                check_axis_size(&name, "sky_grid", u64::from(n))?;
                e.generated = true;
                e.values = sky_grid(n);
            }
            axes.push(e);
        }
        let repeats = match (config.sample, config.repeats) {
            (Sample::Random, Some(_)) => bail!("campaign: `repeats` is for grids; a random sample has `runs`"),
            (_, Some(0)) => bail!("campaign: `repeats` = 0"),
            (_, r) => r.unwrap_or(1),
        };
        let runs = match (config.sample, config.runs) {
            (Sample::Grid, Some(_)) => {
                bail!("campaign: a grid's size is its axes' product (× repeats); `runs` is for random samples")
            }
            (Sample::Random, None) => bail!("campaign: a random sample needs `runs`"),
            (Sample::Random, Some(0)) => bail!("campaign: `runs` = 0"),
            (Sample::Random, Some(n)) => n,
            (Sample::Grid, None) => {
                let mut n = repeats;
                for a in &axes {
                    n = n
                        .checked_mul(a.values.len() as u64)
                        .ok_or_else(|| anyhow!("campaign: the grid has more than 2^64 runs"))?;
                }
                n
            }
        };
        if runs > MAX_RUNS {
            bail!(
                "campaign: {runs} runs, over the limit of {MAX_RUNS} (about 200 core-days); split the study into \
                 several campaigns or sample it (`sample = \"random\"`, `runs = N`)"
            );
        }
        let canonical = toml::to_string(&config).context("campaign: re-serialising the configuration")?;
        let hash = format!("{:016x}", fnv1a64(canonical.as_bytes()));
        let plan = Plan { config, axes, runs, repeats, hash };
        // Every value of every axis, alone on the base, must make a valid run configuration; so
        // must run 0 (every axis at once).
        for (k, a) in plan.axes.iter().enumerate() {
            let probe: Vec<toml::Value> = if a.values.is_empty() {
                let [lo, hi] = a.range.unwrap_or([0.0, 0.0]);
                vec![toml::Value::Float(lo), toml::Value::Float(hi)]
            } else if a.generated {
                a.values.iter().take(1).chain(a.values.last()).cloned().collect()
            } else {
                a.values.clone()
            };
            for v in probe {
                let mut base = plan.config.base.clone();
                set_path(&mut base, &a.field, v.clone())
                    .and_then(|()| RunConfig::from_value(base))
                    .with_context(|| format!("axis {} (`{}`) = {}", k + 1, a.field, inline(&v)))?;
            }
        }
        plan.run(0).context("run 0")?;
        Ok(plan)
    }

    /// The campaign as given.
    pub fn config(&self) -> &CampaignConfig {
        &self.config
    }

    /// Number of runs.
    pub fn runs(&self) -> u64 {
        self.runs
    }

    /// A hash of the campaign's canonical form (FNV-1a 64, hex): parts of another campaign are
    /// refused.
    pub fn hash(&self) -> &str {
        &self.hash
    }

    /// The axes' fields, in order.
    pub fn axis_fields(&self) -> Vec<&str> {
        self.axes.iter().map(|a| a.field.as_str()).collect()
    }

    /// Discrete values of axis `k` (empty for a drawn range).
    pub fn axis_values(&self, k: usize) -> &[toml::Value] {
        self.axes.get(k).map_or(&[], |a| a.values.as_slice())
    }

    /// Run `index`'s seed.
    pub fn seed(&self, index: u64) -> u64 {
        stream(self.config.seed, &[SEED_KEY, index]).next_u64()
    }

    /// Where every axis stands in run `index`.
    pub fn levels(&self, index: u64) -> Vec<Level> {
        match self.config.sample {
            Sample::Grid => {
                // Mixed radix, the first axis slowest, the repeat fastest.
                let mut rest = index / self.repeats;
                let mut out = vec![Level::Index(0); self.axes.len()];
                for (k, a) in self.axes.iter().enumerate().rev() {
                    let n = a.values.len() as u64;
                    out[k] = Level::Index((rest % n) as usize);
                    rest /= n;
                }
                out
            }
            Sample::Random => self
                .axes
                .iter()
                .enumerate()
                .map(|(k, a)| {
                    let mut rng = stream(self.config.seed, &[DRAW_KEY, index, k as u64]);
                    match a.range {
                        Some([lo, hi]) => Level::Drawn(lo + (hi - lo) * rng.random::<f64>()),
                        None => Level::Index(rng.random_range(0..a.values.len())),
                    }
                })
                .collect(),
        }
    }

    /// Run `index`'s configuration.
    pub fn run(&self, index: u64) -> Result<RunConfig> {
        if index >= self.runs {
            bail!("run {index}: the campaign has {} runs", self.runs);
        }
        let mut base = self.config.base.clone();
        for (a, level) in self.axes.iter().zip(self.levels(index)) {
            let v = match level {
                Level::Index(i) => a.values[i].clone(),
                Level::Drawn(x) => toml::Value::Float(x),
            };
            set_path(&mut base, &a.field, v).with_context(|| format!("axis `{}`", a.field))?;
        }
        RunConfig::from_value(base)
    }
}

/// A value on one line, for messages and labels.
pub fn inline(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(x) => format!("{x}"),
        toml::Value::Table(t) => {
            let parts: Vec<String> = t.iter().map(|(k, v)| format!("{k} = {}", inline(v))).collect();
            format!("{{ {} }}", parts.join(", "))
        }
        other => other.to_string(),
    }
}

/// Write `v` at the dotted `path` of the table `root`, creating tables on the way.
fn set_path(root: &mut toml::Value, path: &str, v: toml::Value) -> Result<()> {
    let mut node = root;
    let keys: Vec<&str> = path.split('.').collect();
    for (depth, key) in keys.iter().enumerate() {
        let toml::Value::Table(t) = node else {
            bail!("`{}` is not a table, so `{path}` cannot be set", keys[..depth].join("."));
        };
        if depth + 1 == keys.len() {
            t.insert((*key).to_string(), v);
            return Ok(());
        }
        node = t.entry((*key).to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
    }
    Ok(())
}

/// `n` boresights spread evenly over the sphere: the Fibonacci lattice (golden-angle spiral,
/// equal-area in declination), roll 0, RA and Dec rounded to 1e-6°.
fn sky_grid(n: u32) -> Vec<toml::Value> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - (2.0 * f64::from(i) + 1.0) / f64::from(n);
            let dec = z.asin().to_degrees();
            let ra = (golden * f64::from(i)).to_degrees().rem_euclid(360.0);
            let r = |x: f64| (x * 1e6).round() / 1e6;
            let mut t = toml::Table::new();
            t.insert("ra_deg".into(), toml::Value::Float(r(ra)));
            t.insert("dec_deg".into(), toml::Value::Float(r(dec)));
            t.insert("roll_deg".into(), toml::Value::Float(0.0));
            toml::Value::Table(t)
        })
        .collect()
}

/// FNV-1a, 64 bits.
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(text: &str) -> Result<Plan> {
        Plan::from_toml(text)
    }

    #[test]
    fn a_grid_is_the_product_of_its_axes_with_the_first_slowest() {
        let p = plan(
            r#"
            repeats = 2
            [[axis]]
            field = "algorithm"
            values = ["gauss_fit", "cog"]
            [[axis]]
            field = "model.exposure_s"
            range = [0.05, 0.15]
            steps = 3
            "#,
        )
        .unwrap();
        assert_eq!(p.runs(), 12);
        assert_eq!(p.levels(0), vec![Level::Index(0), Level::Index(0)]);
        assert_eq!(p.levels(1), vec![Level::Index(0), Level::Index(0)], "the repeat varies fastest");
        assert_eq!(p.levels(2), vec![Level::Index(0), Level::Index(1)]);
        assert_eq!(p.levels(11), vec![Level::Index(1), Level::Index(2)]);
        let r = p.run(11).unwrap();
        assert_eq!(r.algorithm.name(), "cog");
        assert!((r.model.exposure_s - 0.15).abs() < 1e-15);
        assert_ne!(p.seed(0), p.seed(1), "repeats have their own seeds");
    }

    #[test]
    fn a_random_sample_draws_each_run_from_its_own_stream() {
        let text = r#"
            sample = "random"
            runs = 50
            seed = 9
            [[axis]]
            field = "rate_deg_s"
            range = [0.0, 2.0]
            [[axis]]
            field = "algorithm"
            values = ["gauss_fit", "cog", "iwcog"]
            "#;
        let (a, b) = (plan(text).unwrap(), plan(text).unwrap());
        let mut seen = std::collections::BTreeSet::new();
        for i in 0..50 {
            assert_eq!(a.levels(i), b.levels(i));
            let r = a.run(i).unwrap();
            assert!((0.0..=2.0).contains(&r.rate_deg_s));
            seen.insert(r.algorithm.name());
        }
        assert_eq!(seen.len(), 3, "50 draws over 3 values reach all of them");
        let other = plan(&text.replace("seed = 9", "seed = 10")).unwrap();
        assert_ne!(a.levels(3), other.levels(3));
        assert_ne!(a.hash(), other.hash());
    }

    #[test]
    fn bad_campaigns_are_refused_with_the_axis_named() {
        let cases = [
            ("[[axis]]\nfield = \"model.exposur_s\"\nvalues = [0.1]", "model.exposur_s"),
            ("[[axis]]\nfield = \"model.exposure_s\"\nvalues = [-1.0]", "axis 1 (`model.exposure_s`) = -1"),
            ("[[axis]]\nfield = \"algorithm\"\nvalues = [\"nope\"]", "axis 1 (`algorithm`) = nope"),
            ("[[axis]]\nfield = \"algorithm\"\nvalues = []", "`values` is empty"),
            ("[[axis]]\nfield = \"rate_deg_s\"\nrange = [0.0, 1.0]", "needs `steps`"),
            ("[[axis]]\nfield = \"rate_deg_s\"\nvalues = [1.0]\nrange = [0.0, 1.0]", "exactly one"),
            ("[[axis]]\nfield = \"model\"\nsky_grid = 4", "sets `attitude`"),
            ("sample = \"random\"", "needs `runs`"),
            ("runs = 5", "for random samples"),
            ("speed = 1", "unknown field"),
            ("[base]\nmag_limt = 6.0", "mag_limt"),
            ("[[axis]]\nfield = \"detection.algorithm\"\nvalues = [\"cog\"]", "not `detection.algorithm`"),
        ];
        for (text, words) in cases {
            let e = format!("{:#}", plan(text).expect_err(text));
            assert!(e.contains(words), "{text}: {e}");
        }
    }

    /// Issue 31: sizes that aborted the planner (allocation failures) and an error blamed on
    /// the wrong axis.
    #[test]
    fn oversized_campaigns_are_refused_before_anything_is_allocated() {
        for (text, want) in [
            (
                "[[axis]]\nfield = \"rate_deg_s\"\nrange = [0.0, 1.0]\nsteps = 4294967295",
                "`steps` = 4294967295: at most 100000",
            ),
            ("[[axis]]\nfield = \"attitude\"\nsky_grid = 4294967295", "`sky_grid` = 4294967295: at most 100000"),
            (
                "repeats = 9223372036854775807\n[[axis]]\nfield = \"rate_deg_s\"\nvalues = [0.0, 1.0, 2.0]",
                "more than 2^64 runs",
            ),
            ("repeats = 2000000000\n[[axis]]\nfield = \"rate_deg_s\"\nvalues = [0.0]", "over the limit of 1000000000"),
            ("sample = \"random\"\nruns = 1000000001", "over the limit of 1000000000"),
        ] {
            let e = format!("{:#}", plan(text).unwrap_err());
            assert!(e.contains(want), "{text}: {e}");
        }
    }

    #[test]
    fn a_bad_base_is_blamed_on_the_base_with_what_would_be_right() {
        let text = "[base]\nattitude = \"upside_down\"\n[[axis]]\nfield = \"rate_deg_s\"\nvalues = [0.0]";
        let e = format!("{:#}", plan(text).unwrap_err());
        assert!(e.contains("campaign `base`") && !e.contains("axis 1"), "{e}");
        assert!(e.contains("\"upside_down\"") && e.contains("\"random\" or a table"), "{e}");
        let big = "[base.model.camera]\nwidth_px = 100000\nheight_px = 100000\n[[axis]]\nfield = \"rate_deg_s\"\nvalues = [0.0]";
        let e = format!("{:#}", plan(big).unwrap_err());
        assert!(e.contains("campaign `base`") && e.contains("at most 67108864 pixels"), "{e}");
    }

    #[test]
    fn a_sky_grid_covers_the_sphere_evenly() {
        let p = plan("[[axis]]\nfield = \"attitude\"\nsky_grid = 400").unwrap();
        assert_eq!(p.runs(), 400);
        let dirs: Vec<[f64; 2]> = (0..400)
            .map(|i| {
                let r = p.run(i).unwrap();
                let a = r.attitude.attitude(&mut stream(0, &[])).unwrap().to_ra_dec_roll_deg();
                [a[0], a[1]]
            })
            .collect();
        // Half the points in each hemisphere, and in each half of RA within a few.
        let north = dirs.iter().filter(|d| d[1] > 0.0).count();
        let east = dirs.iter().filter(|d| d[0] < 180.0).count();
        assert_eq!(north, 200);
        assert!((190..=210).contains(&east), "{east}");
    }
}
