//! The fuzz corpus (issue 31): more than 10,000 malformed inputs, generated from a fixed seed,
//! through every door a user's file or flag comes in by:
//!
//! | kind | cases | what reads them | generated from |
//! |---|---|---|---|
//! | images | 4,200 | `imageio::decode_image`, then (when decoded, ≤ 4 Mpx) frame characterisation and detection as `sextant detect` does | PNG 8/16-bit and RGB, JPEG, TIFF, FITS (BITPIX 8, 16, −32, 64): byte flips, cuts, header values from a list of hostile ones (PNG sizes with their CRC fixed, FITS cards), garbage |
//! | camera files | 2,600 | `load_camera_file`, then a frame rendered and detected when the camera is ≤ 4 Mpx | the default camera at 128×96: every leaf set to hostile values, keys deleted or invented, tables emptied, text flipped or cut |
//! | campaign files | 2,000 | `Plan::from_toml` (what `--dry-run` does), then run 0's configuration | four campaigns (grid of values, `range`/`steps`, `sky_grid`, random sample), mutated the same way |
//! | bags | 1,500 | `Recording::load` (what `sextant eval` reads first) | a 3-frame MCAP (zstd and uncompressed): byte flips, cuts, zeroed and repeated spans |
//! | flags | 400 | the `sextant` binary, as a process | hostile values for every subcommand's numeric and list flags |
//!
//! Asserted for every case: no panic (in-process cases under `catch_unwind`; a process's stderr
//! has no "panicked"), no abort (the in-process corpus runs in a child process under a 4 GiB
//! address-space cap: an abort or allocation failure kills it, and the parent names the last case
//! it started), no case over 10 s, the child's peak resident memory under 2 GB, and a refusal
//! text for every refusal: a sentence (≥ 12 characters), without the words of the generic errors
//! issue 31 found ("wanted exactly 1 element", "did not match any variant", "failed to fill whole
//! buffer", "capacity overflow").
//!
//! Regenerate nothing: the corpus is a function of `SEED`; a change that makes a case fail names
//! it (kind, index, mutation) so it can be reproduced with `FUZZ_ONLY=kind:index`.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use rand::{Rng, RngCore};
use sextant_core::rng::stream;
use std::io::{BufRead, BufReader, Write};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const SEED: u64 = 31;
const CASE_LIMIT: Duration = Duration::from_secs(10);
const PEAK_RSS_LIMIT_KB: u64 = 2 << 20;
const ADDRESS_SPACE_CAP: &str = "4294967296";
const CHILD: &str = "in_process_corpus";
const BAD_WORDS: [&str; 4] =
    ["wanted exactly 1 element", "did not match any variant", "failed to fill whole buffer", "capacity overflow"];

/// Runs the in-process corpus in a child (this test binary, its one ignored test) under the
/// address-space cap and checks what it reports.
#[test]
fn malformed_inputs_are_refused_with_a_sentence_and_crash_nothing() {
    let exe = std::env::current_exe().unwrap();
    let mut cmd = if Path::new("/usr/bin/prlimit").exists() {
        let mut c = Command::new("/usr/bin/prlimit");
        c.arg(format!("--as={ADDRESS_SPACE_CAP}")).arg(&exe);
        c
    } else {
        Command::new(&exe)
    };
    let mut child = cmd
        .args([CHILD, "--exact", "--ignored", "--nocapture", "--test-threads=1"])
        .env("SEXTANT_FUZZ_CHILD", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let out = BufReader::new(child.stdout.take().unwrap());
    let (mut last_started, mut summary, mut failures) = (String::new(), None, Vec::new());
    for line in out.lines() {
        let line = line.unwrap();
        if let Some(c) = line.strip_prefix("START ") {
            last_started = c.to_string();
        } else if let Some(f) = line.strip_prefix("FAIL ") {
            failures.push(f.to_string());
        } else if let Some(s) = line.strip_prefix("SUMMARY ") {
            summary = Some(s.to_string());
        }
    }
    let status = child.wait().unwrap();
    assert!(failures.is_empty(), "{} failing case(s):\n{}", failures.len(), failures.join("\n"));
    let summary = summary.unwrap_or_else(|| {
        panic!("the corpus child died ({status}) during case {last_started}: an abort or allocation failure")
    });
    assert!(status.success(), "{status}: {summary}");
    eprintln!("fuzz corpus: {summary}");
    let field = |name: &str| -> u64 {
        summary
            .split_whitespace()
            .find_map(|w| w.strip_prefix(&format!("{name}=")))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no {name} in {summary}"))
    };
    assert!(field("cases") >= 10_000, "{summary}");
    assert!(
        field("refused") > 5_000 && field("accepted") > 100,
        "a corpus that refuses or accepts everything proves little: {summary}"
    );
    assert!(field("peak_rss_kb") < PEAK_RSS_LIMIT_KB, "{summary}");
}

/// The in-process corpus; run by the test above (alone it proves nothing about aborts).
#[test]
#[ignore = "run by malformed_inputs_are_refused_with_a_sentence_and_crash_nothing under a memory cap"]
fn in_process_corpus() {
    let dir = tempfile::tempdir().unwrap();
    let only = std::env::var("FUZZ_ONLY").ok();
    let mut tally = Tally::default();
    let mut stdout = std::io::stdout().lock();
    let mut run = |kind: &str, index: usize, what: &str, case: &mut dyn FnMut() -> Result<(), String>| {
        let name = format!("{kind}:{index}");
        if only.as_deref().is_some_and(|o| o != name) {
            return;
        }
        let _ = writeln!(stdout, "START {name} ({what})");
        let _ = stdout.flush();
        let t0 = Instant::now();
        let outcome = catch_unwind(AssertUnwindSafe(&mut *case));
        let dt = t0.elapsed();
        tally.cases += 1;
        let fail = match outcome {
            Err(p) => Some(format!("panicked: {}", panic_text(&p))),
            Ok(_) if dt > CASE_LIMIT => Some(format!("took {:.1} s", dt.as_secs_f64())),
            Ok(Ok(())) => {
                tally.accepted += 1;
                None
            }
            Ok(Err(e)) => {
                tally.refused += 1;
                refusal_problem(&e)
            }
        };
        if let Some(f) = fail {
            let _ = writeln!(stdout, "FAIL {name} ({what}): {f}");
        }
    };
    images(&mut run);
    cameras(&mut run, dir.path());
    campaigns(&mut run);
    bags(&mut run, dir.path());
    let _ = writeln!(
        stdout,
        "SUMMARY cases={} refused={} accepted={} peak_rss_kb={}",
        tally.cases,
        tally.refused,
        tally.accepted,
        peak_rss_kb()
    );
}

/// The command-line flags, each as a `sextant` process.
#[test]
fn hostile_flags_are_refused_by_the_binary_without_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let database = format!("{out}/benchmark.db");
    let values =
        ["nan", "inf", "-inf", "-1", "0", "1e400", "18446744073709551616", "x", "", "1:2", "0:5:0", "5:0:1", ",,"];
    let flags: [(&[&str], &str); 35] = [
        (&["render", "--ra", "10", "--dec", "10"], "--mag-limit"),
        (&["render", "--dec", "10"], "--ra"),
        (&["render", "--ra", "10"], "--dec"),
        (&["render", "--ra", "10", "--dec", "10"], "--roll"),
        (&["render", "--ra", "10", "--dec", "10"], "--epoch"),
        (&["render", "--ra", "10", "--dec", "10"], "--rate"),
        (&["render", "--ra", "10", "--dec", "10"], "--algorithm"),
        (&["render", "--ra", "10", "--dec", "10"], "--seed"),
        (&["solve", "--benchmark", "1"], "--false-stars"),
        (&["solve", "--benchmark", "1"], "--rate-deg-s"),
        (&["solve", "--benchmark", "1"], "--seed"),
        (&["solve", "--benchmark", "1"], "--epoch"),
        (&["solve"], "--benchmark"),
        (&["solve", "--stars", "/nonexistent.csv"], "--sigma-px"),
        (&["solve", "/nonexistent.png"], "--fov-deg"),
        (&["montecarlo", "--runs", "10", "--no-plots"], "--mags"),
        (&["montecarlo", "--mags", "5", "--no-plots"], "--runs"),
        (&["montecarlo", "--runs", "10", "--mags", "5", "--no-plots"], "--seed"),
        (&["montecarlo", "--runs", "10", "--mags", "5", "--no-plots"], "--window-size"),
        (&["montecarlo", "--runs", "10", "--mags", "5", "--no-plots"], "--psf-sigma"),
        (&["montecarlo", "--runs", "10", "--mags", "5", "--no-plots"], "--bits"),
        (&["montecarlo", "--runs", "10", "--mags", "5", "--no-plots"], "--gain"),
        (&["montecarlo", "--runs", "10", "--mags", "5", "--no-plots"], "--read-noise"),
        (&["montecarlo", "--runs", "10", "--mags", "5", "--no-plots"], "--threshold-k"),
        (&["montecarlo", "--runs", "10", "--mags", "5", "--no-plots"], "--sub-grid"),
        (&["montecarlo", "--runs", "10", "--mags", "5", "--no-plots"], "--threads"),
        (&["montecarlo", "--runs", "10", "--mags", "5", "--no-plots"], "--algorithms"),
        (&["detect", "/nonexistent.png"], "--algorithm"),
        (&["eval", "/nonexistent.mcap"], "--algorithms"),
        (&["campaign", "/nonexistent.toml", "--dry-run"], "--shard"),
        (&["calibrate", "/nonexistent.png"], "--fov-deg"),
        (&["heads", "--ticks", "2"], "--azimuth-deg"),
        (&["heads", "--ticks", "2"], "--elevation-deg"),
        (&["heads", "--ticks", "2"], "--seed"),
        (&["heads", "--azimuth-deg", "0"], "--ticks"),
    ];
    let mut failures = Vec::new();
    let mut cases = 0;
    for (k, (base, flag)) in flags.iter().enumerate() {
        for (j, v) in values.iter().enumerate() {
            cases += 1;
            let case_out = format!("{out}/{k}-{j}");
            let mut args: Vec<&str> = base.to_vec();
            args.extend([*flag, v]);
            if !matches!(base[0], "eval" | "campaign" | "calibrate" | "solve") {
                args.extend(["--out", &case_out]);
            }
            // The benchmarks that run share one identification database (built by the first).
            if base.contains(&"--benchmark") || *flag == "--benchmark" {
                args.extend(["--database", &database, "--sweep-out", &case_out]);
            }
            if let Some(f) = run_sextant(&args) {
                failures.push(format!("sextant {}: {f}", args.join(" ")));
            }
        }
    }
    assert!(cases >= 400, "{cases}");
    assert!(failures.is_empty(), "{} of {cases} failing:\n{}", failures.len(), failures.join("\n"));
}

/// `None` when the process refused with a sentence (or ran to success) in time, without a
/// panic; otherwise what was wrong.
fn run_sextant(args: &[&str]) -> Option<String> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_sextant"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > CASE_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            return Some(format!("still running after {} s", CASE_LIMIT.as_secs()));
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    if stderr.contains("panicked") {
        return Some(format!("panicked: {stderr}"));
    }
    match status.code() {
        Some(0) => None,
        Some(1 | 2) => refusal_problem(stderr.trim()).map(|p| format!("{p} (stderr: {stderr})")),
        other => Some(format!("ended by {other:?} (a signal: abort?): {stderr}")),
    }
}

#[derive(Default)]
struct Tally {
    cases: u64,
    refused: u64,
    accepted: u64,
}

/// What is wrong with a refusal's text, if anything.
fn refusal_problem(e: &str) -> Option<String> {
    if e.trim().len() < 12 {
        return Some(format!("refusal too short to say anything: {e:?}"));
    }
    BAD_WORDS.iter().find(|w| e.contains(*w)).map(|w| format!("refusal in generic words ('{w}'): {e}"))
}

fn panic_text(p: &Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default()
}

/// VmHWM of this process, kB.
fn peak_rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.split_whitespace().next().and_then(|n| n.parse().ok()))
        })
        .unwrap_or(0)
}

type Runner<'a> = dyn FnMut(&str, usize, &str, &mut dyn FnMut() -> Result<(), String>) + 'a;

/// A few stars on a background: the seed frame of the image corpus.
fn seed_frame(w: usize, h: usize, max: u16) -> Vec<u16> {
    let mut dn = vec![max / 20; w * h];
    for (k, &(sx, sy)) in [(5.3, 4.7), (20.1, 9.4), (11.6, 18.2)].iter().enumerate() {
        for y in 0..h {
            for x in 0..w {
                let r2 = (x as f64 - sx).powi(2) + (y as f64 - sy).powi(2);
                let v = f64::from(max) * 0.8 / (k + 1) as f64 * (-r2 / 1.2).exp();
                dn[y * w + x] = dn[y * w + x].saturating_add(v as u16);
            }
        }
    }
    dn
}

fn encode(img: image::DynamicImage, format: image::ImageFormat) -> Vec<u8> {
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), format).unwrap();
    out
}

fn fits_card(text: &str) -> Vec<u8> {
    let mut c = text.as_bytes().to_vec();
    c.resize(80, b' ');
    c
}

/// A FITS file of `cards` (values right-aligned as FITS writes them) and data.
fn fits_file(cards: &[(&str, String)], data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    for (k, v) in cards {
        out.extend(fits_card(&format!("{k:<8}= {v:>20}")));
    }
    out.extend(fits_card("END"));
    out.resize(out.len().div_ceil(2880) * 2880, b' ');
    out.extend_from_slice(data);
    out.resize(out.len().div_ceil(2880) * 2880, 0);
    out
}

const HOSTILE_INTS: [&str; 16] = [
    "0",
    "-1",
    "1",
    "2147483648",
    "4294967295",
    "9223372036854775807",
    "-9223372036854775808",
    "6148914691236517206",
    "99999999999999999999",
    "3.5",
    "abc",
    "'text'",
    "1e400",
    "",
    "-0",
    "400000000",
];

fn fits_seed(bitpix: i64, rng: &mut impl RngCore) -> (Vec<(&'static str, String)>, Vec<u8>) {
    let (w, h) = (24usize, 20usize);
    let dn = seed_frame(w, h, 1000);
    let data: Vec<u8> = match bitpix {
        8 => dn.iter().map(|&v| (v / 4) as u8).collect(),
        16 => dn.iter().flat_map(|&v| ((i32::from(v) - 32768) as i16).to_be_bytes()).collect(),
        64 => dn.iter().flat_map(|&v| i64::from(v).to_be_bytes()).collect(),
        _ => dn.iter().flat_map(|&v| (f32::from(v) + 0.25).to_be_bytes()).collect(),
    };
    let mut cards = vec![
        ("SIMPLE", "T".to_string()),
        ("BITPIX", bitpix.to_string()),
        ("NAXIS", "2".to_string()),
        ("NAXIS1", w.to_string()),
        ("NAXIS2", h.to_string()),
    ];
    if bitpix == 16 {
        cards.push(("BZERO", "32768".to_string()));
    }
    if rng.random_bool(0.3) {
        cards.push(("BSCALE", "1.0D0".to_string()));
    }
    (cards, data)
}

fn images(run: &mut Runner) {
    use image::{DynamicImage, ImageBuffer, ImageFormat, Luma};
    let mut rng = stream(SEED, &[1]);
    let (w, h) = (24u32, 20u32);
    let dn16 = seed_frame(w as usize, h as usize, 4000);
    let g16 = DynamicImage::ImageLuma16(ImageBuffer::<Luma<u16>, _>::from_raw(w, h, dn16.clone()).unwrap());
    let g8 = DynamicImage::ImageLuma8(g16.to_luma8());
    let rgb = DynamicImage::ImageRgb8(g16.to_rgb8());
    let rasters = [
        ("png8", encode(g8.clone(), ImageFormat::Png)),
        ("png16", encode(g16.clone(), ImageFormat::Png)),
        ("png-rgb", encode(rgb.clone(), ImageFormat::Png)),
        ("jpeg", encode(rgb, ImageFormat::Jpeg)),
        ("tiff16", encode(g16, ImageFormat::Tiff)),
        ("tiff8", encode(g8, ImageFormat::Tiff)),
    ];
    let mut index = 0;
    let mut case = |run: &mut Runner, what: String, bytes: Vec<u8>| {
        run("image", index, &what, &mut || image_case(&bytes));
        index += 1;
    };
    for (name, seed) in &rasters {
        for k in 0..500 {
            let (what, bytes) = mutate_bytes(name, seed, k, &mut rng);
            case(run, what, bytes);
        }
    }
    // PNG sizes from the header, CRC fixed so the decoder believes them.
    let png = &rasters[0].1;
    for (i, wv) in HOSTILE_INTS.iter().enumerate() {
        for (j, hv) in HOSTILE_INTS.iter().enumerate() {
            let (Ok(wv), Ok(hv)) = (wv.parse::<u32>(), hv.parse::<u32>()) else { continue };
            let mut b = png.clone();
            b[16..20].copy_from_slice(&wv.to_be_bytes());
            b[20..24].copy_from_slice(&hv.to_be_bytes());
            let crc = crc32(&b[12..29]);
            b[29..33].copy_from_slice(&crc.to_be_bytes());
            case(run, format!("png8 IHDR {wv}x{hv} ({i},{j})"), b);
        }
    }
    for bitpix in [8i64, 16, -32, 64] {
        let (cards, data) = fits_seed(bitpix, &mut rng);
        let seed = fits_file(&cards, &data);
        for k in 0..150 {
            let (what, bytes) = mutate_bytes(&format!("fits{bitpix}"), &seed, k, &mut rng);
            case(run, what, bytes);
        }
        // Each card set to each hostile value, and each card left out.
        for c in 1..cards.len() {
            for v in HOSTILE_INTS {
                let mut cc = cards.clone();
                cc[c].1 = v.to_string();
                case(run, format!("fits{bitpix} {} = {v:?}", cc[c].0), fits_file(&cc, &data));
            }
            let mut cc = cards.clone();
            let gone = cc.remove(c).0;
            case(run, format!("fits{bitpix} without {gone}"), fits_file(&cc, &data));
        }
        // Non-ASCII bytes at card starts and inside keywords; no END card; extension HDUs.
        for k in 0..40 {
            let mut b = seed.clone();
            let card = rng.random_range(0..6) * 80;
            let at = card + rng.random_range(0..12);
            b[at] = 0x80 | rng.random::<u8>();
            if k % 4 == 0 {
                let end = b.windows(3).position(|x| x == b"END").unwrap_or(0);
                b[end..end + 3].copy_from_slice(b"ENX");
            }
            case(run, format!("fits{bitpix} high byte at {at}, END kept: {}", k % 4 != 0), b);
        }
        for v in HOSTILE_INTS {
            let mut ext = fits_file(&[("SIMPLE", "T".into()), ("BITPIX", "8".into()), ("NAXIS", "0".into())], &[]);
            let xt = fits_file(
                &[
                    ("XTENSION", "'BINTABLE'".into()),
                    ("BITPIX", "8".into()),
                    ("NAXIS", "2".into()),
                    ("NAXIS1", v.into()),
                    ("NAXIS2", "3".into()),
                    ("PCOUNT", v.into()),
                    ("GCOUNT", "1".into()),
                ],
                &[1; 64],
            );
            ext.extend(xt);
            ext.extend(seed.clone());
            case(run, format!("fits{bitpix} after a table with NAXIS1 = PCOUNT = {v:?}"), ext);
        }
    }
    for k in 0..200 {
        let n = rng.random_range(0..4096);
        let mut b = vec![0u8; n];
        rng.fill_bytes(&mut b);
        if k % 3 == 0 && n >= 9 {
            b[..9].copy_from_slice(b"SIMPLE  =");
        }
        case(run, format!("{n} random bytes"), b);
    }
}

/// One image case: decoded within the default limits, then, when it decodes to at most 4 Mpx,
/// characterised and detected as `sextant detect` does without a camera file.
fn image_case(bytes: &[u8]) -> Result<(), String> {
    use sextant_core::measure::characterise::characterise;
    use sextant_core::measure::detect::{detect, DetectionConfig};
    use sextant_pipeline::imageio::{decode_image, ReadLimits};
    let img = decode_image(bytes, &ReadLimits::default(), "case").map_err(|e| format!("{e:#}"))?;
    if img.frame.dn.len() <= 4 << 20 {
        let base = DetectionConfig::default();
        let c = characterise(&img.frame, img.bits, 15.0, &base);
        detect(&img.frame, &c.model, &c.detection).map_err(|e| format!("detect: {e:#}"))?;
    }
    Ok(())
}

/// A mutation of `seed` (kind `k` of a cycle): byte flips, a cut, a zeroed or repeated span.
fn mutate_bytes(name: &str, seed: &[u8], k: usize, rng: &mut impl RngCore) -> (String, Vec<u8>) {
    let mut b = seed.to_vec();
    let n = b.len();
    let what = match k % 5 {
        0 | 1 => {
            let flips = rng.random_range(1..=8);
            for _ in 0..flips {
                let at = rng.random_range(0..n);
                b[at] ^= 1 << rng.random_range(0..8);
            }
            format!("{name}: {flips} bit flips")
        }
        2 => {
            let at = rng.random_range(0..n);
            b.truncate(at);
            format!("{name}: cut at {at} of {n}")
        }
        3 => {
            let at = rng.random_range(0..n);
            let len = rng.random_range(1..=64.min(n - at));
            b[at..at + len].fill(0xFF * u8::from(rng.random_bool(0.5)));
            format!("{name}: {len} bytes set at {at}")
        }
        _ => {
            let at = rng.random_range(0..n);
            let len = rng.random_range(1..=256.min(n - at));
            let span = b[at..at + len].to_vec();
            let to = rng.random_range(0..n);
            b.splice(to..to, span);
            format!("{name}: {len} bytes from {at} repeated at {to}")
        }
    };
    (what, b)
}

/// The CRC-32 of PNG chunks (ISO 3309).
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 == 1 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

const HOSTILE_VALUES: [&str; 22] = [
    "0",
    "-1",
    "1",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "1e-320",
    "0.5",
    "\"text\"",
    "\"\"",
    "true",
    "[]",
    "[1, 2]",
    "{}",
    "{ model = \"none\", k1 = 0.1 }",
    "\"upside_down\"",
    "100000",
];

/// Every `key = value` line of a TOML text and the table it is in: the places the text
/// mutations write.
fn toml_leaves(text: &str) -> Vec<usize> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.contains(" = ") && !l.trim_start().starts_with('['))
        .map(|(i, _)| i)
        .collect()
}

/// A mutation of a TOML text: a leaf set to a hostile value, a leaf deleted, an unknown key
/// added, a table emptied, or the text flipped or cut.
fn mutate_toml(name: &str, text: &str, k: usize, rng: &mut impl RngCore) -> (String, String) {
    let lines: Vec<&str> = text.lines().collect();
    let leaves = toml_leaves(text);
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let what = match k % 6 {
        0 | 1 => {
            let li = leaves[rng.random_range(0..leaves.len())];
            let key = out[li].split(" = ").next().unwrap_or("").to_string();
            let v = HOSTILE_VALUES[rng.random_range(0..HOSTILE_VALUES.len())];
            out[li] = format!("{key} = {v}");
            format!("{name}: {} under {}", out[li], table_of(&lines, li))
        }
        2 => {
            let li = leaves[rng.random_range(0..leaves.len())];
            let gone = out.remove(li);
            format!("{name}: without `{gone}` under {}", table_of(&lines, li))
        }
        3 => {
            let li = leaves[rng.random_range(0..leaves.len())];
            out.insert(li, "unheard_of_key = 1".into());
            format!("{name}: an unknown key under {}", table_of(&lines, li))
        }
        4 => {
            // Empty a table: drop every leaf line after one header until the next header.
            let headers: Vec<usize> = (0..out.len()).filter(|&i| out[i].starts_with('[')).collect();
            match headers.get(rng.random_range(0..headers.len().max(1))) {
                Some(&hi) => {
                    let end = (hi + 1..out.len()).find(|&i| out[i].starts_with('[')).unwrap_or(out.len());
                    let header = out[hi].clone();
                    out.drain(hi + 1..end);
                    format!("{name}: {header} emptied")
                }
                None => {
                    out.clear();
                    format!("{name}: emptied")
                }
            }
        }
        _ => {
            let mut b = text.as_bytes().to_vec();
            let (what, bytes) = mutate_bytes(name, &b, rng.random_range(0..5), rng);
            b = bytes;
            return (what, String::from_utf8_lossy(&b).into_owned());
        }
    };
    (what, out.join("\n") + "\n")
}

fn table_of(lines: &[&str], li: usize) -> String {
    lines[..li].iter().rev().find(|l| l.starts_with('[')).map_or("the top level".to_string(), |l| l.to_string())
}

/// The default camera at 128×96, as a camera file (every table written out).
fn camera_seed() -> String {
    let mut model = sextant_core::sim::frame::FrameModel::default();
    model.camera.width_px = 128;
    model.camera.height_px = 96;
    model.camera.distortion =
        sextant_core::camera::Distortion::BrownConrady { k1: -0.01, k2: 0.0, k3: 0.0, p1: 0.0, p2: 0.0 };
    toml::to_string(&model).unwrap()
}

fn cameras(run: &mut Runner, dir: &Path) {
    let mut rng = stream(SEED, &[2]);
    let seed = camera_seed();
    let path = dir.join("camera.toml");
    let leaves = toml_leaves(&seed);
    let lines: Vec<&str> = seed.lines().collect();
    let mut index = 0;
    // Every leaf at every hostile value.
    for &li in &leaves {
        let key = lines[li].split(" = ").next().unwrap_or("");
        for v in HOSTILE_VALUES {
            let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
            out[li] = format!("{key} = {v}");
            let text = out.join("\n");
            let what = format!("camera: {key} = {v} under {}", table_of(&lines, li));
            run("camera", index, &what, &mut || camera_case(&path, &text));
            index += 1;
        }
    }
    while index < 2600 {
        let (what, text) = mutate_toml("camera", &seed, index, &mut rng);
        run("camera", index, &what, &mut || camera_case(&path, &text));
        index += 1;
    }
}

/// One camera file: loaded as `--camera` loads it, then (at most 4 Mpx) a frame rendered with
/// its three stars and detected with the file's instrument.
fn camera_case(path: &PathBuf, text: &str) -> Result<(), String> {
    use sextant_core::measure::detect::{detect, DetectionConfig};
    use sextant_core::sim::frame::{FixedPattern, PixelStar};
    std::fs::write(path, text).map_err(|e| e.to_string())?;
    let model = sextant_pipeline::load_camera_file(path).map_err(|e| format!("{e:#}"))?;
    let pixels = u64::from(model.camera.width_px) * u64::from(model.camera.height_px);
    if pixels <= 4 << 20 {
        let (w, h) = (f64::from(model.camera.width_px), f64::from(model.camera.height_px));
        let stars: Vec<PixelStar> = [(0.3, 0.4, 20_000.0), (0.7, 0.5, 5_000.0), (0.5, 0.8, 1_000.0)]
            .iter()
            .map(|&(x, y, flux_dn)| PixelStar { x_px: x * w, y_px: y * h, flux_dn, smear_px: [0.0; 2] })
            .collect();
        let frame = model.render(&stars, &FixedPattern::new(&model), 1, 0).map_err(|e| format!("render: {e:#}"))?;
        detect(&frame, &model.instrument(), &DetectionConfig::default()).map_err(|e| format!("detect: {e:#}"))?;
    }
    Ok(())
}

const CAMPAIGNS: [&str; 4] = [
    "seed = 7\nrepeats = 2\n[base]\nalgorithm = \"gauss_fit\"\nmag_limit = 6.5\n[base.model.camera]\nwidth_px = 256\nheight_px = 256\n[[axis]]\nfield = \"model.exposure_s\"\nvalues = [0.05, 0.1, 0.2]\n[[axis]]\nfield = \"algorithm\"\nvalues = [\"cog\", \"gauss_fit\"]\n",
    "[base]\nrate_deg_s = 0.5\n[[axis]]\nfield = \"rate_deg_s\"\nrange = [0.0, 2.0]\nsteps = 5\n[[axis]]\nfield = \"model.sensor.read_noise_e\"\nvalues = [50.0, 108.0]\n",
    "[base]\nmag_limit = 6.0\n[[axis]]\nfield = \"attitude\"\nsky_grid = 12\n",
    "sample = \"random\"\nruns = 50\nseed = 3\n[base]\nattitude = { ra_deg = 10.0, dec_deg = -20.0, roll_deg = 5.0 }\n[[axis]]\nfield = \"detection.detect_k_sigma\"\nrange = [3.0, 6.0]\n[[axis]]\nfield = \"rate_axis\"\nvalues = [\"boresight\", \"cross_boresight\"]\n",
];

fn campaigns(run: &mut Runner) {
    let mut rng = stream(SEED, &[3]);
    for index in 0..2000 {
        let seed = CAMPAIGNS[index % CAMPAIGNS.len()];
        let (what, text) = if index < CAMPAIGNS.len() {
            ("campaign: as written".to_string(), seed.to_string())
        } else {
            mutate_toml("campaign", seed, index / 4, &mut rng)
        };
        run("campaign", index, &what, &mut || {
            let plan = sextant_campaign::plan::Plan::from_toml(&text).map_err(|e| format!("{e:#}"))?;
            plan.run(plan.runs().saturating_sub(1)).map_err(|e| format!("last run: {e:#}"))?;
            Ok(())
        });
    }
}

/// A 3-frame bag of 64×48 frames, zstd-compressed or not.
fn bag_seed(path: &Path, compression: sextant_bag::Compression) -> Vec<u8> {
    use sextant_msgs::builtin_interfaces::Time;
    use sextant_msgs::std_msgs::Header;
    let opts = sextant_bag::WriterOptions { compression, chunk_size: 8 << 10 };
    let mut w = sextant_bag::BagWriter::create(path, &opts).unwrap();
    let qos = sextant_bag::Qos { reliable: true, transient_local: false, depth: 10 };
    w.add_topic::<sextant_msgs::sensor_msgs::Image>("/star_tracker/image", qos).unwrap();
    for k in 0..3u32 {
        let dn = seed_frame(64, 48, 1023);
        let frame = sextant_core::image::Frame { width: 64, height: 48, dn };
        let header = Header { stamp: Time { sec: k as i32, nanosec: 0 }, frame_id: "star_tracker".into() };
        let img = sextant_pipeline::convert::image_from_frame(&frame, header);
        w.write("/star_tracker/image", qos, u64::from(k) * 1_000_000_000, &img).unwrap();
    }
    w.finish().unwrap();
    std::fs::read(path).unwrap()
}

fn bags(run: &mut Runner, dir: &Path) {
    let mut rng = stream(SEED, &[4]);
    let seeds = [
        ("bag-zstd", bag_seed(&dir.join("seed-zstd.mcap"), sextant_bag::Compression::Zstd)),
        ("bag-none", bag_seed(&dir.join("seed-none.mcap"), sextant_bag::Compression::None)),
    ];
    let path = dir.join("case.mcap");
    for index in 0..1500 {
        let (name, seed) = &seeds[index % 2];
        let (what, bytes) = mutate_bytes(name, seed, index / 2, &mut rng);
        run("bag", index, &what, &mut || {
            std::fs::write(&path, &bytes).map_err(|e| e.to_string())?;
            let bag = sextant_pipeline::replay::Recording::load(&path, None, &|| ()).map_err(|e| format!("{e:#}"))?;
            bag.instrument().map_err(|e| format!("{e:#}"))?;
            Ok(())
        });
    }
}
