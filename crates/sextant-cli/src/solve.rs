//! `sextant solve`: identify stars and solve the attitude of a frame or star list, or benchmark
//! the nodes' frame chain (`sextant_pipeline::chain`) over seeded attitudes.

use crate::args::SolveArgs;
use crate::render::{load_catalog, load_model};
use anyhow::{bail, Context, Result};
use sextant_core::attitude::Attitude;
use sextant_core::catalog::Catalog;
use sextant_core::image::Frame;
use sextant_core::measure::centroid::AlgorithmId;
use sextant_core::measure::detect::DetectionConfig;
use sextant_core::measure::identify::{lost_in_space, propagate, Database, Identification, IdentifyConfig, Observed};
use sextant_core::rng::stream;
use sextant_core::sim::frame::{FixedPattern, FrameModel};
use sextant_core::sim::sky::stars_in_view;
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::geometry_msgs::Vector3 as MsgVector3;
use sextant_msgs::sextant::StarObservation;
use sextant_pipeline::chain::{perfect_gyro, Chain};
use sextant_pipeline::estimator::EstimatorConfig;
use sextant_pipeline::image_solve::{solve_field, CameraKnowledge, DatabaseCache};
use sextant_pipeline::imageio::read_image;
use sextant_pipeline::score::{self, FrameScore, Outcome};
use sextant_report::stats::{mean, rms_of_squares};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use sextant_core::units::ARCSEC_PER_RAD;

fn database(a: &SolveArgs, catalog: &Catalog, model: &FrameModel) -> Result<Database> {
    let cam = &model.camera;
    let cfg = IdentifyConfig::for_camera(cam.half_diagonal_fov_rad(), cam.focal_length_px());
    if let Some(path) = &a.database {
        if path.exists() {
            let t0 = Instant::now();
            let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
            let db = Database::from_bytes(&bytes).with_context(|| format!("loading {}", path.display()))?;
            eprintln!(
                "database {}: {} patterns, loaded in {:.1} ms",
                path.display(),
                db.patterns(),
                t0.elapsed().as_secs_f64() * 1e3
            );
            return Ok(db);
        }
    }
    let t0 = Instant::now();
    let db = Database::build(catalog, cfg);
    eprintln!(
        "database: {} pattern stars, {} patterns, built in {:.2} s",
        db.pattern_stars(),
        db.patterns(),
        t0.elapsed().as_secs_f64()
    );
    if let Some(path) = &a.database {
        let bytes = db.to_bytes();
        std::fs::write(path, &bytes).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("saved {} ({:.1} MB)", path.display(), bytes.len() as f64 / 1e6);
    }
    Ok(db)
}

fn read_stars(path: &std::path::Path, model: &FrameModel, sigma_px: f64) -> Result<Vec<Observed>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header = lines.next().context("empty star list")?;
    if !header.trim().starts_with("x_px,y_px") {
        bail!("{}: header '{header}', expected 'x_px,y_px[,flux]'", path.display());
    }
    let f = model.camera.focal_length_px();
    let mut out = Vec::new();
    for (i, l) in lines.enumerate() {
        let v: Vec<f64> = l
            .split(',')
            .map(|x| {
                x.trim()
                    .parse::<f64>()
                    .with_context(|| format!("{} line {}: '{x}' is not a number", path.display(), i + 2))
            })
            .collect::<Result<_>>()?;
        if v.len() < 2 {
            bail!("{} line {}: need x_px,y_px", path.display(), i + 2);
        }
        let d = model.camera.unproject([v[0], v[1]])?;
        out.push(Observed {
            direction_sensor: d.into_inner(),
            sigma_rad: sigma_px / f,
            flux: v.get(2).copied().unwrap_or(-(i as f64)),
        });
    }
    Ok(out)
}

pub(crate) fn report(id: &Identification, seconds: f64) {
    let att = &id.solution.attitude;
    let q = att.to_xyzw();
    let [ra, dec, roll] = att.to_ra_dec_roll_deg();
    let c = &id.solution.covariance_rad2;
    println!("attitude inertial_from_sensor (x, y, z, w) = ({:.8}, {:.8}, {:.8}, {:.8})", q[0], q[1], q[2], q[3]);
    println!("boresight RA {ra:.5}°, Dec {dec:.5}°, roll {roll:.5}°");
    println!(
        "1-sigma: cross-boresight {:.2}″ (x {:.2}″, y {:.2}″), roll {:.2}″",
        (c[(0, 0)] + c[(1, 1)]).sqrt() * ARCSEC_PER_RAD,
        c[(0, 0)].sqrt() * ARCSEC_PER_RAD,
        c[(1, 1)].sqrt() * ARCSEC_PER_RAD,
        c[(2, 2)].sqrt() * ARCSEC_PER_RAD
    );
    let pf = if id.false_probability > 0.0 { format!("{:.1e}", id.false_probability) } else { "< 1e-300".into() };
    println!("{} stars matched, chance-match probability {pf}, solved in {:.3} ms", id.matches.len(), seconds * 1e3);
    let r = &id.residuals_arcsec;
    let rms = (r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64).sqrt();
    println!("residuals: RMS {rms:.2}″, largest {:.2}″", r.iter().copied().fold(0.0, f64::max));
    println!(
        "identified (observation -> HIP, residual): {}",
        id.matches.iter().zip(r).map(|((i, h), e)| format!("{i}->{h} {e:.1}″")).collect::<Vec<_>>().join(", ")
    );
}

fn benchmark(
    a: &SolveArgs,
    n: u32,
    catalog: &Arc<Catalog>,
    model: &FrameModel,
    db: &Arc<Database>,
    algorithm: AlgorithmId,
) -> Result<()> {
    let pattern = FixedPattern::new(model);
    let mut rng = stream(a.seed, &[0x501e]);
    let (mut solved, mut wrong, mut none, mut too_few) = (0u32, 0u32, 0u32, 0u32);
    let (mut t_render, mut t_detect, mut t_id) = (0.0, 0.0, 0.0);
    let (mut cb2, mut roll2, mut nees) = (Vec::new(), Vec::new(), Vec::new());
    use rand::Rng;
    // The nodes' chain, lost in space (no tracking gap), every frame at one stamp so that no
    // rate is taken between unrelated attitudes.
    let detection = DetectionConfig { algorithm, ..DetectionConfig::default() };
    let lost_in_space = EstimatorConfig { max_track_gap_s: 0.0, ..Default::default() };
    let mut chain =
        Chain::for_instrument(&model.instrument(), &detection, lost_in_space, catalog.clone(), Some(db.clone()))?;
    let stamp = Time::default();
    let f = model.camera.focal_length_px();
    let bar = indicatif::ProgressBar::new(u64::from(n));
    for k in 0..n {
        let truth = Attitude::random(&mut rng);
        let true_stars = stars_in_view(catalog, model, &truth, [0.0; 3], 7.5, 6.0)?;
        let stars: Vec<_> = true_stars.iter().map(|t| t.pixel_star()).collect();
        let t0 = Instant::now();
        let frame = model.render(&stars, &pattern, a.seed, u64::from(k))?;
        let t1 = Instant::now();
        let mut list = chain.measure(&frame, stamp)?;
        let t2 = Instant::now();
        // As bright as the brightest real star, so it enters every pattern query.
        let flux = list.stars.iter().filter(|s| s.flags == 0).map(|s| s.flux_dn).fold(1.0, f64::max);
        for _ in 0..a.false_stars {
            let uv = [
                rng.random::<f64>() * f64::from(model.camera.width_px - 1),
                rng.random::<f64>() * f64::from(model.camera.height_px - 1),
            ];
            let d = model.camera.unproject(uv)?.into_inner();
            list.stars.push(StarObservation {
                u_px: uv[0],
                v_px: uv[1],
                covariance_px2: [0.05 * 0.05, 0.0, 0.0, 0.05 * 0.05],
                direction_sensor: MsgVector3 { x: d.x, y: d.y, z: d.z },
                flux_dn: flux,
                magnitude: f64::NAN,
                snr: f64::NAN,
                pixel_count: 1,
                flags: 0,
            });
        }
        let solution = chain.solve(&list)?;
        let t3 = Instant::now();
        t_render += (t1 - t0).as_secs_f64();
        t_detect += (t2 - t1).as_secs_f64();
        t_id += (t3 - t2).as_secs_f64();
        // The shared rules (sextant_pipeline::score): solved when every match is the true star
        // of its id (a false star matched is a wrong identification).
        let s = score::score_solution(&solution, &list, &truth, &true_stars, f);
        match s.outcome {
            Outcome::Solved => {
                solved += 1;
                let (cb, roll) = (s.cross_boresight_arcsec.unwrap_or(f64::NAN), s.roll_arcsec.unwrap_or(f64::NAN));
                cb2.push(cb * cb);
                roll2.push(roll * roll);
                nees.extend(s.nees);
            }
            Outcome::WrongId => wrong += 1,
            Outcome::TooFewStars => too_few += 1,
            Outcome::NoIdentification => none += 1,
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let nf = f64::from(n);
    let rms = rms_of_squares;
    println!(
        "{n} seeded attitudes (seed {}), {} catalog, default detection with {algorithm}",
        a.seed,
        if a.synthetic_catalog { "synthetic" } else { "file" }
    );
    println!(
        "solved {solved} ({:.2} %), wrong {wrong}, no solution {none}, fewer than 4 stars {too_few}",
        100.0 * f64::from(solved) / nf
    );
    println!("attitude error RMS: cross-boresight {:.2}″, roll {:.2}″", rms(&cb2), rms(&roll2));
    let mean_nees = nees.iter().sum::<f64>() / nees.len().max(1) as f64;
    println!("normalised squared attitude error (3 for an honest covariance): mean {mean_nees:.2} over {}", nees.len());
    println!(
        "mean time per frame: render {:.2} ms, detect+centroid {:.2} ms, identify+attitude {:.3} ms",
        t_render / nf * 1e3,
        t_detect / nf * 1e3,
        t_id / nf * 1e3
    );
    Ok(())
}

/// One body rate of the sweep: lost in space and tracking over the same frames.
struct SweepRow {
    rate_deg_s: f64,
    smear_px: f64,
    frames: u32,
    stars: f64,
    lis: Outcomes,
    tracking: Outcomes,
    /// Tracking frames with a lock (a previous solution and a rate), and of those solved.
    locked: u32,
    locked_solved: u32,
}

/// Per rate and mode: frames solved with every star identified right, frames with a wrong
/// identification, and of the right ones the errors and how many are inconsistent with their
/// covariance (NEES above 16.27, the 99.9 % point of χ² with 3 degrees of freedom) or beyond 60″.
#[derive(Default)]
struct Outcomes {
    solved: u32,
    wrong_id: u32,
    inconsistent: u32,
    beyond_60: u32,
    cross_boresight2: Vec<f64>,
    roll2: Vec<f64>,
    nees: Vec<f64>,
}

impl Outcomes {
    /// Count one scored frame ([`score::score_solution`]). Returns whether it was solved right.
    fn add(&mut self, s: &FrameScore) -> bool {
        match s.outcome {
            Outcome::Solved => {}
            Outcome::WrongId => {
                self.wrong_id += 1;
                return false;
            }
            Outcome::TooFewStars | Outcome::NoIdentification => return false,
        }
        let (cb, roll) = (s.cross_boresight_arcsec.unwrap_or(f64::NAN), s.roll_arcsec.unwrap_or(f64::NAN));
        self.solved += 1;
        self.beyond_60 += u32::from(cb.hypot(roll) >= 60.0);
        self.cross_boresight2.push(cb * cb);
        self.roll2.push(roll * roll);
        if let Some(nees) = s.nees {
            self.inconsistent += u32::from(nees > score::NEES_999_3DOF);
            self.nees.push(nees);
        }
        true
    }
}

/// The frame interval of the sweep's tracking sequences, s (10 Hz frames, each exposed 0.1 s).
const FRAME_INTERVAL_S: f64 = 0.1;
/// [`FRAME_INTERVAL_S`] in the stamps' nanoseconds.
const FRAME_INTERVAL_NS: i64 = 100_000_000;

/// Frames per tracking sequence: the scored frame and the ones before it that establish the
/// track (two for the first rate, one more so a failed frame early on is recovered from).
const TRACKING_SEQUENCE_FRAMES: u64 = 4;

/// `--benchmark N --rate-deg-s ...`: per rate, N seeded attitudes rendered with the body rate
/// (0.1 s default exposure smears the stars), each through the nodes' chain
/// ([`sextant_pipeline::chain`]). Lost in space: the frame alone, the smear estimated from it (or
/// given by a perfect gyro with --gyro). Tracking: `TRACKING_SEQUENCE_FRAMES` consecutive frames
/// of the same motion (`FRAME_INTERVAL_S` apart) through one chain, the last one scored: the
/// estimator tracks from its last solution propagated by the rate between the last two (the
/// gyro's with --gyro), and the centroider is given that rate once it smears 4 px, as the
/// nodes do.
fn rate_sweep(
    a: &SolveArgs,
    n: u32,
    catalog: &Arc<Catalog>,
    model: &FrameModel,
    db: &Arc<Database>,
    algorithm: AlgorithmId,
    rates_deg_s: &[f64],
) -> Result<()> {
    use rand::Rng;
    let pattern = FixedPattern::new(model);
    let instrument = model.instrument();
    let cfg = DetectionConfig { algorithm, ..DetectionConfig::default() };
    let f = model.camera.focal_length_px();
    let roll_axis = a.rate_axis == "boresight";
    let corner_px = f64::from(model.camera.width_px).hypot(f64::from(model.camera.height_px)) / 2.0;
    let chain = |estimator: EstimatorConfig| {
        Chain::for_instrument(&instrument, &cfg, estimator, catalog.clone(), Some(db.clone()))
    };
    let bar = indicatif::ProgressBar::new(u64::from(n) * rates_deg_s.len() as u64);
    let mut rows = Vec::new();
    for (ri, &rate) in rates_deg_s.iter().enumerate() {
        let r = rate.to_radians();
        let mut row = SweepRow {
            rate_deg_s: rate,
            smear_px: if roll_axis { corner_px * r * model.exposure_s } else { f * (r * model.exposure_s).tan() },
            frames: n,
            stars: 0.0,
            lis: Outcomes::default(),
            tracking: Outcomes::default(),
            locked: 0,
            locked_solved: 0,
        };
        for k in 0..n {
            // The same attitudes and axes at every rate: rows differ by the rate alone.
            let mut rng = stream(a.seed, &[0x5a7e, u64::from(k)]);
            let truth = Attitude::random(&mut rng);
            let phi = rng.random::<f64>() * std::f64::consts::TAU;
            let omega = if roll_axis { [0.0, 0.0, r] } else { [r * phi.cos(), r * phi.sin(), 0.0] };
            let truth_stars = stars_in_view(catalog, model, &truth, omega, 7.5, 6.0)?;
            let stars: Vec<_> = truth_stars.iter().map(|t| t.pixel_star()).collect();
            let frame = model.render(&stars, &pattern, a.seed, ((ri as u64) << 32) | u64::from(k))?;
            let run = |chain: &mut Chain, frame: &Frame, stamp: Time| {
                if a.gyro {
                    chain.set_gyro(&perfect_gyro(stamp, omega))?;
                }
                chain.process(frame, stamp)
            };
            let mut lis = chain(EstimatorConfig { max_track_gap_s: 0.0, ..Default::default() })?;
            let out = run(&mut lis, &frame, Time::default())?;
            row.stars += f64::from(out.solution.stars_observed) / f64::from(n);
            let _ = row.lis.add(&score::score_solution(&out.solution, &out.stars, &truth, &truth_stars, f));
            // Tracking: the frames before this one, through one chain with the estimator's
            // default tracking gap.
            let mut tracking = chain(EstimatorConfig::default())?;
            for back in (1..TRACKING_SEQUENCE_FRAMES).rev() {
                let t = -(back as f64) * FRAME_INTERVAL_S;
                let att = propagate(&truth, omega, t);
                let stars: Vec<_> =
                    stars_in_view(catalog, model, &att, omega, 7.5, 6.0)?.iter().map(|t| t.pixel_star()).collect();
                let earlier =
                    model.render(&stars, &pattern, a.seed, (back << 60) | ((ri as u64) << 32) | u64::from(k))?;
                run(&mut tracking, &earlier, Time::from_nanos(-(back as i64) * FRAME_INTERVAL_NS))?;
            }
            // Locked: a previous solution and a rate (from two solutions, or the gyro).
            let tracker = tracking.estimator().tracker();
            let locked = tracker.last().is_some() && (a.gyro || tracker.rate().is_some());
            let out = run(&mut tracking, &frame, Time::default())?;
            let right = row.tracking.add(&score::score_solution(&out.solution, &out.stars, &truth, &truth_stars, f));
            row.locked += u32::from(locked);
            row.locked_solved += u32::from(locked && right);
            bar.inc(1);
        }
        rows.push(row);
    }
    bar.finish_and_clear();
    println!(
        "{n} seeded attitudes per rate (seed {}), rate about {}, {} exposure {} s, smear {}, default detection with {algorithm}",
        a.seed,
        if roll_axis { "the boresight" } else { "a random cross-boresight axis" },
        if a.gyro {
            "true rate given to the detector (gyro),"
        } else {
            "smear estimated from the frame (tracking: the rate of the last two solutions once it smears 4 px),"
        },
        model.exposure_s,
        if roll_axis { "at the image corner" } else { "at the centre" }
    );
    let mut table = sextant_report::Table::new([
        "rate °/s",
        "smear px",
        "stars used",
        "mode",
        "solved",
        "wrong id",
        "NEES > 16.3",
        "beyond 60″",
        "cross-boresight RMS",
        "roll RMS",
        "mean NEES",
        "solved with a lock",
    ]);
    let mut csv = String::from("rate_deg_s,smear_px,frames,stars_used,mode,solved,wrong_id,inconsistent,beyond_60_arcsec,cross_boresight_rms_arcsec,roll_rms_arcsec,mean_nees,frames_locked,solved_locked\n");
    for r in &rows {
        for (mode, o) in [("lost in space", &r.lis), ("tracking", &r.tracking)] {
            let pct = 100.0 * f64::from(o.solved) / f64::from(r.frames.max(1));
            let (xb, roll, nees) = (rms_of_squares(&o.cross_boresight2), rms_of_squares(&o.roll2), mean(&o.nees));
            let counts = (o.wrong_id, o.inconsistent, o.beyond_60);
            // Lost in space has no lock: its cells stay empty.
            let (lock_md, lock_csv) = if mode == "tracking" {
                (format!("{} of {}", r.locked_solved, r.locked), format!("{},{}", r.locked, r.locked_solved))
            } else {
                ("–".to_string(), ",".to_string())
            };
            table.row([
                r.rate_deg_s.to_string(),
                format!("{:.1}", r.smear_px),
                format!("{:.1}", r.stars),
                mode.to_string(),
                format!("{pct:.1} %"),
                counts.0.to_string(),
                counts.1.to_string(),
                counts.2.to_string(),
                format!("{xb:.2}″"),
                format!("{roll:.2}″"),
                format!("{nees:.2}"),
                lock_md,
            ]);
            csv.push_str(&format!(
                "{},{:.3},{},{:.3},{},{},{},{},{},{xb:.4},{roll:.4},{nees:.4},{lock_csv}\n",
                r.rate_deg_s,
                r.smear_px,
                r.frames,
                r.stars,
                mode.replace(' ', "_"),
                o.solved,
                counts.0,
                counts.1,
                counts.2
            ));
        }
    }
    print!("{table}");
    std::fs::create_dir_all(&a.sweep_out).with_context(|| format!("creating {}", a.sweep_out.display()))?;
    std::fs::write(a.sweep_out.join("rate_sweep.csv"), csv)?;
    let pts = |f: &dyn Fn(&SweepRow) -> f64| -> Vec<(f64, f64)> {
        rows.iter().map(|r| (r.rate_deg_s, f(r))).filter(|p| p.1.is_finite()).collect()
    };
    let frac = |k: u32, r: &SweepRow| f64::from(k) / f64::from(r.frames.max(1));
    crate::plot::rate_sweep(
        &format!(
            "Rate sweep: {n} attitudes per rate, {}, {algorithm}, {}",
            if roll_axis { "about the boresight" } else { "cross-boresight" },
            if a.gyro { "gyro" } else { "no gyro: tracking by the rate of the last two solutions" }
        ),
        &[("lost in space", pts(&|r| frac(r.lis.solved, r))), ("tracking", pts(&|r| frac(r.tracking.solved, r)))],
        &[
            ("lost in space, cross-boresight", pts(&|r| rms_of_squares(&r.lis.cross_boresight2))),
            ("tracking, cross-boresight", pts(&|r| rms_of_squares(&r.tracking.cross_boresight2))),
            ("tracking, roll", pts(&|r| rms_of_squares(&r.tracking.roll2))),
        ],
        &a.sweep_out.join("rate_sweep.png"),
    )?;
    println!("sweep: {} and rate_sweep.png", a.sweep_out.join("rate_sweep.csv").display());
    Ok(())
}

/// `sextant solve IMAGE [--fov-deg F | --camera FILE]` for a camera nobody described, or one a
/// camera file describes: the CLI's door to [`sextant_pipeline::image_solve`], which the Python
/// package's `solve_image` calls too (field ranges, databases and their cache are documented
/// there).
fn solve_image(a: &SolveArgs, path: &Path) -> Result<()> {
    let algorithm: AlgorithmId = a.algorithm.parse()?;
    let catalog = load_catalog(a.catalog.as_deref(), a.synthetic_catalog, a.catalog_epoch, a.epoch)?;
    let model = a.camera.as_deref().map(|c| load_model(Some(c))).transpose()?;
    let knowledge = match &model {
        Some(m) => CameraKnowledge::Known(m),
        None => CameraKnowledge::Unknown(a.fov_deg),
    };
    let name = path.display().to_string();
    let img = read_image(path)?;
    for n in &img.notes {
        eprintln!("{name}: {n}");
    }
    let cache = DatabaseCache::at_or_default(a.database.as_deref());
    let solved = solve_field(&img, &name, &catalog, knowledge, algorithm, &cache, &mut |n| eprintln!("{n}"))?;
    let Some(s) = &solved.solution else {
        bail!("{}", solved.failure().unwrap_or_default());
    };
    report(&s.identification, solved.solve_s);
    println!("field of view {:.4}° (horizontal), focal length {:.2} px", s.horizontal_fov_deg, s.focal_length_px);
    if let Some(m) = &model {
        // The boresight is the optical axis (through the principal point); where the camera
        // file moves it off the centre, also say where the image centre looks.
        let [w, h] = solved.size_px;
        let centre = [(f64::from(w) - 1.0) * 0.5, (f64::from(h) - 1.0) * 0.5];
        let d = s.identification.solution.attitude.inertial_from_sensor() * m.camera.unproject(centre)?.into_inner();
        let ra = d.y.atan2(d.x).to_degrees().rem_euclid(360.0);
        let dec = d.z.clamp(-1.0, 1.0).asin().to_degrees();
        println!("image centre RA {ra:.5}°, Dec {dec:.5}° (the boresight is the optical axis, at the principal point)");
    }
    Ok(())
}

/// Entry point of `sextant solve`.
pub fn run(a: &SolveArgs) -> Result<()> {
    if let Some(image) = &a.frame {
        return solve_image(a, image);
    }
    let model = load_model(a.camera.as_deref())?;
    let algorithm: AlgorithmId = a.algorithm.parse()?;
    if !(a.sigma_px.is_finite() && a.sigma_px > 0.0) {
        bail!("--sigma-px {} must be finite and > 0", a.sigma_px);
    }
    let catalog = load_catalog(a.catalog.as_deref(), a.synthetic_catalog, a.catalog_epoch, a.epoch)?;
    let db = database(a, &catalog, &model)?;
    if let Some(n) = a.benchmark {
        let (catalog, db) = (Arc::new(catalog), Arc::new(db));
        if let Some(rates) = &a.rate_deg_s {
            let rates = crate::montecarlo::parse_values(rates, "rate", "0:5:1").context("--rate-deg-s")?;
            if let Some(bad) = rates.iter().find(|r| !(r.is_finite() && (0.0..=90.0).contains(*r))) {
                bail!("--rate-deg-s {bad}: rates must be 0 to 90 deg/s");
            }
            return rate_sweep(a, n, &catalog, &model, &db, algorithm, &rates);
        }
        return benchmark(a, n, &catalog, &model, &db, algorithm);
    }
    let obs = match (&a.frame, &a.stars) {
        (None, Some(s)) => read_stars(s, &model, a.sigma_px)?,
        _ => bail!("give an IMAGE, --stars STARS.csv or --benchmark N"),
    };
    let t0 = Instant::now();
    let id = lost_in_space(&db, &catalog, &obs);
    let dt = t0.elapsed().as_secs_f64();
    match id {
        Some(id) => report(&id, dt),
        None => bail!(
            "no attitude: {} stars observed, no pattern passed verification (a wrong attitude is worse than none)",
            obs.len()
        ),
    }
    Ok(())
}
