//! `sextant eval BAG`: the recorded frames through every selected algorithm (detection,
//! centroiding, identification, attitude), without DDS, scored against the recorded truth.
//!
//! Frames are centroided in parallel (batches of frames over the worker threads; results land by
//! frame index, so they do not depend on the thread count); identification then runs frame by
//! frame per algorithm, tracking as the live estimator does. Without truth in the bag, the report
//! compares the algorithms with each other (centroid differences against the first algorithm,
//! solve rates, attitude differences).

use crate::args::EvalArgs;
use crate::plot;
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use sextant_bag::{cdr, read_bag, BagMessage, Flow};
use sextant_core::centroid::AlgorithmId;
use sextant_core::crlb::crlb;
use sextant_core::frame::FrameModel;
use sextant_core::window::WindowModel;
use sextant_msgs::sensor_msgs::{CameraInfo, Image};
use sextant_msgs::sextant::{AttitudeError, CentroidError, SkyTruth, StarObservations};
use sextant_msgs::RosMessage;
use sextant_nodes::centroider::{Centroider, CentroiderConfig};
use sextant_nodes::convert::camera_from_info;
use sextant_nodes::estimator::{Estimator, EstimatorConfig};
use sextant_nodes::evaluator::{attitude_error, centroid_error, matches, EvaluatorConfig};
use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// One frame of one algorithm.
#[derive(Clone, Debug)]
pub struct FrameResult {
    /// The star list.
    pub stars: StarObservations,
    /// Centroiding time, ms.
    pub centroid_ms: f64,
    /// Identification + solve time, ms.
    pub solve_ms: f64,
    /// Star-list score (with truth).
    pub centroid: Option<CentroidError>,
    /// Attitude score (with truth).
    pub attitude: Option<AttitudeError>,
    /// Solved.
    pub valid: bool,
    /// The solution, (x, y, z, w).
    pub q: [f64; 4],
    /// The whole solution.
    pub solution: sextant_msgs::sextant::AttitudeSolution,
}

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

struct Bag {
    images: Vec<Image>,
    truth: HashMap<i64, SkyTruth>,
    camera: Option<CameraInfo>,
    live_centroid: HashMap<(String, i64), CentroidError>,
    live_attitude: HashMap<(String, i64), AttitudeError>,
    image_topic: String,
}

fn load(path: &Path, image_topic: Option<&str>) -> Result<Bag> {
    let mut bag = Bag {
        images: Vec::new(),
        truth: HashMap::new(),
        camera: None,
        live_centroid: HashMap::new(),
        live_attitude: HashMap::new(),
        image_topic: String::new(),
    };
    let (mut undecodable, mut other_images) = (0u64, 0u64);
    let spinner = ProgressBar::new_spinner().with_message(format!("reading {}", path.display()));
    let report = read_bag(path, |m: BagMessage| {
        spinner.tick();
        let is = |t: &str| m.schema_name == t || m.schema_name == t.replace("/msg/", "/");
        if is(&<Image as RosMessage>::ros_name()) {
            let wanted = match image_topic {
                Some(t) => m.topic == t,
                None => bag.image_topic.is_empty() || bag.image_topic == m.topic,
            };
            if !wanted {
                other_images += 1;
                return Flow::Continue;
            }
            match cdr::decode::<Image>(&m.data) {
                Ok(img) => {
                    bag.image_topic = m.topic.clone();
                    bag.images.push(img);
                }
                Err(_) => undecodable += 1,
            }
        } else if is(&<SkyTruth as RosMessage>::ros_name()) {
            match cdr::decode::<SkyTruth>(&m.data) {
                Ok(t) => {
                    bag.truth.insert(t.header.stamp.as_nanos(), t);
                }
                Err(_) => undecodable += 1,
            }
        } else if is(&<CameraInfo as RosMessage>::ros_name()) && bag.camera.is_none() {
            bag.camera = cdr::decode::<CameraInfo>(&m.data).ok();
        } else if is(&<CentroidError as RosMessage>::ros_name()) {
            if let Ok(c) = cdr::decode::<CentroidError>(&m.data) {
                bag.live_centroid.insert((c.algorithm.clone(), c.header.stamp.as_nanos()), c);
            }
        } else if is(&<AttitudeError as RosMessage>::ros_name()) {
            if let Ok(a) = cdr::decode::<AttitudeError>(&m.data) {
                bag.live_attitude.insert((a.algorithm.clone(), a.header.stamp.as_nanos()), a);
            }
        }
        Flow::Continue
    })
    .with_context(|| format!("reading {}", path.display()))?;
    spinner.finish_and_clear();
    if !report.problems.is_empty() {
        eprintln!("warning: {}: {}", path.display(), report.summary());
        for p in &report.problems {
            eprintln!("  {p}");
        }
    }
    if undecodable > 0 {
        eprintln!("warning: {undecodable} messages did not decode and were skipped");
    }
    if other_images > 0 {
        eprintln!("note: {other_images} images on other topics than {} were left out (--image-topic)", bag.image_topic);
    }
    if bag.images.is_empty() {
        bail!(
            "{}: no sensor_msgs/msg/Image frames{}",
            path.display(),
            image_topic.map(|t| format!(" on {t}")).unwrap_or_default()
        );
    }
    bag.images.sort_by_key(|i| i.header.stamp.as_nanos());
    bag.images.dedup_by_key(|i| i.header.stamp.as_nanos());
    Ok(bag)
}

fn run_frames(
    images: &[Image],
    centroiders: &[Centroider],
    threads: usize,
    bar: &ProgressBar,
) -> Vec<Vec<Result<(StarObservations, f64)>>> {
    // out[frame][algorithm]
    let mut out: Vec<Vec<Result<(StarObservations, f64)>>> = (0..images.len()).map(|_| Vec::new()).collect();
    let chunk = images.len().div_ceil(threads.max(1)).max(1);
    std::thread::scope(|s| {
        for (imgs, slots) in images.chunks(chunk).zip(out.chunks_mut(chunk)) {
            s.spawn(move || {
                for (img, slot) in imgs.iter().zip(slots.iter_mut()) {
                    for c in centroiders {
                        let t0 = Instant::now();
                        let r = c.process(img).map(|o| (o, t0.elapsed().as_secs_f64() * 1e3));
                        slot.push(r);
                    }
                    bar.inc(1);
                }
            });
        }
    });
    out
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// `sextant eval`.
pub fn run(a: &EvalArgs) -> Result<()> {
    let algorithms = AlgorithmId::parse_list(&a.algorithms)?;
    let bag = load(&a.bag, a.image_topic.as_deref())?;
    let mut model = FrameModel::default();
    match &bag.camera {
        Some(info) => model.camera = camera_from_info(info, &model.camera).context("the bag's camera_info")?,
        None => {
            let img = &bag.images[0];
            eprintln!(
                "note: no camera_info in the bag: assuming the default camera ({} mm, {} µm pixels) at {}x{}",
                model.camera.focal_length_mm, model.camera.pixel_pitch_um, img.width, img.height
            );
            model.camera.width_px = img.width;
            model.camera.height_px = img.height;
            model.camera.principal_point_px = None;
        }
    }
    let has_truth = !bag.truth.is_empty();
    let catalog = sextant_nodes::CatalogConfig { path: a.catalog.clone(), ..Default::default() }.load()?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let centroiders: Vec<Centroider> = algorithms
        .iter()
        .map(|alg| {
            Centroider::new(&CentroiderConfig {
                algorithm: alg.name().to_string(),
                model,
                use_camera_info: false,
                ..Default::default()
            })
        })
        .collect::<Result<_>>()?;
    let threads = a.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let n = bag.images.len();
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
    let raw = run_frames(&bag.images, &centroiders, threads, &bar);
    bar.finish_and_clear();
    let ecfg = EvaluatorConfig::default();
    let mut results: Vec<Vec<Option<FrameResult>>> = vec![Vec::with_capacity(n); algorithms.len()];
    let mut refused = 0u64;
    for (ai, alg) in algorithms.iter().enumerate() {
        let mut est = Estimator::new(
            EstimatorConfig { camera: model.camera, use_camera_info: false, ..Default::default() },
            catalog.clone(),
        )?;
        for (fi, per_alg) in raw.iter().enumerate() {
            match &per_alg[ai] {
                Ok((stars, centroid_ms)) => {
                    let t0 = Instant::now();
                    let sol = est.process(stars);
                    let solve_ms = t0.elapsed().as_secs_f64() * 1e3;
                    let truth = bag.truth.get(&stars.header.stamp.as_nanos());
                    let centroid = truth.map(|t| centroid_error(t, stars, &ecfg));
                    let attitude = truth.and_then(|t| attitude_error(t, stars, &sol, &ecfg).ok());
                    let q = [
                        sol.inertial_from_sensor.x,
                        sol.inertial_from_sensor.y,
                        sol.inertial_from_sensor.z,
                        sol.inertial_from_sensor.w,
                    ];
                    results[ai].push(Some(FrameResult {
                        stars: stars.clone(),
                        centroid_ms: *centroid_ms,
                        solve_ms,
                        centroid,
                        attitude,
                        valid: sol.valid,
                        q,
                        solution: sol,
                    }));
                }
                Err(e) => {
                    refused += 1;
                    if refused <= 5 {
                        eprintln!("warning: frame {fi} ({}): {e:#}", alg.name());
                    }
                    results[ai].push(None);
                }
            }
        }
    }
    if refused > 5 {
        eprintln!("warning: {refused} frame/algorithm pairs refused in all");
    }
    if let Some(rrd) = &a.rerun {
        log_rerun(rrd, &algorithms, &bag, &model, &catalog, &results)?;
    }
    write_outputs(a, &algorithms, &bag, &model, &results, has_truth)
}

/// The evaluation as a Rerun recording (crates/sextant-rerun documents the entities).
fn log_rerun(
    path: &Path,
    algorithms: &[AlgorithmId],
    bag: &Bag,
    model: &FrameModel,
    catalog: &sextant_core::catalog::Catalog,
    results: &[Vec<Option<FrameResult>>],
) -> Result<()> {
    let rec = sextant_rerun::open("sextant_eval", &sextant_rerun::Sink::Save(path.to_path_buf()))?;
    let names: Vec<&str> = algorithms.iter().map(|a| a.name()).collect();
    sextant_rerun::send_blueprint(&rec, &names)?;
    sextant_rerun::log_sky(&rec, catalog, 5.0)?;
    let half = sextant_rerun::half_fov_rad(&model.camera);
    let bar = ProgressBar::new(bag.images.len() as u64).with_message("rerun");
    for (fi, img) in bag.images.iter().enumerate() {
        let stamp = img.header.stamp;
        sextant_rerun::set_time(&rec, fi as i64, stamp.as_secs_f64());
        let truth = bag.truth.get(&stamp.as_nanos());
        sextant_rerun::log_frame(&rec, img, truth)?;
        if let Some(t) = truth {
            let q = &t.inertial_from_sensor;
            sextant_rerun::log_boresight(&rec, "truth", [q.x, q.y, q.z, q.w], half, [255, 255, 255])?;
        }
        for (ai, alg) in algorithms.iter().enumerate() {
            let Some(r) = &results[ai][fi] else { continue };
            sextant_rerun::log_stars(&rec, &r.stars, Some(&r.solution), truth)?;
            sextant_rerun::log_errors(&rec, &r.stars, &r.solution, r.centroid.as_ref(), r.attitude.as_ref())?;
            if r.valid {
                sextant_rerun::log_boresight(&rec, alg.name(), r.q, half, sextant_rerun::colour(alg.name()))?;
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    sextant_rerun::finish(&rec, path)?;
    eprintln!("rerun: {} (open with `rerun {}`)", path.display(), path.display());
    Ok(())
}

/// The half-magnitude bin of `mag` (keyed by its centre × 100), created on first use.
fn bin_at(bins: &mut BTreeMap<i64, Bin>, mag: f64) -> &mut Bin {
    let centre = (mag * 2.0).floor() / 2.0 + 0.25;
    bins.entry((centre * 100.0) as i64).or_insert_with(|| Bin { mag: centre, ..Default::default() })
}

#[derive(Default)]
struct Summary {
    frames: usize,
    solved: usize,
    wrong: usize,
    xb2: f64,
    roll2: f64,
    nees: f64,
    n_att: usize,
    centroid_rms2: f64,
    n_centroid: usize,
    spurious: u64,
    stars_true: u64,
    stars_matched: u64,
    centroid_ms: Vec<f64>,
    solve_ms: Vec<f64>,
}

fn write_outputs(
    a: &EvalArgs,
    algorithms: &[AlgorithmId],
    bag: &Bag,
    model: &FrameModel,
    results: &[Vec<Option<FrameResult>>],
    has_truth: bool,
) -> Result<()> {
    let ecfg = EvaluatorConfig::default();
    let mut frames_csv = String::from("algorithm,frame,stamp_s,stars,clean,true_stars,matched,spurious,centroid_rms_px,valid,wrong_id,cross_boresight_arcsec,roll_arcsec,nees,centroid_ms,solve_ms\n");
    let mut bins_csv = String::from(
        "algorithm,magnitude,true_stars,matched,completeness,spurious_per_frame,centroid_rms_px,crlb_px,magnitude_error_mean,magnitude_error_std\n",
    );
    let mut summaries = Vec::new();
    let mut curves = Vec::new();
    let mut completeness = Vec::new();
    let wm = WindowModel { size_px: 7, psf: model.psf, sampling: model.sampling, sensor: model.sensor };
    for (ai, alg) in algorithms.iter().enumerate() {
        let mut s = Summary::default();
        let mut bins: BTreeMap<i64, Bin> = BTreeMap::new();
        for (fi, r) in results[ai].iter().enumerate() {
            let Some(r) = r else { continue };
            s.frames += 1;
            s.centroid_ms.push(r.centroid_ms);
            s.solve_ms.push(r.solve_ms);
            s.solved += usize::from(r.valid);
            let clean = r.stars.stars.iter().filter(|x| x.flags == 0).count();
            let (mut tstars, mut matched, mut spurious, mut rms) = (0, 0, 0, f64::NAN);
            if let Some(c) = &r.centroid {
                tstars = c.stars_true;
                matched = c.stars_matched;
                spurious = c.spurious;
                rms = c.rms_error_px;
                s.stars_true += u64::from(c.stars_true);
                s.stars_matched += u64::from(c.stars_matched);
                s.spurious += u64::from(c.spurious);
                if rms.is_finite() {
                    s.centroid_rms2 += rms * rms;
                    s.n_centroid += 1;
                }
            }
            let (mut xb, mut roll, mut nees, mut wrong) = (f64::NAN, f64::NAN, f64::NAN, false);
            if let Some(e) = r.attitude.as_ref().filter(|e| e.valid) {
                xb = e.cross_boresight_arcsec;
                roll = e.roll_arcsec;
                nees = e.nees;
                wrong = e.wrong_identification;
                s.wrong += usize::from(wrong);
                s.xb2 += xb * xb;
                s.roll2 += roll * roll;
                if nees.is_finite() {
                    s.nees += nees;
                }
                s.n_att += 1;
            }
            if let Some(t) = bag.truth.get(&r.stars.header.stamp.as_nanos()) {
                let m = matches(t, &r.stars, ecfg.match_radius_px);
                for star in &t.stars {
                    bin_at(&mut bins, star.magnitude).n_true += 1;
                }
                let mut used = vec![false; r.stars.stars.len()];
                for &(_, si) in &m {
                    used[si] = true;
                }
                for (si, os) in r.stars.stars.iter().enumerate() {
                    if os.flags == 0 && !used[si] && os.magnitude.is_finite() {
                        bin_at(&mut bins, os.magnitude).spurious += 1;
                    }
                }
                for (ti, si) in m {
                    let (ts, os) = (&t.stars[ti], &r.stars.stars[si]);
                    let b = bin_at(&mut bins, ts.magnitude);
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
            let _ = writeln!(
                frames_csv,
                "{},{fi},{:.9},{},{clean},{tstars},{matched},{spurious},{rms:.5},{},{wrong},{xb:.4},{roll:.4},{nees:.4},{:.3},{:.4}",
                alg.name(),
                r.stars.header.stamp.as_secs_f64(),
                r.stars.stars.len(),
                r.valid,
                r.centroid_ms,
                r.solve_ms
            );
        }
        let mut curve = Vec::new();
        let mut comp = Vec::new();
        for b in bins.values() {
            let c = if b.n_true > 0 { b.n_matched as f64 / b.n_true as f64 } else { f64::NAN };
            let rms = if b.n_matched > 0 { (b.sum_err2 / b.n_matched as f64).sqrt() } else { f64::NAN };
            let bound = crlb(&wm, b.mag, 4).map(|c| c.centroid_rms_px).unwrap_or(f64::NAN);
            let (mean, std) = if b.n_mag > 1 {
                let mean = b.sum_dmag / b.n_mag as f64;
                (mean, ((b.sum_dmag2 / b.n_mag as f64) - mean * mean).max(0.0).sqrt())
            } else {
                (f64::NAN, f64::NAN)
            };
            let spf = b.spurious as f64 / s.frames.max(1) as f64;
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
        summaries.push((*alg, s));
    }
    // Bound curve over the magnitudes seen.
    let mags: Vec<f64> = curves.iter().flat_map(|(_, c)| c.iter().map(|p| p.0)).collect();
    let mut bound = Vec::new();
    if let (Some(lo), Some(hi)) = (mags.iter().copied().reduce(f64::min), mags.iter().copied().reduce(f64::max)) {
        let mut m = lo;
        while m <= hi + 1e-9 {
            if let Ok(c) = crlb(&wm, m, 4) {
                bound.push((m, c.centroid_rms_px));
            }
            m += 0.25;
        }
    }
    std::fs::write(a.out.join("frames.csv"), &frames_csv)?;
    let mut report = String::new();
    let _ = writeln!(report, "# Evaluation of `{}`\n", a.bag.display());
    let _ = writeln!(
        report,
        "{} frames from `{}`, {}; catalog `{}`. Command: `sextant eval {} --algorithms {} --out {}`.\n",
        bag.images.len(),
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
    let mut table = String::new();
    if has_truth {
        std::fs::write(a.out.join("by_magnitude.csv"), &bins_csv)?;
        let _ = writeln!(table, "| algorithm | solved | wrong id | cross-boresight RMS | roll RMS | mean NEES | centroid RMS | completeness | spurious / frame | centroid ms (p50/p95) | solve ms (p50/p95) |");
        let _ = writeln!(table, "|---|---|---|---|---|---|---|---|---|---|---|");
        for (alg, s) in &mut summaries {
            let n = s.n_att.max(1) as f64;
            let (c50, c95) = (percentile(&mut s.centroid_ms, 0.5), percentile(&mut s.centroid_ms, 0.95));
            let (s50, s95) = (percentile(&mut s.solve_ms, 0.5), percentile(&mut s.solve_ms, 0.95));
            let _ = writeln!(
                table,
                "| {} | {}/{} | {} | {:.2}″ | {:.2}″ | {:.2} | {:.3} px | {:.1} % | {:.2} | {c50:.2} / {c95:.2} | {s50:.3} / {s95:.3} |",
                alg.name(),
                s.solved,
                s.frames,
                s.wrong,
                (s.xb2 / n).sqrt(),
                (s.roll2 / n).sqrt(),
                s.nees / n,
                (s.centroid_rms2 / s.n_centroid.max(1) as f64).sqrt(),
                100.0 * s.stars_matched as f64 / s.stars_true.max(1) as f64,
                s.spurious as f64 / s.frames.max(1) as f64
            );
        }
        plot::eval_curves(
            &curves,
            &bound,
            "Centroid error vs magnitude (matched true stars)",
            "RMS centroid error [px]",
            true,
            &a.out.join("centroid_error_vs_magnitude.png"),
        )?;
        plot::eval_curves(
            &completeness,
            &[],
            "Detection completeness vs magnitude",
            "fraction detected",
            false,
            &a.out.join("completeness_vs_magnitude.png"),
        )?;
        let att_curves: Vec<(AlgorithmId, Vec<(f64, f64)>)> = algorithms
            .iter()
            .enumerate()
            .map(|(ai, alg)| {
                let pts = results[ai]
                    .iter()
                    .enumerate()
                    .filter_map(|(fi, r)| {
                        r.as_ref()
                            .and_then(|r| r.attitude.as_ref())
                            .filter(|e| e.valid)
                            .map(|e| (fi as f64, e.total_arcsec.max(1e-3)))
                    })
                    .collect();
                (*alg, pts)
            })
            .collect();
        plot::eval_curves(
            &att_curves,
            &[],
            "Attitude error per frame",
            "total attitude error [arcsec]",
            true,
            &a.out.join("attitude_error.png"),
        )?;
        let _ = writeln!(report, "## Summary\n\n{table}");
        let _ = writeln!(
            report,
            "Completeness counts true stars of every magnitude on the image; centroid RMS is over matched stars to V {} (the live evaluator's limit). Times are this machine's wall time per frame.\n",
            ecfg.mag_limit
        );
        let _ = writeln!(report, "![centroid error](centroid_error_vs_magnitude.png)\n\n![completeness](completeness_vs_magnitude.png)\n\n![attitude error](attitude_error.png)\n");
        let _ = writeln!(report, "Per magnitude: `by_magnitude.csv` (with the Cramér–Rao bound of the 7x7 window model); per frame: `frames.csv`.\n");
        // Agreement with a live evaluator recorded in the bag.
        let mut agreement = String::new();
        for (ai, alg) in algorithms.iter().enumerate() {
            let (mut n, mut dc, mut da) = (0, 0.0f64, 0.0f64);
            for r in results[ai].iter().flatten() {
                let key = (alg.name().to_string(), r.stars.header.stamp.as_nanos());
                if let (Some(live), Some(mine)) = (bag.live_centroid.get(&key), &r.centroid) {
                    n += 1;
                    if live.rms_error_px.is_finite() || mine.rms_error_px.is_finite() {
                        dc = dc.max((live.rms_error_px - mine.rms_error_px).abs());
                    }
                    if let (Some(la), Some(ma)) = (bag.live_attitude.get(&key), &r.attitude) {
                        if la.valid != ma.valid {
                            da = f64::INFINITY;
                        } else if la.valid {
                            da = da.max((la.total_arcsec - ma.total_arcsec).abs());
                        }
                    }
                }
            }
            if n > 0 {
                let _ = writeln!(agreement, "| {} | {n} | {dc:.2e} px | {da:.2e}″ |", alg.name());
            }
        }
        if !agreement.is_empty() {
            let _ = writeln!(report, "## Against the live evaluator recorded in the bag\n\n| algorithm | frames | max \\|Δ centroid RMS\\| | max \\|Δ attitude error\\| |\n|---|---|---|---|\n{agreement}");
            table.push_str("\nlive evaluator in the bag vs this evaluation (max differences):\n");
            for line in agreement.lines() {
                table.push_str(line);
                table.push('\n');
            }
        }
    } else {
        let reference = 0;
        let _ = writeln!(table, "| algorithm | solved | stars (clean) / frame | centroid RMS difference to {} | attitude difference to {} (RMS) | centroid ms p50 |", algorithms[reference].name(), algorithms[reference].name());
        let _ = writeln!(table, "|---|---|---|---|---|---|");
        for (ai, (alg, s)) in summaries.iter_mut().enumerate() {
            let (mut d2, mut nd, mut a2, mut na, mut clean) = (0.0, 0u64, 0.0, 0u64, 0usize);
            for (r, r0) in results[ai].iter().zip(&results[reference]) {
                let (Some(r), Some(r0)) = (r, r0) else { continue };
                clean += r.stars.stars.iter().filter(|x| x.flags == 0).count();
                for st in r.stars.stars.iter().filter(|x| x.flags == 0) {
                    let best = r0
                        .stars
                        .stars
                        .iter()
                        .filter(|x| x.flags == 0)
                        .map(|o| (o.u_px - st.u_px).powi(2) + (o.v_px - st.v_px).powi(2))
                        .fold(f64::INFINITY, f64::min);
                    if best < 1.0 {
                        d2 += best;
                        nd += 1;
                    }
                }
                if r.valid && r0.valid {
                    let dot: f64 = r.q.iter().zip(&r0.q).map(|(x, y)| x * y).sum::<f64>().abs().min(1.0);
                    let ang = 2.0 * dot.acos() * 180.0 / std::f64::consts::PI * 3600.0;
                    a2 += ang * ang;
                    na += 1;
                }
            }
            let _ = writeln!(
                table,
                "| {} | {}/{} | {:.1} | {:.3} px | {:.2}″ | {:.2} |",
                alg.name(),
                s.solved,
                s.frames,
                clean as f64 / s.frames.max(1) as f64,
                (d2 / nd.max(1) as f64).sqrt(),
                (a2 / na.max(1) as f64).sqrt(),
                percentile(&mut s.centroid_ms, 0.5)
            );
        }
        let _ = writeln!(report, "## Consistency between algorithms\n\n{table}\nPer frame: `frames.csv`.\n");
    }
    std::fs::write(a.out.join("report.md"), &report)?;
    println!("{table}");
    println!("report: {}", a.out.join("report.md").display());
    Ok(())
}
