//! Figures 3 and 4 of the paper, regenerated from a Monte Carlo run, as PNG and SVG.
//!
//! The font is DejaVu Sans, embedded once for every plot (`sextant_report::FONT`,
//! `crates/sextant-report/assets/` with its licence), so figures render the same on machines
//! without system fonts.

use anyhow::Result;
use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::montecarlo::{CellStats, MonteCarloConfig, MonteCarloResults};
use std::path::Path;

use sextant_report::register_font;

/// One colour per algorithm, stable across figures (colour-blind-safe Okabe–Ito palette).
fn colour(a: AlgorithmId) -> RGBColor {
    match a {
        AlgorithmId::CogThreshold => RGBColor(230, 159, 0),
        AlgorithmId::Cog => RGBColor(86, 180, 233),
        AlgorithmId::Iwcog => RGBColor(0, 158, 115),
        AlgorithmId::Iwc => RGBColor(240, 228, 66),
        AlgorithmId::IwcThreshold => RGBColor(0, 114, 178),
        AlgorithmId::GaussFit => RGBColor(213, 94, 0),
        AlgorithmId::FastGauss => RGBColor(204, 121, 167),
    }
}

fn legend(a: AlgorithmId) -> String {
    match a.paper_label() {
        Some(l) => format!("{l} ({})", a.name()),
        None => format!("{} (beyond paper)", a.name()),
    }
}

/// Tick label of a log axis: 0.02, 0.005, 1, 3 (not 2e-2).
fn log_tick(v: &f64) -> String {
    if *v >= 1.0 {
        format!("{v:.0}")
    } else if *v > 0.0 {
        let decimals = (-v.log10() - 1e-9).ceil().max(0.0) as usize;
        format!("{v:.decimals$}")
    } else {
        String::new()
    }
}

/// Algorithms whose brightness `A` is the same quantity (paper §4: "they should be the same as
/// those of ALG-2, ALG-2 and ALG-1"): figure 4 draws one curve per group, named for its members.
fn brightness_groups(algs: &[AlgorithmId]) -> Vec<(AlgorithmId, String)> {
    let groups: [(&[AlgorithmId], &str); 4] = [
        (&[AlgorithmId::CogThreshold, AlgorithmId::IwcThreshold], "thresholded sum"),
        (&[AlgorithmId::Cog, AlgorithmId::Iwcog, AlgorithmId::Iwc], "window sum"),
        (&[AlgorithmId::GaussFit], "fitted flux"),
        (&[AlgorithmId::FastGauss], "fitted flux, beyond paper"),
    ];
    let mut out = Vec::new();
    for (members, what) in groups {
        let present: Vec<AlgorithmId> = members.iter().copied().filter(|a| algs.contains(a)).collect();
        if let Some(&first) = present.first() {
            let names: Vec<&str> = present.iter().map(|a| a.paper_label().unwrap_or(a.name())).collect();
            out.push((first, format!("{} ({what})", names.join(", "))));
        }
    }
    out
}

fn series(r: &MonteCarloResults, a: AlgorithmId, f: impl Fn(&CellStats) -> Option<f64>) -> Vec<(f64, f64)> {
    r.cells.iter().filter(|c| c.algorithm == a).filter_map(|c| f(c).map(|v| (c.magnitude, v))).collect()
}

fn bound_series(cfg: &MonteCarloConfig, r: &MonteCarloResults, f: impl Fn(&CellStats) -> f64) -> Vec<(f64, f64)> {
    cfg.magnitudes
        .iter()
        .filter_map(|&m| r.cells.iter().find(|c| (c.magnitude - m).abs() < 1e-9).map(|c| (m, f(c))))
        .filter(|(_, v)| v.is_finite() && *v > 0.0)
        .collect()
}

fn x_range(cfg: &MonteCarloConfig) -> std::ops::Range<f64> {
    let lo = cfg.magnitudes.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = cfg.magnitudes.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if hi - lo < 1e-9 {
        lo - 0.5..hi + 0.5
    } else {
        let pad = 0.02 * (hi - lo);
        lo - pad..hi + pad
    }
}

fn log_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && *v > 0.0) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return 1e-3..1.0;
    }
    lo / 1.5..hi * 1.5
}

use sextant_report::plot_error as err;

/// One curve: the algorithm (for its colour), its legend, its points.
type Curve = (AlgorithmId, String, Vec<(f64, f64)>);

/// Algorithms' curves (line + markers) and, when given, the bound (dashed black), on any chart
/// with `f64` axes.
fn draw_curves<DB: DrawingBackend, CT: CoordTranslate<From = (f64, f64)>>(
    chart: &mut ChartContext<'_, DB, CT>,
    curves: &[Curve],
    bound: &[(f64, f64)],
    bound_label: &str,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    for (a, label, pts) in curves {
        let c = colour(*a);
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
            .map_err(err)?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled()))).map_err(err)?;
    }
    if !bound.is_empty() {
        chart
            .draw_series(DashedLineSeries::new(bound.iter().copied(), 8, 5, BLACK.stroke_width(2)))
            .map_err(err)?
            .label(bound_label.to_string())
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    }
    Ok(())
}

/// The legend box, upper left.
fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    size: u32,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", size))
        .draw()
        .map_err(err)
}

fn fig3_on<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    cfg: &MonteCarloConfig,
    r: &MonteCarloResults,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let curves: Vec<_> =
        cfg.algorithms.iter().map(|&a| (a, legend(a), series(r, a, |c| c.centroid_err_rms_px))).collect();
    let bound = bound_series(cfg, r, |c| c.crlb.centroid_rms_px);
    let y = log_range(curves.iter().flat_map(|(_, _, p)| p.iter().map(|q| q.1)).chain(bound.iter().map(|q| q.1)));
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Centroid error vs magnitude ({} runs per point, seed {})", cfg.runs, r.seed),
            ("sans-serif", 24),
        )
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x_range(cfg), y.log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("Johnson V magnitude")
        .y_desc("RMS centroid error [px]")
        .y_label_formatter(&log_tick)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(err)?;
    draw_curves(&mut chart, &curves, &bound, "Cramér–Rao bound")?;
    draw_legend(&mut chart, 15)?;
    root.present().map_err(err)?;
    Ok(())
}

fn fig4_on<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    cfg: &MonteCarloConfig,
    r: &MonteCarloResults,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let (title, body) = root.split_vertically(40);
    title
        .draw_text(
            &format!("Magnitude error vs magnitude ({} runs per point, seed {})", cfg.runs, r.seed),
            &("sans-serif", 24).into_font().color(&BLACK),
            (16, 8),
        )
        .map_err(err)?;
    let panels = body.split_evenly((1, 2));
    // (a) bias, linear
    let groups = brightness_groups(&cfg.algorithms);
    let bias: Vec<_> = groups.iter().map(|(a, l)| (*a, l.clone(), series(r, *a, |c| c.mag_err_mean))).collect();
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for (_, _, p) in &bias {
        for q in p {
            lo = lo.min(q.1);
            hi = hi.max(q.1);
        }
    }
    let pad = 0.05 * (hi - lo).max(0.01);
    let mut chart = ChartBuilder::on(&panels[0])
        .caption("(a) mean magnitude error (bias); algorithms sharing a brightness share a curve", ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x_range(cfg), (lo - pad)..(hi + pad))
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("Johnson V magnitude")
        .y_desc("mean(mag_est - mag_true)")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    draw_curves(&mut chart, &bias, &[], "")?;
    draw_legend(&mut chart, 13)?;
    // (b) spread, log, with the bound
    let spread: Vec<_> = groups.iter().map(|(a, l)| (*a, l.clone(), series(r, *a, |c| c.mag_err_std))).collect();
    let bound = bound_series(cfg, r, |c| c.crlb.magnitude_std);
    let y = log_range(spread.iter().flat_map(|(_, _, p)| p.iter().map(|q| q.1)).chain(bound.iter().map(|q| q.1)));
    let mut chart = ChartBuilder::on(&panels[1])
        .caption("(b) standard deviation of the magnitude error", ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x_range(cfg), y.log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("Johnson V magnitude")
        .y_desc("std(mag_est - mag_true)")
        .y_label_formatter(&log_tick)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    draw_curves(&mut chart, &spread, &bound, "Cramér–Rao bound")?;
    draw_legend(&mut chart, 13)?;
    root.present().map_err(err)?;
    Ok(())
}

/// `fig3_centroid_error.{png,svg}` in `dir`.
pub fn fig3(cfg: &MonteCarloConfig, r: &MonteCarloResults, dir: &Path) -> Result<()> {
    register_font();
    let png = dir.join("fig3_centroid_error.png");
    let svg = dir.join("fig3_centroid_error.svg");
    fig3_on(BitMapBackend::new(&png, (1200, 800)).into_drawing_area(), cfg, r)?;
    fig3_on(SVGBackend::new(&svg, (1200, 800)).into_drawing_area(), cfg, r)?;
    Ok(())
}

/// `fig4_magnitude_error.{png,svg}` in `dir`.
pub fn fig4(cfg: &MonteCarloConfig, r: &MonteCarloResults, dir: &Path) -> Result<()> {
    register_font();
    let png = dir.join("fig4_magnitude_error.png");
    let svg = dir.join("fig4_magnitude_error.svg");
    fig4_on(BitMapBackend::new(&png, (1600, 700)).into_drawing_area(), cfg, r)?;
    fig4_on(SVGBackend::new(&svg, (1600, 700)).into_drawing_area(), cfg, r)?;
    Ok(())
}

/// `sextant eval`'s charts: one curve per algorithm against magnitude (or frame, when the title
/// says "per frame"), with an optional reference curve (dashed, named `bound_label` in the legend
/// of a log chart), log or linear y. PNG at `path`.
#[allow(clippy::too_many_arguments)]
pub fn eval_curves(
    curves: &[(AlgorithmId, Vec<(f64, f64)>)],
    bound: &[(f64, f64)],
    bound_label: &str,
    title: &str,
    y_desc: &str,
    log_y: bool,
    path: &Path,
) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, (1100, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let xs = curves.iter().flat_map(|(_, p)| p.iter().map(|q| q.0)).chain(bound.iter().map(|q| q.0));
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in xs {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = 0.03 * (hi - lo).max(1.0);
    let named: Vec<Curve> = curves.iter().map(|(a, p)| (*a, legend(*a), p.clone())).collect();
    let x_desc = if title.contains("per frame") { "frame" } else { "Johnson V magnitude" };
    if log_y {
        let y = log_range(curves.iter().flat_map(|(_, p)| p.iter().map(|q| q.1)).chain(bound.iter().map(|q| q.1)));
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d((lo - pad)..(hi + pad), y.log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .y_label_formatter(&log_tick)
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw()
            .map_err(err)?;
        draw_curves(&mut chart, &named, bound, bound_label)?;
        draw_legend(&mut chart, 15)?;
    } else {
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d((lo - pad)..(hi + pad), 0.0..1.05)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw()
            .map_err(err)?;
        draw_curves(&mut chart, &named, bound, "")?;
        draw_legend(&mut chart, 15)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// A named curve of the rate sweep.
pub type Named<'a> = (&'a str, Vec<(f64, f64)>);

/// `sextant solve --benchmark N --rate-deg-s ...`: (a) the fraction of frames solved against the
/// body rate, (b) the RMS errors of the solved frames (log). PNG at `path`.
pub fn rate_sweep(title: &str, solved: &[Named], errors: &[Named], path: &Path) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, (1500, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(40);
    top.draw_text(title, &("sans-serif", 22).into_font().color(&BLACK), (16, 8)).map_err(err)?;
    let panels = body.split_evenly((1, 2));
    let hi = solved.iter().chain(errors).flat_map(|(_, p)| p.iter().map(|q| q.0)).fold(0.0f64, f64::max).max(1.0);
    let x = 0.0..hi * 1.03;
    let mut chart = ChartBuilder::on(&panels[0])
        .caption("(a) frames solved", ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x.clone(), 0.0..1.05)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("body rate [deg/s]")
        .y_desc("fraction solved, every star identified right")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    draw_named(&mut chart, solved)?;
    let y = log_range(errors.iter().flat_map(|(_, p)| p.iter().map(|q| q.1)));
    let mut chart = ChartBuilder::on(&panels[1])
        .caption("(b) RMS attitude error of the solved frames", ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x, y.log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("body rate [deg/s]")
        .y_desc("RMS error [arcsec]")
        .y_label_formatter(&log_tick)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    draw_named(&mut chart, errors)?;
    root.present().map_err(err)?;
    Ok(())
}

/// `sextant heads`: each configuration's fused attitude error per tick against the time in the
/// orbit (log; points only, so a gap is a stretch without an attitude). PNG at `path`.
pub fn heads_orbit(title: &str, errors: &[Named], path: &Path) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, (1400, 860)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(40);
    top.draw_text(title, &("sans-serif", 22).into_font().color(&BLACK), (16, 8)).map_err(err)?;
    let (strip, body) = body.split_vertically(40 + 26 * errors.len() as u32);
    let hi = errors.iter().flat_map(|(_, p)| p.iter().map(|q| q.0)).fold(0.0f64, f64::max).max(1.0);
    let palette = [
        RGBColor(213, 94, 0),
        RGBColor(0, 114, 178),
        RGBColor(0, 158, 115),
        RGBColor(204, 121, 167),
        RGBColor(230, 159, 0),
        RGBColor(86, 180, 233),
        RGBColor(0, 0, 0),
    ];
    // (a) When each configuration had an attitude: a mark per tick, gaps where it had none.
    let n = errors.len();
    let mut chart = ChartBuilder::on(&strip)
        .caption("(a) attitude available (a mark per tick)", ("sans-serif", 16))
        .margin(12)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..hi * 1.02, -0.5..(n as f64 - 0.5))
        .map_err(err)?;
    let names: Vec<&str> = errors.iter().map(|(l, _)| *l).collect();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_y_mesh()
        .y_labels(n)
        .y_label_formatter(&|y: &f64| {
            let i = y.round();
            if (y - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < n {
                names[n - 1 - i as usize].to_string()
            } else {
                String::new()
            }
        })
        .x_labels(0)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    for (i, (_, pts)) in errors.iter().enumerate() {
        let c = palette[i % palette.len()];
        let row = (n - 1 - i) as f64;
        chart
            .draw_series(
                pts.iter().map(|&(t, _)| Rectangle::new([(t - 0.08, row - 0.3), (t + 0.08, row + 0.3)], c.filled())),
            )
            .map_err(err)?;
    }
    let y = log_range(errors.iter().flat_map(|(_, p)| p.iter().map(|q| q.1)));
    let mut chart = ChartBuilder::on(&body)
        .caption("(b) fused attitude error per tick", ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..hi * 1.02, y.log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time in the orbit [min]")
        .y_desc("fused attitude error [arcsec]")
        .y_label_formatter(&log_tick)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    for (i, (label, pts)) in errors.iter().enumerate() {
        let c = palette[i % palette.len()];
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
            .map_err(err)?
            .label(*label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
    }
    draw_legend(&mut chart, 14)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Named curves with markers, one colour each, and their legend.
fn draw_named<'a, DB: DrawingBackend + 'a, CT: CoordTranslate<From = (f64, f64)>>(
    chart: &mut ChartContext<'a, DB, CT>,
    curves: &[Named],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let palette = [RGBColor(213, 94, 0), RGBColor(0, 114, 178), RGBColor(0, 158, 115)];
    for (i, (label, pts)) in curves.iter().enumerate() {
        let c = palette[i % palette.len()];
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
            .map_err(err)?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled()))).map_err(err)?;
    }
    draw_legend(chart, 14)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_read_as_decimals() {
        assert_eq!(log_tick(&0.02), "0.02");
        assert_eq!(log_tick(&0.005), "0.005");
        assert_eq!(log_tick(&0.1), "0.1");
        assert_eq!(log_tick(&1.0), "1");
        assert_eq!(log_tick(&3.0), "3");
    }

    #[test]
    fn brightness_groups_merge_shared_definitions() {
        let g = brightness_groups(&AlgorithmId::ALL);
        assert_eq!(g.len(), 4);
        assert_eq!(g[0].1, "ALG-1, ALG-5 (thresholded sum)");
        assert_eq!(g[1].1, "ALG-2, ALG-3, ALG-4 (window sum)");
        let only5 = brightness_groups(&[AlgorithmId::IwcThreshold]);
        assert_eq!(only5, vec![(AlgorithmId::IwcThreshold, "ALG-5 (thresholded sum)".to_string())]);
    }
}
