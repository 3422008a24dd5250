//! `sextant eval BAG`: the recorded frames through every selected algorithm (detection,
//! centroiding, identification, attitude), without DDS, scored against the recorded truth
//! (`sextant_pipeline::replay` runs the chain; this module reports it).
//!
//! Without truth in the bag, the report compares the algorithms with each other (centroid
//! differences against the first algorithm, solve rates, attitude differences).
//!
//! Reporting in steps: [`statistics`] (one [`Scores`] per algorithm, the magnitude bins, the
//! timings), then the CSV files, the plots and `report.md` from those statistics.

use crate::args::EvalArgs;
use crate::plot;
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::measure::crlb::crlb;
use sextant_core::units::ARCSEC_PER_RAD;
use sextant_core::window::WindowModel;
use sextant_pipeline::convert::attitude_from_msg;
use sextant_pipeline::evaluator::{clean_points, error_axes_arcsec, matches, pair_nearest, EvaluatorConfig, Scores};
use sextant_pipeline::replay::{self, FrameResult, Recording};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Per magnitude bin.
#[derive(Clone, Debug, Default)]
pub struct Bin {
    /// Bin centre, V.
    pub mag: f64,
    /// True stars.
    pub n_true: u64,
    /// Matched.
    pub n_matched: u64,
    /// Σ squared centroid error, px².
    pub sum_err2: f64,
    /// Σ magnitude error.
    pub sum_dmag: f64,
    /// Σ squared magnitude error.
    pub sum_dmag2: f64,
    /// Matched with a finite magnitude.
    pub n_mag: u64,
    /// Clean detections matching no true star, binned by their measured magnitude.
    pub spurious: u64,
}

use sextant_report::stats::at_rounded_index as percentile;
use sextant_report::Table;

/// `sextant eval`.
pub fn run(a: &EvalArgs) -> Result<()> {
    crate::no_rerun_in_this_build(a.rerun.as_deref())?;
    #[cfg(feature = "rerun")]
    let images = sextant_rerun::FrameImages {
        raw_every: a.rerun_raw_every,
        stretched: a.rerun_stretched.parse().context("--rerun-stretched")?,
    };
    let algorithms = AlgorithmId::parse_list(&a.algorithms)?;
    let spinner = ProgressBar::new_spinner().with_message(format!("reading {}", a.bag.display()));
    let bag = Recording::load(&a.bag, a.image_topic.as_deref(), &|| spinner.tick())?;
    spinner.finish_and_clear();
    if !bag.read.problems.is_empty() {
        eprintln!("warning: {}: {}", a.bag.display(), bag.read.summary());
        for p in &bag.read.problems {
            eprintln!("  {p}");
        }
    }
    if bag.undecodable > 0 {
        eprintln!("warning: {} messages did not decode and were skipped", bag.undecodable);
    }
    if bag.other_images > 0 {
        eprintln!(
            "note: {} images on other topics than {} were left out (--image-topic)",
            bag.other_images, bag.image_topic
        );
    }
    let (instrument, note) = bag.instrument()?;
    if let Some(note) = note {
        eprintln!("note: {note}");
    }
    let has_truth = bag.has_truth();
    let catalog = sextant_pipeline::CatalogConfig { path: a.catalog.clone(), ..Default::default() }.load()?;
    let environment = match &a.environment {
        Some(path) => load_environment(path)?,
        None => sextant_pipeline::environment::EnvironmentConfig::default(),
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let threads = a.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let n = bag.frames.len();
    eprintln!(
        "{}: {n} frames on {}{}, {} algorithm(s), {threads} thread(s)",
        a.bag.display(),
        bag.image_topic,
        if has_truth { ", with truth" } else { ", no truth (algorithms compared with each other)" },
        algorithms.len()
    );
    let bar = ProgressBar::new(n as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} frames ({per_sec}, {eta} left)")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    #[cfg(feature = "rerun")]
    let mut rerun = match &a.rerun {
        Some(rrd) => Some(RerunLog::open(rrd, &algorithms, &instrument, &catalog, images)?),
        None => None,
    };
    let mut acc = Accumulator::new(&algorithms, &a.out)?;
    let replay =
        replay::run(&bag, &algorithms, &instrument, &catalog, &environment, threads, &|| bar.inc(1), &mut |f| {
            #[cfg(feature = "rerun")]
            if let Some(r) = rerun.as_mut() {
                r.frame(&f)?;
            }
            acc.add(&bag, &f)
        })?;
    bar.finish_and_clear();
    for (fi, alg, reason) in &replay.first_refusals {
        eprintln!("warning: frame {fi} ({}): {reason}", alg.name());
    }
    if replay.refused > replay.first_refusals.len() as u64 {
        eprintln!("warning: {} frame/algorithm pairs refused in all", replay.refused);
    }
    // Nothing scored is a failure, not a report of 0/0 (an image encoding the chain cannot read,
    // frames of another size than the camera's).
    if replay.refused >= (n * algorithms.len()) as u64 {
        let first = replay
            .first_refusals
            .first()
            .map(|(fi, alg, reason)| format!("frame {fi} ({}): {reason}", alg.name()))
            .unwrap_or_default();
        bail!(
            "{}: every one of the {n} frames was refused, nothing to score; the first refusal: {first}",
            a.bag.display()
        );
    }
    #[cfg(feature = "rerun")]
    if let (Some(r), Some(rrd)) = (rerun, &a.rerun) {
        r.finish(rrd)?;
    }
    let wm = instrument.window_model(7);
    write_outputs(a, &algorithms, &bag, &wm, acc, has_truth)
}

/// `--environment FILE.toml`: an `[environment]` table or its fields at the top level. Errors
/// name the file; the environment is built once here so a bad orbit or ephemeris fails early.
fn load_environment(path: &std::path::Path) -> Result<sextant_pipeline::environment::EnvironmentConfig> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading --environment {}", path.display()))?;
    let mut table: toml::Table = toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let inner = match table.remove("environment") {
        Some(toml::Value::Table(t)) => t,
        Some(_) => anyhow::bail!("{}: `environment` is not a table", path.display()),
        None => table,
    };
    let cfg: sextant_pipeline::environment::EnvironmentConfig =
        inner.try_into().with_context(|| format!("{}: the [environment] table", path.display()))?;
    cfg.build().with_context(|| format!("--environment {}", path.display()))?;
    Ok(cfg)
}

/// Per algorithm, what it answered inside and outside the blind intervals.
#[derive(Clone, Copy, Debug, Default)]
struct BlindCounts {
    inside_valid: u32,
    outside: u32,
    outside_solved: u32,
    wrong: u32,
    sq: f64,
}

/// The blind intervals of the recording and what each algorithm answered inside and outside
/// them: a report section and the printed lines.
fn blind_report(algorithms: &[AlgorithmId], bag: &Recording, counts: &[BlindCounts]) -> Option<String> {
    if !bag.truth.values().any(|t| t.environment) {
        return None;
    }
    let intervals = bag.blind_intervals();
    let mut out = String::new();
    let blind_frames: usize = intervals.iter().map(|b| b.frames).sum();
    let _ = writeln!(
        out,
        "blind intervals (the boresight inside an exclusion cone, from the truth): {} intervals, {blind_frames} of {} frames",
        intervals.len(),
        bag.truth.len()
    );
    for b in &intervals {
        let _ = writeln!(out, "  {:.1}-{:.1} s: {} frames, {}", b.from_s, b.to_s, b.frames, b.bodies.join(", "));
    }
    for (alg, c) in algorithms.iter().zip(counts) {
        let rms = if c.outside_solved > 0 { (c.sq / f64::from(c.outside_solved)).sqrt() } else { f64::NAN };
        let _ = writeln!(
            out,
            "{}: inside the blind intervals {} attitudes answered; outside, {} of {} frames solved \
             ({} with a wrong id), cross-boresight RMS {rms:.2}\"",
            alg.name(),
            c.inside_valid,
            c.outside_solved,
            c.outside,
            c.wrong
        );
    }
    Some(out)
}

/// The evaluation as a Rerun recording, frame by frame (crates/sextant-rerun documents the
/// entities).
#[cfg(feature = "rerun")]
struct RerunLog {
    rec: sextant_rerun::RecordingStream,
    algorithms: Vec<AlgorithmId>,
    half: [f64; 2],
    images: sextant_rerun::FrameImages,
}

#[cfg(feature = "rerun")]
impl RerunLog {
    fn open(
        path: &std::path::Path,
        algorithms: &[AlgorithmId],
        model: &sextant_core::instrument::InstrumentModel,
        catalog: &sextant_core::catalog::Catalog,
        images: sextant_rerun::FrameImages,
    ) -> Result<RerunLog> {
        let rec = sextant_rerun::open("sextant_eval", &sextant_rerun::Sink::Save(path.to_path_buf()))?;
        let names: Vec<&str> = algorithms.iter().map(|a| a.name()).collect();
        sextant_rerun::send_blueprint(&rec, &names)?;
        sextant_rerun::log_sky(&rec, catalog, 5.0)?;
        let half = sextant_rerun::half_fov_rad(&model.camera);
        Ok(RerunLog { rec, algorithms: algorithms.to_vec(), half, images })
    }

    fn frame(&mut self, f: &replay::ReplayedFrame) -> Result<()> {
        let rec = &self.rec;
        let fi = f.index;
        let stamp = f.image.header.stamp;
        sextant_rerun::set_time(rec, fi as i64, stamp.as_secs_f64());
        let truth = f.truth.as_ref();
        sextant_rerun::log_frame(rec, &f.image, truth, fi as u64, self.images)?;
        if let Some(t) = truth {
            let q = &t.inertial_from_sensor;
            sextant_rerun::log_boresight(rec, "truth", [q.x, q.y, q.z, q.w], self.half, [255, 255, 255])?;
        }
        for (alg, r) in self.algorithms.iter().zip(&f.results) {
            let Some(r) = r else { continue };
            sextant_rerun::log_stars(rec, &r.stars, Some(&r.solution), truth)?;
            sextant_rerun::log_errors(rec, &r.stars, &r.solution, r.centroid.as_ref(), r.attitude.as_ref())?;
            if r.valid() {
                let q = &r.solution.inertial_from_sensor;
                sextant_rerun::log_boresight(
                    rec,
                    alg.name(),
                    [q.x, q.y, q.z, q.w],
                    self.half,
                    sextant_rerun::colour(alg.name()),
                )?;
            }
        }
        Ok(())
    }

    fn finish(self, path: &std::path::Path) -> Result<()> {
        sextant_rerun::finish(&self.rec, path)?;
        eprintln!("rerun: {} (open with `rerun {}`)", path.display(), path.display());
        Ok(())
    }
}

/// The half-magnitude bin of `mag` (keyed by its centre × 100), created on first use.
fn bin_at(bins: &mut BTreeMap<i64, Bin>, mag: f64) -> &mut Bin {
    let centre = (mag * 2.0).floor() / 2.0 + 0.25;
    bins.entry((centre * 100.0) as i64).or_insert_with(|| Bin { mag: centre, ..Default::default() })
}

/// What the report says of one algorithm.
#[derive(Default)]
struct AlgorithmStats {
    /// Solve, attitude and star-list scores (the live evaluator's aggregate).
    scores: Scores,
    /// Half-magnitude bins of the matched true stars.
    bins: BTreeMap<i64, Bin>,
    /// Per-frame centroiding time, ms.
    centroid_ms: Vec<f64>,
    /// Per-frame identification + solve time, ms.
    solve_ms: Vec<f64>,
}

/// Per algorithm, the sums of its agreement with the live evaluator recorded in the bag.
#[derive(Clone, Copy, Debug, Default)]
struct LiveAgreement {
    n: u64,
    dc: f64,
    da: f64,
}

/// Per algorithm, the sums of its consistency with the first algorithm (bags without truth).
#[derive(Clone, Copy, Debug, Default)]
struct Consistency {
    d2: f64,
    nd: u64,
    a2: f64,
    na: u64,
    clean: usize,
}

/// Everything the report needs, accumulated frame by frame as the replay streams them; the
/// per-frame CSV rows go to one file per algorithm under the output directory (joined into
/// `frames.csv` at the end), so memory is a few numbers per frame.
struct Accumulator {
    stats: Vec<AlgorithmStats>,
    rows: Vec<std::io::BufWriter<std::fs::File>>,
    row_paths: Vec<std::path::PathBuf>,
    live: Vec<LiveAgreement>,
    consistency: Vec<Consistency>,
    blind: Vec<BlindCounts>,
    /// Per algorithm, (frame, NEES) of its valid attitudes.
    nees: Vec<Vec<(f64, f64)>>,
    /// Per algorithm, (frame, total attitude error) of its valid attitudes.
    attitude: Vec<Vec<(f64, f64)>>,
    frames: usize,
    algorithms: Vec<AlgorithmId>,
    ecfg: EvaluatorConfig,
}

impl Accumulator {
    fn new(algorithms: &[AlgorithmId], out: &std::path::Path) -> Result<Accumulator> {
        let k = algorithms.len();
        let mut rows = Vec::with_capacity(k);
        let mut row_paths = Vec::with_capacity(k);
        for alg in algorithms {
            let path = out.join(format!(".frames-{}.csv.partial", alg.name()));
            let f = std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
            rows.push(std::io::BufWriter::new(f));
            row_paths.push(path);
        }
        Ok(Accumulator {
            stats: (0..k).map(|_| AlgorithmStats::default()).collect(),
            rows,
            row_paths,
            live: vec![LiveAgreement::default(); k],
            consistency: vec![Consistency::default(); k],
            blind: vec![BlindCounts::default(); k],
            nees: vec![Vec::new(); k],
            attitude: vec![Vec::new(); k],
            frames: 0,
            algorithms: algorithms.to_vec(),
            ecfg: EvaluatorConfig::default(),
        })
    }

    /// One replayed frame.
    fn add(&mut self, bag: &Recording, f: &replay::ReplayedFrame) -> Result<()> {
        use std::io::Write as _;
        let fi = f.index;
        self.frames = self.frames.max(fi + 1);
        let truth = f.truth.as_ref();
        let reference = f.results.first().and_then(Option::as_ref);
        for (ai, r) in f.results.iter().enumerate() {
            let Some(r) = r else { continue };
            let alg = self.algorithms[ai];
            // Statistics.
            let st = &mut self.stats[ai];
            st.centroid_ms.push(r.centroid_ms);
            st.solve_ms.push(r.solve_ms);
            st.scores.add_frame(r.valid());
            if let Some(c) = &r.centroid {
                st.scores.add_centroid(c);
            }
            if let Some(e) = &r.attitude {
                st.scores.add_attitude(e);
            }
            if let Some(t) = truth {
                add_to_bins(&mut st.bins, t, r, &self.ecfg);
                if let Ok(Some(axes)) = error_axes_arcsec(t, &r.solution) {
                    st.scores.add_error_axes(r.stars.header.stamp.as_secs_f64(), axes);
                }
            }
            // frames.csv.
            let line = frame_row(alg, fi, r);
            self.rows[ai]
                .write_all(line.as_bytes())
                .with_context(|| format!("writing {}", self.row_paths[ai].display()))?;
            // Live agreement.
            let key = (alg.name().to_string(), r.stars.header.stamp.as_nanos());
            if let (Some(live), Some(mine)) = (bag.live_centroid.get(&key), &r.centroid) {
                let la = &mut self.live[ai];
                la.n += 1;
                if live.rms_error_px.is_finite() || mine.rms_error_px.is_finite() {
                    la.dc = la.dc.max((live.rms_error_px - mine.rms_error_px).abs());
                }
                if let (Some(l), Some(m)) = (bag.live_attitude.get(&key), &r.attitude) {
                    if l.valid != m.valid {
                        la.da = f64::INFINITY;
                    } else if l.valid {
                        la.da = la.da.max((l.total_arcsec - m.total_arcsec).abs());
                    }
                }
            }
            // Consistency with the first algorithm.
            if let Some(r0) = reference {
                let c = &mut self.consistency[ai];
                c.clean += r.stars.stars.iter().filter(|x| x.flags == 0).count();
                for (si, s0i) in pair_nearest(&clean_points(&r.stars), &clean_points(&r0.stars), 1.0) {
                    let (s, s0) = (&r.stars.stars[si], &r0.stars.stars[s0i]);
                    c.d2 += (s.u_px - s0.u_px).powi(2) + (s.v_px - s0.v_px).powi(2);
                    c.nd += 1;
                }
                if r.valid() && r0.valid() {
                    if let (Ok(q), Ok(q0)) = (
                        attitude_from_msg(&r.solution.inertial_from_sensor),
                        attitude_from_msg(&r0.solution.inertial_from_sensor),
                    ) {
                        let ang = q.angle_to(&q0) * ARCSEC_PER_RAD;
                        c.a2 += ang * ang;
                        c.na += 1;
                    }
                }
            }
            // Blind intervals.
            if let Some(t) = bag.truth.get(&r.stars.header.stamp.as_nanos()) {
                let b = &mut self.blind[ai];
                if !t.excluded_by.is_empty() {
                    b.inside_valid += u32::from(r.valid());
                } else {
                    b.outside += 1;
                    if let Some(e) = r.attitude.as_ref().filter(|e| e.valid) {
                        b.outside_solved += 1;
                        b.wrong += u32::from(e.wrong_identification);
                        b.sq += e.cross_boresight_arcsec * e.cross_boresight_arcsec;
                    }
                }
            }
            // Curves.
            if let Some(e) = r.attitude.as_ref().filter(|e| e.valid) {
                if e.nees.is_finite() {
                    self.nees[ai].push((fi as f64, e.nees));
                }
                self.attitude[ai].push((fi as f64, e.total_arcsec.max(1e-3)));
            }
        }
        Ok(())
    }

    /// `frames.csv`: the header and every algorithm's rows, in algorithm order.
    fn write_frames_csv(&mut self, path: &std::path::Path) -> Result<()> {
        use std::io::Write as _;
        let mut out = std::io::BufWriter::new(
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
        );
        out.write_all(FRAMES_CSV_HEADER.as_bytes())?;
        for (w, p) in self.rows.iter_mut().zip(&self.row_paths) {
            w.flush().with_context(|| format!("writing {}", p.display()))?;
            let mut f = std::fs::File::open(p).with_context(|| format!("reading {}", p.display()))?;
            std::io::copy(&mut f, &mut out).with_context(|| format!("copying {}", p.display()))?;
        }
        out.flush().with_context(|| format!("writing {}", path.display()))?;
        for p in &self.row_paths {
            let _ = std::fs::remove_file(p);
        }
        Ok(())
    }
}

/// Bin one frame's true stars, matches and spurious detections by magnitude.
fn add_to_bins(
    bins: &mut BTreeMap<i64, Bin>,
    t: &sextant_msgs::sextant::SkyTruth,
    r: &FrameResult,
    ecfg: &EvaluatorConfig,
) {
    let m = matches(t, &r.stars, ecfg.match_radius_px);
    for star in &t.stars {
        bin_at(bins, star.magnitude).n_true += 1;
    }
    let mut used = vec![false; r.stars.stars.len()];
    for &(_, si) in &m {
        used[si] = true;
    }
    for (si, os) in r.stars.stars.iter().enumerate() {
        if os.flags == 0 && !used[si] && os.magnitude.is_finite() {
            bin_at(bins, os.magnitude).spurious += 1;
        }
    }
    for (ti, si) in m {
        let (ts, os) = (&t.stars[ti], &r.stars.stars[si]);
        let b = bin_at(bins, ts.magnitude);
        b.n_matched += 1;
        b.sum_err2 += (os.u_px - ts.u_px).powi(2) + (os.v_px - ts.v_px).powi(2);
        if os.magnitude.is_finite() {
            let d = os.magnitude - ts.magnitude;
            b.sum_dmag += d;
            b.sum_dmag2 += d * d;
            b.n_mag += 1;
        }
    }
}

/// `frames.csv`'s header.
const FRAMES_CSV_HEADER: &str = "algorithm,frame,stamp_s,stars,clean,true_stars,matched,spurious,centroid_rms_px,valid,wrong_id,cross_boresight_arcsec,roll_arcsec,nees,centroid_ms,solve_ms\n";

/// One row of `frames.csv`: a frame of an algorithm.
fn frame_row(alg: AlgorithmId, fi: usize, r: &FrameResult) -> String {
    let clean = r.stars.stars.iter().filter(|x| x.flags == 0).count();
    let (mut tstars, mut matched, mut spurious, mut rms) = (0, 0, 0, f64::NAN);
    if let Some(c) = &r.centroid {
        (tstars, matched, spurious, rms) = (c.stars_true, c.stars_matched, c.spurious, c.rms_error_px);
    }
    let (mut xb, mut roll, mut nees, mut wrong) = (f64::NAN, f64::NAN, f64::NAN, false);
    if let Some(e) = r.attitude.as_ref().filter(|e| e.valid) {
        (xb, roll, nees, wrong) = (e.cross_boresight_arcsec, e.roll_arcsec, e.nees, e.wrong_identification);
    }
    format!(
        "{},{fi},{:.9},{},{clean},{tstars},{matched},{spurious},{rms:.5},{},{wrong},{xb:.4},{roll:.4},{nees:.4},{:.3},{:.4}\n",
        alg.name(),
        r.stars.header.stamp.as_secs_f64(),
        r.stars.stars.len(),
        r.valid(),
        r.centroid_ms,
        r.solve_ms
    )
}

/// An algorithm's plotted curve: `(x, y)` points.
type Curve = (AlgorithmId, Vec<(f64, f64)>);

/// `by_magnitude.csv`, the error curves and the completeness curves of every algorithm.
fn magnitude_bins(
    algorithms: &[AlgorithmId],
    stats: &[AlgorithmStats],
    wm: &WindowModel,
) -> (String, Vec<Curve>, Vec<Curve>) {
    let mut bins_csv = String::from(
        "algorithm,magnitude,true_stars,matched,completeness,spurious_per_frame,centroid_rms_px,crlb_px,magnitude_error_mean,magnitude_error_std\n",
    );
    let mut curves = Vec::new();
    let mut completeness = Vec::new();
    for (alg, st) in algorithms.iter().zip(stats) {
        let mut curve = Vec::new();
        let mut comp = Vec::new();
        for b in st.bins.values() {
            let c = if b.n_true > 0 { b.n_matched as f64 / b.n_true as f64 } else { f64::NAN };
            let rms = if b.n_matched > 0 { (b.sum_err2 / b.n_matched as f64).sqrt() } else { f64::NAN };
            let bound = crlb(wm, b.mag, 4).map(|c| c.centroid_rms_px).unwrap_or(f64::NAN);
            let (mean, std) = if b.n_mag > 1 {
                let mean = b.sum_dmag / b.n_mag as f64;
                (mean, ((b.sum_dmag2 / b.n_mag as f64) - mean * mean).max(0.0).sqrt())
            } else {
                (f64::NAN, f64::NAN)
            };
            let spf = b.spurious as f64 / st.scores.frames.max(1) as f64;
            let _ = writeln!(
                bins_csv,
                "{},{:.2},{},{},{c:.4},{spf:.4},{rms:.5},{bound:.5},{mean:.4},{std:.4}",
                alg.name(),
                b.mag,
                b.n_true,
                b.n_matched
            );
            if rms.is_finite() && b.n_matched >= 3 {
                curve.push((b.mag, rms));
            }
            if c.is_finite() {
                comp.push((b.mag, c));
            }
        }
        curves.push((*alg, curve));
        completeness.push((*alg, comp));
    }
    (bins_csv, curves, completeness)
}

/// The Cramér–Rao bound over the magnitudes the curves cover, every 0.25.
fn bound_curve(curves: &[Curve], wm: &WindowModel) -> Vec<(f64, f64)> {
    let mags: Vec<f64> = curves.iter().flat_map(|(_, c)| c.iter().map(|p| p.0)).collect();
    let mut bound = Vec::new();
    if let (Some(lo), Some(hi)) = (mags.iter().copied().reduce(f64::min), mags.iter().copied().reduce(f64::max)) {
        let mut m = lo;
        while m <= hi + 1e-9 {
            if let Ok(c) = crlb(wm, m, 4) {
                bound.push((m, c.centroid_rms_px));
            }
            m += 0.25;
        }
    }
    bound
}

/// The summary table against the truth.
fn truth_table(algorithms: &[AlgorithmId], stats: &mut [AlgorithmStats]) -> String {
    let mut table = Table::new([
        "algorithm",
        "solved",
        "wrong id",
        "cross-boresight RMS",
        "roll RMS",
        "mean NEES",
        "centroid RMS",
        "completeness",
        "spurious / frame",
        "centroid ms (p50/p95)",
        "solve ms (p50/p95)",
    ]);
    for (alg, st) in algorithms.iter().zip(stats.iter_mut()) {
        let (c50, c95) = (percentile(&mut st.centroid_ms, 0.5), percentile(&mut st.centroid_ms, 0.95));
        let (s50, s95) = (percentile(&mut st.solve_ms, 0.5), percentile(&mut st.solve_ms, 0.95));
        let s = &st.scores;
        table.row([
            alg.name().to_string(),
            format!("{}/{}", s.solved, s.frames),
            s.wrong.to_string(),
            format!("{:.2}″", s.cross_boresight_rms_arcsec()),
            format!("{:.2}″", s.roll_rms_arcsec()),
            format!("{:.2}", s.mean_nees()),
            format!("{:.3} px", s.centroid_rms_px()),
            format!("{:.1} %", 100.0 * s.completeness()),
            format!("{:.2}", s.spurious_per_frame()),
            format!("{c50:.2} / {c95:.2}"),
            format!("{s50:.3} / {s95:.3}"),
        ]);
    }
    table.markdown()
}

/// The agreement between this evaluation and the live evaluator recorded in the bag (the
/// algorithms it recorded).
fn live_agreement(algorithms: &[AlgorithmId], live: &[LiveAgreement]) -> Table {
    let mut agreement = Table::new(["algorithm", "frames", "max \\|Δ centroid RMS\\|", "max \\|Δ attitude error\\|"]);
    for (alg, l) in algorithms.iter().zip(live) {
        if l.n > 0 {
            agreement.row([
                alg.name().to_string(),
                l.n.to_string(),
                format!("{:.2e} px", l.dc),
                format!("{:.2e}″", l.da),
            ]);
        }
    }
    agreement
}

/// The table comparing the algorithms with the first one (bags without truth): clean
/// detections paired one to one within 1 px ([`pair_nearest`]), attitudes by their angle.
fn consistency_table(algorithms: &[AlgorithmId], stats: &mut [AlgorithmStats], sums: &[Consistency]) -> String {
    let reference = algorithms[0].name();
    let mut table = Table::new([
        "algorithm".to_string(),
        "solved".to_string(),
        "stars (clean) / frame".to_string(),
        format!("centroid RMS difference to {reference}"),
        format!("attitude difference to {reference} (RMS)"),
        "centroid ms p50".to_string(),
    ]);
    for ((alg, st), c) in algorithms.iter().zip(stats.iter_mut()).zip(sums) {
        let s = &st.scores;
        table.row([
            alg.name().to_string(),
            format!("{}/{}", s.solved, s.frames),
            format!("{:.1}", c.clean as f64 / s.frames.max(1) as f64),
            format!("{:.3} px", (c.d2 / c.nd.max(1) as f64).sqrt()),
            format!("{:.2}″", (c.a2 / c.na.max(1) as f64).sqrt()),
            format!("{:.2}", percentile(&mut st.centroid_ms, 0.5)),
        ]);
    }
    table.markdown()
}

/// Per algorithm, the ECSS error terms of its valid attitudes.
fn error_terms_table(algorithms: &[AlgorithmId], stats: &[AlgorithmStats]) -> String {
    let mut table = Table::new([
        "algorithm",
        "frames",
        "bias x / y / roll",
        "low-frequency x / y / roll",
        "temporal noise (NEA) x / y / roll",
        "RMS x / y / roll",
    ]);
    let three = |v: [f64; 3]| format!("{:.2} / {:.2} / {:.2}", v[0], v[1], v[2]);
    for (alg, st) in algorithms.iter().zip(stats) {
        let t = st.scores.error_terms();
        table.row([
            alg.name().to_string(),
            t.frames.to_string(),
            three(t.bias),
            three(t.low_frequency),
            three(t.nea),
            three(t.rms),
        ]);
    }
    table.markdown()
}

/// Per algorithm, the running mean of its attitude NEES over 25 valid frames, by frame index.
fn nees_curves(algorithms: &[AlgorithmId], per_alg: &[Vec<(f64, f64)>]) -> Vec<Curve> {
    const WINDOW: usize = 25;
    algorithms
        .iter()
        .zip(per_alg)
        .map(|(alg, pts)| {
            let running = (WINDOW.min(pts.len().max(1))..=pts.len())
                .map(|end| {
                    let w = &pts[end.saturating_sub(WINDOW)..end];
                    (w[w.len() - 1].0, (w.iter().map(|p| p.1).sum::<f64>() / w.len() as f64).max(1e-3))
                })
                .collect();
            (*alg, running)
        })
        .collect()
}

/// Write `frames.csv`, `by_magnitude.csv`, the plots and `report.md`; print the summary table.
fn write_outputs(
    a: &EvalArgs,
    algorithms: &[AlgorithmId],
    bag: &Recording,
    wm: &WindowModel,
    mut acc: Accumulator,
    has_truth: bool,
) -> Result<()> {
    acc.write_frames_csv(&a.out.join("frames.csv"))?;
    let mut stats = std::mem::take(&mut acc.stats);
    let mut report = String::new();
    let _ = writeln!(report, "# Evaluation of `{}`\n", a.bag.display());
    let _ = writeln!(
        report,
        "{} frames from `{}`, {}; catalog `{}`. Command: `sextant eval {} --algorithms {} --out {}`.\n",
        bag.frames.len(),
        bag.image_topic,
        if has_truth {
            "scored against the recorded truth"
        } else {
            "no truth in the bag: algorithms compared with each other"
        },
        a.catalog.display(),
        a.bag.display(),
        a.algorithms,
        a.out.display()
    );
    let mut table;
    if has_truth {
        let ecfg = EvaluatorConfig::default();
        let (bins_csv, curves, completeness) = magnitude_bins(algorithms, &stats, wm);
        let bound = bound_curve(&curves, wm);
        std::fs::write(a.out.join("by_magnitude.csv"), &bins_csv)?;
        table = truth_table(algorithms, &mut stats);
        plot::eval_curves(
            &curves,
            &bound,
            "Cramér–Rao bound (7x7 window)",
            "Centroid error vs magnitude (matched true stars)",
            "RMS centroid error [px]",
            true,
            &a.out.join("centroid_error_vs_magnitude.png"),
        )?;
        plot::eval_curves(
            &completeness,
            &[],
            "",
            "Detection completeness vs magnitude",
            "fraction detected",
            false,
            &a.out.join("completeness_vs_magnitude.png"),
        )?;
        plot::eval_curves(
            &algorithms.iter().copied().zip(std::mem::take(&mut acc.attitude)).collect::<Vec<Curve>>(),
            &[],
            "",
            "Attitude error per frame",
            "total attitude error [arcsec]",
            true,
            &a.out.join("attitude_error.png"),
        )?;
        let nees = nees_curves(algorithms, &acc.nees);
        let frames = acc.frames as f64;
        plot::eval_curves(
            &nees,
            &[(0.0, 3.0), (frames.max(1.0) - 1.0, 3.0)],
            "3: an honest covariance",
            "Attitude NEES per frame (running mean over 25 frames)",
            "NEES (3 degrees of freedom)",
            true,
            &a.out.join("nees.png"),
        )?;
        let _ = writeln!(report, "## Summary\n\n{table}");
        let _ = writeln!(
            report,
            "Completeness counts true stars of every magnitude on the image; centroid RMS is over matched stars to V {} (the live evaluator's limit). Times are this machine's wall time per frame.\n",
            ecfg.mag_limit
        );
        let _ = writeln!(report, "![centroid error](centroid_error_vs_magnitude.png)\n\n![completeness](completeness_vs_magnitude.png)\n\n![attitude error](attitude_error.png)\n");
        let terms = error_terms_table(algorithms, &stats);
        let _ = writeln!(
            report,
            "## Error terms (ECSS-E-ST-60-20C)\n\nPer sensor axis (x, y cross-boresight; roll about the boresight), arcsec: bias (mean), low-frequency (the slowly varying part: spatial errors of the stars in view), temporal noise (the noise-equivalent angle, from frame-to-frame differences); definitions in `sextant_pipeline::evaluator::ErrorTerms`.\n\n{terms}\n![NEES](nees.png)\n"
        );
        table.push_str("\nerror terms (ECSS-E-ST-60-20C), arcsec:\n");
        table.push_str(&terms);
        let _ = writeln!(report, "Per magnitude: `by_magnitude.csv` (with the Cramér–Rao bound of the 7x7 window model); per frame: `frames.csv`.\n");
        let agreement = live_agreement(algorithms, &acc.live);
        if !agreement.is_empty() {
            let _ = writeln!(report, "## Against the live evaluator recorded in the bag\n\n{agreement}");
            table.push_str("\nlive evaluator in the bag vs this evaluation (max differences):\n");
            table.push_str(&agreement.rows_markdown());
        }
    } else {
        table = consistency_table(algorithms, &mut stats, &acc.consistency);
        let _ = writeln!(report, "## Consistency between algorithms\n\n{table}\nPer frame: `frames.csv`.\n");
    }
    if let Some(blind) = blind_report(algorithms, bag, &acc.blind) {
        let _ = writeln!(report, "## Blind intervals\n\n```\n{blind}```\n");
        table.push('\n');
        table.push_str(&blind);
    }
    std::fs::write(a.out.join("report.md"), &report)?;
    println!("{table}");
    println!("report: {}", a.out.join("report.md").display());
    if let Some(mb) = peak_resident_mb() {
        // What the streaming replay promises to keep flat whatever the bag's length
        // (docs/bags.md); printed so it can be checked.
        eprintln!("peak resident memory: {mb:.0} MB");
    }
    Ok(())
}

/// This process's peak resident set size, MB (Linux: `VmHWM` of /proc/self/status).
fn peak_resident_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}
