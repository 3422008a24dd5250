//! The campaign report: `report.md` with the outcome counts and errors overall and by every
//! axis' value, `axis-K.png` (solve rate and cross-boresight error against axis K) and
//! `sky.png` (every run's true boresight, coloured by its outcome).

use crate::plan::{inline, Level, Plan, Sample};
use anyhow::{anyhow, Context, Result};
use arrow_array::{Array, BooleanArray, Float64Array, RecordBatch, StringArray, UInt32Array, UInt64Array};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use sextant_report::{register_font, stats, Table};

/// Bins of a drawn range in the report.
const RANGE_BINS: usize = 8;
/// Runs drawn on the sky map (the first ones by index).
const SKY_POINTS: usize = 20_000;

/// Counts and sums of a group of runs.
#[derive(Clone, Debug, Default)]
struct Stats {
    runs: u64,
    solved: u64,
    wrong: u64,
    too_few: u64,
    no_id: u64,
    cb2: f64,
    roll2: f64,
    centroid2: f64,
    centroid_n: u64,
    clean_stars: u64,
}

impl Stats {
    fn pct(&self, k: u64) -> f64 {
        100.0 * k as f64 / self.runs.max(1) as f64
    }
    fn cb_rms(&self) -> f64 {
        if self.solved == 0 {
            f64::NAN
        } else {
            (self.cb2 / self.solved as f64).sqrt()
        }
    }
    fn roll_rms(&self) -> f64 {
        if self.solved == 0 {
            f64::NAN
        } else {
            (self.roll2 / self.solved as f64).sqrt()
        }
    }
    fn centroid_rms(&self) -> f64 {
        if self.centroid_n == 0 {
            f64::NAN
        } else {
            (self.centroid2 / self.centroid_n as f64).sqrt()
        }
    }
}

/// The report, accumulated batch by batch in index order.
pub struct Report {
    plan: Plan,
    total: Stats,
    cb: Vec<f64>,
    /// Per axis, per level (value index, or bin of a drawn range).
    axes: Vec<Vec<Stats>>,
    sky: Vec<(f64, f64, &'static str)>,
}

fn col<'a, T: 'static>(b: &'a RecordBatch, name: &str) -> Result<&'a T> {
    b.column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or_else(|| anyhow!("the table has no column `{name}` of the expected type"))
}

impl Report {
    /// An empty report of `plan`.
    pub fn new(plan: &Plan) -> Report {
        let axes = (0..plan.axis_fields().len())
            .map(|k| {
                let n = plan.axis_values(k).len();
                vec![Stats::default(); if n == 0 { RANGE_BINS } else { n }]
            })
            .collect();
        Report { plan: plan.clone(), total: Stats::default(), cb: Vec::new(), axes, sky: Vec::new() }
    }

    /// Add a batch of rows.
    pub fn add(&mut self, b: &RecordBatch) -> Result<()> {
        let index: &UInt64Array = col(b, "index")?;
        let outcome: &StringArray = col(b, "outcome")?;
        let cb: &Float64Array = col(b, "cross_boresight_err_arcsec")?;
        let roll: &Float64Array = col(b, "roll_err_arcsec")?;
        let cen: &Float64Array = col(b, "centroid_err_rms_px")?;
        let cen_n: &UInt32Array = col(b, "centroids_matched")?;
        let clean: &UInt32Array = col(b, "clean_stars")?;
        let ra: &Float64Array = col(b, "true_ra_deg")?;
        let dec: &Float64Array = col(b, "true_dec_deg")?;
        let _: &BooleanArray = col(b, "solved")?;
        let ranges: Vec<Option<[f64; 2]>> = self
            .plan
            .config()
            .axes
            .iter()
            .map(|a| if self.plan.config().sample == Sample::Random { a.range } else { None })
            .collect();
        for r in 0..b.num_rows() {
            let o = outcome.value(r);
            let outcome_name: &'static str = match o {
                "solved" => "solved",
                "wrong_id" => "wrong_id",
                "too_few_stars" => "too_few_stars",
                _ => "no_identification",
            };
            let add = |s: &mut Stats| {
                s.runs += 1;
                match outcome_name {
                    "solved" => {
                        s.solved += 1;
                        s.cb2 += cb.value(r).powi(2);
                        s.roll2 += roll.value(r).powi(2);
                    }
                    "wrong_id" => s.wrong += 1,
                    "too_few_stars" => s.too_few += 1,
                    _ => s.no_id += 1,
                }
                if !cen.is_null(r) {
                    let n = u64::from(cen_n.value(r));
                    s.centroid2 += cen.value(r).powi(2) * n as f64;
                    s.centroid_n += n;
                }
                s.clean_stars += u64::from(clean.value(r));
            };
            add(&mut self.total);
            if outcome_name == "solved" {
                self.cb.push(cb.value(r));
            }
            for (k, level) in self.plan.levels(index.value(r)).into_iter().enumerate() {
                let slot = match (level, ranges[k]) {
                    (Level::Index(i), _) => i,
                    (Level::Drawn(x), Some([lo, hi])) => {
                        let t = if hi > lo { (x - lo) / (hi - lo) } else { 0.0 };
                        ((t * RANGE_BINS as f64) as usize).min(RANGE_BINS - 1)
                    }
                    (Level::Drawn(_), None) => 0,
                };
                if let Some(s) = self.axes[k].get_mut(slot) {
                    add(s);
                }
            }
            if self.sky.len() < SKY_POINTS {
                self.sky.push((ra.value(r), dec.value(r), outcome_name));
            }
        }
        Ok(())
    }

    /// The label of level `l` of axis `k`.
    fn label(&self, k: usize, l: usize) -> String {
        let values = self.plan.axis_values(k);
        if let Some(v) = values.get(l) {
            return inline(v);
        }
        match self.plan.config().axes[k].range {
            Some([lo, hi]) => {
                let w = (hi - lo) / RANGE_BINS as f64;
                format!("{:.4}–{:.4}", lo + w * l as f64, lo + w * (l + 1) as f64)
            }
            None => l.to_string(),
        }
    }

    /// Write `report.md` and its figures into `dir`; returns the report's path.
    pub fn write(&self, dir: &Path) -> Result<PathBuf> {
        let c = self.plan.config();
        let t = &self.total;
        let mut md = String::new();
        let _ = writeln!(md, "# Campaign {}\n", self.plan.hash());
        let _ = writeln!(
            md,
            "{} runs ({} sample, campaign seed {}, catalog `{}`), every run rendered, detected, identified lost in space and solved. \
             Table: `campaign.parquet` (one row per run). Regenerate with `sextant campaign merge {}`.\n",
            t.runs,
            match c.sample {
                Sample::Grid => "grid",
                Sample::Random => "random",
            },
            c.seed,
            c.catalog,
            dir.display()
        );
        let mut sorted = self.cb.clone();
        sorted.sort_by(f64::total_cmp);
        let q = |p: f64| stats::nearest_rank(&sorted, p);
        let mut overall = Table::new([
            "runs",
            "solved",
            "wrong id",
            "too few stars",
            "no identification",
            "cross-boresight RMS",
            "median",
            "p95",
            "roll RMS",
            "centroid RMS",
        ]);
        overall.row([
            t.runs.to_string(),
            format!("{} ({:.2} %)", t.solved, t.pct(t.solved)),
            t.wrong.to_string(),
            t.too_few.to_string(),
            t.no_id.to_string(),
            format!("{:.3}″", t.cb_rms()),
            format!("{:.3}″", q(0.5)),
            format!("{:.3}″", q(0.95)),
            format!("{:.3}″", t.roll_rms()),
            format!("{:.4} px", t.centroid_rms()),
        ]);
        let _ = writeln!(md, "{overall}");
        let _ = writeln!(
            md,
            "Errors are those of solved runs (every match the true star). Percentiles are exact (nearest rank).\n"
        );
        for (k, field) in self.plan.axis_fields().iter().enumerate() {
            let _ = writeln!(md, "## Axis {}: `{field}`\n", k + 1);
            let mut by_level = Table::new([
                "value",
                "runs",
                "solved",
                "wrong id",
                "cross-boresight RMS",
                "roll RMS",
                "centroid RMS",
                "clean stars (mean)",
            ]);
            for (l, s) in self.axes[k].iter().enumerate() {
                if l >= 200 {
                    by_level.row([format!("... {} more levels (in the table)", self.axes[k].len() - l)]);
                    break;
                }
                by_level.row([
                    self.label(k, l),
                    s.runs.to_string(),
                    format!("{:.2} %", s.pct(s.solved)),
                    s.wrong.to_string(),
                    format!("{:.3}″", s.cb_rms()),
                    format!("{:.3}″", s.roll_rms()),
                    format!("{:.4} px", s.centroid_rms()),
                    format!("{:.1}", s.clean_stars as f64 / s.runs.max(1) as f64),
                ]);
            }
            md.push_str(&by_level.markdown());
            let png = format!("axis-{}.png", k + 1);
            self.axis_plot(k, &dir.join(&png)).with_context(|| format!("plotting {png}"))?;
            let _ = writeln!(md, "\n![Solve rate and cross-boresight error against `{field}`]({png})\n");
        }
        let _ = writeln!(md, "## The sky\n\nTrue boresights of the first {} runs, by outcome.\n", self.sky.len());
        self.sky_plot(&dir.join("sky.png")).context("plotting sky.png")?;
        let _ = writeln!(md, "![Boresights by outcome](sky.png)");
        let path = dir.join("report.md");
        std::fs::write(&path, md).with_context(|| format!("writing {}", path.display()))?;
        Ok(path)
    }

    fn axis_plot(&self, k: usize, path: &Path) -> Result<()> {
        register_font();
        let levels = &self.axes[k];
        let n = levels.len();
        let root = BitMapBackend::new(path, (900, 640)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let (top, bottom) = root.split_vertically(320);
        let field = self.plan.axis_fields()[k];
        let every = n.div_ceil(10).max(1);
        let label = |x: &f64| -> String {
            let l = x.round();
            if (x - l).abs() > 1e-9 || l < 0.0 || l as usize >= n || (l as usize) % every != 0 {
                String::new()
            } else {
                let s = self.label(k, l as usize);
                if s.chars().count() > 18 {
                    format!("#{}", l as usize)
                } else {
                    s
                }
            }
        };
        let xr = -0.5..(n as f64 - 0.5);
        let mut chart = ChartBuilder::on(&top)
            .caption(format!("solved, % of runs, against {field}"), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(xr.clone(), 0.0..100.0)
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_labels(n.min(40))
            .x_label_formatter(&label)
            .y_desc("solved %")
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        let pts: Vec<(f64, f64)> = levels.iter().enumerate().map(|(l, s)| (l as f64, s.pct(s.solved))).collect();
        chart.draw_series(LineSeries::new(pts.clone(), BLUE.stroke_width(2))).map_err(|e| anyhow!("{e}"))?;
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, BLUE.filled()))).map_err(|e| anyhow!("{e}"))?;
        let errs: Vec<(f64, f64)> =
            levels.iter().enumerate().filter(|(_, s)| s.solved > 0).map(|(l, s)| (l as f64, s.cb_rms())).collect();
        let ymax = errs.iter().map(|p| p.1).fold(0.0, f64::max).max(1e-3) * 1.15;
        let mut chart = ChartBuilder::on(&bottom)
            .caption("cross-boresight error RMS of solved runs, arcsec", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(xr, 0.0..ymax)
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_labels(n.min(40))
            .x_label_formatter(&label)
            .x_desc(field)
            .y_desc("arcsec")
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        let red = RGBColor(213, 94, 0);
        chart.draw_series(LineSeries::new(errs.clone(), red.stroke_width(2))).map_err(|e| anyhow!("{e}"))?;
        chart.draw_series(errs.iter().map(|&p| Circle::new(p, 4, red.filled()))).map_err(|e| anyhow!("{e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
        Ok(())
    }

    fn sky_plot(&self, path: &Path) -> Result<()> {
        register_font();
        let root = BitMapBackend::new(path, (900, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let mut chart = ChartBuilder::on(&root)
            .caption("true boresight by outcome", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(0.0..360.0, -90.0..90.0)
            .map_err(|e| anyhow!("{e}"))?;
        chart.configure_mesh().x_desc("RA, deg").y_desc("Dec, deg").draw().map_err(|e| anyhow!("{e}"))?;
        let kinds = [
            ("solved", RGBColor(0, 158, 115)),
            ("no_identification", RGBColor(120, 120, 120)),
            ("too_few_stars", RGBColor(230, 159, 0)),
            ("wrong_id", RGBColor(213, 0, 0)),
        ];
        for (name, colour) in kinds {
            let pts: Vec<(f64, f64)> = self.sky.iter().filter(|p| p.2 == name).map(|p| (p.0, p.1)).collect();
            let count = pts.len();
            chart
                .draw_series(
                    pts.into_iter().map(|p| Circle::new(p, if name == "wrong_id" { 4 } else { 2 }, colour.filled())),
                )
                .map_err(|e| anyhow!("{e}"))?
                .label(format!("{name} ({count})"))
                .legend(move |(x, y)| Circle::new((x, y), 4, colour.filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
        Ok(())
    }
}
