//! End-to-end tests of the `sextant` binary.

use std::path::Path;
use std::process::{Command, Output};

fn sextant(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sextant")).args(args).output().expect("sextant runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Write `toml` to a config file in `dir` and run `montecarlo --config FILE --runs RUNS
/// --no-plots --out dir/out`; returns the output and the output directory.
fn run_with_config(dir: &Path, toml: &str, runs: &str) -> (Output, std::path::PathBuf) {
    let cfg = dir.join("config-under-test.toml");
    std::fs::write(&cfg, toml).expect("write config");
    let out = dir.join("out");
    let o = sextant(&[
        "montecarlo",
        "--config",
        cfg.to_str().expect("utf-8"),
        "--runs",
        runs,
        "--no-plots",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    (o, out)
}

fn small_run(dir: &Path, threads: &str) -> Output {
    sextant(&[
        "montecarlo",
        "--runs",
        "300",
        "--mags",
        "3,6.5",
        "--seed",
        "11",
        "--threads",
        threads,
        "--out",
        dir.to_str().expect("utf-8 path"),
    ])
}

#[test]
fn montecarlo_writes_the_documented_files() {
    let dir = tempfile::tempdir().expect("tempdir");
    let o = small_run(dir.path(), "2");
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.path().join("results.csv")).expect("results.csv");
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("algorithm,paper_label,magnitude,runs,valid,centroid_err_mean_px,centroid_err_rms_px,centroid_err_p95_px,mag_err_mean,mag_err_std,crlb_rms_px,seed")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2 * 7);
    assert!(rows.iter().all(|r| r.len() == 12 && r[3] == "300" && r[11] == "11"));
    assert!(rows.iter().any(|r| r[0] == "gauss_fit" && r[1] == "ALG-6"));
    assert!(rows.iter().any(|r| r[0] == "fast_gauss" && r[1].is_empty()));
    for f in ["fig3_centroid_error.png", "fig4_magnitude_error.png"] {
        let bytes = std::fs::read(dir.path().join(f)).expect("png");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{f}");
    }
    for f in ["fig3_centroid_error.svg", "fig4_magnitude_error.svg"] {
        let text = std::fs::read_to_string(dir.path().join(f)).expect("svg");
        assert!(text.contains("<svg") && text.contains("Cramér–Rao bound"), "{f}");
    }
    let cfg = std::fs::read_to_string(dir.path().join("config.toml")).expect("config.toml");
    assert!(cfg.contains("runs = 300") && cfg.contains("seed = 11"), "{cfg}");
    assert!(dir.path().join("failures.csv").exists());
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("CRLB") && out.contains("fast_gauss"), "{out}");
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let a = tempfile::tempdir().expect("tempdir");
    let b = tempfile::tempdir().expect("tempdir");
    assert!(small_run(a.path(), "1").status.success());
    assert!(small_run(b.path(), "2").status.success());
    let ra = std::fs::read(a.path().join("results.csv")).expect("a");
    let rb = std::fs::read(b.path().join("results.csv")).expect("b");
    assert_eq!(ra, rb);
}

#[test]
fn config_file_is_read_and_flags_override_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = "runs = 50\nmagnitudes = [4.0]\nalgorithms = [\"cog\", \"gauss_fit\"]\nseed = 5\n[model.sensor]\nread_noise_e = 50.0\n";
    let (o, out) = run_with_config(dir.path(), toml, "60");
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("results.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(csv.lines().skip(1).all(|l| l.contains(",4,60,")), "{csv}");
    let eff = std::fs::read_to_string(out.join("config.toml")).expect("config");
    assert!(eff.contains("read_noise_e = 50.0"), "{eff}");
}

#[test]
fn bad_input_gets_a_clear_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path().to_str().expect("utf-8");
    let cases: &[(&[&str], &str)] = &[
        (&["montecarlo", "--algorithms", "centroid", "--out", d], "valid names: cog_threshold, cog"),
        (&["montecarlo", "--mags", "0:7", "--out", d], "START:STOP:STEP"),
        (&["montecarlo", "--mags", "1,x", "--out", d], "magnitude 'x' is not a finite number"),
        (&["montecarlo", "--runs", "0", "--out", d], "montecarlo.runs"),
        (&["montecarlo", "--psf-sigma", "-1", "--out", d], "psf.sigma_px"),
        (&["montecarlo", "--bits", "40", "--out", d], "adc_bits"),
        (&["montecarlo", "--window-size", "6", "--out", d], "odd"),
        (&["montecarlo", "--config", "/nonexistent/mc.toml", "--out", d], "/nonexistent/mc.toml"),
    ];
    for (args, needle) in cases {
        let o = sextant(args);
        assert!(!o.status.success(), "{args:?} should fail");
        assert!(stderr(&o).contains(needle), "{args:?}: stderr was {}", stderr(&o));
    }
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "runs = \"many\"\n").expect("write");
    let o = sextant(&["montecarlo", "--config", bad.to_str().expect("utf-8"), "--out", d]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("bad.toml"), "{}", stderr(&o));
    std::fs::write(&bad, "runz = 3\n").expect("write");
    let o = sextant(&["montecarlo", "--config", bad.to_str().expect("utf-8"), "--out", d]);
    assert!(stderr(&o).contains("runz"), "unknown keys are rejected: {}", stderr(&o));
}

#[test]
fn timing_reproduces_table_1() {
    let dir = tempfile::tempdir().expect("tempdir");
    let o = sextant(&["montecarlo", "--timing", "--runs", "100", "--out", dir.path().to_str().expect("utf-8")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.path().join("table1.csv")).expect("table1.csv");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "algorithm,mean_us,std_us");
    assert_eq!(lines.len(), 1 + 8, "{csv}");
    assert!(lines[1].starts_with("dummy,"));
    for l in &lines[1..] {
        let f: Vec<&str> = l.split(',').collect();
        let mean: f64 = f[1].parse().expect("number");
        let sd: f64 = f[2].parse().expect("number");
        assert!(mean > 0.0 && sd >= 0.0, "{l}");
    }
}

/// The TOML example in docs/montecarlo.md is a valid config (docs that cannot rot).
#[test]
fn documented_config_example_runs() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/montecarlo.md")).expect("docs");
    let start = doc.find("```toml\n").expect("a toml block") + "```toml\n".len();
    let end = start + doc[start..].find("```").expect("block end");
    let dir = tempfile::tempdir().expect("tempdir");
    let (o, out) = run_with_config(dir.path(), &doc[start..end], "40");
    assert!(o.status.success(), "{}", stderr(&o));
    let eff = std::fs::read_to_string(out.join("config.toml")).expect("config");
    assert!(eff.contains("sigma_px = 0.8") && eff.contains("region = \"centroid_window\""), "{eff}");
}

#[test]
fn render_writes_frame_preview_truth_and_detections() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().to_str().expect("utf-8");
    let o = sextant(&["render", "--ra", "83.8", "--dec", "-5.4", "--roll", "12", "--synthetic-catalog", "--out", out]);
    assert!(o.status.success(), "{}", stderr(&o));
    let frame = std::fs::read(dir.path().join("frame.png")).expect("frame.png");
    assert_eq!(&frame[..8], b"\x89PNG\r\n\x1a\n");
    // IHDR: width, height (big-endian u32 at 16..24), bit depth 16, colour type 0 (grey).
    assert_eq!(u32::from_be_bytes(frame[16..20].try_into().expect("4 bytes")), 1024);
    assert_eq!(u32::from_be_bytes(frame[20..24].try_into().expect("4 bytes")), 1024);
    assert_eq!((frame[24], frame[25]), (16, 0));
    let preview = std::fs::read(dir.path().join("preview.png")).expect("preview.png");
    assert_eq!((preview[24], preview[25]), (8, 2), "8-bit RGB preview");
    let truth = std::fs::read_to_string(dir.path().join("truth.csv")).expect("truth");
    assert!(truth.starts_with("hip,x_px,y_px,v_mag,flux_dn,"));
    assert!(truth.lines().count() > 50, "a 20° field holds dozens of stars to V 7.5");
    let dets = std::fs::read_to_string(dir.path().join("detections.csv")).expect("detections");
    let measured = dets.lines().skip(1).filter(|l| l.split(',').nth(4) == Some("0")).count();
    assert!(measured > 30, "{measured} measured stars");
    // Same seed, same bytes.
    let again = tempfile::tempdir().expect("tempdir");
    let o = sextant(&[
        "render",
        "--ra",
        "83.8",
        "--dec",
        "-5.4",
        "--roll",
        "12",
        "--synthetic-catalog",
        "--out",
        again.path().to_str().expect("utf-8"),
    ]);
    assert!(o.status.success());
    assert_eq!(std::fs::read(again.path().join("frame.png")).expect("again"), frame);
}

#[test]
fn render_rejects_bad_input_clearly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path().to_str().expect("utf-8");
    let missing = dir.path().join("nope.csv");
    let cases: &[(&[&str], &str)] = &[
        (&["render", "--ra", "10", "--dec", "95", "--synthetic-catalog", "--out", d], "|dec| <= 90"),
        (&["render", "--ra", "NaN", "--dec", "0", "--synthetic-catalog", "--out", d], "finite"),
        (
            &["render", "--ra", "10", "--dec", "0", "--rate", "1,2", "--synthetic-catalog", "--out", d],
            "three components",
        ),
        (
            &["render", "--ra", "10", "--dec", "0", "--algorithm", "best", "--synthetic-catalog", "--out", d],
            "valid names",
        ),
        (
            &["render", "--ra", "10", "--dec", "0", "--catalog", missing.to_str().expect("utf-8"), "--out", d],
            "nope.csv",
        ),
    ];
    for (args, needle) in cases {
        let o = sextant(args);
        assert!(!o.status.success(), "{args:?} should fail");
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
    let cam = dir.path().join("cam.toml");
    std::fs::write(&cam, "[camera]\nfocal_length_mm = -3.0\n").expect("write");
    let o = sextant(&[
        "render",
        "--ra",
        "10",
        "--dec",
        "0",
        "--camera",
        cam.to_str().expect("utf-8"),
        "--synthetic-catalog",
        "--out",
        d,
    ]);
    assert!(stderr(&o).contains("camera.focal_length_mm"), "{}", stderr(&o));
}

/// The camera TOML example in docs/frames.md renders.
#[test]
fn documented_camera_example_renders() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/frames.md")).expect("docs");
    let start = doc.find("```toml\n").expect("a toml block") + "```toml\n".len();
    let end = start + doc[start..].find("```").expect("block end");
    let dir = tempfile::tempdir().expect("tempdir");
    let cam = dir.path().join("camera.toml");
    std::fs::write(&cam, &doc[start..end]).expect("write");
    let out = dir.path().join("out");
    let o = sextant(&[
        "render",
        "--ra",
        "200",
        "--dec",
        "30",
        "--camera",
        cam.to_str().expect("utf-8"),
        "--synthetic-catalog",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("frame.png").exists());
}

/// `[ra, dec, roll]` from solve's "boresight RA …°, Dec …°, roll …°" line.
fn boresight(out: &str) -> [f64; 3] {
    let line = out.lines().find(|l| l.starts_with("boresight")).expect("a boresight line");
    let nums: Vec<f64> = line
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .filter(|t| !t.is_empty() && t != &"-")
        .map(|t| t.parse().expect("number"))
        .collect();
    [nums[0], nums[1], nums[2]]
}

#[test]
fn solve_identifies_rendered_frames_and_star_lists() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path().to_str().expect("utf-8");
    let o = sextant(&["render", "--ra", "150", "--dec", "40", "--roll", "-30", "--synthetic-catalog", "--out", d]);
    assert!(o.status.success(), "{}", stderr(&o));
    let frame = dir.path().join("frame.png");
    // Images keep one database per field in a directory; star lists and benchmarks one file.
    let db_dir = dir.path().join("databases");
    let db = dir.path().join("db.bin");
    let camera = dir.path().join("camera.toml");
    let run = |extra: &[&str]| {
        let store = if extra[0].starts_with("--") { &db } else { &db_dir };
        let mut args = vec![
            "solve",
            "--synthetic-catalog",
            "--database",
            store.to_str().expect("utf-8"),
            "--camera",
            camera.to_str().expect("utf-8"),
        ];
        args.extend_from_slice(extra);
        sextant(&args)
    };
    let o = run(&[frame.to_str().expect("utf-8")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let [ra, dec, roll] = boresight(&out);
    assert!((ra - 150.0).abs() < 1e-3 && (dec - 40.0).abs() < 1e-3 && (roll + 30.0).abs() < 1e-2, "{out}");
    assert!(db_dir.is_dir(), "the database is saved");
    // Second run loads it and gives the same attitude.
    let o2 = run(&[frame.to_str().expect("utf-8")]);
    assert!(stderr(&o2).contains("loaded"), "{}", stderr(&o2));
    assert_eq!(String::from_utf8_lossy(&o2.stdout).lines().next(), out.lines().next());
    // The truth positions as a star list.
    let truth = std::fs::read_to_string(dir.path().join("truth.csv")).expect("truth");
    let mut list = String::from("x_px,y_px\n");
    for l in truth.lines().skip(1).take(25) {
        let f: Vec<&str> = l.split(',').collect();
        list.push_str(&format!("{},{}\n", f[1], f[2]));
    }
    let stars = dir.path().join("stars.csv");
    std::fs::write(&stars, list).expect("write");
    let o = run(&["--stars", stars.to_str().expect("utf-8")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let [ra, dec, _] = boresight(&String::from_utf8_lossy(&o.stdout));
    assert!((ra - 150.0).abs() < 1e-3 && (dec - 40.0).abs() < 1e-3);
    // A small benchmark.
    let o = run(&["--benchmark", "5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("solved 5 (100.00 %), wrong 0"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    // A small rate sweep (docs/streaks.md): a row per rate, the CSV and the plot; no wrong attitude.
    let sweep = dir.path().join("sweep");
    let o = run(&["--benchmark", "4", "--rate-deg-s", "0,2", "--sweep-out", sweep.to_str().expect("utf-8")]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{text}{}", stderr(&o));
    let csv = std::fs::read_to_string(sweep.join("rate_sweep.csv")).expect("rate_sweep.csv");
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 4, "lost in space and tracking at each rate: {csv}");
    for r in &rows {
        assert_eq!(r[6], "0", "no wrong identification: {csv}");
    }
    assert!(rows[2][1].parse::<f64>().unwrap() > 5.0, "2°/s smears the stars: {csv}");
    assert!(sweep.join("rate_sweep.png").exists());
    let o = run(&["--benchmark", "2", "--rate-deg-s", "-1"]);
    assert!(!o.status.success() && stderr(&o).contains("rates must be 0 to 90"), "{}", stderr(&o));
}

/// `montecarlo --error-model` (docs/error-model.md) writes a table the library reads, its cells
/// and the plot; the Gaussian fit comes out efficient (inflation 1 within 4 standard errors).
#[test]
fn montecarlo_calibrates_the_error_model() {
    let dir = tempfile::tempdir().expect("tempdir");
    let table = dir.path().join("em.csv");
    let o = sextant(&[
        "montecarlo",
        "--runs",
        "2000",
        "--mags",
        "3,5",
        "--error-model",
        table.to_str().expect("utf-8"),
        "--out",
        dir.path().to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&table).expect("the table");
    let rows: Vec<Vec<&str>> =
        text.lines().filter(|l| !l.starts_with('#')).skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 14, "{text}");
    for r in rows.iter().filter(|r| r[0] == "gauss_fit") {
        let (k, se) = (r[4].parse::<f64>().unwrap(), r[6].parse::<f64>().unwrap() / 2.0);
        assert!((k - 1.0).abs() < 4.0 * se + 0.05, "{r:?}");
    }
    assert!(dir.path().join("inflation.png").exists() && dir.path().join("error_model_cells.csv").exists());
    assert!(String::from_utf8_lossy(&o.stdout).contains("| iwcog |"));
}

#[test]
fn solve_rejects_bad_input_clearly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path().to_str().expect("utf-8");
    assert!(sextant(&["render", "--ra", "10", "--dec", "10", "--synthetic-catalog", "--out", d]).status.success());
    // An image of another size than the camera file says.
    let small = dir.path().join("small.png");
    image::GrayImage::new(64, 48).save(&small).expect("png");
    let camera = dir.path().join("camera.toml");
    let o = sextant(&["solve", small.to_str().expect("utf-8"), "--camera", camera.to_str().expect("utf-8")]);
    assert!(!o.status.success() && stderr(&o).contains("64x48 pixels, the camera file"), "{}", stderr(&o));
    let o = sextant(&["detect", small.to_str().expect("utf-8"), "--camera", camera.to_str().expect("utf-8")]);
    assert!(!o.status.success() && stderr(&o).contains("64x48 pixels, the camera file"), "{}", stderr(&o));
    // A 0x0 image, an unreadable file, a FITS file without an image.
    let empty = dir.path().join("empty.png");
    image::GrayImage::new(0, 0).save(&empty).ok();
    if empty.exists() {
        let o = sextant(&["detect", empty.to_str().expect("utf-8"), "--out", d]);
        assert!(
            !o.status.success() && (stderr(&o).contains("no pixels") || stderr(&o).contains("not a readable")),
            "{}",
            stderr(&o)
        );
    }
    let junk_img = dir.path().join("junk.jpg");
    std::fs::write(&junk_img, b"\xff\xd8 not really").expect("write");
    let o = sextant(&["solve", junk_img.to_str().expect("utf-8"), "--fov-deg", "10"]);
    assert!(!o.status.success() && stderr(&o).contains("not a readable PNG, JPEG, TIFF or FITS"), "{}", stderr(&o));
    let fits = dir.path().join("table.fits");
    let mut header = String::new();
    for c in
        ["SIMPLE  =                    T", "BITPIX  =                    8", "NAXIS   =                    0", "END"]
    {
        header.push_str(&format!("{c:<80}"));
    }
    std::fs::write(&fits, format!("{header:<2880}")).expect("write");
    let o = sextant(&["detect", fits.to_str().expect("utf-8"), "--out", d]);
    assert!(!o.status.success() && stderr(&o).contains("no image HDU"), "{}", stderr(&o));
    // A field hint the catalog cannot carry.
    let o = sextant(&["solve", small.to_str().expect("utf-8"), "--fov-deg", "0.5"]);
    assert!(!o.status.success() && stderr(&o).contains("the catalog supports fields of 2..60°"), "{}", stderr(&o));
    let o = sextant(&["solve", "--synthetic-catalog"]);
    assert!(!o.status.success() && stderr(&o).contains("IMAGE"), "{}", stderr(&o));
    let junk = dir.path().join("junk.bin");
    std::fs::write(&junk, b"SXDB\x01\x00\x00\x00short").expect("write");
    let frame = dir.path().join("frame.png");
    let list = dir.path().join("list.csv");
    std::fs::write(&list, "x_px,y_px\n100,100\n200,300\n500,500\n700,100\n").expect("write");
    let o = sextant(&[
        "solve",
        "--stars",
        list.to_str().expect("utf-8"),
        "--synthetic-catalog",
        "--database",
        junk.to_str().expect("utf-8"),
    ]);
    assert!(!o.status.success() && stderr(&o).contains("truncated"), "{}", stderr(&o));
    let solve_frame_with = |database: &std::path::Path| {
        sextant(&[
            "solve",
            frame.to_str().expect("utf-8"),
            "--synthetic-catalog",
            "--camera",
            camera.to_str().expect("utf-8"),
            "--database",
            database.to_str().expect("utf-8"),
        ])
    };
    // An image's --database is a directory; a file there is refused, not overwritten.
    let o = solve_frame_with(&junk);
    assert!(
        !o.status.success() && stderr(&o).contains("is a directory of databases, and it is a file"),
        "{}",
        stderr(&o)
    );
    // A damaged database in the directory (a cache) is reported, rebuilt and replaced.
    let store = dir.path().join("store");
    std::fs::create_dir_all(&store).expect("dir");
    let o = solve_frame_with(&store);
    assert!(o.status.success(), "{}", stderr(&o));
    let files: Vec<_> = std::fs::read_dir(&store).expect("dir").map(|e| e.expect("entry").path()).collect();
    let good: Vec<_> = files.iter().map(|f| std::fs::read(f).expect("read")).collect();
    for f in &files {
        std::fs::write(f, b"SXDB\x01\x00\x00\x00short").expect("damage");
    }
    let o = solve_frame_with(&store);
    assert!(o.status.success() && stderr(&o).contains("truncated") && stderr(&o).contains("rebuilt"), "{}", stderr(&o));
    let again: Vec<_> = files.iter().map(|f| std::fs::read(f).expect("read")).collect();
    assert_eq!(again, good, "the damaged files are replaced by the databases they were");
    // Three stars cannot be identified: a clear "no attitude", not a guess.
    let few = dir.path().join("few.csv");
    std::fs::write(&few, "x_px,y_px\n100,100\n200,300\n500,500\n").expect("write");
    let o = sextant(&["solve", "--stars", few.to_str().expect("utf-8"), "--synthetic-catalog"]);
    assert!(!o.status.success() && stderr(&o).contains("no attitude"), "{}", stderr(&o));
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "x_px,y_px\n100,abc\n").expect("write");
    let o = sextant(&["solve", "--stars", bad.to_str().expect("utf-8"), "--synthetic-catalog"]);
    assert!(!o.status.success() && stderr(&o).contains("'abc' is not a number"), "{}", stderr(&o));
}

/// The fitted value and 1-sigma of `name` from `sextant calibrate`'s "  name = value ± sigma".
fn fitted(out: &str, name: &str) -> Option<(f64, f64)> {
    let line = out.lines().find(|l| l.trim_start().starts_with(&format!("{name} ")))?;
    let (_, rest) = line.split_once('=')?;
    let (v, s) = rest.split_once('±')?;
    Some((v.trim().parse().ok()?, s.trim().parse().ok()?))
}

/// Frames rendered by a camera with a known barrel distortion (k1 = -0.08, the default 20°
/// camera): `sextant calibrate` finds k1 and the focal length within 3 sigma of their
/// uncertainty, cuts the pinhole residual, and its camera file solves a frame with `--camera`.
#[test]
fn calibrate_recovers_a_known_distortion_from_rendered_frames() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cam = dir.path().join("distorted.toml");
    std::fs::write(
        &cam,
        "[camera]\ndistortion = { model = \"brown_conrady\", k1 = -0.08, k2 = 0.0, k3 = 0.0, p1 = 0.0, p2 = 0.0 }\n",
    )
    .expect("write");
    let mut frames = Vec::new();
    for (k, (ra, dec, roll)) in [(83.8, -5.4, 0.0), (150.0, 40.0, 60.0), (280.0, 20.0, -100.0)].into_iter().enumerate()
    {
        let out = dir.path().join(format!("f{k}"));
        let o = sextant(&[
            "render",
            "--ra",
            &ra.to_string(),
            "--dec",
            &dec.to_string(),
            "--roll",
            &roll.to_string(),
            "--camera",
            cam.to_str().expect("utf-8"),
            "--seed",
            &k.to_string(),
            "--out",
            out.to_str().expect("utf-8"),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        frames.push(out.join("frame.png").to_str().expect("utf-8").to_string());
    }
    let written = dir.path().join("fitted.toml");
    let db = dir.path().join("db");
    let mut args = vec!["calibrate", "--fov-deg", "20", "--database", db.to_str().expect("utf-8")];
    args.extend(frames.iter().map(String::as_str));
    args.extend(["--out", written.to_str().expect("utf-8")]);
    let o = sextant(&args);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{out}{}", stderr(&o));
    let (k1, s_k1) = fitted(&out, "k1").unwrap_or_else(|| panic!("k1 is kept: {out}"));
    assert!((k1 + 0.08).abs() < 3.0 * s_k1 && s_k1 < 0.01, "k1 {k1} ± {s_k1}: {out}");
    let (f, s_f) = fitted(&out, "f_px").expect("f");
    let f_true = 16.0 / 5.5 * 1000.0;
    assert!((f - f_true).abs() < 3.0 * s_f, "f {f} ± {s_f} vs {f_true}: {out}");
    let rms = |line: &str| -> (f64, f64) {
        let l = out.lines().find(|l| l.starts_with(line)).expect("residual line");
        let nums: Vec<f64> = l.split_whitespace().filter_map(|t| t.parse().ok()).collect();
        (nums[0], nums[1])
    };
    let (before, after) = rms("residuals: RMS");
    assert!(after < 0.5 * before, "{before} -> {after}");
    // The camera file is read back by solve --camera.
    let o = sextant(&[
        "solve",
        &frames[1],
        "--camera",
        written.to_str().expect("utf-8"),
        "--database",
        db.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let [ra, dec, _] = boresight(&String::from_utf8_lossy(&o.stdout));
    assert!((ra - 150.0).abs() < 0.01 && (dec - 40.0).abs() < 0.01, "{ra} {dec}");
}

/// `sextant eval --environment`: a bag of one orbit of the LEO preset (an inertial pointing at
/// RA 83.8° Dec −1.2°, a frame every 90 s, glare on, synthetic sky) written by the pipeline's
/// simulator, evaluated with and without the estimator's environment (the documented
/// `[environment]` table). With it: the blind intervals come from the truth, no attitude is
/// answered inside them and the attitudes outside are at the noise level; without it the
/// aberration bias shows.
#[test]
fn eval_reports_the_blind_intervals_and_answers_no_attitude_inside_them() {
    use sextant_bag::{BagWriter, Qos, WriterOptions};
    use sextant_core::attitude::Attitude;
    use sextant_core::sim::glare::GlareConfig;
    use sextant_msgs::builtin_interfaces::Time;
    use sextant_pipeline::environment::EnvironmentConfig;
    use sextant_pipeline::sky_simulator::{SkySimulator, SkySimulatorConfig};
    let dir = tempfile::tempdir().expect("tempdir");
    let cfg = SkySimulatorConfig {
        environment: EnvironmentConfig { enabled: true, ..Default::default() },
        glare: GlareConfig { enabled: true, ..Default::default() },
        ..Default::default()
    };
    let catalog = sextant_core::catalog::default_synthetic_catalog().expect("catalog");
    let mut sim = SkySimulator::new(cfg, catalog).expect("simulator");
    let att = Attitude::from_ra_dec_roll_deg(83.8, -1.2, 0.0).expect("attitude");
    let bag = dir.path().join("orbit.mcap");
    let mut w = BagWriter::create(&bag, &WriterOptions::default()).expect("bag");
    let qos = Qos { reliable: true, transient_local: false, depth: 10 };
    for k in 0..64u32 {
        let t_s = f64::from(k) * 90.0;
        let f = sim.render(Time::from_secs_f64(t_s).expect("stamp"), &att, [0.0; 3]).expect("render");
        let ns = (t_s * 1e9) as u64;
        w.write("/star_tracker/truth", qos, ns, &f.truth).expect("truth");
        w.write("/star_tracker/camera_info", qos, ns, &f.camera_info).expect("camera info");
        w.write("/star_tracker/image", qos, ns + 1, &f.image).expect("image");
    }
    w.finish().expect("finish");
    let env_file = dir.path().join("environment.toml");
    std::fs::write(&env_file, "[environment]\nenabled = true\n").expect("env file");
    let eval = |extra: &[&str], out: &str| {
        let out_dir = dir.path().join(out);
        let mut args = vec![
            "eval",
            bag.to_str().expect("utf-8"),
            "--algorithms",
            "gauss_fit",
            "--catalog",
            "synthetic",
            "--out",
            out_dir.to_str().expect("utf-8"),
        ];
        args.extend_from_slice(extra);
        let o = sextant(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let with = eval(&["--environment", env_file.to_str().expect("utf-8")], "with");
    let line = with.lines().find(|l| l.starts_with("gauss_fit: inside the blind intervals")).expect(&with);
    let numbers: Vec<f64> =
        line.split(|c: char| !(c.is_ascii_digit() || c == '.')).filter_map(|t| t.parse().ok()).collect();
    // [answered inside, solved outside, outside, wrong, RMS]
    let (inside, solved, outside, wrong, rms) = (numbers[0], numbers[1], numbers[2], numbers[3], numbers[4]);
    assert!(with.contains("blind intervals (the boresight inside an exclusion cone"), "{with}");
    assert!(with.lines().any(|l| l.contains(" s: ") && l.contains("earth")), "an Earth interval: {with}");
    assert_eq!(inside, 0.0, "{line}");
    assert_eq!(wrong, 0.0, "{line}");
    assert!(outside >= 20.0 && solved >= 0.9 * outside, "{line}");
    assert!(rms < 2.0, "{line}");
    // Without the environment: the same frames, the attitudes biased by aberration.
    let without = eval(&[], "without");
    let line = without.lines().find(|l| l.starts_with("gauss_fit: inside the blind intervals")).expect(&without);
    let rms_raw: f64 = line.rsplit("RMS ").next().and_then(|t| t.trim_end_matches('"').parse().ok()).expect(line);
    assert!(rms_raw > 5.0, "uncorrected: {line}");
    eprintln!(
        "with the environment: {}\nwithout: {line}",
        with.lines()
            .filter(|l| l.contains("blind") || l.contains(" s: ") || l.starts_with("gauss_fit: inside"))
            .collect::<Vec<_>>()
            .join("\n")
    );
    // A bad environment file is a clear error naming it.
    std::fs::write(&env_file, "[environment]\nenabled = true\nepoch_utc = \"soon\"\n").expect("env file");
    let bad_out = dir.path().join("bad");
    let o = sextant(&[
        "eval",
        bag.to_str().expect("utf-8"),
        "--environment",
        env_file.to_str().expect("utf-8"),
        "--catalog",
        "synthetic",
        "--out",
        bad_out.to_str().expect("utf-8"),
    ]);
    assert!(!o.status.success() && stderr(&o).contains("environment.epoch_utc"), "{}", stderr(&o));
}

/// `sextant eval` streams: its peak memory does not grow with the bag. Bags of 40 and 200
/// frames (the simulator's, written as the graph records them; both longer than the 2 × 16
/// frames a two-thread replay holds in flight and queued) evaluated with two algorithms: the
/// longer bag's peak is within 100 MB of the shorter's. Holding the frames, as before, added
/// ~2.4 MB per frame, ~380 MB for the 160 more; streamed, the difference is the allocator's
/// (measured 9 MB on an idle machine, 29 MB under the test suite's load for 40 and 160 frames).
/// The frames' table has every frame.
#[test]
fn eval_memory_does_not_grow_with_the_bag() {
    use sextant_core::attitude::Attitude;
    use sextant_pipeline::sky_simulator::SkySimulatorConfig;
    let dir = tempfile::tempdir().expect("tempdir");
    let catalog = sextant_pipeline::CatalogConfig::default().load().expect("catalog");
    let start = Attitude::from_ra_dec_roll_deg(83.8, -1.2, 0.0).expect("attitude");
    let mut peaks = Vec::new();
    for frames in [40u32, 200] {
        let bag = dir.path().join(format!("b{frames}.mcap"));
        sextant_pipeline::replay::write_simulated_bag(
            &bag,
            frames,
            SkySimulatorConfig::default(),
            catalog.clone(),
            &start,
            [0.5f64.to_radians(), 0.0, 0.0],
            false,
        )
        .expect("bag");
        let out = dir.path().join(format!("e{frames}"));
        let o = sextant(&[
            "eval",
            bag.to_str().expect("utf-8"),
            "--algorithms",
            "gauss_fit,cog",
            "--threads",
            "2",
            "--out",
            out.to_str().expect("utf-8"),
        ]);
        let err = stderr(&o);
        assert!(o.status.success(), "{err}");
        let mb: f64 = err
            .lines()
            .find_map(|l| l.strip_prefix("peak resident memory: "))
            .and_then(|t| t.trim_end_matches(" MB").parse().ok())
            .unwrap_or_else(|| panic!("no peak memory line: {err}"));
        let csv = std::fs::read_to_string(out.join("frames.csv")).expect("frames.csv");
        assert_eq!(csv.lines().count() as u32, 1 + 2 * frames, "a row per frame and algorithm");
        let report = std::fs::read_to_string(out.join("report.md")).expect("report");
        assert!(report.contains(&format!("| gauss_fit | {frames}/{frames} | 0 |")), "{report}");
        peaks.push(mb);
    }
    eprintln!("peak resident memory: {:.0} MB for 40 frames, {:.0} MB for 200", peaks[0], peaks[1]);
    assert!(peaks[1] < peaks[0] + 100.0, "peak memory grew with the bag: {peaks:?} MB");
}

/// Issue 31: a bag of frames the chain cannot read used to exit 0 with 0/0 solved, and a bag
/// whose one chunk was damaged said only "no sensor_msgs/msg/Image frames".
#[test]
fn eval_refuses_unreadable_frames_and_names_a_damaged_chunk() {
    use sextant_bag::{BagWriter, Compression, Qos, WriterOptions};
    use sextant_msgs::builtin_interfaces::Time;
    use sextant_msgs::sensor_msgs::Image;
    use sextant_msgs::std_msgs::Header;
    let dir = tempfile::tempdir().expect("tempdir");
    let qos = Qos { reliable: true, transient_local: false, depth: 10 };
    let write = |path: &Path, encoding: &str, bytes_per_px: u32| {
        let mut w = BagWriter::create(path, &WriterOptions { compression: Compression::Zstd, chunk_size: 4 << 20 })
            .expect("bag");
        w.add_topic::<Image>("/star_tracker/image", qos).expect("topic");
        for k in 0..3 {
            let img = Image {
                header: Header { stamp: Time { sec: k, nanosec: 0 }, frame_id: "star_tracker".into() },
                height: 16,
                width: 16,
                encoding: encoding.into(),
                is_bigendian: 0,
                step: 16 * bytes_per_px,
                data: vec![7; (16 * 16 * bytes_per_px) as usize],
            };
            w.write("/star_tracker/image", qos, k as u64 * 1_000_000_000, &img).expect("write");
        }
        w.finish().expect("finish");
    };
    let rgb = dir.path().join("rgb.mcap");
    write(&rgb, "rgb8", 3);
    let out = dir.path().join("eval");
    let o =
        sextant(&["eval", rgb.to_str().expect("utf-8"), "--algorithms", "cog", "--out", out.to_str().expect("utf-8")]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("every one of the 3 frames was refused") && e.contains("'rgb8' is not supported"), "{e}");
    // Flip four bits in the middle of the one chunk: the chunk's CRC fails, and the error says so.
    let mono = dir.path().join("mono.mcap");
    write(&mono, "mono16", 2);
    let mut bytes = std::fs::read(&mono).expect("read");
    // The records after the 8-byte magic: opcode, u64 length, body; the chunk's opcode is 0x06.
    let mut pos = 8;
    let chunk = loop {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("8 bytes")) as usize;
        if bytes[pos] == 0x06 {
            break (pos + 9, len);
        }
        pos += 9 + len;
    };
    let mid = chunk.0 + chunk.1 / 2;
    for k in 0..4 {
        bytes[mid + 7 * k] ^= 0x10;
    }
    std::fs::write(&mono, &bytes).expect("write");
    let o = sextant(&["eval", mono.to_str().expect("utf-8"), "--out", out.to_str().expect("utf-8")]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("no sensor_msgs/msg/Image frames: the file is damaged") && e.contains("damaged chunk"), "{e}");
}

/// A reader that closes the pipe before `sextant` writes (`sextant … | head -1`) ends it
/// quietly with status 141, as SIGPIPE ends a Unix tool, not with a panic and a backtrace.
#[test]
fn a_closed_stdout_ends_quietly_with_status_141() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_sextant"))
        .args(["montecarlo", "--runs", "200", "--out", &std::env::temp_dir().join("sextant-epipe").to_string_lossy()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("sextant runs");
    drop(child.stdout.take()); // the reader goes away before the first line
    let out = child.wait_with_output().expect("exit");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!((out.status.code(), out.status.signal()), (Some(141), None), "{err}");
}
