//! `sextant montecarlo`: configuration, the run with a progress bar, CSV, summary and figures;
//! `--timing` for the paper's Table 1.

use crate::args::MonteCarloArgs;
use crate::plot;
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use sextant_core::image::Window;
use sextant_core::measure::centroid::{centroid, AlgorithmId, CentroidFailure};
use sextant_core::montecarlo::{self, magnitude_range, simulate_window, MonteCarloConfig, MonteCarloResults};
use sextant_core::psf::PixelSampling;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// Header of `results.csv` (a stable interface: scripts read it).
pub const RESULTS_HEADER: &str = "algorithm,paper_label,magnitude,runs,valid,centroid_err_mean_px,centroid_err_rms_px,centroid_err_p95_px,mag_err_mean,mag_err_std,crlb_rms_px,seed";

/// Parse magnitudes: `1,2,3` or `START:STOP:STEP`.
pub fn parse_mags(s: &str) -> Result<Vec<f64>> {
    parse_values(s, "magnitude", "0:7:0.2")
}

/// Parse `1,2,3` or `START:STOP:STEP` (inclusive of STOP) of `what` (a word for the errors,
/// such as "magnitude" or "rate"); `example` is a valid range shown when the text is not one.
pub fn parse_values(s: &str, what: &str, example: &str) -> Result<Vec<f64>> {
    let s = s.trim();
    if s.contains(':') {
        let parts: Vec<&str> = s.split(':').collect();
        if parts.len() != 3 {
            bail!("{what} range '{s}' must be START:STOP:STEP, e.g. {example}");
        }
        let num = |p: &str| match p.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => bail!("'{p}' in {what} range '{s}' is not a finite number (START:STOP:STEP, e.g. {example})"),
        };
        let (start, stop, step) = (num(parts[0])?, num(parts[1])?, num(parts[2])?);
        if !(step > 0.0) {
            bail!("{what} range '{s}': the step (the third number) must be above 0, e.g. {example}");
        }
        if stop < start {
            bail!("{what} range '{s}': STOP ({stop}) is below START ({start}); e.g. {example}");
        }
        magnitude_range(start, stop, step).map_err(|e| anyhow::anyhow!("{what} range '{s}': {e}"))
    } else {
        let values: Vec<f64> = s
            .split(',')
            .map(str::trim)
            .filter(|p| !p.is_empty())
            .map(|p| match p.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => bail!("{what} '{p}' is not a finite number"),
            })
            .collect::<Result<_>>()?;
        if values.is_empty() {
            bail!("no {what}s in '{s}'; give a list like 1,2,3 or a range like {example}");
        }
        Ok(values)
    }
}

/// Defaults, then the TOML file, then the flags.
pub fn build_config(a: &MonteCarloArgs) -> Result<MonteCarloConfig> {
    let mut cfg = match &a.config {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("reading config {}", path.display()))?;
            toml::from_str::<MonteCarloConfig>(&text)
                .map_err(sextant_pipeline::toml_error)
                .with_context(|| format!("parsing config {}", path.display()))?
        }
        None => MonteCarloConfig::default(),
    };
    let model_given = a.config.is_some();
    if let Some(r) = a.runs {
        cfg.runs = r;
    }
    if let Some(m) = &a.mags {
        cfg.magnitudes = parse_mags(m)?;
    }
    if let Some(al) = &a.algorithms {
        cfg.algorithms = AlgorithmId::parse_list(al)?;
    }
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    let m = &mut cfg.model;
    if let Some(v) = a.window_size {
        m.size_px = v;
    }
    if let Some(v) = a.psf_sigma {
        m.psf.sigma_px = v;
    }
    if let Some(v) = a.sub_grid {
        m.sampling = PixelSampling::SubGrid(v);
    }
    if a.exact_psf {
        m.sampling = PixelSampling::Exact;
    }
    if let Some(v) = a.a_ref {
        m.sensor.a_ref_dn = v;
    }
    if let Some(v) = a.gain {
        m.sensor.gain_e_per_dn = v;
    }
    if let Some(v) = a.background {
        m.sensor.background_dn = v;
    }
    if a.background_shot_noise {
        m.sensor.background_shot_noise = true;
    }
    if let Some(v) = a.read_noise {
        m.sensor.read_noise_e = v;
    }
    if let Some(v) = a.bits {
        m.sensor.adc_bits = v;
    }
    // The algorithms know the sensor they run on: follow the model unless a config file set
    // the algorithm-side knowledge explicitly.
    if !model_given || a.psf_sigma.is_some() {
        cfg.centroid.psf_sigma_px = cfg.model.psf.sigma_px;
    }
    if !model_given
        || a.a_ref.is_some()
        || a.gain.is_some()
        || a.background.is_some()
        || a.read_noise.is_some()
        || a.bits.is_some()
        || a.background_shot_noise
    {
        cfg.centroid.sensor = cfg.model.sensor;
    }
    let c = &mut cfg.centroid;
    if let Some(v) = a.threshold_k {
        c.threshold_k_sigma = v;
    }
    if let Some(v) = a.iwcog_sigma {
        c.iwcog_sigma_px = v;
    }
    if let Some(v) = a.iwcog_iterations {
        c.iwcog_iterations = v;
    }
    if let Some(v) = a.iwc_q {
        c.iwc_q = v;
    }
    if a.iwc_clamp {
        c.iwc_clamp_negative = true;
    }
    if let Some(v) = a.fit_sub_grid {
        c.gauss_fit.sub_grid = v;
    }
    if a.fit_sigma {
        c.gauss_fit.fit_sigma = true;
    }
    cfg.validate()?;
    Ok(cfg)
}

fn threads(a: &MonteCarloArgs) -> usize {
    a.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)).max(1)
}

fn opt(x: Option<f64>) -> String {
    x.map(|v| format!("{v}")).unwrap_or_default()
}

/// The `results.csv` text.
pub fn results_csv(r: &MonteCarloResults) -> String {
    let mut s = String::from(RESULTS_HEADER);
    s.push('\n');
    for c in &r.cells {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            c.algorithm.name(),
            c.algorithm.paper_label().unwrap_or(""),
            c.magnitude,
            c.runs,
            c.valid,
            opt(c.centroid_err_mean_px),
            opt(c.centroid_err_rms_px),
            opt(c.centroid_err_p95_px),
            opt(c.mag_err_mean),
            opt(c.mag_err_std),
            c.crlb.centroid_rms_px,
            r.seed
        );
    }
    s
}

fn failures_csv(r: &MonteCarloResults) -> String {
    let mut s = String::from("algorithm,magnitude,kind,count\n");
    for c in &r.cells {
        for (k, &n) in c.failures.iter().enumerate() {
            if n > 0 {
                let _ = writeln!(s, "{},{},{},{}", c.algorithm.name(), c.magnitude, CentroidFailure::KINDS[k], n);
            }
        }
    }
    s
}

fn write(dir: &Path, name: &str, text: &str) -> Result<()> {
    let p = dir.join(name);
    std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
}

fn label(a: AlgorithmId) -> String {
    match a.paper_label() {
        Some(l) => format!("{l} {}", a.name()),
        None => a.name().to_string(),
    }
}

/// Summary: centroid RMS per algorithm and the bound, then magnitude bias, per magnitude.
fn summary(cfg: &MonteCarloConfig, r: &MonteCarloResults) -> String {
    let mut s = String::new();
    let algs = &cfg.algorithms;
    let head = |s: &mut String, title: &str, extra: &str| {
        let _ = writeln!(s, "\n{title}");
        let _ = write!(s, "{:>5}", "mag");
        for a in algs {
            let _ = write!(s, " {:>13}", a.paper_label().unwrap_or(a.name()));
        }
        let _ = writeln!(s, " {extra:>13}");
    };
    head(&mut s, "Centroid error, RMS [px] (failures in brackets when any)", "CRLB");
    for &m in &cfg.magnitudes {
        let _ = write!(s, "{m:>5.2}");
        let mut bound = 0.0;
        for &a in algs {
            let Some(c) = r.cell(a, m) else { continue };
            bound = c.crlb.centroid_rms_px;
            let fails = c.runs - c.valid;
            let cell = match (c.centroid_err_rms_px, fails) {
                (Some(v), 0) => format!("{v:.4}"),
                (Some(v), f) => format!("{v:.4}[{f}]"),
                (None, f) => format!("-[{f}]"),
            };
            let _ = write!(s, " {cell:>13}");
        }
        let _ = writeln!(s, " {bound:>13.4}");
    }
    head(&mut s, "Magnitude error, mean ± std [mag]", "CRLB std");
    for &m in &cfg.magnitudes {
        let _ = write!(s, "{m:>5.2}");
        let mut bound = 0.0;
        for &a in algs {
            let Some(c) = r.cell(a, m) else { continue };
            bound = c.crlb.magnitude_std;
            let cell = match (c.mag_err_mean, c.mag_err_std) {
                (Some(mu), Some(sd)) => format!("{mu:+.3}±{sd:.3}"),
                _ => "-".to_string(),
            };
            let _ = write!(s, " {cell:>13}");
        }
        let _ = writeln!(s, " {bound:>13.4}");
    }
    let _ = writeln!(s, "\nalgorithms: {}", algs.iter().map(|a| label(*a)).collect::<Vec<_>>().join(", "));
    s
}

/// Entry point of `sextant montecarlo`.
pub fn run(a: &MonteCarloArgs) -> Result<()> {
    crate::no_rerun_in_this_build(a.rerun.as_deref())?;
    let cfg = build_config(a)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating output directory {}", a.out.display()))?;
    write(&a.out, "config.toml", &toml::to_string(&cfg).context("serialising the effective config")?)?;
    if a.timing {
        return timing(&cfg, &a.out);
    }
    if let Some(table) = &a.error_model {
        return error_model(&cfg, threads(a), table, (!a.no_plots).then_some(a.out.as_path()));
    }
    let total = u64::from(cfg.runs) * cfg.magnitudes.len() as u64;
    let bar = windows_bar("montecarlo", total);
    let threads = threads(a);
    let started = Instant::now();
    let results = montecarlo::run(&cfg, threads, &|n| bar.inc(n))?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    write(&a.out, "results.csv", &results_csv(&results))?;
    write(&a.out, "failures.csv", &failures_csv(&results))?;
    print!("{}", summary(&cfg, &results));
    // Without the `rerun` feature a --rerun FILE was refused before the run.
    #[cfg(feature = "rerun")]
    if let Some(path) = &a.rerun {
        let rec = sextant_rerun::open("sextant_montecarlo", &sextant_rerun::Sink::Save(path.clone()))?;
        sextant_rerun::log_montecarlo(&rec, &cfg, &results)?;
        sextant_rerun::finish(&rec, path)?;
        eprintln!("rerun: {} (open with `rerun {}`)", path.display(), path.display());
    }
    if !a.no_plots {
        plot::fig3(&cfg, &results, &a.out)?;
        plot::fig4(&cfg, &results, &a.out)?;
    }
    println!(
        "{} windows x {} algorithms in {wall:.2} s on {threads} thread(s); seed {}; results in {}",
        total,
        cfg.algorithms.len(),
        cfg.seed,
        a.out.display()
    );
    Ok(())
}

/// The progress bar of a Monte Carlo over `total` windows, labelled `what`.
fn windows_bar(what: &str, total: u64) -> ProgressBar {
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{spinner}} {what} [{{elapsed_precise}}] {{wide_bar}} {{pos}}/{{len}} windows ({{eta}} left)"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// `--error-model FILE`: calibrate every algorithm's inflation over the bound, write the table
/// (the rows [`montecarlo::error_model_rows`] keeps; every cell in `error_model_cells.csv` beside
/// the plot) and print it.
fn error_model(cfg: &MonteCarloConfig, threads: usize, table: &Path, plots: Option<&Path>) -> Result<()> {
    let total = u64::from(cfg.runs) * cfg.magnitudes.len() as u64;
    let bar = windows_bar("error model", total);
    let started = Instant::now();
    let cells = montecarlo::calibrate_errors(cfg, threads, &|n| bar.inc(n))?;
    bar.finish_and_clear();
    let rows = montecarlo::error_model_rows(&cells);
    let header = "algorithm,magnitude,valid,snr,inflation,nees,nees_se,rms_px";
    let line = |c: &montecarlo::ErrorCell| {
        format!(
            "{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6}\n",
            c.algorithm.name(),
            c.magnitude,
            c.valid,
            c.snr,
            c.inflation(),
            c.nees,
            c.nees_se,
            c.rms_px
        )
    };
    let mut csv = format!(
        "# Centroid error model: per algorithm, the Cramér–Rao bound's inflation (mean 2-D NEES / 2) against the\n\
         # signal-to-noise ratio it measured. Written by `sextant montecarlo --error-model` ({} windows per magnitude,\n\
         # magnitudes {}..{}, seed {}, window {} px, PSF sigma {} px); docs/error-model.md.\n{header}\n",
        cfg.runs,
        cfg.magnitudes.first().copied().unwrap_or(f64::NAN),
        cfg.magnitudes.last().copied().unwrap_or(f64::NAN),
        cfg.seed,
        cfg.model.size_px,
        cfg.model.psf.sigma_px,
    );
    rows.iter().for_each(|c| csv.push_str(&line(c)));
    if let Some(dir) = table.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(table, &csv).with_context(|| format!("writing {}", table.display()))?;
    // The model must parse as the library reads it.
    sextant_core::measure::error_model::ErrorModel::parse(&csv)?;
    let mut inflation = sextant_report::Table::new([
        "algorithm",
        "inflation at V 2 / 4 / 6 / 7",
        "mean NEES over all windows (2 is honest for the bound)",
    ]);
    for &alg in &cfg.algorithms {
        let at = |m: f64| {
            cells
                .iter()
                .find(|c| c.algorithm == alg && (c.magnitude - m).abs() < 1e-9)
                .map_or("-".to_string(), |c| format!("{:.2}", c.inflation()))
        };
        let mine: Vec<_> = cells.iter().filter(|c| c.algorithm == alg && c.valid > 0).collect();
        let n: f64 = mine.iter().map(|c| f64::from(c.valid)).sum();
        let mean = mine.iter().map(|c| c.nees * f64::from(c.valid)).sum::<f64>() / n.max(1.0);
        inflation.row([
            alg.name().to_string(),
            format!("{} / {} / {} / {}", at(2.0), at(4.0), at(6.0), at(7.0)),
            format!("{mean:.2}"),
        ]);
    }
    print!("{inflation}");
    if let Some(dir) = plots {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let mut all = format!("{header}\n");
        cells.iter().for_each(|c| all.push_str(&line(c)));
        write(dir, "error_model_cells.csv", &all)?;
        let curves: Vec<(AlgorithmId, Vec<(f64, f64)>)> = cfg
            .algorithms
            .iter()
            .map(|&a| (a, rows.iter().filter(|c| c.algorithm == a).map(|c| (c.magnitude, c.inflation())).collect()))
            .collect();
        plot::eval_curves(
            &curves,
            &[],
            "",
            &format!(
                "Centroid error model: inflation of the Cramér–Rao bound (mean NEES / 2), {} windows per point",
                cfg.runs
            ),
            "inflation k (1 = efficient)",
            true,
            &dir.join("inflation.png"),
        )?;
    }
    println!(
        "{} rows to {} in {:.1} s ({} windows x {} algorithms)",
        rows.len(),
        table.display(),
        started.elapsed().as_secs_f64(),
        total,
        cfg.algorithms.len()
    );
    Ok(())
}

/// Table 1: per-run time (image generation included) at magnitude 5, mean and standard
/// deviation over 5 lots, one thread.
fn timing(cfg: &MonteCarloConfig, out: &Path) -> Result<()> {
    const LOTS: u32 = 5;
    let per_lot = (cfg.runs / LOTS).max(1);
    let mag = 5.0;
    let mut w = Window::zeros(cfg.model.size_px);
    let mut rows: Vec<(String, f64, f64)> = Vec::new();
    let names: Vec<Option<AlgorithmId>> =
        std::iter::once(None).chain(cfg.algorithms.iter().copied().map(Some)).collect();
    let bar = ProgressBar::new((names.len() as u64) * u64::from(LOTS));
    for alg in names {
        let mut lot_us = Vec::new();
        for lot in 0..LOTS {
            let t0 = Instant::now();
            let mut sink = 0.0;
            for i in 0..per_lot {
                let run = u64::from(lot * per_lot + i);
                let truth = simulate_window(&cfg.model, cfg.seed, mag, run, &mut w);
                sink += match alg {
                    None => truth.x_px,
                    Some(al) => centroid(al, &w, &cfg.centroid).map(|c| c.x_px).unwrap_or(0.0),
                };
            }
            std::hint::black_box(sink);
            lot_us.push(t0.elapsed().as_secs_f64() * 1e6 / f64::from(per_lot));
            bar.inc(1);
        }
        let mean = lot_us.iter().sum::<f64>() / f64::from(LOTS);
        let sd = (lot_us.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / f64::from(LOTS - 1)).sqrt();
        rows.push((alg.map_or("dummy".to_string(), |a| a.name().to_string()), mean, sd));
    }
    bar.finish_and_clear();
    let paper: &[(&str, f64, f64)] = &[
        ("dummy", 148.9, 10.9),
        ("cog_threshold", 154.5, 11.7),
        ("cog", 156.2, 12.9),
        ("iwcog", 163.5, 17.9),
        ("iwc", 166.5, 31.3),
        ("iwc_threshold", 153.1, 8.8),
        ("gauss_fit", 5609.2, 775.0),
    ];
    let mut csv = String::from("algorithm,mean_us,std_us\n");
    println!(
        "Table 1: time per run at magnitude 5, image generation included ({LOTS} lots of {per_lot} runs, 1 thread)"
    );
    println!(
        "{:<15} {:>6} {:>12} {:>10}   {:>22}",
        "algorithm", "paper", "mean [us]", "std [us]", "paper mean/std [us]"
    );
    for (name, mean, sd) in &rows {
        let _ = writeln!(csv, "{name},{mean},{sd}");
        let p = paper.iter().find(|p| p.0 == name);
        let lab = name.parse::<AlgorithmId>().ok().and_then(|a| a.paper_label()).unwrap_or(if name == "dummy" {
            "dummy"
        } else {
            "-"
        });
        let pstr = p.map_or("-".to_string(), |p| format!("{:.1} / {:.1}", p.1, p.2));
        println!("{name:<15} {lab:>6} {mean:>12.3} {sd:>10.3}   {pstr:>22}");
    }
    println!("(paper: Matlab 2024b, 3.6 GHz notebook)");
    write(out, "table1.csv", &csv)?;
    println!("wrote {}", out.join("table1.csv").display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn magnitude_lists_and_ranges_parse() {
        assert_eq!(parse_mags("1,2,3").unwrap(), vec![1.0, 2.0, 3.0]);
        assert_eq!(parse_mags("0:1:0.5").unwrap(), vec![0.0, 0.5, 1.0]);
        assert_eq!(parse_mags("-1:0:1").unwrap(), vec![-1.0, 0.0]);
        for bad in ["", "1,x", "0:7", "0:7:0", "7:0:1", "a:b:c", "nan", "0:inf:1", "0:1e12:1e-9"] {
            assert!(parse_mags(bad).is_err(), "{bad}");
        }
    }

    /// Issue 31: a zero step of `--rate-deg-s` used to be called a "magnitude range step".
    #[test]
    fn a_range_error_names_its_quantity_and_what_would_be_right() {
        let e = parse_values("0:5:0", "rate", "0:5:1").unwrap_err().to_string();
        assert_eq!(e, "rate range '0:5:0': the step (the third number) must be above 0, e.g. 0:5:1");
        let e = parse_values("5:0:1", "rate", "0:5:1").unwrap_err().to_string();
        assert!(e.contains("STOP (0) is below START (5)"), "{e}");
        let e = parse_values("0:1e12:1e-9", "rate", "0:5:1").unwrap_err().to_string();
        assert!(e.starts_with("rate range '0:1e12:1e-9': ") && e.contains("at most 100000"), "{e}");
    }
}
