//! Real night-sky photographs (tests/data/real-sky: 13 JPEGs of other cameras, no truth file)
//! against cedar-solve's answers (tests/data/real-sky/reference.csv, made by cedar-solve 0.5
//! with no hint; see its README). Nothing here was rendered by Sextant.
//!
//! - `sextant solve IMAGE --fov-deg F` (F = cedar's field rounded to a whole degree) solves the 11
//!   images cedar solves, boresight within 0.1° of cedar's, field of view within 2 %.
//! - `sextant solve IMAGE` with no hint solves at least as many as cedar-solve with no hint
//!   (all 11) and no wrong one.
//! - The two obstructed images cedar-solve leaves unsolved (`roof.jpg`, `tree.jpg`) are not
//!   therefore unsolvable: tetra3rs (its own Gaia catalog, on the centroids of `sextant detect`,
//!   tests/data/real-sky/tetra3rs.csv, `scripts/tetra3rs_real_sky.py`) solves both. For them
//!   Sextant must say "no attitude" or agree with tetra3rs within 0.1°: never a third answer.
//! - `sextant detect` writes one CSV per image with the documented header.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/real-sky")
}

fn sextant(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sextant")).args(args).output().expect("sextant runs")
}

struct Reference {
    image: String,
    answer: Option<(f64, f64, f64)>,
    /// tetra3rs' boresight, for the images cedar-solve does not solve.
    second_opinion: Option<(f64, f64)>,
}

fn references() -> Vec<Reference> {
    let text = std::fs::read_to_string(data().join("reference.csv")).expect("reference.csv");
    let tetra3rs = std::fs::read_to_string(data().join("tetra3rs.csv")).expect("tetra3rs.csv");
    let second = |image: &str| {
        tetra3rs
            .lines()
            .skip(1)
            .map(|l| l.split(',').collect::<Vec<_>>())
            .find(|f| f[0] == image && !f[1].is_empty())
            .map(|f| (f[1].parse::<f64>().expect("ra"), f[2].parse::<f64>().expect("dec")))
    };
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let answer = (!f[3].is_empty())
                .then(|| (f[3].parse().expect("ra"), f[4].parse().expect("dec"), f[6].parse().expect("fov")));
            Reference { image: f[0].to_string(), answer, second_opinion: second(f[0]) }
        })
        .collect()
}

fn separation_deg(ra1: f64, dec1: f64, ra2: f64, dec2: f64) -> f64 {
    let (r1, d1, r2, d2) = (ra1.to_radians(), dec1.to_radians(), ra2.to_radians(), dec2.to_radians());
    (d1.sin() * d2.sin() + d1.cos() * d2.cos() * (r1 - r2).cos()).clamp(-1.0, 1.0).acos().to_degrees()
}

/// `(ra, dec, fov)` from `sextant solve`'s output.
fn parse(out: &str) -> (f64, f64, f64) {
    let num_after = |key: &str| -> f64 {
        let at = out.find(key).unwrap_or_else(|| panic!("'{key}' in {out}")) + key.len();
        out[at..]
            .trim_start()
            .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
            .next()
            .expect("number")
            .parse()
            .expect("number")
    };
    (num_after("boresight RA"), num_after("°, Dec"), num_after("field of view"))
}

fn check_all(hint: bool, cache: &Path) -> (usize, Vec<String>) {
    let mut solved = 0;
    let mut problems = Vec::new();
    for r in references() {
        let path = data().join(&r.image);
        let fov_hint = r.answer.map(|a| a.2.round()).unwrap_or(15.0).to_string();
        let mut args = vec!["solve", path.to_str().expect("utf-8"), "--database", cache.to_str().expect("utf-8")];
        if hint {
            args.extend(["--fov-deg", fov_hint.as_str()]);
        }
        let o = sextant(&args);
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        match (r.answer, o.status.success()) {
            (Some((ra, dec, fov)), true) => {
                let (sra, sdec, sfov) = parse(&out);
                let sep = separation_deg(ra, dec, sra, sdec);
                if sep < 0.1 && (sfov / fov - 1.0).abs() < 0.02 {
                    solved += 1;
                } else {
                    problems.push(format!("{}: {sep:.3}° from cedar-solve, field {sfov:.3}° vs {fov:.3}°", r.image));
                }
            }
            (Some(_), false) => problems.push(format!("{}: not solved: {err}", r.image)),
            (None, true) => {
                let (sra, sdec, _) = parse(&out);
                let agrees = r.second_opinion.is_some_and(|(ra, dec)| separation_deg(ra, dec, sra, sdec) < 0.1);
                if !agrees {
                    problems.push(format!("{}: RA {sra} Dec {sdec}, which tetra3rs does not confirm", r.image));
                }
            }
            (None, false) => {
                assert!(err.contains("no attitude"), "{}: {err}", r.image);
            }
        }
    }
    (solved, problems)
}

#[test]
fn real_photographs_solve_like_cedar_solve_with_a_field_hint() {
    let cache = tempfile::tempdir().expect("tempdir");
    let (solved, problems) = check_all(true, cache.path());
    assert!(solved == 11 && problems.is_empty(), "{solved} solved; {problems:#?}");
}

#[test]
fn real_photographs_solve_with_no_hint_at_all() {
    let cache = tempfile::tempdir().expect("tempdir");
    let (solved, problems) = check_all(false, cache.path());
    // cedar-solve with no hint solves 11 (its answers are the reference): at least as many, and
    // never a wrong attitude for any image.
    assert!(solved >= 11, "{solved} solved; {problems:#?}");
    assert!(problems.iter().all(|p| p.contains("not solved")), "{problems:#?}");
}

#[test]
fn detect_writes_one_csv_per_real_image() {
    let out = tempfile::tempdir().expect("tempdir");
    let images = ["orion_belt.jpg", "pleiades.jpg"].map(|i| data().join(i));
    let mut args = vec!["detect", "--out", out.path().to_str().expect("utf-8")];
    args.extend(images.iter().map(|p| p.to_str().expect("utf-8")));
    let o = sextant(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("2 image(s), detection and centroiding"), "{stdout}");
    for stem in ["orion_belt", "pleiades"] {
        let csv = std::fs::read_to_string(out.path().join(format!("{stem}.csv"))).expect("csv");
        let mut lines = csv.lines();
        assert_eq!(lines.next(), Some("x_px,y_px,flux_dn,magnitude,snr,flags"));
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert!(rows.len() > 30, "{stem}: {} detections", rows.len());
        // Every row has six fields, pixel coordinates on the 512x512 image, integer flags.
        for r in &rows {
            assert_eq!(r.len(), 6, "{r:?}");
            let (x, y): (f64, f64) = (r[0].parse().expect("x"), r[1].parse().expect("y"));
            assert!((-0.5..511.5).contains(&x) && (-0.5..511.5).contains(&y), "{r:?}");
            r[5].parse::<u32>().expect("flags");
        }
        // Clean detections carry a flux.
        assert!(rows.iter().any(|r| r[5] == "0" && !r[2].is_empty()));
    }
}

/// `(before, after)` residual RMS and the edge-to-edge field of `sextant calibrate`'s output.
fn calibration_summary(out: &str) -> (f64, f64, f64) {
    let nums = |prefix: &str| -> Vec<f64> {
        let l = out.lines().find(|l| l.starts_with(prefix)).unwrap_or_else(|| panic!("'{prefix}' in {out}"));
        l.split(|c: char| c.is_whitespace() || c == '°').filter_map(|t| t.parse().ok()).collect()
    };
    let r = nums("residuals: RMS");
    (r[0], r[1], nums("field of view")[0])
}

/// `sextant calibrate` on every solved photograph: the fitted camera leaves smaller residuals
/// than the pinhole, and its field across the width agrees with cedar-solve's within 0.2 %.
/// The three 1280x960 frames of one camera calibrated together agree within 0.2 % too.
#[test]
fn calibration_of_real_photographs_cuts_residuals_and_matches_cedar_solve_field() {
    let cache = tempfile::tempdir().expect("tempdir");
    let dir = tempfile::tempdir().expect("tempdir");
    let calibrate = |images: &[&str]| -> (f64, f64, f64) {
        let out_file = dir.path().join("camera.toml");
        let mut args = vec!["calibrate", "--database", cache.path().to_str().expect("utf-8")];
        let paths: Vec<String> = images.iter().map(|i| data().join(i).to_str().expect("utf-8").to_string()).collect();
        args.extend(paths.iter().map(String::as_str));
        args.extend(["--out", out_file.to_str().expect("utf-8")]);
        let o = sextant(&args);
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(o.status.success(), "{images:?}: {out}{}", String::from_utf8_lossy(&o.stderr));
        let file = std::fs::read_to_string(&out_file).expect("camera file");
        assert!(
            file.starts_with("# sextant calibrate") && file.contains("[camera]") && file.contains("[sensor]"),
            "{file}"
        );
        calibration_summary(&out)
    };
    let mut report = Vec::new();
    for r in references() {
        let Some((_, _, fov)) = r.answer else { continue };
        let (before, after, edge) = calibrate(&[&r.image]);
        let ok = after <= before && (edge / fov - 1.0).abs() < 0.002;
        report.push(format!(
            "{}: RMS {before:.3} -> {after:.3} px, field {edge:.4}° vs {fov:.3}° {}",
            r.image,
            if ok { "" } else { "FAIL" }
        ));
    }
    assert!(report.iter().all(|l| !l.ends_with("FAIL")), "{report:#?}");
    let (before, after, edge) = calibrate(&["jan1_g90_e100ms.jpg", "jan1_g90_e50ms.jpg", "test_5mp_g100_e50ms.jpg"]);
    assert!(after < before && (edge / 10.951 - 1.0).abs() < 0.002, "{before} -> {after}, {edge}");
}

/// The catalog is compiled in: `sextant solve` works from a directory with no `data/` in it.
#[test]
fn solve_runs_from_any_directory() {
    let elsewhere = tempfile::tempdir().expect("tempdir");
    let image = data().join("orion_belt.jpg");
    let o = Command::new(env!("CARGO_BIN_EXE_sextant"))
        .current_dir(elsewhere.path())
        .args(["solve", image.to_str().expect("utf-8"), "--fov-deg", "10"])
        .output()
        .expect("sextant runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (ra, dec, _) = parse(&String::from_utf8_lossy(&o.stdout));
    assert!(separation_deg(ra, dec, 84.010, -0.770) < 0.1, "{ra} {dec}");
}

/// FITS written by astropy (an independent writer: BZERO unsigned 16-bit in the primary HDU;
/// float32 DN in an IMAGE extension after an empty primary) and 16-bit TIFF written by Pillow
/// give the detections of the PNG they were made from, row order included; an 8-bit PNG of it
/// (Pillow) reads as 8-bit and keeps its bright stars. Needs `pip install astropy pillow`.
#[test]
fn fits_from_astropy_detects_like_the_png() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path().to_str().expect("utf-8");
    let o = sextant(&["render", "--ra", "83.8", "--dec", "-5.4", "--out", d]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/interop/write_formats.py");
    let png = dir.path().join("frame.png");
    let w = Command::new("python3").arg(&script).arg(&png).arg(dir.path()).output().expect("python3");
    assert!(
        w.status.success(),
        "write_formats.py (pip install astropy pillow): {}",
        String::from_utf8_lossy(&w.stderr)
    );
    let camera = dir.path().join("camera.toml");
    let detect = |image: &Path, sub: &str| -> Vec<Vec<f64>> {
        let out = dir.path().join(sub);
        let o = sextant(&[
            "detect",
            image.to_str().expect("utf-8"),
            "--camera",
            camera.to_str().expect("utf-8"),
            "--out",
            out.to_str().expect("utf-8"),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let stem = image.file_stem().expect("stem").to_str().expect("utf-8");
        std::fs::read_to_string(out.join(format!("{stem}.csv")))
            .expect("csv")
            .lines()
            .skip(1)
            .filter(|l| !l.contains(",,"))
            .map(|l| l.split(',').take(2).map(|v| v.parse().expect("number")).collect())
            .collect()
    };
    let from_png = detect(&png, "png");
    assert!(from_png.len() > 100, "{} detections", from_png.len());
    assert_eq!(detect(&dir.path().join("uint16.fits"), "u16"), from_png);
    assert_eq!(detect(&dir.path().join("float32_ext.fits"), "f32"), from_png);
    assert_eq!(detect(&dir.path().join("frame16.tiff"), "tiff"), from_png);
    // 8-bit: without a camera file the model is estimated; the bright stars are all there.
    let eight = dir.path().join("frame8.png");
    let o = sextant(&["detect", eight.to_str().expect("utf-8"), "--out", d]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success() && text.contains("1024x1024 8-bit"), "{text}");
    let csv = std::fs::read_to_string(dir.path().join("frame8.csv")).expect("csv");
    let found: Vec<(f64, f64)> = csv
        .lines()
        .skip(1)
        .filter(|l| !l.contains(",,"))
        .map(|l| {
            let v: Vec<f64> = l.split(',').take(2).map(|x| x.parse().expect("number")).collect();
            (v[0], v[1])
        })
        .collect();
    for p in &from_png[..20] {
        let near = found.iter().map(|q| (p[0] - q.0).hypot(p[1] - q.1)).fold(f64::INFINITY, f64::min);
        assert!(near < 0.5, "a bright star at {p:?} is {near} px from any 8-bit detection");
    }
}
