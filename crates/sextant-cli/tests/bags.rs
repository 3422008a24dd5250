//! Bags end to end: the live graph recorded by `recorder` (stopped by SIGINT), read back by two
//! independent Python readers (rosbags, mcap + mcap-ros2-support) with the right values, evaluated
//! by `sextant eval` with the live evaluator's numbers; a bag written by rosbags evaluated too;
//! truncated, damaged and empty bags handled without a crash. Inside launch-scripts/isolated.
//! The Rerun bridge's `--save` and `--connect` outputs are read with the Rerun SDK.
//! Needs `pip install rosbags==0.11.9 mcap==1.6.0 mcap-ros2-support==0.6.0 rerun-sdk==0.36.3`
//! (`.ci/run` does).

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use sextant_bag::{cdr, read_bag, Flow};
use sextant_msgs::sensor_msgs::Image;
use sextant_msgs::sextant::{AttitudeSolution, SkyTruth, StarObservations};
use sextant_testkit::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn python_json(script: &str, args: &[&str]) -> String {
    let out =
        Command::new("python3").arg(workspace_root().join("tests/interop").join(script)).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{script} failed (pip install rosbags==0.11.9 mcap==1.6.0 mcap-ros2-support==0.6.0):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).to_string()
}

fn sextant(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sextant")).args(args).current_dir(workspace_root()).output().unwrap()
}

/// Record 20 frames of the default graph; returns the bag's path.
fn record(dir: &Path, domain: u16) -> PathBuf {
    let bag = dir.join("run.mcap");
    let ros = strings(&["--ros-args"]);
    let mut nodes = vec![NodeProcess::start(
        "recorder",
        "recorder",
        &strings(&["--ros-args", "-p", &format!("output:={}", bag.display())]),
        domain,
        dir,
    )];
    nodes.push(NodeProcess::start(
        "rerun_bridge",
        "rerun_bridge",
        // The raw frame every 4th frame and the stretch as PNG (the eval below keeps the defaults).
        &strings(&["--save", dir.join("live.rrd").to_str().unwrap(), "--raw-every", "4", "--stretched", "png"]),
        domain,
        dir,
    ));
    // Every frame (these tests compare frame for frame), read reliably.
    let mut cen_args = ros.clone();
    cen_args.extend(strings(&["-p", "when_behind:=process_all"]));
    nodes.push(NodeProcess::start("centroider", "centroider", &cen_args, domain, dir));
    nodes.push(NodeProcess::start("attitude_estimator", "attitude_estimator", &ros, domain, dir));
    nodes.push(NodeProcess::start("evaluator", "evaluator", &ros, domain, dir));
    // Three image readers: the centroider, the recorder and the Rerun bridge.
    let mut sim = NodeProcess::start(
        "sky_simulator",
        "sky_simulator",
        &strings(&["--ros-args", "-p", "frames:=20", "-p", "wait_for_subscribers:=3"]),
        domain,
        dir,
    );
    assert!(wait_until(Duration::from_secs(60), || matches!(sim.child.try_wait(), Ok(Some(_)))), "{}", sim.log_text());
    std::thread::sleep(Duration::from_millis(1500));
    // SIGINT: the recorder finishes the file.
    for n in nodes.iter_mut().rev() {
        assert!(n.stop(), "{} did not exit cleanly\n{}", n.name, n.log_text());
    }
    assert!(nodes[0].log_text().contains("wrote"), "{}", nodes[0].log_text());
    bag
}

/// The row count of `entity` in check_rrd.py's JSON.
fn rrd_rows(json: &str, entity: &str) -> usize {
    let at = json.find(&format!("\"{entity}\": {{")).unwrap_or_else(|| panic!("{entity} missing: {json}"));
    let rest = &json[at..];
    let r = rest.find("\"rows\": ").unwrap() + 8;
    rest[r..].split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap()
}

/// Everything our own reader decodes: per topic, the values the Python readers report.
fn rust_view(bag: &Path) -> BTreeMap<String, (usize, String)> {
    let mut out: BTreeMap<String, (usize, String)> = BTreeMap::new();
    let report = read_bag(bag, |m| {
        let e = out.entry(m.topic.clone()).or_insert((0, m.schema_name.clone()));
        e.0 += 1;
        Flow::Continue
    })
    .unwrap();
    assert!(report.problems.is_empty() && !report.truncated, "{report:?}");
    out
}

fn json_section<'a>(json: &'a str, lib: &str, topic: &str) -> &'a str {
    let lib_at = json.find(&format!("\"{lib}\": {{")).unwrap_or_else(|| panic!("{lib} missing"));
    let rest = &json[lib_at..];
    let t = rest.find(&format!("\"{topic}\": {{")).unwrap_or_else(|| panic!("{lib}: {topic} missing"));
    let sec = &rest[t..];
    &sec[..sec.find('}').unwrap()]
}

fn numbers_after(section: &str, key: &str) -> Vec<f64> {
    let at =
        section.find(&format!("\"{key}\": ")).unwrap_or_else(|| panic!("{key} missing in {section}")) + key.len() + 4;
    let s = &section[at..];
    let end =
        if s.starts_with("[[") { s.find("]]").map(|e| e + 2) } else { s.find(']').map(|e| e + 1) }.unwrap_or(s.len());
    s[..end]
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e' || c == 'E' || c == '+'))
        .filter(|t| !t.is_empty() && t.parse::<f64>().is_ok())
        .map(|t| t.parse().unwrap())
        .collect()
}

#[test]
fn recorded_bags_read_everywhere_and_eval_reproduces_the_live_evaluator() {
    let _one_graph_at_a_time = serial();
    if !isolated("recorded_bags_read_everywhere_and_eval_reproduces_the_live_evaluator") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let bag = record(dir.path(), 31);
    let bag_s = bag.to_str().unwrap();
    let ours = rust_view(&bag);
    for t in [
        "/star_tracker/image",
        "/star_tracker/truth",
        "/star_tracker/stars",
        "/star_tracker/attitude",
        "/star_tracker/attitude_error",
    ] {
        assert_eq!(ours.get(t).map(|v| v.0), Some(20), "{t}: {ours:?}");
    }
    // Values to compare, decoded by our reader.
    let (mut images, mut truths, mut lists, mut atts) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    read_bag(&bag, |m| {
        match m.topic.as_str() {
            "/star_tracker/image" => images.push(cdr::decode::<Image>(&m.data).unwrap()),
            "/star_tracker/truth" => truths.push(cdr::decode::<SkyTruth>(&m.data).unwrap()),
            "/star_tracker/stars" => lists.push(cdr::decode::<StarObservations>(&m.data).unwrap()),
            "/star_tracker/attitude" => atts.push(cdr::decode::<AttitudeSolution>(&m.data).unwrap()),
            _ => {}
        }
        Flow::Continue
    })
    .unwrap();
    let json = python_json("read_bag.py", &[bag_s]);
    for lib in ["rosbags", "mcap"] {
        for (topic, (count, ty)) in &ours {
            let sec = json_section(&json, lib, topic);
            assert!(sec.contains(&format!("\"count\": {count}")), "{lib} {topic}: {sec}");
            assert!(sec.contains(&format!("\"type\": \"{ty}\"")), "{lib} {topic}: {sec}");
        }
        let img = json_section(&json, lib, "/star_tracker/image");
        let sums = numbers_after(img, "dn_sums");
        for (k, s) in sums.iter().enumerate() {
            let mine: u64 = images[k].data.chunks_exact(2).map(|c| u64::from(u16::from_le_bytes([c[0], c[1]]))).sum();
            assert_eq!(*s as u64, mine, "{lib}: image {k} pixels");
        }
        assert!(img.contains("[1024, 1024, \"mono16\", 2048, 2097152]"), "{lib}: {img}");
        let stamps = numbers_after(img, "stamps");
        assert_eq!(stamps, images.iter().map(|i| i.header.stamp.as_nanos() as f64).collect::<Vec<_>>());
        let truth = json_section(&json, lib, "/star_tracker/truth");
        assert_eq!(numbers_after(truth, "frame_index"), (0..20).map(f64::from).collect::<Vec<_>>(), "{lib}");
        assert_eq!(
            numbers_after(truth, "stars"),
            truths.iter().map(|t| t.stars.len() as f64).collect::<Vec<_>>(),
            "{lib}"
        );
        let q = numbers_after(truth, "q");
        let mine: Vec<f64> = truths
            .iter()
            .flat_map(|t| {
                [t.inertial_from_sensor.x, t.inertial_from_sensor.y, t.inertial_from_sensor.z, t.inertial_from_sensor.w]
            })
            .collect();
        assert_eq!(q.len(), mine.len());
        assert!(q.iter().zip(&mine).all(|(a, b)| (a - b).abs() < 1e-15), "{lib}: truth quaternions");
        let stars = json_section(&json, lib, "/star_tracker/stars");
        assert_eq!(
            numbers_after(stars, "stars"),
            lists.iter().map(|l| l.stars.len() as f64).collect::<Vec<_>>(),
            "{lib}"
        );
        let cov = numbers_after(stars, "first_cov");
        assert!(
            cov.iter().zip(lists[0].stars[0].covariance_px2).all(|(a, b)| (a - b).abs() <= 1e-15 * b.abs().max(1e-300)),
            "{lib}: {cov:?}"
        );
        let att = json_section(&json, lib, "/star_tracker/attitude");
        assert_eq!(
            numbers_after(att, "matched"),
            atts.iter().map(|a| a.matched_catalog_id.len() as f64).collect::<Vec<_>>()
        );
        assert!(att.contains("\"valid\": [true"), "{lib}: {att}");
        let info = json_section(&json, lib, "/star_tracker/camera_info");
        assert!(info.contains("plumb_bob"), "{lib}: {info}");
    }

    // Offline evaluation of the same frames: the live evaluator's numbers, exactly.
    let out_dir = dir.path().join("eval");
    let rrd = dir.path().join("eval.rrd");
    let out = sextant(&[
        "eval",
        bag_s,
        "--algorithms",
        "gauss_fit,cog",
        "--out",
        out_dir.to_str().unwrap(),
        "--rerun",
        rrd.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("| gauss_fit | 20 | 0.00e0 px | 0.00e0″ |"), "{text}");
    assert!(text.contains("| gauss_fit | 20/20 | 0 |"), "{text}");
    for f in [
        "report.md",
        "frames.csv",
        "by_magnitude.csv",
        "centroid_error_vs_magnitude.png",
        "completeness_vs_magnitude.png",
        "attitude_error.png",
        "nees.png",
    ] {
        assert!(out_dir.join(f).exists(), "{f}");
    }
    // The error terms: the roll's temporal noise recomputed from frames.csv's per-frame roll
    // errors (consecutive frames: sqrt(Σ Δ² / 2(n−1))) is the report's.
    let frames = std::fs::read_to_string(out_dir.join("frames.csv")).unwrap();
    let roll: Vec<f64> = frames
        .lines()
        .filter(|l| l.starts_with("gauss_fit,"))
        .map(|l| l.split(',').nth(12).unwrap().parse().unwrap())
        .collect();
    assert_eq!(roll.len(), 20);
    let nea = (roll.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum::<f64>() / (2.0 * 19.0)).sqrt();
    let report = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    assert!(report.contains("## Error terms (ECSS-E-ST-60-20C)"), "{report}");
    let row = report.lines().find(|l| l.starts_with("| gauss_fit | 20 | ")).unwrap_or_else(|| panic!("{report}"));
    let nea_cell = row.split('|').nth(5).unwrap().trim();
    let reported: f64 = nea_cell.rsplit(" / ").next().unwrap().parse().unwrap();
    assert!((reported - nea).abs() <= 0.006, "roll NEA {reported} in the report vs {nea:.3} from frames.csv: {row}");

    // Rerun: the offline evaluation's and the live bridge's recordings, read by the Rerun SDK
    // of the same version (`rerun rrd verify`, RrdReader): entities, rows, a blueprint, and the
    // attitude-error series equal to frames.csv (offline) and to the live evaluator (live).
    let csv = std::fs::read_to_string(out_dir.join("frames.csv")).unwrap();
    let offline_xb: Vec<f64> = csv
        .lines()
        .filter(|l| l.starts_with("gauss_fit,"))
        .map(|l| l.split(',').nth(11).unwrap().parse().unwrap())
        .collect();
    let live_xb: Vec<f64> = {
        let mut v = Vec::new();
        read_bag(&bag, |m| {
            if m.topic == "/star_tracker/attitude_error" {
                v.push(cdr::decode::<sextant_msgs::sextant::AttitudeError>(&m.data).unwrap().cross_boresight_arcsec);
            }
            Flow::Continue
        })
        .unwrap();
        v
    };
    // (file, algorithms, error series, raw frames of 20, the stretch PNG-encoded)
    for (file, algorithms, expected_xb, raw_frames, png) in [
        (rrd.clone(), vec!["gauss_fit", "cog"], offline_xb, 2, false),
        (dir.path().join("live.rrd"), vec!["gauss_fit"], live_xb, 5, true),
    ] {
        let json = python_json("check_rrd.py", &[file.to_str().unwrap()]);
        assert!(json.contains("\"verify_rc\": 0"), "{file:?}: {json}");
        assert!(!json.contains("\"blueprints\": 0"), "{file:?}: a blueprint is sent");
        let rows = |entity: &str| rrd_rows(&json, entity);
        assert_eq!(rows("/frame/image"), raw_frames, "{file:?}");
        assert_eq!(rows("/frame/stretched"), 20, "{file:?}");
        let decoded =
            r#""/frame/stretched": {"media_type": "image/png", "format": "PNG", "size": [1024, 1024], "mode": "L"}"#;
        assert_eq!(json.contains(decoded), png, "{file:?}: {json}");
        assert_eq!(rows("/frame/truth"), 20, "{file:?}");
        assert_eq!(rows("/sky/catalog"), 1, "{file:?}");
        assert_eq!(rows("/sky/boresight/truth/fov"), 20, "{file:?}");
        for a in &algorithms {
            assert!(rows(&format!("/frame/detections/{a}")) >= 20, "{file:?} {a}");
            assert!(rows(&format!("/frame/residuals/{a}")) >= 18, "{file:?} {a}");
            assert_eq!(rows(&format!("/errors/{a}/cross_boresight_arcsec")), 20, "{file:?} {a}");
            assert_eq!(rows(&format!("/sky/boresight/{a}/axis")), 20, "{file:?} {a}");
        }
        let series_at = json.find("\"/errors/gauss_fit/cross_boresight_arcsec\": [").expect("series");
        let series = numbers_after(&json[series_at..], "/errors/gauss_fit/cross_boresight_arcsec");
        assert_eq!(series.len(), expected_xb.len(), "{file:?}");
        for (a, b) in series.iter().zip(&expected_xb) {
            assert!((a - b).abs() < 1e-4 * b.abs().max(1.0), "{file:?}: {a} vs {b}");
        }
    }

    // The other way round: rosbags writes a bag (its own serializer and MCAP writer) of the images
    // and truth; sextant eval gives the same per-frame results as on the original.
    let rw = dir.path().join("rewritten");
    python_json("rewrite_bag.py", &[bag_s, rw.to_str().unwrap()]);
    let rw_bag = rw.join("rewritten.mcap");
    let out2 = dir.path().join("eval2");
    let o =
        sextant(&["eval", rw_bag.to_str().unwrap(), "--algorithms", "gauss_fit,cog", "--out", out2.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let strip_times = |csv: String| -> Vec<String> {
        csv.lines().map(|l| l.rsplitn(3, ',').nth(2).unwrap_or("").to_string()).collect()
    };
    let a = strip_times(std::fs::read_to_string(out_dir.join("frames.csv")).unwrap());
    let b = strip_times(std::fs::read_to_string(out2.join("frames.csv")).unwrap());
    assert_eq!(a, b, "same frames, same results, whoever wrote the bag");
    // Without truth: consistency between the algorithms.
    let nt = dir.path().join("notruth");
    python_json("rewrite_bag.py", &[bag_s, nt.to_str().unwrap(), "--no-truth"]);
    let o = sextant(&[
        "eval",
        nt.join("notruth.mcap").to_str().unwrap(),
        "--algorithms",
        "gauss_fit,cog",
        "--out",
        dir.path().join("eval3").to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success() && text.contains("centroid RMS difference to gauss_fit") && text.contains("| cog | 20/20 |"),
        "{text}"
    );

    // Damage: truncation keeps the frames before the cut, with a warning saying so.
    let bytes = std::fs::read(&bag).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    // `sextant eval` of a damaged bag succeeds; its stderr.
    let eval_damaged = |bag: &Path, out: &str| {
        let o = sextant(&[
            "eval",
            bag.to_str().unwrap(),
            "--algorithms",
            "gauss_fit",
            "--out",
            dir.path().join(out).to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(o.status.success(), "{err}");
        err
    };
    let err = eval_damaged(&cut, "e4");
    assert!(err.contains("truncated") && err.contains("% of the file"), "{err}");
    // A flipped byte in the middle: a damaged chunk is named by offset and skipped.
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    for b in &mut flipped[mid..mid + 64] {
        *b ^= 0xff;
    }
    let fl = dir.path().join("flip.mcap");
    std::fs::write(&fl, &flipped).unwrap();
    let err = eval_damaged(&fl, "e5");
    assert!(err.contains("offset "), "{err}");
    // Empty file: an error, no crash.
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let o = sextant(&["eval", empty.to_str().unwrap(), "--out", dir.path().join("e6").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("the file is empty"));
}

#[test]
fn play_republishes_a_bag_with_its_timing_for_the_nodes() {
    use sextant_nodes::graph::QosClass;
    let _one_graph_at_a_time = serial();
    if !isolated("play_republishes_a_bag_with_its_timing_for_the_nodes") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let bag = record(dir.path(), 32);
    let mut recorded = Vec::new();
    // (log time, frame stamp) of every recorded image: what play's timing and windows follow.
    let mut images: Vec<(u64, f64)> = Vec::new();
    read_bag(&bag, |m| {
        if m.topic == "/star_tracker/stars" {
            recorded.push(cdr::decode::<StarObservations>(&m.data).unwrap());
        }
        if m.topic == "/star_tracker/image" {
            let img = cdr::decode::<Image>(&m.data).unwrap();
            images.push((m.log_time_ns, img.header.stamp.as_secs_f64()));
        }
        Flow::Continue
    })
    .unwrap();
    assert_eq!(images.len(), 20);
    // Seconds into the bag, computed as play computes them.
    let bag_s = |t: u64| t.saturating_sub(images[0].0) as f64 * 1e-9;
    let bag_span_s = bag_s(images[19].0);
    // A fresh centroider on another domain, fed by `sextant play`.
    let domain = 33;
    let mut me = listener("play_test", domain);
    let sub = me.subscription::<StarObservations>("/star_tracker/stars", QosClass::Results.profile()).unwrap();
    // Every frame, in order: a stall of the machine must not make it skip to the newest frame.
    let cen_args = strings(&["--ros-args", "-p", "when_behind:=process_all"]);
    let cen = NodeProcess::start("centroider", "centroider", &cen_args, domain, dir.path());
    assert!(wait_until(Duration::from_secs(20), || me.node.publisher_count("/star_tracker/stars") >= 1));
    std::thread::sleep(Duration::from_millis(500));
    let t0 = std::time::Instant::now();
    let play = |extra: &[&str]| {
        let mut args = vec!["play", bag.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = Command::new(env!("CARGO_BIN_EXE_sextant"))
            .args(&args)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let log = play(&["--topics", "/star_tracker/image,/star_tracker/camera_info", "--rate", "2"]);
    let took = t0.elapsed().as_secs_f64();
    assert!(log.contains("published 40 messages"), "{log}");
    // 20 frames recorded over bag_span_s (1.9 s at 10 Hz, more when the machine was busy),
    // played at twice the speed: half of that, not instantly.
    assert!(took > 0.95 * bag_span_s / 2.0, "played in {took} s, the bag spans {bag_span_s} s");
    let mut lists = Vec::new();
    let all = wait_until(Duration::from_secs(10), || {
        drain(&sub, &mut lists);
        lists.len() >= 20
    });
    assert!(all, "{} of 20 star lists\n{log}\n{}", lists.len(), cen.log_text());
    // Byte for byte (NaN covariances of flagged blobs compare equal as bytes), timing zeroed.
    let bytes = |l: &StarObservations| cdr::encode(&StarObservations { processing_time_ms: 0.0, ..l.clone() }).unwrap();
    assert_eq!(lists.len(), recorded.len());
    for (k, (a, b)) in lists.iter().zip(&recorded).enumerate() {
        assert!(bytes(a) == bytes(b), "frame {k}: the replayed frame gives a different star list");
    }
    // --start/--duration: 0.45 s of bag from 1 s in (bag time: the recorder's receive times, so
    // the frames in that window are read from the bag, not assumed from the 10 Hz rate).
    lists.clear();
    let window: Vec<f64> =
        images.iter().filter(|&&(t, _)| (1.0..=1.45).contains(&bag_s(t))).map(|&(_, stamp)| stamp).collect();
    assert!(!window.is_empty(), "{images:?}");
    let log = play(&["--start", "1.0", "--duration", "0.45", "--topics", "/star_tracker/image"]);
    assert!(log.contains(&format!("published {} messages", window.len())), "{log}\n{images:?}");
    let all = wait_until(Duration::from_secs(10), || {
        drain(&sub, &mut lists);
        lists.len() >= window.len()
    });
    std::thread::sleep(Duration::from_millis(300));
    drain(&sub, &mut lists);
    let secs: Vec<f64> = lists.iter().map(|l| l.header.stamp.as_secs_f64()).collect();
    assert!(all && secs == window, "got {secs:?}, the window holds {window:?}\n{log}\n{}", cen.log_text());
    drop(cen);
}

#[test]
fn rerun_bridge_connect_streams_the_run_to_a_running_viewer() {
    let _one_graph_at_a_time = serial();
    if !isolated("rerun_bridge_connect_streams_the_run_to_a_running_viewer") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let domain = 34;
    let _ = Command::new("rerun").args(["analytics", "disable"]).output();
    // A Rerun server (PyPI rerun-sdk, the viewer binary without a window) that saves what it gets.
    let saved = dir.path().join("viewer.rrd");
    let viewer_log = std::fs::File::create(dir.path().join("viewer.log")).unwrap();
    struct KillOnDrop(std::process::Child);
    impl Drop for KillOnDrop {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let viewer = Command::new("rerun")
        .args(["--port", "9877", "--save", saved.to_str().unwrap()])
        .stdout(viewer_log.try_clone().unwrap())
        .stderr(viewer_log)
        .spawn()
        .expect("the rerun viewer (pip install rerun-sdk==0.36.3)");
    let viewer = KillOnDrop(viewer);
    let viewer_text = || std::fs::read_to_string(dir.path().join("viewer.log")).unwrap_or_default();
    assert!(wait_until(Duration::from_secs(20), || viewer_text().contains("Listening for gRPC")), "{}", viewer_text());
    let ros = strings(&["--ros-args"]);
    let mut bridge = NodeProcess::start(
        "rerun_bridge",
        "rerun_bridge",
        &strings(&["--connect", "rerun+http://127.0.0.1:9877/proxy"]),
        domain,
        dir.path(),
    );
    let cen_args = strings(&["--ros-args", "-p", "when_behind:=process_all"]);
    let mut chain = [
        NodeProcess::start("centroider", "centroider", &cen_args, domain, dir.path()),
        NodeProcess::start("attitude_estimator", "attitude_estimator", &ros, domain, dir.path()),
        NodeProcess::start("evaluator", "evaluator", &ros, domain, dir.path()),
    ];
    let mut sim = NodeProcess::start(
        "sky_simulator",
        "sky_simulator",
        &strings(&["--ros-args", "-p", "frames:=10", "-p", "wait_for_subscribers:=2"]),
        domain,
        dir.path(),
    );
    assert!(wait_until(Duration::from_secs(60), || matches!(sim.child.try_wait(), Ok(Some(_)))), "{}", sim.log_text());
    std::thread::sleep(Duration::from_millis(1500));
    assert!(bridge.stop(), "{}", bridge.log_text());
    assert!(bridge.log_text().contains("10 frames logged"), "{}", bridge.log_text());
    for n in chain.iter_mut() {
        n.stop();
    }
    // The server writes as it receives: wait until the file stops growing, then end it (its
    // file has no footer then, which `rerun rrd verify` reports; the chunks read all the same).
    let size = || std::fs::metadata(&saved).map(|m| m.len()).unwrap_or(0);
    let mut last = 0;
    assert!(wait_until(Duration::from_secs(20), || {
        std::thread::sleep(Duration::from_millis(500));
        let now = size();
        let stable = now > 0 && now == last;
        last = now;
        stable
    }));
    drop(viewer);
    let json = python_json("check_rrd.py", &[saved.to_str().unwrap()]);
    assert!(!json.contains("\"blueprints\": 0"), "a blueprint is sent: {json}");
    assert_eq!(rrd_rows(&json, "/frame/image"), 1, "the raw frame on every 10th frame: {json}");
    for entity in [
        "/frame/stretched",
        "/frame/truth",
        "/sky/boresight/truth/fov",
        "/sky/boresight/gauss_fit/axis",
        "/errors/gauss_fit/cross_boresight_arcsec",
        "/errors/gauss_fit/stars_identified",
    ] {
        assert_eq!(rrd_rows(&json, entity), 10, "{entity}: {json}");
    }
    assert_eq!(rrd_rows(&json, "/sky/catalog"), 1);
}

#[test]
fn a_starved_recorder_recovers_and_records_every_frame_once_or_counts_it_lost() {
    let _one_graph_at_a_time = serial();
    if !isolated("a_starved_recorder_recovers_and_records_every_frame_once_or_counts_it_lost") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let domain = 35;
    let other_cpu = cpu_beside_cpu0();
    let bag = dir.path().join("starved.mcap");
    let mut rec = NodeProcess::start_wrapped(
        &["taskset", "-c", "0"],
        "recorder",
        "recorder",
        &strings(&["--ros-args", "-p", &format!("output:={}", bag.display())]),
        domain,
        dir.path(),
    );
    let mut sim = NodeProcess::start_wrapped(
        &["taskset", "-c", &other_cpu],
        "sky_simulator",
        "sky_simulator",
        &strings(&["--ros-args", "-p", "frames:=80", "-p", "rate_hz:=10", "-p", "wait_for_subscribers:=1"]),
        domain,
        dir.path(),
    );
    std::thread::sleep(Duration::from_millis(1500));
    // The recorder's CPU starved for 2 s (as in the centroider's starvation test).
    starve_cpu0(2);
    assert!(wait_until(Duration::from_secs(60), || matches!(sim.child.try_wait(), Ok(Some(_)))), "{}", sim.log_text());
    std::thread::sleep(Duration::from_millis(2000));
    assert!(rec.stop(), "{}", rec.log_text());
    let log = rec.log_text();
    let mut stamps = Vec::new();
    let mut truths = 0;
    read_bag(&bag, |m| {
        if m.topic == "/star_tracker/image" {
            stamps.push(cdr::decode::<Image>(&m.data).unwrap().header.stamp.as_nanos());
        } else if m.topic == "/star_tracker/truth" {
            truths += 1;
        }
        Flow::Continue
    })
    .unwrap();
    let lost: u64 = log
        .split("lost before they were received (")
        .nth(1)
        .and_then(|rest| rest.split(')').next())
        .map(|list| list.split(", ").filter_map(|e| e.rsplit(' ').next()?.parse::<u64>().ok()).sum())
        .unwrap_or(0);
    eprintln!(
        "{} images recorded, {lost} lost, reader replaced {} time(s)",
        stamps.len(),
        log.matches("replacing its reader").count()
    );
    assert_eq!(truths, 80, "{log}");
    assert!(stamps.windows(2).all(|w| w[0] < w[1]), "each frame once, in order: {stamps:?}");
    // It recovers. The stall can wedge rustdds' reliable image reader for good (by hand, the same
    // setup without the recorder's reader replacement recorded 18 and 16 of 60 images in two runs;
    // not every run wedges): the recorder then replaces the reader, and repeats sent to the new reader are
    // skipped. The stall ends by about 4 s of frame time.
    let late = stamps.iter().filter(|&&t| t >= 6_000_000_000).count();
    assert!(late >= 10, "only {late} of the 20 images from 6 s on: {stamps:?}\n{log}");
    // Every frame is in the bag or counted as lost (the last frame is recorded, so no loss hides).
    assert_eq!(stamps.last(), Some(&7_900_000_000), "{stamps:?}");
    assert_eq!(stamps.len() as u64 + lost, 80, "{stamps:?}\n{log}");
}
